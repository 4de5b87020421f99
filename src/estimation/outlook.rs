//! What the estimator says (issue #24): the parameters, the core and the cold spot now with
//! their 90 % intervals, and when they reach a target, each spread by the secant members'
//! linearisation over the posterior.

use serde::Serialize;

use super::{members, Estimate, Estimator, ParameterEstimate, PARAMETERS, Z90};
use crate::scene::ProductPrior;
use crate::twin::column::ColumnTwin;
use crate::twin::TwinError;

/// When the members' core and cold spot reach a target (s since placement): mean and the 90 %
/// interval, `None` where a member does not get there within the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Arrivals {
    pub core_s: Option<[f64; 3]>,
    pub cold_spot_s: Option<[f64; 3]>,
}

impl Estimator {
    /// The parameters now.
    pub fn parameters(&self) -> Vec<ParameterEstimate> {
        let draw = self.draw(&self.z).to_array();
        (0..PARAMETERS)
            .map(|k| ParameterEstimate {
                name: ProductPrior::NAMES[k],
                mean: draw[k],
                std: self.sigma[k] * self.covariance[k][k].max(0.0).sqrt(),
            })
            .collect()
    }

    /// Linearised variance of a member quantity from its values at θ̂ and the secants.
    pub(super) fn variance(&self, at: f64, secants: &[f64]) -> f64 {
        let steps = self.secant_steps(&self.z);
        let g: Vec<f64> = secants.iter().zip(steps).map(|(v, d)| (v - at) / d).collect();
        let mut var = 0.0;
        for i in 0..g.len() {
            for j in 0..g.len() {
                var += g[i] * self.covariance[i][j] * g[j];
            }
        }
        var.max(0.0)
    }

    /// The estimate now, after placement; `twin_core_c` (°C), the 2D twin's nominal core, corrects
    /// the column's to the 2D product's (by the nominal column's difference to it).
    pub fn estimate(&self, twin_core_c: Option<f64>) -> Option<Estimate> {
        let p = self.placed.as_ref()?;
        let cores: Vec<f64> = p.members.iter().map(|m| m.core_c()).collect();
        let correction = twin_core_c.map_or(0.0, |c| c - p.nominal_column.core_c());
        let sd = (self.variance(cores[0], &cores[1..]) + self.config.column_error_k.powi(2)).sqrt();
        let core = cores[0] + correction;
        Some(Estimate {
            time_s: p.members[0].time_since_placement_s(),
            parameters: self.parameters(),
            core_c: core,
            core_low_c: core - Z90 * sd,
            core_high_c: core + Z90 * sd,
            fits: self.stats.fits,
            error_inflation: self.inflation,
        })
    }

    /// `f(member, its product's height m)` over θ̂'s member and the secants', after placement.
    pub(super) fn over_members<T>(&self, mut f: impl FnMut(&ColumnTwin, f64) -> T) -> Option<Vec<T>> {
        let p = self.placed.as_ref()?;
        let points = self.member_points(&self.z);
        Some(
            p.members
                .iter()
                .zip(&points)
                .map(|(m, z)| f(m, self.draw(z).height_m))
                .collect(),
        )
    }

    /// The cold spot now (°C): mean and 90 % interval of the members' coldest point at least
    /// `skin_m` (m) inside the product, corrected by `twin_cold_spot_c` (°C), the 2D twin's
    /// nominal one, as [`Estimator::estimate`] corrects the core.
    pub fn cold_spot(&self, skin_m: f64, twin_cold_spot_c: Option<f64>) -> Option<[f64; 3]> {
        let p = self.placed.as_ref()?;
        let cold = self.over_members(|m, height_m| members::cold_spot_c(m, height_m, skin_m))?;
        let nominal = members::cold_spot_c(&p.nominal_column, self.scene.product.height_m, skin_m);
        let correction = twin_cold_spot_c.map_or(0.0, |c| c - nominal);
        let sd = (self.variance(cold[0], &cold[1..]) + self.config.column_error_k.powi(2)).sqrt();
        let mean = cold[0] + correction;
        Some([mean, mean - Z90 * sd, mean + Z90 * sd])
    }

    /// When the core and the cold spot (at least `skin_m` inside) reach `target_c` (°C), the
    /// members run ahead at most `horizon_s` (s) with the pan held at its latest sample.
    pub fn forecast(&self, target_c: f64, horizon_s: f64, skin_m: f64) -> Result<Option<Arrivals>, TwinError> {
        let Some(times) = self.over_members(|m, height_m| {
            members::arrivals(m, target_c, self.latest_pan_c, horizon_s, 5.0, |c| {
                [c.core_c(), members::cold_spot_c(c, height_m, skin_m)]
            })
        }) else {
            return Ok(None);
        };
        let times = times.into_iter().collect::<Result<Vec<_>, _>>()?;
        let interval = |k: usize| -> Option<[f64; 3]> {
            let t: Option<Vec<f64>> = times.iter().map(|t| t[k]).collect();
            let t = t?;
            let sd = self.variance(t[0], &t[1..]).sqrt();
            Some([t[0], t[0] - Z90 * sd, t[0] + Z90 * sd])
        };
        Ok(Some(Arrivals {
            core_s: interval(0),
            cold_spot_s: interval(1),
        }))
    }

    /// When the core reaches `target_c` (°C; time since placement, s): mean and 90 % interval,
    /// the members run ahead `horizon_s` with the pan held; `None` where a member does not get
    /// there.
    pub fn forecast_core(&self, target_c: f64, horizon_s: f64) -> Result<Option<[f64; 3]>, TwinError> {
        let Some(p) = self.placed.as_ref() else { return Ok(None) };
        let mut times = Vec::new();
        for m in &p.members {
            match members::time_to_core(m, target_c, self.latest_pan_c, horizon_s, 5.0)? {
                Some(t) => times.push(t),
                None => return Ok(None),
            }
        }
        let sd = self.variance(times[0], &times[1..]).sqrt();
        Ok(Some([times[0], times[0] - Z90 * sd, times[0] + Z90 * sd]))
    }

    /// The nominal product's forecast of the same (s since placement), for comparison.
    pub fn forecast_nominal(&self, target_c: f64, horizon_s: f64) -> Result<Option<f64>, TwinError> {
        let Some(p) = self.placed.as_ref() else { return Ok(None) };
        members::time_to_core(&p.nominal_column, target_c, self.latest_pan_c, horizon_s, 5.0)
    }
}
