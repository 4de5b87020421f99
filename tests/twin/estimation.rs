//! The estimator (issue #24) on emulated cooks of a product other than the nominal one.

use hobtwin::estimation::{Estimate, Estimator, EstimatorConfig, EstimatorStats};
use hobtwin::live::emulator::{EmulatorConfig, HobEmulator, SentSample};
use hobtwin::scene::{ProductPrior, Scene};

/// The shipped burger at F2 for `duration_s`, its prior's ranges replaced.
fn burger(duration_s: f64, ranges: [[f64; 2]; 5]) -> Scene {
    let mut scene = Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/twin-config/burger-f2.toml")).unwrap();
    scene.duration_s = duration_s;
    scene.estimation.as_mut().unwrap().prior = ProductPrior::from_ranges(ranges);
    scene
}

/// An emulated cook of exactly `truth` (a prior of single points), noise 0.2 K, with a probe
/// at the core or not: its samples, placement (s) and the probe's depth (m).
fn cook_with(truth: [f64; 5], duration_s: f64, probe: bool) -> (Vec<SentSample>, f64, Option<f64>) {
    emulate(EmulatorConfig {
        probe,
        ..emulator(truth, duration_s)
    })
}

/// The emulated hob of exactly `truth` (a prior of single points), noise 0.2 K.
fn emulator(truth: [f64; 5], duration_s: f64) -> EmulatorConfig {
    EmulatorConfig {
        vary: Some(1),
        noise_k: 0.2,
        // A large seed: xorshift seeded small opens with a 5–7 σ draw.
        seed: 0x2545_F491_4F6C_DD1D,
        ..EmulatorConfig::new(burger(duration_s, truth.map(|v| [v, v])), "h")
    }
}

/// The cook of `config`: its samples, placement (s) and the probe's depth (m).
fn emulate(config: EmulatorConfig) -> (Vec<SentSample>, f64, Option<f64>) {
    let mut hob = HobEmulator::new(&config).unwrap();
    while hob.sample().unwrap().is_some() {
        hob.advance(config.sample_interval_s).unwrap();
    }
    let placed = hob.report().placed_at_s.unwrap();
    let depth = hob.report().probe_depth_m;
    (hob.into_report().samples, placed, depth)
}

fn cook(truth: [f64; 5], duration_s: f64) -> (Vec<SentSample>, f64) {
    let (samples, placed, _) = cook_with(truth, duration_s, false);
    (samples, placed)
}

/// Follows the samples (and the probe's, at `probe_depth_m`); the parameters at placement, the
/// estimate at the end, and the last sample.
fn follow_with(
    scene: &Scene,
    samples: &[SentSample],
    placed_s: f64,
    probe_depth_m: Option<f64>,
) -> (Vec<f64>, Estimate, SentSample) {
    let mut estimator = Estimator::new(scene, EstimatorConfig::for_scene(scene)).unwrap();
    let mut at_placement = Vec::new();
    for s in samples {
        if at_placement.is_empty() && s.source_time_s >= placed_s - 1e-9 {
            estimator.place().unwrap();
            at_placement = estimator.parameters().iter().map(|p| p.mean).collect();
        }
        if let (Some(c), Some(depth)) = (s.probe_c, probe_depth_m) {
            estimator.add_probe(c, depth);
        }
        estimator.add_sample(s.source_time_s, s.pan_c, s.power_w).unwrap();
    }
    (
        at_placement,
        estimator.estimate(None).unwrap(),
        *samples.last().unwrap(),
    )
}

fn follow(scene: &Scene, samples: &[SentSample], placed_s: f64) -> (Vec<f64>, Estimate, SentSample) {
    follow_with(scene, samples, placed_s, None)
}

const SHIPPED: [[f64; 2]; 5] = [[4.0, 25.0], [0.016, 0.024], [0.7, 1.3], [0.76, 0.81], [0.8, 1.2]];

/// Goal: from the pan and the power alone, a burger from the fridge pressed on harder than the
/// nominal one, on a pan losing less to the glass, is recognised: the loss factor from the empty
/// pan before placement, the initial temperature and the contact within their posteriors, far
/// narrower than the prior; with its height known, the core's 90 % interval holds the truth.
#[test]
fn the_hob_signals_reveal_the_initial_temperature_contact_and_pan_losses() {
    let truth = [6.0, 0.02, 1.25, 0.79, 0.9];
    let (samples, placed) = cook(truth, 300.0);
    let mut known_height = SHIPPED;
    known_height[1] = [0.02, 0.02];
    let (at_placement, e, last) = follow(&burger(300.0, known_height), &samples, placed);
    assert!(
        (at_placement[4] - 0.9).abs() < 0.01,
        "loss factor at placement {}",
        at_placement[4]
    );
    let p = &e.parameters;
    let prior_sd = |k: usize| (SHIPPED[k][1] - SHIPPED[k][0]) / 12f64.sqrt();
    for (k, tolerance) in [(0, 2.0), (2, 0.06), (4, 0.02)] {
        let error = p[k].mean - truth[k];
        assert!(
            error.abs() < tolerance && error.abs() < 3.0 * p[k].std,
            "{}: {} ± {} against {}",
            p[k].name,
            p[k].mean,
            p[k].std,
            truth[k]
        );
        assert!(
            p[k].std < prior_sd(k) / 3.0,
            "{}: posterior σ {} against the prior's {}",
            p[k].name,
            p[k].std,
            prior_sd(k)
        );
    }
    assert!(
        (e.core_low_c..=e.core_high_c).contains(&last.core_c) && (e.core_c - last.core_c).abs() < 2.0,
        "core {:.2} [{:.2}, {:.2}] against the truth's {:.2}",
        e.core_c,
        e.core_low_c,
        e.core_high_c,
        last.core_c
    );
}

/// Goal: the estimator says what the hob's signals cannot tell. Heat reaches the top of a 20 mm
/// burger long after 5 min, so the heat the food draws does not depend on its height: the height's
/// posterior stays the prior's, and its interval stays wide (docs/model.md, "the product in the
/// pan").
#[test]
fn the_height_is_not_observable_from_the_hob_in_a_cook() {
    let truth = [15.0, 0.017, 1.0, 0.79, 1.0];
    let (samples, placed) = cook(truth, 300.0);
    let (_, e, last) = follow(&burger(300.0, SHIPPED), &samples, placed);
    let height = &e.parameters[1];
    let prior_sd = (SHIPPED[1][1] - SHIPPED[1][0]) / 12f64.sqrt();
    assert!(
        height.std > 0.8 * prior_sd,
        "height σ {} against the prior's {prior_sd}",
        height.std
    );
    assert!(
        e.core_high_c - e.core_low_c > 4.0,
        "the core's interval [{:.2}, {:.2}] (truth {:.2}) must carry the unknown height",
        e.core_low_c,
        e.core_high_c,
        last.core_c
    );
}

/// Goal: a top-surface infrared thermometer makes the height observable from outside the food
/// (issue #24): the top warms once the heat arrives, earlier in a thinner burger (at 300 s of F2
/// the top reads 32.9 / 26.2 / 23.9 °C at 16 / 20 / 24 mm), and it reads the initial temperature
/// at placement. With it, by 300 s the height is within 1 mm of the truth with a posterior far
/// narrower than the prior, and the initial temperature within 1 °C. The readings' error is
/// mostly shared from one to the next (the correction to the top's mean is a smooth bias), so
/// their generalised least squares leaves the height's posterior wider than readings taken as
/// independent would.
#[test]
fn a_top_surface_thermometer_reveals_the_height() {
    let truth = [15.0, 0.017, 1.0, 0.79, 1.0];
    let (samples, placed, _) = emulate(EmulatorConfig {
        top_ir: true,
        ..emulator(truth, 300.0)
    });
    let scene = burger(300.0, SHIPPED);
    let follow = |config: EstimatorConfig| {
        let mut estimator = Estimator::new(&scene, config).unwrap();
        for s in &samples {
            if s.source_time_s >= placed - 1e-9 && estimator.estimate(None).is_none() {
                estimator.place().unwrap();
            }
            if let Some(top_c) = s.top_c {
                estimator.add_top_surface(top_c);
            }
            estimator.add_sample(s.source_time_s, s.pan_c, s.power_w).unwrap();
        }
        estimator
    };
    let estimator = follow(EstimatorConfig::for_scene(&scene));
    let independent = follow(EstimatorConfig {
        top_error_white_share: 1.0,
        ..EstimatorConfig::for_scene(&scene)
    });
    let e = estimator.estimate(None).unwrap();
    let (t0, height) = (&e.parameters[0], &e.parameters[1]);
    let independent_std = independent.estimate(None).unwrap().parameters[1].std;
    let prior_sd = (SHIPPED[1][1] - SHIPPED[1][0]) / 12f64.sqrt();
    println!(
        "at {:.0} s: T0 {:.2} ± {:.2} °C (truth {}), H {:.2} ± {:.2} mm (truth {}; prior σ {:.2}; readings taken as independent ± {:.2}); {} top readings refused",
        e.time_s,
        t0.mean,
        t0.std,
        truth[0],
        1e3 * height.mean,
        1e3 * height.std,
        1e3 * truth[1],
        1e3 * prior_sd,
        1e3 * independent_std,
        estimator.stats().refused_top_readings
    );
    assert!(
        height.std > 1.3 * independent_std,
        "H σ {} with the shared error, {independent_std} without",
        height.std
    );
    assert!((t0.mean - truth[0]).abs() < 1.0, "T0 {} ± {}", t0.mean, t0.std);
    assert!(
        (height.mean - truth[1]).abs() < 1e-3,
        "H {} ± {}",
        height.mean,
        height.std
    );
    assert!(
        height.std < prior_sd / 3.0,
        "H σ {} against the prior's {prior_sd}",
        height.std
    );
}

/// Goal: with a food probe (`hob/{id}/probe/temperature`, its depth below the top) the initial
/// temperature and the contact factor are recovered within 10 % of the truth by 120 s, and the
/// height too, which the hob alone cannot see (issue #24).
#[test]
fn a_probe_recovers_the_initial_temperature_and_contact_by_two_minutes() {
    let truth = [7.0, 0.0175, 1.2, 0.8, 1.1];
    let (samples, placed, depth) = cook_with(truth, 120.0, true);
    assert!(depth.is_some_and(|d| d > 0.0 && d < truth[1]), "depth {depth:?}");
    let (_, e, _) = follow_with(&burger(120.0, SHIPPED), &samples, placed, depth);
    assert!((e.time_s - 120.0).abs() < 1.0, "estimated at {} s", e.time_s);
    for k in [0, 1, 2] {
        let p = &e.parameters[k];
        assert!(
            (p.mean - truth[k]).abs() < 0.1 * truth[k],
            "{}: {} ± {} against {}",
            p.name,
            p.mean,
            p.std,
            truth[k]
        );
    }
}

/// A 30 s check of the core's estimate: time since placement (s), estimate, its 90 % interval and
/// the truth (°C).
type Check = (f64, f64, f64, f64, f64);

/// An event of the product on the pan, as the estimator takes it.
type Event = fn(&mut Estimator) -> Result<(), hobtwin::TwinError>;

/// Follows `samples` (placed at `placed_s`) with an estimator of `scene`, `event` applied to it at
/// the first sample `event_at_s` after placement; the checks every 30 s from `check_from_s`, the
/// fits before the event, and the estimator at the end.
fn follow_event(
    scene: &Scene,
    (samples, placed_s): (&[SentSample], f64),
    (event_at_s, event): (f64, Event),
    check_from_s: f64,
) -> (Vec<Check>, usize, Estimator) {
    let mut estimator = Estimator::new(scene, EstimatorConfig::for_scene(scene)).unwrap();
    let (mut next_check, mut fits_before) = (check_from_s, None);
    let mut checks = Vec::new();
    for s in samples {
        let since = s.source_time_s - placed_s;
        if since >= -1e-9 && estimator.estimate(None).is_none() {
            estimator.place().unwrap();
        }
        estimator.add_sample(s.source_time_s, s.pan_c, s.power_w).unwrap();
        if fits_before.is_none() && since >= event_at_s - 1e-9 {
            fits_before = Some(estimator.stats().fits);
            event(&mut estimator).unwrap();
        }
        if since >= next_check - 1e-9 {
            next_check += 30.0;
            let e = estimator.estimate(None).unwrap();
            checks.push((since, e.core_c, e.core_low_c, e.core_high_c, s.core_c));
        }
    }
    (checks, fits_before.expect("the event came"), estimator)
}

/// Every check within 2 °C of the truth, its 90 % interval holding it.
fn assert_follows(checks: &[Check]) {
    for &(t, core, low, high, truth_c) in checks {
        println!("{t:.0} s: core {core:.2} [{low:.2}, {high:.2}] °C, truth {truth_c:.2} °C");
        assert!(
            (core - truth_c).abs() < 2.0 && (low..=high).contains(&truth_c),
            "at {t:.0} s the core {core:.2} [{low:.2}, {high:.2}] against the truth's {truth_c:.2}"
        );
    }
}

/// The emulated truth of the turn and rest tests, and the scene told its height.
const TRUTH: [f64; 5] = [6.0, 0.02, 1.25, 0.79, 0.9];

fn told_height() -> Scene {
    let mut known_height = SHIPPED;
    known_height[1] = [0.02, 0.02];
    burger(600.0, known_height)
}

/// Goal: a turned burger is followed (issue #24): the emulated product is turned over at 300 s,
/// the estimator's members turn with it, and after the turn, every 30 s to 600 s, the core's
/// estimate stays within 2 °C of the truth and its 90 % interval holds it, as it does before the
/// turn; the fit goes on (more fits after the turn than before it).
#[test]
fn the_estimator_follows_a_turned_product() {
    let (samples, placed, _) = emulate(EmulatorConfig {
        flip_at_s: vec![300.0],
        ..emulator(TRUTH, 600.0)
    });
    let (checks, fits_at_turn, estimator) =
        follow_event(&told_height(), (&samples, placed), (300.0, Estimator::flip), 180.0);
    assert_follows(&checks);
    let fits = estimator.stats().fits;
    assert!(checks.iter().filter(|c| c.0 > 300.0).count() >= 10, "{checks:?}");
    assert!(
        fits > 2 * fits_at_turn - 1,
        "{fits} fits in all, {fits_at_turn} before the turn"
    );
}

/// Goal: the estimate goes on through the rest off the pan: the emulated product comes off at
/// 600 s and rests 300 s; the members rest with it, nothing more is fitted, and every 30 s of the
/// rest the core's estimate stays within 2 °C of the truth and its 90 % interval holds it, the
/// carry-over's peak and the cooling after it included.
#[test]
fn the_estimate_follows_the_rest_off_the_pan() {
    let (samples, placed, _) = emulate(EmulatorConfig {
        rest_s: 300.0,
        ..emulator(TRUTH, 600.0)
    });
    let (checks, fits_at_removal, mut estimator) =
        follow_event(&told_height(), (&samples, placed), (600.0, Estimator::remove), 600.0);
    assert_follows(&checks);
    let peak = checks.iter().map(|c| c.4).fold(f64::NEG_INFINITY, f64::max);
    assert!(checks.len() >= 10 && checks.last().unwrap().0 >= 870.0, "{checks:?}");
    assert!(peak > checks[0].4 + 1.0, "the rest carries over: {checks:?}");
    assert!(checks.last().unwrap().4 < peak, "then it cools");
    assert_eq!(estimator.stats().fits, fits_at_removal, "nothing is fitted off the pan");
    assert!(estimator.remove().is_err() && estimator.flip().is_err());
}

// The stress suite's part for the estimator: bad sensor data degrade the estimate gracefully.

/// The estimate at the end of `samples` and the estimator's counters.
fn follow_spoiled(
    scene: &Scene,
    samples: &[SentSample],
    placed_s: f64,
    probe_depth_m: Option<f64>,
) -> (Estimate, EstimatorStats) {
    let mut estimator = Estimator::new(scene, EstimatorConfig::for_scene(scene)).unwrap();
    let mut placed = false;
    for s in samples {
        if !placed && s.source_time_s >= placed_s - 1e-9 {
            estimator.place().unwrap();
            placed = true;
        }
        if let (Some(c), Some(depth)) = (s.probe_c, probe_depth_m) {
            estimator.add_probe(c, depth);
        }
        estimator.add_sample(s.source_time_s, s.pan_c, s.power_w).unwrap();
    }
    (estimator.estimate(None).unwrap(), estimator.stats())
}

const FAULTED_TRUTH: [f64; 5] = [10.0, 0.02, 1.1, 0.79, 1.0];

/// A 300 s F2 cook of [`FAULTED_TRUTH`] followed as sent and as `spoil` leaves its samples (each
/// with its time since placement, s; `None` drops it), with the height known (intervals narrow
/// enough to see them widen) unless there is a probe: the truth's final core (°C), the clean
/// estimate, the spoiled one and its counters.
struct Spoiled {
    truth_core_c: f64,
    clean: Estimate,
    spoiled: Estimate,
    stats: EstimatorStats,
}

fn spoiled(probe: bool, mut spoil: impl FnMut(f64, SentSample) -> Option<SentSample>) -> Spoiled {
    let (samples, placed, depth) = cook_with(FAULTED_TRUTH, 300.0, probe);
    let mut ranges = SHIPPED;
    if !probe {
        ranges[1] = [0.02, 0.02];
    }
    let scene = burger(300.0, ranges);
    let (clean, _) = follow_spoiled(&scene, &samples, placed, depth);
    let kept: Vec<SentSample> = samples
        .iter()
        .filter_map(|s| spoil(s.source_time_s - placed, *s))
        .collect();
    let (spoiled, stats) = follow_spoiled(&scene, &kept, placed, depth);
    Spoiled {
        truth_core_c: samples.last().unwrap().core_c,
        clean,
        spoiled,
        stats,
    }
}

fn width(e: &Estimate) -> f64 {
    e.core_high_c - e.core_low_c
}

impl Spoiled {
    /// Finite, the interval holding the truth.
    fn assert_sane(&self, what: &str) {
        let (e, c) = (&self.spoiled, &self.clean);
        assert!(
            e.core_c.is_finite() && e.parameters.iter().all(|p| p.mean.is_finite() && p.std.is_finite()),
            "{what}: {e:?}"
        );
        assert!(
            (e.core_low_c..=e.core_high_c).contains(&self.truth_core_c),
            "{what}: core {:.2} [{:.2}, {:.2}] against the truth's {:.2} (clean: {:.2} [{:.2}, {:.2}])",
            e.core_c,
            e.core_low_c,
            e.core_high_c,
            self.truth_core_c,
            c.core_c,
            c.core_low_c,
            c.core_high_c
        );
    }

    /// The core within `kelvin` of the clean estimate's, its interval at least `share` as wide.
    fn assert_near_clean(&self, what: &str, kelvin: f64, share: f64) {
        let (e, c) = (&self.spoiled, &self.clean);
        assert!(
            (e.core_c - c.core_c).abs() < kelvin,
            "{what}: {:.2} vs clean {:.2}",
            e.core_c,
            c.core_c
        );
        assert!(
            width(e) >= share * width(c),
            "{what}: {:.2} K vs clean {:.2} K",
            width(e),
            width(c)
        );
    }
}

/// Goal: samples that go missing (a third of them at random, and a 20 s gap) leave the estimate
/// near the clean one, its interval holding the truth and no narrower than the clean one's (within
/// the 5 % its linearisation point moves).
#[test]
fn stress_dropped_samples_leave_the_estimate_near_the_clean_one() {
    let mut rng = 0x9E37_79B9_7F4A_7C15_u64;
    let (mut sent, mut kept) = (0, 0);
    let run = spoiled(false, |since, s| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        sent += 1;
        let keep = since < 0.0 || (!rng.is_multiple_of(3) && !(150.0..170.0).contains(&since));
        kept += usize::from(keep);
        keep.then_some(s)
    });
    assert!(kept < sent * 4 / 5, "{kept} of {sent}");
    run.assert_sane("dropouts");
    run.assert_near_clean("dropouts", 1.0, 0.95);
}

/// Goal: spikes of the pan thermocouple (±80 K for one sample, every 37th) are refused as jumps
/// the pan cannot make and counted; the estimate stays the clean one's within 1 K.
#[test]
fn stress_pan_spikes_are_refused_and_counted() {
    let (mut k, mut spikes) = (0, 0);
    let run = spoiled(false, |_, mut s| {
        k += 1;
        if k % 37 == 0 {
            s.pan_c += if k % 2 == 0 { 80.0 } else { -80.0 };
            spikes += 1;
        }
        Some(s)
    });
    assert_eq!(
        run.stats.refused_pan_samples, spikes,
        "every spike refused, nothing else"
    );
    run.assert_sane("spikes");
    run.assert_near_clean("spikes", 1.0, 0.95);
}

/// Goal: a thermocouple stuck at one value for two minutes while the pan goes on cycling would
/// mislead the energy balance; its repeats are refused as a stuck sensor's and counted, and the
/// estimate is that of the cook without them: the interval holds the truth and is no narrower
/// than the clean one's (within the 5 % its linearisation point moves).
#[test]
fn stress_a_stuck_thermocouple_is_taken_for_missing_samples() {
    let mut stuck_at = None;
    let run = spoiled(false, |since, mut s| {
        if (120.0..240.0).contains(&since) {
            s.pan_c = *stuck_at.get_or_insert(s.pan_c);
        }
        Some(s)
    });
    assert!(run.stats.stuck_pan_samples > 200, "{:?}", run.stats);
    run.assert_sane("stuck");
    run.assert_near_clean("stuck", 1.0, 0.95);
}

/// Goal: a probe that slips out of the burger (reading the kitchen air from 150 s) is refused
/// reading by reading; what it told before holds the initial temperature and the contact within
/// 10 % of the truth, and the interval holds the truth, no narrower than with the probe kept in.
#[test]
fn stress_a_probe_that_falls_out_is_refused() {
    let run = spoiled(true, |since, mut s| {
        if since >= 150.0 {
            s.probe_c = s.probe_c.map(|_| 25.0);
        }
        Some(s)
    });
    assert!(run.stats.refused_probe_readings > 0, "{:?}", run.stats);
    run.assert_sane("probe out");
    for k in [0, 2] {
        let p = &run.spoiled.parameters[k];
        assert!(
            (p.mean - FAULTED_TRUTH[k]).abs() < 0.1 * FAULTED_TRUTH[k],
            "{}: {} ± {} against {}",
            p.name,
            p.mean,
            p.std,
            FAULTED_TRUTH[k]
        );
    }
    run.assert_near_clean("probe out", f64::INFINITY, 1.0);
}

/// Goal: a thermocouple drifting off (+10 K over two minutes, within what the pan could do, so no
/// gate refuses it) makes the data disagree with the model beyond their stated error: the fit
/// widens its posterior (`error_inflation` > 1), the interval is wider than the clean one's, and
/// nothing leaves the prior. (It does not correct the drift: the estimate is biased, the interval
/// need not hold the truth; a +5 K drift is absorbed by a colder, less pressed product without
/// widening; docs/model.md.)
#[test]
fn stress_a_drifting_thermocouple_widens_the_interval() {
    let run = spoiled(false, |since, mut s| {
        s.pan_c += 10.0 * ((since - 120.0) / 120.0).clamp(0.0, 1.0);
        Some(s)
    });
    let e = &run.spoiled;
    assert!(e.error_inflation > 1.0, "{e:?}");
    assert!(
        width(e) > width(&run.clean),
        "{:.2} K vs clean {:.2} K",
        width(e),
        width(&run.clean)
    );
    let mut ranges = SHIPPED;
    ranges[1] = [0.02, 0.02];
    for (p, [lo, hi]) in e.parameters.iter().zip(ranges) {
        assert!(
            p.mean.is_finite() && p.std.is_finite() && (lo..=hi).contains(&p.mean),
            "{p:?}"
        );
    }
    // Between the coldest product of the prior and the pan's objective.
    assert!((SHIPPED[0][0]..=140.0).contains(&e.core_c), "{e:?}");
}
