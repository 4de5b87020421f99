//! `bench <study>`: the refinement study, work-precision, the stability map, and the benchmarks
//! of the live service, the recorder and the forecast.

use std::path::PathBuf;

use anyhow::{Context, Result};

use hobtwin::scene::{Integrator, Refinement, Scene};
use hobtwin::studies::{
    bench as refinement, forecast_bench, live_bench, record_bench, stability, work_precision as wp,
};
use hobtwin::twin::tier::Tier;

mod estimation;
mod runs;

use runs::*;

use crate::{emit, write_file};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    study: Option<Study>,
    /// Plain `bench` with these options is `bench refinement`.
    #[command(flatten)]
    refinement: RefinementArgs,
}

impl BenchArgs {
    pub fn of(study: Study) -> BenchArgs {
        BenchArgs {
            study: Some(study),
            refinement: RefinementArgs::default(),
        }
    }
}

#[derive(clap::Subcommand)]
pub enum Study {
    /// Refinement study: wall time per cook against the probes' error to the finest level.
    Refinement(RefinementArgs),
    /// Work-precision: for each scene, runs every tier (full, no mechanics, heat only, 1D), with a
    /// simulated and a measured pan, at each mesh level, time step and integrator; times each
    /// (median of repeats) and measures each output's error against the full model on the finest
    /// mesh with the shortest steps; writes the CSV and the SVG diagram and prints the Pareto
    /// front of each output.
    WorkPrecision(WorkPrecisionArgs),
    /// Stability map: cooks a scene with each integrator at each largest step and pan setpoint,
    /// counts the retried and failed steps and the held shapes, and measures the probes' error
    /// against a reference at the same setpoint with far shorter steps.
    Stability(StabilityArgs),
    /// Live benchmark: how many burgers one process keeps in real time (one step per second) and
    /// the latency from a pan sample to the prediction that used it.
    Live(LiveArgs),
    /// Recorder benchmark: messages per second published to a recorder in this process, and how
    /// many it received and wrote (count in = count written).
    Record(RecordArgs),
    /// Forecast benchmark: one doneness forecast's wall time and share of a core; `--states`.
    Forecast(ForecastArgs),
    /// Estimation benchmark: emulated cooks of products drawn from the scene's prior, each
    /// followed by the nominal twin and by the estimating one; core RMSE against the emulated
    /// truth, the 90 % intervals' coverage, the forecasts of the core's arrival, the parameters
    /// and the estimator's cost.
    Estimation(estimation::EstimationArgs),
}

#[derive(clap::Args, Default)]
pub struct RefinementArgs {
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
}

#[derive(clap::Args)]
pub struct WorkPrecisionArgs {
    /// Scenes to sweep.
    #[arg(long, value_delimiter = ',', default_values_t = vec![
        "twin-config/burger-f2.toml".to_string(),
        "twin-config/burger-f5.toml".to_string(),
        "twin-config/gel-f2.toml".to_string(),
    ])]
    scenes: Vec<String>,
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = Tier::ALL.to_vec())]
    tiers: Vec<Tier>,
    /// Elements per direction relative to the scene.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.5, 0.75, 1.0, 1.5, 2.0])]
    mesh: Vec<f64>,
    /// 1/Δt relative to the scene.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.5, 1.0, 2.0])]
    time: Vec<f64>,
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![Integrator::Bdf2, Integrator::BackwardEuler])]
    integrators: Vec<Integrator>,
    /// Also sweep the measured-pan mode (the live twin's), driven by the reference's pan sensor.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    measured_pan: bool,
    /// The reference: the full model at this mesh factor and time factor.
    #[arg(long, default_value_t = 3.0)]
    reference_mesh: f64,
    #[arg(long, default_value_t = 4.0)]
    reference_time: f64,
    /// Timed repeats per run (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Runs slower than this (s) are not repeated.
    #[arg(long, default_value_t = 1.0)]
    max_timed_s: f64,
    #[arg(long, default_value = "docs/work-precision.csv")]
    csv: PathBuf,
    #[arg(long, default_value = "docs/work-precision.svg")]
    svg: PathBuf,
}

#[derive(clap::Args)]
pub struct StabilityArgs {
    #[arg(long, default_value = "twin-config/burger-f2.toml")]
    scene: PathBuf,
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![
        Integrator::BackwardEuler, Integrator::Bdf2, Integrator::CrankNicolson,
    ])]
    integrators: Vec<Integrator>,
    /// Largest steps (s).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.5, 1.0, 2.5, 5.0, 10.0, 30.0])]
    steps: Vec<f64>,
    /// The hob's objective pan temperatures (°C).
    #[arg(long, value_delimiter = ',', default_values_t = vec![140.0, 200.0, 250.0, 300.0])]
    setpoints: Vec<f64>,
    /// The reference's largest step is the shortest of `--steps` divided by this.
    #[arg(long, default_value_t = 4.0)]
    reference_refinement: f64,
    /// Also write the map as Markdown here.
    #[arg(long)]
    markdown: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct LiveArgs {
    /// Numbers of burgers (hobs) to try.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 100, 400])]
    hobs: Vec<usize>,
    /// Doneness forecast intervals to try (s of each hob's time); 0: no forecasts.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 5.0])]
    forecasts: Vec<f64>,
    /// Wall seconds measured per run, after the warm-up.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Wall seconds over which the burgers are placed, spread evenly (a fleet's cooks do not all
    /// start at once; a just-placed burger takes short first steps).
    #[arg(long, default_value_t = 10.0)]
    warmup: f64,
    /// Model step (s); the service runs in real time.
    #[arg(long, default_value_t = 1.0)]
    step: f64,
    /// The burger scenes (tiers) to try.
    #[arg(long, value_delimiter = ',', default_values_t = vec!["twin-config/burger-f2.toml".to_string()])]
    scene: Vec<String>,
    /// Web viewers to try: each watches one hob's page stream (section included) through the
    /// view the run serves; 0: no view at all.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0])]
    viewers: Vec<usize>,
    /// The messages' paths to try, side by side: `in-process` (one session), `router` (through a
    /// router over plain TCP) or `secured` (through the recipe's router: mutual TLS, user/password
    /// and access control, with throwaway certificates; needs bash and openssl).
    #[arg(long, value_delimiter = ',', default_values_t = vec!["in-process".to_string()])]
    route: Vec<String>,
    /// The secured route's recipe: router.json5, service.json5, hob1.json5, make-test-certs.sh.
    #[arg(long, default_value = "twin-config/zenoh")]
    recipe: PathBuf,
    /// Run a routed run's router in this process (its work then counts in the CPU figure) instead
    /// of a `hobtwin router` process of its own, as deployed.
    #[arg(long)]
    router_in_process: bool,
    /// Also write the table as Markdown to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct RecordArgs {
    /// Publication rates to try (messages per second), one run each.
    #[arg(long, value_delimiter = ',', default_values_t = vec![10_000, 20_000, 50_000])]
    rates: Vec<u64>,
    /// Seconds of publishing per run.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Hobs the messages are spread over (one pan-temperature topic each).
    #[arg(long, default_value_t = 100)]
    hobs: usize,
    /// Also write the table as Markdown to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct ForecastArgs {
    /// The product scene.
    #[arg(long, default_value = "twin-config/burger-f2.toml")]
    scene: PathBuf,
    /// Time since placement at which the forecasts are made (s).
    #[arg(long, default_value_t = 120.0)]
    at: f64,
    /// Pan temperature the twin is driven with and the forecast holds (°C).
    #[arg(long, default_value_t = 137.0)]
    pan: f64,
    /// Timed forecasts (the median is reported).
    #[arg(long, default_value_t = 7)]
    repeats: usize,
    /// Turn the product over at these times since placement (s), before `--at`.
    #[arg(long, value_delimiter = ',')]
    flip_at: Vec<f64>,
    /// Instead of one state: the 21 states the engines are compared on (F2, F5, burger, gel,
    /// before and after a turn, resting; shipped scenes from `--scenes-dir`), a row each.
    #[arg(long)]
    states: bool,
    /// Where the shipped scenes are, for `--states`.
    #[arg(long, default_value = "twin-config")]
    scenes_dir: PathBuf,
    /// Also write the `--states` table as Markdown to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// With `--states`: the product's elements along r instead of each scene's.
    #[arg(long)]
    radial_elements: Option<usize>,
    /// With `--radial-elements`: the ratio of the largest element along r to the one at the side.
    #[arg(long, default_value_t = 1.0)]
    radial_grading: f64,
    /// With `--radial-elements`: the largest element along r over the one on the axis.
    #[arg(long, default_value_t = 1.0)]
    radial_axis_grading: f64,
    /// With `--states`: also the path engine (`doneness.forecast_path_tolerance_k`) at this
    /// tolerance (K), forecasts due every `forecast_interval_s` from placement; 0: not measured.
    #[arg(long, default_value_t = 0.0)]
    path_tolerance: f64,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    match args.study {
        None => run_refinement(args.refinement),
        Some(Study::Refinement(a)) => run_refinement(a),
        Some(Study::WorkPrecision(a)) => run_work_precision(a),
        Some(Study::Stability(a)) => run_stability(a),
        Some(Study::Live(a)) => {
            let scenes = a.scene.iter().map(Scene::load).collect::<Result<Vec<_>, _>>()?;
            let config = live_bench::LiveBenchConfig {
                hobs: a.hobs,
                forecast_intervals_s: a.forecasts,
                seconds: a.seconds,
                warmup: a.warmup,
                step: a.step,
                viewers: a.viewers,
                routes: a
                    .route
                    .iter()
                    .map(|name| live_bench::Route::parse(name, &a.recipe))
                    .collect::<Result<_, _>>()?,
                router_process: if a.router_in_process {
                    None
                } else {
                    Some(std::env::current_exe().context("finding this binary, to run the bench's router")?)
                },
            };
            let runs =
                crate::runtime()?.block_on(live_bench::run(&scenes, &config, &mut |line| eprintln!("{line}")))?;
            emit(&format!("{}\n\n", live_bench::heading(&config)))?;
            finish(&live_bench::table(&runs), a.markdown)
        }
        Some(Study::Record(a)) => {
            let config = record_bench::RecordBenchConfig {
                rates: a.rates,
                seconds: a.seconds,
                hobs: a.hobs,
            };
            let table = crate::runtime()?.block_on(record_bench::run(&config, &mut |line| eprintln!("{line}")))?;
            finish(&table, a.markdown)
        }
        Some(Study::Estimation(a)) => estimation::run(a),
        Some(Study::Forecast(a)) if a.states => {
            let radial = a.radial_elements.map(|n| (n, a.radial_grading, a.radial_axis_grading));
            let table = forecast_bench::run_set(&a.scenes_dir, a.repeats, radial, a.path_tolerance, &mut |line| {
                eprintln!("{line}")
            })?;
            finish(&table, a.markdown)
        }
        Some(Study::Forecast(a)) => {
            let scene = Scene::load(&a.scene)?;
            emit(&forecast_bench::run(&scene, a.at, a.pan, a.repeats, &a.flip_at)?)
        }
    }
}
