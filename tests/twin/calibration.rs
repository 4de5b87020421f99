//! Calibration recovers a parameter that generated its target, and the profile sweeps each range.

use crate::common;

use hobtwin::studies::calibrate::{calibrate, profile, CalibrationConfig, ParameterRange, Target};
use hobtwin::studies::simulate::simulate;

fn scene_with_conductance(hc: f64) -> hobtwin::scene::Scene {
    let text = common::constant_product_scene(hc, 5.0, "[probes]\ncore_height_m = 0.004")
        .replace("duration_s = 300.0", "duration_s = 120.0");
    common::parse(&text)
}

fn config(target_core_c: f64) -> CalibrationConfig {
    CalibrationConfig {
        scene: "inline.toml".into(),
        parameters: vec![ParameterRange {
            key: "contact.conductance_w_m2k".into(),
            min: 50.0,
            max: 1000.0,
            log: false,
            why: String::new(),
        }],
        targets: vec![Target {
            output: "core_c".into(),
            value: target_core_c,
            tolerance: 0.1,
        }],
        max_evaluations: 80,
    }
}

#[test]
fn calibration_recovers_the_conductance_that_made_its_target() {
    let truth = 321.0;
    let measured = simulate(&scene_with_conductance(truth), |_| {}).unwrap();
    let target = measured.rows.last().unwrap().outputs.core_c;
    // Start far from the truth.
    let config = config(target);
    let result = calibrate(&config, &scene_with_conductance(120.0), |_| {});
    let fitted = result.parameters[0].1;
    assert!(
        (fitted - truth).abs() < 0.01 * truth,
        "fitted {fitted} W/(m² K), truth {truth}"
    );
    assert!(result.objective < 1e-4, "objective {}", result.objective);
}

#[test]
fn profile_spans_each_range_and_shows_the_trend() {
    let config = config(40.0);
    let scene = scene_with_conductance(200.0);
    let result = calibrate(
        &CalibrationConfig {
            max_evaluations: 3,
            ..config.clone()
        },
        &scene,
        |_| {},
    );
    let profiles = profile(&config, &scene, &result, 4, |_| {});
    assert_eq!(profiles.len(), 1);
    let points = &profiles[0].points;
    assert_eq!(points.len(), 4);
    assert!((points[0].0 - 50.0).abs() < 1e-9 && (points[3].0 - 1000.0).abs() < 1e-9);
    // A better contact heats the probe near the pan more: the profile rises monotonically.
    let cores: Vec<f64> = points.iter().map(|(_, out)| out.as_ref().unwrap()[0]).collect();
    assert!(cores.windows(2).all(|w| w[1] > w[0]), "{cores:?}");
}

/// Goal: `calibrate --recording` fits the product of a recorded cook with a probe (an emulated one
/// of a product other than the nominal, its truth recorded): the initial temperature, the height
/// and the contact within 10 % of the truth and within 3σ of their posteriors by 180 s; a cook
/// without a probe is refused with the reason.
#[test]
fn a_recorded_cook_with_a_probe_calibrates_the_product() {
    use hobtwin::live::emulator::EmulatorConfig;
    use hobtwin::studies::calibrate_recording::{fit_recording, RecordingFitError};
    let mut scene = common::shipped("burger-f2.toml");
    scene.duration_s = 180.0;
    let scenes = std::collections::BTreeMap::from([("burger-f2".to_string(), scene.clone())]);
    let session = |probe: bool, name: &str| {
        let config = EmulatorConfig {
            vary: Some(0x5DEE_CE66_D1CE_4E5B),
            probe,
            noise_k: 0.2,
            seed: 0x2545_F491_4F6C_DD1D,
            ..EmulatorConfig::new(scene.clone(), "c1")
        };
        let path = common::temp_path(name);
        hobtwin::sessions::emulated::write_session(&config, &path, "F2").unwrap();
        hobtwin::sessions::recording::read_recording(&path).unwrap()
    };
    let recording = session(true, "calibrate-probe.mcap");
    let fit = fit_recording(&recording, "c1", "", scenes.clone(), "burger-f2").unwrap();
    let truth = fit.truth.expect("the emulated session records its truth");
    let report = fit.report("calibrate-probe.mcap");
    let e = &fit.estimate;
    assert!(e.time_s >= 179.0 && e.fits >= 5, "{e:?}");
    for (k, t) in [truth.initial_temperature_c, truth.height_m, truth.contact_factor]
        .into_iter()
        .enumerate()
    {
        let p = &e.parameters[k];
        assert!(
            (p.mean - t).abs() < 0.1 * t && (p.mean - t).abs() < 3.0 * p.std.max(1e-12),
            "{}: {} ± {} against {t}\n{report}",
            p.name,
            p.mean,
            p.std
        );
    }
    assert!(report.contains("| height_m |"), "{report}");

    let without = session(false, "calibrate-no-probe.mcap");
    let refused = fit_recording(&without, "c1", "", scenes, "burger-f2").unwrap_err();
    assert!(matches!(refused, RecordingFitError::NoProbe { .. }), "{refused}");
    assert!(refused.to_string().contains("height"), "{refused}");
}
