//! The shrinking product on its axis, as a plate: the shape of the centre line without the 2D
//! solve, for the 1D column (issue #22).
//!
//! Near the axis of a disk wide against its thickness, resting on a flat pan it slides on, the
//! deformation is F = diag(λ_r, λ_z(Z), λ_r) with one in-plane stretch λ_r through the thickness
//! (the 2D twin's centre line keeps it within 1 %, docs/model.md). Equilibrium (Eqs. 7–8) there
//! leaves, with the top traction-free and the bottom frictionless,
//!
//!   P_zz(λ_r, λ_z(Z); θ(Z)) = 0 at every height, and ∫₀^H P_rr dZ = 0,
//!
//! the second the free rim's: no in-plane force is carried across the thickness far from it. P is
//! the first Piola–Kirchhoff stress of the neo-Hookean solid with isotropic growth θ
//! ([`NeoHookean::with_growth`], Eq. 9). Each layer's λ_z follows from λ_r by its own Newton
//! iteration; λ_r from the resultant by an outer one, on the derivative of the resultant through
//! the layers' λ_z(λ_r).

use crate::physics::solid::hyperelastic::NeoHookean;
use crate::physics::solid::mechanics::MechanicsError;

/// One layer of the plate: a quadrature point of the thickness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateLayer {
    /// The growth stretch θ = J_M^{1/3} λ(T) there (–), Eqs. 2–5.
    pub growth: f64,
    /// G′ there (Pa), Eq. 33.
    pub shear_pa: f64,
    /// Its share of the reference thickness: the quadrature weight times dZ (m).
    pub weight_m: f64,
}

/// The plate's shape: the in-plane stretch and each layer's axial stretch.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateShape {
    /// λ_r = λ_θ (–).
    pub in_plane_stretch: f64,
    /// λ_z of each layer (–).
    pub axial_stretch: Vec<f64>,
}

/// Newton's stop on the stretches (–): far below what a shape needs (10 µm in 20 mm is 5·10⁻⁴).
const TOLERANCE: f64 = 1e-12;
const MAX_ITERATIONS: usize = 50;

/// A layer's axial stress P_zz and its derivatives by λ_z and λ_r, at stretches (λ_r, λ_z).
fn axial(layer: &PlateLayer, bulk_pa: f64, lr: f64, lz: f64) -> Option<(f64, f64, f64, f64, f64, f64)> {
    let law = NeoHookean {
        shear_pa: layer.shear_pa,
        bulk_pa,
    };
    let st = law.with_growth(&[lr, 0.0, 0.0, lz, lr], layer.growth)?;
    let (p, a) = (st.stress, st.tangent);
    // F_rr and F_θθ both are λ_r.
    Some((p[3], a[3][3], a[3][0] + a[3][4], p[0], a[0][3], a[0][0] + a[0][4]))
}

/// The layer's λ_z with P_zz = 0 at in-plane stretch `lr`, from `guess`.
pub fn free_axial_stretch(layer: &PlateLayer, bulk_pa: f64, lr: f64, guess: f64) -> Result<f64, MechanicsError> {
    let mut lz = guess;
    for iterations in 1..=MAX_ITERATIONS {
        let (pzz, dpzz_dlz, ..) = axial(layer, bulk_pa, lr, lz).ok_or(MechanicsError::NotConverged {
            iterations,
            update_m: f64::NAN,
        })?;
        let mut step = -pzz / dpzz_dlz;
        // Halved until the layer stays uninverted (λ_z > 0).
        while lz + step <= 0.0 {
            step *= 0.5;
        }
        lz += step;
        if step.abs() <= TOLERANCE * lz {
            return Ok(lz);
        }
    }
    Err(MechanicsError::NotConverged {
        iterations: MAX_ITERATIONS,
        update_m: f64::NAN,
    })
}

/// Solves the plate for `layers` (bulk modulus K, Pa), from `guess` (the last shape) or the free
/// growth of the mean layer.
pub fn solve_plate(
    layers: &[PlateLayer],
    bulk_pa: f64,
    guess: Option<&PlateShape>,
) -> Result<PlateShape, MechanicsError> {
    let thickness: f64 = layers.iter().map(|l| l.weight_m).sum();
    let mut lr = match guess {
        Some(g) if g.axial_stretch.len() == layers.len() => g.in_plane_stretch,
        _ => layers.iter().map(|l| l.growth * l.weight_m).sum::<f64>() / thickness,
    };
    let mut lz: Vec<f64> = match guess {
        Some(g) if g.axial_stretch.len() == layers.len() => g.axial_stretch.clone(),
        _ => layers.iter().map(|l| l.growth).collect(),
    };
    for _ in 0..MAX_ITERATIONS {
        // The resultant and its total derivative by λ_r, each layer free axially.
        let (mut resultant, mut slope) = (0.0, 0.0);
        for (layer, z) in layers.iter().zip(lz.iter_mut()) {
            *z = free_axial_stretch(layer, bulk_pa, lr, *z)?;
            let (_, dpzz_dlz, dpzz_dlr, prr, dprr_dlz, dprr_dlr) =
                axial(layer, bulk_pa, lr, *z).ok_or(MechanicsError::NotConverged {
                    iterations: 0,
                    update_m: f64::NAN,
                })?;
            let dlz_dlr = -dpzz_dlr / dpzz_dlz;
            resultant += layer.weight_m * prr;
            slope += layer.weight_m * (dprr_dlr + dprr_dlz * dlz_dlr);
        }
        let mut step = -resultant / slope;
        while lr + step <= 0.0 {
            step *= 0.5;
        }
        lr += step;
        if step.abs() <= TOLERANCE * lr {
            for (layer, z) in layers.iter().zip(lz.iter_mut()) {
                *z = free_axial_stretch(layer, bulk_pa, lr, *z)?;
            }
            return Ok(PlateShape {
                in_plane_stretch: lr,
                axial_stretch: lz,
            });
        }
    }
    Err(MechanicsError::NotConverged {
        iterations: MAX_ITERATIONS,
        update_m: f64::NAN,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BULK_PA: f64 = 1.0e6;

    fn layers(growth: impl Fn(f64) -> f64, shear: impl Fn(f64) -> f64, n: usize) -> Vec<PlateLayer> {
        (0..n)
            .map(|k| {
                let z = (k as f64 + 0.5) / n as f64;
                PlateLayer {
                    growth: growth(z),
                    shear_pa: shear(z),
                    weight_m: 0.02 / n as f64,
                }
            })
            .collect()
    }

    #[test]
    fn uniform_growth_shrinks_freely() {
        let plate = layers(|_| 0.85, |_| 40e3, 8);
        let shape = solve_plate(&plate, BULK_PA, None).unwrap();
        assert!((shape.in_plane_stretch - 0.85).abs() < 1e-12, "{shape:?}");
        assert!(
            shape.axial_stretch.iter().all(|l| (l - 0.85).abs() < 1e-12),
            "{shape:?}"
        );
    }

    #[test]
    fn every_layer_is_free_axially_and_the_resultant_vanishes() {
        // A crust shrunk hard at the bottom, soft and stiffening upwards.
        let plate = layers(|z| 0.72 + 0.28 * z * z, |z| 20e3 + 40e3 * z, 12);
        let shape = solve_plate(&plate, BULK_PA, None).unwrap();
        let mut resultant = 0.0;
        for (layer, &lz) in plate.iter().zip(&shape.axial_stretch) {
            let law = NeoHookean {
                shear_pa: layer.shear_pa,
                bulk_pa: BULK_PA,
            };
            let lr = shape.in_plane_stretch;
            let p = law.with_growth(&[lr, 0.0, 0.0, lz, lr], layer.growth).unwrap().stress;
            assert!(p[3].abs() < 1e-6, "P_zz = {} Pa", p[3]);
            resultant += layer.weight_m * p[0];
        }
        assert!(resultant.abs() < 1e-9, "∫P_rr dZ = {resultant} N/m");
        // Between the layers' free growths; the crust is held in tension in plane, so it thins
        // more than it would freely, and the top, compressed in plane, thickens.
        assert!((0.72..1.0).contains(&shape.in_plane_stretch), "{shape:?}");
        assert!(shape.axial_stretch[0] < plate[0].growth, "{shape:?}");
        assert!(shape.axial_stretch[11] > plate[11].growth, "{shape:?}");
    }

    #[test]
    fn a_guess_from_the_last_shape_reaches_the_same_shape() {
        let plate = layers(|z| 0.75 + 0.2 * z, |_| 40e3, 6);
        let cold = solve_plate(&plate, BULK_PA, None).unwrap();
        let nudged = PlateShape {
            in_plane_stretch: cold.in_plane_stretch * 1.01,
            axial_stretch: cold.axial_stretch.iter().map(|l| l * 0.99).collect(),
        };
        let warm = solve_plate(&plate, BULK_PA, Some(&nudged)).unwrap();
        assert!((warm.in_plane_stretch - cold.in_plane_stretch).abs() < 1e-11);
        for (a, b) in warm.axial_stretch.iter().zip(&cold.axial_stretch) {
            assert!((a - b).abs() < 1e-11);
        }
    }
}
