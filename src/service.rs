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

pub use crate::driver::{measured_pan_scene, InputChoice};
use crate::driver::{DriverContext, DriverStep, HobDriver, HobInbox, HobInput, InputMode, InputTopic, ModelCache};
use crate::payload::{CoreTemperature, Moisture, Shrinkage, WeightLoss};
use crate::scene::Scene;
use crate::twin::{NodeSample, Outputs};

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
    /// Doneness forecasts every this many seconds of a hob's time; `None`: the scene's
    /// `doneness.forecast_interval_s` (5 s); 0: none.
    pub forecast_interval_s: Option<f64>,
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
    /// `waiting` (no product yet), `running`, `stale` (no recent pan temperature), `degraded`
    /// (its last step failed even on shorter steps: the twin holds its last good state and tries
    /// again with the next sample, `last_rejection` says why; or its last shrinkage update failed
    /// and the product holds its last equilibrium shape), `failed` (it cannot go on until the
    /// next `placed` or `reset`).
    pub health: String,
    /// Time since the product was placed (s); absent before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    pub stale_inputs: Vec<String>,
    pub rejected_inputs: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_rejection: Option<String>,
    pub overruns: u64,
    /// Twin steps whose Newton iteration failed and were retried shorter, since the twin started.
    #[serde(default)]
    pub retried_steps: u64,
    /// Twin steps that failed even when retried shorter (each left the twin at its last good
    /// state), since the twin started.
    #[serde(default)]
    pub failed_steps: u64,
    /// Shrinkage updates that failed, after which the product kept its last equilibrium shape.
    #[serde(default)]
    pub mechanics_held: u64,
    /// Simulated seconds the last step advanced per wall second it took to solve: the headroom
    /// over real time (null before the first step).
    pub real_time_factor: f64,
    pub scene: String,
    /// The serving process's Zenoh session id: one per twin, so a fleet can tell who serves a hob.
    pub service: String,
}

type Inbox = Arc<Mutex<HashMap<String, HobInbox>>>;

/// One hob's twin, with what the service knows of its inputs' arrival.
struct HobTwin {
    driver: HobDriver,
    /// Service time at which a pan temperature (power) last arrived (s).
    pan_seen_at_s: f64,
    power_seen_at_s: f64,
    /// The newest step of this tick, to publish.
    fresh: Option<DriverStep>,
    _alive: Option<LivelinessToken>,
    last_input: Instant,
}

/// Subscribes to one input topic of the served hobs and files what arrives. The callback runs on
/// zenoh's threads and only parses and files under a short lock: it never blocks zenoh (a full
/// FIFO handler would stall every publisher of the session) and never calls zenoh.
async fn declare_input(
    session: &Session,
    key: String,
    prefix: String,
    inbox: Inbox,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
    session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let Some((id, topic)) = InputTopic::parse_key(&prefix, key) else {
                return;
            };
            let bytes = sample.payload().to_bytes();
            let mut inbox = inbox.lock().expect("inbox lock");
            inbox.entry(id.to_string()).or_default().file(topic, key, &bytes);
        })
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))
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
    for topic in InputTopic::ALL {
        let key = config.key(&format!("hob/{hobs}/{}", topic.suffix()));
        subscribers.push(declare_input(session, key, prefix.clone(), inbox.clone()).await?);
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
    let context = DriverContext {
        scenes: Arc::new(config.scenes.clone()),
        default_scene: config.default_scene.clone(),
        input: config.input,
        step_s: config.step_s,
        models: ModelCache::default(),
        forecast_interval_s: config.forecast_interval_s,
    };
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
                let arrived = take_inbox(&config, session, &inbox, &mut twins, &mut report, now_s).await;
                report.rejected_inputs += step_all(&mut twins, arrived, &context).await;
                report.steps += 1;
                // Simulated time per wall time spent solving: the headroom over real time.
                let solve_s = began.elapsed().as_secs_f64();
                let factor = if solve_s > 0.0 { dt / solve_s } else { f64::INFINITY };
                publish_all(&config, session, &mut twins, now_s, report.overruns, factor).await;
                report.step_wall_s.push(began.elapsed().as_secs_f64());
                twins.retain(|_, h| !h.driver.removed && h.last_input.elapsed().as_secs_f64() < config.idle_timeout_s);
                report.hobs_served = report.hobs_served.max(twins.len());
            }
        }
    }
    // Final status, then undeclare the inputs.
    publish_all(
        &config,
        session,
        &mut twins,
        service_time(start, &config),
        report.overruns,
        0.0,
    )
    .await;
    drop(queryable);
    drop(subscribers);
    Ok(report)
}

fn service_time(start: Instant, config: &ServeConfig) -> f64 {
    start.elapsed().as_secs_f64() * config.speed
}

/// Takes what the input callbacks filed: counts the rejections, notes when the driving streams
/// arrived, and returns each hob's inputs in arrival order.
async fn take_inbox(
    config: &ServeConfig,
    session: &Session,
    inbox: &Inbox,
    twins: &mut BTreeMap<String, HobTwin>,
    report: &mut ServeReport,
    now_s: f64,
) -> Vec<(String, Vec<HobInput>)> {
    let drained: Vec<(String, HobInbox)> = {
        let mut inbox = inbox.lock().expect("inbox lock");
        inbox.iter_mut().map(|(id, h)| (id.clone(), h.take())).collect()
    };
    let mut arrived = Vec::new();
    for (id, new) in drained {
        let Some(last_input) = new.last_input else { continue };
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
                    driver: HobDriver::new(&config.default_scene),
                    pan_seen_at_s: f64::NEG_INFINITY,
                    power_seen_at_s: f64::NEG_INFINITY,
                    fresh: None,
                    _alive: alive,
                    last_input,
                },
            );
        }
        let hob = twins.get_mut(&id).expect("inserted above");
        hob.last_input = last_input;
        hob.driver.rejected += new.rejections.len() as u64;
        report.rejected_inputs += new.rejections.len() as u64;
        if let Some(r) = new.rejections.last() {
            hob.driver.last_rejection = Some(r.clone());
        }
        if new.inputs.iter().any(|i| matches!(i, HobInput::Pan { .. })) {
            hob.pan_seen_at_s = now_s;
        }
        if new.inputs.iter().any(|i| matches!(i, HobInput::Power { .. })) {
            hob.power_seen_at_s = now_s;
        }
        arrived.push((id, new.inputs));
    }
    arrived
}

/// Applies each hob's new inputs to its driver, stepping its twin, off the async executor on two
/// blocking threads.
/// Returns how many inputs the drivers refused.
async fn step_all(
    twins: &mut BTreeMap<String, HobTwin>,
    arrived: Vec<(String, Vec<HobInput>)>,
    context: &DriverContext,
) -> u64 {
    let mut jobs: Vec<(String, HobDriver, Vec<HobInput>)> = Vec::new();
    for (id, inputs) in arrived {
        if inputs.is_empty() {
            continue;
        }
        if let Some(hob) = twins.get_mut(&id) {
            let placeholder = HobDriver::new(&hob.driver.scene);
            jobs.push((id, std::mem::replace(&mut hob.driver, placeholder), inputs));
        }
    }
    if jobs.is_empty() {
        return 0;
    }
    let half = jobs.len().div_ceil(2);
    let second: Vec<_> = jobs.split_off(half);
    let mut refused = 0;
    let run = |batch: Vec<(String, HobDriver, Vec<HobInput>)>| {
        let context = context.clone();
        tokio::task::spawn_blocking(move || {
            batch
                .into_iter()
                .map(|(id, mut driver, inputs)| {
                    let rejected = driver.rejected;
                    let fresh = driver.apply(inputs, &context).last().copied();
                    let newly_rejected = driver.rejected - rejected;
                    (id, driver, fresh, newly_rejected)
                })
                .collect::<Vec<_>>()
        })
    };
    let (a, b) = tokio::join!(run(jobs), run(second));
    for batch in [a, b] {
        let batch = match batch {
            Ok(batch) => batch,
            Err(e) => {
                tracing::error!("twin step task: {e}");
                continue;
            }
        };
        for (id, driver, fresh, newly_refused) in batch {
            refused += newly_refused;
            if let Some(hob) = twins.get_mut(&id) {
                hob.driver = driver;
                hob.fresh = fresh;
            }
        }
    }
    refused
}

fn status_of(hob: &HobTwin, service: &str, now_s: f64, stale_after_s: f64, overruns: u64, factor: f64) -> Status {
    let driver = &hob.driver;
    let (seen, input) = match driver.mode() {
        InputMode::MeasuredPan => (hob.pan_seen_at_s, "pan/temperature"),
        InputMode::MeasuredPower => (hob.power_seen_at_s, "power"),
    };
    let stale = now_s - seen > stale_after_s;
    let health = match (&driver.failed, &driver.step_error, driver.twin(), stale) {
        (Some(_), _, _, _) => "failed",
        (None, Some(_), Some(_), _) => "degraded",
        (None, None, Some(t), _) if t.state().shape_held => "degraded",
        (None, _, None, _) => "waiting",
        (None, _, Some(_), _) if !driver.placed() => "waiting",
        (None, _, Some(_), true) => "stale",
        (None, _, Some(_), false) => "running",
    };
    let stats = driver.twin().map(|t| t.state().stats).unwrap_or_default();
    Status {
        service_time_s: now_s,
        health: health.into(),
        time_s: driver.twin().map(|t| t.outputs().time_s),
        stale_inputs: if stale { vec![input.into()] } else { Vec::new() },
        rejected_inputs: driver.rejected,
        last_rejection: driver
            .error()
            .map(str::to_string)
            .or_else(|| driver.last_rejection.clone()),
        overruns,
        retried_steps: stats.retried_steps as u64,
        failed_steps: stats.failed_steps as u64,
        mechanics_held: stats.mechanics_held as u64,
        real_time_factor: factor,
        scene: driver.scene.clone(),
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
    twins: &mut BTreeMap<String, HobTwin>,
    now_s: f64,
    overruns: u64,
    factor: f64,
) {
    let service = session.zid().to_string();
    for (id, hob) in twins.iter_mut() {
        let status = status_of(hob, &service, now_s, config.stale_after_s, overruns, factor);
        put_json(session, config.key(&format!("twin/{id}/status")), &status).await;
        // Predictions only for a new step of a placed product (a power-driven pan preheating
        // cooks nothing yet).
        let Some(step) = hob.fresh.take() else { continue };
        if !step.outputs.placed {
            continue;
        }
        for (topic, bytes) in prediction_payloads(&step) {
            let key = config.key(&format!("twin/{id}/{topic}"));
            if let Err(e) = session.put(key.clone(), bytes).await {
                tracing::warn!("publishing {key}: {e}");
            }
        }
    }
}

/// The prediction topics (after `twin/{id}/`) and JSON payloads of one step: the live service and
/// the offline replay publish the same bytes.
pub fn prediction_payloads(step: &DriverStep) -> Vec<(&'static str, Vec<u8>)> {
    // Plain structs of numbers: serialisation cannot fail.
    fn json(value: &impl Serialize) -> Vec<u8> {
        serde_json::to_vec(value).unwrap_or_default()
    }
    let o = &step.outputs;
    let mut out = vec![(
        "core_temperature",
        json(&CoreTemperature {
            time_s: o.time_s,
            source_time_s: step.source_time_s,
            core_c: o.core_c,
            z2mm_c: o.z2mm_c,
            top_c: o.top_c,
        }),
    )];
    if let Some(report) = &step.doneness {
        out.push((
            "doneness",
            json(&crate::payload::Doneness::new(report, step.source_time_s)),
        ));
    }
    if o.weight_loss_pct.is_finite() {
        out.push((
            "weight_loss",
            json(&WeightLoss {
                time_s: o.time_s,
                weight_loss_pct: o.weight_loss_pct,
                evap_loss_pct: o.evap_loss_pct,
                drip_loss_pct: o.drip_loss_pct,
            }),
        ));
        out.push((
            "moisture",
            json(&Moisture {
                time_s: o.time_s,
                lower_pct: o.moisture_lower_pct,
                center_pct: o.moisture_center_pct,
                upper_pct: o.moisture_upper_pct,
            }),
        ));
    }
    if o.shrinkage_pct.is_finite() {
        out.push((
            "shrinkage",
            json(&Shrinkage {
                time_s: o.time_s,
                shrinkage_pct: o.shrinkage_pct,
                top_radius_m: o.top_radius_m,
                mean_thickness_m: o.mean_thickness_m,
            }),
        ));
    }
    out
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
        let twin = hob.driver.twin();
        let snapshot = StateSnapshot {
            hob: id,
            scene: &hob.driver.scene,
            status: &status,
            outputs: twin.map(|t| OutputsJson::from(&t.outputs())),
            fields: twin.map_or(Vec::new(), |t| t.snapshot()),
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
    fn default_session_is_a_loopback_peer() {
        let c = session_config(&[], &[], None).unwrap();
        let mode = c.get_json("mode").unwrap();
        assert_eq!(mode, "\"peer\"");
    }
}
