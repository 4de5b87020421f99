//! The cost of one doneness forecast (a forked look-ahead of a measured-pan twin) and its share
//! of one core at one forecast per interval (`hobtwin bench forecast`).

use crate::doneness;
use crate::physics::material::ZERO_CELSIUS_K;
use crate::scene::Scene;
use crate::twin::column::ColumnModel;
use crate::twin::{Inputs, Twin, TwinError};

/// Cooks `scene` on a pan held at `pan` (°C) to `at` s after placement (turned over at
/// `flip_at`), then times `repeats` forecasts; the report.
pub fn run(scene: &Scene, at: f64, pan: f64, repeats: usize, flip_at: &[f64]) -> Result<String, TwinError> {
    if !(at.is_finite() && at > 0.0) {
        return Err(TwinError::InvalidInput(format!(
            "the forecast time must be a positive time (got {at} s)"
        )));
    }
    if repeats == 0 {
        return Err(TwinError::InvalidInput(
            "the forecast benchmark needs at least 1 repeat".into(),
        ));
    }
    let mut twin = Twin::new(scene.with_measured_pan(pan))?;
    twin.place_product()?;
    let mut tracker = doneness::DonenessTracker::new(&scene.doneness, &twin);
    tracker.update(&twin);
    let inputs = Inputs {
        pan_temperature_k: Some(pan + ZERO_CELSIUS_K),
        ..Default::default()
    };
    // Placed and cooked to `at` in the live twin's one-second steps.
    let mut flips: Vec<f64> = flip_at.to_vec();
    flips.sort_by(f64::total_cmp);
    while twin.outputs().time_s < at - 1e-9 {
        twin.step(1.0f64.min(at - twin.outputs().time_s), &inputs)?;
        tracker.update(&twin);
        if flips.first().is_some_and(|&f| twin.outputs().time_s >= f - 1e-9) {
            flips.remove(0);
            twin.flip_product()?;
        }
    }
    let mut walls = Vec::new();
    let mut last = None;
    for _ in 0..repeats {
        let started = std::time::Instant::now();
        last = Some(doneness::forecast(&twin, &tracker, &inputs)?);
        walls.push(started.elapsed().as_secs_f64());
    }
    walls.sort_by(f64::total_cmp);
    let median = walls[walls.len() / 2];
    let f = last.expect("at least one forecast");
    let d = &scene.doneness;
    let interval = d.forecast_interval_s;
    let effective = interval * (f.newton_iterations as f64 / d.forecast_newton_per_interval as f64).max(1.0);
    Ok(format!(
        "forecast of {} at t = {at} s with the pan at {pan} °C (horizon {} s, H_c ± {:.0} %, core ± 1 mm):\n  \
         core at {} °C: {}\n  cold spot at {} °C: {}\n  lethality {} log: {}\n  remove at: {}\n  \
         wall per forecast: median {median:.3} s of {repeats} (min {:.3}, max {:.3}), {} Newton iterations; \
         at one forecast per {interval} s: {:.1} % of one core per hob; \
         the twin makes one every {:.1} s here (one per {} iterations per interval): {:.1} %\n",
        scene.name,
        f.horizon_s,
        100.0 * d.contact_conductance_uncertainty,
        d.target_c,
        doneness::describe_arrival(&f.core),
        d.target_c,
        doneness::describe_arrival(&f.cold_spot),
        d.lethality_target_log,
        doneness::describe_arrival(&f.safe),
        f.remove_at_s.map_or(
            "no removal within the horizon rests to the target".to_string(),
            |t| format!("{t:.0} s (rest {} s)", d.rest_s)
        ),
        walls[0],
        walls[walls.len() - 1],
        f.newton_iterations,
        100.0 * median / interval,
        effective,
        d.forecast_newton_per_interval,
        100.0 * median / effective
    ))
}

/// One state of the benchmark's set: a product scene cooked on a pan held at `pan_c` to `at_s`
/// after placement, turned over at `flip_at_s`, taken off at `removed_at_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct ForecastState {
    pub scene: String,
    pub pan_c: f64,
    pub at_s: f64,
    pub flip_at_s: Option<f64>,
    pub removed_at_s: Option<f64>,
}

impl ForecastState {
    /// "burger-f5, pan 200 °C, 330 s (turned at 300 s)".
    pub fn describe(&self) -> String {
        let mut s = format!("{}, pan {} °C, {} s", self.scene, self.pan_c, self.at_s);
        if let Some(f) = self.flip_at_s {
            s.push_str(&format!(", turned at {f} s"));
        }
        if let Some(r) = self.removed_at_s {
            s.push_str(&format!(", resting since {r} s"));
        }
        s
    }
}

/// The states the forecast engines are compared on (issue #22): F2 and F5, burger and gel, before
/// and after a turn, during a rest; 21 in all. The scenes are the shipped ones, by name.
pub fn state_set() -> Vec<ForecastState> {
    let mut out = Vec::new();
    let state = |scene: &str, pan_c: f64, at_s: f64, flip: Option<f64>, removed: Option<f64>| ForecastState {
        scene: scene.to_string(),
        pan_c,
        at_s,
        flip_at_s: flip,
        removed_at_s: removed,
    };
    for (scene, pan_c) in [("burger-f2", 137.0), ("burger-f5", 200.0)] {
        for at in [60.0, 120.0, 240.0] {
            out.push(state(scene, pan_c, at, None, None));
        }
        out.push(state(scene, pan_c, 330.0, Some(300.0), None));
        out.push(state(scene, pan_c, 420.0, Some(300.0), None));
        out.push(state(scene, pan_c, 500.0, Some(300.0), Some(480.0)));
    }
    out.push(state("burger-f2", 137.0, 360.0, None, None));
    for (scene, pan_c) in [("gel-f2", 137.0), ("gel-f5", 200.0)] {
        out.push(state(scene, pan_c, 120.0, None, None));
        out.push(state(scene, pan_c, 240.0, None, None));
        out.push(state(scene, pan_c, 330.0, Some(300.0), None));
        out.push(state(scene, pan_c, 420.0, Some(300.0), Some(400.0)));
    }
    out
}

/// A twin of `scene` on a pan held at the state's temperature, brought to the state in the live
/// twin's one-second steps, with its doneness tracker and the held inputs.
pub fn prepare(scene: &Scene, state: &ForecastState) -> Result<(Twin, doneness::DonenessTracker, Inputs), TwinError> {
    prepare_with(scene, state, &mut |_, _, _| Ok(()))
}

/// [`prepare`], calling `each_step` with the twin after every step before the state's time (its
/// turn or removal made), as a live twin's forecasts would see it.
pub fn prepare_with(
    scene: &Scene,
    state: &ForecastState,
    each_step: &mut dyn FnMut(&Twin, &doneness::DonenessTracker, &Inputs) -> Result<(), TwinError>,
) -> Result<(Twin, doneness::DonenessTracker, Inputs), TwinError> {
    let mut twin = Twin::new(scene.with_measured_pan(state.pan_c))?;
    twin.place_product()?;
    let mut tracker = doneness::DonenessTracker::new(&scene.doneness, &twin);
    tracker.update(&twin);
    let inputs = Inputs {
        pan_temperature_k: Some(state.pan_c + ZERO_CELSIUS_K),
        ..Default::default()
    };
    let events = [(state.flip_at_s, false), (state.removed_at_s, true)];
    let mut done = [false; 2];
    while twin.outputs().time_s < state.at_s - 1e-9 {
        twin.step(1.0f64.min(state.at_s - twin.outputs().time_s), &inputs)?;
        tracker.update(&twin);
        for (k, (at, removal)) in events.iter().enumerate() {
            if let (Some(at), false) = (at, done[k]) {
                if twin.outputs().time_s >= at - 1e-9 {
                    done[k] = true;
                    if *removal {
                        twin.remove_product()?;
                    } else {
                        twin.flip_product()?;
                    }
                }
            }
        }
        if twin.outputs().time_s < state.at_s - 1e-9 {
            each_step(&twin, &tracker, &inputs)?;
        }
    }
    Ok((twin, tracker, inputs))
}

/// The forecast a twin on the path engine publishes at a state, and what its forecasts cost on
/// the way there.
pub struct AlongPath {
    /// The forecast at the state: the last one confirmed on its path, or made anew there.
    pub forecast: doneness::Forecast,
    /// Whether the one at the state was made anew (not confirmed on a path).
    pub made_at_state: bool,
    /// Wall time of the forecast at the state (s): the check, or the check and a new forecast.
    pub at_state_s: f64,
    /// Forecasts due from placement to the state (the one at the state included), those made
    /// anew, and their wall time in all (s).
    pub due: usize,
    pub made: usize,
    pub total_s: f64,
    /// The median wall time of a due forecast on the way (s).
    pub median_s: f64,
}

/// The path engine (`doneness::path`) from placement to `state`: a forecast due every
/// `forecast_interval_s` of the twin's time, the last one published again while the twin stays
/// within `tolerance_k` of its path (the scene's other path settings), else made anew.
pub fn along_path(scene: &Scene, state: &ForecastState, tolerance_k: f64) -> Result<AlongPath, TwinError> {
    let mut scene = scene.clone();
    scene.doneness.forecast_path_tolerance_k = tolerance_k;
    let (scene, interval_s) = (&scene, scene.doneness.forecast_interval_s);
    let mut last: Option<(doneness::Forecast, doneness::ForecastPath)> = None;
    let (mut due, mut made, mut walls_s, mut next_due_s) = (0, 0, Vec::new(), 0.0);
    let step = |twin: &Twin,
                tracker: &doneness::DonenessTracker,
                inputs: &Inputs,
                last: &mut Option<(doneness::Forecast, doneness::ForecastPath)>|
     -> Result<(f64, bool), TwinError> {
        let started = std::time::Instant::now();
        let confirmed = match last.as_ref() {
            Some((published, path)) => doneness::confirm(path, published, twin, tracker, inputs)?,
            None => None,
        };
        let renewed = match (confirmed, last.as_mut()) {
            (Some(again), Some((published, _))) => {
                *published = again;
                false
            }
            _ => {
                *last = Some(doneness::forecast_along(twin, tracker, inputs)?);
                true
            }
        };
        Ok((started.elapsed().as_secs_f64(), renewed))
    };
    let (twin, tracker, inputs) = prepare_with(scene, state, &mut |twin, tracker, inputs| {
        if twin.outputs().time_s >= next_due_s - 1e-9 {
            next_due_s = twin.outputs().time_s + interval_s;
            let (wall_s, renewed) = step(twin, tracker, inputs, &mut last)?;
            due += 1;
            made += usize::from(renewed);
            walls_s.push(wall_s);
        }
        Ok(())
    })?;
    let (at_state_s, made_at_state) = step(&twin, &tracker, &inputs, &mut last)?;
    let (forecast, _) = last.expect("a forecast was made at the state at the latest");
    Ok(AlongPath {
        forecast,
        made_at_state,
        at_state_s,
        due: due + 1,
        made: made + usize::from(made_at_state),
        total_s: walls_s.iter().sum::<f64>() + at_state_s,
        median_s: {
            walls_s.push(at_state_s);
            walls_s.sort_by(f64::total_cmp);
            walls_s[walls_s.len() / 2]
        },
    })
}

/// Whether a candidate's time agrees with the reference's: both absent, or within 1 % of the
/// reference time (since placement) or 5 s, whichever is larger.
pub fn agrees(reference: Option<f64>, candidate: Option<f64>) -> bool {
    match (reference, candidate) {
        (None, None) => true,
        (Some(r), Some(c)) => (c - r).abs() <= (0.01 * r.abs()).max(5.0),
        _ => false,
    }
}

/// The times a forecast gives, by name, for the comparison: issue #22's — the core, the cold
/// spot, the lethality target (each with its range) and the removal time — and, for a resting
/// product, the rest's (then the forecast itself). On the pan the outlook of a removal now is left
/// out: the path engine makes it every 30 s only, the removal time's
/// resolution (docs/model.md, "the forecast's path").
pub fn forecast_times(f: &doneness::Forecast, resting: bool) -> Vec<(&'static str, Option<f64>)> {
    let rest = f.rest_now.as_ref().filter(|_| resting);
    vec![
        ("core", f.core.at_s),
        ("core earliest", f.core.earliest_s),
        ("core latest", f.core.latest_s),
        ("cold spot", f.cold_spot.at_s),
        ("cold spot earliest", f.cold_spot.earliest_s),
        ("cold spot latest", f.cold_spot.latest_s),
        ("safe", f.safe.at_s),
        ("remove at", f.remove_at_s),
        ("rest: cold spot peak at", rest.map(|r| r.cold_spot_peak_at_s)),
        ("rest: cold spot at", rest.and_then(|r| r.cold_spot_at_s)),
    ]
}

/// The twin's own future from a state: what a forecast predicts, found by stepping the twin on
/// (a fork of it) in the live twin's one-second steps at its own numerics, the pan held, until
/// the product is safe or the forecast's horizon (or the rest) ends. The forecasts' look-aheads
/// take longer steps, converge Newton more loosely and update the shrinkage less often; this is
/// what they approximate.
#[derive(Debug, Clone, PartialEq)]
pub struct Continued {
    /// When the core thermocouple reaches the target, the cold spot does, and the lethality
    /// target is met (s since placement), if within the horizon.
    pub core_at_s: Option<f64>,
    pub cold_spot_at_s: Option<f64>,
    pub safe_at_s: Option<f64>,
    /// Resting: when the cold spot peaks before the rest ends (s since placement).
    pub rest_peak_at_s: Option<f64>,
}

/// Steps a fork of `twin` on as described at [`Continued`].
pub fn continued(twin: &Twin, tracker: &doneness::DonenessTracker, inputs: &Inputs) -> Result<Continued, TwinError> {
    let config = tracker.config().clone();
    let (mut twin, mut tracker) = (twin.fork(), tracker.clone());
    let resting = twin.resting();
    let start_s = twin.outputs().time_s;
    let until_s = match (resting, twin.state().removed_at_s) {
        (true, Some(removed)) => start_s + (config.rest_s - (twin.state().clock_s - removed)).max(0.0),
        _ => start_s + config.horizon_s,
    };
    let Some(mut last) = tracker.update(&twin) else {
        return Err(TwinError::InvalidInput("the state has no placed product".into()));
    };
    let target = config.target_c;
    let mut core_at_s = (last.core_c >= target).then_some(start_s);
    let mut peak = (last.cold_spot_c, start_s);
    while (resting || last.safe_at_s.is_none()) && twin.outputs().time_s < until_s - 1e-9 {
        twin.step(1.0f64.min(until_s - twin.outputs().time_s), inputs)?;
        let Some(now) = tracker.update(&twin) else { break };
        if core_at_s.is_none() && now.core_c >= target {
            let f = (target - last.core_c) / (now.core_c - last.core_c);
            core_at_s = Some(last.time_s + f * (now.time_s - last.time_s));
        }
        if now.cold_spot_c > peak.0 {
            peak = (now.cold_spot_c, now.time_s);
        }
        last = now;
    }
    Ok(Continued {
        core_at_s,
        cold_spot_at_s: last.target_reached_at_s.filter(|_| !resting),
        safe_at_s: last.safe_at_s.filter(|_| !resting),
        rest_peak_at_s: resting.then_some(peak.1),
    })
}

impl Continued {
    /// The times it gives and a forecast's, by name: the forecast's nominal arrivals.
    fn against(&self, f: &doneness::Forecast) -> [(&'static str, Option<f64>, Option<f64>); 4] {
        let rest = f.rest_now.as_ref().filter(|_| self.rest_peak_at_s.is_some());
        [
            ("core", self.core_at_s, f.core.at_s),
            ("cold spot", self.cold_spot_at_s, f.cold_spot.at_s),
            ("safe", self.safe_at_s, f.safe.at_s),
            (
                "rest: cold spot peak at",
                self.rest_peak_at_s,
                rest.map(|r| r.cold_spot_peak_at_s),
            ),
        ]
    }
}

/// What one engine's forecast on one state took and gave.
struct Timed {
    forecast: doneness::Forecast,
    median_s: f64,
}

fn timed(repeats: usize, mut make: impl FnMut() -> Result<doneness::Forecast, TwinError>) -> Result<Timed, TwinError> {
    let mut walls = Vec::new();
    let mut last = None;
    for _ in 0..repeats {
        let started = std::time::Instant::now();
        last = Some(make()?);
        walls.push(started.elapsed().as_secs_f64());
    }
    walls.sort_by(f64::total_cmp);
    Ok(Timed {
        forecast: last.expect("at least one repeat"),
        median_s: walls[walls.len() / 2],
    })
}

/// Makes the reference forecast (the full fork) and the column's (the 1D column started from the
/// twin's axis) on every state of [`state_set`], `repeats` times each, the shipped scenes loaded
/// from `scenes_dir` by name. The Markdown table, a row per state, and the summary.
///
/// `radial` (elements along r, grading toward the side, grading toward the axis) replaces the scenes' radial mesh: the reference on a finer
/// mesh than the shipped one (docs/performance.md, "The state set").
pub fn run_set(
    scenes_dir: &std::path::Path,
    repeats: usize,
    radial: Option<(usize, f64, f64)>,
    path_tolerance_k: f64,
    log: &mut dyn FnMut(&str),
) -> Result<String, TwinError> {
    if radial.is_some_and(|(n, side, axis)| n == 0 || [side, axis].iter().any(|g| !(g.is_finite() && *g >= 1.0))) {
        return Err(TwinError::InvalidInput(
            "the radial mesh needs at least one element and a grading ≥ 1".into(),
        ));
    }
    if repeats == 0 {
        return Err(TwinError::InvalidInput(
            "the forecast benchmark needs at least 1 repeat".into(),
        ));
    }
    if !(path_tolerance_k.is_finite() && path_tolerance_k >= 0.0) {
        return Err(TwinError::InvalidInput(format!(
            "the path engine's tolerance must be ≥ 0 K (got {path_tolerance_k})"
        )));
    }
    let fmt = |t: Option<f64>| t.map_or("–".to_string(), |t| format!("{t:.0}"));
    let pair = |a: Option<f64>, b: Option<f64>| format!("{} / {}", fmt(a), fmt(b));
    let mut table = String::from(
        "| # | state | core at (s): full / column | cold spot at (s) | safe at (s) | remove at (s) | worst difference | within 1 % or 5 s | full fork (ms) | column (ms) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut loaded: std::collections::BTreeMap<String, (Scene, std::collections::BTreeMap<u64, ColumnModel>)> =
        Default::default();
    let (mut full_ms, mut column_ms, mut agreeing) = (Vec::new(), Vec::new(), 0);
    let mut truth_table = String::from(
        "| # | state | continued: core / cold spot / safe (s) | full fork's difference | column's difference | full within 1 % or 5 s | column within |\n|---|---|---|---|---|---|---|\n",
    );
    let (mut full_true, mut column_true) = (0, 0);
    let mut path_table = String::from(
        "| # | state | forecasts due / made anew on the way | the one at the state | its worst difference from the full fork | within 1 % or 5 s of the full fork | of the twin's future | at the state (ms) | per due forecast on the way: median / mean (ms) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let (mut path_ms, mut path_median_ms, mut path_mean_ms) = (Vec::new(), Vec::new(), Vec::new());
    let (mut path_agreeing, mut path_true) = (0, 0);
    // A forecast's nominal times against the continuation: the worst difference, and whether
    // every one agrees.
    let against_truth = |truth: &Continued, f: Option<&doneness::Forecast>| -> (String, bool) {
        let Some(f) = f else {
            return ("failed".into(), false);
        };
        let times = truth.against(f);
        let worst = times
            .iter()
            .filter_map(|(name, t, c)| Some((name, (*c)? - (*t)?, 100.0 * ((*c)? - (*t)?) / (*t)?)))
            .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()));
        let missing: Vec<&str> = times
            .iter()
            .filter(|(_, t, c)| t.is_some() != c.is_some())
            .map(|(n, _, _)| *n)
            .collect();
        let text = match (worst, missing.is_empty()) {
            (Some((name, d, pct)), true) => format!("{name} {d:+.1} s ({pct:+.2} %)"),
            (Some((name, d, pct)), false) => {
                format!("{name} {d:+.1} s ({pct:+.2} %); only one has {}", missing.join(", "))
            }
            (None, true) => "–".into(),
            (None, false) => format!("only one has {}", missing.join(", ")),
        };
        (text, times.iter().all(|(_, t, c)| agrees(*t, *c)))
    };
    for (k, state) in state_set().iter().enumerate() {
        if !loaded.contains_key(&state.scene) {
            let path = scenes_dir.join(format!("{}.toml", state.scene));
            let mut scene = Scene::load(&path)?;
            if let Some((elements, side_grading, axis_grading)) = radial {
                scene.mesh.product_radial = elements;
                scene.mesh.product_radial_grading = side_grading;
                scene.mesh.product_radial_axis_grading = axis_grading;
            }
            loaded.insert(state.scene.clone(), (scene, Default::default()));
        }
        let (scene, columns) = loaded.get_mut(&state.scene).expect("loaded above");
        let (twin, tracker, inputs) = prepare(scene, state)?;
        // The column of the twin's own (measured-pan) scene, built once per pan temperature.
        let column = match columns.entry(state.pan_c.to_bits()) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => e.insert(ColumnModel::axis_of(&twin.model().scene)?),
        };
        let full = timed(repeats, || doneness::forecast(&twin, &tracker, &inputs))?;
        // A column that fails is a row that says so, not the end of the comparison.
        let cheap = timed(repeats, || doneness::column_forecast(&twin, &tracker, &inputs, column));
        let truth = continued(&twin, &tracker, &inputs)?;
        if path_tolerance_k > 0.0 {
            let along = along_path(scene, state, path_tolerance_k)?;
            let resting = state.removed_at_s.is_some();
            let times: Vec<_> = forecast_times(&full.forecast, resting)
                .into_iter()
                .zip(forecast_times(&along.forecast, resting))
                .collect();
            let all_agree = times.iter().all(|((_, a), (_, b))| agrees(*a, *b));
            path_agreeing += usize::from(all_agree);
            let worst = times
                .iter()
                .filter_map(|((name, a), (_, b))| Some((name, (*b)? - (*a)?, 100.0 * ((*b)? - (*a)?) / (*a)?)))
                .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()));
            let (_, truth_ok) = against_truth(&truth, Some(&along.forecast));
            path_true += usize::from(truth_ok);
            let which = match (along.made_at_state, along.forecast.confirmed) {
                (false, Some(c)) => format!(
                    "made at {:.0} s, confirmed (core {:+.3} K, cold spot {:+.3} K off its path)",
                    along.forecast.made_at_s, c.core_deviation_k, c.cold_spot_deviation_k
                ),
                _ => "made anew".to_string(),
            };
            let mean_ms = 1e3 * along.total_s / along.due as f64;
            path_table.push_str(&format!(
                "| {} | {} | {} / {} | {which} | {} | {} | {} | {:.3} | {:.3} / {:.1} |\n",
                k + 1,
                state.describe(),
                along.due,
                along.made,
                worst.map_or("–".into(), |(name, d, pct)| format!("{name} {d:+.1} s ({pct:+.2} %)")),
                if all_agree { "yes" } else { "**no**" },
                if truth_ok { "yes" } else { "**no**" },
                1e3 * along.at_state_s,
                1e3 * along.median_s,
                mean_ms,
            ));
            path_ms.push(1e3 * along.at_state_s);
            path_median_ms.push(1e3 * along.median_s);
            path_mean_ms.push(mean_ms);
        }
        let (full_text, full_ok) = against_truth(&truth, Some(&full.forecast));
        let (column_text, column_ok) = against_truth(&truth, cheap.as_ref().ok().map(|c| &c.forecast));
        full_true += usize::from(full_ok);
        column_true += usize::from(column_ok);
        let yes_no = |ok: bool| if ok { "yes" } else { "**no**" };
        truth_table.push_str(&format!(
            "| {} | {} | {} / {} / {} | {full_text} | {column_text} | {} | {} |\n",
            k + 1,
            state.describe(),
            fmt(truth.core_at_s),
            fmt(truth.cold_spot_at_s),
            fmt(truth.safe_at_s.or(truth.rest_peak_at_s)),
            yes_no(full_ok),
            yes_no(column_ok),
        ));
        let cheap = match cheap {
            Ok(cheap) => cheap,
            Err(e) => {
                let row = format!(
                    "| {} | {} | {} / – | – | – | – | – | **no**: the column failed: {e} | {:.0} | – |\n",
                    k + 1,
                    state.describe(),
                    fmt(full.forecast.core.at_s),
                    1e3 * full.median_s
                );
                log(row.trim_end());
                table.push_str(&row);
                full_ms.push(1e3 * full.median_s);
                column_ms.push(f64::NAN);
                continue;
            }
        };
        let (f, c) = (&full.forecast, &cheap.forecast);
        let resting = state.removed_at_s.is_some();
        let times: Vec<_> = forecast_times(f, resting)
            .into_iter()
            .zip(forecast_times(c, resting))
            .collect();
        let all_agree = times.iter().all(|((_, a), (_, b))| agrees(*a, *b));
        agreeing += usize::from(all_agree);
        let worst = times
            .iter()
            .filter_map(|((name, a), (_, b))| match (a, b) {
                (Some(a), Some(b)) => Some((name, b - a, 100.0 * (b - a) / a)),
                _ => None,
            })
            .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()));
        let disagreeing: Vec<&str> = times
            .iter()
            .filter(|((_, a), (_, b))| !agrees(*a, *b))
            .map(|((name, _), _)| *name)
            .collect();
        let row = format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.1} |\n",
            k + 1,
            state.describe(),
            pair(f.core.at_s, c.core.at_s),
            pair(f.cold_spot.at_s, c.cold_spot.at_s),
            pair(f.safe.at_s, c.safe.at_s),
            pair(f.remove_at_s, c.remove_at_s),
            worst.map_or("–".into(), |(name, d, pct)| format!("{name} {d:+.1} s ({pct:+.2} %)")),
            if all_agree {
                "yes".to_string()
            } else {
                format!("**no**: {}", disagreeing.join(", "))
            },
            1e3 * full.median_s,
            1e3 * cheap.median_s,
        );
        log(row.trim_end());
        table.push_str(&row);
        full_ms.push(1e3 * full.median_s);
        column_ms.push(1e3 * cheap.median_s);
    }
    let median = |v: &[f64]| {
        let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    table.push_str(&format!(
        "\nOver the {} states (median of {repeats} per state): the full fork {:.0} ms median, the column {:.1} ms; \
         the column at #2 (burger-f2, 120 s) {:.1} ms (target 20 ms), at #10 (burger-f5, 330 s, turned at 300 s) \
         {:.1} ms (target 50 ms); every time within 1 % or 5 s of the full fork's on {agreeing} of {} states.\n",
        full_ms.len(),
        median(&full_ms),
        median(&column_ms),
        column_ms[1],
        column_ms[9],
        full_ms.len()
    ));
    table.push_str(&format!(
        "\nAgainst the twin's own future (a fork stepped on in one-second steps at the twin's numerics, the pan \
         held; the resting states' third time is the cold spot's peak): every nominal time within 1 % or 5 s on \
         {full_true} of {n} states for the full fork, {column_true} of {n} for the column.\n\n{truth_table}",
        n = full_ms.len()
    ));
    if !path_ms.is_empty() {
        table.push_str(&format!(
            "\nThe path engine (`doneness::path`, tolerance {path_tolerance_k} K, a forecast due every \
             `forecast_interval_s` from placement): at the state {:.3} ms median, {:.3} ms at #2 (target 20 ms), \
             {:.3} ms at #10 (target 50 ms); per due forecast on the way there, the median over the states of \
             each state's median {:.3} ms and of its mean {:.1} ms; every time within 1 % or 5 s of the full \
             fork's on {path_agreeing} of {n} states, of the twin's own future on {path_true} of {n}.\n\n{path_table}",
            median(&path_ms),
            path_ms[1],
            path_ms[9],
            median(&path_median_ms),
            median(&path_mean_ms),
            n = path_ms.len()
        ));
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_set_covers_what_the_comparison_asks_for() {
        let set = state_set();
        assert!(set.len() >= 20, "{} states", set.len());
        for scene in ["burger-f2", "burger-f5", "gel-f2", "gel-f5"] {
            let of: Vec<_> = set.iter().filter(|s| s.scene == scene).collect();
            assert!(of.iter().any(|s| s.flip_at_s.is_none()), "{scene}: before a turn");
            assert!(
                of.iter().any(|s| s.flip_at_s.is_some() && s.removed_at_s.is_none()),
                "{scene}: after a turn"
            );
            assert!(of.iter().any(|s| s.removed_at_s.is_some()), "{scene}: resting");
        }
        let mut described: Vec<String> = set.iter().map(ForecastState::describe).collect();
        described.sort();
        described.dedup();
        assert_eq!(described.len(), set.len(), "no state twice");
    }

    #[test]
    fn times_agree_within_one_percent_or_five_seconds() {
        assert!(agrees(None, None));
        assert!(!agrees(Some(800.0), None) && !agrees(None, Some(800.0)));
        assert!(agrees(Some(800.0), Some(807.9)) && !agrees(Some(800.0), Some(808.1)));
        assert!(agrees(Some(100.0), Some(104.9)) && !agrees(Some(100.0), Some(105.1)));
    }
}
