//! The JSON Schemas in `schemas/` describe the payloads the code actually sends and accepts.

use std::collections::BTreeSet;

use hobtwin::live::payload::{
    CoreTemperature, EstimatedParameter, EstimatedProduct, Event, EventKind, Moisture, PanTemperature, Power,
    ProbeTemperature, Setpoint, Shrinkage, TopTemperature, TruthProduct, TruthTemperatures, WeightLoss,
};
use hobtwin::live::service::Status;
use hobtwin::twin::section::{Section, SectionGrid};
use serde_json::Value;

fn schema(name: &str) -> Value {
    let path = format!("{}/schemas/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Checks `value` against the schema's object shape: required keys present, no key outside
/// `properties`, and each value of the declared JSON type(s).
fn check(name: &str, value: &Value) {
    check_against(name, &schema(name), value);
}

/// [`check`] against the (sub-)schema `s`.
fn check_against(name: &str, s: &Value, value: &Value) {
    let props = s["properties"].as_object().unwrap();
    let obj = value.as_object().unwrap();
    for r in s["required"].as_array().unwrap() {
        assert!(
            obj.contains_key(r.as_str().unwrap()),
            "{name}: required {r} missing in {value}"
        );
    }
    for (k, v) in obj {
        let p = props.get(k).unwrap_or_else(|| panic!("{name}: {k} not in the schema"));
        let types: BTreeSet<&str> = match &p["type"] {
            Value::String(t) => [t.as_str()].into(),
            Value::Array(ts) => ts.iter().map(|t| t.as_str().unwrap()).collect(),
            other => panic!("{name}.{k}: type {other}"),
        };
        let actual = match v {
            Value::Null => "null",
            Value::Bool(_) => "boolean",
            Value::Number(n) if n.is_i64() || n.is_u64() => {
                if types.contains("integer") {
                    "integer"
                } else {
                    "number"
                }
            }
            Value::Number(_) => "number",
            Value::String(_) => "string",
            Value::Array(_) => "array",
            Value::Object(_) => "object",
        };
        assert!(types.contains(actual), "{name}.{k}: {actual} is not {types:?}");
        if let Some(choices) = p.get("enum").and_then(|e| e.as_array()) {
            assert!(choices.contains(v), "{name}.{k}: {v} not in {choices:?}");
        }
    }
}

#[test]
fn every_payload_matches_its_schema() {
    let j = |v: &dyn erased::Ser| v.json();
    check(
        "pan_temperature",
        &j(&PanTemperature {
            temperature_c: 137.2,
            source_time_s: 12.5,
        }),
    );
    check(
        "power",
        &j(&Power {
            power_w: 640.0,
            source_time_s: 12.5,
        }),
    );
    check(
        "setpoint",
        &j(&Setpoint {
            level: Some("F2".into()),
            target_c: None,
            source_time_s: 1.0,
        }),
    );
    check(
        "event",
        &j(&Event {
            event: EventKind::Placed,
            scene: Some("burger-f2".into()),
            source_time_s: 110.0,
        }),
    );
    check(
        "core_temperature",
        &j(&CoreTemperature {
            time_s: 10.0,
            source_time_s: 120.0,
            core_c: 23.5,
            z2mm_c: 60.0,
            top_c: 23.4,
        }),
    );
    check(
        "moisture",
        &j(&Moisture {
            time_s: 1.0,
            lower_pct: 70.0,
            center_pct: 75.0,
            upper_pct: 75.7,
        }),
    );
    check(
        "weight_loss",
        &j(&WeightLoss {
            time_s: 1.0,
            weight_loss_pct: 1.0,
            evap_loss_pct: 0.8,
            drip_loss_pct: 0.2,
        }),
    );
    check(
        "shrinkage",
        &j(&Shrinkage {
            time_s: 1.0,
            shrinkage_pct: 2.0,
            top_radius_m: 0.0495,
            mean_thickness_m: 0.0198,
        }),
    );
    check(
        "probe_temperature",
        &j(&ProbeTemperature {
            temperature_c: 41.0,
            depth_m: 0.011,
            source_time_s: 300.0,
        }),
    );
    check(
        "top_temperature",
        &j(&TopTemperature {
            temperature_c: 33.0,
            source_time_s: 300.0,
        }),
    );
    check(
        "truth_product",
        &j(&TruthProduct {
            seed: 7,
            initial_temperature_c: 5.0,
            height_m: 0.018,
            contact_factor: 1.1,
            water_volume_fraction: 0.79,
            pan_loss_factor: 0.9,
            source_time_s: 110.0,
        }),
    );
    check(
        "truth_temperatures",
        &j(&TruthTemperatures {
            core_temperature_c: 30.0,
            z2mm_temperature_c: 70.0,
            top_temperature_c: 24.0,
            source_time_s: 200.0,
        }),
    );
    // The estimate on the doneness topic (and the state queryable), with and without a forecast.
    let parameter = |name: &str, mean: f64, std: f64| EstimatedParameter {
        name: name.into(),
        mean,
        std,
    };
    for forecast in [Some(412.0), None] {
        let estimate = j(&EstimatedProduct {
            time_s: 300.0,
            fits: 10,
            core_c: 48.0,
            core_low_c: 41.0,
            core_high_c: 55.0,
            cold_spot_c: 40.0,
            cold_spot_low_c: 33.0,
            cold_spot_high_c: 47.0,
            forecast_made_at_s: forecast.map(|_| 300.0),
            core_target_at_s: forecast,
            core_target_earliest_s: forecast.map(|t| t - 60.0),
            core_target_latest_s: forecast.map(|t| t + 60.0),
            cold_spot_target_at_s: None,
            cold_spot_target_earliest_s: None,
            cold_spot_target_latest_s: None,
            parameters: vec![
                parameter("initial_temperature_c", 6.0, 0.4),
                parameter("height_m", 0.019, 0.002),
            ],
            error_inflation: 1.0,
            refused_pan_samples: 1,
            stuck_pan_samples: 0,
            refused_probe_readings: 0,
            refused_top_readings: 0,
            probe_readings: 12,
            top_readings: 12,
        });
        let sub = &schema("doneness")["properties"]["estimate"];
        check_against("doneness.estimate", sub, &estimate);
        for p in estimate["parameters"].as_array().unwrap() {
            check_against(
                "doneness.estimate.parameters",
                &sub["properties"]["parameters"]["items"],
                p,
            );
        }
    }
    // A section of the shipped burger as the twin draws it (nulls outside, numbers inside).
    let twin = hobtwin::twin::Twin::new(hobtwin::scene::Scene::load("twin-config/burger-f2.toml").unwrap()).unwrap();
    let grid = SectionGrid::for_mesh(&twin.model().mesh, 60);
    let section = Section::of(&twin, &grid);
    check("section", &j(&section));
    // The image a recording writes beside a section.
    let recorded = hobtwin::sessions::recording::RecordedMessage {
        topic: "twin/h1/section".into(),
        log_time_ns: 1_500_000_000,
        publish_time_ns: 1_500_000_000,
        data: serde_json::to_vec(&section).unwrap(),
    };
    let image = hobtwin::sessions::recording::section_image(&recorded).unwrap();
    assert_eq!(&*image.topic, "twin/h1/section/image");
    let image: Value = serde_json::from_slice(&image.data).unwrap();
    check("raw_image", &image);
    assert_eq!(image["timestamp"], serde_json::json!({"sec": 1, "nsec": 500_000_000}));
    assert_eq!(image["step"], 3 * section.width_px);
    for factor in [31.7, f64::NAN] {
        check(
            "status",
            &j(&Status {
                service_time_s: 5.0,
                health: "running".into(),
                time_s: Some(3.0),
                stale_inputs: vec!["pan/temperature".into()],
                rejected_inputs: 2,
                last_rejection: Some("power_w must be between 0 and 100000 (got -5)".into()),
                overruns: 0,
                retried_steps: 3,
                failed_steps: 1,
                mechanics_held: 1,
                queued_inputs: 4,
                real_time_factor: factor,
                scene: "burger-f2".into(),
                estimation: Some("running (3 fits)".into()),
                service: "7f3a".into(),
            }),
        );
    }
}

#[test]
fn input_schemas_refuse_what_the_parsers_refuse() {
    // Unknown fields: the schemas say additionalProperties false, the parsers deny them.
    for name in [
        "pan_temperature",
        "power",
        "setpoint",
        "event",
        "probe_temperature",
        "top_temperature",
    ] {
        assert_eq!(schema(name)["additionalProperties"], Value::Bool(false), "{name}");
    }
    assert!(PanTemperature::parse(br#"{"temperature_c": 100, "source_time_s": 1, "extra": 0}"#).is_err());
    assert!(TopTemperature::parse(br#"{"temperature_c": 30, "source_time_s": 1, "depth_m": 0}"#).is_err());
    assert!(TopTemperature::parse(br#"{"temperature_c": 30, "source_time_s": 1}"#).is_ok());
    // The schemas' ranges are the parsers'.
    let (lo, hi) = hobtwin::live::payload::TEMPERATURE_RANGE_C;
    for name in ["pan_temperature", "probe_temperature", "top_temperature"] {
        let s = schema(name);
        assert_eq!(s["properties"]["temperature_c"]["minimum"].as_f64(), Some(lo), "{name}");
        assert_eq!(s["properties"]["temperature_c"]["maximum"].as_f64(), Some(hi), "{name}");
    }
    assert!(
        TopTemperature::parse(format!(r#"{{"temperature_c": {}, "source_time_s": 1}}"#, hi + 1.0).as_bytes()).is_err()
    );
}

/// Serialising any payload to a JSON value.
mod erased {
    pub trait Ser {
        fn json(&self) -> serde_json::Value;
    }
    impl<T: serde::Serialize> Ser for T {
        fn json(&self) -> serde_json::Value {
            serde_json::to_value(self).unwrap()
        }
    }
}
