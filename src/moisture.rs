//! Water in the product (Eqs. 13–15, 25–28, 30–31), coupled to the energy equation (Eq. 16).
//!
//! Unknowns per product node: T and the water concentration c_w (kg/m³). The water flux is
//! $$ n_w = s_e\big(-D_w \nabla c_w + D_w\,\frac{\partial c_{eq}}{\partial T}\,\nabla T\big) + c_w v_s = -s_e D_w \nabla (c_w - c_{eq}(T)) + c_w v_s, $$
//! with c_eq = WHC(T) ρ_dry (Eq. 31): water moves down the gradient of its excess over what the
//! matrix holds, from the hot contact toward the cold interior (docs/model.md, "sign of D_wT").
//! s_e is 1 in wet elements and vanishes in an element with a dried node (see the kernel).
//! The solid velocity v_s is zero until the shrinkage model lands.
//!
//! Energy is written conservatively, ∂H/∂t + ∇·(h_w n_w) = ∇·(k∇T) − (L + h_w) ṁ, with
//! H = ρ_dry h_s + c_w h_w, which is Eq. 16 (its convective term n_w·∇(C_w T)) plus the boiling
//! sink, and keeps the energy balance exact when water leaves. Every mass flux j leaving through a
//! face takes h_w j of energy with it, and L j more when it leaves as vapour.
//!
//! Inside the product, liquid water above the boiling point boils at the rate
//! ṁ = β r(T − T_b) s(c_w) (kg/(m³ s)), a stiff relaxation that holds the wet region at T_b (the
//! boiling zone of Sect. 5.2.1); s(c_w) = x²/(1 + x²), x = c_w/c_δ, turns every sink off as the water runs
//! out, so a dried region stops evaporating and can heat past 100 °C.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::element::{axisymmetric_measure, edge_point, q9_point, DegenerateElement};
use crate::material::{water_enthalpy, Material, ZERO_CELSIUS_K};
use crate::quadrature::{tensor_points, GAUSS_3};
use crate::whc::WaterHoldingCapacity;

/// C¹ ramp: 0 below 0, x²/(2δ) on [0, δ], x − δ/2 above; returns (value, slope).
#[inline]
pub fn smooth_ramp(x: f64, width: f64) -> (f64, f64) {
    if x <= 0.0 {
        (0.0, 0.0)
    } else if x < width {
        (x * x / (2.0 * width), x / width)
    } else {
        (x - 0.5 * width, 1.0)
    }
}

/// The boiling sink of liquid water inside the product.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoilingLaw {
    /// T_b (K): 100 °C at the ambient pressure of Table 1 (101 kPa).
    pub boiling_point_k: f64,
    /// β (kg/(m³ s K)): large enough that the wet region overshoots T_b by well under 1 K.
    pub rate_kg_m3sk: f64,
    /// Width of the C¹ ramp at T_b (K).
    pub smoothing_k: f64,
}

/// Water transport and equilibrium parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoistureLaw {
    /// D_w (m²/s), Table 1: 2.104·10⁻⁹.
    pub diffusivity_m2_s: f64,
    /// Eq. 30 for this product.
    pub whc: WaterHoldingCapacity,
    /// ρ_dry of Eq. 31 (kg/m³).
    pub dry_density_kg_m3: f64,
    pub boiling: BoilingLaw,
    /// c_δ of the availability s(c) (kg/m³).
    pub dry_out_kg_m3: f64,
    /// L_evap (J/kg).
    pub latent_heat_j_kg: f64,
}

impl MoistureLaw {
    /// c_eq(T) = WHC(T) ρ_dry (Eq. 31) and its first two temperature derivatives.
    #[inline]
    pub fn equilibrium(&self, t_k: f64) -> (f64, f64, f64) {
        let (w, dw, d2w) = self.whc.value_with_curvature(t_k);
        let rho = self.dry_density_kg_m3;
        (w * rho, dw * rho, d2w * rho)
    }

    /// s(c) = x²/(1 + x²) with x = c/c_δ (zero for c ≤ 0) and its slope: C¹ at c = 0, so Newton
    /// sees no kink where the water runs out, and a sink ∝ c² near zero cannot drive c negative.
    #[inline]
    pub fn availability(&self, c: f64) -> (f64, f64) {
        if c <= 0.0 {
            return (0.0, 0.0);
        }
        let x = c / self.dry_out_kg_m3;
        let d = 1.0 + x * x;
        (x * x / d, 2.0 * x / (d * d) / self.dry_out_kg_m3)
    }

    /// Boiling rate ṁ (kg/(m³ s)) and its derivatives by T and c.
    #[inline]
    pub fn boiling_rate(&self, t_k: f64, c: f64) -> (f64, f64, f64) {
        let b = &self.boiling;
        let (g, dg) = smooth_ramp(t_k - b.boiling_point_k, b.smoothing_k);
        let (s, ds) = self.availability(c);
        (b.rate_kg_m3sk * g * s, b.rate_kg_m3sk * dg * s, b.rate_kg_m3sk * g * ds)
    }
}

/// Vapour density of saturated air over water (kg/m³) and its slope (kg/(m³ K)), from the
/// Magnus formula p_sat = 610.94 exp(17.625 θ/(θ + 243.04)) Pa and the ideal gas law.
pub fn saturated_vapour_density(t_k: f64) -> (f64, f64) {
    const MOLAR_MASS_KG_MOL: f64 = 0.018015;
    const GAS_CONSTANT: f64 = 8.314_462;
    let theta = t_k - ZERO_CELSIUS_K;
    let p = 610.94 * (17.625 * theta / (theta + 243.04)).exp();
    let dp = p * 17.625 * 243.04 / (theta + 243.04).powi(2);
    let rho = p * MOLAR_MASS_KG_MOL / (GAS_CONSTANT * t_k);
    let drho = MOLAR_MASS_KG_MOL / GAS_CONSTANT * (dp / t_k - p / (t_k * t_k));
    (rho, drho)
}

/// Element vectors and Jacobian of the coupled heat–water equations on a product element.
/// Rows and columns 0..9 are energy/T, 9..18 water/c.
#[derive(Debug, Clone)]
pub struct ElementCoupled {
    /// [∫ H N_i; ∫ c N_i] (J; kg).
    pub moment: SVector<f64, 18>,
    /// [energy flux (W); water flux (kg/s)].
    pub flux: SVector<f64, 18>,
    pub jacobian: SMatrix<f64, 18, 18>,
    /// ∫ ṁ dΩ (kg/s) and ∫ (L + h_w) ṁ dΩ (W).
    pub boiled_kg_s: f64,
    pub boiling_w: f64,
}

impl Default for ElementCoupled {
    fn default() -> Self {
        ElementCoupled {
            moment: SVector::zeros(),
            flux: SVector::zeros(),
            jacobian: SMatrix::zeros(),
            boiled_kg_s: 0.0,
            boiling_w: 0.0,
        }
    }
}

/// Evaluates the coupled element terms at nodal temperatures (K), water concentrations (kg/m³)
/// and solid velocities (m/s); the Jacobian is `capacity_coefficient`·∂moment + `flux_coefficient`·∂flux.
#[allow(clippy::too_many_arguments)] // distinct physical inputs of one kernel
pub fn element_heat_water(
    coords: &[[f64; 2]; 9],
    temps: &[f64; 9],
    water: &[f64; 9],
    velocity: &[[f64; 2]; 9],
    material: &Material,
    law: &MoistureLaw,
    capacity_coefficient: f64,
    flux_coefficient: f64,
    out: &mut ElementCoupled,
) -> Result<(), DegenerateElement> {
    out.moment.fill(0.0);
    out.flux.fill(0.0);
    out.jacobian.fill(0.0);
    out.boiled_kg_s = 0.0;
    out.boiling_w = 0.0;
    let (cap, th) = (capacity_coefficient, flux_coefficient);
    let d = law.diffusivity_m2_s;
    let latent = law.latent_heat_j_kg;
    let mut lumped = [0.0; 9];
    // Liquid moves only through a connected liquid phase: the transport terms carry the element
    // availability s_e = Π_a s(c_a), which vanishes once any node of the element has dried, so
    // neither diffusion nor thermodiffusion can empty a dry node below zero.
    let avail: [(f64, f64); 9] = std::array::from_fn(|a| law.availability(water[a]));
    let s_e: f64 = avail.iter().map(|a| a.0).product();
    let ds_e: [f64; 9] = std::array::from_fn(|a| {
        avail.iter().enumerate().map(|(b, s)| if b == a { s.1 } else { s.0 }).product()
    });
    for (xi, eta, w) in tensor_points(GAUSS_3) {
        let p = q9_point(coords, xi, eta)?;
        let dv = axisymmetric_measure(p.r, p.det_jacobian, w);
        let (mut t, mut c, mut gt, mut gc, mut v) = (0.0, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
        for a in 0..9 {
            t += p.shape[a] * temps[a];
            c += p.shape[a] * water[a];
            for k in 0..2 {
                gt[k] += p.gradient[a][k] * temps[a];
                gc[k] += p.gradient[a][k] * water[a];
                v[k] += p.shape[a] * velocity[a][k];
            }
        }
        let st = material.state(t, c);
        let (_, dceq, d2ceq) = law.equilibrium(t);
        let (hw, cw) = water_enthalpy(t);
        // n_w = s_e (−D ∇c + D c_eq' ∇T) + c v
        let n0 = [-d * gc[0] + d * dceq * gt[0], -d * gc[1] + d * dceq * gt[1]];
        let n = [s_e * n0[0] + c * v[0], s_e * n0[1] + c * v[1]];
        for i in 0..9 {
            let (ni, gi) = (p.shape[i], p.gradient[i]);
            let gt_gi = gt[0] * gi[0] + gt[1] * gi[1];
            let n_gi = n[0] * gi[0] + n[1] * gi[1];
            let n0_gi = n0[0] * gi[0] + n0[1] * gi[1];
            out.moment[i] += st.enthalpy_j_m3 * ni * dv;
            lumped[i] += ni * dv;
            out.flux[i] += (st.conductivity_w_mk * gt_gi - hw * n_gi) * dv;
            out.flux[9 + i] += -n_gi * dv;
            for j in 0..9 {
                let (nj, gj) = (p.shape[j], p.gradient[j]);
                let gj_gi = gj[0] * gi[0] + gj[1] * gi[1];
                let v_gi = v[0] * gi[0] + v[1] * gi[1];
                // ∂(n·∇N_i)/∂T_j and ∂(n·∇N_i)/∂c_j.
                let dn_dt = s_e * d * (d2ceq * nj * gt_gi + dceq * gj_gi);
                let dn_dc = -s_e * d * gj_gi + ds_e[j] * n0_gi + nj * v_gi;
                let ninj = ni * nj * dv;
                out.jacobian[(i, j)] += cap * st.heat_capacity_j_m3k * ninj
                    + th * ((st.conductivity_w_mk * gj_gi + st.conductivity_slope_w_mk2 * nj * gt_gi
                        - cw * nj * n_gi
                        - hw * dn_dt)
                        * dv);
                out.jacobian[(i, 9 + j)] += cap * st.enthalpy_per_water_j_kg * ninj
                    + th * (st.conductivity_water_slope * nj * gt_gi - hw * dn_dc) * dv;
                out.jacobian[(9 + i, j)] += -th * dn_dt * dv;
                out.jacobian[(9 + i, 9 + j)] += -th * dn_dc * dv;
            }
        }
    }
    // Water storage and the boiling sink are lumped (row-sum weights ∫N_i dΩ, positive for Q9)
    // and evaluated at the nodes, so that a sink vanishing with c_w cannot drive a node negative.
    for i in 0..9 {
        let (t, c, m_i) = (temps[i], water[i], lumped[i]);
        out.moment[9 + i] = m_i * c;
        out.jacobian[(9 + i, 9 + i)] += cap * m_i;
        let (m, m_t, m_c) = law.boiling_rate(t, c);
        let (hw, cw) = water_enthalpy(t);
        out.flux[i] += (latent + hw) * m * m_i;
        out.flux[9 + i] += m * m_i;
        out.jacobian[(i, i)] += th * (cw * m + (latent + hw) * m_t) * m_i;
        out.jacobian[(i, 9 + i)] += th * (latent + hw) * m_c * m_i;
        out.jacobian[(9 + i, i)] += th * m_t * m_i;
        out.jacobian[(9 + i, 9 + i)] += th * m_c * m_i;
        out.boiled_kg_s += m * m_i;
        out.boiling_w += (latent + hw) * m * m_i;
    }
    Ok(())
}

/// A water flux leaving through a product face, with the energy it takes.
/// Local rows/columns 0..3 are energy/T, 3..6 water/c.
#[derive(Debug, Clone, Copy, Default)]
pub struct WaterFaceTerms {
    pub residual: [f64; 6],
    pub jacobian: [[f64; 6]; 6],
    /// ∫ j dA (kg/s).
    pub mass_kg_s: f64,
    /// ∫ (λL + h_w) j dA (W).
    pub energy_w: f64,
}

/// Integrates a leaving mass flux `flux(T, c) -> (j, ∂j/∂T, ∂j/∂c)` (kg/(m² s)) over a product face.
/// With `as_vapour` the water also takes its latent heat L.
pub fn water_outflow_face(
    coords: &[[f64; 2]; 3],
    temps: &[f64; 3],
    water: &[f64; 3],
    latent_heat_j_kg: f64,
    as_vapour: bool,
    flux: impl Fn(f64, f64) -> (f64, f64, f64),
) -> WaterFaceTerms {
    let mut out = WaterFaceTerms::default();
    let l = if as_vapour { latent_heat_j_kg } else { 0.0 };
    // Lumped: the flux is evaluated at each node with weight ∫N_a dA (see the element kernel).
    let mut lumped = [0.0; 3];
    for (&s, &w) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
        let p = edge_point(coords, s);
        let da = axisymmetric_measure(p.r, p.length_jacobian, w);
        for a in 0..3 {
            lumped[a] += p.shape[a] * da;
        }
    }
    for a in 0..3 {
        let (j, j_t, j_c) = flux(temps[a], water[a]);
        let (hw, cw) = water_enthalpy(temps[a]);
        let (e, wa) = (l + hw, lumped[a]);
        out.mass_kg_s += j * wa;
        out.energy_w += e * j * wa;
        out.residual[a] += e * j * wa;
        out.residual[3 + a] += j * wa;
        out.jacobian[a][a] += (e * j_t + cw * j) * wa;
        out.jacobian[a][3 + a] += e * j_c * wa;
        out.jacobian[3 + a][a] += j_t * wa;
        out.jacobian[3 + a][3 + a] += j_c * wa;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::water;

    fn law() -> MoistureLaw {
        MoistureLaw {
            diffusivity_m2_s: 2.104e-9,
            whc: WaterHoldingCapacity::MEAT,
            dry_density_kg_m3: 270.0,
            boiling: BoilingLaw {
                boiling_point_k: 373.15,
                rate_kg_m3sk: 20.0,
                smoothing_k: 0.5,
            },
            dry_out_kg_m3: 16.0,
            latent_heat_j_kg: 2.26e6,
        }
    }

    fn coords() -> [[f64; 2]; 9] {
        let (r0, r1, z0, z1) = (0.01, 0.02, 0.0, 0.004);
        let (rm, zm) = ((r0 + r1) / 2.0, (z0 + z1) / 2.0);
        [
            [r0, z0],
            [r1, z0],
            [r1, z1],
            [r0, z1],
            [rm, z0],
            [r1, zm],
            [rm, z1],
            [r0, zm],
            [rm, zm],
        ]
    }

    fn eval(temps: &[f64; 9], water: &[f64; 9], out: &mut ElementCoupled) {
        let material = Material::Meat {
            dry_density_kg_m3: 270.0,
            conductivity_g: 0.2,
        };
        let velocity: [[f64; 2]; 9] = std::array::from_fn(|a| [1e-7 * a as f64, -2e-7]);
        element_heat_water(&coords(), temps, water, &velocity, &material, &law(), 2.0, 0.8, out).unwrap();
    }

    #[test]
    fn coupled_jacobian_matches_finite_differences() {
        // Temperatures straddle the boiling point so the boiling sink is active.
        let temps: [f64; 9] = std::array::from_fn(|a| 368.0 + 1.5 * a as f64);
        let water: [f64; 9] = std::array::from_fn(|a| 600.0 + 20.0 * a as f64);
        let mut base = ElementCoupled::default();
        eval(&temps, &water, &mut base);
        let residual = |e: &ElementCoupled| 2.0 * e.moment + 0.8 * e.flux;
        for j in 0..18 {
            let h = if j < 9 { 1e-4 } else { 1e-3 };
            let (mut tp, mut tm, mut wp, mut wm) = (temps, temps, water, water);
            if j < 9 {
                tp[j] += h;
                tm[j] -= h;
            } else {
                wp[j - 9] += h;
                wm[j - 9] -= h;
            }
            let (mut ep, mut em) = (ElementCoupled::default(), ElementCoupled::default());
            eval(&tp, &wp, &mut ep);
            eval(&tm, &wm, &mut em);
            let fd = (residual(&ep) - residual(&em)) / (2.0 * h);
            for i in 0..18 {
                let scale = base.jacobian.column(j).amax().max(fd.amax());
                assert!(
                    (fd[i] - base.jacobian[(i, j)]).abs() < 1e-5 * scale,
                    "J[{i},{j}] = {} vs FD {}",
                    base.jacobian[(i, j)],
                    fd[i]
                );
            }
        }
    }

    #[test]
    fn uniform_water_at_uniform_temperature_does_not_move() {
        let mut e = ElementCoupled::default();
        let material = Material::Meat {
            dry_density_kg_m3: 270.0,
            conductivity_g: 0.0,
        };
        element_heat_water(
            &coords(),
            &[330.0; 9],
            &[700.0; 9],
            &[[0.0; 2]; 9],
            &material,
            &law(),
            1.0,
            1.0,
            &mut e,
        )
        .unwrap();
        assert!(e.flux.amax() < 1e-12, "{}", e.flux.amax());
        assert_eq!(e.boiled_kg_s, 0.0);
    }

    #[test]
    fn outflow_face_jacobian_matches_finite_differences() {
        let coords = [[0.05, 0.0], [0.05, 0.002], [0.05, 0.004]];
        let l = law();
        let drip = |t: f64, c: f64| {
            let (ceq, dceq, _) = l.equilibrium(t);
            let (r, dr) = smooth_ramp(c - ceq, 5.0);
            (1e-6 * r, -1e-6 * dr * dceq, 1e-6 * dr)
        };
        let (temps, water) = ([340.0, 345.0, 350.0], [700.0, 690.0, 650.0]);
        let base = water_outflow_face(&coords, &temps, &water, 2.26e6, true, drip);
        for j in 0..6 {
            let h = if j < 3 { 1e-4 } else { 1e-3 };
            let (mut tp, mut tm, mut wp, mut wm) = (temps, temps, water, water);
            if j < 3 {
                tp[j] += h;
                tm[j] -= h;
            } else {
                wp[j - 3] += h;
                wm[j - 3] -= h;
            }
            let p = water_outflow_face(&coords, &tp, &wp, 2.26e6, true, drip);
            let m = water_outflow_face(&coords, &tm, &wm, 2.26e6, true, drip);
            for i in 0..6 {
                let fd = (p.residual[i] - m.residual[i]) / (2.0 * h);
                assert!(
                    (fd - base.jacobian[i][j]).abs() < 1e-6 * base.jacobian[i][j].abs().max(1e-9),
                    "J[{i},{j}]"
                );
            }
        }
        assert!(base.mass_kg_s > 0.0);
        let _ = water::DENSITY_KG_M3;
    }

    #[test]
    fn vapour_density_matches_steam_tables() {
        // Saturated vapour: 0.0231 kg/m³ at 25 °C, 0.598 kg/m³ at 100 °C.
        assert!((saturated_vapour_density(298.15).0 - 0.0231).abs() < 0.0005);
        assert!((saturated_vapour_density(373.15).0 - 0.598).abs() < 0.02);
        let h = 1e-4;
        let fd = (saturated_vapour_density(330.0 + h).0 - saturated_vapour_density(330.0 - h).0) / (2.0 * h);
        assert!((fd - saturated_vapour_density(330.0).1).abs() < 1e-6 * fd);
    }
}
