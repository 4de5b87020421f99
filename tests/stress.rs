//! Numerical stability and failure handling under stress (issue #9): a twin never diverges
//! silently, never half-steps, never dies.

mod common;

use hobtwin::twin::{Inputs, Twin, TwinError};

/// Goal: a call of `Twin::step` whose Newton iteration cannot converge, even on the retries with
/// shorter steps, is an error that names the time, counts its retries and its failure, and leaves
/// the twin exactly as it was before the call — its clock, every unknown, its ledger — so that the
/// caller holds the last good state and may try again.
#[test]
fn a_step_that_cannot_converge_leaves_the_twin_as_it_was() {
    let scene = common::shipped("burger-f2.toml");
    let mut twin = Twin::new(scene.clone()).unwrap();
    twin.preheat_and_place().unwrap();
    twin.step(30.0, &Inputs::default()).unwrap();
    // The same state, in a model that allows one Newton iteration per step and asks for an
    // update below any round-off: no step can converge, however short.
    let mut strict = scene;
    strict.time.max_newton_iterations = 1;
    strict.time.newton_tolerance_k = 1e-300;
    let strict_model = std::sync::Arc::new(hobtwin::twin::Model::new(strict).unwrap());
    let mut failing = Twin::from_model(strict_model).with_state(twin.state().clone()).unwrap();
    let before = failing.state().clone();
    let outputs_before = failing.outputs();
    let err = failing.step(5.0, &Inputs::default()).unwrap_err();
    println!("{err}");
    assert!(matches!(err, TwinError::NotConverged { .. }), "{err}");
    let after = failing.state();
    assert_eq!(after.clock_s, before.clock_s, "the clock went back");
    assert_eq!(after.unknowns, before.unknowns, "every unknown went back");
    assert_eq!(after.ledger, before.ledger, "the energy ledger went back");
    assert_eq!(after.displacement_m, before.displacement_m);
    assert_eq!(failing.outputs(), outputs_before);
    assert_eq!(after.stats.failed_steps, before.stats.failed_steps + 1);
    assert!(
        after.stats.retried_steps > before.stats.retried_steps,
        "the step was retried shorter first: {:?}",
        after.stats
    );
    // What the failing twin holds still steps on in the normal model, as the original does.
    let mut resumed = twin.with_state(after.clone()).unwrap();
    let a = resumed.step(5.0, &Inputs::default()).unwrap();
    let b = twin.step(5.0, &Inputs::default()).unwrap();
    assert!((a.core_c - b.core_c).abs() < 1e-3, "{} against {}", a.core_c, b.core_c);
}
