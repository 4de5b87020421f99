//! Building the 1D model of a column scene: line elements, the water cells and links, the pan
//! column and its share of the hob.

use super::*;
use crate::fem::element::{lagrange3, lagrange3_derivative};
use crate::fem::mesh::{graded_breaks, with_midpoints};
use crate::fem::quadrature::GAUSS_3;
use crate::physics::laws::evaporation::EvaporationLaw;
use crate::physics::laws::hob::FryingSensorControl;
use crate::physics::material::{water, ZERO_CELSIUS_K};
use crate::physics::moisture::{half_faces, WaterLink};
use crate::scene::{PanConfig, Scene};
use crate::twin::{moisture_zones, TwinError};

impl ColumnModel {
    /// The 1D model of `scene` (a column scene); its `[mechanics]`, if any, shrinks the column as
    /// the axis of a plate.
    pub fn new(scene: &Scene) -> Result<ColumnModel, TwinError> {
        let height = scene.product.height_m;
        let product_material = scene.product.material.material(scene.product.water_volume_fraction);
        let initial_water_kg_m3 = scene.product.water_volume_fraction * water::DENSITY_KG_M3;
        let contact = scene.contact_law(product_material.density_kg_m3(initial_water_kg_m3));
        let pan_material = scene.pan.material();
        let (pan_z, pan_radius) = match scene.pan {
            PanConfig::Simulated {
                radius_m, thickness_m, ..
            } => (
                with_midpoints(&graded_breaks(-thickness_m, 0.0, scene.mesh.pan_axial, 1.0, true)),
                Some(radius_m),
            ),
            PanConfig::Prescribed { .. } => (Vec::new(), None),
        };
        let product_z = with_midpoints(&graded_breaks(
            0.0,
            height,
            scene.mesh.product_axial,
            scene.mesh.product_axial_grading,
            true,
        ));
        let pan_nodes = pan_z.len();
        let product_nodes = product_z.len();
        let moisture = scene.moisture.is_some();
        let temperature_index: Vec<usize> = (0..pan_nodes)
            .chain((0..product_nodes).map(|k| pan_nodes + if moisture { 2 * k } else { k }))
            .collect();
        let water_index: Vec<usize> = if moisture {
            (0..product_nodes).map(|k| pan_nodes + 2 * k + 1).collect()
        } else {
            Vec::new()
        };
        let unknowns = pan_nodes + product_nodes * if moisture { 2 } else { 1 };
        let node_z: Vec<f64> = pan_z.iter().chain(&product_z).copied().collect();

        let mut elements = Vec::new();
        for (first, count, product) in [(0, pan_nodes, false), (pan_nodes, product_nodes, true)] {
            for e in 0..count.saturating_sub(1) / 2 {
                let nodes = [first + 2 * e, first + 2 * e + 1, first + 2 * e + 2];
                let z = nodes.map(|n| node_z[n]);
                let mut element = LineElement {
                    nodes,
                    temperature: nodes.map(|n| temperature_index[n]),
                    water: (product && moisture).then(|| nodes.map(|n| water_index[n - pan_nodes])),
                    product,
                    shape: [[0.0; 3]; 3],
                    gradient: [[0.0; 3]; 3],
                    weight_m: [0.0; 3],
                };
                for (q, (&s, &w)) in GAUSS_3.points.iter().zip(GAUSS_3.weights).enumerate() {
                    let (n, dn) = (lagrange3(s), lagrange3_derivative(s));
                    let jacobian: f64 = (0..3).map(|a| dn[a] * z[a]).sum();
                    if jacobian.is_nan() || jacobian <= 0.0 {
                        return Err(TwinError::InvalidInput(format!(
                            "column element at z = {:.3e} … {:.3e} m is degenerate",
                            z[0], z[2]
                        )));
                    }
                    element.shape[q] = n;
                    element.gradient[q] = dn.map(|d| d / jacobian);
                    element.weight_m[q] = w * jacobian;
                }
                elements.push(element);
            }
        }

        let water = scene.moisture.as_ref().map(|m| {
            let faces = half_faces(&product_z);
            let volume_m: Vec<f64> = faces.iter().map(|(a, b)| b - a).collect();
            // ∫_cell N_i dz over the product elements the cell overlaps (exact: 3 Gauss points on
            // each overlap of a quadratic).
            let cell_rows: Vec<CellRows> = faces
                .iter()
                .zip(&volume_m)
                .map(|(&(z0, z1), &v)| {
                    let mut rows: Vec<(usize, f64)> = Vec::new();
                    for e in elements.iter().filter(|e| e.product) {
                        let rows_of = e.temperature;
                        let (za, zb) = (node_z[e.nodes[0]], node_z[e.nodes[2]]);
                        let (lo, hi) = (z0.max(za), z1.min(zb));
                        if hi <= lo {
                            continue;
                        }
                        for (&s, &w) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
                            let z = 0.5 * (lo + hi) + 0.5 * (hi - lo) * s;
                            let n = lagrange3(2.0 * (z - za) / (zb - za) - 1.0);
                            for a in 0..3 {
                                let weight = n[a] * w * 0.5 * (hi - lo) / v;
                                match rows.iter_mut().find(|r| r.0 == rows_of[a]) {
                                    Some(r) => r.1 += weight,
                                    None => rows.push((rows_of[a], weight)),
                                }
                            }
                        }
                    }
                    CellRows(rows)
                })
                .collect();
            let links: Vec<WaterLink> = (0..product_nodes - 1)
                .map(|k| WaterLink {
                    a: k,
                    b: k + 1,
                    transmissibility_m: 1.0 / (product_z[k + 1] - product_z[k]),
                    area_m2: 1.0,
                    axis: 1,
                })
                .collect();
            let link_rows = links
                .iter()
                .map(|l| {
                    let mut rows: Vec<(usize, f64, f64)> = Vec::new();
                    for (side, cell) in [(0, l.a), (1, l.b)] {
                        for &(row, w) in &cell_rows[cell].0 {
                            let entry = match rows.iter_mut().find(|r| r.0 == row) {
                                Some(r) => r,
                                None => {
                                    rows.push((row, 0.0, 0.0));
                                    rows.last_mut().expect("just pushed")
                                }
                            };
                            if side == 0 {
                                entry.1 += w;
                            } else {
                                entry.2 += w;
                            }
                        }
                    }
                    rows
                })
                .collect();
            let zone = |z_lo: f64, z_hi: f64| {
                let cells: Vec<(usize, f64)> = faces
                    .iter()
                    .enumerate()
                    .filter_map(|(k, &(a, b))| {
                        let inside = b.min(z_hi) - a.max(z_lo);
                        (inside > 0.0).then_some((k, inside))
                    })
                    .collect();
                let length = cells.iter().map(|c| c.1).sum();
                (cells, length)
            };
            let dry = product_material.dry_density_kg_m3();
            ColumnWater {
                law: m.law(dry, initial_water_kg_m3, scene.evaporation.as_ref()),
                volume_m,
                cell_rows,
                links,
                link_rows,
                free_face_mass_transfer_m_s: m.free_face_mass_transfer_m_s,
                air_vapour_density_kg_m3: m.air_vapour_density_kg_m3(scene.air.temperature_c),
                tolerance_kg_m3: m.newton_tolerance_kg_m3,
                zones: moisture_zones(height).map(|(lo, hi)| zone(lo, hi)),
            }
        });

        let hob = match (&scene.hob, pan_radius) {
            (Some(h), Some(radius)) => {
                let mut weights = vec![0.0; pan_nodes];
                for e in elements.iter().filter(|e| !e.product) {
                    for q in 0..3 {
                        for a in 0..3 {
                            weights[e.temperature[a]] += e.shape[q][a] * e.weight_m[q];
                        }
                    }
                }
                let thickness: f64 = weights.iter().sum();
                let per_area = 1.0 / (std::f64::consts::PI * radius * radius);
                Some(ColumnHob {
                    control: FryingSensorControl {
                        gain_w_per_k: h.gain_w_per_k,
                        max_power_w: h.max_power_w,
                        target_k: h.target_c + ZERO_CELSIUS_K,
                    },
                    efficiency: h.efficiency,
                    power_weights: weights.iter().map(|w| per_area * w / thickness).collect(),
                    per_area,
                })
            }
            _ => None,
        };
        let prescribed_pan_k = match scene.pan {
            PanConfig::Prescribed { temperature_c } => Some(temperature_c + ZERO_CELSIUS_K),
            PanConfig::Simulated { .. } => None,
        };
        let mut model = ColumnModel {
            pan_nodes,
            node_z,
            temperature_index,
            water_index,
            unknowns,
            elements,
            pan_material,
            product_initial_mass_kg_m2: height * product_material.density_kg_m3(initial_water_kg_m3),
            product_material,
            water,
            hob,
            evaporation: scene.evaporation.as_ref().map(|e| EvaporationLaw {
                rate_constant_per_s: e.rate_constant_per_s,
                water_layer_thickness_m: e.water_layer_thickness_m,
                latent_heat_j_kg: e.latent_heat_j_kg,
            }),
            prescribed_pan_k,
            ambient_k: scene.air.temperature_c + ZERO_CELSIUS_K,
            h_w_m2k: scene.air.h_w_m2k,
            pan_bottom_h_w_m2k: scene.air.pan_bottom_h_w_m2k.unwrap_or(scene.air.h_w_m2k),
            contact,
            initial_water_kg_m3,
            band: (0, 0),
            sensor_column_in_band: false,
            rests_in_equilibrium: scene
                .moisture
                .as_ref()
                .is_none_or(|m| scene.product.initial_temperature_c < m.boiling_point_c),
            solid: scene.mechanics.as_ref().map(|m| ColumnSolid {
                bulk_pa: m.bulk_modulus_pa,
                shear: m.shear_modulus_pa.map_or(ShearModulus::Beef, ShearModulus::Constant),
                shrinkage: ProteinShrinkage {
                    full_stretch: m.protein_full_stretch,
                },
                initial_water_fraction: scene.product.water_volume_fraction,
                update_interval_s: m.update_interval_s,
                deformed_transport: m.deformed_transport,
            }),
            scene: scene.clone(),
        };
        model.band = model.bandwidth();
        model.sensor_column_in_band = model.hob.is_some() && pan_nodes <= model.band.0 + 1;
        Ok(model)
    }
}
