//! `simulate` (a scene offline, or the twin on a recorded session) and `calibrate`.

use std::path::PathBuf;

use anyhow::{Context, Result};

use hobtwin::live::driver::{DriverContext, InputChoice, LateForecasts};
use hobtwin::numerics::solver::LinearSolverKind;
use hobtwin::scene::{Coupling, Integrator, NumericsOverride, Scene};
use hobtwin::sessions::recording::read_recording;
use hobtwin::studies::calibrate::{self, CalibrationConfig};
use hobtwin::studies::simulate::{self as sim, write_csv, write_fields_csv, Summary};

use crate::{emit, end_progress, progress, write_file};

#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Scene file (TOML), e.g. twin-config/burger-f2.toml.
    #[arg(long, required_unless_present = "replay", conflicts_with = "replay")]
    scene: Option<PathBuf>,
    #[command(flatten)]
    replay: OfflineReplayArgs,
    /// Write a row every output interval (5 s by default) to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write the last row, cost figures, energy balance and the parsed scene as JSON.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Write the final nodal fields (position, temperature, water) as CSV.
    #[arg(long)]
    fields: Option<PathBuf>,
    /// Doneness forecasts every this many seconds of cooking (s): with --replay, the scene's
    /// `doneness.forecast_interval_s` (5 s) by default, as `serve`; for a scene, none by default
    /// (each costs about 0.3 s). 0: none.
    #[arg(long)]
    forecast_interval: Option<f64>,
    /// Time integrator.
    #[arg(long)]
    integrator: Option<Integrator>,
    /// Linear solver for the Newton systems.
    #[arg(long)]
    linear_solver: Option<LinearSolverKind>,
    /// Multiply elements per direction and divide time steps by this factor.
    #[arg(long)]
    refine: Option<f64>,
    /// How heat and water are solved together (with moisture).
    #[arg(long)]
    coupling: Option<Coupling>,
}

/// `simulate --replay`.
#[derive(clap::Args)]
struct OfflineReplayArgs {
    /// A recorded session (MCAP): the twin runs on its inputs as `serve` would live.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// The hob whose inputs drive the twin (default: the only hob in the file).
    #[arg(long, requires = "replay")]
    hob: Option<String>,
    /// Write the twin's predictions to this MCAP file (the live topics, log time of the input
    /// that completed each step).
    #[arg(long, requires = "replay")]
    out: Option<PathBuf>,
    /// The recorded keys' prefix (as `serve --prefix`).
    #[arg(long, default_value = "", requires = "replay")]
    prefix: String,
    /// Directory of product scenes, as `serve --scene-dir`.
    #[arg(long, default_value = "twin-config", requires = "replay")]
    scene_dir: PathBuf,
    /// The scene of a `placed` event that names none, as `serve --default-scene`.
    #[arg(long, default_value = "burger-f2", requires = "replay")]
    default_scene: String,
    /// Model step in the hob's time (s), as `serve --step`.
    #[arg(long, default_value_t = 1.0, requires = "replay")]
    step: f64,
    /// What drives the twin, as `serve --input`.
    #[arg(long, value_enum, default_value_t = InputChoice::Auto, requires = "replay")]
    input: InputChoice,
    /// Estimate the product from the hob's pan and power (and a probe or a top-surface thermometer, if recorded), as `serve
    /// --estimate`: turns `[estimation] enabled` on in every scene that has the section.
    #[arg(long, requires = "replay")]
    estimate: bool,
}

pub fn simulate(args: SimulateArgs) -> Result<()> {
    if let Some(f) = args.forecast_interval {
        anyhow::ensure!(
            f.is_finite() && f >= 0.0,
            "--forecast-interval must be a number of seconds ≥ 0 (got {f})"
        );
    }
    match &args.scene {
        Some(path) => simulate_scene(path, &args),
        None => simulate_replay(&args),
    }
}

fn simulate_scene(path: &std::path::Path, args: &SimulateArgs) -> Result<()> {
    let numerics = NumericsOverride {
        integrator: args.integrator,
        linear_solver: args.linear_solver,
        refine: args.refine,
        coupling: args.coupling,
    };
    let scene = Scene::load(path)?.with_numerics(&numerics)?;
    // A scene with an error budget runs the cheapest measured way that meets it.
    let (scene, choice) = hobtwin::twin::tier::choose(&scene, false)
        .with_context(|| format!("choosing how to run '{}'", path.display()))?;
    if let Some(choice) = choice {
        eprintln!("  the error budget is met by: {choice}");
    }
    let run = sim::simulate_with_forecasts(
        &scene,
        args.forecast_interval,
        progress(format!("simulating {}", scene.name)),
    )
    .with_context(|| format!("simulating scene '{}'", path.display()));
    end_progress();
    let run = run?;
    if let Some(csv) = &args.csv {
        write_file(csv, |out| write_csv(&run.rows, out))?;
    }
    if let Some(fields) = &args.fields {
        write_file(fields, |out| write_fields_csv(&run.final_fields, out))?;
    }
    if let Some(summary) = &args.summary {
        let text = serde_json::to_string_pretty(&Summary::new(&run, &scene))?;
        std::fs::write(summary, text + "\n").with_context(|| format!("writing {}", summary.display()))?;
    }
    emit(&sim::report(&run, &scene, &path.display().to_string()))
}

fn simulate_replay(args: &SimulateArgs) -> Result<()> {
    let r = &args.replay;
    let path = r.replay.clone().expect("clap: --scene or --replay");
    let recording = read_recording(&path)?;
    let hob = recording
        .pick_hob(r.hob.as_deref())
        .with_context(|| format!("{}: choosing the hob (--hob)", path.display()))?;
    let mut scenes = Scene::load_dir(&r.scene_dir)?;
    if r.estimate {
        let enabled = hobtwin::scene::enable_estimation(&mut scenes).map_err(|e| anyhow::anyhow!("--estimate: {e}"))?;
        eprintln!("  estimating the product in: {}", enabled.join(", "));
    }
    anyhow::ensure!(
        scenes.contains_key(&r.default_scene),
        "--default-scene '{}' is not in {}",
        r.default_scene,
        r.scene_dir.display()
    );
    anyhow::ensure!(
        r.step.is_finite() && r.step > 0.0,
        "--step must be a positive number of seconds (got {})",
        r.step
    );
    let context = DriverContext {
        scenes: std::sync::Arc::new(scenes),
        default_scene: r.default_scene.clone(),
        input: r.input,
        step_s: r.step,
        models: Default::default(),
        forecast_interval_s: args.forecast_interval,
        // No forecast threads: each step makes the forecast it publishes.
        forecasts: None,
        late_forecasts: LateForecasts::Wait,
    };
    let run = sim::simulate_replay(
        &recording,
        &hob,
        &r.prefix,
        &context,
        progress(format!("replaying hob {hob}")),
    );
    end_progress();
    anyhow::ensure!(run.inputs > 0, "{}: no inputs of hob '{hob}'", path.display());
    let replayed = path.display().to_string();
    if let Some(csv) = &args.csv {
        write_file(csv, |out| write_csv(&run.rows(), out))?;
    }
    if let Some(out) = &r.out {
        run.write_predictions(out, &hob, &r.prefix, &replayed)?;
    }
    emit(&run.report(&replayed, &recording.report.summary(), &hob))
}

/// Arguments of `calibrate`.
#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Calibration file (TOML): the scene, the parameters with their ranges, the targets.
    #[arg(long, required_unless_present = "recording", conflicts_with = "recording")]
    config: Option<PathBuf>,
    /// Instead: fit the product (initial temperature, height, contact, water, pan losses, with their
    /// σ) to a recorded cook that carries a food probe (MCAP), by the estimator of `simulate
    /// --replay --estimate` within the scene's `[estimation.prior]`.
    #[arg(long)]
    recording: Option<PathBuf>,
    /// With --recording: the hob whose cook is fitted (default: the only hob in the file).
    #[arg(long, requires = "recording")]
    hob: Option<String>,
    /// With --recording: the directory of scenes the cook's `placed` event names one of.
    #[arg(long, default_value = "twin-config", requires = "recording")]
    scene_dir: PathBuf,
    /// With --recording: the scene of a `placed` event that names none.
    #[arg(long, default_value = "burger-f2", requires = "recording")]
    default_scene: String,
    /// With --recording: the recorded keys' prefix.
    #[arg(long, default_value = "", requires = "recording")]
    prefix: String,
    /// Also write the report as Markdown to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Override the file's largest number of simulations.
    #[arg(long)]
    max_evaluations: Option<usize>,
    /// After the fit, sweep each parameter over this many values of its whole range (the others
    /// at the best point) and report every target: shows which bands no value in range reaches.
    #[arg(long, default_value_t = 0)]
    profile: usize,
}

pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    let Some(config_path) = args.config.clone() else {
        return calibrate_recording(&args);
    };
    let (mut config, scene) = CalibrationConfig::load(&config_path)?;
    if let Some(n) = args.max_evaluations {
        config.max_evaluations = n;
    }
    eprintln!(
        "calibrating {} ({} parameters, {} targets, at most {} simulations)",
        scene.name,
        config.parameters.len(),
        config.targets.len(),
        config.max_evaluations
    );
    let result = calibrate::calibrate(&config, &scene, |line| eprintln!("{line}"));
    let mut report = calibrate::report(&config, &result);
    if args.profile > 0 {
        eprintln!(
            "profiles: {} parameters x {} values",
            config.parameters.len(),
            args.profile.max(2)
        );
        let profiles = calibrate::profile(&config, &scene, &result, args.profile, |line| eprintln!("{line}"));
        report.push('\n');
        report.push_str(&calibrate::profile_report(&config, &profiles));
    }
    emit(&format!(
        "#### Calibration of {} ({})\n\n{report}",
        scene.name,
        config_path.display()
    ))?;
    if let Some(path) = args.markdown {
        std::fs::write(&path, report).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// `calibrate --recording`.
fn calibrate_recording(args: &CalibrateArgs) -> Result<()> {
    let path = args.recording.clone().expect("clap: --config or --recording");
    let recording = read_recording(&path)?;
    let hob = recording
        .pick_hob(args.hob.as_deref())
        .with_context(|| format!("{}: choosing the hob (--hob)", path.display()))?;
    let scenes = Scene::load_dir(&args.scene_dir)?;
    anyhow::ensure!(
        scenes.contains_key(&args.default_scene),
        "--default-scene '{}' is not in {}",
        args.default_scene,
        args.scene_dir.display()
    );
    eprintln!("fitting the product of hob {hob} to {}", path.display());
    let fit = hobtwin::studies::calibrate_recording::fit_recording(
        &recording,
        &hob,
        &args.prefix,
        scenes,
        &args.default_scene,
    )
    .with_context(|| format!("calibrating to {}", path.display()))?;
    let report = fit.report(&path.display().to_string());
    emit(&report)?;
    if let Some(markdown) = &args.markdown {
        std::fs::write(markdown, &report).with_context(|| format!("writing {}", markdown.display()))?;
    }
    Ok(())
}
