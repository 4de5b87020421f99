//! A column started from a 2D twin's axis: the cheap look-ahead of the twin's centre line
//! (issue #22). The column's nodes are the 2D mesh's axis nodes (the same graded breaks), so the
//! fields are copied node by node: temperature, water and the water each node lost as vapour;
//! the shape is solved for them at once. The integration restarts (a backward-Euler step first),
//! as after any event.

use super::*;
use crate::twin::Twin;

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
