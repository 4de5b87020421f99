//! The session commands: `record` (Zenoh traffic to MCAP) and `replay` (MCAP onto Zenoh).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Result;

use hobtwin::live::session::{close, shutdown_signal};
use hobtwin::sessions::recording::{self, read_recording, RecordConfig, WriterOptions};
use hobtwin::sessions::replay::{self, ReplayConfig};

use crate::live::ZenohArgs;

#[derive(clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    out: PathBuf,
    /// Key expressions to record (after --prefix); default: every hob's inputs (`hob/**`) and
    /// every twin's outputs by name (`twin/*/core_temperature`, …), the section only with --section.
    #[arg(long, num_args = 1..)]
    keys: Vec<String>,
    /// Also record the twins' sections (`twin/*/section`, about 100 kB a step each); the twins
    /// draw them only while someone subscribes, as this then does.
    #[arg(long)]
    section: bool,
    /// Close a chunk and flush the file at least this often (s).
    #[arg(long, default_value_t = 2.0)]
    flush_interval: f64,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// The scene being cooked, for the file's metadata.
    #[arg(long)]
    scene: Option<String>,
}

pub async fn record(args: RecordArgs) -> Result<()> {
    anyhow::ensure!(
        args.flush_interval.is_finite() && args.flush_interval > 0.0,
        "--flush-interval must be a positive number of seconds (got {})",
        args.flush_interval
    );
    let mut keys = if args.keys.is_empty() {
        recording::default_keys("*")
    } else {
        args.keys.clone()
    };
    if args.section {
        keys.push("twin/*/section".into());
    }
    let keys: Vec<String> = keys.iter().map(|k| format!("{}{k}", args.zenoh.prefix)).collect();
    let mut metadata = BTreeMap::from([("recorder".to_string(), "hobtwin record".to_string())]);
    if let Some(scene) = &args.scene {
        metadata.insert("scene".into(), scene.clone());
    }
    let config = RecordConfig {
        keys: keys.clone(),
        out: args.out.clone(),
        writer: WriterOptions {
            flush_interval: std::time::Duration::from_secs_f64(args.flush_interval),
            metadata,
            ..Default::default()
        },
    };
    let session = args.zenoh.options().open().await?;
    eprintln!("recording {} to {}; Ctrl-C to stop", keys.join(" "), args.out.display());
    let duration = args.duration;
    let stop = async move {
        match duration {
            Some(d) => tokio::select! {
                _ = shutdown_signal() => {}
                _ = tokio::time::sleep(std::time::Duration::from_secs_f64(d.max(0.0))) => {}
            },
            None => shutdown_signal().await,
        }
    };
    let report = recording::record(&session, config, Box::pin(stop)).await;
    close(&session).await?;
    let report = report?;
    let w = &report.written;
    eprintln!(
        "recorded {} of {} messages received on {} channels ({} not JSON), {} bytes; hobs: {}",
        w.messages,
        report.received,
        w.channels,
        w.not_json,
        w.bytes,
        w.hobs.iter().cloned().collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// The recorded session (MCAP).
    file: PathBuf,
    /// Log-time seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Start over at the end (a reset event on every hob first), until Ctrl-C.
    #[arg(long = "loop")]
    looped: bool,
    /// Skip this many seconds of the recording's start.
    #[arg(long, default_value_t = 0.0)]
    start_offset: f64,
    /// Play this many seconds from the offset.
    #[arg(long)]
    duration: Option<f64>,
    /// Only these topics (key expressions, e.g. 'hob/**').
    #[arg(long, num_args = 1..)]
    topics: Vec<String>,
    /// Rename a topic prefix, FROM=TO (e.g. hob/demo=hob/kitchen1); repeatable.
    #[arg(long, value_parser = replay::parse_remap)]
    remap: Vec<(String, String)>,
    /// Wait for `play` on the control key (or Enter on a terminal) before starting.
    #[arg(long)]
    start_paused: bool,
    /// Key on which `pause`, `play` and `toggle` control the replay (after --prefix).
    #[arg(long, default_value = "replay/control")]
    control_key: String,
}

pub async fn replay(args: ReplayArgs) -> Result<()> {
    let recording = read_recording(&args.file)?;
    eprintln!("{}: {}", args.file.display(), recording.report.summary());
    let control_key = format!("{}{}", args.zenoh.prefix, args.control_key);
    let config = ReplayConfig {
        rate: args.rate,
        looped: args.looped,
        start_offset_s: args.start_offset,
        duration_s: args.duration,
        topics: args.topics.clone(),
        remaps: args.remap.clone(),
        start_paused: args.start_paused,
        control_key: Some(control_key.clone()),
    };
    let session = args.zenoh.options().open().await?;
    if args.start_paused {
        eprintln!("paused: put 'play' on {control_key} or press Enter");
        if std::io::stdin().is_terminal() {
            // Enter toggles pause through the control key, one path for both.
            let session = session.clone();
            std::thread::spawn(move || {
                let mut line = String::new();
                while std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                    let _ = zenoh::Wait::wait(session.put(control_key.as_str(), "toggle"));
                    line.clear();
                }
            });
        }
    }
    eprintln!(
        "replaying at {}×{}",
        args.rate,
        if args.looped { ", looping" } else { "" }
    );
    let report = replay::replay(&session, &recording, config, Box::pin(shutdown_signal())).await;
    close(&session).await?;
    let report = report?;
    let skipped = match report.skipped_invalid_key {
        0 => String::new(),
        n => format!(", {n} skipped (topic not a valid key expression)"),
    };
    eprintln!(
        "replayed {} messages in {} pass(es), {} reset event(s){skipped}",
        report.published, report.passes, report.resets_sent
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct ViewArgs {
    /// The recorded session (MCAP).
    file: PathBuf,
    /// The hob to show (required when the file holds several).
    #[arg(long)]
    hob: Option<String>,
    /// Serve the page on this address (host:port; port 0: a free one).
    #[arg(long, default_value = "127.0.0.1:8123")]
    http: String,
    /// Topic prefix of the recording (as `--prefix` when it was recorded).
    #[arg(long, default_value = "")]
    prefix: String,
    /// Directory of product scenes, by name; a `placed` event names one.
    #[arg(long, default_value = "twin-config")]
    scene_dir: PathBuf,
    /// The scene of a `placed` event that names none.
    #[arg(long, default_value = "burger-f2")]
    default_scene: String,
    /// Doneness forecasts every this many seconds of cooking in the replay (each takes about
    /// 0.3–0.6 s here); 0: none.
    #[arg(long, default_value_t = 60.0)]
    forecast_interval: f64,
}

/// `hobtwin view FILE.mcap`: the recorded hob replayed through its twin (as `simulate --replay`),
/// then the page that plays it back, until Ctrl-C.
pub async fn view(args: ViewArgs) -> Result<()> {
    use hobtwin::live::driver::{DriverContext, InputChoice, LateForecasts};
    let recording = read_recording(&args.file)?;
    let hob = recording.pick_hob(args.hob.as_deref())?;
    let scenes = hobtwin::scene::Scene::load_dir(&args.scene_dir)?;
    anyhow::ensure!(
        scenes.contains_key(&args.default_scene),
        "--default-scene '{}' is not in {}",
        args.default_scene,
        args.scene_dir.display()
    );
    let context = DriverContext {
        scenes: std::sync::Arc::new(scenes),
        default_scene: args.default_scene.clone(),
        input: InputChoice::Auto,
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: Some(args.forecast_interval),
        forecasts: None,
        late_forecasts: LateForecasts::Wait,
    };
    let source = args.file.display().to_string();
    let recorded = tokio::task::block_in_place(|| {
        hobtwin::view::recorded::Recorded::replay(
            &recording,
            &hob,
            &args.prefix,
            &source,
            &context,
            crate::progress(format!("replaying hob {hob}")),
        )
    });
    crate::end_progress();
    anyhow::ensure!(
        !recorded.is_empty(),
        "{}: hob '{hob}' has no steps of a placed product to show",
        args.file.display()
    );
    let (steps, duration_s) = (recorded.len(), recorded.duration_s());
    let view = hobtwin::view::start_recorded(recorded, &args.http).await?;
    eprintln!(
        "view: {source}, hob {hob}, {steps} steps over {duration_s:.0} s; open {} in a browser; Ctrl-C to stop",
        view.url
    );
    shutdown_signal().await;
    Ok(view.stop().await?)
}
