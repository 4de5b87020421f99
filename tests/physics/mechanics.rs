//! Verification of the shrinkage mechanics: patch test, free uniform shrinkage, Newton's
//! quadratic convergence, inversion reported by element.

use crate::common;

use hobtwin::fem::mesh::{Geometry, Mesh, MeshSpec};
use hobtwin::physics::material::ZERO_CELSIUS_K;
use hobtwin::physics::solid::mechanics::{MechanicsError, NewtonSettings, ShearModulus, SolidLaw, SolidModel};
use hobtwin::physics::solid::shrinkage::{growth_stretch, moisture_volume_ratio, ProteinShrinkage};
use hobtwin::twin::{Inputs, Twin};

const RADIUS: f64 = 0.05;
const HEIGHT: f64 = 0.02;

fn product_mesh() -> Mesh {
    Mesh::build(
        &Geometry {
            product_radius_m: RADIUS,
            product_height_m: HEIGHT,
            pan: None,
        },
        &MeshSpec {
            product_radial: 5,
            product_axial: 6,
            product_axial_grading: 4.0,
            product_radial_grading: 3.0,
            product_radial_axis_grading: 1.0,
            pan_outer_radial: 1,
            pan_axial: 1,
            column: false,
        },
    )
}

/// Moves every node off the boundary by a smooth, element-distorting amount (the patch).
fn distorted(mut mesh: Mesh) -> Mesh {
    let tol = 1e-12;
    for n in mesh.product_nodes.clone() {
        let [r, z] = mesh.nodes[n];
        let interior = r > tol && r < RADIUS - tol && z > tol && z < HEIGHT - tol;
        if interior {
            let (sr, sz) = ((r / RADIUS * 7.3).sin(), (z / HEIGHT * 5.1).cos());
            mesh.nodes[n] = [r + 0.4e-3 * sr * sz, z + 0.1e-3 * sz * (r / RADIUS * 3.7).cos()];
        }
    }
    mesh
}

const LAW: SolidLaw = SolidLaw {
    bulk_pa: 1.0e6,
    shear: ShearModulus::Constant(40e3),
};

fn product_nodes(mesh: &Mesh) -> Vec<[f64; 2]> {
    mesh.nodes[mesh.product_nodes.clone()].to_vec()
}

#[test]
fn patch_test_homogeneous_deformation_is_in_equilibrium_inside() {
    // u = ((a − 1) R, (b − 1) Z): F = diag(a, b, a) everywhere, P constant with P_rr = P_θθ, so
    // ∇·P = 0 and every node off the traction-free faces must carry zero internal force — on a
    // distorted mesh too (the isoparametric Q9 reproduces linear fields exactly).
    let mesh = distorted(product_mesh());
    let solid = SolidModel::new(&mesh).unwrap();
    let (a, b) = (0.93, 1.04);
    let nodes = product_nodes(&mesh);
    let u: Vec<f64> = nodes
        .iter()
        .flat_map(|&[r, z]| [(a - 1.0) * r, (b - 1.0) * z])
        .collect();
    let growth = vec![1.0; nodes.len()];
    let temperature = vec![300.0; nodes.len()];
    let forces = solid.internal_forces(&LAW, &u, &growth, &temperature).unwrap();
    // The scale: the stress times a typical element face (~ 1 kPa · 1 cm²).
    let scale = forces.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(scale > 1e-3, "the homogeneous state is stressed ({scale} N)");
    let tol = 1e-12;
    for (p, &[r, z]) in nodes.iter().enumerate() {
        let on_free_face = (r - RADIUS).abs() < tol || (z - HEIGHT).abs() < tol;
        if on_free_face {
            continue;
        }
        // r-force vanishes off the side and the top; the z-force too, except on the bottom (the
        // pan's reaction), so only the free directions are checked there.
        let fr = forces[2 * p];
        assert!(fr.abs() < 1e-9 * scale, "node at ({r:.4}, {z:.4}): f_r = {fr}");
        if z > tol {
            let fz = forces[2 * p + 1];
            assert!(fz.abs() < 1e-9 * scale, "node at ({r:.4}, {z:.4}): f_z = {fz}");
        }
    }
}

#[test]
fn free_uniform_shrinkage_is_stress_free_and_scales_the_top_area() {
    // Uniform temperature and water: θ = J_M^{1/3} λ(T) everywhere, F_e = I, and the top face
    // shrinks by exactly θ² — to round-off, from a zero starting guess, on a distorted mesh.
    let mesh = distorted(product_mesh());
    let solid = SolidModel::new(&mesh).unwrap();
    let n = mesh.product_nodes.len();
    let temperature_k = 55.0 + ZERO_CELSIUS_K;
    let jm = moisture_volume_ratio(0.806, 0.75);
    let theta = growth_stretch(&ProteinShrinkage { full_stretch: 0.8 }, jm, temperature_k);
    let expected = 0.9 * ((1.0f64 - 0.806) / (1.0 - 0.75)).cbrt();
    assert!((theta - expected).abs() < 1e-14);
    let mut u = vec![0.0; solid.displacement_len()];
    let mut work = solid.work();
    let (_, report) = solid
        .solve_continued(
            &LAW,
            &vec![1.0; n],
            &vec![theta; n],
            &vec![temperature_k; n],
            &mut u,
            &mut work,
            NewtonSettings::default(),
        )
        .unwrap();
    assert!(report.iterations <= 6, "{report:?}");
    let shape = solid.shape(&mesh, &u);
    let area_ratio = 1.0 - shape.top_area_shrinkage_pct / 100.0;
    assert!(
        (area_ratio - theta * theta).abs() < 1e-12,
        "{area_ratio} vs θ² = {}",
        theta * theta
    );
    assert!((shape.volume_ratio - theta.powi(3)).abs() < 1e-12);
    assert!((shape.mean_thickness_m - theta * HEIGHT).abs() < 1e-14);
    assert!((shape.max_radius_m - theta * RADIUS).abs() < 1e-14);
    for (p, &[r, z]) in product_nodes(&mesh).iter().enumerate() {
        assert!((u[2 * p] - (theta - 1.0) * r).abs() < 1e-14);
        assert!((u[2 * p + 1] - (theta - 1.0) * z).abs() < 1e-14);
    }
}

#[test]
fn newton_converges_quadratically_on_a_large_deformation() {
    // The paper's full protein shrinkage in the lower half and none on top: a 20 % stretch
    // gradient that dishes the product. Once in the basin, each update is about the square of the
    // last (relative to the displacement scale).
    let mesh = product_mesh();
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = product_nodes(&mesh);
    let growth: Vec<f64> = nodes.iter().map(|&[_, z]| 0.8 + 0.2 * (z / HEIGHT).min(1.0)).collect();
    let temperature = vec![300.0; nodes.len()];
    let mut u = vec![0.0; solid.displacement_len()];
    let mut work = solid.work();
    let settings = NewtonSettings {
        tolerance_m: 1e-13,
        max_iterations: 30,
        reuse_tangent: false,
    };
    // Reach 90 % of the shrinkage by continuation, then take the rest in one Newton solve.
    let ones = vec![1.0; nodes.len()];
    let most: Vec<f64> = growth.iter().map(|g| 1.0 + 0.9 * (g - 1.0)).collect();
    solid
        .solve_continued(&LAW, &ones, &most, &temperature, &mut u, &mut work, settings)
        .unwrap();
    let report = solid
        .solve(&LAW, &growth, &temperature, &mut u, &mut work, settings)
        .unwrap();
    let shape = solid.shape(&mesh, &u);
    assert!(shape.top_area_shrinkage_pct > 5.0, "a large deformation: {shape:?}");
    assert!(shape.min_det_f > 0.0);
    let e: Vec<f64> = report.updates_m.as_slice().iter().map(|v| v / RADIUS).collect();
    eprintln!("relative updates {e:?}; {shape:?}");
    assert!(report.iterations <= 10, "{report:?}");
    // The last updates before round-off: e_{k+1} ≤ C e_k² with a modest C, and the order ≥ 1.8.
    let k = e.iter().position(|&v| v < 1e-3).expect("reaches the basin");
    let tail: Vec<f64> = e[k..].iter().copied().take_while(|&v| v > 1e-14).collect();
    assert!(tail.len() >= 3, "{e:?}");
    for w in tail.windows(3) {
        let order = (w[2] / w[1]).ln() / (w[1] / w[0]).ln();
        assert!(order > 1.8, "convergence order {order:.2} in {e:?}");
    }
}

#[test]
fn an_inverted_element_is_an_error_naming_it() {
    let mesh = product_mesh();
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = product_nodes(&mesh);
    // A starting guess that folds the product's top layer through itself.
    let mut u: Vec<f64> = nodes
        .iter()
        .flat_map(|&[_, z]| [0.0, if z > 0.0 { -1.5 * z } else { 0.0 }])
        .collect();
    let mut work = solid.work();
    let err = solid
        .solve(
            &LAW,
            &vec![1.0; nodes.len()],
            &vec![300.0; nodes.len()],
            &mut u,
            &mut work,
            NewtonSettings::default(),
        )
        .unwrap_err();
    match &err {
        MechanicsError::Inverted { element, .. } => {
            assert!(err.to_string().contains(&format!("element {element}")), "{err}");
            assert!(err.to_string().contains("would invert"), "{err}");
        }
        other => panic!("expected an inversion error, got {other}"),
    }
}

/// Goal: a quadratic element folded at its edge while its quadrature points stay valid (the case a
/// long flipped F5 cook reached at the side's bottom corner) is caught at the point between two
/// water nodes, where the water's transport would be pulled back through a negative det F.
#[test]
fn a_fold_on_an_element_edge_the_quadrature_points_miss_is_caught_between_water_nodes() {
    let mesh = product_mesh();
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = product_nodes(&mesh);
    // The side's first element: its edge nodes at z0 < zm < z1. Moving the middle one up to
    // within δ = 0.21 (z1 − z0) of the top one makes ∂z/∂η < 0 at η = 1 (below 0.25) but not at
    // the Gauss points η = ±√0.6 (above 0.177).
    let mut side: Vec<(usize, f64)> = nodes
        .iter()
        .enumerate()
        .filter(|(_, p)| (p[0] - RADIUS).abs() < 1e-12)
        .map(|(k, p)| (k, p[1]))
        .collect();
    side.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (z0, (middle, zm), z1) = (side[0].1, side[1], side[2].1);
    let mut u = vec![0.0; 2 * nodes.len()];
    u[2 * middle + 1] = (z1 - 0.21 * (z1 - z0)) - zm;
    let growth = vec![1.0; nodes.len()];
    let temperature = vec![300.0; nodes.len()];
    assert!(
        solid.internal_forces(&LAW, &u, &growth, &temperature).is_ok(),
        "the quadrature points see no inversion"
    );
    let edge = mesh.product_block.locate(RADIUS, z1 - 1e-9).unwrap();
    let inside = mesh.product_block.locate(0.5 * RADIUS, 0.5 * (z0 + z1)).unwrap();
    assert!(solid.check_unfolded_at(&u, &[inside]).is_ok());
    let err = solid.check_unfolded_at(&u, &[inside, edge]).unwrap_err();
    match &err {
        MechanicsError::FoldedBetweenWaterNodes {
            element,
            r_mm,
            z_mm,
            det_f,
        } => {
            assert_eq!(*element, edge.0);
            assert!(
                (r_mm - 1e3 * RADIUS).abs() < 1e-6 && (z_mm - 1e3 * z1).abs() < 1e-3,
                "{err}"
            );
            assert!(*det_f < 0.0, "{err}");
            assert!(err.to_string().contains("would fold"), "{err}");
        }
        other => panic!("expected a fold between water nodes, got {other}"),
    }
}

/// Goal: in every product scene no element inverts (det F > 0 at every quadrature point of every
/// solve — a solve that would invert one fails naming it), the burger shrinks, and the gel scenes
/// never assemble the mechanics (Sect. 5.2.3).
#[test]
fn scenes_keep_det_f_positive_and_the_gel_skips_the_mechanics() {
    for name in ["burger-f2.toml", "burger-f5.toml", "gel-f2.toml", "gel-f5.toml"] {
        let mut twin = Twin::new(common::shipped(name)).unwrap();
        twin.preheat_and_place().unwrap();
        let mut smallest = f64::INFINITY;
        let mut last = None;
        for _ in 0..132 {
            let out = twin.step(5.0, &Inputs::default()).unwrap();
            if let Some(shape) = twin.state().shape {
                smallest = smallest.min(shape.min_det_f);
            }
            last = Some(out);
        }
        let out = last.unwrap();
        let solves = twin.state().stats.mechanics_solves;
        if name.starts_with("gel") {
            assert_eq!(solves, 0, "{name}: the gel must not assemble the mechanics");
            assert!(out.shrinkage_pct.is_none() && twin.state().displacement_m.is_empty());
        } else {
            assert_eq!(solves, 132, "{name}: one solve per 5 s");
            assert!(
                smallest > 0.0 && smallest.is_finite(),
                "{name}: det F down to {smallest}"
            );
            let shrinkage = out.shrinkage_pct.expect("a burger models its shrinkage");
            assert!(shrinkage > 1.0, "{name}: shrinkage {shrinkage}");
            assert!(out.mean_thickness_m < Some(0.02) && out.top_radius_m < Some(0.05));
        }
    }
}

#[test]
fn reusing_the_tangent_reaches_the_same_equilibrium_with_fewer_factorizations() {
    let mesh = product_mesh();
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = product_nodes(&mesh);
    let temperature = vec![330.0; nodes.len()];
    let ones = vec![1.0; nodes.len()];
    // A sequence of slowly growing shrinkage, as the twin sees between its solves.
    let fields: Vec<Vec<f64>> = (1..=6)
        .map(|k| {
            nodes
                .iter()
                .map(|&[_, z]| 1.0 - 0.02 * k as f64 * (1.0 - z / HEIGHT))
                .collect()
        })
        .collect();
    let run = |reuse: bool| {
        let settings = NewtonSettings {
            tolerance_m: 1e-11,
            max_iterations: 40,
            reuse_tangent: reuse,
        };
        let mut u = vec![0.0; solid.displacement_len()];
        let mut work = solid.work();
        let mut from = ones.clone();
        let mut factorizations = 0;
        for g in &fields {
            let (_, r) = solid
                .solve_continued(&LAW, &from, g, &temperature, &mut u, &mut work, settings)
                .unwrap();
            factorizations += r.factorizations;
            from = g.clone();
        }
        (u, factorizations)
    };
    let (exact, full) = run(false);
    let (modified, reused) = run(true);
    let largest = exact
        .iter()
        .zip(&modified)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(largest < 1e-9, "equilibria differ by {largest} m");
    assert!(reused < full, "reuse {reused} vs full Newton {full} factorisations");
}

/// Goal: on the axis of a disk 20 times wider than thick, the 2D equilibrium is the plate's
/// (`hobtwin::physics::solid::plate`): with a growth that varies through the thickness only (a
/// crust shrunk hard at the bottom), the in-plane stretch at the first node column off the axis
/// and each centre-line element's axial stretch agree with the plate solved on the same
/// quadrature points to within 0.1 %.
#[test]
fn the_axis_of_a_wide_disk_deforms_as_the_plate() {
    use hobtwin::fem::element::lagrange3;
    use hobtwin::physics::solid::plate::{solve_plate, PlateLayer};
    let (radius, height) = (0.2, 0.01);
    let mesh = Mesh::build(
        &Geometry {
            product_radius_m: radius,
            product_height_m: height,
            pan: None,
        },
        &MeshSpec {
            product_radial: 24,
            product_axial: 6,
            product_axial_grading: 2.0,
            product_radial_grading: 1.0,
            product_radial_axis_grading: 1.0,
            pan_outer_radial: 1,
            pan_axial: 1,
            column: false,
        },
    );
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = product_nodes(&mesh);
    let theta = |z: f64| 0.78 + 0.22 * (z / height).powi(2);
    let growth: Vec<f64> = nodes.iter().map(|&[_, z]| theta(z)).collect();
    let temperature = vec![300.0; nodes.len()];
    let mut u = vec![0.0; solid.displacement_len()];
    let mut work = solid.work();
    let settings = NewtonSettings {
        tolerance_m: 1e-12,
        max_iterations: 40,
        reuse_tangent: false,
    };
    let ones = vec![1.0; nodes.len()];
    solid
        .solve_continued(&LAW, &ones, &growth, &temperature, &mut u, &mut work, settings)
        .unwrap();
    // The centre line and the first node column off it, bottom to top.
    let column = |r: f64| {
        let mut k: Vec<usize> = (0..nodes.len()).filter(|&k| (nodes[k][0] - r).abs() < 1e-12).collect();
        k.sort_by(|&a, &b| nodes[a][1].total_cmp(&nodes[b][1]));
        k
    };
    let mut radii: Vec<f64> = nodes.iter().map(|n| n[0]).collect();
    radii.sort_by(f64::total_cmp);
    radii.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let (axis, off_axis) = (column(0.0), column(radii[1]));
    // The plate on the centre line's quadrature points (3 per Q9 element along z).
    let gauss = [
        (-(0.6f64).sqrt(), 5.0 / 9.0),
        (0.0, 8.0 / 9.0),
        ((0.6f64).sqrt(), 5.0 / 9.0),
    ];
    let mut layers = Vec::new();
    for e in axis.windows(3).step_by(2) {
        let (za, zb) = (nodes[e[0]][1], nodes[e[2]][1]);
        for (xi, w) in gauss {
            let n = lagrange3(xi);
            let g: f64 = (0..3).map(|a| n[a] * growth[e[a]]).sum();
            layers.push(PlateLayer {
                growth: g,
                shear_pa: 40e3,
                weight_m: w * 0.5 * (zb - za),
            });
        }
    }
    let plate = solve_plate(&layers, LAW.bulk_pa, None).unwrap();
    let r1 = radii[1];
    for &k in &off_axis {
        let lr = 1.0 + u[2 * k] / r1;
        assert!(
            (lr / plate.in_plane_stretch - 1.0).abs() < 1e-3,
            "λ_r at z = {:.2} mm: 2D {lr:.5}, plate {:.5}",
            1e3 * nodes[k][1],
            plate.in_plane_stretch
        );
    }
    for (e, nodes_e) in axis.windows(3).step_by(2).enumerate() {
        let (a, b) = (nodes_e[0], nodes_e[2]);
        let two_d = ((nodes[b][1] + u[2 * b + 1]) - (nodes[a][1] + u[2 * a + 1])) / (nodes[b][1] - nodes[a][1]);
        let weights: f64 = layers[3 * e..3 * e + 3].iter().map(|l| l.weight_m).sum();
        let plate_e: f64 = (0..3)
            .map(|g| plate.axial_stretch[3 * e + g] * layers[3 * e + g].weight_m)
            .sum::<f64>()
            / weights;
        assert!(
            (two_d / plate_e - 1.0).abs() < 1e-3,
            "element {e} on the axis: λ_z 2D {two_d:.5}, plate {plate_e:.5}"
        );
    }
    println!(
        "plate λ_r {:.5}; 2D at r = {:.1} mm {:.5} (bottom) – {:.5} (top)",
        plate.in_plane_stretch,
        1e3 * r1,
        1.0 + u[2 * off_axis[0]] / r1,
        1.0 + u[2 * off_axis[off_axis.len() - 1]] / r1
    );
}
