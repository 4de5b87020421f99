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

/// A look-ahead of the model: when the core (and the cold spot) will reach the target if the pan
/// stays where it is now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Forecast {
    /// Time since placement at which the forecast was made (s).
    pub made_at_s: f64,
    /// Time since placement at which the core reaches the target (s); `None`: not within the
    /// horizon at the present plan.
    pub core_at_s: Option<f64>,
    /// The same for the cold spot.
    pub cold_spot_at_s: Option<f64>,
    /// How far ahead it looked (s).
    pub horizon_s: f64,
}

/// How a forecast looks ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForecastSettings {
    pub target_c: f64,
    /// Look this far ahead (s); default 30 min.
    pub horizon_s: f64,
    /// Steps of the look-ahead (s): crossings are interpolated linearly within one.
    pub step_s: f64,
}

impl Default for ForecastSettings {
    fn default() -> Self {
        ForecastSettings {
            target_c: GROUND_BEEF_TARGET_C,
            horizon_s: 1800.0,
            step_s: 5.0,
        }
    }
}

/// Forks `twin` and runs the fork ahead with `inputs` held (for a measured-pan twin, the pan
/// temperature it has now), until both the core and the cold spot reach the target or the horizon
/// ends. The twin itself is untouched.
pub fn forecast(
    twin: &Twin,
    inputs: &crate::twin::Inputs,
    settings: ForecastSettings,
) -> Result<Forecast, crate::twin::TwinError> {
    let mut fork = twin.fork();
    let start = fork.outputs();
    let cold = |t: &Twin| t.product_temperatures().map(|(c, _)| c).fold(f64::INFINITY, f64::min);
    let target = settings.target_c;
    let crossing = |t0: f64, v0: f64, t1: f64, v1: f64| {
        if v1 > v0 {
            t0 + (t1 - t0) * ((target - v0) / (v1 - v0)).clamp(0.0, 1.0)
        } else {
            t1
        }
    };
    let (mut core_at, mut cold_at) = (None, None);
    if start.core_c >= target {
        core_at = Some(start.time_s);
    }
    let mut last = (start.time_s, start.core_c, cold(&fork));
    if last.2 >= target {
        cold_at = Some(start.time_s);
    }
    let end = start.time_s + settings.horizon_s;
    while (core_at.is_none() || cold_at.is_none()) && last.0 < end - 1e-9 {
        let dt = settings.step_s.min(end - last.0);
        let o = fork.step(dt, inputs)?;
        let now = (o.time_s, o.core_c, cold(&fork));
        if core_at.is_none() && now.1 >= target {
            core_at = Some(crossing(last.0, last.1, now.0, now.1));
        }
        if cold_at.is_none() && now.2 >= target {
            cold_at = Some(crossing(last.0, last.2, now.0, now.2));
        }
        last = now;
    }
    Ok(Forecast {
        made_at_s: start.time_s,
        core_at_s: core_at,
        cold_spot_at_s: cold_at,
        horizon_s: settings.horizon_s,
    })
}
