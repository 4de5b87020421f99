//! The JSON payloads of the live twin's Zenoh topics (schemas in `schemas/`), with the units in
//! the field names, and their validation: a payload that cannot be used is refused with a reason
//! that names the field, never a panic.
//!
//! Inputs (published by a hob or the emulator): `hob/{id}/pan/temperature`, `hob/{id}/power`,
//! `hob/{id}/setpoint`, `hob/{id}/event`. Outputs (published by the twin): `twin/{id}/core_temperature`,
//! `twin/{id}/moisture`, `twin/{id}/shrinkage`, `twin/{id}/weight_loss`, `twin/{id}/status`.

use serde::{Deserialize, Serialize};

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
