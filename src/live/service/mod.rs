//! The live twin: a twin per hob, driven by the hob's measured pan temperature over Zenoh,
//! advanced in fixed steps aligned to a monotonic clock, publishing its predictions.
//!
//! [`run`] takes an open session and a shutdown future, so that a binary, a test or the demo can
//! drive it. Input samples are parsed and validated on zenoh's threads and held in an inbox, and
//! each wakes the service's loop: a round takes what arrived, steps the twins whose step it
//! completes (spread over one blocking thread per core) and publishes their predictions at once;
//! once a step period the round also publishes every status and does the housekeeping. A round
//! that takes longer than the period is an overrun: counted and reported on the status topic; the
//! samples that waited are taken next, so the twins stay on the hob's clock. Doneness forecasts
//! are made on their own threads at the lowest priority ([`crate::live::forecast_pool`]).
//!
//! Topics (with `prefix` in front, JSON payloads of [`crate::live::payload`]): inputs
//! `hob/{id}/pan/temperature`, `hob/{id}/power`, `hob/{id}/setpoint`, `hob/{id}/event`; outputs
//! `twin/{id}/core_temperature`, `twin/{id}/moisture`, `twin/{id}/shrinkage`, `twin/{id}/weight_loss`,
//! `twin/{id}/status`, and `twin/{id}/section` while someone subscribes to it
//! ([`crate::twin::section`]); the queryable `twin/{id}/state` (a full snapshot) and the
//! liveliness token `twin/{id}/alive`.

mod admission;
mod config;
mod publish;
mod step;

use admission::*;
use publish::*;
pub use publish::{prediction_payloads, try_put_json};
use step::*;

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::Query;
use zenoh::Session;

pub use crate::live::driver::InputChoice;
use crate::live::driver::{
    DriverContext, DriverStep, HobDriver, HobInbox, HobInput, InputMode, InputTopic, LateForecasts, ModelCache,
    MAX_QUEUED_INPUTS,
};
use crate::live::forecast_pool::ForecastPool;
use crate::live::payload::EventKind;
pub use crate::live::session::{session_config, session_config_with_mode};
use crate::live::session::{Running, Shutdown};
use crate::live::{invalid_unless, LiveError};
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
    /// The most hobs this process serves at once; a new hob beyond it is refused with a status.
    /// Fewer are taken while the twins it carries fill the step period (see [`Admission`]).
    pub max_hobs: usize,
    /// New hobs are refused while the twins carried are expected to take more than this
    /// fraction of the step period, and a service that keeps overrunning sheds twins down to it
    /// (0.7 by default); infinity turns both off (the capacity benchmark does).
    pub admit_below_load: f64,
    /// What drives the twins: chosen per hob from what arrives, or fixed.
    pub input: InputChoice,
    /// Doneness forecasts every this many seconds of a hob's time; `None`: the scene's
    /// `doneness.forecast_interval_s` (5 s); 0: none.
    pub forecast_interval_s: Option<f64>,
    /// Whether a step waits for a forecast its thread has not made in time (see [`LateForecasts`]).
    pub late_forecasts: LateForecasts,
}

/// What a run did, returned at shutdown.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServeReport {
    pub steps: u64,
    pub overruns: u64,
    pub hobs_served: usize,
    pub rejected_inputs: u64,
    /// Hobs refused for want of room (each time one was refused), and twins shed because the
    /// service could not keep real time with them.
    pub refused_hobs: u64,
    pub shed_hobs: u64,
    /// Inputs of refused hobs, not applied to any twin.
    pub dropped_inputs: u64,
    /// Forecasts not made by the step they were due at (each published by a later step, unless
    /// the steps wait for them).
    pub late_forecasts: u64,
    /// Sections drawn and published (only while someone subscribed to a twin's section), and
    /// the wall time drawing, serialising and publishing them took (s).
    pub sections: u64,
    pub section_wall_s: f64,
    /// Wall time of each round: taking the inputs, stepping the twins they complete, publishing
    /// (s); and when it began (wall s since the service started).
    pub step_wall_s: Vec<f64>,
    pub step_at_s: Vec<f64>,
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
    /// next `placed` or `reset`), `refused` (this process does not serve the hob: it was at its
    /// `max_hobs`, or its twins filled the step period, or it shed the twin to keep real time;
    /// `last_rejection` says which, and the hob is taken on again at its next `placed` event
    /// when there is room).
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
    /// Inputs that arrived faster than the twin could take them in its share of a step, waiting
    /// in order for the next steps (a hob whose clock races ahead of the wall).
    #[serde(default)]
    pub queued_inputs: u64,
    /// Simulated seconds the last step advanced per wall second it took to solve: the headroom
    /// over real time (null before the first step, and for a refused hob).
    #[serde(deserialize_with = "nan_if_null")]
    pub real_time_factor: f64,
    pub scene: String,
    /// Where the estimation of the product stands, where its scene asks for it (issue #24):
    /// `running (N fits)`, or `stopped: <why>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation: Option<String>,
    /// The serving process's Zenoh session id: one per twin, so a fleet can tell who serves a hob.
    pub service: String,
}

/// A number published as null when it is not a number (serde_json's way) reads back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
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
    /// Order of admission: the newest twins are shed first.
    admitted: u64,
    /// Inputs that arrived but were not applied within the hob's share of the period, in order.
    backlog: Vec<HobInput>,
    /// Wall time its twin's steps took in this step period so far (s).
    stepping_s: f64,
    /// Wall time of its costliest input when it was last stepped (s): what the next may cost.
    input_cost_s: f64,
    section: Option<SectionFeed>,
    keys: DeclaredKeys,
}

/// A hob's inputs are applied for at most this fraction of each step period, over all the rounds
/// of the period; the rest wait for the next period (see [`HobDriver::apply_until`]). A hob
/// whose clock races ahead therefore catches up at half a core, however often samples arrive.
const HOB_SHARE_OF_PERIOD: f64 = 0.5;

/// Shed twins once this many steps in a row took longer than the period (and the twins'
/// measured cost explains it). Each overrun makes the next step longer (it takes the skipped
/// time), so waiting longer only digs deeper.
const SHED_AFTER_STEPS: u32 = 2;
/// A refused hob's status is published when it is refused, then this often while it publishes
/// (wall s).
const REFUSED_STATUS_EVERY_S: f64 = 5.0;

/// New twins taken on in the first step; after each step, twice as many if it used less than
/// half of its budget, half as many if it overran it.
const FIRST_ADMISSIONS_PER_STEP: usize = 16;
const MAX_ADMISSIONS_PER_STEP: usize = 4096;
/// A new hob waits at most this long (wall s) to be taken on, its inputs held; then it is refused.
const PENDING_LIMIT_S: f64 = 5.0;

/// A new hob waiting for its turn to be taken on, its inputs held in order.
struct Pending {
    inbox: HobInbox,
    since: Instant,
    order: u64,
}

/// A hob the service does not serve, and why.
struct Refused {
    reason: String,
    dropped_inputs: u64,
    last_input: Instant,
    announced: Option<Instant>,
}

/// Which hobs the service takes on, and which it sheds: it keeps real time for the twins it can
/// carry and tells the rest, on their status topic, why it does not serve them.
///
/// A new hob is refused when `max_hobs` twins run, or when the twins carried, at the measured
/// cost of a twin per step, would fill more than `admit_below_load` of the period. New twins are
/// taken on a few per step period (the graded start of a just-placed product costs as much as
/// several later steps, and a twin that waited catches up from its placement); the others wait,
/// their inputs held, up to [`PENDING_LIMIT_S`], then are refused. How many a period is set by
/// the wall time of the last period's rounds: doubled while they used less than half the budget,
/// halved when they overran it (per period, not per round: the rounds come as the samples do).
/// A burst of placements therefore does not make the service fall behind by seconds, which it
/// would then have to catch up with every twin. When steps still overrun [`SHED_AFTER_STEPS`]
/// times in a row, and the twins' measured cost explains it, the newest twins are shed (at most
/// half at a time, never the last) until the rest are expected to fill that fraction.
struct Admission {
    /// Threads the drivers of a round are spread over.
    threads: usize,
    max_hobs: usize,
    admit_below_load: f64,
    period_s: f64,
    /// Wall seconds a carried twin costs per step (a running mean); unknown before the first.
    cost_per_twin_s: Option<f64>,
    overloaded_steps: u32,
    refused: BTreeMap<String, Refused>,
    pending: BTreeMap<String, Pending>,
    /// New twins that may be taken on in a step period.
    admissions_per_step: usize,
    /// Wall time the rounds of this step period took so far (s).
    busy_s: f64,
    admitted: u64,
    admitted_this_step: usize,
    arrivals: u64,
}

/// Subscribes to one input topic of the served hobs and files what arrives. The callback runs on
/// zenoh's threads and only parses and files under a short lock: it never blocks zenoh (a full
/// FIFO handler would stall every publisher of the session) and never calls zenoh.
async fn declare_input(
    session: &Session,
    key: String,
    prefix: String,
    inbox: Inbox,
    arrived: Arc<tokio::sync::Notify>,
) -> Result<zenoh::pubsub::Subscriber<()>, LiveError> {
    session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let Some((id, topic)) = InputTopic::parse_key(&prefix, key) else {
                return;
            };
            let bytes = sample.payload().to_bytes();
            inbox
                .lock()
                .expect("inbox lock")
                .entry(id.to_string())
                .or_default()
                .file(topic, key, &bytes);
            // Stored as a permit when the loop is busy: nothing that arrives waits for a tick.
            arrived.notify_one();
        })
        .await
        .map_err(|e| LiveError::zenoh(format!("subscribing to {key}"), e))
}

/// A full snapshot for `twin/{id}/state`.
#[derive(Debug, Serialize)]
pub struct StateSnapshot<'a> {
    pub hob: &'a str,
    pub scene: &'a str,
    pub status: &'a Status,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// The twin's outputs now (not-modelled quantities as null).
    pub outputs: Option<Outputs>,
    /// The estimated product, where the scene asks for estimation (as on the doneness topic).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate: Option<&'a crate::live::payload::EstimatedProduct>,
    pub fields: Vec<NodeSample>,
}

/// Runs the service on `session` until `shutdown` completes; then publishes a final status per
/// hob and returns what it did. The session stays open (the caller closes it).
pub fn run(session: &Session, config: ServeConfig, shutdown: Shutdown) -> Running<'_, Result<ServeReport, LiveError>> {
    Box::pin(serve(session, config, shutdown))
}

async fn serve(session: &Session, config: ServeConfig, shutdown: Shutdown) -> Result<ServeReport, LiveError> {
    invalid_unless!(
        config.step_s.is_finite() && config.step_s > 0.0,
        "step must be a positive number of seconds (got {})",
        config.step_s
    );
    invalid_unless!(
        config.speed.is_finite() && config.speed > 0.0,
        "speed must be positive (got {})",
        config.speed
    );
    invalid_unless!(
        config.max_hobs > 0,
        "max_hobs must be at least 1 (got 0: the service would refuse every hob)"
    );
    invalid_unless!(
        config.admit_below_load > 0.0,
        "admit_below_load must be a positive fraction of the step period (got {})",
        config.admit_below_load
    );
    invalid_unless!(
        config.scenes.contains_key(&config.default_scene),
        "the default scene '{}' is not among the loaded scenes",
        config.default_scene
    );
    let inbox: Inbox = Arc::default();
    // Signalled by the input callbacks: a round steps what arrived.
    let arrived = Arc::new(tokio::sync::Notify::new());
    let prefix = config.prefix.clone();
    let hobs = &config.hobs;
    let mut subscribers = Vec::new();
    for topic in InputTopic::ALL {
        let key = config.key(&format!("hob/{hobs}/{}", topic.suffix()));
        subscribers.push(declare_input(session, key, prefix.clone(), inbox.clone(), arrived.clone()).await?);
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
        .map_err(|e| LiveError::zenoh(format!("declaring {queryable_key}"), e))?;

    // Models are built once per scene and shared by every twin of it.
    let context = DriverContext {
        scenes: Arc::new(config.scenes.clone()),
        default_scene: config.default_scene.clone(),
        input: config.input,
        step_s: config.step_s,
        models: ModelCache::default(),
        forecast_interval_s: config.forecast_interval_s,
        forecasts: Some(
            ForecastPool::start(step_threads())
                .map_err(|e| LiveError::Invalid(format!("starting the forecast threads: {e}")))?,
        ),
        late_forecasts: config.late_forecasts,
    };
    let mut twins: BTreeMap<String, HobTwin> = BTreeMap::new();
    let mut report = ServeReport::default();
    let period = Duration::from_secs_f64(config.step_s / config.speed);
    let start = Instant::now();
    let mut ticker = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut admission = Admission::new(
        config.max_hobs,
        config.admit_below_load,
        period.as_secs_f64(),
        step_threads(),
    );
    let mut factor = f64::NAN;
    tokio::pin!(shutdown);
    loop {
        // A round steps the twins whose inputs arrived, as soon as they arrive (a step waits for no
        // tick); once a period it also publishes every twin's status and does the housekeeping.
        let housekeeping = tokio::select! {
            _ = &mut shutdown => break,
            Some(query) = query_rx.recv() => {
                answer_query(&config, session.zid().to_string(), &twins, query, service_time(start, &config), report.overruns).await;
                continue;
            }
            _ = arrived.notified() => false,
            _ = ticker.tick() => true,
        };
        let now_s = service_time(start, &config);
        let began = Instant::now();
        if housekeeping {
            // A new step period: every hob has its whole share of it again.
            twins.values_mut().for_each(|hob| hob.stepping_s = 0.0);
        }
        let inputs = take_inbox(&config, session, &inbox, &mut twins, &mut admission, &mut report, now_s).await;
        let stepped = step_all(&mut twins, inputs, &context, period.as_secs_f64()).await;
        report.rejected_inputs += stepped.refused;
        report.late_forecasts += stepped.late_forecasts;
        let solve_s = began.elapsed().as_secs_f64();
        if stepped.drivers > 0 {
            report.steps += 1;
            // Simulated time per wall time spent solving: the headroom over real time.
            factor = if solve_s > 0.0 {
                config.step_s / solve_s
            } else {
                f64::INFINITY
            };
        }
        let (sections, section_wall_s) = publish_predictions(&config, session, &mut twins).await;
        report.sections += sections;
        report.section_wall_s += section_wall_s;
        if housekeeping {
            publish_statuses(&config, session, &mut twins, now_s, report.overruns, factor).await;
        }
        let wall_s = began.elapsed().as_secs_f64();
        if stepped.drivers == 0 && !housekeeping {
            continue;
        }
        report.step_wall_s.push(wall_s);
        report.step_at_s.push(began.duration_since(start).as_secs_f64());
        // A round longer than the period kept the next samples waiting past their step: the twins
        // fell behind the wall clock.
        let periods = wall_s / period.as_secs_f64();
        if periods > 1.0 {
            report.overruns += periods.floor() as u64;
            tracing::warn!(
                wall_s,
                "a round overran the step period; the samples waiting are taken next"
            );
        }
        let shed = admission.after_step(
            wall_s,
            solve_s,
            stepped.apply_times_s,
            stepped.drivers,
            twins.len(),
            1.0,
        );
        if shed > 0 {
            for keys in shed_newest(&mut twins, &mut admission, shed, wall_s) {
                keys.undeclare(session).await;
            }
            report.shed_hobs += shed as u64;
        }
        if housekeeping {
            admission.end_of_period();
            publish_refused(&config, session, &mut admission, now_s, report.overruns).await;
            remove_twins(session, &mut twins, |h| {
                !h.driver.removed && h.last_input.elapsed().as_secs_f64() < config.idle_timeout_s
            })
            .await;
            admission
                .refused
                .retain(|_, r| r.last_input.elapsed().as_secs_f64() < config.idle_timeout_s);
        }
        report.hobs_served = report.hobs_served.max(twins.len());
    }
    // Final status, then undeclare the inputs.
    let (sections, section_wall_s) = publish_predictions(&config, session, &mut twins).await;
    report.sections += sections;
    report.section_wall_s += section_wall_s;
    publish_statuses(
        &config,
        session,
        &mut twins,
        service_time(start, &config),
        report.overruns,
        factor,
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
    admission: &mut Admission,
    report: &mut ServeReport,
    now_s: f64,
) -> Vec<(String, Vec<HobInput>)> {
    let drained: HashMap<String, HobInbox> = {
        let mut inbox = inbox.lock().expect("inbox lock");
        inbox
            .iter_mut()
            .map(|(id, h)| (id.clone(), h.take()))
            .filter(|(_, h)| h.last_input.is_some())
            .collect()
    };
    // Hobs waiting to be taken on go first, oldest first, with what arrived for them since.
    let mut drained = drained;
    let mut waiting: Vec<(u64, String)> = admission.pending.iter().map(|(id, p)| (p.order, id.clone())).collect();
    waiting.sort_unstable();
    let mut candidates: Vec<(String, Pending)> = Vec::new();
    for (_, id) in waiting {
        let Some(mut pending) = admission.pending.remove(&id) else {
            continue;
        };
        if let Some(later) = drained.remove(&id) {
            pending.inbox.absorb(later);
        }
        candidates.push((id, pending));
    }
    let now = Instant::now();
    for (id, inbox) in drained {
        admission.arrivals += 1;
        let order = admission.arrivals;
        candidates.push((
            id,
            Pending {
                inbox,
                since: now,
                order,
            },
        ));
    }
    let mut arrived = Vec::new();
    for (
        id,
        Pending {
            inbox: mut new,
            since,
            order,
        },
    ) in candidates
    {
        let Some(last_input) = new.last_input else { continue };
        if !twins.contains_key(&id) {
            let room = admission.room(twins.len());
            let arrived_count = new.inputs.len() as u64 + new.rejected;
            if let Some(refused) = admission.refused.get_mut(&id) {
                refused.last_input = last_input;
                // Taken on again only from a `placed` event: a twin started mid-cook would not
                // know the product's state.
                let placed_at = new
                    .inputs
                    .iter()
                    .position(|i| matches!(i, HobInput::Event(e) if e.event == EventKind::Placed));
                match (placed_at, room) {
                    (Some(at), Ok(())) => {
                        admission.refused.remove(&id);
                        report.dropped_inputs += at as u64;
                        new.inputs.drain(..at);
                    }
                    _ => {
                        refused.dropped_inputs += arrived_count;
                        report.dropped_inputs += arrived_count;
                        continue;
                    }
                }
            } else if let Err(reason) = room {
                admission.refuse(&id, reason, arrived_count, last_input);
                report.refused_hobs += 1;
                report.dropped_inputs += arrived_count;
                continue;
            }
            if !admission.may_take_on_now() {
                if since.elapsed().as_secs_f64() > PENDING_LIMIT_S {
                    let reason = format!(
                        "refused: not taken on within {PENDING_LIMIT_S} s; the twins this service carries leave no \
                         room for another's start ({} running)",
                        twins.len()
                    );
                    admission.refuse(&id, reason, arrived_count, last_input);
                    report.refused_hobs += 1;
                    report.dropped_inputs += arrived_count;
                } else {
                    admission.pending.insert(
                        id,
                        Pending {
                            inbox: new,
                            since,
                            order,
                        },
                    );
                }
                continue;
            }
            admission.admitted_this_step += 1;
            let alive = session
                .liveliness()
                .declare_token(config.key(&format!("twin/{id}/alive")))
                .await
                .map_err(|e| tracing::warn!(hob = id, "liveliness token: {e}"))
                .ok();
            let section = SectionFeed::declare(session, config.key(&format!("twin/{id}/section")))
                .await
                .map_err(|e| tracing::warn!(hob = id, "{e}"))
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
                    admitted: admission.admitted,
                    backlog: Vec::new(),
                    stepping_s: 0.0,
                    input_cost_s: 0.0,
                    section,
                    keys: DeclaredKeys::default(),
                },
            );
            admission.admitted += 1;
        }
        let hob = twins.get_mut(&id).expect("inserted above");
        hob.last_input = last_input;
        hob.driver.rejected += new.rejected;
        report.rejected_inputs += new.rejected;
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
        queued_inputs: hob.backlog.len() as u64,
        real_time_factor: factor,
        scene: driver.scene.clone(),
        estimation: driver.estimation_status(),
        service: service.to_string(),
    }
}

/// Runs [`run`] on its own task until the returned sender fires (or is dropped).
pub fn spawn(
    session: Session,
    config: ServeConfig,
) -> (
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<Result<ServeReport, LiveError>>,
) {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        run(
            &session,
            config,
            Box::pin(async {
                let _ = stop_rx.await;
            }),
        )
        .await
    });
    (stop_tx, task)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admission_refuses_beyond_max_hobs_and_beyond_the_load_limit() {
        let mut admission = Admission::new(3, 0.7, 1.0, 2);
        // Before any step is measured, only the count limits.
        assert!(admission.room(2).is_ok());
        let full = admission.room(3).unwrap_err();
        assert!(full.contains("at most 3 twins (max_hobs)"), "{full}");
        // Two twins at 0.3 s each: a third would take 0.9 of the period.
        assert_eq!(admission.after_step(0.6, 0.6, vec![0.6, 0.6], 2, 2, 1.0), 0);
        let busy = admission.room(2).unwrap_err();
        assert!(busy.contains("no headroom"), "{busy}");
        assert!(admission.room(1).is_ok(), "a second twin fits: 0.6 of the period");
    }

    #[test]
    fn new_twins_are_taken_on_a_few_a_step_as_the_steps_leave_room() {
        let mut admission = Admission::new(1000, 0.7, 1.0, 2);
        let take_on = |a: &mut Admission| {
            a.admitted_this_step = 0;
            while a.may_take_on_now() {
                a.admitted_this_step += 1;
            }
            a.admitted_this_step
        };
        assert_eq!(take_on(&mut admission), FIRST_ADMISSIONS_PER_STEP);
        // Two rounds in a period that together used less than half of the 0.7 s budget double
        // it; rounds within the budget keep it; beyond it halve it.
        admission.after_step(0.1, 0.1, vec![0.001; 10], 10, 10, 1.0);
        admission.after_step(0.1, 0.1, vec![0.001; 10], 10, 10, 1.0);
        admission.end_of_period();
        assert_eq!(take_on(&mut admission), 2 * FIRST_ADMISSIONS_PER_STEP);
        admission.after_step(0.25, 0.25, vec![0.001; 10], 10, 10, 1.0);
        admission.after_step(0.25, 0.25, vec![0.001; 10], 10, 10, 1.0);
        admission.end_of_period();
        assert_eq!(take_on(&mut admission), 2 * FIRST_ADMISSIONS_PER_STEP);
        for _ in 0..20 {
            admission.after_step(0.8, 0.8, vec![0.001; 10], 10, 10, 1.0);
            admission.end_of_period();
        }
        assert_eq!(take_on(&mut admission), 1);
        let unlimited = Admission::new(1000, f64::INFINITY, 1.0, 2);
        assert!(unlimited.may_take_on_now());
    }

    #[test]
    fn admission_sheds_the_excess_only_after_steps_keep_overrunning() {
        let mut admission = Admission::new(1000, 0.7, 1.0, 2);
        // 100 twins at 20 ms each (two threads: 10 ms of wall each), twice the period.
        let step = |a: &mut Admission| a.after_step(2.0, 1.0, vec![0.02; 100], 100, 100, 1.0);
        assert_eq!(step(&mut admission), 0);
        let shed = step(&mut admission);
        // A twin costs 10 ms of wall per step plus its 10 ms share of publishing: 35 fit in 0.7 s,
        // but at most half go at once.
        assert_eq!(shed, 50, "shed towards the load limit, half at most");
        let mut admission = Admission::new(1000, 0.7, 1.0, 2);
        // Overruns the twins' cost does not explain (20 × (4 + 40) ms = 0.88 s of a 1 s period:
        // the rest of the 1.2 s went elsewhere) shed nothing.
        let step = |a: &mut Admission| a.after_step(1.2, 0.4, vec![0.008; 20], 20, 20, 1.0);
        for _ in 0..4 {
            assert_eq!(step(&mut admission), 0);
        }
        // A step within the period resets the count.
        let mut admission = Admission::new(1000, 0.7, 1.0, 2);
        step(&mut admission);
        assert_eq!(admission.after_step(0.5, 0.5, vec![0.01; 100], 100, 100, 1.0), 0);
        assert_eq!(step(&mut admission), 0);
        // The last twin is never shed; without a load limit nothing is.
        let mut one = Admission::new(1000, 0.7, 1.0, 2);
        for _ in 0..5 {
            assert_eq!(one.after_step(5.0, 5.0, vec![5.0], 1, 1, 1.0), 0);
        }
        let mut unlimited = Admission::new(1000, f64::INFINITY, 1.0, 2);
        for _ in 0..5 {
            assert_eq!(unlimited.after_step(2.0, 1.0, vec![0.02; 100], 100, 100, 1.0), 0);
        }
        // Steps that overrun while catching up, at a cost per period the service can carry:
        // 100 twins at 3 ms per period, the steps 4 periods long after an admission burst.
        let mut catching_up = Admission::new(1000, 0.7, 1.0, 2);
        for _ in 0..5 {
            assert_eq!(catching_up.after_step(2.0, 1.6, vec![0.016; 100], 100, 100, 4.0), 0);
        }
    }

    #[test]
    fn default_session_is_a_loopback_peer() {
        let c = session_config(&[], &[], None).unwrap();
        let mode = c.get_json("mode").unwrap();
        assert_eq!(mode, "\"peer\"");
    }
}
