//! A forecast's path (issue #22): the nominal look-ahead's core and cold spot after each of its
//! steps, kept with the plan it held. A forecast predicts what the twin does
//! while the plan holds, so while the twin is found on that path — the same plan (the held pan
//! within `forecast_path_pan_tolerance_k`, the same power and objective), the same side down, on
//! the pan, and its core and cold spot within `forecast_path_tolerance_k` of the
//! path at the same time — the forecast made from an earlier state still says what a new one
//! would, and it is published again, confirmed, at the cost of this check instead of a look-ahead.
//! Off the path a new one is made.
//!
//! Why the tolerance bounds the error: near an arrival the quantity rises at a slope s (K/s), so
//! a twin δ warmer than the path arrives about δ/s earlier (docs/model.md, "the forecast's path":
//! the slopes of the shipped cooks, the tolerance they ask for, and why the product's mean
//! temperature is not checked too).

use serde::Serialize;

use super::Forecast;
use crate::twin::{Inputs, Twin};

/// The twin found on a forecast's path: when, and how far off it was.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathCheck {
    /// When the twin was last found on the path (s since placement).
    pub at_s: f64,
    /// The twin's core and cold spot minus the path's there (K).
    pub core_deviation_k: f64,
    pub cold_spot_deviation_k: f64,
}

/// One point of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Time since placement (s).
    pub time_s: f64,
    /// The core and the cold spot (°C).
    pub core_c: f64,
    pub cold_spot_c: f64,
}

/// The nominal look-ahead of one forecast and the plan it held.
#[derive(Debug, Clone, PartialEq)]
pub struct ForecastPath {
    /// The inputs the look-ahead held.
    pub inputs: Inputs,
    /// The turns before it: a turn leaves the path.
    pub flips: usize,
    /// At the start and after each step, in increasing time.
    pub samples: Vec<PathSample>,
    /// The forecast over the whole look-ahead (its horizon and `forecast_path_span_s` beyond).
    pub forecast: Forecast,
}

impl ForecastPath {
    /// The path at `time_s`, linear between its samples; `None` outside its span.
    pub fn at(&self, time_s: f64) -> Option<PathSample> {
        let end = self.samples.partition_point(|s| s.time_s < time_s);
        let after = *self.samples.get(end)?;
        if after.time_s == time_s || end == 0 {
            return (after.time_s == time_s).then_some(after);
        }
        let before = self.samples[end - 1];
        let f = (time_s - before.time_s) / (after.time_s - before.time_s);
        let lerp = |a: f64, b: f64| a + f * (b - a);
        Some(PathSample {
            time_s,
            core_c: lerp(before.core_c, after.core_c),
            cold_spot_c: lerp(before.cold_spot_c, after.cold_spot_c),
        })
    }

    /// Whether `inputs` hold the plan the path was run on: the same inputs present, the pan within
    /// `pan_tolerance_k`, the power within 1 % (or 1 W), the objective unchanged.
    pub fn same_plan(&self, inputs: &Inputs, pan_tolerance_k: f64) -> bool {
        let near = |a: Option<f64>, b: Option<f64>, tolerance: &dyn Fn(f64, f64) -> f64| match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => (a - b).abs() <= tolerance(a, b),
            _ => false,
        };
        let held = &self.inputs;
        near(held.pan_temperature_k, inputs.pan_temperature_k, &|_, _| {
            pan_tolerance_k
        }) && near(held.power_w, inputs.power_w, &|a, b| {
            (0.01 * a.abs().max(b.abs())).max(1.0)
        }) && held.setpoint_k == inputs.setpoint_k
    }

    /// The twin on the path now, within `tolerance_k` at the core and the cold spot (`cold_spot_c`,
    /// the tracker's), under the same plan (`same_plan`), on the pan and turned as often as when the path was run;
    /// `None` when it is off the path or past its end.
    pub fn check(
        &self,
        twin: &Twin,
        cold_spot_c: f64,
        inputs: &Inputs,
        tolerance_k: f64,
        pan_tolerance_k: f64,
    ) -> Option<PathCheck> {
        let state = twin.state();
        if state.removed_at_s.is_some() || state.flips != self.flips || !self.same_plan(inputs, pan_tolerance_k) {
            return None;
        }
        let outputs = twin.outputs();
        let on = self.at(outputs.time_s)?;
        let check = PathCheck {
            at_s: outputs.time_s,
            core_deviation_k: outputs.core_c - on.core_c,
            cold_spot_deviation_k: cold_spot_c - on.cold_spot_c,
        };
        (check.core_deviation_k.abs() <= tolerance_k && check.cold_spot_deviation_k.abs() <= tolerance_k)
            .then_some(check)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> ForecastPath {
        ForecastPath {
            inputs: Inputs {
                pan_temperature_k: Some(410.0),
                ..Default::default()
            },
            flips: 0,
            samples: [(100.0, 30.0, 20.0), (110.0, 32.0, 21.0), (120.0, 33.0, 23.0)]
                .map(|(time_s, core_c, cold_spot_c)| PathSample {
                    time_s,
                    core_c,
                    cold_spot_c,
                })
                .to_vec(),
            forecast: Forecast {
                made_at_s: 100.0,
                horizon_s: 1800.0,
                core: Default::default(),
                cold_spot: Default::default(),
                safe: Default::default(),
                rest_now: None,
                remove_at_s: None,
                newton_iterations: 0,
                engine: crate::scene::ForecastEngine::Fork,
                check: None,
                confirmed: None,
            },
        }
    }

    #[test]
    fn the_path_is_linear_between_its_samples_and_absent_outside_them() {
        let p = path();
        let core_cold = |s: Option<PathSample>| s.map(|s| (s.core_c, s.cold_spot_c));
        assert_eq!(core_cold(p.at(100.0)), Some((30.0, 20.0)));
        assert_eq!(core_cold(p.at(120.0)), Some((33.0, 23.0)));
        let half = p.at(105.0).unwrap();
        assert!((half.core_c - 31.0).abs() < 1e-12 && (half.cold_spot_c - 20.5).abs() < 1e-12);
        assert_eq!(half.time_s, 105.0);
        assert_eq!(p.at(99.0), None);
        assert_eq!(p.at(120.5), None);
    }

    #[test]
    fn the_plan_holds_within_the_pan_tolerance_and_not_with_other_inputs() {
        let p = path();
        let pan = |k: f64| Inputs {
            pan_temperature_k: Some(k),
            ..Default::default()
        };
        assert!(p.same_plan(&pan(410.4), 0.5));
        assert!(!p.same_plan(&pan(410.6), 0.5));
        assert!(!p.same_plan(&Inputs::default(), 0.5), "no pan reading is another plan");
        let with_objective = Inputs {
            setpoint_k: Some(420.0),
            ..pan(410.0)
        };
        assert!(!p.same_plan(&with_objective, 0.5));
        let powered = ForecastPath {
            inputs: Inputs {
                power_w: Some(1000.0),
                ..Default::default()
            },
            ..path()
        };
        let power = |w: f64| Inputs {
            power_w: Some(w),
            ..Default::default()
        };
        assert!(powered.same_plan(&power(1009.0), 0.5) && !powered.same_plan(&power(1011.0), 0.5));
    }
}
