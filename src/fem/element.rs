//! Quadratic Lagrange elements: the 9-node quadrilateral (Q9) and its 3-node edge.
//!
//! ```text
//!  η
//!  ^   3---6---2
//!  |   |       |
//!  |   7   8   5
//!  |   |       |
//!  |   0---4---1
//!  +------------> ξ
//! ```
//! Corners first (counter-clockwise), then mid-sides, then the centre. An edge is given by its
//! nodes `[a, mid, b]` at s = -1, 0, 1.
//!
//! The axisymmetric measure `2π r |J| w` is applied in exactly one place: [`axisymmetric_measure`].
//! The axis r = 0 needs no boundary term: it is a natural (zero-flux) symmetry boundary, and the
//! measure vanishes there.

use nalgebra::Matrix2;

/// Reference coordinates (ξ, η) of the Q9 nodes.
pub const Q9_REFERENCE_NODES: [[f64; 2]; 9] = [
    [-1.0, -1.0],
    [1.0, -1.0],
    [1.0, 1.0],
    [-1.0, 1.0],
    [0.0, -1.0],
    [1.0, 0.0],
    [0.0, 1.0],
    [-1.0, 0.0],
    [0.0, 0.0],
];

/// Index (0, 1, 2 for -1, 0, 1) of each Q9 node along ξ and along η.
const XI_INDEX: [usize; 9] = [0, 2, 2, 0, 1, 2, 1, 0, 1];
const ETA_INDEX: [usize; 9] = [0, 0, 2, 2, 0, 1, 2, 1, 1];

/// The Q9 nodes as a 3 × 3 grid, `[η index][ξ index]`: the diagram above, bottom row first.
pub const Q9_GRID: [[usize; 3]; 3] = [[0, 4, 1], [7, 8, 5], [3, 6, 2]];

/// The three 1D quadratic Lagrange polynomials with nodes at -1, 0, 1.
#[inline]
pub fn lagrange3(s: f64) -> [f64; 3] {
    [0.5 * s * (s - 1.0), 1.0 - s * s, 0.5 * s * (s + 1.0)]
}

/// Derivatives of [`lagrange3`].
#[inline]
pub fn lagrange3_derivative(s: f64) -> [f64; 3] {
    [s - 0.5, -2.0 * s, s + 0.5]
}

/// Q9 shape functions at (ξ, η).
#[inline]
pub fn q9_shape(xi: f64, eta: f64) -> [f64; 9] {
    let (lx, ly) = (lagrange3(xi), lagrange3(eta));
    std::array::from_fn(|a| lx[XI_INDEX[a]] * ly[ETA_INDEX[a]])
}

/// Q9 shape-function derivatives `[∂N/∂ξ, ∂N/∂η]` at (ξ, η).
#[inline]
pub fn q9_shape_derivatives(xi: f64, eta: f64) -> [[f64; 2]; 9] {
    let (lx, ly) = (lagrange3(xi), lagrange3(eta));
    let (dx, dy) = (lagrange3_derivative(xi), lagrange3_derivative(eta));
    std::array::from_fn(|a| {
        let (i, j) = (XI_INDEX[a], ETA_INDEX[a]);
        [dx[i] * ly[j], lx[i] * dy[j]]
    })
}

/// Shape functions, physical gradients and position at one point of a mapped Q9 element.
#[derive(Debug, Clone, Copy)]
pub struct Q9Point {
    /// Shape-function values N_a.
    pub shape: [f64; 9],
    /// Physical gradients `[∂N_a/∂r, ∂N_a/∂z]` (1/m).
    pub gradient: [[f64; 2]; 9],
    /// Radius r (m).
    pub r: f64,
    /// Height z (m).
    pub z: f64,
    /// Determinant of the (r, z) Jacobian (m²).
    pub det_jacobian: f64,
}

/// Error for an element whose isoparametric map is not invertible at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DegenerateElement {
    pub det_jacobian: f64,
}

/// Evaluates the isoparametric map of the element with node coordinates `coords` (r, z in m).
pub fn q9_point(coords: &[[f64; 2]; 9], xi: f64, eta: f64) -> Result<Q9Point, DegenerateElement> {
    let shape = q9_shape(xi, eta);
    let dref = q9_shape_derivatives(xi, eta);
    let (mut r, mut z) = (0.0, 0.0);
    let mut jac: Matrix2<f64> = Matrix2::zeros(); // [[∂r/∂ξ, ∂r/∂η], [∂z/∂ξ, ∂z/∂η]]
    for a in 0..9 {
        r += shape[a] * coords[a][0];
        z += shape[a] * coords[a][1];
        for d in 0..2 {
            jac[(0, d)] += dref[a][d] * coords[a][0];
            jac[(1, d)] += dref[a][d] * coords[a][1];
        }
    }
    let det = jac.determinant();
    if det <= 0.0 || !det.is_finite() {
        return Err(DegenerateElement { det_jacobian: det });
    }
    // ∇_x N = J^{-T} ∇_ξ N
    let inv = Matrix2::new(jac[(1, 1)], -jac[(0, 1)], -jac[(1, 0)], jac[(0, 0)]) / det;
    let gradient = std::array::from_fn(|a| {
        let (gx, ge) = (dref[a][0], dref[a][1]);
        [inv[(0, 0)] * gx + inv[(1, 0)] * ge, inv[(0, 1)] * gx + inv[(1, 1)] * ge]
    });
    Ok(Q9Point {
        shape,
        gradient,
        r,
        z,
        det_jacobian: det,
    })
}

/// A Q9 element's geometry at its 3×3 Gauss points: shape values, gradients and the axisymmetric
/// measure. Computed once per shape (the reference shape once per model, the deformed one once
/// per mechanics update), not at every assembly.
#[derive(Debug, Clone, Copy)]
pub struct ElementGeometry {
    pub points: [Q9Point; 9],
    /// 2π r |J| w at each point (m³).
    pub measure: [f64; 9],
}

impl ElementGeometry {
    pub fn new(coords: &[[f64; 2]; 9]) -> Result<ElementGeometry, DegenerateElement> {
        let mut points = [None; 9];
        let mut measure = [0.0; 9];
        for (k, (xi, eta, w)) in crate::fem::quadrature::tensor_points(crate::fem::quadrature::GAUSS_3).enumerate() {
            let p = q9_point(coords, xi, eta)?;
            measure[k] = axisymmetric_measure(p.r, p.det_jacobian, w);
            points[k] = Some(p);
        }
        Ok(ElementGeometry {
            points: points.map(|p| p.expect("nine Gauss points")),
            measure,
        })
    }
}

/// The axisymmetric volume (or area) measure `2π r |J| w` (m³ for volumes, m² for faces).
///
/// Every integral of the weak form is weighted by this factor; it is the only place 2πr appears.
#[inline]
pub fn axisymmetric_measure(r: f64, det_jacobian: f64, weight: f64) -> f64 {
    2.0 * std::f64::consts::PI * r * det_jacobian * weight
}

/// Shape values, position and length scale at one point of a 3-node edge.
#[derive(Debug, Clone, Copy)]
pub struct EdgePoint {
    pub shape: [f64; 3],
    pub r: f64,
    pub z: f64,
    /// |dx/ds| (m).
    pub length_jacobian: f64,
}

/// Evaluates the 3-node edge with node coordinates `coords = [a, mid, b]` at s ∈ [-1, 1].
pub fn edge_point(coords: &[[f64; 2]; 3], s: f64) -> EdgePoint {
    let shape = lagrange3(s);
    let d = lagrange3_derivative(s);
    let (mut r, mut z, mut dr, mut dz) = (0.0, 0.0, 0.0, 0.0);
    for a in 0..3 {
        r += shape[a] * coords[a][0];
        z += shape[a] * coords[a][1];
        dr += d[a] * coords[a][0];
        dz += d[a] * coords[a][1];
    }
    EdgePoint {
        shape,
        r,
        z,
        length_jacobian: dr.hypot(dz),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_q9_grid_places_every_node_at_its_reference_coordinates() {
        for (eta_index, row) in Q9_GRID.iter().enumerate() {
            for (xi_index, &node) in row.iter().enumerate() {
                assert_eq!((XI_INDEX[node], ETA_INDEX[node]), (xi_index, eta_index), "node {node}");
            }
        }
    }

    fn sample_points() -> Vec<(f64, f64)> {
        vec![(0.0, 0.0), (0.3, -0.7), (-0.91, 0.25), (1.0, 1.0), (-0.5, 0.5)]
    }

    /// A curved-free but distorted element (mid-nodes at edge midpoints of a trapezoid).
    fn distorted_coords() -> [[f64; 2]; 9] {
        let corners = [[0.01, 0.0], [0.03, 0.001], [0.028, 0.02], [0.012, 0.018]];
        let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let c = corners;
        let centre = [
            (c[0][0] + c[1][0] + c[2][0] + c[3][0]) / 4.0,
            (c[0][1] + c[1][1] + c[2][1] + c[3][1]) / 4.0,
        ];
        [
            c[0],
            c[1],
            c[2],
            c[3],
            mid(c[0], c[1]),
            mid(c[1], c[2]),
            mid(c[2], c[3]),
            mid(c[3], c[0]),
            centre,
        ]
    }

    #[test]
    fn q9_partition_of_unity() {
        for (xi, eta) in sample_points() {
            let n = q9_shape(xi, eta);
            assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            let d = q9_shape_derivatives(xi, eta);
            for k in 0..2 {
                assert!(d.iter().map(|g| g[k]).sum::<f64>().abs() < 1e-13);
            }
        }
    }

    #[test]
    fn q9_kronecker_property() {
        for (b, node) in Q9_REFERENCE_NODES.iter().enumerate() {
            let n = q9_shape(node[0], node[1]);
            for (a, value) in n.iter().enumerate() {
                let expected = if a == b { 1.0 } else { 0.0 };
                assert!((value - expected).abs() < 1e-14, "N_{a} at node {b} = {value}");
            }
        }
    }

    #[test]
    fn q9_reference_derivatives_match_finite_differences() {
        let h = 1e-6;
        for (xi, eta) in sample_points() {
            let d = q9_shape_derivatives(xi, eta);
            let (np, nm) = (q9_shape(xi + h, eta), q9_shape(xi - h, eta));
            let (ep, em) = (q9_shape(xi, eta + h), q9_shape(xi, eta - h));
            for a in 0..9 {
                assert!((d[a][0] - (np[a] - nm[a]) / (2.0 * h)).abs() < 1e-8);
                assert!((d[a][1] - (ep[a] - em[a]) / (2.0 * h)).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn q9_physical_gradients_match_finite_differences_of_a_quadratic_field() {
        // A quadratic field u(r, z) is reproduced exactly by Q9 on an affine element, so the
        // interpolated gradient must equal the analytic one.
        let coords = distorted_coords();
        let u = |r: f64, z: f64| 3.0 + 2.0 * r - 5.0 * z + 40.0 * r * r + 7.0 * r * z - 11.0 * z * z;
        let grad = |r: f64, z: f64| [2.0 + 80.0 * r + 7.0 * z, -5.0 + 7.0 * r - 22.0 * z];
        let values: [f64; 9] = std::array::from_fn(|a| u(coords[a][0], coords[a][1]));
        for (xi, eta) in sample_points() {
            let p = q9_point(&coords, xi, eta).unwrap();
            let (mut gr, mut gz, mut val) = (0.0, 0.0, 0.0);
            for a in 0..9 {
                gr += p.gradient[a][0] * values[a];
                gz += p.gradient[a][1] * values[a];
                val += p.shape[a] * values[a];
            }
            let g = grad(p.r, p.z);
            assert!((val - u(p.r, p.z)).abs() < 1e-12);
            assert!((gr - g[0]).abs() < 1e-9, "{gr} vs {}", g[0]);
            assert!((gz - g[1]).abs() < 1e-9, "{gz} vs {}", g[1]);
        }
    }

    #[test]
    fn q9_map_rejects_inverted_element() {
        // Transposing ξ and η reverses the orientation: det J < 0 everywhere.
        let mut coords = distorted_coords();
        coords.swap(1, 3);
        coords.swap(4, 7);
        coords.swap(5, 6);
        assert!(q9_point(&coords, 0.0, 0.0).is_err());
    }

    #[test]
    fn axisymmetric_measure_integrates_a_cylinder_volume() {
        // Ring 0.01 ≤ r ≤ 0.03, 0 ≤ z ≤ 0.02: volume π (r2² − r1²) h.
        let coords = {
            let c = [[0.01, 0.0], [0.03, 0.0], [0.03, 0.02], [0.01, 0.02]];
            let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            [
                c[0],
                c[1],
                c[2],
                c[3],
                mid(c[0], c[1]),
                mid(c[1], c[2]),
                mid(c[2], c[3]),
                mid(c[3], c[0]),
                [0.02, 0.01],
            ]
        };
        let vol: f64 = crate::fem::quadrature::tensor_points(crate::fem::quadrature::GAUSS_3)
            .map(|(xi, eta, w)| {
                let p = q9_point(&coords, xi, eta).unwrap();
                axisymmetric_measure(p.r, p.det_jacobian, w)
            })
            .sum();
        let exact = std::f64::consts::PI * (0.03f64.powi(2) - 0.01f64.powi(2)) * 0.02;
        assert!((vol - exact).abs() < 1e-15 * 1e3, "{vol} vs {exact}");
    }

    #[test]
    fn edge_shape_partition_and_length() {
        let coords = [[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]];
        let len: f64 = crate::fem::quadrature::GAUSS_3
            .points
            .iter()
            .zip(crate::fem::quadrature::GAUSS_3.weights)
            .map(|(&s, &w)| {
                let p = edge_point(&coords, s);
                assert!((p.shape.iter().sum::<f64>() - 1.0).abs() < 1e-14);
                p.length_jacobian * w
            })
            .sum();
        assert!((len - 0.02).abs() < 1e-15);
    }
}
