//! The web view's data path, in process (issue #23): the section drawn only while someone
//! subscribes, and the HTTP side's answers. The page in a real browser: tests/python/test_page.py.

use crate::common;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use hobtwin::live::emulator::{self, EmulatorConfig};
use hobtwin::live::service::ServeConfig;
use hobtwin::twin::section::{Section, DEFAULT_WIDTH_PX};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::common::{collect, session_pair, spawn_service};

fn short_burger() -> hobtwin::scene::Scene {
    let mut scene = common::shipped("burger-f2.toml");
    scene.duration_s = 120.0;
    scene
}

fn serve_config(prefix: &str) -> ServeConfig {
    ServeConfig::for_scene(short_burger())
        .prefix(prefix)
        .speed(40.0)
        .admit_below_load(f64::INFINITY)
        .forecast_interval_s(Some(0.0))
}

fn emulate(session: &zenoh::Session, prefix: &str) -> tokio::task::JoinHandle<()> {
    let session = session.clone();
    let config = EmulatorConfig {
        prefix: prefix.into(),
        speed: 40.0,
        seed: 3,
        ..EmulatorConfig::new(short_burger(), "h1")
    };
    tokio::spawn(async move {
        emulator::run(&session, config, Box::pin(std::future::pending()))
            .await
            .unwrap();
    })
}

async fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Goal: a twin draws its section only while someone subscribes to it — none while nobody does,
/// one a step while a subscriber is there, each of the grid's stated size.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_twin_draws_its_section_only_while_someone_subscribes() {
    let (a, b) = session_pair().await;
    let prefix = "t-section/";
    let cores = collect(&b, format!("{prefix}twin/h1/core_temperature")).await;
    let (stop, service) = spawn_service(a, serve_config(prefix));
    tokio::time::sleep(Duration::from_millis(200)).await;
    let hob = emulate(&b, prefix);
    wait_until("20 steps of cooking", || cores.lock().unwrap().len() >= 20).await;
    let seen: Arc<Mutex<Vec<Section>>> = Arc::default();
    let into = seen.clone();
    let subscriber = b
        .declare_subscriber(format!("{prefix}twin/h1/section"))
        .callback(move |s| {
            into.lock()
                .unwrap()
                .push(serde_json::from_slice(&s.payload().to_bytes()).unwrap())
        })
        .await
        .unwrap();
    wait_until("5 sections", || seen.lock().unwrap().len() >= 5).await;
    subscriber.undeclare().await.unwrap();
    let watched = seen.lock().unwrap().len();
    let steps_then = cores.lock().unwrap().len();
    wait_until("20 more steps", || cores.lock().unwrap().len() >= steps_then + 20).await;
    hob.await.unwrap();
    stop.send(()).unwrap();
    let (report, _) = service.await.unwrap().unwrap();
    let seen = seen.lock().unwrap();
    for s in seen.iter() {
        assert_eq!(s.width_px, DEFAULT_WIDTH_PX);
        assert_eq!(s.temperature_c.len(), s.width_px * s.height_px);
        assert!(s.temperature_max_c > s.temperature_min_c, "{:?}", s.temperature_max_c);
    }
    // The matching listener hears of the subscriber's going a moment later: a step or two.
    assert!(
        report.sections >= watched as u64 && report.sections <= watched as u64 + 3,
        "{} sections drawn, {watched} received while subscribed",
        report.sections
    );
    assert!(
        report.steps >= report.sections + 40,
        "{} steps, {} of them with a section",
        report.steps,
        report.sections
    );
}

/// A GET on `addr`: the status and the body (chunked transfer decoded), read to its end.
async fn get(addr: &str, path: &str) -> (u16, String) {
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    let request = format!("GET {path} HTTP/1.1\r\nHost: test\r\nConnection: close\r\n\r\n");
    stream.write_all(request.as_bytes()).await.unwrap();
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(30), stream.read_to_end(&mut raw))
        .await
        .expect("the answer ends")
        .unwrap();
    let text = String::from_utf8(raw).unwrap();
    let (head, mut body) = text.split_once("\r\n\r\n").unwrap();
    let status: u16 = head.split(' ').nth(1).unwrap().parse().unwrap();
    if !head.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        return (status, body.to_string());
    }
    let mut decoded = String::new();
    loop {
        let (size, rest) = body.split_once("\r\n").unwrap();
        let size = usize::from_str_radix(size.trim(), 16).unwrap();
        if size == 0 {
            return (status, decoded);
        }
        decoded.push_str(&rest[..size]);
        body = &rest[size + 2..];
    }
}

/// Goal: the view answers over HTTP — the page and script from the binary, the hob list, a hob's
/// events (a snapshot, then updates carrying the section), and a clear status for an unknown hob,
/// a malformed request or a path outside the page.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_view_serves_the_page_the_hobs_and_a_hobs_events() {
    let (a, b) = session_pair().await;
    let prefix = "t-view/";
    let cores = collect(&b, format!("{prefix}twin/h1/core_temperature")).await;
    let (stop, service) = spawn_service(a, serve_config(prefix));
    let view = hobtwin::view::start(&b, prefix, "127.0.0.1:0").await.unwrap();
    let addr = view.url.trim_start_matches("http://").trim_end_matches('/').to_string();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let hob = emulate(&b, prefix);
    wait_until("10 steps of cooking", || cores.lock().unwrap().len() >= 10).await;

    let (status, page) = get(&addr, "/").await;
    assert_eq!(status, 200);
    assert!(page.contains("<script src=\"view.js\">"), "{page}");
    let (status, script) = get(&addr, "/view.js").await;
    assert!(status == 200 && script.contains("EventSource"));
    let (status, hobs) = get(&addr, "/api/hobs").await;
    let hobs: serde_json::Value = serde_json::from_str(&hobs).unwrap();
    assert_eq!((status, hobs[0]["hob"].as_str()), (200, Some("h1")), "{hobs}");

    let (status, stream) = get(&addr, "/api/hobs/h1/events?updates=6").await;
    assert_eq!(status, 200);
    let events: Vec<(&str, serde_json::Value)> = stream
        .split("\n\n")
        .filter_map(|block| {
            let kind = block.lines().find_map(|l| l.strip_prefix("event: "))?;
            let data = block.lines().find_map(|l| l.strip_prefix("data: "))?;
            Some((kind, serde_json::from_str(data).unwrap()))
        })
        .collect();
    assert_eq!(events.len(), 6, "{stream}");
    assert_eq!(events[0].0, "snapshot");
    assert!(events[1..].iter().all(|(kind, _)| *kind == "update"));
    assert!(events[0].1["points"].as_array().unwrap().len() >= 10);
    let with_section: Vec<_> = events.iter().filter(|(_, e)| !e["section"].is_null()).collect();
    assert!(!with_section.is_empty(), "no section in {} events", events.len());
    assert_eq!(with_section[0].1["section"]["width_px"], DEFAULT_WIDTH_PX);
    assert_eq!(events[5].1["hob"], "h1");

    let (status, body) = get(&addr, "/api/hobs/nohob/events").await;
    assert!(
        status == 404 && body.contains("no hob 'nohob'") && body.contains("h1"),
        "{status} {body}"
    );
    let (status, body) = get(&addr, "/api/hobs/h1/events?updates=many").await;
    assert!(status == 400 && body.contains("whole number"), "{status} {body}");
    let (status, body) = get(&addr, "/../../etc/passwd").await;
    assert!(status == 404 && body.contains("no such page"), "{status} {body}");

    view.stop().await.unwrap();
    hob.await.unwrap();
    stop.send(()).unwrap();
    service.await.unwrap().unwrap();
}

/// Goal: a recorded session plays on the page with the live twin's numbers — its steps replayed
/// through the hob's driver give the payloads `simulate --replay` gives, each step's section is
/// drawn on request, and the HTTP side answers for the recording (and refuses live requests).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_session_is_replayed_for_the_page_with_simulate_replays_numbers() {
    use hobtwin::live::driver::{DriverContext, LateForecasts};
    use hobtwin::view::recorded::Recorded;
    let recording = hobtwin::sessions::recording::read_recording(&common::sample_session("burger-f2.mcap")).unwrap();
    let context = DriverContext {
        scenes: Arc::new(hobtwin::scene::Scene::load_dir(std::path::Path::new("twin-config")).unwrap()),
        default_scene: "burger-f2".into(),
        input: Default::default(),
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: Some(0.0),
        forecasts: None,
        late_forecasts: LateForecasts::Wait,
    };
    let recorded = Recorded::replay(&recording, "burger-f2", "", "burger-f2.mcap", &context, |_| {});
    let offline = hobtwin::studies::simulate::simulate_replay(&recording, "burger-f2", "", &context, |_| {});
    let placed: Vec<_> = offline.steps.iter().filter(|(_, s)| s.outputs.placed).collect();
    assert_eq!(recorded.len(), placed.len());
    assert!(recorded.len() >= 600, "{} steps", recorded.len());
    let timeline: serde_json::Value = serde_json::from_str(&recorded.timeline_json()).unwrap();
    let frames = timeline["frames"].as_array().unwrap();
    for k in [0, recorded.len() / 2, recorded.len() - 1] {
        let published = hobtwin::live::service::prediction_payloads(&placed[k].1);
        let (_, core) = published.iter().find(|(t, _)| *t == "core_temperature").unwrap();
        let core: serde_json::Value = serde_json::from_slice(core).unwrap();
        assert_eq!(frames[k]["latest"]["core_temperature"], core, "step {k}");
        assert_eq!(frames[k]["point"]["core_c"], core["core_c"]);
    }
    let section: Section = serde_json::from_str(&recorded.section_json(300).unwrap()).unwrap();
    assert_eq!(section.time_s, frames[300]["point"]["time_s"].as_f64().unwrap());
    assert_eq!(section.width_px, DEFAULT_WIDTH_PX);
    assert!(section.water_min_kg_m3 < section.water_max_kg_m3);
    assert!(recorded.section_json(recorded.len()).is_none());

    let view = hobtwin::view::start_recorded(recorded, "127.0.0.1:0").await.unwrap();
    let addr = view.url.trim_start_matches("http://").trim_end_matches('/').to_string();
    let (status, body) = get(&addr, "/api/recording").await;
    assert_eq!(status, 200);
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&body).unwrap()["hob"],
        "burger-f2"
    );
    let (status, body) = get(&addr, "/api/recording/section/12").await;
    assert!(status == 200 && body.contains("\"width_px\":240"), "{status}");
    let (status, body) = get(&addr, "/api/recording/section/100000").await;
    assert!(status == 404 && body.contains("no step 100000"), "{status} {body}");
    let (status, body) = get(&addr, "/api/recording/section/-1").await;
    assert!(status == 400 && body.contains("whole number"), "{status} {body}");
    let (status, body) = get(&addr, "/api/hobs").await;
    assert!(status == 200 && body.contains("\"health\":\"recorded\""), "{body}");
    let (status, body) = get(&addr, "/api/hobs/burger-f2/events").await;
    assert!(status == 404 && body.contains("plays the recording"), "{status} {body}");
    view.stop().await.unwrap();
}
