//! The twin's state and its work space: what a fork copies, and what a step reuses.

use super::*;

use crate::numerics::solver::SparseSolver;
use crate::physics::heat::ElementHeat;

/// Copies every field of a [`TwinState`] with `clone_from` (vectors keep their storage); the
/// destructuring makes a field added to the state and left out here a compile error.
macro_rules! assign_state_fields {
    ($dst:expr, $src:expr; $($field:ident),* $(,)?) => {{
        let TwinState { $($field: _),* } = $src;
        $( $dst.$field.clone_from(&$src.$field); )*
    }};
}

impl TwinState {
    /// Makes this state a copy of `other` in the storage it has: no allocation once the vectors
    /// have their lengths (the backup of [`Twin::step`]).
    pub(super) fn assign_from(&mut self, other: &TwinState) {
        assign_state_fields!(self, other;
            clock_s, placed_at_s, removed_at_s, flips, contact_conductance_factor,
            look_ahead, look_ahead_holds_shape, unknowns, target_k, previous_unknowns,
            moment, previous_moment, flux, last_step_s, next_step_s, steps_since_restart, rates,
            last_increment, ledger, ledger_at_placement, product_enthalpy_at_placement_j, stats,
            displacement_m, previous_displacement_m, previous_mechanics_interval_s, solid_growth,
            shape, mechanics_clock_s, current_nodes, shape_version, link_scale, vaporised_kg_m3,
            shape_held, signals,
        );
    }
}

impl Workspace {
    pub(super) fn new(model: &Model) -> Workspace {
        let n = model.unknowns();
        Workspace {
            values: vec![0.0; model.pattern.nonzeros()],
            residual: vec![0.0; n],
            moment: vec![0.0; n],
            flux: vec![0.0; n],
            history: vec![0.0; n],
            candidate: vec![0.0; n],
            element: ElementHeat::default(),
            power_column: vec![0.0; n],
            power_column_active: false,
            power_column_solution: vec![0.0; n],
            solver: SparseSolver::new(model.symbolic.clone()),
            factored_for: None,
            need_jacobian: true,
            moments_only: false,
            current_geometry: Vec::new(),
            current_geometry_version: None,
            solid: model.solid.as_ref().map(|sp| sp.model.work()),
            solid_temperature_k: Vec::with_capacity(model.mesh.product_nodes.len()),
            solid_growth: Vec::with_capacity(model.mesh.product_nodes.len()),
            solid_equilibrium: Vec::with_capacity(model.solid.as_ref().map_or(0, |sp| sp.model.displacement_len())),
            vapour_rate_kg_s: vec![0.0; model.moisture.as_ref().map_or(0, |m| m.grid.volume_m3.len())],
            link_ends: vec![LinkEnd::default(); model.moisture.as_ref().map_or(0, |m| m.grid.volume_m3.len())],
            backup: None,
            #[cfg(test)]
            fail_after_substeps: None,
            split: model.splitting.as_ref().map(|sp| SplitWork {
                heat_rhs: vec![0.0; sp.heat_pattern.dimension()],
                water_rhs: vec![0.0; sp.water_pattern.dimension()],
                heat_values: vec![0.0; sp.heat_pattern.nonzeros()],
                heat_solver: SparseSolver::new(sp.heat_symbolic.clone()),
                water_values: vec![0.0; sp.water_pattern.nonzeros()],
                water_solver: SparseSolver::new(sp.water_symbolic.clone()),
            }),
        }
    }
}
