//! The column's shrinkage: the disc's axis as a plate (`physics::solid::plate`), solved every
//! `update_interval_s` from the column's temperature and water, as the 2D twin solves its solid;
//! its stretches pull the conduction and the water's transport back to the reference column
//! ((J C⁻¹)_zz = λ_r²/λ_z, as `pulled_back_diagonal` for F = diag(λ_r, λ_z, λ_r)) and scale
//! the faces by their area, λ_r².

use super::*;
use crate::physics::solid::mechanics::Shape;
use crate::physics::solid::plate::{free_axial_stretch, solve_plate, PlateLayer};
use crate::physics::solid::shrinkage::{growth_stretch, moisture_volume_ratio_with_vapour};

impl ColumnTwin {
    /// The growth θ (Eqs. 2–5) and temperature (K) at each product node.
    fn nodal_growth(&self, solid: &ColumnSolid) -> Vec<(f64, f64)> {
        let m = &self.model;
        (0..m.node_z.len() - m.pan_nodes)
            .map(|k| {
                let t = self.unknowns[m.temperature_index[m.pan_nodes + k]];
                let jm = match m.water_index.get(k) {
                    Some(&w) => moisture_volume_ratio_with_vapour(
                        solid.initial_water_fraction,
                        m.initial_water_kg_m3,
                        self.unknowns[w],
                        self.vaporised_kg_m3[k],
                    ),
                    None => 1.0,
                };
                (growth_stretch(&solid.shrinkage, jm, t), t)
            })
            .collect()
    }

    /// Solves the plate for the present fields, continuing from the last shape; without
    /// `[mechanics]`, nothing.
    pub(super) fn update_shape(&mut self) -> Result<(), TwinError> {
        let Some(solid) = self.model.solid.clone() else {
            return Ok(());
        };
        let m = &self.model;
        let nodal = self.nodal_growth(&solid);
        let first = m.pan_nodes;
        let layer_at = |e: &LineElement, n: &[f64; 3], weight_m: f64| {
            let (mut growth, mut t) = (0.0, 0.0);
            for a in 0..3 {
                let (g, tk) = nodal[e.nodes[a] - first];
                growth += n[a] * g;
                t += n[a] * tk;
            }
            PlateLayer {
                growth,
                shear_pa: solid.shear.at(t),
                weight_m,
            }
        };
        let product: Vec<&LineElement> = m.elements.iter().filter(|e| e.product).collect();
        let layers: Vec<PlateLayer> = product
            .iter()
            .flat_map(|e| (0..3).map(move |q| (e, q)))
            .map(|(e, q)| layer_at(e, &e.shape[q], e.weight_m[q]))
            .collect();
        let mechanics = |source| TwinError::Mechanics {
            clock_s: self.clock_s,
            source,
        };
        let plate = solve_plate(&layers, solid.bulk_pa, self.shape.as_ref().map(|s| &s.plate)).map_err(mechanics)?;
        let lr = plate.in_plane_stretch;
        let transport = solid.deformed_transport;
        let mut conduction_scale = Vec::with_capacity(m.elements.len());
        let mut q_product = 0;
        for e in &m.elements {
            let mut scale = [1.0; 3];
            if e.product {
                for s in scale.iter_mut() {
                    if transport {
                        *s = lr * lr / plate.axial_stretch[q_product];
                    }
                    q_product += 1;
                }
            }
            conduction_scale.push(scale);
        }
        // A link joins consecutive nodes of one element: its midpoint's stretch from the layer
        // law there.
        let link_scale = match (&m.water, transport) {
            (Some(w), true) => w
                .links
                .iter()
                .map(|l| {
                    let (element, _) = product
                        .iter()
                        .enumerate()
                        .find(|(_, e)| e.nodes.contains(&(first + l.a)) && e.nodes.contains(&(first + l.b)))
                        .expect("consecutive product nodes share an element");
                    let e = product[element];
                    let (za, zb) = (m.node_z[e.nodes[0]], m.node_z[e.nodes[2]]);
                    let z = 0.5 * (m.node_z[first + l.a] + m.node_z[first + l.b]);
                    let layer = layer_at(e, &lagrange3(2.0 * (z - za) / (zb - za) - 1.0), 0.0);
                    free_axial_stretch(&layer, solid.bulk_pa, lr, layer.growth)
                        .map(|lz| lr * lr / lz)
                        .map_err(mechanics)
                })
                .collect::<Result<Vec<f64>, TwinError>>()?,
            _ => Vec::new(),
        };
        self.shape = Some(ColumnShape {
            plate,
            conduction_scale,
            link_scale,
            area_scale: if transport { lr * lr } else { 1.0 },
        });
        self.mechanics_clock_s = self.clock_s;
        self.stats.mechanics_solves += 1;
        Ok(())
    }

    /// The product's shape on the axis: the top face's area shrinkage from λ_r², its radius and
    /// the thickness from the layers' λ_z; None without `[mechanics]` (or before the first solve).
    pub fn shape(&self) -> Option<Shape> {
        let s = self.shape.as_ref()?;
        let m = &self.model;
        let lr = s.plate.in_plane_stretch;
        let mut thickness = 0.0;
        let mut q = 0;
        let mut min_det: f64 = f64::INFINITY;
        for e in m.elements.iter().filter(|e| e.product) {
            for w in e.weight_m {
                thickness += w * s.plate.axial_stretch[q];
                min_det = min_det.min(lr * lr * s.plate.axial_stretch[q]);
                q += 1;
            }
        }
        let radius = m.scene.product.radius_m;
        Some(Shape {
            top_area_shrinkage_pct: 100.0 * (1.0 - lr * lr),
            top_radius_m: radius * lr,
            max_radius_m: radius * lr,
            mean_thickness_m: thickness,
            volume_ratio: lr * lr * thickness / m.scene.product.height_m,
            min_det_f: min_det,
        })
    }
}
