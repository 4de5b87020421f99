//! Convection to the surrounding air on exposed faces, q = h (T − T_amb) outward (Eq. 27).

use crate::element::{axisymmetric_measure, edge_point};
use crate::quadrature::GAUSS_3;

/// Residual, Jacobian and total of a boundary term on a face of `N` nodes.
#[derive(Debug, Clone, Copy)]
pub struct FaceTerms<const N: usize> {
    /// ∫ q N_i dA (W), q positive out of the body owning the first nodes.
    pub residual: [f64; N],
    pub jacobian: [[f64; N]; N],
    /// ∫ q dA (W).
    pub total_w: f64,
}

impl<const N: usize> Default for FaceTerms<N> {
    fn default() -> Self {
        FaceTerms {
            residual: [0.0; N],
            jacobian: [[0.0; N]; N],
            total_w: 0.0,
        }
    }
}

/// Convective loss through a 3-node face with nodal temperatures `temps` (K).
pub fn convection_face(coords: &[[f64; 2]; 3], temps: &[f64; 3], h_w_m2k: f64, ambient_k: f64) -> FaceTerms<3> {
    let mut out = FaceTerms::default();
    for (&s, &w) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
        let p = edge_point(coords, s);
        let da = axisymmetric_measure(p.r, p.length_jacobian, w);
        let t: f64 = (0..3).map(|a| p.shape[a] * temps[a]).sum();
        let q = h_w_m2k * (t - ambient_k);
        out.total_w += q * da;
        for i in 0..3 {
            out.residual[i] += q * p.shape[i] * da;
            for j in 0..3 {
                out.jacobian[i][j] += h_w_m2k * p.shape[i] * p.shape[j] * da;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_excess_temperature_loses_h_times_area() {
        // Annulus 0.01..0.03 m at z = 0, 10 K above ambient.
        let coords = [[0.01, 0.0], [0.02, 0.0], [0.03, 0.0]];
        let f = convection_face(&coords, &[310.0; 3], 5.0, 300.0);
        let area = std::f64::consts::PI * (0.03f64.powi(2) - 0.01f64.powi(2));
        assert!((f.total_w - 50.0 * area).abs() < 1e-12);
        assert!((f.residual.iter().sum::<f64>() - f.total_w).abs() < 1e-14);
    }
}
