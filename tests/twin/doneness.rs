//! Doneness from the field (issue #7): the cold spot, the least-treated point's log reduction,
//! forecasts of the model against what the twin then sees, flipping, resting, the states.

use crate::common;

use hobtwin::doneness::{
    confirm, forecast, forecast_along, DonenessConfig, DonenessState, DonenessTracker, GROUND_BEEF_TARGET_C,
};
use hobtwin::physics::lethality::{LethalityLedger, ThermalDeath};
use hobtwin::physics::material::ZERO_CELSIUS_K;
use hobtwin::twin::{Inputs, Twin};

const PATHOGEN: ThermalDeath = ThermalDeath::E_COLI_O157_GROUND_BEEF;

fn pan(c: f64) -> Inputs {
    Inputs {
        pan_temperature_k: Some(c + ZERO_CELSIUS_K),
        ..Inputs::default()
    }
}

/// The first upward crossing of `target` between two samples, interpolated.
fn crossing(target: f64, (t0, v0): (f64, f64), (t1, v1): (f64, f64)) -> f64 {
    t0 + (t1 - t0) * (target - v0) / (v1 - v0)
}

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
    let scene = common::parse(&text);
    let mut twin = Twin::new(scene.clone()).unwrap();
    twin.place_product().unwrap();
    let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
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

/// Goal: in the single-sided burger cook the cold spot is near the top, colder than the core; the
/// least-treated point has no more log reduction than the core's own history gives; percent to
/// target only grows; the evaporating surface is colder still.
#[test]
fn the_cold_spot_of_a_single_sided_cook_is_above_the_core() {
    let scene = common::shipped("burger-f2.toml");
    let height = scene.product.height_m;
    let mut twin = Twin::new(scene.clone()).unwrap();
    twin.preheat_and_place().unwrap();
    let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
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
        "at {} s: cold spot {:.2} °C at z = {:.1} mm; core {:.2} °C; surface min {:.2} °C; log reduction {:.3} \
         (core {:.3}); water retained {:.2} %, energy supplied {:.0} J, absorbed {:.0} J",
        now.time_s,
        now.cold_spot_c,
        1e3 * now.cold_spot_z_m,
        o.core_c,
        now.surface_min_c,
        now.log_reduction,
        core.log_reduction,
        now.water_retained_pct,
        now.energy_supplied_j,
        now.energy_absorbed_j
    );
    assert!(now.cold_spot_c < o.core_c - 5.0);
    assert!(now.cold_spot_z_m > 0.5 * height, "the cold spot is in the upper half");
    assert!(now.surface_min_c <= now.cold_spot_c);
    assert!(now.log_reduction <= core.log_reduction);
    assert!(now.percent_to_target > 0.0 && now.percent_to_target < 100.0);
    // Juiciness and energy are the twin's own balances since placement.
    assert!(
        (now.water_retained_pct
            - (100.0 - 100.0 * twin.water_balance().evaporated_kg / twin.water_balance().initial_kg))
            .abs()
            < 1.5
    );
    let hob_j = o.energy_j.expect("the emulated hob's energy");
    assert!((now.energy_supplied_j - hob_j).abs() < 1e-6 * hob_j);
    assert!((now.energy_absorbed_j - o.absorbed_energy_j).abs() < 1e-6 * o.absorbed_energy_j);
}

/// The emulated cook (hob, pan and product simulated, as `hobtwin emulate` publishes it without
/// noise): the pan sensor every second for `seconds` after placement, the product turned over at
/// `flip_at_s`.
fn emulated_pan(scene: &hobtwin::Scene, seconds: usize, flip_at_s: Option<f64>) -> Vec<f64> {
    let mut hob = Twin::new(scene.clone()).unwrap();
    hob.preheat_and_place().unwrap();
    let mut pan = vec![hob.outputs().pan_sensor_c];
    for k in 1..=seconds {
        pan.push(hob.step(1.0, &Inputs::default()).unwrap().pan_sensor_c);
        if flip_at_s == Some(k as f64) {
            hob.flip_product().unwrap();
        }
    }
    pan
}

/// The measured-pan twin on an emulated pan series, as the live service runs it.
struct PanDriven {
    twin: Twin,
    tracker: DonenessTracker,
    pan: Vec<f64>,
    second: usize,
}

impl PanDriven {
    fn new(scene: &hobtwin::Scene, pan: Vec<f64>) -> PanDriven {
        let mut twin = Twin::new(scene.with_measured_pan(pan[0])).unwrap();
        twin.place_product().unwrap();
        let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
        tracker.update(&twin);
        PanDriven {
            twin,
            tracker,
            pan,
            second: 0,
        }
    }

    /// One second with the next sample; `None` at the end of the series.
    fn step(&mut self) -> Option<hobtwin::doneness::DonenessNow> {
        self.second += 1;
        let p = *self.pan.get(self.second)?;
        self.twin.step(1.0, &pan(p)).unwrap();
        self.tracker.update(&self.twin)
    }

    fn forecast(&self) -> hobtwin::doneness::Forecast {
        forecast(&self.twin, &self.tracker, &pan(self.pan[self.second])).unwrap()
    }
}

/// Goal: at F2 and F5, the forecast made at 120 s of when the core reaches 71.1 °C — a look-ahead
/// of the model with the pan held at its present temperature, not knowing the hob's future — is
/// within ±5 % of when the measured-pan twin then sees it happen, and inside its own range.
#[test]
fn the_forecast_at_120_s_of_the_core_reaching_the_target_is_within_5_percent() {
    for (name, seconds) in [("burger-f2.toml", 1800), ("burger-f5.toml", 1200)] {
        let mut scene = common::shipped(name);
        scene.duration_s = seconds as f64;
        let mut run = PanDriven::new(&scene, emulated_pan(&scene, seconds, None));
        let mut predicted = None;
        let mut seen = None;
        let mut last = (0.0, run.twin.outputs().core_c);
        while let Some(n) = run.step() {
            if run.second == 120 {
                predicted = Some(run.forecast());
            }
            if n.core_c >= GROUND_BEEF_TARGET_C {
                seen = Some(crossing(GROUND_BEEF_TARGET_C, last, (n.time_s, n.core_c)));
                break;
            }
            last = (n.time_s, n.core_c);
        }
        let f = predicted.unwrap();
        let seen = seen.unwrap_or_else(|| panic!("{name}: the core never reached 71.1 °C in {seconds} s"));
        let at = f.core.at_s.expect("reachable");
        let error = (at - seen) / seen;
        println!(
            "{name}: forecast at {:.0} s: core at 71.1 °C at {at:.1} s ({:.0}–{:.0} s); seen at {seen:.1} s ({:+.2} %)",
            f.made_at_s,
            f.core.earliest_s.unwrap(),
            f.core.latest_s.unwrap(),
            100.0 * error
        );
        assert!(error.abs() <= 0.05, "{name}: {:+.2} %", 100.0 * error);
        assert!(f.core.earliest_s.unwrap() <= seen && seen <= f.core.latest_s.unwrap());
    }
}

/// Goal: single-sided, the cold spot near the top does not reach the target within the horizon
/// (30 min): the forecast says so (no time) instead of inventing one; the twin is untouched.
#[test]
fn an_unreachable_cold_spot_is_reported_as_such() {
    let scene = common::shipped("burger-f2.toml");
    assert_eq!(scene.doneness.horizon_s, 1800.0);
    let mut twin = Twin::new(scene.with_measured_pan(137.0)).unwrap();
    twin.place_product().unwrap();
    let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
    for _ in 0..60 {
        twin.step(1.0, &pan(137.0)).unwrap();
        tracker.update(&twin);
    }
    let f = forecast(&twin, &tracker, &pan(137.0)).unwrap();
    println!("{f:?}");
    assert_eq!(f.cold_spot.at_s, None, "not reachable without flipping");
    assert_eq!(f.safe.at_s, None);
    assert!(f.core.at_s.is_some(), "the core is");
    assert!(
        (twin.outputs().time_s - 60.0).abs() < 1e-9,
        "the forecast forks: the twin is untouched"
    );
    let payload = hobtwin::live::payload::Doneness::new(
        &hobtwin::doneness::DonenessReport {
            now: tracker.update(&twin).unwrap(),
            state: DonenessState::Heating,
            forecast: Some(f),
        },
        60.0,
    );
    assert!(payload.message.unwrap().contains("does not reach"));
}

/// Goal: turned over at 300 s (the emulated hob's product too), the cold-spot forecast made at
/// 330 s lands within ±5 % of when the measured-pan twin's cold spot reaches 71.1 °C.
#[test]
fn after_a_flip_at_300_s_the_cold_spot_forecast_at_330_s_is_within_5_percent() {
    let name = "burger-f5.toml";
    let seconds = 2400;
    let mut scene = common::shipped(name);
    scene.duration_s = seconds as f64;
    let mut run = PanDriven::new(&scene, emulated_pan(&scene, seconds, Some(300.0)));
    let mut predicted = None;
    let mut seen = None;
    let mut last = (0.0, run.tracker.cold_spot(&run.twin).0);
    while let Some(n) = run.step() {
        if run.second == 300 {
            run.twin.flip_product().unwrap();
        }
        if run.second == 330 {
            predicted = Some(run.forecast());
        }
        let cold = run.tracker.cold_spot(&run.twin).0;
        if run.second > 330 && cold >= GROUND_BEEF_TARGET_C {
            seen = Some(crossing(GROUND_BEEF_TARGET_C, last, (n.time_s, cold)));
            break;
        }
        last = (n.time_s, cold);
    }
    let f = predicted.unwrap();
    let seen = seen.expect("the cold spot reaches the target after one flip");
    let at = f.cold_spot.at_s.expect("the forecast finds it reachable");
    let error = (at - seen) / seen;
    println!(
        "{name}, flipped at 300 s: forecast at 330 s: cold spot at 71.1 °C at {at:.0} s ({:?}–{:?}); seen at {seen:.0} s \
         ({:+.2} %); remove at {:?}",
        f.cold_spot.earliest_s,
        f.cold_spot.latest_s,
        100.0 * error,
        f.remove_at_s
    );
    assert!(error.abs() <= 0.05, "{:+.2} %", 100.0 * error);
}

/// The time (s since placement) the cold spot reaches the target with flips every `every_s`
/// (from `first_s` on), on the shipped F2 scene; `None` within `limit_s`.
fn cold_spot_target_time(first_s: f64, every_s: Option<f64>, limit_s: f64) -> Option<f64> {
    let scene = common::shipped("burger-f2.toml");
    let mut twin = Twin::new(scene.clone()).unwrap();
    twin.preheat_and_place().unwrap();
    let tracker = DonenessTracker::new(&scene.doneness, &twin);
    let mut next_flip = first_s;
    let mut last = (0.0, tracker.cold_spot(&twin).0);
    while last.0 < limit_s {
        let o = twin.step(5.0, &Inputs::default()).unwrap();
        let cold = tracker.cold_spot(&twin).0;
        if cold >= GROUND_BEEF_TARGET_C {
            return Some(crossing(GROUND_BEEF_TARGET_C, last, (o.time_s, cold)));
        }
        if o.time_s >= next_flip - 1e-9 {
            twin.flip_product().unwrap();
            next_flip = every_s.map_or(f64::INFINITY, |e| next_flip + e);
        }
        last = (o.time_s, tracker.cold_spot(&twin).0);
    }
    None
}

/// Goal: flipping every 60 s brings the cold spot to 71.1 °C sooner than flipping once at 300 s
/// (double-sided cooking, as in the steak model the paper extends).
#[test]
fn flipping_every_minute_reaches_the_target_sooner_than_flipping_once() {
    let once = cold_spot_target_time(300.0, None, 3600.0).expect("one flip reaches the target");
    let often = cold_spot_target_time(60.0, Some(60.0), 3600.0).expect("flips every minute reach it");
    println!("cold spot at 71.1 °C: flipped once at 300 s {once:.0} s; every 60 s {often:.0} s");
    assert!(often < once, "{often} vs {once}");
}

/// Goal: the rest forecast made when the product comes off (the twin's look-ahead) matches the
/// rest the twin then goes through in the service's one-second steps: the core's carry-over peak
/// and its time, and the cold spot's peak.
#[test]
fn the_rest_forecast_matches_the_simulated_rest() {
    let scene = common::shipped("burger-f2.toml");
    let config: DonenessConfig = scene.doneness.clone();
    let mut run = PanDriven::new(&scene, emulated_pan(&scene, 660, None));
    while run.step().is_some() {}
    run.twin.remove_product().unwrap();
    let at_removal = run.twin.outputs();
    let f = forecast(&run.twin, &run.tracker, &pan(20.0)).unwrap();
    let predicted = f.rest_now.expect("a resting twin's forecast is its rest");
    let mut core_peak = (at_removal.core_c, at_removal.time_s);
    let mut cold_peak = f64::NEG_INFINITY;
    for _ in 0..config.rest_s as usize {
        let o = run.twin.step(1.0, &pan(20.0)).unwrap();
        let n = run.tracker.update(&run.twin).unwrap();
        assert!(n.resting);
        if o.core_c > core_peak.0 {
            core_peak = (o.core_c, o.time_s);
        }
        cold_peak = cold_peak.max(n.cold_spot_c);
    }
    println!(
        "rest from {:.0} s: core {:.2} °C → predicted peak {:.2} °C at {:.0} s, simulated {:.2} °C at {:.0} s; \
         cold spot peak predicted {:.2}, simulated {:.2} °C",
        at_removal.time_s,
        at_removal.core_c,
        predicted.core_peak_c,
        predicted.core_peak_at_s,
        core_peak.0,
        core_peak.1,
        predicted.cold_spot_peak_c,
        cold_peak
    );
    assert!(core_peak.0 > at_removal.core_c + 0.5, "carry-over");
    assert!((predicted.core_peak_c - core_peak.0).abs() < 0.3);
    assert!((predicted.core_peak_at_s - core_peak.1).abs() <= 0.05 * (core_peak.1 - at_removal.time_s) + 10.0);
    assert!((predicted.cold_spot_peak_c - cold_peak).abs() < 0.5);
}

/// Goal: the forecast's "remove at" is honest: taken off then and rested, the product's cold
/// spot reaches the target during the rest; taken off a minute before, it does not.
#[test]
fn removing_at_the_forecast_time_rests_to_the_target() {
    let name = "burger-f5.toml";
    let mut scene = common::shipped(name);
    scene.duration_s = 2400.0;
    let pan_series = emulated_pan(&scene, 2400, Some(300.0));
    let mut run = PanDriven::new(&scene, pan_series.clone());
    while run.step().is_some() {
        if run.second == 300 {
            run.twin.flip_product().unwrap();
        }
        if run.second == 330 {
            break;
        }
    }
    let f = run.forecast();
    let remove_at = f.remove_at_s.expect("a removal that rests to the target");
    let on_pan = f.cold_spot.at_s.expect("reachable on the pan");
    println!("forecast at 330 s: remove at {remove_at:.0} s and rest, or cook on to {on_pan:.0} s");
    assert!(remove_at < on_pan);
    // Cook on to a removal time, take it off, rest: does the cold spot reach the target?
    let rests_to_target = |removal_s: f64| -> f64 {
        let mut run = PanDriven::new(&scene, pan_series.clone());
        while run.step().is_some() {
            if run.second == 300 {
                run.twin.flip_product().unwrap();
            }
            if run.second as f64 >= removal_s {
                break;
            }
        }
        run.twin.remove_product().unwrap();
        let mut peak = f64::NEG_INFINITY;
        for _ in 0..scene.doneness.rest_s as usize {
            run.twin.step(1.0, &pan(20.0)).unwrap();
            run.tracker.update(&run.twin);
            peak = peak.max(run.tracker.cold_spot(&run.twin).0);
        }
        peak
    };
    // The removal is searched on the look-ahead's 30 s grid with its looser Newton: within 0.2 K.
    let peak_at = rests_to_target(remove_at.ceil() + 10.0);
    let peak_before = rests_to_target(remove_at - 60.0);
    println!("rest peaks of the cold spot: removed at {remove_at:.0}+10 s {peak_at:.2} °C; a minute earlier {peak_before:.2} °C");
    assert!(
        peak_at >= GROUND_BEEF_TARGET_C - 0.2,
        "removed at the forecast time, the rest reaches the target"
    );
    assert!(peak_before < GROUND_BEEF_TARGET_C, "a minute earlier it does not");
}

/// Goal: the driver's states follow the cook: placed → heating/predicting → (flipped) → removed →
/// resting → idle once the rest is over; a flip of a product not on the pan is refused.
#[test]
fn the_doneness_state_follows_the_cook() {
    use hobtwin::live::driver::{DriverContext, HobDriver, HobInput};
    use hobtwin::live::payload::{Event, EventKind};
    let mut scene = common::shipped("burger-f2.toml");
    scene.doneness.rest_s = 60.0;
    let ctx = DriverContext {
        scenes: std::sync::Arc::new(std::collections::BTreeMap::from([("burger-f2".to_string(), scene)])),
        default_scene: "burger-f2".into(),
        input: hobtwin::live::driver::InputChoice::Auto,
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: Some(60.0),
        forecasts: None,
        late_forecasts: hobtwin::live::driver::LateForecasts::Wait,
    };
    let mut driver = HobDriver::new("burger-f2");
    let event = |kind: EventKind, t: f64| {
        HobInput::Event(Event {
            event: kind,
            scene: None,
            source_time_s: t,
        })
    };
    let sample = |t: f64| HobInput::Pan {
        temperature_c: 137.0,
        source_time_s: t,
    };
    let mut states = Vec::new();
    let mut feed = |inputs: Vec<HobInput>, driver: &mut HobDriver| {
        for step in driver.apply(inputs, &ctx) {
            let d = step.doneness.expect("a placed product has doneness");
            if states.last() != Some(&d.state) {
                states.push(d.state);
            }
        }
    };
    feed(vec![sample(0.0), event(EventKind::Placed, 0.0)], &mut driver);
    feed((1..=300).map(|k| sample(k as f64)).collect(), &mut driver);
    feed(vec![event(EventKind::Flipped, 300.5)], &mut driver);
    assert_eq!(driver.twin().unwrap().state().flips, 1);
    feed((301..=400).map(|k| sample(k as f64)).collect(), &mut driver);
    feed(vec![event(EventKind::Removed, 400.0)], &mut driver);
    assert!(driver.twin().unwrap().resting());
    let refused = driver.rejected;
    feed(vec![event(EventKind::Flipped, 400.5)], &mut driver);
    assert_eq!(driver.rejected, refused + 1, "no flipping on the plate");
    feed((401..=470).map(|k| sample(k as f64)).collect(), &mut driver);
    println!("{states:?}");
    assert!(
        driver.twin().is_none() && driver.removed,
        "the rest is over: the driver lets go"
    );
    assert_eq!(states.first(), Some(&DonenessState::Heating));
    assert!(states.contains(&DonenessState::Resting));
    assert_eq!(states.last(), Some(&DonenessState::Idle));
    assert!(
        !states.contains(&DonenessState::Safe),
        "single-sided at F2 it is not safe in 400 s"
    );
}

/// Goal: the column engine reports how far it trusts itself and hands over to the fork where it
/// cannot: checked at burger-f5 120 s, where the column's cold spot runs minutes late (docs/
/// performance.md, the state set), it publishes the fork's forecast with the disagreement; at
/// gel-f2 120 s, where the two agree, the column's; unchecked and trusted, the column's alone, at a
/// fraction of the checked one's work.
#[test]
fn the_column_engine_reports_its_check_and_hands_over_to_the_fork_where_it_disagrees() {
    use hobtwin::doneness::{checked_column_forecast, ColumnPlan, ForecastEngine};
    use hobtwin::twin::column::ColumnModel;
    for (name, pan_c, expect_agree) in [("burger-f5.toml", 200.0, false), ("gel-f2.toml", 137.0, true)] {
        let scene = common::shipped(name).with_measured_pan(pan_c);
        let mut twin = Twin::new(scene.clone()).unwrap();
        twin.place_product().unwrap();
        let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
        for _ in 0..120 {
            twin.step(1.0, &pan(pan_c)).unwrap();
            tracker.update(&twin);
        }
        let column = ColumnModel::axis_of(&twin.model().scene).unwrap();
        let checked = |check, trusted| {
            checked_column_forecast(&twin, &tracker, &pan(pan_c), &column, ColumnPlan { check, trusted }).unwrap()
        };
        let by_fork = forecast(&twin, &tracker, &pan(pan_c)).unwrap();
        let made = checked(true, false);
        let check = made.check.expect("a checked forecast carries its check");
        println!("{name}: {check:?}, published by {:?}", made.engine);
        assert_eq!(check.agrees, expect_agree, "{name}: {check:?}");
        if expect_agree {
            assert_eq!(made.engine, ForecastEngine::Column, "{name}");
            assert!(check.difference_s.abs() <= 5.0f64.max(0.01 * by_fork.cold_spot.at_s.unwrap()));
        } else {
            assert_eq!(made.engine, ForecastEngine::Fork, "{name}");
            assert_eq!(
                (made.core, made.cold_spot, made.safe),
                (by_fork.core, by_fork.cold_spot, by_fork.safe)
            );
            assert!(check.difference_fraction.abs() > 0.01, "{name}: {check:?}");
        }
        let alone = checked(false, true);
        assert_eq!((alone.engine, alone.check), (ForecastEngine::Column, None), "{name}");
        assert!(
            alone.newton_iterations < made.newton_iterations,
            "{name}: the column alone {} against checked {}",
            alone.newton_iterations,
            made.newton_iterations
        );
    }
}

/// Goal (issue #22, `doneness::path`): a forecast confirmed on its path 40 s after it was made
/// gives every time a new forecast of that state gives, within 1 % or 5 s (its rest outlook of a
/// removal now remade where it is 30 s old); a turn, a pan moved beyond the tolerance or a twin
/// off its path is not confirmed.
#[test]
fn a_forecast_confirmed_on_its_path_says_what_a_new_one_would() {
    let scene = common::shipped("burger-f2.toml");
    assert!(
        scene.doneness.forecast_path_tolerance_k > 0.0,
        "the path engine is the default"
    );
    let mut twin = Twin::new(scene.with_measured_pan(137.0)).unwrap();
    twin.place_product().unwrap();
    let mut tracker = DonenessTracker::new(&scene.doneness, &twin);
    for _ in 0..120 {
        twin.step(1.0, &pan(137.0)).unwrap();
        tracker.update(&twin);
    }
    let (made, path) = forecast_along(&twin, &tracker, &pan(137.0)).unwrap();
    for _ in 0..40 {
        twin.step(1.0, &pan(137.0)).unwrap();
        tracker.update(&twin);
    }
    let again = confirm(&path, &made, &twin, &tracker, &pan(137.0))
        .unwrap()
        .expect("on its path 40 s on");
    let fresh = forecast(&twin, &tracker, &pan(137.0)).unwrap();
    let check = again.confirmed.unwrap();
    assert!((check.at_s - 160.0).abs() < 1e-9, "{check:?}");
    assert!(check.core_deviation_k.abs() <= 0.05 && check.cold_spot_deviation_k.abs() <= 0.05);
    assert_eq!(again.made_at_s, made.made_at_s);
    assert!(
        (again.made_at_s + again.horizon_s - (160.0 + 1800.0)).abs() < 1e-9,
        "a whole horizon from now"
    );
    let rest = again.rest_now.unwrap();
    assert!(
        (rest.removed_at_s - 160.0).abs() < 1e-9,
        "the removal-now outlook is from now: {rest:?}"
    );
    let times = |f: &hobtwin::doneness::Forecast| {
        [
            f.core.at_s,
            f.core.earliest_s,
            f.core.latest_s,
            f.cold_spot.at_s,
            f.cold_spot.earliest_s,
            f.cold_spot.latest_s,
            f.safe.at_s,
            f.remove_at_s,
            Some(f.rest_now.unwrap().cold_spot_peak_at_s),
        ]
    };
    for (k, (a, b)) in times(&again).into_iter().zip(times(&fresh)).enumerate() {
        match (a, b) {
            (Some(a), Some(b)) => assert!((a - b).abs() <= (0.01 * b).max(5.0), "time {k}: {a} against {b}"),
            (a, b) => assert_eq!(a, b, "time {k}: reached by one only"),
        }
    }
    assert!(
        confirm(&path, &made, &twin, &tracker, &pan(140.0)).unwrap().is_none(),
        "another pan"
    );
    let mut off = twin.fork();
    off.flip_product().unwrap();
    off.flip_product().unwrap();
    assert!(
        confirm(&path, &made, &off, &tracker, &pan(137.0)).unwrap().is_none(),
        "turned"
    );
    let mut hotter = twin.fork();
    hotter.step(10.0, &pan(137.0)).unwrap();
    assert!(
        confirm(&path, &made, &hotter, &tracker, &pan(137.0)).unwrap().is_some(),
        "ten more seconds on the same path"
    );
    let mut other_plan = twin.fork();
    for _ in 0..120 {
        other_plan.step(1.0, &pan(200.0)).unwrap();
    }
    let confirmed = confirm(&path, &made, &other_plan, &tracker, &pan(137.0)).unwrap();
    assert!(
        confirmed.is_none(),
        "a twin heated 120 s at 200 °C is off its path: {:?}",
        confirmed.and_then(|f| f.confirmed)
    );
}
