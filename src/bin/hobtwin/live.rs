//! The live commands: `demo`, `serve`, `emulate`, `router`; `demo` and `serve --http` also serve
//! the web view.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result};

use hobtwin::live::demo::{self, DemoConfig};
use hobtwin::live::driver::{InputChoice, LateForecasts};
use hobtwin::live::emulator::EmulatorConfig;
use hobtwin::live::payload::parse_level;
use hobtwin::live::service::{self, ServeConfig};
use hobtwin::live::session::{close, session_config_with_mode, shutdown_signal, SessionOptions};
use hobtwin::scene::Scene;
use hobtwin::sessions::recording::{self, RecordConfig, WriterOptions};
use hobtwin::view::{View, ViewError};

/// Where the Zenoh session connects.
#[derive(clap::Args, Clone, Default)]
pub struct ZenohArgs {
    /// Connect as a client to a zenohd router, e.g. tcp/127.0.0.1:7447 (repeatable). Without it
    /// the session is an embedded peer on loopback, multicast scouting off.
    #[arg(long)]
    connect: Vec<String>,
    /// Listen on this endpoint, e.g. tcp/127.0.0.1:7448 (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// A zenoh configuration file, passed through (JSON5).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// peer, client or router (default: client with --connect, else peer).
    #[arg(long)]
    mode: Option<String>,
    /// Put this in front of every key expression (e.g. lab1/).
    #[arg(long, default_value = "")]
    pub prefix: String,
}

impl ZenohArgs {
    pub fn options(&self) -> SessionOptions {
        SessionOptions {
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            config_file: self.zenoh_config.clone(),
            mode: self.mode.clone(),
        }
    }
}

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 30.0)]
    speed: f64,
    /// Frying-sensor level F2 or F5, or a pan objective temperature in °C.
    #[arg(long, default_value = "F2")]
    level: String,
    /// The hob and product to emulate; the twin uses the same product.
    #[arg(long, default_value = "twin-config/burger-f2.toml")]
    scene: PathBuf,
    /// Turn the product over at these times since placement (s), e.g. `300`.
    #[arg(long, value_delimiter = ',')]
    flip_at: Vec<f64>,
    /// Rest the product this long after the cook (s), the twin following its carry-over.
    #[arg(long, default_value_t = 0.0)]
    rest: f64,
    /// Serve the web view on this address (host:port; if it is taken, a free port is used);
    /// `off`: none.
    #[arg(long, default_value = DEFAULT_HTTP)]
    http: String,
    /// Where the log lines go (`-`: standard error). The live view is drawn on the terminal, so by
    /// default they go to this file, not into the view.
    #[arg(long, default_value_os_t = std::env::temp_dir().join("hobtwin-demo.log"))]
    log: PathBuf,
}

impl DemoArgs {
    /// The file the log lines go to; `None`: standard error.
    pub fn log_file(&self) -> Option<&std::path::Path> {
        (self.log.as_os_str() != "-").then_some(self.log.as_path())
    }
}

/// Where `demo` serves its web view unless told otherwise.
const DEFAULT_HTTP: &str = "127.0.0.1:8123";

/// Starts the web view on `addr` (for the demo: on a free port if `addr` is taken), printing
/// where it is; `None` for `off`.
async fn start_view(
    session: &zenoh::Session,
    prefix: &str,
    addr: &str,
    hob: Option<&str>,
    fallback: bool,
) -> Result<Option<View>> {
    if addr == "off" {
        return Ok(None);
    }
    let view = match hobtwin::view::start(session, prefix, addr).await {
        Err(ViewError::Io { cause, .. }) if fallback && cause.kind() == std::io::ErrorKind::AddrInUse => {
            let host = addr.rsplit_once(':').map_or("127.0.0.1", |(h, _)| h);
            eprintln!("view: {addr} is taken; serving on a free port instead");
            hobtwin::view::start(session, prefix, &format!("{host}:0")).await?
        }
        other => other?,
    };
    let page = match hob {
        Some(id) => format!("{}?hob={id}", view.url),
        None => view.url.clone(),
    };
    eprintln!("view: open {page} in a browser");
    Ok(Some(view))
}

/// The emulated hob of `scene` at `level`.
pub(crate) fn hob(scene: &std::path::Path, id: &str, level: &str) -> Result<EmulatorConfig> {
    let target_c = parse_level(level).map_err(|e| anyhow::anyhow!("--level: {e}"))?;
    Ok(EmulatorConfig {
        target_c: Some(target_c),
        ..EmulatorConfig::new(Scene::load(scene)?, id)
    })
}

pub async fn demo(args: DemoArgs) -> Result<()> {
    let hob = EmulatorConfig {
        speed: args.speed,
        noise_k: 0.2,
        flip_at_s: args.flip_at.clone(),
        rest_s: args.rest,
        ..hob(&args.scene, "demo", &args.level)?
    };
    let duration_s = hob.scene.duration_s;
    eprintln!(
        "demo: {} at {} on the emulated hob, the twin following its pan thermocouple, {}× real time",
        hob.scene.name, args.level, args.speed
    );
    if let Some(log) = args.log_file() {
        eprintln!("      log lines go to {} (--log - for standard error)", log.display());
    }
    let interactive = std::io::stderr().is_terminal();
    let mut last_printed = -60.0;
    let view = move |latest: &demo::Latest| {
        let Some(line) = demo::status_line(latest, duration_s) else {
            return;
        };
        let doneness = latest.get("doneness").map_or(String::new(), demo::doneness_line);
        let t = latest
            .get("core_temperature")
            .and_then(|c| c["time_s"].as_f64())
            .unwrap_or(0.0);
        if interactive {
            // Two lines, redrawn in place.
            eprint!("\r\x1b[2K{line}\n\x1b[2K{doneness}\x1b[1A\r");
        } else if t - last_printed >= 60.0 {
            println!("{line}\n  {doneness}");
            last_printed = t;
        }
    };
    let session = SessionOptions::default().open().await?;
    let web = start_view(&session, "", &args.http, Some(&hob.hob_id), true).await?;
    let config = DemoConfig {
        hob,
        view_every: std::time::Duration::from_millis(100),
    };
    let report = demo::run(&session, config, Box::pin(shutdown_signal()), Box::new(view)).await;
    if let Some(web) = web {
        web.stop().await?;
    }
    close(&session).await?;
    let report = report?;
    if interactive {
        eprintln!("\n");
    }
    if let Some(d) = report.latest.get("doneness") {
        println!("{}", demo::doneness_line(d));
    }
    println!("{}", demo::final_line(&report));
    Ok(())
}

#[derive(clap::Args)]
pub struct ServeArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Directory of product scenes (every *.toml in it, by scene name).
    #[arg(long, default_value = "twin-config")]
    scene_dir: PathBuf,
    /// The scene of a `placed` event that names none.
    #[arg(long, default_value = "burger-f2")]
    default_scene: String,
    /// The hob ids to serve: a key-expression chunk (`*`, `a*`, …) to shard a fleet.
    #[arg(long, default_value = "*")]
    hobs: String,
    /// Simulated seconds per model step.
    #[arg(long, default_value_t = 1.0)]
    step: f64,
    /// Simulated seconds per wall second (e.g. 60 to replay a cook in 11 s).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Report the pan temperature stale after this many simulated seconds without a sample.
    #[arg(long, default_value_t = 5.0)]
    stale_after: f64,
    /// What drives the twins: the pan thermocouple if published, else the power (auto); or fix it.
    #[arg(long, value_enum, default_value_t = InputChoice::Auto)]
    input: InputChoice,
    /// Also record the served hobs' inputs and the twins' outputs to this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Serve the web view on this address (host:port, e.g. 127.0.0.1:8123; port 0: a free one).
    #[arg(long)]
    http: Option<String>,
    /// Serve the Foxglove WebSocket protocol on this address (host:port, e.g. 127.0.0.1:8765):
    /// the topics as JSON channels with their schemas, each hob's section as an image.
    #[arg(long)]
    foxglove: Option<String>,
    /// Doneness forecasts every this many seconds of a hob's time (default: each scene's
    /// `doneness.forecast_interval_s`, 5 s; about 0.3 s of one core each); 0: none.
    #[arg(long)]
    forecast_interval: Option<f64>,
    /// A forecast its thread has not made by the step it is due at (`doneness.forecast_lag_s`
    /// after it was asked for): published by a later step (`later`: a step never waits), or
    /// waited for (`wait`: the predictions are `simulate --replay`'s however slow the forecasts).
    #[arg(long, value_enum, default_value_t = LateForecasts::Later)]
    late_forecasts: LateForecasts,
    /// Serve at most this many hobs at once; a new hob beyond it gets a `refused` status.
    #[arg(long, default_value_t = 1000)]
    max_hobs: usize,
    /// Refuse new hobs while the twins served are expected to take more than this fraction of
    /// each step's wall time, and shed the newest twins when steps keep overrunning; `inf` turns
    /// both off.
    #[arg(long, default_value_t = 0.7)]
    admit_below_load: f64,
    /// Estimate each product from its hob's pan and power (and probe): turns `[estimation]
    /// enabled` on in every scene that has the section (otherwise each scene decides).
    #[arg(long)]
    estimate: bool,
}

pub async fn serve(args: ServeArgs) -> Result<()> {
    let mut scenes = Scene::load_dir(&args.scene_dir)?;
    if args.estimate {
        let enabled = hobtwin::scene::enable_estimation(&mut scenes).map_err(|e| anyhow::anyhow!("--estimate: {e}"))?;
        eprintln!("estimating the product in: {}", enabled.join(", "));
    }
    let session = args.zenoh.options().open().await?;
    eprintln!(
        "serving hobs '{}' (scenes: {}; step {} s at {}×); Ctrl-C to stop",
        args.hobs,
        scenes.keys().cloned().collect::<Vec<_>>().join(", "),
        args.step,
        args.speed
    );
    let prefix = args.zenoh.prefix.clone();
    let config = ServeConfig::for_scenes(scenes, &args.default_scene)
        .prefix(prefix.clone())
        .hobs(args.hobs.clone())
        .step_s(args.step)
        .speed(args.speed)
        .stale_after_s(args.stale_after)
        .max_hobs(args.max_hobs)
        .admit_below_load(args.admit_below_load)
        .input(args.input)
        .forecast_interval_s(args.forecast_interval)
        .late_forecasts(args.late_forecasts);
    let recorder = args.record.as_ref().map(|path| {
        let record = RecordConfig {
            keys: recording::default_keys(&args.hobs)
                .into_iter()
                .map(|k| format!("{prefix}{k}"))
                .collect(),
            out: path.clone(),
            writer: WriterOptions {
                metadata: BTreeMap::from([
                    ("recorder".to_string(), "hobtwin serve --record".to_string()),
                    ("default_scene".to_string(), args.default_scene.clone()),
                ]),
                ..Default::default()
            },
        };
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let session = session.clone();
        let task = tokio::spawn(async move {
            recording::record(
                &session,
                record,
                Box::pin(async {
                    let _ = stopped.await;
                }),
            )
            .await
        });
        (stop, task)
    });
    let web = match &args.http {
        Some(addr) => start_view(&session, &prefix, addr, None, false).await?,
        None => None,
    };
    let foxglove = match &args.foxglove {
        Some(addr) => Some(hobtwin::view::foxglove::start(&session, &prefix, addr).await?),
        None => None,
    };
    if let Some(server) = &foxglove {
        eprintln!("foxglove: open a Foxglove WebSocket connection to {}", server.url);
    }
    let report = service::run(&session, config, Box::pin(shutdown_signal())).await;
    if let Some(web) = web {
        web.stop().await?;
    }
    if let Some(server) = foxglove {
        server.stop().await;
    }
    if let Some((stop, task)) = recorder {
        let _ = stop.send(());
        let recorded = task.await.context("the recorder task")??;
        eprintln!(
            "recorded {} messages to {}",
            recorded.written.messages,
            args.record.as_ref().map_or(String::new(), |p| p.display().to_string())
        );
    }
    close(&session).await?;
    let report = report?;
    eprintln!(
        "stopped: {} steps, {} overruns, {} hobs, {} rejected inputs",
        report.steps, report.overruns, report.hobs_served, report.rejected_inputs
    );
    Ok(())
}

pub async fn router(listen: Option<String>, file: Option<PathBuf>) -> Result<()> {
    let listen: Vec<String> = match (listen, &file) {
        (Some(l), _) => vec![l],
        (None, Some(_)) => Vec::new(),
        (None, None) => vec!["tcp/127.0.0.1:7447".into()],
    };
    let config = session_config_with_mode(Some("router"), &[], &listen, file.as_deref())?;
    let on = match (&file, listen.is_empty()) {
        (Some(f), true) => format!("the endpoints of {}", f.display()),
        _ => listen.join(", "),
    };
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("opening the zenoh router on {on}: {e}"))?;
    eprintln!("zenoh router on {on}; Ctrl-C to stop");
    shutdown_signal().await;
    Ok(close(&session).await?)
}
