//! The 1D tier's own solver: heat and water through the thickness on the axis, with 3-node line
//! elements and a band LU.
//!
//! A scene with `[mesh] column = true` describes a column on the axis whose side is a symmetry
//! face: nothing varies along r, so the 2D model on it (`Twin`, one Q9 element across) is a 1D
//! model along z. This module solves that 1D model directly, per unit area of the column: the
//! same energy equation (Eq. 16, enthalpy form) on quadratic line elements (the Q9 kernels with
//! the radial direction integrated out), the same node-centred water volumes (Eqs. 13–15, 30–31)
//! with the same two-point fluxes, boiling sink and outflow laws, the contact (Eq. 24), the
//! evaporation sink (Eqs. 25–26), convection (Eq. 27) and the hob's control (Eq. 29) on the pan
//! column beneath, whose share of the hob's power is its share of the pan (per unit area:
//! ηW/(πR_pan²)). The step control, the integrators and the Newton tolerance are `Twin`'s.
//!
//! Offline runs of the 1D tier (`simulate`, the work-precision sweep) use it; the live twin, which
//! needs forks, events and doneness, runs the same column through `Twin`. The two agree to the
//! Newton tolerance (test `tests/column.rs`). Not here: the heat–water splitting (`time.coupling`;
//! the monolithic solve gives the same answer to the tolerance) and the forecasts' perturbed
//! contact conductance.
//!
//! With `[mechanics]` (a scene built in code: scene files refuse a shrinking column, which the live
//! 2D twin would solve as a narrow column), the column shrinks as the disc's axis, a plate
//! (`shape`): the growth of Eqs. 2–5 from its temperature and water, every `update_interval_s`,
//! and the stretches pull its conduction and water links back ((J C⁻¹)_zz = λ_r²/λ_z) and scale
//! its faces by λ_r². On a measured pan it follows the 2D twin's core within 0.13 °C over 900 s
//! of F2 (test `the_shrinking_column_follows_the_2d_twins_axis`).
//!
//! Unknowns: pan temperatures bottom to top, then per product node its temperature and, with the
//! moisture model, its water concentration (interleaved, so the Jacobian is a narrow band).

mod assemble;
mod build;
mod shape;
mod solve;
mod start;

use crate::fem::element::lagrange3;
use crate::numerics::solver::BandLu;
use crate::numerics::stepping::StepWeights;
use crate::physics::energy::{EnergyBalance, EnergyLedger, HeatRates, WaterBalance};
use crate::physics::laws::contact::ContactConductance;
use crate::physics::laws::evaporation::EvaporationLaw;
use crate::physics::laws::hob::FryingSensorControl;
use crate::physics::material::{Material, ZERO_CELSIUS_K};
use crate::physics::moisture::{LinkEnd, MoistureLaw, WaterLink};
use crate::physics::solid::mechanics::ShearModulus;
use crate::physics::solid::plate::PlateShape;
use crate::physics::solid::shrinkage::ProteinShrinkage;
use crate::scene::{PanConfig, Scene};
use crate::twin::{Cook, Inputs, MeasuredSignals, NodeSample, Outputs, Reading, SolverStats, TwinError, WaterReading};

/// The Jacobian being assembled, or nothing when the step reuses a factorisation.
struct Jacobian<'a> {
    band: &'a mut BandLu,
    on: bool,
}

impl Jacobian<'_> {
    #[inline]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        if self.on {
            self.band.add(i, j, v);
        }
    }
}

/// A 3-node line element: its unknowns' temperature indices, water indices (product with
/// moisture) and, per Gauss point, shape values, z-derivatives and the weight dz.
#[derive(Debug, Clone)]
struct LineElement {
    nodes: [usize; 3],
    temperature: [usize; 3],
    water: Option<[usize; 3]>,
    product: bool,
    shape: [[f64; 3]; 3],
    gradient: [[f64; 3]; 3],
    weight_m: [f64; 3],
}

/// One water volume's energy spread over the FE rows (weights ∫_cell N_i dz / V, summing to 1).
#[derive(Debug, Clone)]
struct CellRows(Vec<(usize, f64)>);

#[derive(Debug, Clone)]
struct ColumnWater {
    law: MoistureLaw,
    /// Per product node: its volume per unit area (m) and its energy rows.
    volume_m: Vec<f64>,
    cell_rows: Vec<CellRows>,
    /// Links between consecutive nodes and, per link, the FE rows with (weight of a, weight of b).
    links: Vec<WaterLink>,
    link_rows: Vec<Vec<(usize, f64, f64)>>,
    free_face_mass_transfer_m_s: f64,
    air_vapour_density_kg_m3: f64,
    tolerance_kg_m3: f64,
    /// The three moisture zones (Sect. 3.7): (cell, length inside) and the zone's length (m).
    zones: [(Vec<(usize, f64)>, f64); 3],
}

#[derive(Debug, Clone)]
struct ColumnHob {
    control: FryingSensorControl,
    efficiency: f64,
    /// Per pan node, its share of the power deposited per unit area (1/m²), summing to 1/(πR²).
    power_weights: Vec<f64>,
    /// 1/(πR_pan²) (1/m²): the power per unit area of the column per watt deposited in the pan.
    per_area: f64,
}

/// The 1D model of a column scene, built once.
#[derive(Debug, Clone)]
pub struct ColumnModel {
    scene: Scene,
    pan_nodes: usize,
    /// z of every temperature node (m), pan (z ≤ 0) then product (0 ≤ z ≤ H).
    node_z: Vec<f64>,
    /// Index of node k's temperature and, with moisture, water unknowns.
    temperature_index: Vec<usize>,
    water_index: Vec<usize>,
    unknowns: usize,
    elements: Vec<LineElement>,
    pan_material: Option<Material>,
    product_material: Material,
    water: Option<ColumnWater>,
    hob: Option<ColumnHob>,
    evaporation: Option<EvaporationLaw>,
    prescribed_pan_k: Option<f64>,
    ambient_k: f64,
    h_w_m2k: f64,
    pan_bottom_h_w_m2k: f64,
    /// The pan–product contact law (Eq. 24, or the vapour cushion).
    contact: ContactConductance,
    initial_water_kg_m3: f64,
    /// Initial product mass per unit area (kg/m²).
    product_initial_mass_kg_m2: f64,
    /// Sub- and super-diagonals of the Jacobian.
    band: (usize, usize),
    /// The product waiting off the pan is in exact equilibrium (uniform and, with water, below its
    /// boiling point): its unknowns can be frozen until placement. Otherwise it evolves insulated,
    /// as in `Twin`.
    rests_in_equilibrium: bool,
    /// The control law's sensor column lies within the band of the rest (a thin pan mesh): it
    /// goes in the matrix; else Sherman–Morrison applies it.
    sensor_column_in_band: bool,
    /// With `[mechanics]`: the product's shrinkage as the axis of a plate.
    solid: Option<ColumnSolid>,
}

/// The column's shrinkage: the disc's axis as a plate ([`crate::physics::solid::plate`]), with
/// the 2D twin's law and growth (Eqs. 2–12), re-solved every `update_interval_s` as the twin's.
#[derive(Debug, Clone)]
struct ColumnSolid {
    bulk_pa: f64,
    shear: ShearModulus,
    shrinkage: ProteinShrinkage,
    /// φ_w,0 of Eq. 3 (–).
    initial_water_fraction: f64,
    update_interval_s: f64,
    /// Heat and water see the shape (false: the shape is reported only).
    deformed_transport: bool,
}

/// The column's shape at the last plate solve, and the factors it puts on the transport.
#[derive(Debug, Clone)]
pub(super) struct ColumnShape {
    plate: PlateShape,
    /// λ_r²/λ_z = (J C⁻¹)_zz at each product element's Gauss points (element-major): the
    /// pull-back of conduction; 1 in the pan.
    conduction_scale: Vec<[f64; 3]>,
    /// The same at each water link's midpoint.
    link_scale: Vec<f64>,
    /// λ_r²: a face's current area per reference area.
    area_scale: f64,
}

impl ColumnModel {
    /// Number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// The product's footprint πR² (m²): per-unit-area figures times this are the whole product's.
    pub(super) fn footprint_m2(&self) -> f64 {
        std::f64::consts::PI * self.scene.product.radius_m.powi(2)
    }

    /// The band of the Jacobian: the widest (row − column, column − row) of every term below.
    pub(super) fn bandwidth(&self) -> (usize, usize) {
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for e in &self.elements {
            let dofs: Vec<usize> = e.temperature.iter().chain(e.water.iter().flatten()).copied().collect();
            for &i in &dofs {
                for &j in &dofs {
                    pairs.push((i, j));
                }
            }
        }
        if let Some(w) = &self.water {
            let first = self.pan_nodes;
            for (k, rows) in w.cell_rows.iter().enumerate() {
                for &(row, _) in &rows.0 {
                    pairs.push((row, self.temperature_index[first + k]));
                    pairs.push((row, self.water_index[k]));
                }
            }
            for (l, rows) in w.links.iter().zip(&w.link_rows) {
                let cols = [
                    self.temperature_index[first + l.a],
                    self.temperature_index[first + l.b],
                    self.water_index[l.a],
                    self.water_index[l.b],
                ];
                for &c in &cols {
                    pairs.push((self.water_index[l.a], c));
                    pairs.push((self.water_index[l.b], c));
                    for &(row, _, _) in rows {
                        pairs.push((row, c));
                    }
                }
            }
        }
        if self.pan_nodes > 0 {
            let (pan_top, bottom) = (self.pan_nodes - 1, self.temperature_index[self.pan_nodes]);
            pairs.extend([(pan_top, bottom), (bottom, pan_top)]);
            // The control law's sensor column is applied by Sherman–Morrison, outside the band.
        }
        pairs.iter().fold((0, 0), |(kl, ku), &(i, j)| {
            (kl.max(i.saturating_sub(j)), ku.max(j.saturating_sub(i)))
        })
    }

    pub(super) fn material(&self, product: bool) -> &Material {
        if product {
            &self.product_material
        } else {
            self.pan_material.as_ref().expect("pan elements imply a pan material")
        }
    }

    pub(super) fn top_node(&self) -> usize {
        self.node_z.len() - 1
    }

    /// Temperature (K) at height z in the product, interpolated on its element.
    pub(super) fn product_temperature_at(&self, u: &[f64], z: f64) -> f64 {
        let first = self.pan_nodes;
        let last = self.node_z.len() - 1;
        let mut e = first;
        while e + 2 < last && self.node_z[e + 2] < z {
            e += 2;
        }
        let (za, zb) = (self.node_z[e], self.node_z[e + 2]);
        let n = lagrange3((2.0 * (z - za) / (zb - za) - 1.0).clamp(-1.0, 1.0));
        (0..3).map(|a| n[a] * u[self.temperature_index[e + a]]).sum()
    }
}

/// The evolving state of a column run and its work space.
#[derive(Debug, Clone)]
pub struct ColumnTwin {
    model: ColumnModel,
    clock_s: f64,
    placed_at_s: Option<f64>,
    target_k: f64,
    unknowns: Vec<f64>,
    previous_unknowns: Vec<f64>,
    moment: Vec<f64>,
    previous_moment: Vec<f64>,
    flux: Vec<f64>,
    rates: HeatRates,
    last_increment: HeatRates,
    ledger: EnergyLedger,
    ledger_at_placement: EnergyLedger,
    product_enthalpy_at_placement_j_m2: f64,
    last_step_s: f64,
    next_step_s: f64,
    steps_since_restart: usize,
    stats: SolverStats,
    /// The hob's signals received with the inputs (reported for a pan not simulated).
    signals: MeasuredSignals,
    // Work space: the Jacobian's factors and the (h, a₀, θ) they were computed for.
    matrix: BandLu,
    factored_for: Option<(f64, f64, f64)>,
    work_moment: Vec<f64>,
    work_flux: Vec<f64>,
    residual: Vec<f64>,
    history: Vec<f64>,
    candidate: Vec<f64>,
    /// Per product node, its side of the water links (evaluated once per assembly).
    link_ends: Vec<LinkEnd>,
    /// The control law's Jacobian column (zero below the pan) and A⁻¹ of it, when active.
    power_column: Vec<f64>,
    power_column_solution: Vec<f64>,
    power_column_active: bool,
    /// Water each product node's volume lost as vapour since the start (kg per m³ of its
    /// reference volume): its pores keep their volume (Eq. 3 counts the liquid lost only).
    vaporised_kg_m3: Vec<f64>,
    /// Each product node's vapour leaving at the last assembly (kg/(m² s)).
    vapour_rate_kg_m2s: Vec<f64>,
    /// The shape with `[mechanics]`, and the clock of its last solve (s).
    shape: Option<ColumnShape>,
    mechanics_clock_s: f64,
    /// Clock time the product came off the pan to rest (s): convection on both faces.
    removed_at_s: Option<f64>,
    /// Multiplies the contact conductance H_c (Eq. 24): 1, or a forecast's perturbation.
    contact_factor: f64,
    /// A look-ahead's numerics, as `Twin::look_ahead`.
    look_ahead: Option<crate::twin::LookAhead>,
}

impl ColumnTwin {
    /// A column at switch-on: pan and product at their initial temperatures, the product off the pan.
    pub fn new(model: ColumnModel) -> ColumnTwin {
        let n = model.unknowns;
        let mut unknowns = vec![0.0; n];
        let pan_initial_k = match model.scene.pan {
            PanConfig::Simulated {
                initial_temperature_c, ..
            } => initial_temperature_c + ZERO_CELSIUS_K,
            PanConfig::Prescribed { .. } => f64::NAN,
        };
        for k in 0..model.node_z.len() {
            unknowns[model.temperature_index[k]] = if k < model.pan_nodes {
                pan_initial_k
            } else {
                model.scene.product_initial_temperature_k()
            };
        }
        for &w in &model.water_index {
            unknowns[w] = model.initial_water_kg_m3;
        }
        let (kl, ku) = model.band;
        let target_k = model.hob.as_ref().map_or(f64::NAN, |h| h.control.target_k);
        let mut twin = ColumnTwin {
            clock_s: 0.0,
            placed_at_s: None,
            target_k,
            previous_unknowns: unknowns.clone(),
            unknowns,
            moment: vec![0.0; n],
            previous_moment: vec![0.0; n],
            flux: vec![0.0; n],
            rates: HeatRates::default(),
            last_increment: HeatRates::default(),
            ledger: EnergyLedger::default(),
            ledger_at_placement: EnergyLedger::default(),
            product_enthalpy_at_placement_j_m2: 0.0,
            last_step_s: 0.0,
            next_step_s: model.scene.time.first_step_s,
            steps_since_restart: 0,
            stats: SolverStats::default(),
            signals: MeasuredSignals::default(),
            matrix: BandLu::new(n, kl, ku),
            factored_for: None,
            work_moment: vec![0.0; n],
            work_flux: vec![0.0; n],
            residual: vec![0.0; n],
            history: vec![0.0; n],
            candidate: vec![0.0; n],
            link_ends: vec![LinkEnd::default(); model.water_index.len()],
            power_column: vec![0.0; n],
            power_column_solution: vec![0.0; n],
            power_column_active: false,
            vaporised_kg_m3: vec![0.0; model.water_index.len()],
            vapour_rate_kg_m2s: vec![0.0; model.water_index.len()],
            shape: None,
            mechanics_clock_s: f64::NEG_INFINITY,
            removed_at_s: None,
            contact_factor: 1.0,
            look_ahead: None,
            model,
        };
        twin.evaluate_current();
        twin.previous_moment.copy_from_slice(&twin.moment);
        let (pan_j, product_j) = twin.stored_enthalpy();
        twin.ledger.pan_initial_j = pan_j;
        twin.ledger.product_initial_j = product_j;
        twin.ledger.water_initial_kg = twin.water_mass();
        twin
    }

    /// Pan and product enthalpy per unit area (J/m²) of the last accepted state.
    pub(super) fn stored_enthalpy(&self) -> (f64, f64) {
        let m = &self.model;
        let mut pan = 0.0;
        let mut product = 0.0;
        for (k, &t) in m.temperature_index.iter().enumerate() {
            if k < m.pan_nodes {
                pan += self.moment[t];
            } else {
                product += self.moment[t];
            }
        }
        (pan, product)
    }

    /// Water in the product per unit area (kg/m²).
    pub(super) fn water_mass(&self) -> f64 {
        self.model.water_index.iter().map(|&w| self.moment[w]).sum()
    }

    pub(super) fn evaluate_current(&mut self) {
        let evaluate = StepWeights {
            a0: 0.0,
            a1: 0.0,
            a2: 0.0,
            theta: 1.0,
        };
        let u = std::mem::take(&mut self.unknowns);
        self.rates = self.assemble(&u, evaluate, 1.0, &Inputs::default(), false, false);
        self.factored_for = None;
        self.unknowns = u;
        self.moment.copy_from_slice(&self.work_moment);
        self.flux.copy_from_slice(&self.work_flux);
    }

    /// Puts the product on the pan: contact, evaporation and the product's faces start, and the
    /// time integration restarts (as `Twin::place_product`).
    pub fn place_product(&mut self) -> Result<(), TwinError> {
        if self.placed_at_s.is_some() {
            return Err(TwinError::AlreadyPlaced);
        }
        self.placed_at_s = Some(self.clock_s);
        self.steps_since_restart = 0;
        self.next_step_s = self.model.scene.time.first_step_s;
        self.ledger_at_placement = self.ledger;
        self.signals.placed();
        self.product_enthalpy_at_placement_j_m2 = self.stored_enthalpy().1;
        self.evaluate_current();
        Ok(())
    }

    /// Preheats the pan as the scene's hob says, then places the product
    /// ([`Cook::preheat_and_place`]).
    pub fn preheat_and_place(&mut self) -> Result<(), TwinError> {
        Cook::preheat_and_place(self)
    }

    pub(super) fn pan_sensor_k(&self) -> f64 {
        if self.model.pan_nodes > 0 {
            self.unknowns[0]
        } else {
            self.signals.pan_k.or(self.model.prescribed_pan_k).unwrap_or(f64::NAN)
        }
    }

    pub(super) fn is_water(&self, k: usize) -> bool {
        k >= self.model.pan_nodes && self.model.water.is_some() && (k - self.model.pan_nodes) % 2 == 1
    }

    pub(super) fn describe_unknown(&self, k: usize) -> String {
        let m = &self.model;
        if k < m.pan_nodes {
            return format!("temperature of the pan column at z = {:.2} mm", 1e3 * m.node_z[k]);
        }
        let per_node = if m.water.is_some() { 2 } else { 1 };
        let node = m.pan_nodes + (k - m.pan_nodes) / per_node;
        let what = if self.is_water(k) { "water" } else { "temperature" };
        format!("{what} of the product column at z = {:.2} mm", 1e3 * m.node_z[node])
    }

    /// The outputs now, as `Twin::outputs` gives them for a column (the product's energies scaled
    /// from the column to the whole product).
    pub fn outputs(&self) -> Outputs {
        let m = &self.model;
        let u = &self.unknowns;
        let water = m.water.as_ref().map(|w| {
            let dry = m.product_material.dry_density_kg_m3();
            let wet_basis = |(cells, length): &(Vec<(usize, f64)>, f64)| {
                let water: f64 = cells.iter().map(|&(k, v)| v * u[m.water_index[k]]).sum();
                100.0 * water / (water + dry * length)
            };
            WaterReading::since_placement(
                m.product_initial_mass_kg_m2,
                &self.ledger,
                &self.ledger_at_placement,
                [0, 1, 2].map(|k| wet_basis(&w.zones[k])),
                self.water_balance().residual_fraction,
            )
        });
        let reading = Reading {
            clock_s: self.clock_s,
            placed_at_s: self.placed_at_s,
            pan_sensor_k: self.pan_sensor_k(),
            hob: m
                .hob
                .as_ref()
                .map(|_| (self.rates.hob_w, self.ledger.hob_j - self.ledger_at_placement.hob_j)),
            core_k: m.product_temperature_at(u, m.scene.core_probe_height_m()),
            z2mm_k: m.product_temperature_at(u, m.scene.probes.near_contact_height_m),
            top_k: u[m.temperature_index[m.top_node()]],
            absorbed_j: if self.placed_at_s.is_some() {
                m.footprint_m2() * (self.stored_enthalpy().1 - self.product_enthalpy_at_placement_j_m2)
            } else {
                0.0
            },
            energy_residual_fraction: self.energy_balance().residual_fraction,
            water,
            shape: self.shape(),
        };
        Outputs::from_reading(&reading, &self.signals)
    }

    /// The energy balance since switch-on of the column under the whole product's footprint
    /// (J; the column's per unit area × πR²).
    pub fn energy_balance(&self) -> EnergyBalance {
        let (pan, product) = self.stored_enthalpy();
        self.ledger.balance(pan, product).scaled(self.model.footprint_m2())
    }

    /// The water balance since switch-on, scaled to the whole product (kg).
    pub fn water_balance(&self) -> WaterBalance {
        self.ledger
            .water_balance(self.water_mass())
            .scaled(self.model.footprint_m2())
    }

    /// The fields along the axis now.
    pub fn snapshot(&self) -> Vec<NodeSample> {
        let m = &self.model;
        (0..m.node_z.len())
            .map(|k| NodeSample {
                r_m: 0.0,
                z_m: m.node_z[k],
                body: if k < m.pan_nodes {
                    crate::fem::mesh::Body::Pan
                } else {
                    crate::fem::mesh::Body::Product
                },
                temperature_c: self.unknowns[m.temperature_index[k]] - ZERO_CELSIUS_K,
                water_kg_m3: if k < m.pan_nodes {
                    f64::NAN
                } else {
                    m.water_index
                        .get(k - m.pan_nodes)
                        .map_or(m.initial_water_kg_m3, |&w| self.unknowns[w])
                },
                displacement_r_m: 0.0,
                displacement_z_m: 0.0,
            })
            .collect()
    }

    pub fn stats(&self) -> SolverStats {
        self.stats
    }
}

impl Cook for ColumnTwin {
    fn scene(&self) -> &Scene {
        &self.model.scene
    }
    fn pan_sensor_k(&self) -> f64 {
        ColumnTwin::pan_sensor_k(self)
    }
    fn target_k(&self) -> f64 {
        self.target_k
    }
    fn place_product(&mut self) -> Result<(), TwinError> {
        ColumnTwin::place_product(self)
    }
    fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<Outputs, TwinError> {
        ColumnTwin::step(self, dt_s, inputs)?;
        Ok(self.outputs())
    }
    fn outputs(&self) -> Outputs {
        ColumnTwin::outputs(self)
    }
    fn clock_s(&self) -> f64 {
        self.clock_s
    }
    fn stats(&self) -> SolverStats {
        self.stats
    }
    fn unknowns(&self) -> usize {
        self.model.unknowns()
    }
    fn energy_balance(&self) -> EnergyBalance {
        ColumnTwin::energy_balance(self)
    }
    fn water_balance(&self) -> Option<WaterBalance> {
        self.model.water.is_some().then(|| ColumnTwin::water_balance(self))
    }
    fn shape(&self) -> Option<crate::physics::solid::mechanics::Shape> {
        ColumnTwin::shape(self)
    }
    fn snapshot(&self) -> Vec<NodeSample> {
        ColumnTwin::snapshot(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The assembled Jacobian against central differences of the residual, at a cooking state
    /// with every term active (boiling, both evaporations, the control law in its proportional
    /// range, water gradients).
    #[test]
    fn the_jacobian_matches_finite_differences() {
        jacobian_matches_finite_differences(false);
    }

    /// The same with the plate's shape pulling conduction, links and faces back.
    #[test]
    fn the_jacobian_matches_finite_differences_on_the_shrunk_column() {
        jacobian_matches_finite_differences(true);
    }

    fn jacobian_matches_finite_differences(shrinking: bool) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/twin-config/burger-f5.toml");
        let mut scene = Scene::load(std::path::Path::new(path)).unwrap();
        scene.mesh.column = true;
        if !shrinking {
            scene.mechanics = None;
        }
        let mut twin = ColumnTwin::new(ColumnModel::new(&scene).unwrap());
        twin.preheat_and_place().unwrap();
        twin.step(240.0, &Inputs::default()).unwrap();
        if shrinking {
            let shape = twin.shape().expect("a shape after 240 s");
            assert!(shape.top_area_shrinkage_pct > 1.0, "{shape:?}");
        }
        let u = twin.unknowns.clone();
        let (weights, h) = (
            StepWeights::choose(crate::numerics::stepping::Integrator::Bdf2, 3, 1.2),
            1.5,
        );
        let residual = |twin: &mut ColumnTwin, u: &[f64]| {
            twin.assemble(u, weights, h, &Inputs::default(), false, false);
            twin.residual.clone()
        };
        twin.assemble(&u, weights, h, &Inputs::default(), false, true);
        let (n, matrix) = (u.len(), twin.matrix.clone());
        let column: Vec<f64> = twin.power_column.clone();
        assert!(
            twin.model.sensor_column_in_band,
            "a one-element pan's sensor column is in the band"
        );
        let hob = scene.hob.as_ref().unwrap();
        assert!(
            twin.rates.hob_w > 0.0 && twin.rates.hob_w < hob.max_power_w,
            "the control law is proportional here"
        );
        let mut worst = 0.0f64;
        for j in 0..n {
            let step = if twin.is_water(j) { 1e-3 } else { 1e-4 };
            let (mut up, mut down) = (u.clone(), u.clone());
            up[j] += step;
            down[j] -= step;
            let (rp, rm) = (residual(&mut twin, &up), residual(&mut twin, &down));
            for i in 0..n {
                let fd = (rp[i] - rm[i]) / (2.0 * step);
                let exact = matrix.get(i, j)
                    + if j == 0 && twin.power_column_active {
                        column[i]
                    } else {
                        0.0
                    };
                let scale = (0..n).map(|k| matrix.get(i, k).abs()).fold(1e-12, f64::max);
                let error = (fd - exact).abs() / scale;
                worst = worst.max(error);
                assert!(error < 1e-5, "J[{i},{j}] = {exact} vs finite differences {fd}");
            }
        }
        println!("largest relative Jacobian error {worst:.2e}");
    }
}
