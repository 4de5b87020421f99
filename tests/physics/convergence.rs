//! Verification by manufactured solutions and by refinement.

use crate::common;

use hobtwin::fem::assembly::{scatter_matrix, scatter_vector, SparsityPattern};
use hobtwin::fem::element::{axisymmetric_measure, edge_point, q9_point};
use hobtwin::fem::mesh::{FaceKind, Geometry, Mesh, MeshSpec};
use hobtwin::fem::quadrature::{tensor_points, GAUSS_3, GAUSS_4};
use hobtwin::numerics::solver::{LinearSolverKind, SparseSolver, SymbolicFactorization};
use hobtwin::physics::heat::{element_heat, element_load, ElementHeat, HeatKernel};
use hobtwin::physics::laws::convection::convection_face;
use hobtwin::physics::material::Material;
use hobtwin::scene::{Integrator, Refinement};
use hobtwin::twin::{Inputs, Twin};

use std::f64::consts::PI;

fn exact(r: f64, z: f64) -> f64 {
    (PI * r / 2.0).cos() * z.exp()
}

/// −(1/r) ∂_r(r ∂_r u) − ∂_zz u for `exact`, including the 1/r term.
fn source(r: f64, z: f64) -> f64 {
    (PI * PI / 4.0 - 1.0) * exact(r, z) + PI / (2.0 * r) * (PI * r / 2.0).sin() * z.exp()
}

/// Outward normal derivative of `exact` on the boundary faces of the unit square.
fn normal_derivative(kind: FaceKind, r: f64, z: f64) -> f64 {
    match kind {
        FaceKind::ProductSide => -(PI / 2.0) * (PI * r / 2.0).sin() * z.exp(),
        FaceKind::ProductTop => exact(r, z),
        _ => unreachable!(),
    }
}

/// Solves −∇·∇u = f on 0 ≤ r, z ≤ 1 with Robin faces −∂u/∂n = (u − g), h = 1, at r = 1, z = 0 and
/// z = 1 (g from the exact solution) and the axis as natural symmetry; returns the L2 error.
fn manufactured_l2_error(n: usize) -> f64 {
    let spec = MeshSpec {
        product_radial: n,
        product_axial: n,
        product_axial_grading: 1.0,
        product_radial_grading: 1.0,
        product_radial_axis_grading: 1.0,
        pan_outer_radial: 1,
        pan_axial: 1,
        column: false,
    };
    let mesh = Mesh::build(
        &Geometry {
            product_radius_m: 1.0,
            product_height_m: 1.0,
            pan: None,
        },
        &spec,
    );
    let material = Material::Constant {
        density_kg_m3: 1.0,
        specific_heat_j_kgk: 1.0,
        conductivity_w_mk: 1.0,
    };
    let pairs = mesh
        .elements
        .iter()
        .flat_map(|el| el.iter().flat_map(move |&a| el.iter().map(move |&b| (a, b))));
    let pattern = SparsityPattern::from_pairs(mesh.node_count(), pairs.collect::<Vec<_>>());
    let mut values = vec![0.0; pattern.nonzeros()];
    let mut rhs = vec![0.0; mesh.node_count()];
    let mut eh = ElementHeat::default();
    let kernel = HeatKernel {
        exact_jacobian: true,
        water_enthalpy: true,
        jacobian: true,
        conduction: true,
    };
    for (e, el) in mesh.elements.iter().enumerate() {
        let coords = mesh.element_coords(e);
        element_heat(
            &coords, &coords, &[0.0; 9], &[0.0; 9], &material, 0.0, 1.0, kernel, &mut eh,
        )
        .unwrap();
        scatter_matrix(&mut values, &pattern.block_positions(el, el), |i, j| {
            eh.jacobian[(i, j)]
        });
        scatter_vector(&mut rhs, el, &element_load(&coords, source).unwrap());
    }
    // Robin faces: the side and top from the mesh, the bottom from the contact faces.
    let mut robin: Vec<([usize; 3], FaceKind)> = mesh
        .faces
        .iter()
        .filter(|f| matches!(f.kind, FaceKind::ProductSide | FaceKind::ProductTop))
        .map(|f| (f.nodes, f.kind))
        .collect();
    robin.extend(mesh.contact.iter().map(|c| (c.product, FaceKind::PanTopOuter)));
    for (nodes, kind) in robin {
        let coords = mesh.edge_coords(&nodes);
        let terms = convection_face(&coords, &[0.0; 3], 1.0, 0.0);
        scatter_matrix(&mut values, &pattern.block_positions(&nodes, &nodes), |i, j| {
            terms.jacobian[i][j]
        });
        for (&s, &w) in GAUSS_3.points.iter().zip(GAUSS_3.weights) {
            let p = edge_point(&coords, s);
            let dudn = if kind == FaceKind::PanTopOuter {
                -exact(p.r, p.z)
            } else {
                normal_derivative(kind, p.r, p.z)
            };
            let g = exact(p.r, p.z) + dudn;
            let da = axisymmetric_measure(p.r, p.length_jacobian, w);
            for a in 0..3 {
                rhs[nodes[a]] += g * p.shape[a] * da;
            }
        }
    }
    let mut solver = SparseSolver::new(SymbolicFactorization::new(&pattern, LinearSolverKind::Cholesky).unwrap());
    solver.factorize(pattern.matrix(&values)).unwrap();
    solver.solve_in_place(&mut rhs);
    let mut err2 = 0.0;
    for (e, el) in mesh.elements.iter().enumerate() {
        for (xi, eta, w) in tensor_points(GAUSS_4) {
            let p = q9_point(&mesh.element_coords(e), xi, eta).unwrap();
            let uh: f64 = (0..9).map(|a| p.shape[a] * rhs[el[a]]).sum();
            err2 += (uh - exact(p.r, p.z)).powi(2) * axisymmetric_measure(p.r, p.det_jacobian, w);
        }
    }
    err2.sqrt()
}

/// Goal: the L2 error of Q9 elements falls as h³ on an r–z manufactured solution whose source has
/// the axisymmetric 1/r term. Mesh: uniform n × n on the unit square, n = 2…16. Boundaries: axis
/// natural, Robin elsewhere. Reference: u = cos(πr/2) eᶻ.
#[test]
fn manufactured_solution_converges_at_third_order_in_l2() {
    let errors: Vec<f64> = [2, 4, 8, 16].iter().map(|&n| manufactured_l2_error(n)).collect();
    let rates: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("L2 errors {errors:?}, rates {rates:?}");
    for rate in &rates[1..] {
        assert!(
            (2.8..3.4).contains(rate),
            "observed L2 order {rate:.3} (errors {errors:?})"
        );
    }
}

/// The temperature 2 mm above the contact at t = 120 s of the constant-property product on a 140 °C
/// pan, with uniform steps `dt` (no grading) and the given integrator.
fn z2mm_at_120s(integrator: Integrator, dt: f64) -> f64 {
    let extra = format!(
        "[mesh]\nproduct_radial = 4\nproduct_axial = 6\n[time]\nintegrator = \"{}\"\nmax_step_s = {dt}\nfirst_step_s = {dt}\nstep_growth = 1.0\nnewton_tolerance_k = 1e-10\n",
        match integrator {
            Integrator::BackwardEuler => "backward-euler",
            Integrator::Bdf2 => "bdf2",
            Integrator::CrankNicolson => "crank-nicolson",
        }
    );
    let scene = common::parse(&common::constant_product_scene(200.0, 5.0, &extra));
    let mut twin = Twin::new(scene).unwrap();
    twin.place_product().unwrap();
    twin.step(120.0, &Inputs::default()).unwrap().z2mm_c
}

/// Goal: backward Euler converges at first order in time, BDF2 and Crank–Nicolson at second.
/// Same mesh at every step size, so spatial error cancels; reference: Δt = 0.05 s.
#[test]
fn time_integrators_converge_at_their_order() {
    for (integrator, order) in [
        (Integrator::BackwardEuler, 1.0),
        (Integrator::Bdf2, 2.0),
        (Integrator::CrankNicolson, 2.0),
    ] {
        let reference = z2mm_at_120s(integrator, 0.05);
        let errors: Vec<f64> = [4.0, 2.0, 1.0]
            .iter()
            .map(|&dt| (z2mm_at_120s(integrator, dt) - reference).abs())
            .collect();
        let rates: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{integrator:?}: errors {errors:?} rates {rates:?}");
        for rate in rates {
            assert!(
                (rate - order).abs() < 0.3,
                "{integrator:?}: observed order {rate:.3}, expected {order}"
            );
        }
    }
}

/// Goal: the verification scenes are converged: core, z2mm and top at every 5 s row change by at
/// most 0.05 °C when elements per direction and 1/Δt are doubled.
#[test]
fn verification_scenes_are_converged_under_refinement() {
    for name in [
        "bench/b1-f2.toml",
        "bench/b1-f5.toml",
        "bench/b2-f2.toml",
        "bench/b2-f5.toml",
    ] {
        let scene = common::shipped(name);
        let study =
            hobtwin::studies::bench::refinement_study(&scene, Refinement::Both, &[1.0, 2.0], 1, 0.0, None, |_| {})
                .unwrap();
        let change = study.levels[0].change_to_next_c.unwrap();
        println!(
            "{name}: max change core {:.4} z2mm {:.4} top {:.4} °C",
            change[0], change[1], change[2]
        );
        for (probe, c) in ["core", "z2mm", "top"].iter().zip(change) {
            assert!(c <= 0.05, "{name}: {probe} changes by {c:.4} °C under refinement");
        }
    }
}
