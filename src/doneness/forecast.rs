//! The forecast: the model run ahead at the present plan (docs/model.md, "Doneness").

use serde::Serialize;

use super::ahead::{cold_spot_c, Ahead, ColumnAhead, Lethality, TwinAhead};
use super::path::{ForecastPath, PathCheck, PathSample};
use super::{DonenessConfig, DonenessTracker, ForecastEngine, REST_CHECK_INTERVAL_S};
use crate::twin::column::{ColumnModel, ColumnTwin};
use crate::twin::{Inputs, LookAhead, Twin, TwinError};

/// When something is forecast to happen (s since placement): the nominal look-ahead and the
/// range over the ensemble; `None`: not within the horizon at the present plan (for `latest_s`:
/// some member of the ensemble does not reach it within the horizon).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Arrival {
    pub at_s: Option<f64>,
    pub earliest_s: Option<f64>,
    pub latest_s: Option<f64>,
}

/// "812 s (790–845 s)", or why there is no time.
pub fn describe_arrival(a: &Arrival) -> String {
    match (a.at_s, a.earliest_s, a.latest_s) {
        (None, _, _) => "not reachable at the present plan within the horizon".to_string(),
        (Some(t), Some(lo), Some(hi)) => format!("{t:.0} s ({lo:.0}–{hi:.0} s)"),
        (Some(t), Some(lo), None) => format!("{t:.0} s ({lo:.0} s – beyond the horizon)"),
        (Some(t), None, _) => format!("{t:.0} s"),
    }
}

/// Taking the product off the pan and resting it `rest_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RestOutlook {
    /// When the product comes off (s since placement).
    pub removed_at_s: f64,
    /// The highest cold-spot and core temperatures during the rest (°C) and when (s since placement).
    pub cold_spot_peak_c: f64,
    pub cold_spot_peak_at_s: f64,
    pub core_peak_c: f64,
    pub core_peak_at_s: f64,
    /// When the cold spot reaches the target during the rest, if it does.
    pub cold_spot_at_s: Option<f64>,
}

/// A look-ahead of the model at the present plan (the pan held where it is now).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Forecast {
    /// Time since placement at which the forecast was made (s).
    pub made_at_s: f64,
    /// How far ahead it looked (s).
    pub horizon_s: f64,
    /// The core (±1 mm of the thermocouple's position in the range) reaching the target.
    pub core: Arrival,
    /// The cold spot reaching the target.
    pub cold_spot: Arrival,
    /// The least-treated point reaching the lethality target (with the cold spot at the target).
    pub safe: Arrival,
    /// Off the pan now (or, resting, the rest going on).
    pub rest_now: Option<RestOutlook>,
    /// The earliest removal whose rest carries the cold spot to the target (s since placement).
    pub remove_at_s: Option<f64>,
    /// Newton iterations the look-aheads took: the forecast's work.
    pub newton_iterations: usize,
    /// The engine whose look-ahead this is.
    pub engine: ForecastEngine,
    /// With the column engine: the latest comparison of the column's forecast with the fork's
    /// (made with this forecast or before it), how far the column trusts itself.
    pub check: Option<EngineCheck>,
    /// Where the twin was last found on this forecast's path, if it was published again from
    /// there instead of made anew (`doneness::path`).
    pub confirmed: Option<PathCheck>,
}

/// The column's forecast compared with the fork's of the same state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EngineCheck {
    /// When the compared forecasts were made (s since placement).
    pub made_at_s: f64,
    /// The largest difference of an arrival both reach, column − fork (s, signed; 0 if none).
    pub difference_s: f64,
    /// That difference over the fork's time (–).
    pub difference_fraction: f64,
    /// Whether every arrival agrees (`doneness::engine`).
    pub agrees: bool,
}

/// The first time `value` crosses `target` upward between two samples, linearly interpolated.
fn crossing(target: f64, t0: f64, v0: f64, t1: f64, v1: f64) -> f64 {
    if v1 > v0 {
        t0 + (t1 - t0) * ((target - v0) / (v1 - v0)).clamp(0.0, 1.0)
    } else {
        t1
    }
}

/// A quantity's recent rise, to stop looking for an arrival that cannot come: while a heating
/// curve is concave, its backward secant slope bounds its future rise, so if even the line at that
/// slope stays below the target until the horizon, so does the curve (docs/model.md).
#[derive(Debug, Clone, Copy, Default)]
struct Trend {
    last: Option<(f64, f64)>,
    /// The last three secant slopes, newest last (K/s).
    slopes: [f64; 3],
    count: usize,
}

impl Trend {
    fn add(&mut self, time_s: f64, value: f64) {
        if let Some((t0, v0)) = self.last {
            if time_s > t0 {
                self.slopes = [self.slopes[1], self.slopes[2], (value - v0) / (time_s - t0)];
                self.count += 1;
            }
        }
        self.last = Some((time_s, value));
    }

    fn cannot_reach(&self, target: f64, until_s: f64) -> bool {
        let [a, b, c] = self.slopes;
        let Some((t, v)) = self.last else {
            return false;
        };
        self.count >= 3 && a >= b && b >= c && v + c.max(0.0) * (until_s - t) < target
    }
}

/// A rest's look-ahead ends once the cold spot and the core have fallen for this many steps (–).
const REST_FALLING_STEPS: usize = 3;

/// One member's look-ahead: arrivals of the core (three probe positions), cold spot and safety.
struct Run<K> {
    core: [Option<f64>; 3],
    cold_spot: Option<f64>,
    safe: Option<f64>,
    /// Copies of the look-ahead every [`REST_CHECK_INTERVAL_S`] (nominal member on the pan).
    snapshots: Vec<(K, Lethality)>,
    /// Peaks (°C, s) of the cold spot and core (for a resting twin's own rest).
    peaks: [(f64, f64); 2],
    /// The displacement after each step where it changed (time s, m): the shape the other
    /// members follow.
    shapes: Vec<(f64, Vec<f64>)>,
    /// After each step (nominal member on the pan): the path the twin is to follow while the
    /// plan holds.
    path: Vec<PathSample>,
    newton_iterations: usize,
}

impl<K> Run<K> {
    /// The rest's outlook read off a resting run: its peaks and the cold spot's arrival.
    fn rest_outlook(&self, removed_at_s: f64) -> RestOutlook {
        RestOutlook {
            removed_at_s,
            cold_spot_peak_c: self.peaks[0].0,
            cold_spot_peak_at_s: self.peaks[0].1,
            core_peak_c: self.peaks[1].0,
            core_peak_at_s: self.peaks[1].1,
            cold_spot_at_s: self.cold_spot,
        }
    }
}

/// Runs one member ahead to `until_s`: with `factor` × H_c; following `shapes` (another
/// member's) instead of solving its own shrinkage when given; keeping copies of itself for the
/// rest checks with `keep_snapshots`.
#[allow(clippy::too_many_arguments)] // one member's settings
fn look_ahead<A: Ahead>(
    twin: &A,
    lethality: &Lethality,
    config: &DonenessConfig,
    inputs: &Inputs,
    factor: f64,
    until_s: f64,
    keep_snapshots: bool,
    shapes: Option<&[(f64, Vec<f64>)]>,
) -> Result<Run<A::Kept>, TwinError> {
    let started = std::time::Instant::now();
    let target = config.target_c;
    let mut fork = twin.fork();
    fork.look_ahead(LookAhead {
        max_step_s: config.forecast_step_s,
        newton_tolerance_factor: config.forecast_newton_tolerance_factor,
        mechanics_interval_s: config.forecast_mechanics_interval_s,
    });
    if factor != 1.0 {
        fork.set_contact_conductance_factor(factor);
    }
    if shapes.is_some() {
        fork.hold_shape();
    }
    let mut next_shape = 0;
    let mut tr = lethality.clone();
    let mut line = Vec::new();
    let start = fork.time_s();
    let mut run = Run {
        core: [None; 3],
        cold_spot: None,
        safe: None,
        snapshots: Vec::new(),
        peaks: [(f64::NEG_INFINITY, start); 2],
        shapes: Vec::new(),
        path: Vec::new(),
        newton_iterations: 0,
    };
    let mut last_core = fork.probes_c();
    fork.line_c(&mut line);
    let mut last_cold = cold_spot_c(&line);
    for (k, c) in last_core.iter().enumerate() {
        if *c >= target {
            run.core[k] = Some(start);
        }
    }
    if last_cold >= target {
        run.cold_spot = Some(start);
    }
    if run.cold_spot.is_some() && tr.least_log_reduction() >= config.lethality_target_log {
        run.safe = Some(start);
    }
    run.peaks = [(last_cold, start), (last_core[1], start)];
    if keep_snapshots {
        run.path.push(PathSample {
            time_s: start,
            core_c: last_core[1],
            cold_spot_c: last_cold,
        });
    }
    let mut time = start;
    let mut next_snapshot = start;
    let resting = twin.resting();
    let mut trends = [Trend::default(); 4];
    for (trend, v) in trends
        .iter_mut()
        .zip([last_core[0], last_core[1], last_core[2], last_cold])
    {
        trend.add(start, v);
    }
    // Each arrival is found, or shown not to come within the horizon.
    let settled = |r: &Run<A::Kept>, trends: &[Trend; 4]| {
        let core = (0..3).all(|k| r.core[k].is_some() || trends[k].cannot_reach(target, until_s));
        let cold_lost = r.cold_spot.is_none() && trends[3].cannot_reach(target, until_s);
        core && (cold_lost || r.safe.is_some())
    };
    // A rest has no heat source: once the cold spot and the core have both fallen for
    // `REST_FALLING_STEPS` steps their peaks are past (and the cold spot's arrival, which comes
    // before its peak, found), so the rest need not run to its end.
    let mut falling = [0usize; 2];
    let rest_settled = |falling: &[usize; 2]| falling.iter().all(|&n| n >= REST_FALLING_STEPS);
    while time < until_s - 1e-9
        && if resting {
            !rest_settled(&falling)
        } else {
            !settled(&run, &trends)
        }
    {
        if keep_snapshots && time >= next_snapshot - 1e-9 {
            run.snapshots.push((fork.keep(), tr.clone()));
            // On the cook's own grid (multiples of the interval since placement), so that forecasts
            // made at different times test the same removals.
            next_snapshot = ((time / REST_CHECK_INTERVAL_S).floor() + 1.0) * REST_CHECK_INTERVAL_S;
        }
        // Steps on the cook's own grid (multiples of the step since placement; the first one
        // shorter), so that look-aheads started at different times take the same steps.
        let step_s = config.forecast_step_s;
        let mut next_s = ((time / step_s).floor() + 1.0) * step_s;
        if next_s - time < 1e-6 * step_s {
            next_s += step_s;
        }
        let dt = (next_s - time).min(until_s - time);
        let now_s = fork.step(dt, inputs)?;
        match shapes {
            Some(shapes) => {
                let mut latest = None;
                while next_shape < shapes.len() && shapes[next_shape].0 <= now_s + 1e-9 {
                    latest = Some(&shapes[next_shape].1);
                    next_shape += 1;
                }
                if let Some(u) = latest {
                    fork.impose_displacement(u)?;
                }
            }
            None => {
                let u = fork.displacement_m();
                if !u.is_empty() && run.shapes.last().is_none_or(|(_, last)| last != u) {
                    run.shapes.push((now_s, u.to_vec()));
                }
            }
        }
        fork.line_c(&mut line);
        let last_log = tr.least_log_reduction();
        tr.advance(now_s, &line);
        let core = fork.probes_c();
        let cold = cold_spot_c(&line);
        for k in 0..3 {
            if run.core[k].is_none() && core[k] >= target {
                run.core[k] = Some(crossing(target, time, last_core[k], now_s, core[k]));
            }
        }
        if run.cold_spot.is_none() && cold >= target {
            run.cold_spot = Some(crossing(target, time, last_cold, now_s, cold));
        }
        let log = tr.least_log_reduction();
        if let (None, Some(cold_at)) = (run.safe, run.cold_spot) {
            if log >= config.lethality_target_log {
                // Safe once both hold: the cold spot at the target and the lethality met, each
                // found within the step, not at its end (a 10 s step is 1 % of a cook).
                let lethal_at = crossing(config.lethality_target_log, time, last_log, now_s, log);
                run.safe = Some(lethal_at.max(cold_at));
            }
        }
        for (trend, v) in trends.iter_mut().zip([core[0], core[1], core[2], cold]) {
            trend.add(now_s, v);
        }
        if cold > run.peaks[0].0 {
            run.peaks[0] = (cold, now_s);
        }
        if core[1] > run.peaks[1].0 {
            run.peaks[1] = (core[1], now_s);
        }
        if keep_snapshots {
            run.path.push(PathSample {
                time_s: now_s,
                core_c: core[1],
                cold_spot_c: cold,
            });
        }
        for (n, fell) in falling.iter_mut().zip([cold < last_cold, core[1] < last_core[1]]) {
            *n = if fell { *n + 1 } else { 0 };
        }
        last_core = core;
        last_cold = cold;
        time = now_s;
    }
    let (st, s0) = (fork.stats(), twin.stats());
    run.newton_iterations = st.newton_iterations - s0.newton_iterations;
    tracing::debug!(
        from_s = start,
        to_s = time,
        wall_s = started.elapsed().as_secs_f64(),
        steps = st.steps - s0.steps,
        newton = st.newton_iterations - s0.newton_iterations,
        mechanics_solves = st.mechanics_solves - s0.mechanics_solves,
        factorizations = st.factorizations - s0.factorizations,
        retried = st.retried_steps - s0.retried_steps,
        positivity_restarts = st.positivity_restarts - s0.positivity_restarts,
        "look-ahead"
    );
    Ok(run)
}

/// The rest of a product taken off the pan at `twin`'s time, and the Newton iterations it took.
fn rest_from<A: Ahead>(
    twin: &A,
    lethality: &Lethality,
    config: &DonenessConfig,
    inputs: &Inputs,
) -> Result<(RestOutlook, usize), TwinError> {
    let mut resting = twin.fork();
    resting.remove_product()?;
    let removed_at_s = resting.time_s();
    let run = look_ahead(
        &resting,
        lethality,
        config,
        inputs,
        1.0,
        removed_at_s + config.rest_s,
        false,
        // The rest holds the shape it came off the pan with: it changes little in minutes.
        Some(&[]),
    )?;
    Ok((run.rest_outlook(removed_at_s), run.newton_iterations))
}

/// Forks `twin` and runs the fork ahead with `inputs` held (for a measured-pan twin, the pan
/// temperature it has now) until the core, the cold spot and the lethality target are reached or
/// the horizon ends; the same with the contact conductance at ± its uncertainty gives the range
/// (and the core's ±1 mm). On the pan, it also rests a copy taken off now and finds the earliest
/// removal whose rest carries the cold spot to the target; a resting twin's forecast is its rest.
/// The twin itself is untouched.
pub fn forecast(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs) -> Result<Forecast, TwinError> {
    let start = TwinAhead::new(twin, tracker);
    forecast_ahead(&start, &tracker.lethality(), tracker.config(), inputs).map(|(made, _)| made)
}

/// [`forecast`] and its path: the nominal look-ahead's core and cold spot, which the twin follows
/// while the plan holds (`doneness::path`; no samples for a resting twin). The look-ahead runs
/// `forecast_path_span_s` beyond the horizon, so that the forecast can be confirmed on its path
/// that long and still say what a new one would over a whole horizon; the forecast returned is
/// cut to the horizon, the path keeps the whole.
pub fn forecast_along(
    twin: &Twin,
    tracker: &DonenessTracker,
    inputs: &Inputs,
) -> Result<(Forecast, ForecastPath), TwinError> {
    let start = TwinAhead::new(twin, tracker);
    let config = tracker.config();
    let longer = DonenessConfig {
        horizon_s: config.horizon_s + config.forecast_path_span_s,
        ..config.clone()
    };
    let (whole, samples) = forecast_ahead(&start, &tracker.lethality(), &longer, inputs)?;
    let path = ForecastPath {
        inputs: *inputs,
        flips: twin.state().flips,
        samples,
        forecast: whole,
    };
    Ok((cut(&whole, whole.made_at_s + config.horizon_s), path))
}

/// `f` as if its horizon ended at `end_s` (s since placement): what it gives after that is not
/// within the horizon.
fn cut(f: &Forecast, end_s: f64) -> Forecast {
    let within = |t: Option<f64>| t.filter(|&t| t <= end_s);
    let arrival = |a: Arrival| Arrival {
        at_s: within(a.at_s),
        earliest_s: within(a.earliest_s),
        latest_s: within(a.latest_s),
    };
    let cold_spot = arrival(f.cold_spot);
    Forecast {
        horizon_s: end_s - f.made_at_s,
        core: arrival(f.core),
        cold_spot,
        safe: arrival(f.safe),
        // As a look-ahead to `end_s` finds it: removal now, or among removals before the cold
        // spot's arrival on the pan, none without one (`forecast_ahead`).
        remove_at_s: within(f.remove_at_s).filter(|&t| cold_spot.at_s.is_some() || t <= f.made_at_s),
        ..*f
    }
}

/// The forecast of `path` published again at `twin`'s state if the twin is on the path there
/// (`ForecastPath::check` at `forecast_path_tolerance_k`, and within `forecast_path_span_s` of
/// when it was made); `None` if a new one is to be made. Its arrivals and removal time stand (cut
/// to a horizon from now); what taking the product off now gives (`rest_now`) is kept from
/// `published` while it is less than [`REST_CHECK_INTERVAL_S`] old, the resolution of the removal
/// time, and else made anew from now (a rest look-ahead: the confirmation's work).
pub fn confirm(
    path: &ForecastPath,
    published: &Forecast,
    twin: &Twin,
    tracker: &DonenessTracker,
    inputs: &Inputs,
) -> Result<Option<Forecast>, TwinError> {
    let config = tracker.config();
    let made = &path.forecast;
    let now_s = twin.outputs().time_s;
    if config.forecast_path_tolerance_k <= 0.0 || now_s > made.made_at_s + config.forecast_path_span_s + 1e-9 {
        return Ok(None);
    }
    let (cold_spot_c, _) = tracker.cold_spot(twin);
    let Some(check) = path.check(
        twin,
        cold_spot_c,
        inputs,
        config.forecast_path_tolerance_k,
        config.forecast_path_pan_tolerance_k,
    ) else {
        return Ok(None);
    };
    let (rest_now, work) = match published.rest_now {
        Some(rest) if now_s - rest.removed_at_s < REST_CHECK_INTERVAL_S - 1e-9 => (rest, 0),
        _ => rest_from(&TwinAhead::new(twin, tracker), &tracker.lethality(), config, inputs)?,
    };
    Ok(Some(Forecast {
        rest_now: Some(rest_now),
        newton_iterations: work,
        confirmed: Some(check),
        ..cut(made, now_s + config.horizon_s)
    }))
}

/// [`forecast`] on the 1D column of `column` (built by [`ColumnModel::axis_of`] the twin's scene)
/// started from the twin's axis: the cheap engine (docs/model.md, "a cheaper forecast engine").
pub fn column_forecast(
    twin: &Twin,
    tracker: &DonenessTracker,
    inputs: &Inputs,
    column: &ColumnModel,
) -> Result<Forecast, TwinError> {
    let start = ColumnAhead::new(ColumnTwin::from_axis(column.clone(), twin)?, tracker);
    let (made, _) = forecast_ahead(&start, &tracker.lethality(), tracker.config(), inputs)?;
    Ok(Forecast {
        engine: ForecastEngine::Column,
        ..made
    })
}

/// [`forecast`] on what `twin` runs ahead, and the nominal look-ahead's path on the pan.
pub(super) fn forecast_ahead<A: Ahead>(
    twin: &A,
    lethality: &Lethality,
    config: &DonenessConfig,
    inputs: &Inputs,
) -> Result<(Forecast, Vec<PathSample>), TwinError> {
    let made_at_s = twin.time_s();
    let resting = twin.resting();
    let clock_s = twin.clock_s();
    let until_s = if resting {
        let removed = twin.removed_at_s().unwrap_or(clock_s);
        made_at_s + (config.rest_s - (clock_s - removed)).max(0.0)
    } else {
        made_at_s + config.horizon_s
    };
    let nominal = look_ahead(twin, lethality, config, inputs, 1.0, until_s, !resting, None)?;
    let u = config.contact_conductance_uncertainty;
    // The members follow the nominal shape: the range is the heating's, at a fraction of the cost.
    let shapes = Some(nominal.shapes.as_slice());
    let members: Vec<Run<A::Kept>> = if u > 0.0 && !resting {
        vec![
            look_ahead(twin, lethality, config, inputs, 1.0 - u, until_s, false, shapes)?,
            look_ahead(twin, lethality, config, inputs, 1.0 + u, until_s, false, shapes)?,
        ]
    } else {
        Vec::new()
    };
    let arrival = |nominal_at: Option<f64>, all: Vec<Option<f64>>| -> Arrival {
        let reached: Vec<f64> = all.iter().flatten().copied().collect();
        Arrival {
            at_s: nominal_at,
            earliest_s: reached.iter().copied().reduce(f64::min),
            latest_s: if reached.len() == all.len() {
                reached.iter().copied().reduce(f64::max)
            } else {
                None
            },
        }
    };
    let all_runs = || std::iter::once(&nominal).chain(&members);
    let core = arrival(nominal.core[1], all_runs().flat_map(|r| r.core).collect());
    let cold_spot = arrival(nominal.cold_spot, all_runs().map(|r| r.cold_spot).collect());
    let safe = arrival(nominal.safe, all_runs().map(|r| r.safe).collect());

    let rest_work = std::cell::Cell::new(0);
    let (rest_now, remove_at_s) = if resting {
        let removed_at_s = made_at_s - (clock_s - twin.removed_at_s().unwrap_or(clock_s));
        (Some(nominal.rest_outlook(removed_at_s)), None)
    } else {
        let (now, work) = rest_from(twin, lethality, config, inputs)?;
        rest_work.set(work);
        // Bisection on the copies: a later removal rests from a hotter product.
        let reaches = |k: usize| -> Result<Option<f64>, TwinError> {
            let (state, tr) = &nominal.snapshots[k];
            let (outlook, work) = rest_from(&twin.resume(state)?, tr, config, inputs)?;
            rest_work.set(rest_work.get() + work);
            Ok(outlook.cold_spot_at_s.map(|_| outlook.removed_at_s))
        };
        // Removals are searched before the cold spot's arrival on the pan: a rest heats it less
        // than the pan does, so without an arrival there is none after a rest either.
        let before_arrival = nominal.cold_spot.map_or(0, |at| {
            nominal
                .snapshots
                .iter()
                .take_while(|(kept, _)| A::kept_clock_s(kept) - (clock_s - made_at_s) <= at)
                .count()
        });
        let remove_at = if now.cold_spot_at_s.is_some() {
            Some(made_at_s)
        } else if before_arrival > 1 {
            let last = before_arrival - 1;
            match reaches(last)? {
                None => None,
                Some(at) => {
                    let (mut lo, mut hi, mut best) = (0, last, at);
                    while hi - lo > 1 {
                        let mid = (lo + hi) / 2;
                        match reaches(mid)? {
                            Some(at) => {
                                hi = mid;
                                best = at;
                            }
                            None => lo = mid,
                        }
                    }
                    Some(best)
                }
            }
        } else {
            None
        };
        // Once the cold spot reaches the target on the pan, that is the latest removal needed.
        let remove_at = match (remove_at, nominal.cold_spot) {
            (Some(a), Some(c)) => Some(a.min(c)),
            (a, c) => a.or(c),
        };
        (Some(now), remove_at)
    };
    let forecast = Forecast {
        made_at_s,
        horizon_s: until_s - made_at_s,
        core,
        cold_spot,
        safe,
        rest_now,
        remove_at_s,
        newton_iterations: nominal.newton_iterations
            + members.iter().map(|m| m.newton_iterations).sum::<usize>()
            + rest_work.get(),
        engine: ForecastEngine::Fork,
        check: None,
        confirmed: None,
    };
    Ok((forecast, nominal.path))
}
