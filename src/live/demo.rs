//! The demo: the emulated hob and the live twin in one process on one Zenoh session (the CLI's:
//! the embedded peer, with the web view on it), the twin following only the hob's pan
//! thermocouple. The caller gets the latest value of every topic
//! as it arrives and shows it ([`status_line`], [`doneness_line`]).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use zenoh::Session;

use crate::live::emulator::EmulatorConfig;
use crate::live::payload::TWIN_OUTPUTS;
use crate::live::service::{self, ServeConfig, ServeReport};
use crate::live::session::{Running, Shutdown};
use crate::live::LiveError;
use crate::scene::{DonenessConfig, Scene};

/// The latest payload of each topic, by its last key segment (`core_temperature`, `doneness`,
/// `power`, …).
pub type Latest = BTreeMap<String, serde_json::Value>;

/// What the demo cooks.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// The emulated hob (hob id `demo`); the twin uses the same scene.
    pub hob: EmulatorConfig,
    /// How often the caller's view is called (wall time).
    pub view_every: Duration,
}

/// How the demo ended.
#[derive(Debug, Clone)]
pub struct DemoReport {
    pub service: ServeReport,
    /// The last value of every topic.
    pub latest: Latest,
}

/// Runs the demo until the emulated cook (and its rest) ends or `shutdown` completes; `view` gets
/// the latest values every `view_every`.
pub fn run(
    session: &Session,
    config: DemoConfig,
    shutdown: Shutdown,
    view: Box<dyn FnMut(&Latest) + Send>,
) -> Running<'_, Result<DemoReport, LiveError>> {
    Box::pin(cook(session, config, shutdown, view))
}

async fn cook(
    session: &Session,
    config: DemoConfig,
    shutdown: Shutdown,
    view: Box<dyn FnMut(&Latest) + Send>,
) -> Result<DemoReport, LiveError> {
    let hob = config.hob;
    let speed = hob.speed;
    // The twin lets the product go when the hob's rest ends.
    let scene = Scene {
        doneness: DonenessConfig {
            rest_s: hob.rest_s,
            ..hob.scene.doneness.clone()
        },
        ..hob.scene.clone()
    };
    let serve = ServeConfig::for_scene(scene)
        .hobs(hob.hob_id.clone())
        .speed(speed)
        // One hob: nothing to refuse or shed.
        .max_hobs(1)
        .admit_below_load(f64::INFINITY)
        // A forecast (about 0.25 s of one core) every 2 s of wall time at the demo's speed.
        .forecast_interval_s(Some((2.0 * speed).max(5.0)));
    let latest: Arc<Mutex<Latest>> = Arc::default();
    // Callbacks: they never block zenoh; they only file the latest value of each topic.
    let file_latest = |latest: Arc<Mutex<Latest>>| {
        move |sample: zenoh::sample::Sample| {
            let key = sample.key_expr().as_str().rsplit('/').next().unwrap_or("").to_string();
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) {
                latest.lock().expect("latest values lock").insert(key, v);
            }
        }
    };
    // The outputs by name: `twin/{id}/*` would match the section too, and make the twin draw it
    // for nobody.
    let mut twin_outputs = Vec::new();
    for topic in TWIN_OUTPUTS {
        let twin_key = format!("twin/{}/{topic}", hob.hob_id);
        twin_outputs.push(
            session
                .declare_subscriber(twin_key.clone())
                .callback(file_latest(latest.clone()))
                .await
                .map_err(|e| LiveError::zenoh(format!("subscribing to {twin_key}"), e))?,
        );
    }
    let power_key = format!("hob/{}/power", hob.hob_id);
    let power = session
        .declare_subscriber(power_key.clone())
        .callback(file_latest(latest.clone()))
        .await
        .map_err(|e| LiveError::zenoh(format!("subscribing to {power_key}"), e))?;
    let (stop_tx, twin) = service::spawn(session.clone(), serve);
    let viewer = {
        let latest = latest.clone();
        let mut view = view;
        let every = config.view_every;
        tokio::spawn(async move {
            loop {
                tokio::time::sleep(every).await;
                let now = latest.lock().expect("latest values lock").clone();
                view(&now);
            }
        })
    };
    let emulated = tokio::select! {
        r = crate::live::emulator::run(session, hob, Box::pin(std::future::pending())) => r.map(|_| ()),
        _ = shutdown => Ok(()),
    };
    // The twin's last steps after the hob's last sample.
    tokio::time::sleep(Duration::from_secs_f64((2.0 / speed).max(0.2))).await;
    let _ = stop_tx.send(());
    let service = twin
        .await
        .map_err(|e| LiveError::Invalid(format!("the twin's task ended abnormally: {e}")))??;
    viewer.abort();
    drop(twin_outputs);
    drop(power);
    emulated?;
    let latest = latest.lock().expect("latest values lock").clone();
    Ok(DemoReport { service, latest })
}

fn number(latest: &Latest, topic: &str, field: &str) -> Option<f64> {
    latest.get(topic).and_then(|x| x.get(field)).and_then(|x| x.as_f64())
}

/// The live line: time with a progress bar, core, z2mm, weight loss, shrinkage, power; `None`
/// before the twin's first prediction.
pub fn status_line(latest: &Latest, duration_s: f64) -> Option<String> {
    let get = |topic: &str, field: &str| number(latest, topic, field).unwrap_or(f64::NAN);
    let t = number(latest, "core_temperature", "time_s")?;
    Some(format!(
        "t {:>4.0}/{:.0} s [{:<20}] core {:5.1} °C  z2mm {:5.1} °C  weight loss {:4.2} %  shrinkage {:4.2} %  power {:5.0} W",
        t,
        duration_s,
        "#".repeat(((t / duration_s).clamp(0.0, 1.0) * 20.0) as usize),
        get("core_temperature", "core_c"),
        get("core_temperature", "z2mm_c"),
        get("weight_loss", "weight_loss_pct"),
        get("shrinkage", "shrinkage_pct"),
        get("power", "power_w"),
    ))
}

/// The closing line: core, weight loss and shrinkage at the end, and the service's steps.
pub fn final_line(report: &DemoReport) -> String {
    let get = |topic: &str, field: &str| number(&report.latest, topic, field).unwrap_or(f64::NAN);
    format!(
        "final: core {:.2} °C, weight loss {:.2} %, shrinkage {:.2} % after {:.0} s; {} steps, {} overruns",
        get("core_temperature", "core_c"),
        get("weight_loss", "weight_loss_pct"),
        get("shrinkage", "shrinkage_pct"),
        get("core_temperature", "time_s"),
        report.service.steps,
        report.service.overruns
    )
}

/// The doneness line from a `twin/{id}/doneness` payload: state, cold spot, percent, lethality and
/// the forecast with its range.
pub fn doneness_line(d: &serde_json::Value) -> String {
    let num = |k: &str| d.get(k).and_then(|x| x.as_f64());
    let f = |k: &str| num(k).unwrap_or(f64::NAN);
    let when = |k: &str| {
        let range = match (num(&format!("{k}_earliest_s")), num(&format!("{k}_latest_s"))) {
            (Some(a), Some(b)) => format!(" ({a:.0}–{b:.0} s)"),
            (Some(a), None) => format!(" ({a:.0} s – beyond the horizon)"),
            _ => String::new(),
        };
        match (num("forecast_made_at_s"), num(&format!("{k}_at_s"))) {
            (None, _) => "no forecast yet".to_string(),
            (Some(_), Some(t)) => format!("at {t:.0} s{range}"),
            (Some(_), None) => "not reachable at the present plan".to_string(),
        }
    };
    let state = d.get("state").and_then(|s| s.as_str()).unwrap_or("?");
    let mut line = format!(
        "doneness: {state:<14} cold spot {:5.1} °C ({:3.0} % of {:.1} °C)  log reduction {:.1}/{:.0}  core to target {}  cold spot {}",
        f("cold_spot_c"),
        f("percent_to_target_pct"),
        f("target_c"),
        f("log_reduction"),
        f("lethality_target_log"),
        when("core_target"),
        when("cold_spot_target")
    );
    // A removal before the cold spot's arrival on the pan, whose rest carries it there.
    if let (Some(r), Some(c)) = (num("remove_at_s"), num("cold_spot_target_at_s")) {
        if r < c - 1.0 {
            line += &format!("  or remove at {r:.0} s and rest");
        }
    }
    line
}
