//! Structured, graded axisymmetric (r, z) meshes of Q9 elements for the pan and the product.
//!
//! The pan occupies −thickness ≤ z ≤ 0, 0 ≤ r ≤ R_pan; the product 0 ≤ z ≤ H, 0 ≤ r ≤ R. The two
//! bodies have separate nodes (two temperature fields joined by the contact conductance, Eq. 24);
//! the pan's radial breaks reproduce the product's over 0 ≤ r ≤ R so that contact faces match
//! node for node. Elements are refined geometrically toward the contact face, where the gradients
//! are steep.

use std::ops::Range;

/// Which body an element or node belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Body {
    Pan,
    Product,
}

/// Boundary faces other than the pan–product contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceKind {
    /// Pan bottom, facing the hob glass.
    PanBottom,
    /// Pan rim r = R_pan.
    PanRim,
    /// Pan top outside the product's footprint (r ≥ R).
    PanTopOuter,
    /// Product top z = H.
    ProductTop,
    /// Product side r = R.
    ProductSide,
}

/// A 3-node boundary edge `[a, mid, b]`.
#[derive(Debug, Clone, Copy)]
pub struct Face {
    pub nodes: [usize; 3],
    pub kind: FaceKind,
}

/// A product bottom face and, when the pan is simulated, the pan top face facing it node for node.
#[derive(Debug, Clone, Copy)]
pub struct ContactFace {
    pub product: [usize; 3],
    pub pan: Option<[usize; 3]>,
}

/// Element counts and grading of a two-body mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSpec {
    /// Product elements along r.
    pub product_radial: usize,
    /// Product elements along z.
    pub product_axial: usize,
    /// Ratio largest/smallest product element along z; the smallest touches the pan.
    pub product_axial_grading: f64,
    /// Ratio of the largest product element along r to the one at the side r = R.
    pub product_radial_grading: f64,
    /// Ratio of the largest product element along r to the one on the axis r = 0: 1 grades the
    /// elements toward the side only ([`radial_breaks`]).
    pub product_radial_axis_grading: f64,
    /// Pan elements along r outside the product footprint.
    pub pan_outer_radial: usize,
    /// Pan elements through the thickness.
    pub pan_axial: usize,
    /// The 1D through-thickness tier: instead of the whole disc, a column on the axis one element
    /// wide ([`column_width_m`]) whose side is a symmetry face (no heat, water or traction crosses
    /// it), over a pan column of the same width. With nothing varying along r, every field is
    /// exactly that of a 1D model along z; the 2D kernels solve it.
    pub column: bool,
}

/// Width of the column of [`MeshSpec::column`] (m): a tenth of the product's height. Fields do not
/// vary along r in the column, so the width only sets the elements' aspect ratio.
pub fn column_width_m(product_height_m: f64) -> f64 {
    0.1 * product_height_m
}

/// Dimensions of the two bodies (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub product_radius_m: f64,
    pub product_height_m: f64,
    /// `None` when no pan is simulated (the contact temperature is prescribed or measured).
    pub pan: Option<PanGeometry>,
}

/// Pan disc dimensions (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanGeometry {
    pub radius_m: f64,
    pub thickness_m: f64,
}

/// The element breaks of the product's structured grid, for locating points.
#[derive(Debug, Clone)]
pub struct StructuredBlock {
    pub r_breaks: Vec<f64>,
    pub z_breaks: Vec<f64>,
    pub first_element: usize,
}

impl StructuredBlock {
    /// The element containing (r, z) and the point's reference coordinates in it, or `None` when
    /// the point is outside the block.
    pub fn locate(&self, r: f64, z: f64) -> Option<(usize, f64, f64)> {
        let (i, xi) = locate_1d(&self.r_breaks, r)?;
        let (j, eta) = locate_1d(&self.z_breaks, z)?;
        Some((self.first_element + j * (self.r_breaks.len() - 1) + i, xi, eta))
    }
}

fn locate_1d(breaks: &[f64], x: f64) -> Option<(usize, f64)> {
    let (first, last) = (breaks[0], *breaks.last()?);
    let tol = 1e-12 * (last - first).abs();
    if !(x >= first - tol && x <= last + tol) {
        return None;
    }
    let n = breaks.len() - 1;
    let i = breaks.partition_point(|&b| b <= x).saturating_sub(1).min(n - 1);
    let (a, b) = (breaks[i], breaks[i + 1]);
    Some((i, (2.0 * (x - a) / (b - a) - 1.0).clamp(-1.0, 1.0)))
}

/// Turning a field over, z → H − z, on the quadratic elements of `breaks` (0 … H): the matrix P
/// (nodes × nodes, nodes = [`with_midpoints`]) with `new = P old`, the L2 projection of the
/// mirrored field onto the elements. It conserves ∫ f dz (constants are in the space), and on a
/// mesh symmetric about mid-height it is the exact permutation; on a graded mesh a steep front
/// mirrored into coarse elements is averaged rather than sampled.
pub fn mirror_projection(breaks: &[f64]) -> Vec<Vec<f64>> {
    use crate::fem::element::lagrange3;
    use crate::fem::quadrature::GAUSS_3;
    let n = 2 * (breaks.len() - 1) + 1;
    let height = breaks[breaks.len() - 1];
    let basis = |z: f64| -> (usize, [f64; 3]) {
        let e = breaks
            .partition_point(|&b| b <= z)
            .saturating_sub(1)
            .min(breaks.len() - 2);
        let (a, b) = (breaks[e], breaks[e + 1]);
        (2 * e, lagrange3((2.0 * (z - a) / (b - a) - 1.0).clamp(-1.0, 1.0)))
    };
    let mut pieces: Vec<f64> = breaks
        .iter()
        .copied()
        .chain(breaks.iter().map(|b| height - b))
        .collect();
    pieces.sort_by(f64::total_cmp);
    pieces.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * height);
    let mut mass = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut overlap = nalgebra::DMatrix::<f64>::zeros(n, n);
    for w in pieces.windows(2) {
        let (a, b) = (w[0], w[1]);
        for (&s, &weight) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
            let z = 0.5 * (a + b) + 0.5 * (b - a) * s;
            let dz = 0.5 * (b - a) * weight;
            let (i0, ni) = basis(z);
            let (j0, nj) = basis(height - z);
            for (i, vi) in ni.iter().enumerate() {
                for (j, vj) in ni.iter().enumerate() {
                    mass[(i0 + i, i0 + j)] += vi * vj * dz;
                }
                for (j, vj) in nj.iter().enumerate() {
                    overlap[(i0 + i, j0 + j)] += vi * vj * dz;
                }
            }
        }
    }
    let projection = mass
        .lu()
        .solve(&overlap)
        .expect("the mass matrix of a valid 1D mesh is regular");
    (0..n).map(|i| (0..n).map(|j| projection[(i, j)]).collect()).collect()
}

/// The mesh of one scene: nodes, Q9 elements, boundary faces and the contact.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Node coordinates (r, z) in m.
    pub nodes: Vec<[f64; 2]>,
    pub elements: Vec<[usize; 9]>,
    pub element_body: Vec<Body>,
    pub faces: Vec<Face>,
    pub contact: Vec<ContactFace>,
    /// Pan nodes (empty without a simulated pan); they come first.
    pub pan_nodes: Range<usize>,
    pub product_nodes: Range<usize>,
    /// The pan thermocouple node: bottom face at r = 0 (Sect. 3.5, Eq. 29).
    pub pan_sensor_node: Option<usize>,
    pub product_block: StructuredBlock,
}

/// Breaks of `n` elements on [a, b] whose sizes grow geometrically so that the largest is `ratio`
/// times the smallest; the smallest is at `a` when `fine_at_start`, else at `b`.
pub fn graded_breaks(a: f64, b: f64, n: usize, ratio: f64, fine_at_start: bool) -> Vec<f64> {
    assert!(n >= 1 && ratio >= 1.0);
    let q = if n > 1 { ratio.powf(1.0 / (n as f64 - 1.0)) } else { 1.0 };
    let mut sizes: Vec<f64> = (0..n).map(|k| q.powi(k as i32)).collect();
    if !fine_at_start {
        sizes.reverse();
    }
    let total: f64 = sizes.iter().sum();
    let mut breaks = Vec::with_capacity(n + 1);
    let mut x = a;
    breaks.push(a);
    for s in &sizes[..n - 1] {
        x += (b - a) * s / total;
        breaks.push(x);
    }
    breaks.push(b);
    breaks
}

/// Breaks of `n` elements on [0, R] along r, fine at both ends: the sizes grow geometrically from
/// the axis to the largest element (`axis_ratio` times the axis element) and shrink from it to the
/// side (`side_ratio` times larger than the side element). The growth steps are split between the
/// two ends in proportion to the logarithms of the ratios, so both grow at about the same rate.
/// With `axis_ratio` 1 these are exactly [`graded_breaks`] fine at the side.
pub fn radial_breaks(radius: f64, n: usize, axis_ratio: f64, side_ratio: f64) -> Vec<f64> {
    assert!(n >= 1 && axis_ratio >= 1.0 && side_ratio >= 1.0);
    if axis_ratio == 1.0 || n < 3 {
        return graded_breaks(0.0, radius, n, side_ratio, false);
    }
    // n − 1 growth steps: k_axis of them on the axis side, the rest on the side's.
    let (la, ls) = (axis_ratio.ln(), side_ratio.ln());
    let steps = n - 1;
    let k_axis = ((steps as f64 * la / (la + ls)).round() as usize).clamp(1, steps - usize::from(side_ratio > 1.0));
    let k_side = steps - k_axis;
    let q_axis = axis_ratio.powf(1.0 / k_axis as f64);
    let q_side = if k_side > 0 {
        side_ratio.powf(1.0 / k_side as f64)
    } else {
        1.0
    };
    let largest = axis_ratio;
    let sizes: Vec<f64> = (0..n)
        .map(|i| {
            if i <= k_axis {
                q_axis.powi(i as i32)
            } else {
                largest / q_side.powi((i - k_axis) as i32)
            }
        })
        .collect();
    let total: f64 = sizes.iter().sum();
    let mut breaks = Vec::with_capacity(n + 1);
    let mut r = 0.0;
    breaks.push(0.0);
    for s in &sizes[..n - 1] {
        r += radius * s / total;
        breaks.push(r);
    }
    breaks.push(radius);
    breaks
}

struct Block {
    first_node: usize,
    nodes_per_row: usize,
    nr: usize,
    nz: usize,
}

impl Block {
    fn node(&self, i: usize, j: usize) -> usize {
        self.first_node + j * self.nodes_per_row + i
    }
    /// Q9 connectivity of element (ie, je), counter-clockwise in (r, z).
    fn element(&self, ie: usize, je: usize) -> [usize; 9] {
        let (i, j) = (2 * ie, 2 * je);
        [
            self.node(i, j),
            self.node(i + 2, j),
            self.node(i + 2, j + 2),
            self.node(i, j + 2),
            self.node(i + 1, j),
            self.node(i + 2, j + 1),
            self.node(i + 1, j + 2),
            self.node(i, j + 1),
            self.node(i + 1, j + 1),
        ]
    }
    fn bottom_edge(&self, ie: usize) -> [usize; 3] {
        [self.node(2 * ie, 0), self.node(2 * ie + 1, 0), self.node(2 * ie + 2, 0)]
    }
    fn top_edge(&self, ie: usize) -> [usize; 3] {
        let j = 2 * self.nz;
        [self.node(2 * ie, j), self.node(2 * ie + 1, j), self.node(2 * ie + 2, j)]
    }
    fn right_edge(&self, je: usize) -> [usize; 3] {
        let i = 2 * self.nr;
        [self.node(i, 2 * je), self.node(i, 2 * je + 1), self.node(i, 2 * je + 2)]
    }
}

/// The node coordinates along one direction of a Q9 block: the element breaks and their midpoints.
pub fn with_midpoints(breaks: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * breaks.len() - 1);
    for w in breaks.windows(2) {
        out.push(w[0]);
        out.push(0.5 * (w[0] + w[1]));
    }
    out.push(*breaks.last().unwrap());
    out
}

fn add_block(mesh: &mut Mesh, r_breaks: &[f64], z_breaks: &[f64], body: Body) -> Block {
    let (rs, zs) = (with_midpoints(r_breaks), with_midpoints(z_breaks));
    let block = Block {
        first_node: mesh.nodes.len(),
        nodes_per_row: rs.len(),
        nr: r_breaks.len() - 1,
        nz: z_breaks.len() - 1,
    };
    for &z in &zs {
        for &r in &rs {
            mesh.nodes.push([r, z]);
        }
    }
    for je in 0..block.nz {
        for ie in 0..block.nr {
            mesh.elements.push(block.element(ie, je));
            mesh.element_body.push(body);
        }
    }
    block
}

impl Mesh {
    /// Builds the structured mesh of `geometry` with the resolution of `spec`.
    pub fn build(geometry: &Geometry, spec: &MeshSpec) -> Mesh {
        let (radius, height) = (geometry.product_radius_m, geometry.product_height_m);
        let product_r = if spec.column {
            vec![0.0, column_width_m(height).min(radius)]
        } else {
            radial_breaks(
                radius,
                spec.product_radial,
                spec.product_radial_axis_grading,
                spec.product_radial_grading,
            )
        };
        let product_columns = product_r.len() - 1;
        let product_z = graded_breaks(0.0, height, spec.product_axial, spec.product_axial_grading, true);
        let mut mesh = Mesh {
            nodes: Vec::new(),
            elements: Vec::new(),
            element_body: Vec::new(),
            faces: Vec::new(),
            contact: Vec::new(),
            pan_nodes: 0..0,
            product_nodes: 0..0,
            pan_sensor_node: None,
            product_block: StructuredBlock {
                r_breaks: Vec::new(),
                z_breaks: Vec::new(),
                first_element: 0,
            },
        };

        let pan_block = geometry.pan.map(|pan| {
            let mut r = product_r.clone();
            if pan.radius_m > radius && !spec.column {
                let outer = graded_breaks(radius, pan.radius_m, spec.pan_outer_radial.max(1), 1.0, true);
                r.extend_from_slice(&outer[1..]);
            }
            let z = graded_breaks(-pan.thickness_m, 0.0, spec.pan_axial, 1.0, true);
            let block = add_block(&mut mesh, &r, &z, Body::Pan);
            mesh.pan_nodes = 0..mesh.nodes.len();
            mesh.pan_sensor_node = Some(block.node(0, 0));
            for ie in 0..block.nr {
                mesh.faces.push(Face {
                    nodes: block.bottom_edge(ie),
                    kind: FaceKind::PanBottom,
                });
                if ie >= product_columns {
                    mesh.faces.push(Face {
                        nodes: block.top_edge(ie),
                        kind: FaceKind::PanTopOuter,
                    });
                }
            }
            // A column's side is a symmetry face: no rim.
            for je in (0..block.nz).filter(|_| !spec.column) {
                mesh.faces.push(Face {
                    nodes: block.right_edge(je),
                    kind: FaceKind::PanRim,
                });
            }
            block
        });

        let first_element = mesh.elements.len();
        let product = add_block(&mut mesh, &product_r, &product_z, Body::Product);
        mesh.product_nodes = product.first_node..mesh.nodes.len();
        mesh.product_block = StructuredBlock {
            r_breaks: product_r,
            z_breaks: product_z,
            first_element,
        };
        for ie in 0..product.nr {
            mesh.faces.push(Face {
                nodes: product.top_edge(ie),
                kind: FaceKind::ProductTop,
            });
            mesh.contact.push(ContactFace {
                product: product.bottom_edge(ie),
                pan: pan_block.as_ref().map(|b| b.top_edge(ie)),
            });
        }
        for je in (0..product.nz).filter(|_| !spec.column) {
            mesh.faces.push(Face {
                nodes: product.right_edge(je),
                kind: FaceKind::ProductSide,
            });
        }
        mesh
    }

    /// Number of nodes (= temperature unknowns).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Node coordinates of element `e`.
    pub fn element_coords(&self, e: usize) -> [[f64; 2]; 9] {
        self.elements[e].map(|n| self.nodes[n])
    }

    /// Node coordinates of an edge.
    pub fn edge_coords(&self, edge: &[usize; 3]) -> [[f64; 2]; 3] {
        edge.map(|n| self.nodes[n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> MeshSpec {
        MeshSpec {
            product_radial: 4,
            product_axial: 5,
            product_axial_grading: 4.0,
            product_radial_grading: 2.0,
            product_radial_axis_grading: 1.0,
            pan_outer_radial: 3,
            pan_axial: 2,
            column: false,
        }
    }

    fn geometry() -> Geometry {
        Geometry {
            product_radius_m: 0.05,
            product_height_m: 0.02,
            pan: Some(PanGeometry {
                radius_m: 0.105,
                thickness_m: 0.005,
            }),
        }
    }

    #[test]
    fn graded_breaks_span_interval_with_requested_ratio() {
        let b = graded_breaks(0.0, 0.02, 6, 8.0, true);
        assert_eq!(b.len(), 7);
        assert_eq!(b[0], 0.0);
        assert!((b[6] - 0.02).abs() < 1e-18);
        let sizes: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        assert!((sizes[5] / sizes[0] - 8.0).abs() < 1e-9);
        assert!(sizes.windows(2).all(|s| s[1] > s[0]));
    }

    #[test]
    fn radial_breaks_are_fine_at_both_ends_with_the_requested_ratios() {
        let b = radial_breaks(0.05, 5, 4.0, 2.0);
        assert_eq!((b.len(), b[0], b[5]), (6, 0.0, 0.05));
        let sizes: Vec<f64> = b.windows(2).map(|w| w[1] - w[0]).collect();
        let largest = sizes.iter().copied().fold(0.0, f64::max);
        assert!((largest / sizes[0] - 4.0).abs() < 1e-9, "axis ratio: {sizes:?}");
        assert!((largest / sizes[4] - 2.0).abs() < 1e-9, "side ratio: {sizes:?}");
        let peak = sizes.iter().position(|&s| s == largest).unwrap();
        assert!(
            sizes[..=peak].windows(2).all(|s| s[1] > s[0]),
            "growing from the axis: {sizes:?}"
        );
        assert!(
            sizes[peak..].windows(2).all(|s| s[1] < s[0]),
            "shrinking to the side: {sizes:?}"
        );
    }

    #[test]
    fn radial_breaks_without_axis_grading_are_the_side_graded_breaks() {
        for n in 1..8 {
            assert_eq!(
                radial_breaks(0.05, n, 1.0, 6.0),
                graded_breaks(0.0, 0.05, n, 6.0, false)
            );
        }
    }

    #[test]
    fn mesh_counts_and_contact_match_node_for_node() {
        let mesh = Mesh::build(&geometry(), &spec());
        let pan_nodes = (2 * (4 + 3) + 1) * (2 * 2 + 1);
        let product_nodes = (2 * 4 + 1) * (2 * 5 + 1);
        assert_eq!(mesh.node_count(), pan_nodes + product_nodes);
        assert_eq!(mesh.elements.len(), 7 * 2 + 4 * 5);
        assert_eq!(mesh.contact.len(), 4);
        for c in &mesh.contact {
            let pan = c.pan.unwrap();
            for k in 0..3 {
                let (p, q) = (mesh.nodes[c.product[k]], mesh.nodes[pan[k]]);
                assert_eq!(p[0], q[0]);
                assert_eq!(p[1], 0.0);
                assert_eq!(q[1], 0.0);
            }
        }
        let sensor = mesh.nodes[mesh.pan_sensor_node.unwrap()];
        assert_eq!(sensor, [0.0, -0.005]);
    }

    #[test]
    fn every_element_has_positive_jacobian() {
        let mesh = Mesh::build(&geometry(), &spec());
        for e in 0..mesh.elements.len() {
            let p = crate::fem::element::q9_point(&mesh.element_coords(e), 0.2, -0.3).unwrap();
            assert!(p.det_jacobian > 0.0);
        }
    }

    #[test]
    fn locate_finds_the_element_and_reference_point() {
        let mesh = Mesh::build(&geometry(), &spec());
        let (e, xi, eta) = mesh.product_block.locate(0.0, 0.010).unwrap();
        let coords = mesh.element_coords(e);
        let p = crate::fem::element::q9_point(&coords, xi, eta).unwrap();
        assert!(p.r.abs() < 1e-15 && (p.z - 0.010).abs() < 1e-15);
        assert!(mesh.product_block.locate(0.06, 0.01).is_none());
    }
}
