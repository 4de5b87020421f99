//! Doneness from the field: the cold spot and the least-treated point's log reduction.

mod common;

use hobtwin::doneness::{DonenessTracker, GROUND_BEEF_TARGET_C};
use hobtwin::lethality::{LethalityLedger, ThermalDeath};
use hobtwin::twin::{Inputs, Twin};

const PATHOGEN: ThermalDeath = ThermalDeath::E_COLI_O157_GROUND_BEEF;

/// Goal: a product held at one constant temperature everywhere accumulates exactly t/D(T) at every
/// point (the closed form), and its cold spot is at that temperature.
#[test]
fn a_uniform_constant_temperature_gives_the_closed_form_log_reduction() {
    let t_c = 62.0;
    let text = common::constant_product_scene(200.0, 5.0, "")
        .replace(
            "initial_temperature_c = 23.4",
            &format!("initial_temperature_c = {t_c}"),
        )
        .replace("temperature_c = 140.0", &format!("temperature_c = {t_c}"))
        .replace("temperature_c = 25.0", &format!("temperature_c = {t_c}"));
    let mut twin = Twin::new(common::parse(&text)).unwrap();
    twin.place_product().unwrap();
    let mut tracker = DonenessTracker::new(PATHOGEN, GROUND_BEEF_TARGET_C, t_c);
    tracker.update(&twin).unwrap();
    let mut now = None;
    for _ in 0..120 {
        twin.step(5.0, &Inputs::default()).unwrap();
        now = tracker.update(&twin);
    }
    let now = now.unwrap();
    let exact = now.time_s / PATHOGEN.d_s(t_c);
    assert!((now.time_s - 600.0).abs() < 1e-9);
    assert!(
        ((now.log_reduction - exact) / exact).abs() < 1e-9,
        "{} vs {exact}",
        now.log_reduction
    );
    assert!((now.cold_spot_c - t_c).abs() < 1e-9);
    assert_eq!(now.seconds_above_threshold_s, 600.0);
    assert_eq!(now.percent_to_target, 0.0);
}

/// Goal: in the single-sided burger cook the cold spot is the top, colder than the core; the
/// least-treated point has no more log reduction than the core's own history gives; percent to
/// target only grows.
#[test]
fn the_cold_spot_of_a_single_sided_cook_is_above_the_core() {
    let scene = common::shipped("burger-f2.toml");
    let height = scene.product.height_m;
    let initial = scene.product.initial_temperature_c;
    let mut twin = Twin::new(scene).unwrap();
    twin.preheat_and_place().unwrap();
    let mut tracker = DonenessTracker::new(PATHOGEN, GROUND_BEEF_TARGET_C, initial);
    let mut core = LethalityLedger::default();
    tracker.update(&twin).unwrap();
    core.advance(&PATHOGEN, twin.outputs().core_c, 0.0);
    let mut last_percent = 0.0;
    let mut now = None;
    for _ in 0..132 {
        twin.step(5.0, &Inputs::default()).unwrap();
        let n = tracker.update(&twin).unwrap();
        core.advance(&PATHOGEN, twin.outputs().core_c, 5.0);
        assert!(n.percent_to_target >= last_percent - 1e-9);
        last_percent = n.percent_to_target;
        now = Some(n);
    }
    let now = now.unwrap();
    let o = twin.outputs();
    println!(
        "at {} s: cold spot {:.2} °C at r = {:.1} mm, z = {:.1} mm; core {:.2} °C; log reduction {:.3} (core {:.3})",
        now.time_s,
        now.cold_spot_c,
        1e3 * now.cold_spot_r_m,
        1e3 * now.cold_spot_z_m,
        o.core_c,
        now.log_reduction,
        core.log_reduction
    );
    assert!(now.cold_spot_c < o.core_c - 5.0);
    assert!(now.cold_spot_z_m > 0.5 * height, "the cold spot is in the upper half");
    assert!(now.log_reduction <= core.log_reduction);
    assert!(now.percent_to_target > 0.0 && now.percent_to_target < 100.0);
}
