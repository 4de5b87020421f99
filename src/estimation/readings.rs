//! What the estimator reads besides the pan (a food probe, a top-surface thermometer), and the
//! residuals of its observation models at a given product (`bench estimation` measures their
//! error with them).

use super::{fit, members, Estimator, Reading, Rows, PARAMETERS, PRODUCT_PARAMETERS};
use crate::scene::ProductDraw;
use crate::twin::TwinError;

impl Estimator {
    /// A food probe's reading (°C) `depth_m` (m) below the product's top, taken at the next
    /// observation; ignored before placement. A reading further than `probe_gate_sigmas` from the
    /// members' prediction there is refused and counted.
    pub fn add_probe(&mut self, temperature_c: f64, depth_m: f64) {
        if !(temperature_c.is_finite() && depth_m.is_finite() && depth_m >= 0.0) {
            return;
        }
        match self.gate(temperature_c, depth_m, self.config.probe_noise_k) {
            Some(true) => self.placed.as_mut().expect("placed").latest_probe = Some((temperature_c, depth_m)),
            Some(false) => self.stats.refused_probe_readings += 1,
            None => {}
        }
    }

    /// A top-surface infrared reading (°C, the top face's mean temperature), taken at the next
    /// observation; ignored before placement and off the pan. The column's top is the axis's, so
    /// the reading is first corrected by the nominal product's difference between the two (the
    /// reference 2D twin's top against the reference column's); a reading then further than
    /// `probe_gate_sigmas` from the members' prediction is refused and counted.
    pub fn add_top_surface(&mut self, temperature_c: f64) {
        let Some(p) = self.placed.as_ref().filter(|p| !p.resting) else {
            return;
        };
        if !temperature_c.is_finite() {
            return;
        }
        let axis_top_c = members::probe_c(&p.reference_column, self.scene.product.height_m, 0.0);
        let as_column_c = temperature_c - (self.reference.outputs().top_c - axis_top_c);
        match self.gate(as_column_c, 0.0, self.config.top_noise_k) {
            Some(true) => self.placed.as_mut().expect("placed").latest_top_c = Some(as_column_c),
            Some(false) => self.stats.refused_top_readings += 1,
            None => {}
        }
    }

    /// The readings' rows of the fit, from the members' predictions at them (`predicted[0]` at
    /// θ̂, `predicted[1 + k]` at the k-th secant of length `steps[k]`): a probe's weighted by its
    /// σ, the top thermometer's whitened with their correlated error ([`Self::top_covariance`]).
    /// `None` if that covariance is not positive definite.
    pub(super) fn reading_rows(&self, predicted: &[Vec<f64>], steps: &[f64; PRODUCT_PARAMETERS]) -> Option<Rows> {
        let readings = self.placed.as_ref().map_or(&[][..], |p| &p.probes[..]);
        let row = |j: usize| {
            let mut row = vec![0.0; PARAMETERS];
            for k in 0..PRODUCT_PARAMETERS {
                row[k] = (predicted[1 + k][j] - predicted[0][j]) / steps[k];
            }
            (readings[j].value_c - predicted[0][j], row)
        };
        let mut rows = Rows::default();
        let mut top = Rows::default();
        for (j, reading) in readings.iter().enumerate() {
            let (residual, jacobian) = row(j);
            if reading.top {
                top.push(residual, jacobian, 1.0);
            } else {
                rows.push(residual, jacobian, reading.sigma_k.powi(-2));
            }
        }
        let tops: Vec<&Reading> = readings.iter().filter(|r| r.top).collect();
        let (residual, jacobian) = fit::whiten(&top.residual, &top.jacobian, &self.top_covariance(&tops))?;
        for (r, row) in residual.into_iter().zip(jacobian) {
            rows.push(r, row, 1.0);
        }
        Some(rows)
    }

    /// Covariance of the top thermometer's readings (K²): σ_i σ_j ((1 − a) e^(−Δt/τ) + a δ_ij),
    /// with a = `top_error_white_share` and τ = `top_error_correlation_s`.
    fn top_covariance(&self, readings: &[&Reading]) -> Vec<Vec<f64>> {
        let white = self.config.top_error_white_share;
        let tau = self.config.top_error_correlation_s.max(1e-9);
        let step = self.config.member_step_s;
        readings
            .iter()
            .enumerate()
            .map(|(i, a)| {
                readings
                    .iter()
                    .enumerate()
                    .map(|(j, b)| {
                        let apart_s = step * a.at.steps.abs_diff(b.at.steps) as f64;
                        let rho = (1.0 - white) * (-apart_s / tau).exp() + if i == j { white } else { 0.0 };
                        a.sigma_k * b.sigma_k * rho
                    })
                    .collect()
            })
            .collect()
    }

    /// Member steps since placement (0 before it): when the members' state was last moved.
    pub fn member_steps(&self) -> usize {
        self.placed.as_ref().map_or(0, |p| p.grid_c.len())
    }

    /// The core (°C) of a column of the product `draw`, re-run from placement on the measured
    /// pan as the members are, after each of `steps` member steps (ascending): at the truth of an
    /// emulated cook and at the nominal product, the bench measures the column's structural error
    /// against the 2D product, which `column_error_k` stands for.
    pub fn column_core_c(&self, draw: &ProductDraw, steps: &[usize]) -> Result<Vec<f64>, TwinError> {
        let depth_m = draw.height_m - draw.apply(&self.scene).core_probe_height_m();
        let at: Vec<members::ProbeAt> = steps.iter().map(|&steps| members::ProbeAt { steps, depth_m }).collect();
        Ok(self.rerun(draw, &at)?.map_or_else(Vec::new, |run| run.probe_c))
    }

    /// A column of `draw` re-run from placement over the cook so far, read at `probes`, as the
    /// members are; `None` before placement.
    fn rerun(&self, draw: &ProductDraw, probes: &[members::ProbeAt]) -> Result<Option<members::Run>, TwinError> {
        let Some(p) = self.placed.as_ref() else {
            return Ok(None);
        };
        let every = (self.config.observe_every_s / self.config.member_step_s).round() as usize;
        let cook = members::CookHistory {
            first_pan_c: p.first_pan_c,
            grid_c: &p.grid_c,
            flips: &p.flips,
        };
        members::run(&self.scene, draw, cook, self.config.member_step_s, every, probes).map(Some)
    }

    /// The readings taken into the fit this cook: (probe, top surface).
    pub fn readings_taken(&self) -> (usize, usize) {
        let readings = self.placed.as_ref().map_or(&[][..], |p| &p.probes[..]);
        let top = readings.iter().filter(|r| r.top).count();
        (readings.len() - top, top)
    }

    /// Whether a reading (°C) `depth_m` below the top with noise σ `noise_k` (K) lies within
    /// `probe_gate_sigmas` of the members' prediction there; `None` before placement.
    fn gate(&self, temperature_c: f64, depth_m: f64, noise_k: f64) -> Option<bool> {
        let predicted = self.over_members(|m, height_m| members::probe_c(m, height_m, depth_m))?;
        let sd = (self.variance(predicted[0], &predicted[1..]) + noise_k.powi(2) + self.config.column_error_k.powi(2))
            .sqrt();
        Some((temperature_c - predicted[0]).abs() <= self.config.probe_gate_sigmas * sd)
    }

    /// The observation model's relative residuals (y − h)/y at `draw` (e.g. the truth of an
    /// emulated cook), one per observation after placement: its structural error, which
    /// `model_error_fraction` stands for.
    pub fn model_residuals(&self, draw: &ProductDraw) -> Result<Vec<f64>, TwinError> {
        let (Some(p), Some(run)) = (self.placed.as_ref(), self.rerun(draw, &[])?) else {
            return Ok(Vec::new());
        };
        Ok(p.observations
            .iter()
            .map(|o| {
                let model = o.ratio * run.heat_j[o.index] + (draw.pan_loss_factor - 1.0) * o.glass_j;
                (o.food_j - model) / o.food_j
            })
            .collect())
    }

    /// The top-surface readings' residuals (K) at `draw`: each reading, corrected to the column,
    /// less the column of `draw` there — its thermometer's noise and the correction's structural
    /// error, which `top_noise_k` stands for.
    pub fn top_residuals_k(&self, draw: &ProductDraw) -> Result<Vec<f64>, TwinError> {
        let Some(p) = self.placed.as_ref() else {
            return Ok(Vec::new());
        };
        let top: Vec<&super::Reading> = p.probes.iter().filter(|r| r.top).collect();
        let at: Vec<members::ProbeAt> = top.iter().map(|r| r.at).collect();
        let Some(run) = self.rerun(draw, &at)? else {
            return Ok(Vec::new());
        };
        Ok(top
            .iter()
            .zip(&run.probe_c)
            .map(|(r, model)| r.value_c - model)
            .collect())
    }
}
