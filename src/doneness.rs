//! Doneness from the whole temperature field, with no probe in the food (issue #7): the cold spot
//! and percent to the target, the food-safety log reduction of the least-treated point, the
//! browning and juiciness of the cook, a state, and a forecast — a forked look-ahead of the model
//! at the present plan, with a range from the known uncertainties and the carry-over of a rest.
//!
//! The cold spot is looked for on the product's centre line (r = 0), at least `cold_spot_skin_m`
//! inside its top and bottom faces, where the standards measure doneness (the centre of the
//! thickest part); it moves along the line as the product is heated from one side, shrinks or is
//! turned over. The evaporating skin and rim are held near the wet-bulb temperature and are
//! reported apart (`surface_min_c`): docs/model.md, "cold spot".

use serde::{Deserialize, Serialize};

use crate::physics::lethality::{LethalityLedger, ThermalDeath};
pub use crate::scene::{DonenessConfig, GROUND_BEEF_TARGET_C};
use crate::twin::{CentreLine, Inputs, Twin, TwinError};

/// Points of the centre line the cold spot is looked for on.
const CENTRE_LINE_POINTS: usize = 41;

/// A forecast's rest checks: the look-ahead keeps a copy of itself this often (s), and the
/// earliest removal whose rest reaches the target is found among them by bisection.
const REST_CHECK_INTERVAL_S: f64 = 30.0;

/// Doneness now, the state, and the latest forecast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DonenessReport {
    pub now: DonenessNow,
    pub state: DonenessState,
    pub forecast: Option<Forecast>,
}

/// Where a cook stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DonenessState {
    /// No product on the hob.
    Idle,
    /// Just placed: not yet stepped.
    Placed,
    /// Cooking; no forecast reaches the target at the present plan (yet).
    Heating,
    /// Cooking, and the forecast gives a time for the target.
    Predicting,
    /// The cold spot has reached the target temperature.
    TargetReached,
    /// Target reached and the lethality target met at the least-treated point.
    Safe,
    /// Off the pan, resting.
    Resting,
}

/// What doneness is now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DonenessNow {
    /// Time since placement (s).
    pub time_s: f64,
    /// The cold spot: its temperature (°C) and current position (m).
    pub cold_spot_c: f64,
    pub cold_spot_r_m: f64,
    pub cold_spot_z_m: f64,
    /// At the core thermocouple's position (°C).
    pub core_c: f64,
    /// The coldest node of the whole product, skin and rim included (°C).
    pub surface_min_c: f64,
    pub target_c: f64,
    /// How far the cold spot has come from the initial temperature to the target (%, 0–100).
    pub percent_to_target: f64,
    /// log₁₀ reduction at the least-treated point of the centre line, and the target.
    pub log_reduction: f64,
    pub lethality_target_log: f64,
    /// That point's seconds above the pathogen's lethal threshold (s).
    pub seconds_above_threshold_s: f64,
    /// When the cold spot first reached the target, and the lethality target (s since placement).
    pub target_reached_at_s: Option<f64>,
    pub safe_at_s: Option<f64>,
    /// Seconds each side spent on the pan above the browning temperature (s): the side placed
    /// first, then the other.
    pub browning_first_side_s: f64,
    pub browning_second_side_s: f64,
    /// Times turned over.
    pub flips: usize,
    /// Water still in the product (% of the initial water).
    pub water_retained_pct: f64,
    /// Energy supplied since placement (the hob's, or the measured pan's through the contact) and
    /// absorbed by the product (J).
    pub energy_supplied_j: f64,
    pub energy_absorbed_j: f64,
    pub resting: bool,
}

/// Follows one twin's cook: lethality along the centre line, browning, and the latched events.
#[derive(Debug, Clone)]
pub struct DonenessTracker {
    config: DonenessConfig,
    line: CentreLine,
    initial_c: f64,
    ledgers: Vec<LethalityLedger>,
    last_time_s: Option<f64>,
    last_contact_c: Option<f64>,
    browning_s: [f64; 2],
    target_reached_at_s: Option<f64>,
    safe_at_s: Option<f64>,
    initial_water_kg: f64,
}

impl DonenessTracker {
    pub fn new(config: &DonenessConfig, twin: &Twin) -> DonenessTracker {
        let balance = twin.water_balance();
        DonenessTracker {
            config: config.clone(),
            line: twin.centre_line(config.cold_spot_skin_m, CENTRE_LINE_POINTS),
            initial_c: twin.model().scene.product.initial_temperature_c,
            ledgers: vec![LethalityLedger::default(); CENTRE_LINE_POINTS],
            last_time_s: None,
            last_contact_c: None,
            browning_s: [0.0; 2],
            target_reached_at_s: None,
            safe_at_s: None,
            initial_water_kg: balance.initial_kg,
        }
    }

    pub fn config(&self) -> &DonenessConfig {
        &self.config
    }

    /// The cold spot now: (°C, current position).
    pub fn cold_spot(&self, twin: &Twin) -> (f64, [f64; 2]) {
        twin.centre_line_temperatures(&self.line)
            .fold((f64::INFINITY, [0.0, 0.0]), |a, b| if b.0 < a.0 { b } else { a })
    }

    /// Adds the twin's state since the last update (temperatures linear in time in between) and
    /// returns doneness now; `None` before the product is placed.
    pub fn update(&mut self, twin: &Twin) -> Option<DonenessNow> {
        let outputs = twin.outputs();
        if !outputs.placed {
            return None;
        }
        let dt = self.last_time_s.map_or(0.0, |t| (outputs.time_s - t).max(0.0));
        self.last_time_s = Some(outputs.time_s);
        let pathogen = self.config.pathogen;
        let mut cold = (f64::INFINITY, [0.0, 0.0]);
        for (ledger, (t_c, position)) in self.ledgers.iter_mut().zip(twin.centre_line_temperatures(&self.line)) {
            ledger.advance(&pathogen, t_c, dt);
            if t_c < cold.0 {
                cold = (t_c, position);
            }
        }
        // Browning: the face on the pan. Flips happen between updates, so the segment since the
        // last update was cooked on the side now down, which the flip count names.
        let contact_c = twin.contact_face_c();
        if let (Some(c0), false) = (self.last_contact_c, twin.resting()) {
            let browning = ThermalDeath {
                threshold_c: self.config.browning_c,
                ..pathogen
            };
            self.browning_s[twin.state().flips % 2] += browning.seconds_above_threshold(c0, contact_c, dt);
        }
        self.last_contact_c = Some(contact_c);
        let least = self
            .ledgers
            .iter()
            .min_by(|a, b| a.log_reduction.total_cmp(&b.log_reduction))
            .copied()
            .unwrap_or_default();
        let target = self.config.target_c;
        if self.target_reached_at_s.is_none() && cold.0 >= target {
            self.target_reached_at_s = Some(outputs.time_s);
        }
        if self.safe_at_s.is_none()
            && self.target_reached_at_s.is_some()
            && least.log_reduction >= self.config.lethality_target_log
        {
            self.safe_at_s = Some(outputs.time_s);
        }
        let span = target - self.initial_c;
        let percent = if span > 0.0 {
            (100.0 * (cold.0 - self.initial_c) / span).clamp(0.0, 100.0)
        } else {
            100.0
        };
        let water = twin.water_balance();
        let (supplied, absorbed) = twin.energy_since_placement();
        Some(DonenessNow {
            time_s: outputs.time_s,
            cold_spot_c: cold.0,
            cold_spot_r_m: cold.1[0],
            cold_spot_z_m: cold.1[1],
            core_c: outputs.core_c,
            surface_min_c: twin
                .product_temperatures()
                .map(|(c, _)| c)
                .fold(f64::INFINITY, f64::min),
            target_c: target,
            percent_to_target: percent,
            log_reduction: least.log_reduction,
            lethality_target_log: self.config.lethality_target_log,
            seconds_above_threshold_s: least.seconds_above_threshold_s,
            target_reached_at_s: self.target_reached_at_s,
            safe_at_s: self.safe_at_s,
            browning_first_side_s: self.browning_s[0],
            browning_second_side_s: self.browning_s[1],
            flips: twin.state().flips,
            water_retained_pct: if self.initial_water_kg > 0.0 {
                100.0 * water.remaining_kg / self.initial_water_kg
            } else {
                100.0
            },
            energy_supplied_j: supplied,
            energy_absorbed_j: absorbed,
            resting: twin.resting(),
        })
    }

    /// The least-treated point's log reduction so far.
    fn least_log_reduction(&self) -> f64 {
        self.ledgers
            .iter()
            .map(|l| l.log_reduction)
            .fold(f64::INFINITY, f64::min)
    }
}

impl DonenessState {
    /// The state of a placed product from doneness now and the latest forecast.
    pub fn of(now: &DonenessNow, forecast: Option<&Forecast>) -> DonenessState {
        if now.resting {
            DonenessState::Resting
        } else if now.safe_at_s.is_some() {
            DonenessState::Safe
        } else if now.target_reached_at_s.is_some() {
            DonenessState::TargetReached
        } else if now.time_s <= 0.0 {
            DonenessState::Placed
        } else if forecast.is_some_and(|f| f.cold_spot.at_s.is_some()) {
            DonenessState::Predicting
        } else {
            DonenessState::Heating
        }
    }
}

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

/// One member's look-ahead: arrivals of the core (three probe positions), cold spot and safety.
struct Run {
    core: [Option<f64>; 3],
    cold_spot: Option<f64>,
    safe: Option<f64>,
    /// Copies of the look-ahead every [`REST_CHECK_INTERVAL_S`] (nominal member on the pan).
    snapshots: Vec<(crate::twin::TwinState, DonenessTracker)>,
    /// Peaks (°C, s) of the cold spot and core (for a resting twin's own rest).
    peaks: [(f64, f64); 2],
    /// The displacement after each step where it changed (time s, m): the shape the other
    /// members follow.
    shapes: Vec<(f64, Vec<f64>)>,
    newton_iterations: usize,
}

impl Run {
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
fn look_ahead(
    twin: &Twin,
    tracker: &DonenessTracker,
    inputs: &Inputs,
    factor: f64,
    until_s: f64,
    keep_snapshots: bool,
    shapes: Option<&[(f64, Vec<f64>)]>,
) -> Result<Run, TwinError> {
    let started = std::time::Instant::now();
    let config = tracker.config.clone();
    let target = config.target_c;
    let mut fork = twin.fork();
    fork.look_ahead(config.forecast_step_s);
    if factor != 1.0 {
        fork.set_contact_conductance_factor(factor);
    }
    if shapes.is_some() {
        fork.hold_shape();
    }
    let mut next_shape = 0;
    let mut tr = tracker.clone();
    let probes = |t: &Twin| {
        let [lo, hi] = t.core_band_c();
        [lo, t.outputs().core_c, hi]
    };
    let start = fork.outputs().time_s;
    let mut run = Run {
        core: [None; 3],
        cold_spot: None,
        safe: None,
        snapshots: Vec::new(),
        peaks: [(f64::NEG_INFINITY, start); 2],
        shapes: Vec::new(),
        newton_iterations: 0,
    };
    let mut last_core = probes(&fork);
    let mut last_cold = tr.cold_spot(&fork).0;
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
    let settled = |r: &Run, trends: &[Trend; 4]| {
        let core = (0..3).all(|k| r.core[k].is_some() || trends[k].cannot_reach(target, until_s));
        let cold_lost = r.cold_spot.is_none() && trends[3].cannot_reach(target, until_s);
        core && (cold_lost || r.safe.is_some())
    };
    while time < until_s - 1e-9 && (resting || !settled(&run, &trends)) {
        if keep_snapshots && time >= next_snapshot - 1e-9 {
            run.snapshots.push((fork.state().clone(), tr.clone()));
            next_snapshot += REST_CHECK_INTERVAL_S;
        }
        let dt = config.forecast_step_s.min(until_s - time);
        let o = fork.step(dt, inputs)?;
        match shapes {
            Some(shapes) => {
                let mut latest = None;
                while next_shape < shapes.len() && shapes[next_shape].0 <= o.time_s + 1e-9 {
                    latest = Some(&shapes[next_shape].1);
                    next_shape += 1;
                }
                if let Some(u) = latest {
                    fork.impose_displacement(u)?;
                }
            }
            None => {
                let u = &fork.state().displacement_m;
                if !u.is_empty() && run.shapes.last().is_none_or(|(_, last)| last != u) {
                    run.shapes.push((o.time_s, u.clone()));
                }
            }
        }
        tr.update(&fork);
        let core = probes(&fork);
        let cold = tr.cold_spot(&fork).0;
        for k in 0..3 {
            if run.core[k].is_none() && core[k] >= target {
                run.core[k] = Some(crossing(target, time, last_core[k], o.time_s, core[k]));
            }
        }
        if run.cold_spot.is_none() && cold >= target {
            run.cold_spot = Some(crossing(target, time, last_cold, o.time_s, cold));
        }
        if run.safe.is_none() && run.cold_spot.is_some() && tr.least_log_reduction() >= config.lethality_target_log {
            run.safe = Some(o.time_s);
        }
        for (trend, v) in trends.iter_mut().zip([core[0], core[1], core[2], cold]) {
            trend.add(o.time_s, v);
        }
        if cold > run.peaks[0].0 {
            run.peaks[0] = (cold, o.time_s);
        }
        if core[1] > run.peaks[1].0 {
            run.peaks[1] = (core[1], o.time_s);
        }
        last_core = core;
        last_cold = cold;
        time = o.time_s;
    }
    let (st, s0) = (fork.state().stats, twin.state().stats);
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
fn rest_from(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs) -> Result<(RestOutlook, usize), TwinError> {
    let mut resting = twin.fork();
    resting.remove_product()?;
    let removed_at_s = resting.outputs().time_s;
    let run = look_ahead(
        &resting,
        tracker,
        inputs,
        1.0,
        removed_at_s + tracker.config.rest_s,
        false,
        // The rest holds the shape it came off the pan with: it changes little in minutes.
        Some(&[]),
    )?;
    Ok((run.rest_outlook(removed_at_s), run.newton_iterations))
}

/// A forecast asked for at one state of a twin, made once by whoever comes to it first: a
/// background thread (the live service's forecast threads), or the step that is to
/// publish it and finds it not made yet. Either way it is the same forecast of the same state.
pub struct PendingForecast {
    progress: std::sync::Mutex<Progress>,
    made: std::sync::Condvar,
}

enum Progress {
    Asked(Box<(Twin, DonenessTracker, Inputs)>),
    Making,
    Made(Box<Result<Forecast, String>>),
}

impl PendingForecast {
    /// A forecast of `twin` as it is now (a fork of it is kept), with `inputs` held.
    pub fn ask(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs) -> std::sync::Arc<PendingForecast> {
        std::sync::Arc::new(PendingForecast {
            progress: std::sync::Mutex::new(Progress::Asked(Box::new((twin.fork(), tracker.clone(), *inputs)))),
            made: std::sync::Condvar::new(),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Progress> {
        // A panic while making it leaves `Making`; the waiter below then reports it.
        self.progress.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Makes the forecast unless someone has begun it; whether this call made it.
    pub fn make(&self) -> bool {
        let asked = {
            let mut progress = self.lock();
            match std::mem::replace(&mut *progress, Progress::Making) {
                Progress::Asked(asked) => asked,
                other => {
                    *progress = other;
                    return false;
                }
            }
        };
        let (twin, tracker, inputs) = *asked;
        // A panic in a look-ahead is reported as this forecast's failure, not left for the
        // waiter to find out by timing out.
        let made = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| forecast(&twin, &tracker, &inputs))) {
            Ok(made) => made.map_err(|e| e.to_string()),
            Err(_) => Err("the forecast's look-ahead panicked".to_string()),
        };
        *self.lock() = Progress::Made(Box::new(made));
        self.made.notify_all();
        true
    }

    /// The forecast: made here if no one has begun it, else waited for.
    pub fn take(&self) -> Result<Forecast, String> {
        let mut progress = self.lock();
        loop {
            match &*progress {
                Progress::Made(made) => return (**made).clone(),
                Progress::Asked(_) => {
                    drop(progress);
                    self.make();
                    progress = self.lock();
                }
                Progress::Making => {
                    let (next, timeout) = self
                        .made
                        .wait_timeout(progress, std::time::Duration::from_secs(60))
                        .unwrap_or_else(|e| e.into_inner());
                    if timeout.timed_out() && matches!(&*next, Progress::Making) {
                        return Err("the forecast's thread did not finish it within 60 s".into());
                    }
                    progress = next;
                }
            }
        }
    }
}

/// Forks `twin` and runs the fork ahead with `inputs` held (for a measured-pan twin, the pan
/// temperature it has now) until the core, the cold spot and the lethality target are reached or
/// the horizon ends; the same with the contact conductance at ± its uncertainty gives the range
/// (and the core's ±1 mm). On the pan, it also rests a copy taken off now and finds the earliest
/// removal whose rest carries the cold spot to the target; a resting twin's forecast is its rest.
/// The twin itself is untouched.
pub fn forecast(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs) -> Result<Forecast, TwinError> {
    let config = &tracker.config;
    let made_at_s = twin.outputs().time_s;
    let resting = twin.resting();
    let until_s = if resting {
        let removed = twin.state().removed_at_s.unwrap_or(twin.state().clock_s);
        made_at_s + (config.rest_s - (twin.state().clock_s - removed)).max(0.0)
    } else {
        made_at_s + config.horizon_s
    };
    let nominal = look_ahead(twin, tracker, inputs, 1.0, until_s, !resting, None)?;
    let u = config.contact_conductance_uncertainty;
    // The members follow the nominal shape: the range is the heating's, at a fraction of the cost.
    let shapes = Some(nominal.shapes.as_slice());
    let members: Vec<Run> = if u > 0.0 && !resting {
        vec![
            look_ahead(twin, tracker, inputs, 1.0 - u, until_s, false, shapes)?,
            look_ahead(twin, tracker, inputs, 1.0 + u, until_s, false, shapes)?,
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
        let removed_at_s =
            made_at_s - (twin.state().clock_s - twin.state().removed_at_s.unwrap_or(twin.state().clock_s));
        (Some(nominal.rest_outlook(removed_at_s)), None)
    } else {
        let (now, work) = rest_from(twin, tracker, inputs)?;
        rest_work.set(work);
        // Bisection on the copies: a later removal rests from a hotter product.
        let reaches = |k: usize| -> Result<Option<f64>, TwinError> {
            let (state, tr) = &nominal.snapshots[k];
            let (outlook, work) = rest_from(&twin.with_state(state.clone())?, tr, inputs)?;
            rest_work.set(rest_work.get() + work);
            Ok(outlook.cold_spot_at_s.map(|_| outlook.removed_at_s))
        };
        // Removals are searched before the cold spot's arrival on the pan: a rest heats it less
        // than the pan does, so without an arrival there is none after a rest either.
        let before_arrival = nominal.cold_spot.map_or(0, |at| {
            nominal
                .snapshots
                .iter()
                .take_while(|(st, _)| st.clock_s - (twin.state().clock_s - made_at_s) <= at)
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
    Ok(Forecast {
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
    })
}
