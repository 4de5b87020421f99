//! How many burgers one process keeps in real time (one step per second of the hob's clock), with
//! and without doneness forecasts, the latency from a pan sample to the prediction that used it,
//! and the age of the forecasts published (`hobtwin bench live`).
//!
//! The hobs are a fleet's: each publishes two pan samples per second, and their phases are spread
//! evenly over that half second (kitchens do not share a clock), so a step's sample reaches the
//! service at any moment and is stepped as it arrives. The samples and the predictions go within
//! the process, or through a router, plain or secured ([`route`]).

pub mod route;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::live::service::{self, ServeConfig};
use crate::live::session::Running;
use crate::live::{invalid_unless, payload, to_json, LiveError};
use crate::scene::Scene;
use crate::studies::bench::percentile;
pub use route::Route;

/// Seconds between a hob's pan samples.
const SAMPLE_PERIOD_S: f64 = 0.5;

/// The runs of the benchmark: every scene × number of burgers × forecast interval.
#[derive(Debug, Clone)]
pub struct LiveBenchConfig {
    /// Numbers of burgers (hobs) to try.
    pub hobs: Vec<usize>,
    /// Forecast intervals to try (s of the hob's time); 0: no forecasts.
    pub forecast_intervals_s: Vec<f64>,
    /// Wall seconds measured per run, after the warm-up.
    pub seconds: f64,
    /// Wall seconds over which the burgers are placed, spread evenly.
    pub warmup: f64,
    /// Model step (s); the service runs in real time.
    pub step: f64,
    /// Web viewers to try: each reads one hob's event stream from the view the run serves
    /// ([`crate::view`]), as a browser showing that hob would; 0: no view served.
    pub viewers: Vec<usize>,
    /// The paths of the messages to try; each run of the others is made once per route, the
    /// routes innermost (side by side in time, on the same machine load).
    pub routes: Vec<Route>,
    /// The `hobtwin` binary whose `router` command a routed run's router runs as, a process of its
    /// own as deployed; `None`: the router in this process.
    pub router_process: Option<std::path::PathBuf>,
}

/// What one run measured.
#[derive(Debug, Clone)]
pub struct LiveRun {
    pub scene: String,
    /// The messages' path ([`Route::name`]).
    pub route: &'static str,
    pub burgers: usize,
    pub forecast_interval_s: f64,
    /// Predictions (core temperatures) received in the measured seconds.
    pub steps: usize,
    /// Rounds of the service in the measured seconds that took longer than a step period.
    pub overruns: usize,
    /// Wall time of the service's rounds in the measured seconds (ms): p50, p99.
    pub round_ms: [f64; 2],
    /// Pan sample sent → its prediction received (ms): p50, p99, max.
    pub latency_ms: [f64; 3],
    /// Age of the forecast on each doneness message (s of cooking): p50, p99, max; and the
    /// doneness messages that carried none.
    pub forecast_age_s: [f64; 3],
    pub without_forecast: usize,
    /// Forecasts the threads had not made by the step they were due at, over the whole run
    /// (warm-up included); each was published by a later step.
    pub late_forecasts: u64,
    /// CPU time of the process per wall second in the measured seconds (cores).
    pub cpu_cores: f64,
    /// The same for a router in a process of its own (cores).
    pub router_cpu_cores: Option<f64>,
    /// Web viewers attached, the sections the twins drew for them (whole run) and the bytes of
    /// events the viewers received in the measured seconds.
    pub viewers: usize,
    pub sections: u64,
    pub view_bytes: u64,
    /// Mean wall time a section took the service to draw, serialise and publish (ms).
    pub section_ms: f64,
    /// Wall seconds measured.
    pub measured_s: f64,
}

/// Runs the benchmark for each of `scenes`; the runs, in order. `log` gets progress lines.
pub fn run<'a>(
    scenes: &'a [Scene],
    args: &'a LiveBenchConfig,
    log: &'a mut (dyn FnMut(&str) + Send),
) -> Running<'a, Result<Vec<LiveRun>, LiveError>> {
    Box::pin(measure_all(scenes, args, log))
}

async fn measure_all(
    scenes: &[Scene],
    args: &LiveBenchConfig,
    log: &mut (dyn FnMut(&str) + Send),
) -> Result<Vec<LiveRun>, LiveError> {
    invalid_unless!(
        args.seconds > 2.0 * args.step,
        "the measured seconds must cover a few steps"
    );
    invalid_unless!(
        args.forecast_intervals_s.iter().all(|f| f.is_finite() && *f >= 0.0),
        "forecast intervals must be ≥ 0 s (0: none)"
    );
    invalid_unless!(!args.routes.is_empty(), "--route names at least one route");
    let mut runs = Vec::new();
    let mut k = 0;
    invalid_unless!(
        args.hobs.iter().all(|&n| args.viewers.iter().all(|&v| v <= n)),
        "each viewer watches its own hob: --viewers must not exceed --hobs"
    );
    for scene in scenes {
        for &interval in &args.forecast_intervals_s {
            for &n in &args.hobs {
                for &viewers in &args.viewers {
                    for route in &args.routes {
                        log(&format!(
                            "bench live: {} × {n}, forecasts {}, {viewers} viewers, {}, {} s measured after {} s",
                            scene.name,
                            if interval > 0.0 {
                                format!("every {interval} s")
                            } else {
                                "off".into()
                            },
                            route.name(),
                            args.seconds,
                            args.warmup
                        ));
                        let run = measure(scene, n, interval, viewers, route, args, k).await?;
                        log(&row(&run));
                        runs.push(run);
                        k += 1;
                    }
                }
            }
        }
    }
    Ok(runs)
}

/// CPU time of this process so far (s): user and system.
fn cpu_time_s() -> f64 {
    // SAFETY: getrusage fills the struct it is given; it is zeroed plain data.
    unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut usage) != 0 {
            return f64::NAN;
        }
        let secs = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
        secs(usage.ru_utime) + secs(usage.ru_stime)
    }
}

type Sent = Arc<Mutex<HashMap<(usize, u64), Instant>>>;

/// The hob index of `…/twin/h{i}/…`.
fn hob_index(key: &str) -> Option<usize> {
    key.split('/')
        .find_map(|part| part.strip_prefix('h').and_then(|i| i.parse().ok()))
}

/// One run: `n` burgers fed for the warm-up and the measured seconds, forecasts every
/// `forecast_interval_s`, `viewers` of them watched on the web view, the messages on `route`.
async fn measure(
    scene: &Scene,
    n: usize,
    forecast_interval_s: f64,
    viewers: usize,
    route: &Route,
    args: &LiveBenchConfig,
    k: usize,
) -> Result<LiveRun, LiveError> {
    let sessions = route.open(args.router_process.as_deref()).await?;
    let session = &sessions.feeder;
    let prefix = route.prefix(k);
    // The capacity itself is measured: nothing refused or shed.
    let config = ServeConfig::for_scene(scene.clone())
        .prefix(prefix.clone())
        .step_s(args.step)
        .unlimited()
        .forecast_interval_s(Some(forecast_interval_s));
    // Send times of the pan samples measured, by (hob, source time in ms).
    let sent: Sent = Default::default();
    let latencies: Arc<Mutex<Vec<f64>>> = Default::default();
    let measuring = Arc::new(std::sync::atomic::AtomicBool::new(false));
    // Callbacks: they never block zenoh (a full FIFO would stall the session's publishers).
    let core_listener = {
        let (sent, latencies) = (sent.clone(), latencies.clone());
        session
            .declare_subscriber(format!("{prefix}twin/*/core_temperature"))
            .callback(move |s| {
                let Ok(p) = serde_json::from_slice::<payload::CoreTemperature>(&s.payload().to_bytes()) else {
                    return;
                };
                let Some(hob) = hob_index(s.key_expr().as_str()) else {
                    return;
                };
                let key = (hob, (p.source_time_s * 1e3).round() as u64);
                if let Some(t) = sent.lock().expect("lock").remove(&key) {
                    latencies.lock().expect("lock").push(t.elapsed().as_secs_f64());
                }
            })
            .await
            .map_err(|e| LiveError::zenoh(format!("subscribing to {prefix}twin/*/core_temperature"), e))?
    };
    let ages: Arc<Mutex<(Vec<f64>, usize)>> = Default::default();
    let doneness_listener = {
        let (ages, measuring) = (ages.clone(), measuring.clone());
        session
            .declare_subscriber(format!("{prefix}twin/*/doneness"))
            .callback(move |s| {
                if !measuring.load(std::sync::atomic::Ordering::Relaxed) {
                    return;
                }
                let Ok(d) = serde_json::from_slice::<serde_json::Value>(&s.payload().to_bytes()) else {
                    return;
                };
                let time_s = d["time_s"].as_f64();
                // Since it was made, or last confirmed on its path (`doneness::path`).
                let made_at_s = d["forecast_confirmed_at_s"]
                    .as_f64()
                    .or(d["forecast_made_at_s"].as_f64());
                let mut ages = ages.lock().expect("lock");
                match (time_s, made_at_s) {
                    (Some(t), Some(m)) => ages.0.push(t - m),
                    _ => ages.1 += 1,
                }
            })
            .await
            .map_err(|e| LiveError::zenoh(format!("subscribing to {prefix}twin/*/doneness"), e))?
    };
    let service_started = Instant::now();
    let (stop_tx, service) = service::spawn(sessions.service.clone(), config);
    let view_bytes = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let view = if viewers > 0 {
        let view = crate::view::start(&sessions.service, &prefix, "127.0.0.1:0")
            .await
            .map_err(|e| LiveError::Invalid(format!("starting the web view: {e}")))?;
        let addr = view.url.trim_start_matches("http://").trim_end_matches('/').to_string();
        let readers: Vec<_> = (0..viewers)
            .map(|i| {
                tokio::spawn(watch_hob(
                    addr.clone(),
                    format!("h{i}"),
                    view_bytes.clone(),
                    measuring.clone(),
                ))
            })
            .collect();
        Some((view, readers))
    } else {
        None
    };
    // Let the service declare its subscribers before the first sample.
    tokio::time::sleep(Duration::from_secs(1)).await;
    let put = |key: zenoh::key_expr::KeyExpr<'static>, bytes: Vec<u8>| {
        let session = session.clone();
        async move {
            session
                .put(key, bytes)
                .await
                .map_err(|e| LiveError::zenoh("publishing a bench sample", e))
        }
    };
    // Each hob's pan key declared once, as a hob's own session would: a router matches it (routes,
    // access control) at the declaration, not at every sample.
    let mut pan_keys = Vec::with_capacity(n);
    for i in 0..n {
        let key = format!("{prefix}hob/h{i}/pan/temperature");
        pan_keys.push(
            session
                .declare_keyexpr(key.clone())
                .await
                .map_err(|e| LiveError::zenoh(format!("declaring {key}"), e))?,
        );
    }
    let once = |key: String| zenoh::key_expr::KeyExpr::try_from(key).map_err(|e| LiveError::zenoh("a bench key", e));
    // Hob i's samples are sent at its phase within each sample period.
    let phase_s = |i: usize| SAMPLE_PERIOD_S * i as f64 / n as f64;
    let start = Instant::now();
    let total_s = args.warmup + args.seconds;
    let mut placed = vec![false; n];
    let mut measured_from: Option<(Instant, f64, Option<f64>)> = None;
    let mut sample = 1u64;
    while start.elapsed().as_secs_f64() < total_s {
        let base_s = sample as f64 * SAMPLE_PERIOD_S;
        for i in 0..n {
            let at = start + Duration::from_secs_f64(base_s + phase_s(i));
            if at > Instant::now() + Duration::from_millis(1) {
                tokio::time::sleep_until(at.into()).await;
            }
            let elapsed = start.elapsed().as_secs_f64();
            if measured_from.is_none() && elapsed >= args.warmup {
                // The measurement starts: the rounds, the forecasts' ages and the CPU time from
                // here on.
                measuring.store(true, std::sync::atomic::Ordering::Relaxed);
                measured_from = Some((Instant::now(), cpu_time_s(), sessions.router_cpu_s()));
            }
            let t = base_s + phase_s(i);
            let due = args.warmup <= 0.0 || elapsed >= args.warmup * i as f64 / n as f64;
            if !placed[i] {
                if !due {
                    continue;
                }
                placed[i] = true;
                let first = payload::PanTemperature {
                    temperature_c: 137.0,
                    source_time_s: t - 0.25,
                };
                put(pan_keys[i].clone(), to_json("a bench sample", &first)?).await?;
                let event = payload::Event {
                    event: payload::EventKind::Placed,
                    scene: Some(scene.name.clone()),
                    source_time_s: t - 0.25,
                };
                put(
                    once(format!("{prefix}hob/h{i}/event"))?,
                    to_json("a bench sample", &event)?,
                )
                .await?;
            }
            // The pan as a hob at F2 holds it: 137 °C with a slow ripple.
            let pan = payload::PanTemperature {
                temperature_c: 137.0 + 0.5 * (t / 20.0).sin(),
                source_time_s: t,
            };
            let bytes = to_json("a bench sample", &pan)?;
            if measured_from.is_some() {
                sent.lock()
                    .expect("lock")
                    .insert((i, (t * 1e3).round() as u64), Instant::now());
            }
            put(pan_keys[i].clone(), bytes).await?;
        }
        sample += 1;
    }
    // Predictions still in flight arrive within a period or two.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (measured_at, cpu_before, router_cpu_before) =
        measured_from.unwrap_or((Instant::now(), cpu_time_s(), sessions.router_cpu_s()));
    let wall_s = measured_at.elapsed().as_secs_f64();
    let cpu_cores = (cpu_time_s() - cpu_before) / wall_s;
    let router_cpu_cores = router_cpu_before
        .zip(sessions.router_cpu_s())
        .map(|(before, after)| (after - before) / wall_s);
    if let Some((view, readers)) = view {
        readers.iter().for_each(|r| r.abort());
        view.stop()
            .await
            .map_err(|e| LiveError::Invalid(format!("stopping the web view: {e}")))?;
    }
    let _ = stop_tx.send(());
    let report = service
        .await
        .map_err(|e| LiveError::Invalid(format!("the service task ended abnormally: {e}")))??;
    drop((core_listener, doneness_listener));
    // The service's rounds after the measurement began.
    let from_s = measured_at.duration_since(service_started).as_secs_f64();
    let mut rounds: Vec<f64> = report
        .step_wall_s
        .iter()
        .zip(&report.step_at_s)
        .filter(|(_, at)| **at >= from_s)
        .map(|(w, _)| 1e3 * w)
        .collect();
    let period_ms = 1e3 * args.step;
    let overruns = rounds.iter().filter(|&&w| w > period_ms).count();
    rounds.sort_by(f64::total_cmp);
    let mut lat = std::mem::take(&mut *latencies.lock().expect("lock"));
    lat.sort_by(f64::total_cmp);
    let (mut age, without_forecast) = std::mem::take(&mut *ages.lock().expect("lock"));
    age.sort_by(f64::total_cmp);
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    sessions.close().await?;
    Ok(LiveRun {
        scene: scene.name.clone(),
        route: route.name(),
        burgers: n,
        forecast_interval_s,
        steps: lat.len(),
        overruns,
        round_ms: [percentile(&rounds, 0.5), percentile(&rounds, 0.99)],
        latency_ms: [
            1e3 * percentile(&lat, 0.5),
            1e3 * percentile(&lat, 0.99),
            1e3 * last(&lat),
        ],
        forecast_age_s: [percentile(&age, 0.5), percentile(&age, 0.99), last(&age)],
        without_forecast,
        late_forecasts: report.late_forecasts,
        cpu_cores,
        router_cpu_cores,
        viewers,
        sections: report.sections,
        view_bytes: view_bytes.load(std::sync::atomic::Ordering::Relaxed),
        measured_s: wall_s,
        section_ms: if report.sections > 0 {
            1e3 * report.section_wall_s / report.sections as f64
        } else {
            f64::NAN
        },
    })
}

/// A browser watching hob `hob` on the view at `addr`: asks for its event stream until the hob
/// is known, then reads it, counting the bytes read while `measuring`.
async fn watch_hob(
    addr: String,
    hob: String,
    bytes: Arc<std::sync::atomic::AtomicU64>,
    measuring: Arc<std::sync::atomic::AtomicBool>,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let request = format!("GET /api/hobs/{hob}/events HTTP/1.1\r\nHost: bench\r\n\r\n");
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let Ok(mut stream) = tokio::net::TcpStream::connect(&addr).await else {
            return;
        };
        if stream.write_all(request.as_bytes()).await.is_err() {
            return;
        }
        let Ok(first) = stream.read(&mut buffer).await else {
            return;
        };
        // Before the hob's first output the view answers 404: ask again shortly.
        if !buffer[..first].starts_with(b"HTTP/1.1 200") {
            tokio::time::sleep(Duration::from_millis(200)).await;
            continue;
        }
        while let Ok(read) = stream.read(&mut buffer).await {
            if read == 0 {
                return;
            }
            if measuring.load(std::sync::atomic::Ordering::Relaxed) {
                bytes.fetch_add(read as u64, std::sync::atomic::Ordering::Relaxed);
            }
        }
        return;
    }
}

/// The Markdown table's heading row.
pub const TABLE_HEAD: &str = "| scene | route | burgers | forecasts every (s) | viewers | predictions | overruns | round p50 / p99 (ms) | latency p50 / p99 / max (ms) | forecast age p50 / p99 / max (s) | doneness without a forecast | late forecasts (whole run) | sections drawn (whole run) | ms a section | viewers' MB/s | CPU (cores) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";

/// One run as a Markdown table row.
pub fn row(r: &LiveRun) -> String {
    let interval = if r.forecast_interval_s > 0.0 {
        format!("{}", r.forecast_interval_s)
    } else {
        "off".into()
    };
    let (age, without, late) = if r.forecast_interval_s > 0.0 {
        (
            format!(
                "{:.1} / {:.1} / {:.1}",
                r.forecast_age_s[0], r.forecast_age_s[1], r.forecast_age_s[2]
            ),
            r.without_forecast.to_string(),
            r.late_forecasts.to_string(),
        )
    } else {
        ("–".into(), "–".into(), "–".into())
    };
    format!(
        "| {} | {} | {} | {interval} | {} | {} | {} | {:.1} / {:.1} | {:.1} / {:.1} / {:.0} | {age} | {without} | {late} | {} | {} | {:.2} | {:.2}{} |",
        r.scene,
        r.route,
        r.burgers,
        r.viewers,
        r.steps,
        r.overruns,
        r.round_ms[0],
        r.round_ms[1],
        r.latency_ms[0],
        r.latency_ms[1],
        r.latency_ms[2],
        r.sections,
        if r.sections > 0 {
            format!("{:.2}", r.section_ms)
        } else {
            "–".into()
        },
        r.view_bytes as f64 / 1e6 / r.measured_s,
        r.cpu_cores,
        r.router_cpu_cores.map_or(String::new(), |c| format!(" + router {c:.2}"))
    )
}

/// The Markdown table of `runs`.
pub fn table(runs: &[LiveRun]) -> String {
    let mut out = String::from(TABLE_HEAD);
    for r in runs {
        out.push_str(&row(r));
        out.push('\n');
    }
    out
}

/// The heading of the table.
pub fn heading(config: &LiveBenchConfig) -> String {
    format!(
        "#### Live benchmark: one process, one step per {} s of each hob's clock, {} pan samples per second per hob at \
         phases spread over the fleet; latency: pan sample sent → its prediction received; overruns: rounds longer \
         than a step period; CPU: the whole process (service, feeder and Zenoh) per wall second, and a router of its \
         own process apart (`+ router`); a router in this process is in the first figure, with the encryption at \
         both ends of both links",
        config.step,
        1.0 / SAMPLE_PERIOD_S
    )
}
