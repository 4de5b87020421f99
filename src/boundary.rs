//! Boundary terms on 3-node faces: the shared integration of a surface heat flux q(T).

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

/// Integrates an outward heat flux `flux(T) -> (q, ∂q/∂T)` (W/m², W/(m² K)) over a face with nodal
/// temperatures `temps` (K): residual ∫ q N_i dA, Jacobian ∫ ∂q/∂T N_i N_j dA, total ∫ q dA.
pub fn surface_flux_face(coords: &[[f64; 2]; 3], temps: &[f64; 3], flux: impl Fn(f64) -> (f64, f64)) -> FaceTerms<3> {
    let mut out = FaceTerms::default();
    for (&s, &w) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
        let p = edge_point(coords, s);
        let da = axisymmetric_measure(p.r, p.length_jacobian, w);
        let t: f64 = (0..3).map(|a| p.shape[a] * temps[a]).sum();
        let (q, dq) = flux(t);
        out.total_w += q * da;
        for i in 0..3 {
            out.residual[i] += q * p.shape[i] * da;
            for j in 0..3 {
                out.jacobian[i][j] += dq * p.shape[i] * p.shape[j] * da;
            }
        }
    }
    out
}
