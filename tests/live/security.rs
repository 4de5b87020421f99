//! The secured fleet of `twin-config/zenoh/` (issue #25) on loopback: the router with mutual TLS,
//! user/password authentication and access control, each party a client with its own certificate.

use crate::common;

use std::time::Duration;

use hobtwin::live::service::ServeConfig;

/// The test fleet's certificates (made by the shipped script) and its configs pointed at them and
/// at a free port.
struct Fleet {
    pki: std::path::PathBuf,
    port: u16,
}

impl Fleet {
    fn new() -> Fleet {
        let pki = common::temp_path("pki");
        let status = std::process::Command::new("bash")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .arg("twin-config/zenoh/make-test-certs.sh")
            .arg(&pki)
            .args(["hob1", "hob2"])
            .status()
            .expect("bash runs the certificate script");
        assert!(status.success(), "make-test-certs.sh (needs openssl)");
        Fleet {
            pki,
            port: common::free_port(),
        }
    }

    /// `twin-config/zenoh/{name}.json5` with the fleet's paths and port, edited by `edit`.
    fn config(&self, name: &str, edit: impl Fn(String) -> String) -> zenoh::Config {
        let path = format!("{}/twin-config/zenoh/{name}.json5", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let text = text
            .replace("twin-config/zenoh/pki/", &format!("{}/", self.pki.display()))
            .replace("/127.0.0.1:7447", &format!("/127.0.0.1:{}", self.port));
        zenoh::Config::from_json5(&edit(text)).unwrap_or_else(|e| panic!("{name}.json5: {e}"))
    }

    async fn open(&self, name: &str) -> zenoh::Session {
        zenoh::open(self.config(name, |t| t))
            .await
            .unwrap_or_else(|e| panic!("{name} connects: {e}"))
    }

    /// Opening `name`'s config edited by `edit`: the error, if it was refused.
    async fn refused(&self, name: &str, edit: impl Fn(String) -> String) -> Option<String> {
        match zenoh::open(self.config(name, edit)).await {
            Ok(session) => {
                session.close().await.unwrap();
                None
            }
            Err(e) => Some(e.to_string()),
        }
    }
}

fn json(value: serde_json::Value) -> Vec<u8> {
    serde_json::to_vec(&value).unwrap()
}

/// Goal: with the secured router of `twin-config/zenoh/`, a hob with its certificate publishes and
/// its twin predicts; the same hob publishing under another hob's id is dropped by the router and
/// that twin sees nothing; a client without a certificate, with one from another CA, or with a
/// wrong password cannot connect; the dashboard reads `twin/**` but its put to `hob/**` is
/// dropped; a state query from a hob not entitled to it gets no answer while the dashboard's does.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_secured_fleet_lets_each_party_do_only_its_part() {
    let fleet = Fleet::new();
    let router = fleet.open("router").await;
    let service = fleet.open("service").await;
    let hob1 = fleet.open("hob1").await;
    let hob2 = fleet.open("hob2").await;
    let dashboard = fleet.open("dashboard").await;

    // Who cannot get in at all.
    let no_certificate = |t: String| {
        t.lines()
            .filter(|l| !l.contains("connect_private_key") && !l.contains("connect_certificate"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let other_ca = |t: String| {
        t.replace("hob-hob1.key", "intruder.key")
            .replace("hob-hob1.pem", "intruder.pem")
    };
    let wrong_password = |t: String| t.replace("hob1-test-password", "not-the-password");
    let no_password = |t: String| {
        t.lines()
            .filter(|l| !l.contains("usrpwd"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    for (what, refused) in [
        ("no client certificate", fleet.refused("hob1", no_certificate).await),
        ("a certificate of another CA", fleet.refused("hob1", other_ca).await),
        ("a wrong password", fleet.refused("hob1", wrong_password).await),
        ("no password", fleet.refused("hob1", no_password).await),
    ] {
        let reason = refused.unwrap_or_else(|| panic!("{what}: it connected"));
        println!("{what}: refused ({reason})");
    }

    // What the twin service is given of the hobs' keys (it may read hob/**).
    let inputs = common::collect(&service, "hob/**".into()).await;
    let twin1 = common::collect(&dashboard, "twin/hob1/core_temperature".into()).await;
    let twin2 = common::collect(&dashboard, "twin/hob2/**".into()).await;
    let (stop, task) = common::spawn_service(
        service.clone(),
        ServeConfig::for_scene(common::shipped("burger-f2.toml"))
            .speed(50.0)
            .admit_below_load(f64::INFINITY)
            .forecast_interval_s(Some(0.0)),
    );
    tokio::time::sleep(Duration::from_millis(500)).await;

    let pan = |t: f64| json(serde_json::json!({"temperature_c": 140.0, "source_time_s": t}));
    let placed = |t: f64| json(serde_json::json!({"event": "placed", "scene": "burger-f2", "source_time_s": t}));
    hob1.put("hob/hob1/pan/temperature", pan(0.0)).await.unwrap();
    hob1.put("hob/hob1/event", placed(0.0)).await.unwrap();
    // hob1 pretends to be hob2; the dashboard pretends to be hob1.
    hob1.put("hob/hob2/pan/temperature", pan(0.0)).await.unwrap();
    hob1.put("hob/hob2/event", placed(0.0)).await.unwrap();
    dashboard
        .put(
            "hob/hob1/event",
            json(serde_json::json!({"event": "reset", "source_time_s": 0.5})),
        )
        .await
        .unwrap();
    for k in 1..=10 {
        hob1.put("hob/hob1/pan/temperature", pan(k as f64)).await.unwrap();
        hob1.put("hob/hob2/pan/temperature", pan(k as f64)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(800)).await;

    let predicted = twin1.lock().unwrap().len();
    assert!(predicted >= 5, "hob1's twin predicts: {predicted} core temperatures");
    let given: Vec<(String, String)> = inputs.lock().unwrap().clone();
    assert!(given.len() >= 12, "the service reads hob1's inputs: {}", given.len());
    assert!(
        given.iter().all(|(key, _)| key.starts_with("hob/hob1/")),
        "the router drops what hob1 put under hob2's id: {:?}",
        given.iter().map(|(k, _)| k).collect::<Vec<_>>()
    );
    assert!(
        !given.iter().any(|(_, payload)| payload.contains("reset")),
        "the dashboard's put is dropped"
    );
    assert!(twin2.lock().unwrap().is_empty(), "hob2's twin sees nothing");

    // The state queryable: the dashboard may ask, hob2 may not ask about hob1. Asked up to three
    // times: on a loaded machine the service's loop can answer late (a denied query ends at once).
    let replies = |session: zenoh::Session| async move {
        let mut n = 0;
        for _ in 0..3 {
            let got = session
                .get("twin/hob1/state")
                .timeout(Duration::from_secs(5))
                .await
                .unwrap();
            while let Ok(reply) = got.recv_async().await {
                n += usize::from(reply.result().is_ok());
            }
            if n > 0 {
                break;
            }
        }
        n
    };
    assert!(
        replies(dashboard.clone()).await >= 1,
        "the dashboard reads hob1's state"
    );
    assert_eq!(replies(hob2.clone()).await, 0, "hob2 may not read hob1's state");

    stop.send(()).unwrap();
    let (report, service) = task.await.unwrap().unwrap();
    assert_eq!(report.rejected_inputs, 0, "{report:?}");
    for s in [hob1, hob2, dashboard, service, router] {
        s.close().await.unwrap();
    }
}
