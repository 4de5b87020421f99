//! The `[doneness]` section: what doneness means for a scene's product (read by
//! the `doneness` tracker).

use serde::{Deserialize, Serialize};

use crate::physics::lethality::ThermalDeath;

/// USDA FSIS safe minimum internal temperature for ground beef (°C): 160 °F.
pub const GROUND_BEEF_TARGET_C: f64 = 71.1;

/// Which engine makes the doneness forecasts (issue #22; docs/model.md, "a cheaper forecast
/// engine").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForecastEngine {
    /// A fork of the 2D twin run ahead: the reference.
    #[default]
    Fork,
    /// The 1D column started from the twin's axis, checked against the fork every
    /// `forecast_check_every` forecasts: while the last check disagreed by more than 1 % (or 5 s)
    /// on any arrival, the fork's forecast is published instead.
    Column,
}

/// What doneness means for a scene's product (`[doneness]`; every field has a default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DonenessConfig {
    /// Target temperature of the cold spot (°C); USDA 71.1 °C for ground beef.
    pub target_c: f64,
    /// The pathogen's D/z model; E. coli O157:H7 in ground beef by default.
    pub pathogen: ThermalDeath,
    /// log₁₀ reduction that makes the product safe (–): 5 for cooked patties; 6.5 for the
    /// Salmonella lethality of cooked beef (USDA FSIS Appendix A).
    pub lethality_target_log: f64,
    /// The cold spot is looked for at least this far inside the top and bottom faces (m).
    pub cold_spot_skin_m: f64,
    /// How far a forecast looks ahead (s); 30 min.
    pub horizon_s: f64,
    /// A forecast is made this often (s of the hob's time), or less often when it is costly:
    /// after one that took more than `forecast_newton_per_interval` Newton iterations, the next
    /// waits proportionally longer, so its share of a core stays bounded (and, counted in
    /// iterations, not in wall time, the same for a live and an offline run).
    pub forecast_interval_s: f64,
    /// Newton iterations a forecast may take per `forecast_interval_s` (–).
    pub forecast_newton_per_interval: usize,
    /// Largest step of a forecast's look-ahead (s).
    pub forecast_step_s: f64,
    /// A look-ahead converges Newton this many times more loosely than the twin (–).
    pub forecast_newton_tolerance_factor: f64,
    /// A look-ahead updates the shrinkage at most this often (s of look-ahead).
    pub forecast_mechanics_interval_s: f64,
    /// A forecast made from the twin at one step is published from the first step this much
    /// later (s of the hob's time): the live service makes it meanwhile on a background thread
    /// at the lowest priority, so that it delays no step, and a live and an offline run still
    /// publish it at the same step. 0: made and published within the step.
    pub forecast_lag_s: f64,
    /// The forecast engine: the fork (default) or the checked column.
    pub forecast_engine: ForecastEngine,
    /// With the column engine: every this many forecasts the fork is made too and the two
    /// compared (–); the first forecast of a cook and every one after a disagreement is checked.
    pub forecast_check_every: usize,
    /// The forecast's path (`doneness::path`, issue #22): with the fork, a due forecast is the last
    /// one published again, confirmed, while the twin's core and cold spot stay within this of that
    /// forecast's path (K), the plan holds and the product is not turned; else it is made anew.
    /// 0: every forecast made anew. 0.05 K: near an arrival the cold spot rises 0.005–0.01 K/s, so
    /// a twin that far off its path arrives 5–10 s off, within 1 % of a cook (docs/model.md).
    pub forecast_path_tolerance_k: f64,
    /// A forecast is confirmed on its path at most this long after it was made (s of the hob's
    /// time); its look-ahead runs this much beyond the horizon, so that a confirmed forecast still
    /// looks a whole horizon ahead.
    pub forecast_path_span_s: f64,
    /// The plan holds while the pan the twin is given stays within this of the one the path held (K).
    pub forecast_path_pan_tolerance_k: f64,
    /// Relative uncertainty of the contact conductance H_c for the forecast's range (–):
    /// calibrated 189 W/m²K against the Table 1 value 200 (docs/validation.md).
    pub contact_conductance_uncertainty: f64,
    /// A removed product rests this long on the plate before the twin lets it go (s).
    pub rest_s: f64,
    /// The contact face browns above this temperature (°C): Maillard reactions, Sect. 5.3.
    pub browning_c: f64,
}

impl Default for DonenessConfig {
    fn default() -> Self {
        DonenessConfig {
            target_c: GROUND_BEEF_TARGET_C,
            pathogen: ThermalDeath::E_COLI_O157_GROUND_BEEF,
            lethality_target_log: 5.0,
            cold_spot_skin_m: 3e-3,
            horizon_s: 1800.0,
            forecast_interval_s: 5.0,
            forecast_newton_per_interval: 1000,
            forecast_step_s: 10.0,
            forecast_newton_tolerance_factor: 100.0,
            forecast_mechanics_interval_s: 20.0,
            forecast_lag_s: 2.0,
            forecast_engine: ForecastEngine::Fork,
            forecast_check_every: 6,
            forecast_path_tolerance_k: 0.05,
            forecast_path_span_s: 300.0,
            forecast_path_pan_tolerance_k: 0.5,
            contact_conductance_uncertainty: 0.1,
            rest_s: 300.0,
            browning_c: 140.0,
        }
    }
}

impl DonenessConfig {
    /// `(key, reason)` of each problem, keys below `doneness.`.
    pub fn problems(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if let Err(e) = self.pathogen.validate() {
            out.push(("pathogen".to_string(), e));
        }
        for (key, v) in [
            ("target_c", self.target_c),
            ("browning_c", self.browning_c),
            ("lethality_target_log", self.lethality_target_log),
        ] {
            if !v.is_finite() {
                out.push((key.into(), format!("must be a finite number (got {v})")));
            }
        }
        for (key, v) in [
            ("horizon_s", self.horizon_s),
            ("forecast_interval_s", self.forecast_interval_s),
            ("forecast_step_s", self.forecast_step_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                out.push((key.into(), format!("must be a positive number of seconds (got {v})")));
            }
        }
        for (key, v) in [
            ("cold_spot_skin_m", self.cold_spot_skin_m),
            ("rest_s", self.rest_s),
            ("forecast_lag_s", self.forecast_lag_s),
            ("forecast_mechanics_interval_s", self.forecast_mechanics_interval_s),
            ("contact_conductance_uncertainty", self.contact_conductance_uncertainty),
            ("forecast_path_tolerance_k", self.forecast_path_tolerance_k),
            ("forecast_path_pan_tolerance_k", self.forecast_path_pan_tolerance_k),
            ("forecast_path_span_s", self.forecast_path_span_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                out.push((key.into(), format!("must be ≥ 0 (got {v})")));
            }
        }
        let factor = self.forecast_newton_tolerance_factor;
        if !(factor.is_finite() && factor >= 1.0) {
            out.push((
                "forecast_newton_tolerance_factor".into(),
                format!("must be ≥ 1: a look-ahead converges no tighter than the twin (got {factor})"),
            ));
        }
        if self.forecast_newton_per_interval == 0 {
            out.push(("forecast_newton_per_interval".into(), "must be at least 1".into()));
        }
        if self.forecast_check_every == 0 {
            out.push((
                "forecast_check_every".into(),
                "must be at least 1: the column's forecasts are checked against the fork's every this many".into(),
            ));
        }
        if self.contact_conductance_uncertainty >= 1.0 {
            out.push((
                "contact_conductance_uncertainty".into(),
                format!("must be below 1 (got {})", self.contact_conductance_uncertainty),
            ));
        }
        out
    }
}
