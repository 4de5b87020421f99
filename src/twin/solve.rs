//! One call of `Twin::step`: graded sub-steps, each a (modified) Newton solve of the coupled
//! heat–water system, with retries, the positivity redo, and the shrinkage updates between steps.

use super::*;

use crate::numerics::stepping::{
    newton_solve, next_piece, predict, rank_one_correction, retry_step, serves_step, solve_keeping_water_positive,
    step_ratio, NewtonControl, NewtonIteration, NewtonSystem, StepWeights, POSITIVITY_TOLERANCE_KG_M3,
};
use crate::physics::solid::mechanics::{pulled_back_diagonal, NewtonSettings, SolidWork};
use crate::physics::solid::shrinkage::{growth_stretch, moisture_volume_ratio_with_vapour};
use crate::scene::Integrator;

impl Twin {
    /// [`Twin::step`] without its checks and its restore on failure.
    pub(super) fn advance(&mut self, dt_s: f64, inputs: &Inputs) -> Result<(), TwinError> {
        let model = self.model.clone();
        let time = &model.scene.time;
        let max_step_s = self.state.look_ahead.map_or(time.max_step_s, |l| l.max_step_s);
        let mut remaining = dt_s;
        while remaining > 1e-12 * dt_s {
            let s = &self.state;
            let h = next_piece(
                remaining,
                s.next_step_s,
                s.last_step_s,
                s.steps_since_restart,
                max_step_s,
            );
            match self.substep(h, inputs) {
                Ok(()) => {
                    remaining -= h;
                    self.state.next_step_s = (h * time.step_growth).min(max_step_s);
                    // The quasi-static solid follows every `update_interval_s` of simulated time.
                    let interval = model
                        .scene
                        .mechanics
                        .as_ref()
                        .map_or(f64::INFINITY, |m| m.update_interval_s);
                    let interval = self
                        .state
                        .look_ahead
                        .map_or(interval, |l| interval.max(l.mechanics_interval_s));
                    let since = self.state.clock_s - self.state.mechanics_clock_s;
                    let held = self.state.look_ahead_holds_shape;
                    if !held && self.state.placed_at_s.is_some() && since >= interval * (1.0 - 1e-9) {
                        // A shrinkage update that fails keeps the last equilibrium shape: heat and
                        // water go on on it, and the next update starts from it. The live twin
                        // counts it and reports itself degraded until an update converges.
                        let look_ahead = self.state.look_ahead.is_some();
                        match self.update_mechanics() {
                            Ok(()) => self.state.shape_held = false,
                            Err(e) => {
                                self.state.mechanics_clock_s = self.state.clock_s;
                                if look_ahead {
                                    tracing::debug!("look-ahead keeps its shape: {e}");
                                } else {
                                    tracing::warn!("the product keeps its last equilibrium shape: {e}");
                                    self.state.stats.mechanics_held += 1;
                                    self.state.shape_held = true;
                                }
                            }
                        }
                    }
                }
                // A step Newton cannot converge is retried 4× shorter, down to a floor.
                Err(e @ (TwinError::NotConverged { .. } | TwinError::NegativeWater { .. })) => match retry_step(h) {
                    Some(shorter) => {
                        self.state.stats.retried_steps += 1;
                        self.state.next_step_s = shorter;
                        tracing::debug!(
                            clock_s = self.state.clock_s,
                            step_s = h,
                            error = %e,
                            "Newton failed; retrying a shorter step"
                        );
                    }
                    None => return Err(e),
                },
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    pub(super) fn substep(&mut self, h: f64, inputs: &Inputs) -> Result<(), TwinError> {
        #[cfg(test)]
        if let Some(n) = self.work.fail_after_substeps.as_mut() {
            if *n == 0 {
                return Err(TwinError::InvalidInput("injected failure".into()));
            }
            *n -= 1;
        }
        let (integrator, s) = (self.model.scene.time.integrator, &self.state);
        let ratio = step_ratio(h, s.last_step_s);
        solve_keeping_water_positive(integrator, s.steps_since_restart, ratio, |weights, redo| {
            self.state.stats.positivity_restarts += usize::from(redo);
            self.solve_step(h, inputs, weights, ratio)
        })
    }

    /// Solves one step with the given weights; returns false (and leaves the state untouched) when
    /// a multistep formula would make water negative.
    pub(super) fn solve_step(
        &mut self,
        h: f64,
        inputs: &Inputs,
        weights: StepWeights,
        ratio: f64,
    ) -> Result<bool, TwinError> {
        let model = &*self.model;
        let time = &model.scene.time;
        let s = &mut self.state;
        weights.history(h, &s.moment, &s.previous_moment, &s.flux, &mut self.work.history);
        predict(
            &s.unknowns,
            &s.previous_unknowns,
            s.steps_since_restart,
            ratio,
            &mut self.work.candidate,
        );
        let nodes = model.mesh.node_count();
        // Convergence: |ΔT| ≤ tol_T on temperatures and |Δc| ≤ tol_c on water, as one scaled norm.
        let water_scale = model
            .moisture
            .as_ref()
            .map_or(1.0, |m| time.newton_tolerance_k / m.tolerance_kg_m3);

        // A look-ahead needs times to a fraction of a step, not the last 0.1 mK.
        let tolerance_k = s.look_ahead.map_or(time.newton_tolerance_k, |l| {
            l.newton_tolerance_factor * time.newton_tolerance_k
        });
        let mut temps = std::mem::take(&mut self.work.candidate);
        // A factorisation left by an earlier step with the same h and weights is tried first.
        let key = (h, weights.a0, weights.theta);
        let control = NewtonControl {
            tolerance: tolerance_k,
            max_iterations: time.max_newton_iterations,
            // Without water the step's own factorisation also serves its second iteration (a chord
            // step): conduction and capacity vary slowly with T, so the Jacobian at the predictor is
            // as good as at the first iterate, and the contraction test catches the exception. With
            // water (vapour pressure, sorption) it made the F5 scenes retry steps and run slower
            // (docs/performance.md).
            chord: model.moisture.is_none(),
            stale: serves_step(self.work.factored_for, key),
        };
        let mut system = TwinStep {
            model,
            state: &mut *s,
            work: &mut self.work,
            weights,
            h,
            inputs,
            key,
            water_scale,
        };
        let (result, newton) = newton_solve(&mut system, &mut temps, control);
        s.stats.newton_iterations += newton.iterations;
        let rates = match result {
            Ok(r) => r,
            Err(e) => {
                self.work.candidate = temps;
                return Err(e);
            }
        };
        if !weights.is_backward_euler() && temps[nodes..].iter().any(|&c| c < -POSITIVITY_TOLERANCE_KG_M3) {
            self.work.candidate = temps;
            return Ok(false);
        }
        // Backward Euler keeps the water positive only to what the Newton tolerance leaves where
        // the sinks are stiff (a hot, wet contact); a step that takes it further below zero is
        // refused and retried shorter, never accepted (docs/stability.md).
        if let Some(m) = &model.moisture {
            let (k, &c) = temps[nodes..]
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .expect("water unknowns with moisture");
            if c < -NEGATIVE_WATER_TOLERANCES * m.tolerance_kg_m3 {
                let location = model.describe_unknown(nodes + k);
                self.work.candidate = temps;
                return Err(TwinError::NegativeWater {
                    clock_s: s.clock_s + h,
                    step_s: h,
                    water_kg_m3: c,
                    location,
                });
            }
        }

        // Accept the step.
        std::mem::swap(&mut s.previous_unknowns, &mut s.unknowns);
        s.unknowns.copy_from_slice(&temps);
        self.work.candidate = temps;
        std::mem::swap(&mut s.previous_moment, &mut s.moment);
        s.moment.copy_from_slice(&self.work.moment);
        s.flux.copy_from_slice(&self.work.flux);
        // Energy increments with the integrator's own weights: BDF2's ΔE_n = (h q + a2 ΔE_{n−1}) / a0.
        let increment = rates.step_increment(&weights, h, &s.rates, &s.last_increment);
        s.ledger.accumulate(&increment, 1.0);
        s.last_increment = increment;
        if let Some(m) = &self.model.moisture {
            for ((v, r), vol) in s
                .vaporised_kg_m3
                .iter_mut()
                .zip(&self.work.vapour_rate_kg_s)
                .zip(&m.grid.volume_m3)
            {
                *v += h * r / vol;
            }
        }
        s.rates = rates;
        s.clock_s += h;
        s.last_step_s = h;
        s.steps_since_restart += 1;
        s.stats.steps += 1;
        Ok(true)
    }

    pub(super) fn pan_sensor_k(&self) -> f64 {
        match (self.model.mesh.pan_sensor_node, self.model.prescribed_pan_k) {
            (Some(node), _) => self.state.unknowns[node],
            (None, prescribed) => self.state.signals.pan_k.or(prescribed).unwrap_or(f64::NAN),
        }
    }

    /// Brings the shrinkage mechanics to equilibrium with the current temperature and water
    /// (quasi-static, Eqs. 7–8), continuing from the last equilibrium. Without `[mechanics]`, nothing.
    pub(super) fn update_mechanics(&mut self) -> Result<(), TwinError> {
        let Some(sp) = &self.model.solid else {
            return Ok(());
        };
        let mesh = &self.model.mesh;
        let nodes = mesh.product_nodes.clone();
        let first = nodes.start;
        let phi0 = self.model.scene.product.water_volume_fraction;
        let c0 = self.model.initial_water_kg_m3;
        let mut temperature_k = std::mem::take(&mut self.work.solid_temperature_k);
        let mut growth = std::mem::take(&mut self.work.solid_growth);
        let mut equilibrium = std::mem::take(&mut self.work.solid_equilibrium);
        temperature_k.clear();
        temperature_k.extend(nodes.clone().map(|n| self.state.unknowns[n]));
        growth.clear();
        growth.extend(nodes.map(|n| {
            // The water unknown is per reference volume (docs/model.md). Pores emptied by
            // vapour keep their volume: only the liquid a cell lost shrinks it (Eq. 3).
            let c = self.model.water_at(&self.state.unknowns, n);
            let vaporised = self.state.vaporised_kg_m3.get(n - first).copied().unwrap_or(0.0);
            let jm = moisture_volume_ratio_with_vapour(phi0, c0, c, vaporised);
            growth_stretch(&sp.shrinkage, jm, self.state.unknowns[n])
        }));
        let work = self.work.solid.as_mut().expect("a solid work space with mechanics");
        let s = &mut self.state;
        equilibrium.clear();
        equilibrium.extend_from_slice(&s.displacement_m);
        let interval_s = s.clock_s - s.mechanics_clock_s;
        // Start from the extrapolation of the last two equilibria (shrinkage is smooth in time):
        // about one Newton iteration fewer; if that start fails, from the last equilibrium.
        let extrapolated = s.previous_displacement_m.len() == equilibrium.len()
            && s.previous_mechanics_interval_s > 0.0
            && interval_s > 0.0;
        if extrapolated {
            let ratio = interval_s / s.previous_mechanics_interval_s;
            for (u, prev) in s.displacement_m.iter_mut().zip(&s.previous_displacement_m) {
                *u += ratio * (*u - prev);
            }
        }
        // A look-ahead's shape to 10 µm. Its Newton iterations are not capped below the twin's: capped at
        // 10 the burger-f5 look-aheads gave up on every update after 800 s and froze a shape 2 % too
        // thick (the cold spot then never reached the target in the horizon; docs/model.md).
        let settings = if s.look_ahead.is_some() {
            NewtonSettings {
                tolerance_m: 10.0 * sp.settings.tolerance_m,
                ..sp.settings
            }
        } else {
            sp.settings
        };
        let solve = |u: &mut [f64], work: &mut SolidWork| {
            sp.model
                .solve_continued(&sp.law, &s.solid_growth, &growth, &temperature_k, u, work, settings)
        };
        let mut solved = solve(&mut s.displacement_m, work);
        if solved.is_err() && extrapolated {
            s.displacement_m.copy_from_slice(&equilibrium);
            solved = solve(&mut s.displacement_m, work);
        }
        // The water's links are pulled back through F at their midpoints: an equilibrium that
        // folds an element there is refused like one that inverts it at a quadrature point.
        if sp.deformed_transport {
            solved = solved.and_then(|ok| {
                sp.model
                    .check_unfolded_at(&s.displacement_m, &sp.link_points)
                    .map(|()| ok)
            });
        }
        let report = solved.map(|(_, report)| report).map_err(|source| TwinError::Mechanics {
            clock_s: s.clock_s,
            source,
        });
        let report = match report {
            Ok(r) => r,
            Err(e) => {
                // Back to the last equilibrium (a failed continuation stops part-way).
                s.displacement_m.copy_from_slice(&equilibrium);
                self.work.solid_temperature_k = temperature_k;
                self.work.solid_growth = growth;
                self.work.solid_equilibrium = equilibrium;
                return Err(e);
            }
        };
        // The last equilibrium becomes the previous one, the new growth the current one: swaps,
        // the old vectors kept as the next update's scratch.
        std::mem::swap(&mut s.previous_displacement_m, &mut equilibrium);
        s.previous_mechanics_interval_s = interval_s;
        s.stats.mechanics_solves += 1;
        s.stats.mechanics_iterations += report.iterations;
        s.stats.mechanics_indefinite += report.indefinite_tangents;
        s.stats.mechanics_factorizations += report.factorizations;
        std::mem::swap(&mut s.solid_growth, &mut growth);
        self.work.solid_temperature_k = temperature_k;
        self.work.solid_growth = growth;
        self.work.solid_equilibrium = equilibrium;
        self.settle_shape();
        Ok(())
    }

    /// The shape, and the positions and pull-backs transport sees, from the displacement now.
    pub(super) fn settle_shape(&mut self) {
        let Some(sp) = &self.model.solid else {
            return;
        };
        let mesh = &self.model.mesh;
        let s = &mut self.state;
        s.shape = Some(sp.model.shape(mesh, &s.displacement_m));
        s.mechanics_clock_s = s.clock_s;
        if sp.deformed_transport {
            sp.model
                .current_positions_into(mesh, &s.displacement_m, &mut s.current_nodes);
            s.shape_version += 1;
            if let Some(m) = &self.model.moisture {
                s.link_scale.clear();
                s.link_scale
                    .extend(m.grid.links.iter().zip(&sp.link_points).map(|(l, &(e, xi, eta))| {
                        pulled_back_diagonal(&sp.model.deformation_gradient(&s.displacement_m, e, xi, eta))[l.axis]
                    }));
            }
        }
    }

    /// Evaluates the moments M(T), flux F(T) and heat rates at the current temperatures.
    pub(super) fn evaluate_current(&mut self) -> Result<(), TwinError> {
        const EVALUATE: StepWeights = StepWeights {
            a0: 0.0,
            a1: 0.0,
            a2: 0.0,
            theta: 1.0,
        };
        let temps = std::mem::take(&mut self.state.unknowns);
        let result = assemble(
            &self.model,
            &self.state,
            &temps,
            EVALUATE,
            1.0,
            &Inputs::default(),
            &mut self.work,
        );
        self.state.unknowns = temps;
        self.state.rates = result?;
        self.state.moment.copy_from_slice(&self.work.moment);
        self.state.flux.copy_from_slice(&self.work.flux);
        Ok(())
    }
}

/// A step's length and inputs, checked before they reach the model: a positive finite length,
/// finite inputs, a non-negative power.
pub(crate) fn check_step_inputs(dt_s: f64, inputs: &Inputs) -> Result<(), TwinError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(TwinError::InvalidInput(format!(
            "step length must be a positive number of seconds (got {dt_s})"
        )));
    }
    for (name, v) in [
        ("pan_temperature_k", inputs.pan_temperature_k),
        ("power_w", inputs.power_w),
        ("setpoint_k", inputs.setpoint_k),
    ] {
        if let Some(v) = v {
            if !v.is_finite() {
                return Err(TwinError::InvalidInput(format!("{name} must be finite (got {v})")));
            }
        }
    }
    if let Some(p) = inputs.power_w {
        if p < 0.0 {
            return Err(TwinError::InvalidInput(format!("power_w must be ≥ 0 (got {p})")));
        }
    }
    Ok(())
}

/// One step of the 2D twin as the shared Newton loop sees it: the Q9 assembly and the sparse LU
/// (or the converged splitting's two solves).
struct TwinStep<'a> {
    model: &'a Model,
    state: &'a mut TwinState,
    work: &'a mut Workspace,
    weights: StepWeights,
    h: f64,
    inputs: &'a Inputs,
    /// The step (h, a0, θ) a factorisation made now serves.
    key: (f64, f64, f64),
    /// tol_T / tol_c: water updates in kelvin-equivalent.
    water_scale: f64,
}

impl NewtonSystem for TwinStep<'_> {
    type Rates = HeatRates;
    type Error = TwinError;

    fn assemble(&mut self, u: &[f64], jacobian: bool, converged: bool) -> Result<HeatRates, TwinError> {
        // The converged assembly gives the step's moments and rates: no conduction unless
        // Crank–Nicolson's history needs it.
        self.work.need_jacobian = jacobian;
        self.work.moments_only = converged && self.model.scene.time.integrator != Integrator::CrankNicolson;
        let assembled = assemble(self.model, self.state, u, self.weights, self.h, self.inputs, self.work);
        self.work.moments_only = false;
        assembled
    }

    fn always_reassembles(&self) -> bool {
        self.model.splitting.is_some()
    }

    fn solve(&mut self, u: &mut [f64], factorize: bool) -> Result<(), TwinError> {
        let (model, work) = (self.model, &mut *self.work);
        if let Some(split) = &model.splitting {
            // Converged splitting: a Newton step on the temperatures with the water frozen, then
            // one on the water with the new temperatures (it updates `u` itself).
            split_solve(model, split, self.state, u, self.weights, self.h, self.inputs, work)?;
        } else {
            if factorize {
                if let Err(source) = work.solver.factorize(model.pattern.matrix(&work.values)) {
                    work.factored_for = None;
                    return Err(TwinError::Solver {
                        clock_s: self.state.clock_s + self.h,
                        source,
                    });
                }
                work.factored_for = Some(self.key);
                self.state.stats.factorizations += 1;
            }
            for r in work.residual.iter_mut() {
                *r = -*r;
            }
            work.solver.solve_in_place(&mut work.residual);
        }
        if let (true, Some(hob)) = (work.power_column_active, &model.hob) {
            work.power_column_solution.copy_from_slice(&work.power_column);
            work.solver.solve_in_place(&mut work.power_column_solution);
            rank_one_correction(&mut work.residual, &work.power_column_solution, hob.sensor_node);
        }
        if model.splitting.is_none() {
            for (t, d) in u.iter_mut().zip(&work.residual) {
                *t += d;
            }
        }
        Ok(())
    }

    fn update(&self) -> &[f64] {
        &self.work.residual
    }

    fn scaled(&self, k: usize, d: f64) -> f64 {
        if k < self.model.mesh.node_count() {
            d.abs()
        } else {
            self.water_scale * d.abs()
        }
    }

    fn not_converged(&self, newton: &NewtonIteration, tolerance: f64) -> TwinError {
        let location = self.model.describe_unknown(newton.worst);
        TwinError::not_converged(newton, self.state.clock_s, self.h, tolerance, location)
    }
}
