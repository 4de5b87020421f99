//! The estimator of one hob's cook in the driver (issue #24): the hob's pan and power paired by
//! their source time from switch-on, held until a `placed` event names a scene that asks for
//! estimation, then fed to its [`Estimator`]; its estimate rides on every twin step after.
//!
//! A pan sample and a power sample pair when the power arrives within [`PAIRING_S`] of the latest
//! pan reading (a hob sends both at each instant; the power is what it drew since the last one).

use crate::estimation::{Estimator, EstimatorConfig};
use crate::live::payload::{EstimatedParameter, EstimatedProduct};
use crate::scene::Scene;
use crate::twin::Twin;

/// A power sample pairs with a pan reading at most this much older (s).
pub const PAIRING_S: f64 = 5.0;

/// At most this many paired samples are held before a placement (about 5.5 h at 1 Hz); a longer
/// preheat gets no estimate for its cook, and says so.
pub const MAX_PREHEAT_SAMPLES: usize = 20_000;

/// Where a cook's estimation stands.
enum Stage {
    /// Holding the preheat's samples until the placement names a scene.
    Preheat(Vec<(f64, f64, f64)>),
    Running(Box<Running>),
    /// Not for this cook: the scene does not ask for it (`None`), or why it stopped.
    Off(Option<String>),
}

struct Running {
    estimator: Estimator,
    /// The scene's doneness target (°C), horizon (s) and cold-spot skin (m).
    target_c: f64,
    horizon_s: f64,
    skin_m: f64,
    /// The latest forecast and the fit it was made after.
    forecast: Option<(usize, f64, crate::estimation::Arrivals)>,
}

/// One cook's estimation in the driver.
pub(super) struct EstimationTrack {
    stage: Stage,
    /// The latest pan reading (°C, source time s).
    pan: Option<(f64, f64)>,
}

impl Default for EstimationTrack {
    fn default() -> Self {
        EstimationTrack {
            stage: Stage::Preheat(Vec::new()),
            pan: None,
        }
    }
}

impl EstimationTrack {
    /// What the status says: `None` where the scene does not ask for estimation.
    pub(super) fn status(&self) -> Option<String> {
        match &self.stage {
            Stage::Preheat(_) => None,
            Stage::Running(r) if r.estimator.resting() => Some(format!(
                "resting ({} fits; the fit ended with the removal)",
                r.estimator.stats().fits
            )),
            Stage::Running(r) => Some(format!("running ({} fits)", r.estimator.stats().fits)),
            Stage::Off(reason) => reason.as_ref().map(|r| format!("stopped: {r}")),
        }
    }

    pub(super) fn pan(&mut self, temperature_c: f64, source_time_s: f64) {
        self.pan = Some((temperature_c, source_time_s));
    }

    /// A power sample: paired with the latest pan reading, held or given to the estimator.
    pub(super) fn power(&mut self, power_w: f64, source_time_s: f64) {
        let Some((pan_c, pan_s)) = self.pan else { return };
        if !(0.0..=PAIRING_S).contains(&(source_time_s - pan_s)) {
            return; // the pan reading is missing: the sample is too
        }
        match &mut self.stage {
            Stage::Preheat(held) if held.len() >= MAX_PREHEAT_SAMPLES => {
                self.stage = Stage::Off(Some(format!(
                    "the preheat was longer than {MAX_PREHEAT_SAMPLES} samples"
                )));
            }
            Stage::Preheat(held) => held.push((source_time_s, pan_c, power_w)),
            Stage::Running(r) => {
                if let Err(e) = r.estimator.add_sample(source_time_s, pan_c, power_w) {
                    self.stop(format!("{e}"));
                }
            }
            Stage::Off(_) => {}
        }
    }

    pub(super) fn probe(&mut self, temperature_c: f64, depth_m: f64) {
        if let Stage::Running(r) = &mut self.stage {
            r.estimator.add_probe(temperature_c, depth_m);
        }
    }

    pub(super) fn top_surface(&mut self, temperature_c: f64) {
        if let Stage::Running(r) = &mut self.stage {
            r.estimator.add_top_surface(temperature_c);
        }
    }

    /// The product is placed and `scene` named: the estimator starts from the held preheat if the
    /// scene asks for it.
    pub(super) fn place(&mut self, scene: &Scene) {
        let held = match std::mem::replace(&mut self.stage, Stage::Off(None)) {
            Stage::Preheat(held) => held,
            other => {
                self.stage = other;
                return;
            }
        };
        if !scene.estimation.as_ref().is_some_and(|e| e.enabled) {
            return;
        }
        if held.is_empty() {
            self.stop("no pan thermocouple and power samples before the placement: the estimator needs both".into());
            return;
        }
        let started = Estimator::new(scene, EstimatorConfig::for_scene(scene)).and_then(|mut estimator| {
            for &(t, pan_c, power_w) in &held {
                estimator.add_sample(t, pan_c, power_w)?;
            }
            estimator.place()?;
            Ok(estimator)
        });
        match started {
            Ok(estimator) => {
                self.stage = Stage::Running(Box::new(Running {
                    estimator,
                    target_c: scene.doneness.target_c,
                    horizon_s: scene.doneness.horizon_s,
                    skin_m: scene.doneness.cold_spot_skin_m,
                    forecast: None,
                }))
            }
            Err(e) => self.stop(format!("{e}")),
        }
    }

    /// The product is turned over: the estimator's members turn with it.
    pub(super) fn flip(&mut self) {
        if let Stage::Running(r) = &mut self.stage {
            if let Err(e) = r.estimator.flip() {
                self.stop(format!("turning its members over failed: {e}"));
            }
        }
    }

    /// The product comes off the pan: the members rest with it, and the forecast made for it on the
    /// pan is dropped.
    pub(super) fn remove(&mut self) {
        if let Stage::Running(r) = &mut self.stage {
            r.forecast = None;
            if let Err(e) = r.estimator.remove() {
                self.stop(format!("resting its members failed: {e}"));
            }
        }
    }

    /// The estimation of this cook fails (`reason`, logged); no estimate is published after.
    pub(super) fn stop(&mut self, reason: String) {
        tracing::warn!(%reason, "estimation stopped");
        self.stage = Stage::Off(Some(reason));
    }

    /// The estimate after a step of `twin` (its nominal core and cold spot correct the members'),
    /// with a forecast re-made after every fit.
    pub(super) fn estimate(&mut self, twin: &Twin, twin_cold_spot_c: f64) -> Option<EstimatedProduct> {
        let Stage::Running(r) = &mut self.stage else {
            return None;
        };
        let e = r.estimator.estimate(Some(twin.outputs().core_c))?;
        let cold = r.estimator.cold_spot(r.skin_m, Some(twin_cold_spot_c))?;
        // On the pan, a forecast after every fit; resting, none (it was made for the pan).
        let fitted_anew = r.forecast.as_ref().is_none_or(|(fits, _, _)| *fits != e.fits);
        if e.fits > 0 && fitted_anew && !r.estimator.resting() {
            match r.estimator.forecast(r.target_c, r.horizon_s, r.skin_m) {
                Ok(Some(arrivals)) => r.forecast = Some((e.fits, e.time_s, arrivals)),
                Ok(None) => {}
                Err(err) => {
                    self.stop(format!("its forecast failed: {err}"));
                    return None;
                }
            }
        }
        let stats = r.estimator.stats();
        let taken = r.estimator.readings_taken();
        let (made_at, arrivals) = match &r.forecast {
            Some((_, at, a)) => (Some(*at), Some(*a)),
            None => (None, None),
        };
        let core = arrivals.and_then(|a| a.core_s);
        let cold_at = arrivals.and_then(|a| a.cold_spot_s);
        Some(EstimatedProduct {
            time_s: e.time_s,
            fits: e.fits,
            core_c: e.core_c,
            core_low_c: e.core_low_c,
            core_high_c: e.core_high_c,
            cold_spot_c: cold[0],
            cold_spot_low_c: cold[1],
            cold_spot_high_c: cold[2],
            forecast_made_at_s: made_at,
            core_target_at_s: core.map(|t| t[0]),
            core_target_earliest_s: core.map(|t| t[1]),
            core_target_latest_s: core.map(|t| t[2]),
            cold_spot_target_at_s: cold_at.map(|t| t[0]),
            cold_spot_target_earliest_s: cold_at.map(|t| t[1]),
            cold_spot_target_latest_s: cold_at.map(|t| t[2]),
            parameters: e
                .parameters
                .iter()
                .map(|p| EstimatedParameter {
                    name: p.name.to_string(),
                    mean: p.mean,
                    std: p.std,
                })
                .collect(),
            error_inflation: e.error_inflation,
            refused_pan_samples: stats.refused_pan_samples,
            stuck_pan_samples: stats.stuck_pan_samples,
            refused_probe_readings: stats.refused_probe_readings,
            refused_top_readings: stats.refused_top_readings,
            probe_readings: taken.0,
            top_readings: taken.1,
        })
    }
}
