//! The column's steps: the step control and Newton iteration of `Twin::step` on the band LU.

use super::*;
use crate::numerics::stepping::{
    newton_solve, next_piece, predict, rank_one_correction, retry_step, serves_step, solve_keeping_water_positive,
    step_ratio, NewtonControl, NewtonIteration, NewtonSystem, StepWeights, POSITIVITY_TOLERANCE_KG_M3,
};
use crate::twin::{Inputs, TwinError};

impl ColumnTwin {
    /// Advances by `dt_s` with `inputs` held (the sub-stepping of `Twin::step`).
    pub fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<(), TwinError> {
        crate::twin::check_step_inputs(dt_s, inputs)?;
        if let Some(sp) = inputs.setpoint_k {
            self.target_k = sp;
        }
        let time = self.model.scene.time.clone();
        let max_step_s = self.look_ahead.map_or(time.max_step_s, |l| l.max_step_s);
        let mut remaining = dt_s;
        while remaining > 1e-12 * dt_s {
            let h = next_piece(
                remaining,
                self.next_step_s,
                self.last_step_s,
                self.steps_since_restart,
                max_step_s,
            );
            match self.substep(h, inputs) {
                Ok(()) => {
                    remaining -= h;
                    self.next_step_s = (h * time.step_growth).min(max_step_s);
                    // The shape follows every `update_interval_s`, as the 2D twin's solid.
                    let interval = self.model.solid.as_ref().map_or(f64::INFINITY, |s| s.update_interval_s);
                    let interval = self
                        .look_ahead
                        .map_or(interval, |l| interval.max(l.mechanics_interval_s));
                    if self.placed_at_s.is_some() && self.clock_s - self.mechanics_clock_s >= interval * (1.0 - 1e-9) {
                        if let Err(e) = self.update_shape() {
                            // As the twin: the last shape is kept and the next update starts from it.
                            tracing::warn!("the column keeps its last shape: {e}");
                            self.mechanics_clock_s = self.clock_s;
                            self.stats.mechanics_held += 1;
                        }
                    }
                }
                // A singular matrix comes of an iterate gone astray, as a Newton failure does:
                // both are retried shorter.
                Err(e @ (TwinError::NotConverged { .. } | TwinError::Solver { .. })) => match retry_step(h) {
                    Some(shorter) => {
                        self.stats.retried_steps += 1;
                        self.next_step_s = shorter;
                    }
                    None => return Err(e),
                },
                Err(e) => return Err(e),
            }
        }
        self.signals.after_step(dt_s, inputs);
        Ok(())
    }

    pub(super) fn substep(&mut self, h: f64, inputs: &Inputs) -> Result<(), TwinError> {
        let ratio = step_ratio(h, self.last_step_s);
        let integrator = self.model.scene.time.integrator;
        solve_keeping_water_positive(integrator, self.steps_since_restart, ratio, |weights, redo| {
            self.stats.positivity_restarts += usize::from(redo);
            self.solve_step(h, inputs, weights, ratio)
        })
    }

    /// One step by (modified) Newton's method; false when a multistep formula would make water
    /// negative.
    pub(super) fn solve_step(
        &mut self,
        h: f64,
        inputs: &Inputs,
        weights: StepWeights,
        ratio: f64,
    ) -> Result<bool, TwinError> {
        let time = &self.model.scene.time;
        let (tolerance_k, max_iterations) = (self.newton_tolerance_k(), time.max_newton_iterations);
        let water_scale = self
            .model
            .water
            .as_ref()
            .map_or(1.0, |w| tolerance_k / w.tolerance_kg_m3);
        weights.history(h, &self.moment, &self.previous_moment, &self.flux, &mut self.history);
        let mut u = std::mem::take(&mut self.candidate);
        predict(
            &self.unknowns,
            &self.previous_unknowns,
            self.steps_since_restart,
            ratio,
            &mut u,
        );
        // Modified Newton as `Twin`'s: an earlier step's factorisation (same h and weights) is
        // tried first and kept while the updates contract fast; near convergence the step's own;
        // without water the step's own serves its second iteration.
        let key = (h, weights.a0, weights.theta);
        let control = NewtonControl {
            tolerance: tolerance_k,
            max_iterations,
            chord: self.model.scene.moisture.is_none(),
            stale: serves_step(self.factored_for, key),
        };
        let mut system = ColumnStep {
            twin: self,
            weights,
            h,
            inputs,
            key,
            water_scale,
        };
        let (result, newton) = newton_solve(&mut system, &mut u, control);
        self.stats.newton_iterations += newton.iterations;
        let rates = match result {
            Ok(rates) => rates,
            Err(e) => {
                self.candidate = u;
                return Err(e);
            }
        };
        if !weights.is_backward_euler()
            && self
                .model
                .water_index
                .iter()
                .any(|&w| u[w] < -POSITIVITY_TOLERANCE_KG_M3)
        {
            self.candidate = u;
            return Ok(false);
        }
        std::mem::swap(&mut self.previous_unknowns, &mut self.unknowns);
        self.unknowns.copy_from_slice(&u);
        self.candidate = u;
        std::mem::swap(&mut self.previous_moment, &mut self.moment);
        self.moment.copy_from_slice(&self.work_moment);
        self.flux.copy_from_slice(&self.work_flux);
        let increment = rates.step_increment(&weights, h, &self.rates, &self.last_increment);
        self.ledger.accumulate(&increment, 1.0);
        self.last_increment = increment;
        if let Some(w) = &self.model.water {
            for ((v, r), volume) in self
                .vaporised_kg_m3
                .iter_mut()
                .zip(&self.vapour_rate_kg_m2s)
                .zip(&w.volume_m)
            {
                *v += h * r / volume;
            }
        }
        self.rates = rates;
        self.clock_s += h;
        self.last_step_s = h;
        self.steps_since_restart += 1;
        self.stats.steps += 1;
        Ok(true)
    }
}

/// One step of the column as the shared Newton loop sees it: the line-element assembly and the
/// band LU.
struct ColumnStep<'a> {
    twin: &'a mut ColumnTwin,
    weights: StepWeights,
    h: f64,
    inputs: &'a Inputs,
    /// The step (h, a0, θ) a factorisation made now serves.
    key: (f64, f64, f64),
    /// tol_T / tol_c: water updates in kelvin-equivalent.
    water_scale: f64,
}

impl NewtonSystem for ColumnStep<'_> {
    type Rates = HeatRates;
    type Error = TwinError;

    fn assemble(&mut self, u: &[f64], jacobian: bool, _converged: bool) -> Result<HeatRates, TwinError> {
        let twin = &mut *self.twin;
        let freeze = twin.placed_at_s.is_none() && twin.model.rests_in_equilibrium;
        Ok(twin.assemble(u, self.weights, self.h, self.inputs, freeze, jacobian))
    }

    fn solve(&mut self, u: &mut [f64], factorize: bool) -> Result<(), TwinError> {
        let twin = &mut *self.twin;
        if factorize {
            if let Err(source) = twin.matrix.factorize() {
                twin.factored_for = None;
                return Err(TwinError::Solver {
                    clock_s: twin.clock_s + self.h,
                    source,
                });
            }
            twin.factored_for = Some(self.key);
            twin.stats.factorizations += 1;
        }
        for r in twin.residual.iter_mut() {
            *r = -*r;
        }
        twin.matrix.solve_in_place(&mut twin.residual);
        if twin.power_column_active {
            // The control law's column is the pan's bottom node, unknown 0.
            twin.power_column_solution.copy_from_slice(&twin.power_column);
            twin.matrix.solve_in_place(&mut twin.power_column_solution);
            rank_one_correction(&mut twin.residual, &twin.power_column_solution, 0);
        }
        for (x, d) in u.iter_mut().zip(&twin.residual) {
            *x += d;
        }
        Ok(())
    }

    fn update(&self) -> &[f64] {
        &self.twin.residual
    }

    fn scaled(&self, k: usize, d: f64) -> f64 {
        if self.twin.is_water(k) {
            self.water_scale * d.abs()
        } else {
            d.abs()
        }
    }

    fn not_converged(&self, newton: &NewtonIteration, tolerance: f64) -> TwinError {
        let location = self.twin.describe_unknown(newton.worst);
        TwinError::not_converged(newton, self.twin.clock_s, self.h, tolerance, location)
    }
}
