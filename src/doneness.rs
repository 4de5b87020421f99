//! Doneness from the whole temperature field (issue #7, first pieces): the product's coldest point
//! now, the percent of the way to the target temperature, and the food-safety log reduction of the
//! least-treated point — each product node integrates its own lethality ([`crate::lethality`]) and
//! the smallest is reported, so the answer does not depend on where the cold spot happens to be.

use serde::Serialize;

use crate::lethality::{LethalityLedger, ThermalDeath};
use crate::twin::Twin;

/// USDA FSIS safe minimum internal temperature for ground beef (°C): 160 °F.
pub const GROUND_BEEF_TARGET_C: f64 = 71.1;

/// What doneness is now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DonenessNow {
    /// Time since placement (s).
    pub time_s: f64,
    /// The coldest product point: its temperature (°C) and current position (m).
    pub cold_spot_c: f64,
    pub cold_spot_r_m: f64,
    pub cold_spot_z_m: f64,
    pub target_c: f64,
    /// How far the cold spot has come from the initial temperature to the target (%, 0–100).
    pub percent_to_target: f64,
    /// log₁₀ reduction at the least-treated point.
    pub log_reduction: f64,
    /// That point's seconds above the pathogen's lethal threshold (s).
    pub seconds_above_threshold_s: f64,
}

/// Follows one twin's cook and accumulates the lethality of every product node.
#[derive(Debug, Clone)]
pub struct DonenessTracker {
    pathogen: ThermalDeath,
    target_c: f64,
    initial_c: f64,
    ledgers: Vec<LethalityLedger>,
    last_time_s: Option<f64>,
}

impl DonenessTracker {
    pub fn new(pathogen: ThermalDeath, target_c: f64, initial_c: f64) -> DonenessTracker {
        DonenessTracker {
            pathogen,
            target_c,
            initial_c,
            ledgers: Vec::new(),
            last_time_s: None,
        }
    }

    /// Adds the twin's state since the last update (temperatures linear in time in between) and
    /// returns doneness now; `None` before the product is placed.
    pub fn update(&mut self, twin: &Twin) -> Option<DonenessNow> {
        let outputs = twin.outputs();
        if !outputs.placed {
            return None;
        }
        let dt = self.last_time_s.map_or(0.0, |t| (outputs.time_s - t).max(0.0));
        self.last_time_s = Some(outputs.time_s);
        let mut cold = (f64::INFINITY, [0.0, 0.0]);
        for (k, (t_c, position)) in twin.product_temperatures().enumerate() {
            if k == self.ledgers.len() {
                self.ledgers.push(LethalityLedger::default());
            }
            self.ledgers[k].advance(&self.pathogen, t_c, dt);
            if t_c < cold.0 {
                cold = (t_c, position);
            }
        }
        let least = self
            .ledgers
            .iter()
            .min_by(|a, b| a.log_reduction.total_cmp(&b.log_reduction))
            .copied()
            .unwrap_or_default();
        let span = self.target_c - self.initial_c;
        let percent = if span > 0.0 {
            (100.0 * (cold.0 - self.initial_c) / span).clamp(0.0, 100.0)
        } else {
            100.0
        };
        Some(DonenessNow {
            time_s: outputs.time_s,
            cold_spot_c: cold.0,
            cold_spot_r_m: cold.1[0],
            cold_spot_z_m: cold.1[1],
            target_c: self.target_c,
            percent_to_target: percent,
            log_reduction: least.log_reduction,
            seconds_above_threshold_s: least.seconds_above_threshold_s,
        })
    }
}
