//! `bench estimation`: the estimator against emulated cooks of products drawn from the prior.

use std::path::PathBuf;

use anyhow::Result;

use hobtwin::scene::Scene;
use hobtwin::studies::estimation_bench;

use super::runs::finish;

#[derive(clap::Args)]
pub struct EstimationArgs {
    /// The nominal scenes (with `[estimation.prior]`), one condition each.
    #[arg(long, value_delimiter = ',', default_values_t = vec![
        "twin-config/burger-f2.toml".to_string(),
        "twin-config/burger-f5.toml".to_string(),
    ])]
    scene: Vec<String>,
    /// Emulated cooks per condition (seeds `--seed` onwards).
    #[arg(long, default_value_t = 50)]
    cooks: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Thermocouple noise of the emulated hob, σ (K).
    #[arg(long, default_value_t = 0.2)]
    noise: f64,
    /// Core temperature whose arrival is forecast (°C).
    #[arg(long, default_value_t = 71.1)]
    target: f64,
    /// The truth cooks this long past placement (s), so that its core gets to the target.
    #[arg(long, default_value_t = 2400.0)]
    truth_duration: f64,
    /// RMSE and coverage from this time since placement (s).
    #[arg(long, default_value_t = 180.0)]
    from: f64,
    /// Threads (cooks run in parallel).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Tell both twins the truth's value of these parameters (initial_temperature_c, height_m,
    /// contact_factor, water_volume_fraction, pan_loss_factor): what the estimate would be if the
    /// hob knew them.
    #[arg(long, value_delimiter = ',')]
    known: Vec<String>,
    /// The emulated hob has a food probe at the core (`hob/{id}/probe/temperature`), which the
    /// estimator reads.
    #[arg(long)]
    probe: bool,
    /// The emulated hob has a top-surface infrared thermometer (the top face's mean temperature),
    /// which the estimator reads.
    #[arg(long)]
    top_ir: bool,
    /// Turn the product over at these times since placement (s), in the emulated cook and in both
    /// twins (e.g. `--flip-at 300`); a condition of its own beside the single-sided cooks.
    #[arg(long, value_delimiter = ',')]
    flip_at: Vec<f64>,
    /// Print a row per cook.
    #[arg(long)]
    cooks_table: bool,
    /// Also write the summaries as Markdown to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
}

pub fn run(a: EstimationArgs) -> Result<()> {
    let names = hobtwin::scene::ProductPrior::NAMES;
    let known = a
        .known
        .iter()
        .map(|k| {
            names
                .iter()
                .position(|n| n == k)
                .ok_or_else(|| anyhow::anyhow!("--known: unknown parameter '{k}'; use one of {names:?}"))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut report = String::new();
    for path in &a.scene {
        let scene = Scene::load(path)?;
        let config = estimation_bench::EstimationBenchConfig {
            estimator: hobtwin::estimation::EstimatorConfig {
                thermocouple_noise_k: a.noise.max(0.05),
                ..hobtwin::estimation::EstimatorConfig::for_scene(&scene)
            },
            scene,
            target_c: None,
            cooks: a.cooks,
            first_seed: a.seed,
            noise_k: a.noise,
            core_target_c: a.target,
            truth_duration_s: a.truth_duration,
            from_s: a.from,
            threads: a.threads,
            known: known.clone(),
            probe: a.probe,
            top_ir: a.top_ir,
            flip_at_s: a.flip_at.clone(),
        };
        let done = std::sync::atomic::AtomicUsize::new(0);
        let results = estimation_bench::run(&config, |r| {
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!(
                "{}: cook {k}/{} (seed {}): core RMSE nominal {:.2} °C, estimating {:.2} °C",
                config.scene.name, config.cooks, r.seed, r.rmse_nominal_c, r.rmse_estimate_c
            );
        })?;
        if a.cooks_table {
            report += &estimation_bench::cooks_table(&results);
        }
        report += &estimation_bench::summary(&config, &results);
        report += "\n";
    }
    finish(&report, a.markdown)
}
