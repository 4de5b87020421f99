//! The `hobtwin` command line: parses the arguments and calls the library. Every command's work
//! is in the library; here are its options, its progress lines and its printed report.

mod bench;
mod emulate;
mod live;
mod sessions;
mod simulate;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "hobtwin",
    version,
    about = "Digital twin of a burger frying in a pan on an induction hob"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Emulator and twin in one process on the embedded peer, with a live view: a burger cooked at
    /// F2 on the emulated hob, the twin following the hob's pan thermocouple (30× by default).
    Demo(live::DemoArgs),
    /// The live twin: a twin per hob, following the hob's pan thermocouple over Zenoh and
    /// publishing its predictions, in step with the wall clock, until Ctrl-C or SIGTERM.
    Serve(live::ServeArgs),
    /// A hob controller emulator: pan, induction and frying-sensor control (Eq. 29) with its own
    /// product, publishing the pan thermocouple and the power over Zenoh.
    Emulate(emulate::EmulateArgs),
    /// A Zenoh router in this process (for a fleet without zenohd), until Ctrl-C or SIGTERM.
    Router {
        /// Endpoint to listen on (default tcp/127.0.0.1:7447, or the configuration file's).
        #[arg(long)]
        listen: Option<String>,
        /// A zenoh configuration file (JSON5), e.g. twin-config/zenoh/router.json5: mutual TLS,
        /// user/password authentication and access control (docs/security.md).
        #[arg(long)]
        zenoh_config: Option<std::path::PathBuf>,
    },
    /// Record Zenoh traffic (the hobs' inputs and the twins' outputs) to an MCAP file, until
    /// Ctrl-C, SIGTERM or --duration; the file is readable up to its last flush if killed.
    Record(sessions::RecordArgs),
    /// Play a recorded session (MCAP) onto Zenoh in log-time order, paced on the wall clock.
    Replay(sessions::ReplayArgs),
    /// Show a recorded session (MCAP) on the web page, with a time slider, play/pause and speed:
    /// the hob's inputs replayed through its twin, as `simulate --replay` does.
    View(sessions::ViewArgs),
    /// Simulate a scene offline: preheat, place the product, cook for the scene's duration; or,
    /// with --replay, run the twin on a recorded session's inputs as fast as it computes.
    Simulate(simulate::SimulateArgs),
    /// Fit scene parameters to target outcomes (bounded Nelder–Mead) and report the fit and
    /// the sensitivities of every target to every parameter.
    Calibrate(simulate::CalibrateArgs),
    /// The studies of run time and error: `bench refinement` (also plain `bench` with its
    /// options), `bench work-precision`, `bench stability`, `bench live`, `bench record`,
    /// `bench forecast`.
    Bench(bench::BenchArgs),
    /// Old name of `bench live`.
    #[command(hide = true)]
    BenchLive(bench::LiveArgs),
    /// Old name of `bench record`.
    #[command(hide = true)]
    BenchRecord(bench::RecordArgs),
    /// Old name of `bench forecast`.
    #[command(hide = true)]
    BenchForecast(bench::ForecastArgs),
}

fn main() -> ExitCode {
    let command = Cli::parse().command;
    match init_logging(&command).and_then(|()| run(command)) {
        Ok(()) => ExitCode::SUCCESS,
        // The message and its causes, never a backtrace: a user-facing tool, not a panic.
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// Log lines go to standard error, except the demo's: its live view is drawn there, so they go to
/// its log file.
fn init_logging(command: &Command) -> Result<()> {
    let logs = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()));
    if let Command::Demo(args) = command {
        if let Some(path) = args.log_file() {
            let file = std::fs::File::create(path)
                .with_context(|| format!("--log: cannot create the demo's log file {}", path.display()))?;
            logs.with_ansi(false).with_writer(std::sync::Mutex::new(file)).init();
            return Ok(());
        }
    }
    logs.with_writer(std::io::stderr).init();
    Ok(())
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Demo(args) => runtime()?.block_on(live::demo(args)),
        Command::Serve(args) => runtime()?.block_on(live::serve(args)),
        Command::Emulate(args) => runtime()?.block_on(emulate::emulate(args)),
        Command::Router { listen, zenoh_config } => runtime()?.block_on(live::router(listen, zenoh_config)),
        Command::Record(args) => runtime()?.block_on(sessions::record(args)),
        Command::Replay(args) => runtime()?.block_on(sessions::replay(args)),
        Command::View(args) => runtime()?.block_on(sessions::view(args)),
        Command::Simulate(args) => simulate::simulate(args),
        Command::Calibrate(args) => simulate::calibrate(args),
        Command::Bench(args) => bench::bench(args),
        Command::BenchLive(args) => bench::bench(bench::BenchArgs::of(bench::Study::Live(args))),
        Command::BenchRecord(args) => bench::bench(bench::BenchArgs::of(bench::Study::Record(args))),
        Command::BenchForecast(args) => bench::bench(bench::BenchArgs::of(bench::Study::Forecast(args))),
    }
}

/// zenoh needs tokio's multi-thread runtime.
fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// Writes to stdout; a closed pipe (`| head`) ends the output quietly instead of panicking.
fn emit(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// Creates `path` and lets `write` fill it, naming the file in any error.
fn write_file(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    write(&mut out)
        .and_then(|_| out.flush())
        .with_context(|| format!("writing {}", path.display()))
}

/// A progress line on a terminal, redrawn in place; nothing when stderr is not one.
fn progress(label: String) -> impl FnMut(f64) {
    use std::io::IsTerminal;
    let interactive = std::io::stderr().is_terminal();
    move |fraction| {
        if interactive {
            eprint!("\r  {label}: {:>3.0} %", 100.0 * fraction);
        }
    }
}

/// Ends a [`progress`] line.
fn end_progress() {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprintln!();
    }
}
