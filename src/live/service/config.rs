//! The service's configuration: defaults and builders.

use super::*;
use std::collections::BTreeMap;

pub use crate::live::driver::{InputChoice, LateForecasts};
use crate::scene::Scene;

impl Default for ServeConfig {
    /// Every hob, no scene loaded yet (`burger-f2` by default), real time in 1 s steps, at most
    /// 1000 hobs and 0.7 of the step period, each scene's own forecast interval.
    fn default() -> Self {
        ServeConfig {
            prefix: String::new(),
            hobs: "*".into(),
            scenes: BTreeMap::new(),
            default_scene: "burger-f2".into(),
            step_s: 1.0,
            speed: 1.0,
            stale_after_s: 5.0,
            idle_timeout_s: 600.0,
            max_hobs: 1000,
            admit_below_load: 0.7,
            input: InputChoice::Auto,
            forecast_interval_s: None,
            late_forecasts: LateForecasts::Later,
        }
    }
}

impl ServeConfig {
    /// Serving `scenes`, with `default_scene` for a `placed` event that names none.
    pub fn for_scenes(scenes: BTreeMap<String, Scene>, default_scene: &str) -> ServeConfig {
        ServeConfig {
            scenes,
            default_scene: default_scene.into(),
            ..ServeConfig::default()
        }
    }

    /// Serving one scene, the default of every `placed` event.
    pub fn for_scene(scene: Scene) -> ServeConfig {
        let name = scene.name.clone();
        ServeConfig::for_scenes(BTreeMap::from([(name.clone(), scene)]), &name)
    }

    pub fn prefix(self, prefix: impl Into<String>) -> Self {
        ServeConfig {
            prefix: prefix.into(),
            ..self
        }
    }

    pub fn hobs(self, hobs: impl Into<String>) -> Self {
        ServeConfig {
            hobs: hobs.into(),
            ..self
        }
    }

    pub fn step_s(self, step_s: f64) -> Self {
        ServeConfig { step_s, ..self }
    }

    pub fn speed(self, speed: f64) -> Self {
        ServeConfig { speed, ..self }
    }

    pub fn stale_after_s(self, stale_after_s: f64) -> Self {
        ServeConfig { stale_after_s, ..self }
    }

    pub fn idle_timeout_s(self, idle_timeout_s: f64) -> Self {
        ServeConfig { idle_timeout_s, ..self }
    }

    pub fn max_hobs(self, max_hobs: usize) -> Self {
        ServeConfig { max_hobs, ..self }
    }

    pub fn admit_below_load(self, admit_below_load: f64) -> Self {
        ServeConfig {
            admit_below_load,
            ..self
        }
    }

    /// Neither refuse nor shed a hob: for one hob, or where the capacity itself is measured.
    pub fn unlimited(self) -> Self {
        ServeConfig {
            max_hobs: usize::MAX,
            admit_below_load: f64::INFINITY,
            ..self
        }
    }

    pub fn input(self, input: InputChoice) -> Self {
        ServeConfig { input, ..self }
    }

    pub fn forecast_interval_s(self, forecast_interval_s: Option<f64>) -> Self {
        ServeConfig {
            forecast_interval_s,
            ..self
        }
    }

    pub fn late_forecasts(self, late_forecasts: LateForecasts) -> Self {
        ServeConfig { late_forecasts, ..self }
    }

    pub(super) fn key(&self, rest: &str) -> String {
        format!("{}{rest}", self.prefix)
    }
}
