//! The JSON payloads of the live twin's Zenoh topics (schemas in `schemas/`), with the units in
//! the field names, and their validation: a payload that cannot be used is refused with a reason
//! that names the field, never a panic.
//!
//! Inputs (published by a hob or the emulator): `hob/{id}/pan/temperature`, `hob/{id}/power`,
//! `hob/{id}/setpoint`, `hob/{id}/event`. Outputs (published by the twin): `twin/{id}/core_temperature`,
//! `twin/{id}/moisture`, `twin/{id}/shrinkage`, `twin/{id}/weight_loss`, `twin/{id}/doneness`,
//! `twin/{id}/status`; and `twin/{id}/section` ([`crate::twin::section::Section`]) only while
//! someone subscribes to it.

use serde::{Deserialize, Serialize};

/// The twin's outputs published every step (after `twin/{id}/`): what to subscribe to by name,
/// since `twin/{id}/*` also matches the section and so makes the twin draw it.
pub const TWIN_OUTPUTS: [&str; 6] = [
    "core_temperature",
    "doneness",
    "weight_loss",
    "moisture",
    "shrinkage",
    "status",
];

/// The temperatures the twin accepts (°C), as the scene files do.
pub const TEMPERATURE_RANGE_C: (f64, f64) = (-50.0, 400.0);

/// `hob/{id}/pan/temperature`: the pan thermocouple.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PanTemperature {
    /// Thermocouple reading (°C).
    pub temperature_c: f64,
    /// The hob's clock when it was sampled (s since the hob was switched on).
    pub source_time_s: f64,
}

/// `hob/{id}/probe/temperature`: a food probe's reading, where a hob has one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeTemperature {
    /// The probe's reading (°C).
    pub temperature_c: f64,
    /// How deep its tip is below the product's top face, on the axis (m).
    pub depth_m: f64,
    /// The hob's clock when it was sampled (s since the hob was switched on).
    pub source_time_s: f64,
}

/// `hob/{id}/top/temperature`: a top-surface infrared thermometer's reading, where a hob has one
/// (over the pan, as in the paper's Sect. 3.5): the mean temperature of the product's top face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopTemperature {
    /// The top face's mean temperature (°C).
    pub temperature_c: f64,
    /// The hob's clock when it was sampled (s since the hob was switched on).
    pub source_time_s: f64,
}

/// `truth/{id}/product`: the product an emulated hob actually cooks, drawn from the scene's prior
/// (`emulate --vary SEED`), sent at placement. For tests and benchmarks: no twin reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthProduct {
    /// Seed of the draw.
    pub seed: u64,
    /// Initial temperature (°C).
    pub initial_temperature_c: f64,
    /// Height (m).
    pub height_m: f64,
    /// Factor on the contact conductance H_c of Eq. 24 (–).
    pub contact_factor: f64,
    /// Initial water volume fraction φ_w,0 (–).
    pub water_volume_fraction: f64,
    /// Factor on the pan's loss to the hob glass (–).
    pub pan_loss_factor: f64,
    /// The hob's clock at placement (s since switch-on).
    pub source_time_s: f64,
}

/// `truth/{id}/temperatures`: the emulated product's temperatures with each sample (only with
/// `--vary`). For tests and benchmarks: no twin reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthTemperatures {
    /// At the core thermocouple's height on the axis (°C).
    pub core_temperature_c: f64,
    /// 2 mm (scaled with the height) above the bottom on the axis (°C).
    pub z2mm_temperature_c: f64,
    /// At the top on the axis (°C).
    pub top_temperature_c: f64,
    /// The hob's clock (s since switch-on).
    pub source_time_s: f64,
}

/// `hob/{id}/power`: the induction power.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Power {
    /// Electrical power (W), ≥ 0.
    pub power_w: f64,
    pub source_time_s: f64,
}

/// `hob/{id}/setpoint`: a power level of the frying sensor or a pan objective temperature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setpoint {
    /// Frying-sensor level, `"F2"` (140 °C) or `"F5"` (210 °C); or give `target_c`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<String>,
    /// Pan objective temperature T°_pan (°C).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_c: Option<f64>,
    pub source_time_s: f64,
}

/// What happened on the hob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A product was put on the pan.
    Placed,
    /// The product was turned over.
    Flipped,
    /// The product was taken off.
    Removed,
    /// Start over: drop the twin's state.
    Reset,
}

/// `hob/{id}/event`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    pub event: EventKind,
    /// With `placed`: the product's scene name (e.g. `burger-f2`); the service's default otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    pub source_time_s: f64,
}

/// `twin/{id}/core_temperature`: the predicted temperatures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoreTemperature {
    /// Time since the product was placed (s).
    pub time_s: f64,
    /// The hob's clock of the latest pan sample used (s).
    pub source_time_s: f64,
    pub core_c: f64,
    /// 2 mm above the contact (°C).
    pub z2mm_c: f64,
    /// Mean of the top face (°C).
    pub top_c: f64,
}

/// `twin/{id}/moisture`: wet-basis water content of the central core, Sect. 3.7.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moisture {
    pub time_s: f64,
    pub lower_pct: f64,
    pub center_pct: f64,
    pub upper_pct: f64,
}

/// `twin/{id}/shrinkage`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Shrinkage {
    pub time_s: f64,
    /// Reduction of the top face's area seen from above (%).
    pub shrinkage_pct: f64,
    pub top_radius_m: f64,
    pub mean_thickness_m: f64,
}

/// `twin/{id}/weight_loss`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WeightLoss {
    pub time_s: f64,
    pub weight_loss_pct: f64,
    pub evap_loss_pct: f64,
    pub drip_loss_pct: f64,
}

/// `twin/{id}/doneness`: doneness from the whole field, its state and forecast (issue #7). Times
/// of events are seconds since placement; `null`: not (yet) known, or, for a forecast, not
/// reachable at the present plan within the horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Doneness {
    pub time_s: f64,
    /// The hob's clock of the latest sample used (s).
    pub source_time_s: f64,
    /// `idle`, `placed`, `heating`, `predicting`, `target_reached`, `safe`, `resting`.
    pub state: crate::doneness::DonenessState,
    /// The coldest point of the centre line (°C) and where it is now (m).
    pub cold_spot_c: f64,
    pub cold_spot_r_m: f64,
    pub cold_spot_z_m: f64,
    pub core_c: f64,
    /// Coldest node of the whole product, the evaporating skin and rim included (°C).
    pub surface_min_c: f64,
    pub target_c: f64,
    pub percent_to_target_pct: f64,
    /// log₁₀ reduction of the pathogen at the least-treated point, and the lethality target.
    pub log_reduction: f64,
    pub lethality_target_log: f64,
    pub seconds_above_threshold_s: f64,
    pub target_reached_at_s: Option<f64>,
    pub safe_at_s: Option<f64>,
    /// When the forecast was made (s since placement); `null` before the first.
    pub forecast_made_at_s: Option<f64>,
    pub forecast_horizon_s: Option<f64>,
    /// The engine whose look-ahead the forecast is: `fork` (the 2D twin's) or `column` (the 1D
    /// column's, `doneness.forecast_engine = "column"`).
    pub forecast_engine: Option<crate::doneness::ForecastEngine>,
    /// With the column engine, its last comparison with the fork: when (s since placement), the
    /// largest difference of an arrival, column − fork (s), and whether every arrival agreed
    /// within 1 % or 5 s (when not, the fork's forecast is the one published).
    pub forecast_check_made_at_s: Option<f64>,
    pub forecast_check_difference_s: Option<f64>,
    pub forecast_check_agrees: Option<bool>,
    /// With `doneness.forecast_path_tolerance_k` (`doneness::path`): a forecast published again
    /// because the twin is on its path — when it was last found there (s since placement) and its
    /// core's and cold spot's distance from the path then (K). Absent for a forecast made anew.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast_confirmed_at_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast_path_core_deviation_k: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast_path_cold_spot_deviation_k: Option<f64>,
    /// With a confirmed forecast: the removal the rest peaks below are for (s since placement; made
    /// anew every 30 s on the path, so at most that much before now).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest_removed_at_s: Option<f64>,
    /// The cold spot on the pan at the present plan: nominal, earliest and latest of the range.
    pub cold_spot_target_at_s: Option<f64>,
    pub cold_spot_target_earliest_s: Option<f64>,
    pub cold_spot_target_latest_s: Option<f64>,
    pub core_target_at_s: Option<f64>,
    pub core_target_earliest_s: Option<f64>,
    pub core_target_latest_s: Option<f64>,
    pub lethality_target_at_s: Option<f64>,
    pub lethality_target_earliest_s: Option<f64>,
    pub lethality_target_latest_s: Option<f64>,
    /// Why there is no time for the cold spot, when there is none (e.g. "not reachable at the
    /// present plan within 1800 s: turn the product over").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Removal and rest: the earliest removal after which the rest carries the cold spot to the
    /// target, and the rest's peaks if it came off now (or, resting, the rest under way).
    pub remove_at_s: Option<f64>,
    pub rest_cold_spot_peak_c: Option<f64>,
    pub rest_core_peak_c: Option<f64>,
    pub rest_core_peak_at_s: Option<f64>,
    /// Quality and energy (Sect. 5.3): seconds each side browned above 140 °C, flips, water
    /// retained, energy supplied and absorbed since placement.
    pub browning_first_side_s: f64,
    pub browning_second_side_s: f64,
    pub flips: usize,
    pub water_retained_pct: f64,
    pub energy_supplied_j: f64,
    pub energy_absorbed_j: f64,
    /// The product estimated from the hob's signals, where the scene asks for it (issue #24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<EstimatedProduct>,
}

/// The estimator's view of the product in the pan (issue #24, `crate::estimation`): the core and
/// the cold spot with their 90 % intervals, when they reach the doneness target, and the product's
/// parameters with their uncertainty. Times of events are seconds since placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatedProduct {
    /// Time since placement the estimate is for (s).
    pub time_s: f64,
    /// Fits of the parameters so far (one every 30 s of cooking).
    pub fits: usize,
    /// Core temperature: mean and 90 % interval (°C).
    pub core_c: f64,
    pub core_low_c: f64,
    pub core_high_c: f64,
    /// The cold spot of the centre line, as the doneness payload's (°C).
    pub cold_spot_c: f64,
    pub cold_spot_low_c: f64,
    pub cold_spot_high_c: f64,
    /// When the latest forecast was made (s since placement); `null` before the first fit.
    pub forecast_made_at_s: Option<f64>,
    /// When the core and the cold spot reach the doneness target with the pan held (s since
    /// placement): mean, and the 90 % interval; `null` if not within the horizon.
    pub core_target_at_s: Option<f64>,
    pub core_target_earliest_s: Option<f64>,
    pub core_target_latest_s: Option<f64>,
    pub cold_spot_target_at_s: Option<f64>,
    pub cold_spot_target_earliest_s: Option<f64>,
    pub cold_spot_target_latest_s: Option<f64>,
    /// The estimated parameters, in `[estimation.prior]`'s order, each in the unit its name ends in.
    pub parameters: Vec<EstimatedParameter>,
    /// How much the last fit widened the covariance because its data disagreed with the model
    /// beyond their stated error (–; 1: not at all).
    pub error_inflation: f64,
    /// Pan samples refused as jumps the pan cannot make, as a stuck sensor's repeats, and probe
    /// and top-surface readings refused as inconsistent with the product (a probe out of it, an
    /// infrared thermometer seeing the pan), this cook.
    pub refused_pan_samples: usize,
    pub stuck_pan_samples: usize,
    pub refused_probe_readings: usize,
    pub refused_top_readings: usize,
    /// Probe and top-surface readings taken into the fit this cook (one per observation at most).
    pub probe_readings: usize,
    pub top_readings: usize,
}

/// One estimated parameter: its posterior mean and standard deviation (in the unit its name ends
/// in: `_c` °C, `_m` m, else –).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatedParameter {
    pub name: String,
    pub mean: f64,
    pub std: f64,
}

impl Doneness {
    pub fn new(report: &crate::doneness::DonenessReport, source_time_s: f64) -> Doneness {
        let n = &report.now;
        let f = report.forecast.as_ref();
        let rest = f.and_then(|f| f.rest_now);
        let message = match (report.state, f) {
            (crate::doneness::DonenessState::Heating, Some(f)) if f.cold_spot.at_s.is_none() => Some(format!(
                "the cold spot does not reach {} °C at the present plan within {:.0} s{}",
                n.target_c,
                f.horizon_s,
                if n.resting {
                    ""
                } else {
                    ": turn the product over or raise the heat"
                }
            )),
            _ => None,
        };
        Doneness {
            time_s: n.time_s,
            source_time_s,
            state: report.state,
            cold_spot_c: n.cold_spot_c,
            cold_spot_r_m: n.cold_spot_r_m,
            cold_spot_z_m: n.cold_spot_z_m,
            core_c: n.core_c,
            surface_min_c: n.surface_min_c,
            target_c: n.target_c,
            percent_to_target_pct: n.percent_to_target,
            log_reduction: n.log_reduction,
            lethality_target_log: n.lethality_target_log,
            seconds_above_threshold_s: n.seconds_above_threshold_s,
            target_reached_at_s: n.target_reached_at_s,
            safe_at_s: n.safe_at_s,
            forecast_made_at_s: f.map(|f| f.made_at_s),
            forecast_horizon_s: f.map(|f| f.horizon_s),
            forecast_engine: f.map(|f| f.engine),
            forecast_check_made_at_s: f.and_then(|f| f.check).map(|c| c.made_at_s),
            forecast_check_difference_s: f.and_then(|f| f.check).map(|c| c.difference_s),
            forecast_check_agrees: f.and_then(|f| f.check).map(|c| c.agrees),
            forecast_confirmed_at_s: f.and_then(|f| f.confirmed).map(|c| c.at_s),
            forecast_path_core_deviation_k: f.and_then(|f| f.confirmed).map(|c| c.core_deviation_k),
            forecast_path_cold_spot_deviation_k: f.and_then(|f| f.confirmed).map(|c| c.cold_spot_deviation_k),
            rest_removed_at_s: f
                .filter(|f| f.confirmed.is_some())
                .and_then(|f| f.rest_now)
                .map(|r| r.removed_at_s),
            cold_spot_target_at_s: f.and_then(|f| f.cold_spot.at_s),
            cold_spot_target_earliest_s: f.and_then(|f| f.cold_spot.earliest_s),
            cold_spot_target_latest_s: f.and_then(|f| f.cold_spot.latest_s),
            core_target_at_s: f.and_then(|f| f.core.at_s),
            core_target_earliest_s: f.and_then(|f| f.core.earliest_s),
            core_target_latest_s: f.and_then(|f| f.core.latest_s),
            lethality_target_at_s: f.and_then(|f| f.safe.at_s),
            lethality_target_earliest_s: f.and_then(|f| f.safe.earliest_s),
            lethality_target_latest_s: f.and_then(|f| f.safe.latest_s),
            message,
            remove_at_s: f.and_then(|f| f.remove_at_s),
            rest_cold_spot_peak_c: rest.map(|r| r.cold_spot_peak_c),
            rest_core_peak_c: rest.map(|r| r.core_peak_c),
            rest_core_peak_at_s: rest.map(|r| r.core_peak_at_s),
            browning_first_side_s: n.browning_first_side_s,
            browning_second_side_s: n.browning_second_side_s,
            flips: n.flips,
            water_retained_pct: n.water_retained_pct,
            energy_supplied_j: n.energy_supplied_j,
            energy_absorbed_j: n.energy_absorbed_j,
            estimate: None,
        }
    }
}

/// Why an input payload was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("not valid JSON for {topic}: {reason}")]
    Malformed { topic: &'static str, reason: String },
    #[error("{field} must be a finite number (got {value})")]
    NotFinite { field: &'static str, value: f64 },
    #[error("{field} must be between {lo} and {hi} (got {value})")]
    OutOfRange {
        field: &'static str,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error("source_time_s went backwards ({value} s after {previous} s)")]
    TimeBackwards { value: f64, previous: f64 },
    #[error("duplicate sample at source_time_s = {value} s")]
    Duplicate { value: f64 },
    #[error("unknown setpoint: {0}")]
    UnknownSetpoint(String),
}

fn parse<T: for<'de> Deserialize<'de>>(topic: &'static str, bytes: &[u8]) -> Result<T, Rejection> {
    serde_json::from_slice(bytes).map_err(|e| Rejection::Malformed {
        topic,
        reason: e.to_string(),
    })
}

fn finite(field: &'static str, value: f64) -> Result<(), Rejection> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Rejection::NotFinite { field, value })
    }
}

fn within(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<(), Rejection> {
    finite(field, value)?;
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Rejection::OutOfRange { field, value, lo, hi })
    }
}

impl PanTemperature {
    pub fn parse(bytes: &[u8]) -> Result<Self, Rejection> {
        let p: PanTemperature = parse("hob/{id}/pan/temperature", bytes)?;
        let (lo, hi) = TEMPERATURE_RANGE_C;
        within("temperature_c", p.temperature_c, lo, hi)?;
        finite("source_time_s", p.source_time_s)?;
        Ok(p)
    }
}

impl ProbeTemperature {
    pub fn parse(bytes: &[u8]) -> Result<Self, Rejection> {
        let p: ProbeTemperature = parse("hob/{id}/probe/temperature", bytes)?;
        let (lo, hi) = TEMPERATURE_RANGE_C;
        within("temperature_c", p.temperature_c, lo, hi)?;
        within("depth_m", p.depth_m, 0.0, 1.0)?;
        finite("source_time_s", p.source_time_s)?;
        Ok(p)
    }
}

impl TopTemperature {
    pub fn parse(bytes: &[u8]) -> Result<Self, Rejection> {
        let p: TopTemperature = parse("hob/{id}/top/temperature", bytes)?;
        let (lo, hi) = TEMPERATURE_RANGE_C;
        within("temperature_c", p.temperature_c, lo, hi)?;
        finite("source_time_s", p.source_time_s)?;
        Ok(p)
    }
}

impl Power {
    pub fn parse(bytes: &[u8]) -> Result<Self, Rejection> {
        let p: Power = parse("hob/{id}/power", bytes)?;
        within("power_w", p.power_w, 0.0, 1e5)?;
        finite("source_time_s", p.source_time_s)?;
        Ok(p)
    }
}

impl Setpoint {
    /// The pan objective temperature it asks for (°C).
    pub fn parse_target_c(bytes: &[u8]) -> Result<(f64, f64), Rejection> {
        let s: Setpoint = parse("hob/{id}/setpoint", bytes)?;
        finite("source_time_s", s.source_time_s)?;
        let target = match (&s.level, s.target_c) {
            (Some(level), None) => level_target_c(level).ok_or_else(|| Rejection::UnknownSetpoint(level.clone()))?,
            (None, Some(t)) => {
                within("target_c", t, 0.0, TEMPERATURE_RANGE_C.1)?;
                t
            }
            _ => {
                return Err(Rejection::UnknownSetpoint(
                    "give exactly one of level (\"F2\", \"F5\") and target_c".into(),
                ))
            }
        };
        Ok((target, s.source_time_s))
    }
}

/// Pan objective temperature of a frying-sensor level (°C), Table 1: F2 140 °C, F5 210 °C.
pub fn level_target_c(level: &str) -> Option<f64> {
    match level {
        "F2" | "f2" => Some(140.0),
        "F5" | "f5" => Some(210.0),
        _ => None,
    }
}

/// A frying-sensor level (`F2`, `F5`) or a pan objective temperature in °C (20–300) as the
/// objective pan temperature (°C).
pub fn parse_level(level: &str) -> Result<f64, String> {
    match level_target_c(level) {
        Some(t) => Ok(t),
        None => level
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite() && (20.0..=300.0).contains(t))
            .ok_or_else(|| format!("the level must be F2, F5 or a temperature in °C between 20 and 300 (got {level})")),
    }
}

impl Event {
    pub fn parse(bytes: &[u8]) -> Result<Self, Rejection> {
        let e: Event = parse("hob/{id}/event", bytes)?;
        finite("source_time_s", e.source_time_s)?;
        Ok(e)
    }
}

/// Keeps a sensor stream's source times strictly increasing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SourceClock {
    last_s: Option<f64>,
}

impl SourceClock {
    /// Accepts `time_s` if it is later than the last accepted one.
    pub fn accept(&mut self, time_s: f64) -> Result<(), Rejection> {
        match self.last_s {
            Some(previous) if time_s == previous => Err(Rejection::Duplicate { value: time_s }),
            Some(previous) if time_s < previous => Err(Rejection::TimeBackwards {
                value: time_s,
                previous,
            }),
            _ => {
                self.last_s = Some(time_s);
                Ok(())
            }
        }
    }

    pub fn reset(&mut self) {
        self.last_s = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_inputs_parse() {
        let p = PanTemperature::parse(br#"{"temperature_c": 137.5, "source_time_s": 12.0}"#).unwrap();
        assert_eq!(p.temperature_c, 137.5);
        let w = Power::parse(br#"{"power_w": 1200, "source_time_s": 12.0}"#).unwrap();
        assert_eq!(w.power_w, 1200.0);
        assert_eq!(
            Setpoint::parse_target_c(br#"{"level": "F5", "source_time_s": 1}"#).unwrap(),
            (210.0, 1.0)
        );
        let e = Event::parse(br#"{"event": "placed", "scene": "burger-f2", "source_time_s": 110}"#).unwrap();
        assert_eq!(e.event, EventKind::Placed);
    }

    #[test]
    fn bad_inputs_are_refused_with_a_reason() {
        let reason = |r: Result<PanTemperature, Rejection>| r.unwrap_err().to_string();
        assert!(reason(PanTemperature::parse(b"{not json")).contains("not valid JSON"));
        // JSON has no NaN; a huge number is out of range.
        assert!(reason(PanTemperature::parse(
            br#"{"temperature_c": 1e400, "source_time_s": 1}"#
        ))
        .contains("JSON"));
        assert!(
            reason(PanTemperature::parse(br#"{"temperature_c": 450, "source_time_s": 1}"#)).contains("temperature_c")
        );
        assert!(reason(PanTemperature::parse(
            br#"{"temperature_c": 100, "source_time_s": 1, "x": 2}"#
        ))
        .contains("unknown field"));
        assert!(Power::parse(br#"{"power_w": -5, "source_time_s": 1}"#)
            .unwrap_err()
            .to_string()
            .contains("power_w"));
        assert!(Setpoint::parse_target_c(br#"{"level": "F9", "source_time_s": 1}"#)
            .unwrap_err()
            .to_string()
            .contains("F9"));
        assert!(Event::parse(br#"{"event": "exploded", "source_time_s": 1}"#)
            .unwrap_err()
            .to_string()
            .contains("unknown variant"));
    }

    #[test]
    fn source_time_must_advance() {
        let mut clock = SourceClock::default();
        clock.accept(1.0).unwrap();
        clock.accept(1.5).unwrap();
        assert!(matches!(clock.accept(1.5), Err(Rejection::Duplicate { .. })));
        assert!(matches!(clock.accept(1.2), Err(Rejection::TimeBackwards { .. })));
        clock.accept(2.0).unwrap();
    }
}
