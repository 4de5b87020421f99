//! The energy equation (Eq. 16) on one Q9 element, in enthalpy form.
//!
//! For test function N_i the element contributes
//! $$ R_i = c_H \int_\Omega H(T)\,N_i\,d\Omega + c_F \int_\Omega k(T)\,\nabla T\cdot\nabla N_i\,d\Omega $$
//! with dΩ = 2πr dr dz. The time integrator sets c_H (a₀/Δt) and c_F (θ). Writing the storage term
//! as ∂H/∂t instead of ρc ∂T/∂t keeps the discrete energy balance exact when ρc depends on T.
//! The convective term of Eq. 16 (water flux carrying heat) joins with the moisture field.

use nalgebra::{SMatrix, SVector};

pub use crate::element::ElementGeometry;
use crate::element::{axisymmetric_measure, q9_point, DegenerateElement};
use crate::material::{water_enthalpy, Material};
use crate::quadrature::{tensor_points, GAUSS_3};

/// Element vectors and Jacobian of the energy equation.
#[derive(Debug, Clone)]
pub struct ElementHeat {
    /// ∫ H N_i dΩ (J), the enthalpy moments.
    pub enthalpy_moment: SVector<f64, 9>,
    /// ∫ k ∇T·∇N_i dΩ (W), the conduction flux.
    pub conduction: SVector<f64, 9>,
    /// ∂(c_H·moment + c_F·conduction)/∂u_j with u = [T_0..T_8, c_w,0..c_w,8].
    pub jacobian: SMatrix<f64, 9, 18>,
}

impl Default for ElementHeat {
    fn default() -> Self {
        ElementHeat {
            enthalpy_moment: SVector::zeros(),
            conduction: SVector::zeros(),
            jacobian: SMatrix::zeros(),
        }
    }
}

/// How the element kernel treats the Jacobian and the water's enthalpy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeatKernel {
    /// Include the nonsymmetric ∂k/∂T N_j ∇T·∇N_i (and ∂k/∂c_w) terms; without them the T block
    /// is symmetric positive definite.
    pub exact_jacobian: bool,
    /// Store the water's enthalpy c_w h_w(T) in the element (heat only); false when the water
    /// model holds it in its control volumes and the element keeps only the dry solid's share.
    pub water_enthalpy: bool,
    /// Compute the Jacobian; false when the caller reuses an earlier factorisation and needs the
    /// residual only (the Jacobian is then left as it was). Its water columns are computed only
    /// with `exact_jacobian` (they are zero otherwise).
    pub jacobian: bool,
}

/// Evaluates the element terms at nodal temperatures `temps` (K) and water concentrations `water`
/// (kg/m³). `capacity_coefficient` multiplies the storage Jacobian, `flux_coefficient` the
/// conduction Jacobian (the vectors are returned unscaled).
///
/// Storage is integrated over the reference element `coords` (enthalpy per reference volume: the
/// mass it holds moves with it), conduction over `conduction_coords`, the element where it is now:
/// ∫_ω k ∇ₓT·∇ₓN dv equals the total-Lagrangian ∫_Ω k J C⁻¹∇T·∇N dV of a deformed product. For a
/// rigid body both are the same.
#[allow(clippy::too_many_arguments)] // the kernel's inputs are all distinct physical quantities
pub fn element_heat(
    coords: &[[f64; 2]; 9],
    conduction_coords: &[[f64; 2]; 9],
    temps: &[f64; 9],
    water: &[f64; 9],
    material: &Material,
    capacity_coefficient: f64,
    flux_coefficient: f64,
    kernel: HeatKernel,
    out: &mut ElementHeat,
) -> Result<(), DegenerateElement> {
    let storage = ElementGeometry::new(coords)?;
    let conduction = if conduction_coords != coords {
        ElementGeometry::new(conduction_coords)?
    } else {
        storage
    };
    element_heat_on(
        &storage,
        &conduction,
        temps,
        water,
        material,
        capacity_coefficient,
        flux_coefficient,
        kernel,
        out,
    );
    Ok(())
}

/// [`element_heat`] on precomputed geometries: `storage` of the reference element, `conduction`
/// of the element where it is now.
#[allow(clippy::too_many_arguments)] // the kernel's inputs are all distinct physical quantities
pub fn element_heat_on(
    storage: &ElementGeometry,
    conduction: &ElementGeometry,
    temps: &[f64; 9],
    water: &[f64; 9],
    material: &Material,
    capacity_coefficient: f64,
    flux_coefficient: f64,
    kernel: HeatKernel,
    out: &mut ElementHeat,
) {
    out.enthalpy_moment.fill(0.0);
    out.conduction.fill(0.0);
    if kernel.jacobian {
        out.jacobian.fill(0.0);
    }
    let exact = if kernel.exact_jacobian { 1.0 } else { 0.0 };
    // The water columns are non-zero only with the exact Jacobian (∂k/∂c_w).
    let water_columns = kernel.jacobian && kernel.exact_jacobian;
    for q in 0..9 {
        let (p, dv) = (&storage.points[q], storage.measure[q]);
        let (pc, dvc) = (&conduction.points[q], conduction.measure[q]);
        let (mut t, mut cw, mut gr, mut gz) = (0.0, 0.0, 0.0, 0.0);
        for a in 0..9 {
            t += p.shape[a] * temps[a];
            cw += p.shape[a] * water[a];
            gr += pc.gradient[a][0] * temps[a];
            gz += pc.gradient[a][1] * temps[a];
        }
        let s = material.state(t, cw);
        let (enthalpy, capacity) = if kernel.water_enthalpy {
            (s.enthalpy_j_m3, s.heat_capacity_j_m3k)
        } else {
            let (hw, cpw) = water_enthalpy(t);
            (s.enthalpy_j_m3 - cw * hw, s.heat_capacity_j_m3k - cw * cpw)
        };
        let cap = capacity_coefficient * capacity * dv;
        let k = flux_coefficient * s.conductivity_w_mk * dvc;
        let dk_dt = exact * flux_coefficient * s.conductivity_slope_w_mk2 * dvc;
        let dk_dc = exact * flux_coefficient * s.conductivity_water_slope * dvc;
        // ∇T·∇N_i, and the gradients as contiguous arrays so that the loops below vectorise.
        let grad_r: [f64; 9] = std::array::from_fn(|i| pc.gradient[i][0]);
        let grad_z: [f64; 9] = std::array::from_fn(|i| pc.gradient[i][1]);
        let grad_t_dot: [f64; 9] = std::array::from_fn(|i| gr * grad_r[i] + gz * grad_z[i]);
        let (h_dv, k_dvc) = (enthalpy * dv, s.conductivity_w_mk * dvc);
        for i in 0..9 {
            out.enthalpy_moment[i] += h_dv * p.shape[i];
            out.conduction[i] += k_dvc * grad_t_dot[i];
        }
        if !kernel.jacobian {
            continue;
        }
        // J_ij += cap N_i N_j + k ∇N_i·∇N_j + ∂k/∂T N_j ∇T·∇N_i: three rank-one updates,
        // written column by column (nalgebra stores columns contiguously).
        let storage_row: [f64; 9] = std::array::from_fn(|i| cap * p.shape[i] + dk_dt * grad_t_dot[i]);
        let conduction_r: [f64; 9] = std::array::from_fn(|i| k * grad_r[i]);
        let conduction_z: [f64; 9] = std::array::from_fn(|i| k * grad_z[i]);
        let jacobian = out.jacobian.as_mut_slice();
        for j in 0..9 {
            let (nj, grj, gzj) = (p.shape[j], grad_r[j], grad_z[j]);
            let column = &mut jacobian[9 * j..9 * j + 9];
            for i in 0..9 {
                column[i] += storage_row[i] * nj + conduction_r[i] * grj + conduction_z[i] * gzj;
            }
        }
        if water_columns {
            for j in 0..9 {
                let nj = dk_dc * p.shape[j];
                let column = &mut jacobian[9 * (9 + j)..9 * (9 + j) + 9];
                for i in 0..9 {
                    column[i] += nj * grad_t_dot[i];
                }
            }
        }
    }
}

/// ∫ N_i dΩ over the element (m³): distributes a uniform volumetric source.
pub fn element_volume_weights(coords: &[[f64; 2]; 9]) -> Result<[f64; 9], DegenerateElement> {
    let mut out = [0.0; 9];
    for (xi, eta, w) in tensor_points(GAUSS_3) {
        let p = q9_point(coords, xi, eta)?;
        let dv = axisymmetric_measure(p.r, p.det_jacobian, w);
        for a in 0..9 {
            out[a] += p.shape[a] * dv;
        }
    }
    Ok(out)
}

/// ∫ f(r, z) N_i dΩ over the element, for manufactured sources.
pub fn element_load(coords: &[[f64; 2]; 9], f: impl Fn(f64, f64) -> f64) -> Result<[f64; 9], DegenerateElement> {
    let mut out = [0.0; 9];
    for (xi, eta, w) in tensor_points(GAUSS_3) {
        let p = q9_point(coords, xi, eta)?;
        let dv = axisymmetric_measure(p.r, p.det_jacobian, w);
        let value = f(p.r, p.z);
        for a in 0..9 {
            out[a] += value * p.shape[a] * dv;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXACT: HeatKernel = HeatKernel {
        exact_jacobian: true,
        water_enthalpy: true,
        jacobian: true,
    };

    fn coords() -> [[f64; 2]; 9] {
        let (r0, r1, z0, z1) = (0.0, 0.01, 0.0, 0.004);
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

    #[test]
    fn jacobian_matches_finite_differences() {
        let material = Material::Meat {
            dry_density_kg_m3: 0.25 * 1330.0,
            conductivity_g: 0.3,
        };
        let temps: [f64; 9] = std::array::from_fn(|a| 300.0 + 7.0 * a as f64 + (a * a) as f64);
        let water = [0.75 * 997.2; 9];
        let (ch, cf) = (3.0, 0.7);
        let mut base = ElementHeat::default();
        element_heat(
            &coords(),
            &coords(),
            &temps,
            &water,
            &material,
            ch,
            cf,
            EXACT,
            &mut base,
        )
        .unwrap();
        let residual = |e: &ElementHeat| ch * e.enthalpy_moment + cf * e.conduction;
        let h = 1e-4;
        for j in 0..9 {
            let (mut tp, mut tm) = (temps, temps);
            tp[j] += h;
            tm[j] -= h;
            let (mut ep, mut em) = (ElementHeat::default(), ElementHeat::default());
            element_heat(&coords(), &coords(), &tp, &water, &material, ch, cf, EXACT, &mut ep).unwrap();
            element_heat(&coords(), &coords(), &tm, &water, &material, ch, cf, EXACT, &mut em).unwrap();
            let fd = (residual(&ep) - residual(&em)) / (2.0 * h);
            for i in 0..9 {
                // FD noise scales with the column's largest entry.
                let scale = base.jacobian.column(j).amax();
                assert!(
                    (fd[i] - base.jacobian[(i, j)]).abs() < 1e-6 * scale,
                    "J[{i},{j}] = {} vs FD {}",
                    base.jacobian[(i, j)],
                    fd[i]
                );
            }
        }
    }

    #[test]
    fn jacobian_without_water_enthalpy_matches_finite_differences_in_t_and_water() {
        // The kernel of the moisture model: dry storage only, k depending on c_w.
        let material = Material::Meat {
            dry_density_kg_m3: 270.0,
            conductivity_g: 0.2,
        };
        let kernel = HeatKernel {
            jacobian: true,
            exact_jacobian: true,
            water_enthalpy: false,
        };
        let temps: [f64; 9] = std::array::from_fn(|a| 330.0 + 4.5 * a as f64);
        let water: [f64; 9] = std::array::from_fn(|a| 600.0 + 20.0 * a as f64);
        let eval = |t: &[f64; 9], c: &[f64; 9]| {
            let mut e = ElementHeat::default();
            element_heat(&coords(), &coords(), t, c, &material, 2.0, 0.8, kernel, &mut e).unwrap();
            e
        };
        let base = eval(&temps, &water);
        let residual = |e: &ElementHeat| 2.0 * e.enthalpy_moment + 0.8 * e.conduction;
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
            let fd = (residual(&eval(&tp, &wp)) - residual(&eval(&tm, &wm))) / (2.0 * h);
            for i in 0..9 {
                let scale = base.jacobian.column(j).amax().max(fd.amax()).max(1e-12);
                assert!((fd[i] - base.jacobian[(i, j)]).abs() < 1e-5 * scale, "J[{i},{j}]");
            }
        }
    }

    #[test]
    fn uniform_temperature_has_no_conduction_flux() {
        let material = Material::Gel {
            dry_density_kg_m3: 17.0,
        };
        let mut e = ElementHeat::default();
        element_heat(
            &coords(),
            &coords(),
            &[350.0; 9],
            &[980.0; 9],
            &material,
            1.0,
            1.0,
            EXACT,
            &mut e,
        )
        .unwrap();
        // Round-off only: Σ_a ∇N_a = 0 exactly, so k ∇T·∇N_i is of order ε·k·T/h·volume.
        assert!(e.conduction.abs().max() < 1e-12, "{}", e.conduction.abs().max());
    }

    #[test]
    fn conduction_on_a_scaled_element_is_the_pulled_back_conduction() {
        // Scaling the element about the axis by θ gives F = θ I, J C⁻¹ = θ I: the conduction
        // vector is θ times the reference one, and storage does not change.
        let material = Material::Meat {
            dry_density_kg_m3: 0.25 * 1330.0,
            conductivity_g: 0.0,
        };
        let temps = [300.0, 310.0, 320.0, 305.0, 315.0, 325.0, 311.0, 321.0, 331.0];
        let water = [740.0; 9];
        let theta = 0.87;
        let scaled = coords().map(|[r, z]| [theta * r, theta * z]);
        let (mut reference, mut deformed) = (ElementHeat::default(), ElementHeat::default());
        element_heat(
            &coords(),
            &coords(),
            &temps,
            &water,
            &material,
            1.0,
            1.0,
            EXACT,
            &mut reference,
        )
        .unwrap();
        element_heat(
            &coords(),
            &scaled,
            &temps,
            &water,
            &material,
            1.0,
            1.0,
            EXACT,
            &mut deformed,
        )
        .unwrap();
        for i in 0..9 {
            let expected = theta * reference.conduction[i];
            assert!((deformed.conduction[i] - expected).abs() < 1e-12 * reference.conduction.amax());
            assert_eq!(deformed.enthalpy_moment[i], reference.enthalpy_moment[i]);
        }
    }
}
