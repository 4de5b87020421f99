//! A column started from a 2D twin's axis: the cheap look-ahead of the twin's centre line
//! (issue #22). The column's nodes are the 2D mesh's axis nodes (the same graded breaks), so the
//! fields are copied node by node: temperature, water and the water each node lost as vapour;
//! the shape is solved for them at once. The integration restarts (a backward-Euler step first),
//! as after any event.

use super::*;
use crate::twin::Twin;

impl ColumnModel {
    /// The column of a 2D scene's axis: the same scene, its product as a column (keeping its
    /// `[mechanics]`, which the column solves as a plate).
    pub fn axis_of(scene: &Scene) -> Result<ColumnModel, TwinError> {
        let mut column = scene.clone();
        column.mesh.column = true;
        ColumnModel::new(&column)
    }
}

impl ColumnTwin {
    /// A column of `model` (the twin's scene as a column) in the state of `twin`'s axis now.
    pub fn from_axis(model: ColumnModel, twin: &Twin) -> Result<ColumnTwin, TwinError> {
        let (m2, s2) = (twin.model(), twin.state());
        let mesh = &m2.mesh;
        let mut axis: Vec<usize> = mesh
            .product_nodes
            .clone()
            .filter(|&n| mesh.nodes[n][0].abs() < 1e-12)
            .collect();
        axis.sort_by(|&a, &b| mesh.nodes[a][1].total_cmp(&mesh.nodes[b][1]));
        let first = model.pan_nodes;
        let product_z = &model.node_z[first..];
        if axis.len() != product_z.len()
            || axis
                .iter()
                .zip(product_z)
                .any(|(&n, &z)| (mesh.nodes[n][1] - z).abs() > 1e-9 * model.scene.product.height_m.max(1e-3))
        {
            return Err(TwinError::InvalidInput(format!(
                "the column's {} product nodes are not the twin's {} axis nodes: build the column from the twin's \
                 own scene",
                product_z.len(),
                axis.len()
            )));
        }
        if model.pan_nodes > 0 {
            return Err(TwinError::InvalidInput(
                "a column started from a twin takes the pan's temperature as measured: its scene must have a \
                 prescribed pan"
                    .into(),
            ));
        }
        let mut column = ColumnTwin::new(model);
        let cm = &column.model;
        let product_first = mesh.product_nodes.start;
        for (k, &n) in axis.iter().enumerate() {
            column.unknowns[cm.temperature_index[first + k]] = s2.unknowns[n];
            if let Some(&w) = cm.water_index.get(k) {
                column.unknowns[w] = m2.water_at(&s2.unknowns, n);
                column.vaporised_kg_m3[k] = s2.vaporised_kg_m3.get(n - product_first).copied().unwrap_or(0.0);
            }
        }
        column.previous_unknowns.copy_from_slice(&column.unknowns);
        column.clock_s = s2.clock_s;
        column.placed_at_s = s2.placed_at_s;
        column.removed_at_s = s2.removed_at_s;
        column.signals = s2.signals;
        column.steps_since_restart = 0;
        column.evaluate_current();
        column.previous_moment.copy_from_slice(&column.moment);
        if column.placed_at_s.is_some() {
            column.update_shape()?;
        }
        Ok(column)
    }
}

impl ColumnTwin {
    /// Makes this column a cheap look-ahead with the given numerics, as `Twin::look_ahead`.
    pub fn look_ahead(&mut self, numerics: crate::twin::LookAhead) {
        self.look_ahead = Some(numerics);
    }

    pub(super) fn newton_tolerance_k(&self) -> f64 {
        let tolerance = self.model.scene.time.newton_tolerance_k;
        self.look_ahead
            .map_or(tolerance, |l| l.newton_tolerance_factor * tolerance)
    }

    /// Scales the contact conductance H_c (Eq. 24) from now on, e.g. for a forecast's range.
    pub fn set_contact_conductance_factor(&mut self, factor: f64) {
        self.contact_factor = factor;
        self.factored_for = None;
    }

    /// Turns the product over (a `flipped` event), as `Twin::flip_product`: in material
    /// coordinates z goes to H − z, the temperature by the L2 projection of the mirrored field on
    /// the elements (`fem::mesh::mirror_projection`), the water and the vapour each cell lost by
    /// the overlaps of the mirrored cells (`physics::moisture::mirror_cells`, conservative); both
    /// are the exact permutation on a mesh symmetric about mid-height, and on a graded one the
    /// enthalpy and water they change are booked as `remap_*`. The plate is solved again for the
    /// new fields and the integration restarts. On an error the column is unchanged.
    pub fn flip_product(&mut self) -> Result<(), TwinError> {
        if self.placed_at_s.is_none() || self.removed_at_s.is_some() {
            return Err(TwinError::NotOnPan("turn it over"));
        }
        let mut next = self.clone();
        next.mirror_product()?;
        *self = next;
        Ok(())
    }

    fn mirror_product(&mut self) -> Result<(), TwinError> {
        let m = &self.model;
        let first = m.pan_nodes;
        let product_z = &m.node_z[first..];
        let breaks: Vec<f64> = product_z.iter().step_by(2).copied().collect();
        let projection = crate::fem::mesh::mirror_projection(&breaks);
        let (_, product_before_j) = self.stored_enthalpy();
        let water_before_kg = self.water_mass();
        let temperature: Vec<f64> = (0..product_z.len())
            .map(|k| self.unknowns[m.temperature_index[first + k]])
            .collect();
        for (k, row) in projection.iter().enumerate() {
            self.unknowns[m.temperature_index[first + k]] = row.iter().zip(&temperature).map(|(p, t)| p * t).sum();
        }
        if !m.water_index.is_empty() {
            let cells = crate::physics::moisture::mirror_cells(product_z);
            let mirror = |values: &[f64]| -> Vec<f64> {
                cells
                    .iter()
                    .map(|c| c.iter().map(|&(j, w)| w * values[j]).sum())
                    .collect()
            };
            let water: Vec<f64> = m.water_index.iter().map(|&w| self.unknowns[w]).collect();
            for (&w, c) in m.water_index.iter().zip(mirror(&water)) {
                self.unknowns[w] = c;
            }
            self.vaporised_kg_m3 = mirror(&self.vaporised_kg_m3);
        }
        self.previous_unknowns.copy_from_slice(&self.unknowns);
        if self.model.solid.is_some() && self.update_shape().is_err() {
            // From the flat plate instead of the last shape.
            self.shape = None;
            self.update_shape()?;
        }
        self.factored_for = None;
        self.evaluate_current();
        self.previous_moment.copy_from_slice(&self.moment);
        self.steps_since_restart = 0;
        self.next_step_s = self.model.scene.time.first_step_s;
        let (_, product_after_j) = self.stored_enthalpy();
        self.ledger.remap_j += product_after_j - product_before_j;
        if !self.model.water_index.is_empty() {
            self.ledger.remap_kg += self.water_mass() - water_before_kg;
        }
        Ok(())
    }

    /// The product comes off the pan to rest: convection on both faces, as `Twin::remove_product`.
    pub fn remove_product(&mut self) -> Result<(), TwinError> {
        if self.placed_at_s.is_none() || self.removed_at_s.is_some() {
            return Err(TwinError::NotOnPan("take it off the pan"));
        }
        self.removed_at_s = Some(self.clock_s);
        self.factored_for = None;
        self.evaluate_current();
        self.previous_moment.copy_from_slice(&self.moment);
        self.steps_since_restart = 0;
        self.next_step_s = self.model.scene.time.first_step_s;
        Ok(())
    }

    /// The product rests off the pan.
    pub fn resting(&self) -> bool {
        self.removed_at_s.is_some()
    }

    /// Time since the hob was switched on (s), and since the product came off (s).
    pub fn clock_s(&self) -> f64 {
        self.clock_s
    }

    pub fn removed_at_s(&self) -> Option<f64> {
        self.removed_at_s
    }

    /// Heat into the product through its bottom since placement (J, the whole footprint): from
    /// the measured pan (Eq. 24 at the prescribed temperature) or across the simulated contact.
    pub fn contact_heat_since_placement_j(&self) -> f64 {
        if self.placed_at_s.is_none() {
            return 0.0;
        }
        let (l, p) = (&self.ledger, &self.ledger_at_placement);
        // `contact_j` books the heat across the contact from a prescribed pan as well.
        self.model.footprint_m2() * (l.contact_j - p.contact_j)
    }

    /// Time since placement (s; 0 before), as `Outputs::time_s`.
    pub fn time_since_placement_s(&self) -> f64 {
        self.placed_at_s.map_or(0.0, |p| self.clock_s - p)
    }

    /// The core thermocouple's temperature (°C), as `Outputs::core_c`.
    pub fn core_c(&self) -> f64 {
        self.model
            .product_temperature_at(&self.unknowns, self.model.scene.core_probe_height_m())
            - ZERO_CELSIUS_K
    }

    /// Temperatures (°C) on the axis at reference heights `heights_m`, as the twin's centre line.
    pub fn axis_temperatures_c<'a>(&'a self, heights_m: &'a [f64]) -> impl Iterator<Item = f64> + 'a {
        heights_m
            .iter()
            .map(move |&z| self.model.product_temperature_at(&self.unknowns, z) - ZERO_CELSIUS_K)
    }

    /// The core thermocouple's position ± 1 mm (°C), as `Twin::core_band_c`.
    pub fn core_band_c(&self) -> [f64; 2] {
        let (core, height) = (
            self.model.scene.core_probe_height_m(),
            self.model.scene.product.height_m,
        );
        [-1e-3, 1e-3].map(|dz| {
            self.model
                .product_temperature_at(&self.unknowns, (core + dz).clamp(0.0, height))
                - ZERO_CELSIUS_K
        })
    }
}
