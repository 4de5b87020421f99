//! The sections of a scene file: product, pan, hob, contact, evaporation, air, moisture,
//! mechanics, mesh, time and probes, each with its units and its equation.

use serde::{Deserialize, Serialize};

use crate::fem::mesh::MeshSpec;
use crate::numerics::solver::LinearSolverKind;
pub use crate::numerics::stepping::Integrator;
use crate::physics::laws::contact::{ContactConductance, VapourCushion, GRAVITY_M_S2};
use crate::physics::material::{Material, ZERO_CELSIUS_K};
use crate::physics::moisture::{saturated_vapour_density, BoilingLaw, MoistureLaw, WaterTransport};
use crate::physics::swelling::SwellingFlow;
use crate::physics::vapour::VapourDiffusion;
use crate::physics::whc::WaterHoldingCapacity;

/// The burger's shrinking solid: a nearly incompressible neo-Hookean matrix (Eq. 9) with the
/// growth F_w F_p = J_M^{1/3} λ(T) I (Eqs. 2–6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MechanicsConfig {
    /// K, bulk modulus of Eq. 9 (Pa); the paper does not give it (docs/model.md).
    pub bulk_modulus_pa: f64,
    /// λ_s, the stretch of fully denatured protein of Eq. 6 (–), Table 1: 0.8 (fitted there).
    pub protein_full_stretch: f64,
    /// A constant shear modulus G′ (Pa) instead of the beef fit of Eq. 33.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shear_modulus_pa: Option<f64>,
    /// Newton converges when the largest displacement update is below this (m).
    #[serde(default = "mechanics_tolerance")]
    pub newton_tolerance_m: f64,
    /// Simulated time between equilibrium solves (s): the solid is quasi-static and hyperelastic,
    /// so a solve depends only on the fields at that moment; between solves the shape is the last one.
    #[serde(default = "mechanics_interval")]
    pub update_interval_s: f64,
    /// Heat and water see the deformed product (conduction, diffusion and boundary areas on the
    /// current shape); false keeps them on the undeformed one (one-way coupling, for comparison).
    #[serde(default = "yes")]
    pub deformed_transport: bool,
}

fn yes() -> bool {
    true
}

fn mechanics_tolerance() -> f64 {
    1e-6
}

fn mechanics_interval() -> f64 {
    5.0
}

/// Positions of the product's thermocouples on the axis (Sect. 3.5). The paper's fit allowed for
/// ±1 mm of uncertainty in them (Sect. 5.2.1), so they are scene values, not constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Height of the core thermocouple above the product's bottom (m); default: mid-height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub core_height_m: Option<f64>,
    /// Height of the near-contact thermocouple above the product's bottom (m); default 2 mm.
    #[serde(default = "two_mm")]
    pub near_contact_height_m: f64,
}

fn two_mm() -> f64 {
    0.002
}

impl Default for ProbeConfig {
    fn default() -> Self {
        ProbeConfig {
            core_height_m: None,
            near_contact_height_m: two_mm(),
        }
    }
}

/// The product cylinder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProductConfig {
    pub material: MaterialConfig,
    /// Radius (m); the paper's products are 100 mm across.
    pub radius_m: f64,
    /// Height (m); 20 mm in the paper.
    pub height_m: f64,
    /// Uniform initial temperature (°C); 23.4 °C in the paper (Sect. 4).
    pub initial_temperature_c: f64,
    /// Initial water volume fraction φ_w,0 (–), Eq. 1.
    pub water_volume_fraction: f64,
}

/// Thermal material law of the product (Eqs. 17–23).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MaterialConfig {
    /// Protein solid + water, Eqs. 17–22.
    Meat {
        /// ρ̄_p (kg/m³), Table 1: 1330.
        solid_density_kg_m3: f64,
        /// g of Eq. 22 (–), Table 1: 0.
        conductivity_g: f64,
        /// k_w of the water in the mixture (Eqs. 19, 22): `table-1` (default) or `choi-okos`.
        #[serde(default, skip_serializing_if = "WaterConductivity::is_table_1")]
        water_conductivity: WaterConductivity,
    },
    /// Water properties only, Eq. 23.
    Gel {
        /// k_w = k_eff of Eq. 23: `table-1` (default) or `choi-okos`.
        #[serde(default, skip_serializing_if = "WaterConductivity::is_table_1")]
        water_conductivity: WaterConductivity,
    },
    /// Constant properties.
    Constant {
        density_kg_m3: f64,
        specific_heat_j_kgk: f64,
        conductivity_w_mk: f64,
    },
}

/// The thermal conductivity of the product's liquid water, k_w (W/(m K)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum WaterConductivity {
    /// Table 1's constant 0.57 W/(m K): the paper's model.
    #[default]
    #[serde(rename = "table-1")]
    Table1,
    /// Choi and Okos's correlation k_w(T), which Table 1 cites, in full: 0.60 W/(m K) at 20 °C,
    /// 0.68 at 100 °C (docs/model.md, "Heat").
    #[serde(rename = "choi-okos")]
    ChoiOkos,
}

impl WaterConductivity {
    fn is_table_1(&self) -> bool {
        *self == WaterConductivity::Table1
    }

    /// k_w(θ) = c₀ + c₁θ + c₂θ² (W/(m K), θ in °C).
    pub fn coefficients_w_mk(self) -> [f64; 3] {
        use crate::physics::material::water;
        match self {
            WaterConductivity::Table1 => water::CONDUCTIVITY_TABLE_1_W_MK,
            WaterConductivity::ChoiOkos => water::CONDUCTIVITY_CHOI_OKOS_W_MK,
        }
    }
}

impl MaterialConfig {
    /// The material law for a product whose initial water volume fraction is `phi_w0`.
    pub fn material(&self, phi_w0: f64) -> Material {
        match *self {
            MaterialConfig::Meat {
                solid_density_kg_m3,
                conductivity_g,
                water_conductivity,
            } => Material::Meat {
                dry_density_kg_m3: (1.0 - phi_w0) * solid_density_kg_m3,
                conductivity_g,
                water_conductivity_w_mk: water_conductivity.coefficients_w_mk(),
            },
            MaterialConfig::Gel { water_conductivity } => Material::Gel {
                dry_density_kg_m3: (1.0 - phi_w0) * crate::physics::material::water::DENSITY_KG_M3,
                water_conductivity_w_mk: water_conductivity.coefficients_w_mk(),
            },
            MaterialConfig::Constant {
                density_kg_m3,
                specific_heat_j_kgk,
                conductivity_w_mk,
            } => Material::Constant {
                density_kg_m3,
                specific_heat_j_kgk,
                conductivity_w_mk,
            },
        }
    }
}

/// The pan: simulated (a conducting disc heated by the hob) or a prescribed contact temperature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PanConfig {
    Simulated {
        /// Radius (m); 105 mm in the paper.
        radius_m: f64,
        /// Thickness (m); 5 mm in the paper.
        thickness_m: f64,
        /// ρ (kg/m³).
        density_kg_m3: f64,
        /// c_p (J/(kg K)).
        specific_heat_j_kgk: f64,
        /// k (W/(m K)).
        conductivity_w_mk: f64,
        /// Uniform temperature when the hob is switched on (°C); 25 °C (Sect. 4).
        initial_temperature_c: f64,
    },
    /// The product's bottom face sees a pan at a fixed temperature through H_c (no pan simulated).
    Prescribed {
        /// Pan surface temperature (°C).
        temperature_c: f64,
    },
}

impl PanConfig {
    /// The simulated pan's material (Table 1 constants); `None` for a prescribed pan.
    pub fn material(&self) -> Option<Material> {
        match *self {
            PanConfig::Simulated {
                density_kg_m3,
                specific_heat_j_kgk,
                conductivity_w_mk,
                ..
            } => Some(Material::Constant {
                density_kg_m3,
                specific_heat_j_kgk,
                conductivity_w_mk,
            }),
            PanConfig::Prescribed { .. } => None,
        }
    }
}

/// The induction hob with its frying-sensor control law (Eq. 29).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HobConfig {
    /// T°_pan, objective temperature (°C): 140 (F2) or 210 (F5), Table 1.
    pub target_c: f64,
    /// K, controller gain (W/K), Table 1: 84.
    pub gain_w_per_k: f64,
    /// W_max, maximum hob power (W), Table 1: 2200.
    pub max_power_w: f64,
    /// Fraction of the electrical power deposited in the pan (–); 1 = the paper's model.
    #[serde(default = "one")]
    pub efficiency: f64,
    /// Preheat of the empty pan before the product is placed (s); ≈110 s (Sect. 3.5).
    pub preheat_s: f64,
    /// If set, the product is placed as soon as the sensor is within this band of the target (°C),
    /// and at the latest after `preheat_s`.
    #[serde(default)]
    pub preheat_within_c: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// How the contact conducts ([`ContactConfig::model`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// The paper's constant H_c (Eq. 24).
    #[default]
    Constant,
    /// The product on a film of its own steam, H(ΔT) with no fitted parameter
    /// ([`crate::physics::laws::contact`]).
    VapourCushion,
}

impl ContactModel {
    fn is_constant(&self) -> bool {
        *self == ContactModel::Constant
    }
}

/// H_w of the vapour cushion without its own key (W/(m² K)): the order of nucleate boiling of
/// water at a few kelvin of superheat (Rohsenow's correlation, docs/research/issue-21-contact-boiling.md).
pub const DEFAULT_WET_LIMIT_W_M2K: f64 = 1.0e4;

/// The pan–product contact (Eq. 24).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// `constant` (the paper's H_c) or `vapour_cushion` (the product on a film of its own steam).
    #[serde(default, skip_serializing_if = "ContactModel::is_constant")]
    pub model: ContactModel,
    /// H_c, thermal conductance of the contact (W/(m² K)), Table 1: 200 (fitted): the `constant`
    /// model's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conductance_w_m2k: Option<f64>,
    /// H_w, the `vapour_cushion`'s conductance where the film vanishes (W/(m² K)), in series with
    /// the film's; default [`DEFAULT_WET_LIMIT_W_M2K`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wet_limit_w_m2k: Option<f64>,
}

impl ContactConfig {
    /// The contact law for a product of radius `radius_m`, height `height_m` and density
    /// `density_kg_m3` whose face evaporates at `boiling_point_c` (°C) with latent heat
    /// `latent_heat_j_kg`: the cushion carries the product's weight per area, ρ g H.
    pub fn law(
        &self,
        radius_m: f64,
        height_m: f64,
        density_kg_m3: f64,
        boiling_point_c: f64,
        latent_heat_j_kg: f64,
    ) -> ContactConductance {
        match self.model {
            // Validation requires H_c for the constant model.
            ContactModel::Constant => ContactConductance::Constant(self.conductance_w_m2k.unwrap_or(f64::NAN)),
            ContactModel::VapourCushion => ContactConductance::VapourCushion {
                cushion: VapourCushion {
                    load_pa: density_kg_m3 * GRAVITY_M_S2 * height_m,
                    radius_m,
                    latent_heat_j_kg,
                    boiling_point_k: boiling_point_c + ZERO_CELSIUS_K,
                    wet_limit_w_m2k: self.wet_limit_w_m2k.unwrap_or(DEFAULT_WET_LIMIT_W_M2K),
                },
                factor: 1.0,
            },
        }
    }
}

/// The evaporation heat sink at the contact, q = σ ρ̄_w L e f_v(T_surf) (Eqs. 25–26).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaporationConfig {
    /// σ_evap, evaporation rate constant (1/s), Table 1: 1.604·10⁻³.
    pub rate_constant_per_s: f64,
    /// e, thickness of the liquid water layer (m); not given in the paper (docs/model.md).
    pub water_layer_thickness_m: f64,
    /// L_evap, latent heat (J/kg), Table 1: 2.26·10⁶.
    #[serde(default = "latent_heat")]
    pub latent_heat_j_kg: f64,
}

fn latent_heat() -> f64 {
    DEFAULT_LATENT_HEAT_J_KG
}

/// The surrounding air (Eq. 27).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirConfig {
    /// T_amb (°C), Table 1: 25.
    pub temperature_c: f64,
    /// h on every exposed face (W/(m² K)), Table 1: 5.
    pub h_w_m2k: f64,
    /// h on the pan's bottom face (W/(m² K)) if it differs from `h_w_m2k` (hob glass).
    #[serde(default)]
    pub pan_bottom_h_w_m2k: Option<f64>,
}

/// Which water-holding-capacity fit of Eq. 30 applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WhcCurve {
    Meat,
    Gel,
}

impl WhcCurve {
    pub fn law(self) -> WaterHoldingCapacity {
        match self {
            WhcCurve::Meat => WaterHoldingCapacity::MEAT,
            WhcCurve::Gel => WaterHoldingCapacity::GEL,
        }
    }
}

/// The water transport a scene chooses ([`MoistureConfig::transport`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransportKind {
    /// Eq. 15: diffusion with D_w toward c_eq(T).
    #[default]
    Diffusion,
    /// Darcy flow under the swelling pressure (physics::swelling).
    SwellingPressure,
}

impl TransportKind {
    fn is_diffusion(&self) -> bool {
        *self == TransportKind::Diffusion
    }
}

/// Water in the product.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoistureConfig {
    /// What moves the liquid water: `diffusion` (the paper, Eq. 15) or `swelling_pressure`.
    #[serde(default, skip_serializing_if = "TransportKind::is_diffusion")]
    pub transport: TransportKind,
    /// D_w, water diffusivity (m²/s), Table 1: 2.104·10⁻⁹: the `diffusion` transport's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diffusivity_m2_s: Option<f64>,
    /// The `swelling_pressure` transport's: Darcy flow under the matrix's swelling pressure
    /// ([`SwellingFlow`]; docs/model.md, "water transport").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swelling_pressure: Option<SwellingFlow>,
    /// Vapour diffusion through the gas-filled pores, which carries latent heat from hot to cold
    /// (evaporation–condensation, [`VapourDiffusion`]); absent in the paper's model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vapour_diffusion: Option<VapourDiffusion>,
    /// The WHC fit of Eq. 30 (`meat` or `gel`).
    pub whc: WhcCurve,
    /// Dripping at the side, j = k_d (c_w − c_eq)⁺ (m/s); Eq. 28 gives no closure (docs/model.md).
    /// 0 = no dripping (the gel, Sect. 5.2.3).
    pub drip_coefficient_m_s: f64,
    /// h_m, vapour mass-transfer coefficient of the free faces (m/s), Table 1: 1.688·10⁻³.
    pub free_face_mass_transfer_m_s: f64,
    /// Relative humidity of the air for free-face evaporation (–); not in the paper.
    #[serde(default = "half")]
    pub air_relative_humidity: f64,
    /// T_b (°C), at P_amb = 101 kPa (Table 1).
    #[serde(default = "hundred")]
    pub boiling_point_c: f64,
    /// β, relaxation rate of boiling (kg/(m³ s K)).
    #[serde(default = "boiling_rate")]
    pub boiling_rate_kg_m3sk: f64,
    /// c_δ: below about this concentration the sinks fade out (kg/m³).
    #[serde(default = "dry_out")]
    pub dry_out_kg_m3: f64,
    /// Newton converges when the largest water update is below this (kg/m³).
    #[serde(default = "water_tolerance")]
    pub newton_tolerance_kg_m3: f64,
}

/// L_evap, latent heat of vaporisation (J/kg), Table 1: also the water's without an
/// `[evaporation]` section.
pub(crate) const DEFAULT_LATENT_HEAT_J_KG: f64 = 2.26e6;

impl MoistureConfig {
    /// The vapour density of the air the free faces evaporate into (kg/m³): the relative
    /// humidity times the saturated density at the air's temperature (°C).
    pub fn air_vapour_density_kg_m3(&self, air_temperature_c: f64) -> f64 {
        self.air_relative_humidity * saturated_vapour_density(air_temperature_c + ZERO_CELSIUS_K).0
    }

    /// The water transport law of this section for a product of dry density `dry_density_kg_m3`
    /// and initial water `initial_water_kg_m3` (Eqs. 13–15, 30–31): the boiling sink smoothed by
    /// [`BOILING_SMOOTHING_K`](crate::physics::moisture::BOILING_SMOOTHING_K), the latent heat of
    /// the scene's evaporation.
    pub fn law(
        &self,
        dry_density_kg_m3: f64,
        initial_water_kg_m3: f64,
        evaporation: Option<&EvaporationConfig>,
    ) -> MoistureLaw {
        MoistureLaw {
            // Validation requires the chosen transport's parameters.
            transport: match (self.transport, self.swelling_pressure) {
                (TransportKind::SwellingPressure, Some(flow)) => WaterTransport::SwellingPressure(flow),
                _ => WaterTransport::Diffusion {
                    diffusivity_m2_s: self.diffusivity_m2_s.unwrap_or(f64::NAN),
                },
            },
            whc: self.whc.law(),
            dry_density_kg_m3,
            boiling: BoilingLaw {
                boiling_point_k: self.boiling_point_c + ZERO_CELSIUS_K,
                rate_kg_m3sk: self.boiling_rate_kg_m3sk,
                smoothing_k: crate::physics::moisture::BOILING_SMOOTHING_K,
            },
            dry_out_kg_m3: self.dry_out_kg_m3,
            latent_heat_j_kg: evaporation.map_or(DEFAULT_LATENT_HEAT_J_KG, |e| e.latent_heat_j_kg),
            vapour: self.vapour_diffusion,
            initial_water_kg_m3,
        }
    }
}

fn half() -> f64 {
    0.5
}
fn hundred() -> f64 {
    100.0
}
fn boiling_rate() -> f64 {
    100.0
}
fn dry_out() -> f64 {
    16.0
}
fn water_tolerance() -> f64 {
    1e-3
}

/// Mesh resolution (see [`MeshSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshConfig {
    pub product_radial: usize,
    pub product_axial: usize,
    pub product_axial_grading: f64,
    pub product_radial_grading: f64,
    /// See [`MeshSpec::product_radial_axis_grading`]; 1 (the default): graded toward the side only.
    pub product_radial_axis_grading: f64,
    pub pan_outer_radial: usize,
    pub pan_axial: usize,
    /// Solve a column on the axis instead of the disc: the 1D through-thickness tier (see
    /// [`MeshSpec::column`]); the radial counts are then unused.
    pub column: bool,
}

impl Default for MeshConfig {
    fn default() -> Self {
        MeshConfig {
            product_radial: 6,
            product_axial: 8,
            product_axial_grading: 6.0,
            product_radial_grading: 3.0,
            product_radial_axis_grading: 1.0,
            pan_outer_radial: 4,
            pan_axial: 1,
            column: false,
        }
    }
}

impl MeshConfig {
    pub fn spec(&self) -> MeshSpec {
        MeshSpec {
            product_radial: self.product_radial,
            product_axial: self.product_axial,
            product_axial_grading: self.product_axial_grading,
            product_radial_grading: self.product_radial_grading,
            product_radial_axis_grading: self.product_radial_axis_grading,
            pan_outer_radial: self.pan_outer_radial,
            pan_axial: self.pan_axial,
            column: self.column,
        }
    }
}

/// Time stepping and the nonlinear solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    pub integrator: Integrator,
    /// Largest step (s).
    pub max_step_s: f64,
    /// First step after a discontinuity (switch-on, placement) (s).
    pub first_step_s: f64,
    /// Growth factor of the step from `first_step_s` to `max_step_s` (–).
    pub step_growth: f64,
    /// Newton converges when the largest temperature update is below this (K).
    pub newton_tolerance_k: f64,
    pub max_newton_iterations: usize,
    /// Cholesky of the symmetric Jacobian (default, fastest) or LU of the exact Jacobian.
    pub linear_solver: LinearSolverKind,
    /// With moisture: one Newton system for heat and water, or a converged splitting.
    pub coupling: Coupling,
}

/// How the heat and water equations are solved together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Coupling {
    /// Newton on the whole coupled system (exact Jacobian, one LU per iteration).
    #[default]
    Monolithic,
    /// Alternate Newton steps on the temperatures (water frozen) and on the water (temperatures
    /// frozen) until both updates meet the tolerance.
    Splitting,
}

impl Default for TimeConfig {
    fn default() -> Self {
        TimeConfig {
            integrator: Integrator::Bdf2,
            max_step_s: 2.5,
            first_step_s: 0.05,
            step_growth: 1.5,
            newton_tolerance_k: 1e-4,
            max_newton_iterations: 12,
            linear_solver: LinearSolverKind::Cholesky,
            coupling: Coupling::Monolithic,
        }
    }
}
