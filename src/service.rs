//! The live twin: a twin per hob, driven by the hob's measured pan temperature over Zenoh,
//! advanced in fixed steps aligned to a monotonic clock, publishing its predictions.
//!
//! [`run`] takes an open session and a shutdown future, so that a binary, a test or the demo can
//! drive it. Input samples are parsed and validated on their own tasks and held in an inbox; every
//! step takes the latest good value of each hob (sample-and-hold), solves all twins off the async
//! executor, and publishes. A step that ends after the next is due is an overrun: counted,
//! reported on the status topic, and the skipped time is taken by the next step, so the twin never
//! drifts from the wall clock.
//!
//! Topics (with `prefix` in front, JSON payloads of [`crate::payload`]): inputs
//! `hob/{id}/pan/temperature`, `hob/{id}/power`, `hob/{id}/setpoint`, `hob/{id}/event`; outputs
//! `twin/{id}/core_temperature`, `twin/{id}/moisture`, `twin/{id}/shrinkage`, `twin/{id}/weight_loss`,
//! `twin/{id}/status`; the queryable `twin/{id}/state` (a full snapshot) and the liveliness token
//! `twin/{id}/alive`.

use std::collections::{BTreeMap, HashMap};
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::Query;
use zenoh::Session;

use crate::material::ZERO_CELSIUS_K;
use crate::payload::{
    CoreTemperature, Event, EventKind, Moisture, PanTemperature, Power, Setpoint, Shrinkage, SourceClock, WeightLoss,
};
use crate::scene::{PanConfig, Scene};
use crate::twin::{Inputs, Model, NodeSample, Outputs, Twin};

/// How the service runs.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Put in front of every key expression (e.g. `"lab1/"`); empty by default.
    pub prefix: String,
    /// Which hob ids this process serves: a key-expression chunk such as `*` or `a*`.
    pub hobs: String,
    /// Product scenes by name; a `placed` event names one, or gets `default_scene`.
    pub scenes: BTreeMap<String, Scene>,
    pub default_scene: String,
    /// Simulated seconds per model step (s).
    pub step_s: f64,
    /// Simulated seconds per wall-clock second (1 = real time).
    pub speed: f64,
    /// A hob's pan temperature older than this (simulated s) is reported stale.
    pub stale_after_s: f64,
    /// A hob with no input for this long (wall s) is dropped.
    pub idle_timeout_s: f64,
    /// What drives the twins: chosen per hob from what arrives, or fixed.
    pub input: InputChoice,
}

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

impl ServeConfig {
    fn key(&self, rest: &str) -> String {
        format!("{}{rest}", self.prefix)
    }
}

/// What a run did, returned at shutdown.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServeReport {
    pub steps: u64,
    pub overruns: u64,
    pub hobs_served: usize,
    pub rejected_inputs: u64,
    /// Wall time of each step: taking the inputs, solving every twin, publishing (s).
    pub step_wall_s: Vec<f64>,
}

/// `twin/{id}/status`.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Status {
    /// Wall-clock time since the service started, in simulated seconds.
    pub service_time_s: f64,
    /// `waiting` (no product yet), `running`, `stale` (no recent pan temperature), `failed`.
    pub health: String,
    /// Time since the product was placed (s); absent before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    pub stale_inputs: Vec<String>,
    pub rejected_inputs: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_rejection: Option<String>,
    pub overruns: u64,
    /// Simulated seconds the last step advanced per wall second it took to solve: the headroom
    /// over real time (null before the first step).
    pub real_time_factor: f64,
    pub scene: String,
    /// The serving process's Zenoh session id: one per twin, so a fleet can tell who serves a hob.
    pub service: String,
}

/// The latest good inputs of one hob, filled by the input tasks.
#[derive(Debug, Default)]
struct HobInbox {
    /// (°C, source time s)
    pan: Option<(f64, f64)>,
    power: Option<(f64, f64)>,
    target_c: Option<f64>,
    events: Vec<Event>,
    rejections: Vec<String>,
    pan_clock: SourceClock,
    power_clock: SourceClock,
    last_input: Option<Instant>,
}

type Inbox = Arc<Mutex<HashMap<String, HobInbox>>>;

/// One hob's twin.
struct HobTwin {
    scene: String,
    twin: Option<Twin>,
    /// What drives `twin`.
    mode: InputMode,
    /// Service time at which the pan temperature (power) was last refreshed (s).
    pan_seen_at_s: f64,
    power_seen_at_s: f64,
    /// (value, source time s)
    last_pan: Option<(f64, f64)>,
    last_power: Option<(f64, f64)>,
    rejected: u64,
    last_rejection: Option<String>,
    failed: Option<String>,
    /// A `removed` event arrived: dropped after this step.
    removed: bool,
    _alive: Option<LivelinessToken>,
    last_input: Instant,
}

/// What drives a hob's twin, chosen from what the hob publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InputMode {
    /// The pan thermocouple is the contact temperature: no pan or controller simulated.
    MeasuredPan,
    /// Power only: the scene's pan is simulated, heated by the measured power from switch-on.
    MeasuredPower,
}

/// The model of `scene` for `mode`, built once per (scene, mode) off the async executor.
async fn model_for(
    models: &mut HashMap<String, Arc<Model>>,
    name: &str,
    scene: &Scene,
    mode: InputMode,
) -> Result<Arc<Model>, String> {
    let key = format!("{name}/{mode:?}");
    if let Some(m) = models.get(&key) {
        return Ok(m.clone());
    }
    let scene = match mode {
        InputMode::MeasuredPan => measured_pan_scene(scene, scene.product.initial_temperature_c),
        InputMode::MeasuredPower => scene.clone(),
    };
    let model = tokio::task::spawn_blocking(move || Model::new(scene).map(Arc::new))
        .await
        .map_err(|e| format!("model build: {e}"))?
        .map_err(|e| format!("scene '{name}': {e}"))?;
    models.insert(key, model.clone());
    Ok(model)
}

/// The hob id in `{prefix}hob/{id}/…`.
fn hob_id<'a>(prefix: &str, key: &'a str) -> Option<&'a str> {
    key.strip_prefix(prefix)?.strip_prefix("hob/")?.split('/').next()
}

/// The twin's scene for a measured pan: the pan thermocouple drives the contact (Eq. 24), so no
/// pan and no controller are simulated.
pub fn measured_pan_scene(scene: &Scene, pan_c: f64) -> Scene {
    let mut s = scene.clone();
    s.pan = PanConfig::Prescribed { temperature_c: pan_c };
    s.hob = None;
    s
}

/// Subscribes to one input topic of the served hobs and files what arrives. The callback runs on
/// zenoh's threads and only parses and files under a short lock: it never blocks zenoh (a full
/// FIFO handler would stall every publisher of the session) and never calls zenoh.
async fn declare_input(
    session: &Session,
    key: String,
    prefix: String,
    inbox: Inbox,
    file: fn(&mut HobInbox, &[u8]) -> Result<(), String>,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let Some(id) = hob_id(&prefix, key) else { return };
            let bytes = sample.payload().to_bytes();
            let mut inbox = inbox.lock().expect("inbox lock");
            let hob = inbox.entry(id.to_string()).or_default();
            hob.last_input = Some(Instant::now());
            if let Err(reason) = file(hob, &bytes) {
                tracing::warn!(hob = id, key, %reason, "input rejected");
                hob.rejections.push(format!("{key}: {reason}"));
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))
}

fn file_pan(hob: &mut HobInbox, bytes: &[u8]) -> Result<(), String> {
    let p = PanTemperature::parse(bytes).map_err(|e| e.to_string())?;
    hob.pan_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
    hob.pan = Some((p.temperature_c, p.source_time_s));
    Ok(())
}

fn file_power(hob: &mut HobInbox, bytes: &[u8]) -> Result<(), String> {
    let p = Power::parse(bytes).map_err(|e| e.to_string())?;
    hob.power_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
    hob.power = Some((p.power_w, p.source_time_s));
    Ok(())
}

fn file_setpoint(hob: &mut HobInbox, bytes: &[u8]) -> Result<(), String> {
    let (target, _) = Setpoint::parse_target_c(bytes).map_err(|e| e.to_string())?;
    hob.target_c = Some(target);
    Ok(())
}

fn file_event(hob: &mut HobInbox, bytes: &[u8]) -> Result<(), String> {
    let e = Event::parse(bytes).map_err(|e| e.to_string())?;
    hob.events.push(e);
    Ok(())
}

/// A full snapshot for `twin/{id}/state`.
#[derive(Debug, Serialize)]
pub struct StateSnapshot<'a> {
    pub hob: &'a str,
    pub scene: &'a str,
    pub status: &'a Status,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outputs: Option<OutputsJson>,
    pub fields: Vec<NodeSample>,
}

/// The twin's outputs with NaN (not modelled) as null.
#[derive(Debug, Serialize)]
pub struct OutputsJson(BTreeMap<&'static str, Option<f64>>);

impl From<&Outputs> for OutputsJson {
    fn from(o: &Outputs) -> Self {
        let v = |x: f64| x.is_finite().then_some(x);
        OutputsJson(BTreeMap::from([
            ("time_s", v(o.time_s)),
            ("pan_sensor_c", v(o.pan_sensor_c)),
            ("core_c", v(o.core_c)),
            ("z2mm_c", v(o.z2mm_c)),
            ("top_c", v(o.top_c)),
            ("weight_loss_pct", v(o.weight_loss_pct)),
            ("evap_loss_pct", v(o.evap_loss_pct)),
            ("drip_loss_pct", v(o.drip_loss_pct)),
            ("moisture_lower_pct", v(o.moisture_lower_pct)),
            ("moisture_center_pct", v(o.moisture_center_pct)),
            ("moisture_upper_pct", v(o.moisture_upper_pct)),
            ("shrinkage_pct", v(o.shrinkage_pct)),
            ("top_radius_m", v(o.top_radius_m)),
            ("mean_thickness_m", v(o.mean_thickness_m)),
        ]))
    }
}

/// Runs the service on `session` until `shutdown` completes; then publishes a final status per
/// hob and returns what it did. The session stays open (the caller closes it).
pub async fn run(
    session: &Session,
    config: ServeConfig,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<ServeReport> {
    anyhow::ensure!(
        config.step_s.is_finite() && config.step_s > 0.0,
        "step must be a positive number of seconds (got {})",
        config.step_s
    );
    anyhow::ensure!(
        config.speed.is_finite() && config.speed > 0.0,
        "speed must be positive (got {})",
        config.speed
    );
    anyhow::ensure!(
        config.scenes.contains_key(&config.default_scene),
        "the default scene '{}' is not among the loaded scenes",
        config.default_scene
    );
    let inbox: Inbox = Arc::default();
    let prefix = config.prefix.clone();
    let hobs = &config.hobs;
    let mut subscribers = Vec::new();
    for (topic, file) in [
        (
            "pan/temperature",
            file_pan as fn(&mut HobInbox, &[u8]) -> Result<(), String>,
        ),
        ("power", file_power),
        ("setpoint", file_setpoint),
        ("event", file_event),
    ] {
        let key = config.key(&format!("hob/{hobs}/{topic}"));
        subscribers.push(declare_input(session, key, prefix.clone(), inbox.clone(), file).await?);
    }
    // Queries are answered by the loop that owns the twins.
    let (query_tx, mut query_rx) = tokio::sync::mpsc::unbounded_channel::<Query>();
    let queryable_key = config.key(&format!("twin/{hobs}/state"));
    let queryable = session
        .declare_queryable(queryable_key.clone())
        .callback(move |query| {
            // Unbounded: never blocks zenoh's thread.
            let _ = query_tx.send(query);
        })
        .await
        .map_err(|e| anyhow::anyhow!("declaring {queryable_key}: {e}"))?;

    // Models are built once per scene and shared by every twin of it.
    let mut models: HashMap<String, Arc<Model>> = HashMap::new();
    let mut twins: BTreeMap<String, HobTwin> = BTreeMap::new();
    let mut report = ServeReport::default();
    let period = Duration::from_secs_f64(config.step_s / config.speed);
    let start = Instant::now();
    let mut ticker = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut done_ticks: u64 = 0;
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            Some(query) = query_rx.recv() => {
                answer_query(&config, session.zid().to_string(), &twins, query, service_time(start, &config), report.overruns).await;
            }
            _ = ticker.tick() => {
                // Ticks due since the last step: more than one means the last step overran.
                let due = ((start.elapsed().as_secs_f64() / period.as_secs_f64()).floor() as u64).max(done_ticks + 1);
                let ticks = due - done_ticks;
                if ticks > 1 {
                    report.overruns += ticks - 1;
                    tracing::warn!(missed = ticks - 1, "step overran; the next step takes the skipped time");
                }
                done_ticks = due;
                let dt = ticks as f64 * config.step_s;
                let now_s = service_time(start, &config);
                let began = Instant::now();
                take_inbox(&config, session, &inbox, &mut twins, &mut models, &mut report, now_s).await;
                step_all(&mut twins, dt).await;
                report.steps += 1;
                // Simulated time per wall time spent solving: the headroom over real time.
                let solve_s = began.elapsed().as_secs_f64();
                let factor = if solve_s > 0.0 { dt / solve_s } else { f64::INFINITY };
                publish_all(&config, session, &twins, now_s, report.overruns, factor).await;
                report.step_wall_s.push(began.elapsed().as_secs_f64());
                twins.retain(|_, h| !h.removed && h.last_input.elapsed().as_secs_f64() < config.idle_timeout_s);
                report.hobs_served = report.hobs_served.max(twins.len());
            }
        }
    }
    // Final status, then undeclare the inputs.
    publish_all(
        &config,
        session,
        &twins,
        service_time(start, &config),
        report.overruns,
        0.0,
    )
    .await;
    drop(queryable);
    drop(subscribers);
    report.rejected_inputs = twins.values().map(|h| h.rejected).sum();
    Ok(report)
}

fn service_time(start: Instant, config: &ServeConfig) -> f64 {
    start.elapsed().as_secs_f64() * config.speed
}

/// Moves what the input tasks filed into the twins: events first, then the latest values.
async fn take_inbox(
    config: &ServeConfig,
    session: &Session,
    inbox: &Inbox,
    twins: &mut BTreeMap<String, HobTwin>,
    models: &mut HashMap<String, Arc<Model>>,
    report: &mut ServeReport,
    now_s: f64,
) {
    let drained: Vec<(String, HobInbox)> = {
        let mut inbox = inbox.lock().expect("inbox lock");
        inbox
            .iter_mut()
            .map(|(id, h)| {
                (
                    id.clone(),
                    HobInbox {
                        pan: h.pan.take(),
                        power: h.power.take(),
                        target_c: h.target_c.take(),
                        events: std::mem::take(&mut h.events),
                        rejections: std::mem::take(&mut h.rejections),
                        last_input: h.last_input.take(),
                        ..HobInbox::default()
                    },
                )
            })
            .collect()
    };
    for (id, new) in drained {
        if new.last_input.is_none() {
            continue;
        }
        if !twins.contains_key(&id) {
            let alive = session
                .liveliness()
                .declare_token(config.key(&format!("twin/{id}/alive")))
                .await
                .map_err(|e| tracing::warn!(hob = id, "liveliness token: {e}"))
                .ok();
            twins.insert(
                id.clone(),
                HobTwin {
                    scene: config.default_scene.clone(),
                    twin: None,
                    mode: InputMode::MeasuredPan,
                    pan_seen_at_s: f64::NEG_INFINITY,
                    power_seen_at_s: f64::NEG_INFINITY,
                    last_pan: None,
                    last_power: None,
                    rejected: 0,
                    last_rejection: None,
                    failed: None,
                    removed: false,
                    _alive: alive,
                    last_input: Instant::now(),
                },
            );
        }
        let hob = twins.get_mut(&id).expect("inserted above");
        if let Some(t) = new.last_input {
            hob.last_input = t;
        }
        hob.rejected += new.rejections.len() as u64;
        report.rejected_inputs += new.rejections.len() as u64;
        if let Some(r) = new.rejections.last() {
            hob.last_rejection = Some(r.clone());
        }
        if let Some(p) = new.pan {
            hob.last_pan = Some(p);
            hob.pan_seen_at_s = now_s;
        }
        if let Some(p) = new.power {
            hob.last_power = Some(p);
            hob.power_seen_at_s = now_s;
            // A hob that publishes power but no pan temperature: simulate its pan from switch-on.
            let power_driven = match config.input {
                InputChoice::Auto => hob.last_pan.is_none(),
                InputChoice::Pan => false,
                InputChoice::Power => true,
            };
            if hob.twin.is_none() && power_driven {
                let name = config.default_scene.clone();
                let scene = &config.scenes[&name];
                match model_for(models, &name, scene, InputMode::MeasuredPower).await {
                    Ok(model) => {
                        hob.twin = Some(Twin::from_model(model));
                        hob.mode = InputMode::MeasuredPower;
                        hob.scene = name;
                    }
                    Err(e) => hob.failed = Some(e),
                }
            }
        }
        for event in new.events {
            match event.event {
                EventKind::Placed => {
                    let name = event.scene.clone().unwrap_or_else(|| config.default_scene.clone());
                    let Some(scene) = config.scenes.get(&name) else {
                        hob.rejected += 1;
                        report.rejected_inputs += 1;
                        hob.last_rejection = Some(format!(
                            "event placed: unknown scene '{name}' (known: {})",
                            config.scenes.keys().cloned().collect::<Vec<_>>().join(", ")
                        ));
                        continue;
                    };
                    // Power only, and the pan already simulated since switch-on: place on it.
                    let power_twin = hob.mode == InputMode::MeasuredPower
                        && (hob.last_pan.is_none() || config.input == InputChoice::Power)
                        && hob.scene == name
                        && hob.twin.as_ref().is_some_and(|t| t.state().placed_at_s.is_none());
                    let twin = if power_twin {
                        Ok(hob.twin.take().expect("checked above"))
                    } else {
                        let mode = match config.input {
                            InputChoice::Pan => InputMode::MeasuredPan,
                            InputChoice::Power => InputMode::MeasuredPower,
                            InputChoice::Auto if hob.last_pan.is_some() || hob.last_power.is_none() => {
                                InputMode::MeasuredPan
                            }
                            InputChoice::Auto => InputMode::MeasuredPower,
                        };
                        hob.mode = mode;
                        model_for(models, &name, scene, mode).await.map(Twin::from_model)
                    };
                    match twin {
                        Ok(mut twin) => match twin.place_product() {
                            Ok(()) => {
                                hob.twin = Some(twin);
                                hob.scene = name;
                                hob.failed = None;
                            }
                            Err(e) => hob.failed = Some(e.to_string()),
                        },
                        Err(e) => hob.failed = Some(e),
                    }
                }
                EventKind::Removed => {
                    // The cook is over: the hob's twin goes (its liveliness token with it) after
                    // this step's final status; a new input starts a new one.
                    hob.twin = None;
                    hob.failed = None;
                    hob.removed = true;
                }
                EventKind::Reset => {
                    hob.twin = None;
                    hob.failed = None;
                }
                EventKind::Flipped => {
                    // The model heats from one side only (the paper's cooks are single-sided).
                    hob.rejected += 1;
                    report.rejected_inputs += 1;
                    hob.last_rejection = Some("event flipped: not modelled (single-sided cooking)".into());
                }
            }
        }
    }
}

/// Steps every running twin by `dt` with its held pan temperature, off the async executor, on two
/// blocking threads.
async fn step_all(twins: &mut BTreeMap<String, HobTwin>, dt: f64) {
    let mut jobs: Vec<(String, Twin, Inputs)> = Vec::new();
    for (id, hob) in twins.iter_mut() {
        let inputs = match (hob.mode, hob.last_pan, hob.last_power) {
            (InputMode::MeasuredPan, Some((pan_c, _)), _) => Inputs {
                pan_temperature_k: Some(pan_c + ZERO_CELSIUS_K),
                ..Inputs::default()
            },
            (InputMode::MeasuredPower, _, Some((power_w, _))) => Inputs {
                power_w: Some(power_w),
                ..Inputs::default()
            },
            _ => continue,
        };
        if let Some(twin) = hob.twin.take() {
            jobs.push((id.clone(), twin, inputs));
        }
    }
    if jobs.is_empty() {
        return;
    }
    let half = jobs.len().div_ceil(2);
    let second: Vec<_> = jobs.split_off(half);
    let run = |batch: Vec<(String, Twin, Inputs)>| {
        tokio::task::spawn_blocking(move || {
            batch
                .into_iter()
                .map(|(id, mut twin, inputs)| {
                    let result = twin.step(dt, &inputs).map_err(|e| e.to_string());
                    (id, twin, result)
                })
                .collect::<Vec<_>>()
        })
    };
    let (a, b) = tokio::join!(run(jobs), run(second));
    for batch in [a, b] {
        let Ok(batch) = batch else { continue };
        for (id, twin, result) in batch {
            if let Some(hob) = twins.get_mut(&id) {
                // A failed step keeps the twin (never a dead twin): it is reported as failed
                // and tried again at the next step with the inputs then.
                match result {
                    Ok(_) => hob.failed = None,
                    Err(e) => {
                        tracing::error!(hob = id, "twin step failed: {e}");
                        hob.failed = Some(e);
                    }
                }
                hob.twin = Some(twin);
            }
        }
    }
}

fn status_of(hob: &HobTwin, service: &str, now_s: f64, stale_after_s: f64, overruns: u64, factor: f64) -> Status {
    let (seen, input) = match hob.mode {
        InputMode::MeasuredPan => (hob.pan_seen_at_s, "pan/temperature"),
        InputMode::MeasuredPower => (hob.power_seen_at_s, "power"),
    };
    let stale = now_s - seen > stale_after_s;
    let placed = hob.twin.as_ref().is_some_and(|t| t.state().placed_at_s.is_some());
    let health = match (&hob.failed, &hob.twin, stale) {
        (Some(_), _, _) => "failed",
        (None, None, _) => "waiting",
        (None, Some(_), _) if !placed => "waiting",
        (None, Some(_), true) => "stale",
        (None, Some(_), false) => "running",
    };
    Status {
        service_time_s: now_s,
        health: health.into(),
        time_s: hob.twin.as_ref().map(|t| t.outputs().time_s),
        stale_inputs: if stale { vec![input.into()] } else { Vec::new() },
        rejected_inputs: hob.rejected,
        last_rejection: hob.failed.clone().or_else(|| hob.last_rejection.clone()),
        overruns,
        real_time_factor: factor,
        scene: hob.scene.clone(),
        service: service.to_string(),
    }
}

/// Publishes `value` as JSON on `key`.
pub async fn try_put_json(session: &Session, key: String, value: &impl Serialize) -> anyhow::Result<()> {
    let bytes = serde_json::to_vec(value)?;
    session
        .put(key.clone(), bytes)
        .await
        .map_err(|e| anyhow::anyhow!("publishing {key}: {e}"))
}

/// [`try_put_json`] for the service loop: a failed publication is logged, the loop goes on.
async fn put_json(session: &Session, key: String, value: &impl Serialize) {
    if let Err(e) = try_put_json(session, key, value).await {
        tracing::warn!("{e}");
    }
}

/// Runs [`run`] on its own task until the returned sender fires (or is dropped).
pub fn spawn(
    session: Session,
    config: ServeConfig,
) -> (
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<anyhow::Result<ServeReport>>,
) {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        run(&session, config, async {
            let _ = stop_rx.await;
        })
        .await
    });
    (stop_tx, task)
}

async fn publish_all(
    config: &ServeConfig,
    session: &Session,
    twins: &BTreeMap<String, HobTwin>,
    now_s: f64,
    overruns: u64,
    factor: f64,
) {
    let service = session.zid().to_string();
    for (id, hob) in twins {
        let status = status_of(hob, &service, now_s, config.stale_after_s, overruns, factor);
        put_json(session, config.key(&format!("twin/{id}/status")), &status).await;
        let Some(twin) = &hob.twin else { continue };
        let o = twin.outputs();
        if !o.placed {
            continue; // a power-driven pan preheating: nothing cooks yet
        }
        let source_time_s = match hob.mode {
            InputMode::MeasuredPan => hob.last_pan.map_or(f64::NAN, |p| p.1),
            InputMode::MeasuredPower => hob.last_power.map_or(f64::NAN, |p| p.1),
        };
        if !source_time_s.is_finite() {
            continue; // no input has driven it yet: no prediction to publish
        }
        put_json(
            session,
            config.key(&format!("twin/{id}/core_temperature")),
            &CoreTemperature {
                time_s: o.time_s,
                source_time_s,
                core_c: o.core_c,
                z2mm_c: o.z2mm_c,
                top_c: o.top_c,
            },
        )
        .await;
        if o.weight_loss_pct.is_finite() {
            put_json(
                session,
                config.key(&format!("twin/{id}/weight_loss")),
                &WeightLoss {
                    time_s: o.time_s,
                    weight_loss_pct: o.weight_loss_pct,
                    evap_loss_pct: o.evap_loss_pct,
                    drip_loss_pct: o.drip_loss_pct,
                },
            )
            .await;
            put_json(
                session,
                config.key(&format!("twin/{id}/moisture")),
                &Moisture {
                    time_s: o.time_s,
                    lower_pct: o.moisture_lower_pct,
                    center_pct: o.moisture_center_pct,
                    upper_pct: o.moisture_upper_pct,
                },
            )
            .await;
        }
        if o.shrinkage_pct.is_finite() {
            put_json(
                session,
                config.key(&format!("twin/{id}/shrinkage")),
                &Shrinkage {
                    time_s: o.time_s,
                    shrinkage_pct: o.shrinkage_pct,
                    top_radius_m: o.top_radius_m,
                    mean_thickness_m: o.mean_thickness_m,
                },
            )
            .await;
        }
    }
}

async fn answer_query(
    config: &ServeConfig,
    service: String,
    twins: &BTreeMap<String, HobTwin>,
    query: Query,
    now_s: f64,
    overruns: u64,
) {
    let key = query.key_expr().as_str().to_string();
    let asked = key
        .strip_prefix(&config.prefix)
        .and_then(|k| k.strip_prefix("twin/"))
        .and_then(|k| k.strip_suffix("/state"))
        .unwrap_or("")
        .to_string();
    for (id, hob) in twins {
        let reply_key = config.key(&format!("twin/{id}/state"));
        let matches = zenoh::key_expr::KeyExpr::try_from(reply_key.as_str())
            .map(|k| query.key_expr().intersects(&k))
            .unwrap_or(false);
        if !matches && asked != *id {
            continue;
        }
        let status = status_of(hob, &service, now_s, config.stale_after_s, overruns, f64::NAN);
        let snapshot = StateSnapshot {
            hob: id,
            scene: &hob.scene,
            status: &status,
            outputs: hob.twin.as_ref().map(|t| OutputsJson::from(&t.outputs())),
            fields: hob.twin.as_ref().map_or(Vec::new(), |t| t.snapshot()),
        };
        match serde_json::to_vec(&snapshot) {
            Ok(bytes) => {
                if let Err(e) = query.reply(reply_key, bytes).await {
                    tracing::warn!(hob = id, "state reply failed: {e}");
                }
            }
            Err(e) => tracing::error!(hob = id, "state snapshot: {e}"),
        }
    }
}

/// The session configuration: the embedded default is a peer on loopback with multicast scouting
/// off (nothing else to install or start); `connect` makes it a client of a zenohd router unless
/// `mode` says otherwise (`peer`, `client`, `router`); `listen` adds endpoints to listen on; `file`
/// is a zenoh configuration file passed through.
pub fn session_config(
    connect: &[String],
    listen: &[String],
    file: Option<&std::path::Path>,
) -> anyhow::Result<zenoh::Config> {
    session_config_with_mode(None, connect, listen, file)
}

/// [`session_config`] with an explicit mode.
pub fn session_config_with_mode(
    mode: Option<&str>,
    connect: &[String],
    listen: &[String],
    file: Option<&std::path::Path>,
) -> anyhow::Result<zenoh::Config> {
    if let Some(m) = mode {
        anyhow::ensure!(
            ["peer", "client", "router"].contains(&m),
            "zenoh mode must be peer, client or router (got {m})"
        );
    }
    let mut config = match file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("zenoh configuration {}: {e}", path.display()))?,
        None => zenoh::Config::default(),
    };
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("zenoh configuration {key} = {value}: {e}"))
    };
    if file.is_none() {
        set(&mut config, "scouting/multicast/enabled", "false".into())?;
    }
    let mode = match (mode, file) {
        (Some(m), _) => Some(m),
        (None, None) if connect.is_empty() => Some("peer"),
        (None, None) => Some("client"),
        (None, Some(_)) => None,
    };
    if let Some(m) = mode {
        set(&mut config, "mode", format!("\"{m}\""))?;
    }
    if !connect.is_empty() {
        set(&mut config, "connect/endpoints", serde_json::to_string(connect)?)?;
    }
    if !listen.is_empty() {
        set(&mut config, "listen/endpoints", serde_json::to_string(listen)?)?;
    } else if file.is_none() && connect.is_empty() && mode != Some("client") {
        // A peer that listens only on loopback, on a port the OS picks.
        set(&mut config, "listen/endpoints", r#"["tcp/127.0.0.1:0"]"#.into())?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hob_ids_come_from_the_key() {
        assert_eq!(hob_id("", "hob/a1/pan/temperature"), Some("a1"));
        assert_eq!(hob_id("lab/", "lab/hob/7/event"), Some("7"));
        assert_eq!(hob_id("lab/", "hob/7/event"), None);
    }
}
