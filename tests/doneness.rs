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

/// The emulated cook (hob, pan and product simulated) run past 660 s, and its pan sensor every
/// second: what the emulator would publish, without its noise.
fn emulated_pan(scene: &hobtwin::Scene, seconds: usize) -> Vec<f64> {
    let mut hob = Twin::new(scene.clone()).unwrap();
    hob.preheat_and_place().unwrap();
    let mut pan = vec![hob.outputs().pan_sensor_c];
    for _ in 0..seconds {
        pan.push(hob.step(1.0, &Inputs::default()).unwrap().pan_sensor_c);
    }
    pan
}

/// Goal: at F2 and F5, the forecast made at 120 s of when the core reaches 71.1 °C — a look-ahead
/// of the model with the pan held at its present temperature, not knowing the hob's future — is
/// within ±5 % of when the measured-pan twin then sees it happen.
#[test]
fn the_forecast_at_120_s_of_the_core_reaching_the_target_is_within_5_percent() {
    for (name, seconds) in [("burger-f2.toml", 1800), ("burger-f5.toml", 1200)] {
        let mut scene = common::shipped(name);
        scene.duration_s = seconds as f64;
        let pan = emulated_pan(&scene, seconds);
        let mut twin = Twin::new(hobtwin::driver::measured_pan_scene(&scene, pan[0])).unwrap();
        twin.place_product().unwrap();
        let inputs = |c: f64| Inputs {
            pan_temperature_k: Some(c + hobtwin::material::ZERO_CELSIUS_K),
            ..Inputs::default()
        };
        let mut forecast = None;
        let mut seen = None;
        let mut last = (0.0, twin.outputs().core_c);
        for (k, &p) in pan.iter().enumerate().skip(1) {
            let o = twin.step(1.0, &inputs(p)).unwrap();
            if k == 120 {
                let f = hobtwin::doneness::forecast(&twin, &inputs(p), Default::default()).unwrap();
                forecast = Some(f);
            }
            if seen.is_none() && o.core_c >= GROUND_BEEF_TARGET_C {
                let (t0, c0) = last;
                seen = Some(t0 + (o.time_s - t0) * (GROUND_BEEF_TARGET_C - c0) / (o.core_c - c0));
                break;
            }
            last = (o.time_s, o.core_c);
        }
        let forecast = forecast.unwrap();
        let seen = seen.unwrap_or_else(|| panic!("{name}: the core never reached 71.1 °C in {seconds} s"));
        let predicted = forecast.core_at_s.expect("reachable");
        let error = (predicted - seen) / seen;
        println!(
            "{name}: forecast at {:.0} s: core at 71.1 °C at {predicted:.1} s; seen at {seen:.1} s ({:+.2} %); cold spot {:?}",
            forecast.made_at_s,
            100.0 * error,
            forecast.cold_spot_at_s
        );
        assert!(error.abs() <= 0.05, "{name}: {:+.2} %", 100.0 * error);
    }
}

/// Goal: single-sided, the cold spot on top does not reach the target within the horizon: the
/// forecast says so (no time) instead of inventing one.
#[test]
fn an_unreachable_target_is_reported_as_such() {
    let scene = common::shipped("burger-f2.toml");
    let mut twin = Twin::new(hobtwin::driver::measured_pan_scene(&scene, 137.0)).unwrap();
    twin.place_product().unwrap();
    let inputs = Inputs {
        pan_temperature_k: Some(137.0 + hobtwin::material::ZERO_CELSIUS_K),
        ..Inputs::default()
    };
    twin.step(60.0, &inputs).unwrap();
    let f = hobtwin::doneness::forecast(
        &twin,
        &inputs,
        hobtwin::doneness::ForecastSettings {
            horizon_s: 900.0,
            ..Default::default()
        },
    )
    .unwrap();
    println!("{f:?}");
    assert_eq!(f.cold_spot_at_s, None, "not reachable without flipping");
    assert!(
        (twin.outputs().time_s - 60.0).abs() < 1e-9,
        "the forecast forks: the twin is untouched"
    );
}
