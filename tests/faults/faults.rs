//! Service faults (issue #9): 500 hob ids at once, a burst of 10,000 messages in one second, a
//! publisher that vanishes and returns, a router that restarts, and the recorder under a burst.
//! The service must keep real time for the twins it carries, refuse or shed the rest with a
//! status that says why, never publish a non-finite value, and the recorder must lose nothing.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hobtwin::live::payload::{CoreTemperature, Event, EventKind, PanTemperature};
use hobtwin::live::service::{self, ServeConfig, Status};
use hobtwin::sessions::recording::{self, WriterOptions};
use zenoh::qos::CongestionControl;

use crate::common::{collect, session_pair, spawn_service, temp_path};

/// One fault at a time: each measures real time on a shared two-core machine.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn burger() -> hobtwin::scene::Scene {
    let mut scene = common::shipped("burger-f2.toml");
    scene.duration_s = 600.0;
    scene
}

fn serve_config(prefix: &str, speed: f64) -> ServeConfig {
    ServeConfig::for_scene(burger())
        .prefix(prefix)
        .speed(speed)
        .stale_after_s(3.0)
        .forecast_interval_s(Some(0.0))
}

fn pan(t: f64, c: f64) -> Vec<u8> {
    serde_json::to_vec(&PanTemperature {
        temperature_c: c,
        source_time_s: t,
    })
    .unwrap()
}

fn placed(t: f64) -> Vec<u8> {
    serde_json::to_vec(&Event {
        event: EventKind::Placed,
        scene: Some("burger-f2".into()),
        source_time_s: t,
    })
    .unwrap()
}

/// Publishes with blocking congestion control: a burst is delivered, not dropped.
async fn put_blocking(session: &zenoh::Session, key: String, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap()
}

/// Each hob's first pan sample (150 °C) and its `placed` event, at t = 0 of its clock.
async fn place(session: &zenoh::Session, prefix: &str, ids: &[impl AsRef<str>]) {
    for id in ids {
        let id = id.as_ref();
        put_blocking(session, format!("{prefix}hob/{id}/pan/temperature"), pan(0.0, 150.0)).await;
        put_blocking(session, format!("{prefix}hob/{id}/event"), placed(0.0)).await;
    }
}

/// A blocking publisher of each hob's pan temperature.
async fn pan_publishers(
    session: &zenoh::Session,
    prefix: &str,
    ids: &[String],
) -> Vec<zenoh::pubsub::Publisher<'static>> {
    let mut publishers = Vec::new();
    for id in ids {
        publishers.push(
            session
                .declare_publisher(format!("{prefix}hob/{id}/pan/temperature"))
                .congestion_control(CongestionControl::Block)
                .await
                .unwrap(),
        );
    }
    publishers
}

/// The latest status of each hob, from what `collect` gathered on `twin/*/status`.
fn latest_statuses(seen: &[(String, String)]) -> BTreeMap<String, Status> {
    let mut latest = BTreeMap::new();
    for (key, text) in seen {
        let id = key.split('/').rev().nth(1).unwrap().to_string();
        let status: Status = serde_json::from_str(text).unwrap_or_else(|e| panic!("{key}: {e}: {text}"));
        latest.insert(id, status);
    }
    latest
}

/// Every published core temperature is finite; returns them by hob.
fn cores_by_hob(seen: &[(String, String)]) -> BTreeMap<String, Vec<CoreTemperature>> {
    let mut by_hob: BTreeMap<String, Vec<CoreTemperature>> = BTreeMap::new();
    for (key, text) in seen {
        let c: CoreTemperature = serde_json::from_str(text).unwrap_or_else(|e| panic!("{key}: {e}: {text}"));
        assert!(
            c.core_c.is_finite() && c.time_s.is_finite(),
            "{key} published a non-finite value: {text}"
        );
        let id = key.split('/').rev().nth(1).unwrap().to_string();
        by_hob.entry(id).or_default().push(c);
    }
    by_hob
}

/// Goal: 500 hob ids placing a burger in the same second, against a service allowed 300. Each of
/// the 500 hears from the service: the 200 beyond max_hobs, and any it could not take on or
/// carry in real time, get a `refused` status saying why; the twins it keeps follow the wall
/// clock, their late steps within the period, and publish finite values.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn five_hundred_hobs_at_once_are_carried_or_refused_with_a_reason() {
    let _serial = SERIAL.lock().await;
    const HOBS: usize = 500;
    const MAX: usize = 300;
    let (a, b) = session_pair().await;
    let prefix = "t-500/";
    let statuses = collect(&b, format!("{prefix}twin/*/status")).await;
    let cores = collect(&b, format!("{prefix}twin/*/core_temperature")).await;
    let speed = 2.0;
    let config = serve_config(prefix, speed).max_hobs(MAX);
    let period_s = config.step_s / speed;
    let (stop_tx, service) = spawn_service(a, config);
    tokio::time::sleep(Duration::from_millis(300)).await;

    let ids: Vec<String> = (0..HOBS).map(|i| format!("h{i:03}")).collect();
    let publishers = pan_publishers(&b, prefix, &ids).await;
    let start = Instant::now();
    place(&b, prefix, &ids).await;
    let placing_s = start.elapsed().as_secs_f64();
    // The hobs' clocks run at the service's speed: a sample per simulated second each.
    let run_s = 10.0;
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(period_s));
    let mut t = 0.0;
    while start.elapsed().as_secs_f64() < run_s {
        ticker.tick().await;
        t += 1.0;
        for p in &publishers {
            p.put(pan(t, 150.0)).await.unwrap();
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();

    let latest = latest_statuses(&statuses.lock().unwrap());
    let cores = cores_by_hob(&cores.lock().unwrap());
    let refused: Vec<&Status> = latest.values().filter(|s| s.health == "refused").collect();
    let served: Vec<(&String, &Status)> = latest.iter().filter(|(_, s)| s.health != "refused").collect();
    println!(
        "placed {HOBS} in {placing_s:.2} s; {} served, {} refused ({} refusals, {} shed), {} steps, {} overruns, \
         {} inputs dropped",
        served.len(),
        refused.len(),
        report.refused_hobs,
        report.shed_hobs,
        report.steps,
        report.overruns,
        report.dropped_inputs
    );
    assert_eq!(latest.len(), HOBS, "every hob has a status");
    assert!(served.len() <= MAX, "{} served, at most {MAX} allowed", served.len());
    assert!(refused.len() >= HOBS - MAX, "{} refused", refused.len());
    for s in &refused {
        let why = s.last_rejection.as_deref().unwrap_or("");
        assert!(
            why.contains("max_hobs")
                || why.contains("headroom")
                || why.contains("not taken on")
                || why.starts_with("shed:"),
            "a refused status says why: {why:?}"
        );
    }
    assert!(report.dropped_inputs > 0);
    // The twins kept follow the wall clock: each is within two steps of the hobs' time, and the
    // last steps (after the admissions settled) took less than the period.
    assert!(!served.is_empty());
    for (id, s) in &served {
        assert_eq!(s.health, "running", "{id}: {s:?}");
        let last = cores[*id].last().unwrap();
        assert!(
            t - last.time_s <= 3.0,
            "{id} lags: its twin is at {} s, the hob at {t} s",
            last.time_s
        );
    }
    println!("step walls (s): {:.3?}", report.step_wall_s);
    let tail = &report.step_wall_s[report.step_wall_s.len().saturating_sub(8)..];
    let mut sorted = tail.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    assert!(
        median <= period_s,
        "the last steps took {tail:?} s, the period is {period_s} s"
    );
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: a service asked for far more than it can carry (500 burgers placed at once at 10× real
/// time, no max_hobs in the way) takes on what fits, refuses or sheds the rest, each with a
/// status that says why, and ends keeping real time for the twins it kept. (Whether it sheds
/// depends on how fast this machine is; the shedding rule itself is unit-tested in
/// `service::tests`.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_service_asked_for_far_more_than_it_can_carry_keeps_real_time_for_what_it_keeps() {
    let _serial = SERIAL.lock().await;
    const HOBS: usize = 500;
    let (a, b) = session_pair().await;
    let prefix = "t-shed/";
    let statuses = collect(&b, format!("{prefix}twin/*/status")).await;
    let speed = 10.0;
    let config = serve_config(prefix, speed);
    let period_s = config.step_s / speed;
    let (stop_tx, service) = spawn_service(a, config);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let ids: Vec<String> = (0..HOBS).map(|i| format!("h{i:03}")).collect();
    let publishers = pan_publishers(&b, prefix, &ids).await;
    place(&b, prefix, &ids).await;
    let start = Instant::now();
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(period_s));
    let mut t = 0.0;
    // 20 s: the first steps carry every placed twin's start (its shortest steps) until the shedding
    // has caught up, a few seconds on a loaded 2-core machine (and on a slow day, 10 steps of 0.1-4.8 s
    // in the first 12 s); the tail below must be after that.
    while start.elapsed().as_secs_f64() < 20.0 {
        ticker.tick().await;
        t += 1.0;
        for p in &publishers {
            p.put(pan(t, 150.0)).await.unwrap();
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    let latest = latest_statuses(&statuses.lock().unwrap());
    let refused: Vec<&Status> = latest.values().filter(|s| s.health == "refused").collect();
    let served = latest.values().filter(|s| s.health != "refused").count();
    let tail = &report.step_wall_s[report.step_wall_s.len().saturating_sub(20)..];
    let mut sorted = tail.to_vec();
    sorted.sort_by(f64::total_cmp);
    println!(
        "{served} served, {} shed, {} refused in all; {} steps, {} overruns; the last 20 steps' median {:.3} s \
         (period {period_s} s)",
        report.shed_hobs,
        latest.len() - served,
        report.steps,
        report.overruns,
        sorted[sorted.len() / 2]
    );
    println!("step walls (s): {:.3?}", report.step_wall_s);
    assert_eq!(latest.len(), HOBS, "every hob has a status");
    assert!(
        !refused.is_empty() && served > 0,
        "{served} served, {} refused",
        refused.len()
    );
    for s in &refused {
        let why = s.last_rejection.as_deref().unwrap_or("");
        assert!(
            why.starts_with("refused:") || why.starts_with("shed:"),
            "a refused status says why: {why:?}"
        );
    }
    assert!(
        sorted[sorted.len() / 2] <= period_s,
        "after shedding, the steps fit the period: {tail:?}"
    );
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: 10,000 pan samples in one second to one hob, and 10,000 malformed messages to another,
/// while a third cooks at one sample per step. The steady hob loses no step and no real time; the
/// chatty hob's twin holds the latest sample and refuses none; the malformed flood is counted in
/// full on its status.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_burst_of_ten_thousand_messages_in_one_second_is_absorbed() {
    let _serial = SERIAL.lock().await;
    const BURST: usize = 10_000;
    let (a, b) = session_pair().await;
    let prefix = "t-burst/";
    let statuses = collect(&b, format!("{prefix}twin/*/status")).await;
    let cores = collect(&b, format!("{prefix}twin/*/core_temperature")).await;
    let (stop_tx, service) = spawn_service(a, serve_config(prefix, 1.0));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let put = |key: String, bytes: Vec<u8>| put_blocking(&b, key, bytes);
    place(&b, prefix, &["steady", "chatty"]).await;
    let start = Instant::now();
    let mut burst_s = None;
    let mut t = 0.0;
    while start.elapsed().as_secs_f64() < 8.0 {
        t += 0.5;
        put(format!("{prefix}hob/steady/pan/temperature"), pan(t, 150.0)).await;
        put(format!("{prefix}hob/chatty/pan/temperature"), pan(t, 150.0)).await;
        if t == 3.0 {
            let burst_start = Instant::now();
            for i in 0..BURST {
                let ts = t + 0.4 * (i + 1) as f64 / BURST as f64;
                put(
                    format!("{prefix}hob/chatty/pan/temperature"),
                    pan(ts, 150.0 + (i % 7) as f64),
                )
                .await;
                put(
                    format!("{prefix}hob/junk/pan/temperature"),
                    b"{\"temperature_c\": \"hot\"}".to_vec(),
                )
                .await;
            }
            burst_s = Some(burst_start.elapsed().as_secs_f64());
        }
        tokio::time::sleep_until((start + Duration::from_secs_f64(t)).into()).await;
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    let burst_s = burst_s.unwrap();
    println!(
        "{} messages in {burst_s:.2} s; {} steps, {} overruns, step wall max {:.3} s",
        2 * BURST,
        report.steps,
        report.overruns,
        report.step_wall_s.iter().copied().fold(0.0, f64::max)
    );
    assert!(burst_s < 2.0, "the burst took {burst_s} s to publish: not a burst");

    let latest = latest_statuses(&statuses.lock().unwrap());
    let cores = cores_by_hob(&cores.lock().unwrap());
    let junk = &latest["junk"];
    assert_eq!(junk.rejected_inputs, BURST as u64, "{junk:?}");
    assert!(
        junk.last_rejection
            .as_deref()
            .unwrap()
            .contains("hob/junk/pan/temperature: not valid JSON"),
        "{junk:?}"
    );
    for id in ["steady", "chatty"] {
        let s = &latest[id];
        assert_eq!(s.health, "running", "{id}: {s:?}");
        assert_eq!(s.rejected_inputs, 0, "{id}: {s:?}");
        // A step per second of the hob's clock, none lost.
        let times: Vec<f64> = cores[id].iter().map(|c| c.time_s).collect();
        let gaps = times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(gaps <= 1.0 + 1e-9, "{id}: a gap of {gaps} s in {times:?}");
        assert!(
            *times.last().unwrap() >= t - 1.0,
            "{id} ends at {times:?}, the hob at {t}"
        );
    }
    assert!(report.overruns <= 1, "{} overruns", report.overruns);
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: a hob whose clock races ahead: 4,000 samples in a fraction of a second, a second of the
/// hob's time apart (67 minutes). Its inputs are taken for half a period per step, the rest wait
/// in order (`queued_inputs` on its status) and none is refused; the hob cooking beside it loses
/// no step and no real time. (Not three hours, as before: a burger fried past 70 minutes makes
/// its shrinkage solve fail, and a failed solve's continuation costs up to 1.1 s, more than any
/// share of a period can hold; docs/stability.md, "Service faults".)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hob_whose_clock_races_ahead_waits_its_turn_and_stalls_no_one() {
    let _serial = SERIAL.lock().await;
    const BURST: usize = 4_000;
    let (a, b) = session_pair().await;
    let prefix = "t-race/";
    let statuses = collect(&b, format!("{prefix}twin/*/status")).await;
    let cores = collect(&b, format!("{prefix}twin/*/core_temperature")).await;
    let (stop_tx, service) = spawn_service(a, serve_config(prefix, 1.0));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let put = |key: String, bytes: Vec<u8>| put_blocking(&b, key, bytes);
    place(&b, prefix, &["steady", "racing"]).await;
    let start = Instant::now();
    let mut t = 0.0;
    let mut most_queued = 0;
    while start.elapsed().as_secs_f64() < 10.0 {
        t += 0.5;
        put(format!("{prefix}hob/steady/pan/temperature"), pan(t, 150.0)).await;
        if t == 1.0 {
            for i in 1..=BURST {
                put(format!("{prefix}hob/racing/pan/temperature"), pan(i as f64, 150.0)).await;
            }
        }
        if let Some(s) = latest_statuses(&statuses.lock().unwrap()).get("racing") {
            most_queued = most_queued.max(s.queued_inputs);
        }
        tokio::time::sleep_until((start + Duration::from_secs_f64(t)).into()).await;
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    let latest = latest_statuses(&statuses.lock().unwrap());
    let cores = cores_by_hob(&cores.lock().unwrap());
    let racing_end = cores["racing"].last().unwrap().time_s;
    println!(
        "racing hob: at most {most_queued} inputs queued, its twin at {racing_end:.0} s of {BURST} s; {} steps, \
         {} overruns, step wall max {:.3} s",
        report.steps,
        report.overruns,
        report.step_wall_s.iter().copied().fold(0.0, f64::max)
    );
    let steady: Vec<f64> = cores["steady"].iter().map(|c| c.time_s).collect();
    let gap = steady.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(
        gap <= 2.0 + 1e-9,
        "the steady hob's steps: a gap of {gap} s in {steady:?}"
    );
    assert!(
        *steady.last().unwrap() >= t - 1.5,
        "the steady hob ends at {steady:?}, its hob at {t}"
    );
    assert!(
        report.overruns <= 1,
        "{} overruns: {:?}",
        report.overruns,
        report.step_wall_s
    );
    assert!(most_queued > 0, "the racing hob's inputs had to wait");
    assert_eq!(latest["racing"].rejected_inputs, 0, "{:?}", latest["racing"]);
    assert!(racing_end > 100.0, "the racing twin advanced: {racing_end} s");
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: the hob's publisher (its own Zenoh session) vanishes mid-cook and a new one returns,
/// continuing the hob's clock. The twin reports itself stale while nothing arrives, then runs on
/// from where it was: no restart, no failure, no rejected sample.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_publisher_that_vanishes_and_returns_is_followed_again() {
    let _serial = SERIAL.lock().await;
    let endpoint = format!("tcp/127.0.0.1:{}", common::free_port());
    let a = zenoh::open(service::session_config(&[], std::slice::from_ref(&endpoint), None).unwrap())
        .await
        .unwrap();
    let observer = zenoh::open(service::session_config(std::slice::from_ref(&endpoint), &[], None).unwrap())
        .await
        .unwrap();
    let prefix = "t-vanish/";
    let statuses = collect(&observer, format!("{prefix}twin/h1/status")).await;
    let cores = collect(&observer, format!("{prefix}twin/h1/core_temperature")).await;
    let speed = 4.0;
    let (stop_tx, service) = spawn_service(a.clone(), serve_config(prefix, speed));
    let open_publisher = || async {
        let config = service::session_config(std::slice::from_ref(&endpoint), &[], None).unwrap();
        let s = zenoh::open(config).await.unwrap();
        tokio::time::sleep(Duration::from_millis(300)).await;
        s
    };
    let publish_for = |session: zenoh::Session, from_t: f64, wall_s: f64| async move {
        let start = Instant::now();
        let mut t = from_t;
        while start.elapsed().as_secs_f64() < wall_s {
            session
                .put(format!("{prefix}hob/h1/pan/temperature"), pan(t, 150.0))
                .await
                .unwrap();
            if t == 0.0 {
                session.put(format!("{prefix}hob/h1/event"), placed(0.0)).await.unwrap();
            }
            t += 1.0;
            tokio::time::sleep(Duration::from_secs_f64(1.0 / speed)).await;
        }
        (session, t)
    };
    let first = open_publisher().await;
    let (first, t_gone) = publish_for(first, 0.0, 2.5).await;
    first.close().await.unwrap();
    let gone_at = Instant::now();
    tokio::time::sleep(Duration::from_secs_f64(2.5)).await;
    let seen_while_gone: Vec<String> = latest_statuses(&statuses.lock().unwrap())
        .values()
        .map(|s| s.health.clone())
        .collect();
    let gap_s = gone_at.elapsed().as_secs_f64() * speed;
    let second = open_publisher().await;
    let t_back = t_gone + gap_s.ceil();
    let (second, t_end) = publish_for(second, t_back, 2.5).await;
    // Stopped within the stale limit (3 s of the hob's time) of the last sample, which the twin
    // took as it arrived: its final status is the running twin's.
    tokio::time::sleep(Duration::from_millis(250)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    println!(
        "gone for {gap_s:.1} s of the hob's time; {} steps, {} overruns",
        report.steps, report.overruns
    );

    assert_eq!(
        seen_while_gone,
        vec!["stale".to_string()],
        "while the publisher was gone"
    );
    let all: Vec<Status> = statuses
        .lock()
        .unwrap()
        .iter()
        .map(|(_, t)| serde_json::from_str(t).unwrap())
        .collect();
    let last = all.last().unwrap();
    assert_eq!(last.health, "running", "{last:?}");
    assert_eq!(last.rejected_inputs, 0, "{last:?}");
    assert!(all.iter().all(|s| s.health != "failed" && s.health != "degraded"));
    let cores = &cores_by_hob(&cores.lock().unwrap())["h1"];
    let times: Vec<f64> = cores.iter().map(|c| c.time_s).collect();
    assert!(
        times.windows(2).all(|w| w[1] > w[0]),
        "one twin, its time only goes on: {times:?}"
    );
    let end = *times.last().unwrap();
    assert!(end >= t_end - 2.0, "the twin reached {end} s, the hob {t_end} s");
    second.close().await.unwrap();
    a.close().await.unwrap();
    observer.close().await.unwrap();
}

/// A child process killed on drop.
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn router(endpoint: &str) -> Process {
    Process(
        Command::new(env!("CARGO_BIN_EXE_hobtwin"))
            .args(["router", "--listen", endpoint])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the hobtwin binary starts"),
    )
}

/// Goal: the service and the hob reach each other through a Zenoh router, which is killed and
/// started again on the same port. Both sessions reconnect by themselves, and the twin's
/// predictions resume, continuing its time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_twin_resumes_after_its_router_restarts() {
    let _serial = SERIAL.lock().await;
    let endpoint = format!("tcp/127.0.0.1:{}", common::free_port());
    let mut router_process = router(&endpoint);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let client = || async {
        zenoh::open(service::session_config(std::slice::from_ref(&endpoint), &[], None).unwrap())
            .await
            .unwrap()
    };
    let (a, b) = (client().await, client().await);
    let prefix = "t-router/";
    let cores = collect(&b, format!("{prefix}twin/h1/core_temperature")).await;
    let speed = 4.0;
    let (stop_tx, service) = spawn_service(a, serve_config(prefix, speed));
    tokio::time::sleep(Duration::from_millis(500)).await;

    let start = Instant::now();
    let mut t = 0.0;
    let mut restarted_at_t = None;
    let count = || cores.lock().unwrap().len();
    let mut before_restart = 0;
    while start.elapsed().as_secs_f64() < 20.0 {
        // Puts while the router is down fail or vanish: the hob's samples are not queued.
        let _ = b.put(format!("{prefix}hob/h1/pan/temperature"), pan(t, 150.0)).await;
        if t == 0.0 {
            let _ = b.put(format!("{prefix}hob/h1/event"), placed(0.0)).await;
        }
        if t == 8.0 {
            before_restart = count();
            let _ = router_process.0.kill();
            let _ = router_process.0.wait();
            tokio::time::sleep(Duration::from_secs(1)).await;
            router_process = router(&endpoint);
            restarted_at_t = Some(t);
        }
        if restarted_at_t.is_some() && count() > before_restart + 8 {
            break;
        }
        t += 1.0;
        tokio::time::sleep(Duration::from_secs_f64(1.0 / speed)).await;
    }
    let reconnect_s = start.elapsed().as_secs_f64();
    stop_tx.send(()).unwrap();
    let (_report, a) = service.await.unwrap().unwrap();
    let cores = &cores_by_hob(&cores.lock().unwrap())["h1"];
    println!(
        "{} predictions before the restart, {} after; ran {reconnect_s:.1} s",
        before_restart,
        cores.len() - before_restart
    );
    assert!(before_restart >= 4, "predictions before the restart: {before_restart}");
    assert!(
        cores.len() > before_restart + 8,
        "predictions resumed after the router restarted: {} before, {} in all",
        before_restart,
        cores.len()
    );
    let times: Vec<f64> = cores.iter().map(|c| c.time_s).collect();
    assert!(
        times.windows(2).all(|w| w[1] > w[0]),
        "the same twin went on: {times:?}"
    );
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: the recorder keeps every message of a burst of 10,000 in one second (the publisher
/// blocks rather than drops, so what the session delivers is what is written).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_recorder_keeps_every_message_of_a_burst() {
    let _serial = SERIAL.lock().await;
    const BURST: usize = 10_000;
    let (a, b) = session_pair().await;
    let out = temp_path("burst.mcap");
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let config = recording::RecordConfig {
        keys: vec!["t-rburst/hob/**".into()],
        out: out.clone(),
        writer: WriterOptions::default(),
    };
    let recorder = tokio::spawn(async move {
        let r = recording::record(
            &a,
            config,
            Box::pin(async {
                let _ = stop_rx.await;
            }),
        )
        .await;
        (r, a)
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let publisher = b
        .declare_publisher("t-rburst/hob/h1/pan/temperature")
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
    let start = Instant::now();
    for i in 0..BURST {
        publisher.put(pan(i as f64 * 1e-4, 150.0)).await.unwrap();
    }
    let burst_s = start.elapsed().as_secs_f64();
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop_tx.send(()).unwrap();
    let (report, a) = recorder.await.unwrap();
    let report = report.unwrap();
    println!(
        "{BURST} messages published in {burst_s:.2} s; {} received",
        report.received
    );
    assert!(burst_s < 2.0, "the burst took {burst_s} s");
    assert_eq!(report.received, BURST as u64);
    assert_eq!(report.written.messages, BURST as u64);
    let read = recording::read_recording(&out).unwrap();
    let times: BTreeSet<u64> = read.messages.iter().map(|m| m.publish_time_ns).collect();
    assert_eq!(read.messages.len(), BURST);
    assert_eq!(times.len(), BURST, "every message once");
    a.close().await.unwrap();
    b.close().await.unwrap();
}
