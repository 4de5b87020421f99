//! The twin: an immutable [`Model`] built once from a scene, a cheaply cloned [`TwinState`], and a
//! work space; [`Twin::step`] advances the state by a wall-clock interval with measured or
//! emulated [`Inputs`].
//!
//! Each step solves, by Newton's method with the exact Jacobian,
//! $$ \frac{1}{\Delta t}\Big(a_0 M(T^{n+1}) + a_1 M(T^n) + a_2 M(T^{n-1})\Big) + \theta F(T^{n+1}) + (1-\theta) F(T^n) = 0 $$
//! where M_i(T) = ∫ H(T) N_i dΩ and F gathers conduction, boundary fluxes and sources; (a, θ)
//! select backward Euler, BDF2 or Crank–Nicolson.

mod assemble;
mod build;
pub mod column;
mod cook;
mod events;
mod outputs;
pub mod section;
mod solve;
mod state;
pub mod tier;

use assemble::*;
use build::*;
pub use cook::Cook;
pub use outputs::{MeasuredSignals, Outputs};
pub(crate) use outputs::{Reading, WaterReading};
pub(crate) use solve::check_step_inputs;

use std::sync::Arc;

use serde::Serialize;

use crate::fem::assembly::SparsityPattern;
use crate::fem::boundary::FaceGeometry;
use crate::fem::mesh::{Body, Mesh};
use crate::numerics::solver::{SolverError, SparseSolver, SymbolicFactorization};
use crate::physics::energy::{EnergyLedger, HeatRates};
use crate::physics::heat::{ElementHeat, HeatTables};
use crate::physics::laws::contact::ContactConductance;
use crate::physics::laws::evaporation::EvaporationLaw;
use crate::physics::laws::hob::FryingSensorControl;
use crate::physics::material::{Material, ZERO_CELSIUS_K};
use crate::physics::moisture::{LinkEnd, MoistureLaw, WaterGrid};
use crate::physics::solid::mechanics::{MechanicsError, NewtonSettings, Shape, SolidLaw, SolidModel, SolidWork};
use crate::physics::solid::shrinkage::ProteinShrinkage;
use crate::scene::{PanConfig, Scene};

/// Why the twin could not be built or advanced.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error(
        "Newton did not converge at t = {clock_s:.3} s after switch-on (step {step_s:.3e} s): largest update \
         {update_k:.3e} K-equivalent after {iterations} iterations (tolerance {tolerance_k:.1e} K), at {location}"
    )]
    NotConverged {
        clock_s: f64,
        step_s: f64,
        iterations: usize,
        update_k: f64,
        tolerance_k: f64,
        /// The unknown with the largest update, e.g. "water of the product at r = 0.00 mm, z = 0.43 mm".
        location: String,
    },
    #[error("element {element} ({body:?}) is degenerate or inverted: det J = {det_jacobian:.3e}")]
    DegenerateElement {
        element: usize,
        body: Body,
        det_jacobian: f64,
    },
    #[error(
        "water went negative at t = {clock_s:.3} s after switch-on (step {step_s:.3e} s): {water_kg_m3:.3e} kg/m³ \
         at {location}"
    )]
    NegativeWater {
        clock_s: f64,
        step_s: f64,
        water_kg_m3: f64,
        location: String,
    },
    #[error("linear solve failed at t = {clock_s:.3} s: {source}")]
    Solver { clock_s: f64, source: SolverError },
    #[error("shrinkage mechanics failed at t = {clock_s:.3} s: {source}")]
    Mechanics { clock_s: f64, source: MechanicsError },
    #[error("invalid input: {0}")]
    InvalidInput(String),
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error("the product is already placed")]
    AlreadyPlaced,
    #[error("the product is not on the pan: cannot {0}")]
    NotOnPan(&'static str),
}

impl TwinError {
    /// A step of length `step_s` from `clock_s` whose Newton iteration gave up at `newton`, its
    /// largest update at `location`.
    pub(crate) fn not_converged(
        newton: &crate::numerics::stepping::NewtonIteration,
        clock_s: f64,
        step_s: f64,
        tolerance_k: f64,
        location: String,
    ) -> TwinError {
        TwinError::NotConverged {
            clock_s: clock_s + step_s,
            step_s,
            iterations: newton.iterations,
            update_k: newton.last_update,
            tolerance_k,
            location,
        }
    }
}

/// Measured or emulated inputs, held constant over a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// Measured pan temperature (K): the contact temperature when the pan is not simulated.
    pub pan_temperature_k: Option<f64>,
    /// Measured hob power (W): drives the simulated pan instead of the control law.
    pub power_w: Option<f64>,
    /// New objective pan temperature T°_pan for the control law (K).
    pub setpoint_k: Option<f64>,
}

/// One node of a field snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NodeSample {
    pub r_m: f64,
    pub z_m: f64,
    pub body: Body,
    pub temperature_c: f64,
    /// Water concentration c_w (kg/m³); NaN in the pan.
    pub water_kg_m3: f64,
    /// Displacement of a product node (m); 0 in the pan and without mechanics.
    pub displacement_r_m: f64,
    pub displacement_z_m: f64,
}

/// Counters of the numerical work done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SolverStats {
    pub steps: usize,
    pub newton_iterations: usize,
    /// Steps whose Newton iteration failed and were retried shorter.
    pub retried_steps: usize,
    /// Calls of [`Twin::step`] that failed even after the retries: each left the twin as it was
    /// before the call (the work it did still counts in these statistics).
    pub failed_steps: usize,
    /// Steps redone with backward Euler because BDF2/Crank–Nicolson made water negative.
    pub positivity_restarts: usize,
    /// Numeric factorisations of the Newton matrix (fewer than iterations: it is reused while
    /// the iteration contracts).
    pub factorizations: usize,
    /// Equilibrium solves of the shrinkage mechanics and their Newton iterations.
    pub mechanics_solves: usize,
    pub mechanics_iterations: usize,
    /// Mechanics iterations whose tangent was indefinite (solved by LU).
    pub mechanics_indefinite: usize,
    /// Numeric factorisations of the mechanics tangent (fewer than iterations: reused while the
    /// iteration contracts).
    pub mechanics_factorizations: usize,
    /// Shrinkage updates that did not converge even in smaller growth increments: the product kept
    /// its last equilibrium shape (its shrinkage held) until a later update converged.
    pub mechanics_held: usize,
}
/// How a look-ahead ([`Twin::look_ahead`], a forecast's run of a fork) trades accuracy for speed
/// against the twin's own stepping (the scene's `[doneness]` `forecast_*` keys; docs/model.md,
/// "forecast cadence and cost").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookAhead {
    /// Largest step (s).
    pub max_step_s: f64,
    /// Newton converged this many times more loosely than the scene's tolerance (–).
    pub newton_tolerance_factor: f64,
    /// The shrinkage updated at most this often (s): the shape changes slowly, and holding it for
    /// the whole horizon would slow the heating (the product thins as it shrinks).
    pub mechanics_interval_s: f64,
}

/// A backward-Euler step is refused (and retried shorter) where it leaves water below zero by more
/// than this many water Newton tolerances: an accepted iterate may be off by about one.
const NEGATIVE_WATER_TOLERANCES: f64 = 10.0;

/// Interpolation of the temperature field at a fixed point.
#[derive(Debug, Clone)]
struct PointProbe {
    nodes: [usize; 9],
    shape: [f64; 9],
}

impl PointProbe {
    fn value(&self, field: &[f64]) -> f64 {
        self.nodes.iter().zip(&self.shape).map(|(&n, &s)| s * field[n]).sum()
    }
}

/// Points of the product's centre line (see [`Twin::centre_line`]).
#[derive(Debug, Clone)]
pub struct CentreLine {
    /// (reference height z (m), interpolation there).
    probes: Vec<(f64, PointProbe)>,
}

impl CentreLine {
    /// The points' reference heights (m), bottom to top.
    pub fn heights_m(&self) -> impl Iterator<Item = f64> + '_ {
        self.probes.iter().map(|(z, _)| *z)
    }
}

/// The hob's part of the model.
#[derive(Debug, Clone)]
struct HobModel {
    control: FryingSensorControl,
    efficiency: f64,
    sensor_node: usize,
    /// (node, ∫N dΩ / V_pan, position of (node, sensor) in the matrix when the exact Jacobian
    /// is assembled; with Cholesky the rank-one sensor column is applied by Sherman–Morrison).
    power_distribution: Vec<(usize, f64, Option<usize>)>,
    /// The share of the hob's power the modelled pan receives: 1, or the pan column's share of
    /// the pan's volume in the 1D tier ([`crate::fem::mesh::MeshSpec::column`]), where the control law
    /// still reads as the whole hob's.
    deposited_fraction: f64,
}

/// Positions of one contact face's matrix entries.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per contact face, built once
enum ContactPositions {
    /// Pan face nodes then product face nodes.
    Coupled {
        nodes: [usize; 6],
        positions: [[usize; 6]; 6],
    },
    Prescribed {
        nodes: [usize; 3],
        positions: [[usize; 3]; 3],
    },
}

/// Everything fixed for a scene: mesh, materials, boundary laws, sparsity and symbolic factorisation.
#[derive(Debug)]
pub struct Model {
    pub scene: Scene,
    pub mesh: Mesh,
    product_material: Material,
    pan_material: Option<Material>,
    pattern: SparsityPattern,
    element_positions: Vec<[[usize; 9]; 9]>,
    /// Each element's reference geometry at its Gauss points (storage is integrated on it).
    element_geometry: Vec<HeatTables>,
    /// Each face's (`mesh.faces`) and each contact's product face's reference geometry.
    face_geometry: Vec<FaceGeometry>,
    contact_geometry: Vec<FaceGeometry>,
    face_positions: Vec<[[usize; 3]; 3]>,
    contact_positions: Vec<ContactPositions>,
    symbolic: SymbolicFactorization,
    hob: Option<HobModel>,
    prescribed_pan_k: Option<f64>,
    evaporation: Option<EvaporationLaw>,
    ambient_k: f64,
    h_w_m2k: f64,
    pan_bottom_h_w_m2k: f64,
    /// The pan–product contact law (Eq. 24, or the vapour cushion).
    contact: ContactConductance,
    core: PointProbe,
    /// The core probe 1 mm below and above its position (the paper's ±1 mm, Sect. 5.2.1).
    core_band: [PointProbe; 2],
    z2mm: PointProbe,
    /// Turning the product over: each product node's value after a flip, as weights on the
    /// product nodes (local indices) of the Q9 field at its mirror point (r, H − z). On a mesh
    /// symmetric about mid-height it is a permutation.
    /// Then the same for the water's control volumes: overlap averages, conservative and
    /// positive. Built at the first flip (most runs never turn the product; it was a third of
    /// building the model).
    flip_weights: std::sync::OnceLock<(Vec<Remap>, Vec<Remap>)>,
    /// (node, weight) with Σ weight = 1: the area-weighted mean of the top face.
    top_weights: Vec<(usize, f64)>,
    /// The same for the product's bottom face (the contact).
    bottom_weights: Vec<(usize, f64)>,
    unknowns: usize,
    /// Present when the coupled system is solved by a converged splitting.
    splitting: Option<Splitting>,
    initial_water_kg_m3: f64,
    product_initial_mass_kg: f64,
    /// The whole product's volume over the modelled one: 1, or the disc over the column in the
    /// 1D tier; scales the extensive outputs (the absorbed energy) to the whole product.
    product_volume_scale: f64,
    moisture: Option<MoistureModel>,
    solid: Option<SolidPart>,
}

/// The shrinkage mechanics of a scene with `[mechanics]`.
#[derive(Debug)]
struct SolidPart {
    model: Arc<SolidModel>,
    law: SolidLaw,
    shrinkage: ProteinShrinkage,
    settings: NewtonSettings,
    deformed_transport: bool,
    /// Midpoint of each water link: (global element, ξ, η), where its transmissibility is pulled back.
    link_points: Vec<(usize, f64, f64)>,
}

/// Height of the lower and upper moisture samples (m) and the sample radius (m), Sect. 3.7.
pub const MOISTURE_LOWER_M: f64 = 0.002;
pub const MOISTURE_UPPER_M: f64 = 0.003;
pub const MOISTURE_SAMPLE_RADIUS_M: f64 = 0.010;

/// The heights (m) of the three moisture samples of a product `height_m` thick, bottom to top:
/// the lower 2 mm, the centre, the upper 3 mm (Sect. 3.7).
pub fn moisture_zones(height_m: f64) -> [(f64, f64); 3] {
    [
        (0.0, MOISTURE_LOWER_M),
        (MOISTURE_LOWER_M, height_m - MOISTURE_UPPER_M),
        (height_m - MOISTURE_UPPER_M, height_m),
    ]
}

/// Sub-matrices of the converged splitting: the temperature block and the water block of the
/// full Jacobian, with their own symbolic factorisations.
#[derive(Debug)]
struct Splitting {
    heat_pattern: SparsityPattern,
    /// Position in the full values of every entry of the temperature block, in its order.
    heat_map: Vec<usize>,
    heat_symbolic: SymbolicFactorization,
    water_pattern: SparsityPattern,
    water_map: Vec<usize>,
    water_symbolic: SymbolicFactorization,
}

/// Work buffers of the splitting.
struct SplitWork {
    heat_rhs: Vec<f64>,
    water_rhs: Vec<f64>,
    heat_values: Vec<f64>,
    heat_solver: SparseSolver,
    water_values: Vec<f64>,
    water_solver: SparseSolver,
}

/// One FE energy row reached by a water control volume.
#[derive(Debug, Clone, Copy)]
struct CellRow {
    row: usize,
    weight: f64,
    /// Positions of (row, T_k) and (row, c_k).
    at_t: usize,
    at_c: usize,
}

/// One FE energy row reached by a link's enthalpy flux.
#[derive(Debug, Clone, Copy)]
struct LinkRow {
    row: usize,
    weight_a: f64,
    weight_b: f64,
    /// Positions of (row, T_a), (row, T_b), (row, c_a), (row, c_b).
    at: [usize; 4],
}

/// The water part of the model.
#[derive(Debug)]
struct MoistureModel {
    law: MoistureLaw,
    /// Positions of the coupled 18×18 blocks of product elements.
    element_positions: Vec<Option<[[usize; 18]; 18]>>,
    drip_coefficient_m_s: f64,
    free_face_mass_transfer_m_s: f64,
    air_vapour_density_kg_m3: f64,
    tolerance_kg_m3: f64,
    /// Node-centred control volumes and links for the water.
    grid: WaterGrid,
    /// Per product node: positions of [[T,T],[T,c]],[[c,T],[c,c]] entries.
    node_positions: Vec<[[usize; 2]; 2]>,
    /// Per link: positions of the 4×4 block over [T_a, T_b, c_a, c_b].
    link_positions: Vec<[[usize; 4]; 4]>,
    /// Per control volume k: the FE energy rows its water enthalpy is spread over, with the
    /// weights ∫_cell N_i dΩ / V_k (Σ = 1), so that the water's heat capacity enters the energy
    /// equation as consistently as the Q9 conduction (lumping it at node k is not: on Q9 mid and
    /// corner nodes the rates come out 4/3 and 2/3 of the true ones).
    cell_rows: Vec<Vec<CellRow>>,
    /// Per link: the energy rows of both cells, weights in a and in b, positions of the four unknowns.
    link_rows: Vec<Vec<LinkRow>>,
    /// Lower, central and upper samples of the central 20 mm core: (local node, volume) and volume.
    zones: [(Vec<(usize, f64)>, f64); 3],
    water_dof_offset: usize,
}

impl Model {
    /// Number of unknowns: temperatures, then water concentrations when moisture is modelled.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// Which field and where an unknown is, for error messages.
    pub fn describe_unknown(&self, k: usize) -> String {
        let nodes = self.mesh.node_count();
        let (field, node) = if k < nodes {
            ("temperature", k)
        } else {
            ("water", k - nodes + self.mesh.product_nodes.start)
        };
        let body = if self.mesh.product_nodes.contains(&node) {
            "product"
        } else {
            "pan"
        };
        let [r, z] = self.mesh.nodes[node];
        format!("{field} of the {body} at r = {:.2} mm, z = {:.2} mm", r * 1e3, z * 1e3)
    }

    /// Dry solid mass of the product (kg).
    fn product_dry_mass_kg(&self) -> f64 {
        self.product_initial_mass_kg * self.product_material.dry_density_kg_m3()
            / self.product_material.density_kg_m3(self.initial_water_kg_m3)
    }

    /// Initial mass of the product (kg).
    pub fn product_initial_mass_kg(&self) -> f64 {
        self.product_initial_mass_kg
    }

    /// Water concentration (kg/m³) at a product node, from the unknowns or the fixed initial value.
    #[inline]
    pub(crate) fn water_at(&self, u: &[f64], node: usize) -> f64 {
        match &self.moisture {
            Some(m) => u[m.water_dof_offset + node - self.mesh.product_nodes.start],
            None => self.initial_water_kg_m3,
        }
    }

    fn material(&self, e: usize) -> &Material {
        match self.mesh.element_body[e] {
            Body::Pan => self.pan_material.as_ref().expect("pan elements imply a pan material"),
            Body::Product => &self.product_material,
        }
    }
}

/// The evolving state of a twin; cloning it forks the twin.
#[derive(Debug, Clone)]
pub struct TwinState {
    /// Time since the hob was switched on (s).
    pub clock_s: f64,
    /// Clock time at which the product was placed (s).
    pub placed_at_s: Option<f64>,
    /// Clock time at which the product came off the pan to rest (s): convection on every face.
    pub removed_at_s: Option<f64>,
    /// Times the product was turned over.
    pub flips: usize,
    /// Multiplies the contact conductance H_c (Eq. 24): 1, or a forecast's perturbation.
    contact_conductance_factor: f64,
    /// A look-ahead's numerics (see [`Twin::look_ahead`]).
    look_ahead: Option<LookAhead>,
    /// A look-ahead whose shape is imposed from outside ([`Twin::impose_displacement`]).
    look_ahead_holds_shape: bool,
    /// The unknowns: nodal temperatures (K) of every node, then, with the moisture model, the
    /// water concentration c_w (kg/m³) of every product node.
    pub unknowns: Vec<f64>,
    /// Objective pan temperature of the control law (K).
    pub target_k: f64,
    previous_unknowns: Vec<f64>,
    /// M(u^n) and M(u^{n−1}): enthalpy moments, then water moments.
    moment: Vec<f64>,
    previous_moment: Vec<f64>,
    /// F(T^n), for Crank–Nicolson. With an integrator that never reads it (backward Euler,
    /// BDF2) it lacks the interior conduction: see `Workspace::moments_only`.
    flux: Vec<f64>,
    last_step_s: f64,
    next_step_s: f64,
    steps_since_restart: usize,
    /// Rates at T^n and the last step's energy increments (for the BDF2-consistent ledger).
    rates: HeatRates,
    last_increment: HeatRates,
    pub ledger: EnergyLedger,
    ledger_at_placement: EnergyLedger,
    product_enthalpy_at_placement_j: f64,
    pub stats: SolverStats,
    /// Displacement (u_r, u_z) of every product node (m), with `[mechanics]`; else empty.
    pub displacement_m: Vec<f64>,
    /// The displacement of the equilibrium before (m) and the clock time between the two (s):
    /// the next solve starts from their linear extrapolation.
    previous_displacement_m: Vec<f64>,
    previous_mechanics_interval_s: f64,
    /// The growth θ per product node at which `displacement_m` is in equilibrium.
    solid_growth: Vec<f64>,
    /// The deformed shape at the last equilibrium.
    pub shape: Option<Shape>,
    /// Clock time of the last equilibrium solve (s).
    mechanics_clock_s: f64,
    /// Current node positions (m) that conduction and the product's faces see; empty while the
    /// product is undeformed or its transport is kept on the reference shape.
    current_nodes: Vec<[f64; 2]>,
    /// Counts the changes of `current_nodes` (the workspace caches their geometry).
    shape_version: u64,
    /// Pull-back factor (J C⁻¹)_dd of each water link's transmissibility; empty when undeformed.
    link_scale: Vec<f64>,
    /// Water that left each product control volume as vapour since switch-on, per reference volume
    /// (kg/m³): it leaves gas-filled pores, which do not collapse (docs/model.md).
    pub vaporised_kg_m3: Vec<f64>,
    /// The last shrinkage update failed and the product holds its last equilibrium shape.
    pub shape_held: bool,
    /// The hob's signals received with the inputs (reported for a pan not simulated).
    pub signals: MeasuredSignals,
}

struct Workspace {
    values: Vec<f64>,
    residual: Vec<f64>,
    moment: Vec<f64>,
    flux: Vec<f64>,
    history: Vec<f64>,
    candidate: Vec<f64>,
    element: ElementHeat,
    /// The sensor column u of the Jacobian (J = A + u e_sᵀ) and A⁻¹u, for Cholesky.
    power_column: Vec<f64>,
    power_column_active: bool,
    power_column_solution: Vec<f64>,
    solver: SparseSolver,
    /// The step (h, a0, θ) whose Newton matrix `solver` holds factorised; reused by the next
    /// step of the same kind while its iteration contracts (a chord iteration across steps).
    factored_for: Option<(f64, f64, f64)>,
    /// The geometry of the elements where they are now, for `state.shape_version`.
    current_geometry: Vec<HeatTables>,
    current_geometry_version: Option<u64>,
    /// The next assembly must fill `values` (the Newton matrix); false when the iteration goes on
    /// with the factorisation it has, and only the residual is needed.
    need_jacobian: bool,
    /// The next assembly is a step's last, at its converged iterate: the element kernels compute
    /// the enthalpy moments but not the conduction, whose only later use is Crank–Nicolson's
    /// history (the energy ledger's rates come from the faces, which are still evaluated).
    moments_only: bool,
    split: Option<SplitWork>,
    solid: Option<SolidWork>,
    /// The mechanics update's inputs (temperature and growth by product node) and the equilibrium
    /// it started from: made once, so that the update allocates nothing.
    solid_temperature_k: Vec<f64>,
    solid_growth: Vec<f64>,
    solid_equilibrium: Vec<f64>,
    /// Water leaving each control volume as vapour (boiling inside it, evaporation from its faces)
    /// at the last assembly (kg/s).
    vapour_rate_kg_s: Vec<f64>,
    /// Each control volume's side of its water links at the current iterate, evaluated once and
    /// shared by the volume's links.
    link_ends: Vec<LinkEnd>,
    /// The state at the start of the current [`Twin::step`] call, restored if the call fails.
    backup: Option<Box<TwinState>>,
    /// Fault injection for the tests: the substep after this many more fails.
    #[cfg(test)]
    fail_after_substeps: Option<usize>,
}

/// A digital twin of one pan and product.
pub struct Twin {
    model: Arc<Model>,
    state: TwinState,
    work: Workspace,
}

impl Twin {
    /// Builds the model of `scene` and the state at switch-on (pan and product at their initial
    /// temperatures, product not yet placed).
    pub fn new(scene: Scene) -> Result<Twin, TwinError> {
        Ok(Twin::from_model(Arc::new(Model::new(scene)?)))
    }

    /// A twin at switch-on sharing an already built model.
    pub fn from_model(model: Arc<Model>) -> Twin {
        let n = model.unknowns();
        let scene = &model.scene;
        let mut unknowns = vec![scene.product_initial_temperature_k(); n];
        if let PanConfig::Simulated {
            initial_temperature_c, ..
        } = scene.pan
        {
            for t in &mut unknowns[model.mesh.pan_nodes.clone()] {
                *t = initial_temperature_c + ZERO_CELSIUS_K;
            }
        }
        unknowns.truncate(model.mesh.node_count());
        unknowns.resize(n, model.initial_water_kg_m3);
        let target_k = model.hob.as_ref().map_or(f64::NAN, |h| h.control.target_k);
        let work = Workspace::new(&model);
        let state = TwinState {
            clock_s: 0.0,
            placed_at_s: None,
            removed_at_s: None,
            flips: 0,
            contact_conductance_factor: 1.0,
            look_ahead: None,
            look_ahead_holds_shape: false,
            previous_unknowns: unknowns.clone(),
            unknowns,
            target_k,
            moment: vec![0.0; n],
            previous_moment: vec![0.0; n],
            flux: vec![0.0; n],
            last_step_s: 0.0,
            next_step_s: scene.time.first_step_s,
            steps_since_restart: 0,
            rates: HeatRates::default(),
            last_increment: HeatRates::default(),
            ledger: EnergyLedger::default(),
            ledger_at_placement: EnergyLedger::default(),
            product_enthalpy_at_placement_j: 0.0,
            stats: SolverStats::default(),
            previous_displacement_m: Vec::new(),
            previous_mechanics_interval_s: 0.0,
            displacement_m: model
                .solid
                .as_ref()
                .map_or(Vec::new(), |sp| vec![0.0; sp.model.displacement_len()]),
            solid_growth: vec![
                1.0;
                if model.solid.is_some() {
                    model.mesh.product_nodes.len()
                } else {
                    0
                }
            ],
            shape: None,
            mechanics_clock_s: f64::NEG_INFINITY,
            current_nodes: Vec::new(),
            shape_version: 0,
            link_scale: Vec::new(),
            vaporised_kg_m3: vec![0.0; model.moisture.as_ref().map_or(0, |m| m.grid.volume_m3.len())],
            shape_held: false,
            signals: MeasuredSignals::default(),
        };
        let mut twin = Twin { model, state, work };
        twin.evaluate_current()
            .expect("elements were checked when the model was built");
        let s = &mut twin.state;
        s.previous_moment.copy_from_slice(&s.moment);
        let (pan_j, product_j) = stored_enthalpy(&twin.model, &s.moment);
        s.ledger.pan_initial_j = pan_j;
        s.ledger.product_initial_j = product_j;
        s.ledger.water_initial_kg = water_mass(&twin.model, &s.moment);
        twin
    }
    /// An independent twin with a copy of this one's state (e.g. for forecasting).
    pub fn fork(&self) -> Twin {
        let mut work = Workspace::new(&self.model);
        // The factorisation the next step may reuse: with it the fork steps exactly as this twin.
        work.solver = self.work.solver.fork();
        work.factored_for = self.work.factored_for;
        work.solid = self.work.solid.as_ref().map(SolidWork::fork);
        Twin {
            model: self.model.clone(),
            state: self.state.clone(),
            work,
        }
    }

    /// A twin of this model continuing from `state` (e.g. a copy of another twin's, kept for
    /// later): its Newton matrix is assembled afresh.
    pub fn with_state(&self, state: TwinState) -> Result<Twin, TwinError> {
        if state.unknowns.len() != self.model.unknowns() {
            return Err(TwinError::InvalidInput(format!(
                "a state of {} unknowns for a model of {}",
                state.unknowns.len(),
                self.model.unknowns()
            )));
        }
        Ok(Twin {
            model: self.model.clone(),
            state,
            work: Workspace::new(&self.model),
        })
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    pub fn state(&self) -> &TwinState {
        &self.state
    }

    /// Advances the twin by `dt_s` seconds with `inputs` held over the interval, in sub-steps
    /// graded from `first_step_s` after a discontinuity up to `max_step_s`.
    pub fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<Outputs, TwinError> {
        check_step_inputs(dt_s, inputs)?;
        // A setpoint is kept even if the step fails: the hob set it.
        if let Some(sp) = inputs.setpoint_k {
            self.state.target_k = sp;
        }
        // The state before the call, in storage kept from call to call (no allocation after the
        // first): a call that fails leaves the twin as it was, never half-stepped.
        match &mut self.work.backup {
            Some(backup) => backup.assign_from(&self.state),
            None => self.work.backup = Some(Box::new(self.state.clone())),
        }
        if let Err(e) = self.advance(dt_s, inputs) {
            let backup = self.work.backup.as_ref().expect("backed up above");
            let (stats, shape_version) = (self.state.stats, self.state.shape_version);
            self.state.assign_from(backup);
            self.state.stats = SolverStats {
                failed_steps: stats.failed_steps + 1,
                ..stats
            };
            // The geometry cached for the abandoned shape must not pass for the restored one.
            self.state.shape_version = shape_version + 1;
            return Err(e);
        }
        self.state.signals.after_step(dt_s, inputs);
        Ok(self.outputs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: a call of [`Twin::step`] that fails after some of its substeps have been accepted
    /// leaves the twin exactly as it was before the call (clock, unknowns, moments, ledger,
    /// shape), counts the failure, and keeps the work done in its statistics.
    #[test]
    fn a_call_that_fails_part_way_is_undone() {
        let scene: Scene = toml::from_str(include_str!("../../twin-config/burger-f2.toml")).unwrap();
        let mut twin = Twin::new(scene).unwrap();
        twin.preheat_and_place().unwrap();
        twin.step(30.0, &Inputs::default()).unwrap();
        let before = twin.state().clone();
        twin.work.fail_after_substeps = Some(3);
        let err = twin.step(20.0, &Inputs::default()).unwrap_err();
        assert!(matches!(err, TwinError::InvalidInput(_)), "{err}");
        let after = twin.state();
        assert_eq!(
            after.stats.steps,
            before.stats.steps + 3,
            "three substeps were accepted first"
        );
        assert_eq!(after.stats.failed_steps, before.stats.failed_steps + 1);
        assert_eq!(after.clock_s, before.clock_s);
        assert_eq!(after.unknowns, before.unknowns);
        assert_eq!(after.previous_unknowns, before.previous_unknowns);
        assert_eq!(after.moment, before.moment);
        assert_eq!(after.ledger, before.ledger);
        assert_eq!(after.displacement_m, before.displacement_m);
        assert_eq!(after.last_step_s, before.last_step_s);
        // And it steps on as if the failed call had not happened.
        twin.work.fail_after_substeps = None;
        let mut fresh = twin.with_state(before).unwrap();
        let (a, b) = (
            twin.step(20.0, &Inputs::default()).unwrap(),
            fresh.step(20.0, &Inputs::default()).unwrap(),
        );
        assert!((a.core_c - b.core_c).abs() < 1e-6, "{} against {}", a.core_c, b.core_c);
    }
}
