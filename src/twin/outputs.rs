//! What a twin reports: the one output record ([`Outputs`]) both tiers fill from a [`Reading`] of
//! themselves, and the 2D twin's probes, centre line, balances and fields.

use serde::Serialize;

use super::*;

use crate::fem::element::q9_shape;
use crate::fem::mesh::Body;
use crate::physics::energy::{EnergyBalance, EnergyLedger, WaterBalance};
use crate::physics::material::ZERO_CELSIUS_K;
use crate::physics::solid::mechanics::Shape;

/// What the twin reports after a step (°C at the edge). `None` where the twin does not model the
/// quantity: no hob and no measured power, no moisture model, no mechanics. The CSV rows of the
/// studies (which write `None` as `NaN`), the state query's JSON (`null`) and the prediction
/// payloads are all read from this one record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outputs {
    /// Time since the product was placed (s); negative during preheat.
    pub time_s: f64,
    /// Time since the hob was switched on (s).
    pub clock_s: f64,
    pub placed: bool,
    /// Pan thermocouple: bottom face at r = 0 (°C) of a simulated pan, else the measured pan
    /// temperature of the last step (the scene's prescribed one before any).
    pub pan_sensor_c: f64,
    /// Hob power (W): the simulated hob's, or with a measured pan the power the hob reported.
    pub power_w: Option<f64>,
    /// Energy the hob supplied since placement (J), from the same source as `power_w`.
    pub energy_j: Option<f64>,
    /// Core: r = 0, mid-height (10 mm above the bottom for the paper's 20 mm product) (°C).
    pub core_c: f64,
    /// r = 0, 2 mm above the bottom (°C).
    pub z2mm_c: f64,
    /// Area-weighted mean of the top face (°C).
    pub top_c: f64,
    /// The product's sensible-heat gain since placement (J), Sect. 5.3.
    pub absorbed_energy_j: f64,
    /// Energy balance residual / energy supplied since switch-on (–).
    pub energy_residual_fraction: f64,
    /// Mass lost since placement, % of the initial product mass (Sect. 5.2.2).
    pub weight_loss_pct: Option<f64>,
    /// Of which evaporated (contact, boiling, free faces) and dripped (%).
    pub evap_loss_pct: Option<f64>,
    pub drip_loss_pct: Option<f64>,
    /// Wet-basis water content of the central 20 mm core: lower 2 mm, centre, upper 3 mm (%, Sect. 3.7).
    pub moisture_lower_pct: Option<f64>,
    pub moisture_center_pct: Option<f64>,
    pub moisture_upper_pct: Option<f64>,
    /// Water balance residual / initial water (–).
    pub water_residual_fraction: Option<f64>,
    /// Reduction of the top face's area seen from above (%, Sect. 3.6).
    pub shrinkage_pct: Option<f64>,
    /// Radius of the deformed top face (m).
    pub top_radius_m: Option<f64>,
    /// Height of the deformed top face, averaged over its area (m).
    pub mean_thickness_m: Option<f64>,
}

/// What a tier reads of itself for its outputs, in SI units; [`Outputs::from_reading`] makes the
/// record of it, so that both tiers report alike.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reading {
    /// Time since switch-on (s) and the placement's (s).
    pub clock_s: f64,
    pub placed_at_s: Option<f64>,
    /// The pan sensor (K): the simulated pan's, else the measured or prescribed pan temperature
    /// (the tier's `pan_sensor_k`).
    pub pan_sensor_k: f64,
    /// The simulated hob's power (W) and its energy since placement (J).
    pub hob: Option<(f64, f64)>,
    pub core_k: f64,
    pub z2mm_k: f64,
    pub top_k: f64,
    /// The whole product's sensible-heat gain since placement (J).
    pub absorbed_j: f64,
    pub energy_residual_fraction: f64,
    pub water: Option<WaterReading>,
    pub shape: Option<Shape>,
}

/// The water part of a [`Reading`]: masses of the modelled product (kg, or kg/m² for a column:
/// only their ratios are reported).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WaterReading {
    pub initial_mass_kg: f64,
    /// Evaporated and dripped since placement.
    pub evaporated_kg: f64,
    pub dripped_kg: f64,
    /// Wet-basis water content of the three zones (%), [`moisture_zones`] order.
    pub zones_pct: [f64; 3],
    pub residual_fraction: f64,
}

/// The hob's signals as a twin received them with its inputs: what it reports of a pan it does
/// not simulate (measured-pan mode), where the model itself knows only the contact temperature.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MeasuredSignals {
    /// The last measured pan temperature (K).
    pub pan_k: Option<f64>,
    /// The last measured hob power (W).
    pub power_w: Option<f64>,
    /// The measured power integrated over the steps since switch-on and up to placement (J):
    /// each step holds its power, as it holds its pan temperature.
    pub energy_j: f64,
    pub energy_at_placement_j: f64,
}

impl WaterReading {
    /// The water lost since placement according to the tier's `ledger` (now and at placement).
    pub(crate) fn since_placement(
        initial_mass_kg: f64,
        ledger: &EnergyLedger,
        at_placement: &EnergyLedger,
        zones_pct: [f64; 3],
        residual_fraction: f64,
    ) -> WaterReading {
        WaterReading {
            initial_mass_kg,
            evaporated_kg: ledger.evaporated_kg() - at_placement.evaporated_kg(),
            dripped_kg: ledger.drip_kg - at_placement.drip_kg,
            zones_pct,
            residual_fraction,
        }
    }
}

impl MeasuredSignals {
    /// Takes a step's inputs: `dt_s` with them held.
    pub fn after_step(&mut self, dt_s: f64, inputs: &Inputs) {
        if let Some(t) = inputs.pan_temperature_k {
            self.pan_k = Some(t);
        }
        if let Some(p) = inputs.power_w {
            self.power_w = Some(p);
            self.energy_j += p * dt_s;
        }
    }

    /// The product is placed: the energy since placement starts from here.
    pub fn placed(&mut self) {
        self.energy_at_placement_j = self.energy_j;
    }
}

impl Outputs {
    /// The record of a tier's `reading` and the `signals` it was given.
    pub(crate) fn from_reading(reading: &Reading, signals: &MeasuredSignals) -> Outputs {
        let c = |k: f64| k - ZERO_CELSIUS_K;
        let r = reading;
        // The simulated hob's figures, or a measured pan's hob as it reported itself.
        let (power_w, energy_j) = match r.hob {
            Some((power, energy)) => (Some(power), Some(energy)),
            None => (
                signals.power_w,
                signals
                    .power_w
                    .map(|_| signals.energy_j - signals.energy_at_placement_j),
            ),
        };
        let water = r.water.map(|w| {
            let evap = 100.0 * w.evaporated_kg / w.initial_mass_kg;
            let drip = 100.0 * w.dripped_kg / w.initial_mass_kg;
            (evap, drip, w)
        });
        Outputs {
            time_s: r.clock_s - r.placed_at_s.unwrap_or(r.clock_s),
            clock_s: r.clock_s,
            placed: r.placed_at_s.is_some(),
            pan_sensor_c: c(r.pan_sensor_k),
            power_w,
            energy_j,
            core_c: c(r.core_k),
            z2mm_c: c(r.z2mm_k),
            top_c: c(r.top_k),
            absorbed_energy_j: r.absorbed_j,
            energy_residual_fraction: r.energy_residual_fraction,
            weight_loss_pct: water.map(|(evap, drip, _)| evap + drip),
            evap_loss_pct: water.map(|(evap, ..)| evap),
            drip_loss_pct: water.map(|(_, drip, _)| drip),
            moisture_lower_pct: water.map(|(.., w)| w.zones_pct[0]),
            moisture_center_pct: water.map(|(.., w)| w.zones_pct[1]),
            moisture_upper_pct: water.map(|(.., w)| w.zones_pct[2]),
            water_residual_fraction: water.map(|(.., w)| w.residual_fraction),
            shrinkage_pct: r.shape.map(|s| s.top_area_shrinkage_pct),
            top_radius_m: r.shape.map(|s| s.top_radius_m),
            mean_thickness_m: r.shape.map(|s| s.mean_thickness_m),
        }
    }
}

impl Twin {
    /// The product rests off the pan.
    pub fn resting(&self) -> bool {
        self.state.removed_at_s.is_some()
    }

    /// Makes this twin (a fork) a cheap look-ahead with the given numerics (docs/model.md,
    /// "forecast cadence and cost").
    pub fn look_ahead(&mut self, numerics: LookAhead) {
        self.state.look_ahead = Some(numerics);
    }

    /// Makes a look-ahead hold its shape until [`Twin::impose_displacement`] moves it: an
    /// ensemble member that follows the nominal member's shrinkage instead of solving its own.
    pub fn hold_shape(&mut self) {
        self.state.look_ahead_holds_shape = true;
    }

    /// Sets the product's displacement (m, as [`TwinState::displacement_m`]), e.g. another
    /// look-ahead's at the same time; its length must match.
    pub fn impose_displacement(&mut self, displacement_m: &[f64]) -> Result<(), TwinError> {
        if displacement_m.len() != self.state.displacement_m.len() {
            return Err(TwinError::InvalidInput(format!(
                "expected {} displacement components, got {}",
                self.state.displacement_m.len(),
                displacement_m.len()
            )));
        }
        self.state.displacement_m.copy_from_slice(displacement_m);
        self.settle_shape();
        Ok(())
    }

    /// Scales the contact conductance H_c (Eq. 24) from now on, e.g. for a forecast's range.
    pub fn set_contact_conductance_factor(&mut self, factor: f64) {
        self.state.contact_conductance_factor = factor;
        self.work.factored_for = None;
    }

    /// Points of the product's centre line r = 0 in material coordinates, from `skin_m` above the
    /// bottom to `skin_m` below the top (reference configuration), `points` of them evenly spaced:
    /// where doneness looks for the cold spot (docs/model.md, "cold spot").
    pub fn centre_line(&self, skin_m: f64, points: usize) -> CentreLine {
        let mesh = &self.model.mesh;
        let height = self.model.scene.product.height_m;
        let skin = skin_m.clamp(0.0, 0.5 * height);
        let n = points.max(2);
        let probes = (0..n)
            .map(|k| {
                let z = skin + (height - 2.0 * skin) * k as f64 / (n - 1) as f64;
                let (e, xi, eta) = mesh
                    .product_block
                    .locate(0.0, z)
                    .expect("the centre line is in the product");
                (
                    z,
                    PointProbe {
                        nodes: mesh.elements[e],
                        shape: q9_shape(xi, eta),
                    },
                )
            })
            .collect();
        CentreLine { probes }
    }

    /// Temperature (°C) and current position (m) of each point of `line`.
    pub fn centre_line_temperatures<'a>(&'a self, line: &'a CentreLine) -> impl Iterator<Item = (f64, [f64; 2])> + 'a {
        let first = self.model.mesh.product_nodes.start;
        let u = &self.state.displacement_m;
        line.probes.iter().map(move |(z, probe)| {
            let t = probe.value(&self.state.unknowns) - ZERO_CELSIUS_K;
            let uz = if u.is_empty() {
                0.0
            } else {
                probe
                    .nodes
                    .iter()
                    .zip(&probe.shape)
                    .map(|(&n, &s)| s * u[2 * (n - first) + 1])
                    .sum()
            };
            (t, [0.0, z + uz])
        })
    }

    /// The mean temperature of the product's face on the pan (°C) (of its bottom while resting).
    pub fn contact_face_c(&self) -> f64 {
        self.model
            .bottom_weights
            .iter()
            .map(|&(n, w)| w * self.state.unknowns[n])
            .sum::<f64>()
            - ZERO_CELSIUS_K
    }

    /// Energy since placement (J): supplied (the hob's electrical energy with a simulated hob,
    /// else the heat the measured pan gave through the contact) and absorbed by the product.
    pub fn energy_since_placement(&self) -> (f64, f64) {
        let s = &self.state;
        if s.placed_at_s.is_none() {
            return (0.0, 0.0);
        }
        let (l, p) = (&s.ledger, &s.ledger_at_placement);
        // The whole product's figures: a column (the 1D tier) holds a share of it, and a measured
        // pan gives that share its heat; the hob's energy is already the whole hob's.
        let scale = self.model.product_volume_scale;
        let supplied = if self.model.hob.is_some() {
            l.hob_j - p.hob_j
        } else {
            scale * (l.prescribed_contact_j - p.prescribed_contact_j)
        };
        let (_, product_j) = stored_enthalpy(&self.model, &s.moment);
        (supplied, scale * (product_j - s.product_enthalpy_at_placement_j))
    }

    /// The core temperature 1 mm below and above the probe's position (°C): the paper's
    /// uncertainty of the thermocouple's position (Sect. 5.2.1).
    pub fn core_band_c(&self) -> [f64; 2] {
        self.model
            .core_band
            .each_ref()
            .map(|p| p.value(&self.state.unknowns) - ZERO_CELSIUS_K)
    }

    /// The energy balance since switch-on.
    pub fn energy_balance(&self) -> EnergyBalance {
        let (pan_j, product_j) = stored_enthalpy(&self.model, &self.state.moment);
        self.state.ledger.balance(pan_j, product_j)
    }

    /// The current outputs.
    pub fn outputs(&self) -> Outputs {
        let s = &self.state;
        let t = &s.unknowns;
        let model = &self.model;
        let (_, product_j) = stored_enthalpy(model, &s.moment);
        let water = model.moisture.as_ref().map(|m| {
            let dry = model.product_material.dry_density_kg_m3();
            let first = model.mesh.product_nodes.start;
            let wet_basis = |zone: &(Vec<(usize, f64)>, f64)| {
                let water: f64 = zone.0.iter().map(|&(k, v)| v * model.water_at(t, first + k)).sum();
                100.0 * water / (water + dry * zone.1)
            };
            WaterReading::since_placement(
                model.product_initial_mass_kg,
                &s.ledger,
                &s.ledger_at_placement,
                [0, 1, 2].map(|k| wet_basis(&m.zones[k])),
                self.water_balance().residual_fraction,
            )
        });
        let reading = Reading {
            clock_s: s.clock_s,
            placed_at_s: s.placed_at_s,
            pan_sensor_k: self.pan_sensor_k(),
            hob: model
                .hob
                .as_ref()
                .map(|_| (s.rates.hob_w, s.ledger.hob_j - s.ledger_at_placement.hob_j)),
            core_k: model.core.value(t),
            z2mm_k: model.z2mm.value(t),
            top_k: model.top_weights.iter().map(|&(n, w)| w * t[n]).sum(),
            absorbed_j: if s.placed_at_s.is_some() {
                model.product_volume_scale * (product_j - s.product_enthalpy_at_placement_j)
            } else {
                0.0
            },
            energy_residual_fraction: self.energy_balance().residual_fraction,
            water,
            shape: model.solid.as_ref().map(|_| {
                s.shape.unwrap_or(Shape {
                    top_area_shrinkage_pct: 0.0,
                    top_radius_m: model.scene.product.radius_m,
                    max_radius_m: model.scene.product.radius_m,
                    mean_thickness_m: model.scene.product.height_m,
                    volume_ratio: 1.0,
                    min_det_f: 1.0,
                })
            }),
        };
        Outputs::from_reading(&reading, &s.signals)
    }

    /// The nodal fields now: position, temperature and (product nodes) water concentration.
    pub fn snapshot(&self) -> Vec<NodeSample> {
        let mesh = &self.model.mesh;
        let u = &self.state.unknowns;
        (0..mesh.node_count())
            .map(|node| {
                let product = mesh.product_nodes.contains(&node);
                NodeSample {
                    r_m: mesh.nodes[node][0],
                    z_m: mesh.nodes[node][1],
                    body: if product { Body::Product } else { Body::Pan },
                    temperature_c: u[node] - ZERO_CELSIUS_K,
                    water_kg_m3: if product {
                        self.model.water_at(u, node)
                    } else {
                        f64::NAN
                    },
                    displacement_r_m: self.displacement(node, 0),
                    displacement_z_m: self.displacement(node, 1),
                }
            })
            .collect()
    }

    /// The product's temperatures (°C) and current positions (m), node by node: what doneness
    /// needs (the coldest point moves as the product shrinks or is turned over).
    pub fn product_temperatures(&self) -> impl Iterator<Item = (f64, [f64; 2])> + '_ {
        let mesh = &self.model.mesh;
        mesh.product_nodes.clone().map(move |node| {
            let [r, z] = mesh.nodes[node];
            (
                self.state.unknowns[node] - ZERO_CELSIUS_K,
                [r + self.displacement(node, 0), z + self.displacement(node, 1)],
            )
        })
    }

    pub(super) fn displacement(&self, node: usize, direction: usize) -> f64 {
        let first = self.model.mesh.product_nodes.start;
        if self.state.displacement_m.is_empty() || node < first {
            0.0
        } else {
            self.state.displacement_m[2 * (node - first) + direction]
        }
    }

    /// The water balance since switch-on.
    pub fn water_balance(&self) -> WaterBalance {
        self.state
            .ledger
            .water_balance(water_mass(&self.model, &self.state.moment))
    }

    /// Overwrites the nodal temperatures (K), e.g. to start from a measured field; the time
    /// history restarts.
    pub fn set_temperatures(&mut self, temperature_k: &[f64]) -> Result<(), TwinError> {
        let nodes = self.model.mesh.node_count();
        if temperature_k.len() != nodes || temperature_k.iter().any(|t| !t.is_finite() || *t <= 0.0) {
            return Err(TwinError::InvalidInput(format!(
                "expected {} finite positive temperatures (K), got {}",
                nodes,
                temperature_k.len()
            )));
        }
        self.state.unknowns[..nodes].copy_from_slice(temperature_k);
        self.state.previous_unknowns[..nodes].copy_from_slice(temperature_k);
        self.evaluate_current()?;
        let s = &mut self.state;
        s.previous_moment.copy_from_slice(&s.moment);
        s.steps_since_restart = 0;
        s.next_step_s = self.model.scene.time.first_step_s;
        let (pan_j, product_j) = stored_enthalpy(&self.model, &s.moment);
        s.ledger = EnergyLedger {
            pan_initial_j: pan_j,
            product_initial_j: product_j,
            ..EnergyLedger::default()
        };
        s.ledger_at_placement = s.ledger;
        s.product_enthalpy_at_placement_j = product_j;
        Ok(())
    }
}
