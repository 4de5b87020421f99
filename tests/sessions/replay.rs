//! Replaying sessions: replay → live twin → recorder gives what `simulate --replay` gives, a loop
//! restarts the twins with a reset event, and a paused replay waits for `play`.

use crate::common;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use hobtwin::live::payload::CoreTemperature;
use hobtwin::live::service::ServeConfig;
use hobtwin::sessions::recording::{self, RecordConfig, WriterOptions};
use hobtwin::sessions::replay::{self, ReplayConfig};

use crate::common::{sample_session as sample, temp_path};

/// Forecasts of the round trip, live and offline: every 165 s of the hob's time (four per cook; a
/// forecast holds the service up for about 0.4 s, and only the newest step of a tick is published).
const FORECAST_INTERVAL_S: f64 = 165.0;

fn serve_config(prefix: &str, speed: f64, forecast_interval_s: f64) -> ServeConfig {
    serve_config_of(common::shipped("burger-f2.toml"), prefix, speed, forecast_interval_s)
}

fn serve_config_of(scene: hobtwin::scene::Scene, prefix: &str, speed: f64, forecast_interval_s: f64) -> ServeConfig {
    // Far above real time: overruns are expected, nothing is shed.
    ServeConfig::for_scene(scene)
        .prefix(prefix)
        .speed(speed)
        .admit_below_load(f64::INFINITY)
        .forecast_interval_s(Some(forecast_interval_s))
        // At 50× a forecast takes longer than its lag: the steps wait for it, as the offline
        // replay's do.
        .late_forecasts(hobtwin::live::driver::LateForecasts::Wait)
}

/// `time_s` of a prediction payload.
fn time_of(data: &[u8]) -> f64 {
    serde_json::from_slice::<serde_json::Value>(data).unwrap()["time_s"]
        .as_f64()
        .unwrap()
}

/// Goal: a recorded session replayed into the live twin and recorded again gives, for every
/// prediction the twin published, the same bytes as `hobtwin simulate --replay --out` on the file,
/// with the doneness forecasts and the estimator of the product on (`--estimate`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_twin_record_round_trip_matches_simulate_replay() {
    // 20×: the estimator's fits hold a step up to about 0.3 s; faster, most steps would share a
    // tick and only its newest is published (at 30× a fresh-clone run published 493 of 660).
    let rate = 20.0;
    let (a, b) = common::session_pair().await;
    let prefix = "t-rt/";
    let mut scene = common::shipped("burger-f2.toml");
    scene
        .estimation
        .as_mut()
        .expect("the shipped scene has a prior")
        .enabled = true;
    let (stop_service, service) = common::spawn_service(a, serve_config_of(scene, prefix, rate, FORECAST_INTERVAL_S));
    let out = temp_path("round-trip.mcap");
    let (stop_recorder, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let recorder_session = b.clone();
    let record_config = RecordConfig {
        // The outputs by name: `twin/**` would also subscribe to the sections, drawn for nobody.
        keys: hobtwin::live::payload::TWIN_OUTPUTS
            .iter()
            .map(|topic| format!("{prefix}twin/*/{topic}"))
            .collect(),
        out: out.clone(),
        writer: WriterOptions::default(),
    };
    let recorder = tokio::spawn(async move {
        recording::record(
            &recorder_session,
            record_config,
            Box::pin(async {
                let _ = stop_rx.await;
            }),
        )
        .await
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let session_file = recording::read_recording(&sample("burger-f2.mcap")).unwrap();
    let played = replay::replay(
        &b,
        &session_file,
        ReplayConfig {
            rate,
            remaps: vec![replay::parse_remap(&format!("hob={prefix}hob")).unwrap()],
            ..ReplayConfig::default()
        },
        Box::pin(std::future::pending()),
    )
    .await
    .unwrap();
    assert_eq!(played.published, session_file.messages.len() as u64);
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop_service.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    assert_eq!(report.rejected_inputs, 0, "{report:?}");
    stop_recorder.send(()).unwrap();
    recorder.await.unwrap().unwrap();

    // The offline run, through the command line.
    let offline_path = temp_path("offline.mcap");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_hobtwin"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "simulate",
            "--replay",
            "replay/burger-f2.mcap",
            "--estimate",
            "--forecast-interval",
        ])
        .arg(FORECAST_INTERVAL_S.to_string())
        .arg("--out")
        .arg(&offline_path)
        .env("RUST_LOG", "error")
        .status()
        .unwrap();
    assert!(status.success());
    let offline = recording::read_recording(&offline_path).unwrap();
    let mut by_topic_time: HashMap<(String, u64), Vec<u8>> = HashMap::new();
    for m in &offline.messages {
        let topic = format!("{prefix}{}", m.topic);
        by_topic_time.insert((topic, time_of(&m.data).to_bits()), m.data.clone());
    }
    let live = recording::read_recording(&out).unwrap();
    let mut compared = 0;
    let mut last_core_time = 0.0f64;
    for m in live.messages.iter().filter(|m| !m.topic.ends_with("/status")) {
        let t = time_of(&m.data);
        let expected = by_topic_time
            .get(&(m.topic.to_string(), t.to_bits()))
            .unwrap_or_else(|| panic!("{} at t = {t} s: no such offline step", m.topic));
        assert_eq!(
            std::str::from_utf8(&m.data).unwrap(),
            std::str::from_utf8(expected).unwrap(),
            "{} at t = {t} s",
            m.topic
        );
        if m.topic.ends_with("/core_temperature") {
            last_core_time = last_core_time.max(t);
        }
        compared += 1;
    }
    let offline_cores = offline
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/core_temperature"))
        .count();
    let live_cores = live
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/core_temperature"))
        .count();
    let estimated = live
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/doneness"))
        .filter(|m| {
            serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()["estimate"]["fits"].as_u64() > Some(0)
        })
        .count();
    println!(
        "compared {compared} predictions ({estimated} doneness with a fitted estimate); core temperatures live {live_cores}, offline {offline_cores}"
    );
    assert!(estimated > 0, "the estimator ran in the live twin");
    assert!(
        live_cores * 10 >= offline_cores * 8,
        "most steps published: {live_cores} of {offline_cores}"
    );
    let offline_last = offline
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/core_temperature"))
        .map(|m| time_of(&m.data))
        .fold(0.0, f64::max);
    assert_eq!(
        last_core_time, offline_last,
        "the live twin reached the end of the cook"
    );
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: on a loop the replay sends a reset event first, so the twin starts over (its time goes
/// back to the start) and no input is refused for going back in time.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_looped_replay_resets_the_twins() {
    let (a, b) = common::session_pair().await;
    let prefix = "t-loop/";
    let cores = common::collect(&b, format!("{prefix}twin/burger-f2/core_temperature")).await;
    let (stop_service, service) = common::spawn_service(a, serve_config(prefix, 100.0, 0.0));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let session_file = recording::read_recording(&sample("burger-f2.mcap")).unwrap();
    let (stop_replay, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let replayer = b.clone();
    let task = tokio::spawn(async move {
        replay::replay(
            &replayer,
            &session_file,
            ReplayConfig {
                rate: 100.0,
                looped: true,
                // From shortly before the placement, 40 s of cooking per pass.
                start_offset_s: 105.0,
                duration_s: Some(45.0),
                remaps: vec![replay::parse_remap(&format!("hob={prefix}hob")).unwrap()],
                ..ReplayConfig::default()
            },
            Box::pin(async {
                let _ = stop_rx.await;
            }),
        )
        .await
    });
    tokio::time::sleep(Duration::from_millis(1600)).await;
    stop_replay.send(()).unwrap();
    let played = task.await.unwrap().unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    stop_service.send(()).unwrap();
    let (report, a) = service.await.unwrap().unwrap();
    assert!(played.passes >= 2 && played.resets_sent >= 1, "{played:?}");
    assert_eq!(report.rejected_inputs, 0, "{report:?}");
    let times: Vec<f64> = cores
        .lock()
        .unwrap()
        .iter()
        .map(|(_, text)| serde_json::from_str::<CoreTemperature>(text).unwrap().time_s)
        .collect();
    let restarts = times.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(restarts >= 1, "the twin's time starts over: {times:?}");
    assert!(times.iter().all(|&t| t <= 40.0 + 1e-9), "no pass runs past its window");
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: a replay started paused publishes nothing until `play` arrives on its control key.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_paused_replay_waits_for_play() {
    let (a, b) = common::session_pair().await;
    let prefix = "t-pause/";
    let seen = common::collect(&b, format!("{prefix}hob/**")).await;
    let session_file = recording::read_recording(&sample("gel-f2.mcap")).unwrap();
    let control = format!("{prefix}replay/control");
    let config = ReplayConfig {
        rate: 1000.0,
        duration_s: Some(100.0),
        start_paused: true,
        control_key: Some(control.clone()),
        remaps: vec![replay::parse_remap(&format!("hob={prefix}hob")).unwrap()],
        ..ReplayConfig::default()
    };
    let a2 = a.clone();
    let file = Arc::new(session_file);
    let task = tokio::spawn(async move { replay::replay(&a2, &file, config, Box::pin(std::future::pending())).await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(seen.lock().unwrap().len(), 0, "nothing while paused");
    b.put(control.as_str(), "play").await.unwrap();
    let report = tokio::time::timeout(Duration::from_secs(10), task)
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(report.paused_s >= 0.4, "{report:?}");
    assert_eq!(seen.lock().unwrap().len() as u64, report.published);
    assert!(report.published > 300);
    a.close().await.unwrap();
    b.close().await.unwrap();
}

/// Goal: a twin driven by a measured pan reports the hob's own signals (issue #20): each row's pan
/// sensor is the recorded pan temperature that completed its step, its power is a power the hob
/// recorded up to that sample, and its energy grows by that power times the step.
#[test]
fn a_replayed_measured_pan_reports_the_recorded_pan_temperature_and_power() {
    use hobtwin::live::driver::{DriverContext, InputChoice};
    use hobtwin::live::payload::{PanTemperature, Power};
    let session = recording::read_recording(&sample("burger-f2.mcap")).unwrap();
    let mut pans = HashMap::new();
    let mut powers = Vec::new();
    for m in &session.messages {
        if m.topic.ends_with("/pan/temperature") {
            let p = PanTemperature::parse(&m.data).unwrap();
            pans.insert(p.source_time_s.to_bits(), p.temperature_c);
        } else if m.topic.ends_with("/power") {
            let p = Power::parse(&m.data).unwrap();
            powers.push((p.source_time_s, p.power_w));
        }
    }
    // The signals, not the physics, are under test: a coarse heat-only burger keeps it short.
    let scene = common::shipped("burger-f2-heat-only.toml").refined_in(hobtwin::scene::Refinement::Mesh, 0.5);
    let context = DriverContext {
        scenes: Arc::new(std::collections::BTreeMap::from([("burger-f2".to_string(), scene)])),
        default_scene: "burger-f2".into(),
        input: InputChoice::Auto,
        step_s: 1.0,
        models: Default::default(),
        forecast_interval_s: None,
        forecasts: None,
        late_forecasts: hobtwin::live::driver::LateForecasts::Wait,
    };
    let hob = session.pick_hob(None).unwrap();
    let run = hobtwin::studies::simulate::simulate_replay(&session, &hob, "", &context, |_| {});
    let placed: Vec<_> = run.steps.iter().map(|(_, s)| s).filter(|s| s.outputs.placed).collect();
    assert!(placed.len() > 600, "{} placed steps", placed.len());
    let mut energy_j = 0.0;
    let mut time_s = 0.0;
    for step in placed {
        let o = &step.outputs;
        let pan_c = pans[&step.source_time_s.to_bits()];
        // Through kelvin and back: equal to a few ulps.
        assert!((o.pan_sensor_c - pan_c).abs() < 1e-9, "pan sensor at {} s", o.time_s);
        let power_w = o.power_w.expect("the recorded hob's power");
        assert!(
            powers
                .iter()
                .any(|&(t, p)| p == power_w && t <= step.source_time_s + 1e-9),
            "{power_w} W at {} s is a power the hob recorded by then",
            o.time_s
        );
        energy_j += power_w * (o.time_s - time_s);
        time_s = o.time_s;
        let reported_j = o.energy_j.expect("the recorded hob's energy");
        assert!(
            (reported_j - energy_j).abs() <= 1e-9 * energy_j,
            "energy {reported_j} J against {energy_j} J at {} s",
            o.time_s
        );
    }
    assert!(energy_j > 1e5, "a cook of the hob's energy: {energy_j} J");
}
