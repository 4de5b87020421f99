//! A fleet: a Zenoh router in its own process, two `serve` processes in client mode each given a
//! shard of hob ids, emulators for four hobs. Every hob is served by exactly one twin, and stopping
//! one `serve` leaves the other shard running.

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use hobtwin::live::emulator::{self, EmulatorConfig};
use hobtwin::live::payload::CoreTemperature;
use hobtwin::live::service::{self, Status};

const PREFIX: &str = "fleet/";
const BIN: &str = env!("CARGO_BIN_EXE_hobtwin");

/// A child process killed on drop (a failing test leaves none behind).
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(args: &[&str]) -> Process {
    Process(
        Command::new(BIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the hobtwin binary starts"),
    )
}

fn terminate(p: &mut Process) -> std::process::ExitStatus {
    let pid = p.0.id().to_string();
    Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    for _ in 0..100 {
        if let Some(status) = p.0.try_wait().unwrap() {
            return status;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("serve did not stop on SIGTERM");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_shards_serve_four_hobs_and_survive_each_other() {
    let router_ep = format!("tcp/127.0.0.1:{}", common::free_port());
    let _router = spawn(&["router", "--listen", &router_ep]);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let serve = |shard: &str| {
        spawn(&[
            "serve",
            "--connect",
            &router_ep,
            "--hobs",
            shard,
            "--speed",
            "40",
            "--forecast-interval",
            "0",
            // At 40x a burger's graded start fills the 25 ms period: this test is about
            // sharding, not admission (tests/faults.rs).
            "--admit-below-load",
            "inf",
            "--prefix",
            PREFIX,
        ])
    };
    let mut serve_a = serve("a$*");
    let _serve_b = serve("b$*");

    let session = zenoh::open(service::session_config(std::slice::from_ref(&router_ep), &[], None).unwrap())
        .await
        .unwrap();
    let seen: Arc<Mutex<Vec<(String, String, String)>>> = Arc::default();
    // `twin/*/*` also matches the sections: the twins draw them for this subscriber (as for any),
    // which this test of the shards' division of the fleet lets them do.
    let subscriber = session.declare_subscriber(format!("{PREFIX}twin/*/*")).await.unwrap();
    let sink = seen.clone();
    tokio::spawn(async move {
        while let Ok(s) = subscriber.recv_async().await {
            let key = s.key_expr().as_str().to_string();
            let mut parts = key.trim_start_matches(PREFIX).split('/').skip(1);
            let (hob, topic) = (
                parts.next().unwrap_or("").to_string(),
                parts.next().unwrap_or("").to_string(),
            );
            let text = s.payload().try_to_string().map(|t| t.to_string()).unwrap_or_default();
            sink.lock().unwrap().push((hob, topic, text));
        }
    });
    tokio::time::sleep(Duration::from_millis(1500)).await;

    let mut scene = common::shipped("burger-f2.toml");
    scene.duration_s = 200.0;
    let hobs = ["a1", "a2", "b1", "b2"];
    let emulators: Vec<_> = hobs
        .iter()
        .map(|id| {
            let config = EmulatorConfig {
                prefix: PREFIX.into(),
                speed: 40.0,
                seed: 1,
                ..EmulatorConfig::new(scene.clone(), id)
            };
            let session = session.clone();
            tokio::spawn(async move { emulator::run(&session, config, Box::pin(std::future::pending())).await })
        })
        .collect();
    // Preheat (110 s) and 60 s of cooking at 40×, then stop shard a.
    tokio::time::sleep(Duration::from_secs_f64(170.0 / 40.0)).await;
    let status = terminate(&mut serve_a);
    assert!(status.success(), "serve a exited with {status}");
    let stopped_at = seen.lock().unwrap().len();
    tokio::time::sleep(Duration::from_secs(1)).await;
    for e in emulators {
        e.abort();
    }

    let seen = seen.lock().unwrap().clone();
    let mut services: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut cores: BTreeMap<String, usize> = BTreeMap::new();
    for (hob, topic, text) in &seen {
        match topic.as_str() {
            "status" => {
                let s: Status = serde_json::from_str(text).unwrap();
                services.entry(hob.clone()).or_default().insert(s.service);
            }
            "core_temperature" => {
                let _: CoreTemperature = serde_json::from_str(text).unwrap();
                *cores.entry(hob.clone()).or_default() += 1;
            }
            _ => {}
        }
    }
    println!("core temperatures per hob: {cores:?}");
    for id in hobs {
        assert_eq!(
            services.get(id).map(|s| s.len()),
            Some(1),
            "{id} served by {:?}",
            services.get(id)
        );
        assert!(
            cores.get(id).copied().unwrap_or(0) > 20,
            "{id}: {:?} core temperatures",
            cores.get(id)
        );
    }
    assert_eq!(services["a1"], services["a2"], "shard a serves both a hobs");
    assert_eq!(services["b1"], services["b2"]);
    assert_ne!(services["a1"], services["b1"], "the shards are different processes");
    // After shard a stopped, shard b kept publishing and a was silent.
    let after: Vec<_> = seen[stopped_at..]
        .iter()
        .filter(|(_, topic, _)| topic == "core_temperature")
        .map(|(hob, _, _)| hob.as_str())
        .collect();
    assert!(after.iter().any(|h| h.starts_with('b')), "shard b stopped too");
    assert!(
        !after.iter().any(|h| h.starts_with('a')),
        "shard a still publishing: {after:?}"
    );
    session.close().await.unwrap();
}
