//! The fuzz targets' entry points (`fuzz/`, issue #9): each takes arbitrary bytes and must return,
//! whatever the bytes, without a panic, and without a non-finite value where a valid input gave
//! a result. A panic or a failed check here is a bug the fuzzer found.
//!
//! The targets are plain functions so that `tests/fuzz_corpus.rs` runs them over the seeds of
//! [`seeds`] and every input saved in `fuzz/regressions/`: a crash found once stays a test.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, OnceLock};

use crate::live::driver::{DriverContext, HobDriver, HobInbox, InputChoice, InputTopic, ModelCache};
use crate::live::payload::{Event, PanTemperature, Power, Setpoint};
use crate::scene::{Refinement, Scene};
use crate::sessions::recording::{parse_recording, McapWriter, RecordedMessage, WriterOptions};
use crate::twin::{Inputs, Model, Twin};

/// The fuzz targets, by name (the names of `fuzz/fuzz_targets/*.rs`).
pub const TARGETS: [&str; 3] = ["scene", "inputs", "mcap"];

/// Runs target `name` on `data`; false if there is no such target.
pub fn run(name: &str, data: &[u8]) -> bool {
    match name {
        "scene" => scene(data),
        "inputs" => inputs(data),
        "mcap" => mcap(data),
        _ => return false,
    }
    true
}

/// The scene parser and validator. A scene that parses is valid by contract, so a small one must
/// also build its model and take a step without a panic; its outputs, if the step succeeds, are
/// finite where they are modelled.
pub fn scene(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(scene) = Scene::parse(text, Path::new("fuzz.toml")) else {
        return;
    };
    // Large meshes are valid but take seconds to build: outside what a fuzzer can explore.
    let m = &scene.mesh;
    let elements = (m.product_radial + m.pan_outer_radial) * (m.product_axial + m.pan_axial);
    if elements > 400 {
        return;
    }
    let Ok(model) = Model::new(scene) else {
        return;
    };
    let mut twin = Twin::from_model(Arc::new(model));
    if let Ok(outputs) = twin.step(1.0, &Inputs::default()) {
        assert!(outputs.time_s.is_finite(), "time after a step: {}", outputs.time_s);
        assert!(
            outputs.core_c.is_finite(),
            "core temperature after a step of a valid scene: {}",
            outputs.core_c
        );
    }
}

/// The input payloads as the live service and the offline replay take them: each line of `data`
/// is one message, its first byte choosing the topic (pan temperature, power, setpoint, event)
/// and the rest its payload. Each payload goes through its parser, then through a hob's inbox
/// (validation, the source clock), then to a hob's driver, which steps a coarse heat-only burger
/// twin. Every step it returns must be finite.
pub fn inputs(data: &[u8]) {
    let context = fuzz_context();
    let mut inbox = HobInbox::default();
    for line in data.split(|&b| b == b'\n') {
        let Some((&selector, payload)) = line.split_first() else {
            continue;
        };
        let topic = InputTopic::ALL[usize::from(selector) % InputTopic::ALL.len()];
        // The parsers on their own, as the recorder and the tools call them.
        let _ = PanTemperature::parse(payload);
        let _ = Power::parse(payload);
        let _ = Setpoint::parse_target_c(payload);
        let _ = Event::parse(payload);
        inbox.file(topic, "hob/fuzz/input", payload);
    }
    let taken = inbox.take();
    let mut driver = HobDriver::new(&context.default_scene);
    for step in driver.apply(taken.inputs, context) {
        let o = step.outputs;
        // Heat only: the weight loss and the shrinkage are not modelled (NaN by design).
        for (name, value) in [
            ("time_s", o.time_s),
            ("core_c", o.core_c),
            ("z2mm_c", o.z2mm_c),
            ("top_c", o.top_c),
        ] {
            assert!(value.is_finite(), "{name} after a driven step: {value}");
        }
    }
}

/// The damage-tolerant MCAP reader: any bytes give a recording or an error (never by way of a
/// caught panic), and what it reads can be ordered and summarised.
pub fn mcap(data: &[u8]) {
    let read = parse_recording(data);
    // The reader falls back on catching a panic of the mcap library; that is a bug too.
    if let Err(e) = &read {
        assert!(!e.contains("MCAP library failed"), "{e}");
    }
    if let Ok(recording) = read {
        let _ = recording.by_log_time();
        let _ = recording.hob_ids();
        let _ = recording.report.summary();
    }
}

/// A coarse burger, heat only (mesh halved, the scene's own steps), driven by its pan
/// temperature and built once per process: the target explores the inputs' handling, and a cheap
/// twin lets it run many of them.
fn fuzz_context() -> &'static DriverContext {
    static CONTEXT: OnceLock<DriverContext> = OnceLock::new();
    CONTEXT.get_or_init(|| {
        let scene = Scene::parse(BURGER_F2_HEAT_ONLY, Path::new("twin-config/burger-f2-heat-only.toml"))
            .expect("the shipped burger-f2-heat-only scene is valid");
        let coarse = scene.refined_in(Refinement::Mesh, 0.5);
        DriverContext {
            scenes: Arc::new(BTreeMap::from([("burger-f2".to_string(), coarse)])),
            default_scene: "burger-f2".into(),
            input: InputChoice::Auto,
            step_s: 1.0,
            models: ModelCache::default(),
            forecast_interval_s: Some(0.0),
            forecasts: None,
            late_forecasts: crate::live::driver::LateForecasts::Wait,
        }
    })
}

const BURGER_F2: &str = include_str!("../twin-config/burger-f2.toml");
const BURGER_F2_HEAT_ONLY: &str = include_str!("../twin-config/burger-f2-heat-only.toml");

/// Seed inputs for each target: the shipped scenes, a short cook's input stream with a bad
/// message of each kind, and small MCAP files (chunked and compressed, unchunked, and one cut
/// short). `(target, name, bytes)`.
pub fn seeds() -> Vec<(&'static str, String, Vec<u8>)> {
    let mut seeds = Vec::new();
    for (name, text) in [
        ("burger-f2.toml", BURGER_F2),
        ("burger-f5.toml", include_str!("../twin-config/burger-f5.toml")),
        ("gel-f2.toml", include_str!("../twin-config/gel-f2.toml")),
        ("gel-f5.toml", include_str!("../twin-config/gel-f5.toml")),
        ("burger-f2-heat-only.toml", BURGER_F2_HEAT_ONLY),
    ] {
        seeds.push(("scene", name.to_string(), text.as_bytes().to_vec()));
    }

    let mut cook = vec![r#"3{"event":"placed","scene":"burger-f2","source_time_s":0.0}"#.to_string()];
    for i in 0..=12 {
        let t = i as f64;
        cook.push(format!(
            "0{{\"temperature_c\":{},\"source_time_s\":{t}}}",
            120.0 + 2.0 * t
        ));
        cook.push(format!("1{{\"power_w\":{},\"source_time_s\":{t}}}", 800.0 + 50.0 * t));
    }
    cook.push("2{\"level\":\"F5\",\"source_time_s\":12.0}".into());
    cook.push("3{\"event\":\"flipped\",\"source_time_s\":12.5}".into());
    cook.push("0{\"temperature_c\":150,\"source_time_s\":14}".into());
    cook.push("3{\"event\":\"removed\",\"source_time_s\":15}".into());
    seeds.push(("inputs", "cook".into(), cook.join("\n").into_bytes()));
    let bad = [
        "0{\"temperature_c\":1e400,\"source_time_s\":1}",
        "0{\"temperature_c\":150,\"source_time_s\":-1}",
        "0{\"temperature_c\":150}",
        "1{\"power_w\":-5,\"source_time_s\":2}",
        "2{\"level\":\"F9\",\"source_time_s\":3}",
        "3{\"event\":\"reset\",\"source_time_s\":4}",
        "3{\"event\":\"boiled\",\"source_time_s\":4}",
        "0not json",
    ];
    seeds.push(("inputs", "bad".into(), bad.join("\n").into_bytes()));

    for (name, options) in [
        ("chunked.mcap", WriterOptions::default()),
        (
            "small-chunks.mcap",
            WriterOptions {
                chunk_size_bytes: 64,
                ..WriterOptions::default()
            },
        ),
    ] {
        if let Some(bytes) = small_recording(options) {
            seeds.push(("mcap", format!("cut-{name}"), bytes[..bytes.len() * 2 / 3].to_vec()));
            seeds.push(("mcap", name.to_string(), bytes));
        }
    }
    seeds
}

/// A recording of a few hob and twin messages, written by [`McapWriter`] to a temporary file.
fn small_recording(options: WriterOptions) -> Option<Vec<u8>> {
    // One directory per call: tests run in parallel threads of one process.
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("hobtwin-fuzz-seed-{}-{call}", std::process::id()));
    std::fs::create_dir_all(&dir).ok()?;
    let path = dir.join(format!("seed-{}.mcap", options.chunk_size_bytes));
    let writer = McapWriter::create(&path, options).ok()?;
    let sink = writer.sink();
    for i in 0..6u64 {
        let t = i as f64;
        for (topic, data) in [
            ("hob/a/event", format!("{{\"event\":\"placed\",\"source_time_s\":{t}}}")),
            (
                "hob/a/pan/temperature",
                format!("{{\"temperature_c\":150,\"source_time_s\":{t}}}"),
            ),
            (
                "twin/a/core_temperature",
                format!("{{\"core_c\":{},\"source_time_s\":{t}}}", 10.0 + t),
            ),
        ] {
            sink.send(RecordedMessage {
                topic: topic.into(),
                log_time_ns: 1_000_000_000 * (i + 1),
                publish_time_ns: 1_000_000_000 * i,
                data: data.into_bytes(),
            });
        }
    }
    drop(sink);
    writer.finish().ok()?;
    let bytes = std::fs::read(&path).ok();
    let _ = std::fs::remove_dir_all(&dir);
    bytes
}
