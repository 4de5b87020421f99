//! One hob's twin driven by the hob's input stream, in the hob's own time: the code the live
//! service and the offline replay share, so that both give the same numbers for the same inputs.
//!
//! Inputs are validated as they arrive ([`HobInbox::file`]) and applied in arrival order
//! ([`HobDriver::apply`]). The twin advances in the hob's source time: a driving sample (the pan
//! temperature, or the power of a power-only hob) at least `step_s` after the twin's time steps the
//! twin to that sample's time with its value held over the step (implicit in the boundary value, as
//! the time integration is); samples in between are held and superseded. The numbers therefore
//! depend only on the samples and their order, never on when the service's wall-clock tick happened
//! to run; with no new sample the twin waits (and the service reports the input stale) instead of
//! guessing.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

use crate::doneness::{
    DonenessReport, DonenessState, DonenessTracker, Forecast, ForecastBy, ForecastEngine, ForecastPath, Made,
    PendingForecast,
};
use crate::live::forecast_pool::ForecastPool;
use crate::live::payload::{EstimatedProduct, Event, EventKind};
use crate::physics::material::ZERO_CELSIUS_K;
use crate::scene::Scene;
use crate::twin::{Inputs, Model, Outputs, Twin};

mod inbox;
pub use inbox::{HobInbox, HobInput, InputTopic, KEPT_REJECTIONS, MAX_INPUT_GAP_S, MAX_QUEUED_INPUTS};
mod column_engine;
use column_engine::ColumnEngine;
mod estimating;
use estimating::EstimationTrack;
mod replay;
pub use replay::{replay_hob, ReplayTally};

/// `--input`: what drives the twins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum InputChoice {
    /// The pan thermocouple if the hob publishes it, else its power.
    #[default]
    Auto,
    /// Only the pan thermocouple (power samples are ignored).
    Pan,
    /// Only the power, with a simulated pan (pan samples are ignored).
    Power,
}

/// `--late-forecasts`: what a step does when the forecast it is to publish (asked for
/// `doneness.forecast_lag_s` earlier) is not made yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LateForecasts {
    /// It steps on without it; the forecast is published by the first step after it is made. A
    /// step never waits for a forecast, and the predictions equal `simulate --replay`'s as long as
    /// every forecast is made within its lag (the service counts those that were not).
    #[default]
    Later,
    /// It waits for it (or makes it): the predictions equal `simulate --replay`'s however long the
    /// forecasts take, and a slow forecast delays the step.
    Wait,
}

/// What drives a hob's twin, chosen from what the hob publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputMode {
    /// The pan thermocouple is the contact temperature: no pan or controller simulated.
    MeasuredPan,
    /// Power only: the scene's pan is simulated, heated by the measured power from switch-on.
    MeasuredPower,
}

/// Models built once per (scene, mode) and shared by every twin of it, across threads.
#[derive(Debug, Clone, Default)]
pub struct ModelCache(Arc<Mutex<HashMap<ModelKey, Arc<Model>>>>);

/// A scene name and whether the pan is measured.
type ModelKey = (String, bool);

impl ModelCache {
    pub fn get(&self, name: &str, scene: &Scene, mode: InputMode) -> Result<Arc<Model>, String> {
        let key = (name.to_string(), mode == InputMode::MeasuredPan);
        if let Some(m) = self.0.lock().expect("model cache lock").get(&key) {
            return Ok(m.clone());
        }
        // A scene with an error budget runs the cheapest measured way that meets it.
        let (scene, choice) = crate::twin::tier::choose(scene, mode == InputMode::MeasuredPan)
            .map_err(|e| format!("scene '{name}': {e}"))?;
        if let Some(choice) = choice {
            tracing::info!(
                scene = name,
                choice,
                "the twin runs the cheapest way that meets the budget"
            );
        }
        let scene = match mode {
            InputMode::MeasuredPan => scene.with_measured_pan(scene.product.initial_temperature_c),
            InputMode::MeasuredPower => scene,
        };
        let model = Arc::new(Model::new(scene).map_err(|e| format!("scene '{name}': {e}"))?);
        Ok(self
            .0
            .lock()
            .expect("model cache lock")
            .entry(key)
            .or_insert(model)
            .clone())
    }
}

/// What the drivers of one service (or one offline replay) share.
#[derive(Debug, Clone)]
pub struct DriverContext {
    /// Product scenes by name; a `placed` event names one, or gets `default_scene`.
    pub scenes: Arc<BTreeMap<String, Scene>>,
    pub default_scene: String,
    pub input: InputChoice,
    /// The grid of twin steps in the hob's time (s).
    pub step_s: f64,
    pub models: ModelCache,
    /// Doneness forecasts every this many seconds of the hob's time; `None`: each scene's
    /// `doneness.forecast_interval_s`; 0: none.
    pub forecast_interval_s: Option<f64>,
    /// Threads that make the forecasts in the background (the live service's); without them a
    /// forecast is made by the step that publishes it.
    pub forecasts: Option<ForecastPool>,
    /// Whether a step waits for a forecast the threads have not made by its time (with threads).
    pub late_forecasts: LateForecasts,
}

impl DriverContext {
    /// An offline context of `scenes`: the input chosen from what the hob publishes, 1 s steps, no
    /// doneness forecasts, no forecast threads (an estimator's or a test's replay).
    pub fn offline(scenes: BTreeMap<String, Scene>, default_scene: &str) -> DriverContext {
        DriverContext {
            scenes: Arc::new(scenes),
            default_scene: default_scene.to_string(),
            input: InputChoice::Auto,
            step_s: 1.0,
            models: ModelCache::default(),
            forecast_interval_s: Some(0.0),
            forecasts: None,
            late_forecasts: LateForecasts::Wait,
        }
    }
}

/// One step of a twin: its outputs and the source time of the driving sample it used.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverStep {
    pub outputs: Outputs,
    /// The hob's clock of the sample held over the step (s).
    pub source_time_s: f64,
    /// Doneness after the step (for a placed product).
    pub doneness: Option<DonenessReport>,
    /// The estimated product after the step, where the scene asks for estimation.
    pub estimate: Option<EstimatedProduct>,
}

/// One hob's twin and the state of its input stream.
pub struct HobDriver {
    /// The scene of the current (or next) product.
    pub scene: String,
    twin: Option<Twin>,
    mode: InputMode,
    /// Latest accepted (value, source time s): °C and W.
    pan: Option<(f64, f64)>,
    power: Option<(f64, f64)>,
    /// Source time the twin has reached (s).
    reached_s: f64,
    /// Why the twin cannot go on, until the next `placed` or `reset`.
    pub failed: Option<String>,
    /// The last twin step failed (the twin kept its state; tried again with the next sample).
    pub step_error: Option<String>,
    /// The cook is over: the product came off (and its rest, if it was followed, is over).
    pub removed: bool,
    /// Doneness of the product being cooked or resting, and the latest forecast.
    doneness: Option<DonenessTracker>,
    forecast: Option<Forecast>,
    /// The path of the latest forecast made anew, where its engine keeps one (`doneness::path`).
    path: Option<Arc<ForecastPath>>,
    /// A forecast asked for and not yet published.
    pending: Option<Asked>,
    /// Source time at which the next forecast is due (s).
    forecast_due_s: f64,
    /// The context's forecast interval (s), if it overrides the scene's.
    forecast_interval_s: Option<f64>,
    /// The context's forecast threads.
    forecasts: Option<ForecastPool>,
    late_policy: LateForecasts,
    /// Forecasts not made by the step they were due at (published by a later one).
    pub late_forecasts: u64,
    /// The column engine of this cook, where the scene asks for it.
    column: ColumnEngine,
    /// The estimator of this cook, where the scene asks for it, and its latest estimate.
    estimation: EstimationTrack,
    estimate: Option<EstimatedProduct>,
    pub rejected: u64,
    pub last_rejection: Option<String>,
}

/// A forecast asked for at one step, to be published at a later one.
struct Asked {
    /// The source time it was asked at, and the first at which it is published (s).
    at_s: f64,
    published_from_s: f64,
    forecast: Arc<PendingForecast>,
    /// It was not made by the step it was due at.
    late: bool,
}

/// A sample this much short of a full step still completes it (s): float noise of source times.
const STEP_TOLERANCE_S: f64 = 1e-9;

impl HobDriver {
    pub fn new(default_scene: &str) -> HobDriver {
        HobDriver {
            scene: default_scene.to_string(),
            twin: None,
            mode: InputMode::MeasuredPan,
            pan: None,
            power: None,
            reached_s: 0.0,
            failed: None,
            step_error: None,
            removed: false,
            doneness: None,
            forecast: None,
            path: None,
            pending: None,
            forecast_due_s: f64::NEG_INFINITY,
            forecast_interval_s: None,
            forecasts: None,
            late_policy: LateForecasts::Wait,
            late_forecasts: 0,
            column: ColumnEngine::Unbuilt,
            estimation: EstimationTrack::default(),
            estimate: None,
            rejected: 0,
            last_rejection: None,
        }
    }

    pub fn twin(&self) -> Option<&Twin> {
        self.twin.as_ref()
    }

    pub fn mode(&self) -> InputMode {
        self.mode
    }

    /// The latest estimate of the product, where the scene asks for estimation.
    pub fn estimate(&self) -> Option<&EstimatedProduct> {
        self.estimate.as_ref()
    }

    /// Where the estimation of this cook stands (`None`: the scene does not ask for it).
    pub fn estimation_status(&self) -> Option<String> {
        self.estimation.status()
    }

    /// Why the twin is not running, if it is not.
    pub fn error(&self) -> Option<&str> {
        self.failed.as_deref().or(self.step_error.as_deref())
    }

    /// The product is on the pan.
    pub fn placed(&self) -> bool {
        self.twin.as_ref().is_some_and(|t| t.state().placed_at_s.is_some())
    }

    fn reject(&mut self, reason: String) {
        tracing::warn!(%reason, "input refused by the twin");
        self.rejected += 1;
        self.last_rejection = Some(reason);
    }

    /// Applies `inputs` in order, stepping the twin over every grid point they complete; returns
    /// the steps taken.
    pub fn apply(&mut self, inputs: Vec<HobInput>, ctx: &DriverContext) -> Vec<DriverStep> {
        let mut steps = Vec::new();
        for input in inputs {
            self.apply_one(input, ctx, &mut steps);
        }
        steps
    }

    /// [`HobDriver::apply`] until `deadline`: after each input, the next is applied only if an
    /// input as costly as the costliest so far would still end before it (the first always is).
    /// The inputs not reached are returned in order, to be applied next time, with the costliest
    /// input's wall time (s). A hob whose clock races ahead of the wall (a flood of samples
    /// spanning hours) then lags, and says so, instead of stalling the twins beside it.
    pub fn apply_until(
        &mut self,
        inputs: Vec<HobInput>,
        ctx: &DriverContext,
        deadline: std::time::Instant,
    ) -> (Vec<DriverStep>, Vec<HobInput>, f64) {
        let mut steps = Vec::new();
        let mut costliest = std::time::Duration::ZERO;
        let mut inputs = inputs.into_iter();
        for input in inputs.by_ref() {
            let began = std::time::Instant::now();
            self.apply_one(input, ctx, &mut steps);
            let now = std::time::Instant::now();
            costliest = costliest.max(now - began);
            if now + costliest >= deadline {
                break;
            }
        }
        (steps, inputs.collect(), costliest.as_secs_f64())
    }

    fn apply_one(&mut self, input: HobInput, ctx: &DriverContext, steps: &mut Vec<DriverStep>) {
        self.forecast_interval_s = ctx.forecast_interval_s;
        if self.forecasts.is_none() {
            self.forecasts = ctx.forecasts.clone();
        }
        self.late_policy = ctx.late_forecasts;
        match input {
            HobInput::Pan {
                temperature_c,
                source_time_s,
            } => {
                if ctx.input == InputChoice::Power {
                    return;
                }
                self.estimation.pan(temperature_c, source_time_s);
                if self.mode == InputMode::MeasuredPan && self.twin.is_some() {
                    self.drive(source_time_s, temperature_c, ctx, steps);
                } else {
                    self.pan = Some((temperature_c, source_time_s));
                }
            }
            HobInput::Power { power_w, source_time_s } => {
                if ctx.input == InputChoice::Pan {
                    return;
                }
                self.estimation.power(power_w, source_time_s);
                let power_driven = match ctx.input {
                    InputChoice::Auto => self.pan.is_none(),
                    _ => true,
                };
                if self.twin.is_none() && power_driven && self.failed.is_none() {
                    // A hob that publishes power but no pan temperature: its pan is
                    // simulated from switch-on.
                    self.start_power_twin(source_time_s, ctx);
                }
                if self.mode == InputMode::MeasuredPower && self.twin.is_some() {
                    self.drive(source_time_s, power_w, ctx, steps);
                } else {
                    self.power = Some((power_w, source_time_s));
                }
            }
            HobInput::Probe {
                temperature_c, depth_m, ..
            } => self.estimation.probe(temperature_c, depth_m),
            HobInput::Top { temperature_c, .. } => self.estimation.top_surface(temperature_c),
            HobInput::Event(event) => self.event(event, ctx, steps),
        }
    }

    fn start_power_twin(&mut self, at_s: f64, ctx: &DriverContext) {
        let name = ctx.default_scene.clone();
        let Some(scene) = ctx.scenes.get(&name) else {
            self.failed = Some(format!("the default scene '{name}' is not loaded"));
            return;
        };
        match ctx.models.get(&name, scene, InputMode::MeasuredPower) {
            Ok(model) => {
                self.twin = Some(Twin::from_model(model));
                self.mode = InputMode::MeasuredPower;
                self.scene = name;
                self.restart_at(at_s);
            }
            Err(e) => self.failed = Some(e),
        }
    }

    fn restart_at(&mut self, at_s: f64) {
        self.reached_s = at_s;
    }

    /// The held value of the driving stream.
    fn held(&self) -> Option<(f64, f64)> {
        match self.mode {
            InputMode::MeasuredPan => self.pan,
            InputMode::MeasuredPower => self.power,
        }
    }

    fn set_held(&mut self, value: (f64, f64)) {
        match self.mode {
            InputMode::MeasuredPan => self.pan = Some(value),
            InputMode::MeasuredPower => self.power = Some(value),
        }
    }

    /// A driving sample (`value` at source time `at_s`): held from now on, and the twin steps to
    /// `at_s` with it once `at_s` is at least one step after the twin's time.
    fn drive(&mut self, at_s: f64, value: f64, ctx: &DriverContext, steps: &mut Vec<DriverStep>) {
        if at_s - self.reached_s > MAX_INPUT_GAP_S {
            self.reject(format!(
                "source_time_s {at_s} s is {:.0} s after the twin's time {} s (more than {MAX_INPUT_GAP_S} s): \
                 send a reset event to start over",
                at_s - self.reached_s,
                self.reached_s
            ));
            return;
        }
        self.set_held((value, at_s));
        if self.failed.is_none() && at_s - self.reached_s >= ctx.step_s - STEP_TOLERANCE_S {
            self.step_to(at_s, steps);
        }
    }

    /// One twin step from `reached_s` to `to_s` with the held value; false if it failed (the twin
    /// keeps its state and the step is tried again with the next sample).
    fn step_to(&mut self, to_s: f64, steps: &mut Vec<DriverStep>) -> bool {
        let Some((value, source_time_s)) = self.held() else {
            return false;
        };
        let inputs = match self.mode {
            // The hob's power does not drive a measured pan, but the twin reports it with its
            // energy (the hob's energy per cook).
            InputMode::MeasuredPan => Inputs {
                pan_temperature_k: Some(value + ZERO_CELSIUS_K),
                power_w: self.power.map(|(power_w, _)| power_w),
                ..Inputs::default()
            },
            InputMode::MeasuredPower => Inputs {
                power_w: Some(value),
                ..Inputs::default()
            },
        };
        let Some(twin) = self.twin.as_mut() else {
            return false;
        };
        match twin.step(to_s - self.reached_s, &inputs) {
            Ok(outputs) => {
                self.reached_s = to_s;
                self.step_error = None;
                let doneness = self.follow_doneness(&inputs, to_s);
                self.estimate = match (&doneness, self.twin.as_ref()) {
                    (Some(d), Some(twin)) => self.estimation.estimate(twin, d.now.cold_spot_c),
                    _ => None,
                };
                steps.push(DriverStep {
                    outputs,
                    source_time_s,
                    doneness,
                    estimate: self.estimate.clone(),
                });
                true
            }
            Err(e) => {
                tracing::error!("twin step failed: {e}");
                self.step_error = Some(format!("twin step failed: {e}"));
                false
            }
        }
    }

    /// Doneness after a step: the tracker follows the twin, a forecast is asked for every
    /// `forecast_interval_s` of the hob's time and published `forecast_lag_s` later, and a rest
    /// that is over lets the product go.
    fn follow_doneness(&mut self, inputs: &Inputs, at_s: f64) -> Option<DonenessReport> {
        let twin = self.twin.as_ref()?;
        let tracker = self.doneness.as_mut()?;
        let now = tracker.update(twin)?;
        let config = tracker.config().clone();
        let interval = self.forecast_interval_s.unwrap_or(config.forecast_interval_s);
        let publish = |made: Result<Made, String>,
                       asked_at_s: f64,
                       due_s: &mut f64,
                       forecast: &mut Option<Forecast>,
                       path: &mut Option<Arc<ForecastPath>>,
                       column: &mut ColumnEngine| {
            match made {
                Ok((mut f, made_path)) => {
                    // A costly forecast defers the next one: its share of a core stays bounded.
                    let work = f.newton_iterations as f64 / config.forecast_newton_per_interval as f64;
                    *due_s = asked_at_s + interval * work.max(1.0);
                    column.note(&mut f);
                    *forecast = Some(f);
                    *path = made_path;
                }
                Err(e) => tracing::warn!("doneness forecast failed: {e}"),
            }
        };
        if let Some(asked) = &mut self.pending {
            if at_s >= asked.published_from_s - STEP_TOLERANCE_S {
                // Without forecast threads no one else would make it.
                let wait = self.late_policy == LateForecasts::Wait || self.forecasts.is_none();
                let made = if wait {
                    Some(asked.forecast.take())
                } else {
                    asked.forecast.try_take()
                };
                match made {
                    Some(made) => {
                        publish(
                            made,
                            asked.at_s,
                            &mut self.forecast_due_s,
                            &mut self.forecast,
                            &mut self.path,
                            &mut self.column,
                        );
                        self.pending = None;
                    }
                    // Counted once, at the step it missed.
                    None if !asked.late => {
                        asked.late = true;
                        self.late_forecasts += 1;
                    }
                    None => {}
                }
            }
        }
        let due = interval > 0.0 && self.pending.is_none() && at_s >= self.forecast_due_s - STEP_TOLERANCE_S;
        // On its path the last forecast is published again, now, instead of made anew
        // (`doneness::path`); the same at the same step live and offline.
        let confirmed = match (&self.path, &self.forecast) {
            (Some(path), Some(published)) if due => crate::doneness::confirm(path, published, twin, tracker, inputs)
                .unwrap_or_else(|e| {
                    tracing::warn!("confirming the doneness forecast on its path failed, one is made anew: {e}");
                    None
                }),
            _ => None,
        };
        if let Some(again) = confirmed {
            publish(
                Ok((again, self.path.clone())),
                at_s,
                &mut self.forecast_due_s,
                &mut self.forecast,
                &mut self.path,
                &mut self.column,
            );
        } else if due {
            self.forecast_due_s = at_s + interval;
            let by = match config.forecast_engine {
                ForecastEngine::Fork if config.forecast_path_tolerance_k > 0.0 => ForecastBy::ForkAlongPath,
                ForecastEngine::Fork => ForecastBy::Fork,
                ForecastEngine::Column => self.column.next(twin, config.forecast_check_every),
            };
            let pending = PendingForecast::ask_by(twin, tracker, inputs, by);
            if config.forecast_lag_s > 0.0 {
                if let Some(pool) = &self.forecasts {
                    pool.submit(pending.clone());
                }
                self.pending = Some(Asked {
                    at_s,
                    published_from_s: at_s + config.forecast_lag_s,
                    forecast: pending,
                    late: false,
                });
            } else {
                publish(
                    pending.take(),
                    at_s,
                    &mut self.forecast_due_s,
                    &mut self.forecast,
                    &mut self.path,
                    &mut self.column,
                );
            }
        }
        let mut state = DonenessState::of(&now, self.forecast.as_ref());
        let rest_over = twin
            .state()
            .removed_at_s
            .is_some_and(|r| twin.state().clock_s - r >= config.rest_s - STEP_TOLERANCE_S);
        if rest_over {
            // The rest is over: no product on the hob any more.
            state = DonenessState::Idle;
            self.end_cook(true);
        }
        Some(DonenessReport {
            now,
            state,
            forecast: self.forecast,
        })
    }

    /// Forgets the twin and the held inputs; `removed`: the cook is over.
    fn end_cook(&mut self, removed: bool) {
        self.twin = None;
        self.failed = None;
        self.step_error = None;
        self.pan = None;
        self.power = None;
        self.doneness = None;
        self.forecast = None;
        self.path = None;
        self.pending = None;
        self.forecast_due_s = f64::NEG_INFINITY;
        self.column = ColumnEngine::Unbuilt;
        self.estimation = EstimationTrack::default();
        self.estimate = None;
        self.removed = removed;
    }

    /// The twin steps to an event's time with the held value (if it is not there yet).
    fn catch_up(&mut self, at_s: f64, steps: &mut Vec<DriverStep>) -> bool {
        at_s - self.reached_s <= STEP_TOLERANCE_S || self.step_to(at_s, steps)
    }

    fn event(&mut self, event: Event, ctx: &DriverContext, steps: &mut Vec<DriverStep>) {
        match event.event {
            EventKind::Placed => {
                let name = event.scene.clone().unwrap_or_else(|| ctx.default_scene.clone());
                if name.contains(['/', '\\']) || name.starts_with('.') {
                    self.reject(format!(
                        "event placed: scene '{name}' looks like a path; a placed event names a scene of the service's \
                         scene directory (known: {})",
                        ctx.scenes.keys().cloned().collect::<Vec<_>>().join(", ")
                    ));
                    return;
                }
                let Some(scene) = ctx.scenes.get(&name) else {
                    self.reject(format!(
                        "event placed: unknown scene '{name}' (known: {})",
                        ctx.scenes.keys().cloned().collect::<Vec<_>>().join(", ")
                    ));
                    return;
                };
                let at_s = event.source_time_s;
                // Power only, and the pan already simulated since switch-on: place on it.
                let on_power_twin = self.mode == InputMode::MeasuredPower
                    && self.scene == name
                    && self.twin.is_some()
                    && !self.placed()
                    && self.failed.is_none();
                if on_power_twin {
                    // Up to the placement with the power held since the last step.
                    if at_s - self.reached_s > STEP_TOLERANCE_S && !self.step_to(at_s, steps) {
                        return;
                    }
                } else {
                    let mode = match ctx.input {
                        InputChoice::Pan => InputMode::MeasuredPan,
                        InputChoice::Power => InputMode::MeasuredPower,
                        InputChoice::Auto if self.pan.is_some() || self.power.is_none() => InputMode::MeasuredPan,
                        InputChoice::Auto => InputMode::MeasuredPower,
                    };
                    match ctx.models.get(&name, scene, mode) {
                        Ok(model) => {
                            self.twin = Some(Twin::from_model(model));
                            self.mode = mode;
                        }
                        Err(e) => {
                            self.failed = Some(e);
                            return;
                        }
                    }
                }
                let twin = self.twin.as_mut().expect("set above");
                match twin.place_product() {
                    Ok(()) => {
                        let mut tracker = DonenessTracker::new(&scene.doneness, twin);
                        tracker.update(twin);
                        self.doneness = Some(tracker);
                        self.estimation.place(scene);
                        self.forecast = None;
                        self.path = None;
                        self.pending = None;
                        self.forecast_due_s = f64::NEG_INFINITY;
                        self.scene = name;
                        self.failed = None;
                        self.removed = false;
                        self.restart_at(at_s);
                    }
                    Err(e) => self.failed = Some(e.to_string()),
                }
            }
            // Off the pan: the product rests (convection only) while its carry-over is followed,
            // `rest_s` of the hob's time; the driver then lets it go.
            EventKind::Removed if self.placed() && self.failed.is_none() => {
                if !self.catch_up(event.source_time_s, steps) {
                    self.end_cook(true);
                    return;
                }
                let twin = self.twin.as_mut().expect("placed");
                let resting = twin.resting();
                let rest_s = self.doneness.as_ref().map_or(0.0, |d| d.config().rest_s);
                if resting || rest_s <= 0.0 || twin.remove_product().is_err() {
                    self.end_cook(true);
                } else {
                    self.estimation.remove();
                    // The forecast now is the rest's.
                    self.pending = None;
                    self.forecast_due_s = f64::NEG_INFINITY;
                    self.column.distrust();
                }
            }
            // Both start over as a new driver (the live service drops the hob's driver once the
            // cook is over); a reset also restarted the source clocks in the inbox.
            EventKind::Removed | EventKind::Reset => self.end_cook(event.event == EventKind::Removed),
            EventKind::Flipped => {
                if !self.placed() || self.failed.is_some() {
                    self.reject("event flipped: no product on the pan".into());
                    return;
                }
                if !self.catch_up(event.source_time_s, steps) {
                    return;
                }
                let twin = self.twin.as_mut().expect("placed");
                match twin.flip_product() {
                    // A new forecast for the other side down (the one asked for before the turn
                    // is not published).
                    Ok(()) => {
                        self.pending = None;
                        self.forecast_due_s = f64::NEG_INFINITY;
                        self.column.distrust();
                        self.estimation.flip();
                    }
                    Err(e) => self.reject(format!("event flipped: {e}")),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
