//! Thermal properties of the product and the pan (Eqs. 17–23, Table 1).
//!
//! Temperatures are kelvin; the Table 1 polynomials are written in °C and converted here. The
//! heat equation is solved for the volumetric enthalpy H(T) = ∫ ρc dT (referenced to 0 °C), so that
//! temperature-dependent heat capacities conserve energy exactly in the discrete balance.

/// 0 °C in kelvin.
pub const ZERO_CELSIUS_K: f64 = 273.15;

/// Liquid water properties (Table 1, Choi and Okos 1986).
pub mod water {
    /// ρ̄_w, water density (kg/m³), Table 1.
    pub const DENSITY_KG_M3: f64 = 997.2;
    /// k_w, water thermal conductivity (W/(m K)), Table 1.
    pub const CONDUCTIVITY_W_MK: f64 = 0.57;
    /// C_p,w(θ) = 4.129 − 9.09·10⁻⁵ θ + 5.473·10⁻⁶ θ² kJ/(kg °C), Table 1, as J/(kg K).
    pub const SPECIFIC_HEAT_J_KGK: [f64; 3] = [4129.0, -9.09e-2, 5.473e-3];
}

/// Protein (meat solid) properties (Table 1, Choi and Okos 1986).
pub mod protein {
    /// C_p,s(θ) = 2.008 + 1.209·10⁻³ θ − 1.313·10⁻⁶ θ²: printed as J/(kg K) in Table 1 but the
    /// values are kJ/(kg K) (Choi and Okos), stored here as J/(kg K).
    pub const SPECIFIC_HEAT_J_KGK: [f64; 3] = [2008.0, 1.209, -1.313e-3];
    /// k_p(θ) = 0.1788 + 1.196·10⁻³ θ − 2.718·10⁻⁶ θ² W/(m K), Table 1.
    pub const CONDUCTIVITY_W_MK: [f64; 3] = [0.1788, 1.196e-3, -2.718e-6];
}

/// Value and derivative of a quadratic polynomial `c0 + c1 θ + c2 θ²`.
#[inline]
fn quadratic(c: &[f64; 3], theta: f64) -> (f64, f64) {
    (c[0] + theta * (c[1] + theta * c[2]), c[1] + 2.0 * c[2] * theta)
}

/// ∫₀^θ of a quadratic polynomial, and the integrand at θ.
#[inline]
fn quadratic_integral(c: &[f64; 3], theta: f64) -> (f64, f64) {
    let integral = theta * (c[0] + theta * (c[1] / 2.0 + theta * c[2] / 3.0));
    (integral, quadratic(c, theta).0)
}

/// Properties at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalState {
    /// Volumetric enthalpy H relative to 0 °C (J/m³).
    pub enthalpy_j_m3: f64,
    /// Volumetric heat capacity ∂H/∂T = ρ_eff C_p,eff (J/(m³ K)).
    pub heat_capacity_j_m3k: f64,
    /// Thermal conductivity k_eff (W/(m K)).
    pub conductivity_w_mk: f64,
    /// ∂k_eff/∂T (W/(m K²)).
    pub conductivity_slope_w_mk2: f64,
}

/// A thermal material law.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// Meat: a protein solid saturated with water. ρ, C_p mixed by Eqs. 17–18 (mass fractions,
    /// written per volume: ρC_p = (1 − φ_w) ρ̄_s C_p,s + φ_w ρ̄_w C_p,w), k by Eqs. 19 and 22.
    Meat {
        /// ρ̄_p, intrinsic density of the solid (kg/m³), Table 1: 1330.
        solid_density_kg_m3: f64,
        /// g of Eq. 22 (0 = parallel model, 1 = series model), Table 1: 0.
        conductivity_g: f64,
    },
    /// Gellan gel: water properties only (Eq. 23).
    Gel,
    /// Constant properties (the pan; analytic checks).
    Constant {
        /// ρ (kg/m³).
        density_kg_m3: f64,
        /// c_p (J/(kg K)).
        specific_heat_j_kgk: f64,
        /// k (W/(m K)).
        conductivity_w_mk: f64,
    },
}

impl Material {
    /// Properties at temperature `t_k` (K) and water volume fraction `phi_w` (–).
    #[inline]
    pub fn state(&self, t_k: f64, phi_w: f64) -> ThermalState {
        let theta = t_k - ZERO_CELSIUS_K;
        match *self {
            Material::Meat {
                solid_density_kg_m3,
                conductivity_g,
            } => {
                let phi_s = 1.0 - phi_w;
                let (hw, cw) = quadratic_integral(&water::SPECIFIC_HEAT_J_KGK, theta);
                let (hs, cs) = quadratic_integral(&protein::SPECIFIC_HEAT_J_KGK, theta);
                let rho_w = water::DENSITY_KG_M3;
                let (kp, dkp) = quadratic(&protein::CONDUCTIVITY_W_MK, theta);
                let kw = water::CONDUCTIVITY_W_MK;
                // Eq. 22 over the two phases: parallel (Eq. 19) and series bounds.
                let k_parallel = phi_s * kp + phi_w * kw;
                let dk_parallel = phi_s * dkp;
                let series_inv = phi_s / kp + phi_w / kw;
                let k_series = 1.0 / series_inv;
                let dk_series = k_series * k_series * phi_s * dkp / (kp * kp);
                let g = conductivity_g;
                ThermalState {
                    enthalpy_j_m3: phi_s * solid_density_kg_m3 * hs + phi_w * rho_w * hw,
                    heat_capacity_j_m3k: phi_s * solid_density_kg_m3 * cs + phi_w * rho_w * cw,
                    conductivity_w_mk: g * k_series + (1.0 - g) * k_parallel,
                    conductivity_slope_w_mk2: g * dk_series + (1.0 - g) * dk_parallel,
                }
            }
            Material::Gel => {
                let (hw, cw) = quadratic_integral(&water::SPECIFIC_HEAT_J_KGK, theta);
                ThermalState {
                    enthalpy_j_m3: water::DENSITY_KG_M3 * hw,
                    heat_capacity_j_m3k: water::DENSITY_KG_M3 * cw,
                    conductivity_w_mk: water::CONDUCTIVITY_W_MK,
                    conductivity_slope_w_mk2: 0.0,
                }
            }
            Material::Constant {
                density_kg_m3,
                specific_heat_j_kgk,
                conductivity_w_mk,
            } => {
                let rho_c = density_kg_m3 * specific_heat_j_kgk;
                ThermalState {
                    enthalpy_j_m3: rho_c * theta,
                    heat_capacity_j_m3k: rho_c,
                    conductivity_w_mk,
                    conductivity_slope_w_mk2: 0.0,
                }
            }
        }
    }

    /// Effective density ρ_eff (kg/m³), Eq. 17 (Eq. 23 for the gel).
    pub fn density_kg_m3(&self, phi_w: f64) -> f64 {
        match *self {
            Material::Meat {
                solid_density_kg_m3, ..
            } => (1.0 - phi_w) * solid_density_kg_m3 + phi_w * water::DENSITY_KG_M3,
            Material::Gel => water::DENSITY_KG_M3,
            Material::Constant { density_kg_m3, .. } => density_kg_m3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MEAT: Material = Material::Meat {
        solid_density_kg_m3: 1330.0,
        conductivity_g: 0.0,
    };

    #[test]
    fn heat_capacity_is_the_enthalpy_derivative() {
        for m in [
            MEAT,
            Material::Meat {
                solid_density_kg_m3: 1330.0,
                conductivity_g: 0.7,
            },
            Material::Gel,
        ] {
            for theta in [0.0, 23.4, 71.0, 140.0] {
                let t = ZERO_CELSIUS_K + theta;
                let h = 1e-4;
                let (p, q) = (m.state(t + h, 0.75), m.state(t - h, 0.75));
                let s = m.state(t, 0.75);
                let fd = (p.enthalpy_j_m3 - q.enthalpy_j_m3) / (2.0 * h);
                assert!((fd - s.heat_capacity_j_m3k).abs() < 1e-6 * s.heat_capacity_j_m3k);
                let dk = (p.conductivity_w_mk - q.conductivity_w_mk) / (2.0 * h);
                assert!((dk - s.conductivity_slope_w_mk2).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn verification_mixing_matches_the_issue_definition() {
        // ρ = 0.25·1330 + 0.75·997.2; cp by mass fractions; k = 0.25 k_p(T) + 0.75·0.57.
        let theta: f64 = 50.0;
        let s = MEAT.state(ZERO_CELSIUS_K + theta, 0.75);
        let rho = 0.25 * 1330.0 + 0.75 * 997.2;
        let (xs, xw) = (0.25 * 1330.0 / rho, 0.75 * 997.2 / rho);
        let cp_s = 2.008 + 1.209e-3 * theta - 1.313e-6 * theta.powi(2);
        let cp_w = 4.129 - 9.09e-5 * theta + 5.473e-6 * theta.powi(2);
        let rho_cp = rho * (xs * cp_s + xw * cp_w) * 1000.0;
        let k = 0.25 * (0.1788 + 1.196e-3 * theta - 2.718e-6 * theta.powi(2)) + 0.75 * 0.57;
        assert!((s.heat_capacity_j_m3k - rho_cp).abs() < 1e-9 * rho_cp);
        assert!((s.conductivity_w_mk - k).abs() < 1e-14);
        assert!((MEAT.density_kg_m3(0.75) - rho).abs() < 1e-12);
    }
}
