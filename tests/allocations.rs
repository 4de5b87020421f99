//! Heap allocations inside `Twin::step` (issue #8: none once the model is built), counted by a
//! global allocator that counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

mod common;

use hobtwin::work_precision::Tier;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations per one-second step of `scene`'s twin, after a minute of cooking.
fn allocations_per_step(scene: hobtwin::Scene) -> f64 {
    let mut twin = hobtwin::Twin::new(scene).unwrap();
    twin.preheat_and_place().unwrap();
    let inputs = hobtwin::Inputs::default();
    twin.step(60.0, &inputs).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..60 {
        twin.step(1.0, &inputs).unwrap();
    }
    (ALLOCATIONS.load(Ordering::Relaxed) - before) as f64 / 60.0
}

/// Goal: once the model is built, a heat-only step allocates nothing on the heap: sparsity,
/// symbolic factorisation, the Cholesky scratch and every buffer are made once. (The tiers with
/// water and mechanics are measured and printed; they do not meet this yet: faer's supernodal
/// numeric LU allocates in each factorisation, and the mechanics solve its work vectors.)
#[test]
fn a_heat_only_step_allocates_nothing() {
    let burger = common::shipped("burger-f2.toml");
    let per_step = allocations_per_step(Tier::HeatOnly.scene(&burger).unwrap());
    println!("burger-f2, heat-only: {per_step:.2} allocations per 1 s step");
    assert_eq!(per_step, 0.0);
    for tier in [Tier::NoMechanics, Tier::Full] {
        let per_step = allocations_per_step(tier.scene(&burger).unwrap());
        println!(
            "burger-f2, {}: {per_step:.2} allocations per 1 s step (not yet 0)",
            tier.name()
        );
    }
}
