//! `bench estimation`: emulated cooks of products drawn from the scene's prior, each followed by
//! the nominal twin and by the estimating one (issue #24), against the emulated truth.
//!
//! Per cook: the emulator cooks product `seed` of the prior (its 2D twin with the simulated pan
//! and the hob's control) well past the scene's duration, so the truth's core reaches the target;
//! the nominal twin (2D, the scene as told, on the measured pan) and the [`Estimator`] follow its
//! samples to the scene's duration. Measured: the core's RMSE of both from `from_s` on, the
//! estimate's 90 % interval's coverage of the truth every 30 s from `from_s`, the forecasts of the
//! core reaching the target made at 180 and 300 s against the truth's time, the parameters' errors
//! at 120 s, and the estimator's wall time.

use std::time::Instant;

use crate::estimation::{Estimator, EstimatorConfig};
use crate::live::emulator::{EmulatorConfig, HobEmulator, SentSample};
use crate::live::LiveError;
use crate::physics::material::ZERO_CELSIUS_K;
use crate::scene::{ProductDraw, Scene};
use crate::twin::{Inputs, Twin, TwinError};

/// What the benchmark runs.
#[derive(Debug, Clone)]
pub struct EstimationBenchConfig {
    /// The nominal scene (with `[estimation.prior]`).
    pub scene: Scene,
    /// Pan objective (°C); the scene's otherwise.
    pub target_c: Option<f64>,
    pub cooks: usize,
    pub first_seed: u64,
    pub noise_k: f64,
    /// Core temperature whose arrival is forecast (°C).
    pub core_target_c: f64,
    /// The truth cooks this long past placement (s), so its core gets to the target.
    pub truth_duration_s: f64,
    /// RMSE and coverage from this time since placement (s).
    pub from_s: f64,
    pub estimator: EstimatorConfig,
    /// Parallel threads.
    pub threads: usize,
    /// The emulated hob has a food probe at the core, which the estimator reads.
    pub probe: bool,
    /// Parameters (indices into `ProductPrior::NAMES`) told to both twins: the nominal scene and
    /// the prior take the truth's value of each (the ablation "what if the hob knew it").
    pub known: Vec<usize>,
    /// The emulated hob has a top-surface infrared thermometer, which the estimator reads.
    pub top_ir: bool,
    /// The product is turned over at these times since placement (s, ascending): in the emulated
    /// cook, and in both twins at the first sample at or after each.
    pub flip_at_s: Vec<f64>,
}

/// One cook's figures.
#[derive(Debug, Clone)]
pub struct CookResult {
    pub seed: u64,
    pub truth: ProductDraw,
    pub rmse_nominal_c: f64,
    pub rmse_estimate_c: f64,
    /// Coverage samples inside the 90 % interval, and their number.
    pub covered: (usize, usize),
    /// Mean width of the 90 % interval over the coverage samples (K).
    pub mean_width_k: f64,
    /// The truth's core reaching the target (s since placement).
    pub truth_time_s: Option<f64>,
    /// Forecasts made at 180 s and 300 s: estimating [mean, low, high] and nominal.
    pub forecast: [Option<[f64; 3]>; 2],
    pub nominal_forecast: [Option<f64>; 2],
    /// Estimated parameters at 120 s: (mean, std) per parameter.
    pub at_120s: Vec<(f64, f64)>,
    /// Truth core at 300 and 600 s (°C), for the prior's spread.
    pub truth_core_c: [f64; 2],
    /// The estimator's wall time (s) over the cooking seconds it followed.
    pub estimator_wall_s: f64,
    pub followed_s: f64,
    pub fits: usize,
    /// The observation model's relative residuals at the truth (–): its structural error.
    pub model_residuals: Vec<f64>,
    /// The top-surface readings' residuals at the truth (K), with a top thermometer.
    pub top_residuals_k: Vec<f64>,
    /// At each coverage check: the truth's core less what a column of the true product,
    /// corrected as the estimate is, would say (K) — the structural error `column_error_k`
    /// stands for.
    pub column_residuals_k: Vec<f64>,
}

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("cook {seed}: {source}")]
    Twin { seed: u64, source: TwinError },
    #[error("cook {seed}: {source}")]
    Emulator { seed: u64, source: LiveError },
}

/// The emulated cook: its samples, placement (s), product and probe depth (m).
type Truth = (Vec<SentSample>, f64, ProductDraw, Option<f64>);

fn truth_of(config: &EstimationBenchConfig, seed: u64) -> Result<Truth, BenchError> {
    let mut scene = config.scene.clone();
    scene.duration_s = config.truth_duration_s.max(scene.duration_s);
    let emulator = EmulatorConfig {
        target_c: config.target_c,
        noise_k: config.noise_k,
        seed: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).max(1),
        vary: Some(seed),
        probe: config.probe,
        top_ir: config.top_ir,
        flip_at_s: config.flip_at_s.clone(),
        ..EmulatorConfig::new(scene.clone(), "bench")
    };
    let mut hob = HobEmulator::new(&emulator).map_err(|source| BenchError::Emulator { seed, source })?;
    while hob
        .sample()
        .map_err(|source| BenchError::Emulator { seed, source })?
        .is_some()
    {
        hob.advance(emulator.sample_interval_s)
            .map_err(|source| BenchError::Emulator { seed, source })?;
    }
    let draw = scene
        .estimation
        .as_ref()
        .expect("the emulator checked the prior")
        .prior
        .draw(seed);
    let placed = hob.report().placed_at_s.unwrap_or(0.0);
    let depth = hob.report().probe_depth_m;
    Ok((hob.into_report().samples, placed, draw, depth))
}

/// The scene the twins are told: the nominal one with the `known` parameters of `truth` in it, and
/// its prior collapsed to them.
fn told_scene(scene: &Scene, truth: &ProductDraw, known: &[usize]) -> Scene {
    if known.is_empty() {
        return scene.clone();
    }
    let mut nominal = ProductDraw::nominal(scene).to_array();
    let values = truth.to_array();
    for &k in known {
        nominal[k] = values[k];
    }
    let mut told = ProductDraw::from_array(nominal).apply(scene);
    // A known contact factor goes into the conductance itself (the scene has no factor).
    told.contact.conductance_w_m2k = scene.contact.conductance_w_m2k.map(|h| h * nominal[2]);
    told.estimation = scene.estimation.clone();
    let prior = &mut told.estimation.as_mut().expect("the emulator checked the prior").prior;
    let mut ranges = prior.ranges();
    for &k in known {
        ranges[k] = [values[k], values[k]];
    }
    if known.contains(&2) {
        ranges[2] = [1.0, 1.0];
    }
    *prior = crate::scene::ProductPrior::from_ranges(ranges);
    told
}

/// The time (s since placement) the series first reaches `target`, linear between samples.
fn crossing(samples: &[(f64, f64)], target: f64) -> Option<f64> {
    samples.windows(2).find_map(|w| {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        (v0 < target && v1 >= target).then(|| t0 + (target - v0) / (v1 - v0) * (t1 - t0))
    })
}

/// One cook.
pub fn cook(config: &EstimationBenchConfig, seed: u64) -> Result<CookResult, BenchError> {
    let twin_err = |source| BenchError::Twin { seed, source };
    let (samples, placed_s, truth, probe_depth_m) = truth_of(config, seed)?;
    let end_s = placed_s + config.scene.duration_s;
    let truth_series: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.source_time_s >= placed_s - 1e-9)
        .map(|s| (s.source_time_s - placed_s, s.core_c))
        .collect();
    let at = |t: f64| {
        truth_series
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .map_or(f64::NAN, |s| s.1)
    };
    let told = told_scene(&config.scene, &truth, &config.known);
    let mut estimator = Estimator::new(&told, config.estimator.clone()).map_err(twin_err)?;
    let mut nominal: Option<Twin> = None;
    let (mut se_nominal, mut se_estimate, mut n) = (0.0, 0.0, 0usize);
    let (mut covered, mut checks, mut width) = (0usize, 0usize, 0.0);
    let mut forecast = [None, None];
    let mut nominal_forecast = [None, None];
    let mut at_120s = Vec::new();
    let mut wall = 0.0;
    let mut last_clock = None;
    let mut next_check = config.from_s;
    // At each check: the members' step count, the nominal 2D twin's core and the truth's (°C).
    let mut checked = Vec::new();
    let mut flips = config.flip_at_s.iter().peekable();
    for s in samples.iter().take_while(|s| s.source_time_s <= end_s + 1e-9) {
        let clock = s.source_time_s;
        let started = Instant::now();
        if nominal.is_none() && clock >= placed_s - 1e-9 {
            estimator.place().map_err(twin_err)?;
            let mut twin = Twin::new(told.with_measured_pan(s.pan_c)).map_err(twin_err)?;
            twin.place_product().map_err(twin_err)?;
            nominal = Some(twin);
        }
        if let (Some(probe_c), Some(depth_m)) = (s.probe_c, probe_depth_m) {
            estimator.add_probe(probe_c, depth_m);
        }
        if let Some(top_c) = s.top_c {
            estimator.add_top_surface(top_c);
        }
        estimator.add_sample(clock, s.pan_c, s.power_w).map_err(twin_err)?;
        wall += started.elapsed().as_secs_f64();
        let Some(twin) = nominal.as_mut() else {
            last_clock = Some(clock);
            continue;
        };
        if let Some(last) = last_clock.filter(|&l| clock - l > 1e-9 && l >= placed_s - 1e-9) {
            let inputs = Inputs {
                pan_temperature_k: Some(s.pan_c + ZERO_CELSIUS_K),
                ..Inputs::default()
            };
            twin.step(clock - last, &inputs).map_err(twin_err)?;
        }
        last_clock = Some(clock);
        let since = clock - placed_s;
        // The emulator turned its product at this sample (after the step that reached it).
        if flips.next_if(|&&f| since >= f - 1e-9).is_some() {
            twin.flip_product().map_err(twin_err)?;
            let started = Instant::now();
            estimator.flip().map_err(twin_err)?;
            wall += started.elapsed().as_secs_f64();
        }
        let twin_core = twin.outputs().core_c;
        let started = Instant::now();
        let estimate = estimator.estimate(Some(twin_core));
        wall += started.elapsed().as_secs_f64();
        let Some(e) = estimate else { continue };
        if since >= config.from_s - 1e-9 {
            se_nominal += (twin_core - s.core_c).powi(2);
            se_estimate += (e.core_c - s.core_c).powi(2);
            n += 1;
        }
        if since >= next_check - 1e-9 {
            next_check += 30.0;
            checks += 1;
            width += e.core_high_c - e.core_low_c;
            if (e.core_low_c..=e.core_high_c).contains(&s.core_c) {
                covered += 1;
            }
            checked.push((estimator.member_steps(), twin_core, s.core_c));
        }
        if at_120s.is_empty() && since >= 120.0 - 1e-9 {
            at_120s = e.parameters.iter().map(|p| (p.mean, p.std)).collect();
        }
        for (k, made_at) in [180.0, 300.0].into_iter().enumerate() {
            if forecast[k].is_none() && nominal_forecast[k].is_none() && since >= made_at - 1e-9 {
                let started = Instant::now();
                forecast[k] = estimator
                    .forecast_core(config.core_target_c, config.truth_duration_s)
                    .map_err(twin_err)?;
                wall += started.elapsed().as_secs_f64();
                nominal_forecast[k] = estimator
                    .forecast_nominal(config.core_target_c, config.truth_duration_s)
                    .map_err(twin_err)?;
            }
        }
    }
    let followed_s = last_clock.map_or(0.0, |c| c - placed_s);
    let model_residuals = estimator.model_residuals(&truth).map_err(twin_err)?;
    let top_residuals_k = estimator.top_residuals_k(&truth).map_err(twin_err)?;
    let steps: Vec<usize> = checked.iter().map(|c| c.0).collect();
    let true_column = estimator.column_core_c(&truth, &steps).map_err(twin_err)?;
    let nominal_column = estimator
        .column_core_c(&ProductDraw::nominal(&told), &steps)
        .map_err(twin_err)?;
    let column_residuals_k = checked
        .iter()
        .zip(true_column.iter().zip(&nominal_column))
        .map(|(&(_, twin_core, truth_core), (column, nominal))| truth_core - (column + twin_core - nominal))
        .collect();
    Ok(CookResult {
        seed,
        truth,
        rmse_nominal_c: (se_nominal / n.max(1) as f64).sqrt(),
        rmse_estimate_c: (se_estimate / n.max(1) as f64).sqrt(),
        covered: (covered, checks),
        mean_width_k: width / checks.max(1) as f64,
        truth_time_s: crossing(&truth_series, config.core_target_c),
        forecast,
        nominal_forecast,
        at_120s,
        truth_core_c: [at(300.0), at(600.0)],
        estimator_wall_s: wall,
        followed_s,
        fits: estimator.stats().fits,
        model_residuals,
        top_residuals_k,
        column_residuals_k,
    })
}

/// Every cook, on `threads` threads; `progress` after each.
pub fn run(
    config: &EstimationBenchConfig,
    progress: impl Fn(&CookResult) + Sync,
) -> Result<Vec<CookResult>, BenchError> {
    let seeds: Vec<u64> = (0..config.cooks as u64).map(|k| config.first_seed + k).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..config.threads.max(1) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&seed) = seeds.get(k) else { break };
                let result = cook(config, seed);
                if let Ok(r) = &result {
                    progress(r);
                }
                results.lock().expect("results lock").push(result);
            });
        }
    });
    let mut out = results
        .into_inner()
        .expect("results lock")
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    out.sort_by_key(|r| r.seed);
    Ok(out)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    crate::studies::bench::median(&mut v)
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    crate::studies::bench::percentile(&v, q)
}

/// The summary table of one condition.
pub fn summary(config: &EstimationBenchConfig, results: &[CookResult]) -> String {
    let mut out = String::new();
    let rmse_nominal: Vec<f64> = results.iter().map(|r| r.rmse_nominal_c).collect();
    let rmse_estimate: Vec<f64> = results.iter().map(|r| r.rmse_estimate_c).collect();
    let halved = results
        .iter()
        .filter(|r| r.rmse_estimate_c <= 0.5 * r.rmse_nominal_c)
        .count();
    let (inside, checks) = results
        .iter()
        .fold((0, 0), |a, r| (a.0 + r.covered.0, a.1 + r.covered.1));
    let width = median(results.iter().map(|r| r.mean_width_k).collect());
    let spread = |k: usize| {
        let v: Vec<f64> = results.iter().map(|r| r.truth_core_c[k]).collect();
        quantile(v.clone(), 0.95) - quantile(v, 0.05)
    };
    let cores_s: f64 = results.iter().map(|r| r.estimator_wall_s).sum::<f64>()
        / results.iter().map(|r| r.followed_s).sum::<f64>().max(1e-9);
    let known: Vec<&str> = config
        .known
        .iter()
        .map(|&k| crate::scene::ProductPrior::NAMES[k])
        .collect();
    out += &format!(
        "{}: {} cooks (seeds {}..), noise {} K, RMSE and coverage from {} s to {} s{}\n",
        config.scene.name,
        results.len(),
        config.first_seed,
        config.noise_k,
        config.from_s,
        config.scene.duration_s,
        if known.is_empty() {
            String::new()
        } else {
            format!("; told the truth's {}", known.join(", "))
        }
    );
    if !config.flip_at_s.is_empty() {
        let at: Vec<String> = config.flip_at_s.iter().map(|t| format!("{t} s")).collect();
        out += &format!("  turned over at {}\n", at.join(", "));
    }
    if config.probe {
        out += "  with a food probe at the core\n";
    }
    if config.top_ir {
        out += "  with a top-surface infrared thermometer\n";
    }
    out += &format!(
        "  core RMSE: nominal median {:.2} °C, estimating median {:.2} °C (ratio of medians {:.2}); at most half the nominal's in {halved}/{} cooks\n",
        median(rmse_nominal.clone()),
        median(rmse_estimate.clone()),
        median(rmse_estimate) / median(rmse_nominal).max(1e-12),
        results.len()
    );
    out += &format!(
        "  90 % interval: contains the truth {:.1} % of {checks} checks; median width {width:.2} K against the truth's 5–95 % spread over the cooks {:.2} K (300 s) and {:.2} K (600 s)\n",
        100.0 * inside as f64 / checks.max(1) as f64,
        spread(0),
        spread(1)
    );
    for (k, made_at) in [180, 300].into_iter().enumerate() {
        let rel = |pick: &dyn Fn(&CookResult) -> Option<f64>| -> (Vec<f64>, usize) {
            let v: Vec<f64> = results
                .iter()
                .filter_map(|r| Some((pick(r)? - r.truth_time_s?).abs() / r.truth_time_s?))
                .collect();
            let n = v.len();
            (v, n)
        };
        let (est, n_est) = rel(&|r| r.forecast[k].map(|f| f[0]));
        let (nom, n_nom) = rel(&|r| r.nominal_forecast[k]);
        let reached = results.iter().filter(|r| r.truth_time_s.is_some()).count();
        out += &format!(
            "  forecast of the core reaching {} °C made at {made_at} s: estimating |error| median {:.1} %, 90th pct {:.1} % ({n_est}/{reached} cooks); nominal median {:.1} %, 90th pct {:.1} % ({n_nom})\n",
            config.core_target_c,
            100.0 * median(est.clone()),
            100.0 * quantile(est, 0.9),
            100.0 * median(nom.clone()),
            100.0 * quantile(nom, 0.9),
        );
    }
    let names = crate::scene::ProductPrior::NAMES;
    let mut line = String::from("  parameters at 120 s, |error| relative to the truth, median (worst cook):");
    for (k, name) in names.iter().enumerate() {
        let errs: Vec<f64> = results
            .iter()
            .filter_map(|r| {
                let truth = r.truth.to_array()[k];
                r.at_120s
                    .get(k)
                    .map(|(m, _)| (m - truth).abs() / truth.abs().max(1e-12))
            })
            .collect();
        let worst = errs.iter().copied().fold(0.0, f64::max);
        line += &format!(" {name} {:.1} % ({:.1} %)", 100.0 * median(errs), 100.0 * worst);
    }
    out += &line;
    out += "\n";
    let residuals: Vec<f64> = results
        .iter()
        .flat_map(|r| r.model_residuals.iter().map(|v| v.abs()))
        .collect();
    out += &format!(
        "  the observation model at the truth: |relative residual| RMS {:.2} %, median {:.2} %, 90th pct {:.2} % (the estimator assumed {:.2} %)\n",
        100.0 * (residuals.iter().map(|v| v * v).sum::<f64>() / residuals.len().max(1) as f64).sqrt(),
        100.0 * median(residuals.clone()),
        100.0 * quantile(residuals, 0.9),
        100.0 * config.estimator.model_error_fraction
    );
    if config.top_ir {
        let top: Vec<f64> = results.iter().flat_map(|r| r.top_residuals_k.iter().copied()).collect();
        let mean = top.iter().sum::<f64>() / top.len().max(1) as f64;
        out += &format!(
            "  the top-surface readings at the truth: residual RMS {:.2} K, mean {mean:+.2} K, 90th pct |·| {:.2} K (the estimator assumed σ {:.2} K)\n",
            (top.iter().map(|v| v * v).sum::<f64>() / top.len().max(1) as f64).sqrt(),
            quantile(top.iter().map(|v| v.abs()).collect(), 0.9),
            config.estimator.top_noise_k
        );
    }
    out += &format!(
        "  its autocorrelation:{}\n",
        autocorrelation(results, |r| &r.model_residuals)
    );
    let column: Vec<f64> = results
        .iter()
        .flat_map(|r| r.column_residuals_k.iter().copied())
        .collect();
    out += &format!(
        "  a column of the true product, corrected as the estimate is, against the truth's core at the checks: RMS {:.2} K, mean {:+.2} K, 90th pct |·| {:.2} K (the estimator assumed σ {:.2} K)\n",
        (column.iter().map(|v| v * v).sum::<f64>() / column.len().max(1) as f64).sqrt(),
        column.iter().sum::<f64>() / column.len().max(1) as f64,
        quantile(column.iter().map(|v| v.abs()).collect(), 0.9),
        config.estimator.column_error_k
    );
    if config.top_ir {
        out += &format!(
            "  the top readings' autocorrelation:{}\n",
            autocorrelation(results, |r| &r.top_residuals_k)
        );
    }
    out += &format!(
        "  cost: the estimator used {:.2} % of one core per hob ({} fits per cook median)\n",
        100.0 * cores_s,
        median(results.iter().map(|r| r.fits as f64).collect())
    );
    out
}

/// How long a residual stays alike: its autocorrelation over the cooks by lag (a reading every
/// 10 s), each product's mean over the pairs it has at that lag, so that long lags are not biased
/// low by their fewer pairs.
fn autocorrelation(results: &[CookResult], residuals: impl Fn(&CookResult) -> &Vec<f64>) -> String {
    let mut line = String::new();
    let mut points = Vec::new();
    let square: Vec<f64> = results
        .iter()
        .flat_map(|r| residuals(r).iter().map(|x| x * x))
        .collect();
    let variance = square.iter().sum::<f64>() / square.len().max(1) as f64;
    for lag in [1usize, 3, 6, 12, 24] {
        let pairs: Vec<f64> = results
            .iter()
            .flat_map(|r| {
                let v = residuals(r);
                v.iter().zip(v.iter().skip(lag)).map(|(a, b)| a * b).collect::<Vec<_>>()
            })
            .collect();
        let covariance = pairs.iter().sum::<f64>() / pairs.len().max(1) as f64;
        let rho = covariance / variance.max(1e-300);
        line += &format!(" {rho:.2} at {} s", 10 * lag);
        if rho > 0.0 {
            points.push((10.0 * lag as f64, rho.ln()));
        }
    }
    // ρ(Δt) = (1 − a) e^(−Δt/τ): a least-squares line through ln ρ against the lag.
    if points.len() >= 2 {
        let n = points.len() as f64;
        let (mx, my) = (
            points.iter().map(|p| p.0).sum::<f64>() / n,
            points.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let slope = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / points.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let white = 1.0 - (my - slope * mx).exp();
        line += &format!(
            " (a fit of (1 − a) e^(−Δt/τ): a = {white:.2}, τ = {:.0} s)",
            -1.0 / slope
        );
    }
    line
}

/// A row per cook: the truth's parameters, both RMSEs, the forecasts at 300 s and the truth's time.
pub fn cooks_table(results: &[CookResult]) -> String {
    let mut out = String::from(
        "| seed | T₀ °C | H mm | H_c × | φ_w | losses × | RMSE nominal °C | RMSE estimating °C | covered | at 300 s: forecast s (90 %) | nominal s | truth s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let s = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.0}"));
    for r in results {
        let t = r.truth;
        out += &format!(
            "| {} | {:.1} | {:.1} | {:.2} | {:.3} | {:.2} | {:.2} | {:.2} | {}/{} | {} | {} | {} |\n",
            r.seed,
            t.initial_temperature_c,
            1e3 * t.height_m,
            t.contact_factor,
            t.water_volume_fraction,
            t.pan_loss_factor,
            r.rmse_nominal_c,
            r.rmse_estimate_c,
            r.covered.0,
            r.covered.1,
            r.forecast[1].map_or("–".to_string(), |f| format!("{:.0} ({:.0}–{:.0})", f[0], f[1], f[2])),
            s(r.nominal_forecast[1]),
            s(r.truth_time_s),
        );
    }
    out
}
