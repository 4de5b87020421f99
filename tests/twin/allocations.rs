//! Heap allocations inside `Twin::step` (issue #8: none once the model is built), counted by a
//! global allocator that counts per thread (the tests run in parallel, each on its own thread).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use crate::common;

use hobtwin::studies::work_precision::Tier;

struct Counting;

thread_local! {
    // A const-initialised Cell needs no lazy set-up or destructor: safe inside the allocator.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// Allocations made by this thread so far.
fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn count() {
    // `try_with`: an allocation during thread teardown is not counted (and does not panic).
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations per one-second step of `scene`'s twin, after a minute of cooking, and the
/// heat–water matrix's numeric factorisations per step in that window.
fn allocations_per_step(scene: hobtwin::Scene) -> (f64, f64) {
    let mut twin = hobtwin::Twin::new(scene).unwrap();
    twin.preheat_and_place().unwrap();
    let inputs = hobtwin::Inputs::default();
    twin.step(60.0, &inputs).unwrap();
    let before = allocations();
    let factorizations = twin.state().stats.factorizations;
    for _ in 0..60 {
        twin.step(1.0, &inputs).unwrap();
    }
    (
        (allocations() - before) as f64 / 60.0,
        (twin.state().stats.factorizations - factorizations) as f64 / 60.0,
    )
}

/// Goal: once the model is built, a heat-only step allocates nothing on the heap: sparsity,
/// symbolic factorisation, the Cholesky scratch and every buffer are made once. (The tiers with
/// water are measured and printed; they do not meet this: faer's supernodal numeric LU allocates
/// in each factorisation.)
#[test]
fn a_heat_only_step_allocates_nothing() {
    let burger = common::shipped("burger-f2.toml");
    let (per_step, factorizations) = allocations_per_step(Tier::HeatOnly.scene(&burger).unwrap());
    println!("burger-f2, heat-only: {per_step:.2} allocations per 1 s step ({factorizations:.2} factorisations)");
    assert_eq!(per_step, 0.0);
    for tier in [Tier::NoMechanics, Tier::Full] {
        let (per_step, factorizations) = allocations_per_step(tier.scene(&burger).unwrap());
        println!(
            "burger-f2, {}: {per_step:.2} allocations per 1 s step, {factorizations:.2} LU factorisations per step",
            tier.name()
        );
    }
}

/// Goal: an equilibrium update of the shrinking solid — continuation, Newton, factorisations —
/// allocates nothing once its work space exists (the twin's remaining allocations with water are
/// faer's supernodal numeric LU of the heat–water matrix, docs/performance.md).
#[test]
fn a_mechanics_update_allocates_nothing() {
    use hobtwin::fem::mesh::{Geometry, Mesh, MeshSpec};
    use hobtwin::physics::solid::mechanics::{NewtonSettings, ShearModulus, SolidLaw, SolidModel};
    let (radius, height) = (0.05, 0.02);
    let mesh = Mesh::build(
        &Geometry {
            product_radius_m: radius,
            product_height_m: height,
            pan: None,
        },
        &MeshSpec {
            product_radial: 4,
            product_axial: 12,
            product_axial_grading: 12.0,
            product_radial_grading: 6.0,
            product_radial_axis_grading: 1.0,
            pan_outer_radial: 1,
            pan_axial: 1,
            column: false,
        },
    );
    let law = SolidLaw {
        bulk_pa: 1.0e6,
        shear: ShearModulus::Constant(40e3),
    };
    let solid = SolidModel::new(&mesh).unwrap();
    let nodes = &mesh.nodes[mesh.product_nodes.clone()];
    let growth_at = |s: f64| -> Vec<f64> { nodes.iter().map(|&[_, z]| 1.0 - s * (1.0 - z / height)).collect() };
    let temperature = vec![330.0; nodes.len()];
    let mut u = vec![0.0; solid.displacement_len()];
    let mut work = solid.work();
    let settings = NewtonSettings::default();
    // Warm up: the first solve builds the factorisations' storage.
    let (mut from, mut to) = (growth_at(0.0), growth_at(0.01));
    solid
        .solve_continued(&law, &from, &to, &temperature, &mut u, &mut work, settings)
        .unwrap();
    let before = allocations();
    let mut factorizations = 0;
    for k in 2..7 {
        std::mem::swap(&mut from, &mut to);
        to = growth_at(0.01 * k as f64);
        let measured_from = allocations();
        let (_, report) = solid
            .solve_continued(&law, &from, &to, &temperature, &mut u, &mut work, settings)
            .unwrap();
        let during = allocations() - measured_from;
        assert!(report.iterations > 0, "update {k} did no Newton iteration");
        assert_eq!(during, 0, "update {k} allocated {during} times");
        factorizations += report.factorizations;
    }
    println!(
        "five mechanics updates, {factorizations} factorisations: {} allocations in all (the test's growth vectors included)",
        allocations() - before
    );
    assert!(factorizations > 0, "the updates factorised their tangent");
}

#[test]
fn a_step_of_the_1d_solver_allocates_nothing() {
    // Heat and water with the simulated pan and its control law, then on a measured pan.
    let scene = Tier::Column.scene(&common::shipped("burger-f5.toml")).unwrap();
    let mut twin = hobtwin::twin::column::ColumnTwin::new(hobtwin::twin::column::ColumnModel::new(&scene).unwrap());
    twin.preheat_and_place().unwrap();
    let inputs = hobtwin::Inputs::default();
    twin.step(60.0, &inputs).unwrap();
    let before = allocations();
    for _ in 0..60 {
        twin.step(1.0, &inputs).unwrap();
        let _ = twin.outputs();
    }
    let simulated = allocations() - before;
    let measured = hobtwin::Inputs {
        pan_temperature_k: Some(480.0),
        ..Default::default()
    };
    let mut on_measured_pan = hobtwin::twin::column::ColumnTwin::new(
        hobtwin::twin::column::ColumnModel::new(&scene.with_measured_pan(200.0)).unwrap(),
    );
    on_measured_pan.place_product().unwrap();
    on_measured_pan.step(60.0, &measured).unwrap();
    let before = allocations();
    for _ in 0..60 {
        on_measured_pan.step(1.0, &measured).unwrap();
        let _ = on_measured_pan.outputs();
    }
    let measured_count = allocations() - before;
    println!(
        "1D solver: {simulated} allocations in 60 one-second steps (simulated pan), {measured_count} (measured pan)"
    );
    assert_eq!(simulated, 0, "the 1D solver's steps allocate");
    assert_eq!(measured_count, 0, "the 1D solver's steps on a measured pan allocate");
}
