//! The `hobtwin` command line.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use hobtwin::bench::{markdown_table, refinement_study};
use hobtwin::scene::{Integrator, Refinement, Scene};
use hobtwin::simulate::{simulate, write_csv, write_fields_csv, Summary};
use hobtwin::solver::LinearSolverKind;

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
    /// Fit scene parameters to target outcomes (bounded Nelder–Mead) and report the fit and
    /// the sensitivities of every target to every parameter.
    Calibrate(CalibrateArgs),
    /// Simulate a scene offline: preheat, place the product, cook for the scene's duration.
    Simulate {
        /// Scene file (TOML), e.g. twin-config/burger-f2.toml.
        #[arg(long)]
        scene: PathBuf,
        /// Write a row every output interval (5 s by default) to this CSV file.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write the last row, cost figures, energy balance and the parsed scene as JSON.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// Write the final nodal fields (position, temperature, water) as CSV.
        #[arg(long)]
        fields: Option<PathBuf>,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Refinement study and timing: wall time per cook against the probes' error relative to the
    /// finest level.
    Bench {
        /// Scenes to study (default: the b1-f2 verification scene and burger-f2).
        #[arg(long = "scene")]
        scenes: Vec<PathBuf>,
        /// Refinement factors (elements per direction and 1/Δt), ascending; the last is the reference.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 2.0, 4.0])]
        factors: Vec<f64>,
        /// Timed repeats per level (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Levels whose first run takes longer than this (s) are run only once.
        #[arg(long, default_value_t = 5.0)]
        max_timed_s: f64,
        /// Also write the tables as Markdown to this file.
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Refine the mesh, the time step, or both.
        #[arg(long, value_enum, default_value_t = Refinement::Both)]
        refine: Refinement,
        /// Study each of these integrators; errors are measured against the finest level of the
        /// first one (default: the scene's own integrator).
        #[arg(long, value_delimiter = ',')]
        integrators: Vec<Integrator>,
    },
}

/// Arguments of `calibrate`.
#[derive(clap::Args)]
struct CalibrateArgs {
    /// Calibration file (TOML): the scene, the parameters with their ranges, the targets.
    #[arg(long)]
    config: PathBuf,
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

/// Numerical settings that override the scene's.
#[derive(clap::Args)]
struct Overrides {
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
    coupling: Option<hobtwin::scene::Coupling>,
}

impl Overrides {
    fn apply(&self, scene: Scene) -> Result<Scene> {
        let mut scene = match self.refine {
            Some(f) if f.is_finite() && f > 0.0 => scene.refined(f),
            Some(f) => anyhow::bail!("--refine must be a positive number (got {f})"),
            None => scene,
        };
        if let Some(i) = self.integrator {
            scene.time.integrator = i;
        }
        if let Some(k) = self.linear_solver {
            scene.time.linear_solver = k;
        }
        if let Some(c) = self.coupling {
            scene.time.coupling = c;
        }
        let problems = scene.validate();
        anyhow::ensure!(
            problems.is_empty(),
            "the overrides make the scene invalid: {}",
            problems
                .iter()
                .map(|p| format!("{}: {}", p.key, p.reason))
                .collect::<Vec<_>>()
                .join("; ")
        );
        Ok(scene)
    }
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Calibrate(args) => run_calibrate(args),
        Command::Simulate {
            scene,
            csv,
            summary,
            fields,
            overrides,
        } => run_simulate(scene, csv, summary, fields, overrides),
        Command::Bench {
            scenes,
            factors,
            repeats,
            max_timed_s,
            markdown,
            integrators,
            refine,
        } => run_bench(scenes, factors, repeats, max_timed_s, markdown, integrators, refine),
    }
}

fn run_simulate(
    scene_path: PathBuf,
    csv: Option<PathBuf>,
    summary: Option<PathBuf>,
    fields: Option<PathBuf>,
    overrides: Overrides,
) -> Result<()> {
    let scene = overrides.apply(Scene::load(&scene_path)?)?;
    let interactive = std::io::stderr().is_terminal();
    let sim = simulate(&scene, |fraction| {
        if interactive {
            eprint!("\r  simulating {}: {:>3.0} %", scene.name, 100.0 * fraction);
        }
    })
    .with_context(|| format!("simulating scene '{}'", scene_path.display()))?;
    if interactive {
        eprintln!();
    }
    if let Some(path) = &csv {
        let mut out = BufWriter::new(File::create(path).with_context(|| format!("creating {}", path.display()))?);
        write_csv(&sim.rows, &mut out)
            .and_then(|_| out.flush())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &fields {
        let mut out = BufWriter::new(File::create(path).with_context(|| format!("creating {}", path.display()))?);
        write_fields_csv(&sim.final_fields, &mut out)
            .and_then(|_| out.flush())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &summary {
        let text = serde_json::to_string_pretty(&Summary::new(&sim, &scene))?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    let last = sim.rows.last().expect("at least one row");
    let e = &sim.energy_balance;
    let mut report = String::new();
    use std::fmt::Write as _;
    writeln!(
        report,
        "scene {} ({}): {} unknowns, {} steps, {} Newton iterations, wall {:.3} s",
        scene.name,
        scene_path.display(),
        sim.unknowns,
        sim.steps,
        sim.newton_iterations,
        sim.wall_time_s
    )?;
    writeln!(
        report,
        "  preheat {:.1} s, then {:.0} s cooking",
        sim.preheat_s, last.t_s
    )?;
    writeln!(
        report,
        "  at t = {:.0} s: pan sensor {:.2} °C, core {:.2} °C, z2mm {:.2} °C, top {:.2} °C",
        last.t_s, last.pan_sensor_c, last.core_c, last.z2mm_c, last.top_c
    )?;
    writeln!(
        report,
        "  energy since placement: hob {:.2} kJ, absorbed by product {:.2} kJ",
        last.energy_j / 1e3,
        last.absorbed_energy_j / 1e3
    )?;
    writeln!(
        report,
        "  energy since switch-on: supplied {:.2} kJ = stored {:.2} kJ (pan {:.2}, product {:.2}) + air {:.2} kJ + evaporation {:.2} kJ + drip {:.2} kJ; residual {:.2e} of supplied",
        e.supplied_j / 1e3,
        (e.stored_pan_j + e.stored_product_j) / 1e3,
        e.stored_pan_j / 1e3,
        e.stored_product_j / 1e3,
        e.lost_to_air_j / 1e3,
        e.evaporation_j / 1e3,
        e.drip_j / 1e3,
        e.residual_fraction
    )?;
    if let Some(w) = &sim.water_balance {
        writeln!(
            report,
            "  water: weight loss {:.2} % (evaporated {:.2} %, dripped {:.2} %); moisture lower/centre/upper {:.2} / {:.2} / {:.2} %; water residual {:.2e}",
            last.weight_loss_pct,
            last.evap_loss_pct,
            last.drip_loss_pct,
            last.moisture_lower_pct,
            last.moisture_center_pct,
            last.moisture_upper_pct,
            w.residual_fraction
        )?;
    }
    emit(&report)
}

fn run_bench(
    scenes: Vec<PathBuf>,
    factors: Vec<f64>,
    repeats: usize,
    max_timed_s: f64,
    markdown: Option<PathBuf>,
    integrators: Vec<Integrator>,
    refine: Refinement,
) -> Result<()> {
    anyhow::ensure!(!factors.is_empty(), "--factors needs at least one refinement factor");
    anyhow::ensure!(
        factors.windows(2).all(|w| w[1] > w[0]) && factors[0] > 0.0,
        "--factors must be positive and ascending (got {factors:?})"
    );
    let scenes = if scenes.is_empty() {
        vec![
            PathBuf::from("twin-config/bench/b1-f2.toml"),
            PathBuf::from("twin-config/burger-f2.toml"),
        ]
    } else {
        scenes
    };
    let mut tables = String::new();
    for path in &scenes {
        let scene = Scene::load(path)?;
        let integrators = if integrators.is_empty() {
            vec![scene.time.integrator]
        } else {
            integrators.clone()
        };
        let mut reference: Option<Vec<hobtwin::simulate::Row>> = None;
        for integrator in integrators {
            let mut scene = scene.clone();
            scene.time.integrator = integrator;
            eprintln!(
                "bench {} with {integrator:?} (factors {factors:?}, {repeats} repeats)",
                path.display()
            );
            let study = refinement_study(
                &scene,
                refine,
                &factors,
                repeats.max(1),
                max_timed_s,
                reference.as_deref(),
                |line| eprintln!("{line}"),
            )?;
            if reference.is_none() {
                reference = study.levels.last().map(|l| l.rows.clone());
            }
            let table = markdown_table(&study);
            emit(&format!("{table}\n"))?;
            tables.push_str(&table);
            tables.push('\n');
        }
        if scene.mechanics.is_some() {
            eprintln!(
                "bench {}: with and without mechanics, {repeats} repeats each",
                path.display()
            );
            let cost = hobtwin::bench::mechanics_cost(&scene, repeats)?;
            let table = format!(
                "| {} at ×1 | with mechanics (median, s) | without (median, s) | ratio | mechanics solves | Newton its |\n|---|---|---|---|---|---|\n| | {:.4} | {:.4} | {:.3} | {} | {} |\n",
                scene.name,
                cost.with_s,
                cost.without_s,
                cost.with_s / cost.without_s,
                cost.solves,
                cost.iterations
            );
            emit(&format!("{table}\n"))?;
            tables.push_str(&table);
            tables.push('\n');
        }
    }
    if let Some(path) = markdown {
        std::fs::write(&path, tables).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`| head`) ends the output quietly instead of panicking.
fn emit(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let (mut config, scene) = hobtwin::calibrate::CalibrationConfig::load(&args.config)?;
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
    let result = hobtwin::calibrate::calibrate(&config, &scene, |line| eprintln!("{line}"));
    let mut report = hobtwin::calibrate::report(&config, &result);
    if args.profile > 0 {
        eprintln!(
            "profiles: {} parameters x {} values",
            config.parameters.len(),
            args.profile.max(2)
        );
        let profiles = hobtwin::calibrate::profile(&config, &scene, &result, args.profile, |line| eprintln!("{line}"));
        report.push('\n');
        report.push_str(&hobtwin::calibrate::profile_report(&config, &profiles));
    }
    emit(&format!(
        "#### Calibration of {} ({})\n\n{report}",
        scene.name,
        args.config.display()
    ))?;
    if let Some(path) = args.markdown {
        std::fs::write(&path, report).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
