//! The `[estimation]` section: whether the twin estimates the product actually in the pan, and
//! the prior it starts from — the spread of real products around the scene's nominal one
//! (issue #24). The emulator draws its product from the same prior (`emulate --vary SEED`), so
//! the estimator is tested on products it was not told about.
//!
//! Every range is uniform: the scene states what is plausible, not how likely. The ranges of the
//! shipped scenes and their sources are in docs/model.md ("the product in the pan").

use serde::{Deserialize, Serialize};

use crate::numerics::random::Xorshift;

/// `[estimation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimationConfig {
    /// The twin estimates the product from the hob's signals (off unless the scene asks).
    #[serde(default)]
    pub enabled: bool,
    pub prior: ProductPrior,
    /// The estimator's model of its own observation error, where measured for the scene
    /// (`bench estimation` reports it); the estimator's defaults otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observation_error: Option<ObservationError>,
}

/// The error of the estimator's observation model relative to the heat the food drew: ε of
/// `ε y`, a share of its variance independent between observations and the rest correlated as
/// e^(−Δt/τ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationError {
    /// ε, RMS relative error (–).
    pub fraction: f64,
    /// Share of ε² independent from one observation to the next (–).
    pub white_share: f64,
    /// τ of the rest (s).
    pub correlation_s: f64,
}

/// The ranges of the products a scene stands for, each `[min, max]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProductPrior {
    /// Uniform initial temperature T₀ (°C): from the fridge to the kitchen.
    pub initial_temperature_c: [f64; 2],
    /// Height of the product H (m); the core thermocouple keeps its fraction of the height.
    pub height_m: [f64; 2],
    /// Factor on the contact conductance H_c of Eq. 24 (–): how well the product is pressed on.
    pub contact_factor: [f64; 2],
    /// Initial water volume fraction φ_w,0 of Eq. 1 (–).
    pub water_volume_fraction: [f64; 2],
    /// Factor on the pan's loss to the hob glass, `air.pan_bottom_h_w_m2k` (–).
    pub pan_loss_factor: [f64; 2],
}

/// One product: a point of the prior.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProductDraw {
    pub initial_temperature_c: f64,
    pub height_m: f64,
    pub contact_factor: f64,
    pub water_volume_fraction: f64,
    pub pan_loss_factor: f64,
}

/// Turns estimation on in every scene of `scenes` with an `[estimation]` section (`serve` and
/// `simulate --replay` with `--estimate`); returns their names, or says why none could.
pub fn enable_estimation(scenes: &mut std::collections::BTreeMap<String, super::Scene>) -> Result<Vec<String>, String> {
    let mut enabled = Vec::new();
    for (name, scene) in scenes.iter_mut() {
        if let Some(e) = scene.estimation.as_mut() {
            e.enabled = true;
            enabled.push(name.clone());
        }
    }
    if enabled.is_empty() {
        return Err(format!(
            "no scene has an [estimation] section to estimate with (scenes: {})",
            scenes.keys().cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(enabled)
}

impl ProductPrior {
    /// The parameters' names (with their units), in the order of [`ProductDraw::to_array`].
    pub const NAMES: [&'static str; 5] = [
        "initial_temperature_c",
        "height_m",
        "contact_factor",
        "water_volume_fraction",
        "pan_loss_factor",
    ];

    /// The ranges in the order of [`ProductPrior::NAMES`].
    pub fn ranges(&self) -> [[f64; 2]; 5] {
        [
            self.initial_temperature_c,
            self.height_m,
            self.contact_factor,
            self.water_volume_fraction,
            self.pan_loss_factor,
        ]
    }

    /// The prior of these ranges, in the order of [`ProductPrior::NAMES`].
    pub fn from_ranges(r: [[f64; 2]; 5]) -> ProductPrior {
        ProductPrior {
            initial_temperature_c: r[0],
            height_m: r[1],
            contact_factor: r[2],
            water_volume_fraction: r[3],
            pan_loss_factor: r[4],
        }
    }

    /// A product drawn uniformly from the ranges with `seed`: the same seed, the same product.
    pub fn draw(&self, seed: u64) -> ProductDraw {
        let mut random = Xorshift::scrambled(seed);
        ProductDraw::from_array(self.ranges().map(|[lo, hi]| lo + (hi - lo) * random.uniform()))
    }

    /// What is wrong with the ranges, as (key under `estimation.prior`, reason).
    /// (The observation error is checked by [`ObservationError::problems`].)
    pub fn problems(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let limits: [(f64, f64); 5] = [(0.0, 60.0), (1e-3, 0.1), (0.1, 10.0), (0.01, 0.999), (0.0, 10.0)];
        for ((name, [lo, hi]), (min, max)) in Self::NAMES.iter().zip(self.ranges()).zip(limits) {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                out.push((
                    name.to_string(),
                    format!("needs finite [min, max] with min ≤ max (got [{lo}, {hi}])"),
                ));
            } else if lo < min || hi > max {
                out.push((
                    name.to_string(),
                    format!("must lie within [{min}, {max}] (got [{lo}, {hi}])"),
                ));
            }
        }
        out
    }
}

impl ObservationError {
    /// What is wrong, as (key under `estimation.observation_error`, reason).
    pub fn problems(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if !(self.fraction.is_finite() && self.fraction > 0.0 && self.fraction < 1.0) {
            out.push(("fraction".into(), format!("must lie in (0, 1) (got {})", self.fraction)));
        }
        if !(0.0..=1.0).contains(&self.white_share) {
            out.push((
                "white_share".into(),
                format!("must lie in [0, 1] (got {})", self.white_share),
            ));
        }
        if !(self.correlation_s.is_finite() && self.correlation_s > 0.0) {
            out.push((
                "correlation_s".into(),
                format!("must be > 0 s (got {})", self.correlation_s),
            ));
        }
        out
    }
}

impl ProductDraw {
    pub fn to_array(self) -> [f64; 5] {
        [
            self.initial_temperature_c,
            self.height_m,
            self.contact_factor,
            self.water_volume_fraction,
            self.pan_loss_factor,
        ]
    }

    pub fn from_array(v: [f64; 5]) -> ProductDraw {
        ProductDraw {
            initial_temperature_c: v[0],
            height_m: v[1],
            contact_factor: v[2],
            water_volume_fraction: v[3],
            pan_loss_factor: v[4],
        }
    }

    /// The nominal product of `scene` (factors 1).
    pub fn nominal(scene: &super::Scene) -> ProductDraw {
        ProductDraw {
            initial_temperature_c: scene.product.initial_temperature_c,
            height_m: scene.product.height_m,
            contact_factor: 1.0,
            water_volume_fraction: scene.product.water_volume_fraction,
            pan_loss_factor: 1.0,
        }
    }

    /// `scene` with this product in it: its initial temperature, height (the probes at the same
    /// fractions of it), water and pan losses. The contact factor is not a scene value: the twin
    /// applies it (`Twin::set_contact_conductance_factor`). The result is one product, so it has
    /// no prior of its own.
    pub fn apply(&self, scene: &super::Scene) -> super::Scene {
        let mut s = scene.clone();
        s.estimation = None;
        let scale = self.height_m / scene.product.height_m;
        s.product.initial_temperature_c = self.initial_temperature_c;
        s.product.height_m = self.height_m;
        s.product.water_volume_fraction = self.water_volume_fraction;
        s.probes.core_height_m = scene.probes.core_height_m.map(|z| z * scale);
        s.probes.near_contact_height_m = scene.probes.near_contact_height_m * scale;
        s.air.pan_bottom_h_w_m2k = scene.air.pan_bottom_h_w_m2k.map(|h| h * self.pan_loss_factor);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prior() -> ProductPrior {
        ProductPrior {
            initial_temperature_c: [4.0, 25.0],
            height_m: [0.016, 0.024],
            contact_factor: [0.7, 1.3],
            water_volume_fraction: [0.71, 0.84],
            pan_loss_factor: [0.8, 1.2],
        }
    }

    #[test]
    fn draws_repeat_with_their_seed_and_stay_in_the_ranges() {
        let p = prior();
        assert_eq!(p.draw(7), p.draw(7));
        assert_ne!(p.draw(7), p.draw(8));
        let mut low = [f64::INFINITY; 5];
        let mut high = [f64::NEG_INFINITY; 5];
        for seed in 0..400 {
            for (k, v) in p.draw(seed).to_array().into_iter().enumerate() {
                let [lo, hi] = p.ranges()[k];
                assert!(
                    (lo..=hi).contains(&v),
                    "{}: {v} outside [{lo}, {hi}]",
                    ProductPrior::NAMES[k]
                );
                low[k] = low[k].min(v);
                high[k] = high[k].max(v);
            }
        }
        // Uniform over the range: 400 draws reach within 2 % of both ends.
        for k in 0..5 {
            let [lo, hi] = p.ranges()[k];
            assert!(
                low[k] < lo + 0.02 * (hi - lo) && high[k] > hi - 0.02 * (hi - lo),
                "{k}: {} … {}",
                low[k],
                high[k]
            );
        }
    }

    #[test]
    fn reversed_or_unphysical_ranges_are_named() {
        let mut p = prior();
        p.height_m = [0.024, 0.016];
        p.water_volume_fraction = [0.5, 1.5];
        let problems = p.problems();
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert_eq!(problems[0].0, "height_m");
        assert_eq!(problems[1].0, "water_volume_fraction");
    }
}
