//! Doneness from the whole temperature field, with no probe in the food (issue #7): the cold spot
//! and percent to the target, the food-safety log reduction of the least-treated point, the
//! browning and juiciness of the cook, a state, and a forecast — a forked look-ahead of the model
//! at the present plan, with a range from the known uncertainties and the carry-over of a rest.
//!
//! The cold spot is looked for on the product's centre line (r = 0), at least `cold_spot_skin_m`
//! inside its top and bottom faces, where the standards measure doneness (the centre of the
//! thickest part); it moves along the line as the product is heated from one side, shrinks or is
//! turned over. The evaporating skin and rim are held near the wet-bulb temperature and are
//! reported apart (`surface_min_c`): docs/model.md, "cold spot".

mod ahead;
mod engine;
mod forecast;
mod path;
mod pending;

pub use engine::{checked_column_forecast, ColumnPlan};
pub use forecast::{
    column_forecast, confirm, describe_arrival, forecast, forecast_along, Arrival, EngineCheck, Forecast, RestOutlook,
};
pub use path::{ForecastPath, PathCheck, PathSample};
pub use pending::{ForecastBy, Made, PendingForecast};

use serde::{Deserialize, Serialize};

use crate::physics::lethality::{LethalityLedger, ThermalDeath};
pub use crate::scene::{DonenessConfig, ForecastEngine, GROUND_BEEF_TARGET_C};
use crate::twin::{CentreLine, Twin};

/// Points of the centre line the cold spot is looked for on.
const CENTRE_LINE_POINTS: usize = 41;

/// A forecast's rest checks: the look-ahead keeps a copy of itself this often (s), and the
/// earliest removal whose rest reaches the target is found among them by bisection.
const REST_CHECK_INTERVAL_S: f64 = 30.0;

/// Doneness now, the state, and the latest forecast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DonenessReport {
    pub now: DonenessNow,
    pub state: DonenessState,
    pub forecast: Option<Forecast>,
}

/// Where a cook stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DonenessState {
    /// No product on the hob.
    Idle,
    /// Just placed: not yet stepped.
    Placed,
    /// Cooking; no forecast reaches the target at the present plan (yet).
    Heating,
    /// Cooking, and the forecast gives a time for the target.
    Predicting,
    /// The cold spot has reached the target temperature.
    TargetReached,
    /// Target reached and the lethality target met at the least-treated point.
    Safe,
    /// Off the pan, resting.
    Resting,
}

/// What doneness is now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DonenessNow {
    /// Time since placement (s).
    pub time_s: f64,
    /// The cold spot: its temperature (°C) and current position (m).
    pub cold_spot_c: f64,
    pub cold_spot_r_m: f64,
    pub cold_spot_z_m: f64,
    /// At the core thermocouple's position (°C).
    pub core_c: f64,
    /// The coldest node of the whole product, skin and rim included (°C).
    pub surface_min_c: f64,
    pub target_c: f64,
    /// How far the cold spot has come from the initial temperature to the target (%, 0–100).
    pub percent_to_target: f64,
    /// log₁₀ reduction at the least-treated point of the centre line, and the target.
    pub log_reduction: f64,
    pub lethality_target_log: f64,
    /// That point's seconds above the pathogen's lethal threshold (s).
    pub seconds_above_threshold_s: f64,
    /// When the cold spot first reached the target, and the lethality target (s since placement).
    pub target_reached_at_s: Option<f64>,
    pub safe_at_s: Option<f64>,
    /// Seconds each side spent on the pan above the browning temperature (s): the side placed
    /// first, then the other.
    pub browning_first_side_s: f64,
    pub browning_second_side_s: f64,
    /// Times turned over.
    pub flips: usize,
    /// Water still in the product (% of the initial water).
    pub water_retained_pct: f64,
    /// Energy supplied since placement (the hob's, or the measured pan's through the contact) and
    /// absorbed by the product (J).
    pub energy_supplied_j: f64,
    pub energy_absorbed_j: f64,
    pub resting: bool,
}

/// Follows one twin's cook: lethality along the centre line, browning, and the latched events.
#[derive(Debug, Clone)]
pub struct DonenessTracker {
    config: DonenessConfig,
    line: CentreLine,
    initial_c: f64,
    lethality: ahead::Lethality,
    /// The centre line's temperatures at the last update (°C), kept to reuse its allocation.
    line_c: Vec<f64>,
    last_contact_c: Option<f64>,
    browning_s: [f64; 2],
    target_reached_at_s: Option<f64>,
    safe_at_s: Option<f64>,
    initial_water_kg: f64,
}

impl DonenessTracker {
    pub fn new(config: &DonenessConfig, twin: &Twin) -> DonenessTracker {
        let balance = twin.water_balance();
        DonenessTracker {
            config: config.clone(),
            line: twin.centre_line(config.cold_spot_skin_m, CENTRE_LINE_POINTS),
            initial_c: twin.model().scene.product.initial_temperature_c,
            lethality: ahead::Lethality {
                pathogen: config.pathogen,
                ledgers: vec![LethalityLedger::default(); CENTRE_LINE_POINTS],
                last_time_s: None,
            },
            line_c: Vec::with_capacity(CENTRE_LINE_POINTS),
            last_contact_c: None,
            browning_s: [0.0; 2],
            target_reached_at_s: None,
            safe_at_s: None,
            initial_water_kg: balance.initial_kg,
        }
    }

    pub fn config(&self) -> &DonenessConfig {
        &self.config
    }

    /// The cold spot now: (°C, current position).
    pub fn cold_spot(&self, twin: &Twin) -> (f64, [f64; 2]) {
        twin.centre_line_temperatures(&self.line)
            .fold((f64::INFINITY, [0.0, 0.0]), |a, b| if b.0 < a.0 { b } else { a })
    }

    /// Adds the twin's state since the last update (temperatures linear in time in between) and
    /// returns doneness now; `None` before the product is placed.
    pub fn update(&mut self, twin: &Twin) -> Option<DonenessNow> {
        let outputs = twin.outputs();
        if !outputs.placed {
            return None;
        }
        let dt = self
            .lethality
            .last_time_s
            .map_or(0.0, |t| (outputs.time_s - t).max(0.0));
        let mut cold = (f64::INFINITY, [0.0, 0.0]);
        self.line_c.clear();
        for (t_c, position) in twin.centre_line_temperatures(&self.line) {
            self.line_c.push(t_c);
            if t_c < cold.0 {
                cold = (t_c, position);
            }
        }
        self.lethality.advance(outputs.time_s, &self.line_c);
        // Browning: the face on the pan. Flips happen between updates, so the segment since the
        // last update was cooked on the side now down, which the flip count names.
        let contact_c = twin.contact_face_c();
        if let (Some(c0), false) = (self.last_contact_c, twin.resting()) {
            let browning = ThermalDeath {
                threshold_c: self.config.browning_c,
                ..self.config.pathogen
            };
            self.browning_s[twin.state().flips % 2] += browning.seconds_above_threshold(c0, contact_c, dt);
        }
        self.last_contact_c = Some(contact_c);
        let least = self
            .lethality
            .ledgers
            .iter()
            .min_by(|a, b| a.log_reduction.total_cmp(&b.log_reduction))
            .copied()
            .unwrap_or_default();
        let target = self.config.target_c;
        if self.target_reached_at_s.is_none() && cold.0 >= target {
            self.target_reached_at_s = Some(outputs.time_s);
        }
        if self.safe_at_s.is_none()
            && self.target_reached_at_s.is_some()
            && least.log_reduction >= self.config.lethality_target_log
        {
            self.safe_at_s = Some(outputs.time_s);
        }
        let span = target - self.initial_c;
        let percent = if span > 0.0 {
            (100.0 * (cold.0 - self.initial_c) / span).clamp(0.0, 100.0)
        } else {
            100.0
        };
        let water = twin.water_balance();
        let (supplied, absorbed) = twin.energy_since_placement();
        Some(DonenessNow {
            time_s: outputs.time_s,
            cold_spot_c: cold.0,
            cold_spot_r_m: cold.1[0],
            cold_spot_z_m: cold.1[1],
            core_c: outputs.core_c,
            surface_min_c: twin
                .product_temperatures()
                .map(|(c, _)| c)
                .fold(f64::INFINITY, f64::min),
            target_c: target,
            percent_to_target: percent,
            log_reduction: least.log_reduction,
            lethality_target_log: self.config.lethality_target_log,
            seconds_above_threshold_s: least.seconds_above_threshold_s,
            target_reached_at_s: self.target_reached_at_s,
            safe_at_s: self.safe_at_s,
            browning_first_side_s: self.browning_s[0],
            browning_second_side_s: self.browning_s[1],
            flips: twin.state().flips,
            water_retained_pct: if self.initial_water_kg > 0.0 {
                100.0 * water.remaining_kg / self.initial_water_kg
            } else {
                100.0
            },
            energy_supplied_j: supplied,
            energy_absorbed_j: absorbed,
            resting: twin.resting(),
        })
    }

    /// The lethality integrated so far, for a look-ahead to go on with.
    fn lethality(&self) -> ahead::Lethality {
        self.lethality.clone()
    }
}

impl DonenessState {
    /// The state of a placed product from doneness now and the latest forecast.
    pub fn of(now: &DonenessNow, forecast: Option<&Forecast>) -> DonenessState {
        if now.resting {
            DonenessState::Resting
        } else if now.safe_at_s.is_some() {
            DonenessState::Safe
        } else if now.target_reached_at_s.is_some() {
            DonenessState::TargetReached
        } else if now.time_s <= 0.0 {
            DonenessState::Placed
        } else if forecast.is_some_and(|f| f.cold_spot.at_s.is_some()) {
            DonenessState::Predicting
        } else {
            DonenessState::Heating
        }
    }
}
