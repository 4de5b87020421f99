//! Scenes load, and bad input is refused with the file, the key and the reason.

use crate::common;

use std::path::Path;

use hobtwin::scene::Scene;
use hobtwin::twin::{Inputs, Twin, TwinError};

const SHIPPED: [&str; 37] = [
    "burger-f2-heat-only.toml",
    "burger-f2.toml",
    "burger-f5.toml",
    "gel-f2.toml",
    "gel-f5.toml",
    "bench/b1-f2.toml",
    "bench/b1-f5.toml",
    "bench/b2-f2.toml",
    "bench/b2-f5.toml",
    "mechanisms/burger-f2-swelling.toml",
    "mechanisms/burger-f5-swelling.toml",
    "mechanisms/burger-f2-table1.toml",
    "mechanisms/burger-f5-table1.toml",
    "mechanisms/burger-f2-vapour.toml",
    "mechanisms/burger-f5-vapour.toml",
    "mechanisms/burger-f2-cushion.toml",
    "mechanisms/burger-f5-cushion.toml",
    "mechanisms/burger-f2-diffusion.toml",
    "mechanisms/burger-f5-diffusion.toml",
    "mechanisms/gel-f2-diffusion.toml",
    "mechanisms/gel-f5-diffusion.toml",
    "mechanisms/gel-f2-drainage.toml",
    "mechanisms/gel-f5-drainage.toml",
    "mechanisms/gel-f2-fixed-permeability.toml",
    "mechanisms/gel-f5-fixed-permeability.toml",
    "mechanisms/gel-f2-contact-at-100c.toml",
    "mechanisms/burger-f2-contact-at-100c.toml",
    "mechanisms/burger-f2-initial-water.toml",
    "mechanisms/burger-f5-initial-water.toml",
    "mechanisms/burger-f2-diffusion-choi-okos.toml",
    "mechanisms/burger-f5-diffusion-choi-okos.toml",
    "mechanisms/gel-f2-swelling.toml",
    "mechanisms/gel-f5-swelling.toml",
    "mechanisms/gel-f2-diffusion-choi-okos.toml",
    "mechanisms/gel-f5-diffusion-choi-okos.toml",
    "mechanisms/gel-f2-cushion.toml",
    "mechanisms/gel-f5-cushion.toml",
];

#[test]
fn every_shipped_scene_loads_and_builds() {
    for name in SHIPPED {
        let scene = common::shipped(name);
        Twin::new(scene).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

fn refused(text: &str) -> String {
    match Scene::parse(text, Path::new("scenes/bad.toml")) {
        Ok(_) => panic!("scene was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn burger_text() -> String {
    std::fs::read_to_string(format!("{}/twin-config/burger-f2.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// `text` with the value of the first `key = …` line replaced, so a test does not depend on a
/// calibrated value's digits; panics if the scene has no such line.
fn with_value(text: &str, key: &str, value: &str) -> String {
    let prefix = format!("{key} = ");
    let line = text
        .lines()
        .find(|line| line.starts_with(&prefix))
        .unwrap_or_else(|| panic!("the scene has no line `{prefix}…`"));
    text.replacen(line, &format!("{prefix}{value}"), 1)
}

#[test]
fn unknown_key_is_refused_naming_file_and_key() {
    let text = burger_text().replace("[contact]", "[contact]\nconductance_typo = 3.0");
    let msg = refused(&text);
    assert!(msg.contains("scenes/bad.toml"), "{msg}");
    assert!(msg.contains("conductance_typo"), "{msg}");
    assert!(msg.contains("unknown field"), "{msg}");
}

#[test]
fn an_unknown_water_conductivity_law_is_refused_naming_the_known_ones() {
    let text = with_value(&burger_text(), "water_conductivity", "\"choi_okos\"");
    let msg = refused(&text);
    assert!(msg.contains("scenes/bad.toml") && msg.contains("choi_okos"), "{msg}");
    assert!(msg.contains("table-1") && msg.contains("choi-okos"), "{msg}");
}

#[test]
fn negative_radius_is_refused_naming_the_key_and_reason() {
    let msg = refused(&burger_text().replace("radius_m = 0.05", "radius_m = -0.05"));
    assert!(
        msg.contains("scenes/bad.toml") && msg.contains("product.radius_m") && msg.contains("must be > 0"),
        "{msg}"
    );
}

#[test]
fn nan_is_refused() {
    let msg = refused(&burger_text().replace("\nh_w_m2k = 5.0", "\nh_w_m2k = nan"));
    assert!(msg.contains("air.h_w_m2k") && msg.contains("finite"), "{msg}");
}

#[test]
fn non_positive_time_step_is_refused() {
    let text = burger_text().replace("[time]\n", "[time]\nmax_step_s = 0.0\n");
    let msg = refused(&text);
    assert!(msg.contains("time.max_step_s") && msg.contains("must be > 0"), "{msg}");
    let text = burger_text().replace("[time]\n", "[time]\nfirst_step_s = -1.0\n");
    assert!(refused(&text).contains("time.first_step_s"));
}

#[test]
fn a_column_with_mechanics_is_refused_naming_why() {
    let text = burger_text().replace("[mesh]\n", "[mesh]\ncolumn = true\n");
    assert!(text.contains("column = true"), "the burger scene has a [mesh] table");
    let msg = refused(&text);
    assert!(
        msg.contains("mesh.column") && msg.contains("remove [mechanics]"),
        "{msg}"
    );
}

#[test]
fn missing_file_is_refused_naming_it() {
    let msg = Scene::load("twin-config/no-such-scene.toml").unwrap_err().to_string();
    assert!(
        msg.contains("no-such-scene.toml") && msg.contains("cannot read"),
        "{msg}"
    );
}

#[test]
fn frozen_product_is_refused() {
    let msg = refused(&burger_text().replace("initial_temperature_c = 23.4", "initial_temperature_c = -18.0"));
    assert!(
        msg.contains("product.initial_temperature_c") && msg.contains("freezing"),
        "{msg}"
    );
}

#[test]
fn several_problems_are_all_reported() {
    let text = burger_text()
        .replace("height_m = 0.02", "height_m = 0.0")
        .replace("h_w_m2k = 5.0", "h_w_m2k = -5.0");
    let msg = refused(&text);
    assert!(msg.contains("product.height_m") && msg.contains("air.h_w_m2k"), "{msg}");
}

#[test]
fn twin_refuses_bad_step_inputs_without_panicking() {
    let mut twin = Twin::new(common::shipped("burger-f2.toml")).unwrap();
    for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(twin.step(dt, &Inputs::default()), Err(TwinError::InvalidInput(_))),
            "dt = {dt}"
        );
    }
    let bad = Inputs {
        power_w: Some(-5.0),
        ..Inputs::default()
    };
    assert!(matches!(twin.step(1.0, &bad), Err(TwinError::InvalidInput(_))));
    let bad = Inputs {
        pan_temperature_k: Some(f64::NAN),
        ..Inputs::default()
    };
    assert!(matches!(twin.step(1.0, &bad), Err(TwinError::InvalidInput(_))));
    // The twin still works after refusing.
    assert!(twin.step(1.0, &Inputs::default()).is_ok());
}

#[test]
fn probe_outside_the_product_is_refused() {
    let text: String = burger_text()
        .lines()
        .map(|l| {
            if l.starts_with("core_height_m") {
                "core_height_m = 0.025"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(text.contains("core_height_m = 0.025"));
    let msg = refused(&text);
    assert!(
        msg.contains("probes.core_height_m") && msg.contains("between 0 and 0.02"),
        "{msg}"
    );
}

#[test]
fn core_probe_reads_the_field_at_its_height() {
    // Heated from below, the product is hotter nearer the pan: a probe 1 mm lower reads hotter, and
    // one placed at 2 mm reads what the near-contact probe reads.
    let core_at = |height: &str| {
        let text = common::constant_product_scene(
            200.0,
            5.0,
            &format!("[probes]\ncore_height_m = {height}\nnear_contact_height_m = 0.002"),
        )
        .replace("duration_s = 300.0", "duration_s = 60.0");
        let sim = hobtwin::studies::simulate::simulate(&common::parse(&text), |_| {}).unwrap();
        let last = sim.rows.last().unwrap().outputs;
        (last.core_c, last.z2mm_c)
    };
    let (mid, _) = core_at("0.010");
    let (lower, _) = core_at("0.009");
    let (at_two_mm, z2mm) = core_at("0.002");
    assert!(lower > mid + 0.01, "9 mm {lower} °C vs 10 mm {mid} °C");
    assert!((at_two_mm - z2mm).abs() < 1e-9, "{at_two_mm} vs {z2mm}");
}

#[test]
fn bad_mechanics_values_are_refused() {
    let text = with_value(
        &with_value(&burger_text(), "protein_full_stretch", "1.2"),
        "bulk_modulus_pa",
        "0.0",
    );
    let msg = refused(&text);
    assert!(
        msg.contains("mechanics.protein_full_stretch") && msg.contains("shortening"),
        "{msg}"
    );
    assert!(msg.contains("mechanics.bulk_modulus_pa"), "{msg}");
}

/// Goal: `[doneness]` is configurable per scene (target, pathogen, lethality target) and bad
/// values are refused naming the key.
#[test]
fn doneness_is_configured_per_scene_and_checked() {
    let good = burger_text()
        + "\n[doneness]\ntarget_c = 70.0\nlethality_target_log = 6.5\n\
           [doneness.pathogen]\nd_ref_s = 120.0\nt_ref_c = 60.0\nz_c = 5.5\nthreshold_c = 54.0\n";
    let scene = Scene::parse(&good, Path::new("scenes/good.toml")).unwrap();
    assert_eq!(scene.doneness.target_c, 70.0);
    assert_eq!(scene.doneness.lethality_target_log, 6.5);
    assert_eq!(scene.doneness.pathogen.z_c, 5.5);
    assert_eq!(scene.doneness.horizon_s, 1800.0, "the rest keeps its defaults");
    let bad = burger_text()
        + "\n[doneness]\ncold_spot_skin_m = 0.015\nhorizon_s = 0.0\nforecast_newton_tolerance_factor = 0.5\n\
           forecast_mechanics_interval_s = -1.0\n[doneness.pathogen]\nd_ref_s = 120.0\n\
           t_ref_c = 60.0\nz_c = -1.0\nthreshold_c = 54.0\n";
    let msg = refused(&bad);
    assert!(
        msg.contains("doneness.cold_spot_skin_m") && msg.contains("half the product"),
        "{msg}"
    );
    assert!(msg.contains("doneness.horizon_s"), "{msg}");
    assert!(
        msg.contains("doneness.forecast_newton_tolerance_factor") && msg.contains("no tighter than the twin"),
        "{msg}"
    );
    assert!(msg.contains("doneness.forecast_mechanics_interval_s"), "{msg}");
    assert!(msg.contains("doneness.pathogen") && msg.contains("z_c"), "{msg}");
}

/// A scene file that `extends` a base takes the base's values and replaces only the ones it gives,
/// table by table: the paper's-diffusion variant of burger-f2 replaces its name, its water
/// transport, the initial water and the calibrated values, and keeps the rest, down to the other
/// keys of the tables it extends.
#[test]
fn an_extending_scene_changes_only_what_it_gives() {
    let base = common::shipped("burger-f2.toml");
    let variant = common::shipped("mechanisms/burger-f2-diffusion.toml");
    assert_eq!(variant.name, "burger-f2-diffusion");
    let (b, v) = (base.moisture.clone().unwrap(), variant.moisture.clone().unwrap());
    // Given by the variant.
    assert_eq!(b.transport, hobtwin::scene::TransportKind::SwellingPressure);
    assert_eq!(v.transport, hobtwin::scene::TransportKind::Diffusion);
    assert!(v.diffusivity_m2_s == Some(8.9998e-9) && b.diffusivity_m2_s.is_none());
    assert_eq!(v.drip_coefficient_m_s, 5.1555e-6);
    assert_eq!(variant.contact.conductance_w_m2k, Some(188.93));
    assert_eq!(variant.product.water_volume_fraction, 0.806);
    assert_eq!(variant.time.newton_tolerance_k, 1e-4);
    // Not given: the base's, in the same tables.
    assert_eq!(v.swelling_pressure, b.swelling_pressure);
    assert_eq!(v.whc, b.whc);
    assert_eq!(v.free_face_mass_transfer_m_s, b.free_face_mass_transfer_m_s);
    assert_eq!(variant.product.radius_m, base.product.radius_m);
    assert_eq!(variant.time.max_step_s, base.time.max_step_s);
    assert_eq!(variant.air.temperature_c, base.air.temperature_c);
    assert_eq!(variant.probes.near_contact_height_m, base.probes.near_contact_height_m);
    assert_eq!(
        (&variant.pan, &variant.hob, &variant.doneness),
        (&base.pan, &base.hob, &base.doneness)
    );
    // The mesh along r is the variant's (the one it was calibrated on), the rest of the table the base's.
    let (bm, vm) = (&base.mesh, &variant.mesh);
    assert_eq!(
        (
            vm.product_radial,
            vm.product_radial_grading,
            vm.product_radial_axis_grading
        ),
        (4, 6.0, 1.0)
    );
    assert_ne!((bm.product_radial, bm.product_radial_axis_grading), (4, 1.0));
    assert_eq!(
        (vm.product_axial, vm.product_axial_grading),
        (bm.product_axial, bm.product_axial_grading)
    );
    assert_eq!(
        (vm.pan_outer_radial, vm.pan_axial, vm.column),
        (bm.pan_outer_radial, bm.pan_axial, bm.column)
    );
}

#[test]
fn a_scene_extending_itself_or_a_missing_file_is_refused_naming_it() {
    let dir = std::env::temp_dir().join(format!("hobtwin-extends-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let looped = dir.join("looped.toml");
    std::fs::write(&looped, "extends = \"looped.toml\"\nname = \"x\"\n").unwrap();
    let msg = Scene::load(&looped).unwrap_err().to_string();
    assert!(
        msg.contains("looped.toml") && msg.contains("extend each other"),
        "{msg}"
    );
    let orphan = dir.join("orphan.toml");
    std::fs::write(&orphan, "extends = \"missing.toml\"\n").unwrap();
    let msg = Scene::load(&orphan).unwrap_err().to_string();
    assert!(msg.contains("missing.toml") && msg.contains("cannot read"), "{msg}");
    // Text alone has no directory to find a base in.
    let msg = refused("extends = \"burger-f2.toml\"\n");
    assert!(msg.contains("only a scene read from a file can extend"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_chosen_water_transport_needs_its_parameters() {
    // The shipped burger moves its water by the swelling pressure: without that section it is refused.
    let text = burger_text();
    let (start, end) = (
        text.find("[moisture.swelling_pressure]").unwrap(),
        text.find("# Resolution").unwrap(),
    );
    let msg = refused(&format!("{}{}", &text[..start], &text[end..]));
    assert!(
        msg.contains("moisture.swelling_pressure") && msg.contains("needs this section"),
        "{msg}"
    );
    let msg = refused(&text.replace("transport = \"swelling_pressure\"", "transport = \"diffusion\""));
    assert!(
        msg.contains("moisture.diffusivity_m2_s") && msg.contains("needs D_w"),
        "{msg}"
    );
    let msg = refused(&with_value(
        &with_value(&text, "permeability_m2", "-1e-17"),
        "rise_pa",
        "-20.0e3",
    ));
    assert!(msg.contains("permeability_m2") && msg.contains("must be > 0"), "{msg}");
    assert!(msg.contains("must stay positive at every temperature"), "{msg}");
    // The relative permeability's residual saturation is a fraction below 1, its exponent ≥ 1.
    let msg = refused(&format!(
        "{text}\n[moisture.swelling_pressure.relative_permeability]\nresidual_saturation = 1.0\nexponent = 0.5\n"
    ));
    assert!(msg.contains("relative_permeability.residual_saturation"), "{msg}");
    assert!(msg.contains("relative_permeability.exponent"), "{msg}");
    // κ(T) ∝ E(T)^(−β) takes a non-negative exponent and a temperature the laws are meant for.
    let msg = refused(&format!(
        "{text}\n[moisture.swelling_pressure.stiffness_scaling]\nexponent = -1.0\nreference_temperature_c = 900.0\n"
    ));
    assert!(msg.contains("stiffness_scaling.exponent"), "{msg}");
    assert!(msg.contains("stiffness_scaling.reference_temperature_c"), "{msg}");
}

#[test]
fn the_contact_model_and_the_pore_vapour_are_checked() {
    // The constant contact needs its H_c; the vapour cushion needs none, and a wet limit > 0.
    let start = burger_text().find("conductance_w_m2k").unwrap();
    let end = start + burger_text()[start..].find('\n').unwrap();
    let without_hc = format!("{}{}", &burger_text()[..start], &burger_text()[end..]);
    let msg = refused(&without_hc);
    assert!(
        msg.contains("contact.conductance_w_m2k") && msg.contains("needs H_c"),
        "{msg}"
    );
    let cushion = without_hc.replace("[contact]", "[contact]\nmodel = \"vapour_cushion\"");
    Scene::parse(&cushion, Path::new("cushion.toml")).unwrap();
    let msg = refused(&cushion.replace("[contact]", "[contact]\nwet_limit_w_m2k = 0.0"));
    assert!(
        msg.contains("contact.wet_limit_w_m2k") && msg.contains("must be > 0"),
        "{msg}"
    );
    // The pores' air fraction and the share of lost water left as pores are fractions.
    let text = burger_text().replace(
        "[moisture]",
        "[moisture]\nvapour_diffusion = { gas_porosity = 1.5, lost_water_to_gas = -0.1 }",
    );
    let msg = refused(&text);
    assert!(msg.contains("moisture.vapour_diffusion.gas_porosity"), "{msg}");
    assert!(msg.contains("moisture.vapour_diffusion.lost_water_to_gas"), "{msg}");
}
