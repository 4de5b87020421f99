//! Numerical stability and failure handling under stress (issue #9): a twin never diverges
//! silently, never half-steps, never dies.

use crate::common;

use hobtwin::twin::{Inputs, Twin, TwinError};

/// Goal: a call of `Twin::step` whose Newton iteration cannot converge, even on the retries with
/// shorter steps, is an error that names the time, counts its retries and its failure, and leaves
/// the twin exactly as it was before the call — its clock, every unknown, its ledger — so that the
/// caller holds the last good state and may try again. (Here no substep is accepted; a call that
/// fails after accepting some is undone as well: `twin::tests::a_call_that_fails_part_way_is_undone`.)
#[test]
fn a_step_that_cannot_converge_leaves_the_twin_as_it_was() {
    let scene = common::shipped("burger-f2.toml");
    let mut twin = Twin::new(scene.clone()).unwrap();
    twin.preheat_and_place().unwrap();
    twin.step(30.0, &Inputs::default()).unwrap();
    // The same state, in a model that allows one Newton iteration per step and asks for an
    // update below any round-off: no step can converge, however short.
    let mut strict = scene;
    strict.time.max_newton_iterations = 1;
    strict.time.newton_tolerance_k = 1e-300;
    let strict_model = std::sync::Arc::new(hobtwin::twin::Model::new(strict).unwrap());
    let mut failing = Twin::from_model(strict_model).with_state(twin.state().clone()).unwrap();
    let before = failing.state().clone();
    let outputs_before = failing.outputs();
    let err = failing.step(5.0, &Inputs::default()).unwrap_err();
    println!("{err}");
    assert!(matches!(err, TwinError::NotConverged { .. }), "{err}");
    let after = failing.state();
    assert_eq!(after.clock_s, before.clock_s, "the clock went back");
    assert_eq!(after.unknowns, before.unknowns, "every unknown went back");
    assert_eq!(after.ledger, before.ledger, "the energy ledger went back");
    assert_eq!(after.displacement_m, before.displacement_m);
    assert_eq!(failing.outputs(), outputs_before);
    assert_eq!(after.stats.failed_steps, before.stats.failed_steps + 1);
    assert!(
        after.stats.retried_steps > before.stats.retried_steps,
        "the step was retried shorter first: {:?}",
        after.stats
    );
    // What the failing twin holds still steps on in the normal model, as the original does.
    let mut resumed = twin.with_state(after.clone()).unwrap();
    let a = resumed.step(5.0, &Inputs::default()).unwrap();
    let b = twin.step(5.0, &Inputs::default()).unwrap();
    assert!((a.core_c - b.core_c).abs() < 1e-3, "{} against {}", a.core_c, b.core_c);
}

/// Temperatures may leave the range of the initial, ambient and source temperatures by this
/// much (K) before the invariant fails: the evaporative cooling of a wet face can take it a little
/// below the air (the wet-bulb effect), and a Q9 field undershoots slightly near a sharp front.
const TEMPERATURE_TOLERANCE_K: f64 = 1.0;

/// What a stressed run went through: the extremes its invariants saw.
#[derive(Debug, Default)]
struct Extremes {
    calls: usize,
    coldest_c: f64,
    hottest_product_c: f64,
    hottest_pan_c: f64,
    worst_energy_fraction: f64,
    worst_water_fraction: f64,
    smallest_det_f: f64,
    wettest_kg_m3: f64,
    retried_steps: usize,
    mechanics_held: usize,
}

/// Runs `twin` by calls of `schedule(time since placement)` = (step length, inputs) until
/// `duration_s` after placement, checking after every call: no NaN or infinity in any output or
/// nodal value; water not below zero (by more than the water's Newton tolerance) in any node, and
/// the product's water between 0 and its initial content;
/// temperatures no colder than the coldest initial, ambient or measured value and, in the product,
/// no hotter than the hottest the pan (or the prescribed or measured pan temperature) has been,
/// within [`TEMPERATURE_TOLERANCE_K`]; energy and water balances within 1 %; det F > 0.
fn stress(name: &str, twin: &mut Twin, duration_s: f64, mut schedule: impl FnMut(f64) -> (f64, Inputs)) -> Extremes {
    let scene = twin.model().scene.clone();
    let air_c = scene.air.temperature_c;
    let product_c = scene.product.initial_temperature_c;
    let pan_start_c = match scene.pan {
        hobtwin::scene::PanConfig::Simulated {
            initial_temperature_c, ..
        } => initial_temperature_c,
        hobtwin::scene::PanConfig::Prescribed { temperature_c } => temperature_c,
    };
    let initial_water_kg = twin.water_balance().initial_kg;
    let mut coldest_allowed_c = air_c.min(product_c).min(pan_start_c);
    let mut hottest_source_c = air_c.max(product_c).max(pan_start_c);
    let mut seen = Extremes {
        coldest_c: f64::INFINITY,
        hottest_pan_c: f64::NEG_INFINITY,
        smallest_det_f: f64::INFINITY,
        ..Extremes::default()
    };
    let start_s = twin.outputs().time_s;
    while twin.outputs().time_s < start_s + duration_s - 1e-9 {
        let (dt, inputs) = schedule(twin.outputs().time_s);
        if let Some(k) = inputs.pan_temperature_k {
            let c = k - hobtwin::physics::material::ZERO_CELSIUS_K;
            coldest_allowed_c = coldest_allowed_c.min(c);
            hottest_source_c = hottest_source_c.max(c);
        }
        let at = twin.outputs().time_s;
        let out = twin
            .step(dt, &inputs)
            .unwrap_or_else(|e| panic!("{name}: the step at {at:.2} s failed: {e}"));
        seen.calls += 1;
        let where_ = format!("{name} at {:.2} s", out.time_s);
        for (what, v) in [
            ("core_c", Some(out.core_c)),
            ("z2mm_c", Some(out.z2mm_c)),
            ("top_c", Some(out.top_c)),
            ("pan_sensor_c", Some(out.pan_sensor_c)),
            ("absorbed_energy_j", Some(out.absorbed_energy_j)),
            ("weight_loss_pct", out.weight_loss_pct),
            ("shrinkage_pct", out.shrinkage_pct),
        ] {
            // What a scene does not model is None by design (and not published): the weight loss
            // without water, the shrinkage without mechanics.
            let modelled = match what {
                "weight_loss_pct" => scene.moisture.is_some(),
                "shrinkage_pct" => scene.mechanics.is_some(),
                _ => true,
            };
            assert_eq!(v.is_some(), modelled, "{where_}: {what} = {v:?}");
            assert!(v.is_none_or(f64::is_finite), "{where_}: {what} = {v:?}");
        }
        let nodes = twin.snapshot();
        let pan_max = nodes
            .iter()
            .filter(|n| n.body == hobtwin::fem::mesh::Body::Pan)
            .map(|n| n.temperature_c)
            .fold(f64::NEG_INFINITY, f64::max);
        hottest_source_c = hottest_source_c.max(pan_max);
        for n in &nodes {
            let t = n.temperature_c;
            assert!(
                t.is_finite(),
                "{where_}: temperature {t} at r = {}, z = {}",
                n.r_m,
                n.z_m
            );
            assert!(
                t >= coldest_allowed_c - TEMPERATURE_TOLERANCE_K,
                "{where_}: {t:.2} °C at r = {:.4} m, z = {:.4} m is colder than {coldest_allowed_c:.2} °C",
                n.r_m,
                n.z_m
            );
            seen.coldest_c = seen.coldest_c.min(t);
            if n.body == hobtwin::fem::mesh::Body::Product {
                assert!(
                    t <= hottest_source_c + TEMPERATURE_TOLERANCE_K,
                    "{where_}: product at {t:.2} °C (r = {:.4} m, z = {:.4} m) is hotter than its source {hottest_source_c:.2} °C",
                    n.r_m,
                    n.z_m
                );
                seen.hottest_product_c = seen.hottest_product_c.max(t);
                if scene.moisture.is_some() {
                    let c = n.water_kg_m3;
                    // Ten times the Newton tolerance below zero, which the twin refuses to pass
                    // (an accepted iterate may be off by about one tolerance).
                    let floor = scene.moisture.as_ref().map_or(0.0, |m| 10.0 * m.newton_tolerance_kg_m3);
                    assert!(c.is_finite() && c >= -floor, "{where_}: water {c} kg/m³");
                    // Not an invariant of the model: its transport has no saturation limit, and
                    // water driven off a hot face can pile up past pure water's density
                    // (docs/stability.md). Reported.
                    seen.wettest_kg_m3 = seen.wettest_kg_m3.max(c);
                }
            }
        }
        seen.hottest_pan_c = seen.hottest_pan_c.max(pan_max);
        let energy = twin.energy_balance();
        let moved_j = energy.supplied_j.abs()
            + energy.stored_pan_j.abs()
            + energy.stored_product_j.abs()
            + energy.lost_to_air_j.abs()
            + energy.evaporation_j.abs();
        let fraction = energy.residual_j.abs() / moved_j.max(1.0);
        assert!(
            fraction <= 0.01,
            "{where_}: energy residual {:.3e} J of {moved_j:.3e} J moved",
            energy.residual_j
        );
        seen.worst_energy_fraction = seen.worst_energy_fraction.max(fraction);
        if scene.moisture.is_some() {
            let water = twin.water_balance();
            assert!(
                water.remaining_kg >= -1e-12 && water.remaining_kg <= initial_water_kg * (1.0 + 1e-9),
                "{where_}: water {} kg of {initial_water_kg} kg",
                water.remaining_kg
            );
            let fraction = water.residual_kg.abs() / initial_water_kg;
            assert!(
                fraction <= 0.01,
                "{where_}: water residual {:.3e} kg",
                water.residual_kg
            );
            seen.worst_water_fraction = seen.worst_water_fraction.max(fraction);
        }
        if let Some(shape) = twin.state().shape {
            assert!(shape.min_det_f > 0.0, "{where_}: det F = {}", shape.min_det_f);
            seen.smallest_det_f = seen.smallest_det_f.min(shape.min_det_f);
        }
    }
    seen.retried_steps = twin.state().stats.retried_steps;
    seen.mechanics_held = twin.state().stats.mechanics_held;
    println!(
        "{name}: {} calls, coldest {:.1} °C, hottest product {:.1} °C, pan {:.1} °C, energy residual ≤ {:.1e}, \
         water ≤ {:.1e}, det F ≥ {:.3}, wettest {:.0} kg/m³, {} retried steps, {} shapes held",
        seen.calls,
        seen.coldest_c,
        seen.hottest_product_c,
        seen.hottest_pan_c,
        seen.worst_energy_fraction,
        seen.worst_water_fraction,
        seen.smallest_det_f,
        seen.wettest_kg_m3,
        seen.retried_steps,
        seen.mechanics_held
    );
    seen
}

fn placed(scene: hobtwin::Scene) -> Twin {
    let mut twin = Twin::new(scene).unwrap();
    twin.preheat_and_place().unwrap();
    twin
}

fn every(dt: f64) -> impl FnMut(f64) -> (f64, Inputs) {
    move |_| (dt, Inputs::default())
}

/// Goal: the cook's invariants hold with calls (and largest steps) from 0.01 s to 30 s.
#[test]
fn steps_from_a_hundredth_of_a_second_to_half_a_minute() {
    for (dt, duration) in [(0.01, 20.0), (0.1, 120.0), (1.0, 660.0), (10.0, 660.0), (30.0, 660.0)] {
        let mut scene = common::shipped("burger-f2.toml");
        scene.time.max_step_s = dt;
        scene.time.first_step_s = scene.time.first_step_s.min(dt);
        stress(&format!("burger-f2, {dt} s"), &mut placed(scene), duration, every(dt));
    }
}

fn hob(scene: &mut hobtwin::Scene) -> &mut hobtwin::scene::HobConfig {
    scene.hob.as_mut().expect("the burger scenes have a hob")
}

/// Goal: setpoints up to 300 °C, hob power up to 5 kW and contact conductances from 50 to
/// 2000 W/m²K keep every invariant over a whole cook.
#[test]
fn hot_setpoints_strong_hobs_and_every_contact() {
    let burger = common::shipped("burger-f2.toml");
    // A setpoint raised to 300 °C a minute after placement.
    let mut twin = placed(burger.clone());
    stress("setpoint to 300 °C", &mut twin, 660.0, |t| {
        let setpoint_k = (t >= 60.0).then_some(300.0 + hobtwin::physics::material::ZERO_CELSIUS_K);
        (
            5.0,
            Inputs {
                setpoint_k,
                ..Inputs::default()
            },
        )
    });
    let mut strong = burger.clone();
    hob(&mut strong).max_power_w = 5000.0;
    hob(&mut strong).target_c = 300.0;
    stress("5 kW hob to 300 °C", &mut placed(strong), 660.0, every(5.0));
    for hc in [50.0, 2000.0] {
        let mut scene = burger.clone();
        scene.contact.conductance_w_m2k = Some(hc);
        stress(&format!("Hc {hc} W/m²K"), &mut placed(scene), 660.0, every(5.0));
    }
}

/// Goal: the mechanisms beyond the paper (vapour in the pores, the contact's vapour cushion) keep
/// every invariant on a 5 kW hob driven to 300 °C and in a 5 mm product.
#[test]
fn vapour_in_the_pores_and_the_vapour_cushion_on_a_300_c_pan_and_in_a_thin_product() {
    for name in ["mechanisms/burger-f5-vapour.toml", "mechanisms/burger-f5-cushion.toml"] {
        let mut hot = common::shipped(name);
        hob(&mut hot).max_power_w = 5000.0;
        hob(&mut hot).target_c = 300.0;
        stress(&format!("{name} to 300 °C"), &mut placed(hot), 660.0, every(5.0));
        let mut thin = common::shipped(name);
        thin.product.height_m = 0.005;
        thin.probes.core_height_m = None;
        thin.doneness.cold_spot_skin_m = thin.doneness.cold_spot_skin_m.min(0.001);
        stress(&format!("{name} 5 mm thick"), &mut placed(thin), 660.0, every(5.0));
    }
}

/// Goal: products from 5 to 40 mm thick and 30 to 150 mm across, burger and gel, keep every
/// invariant over a whole cook.
#[test]
fn thin_thick_small_and_wide_products_of_both_kinds() {
    for name in ["burger-f2.toml", "gel-f2.toml"] {
        for (height_m, radius_m) in [(0.005, 0.05), (0.04, 0.05), (0.02, 0.015), (0.02, 0.075)] {
            let mut scene = common::shipped(name);
            scene.product.height_m = height_m;
            scene.product.radius_m = radius_m;
            // The calibrated core height (9 mm) and the cold spot's 3 mm skin are for the 20 mm
            // product: mid-height, and a skin within a thin one.
            scene.probes.core_height_m = None;
            scene.doneness.cold_spot_skin_m = scene.doneness.cold_spot_skin_m.min(0.2 * height_m);
            let label = format!("{name} {:.0} mm thick, {:.0} mm across", height_m * 1e3, radius_m * 2e3);
            stress(&label, &mut placed(scene), 660.0, every(5.0));
        }
    }
}

/// Goal: a two-hour cook (the water runs out, the crust dries) and a product placed on a cold
/// pan or on a 300 °C one keep every invariant.
#[test]
fn a_two_hour_cook_a_cold_pan_and_a_300_c_pan() {
    let burger = common::shipped("burger-f2.toml");
    let long = stress("two hours", &mut placed(burger.clone()), 7200.0, every(10.0));
    assert!(long.calls == 720);
    let mut cold = burger.clone();
    hob(&mut cold).preheat_s = 0.0;
    hob(&mut cold).preheat_within_c = None;
    stress("placed on a cold pan", &mut placed(cold), 660.0, every(5.0));
    let mut hot = burger;
    hob(&mut hot).target_c = 300.0;
    hob(&mut hot).max_power_w = 5000.0;
    hob(&mut hot).preheat_s = 600.0;
    hob(&mut hot).preheat_within_c = Some(5.0);
    let mut twin = placed(hot);
    let pan_c = twin.outputs().pan_sensor_c;
    assert!(pan_c > 290.0, "placed on a pan at {pan_c} °C");
    stress("placed on a 300 °C pan", &mut twin, 660.0, every(5.0));
}

/// Goal: a 22-minute F5 cook turned over at 299 s (1 s calls, as the live twin), with the water
/// moved by the swelling pressure, keeps every invariant to its end: its drained side corner, folding
/// under the shrinkage at about 1250 s, drove a water node negative through a negative
/// transmissibility before the fold was refused (docs/model.md, "where the water's transport is
/// pulled back").
#[test]
fn a_22_minute_f5_cook_flipped_at_299_s_with_the_swelling_transport() {
    let mut twin = placed(common::shipped("burger-f5.toml"));
    stress("swelling F5, before the flip", &mut twin, 299.0, every(1.0));
    twin.flip_product().unwrap();
    let after = stress("swelling F5, flipped at 299 s", &mut twin, 1001.0, every(1.0));
    assert_eq!(after.calls, 1001);
}

/// Goal: a frozen product is refused with a message that names the field and says why: the
/// model has no freezing (no latent heat of ice, no frozen conductivity).
#[test]
fn a_frozen_product_is_refused_clearly() {
    let path = format!("{}/twin-config/burger-f2.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let frozen = regex_free_replace(&text, "initial_temperature_c = ", "-18.0");
    let err = hobtwin::Scene::parse(&frozen, std::path::Path::new("frozen.toml"))
        .unwrap_err()
        .to_string();
    println!("{err}");
    assert!(err.contains("product.initial_temperature_c"), "{err}");
    assert!(err.contains("no freezing"), "{err}");
    assert!(err.contains("-18"), "{err}");
}

/// The text with the value after the first `key` (to the line's end) replaced.
fn regex_free_replace(text: &str, key: &str, value: &str) -> String {
    let start = text.find(key).expect("the key is in the scene") + key.len();
    let end = start + text[start..].find('\n').unwrap();
    format!("{}{value}{}", &text[..start], &text[end..])
}

/// A measured-pan twin (the live service's mode) placed at once.
fn measured(name: &str) -> Twin {
    let scene = common::shipped(name).with_measured_pan(23.4);
    let mut twin = Twin::new(scene).unwrap();
    twin.place_product().unwrap();
    twin
}

fn pan(c: f64) -> Inputs {
    Inputs {
        pan_temperature_k: Some(c + hobtwin::physics::material::ZERO_CELSIUS_K),
        ..Inputs::default()
    }
}

/// Goal: the pan thermocouple's worst sequences — 200 °C steps, ±20 °C noise, a 60 s dropout, a
/// stuck value, spikes to the payload's limit — keep every invariant of a measured-pan twin.
#[test]
fn a_pan_thermocouple_that_jumps_rattles_drops_out_sticks_and_spikes() {
    for name in ["burger-f2.toml", "gel-f2.toml"] {
        let mut twin = measured(name);
        stress(&format!("{name}: 200 °C steps"), &mut twin, 660.0, |t| {
            (
                1.0,
                pan(if ((t / 60.0) as usize).is_multiple_of(2) {
                    220.0
                } else {
                    20.0
                }),
            )
        });
        let mut seed = 7u64;
        let mut twin = measured(name);
        stress(&format!("{name}: ±20 °C noise"), &mut twin, 660.0, |_| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            (1.0, pan(150.0 + 40.0 * (u - 0.5)))
        });
        let mut twin = measured(name);
        stress(&format!("{name}: 60 s dropout"), &mut twin, 660.0, |t| {
            // Samples every second but none between 120 and 180 s: one step over the gap.
            if (120.0..121.0).contains(&t) {
                (60.0, pan(150.0))
            } else {
                (1.0, pan(150.0))
            }
        });
        let mut twin = measured(name);
        stress(&format!("{name}: stuck at 180 °C"), &mut twin, 660.0, |_| {
            (1.0, pan(180.0))
        });
        let mut twin = measured(name);
        let (_, hi) = hobtwin::live::payload::TEMPERATURE_RANGE_C;
        stress(&format!("{name}: spikes to {hi} °C"), &mut twin, 660.0, |t| {
            (1.0, pan(if (t as usize) % 50 == 25 { hi } else { 150.0 }))
        });
    }
}

/// Goal: the stability map (`bench stability`) measures every cell: each run of the grid ends,
/// or says why not, and its error against the short-step reference is finite and, for backward
/// Euler (first order), grows with the step.
#[test]
fn the_stability_map_measures_every_cell() {
    use hobtwin::scene::Integrator;
    use hobtwin::studies::stability::{map, markdown, StabilityGrid};
    let scene = common::shipped("burger-f2-heat-only.toml");
    let grid = StabilityGrid {
        integrators: vec![Integrator::BackwardEuler, Integrator::Bdf2],
        max_steps_s: vec![1.0, 5.0],
        setpoints_c: vec![140.0, 250.0],
        reference_refinement: 4.0,
    };
    let points = map(&scene, &grid, |line| println!("{line}")).unwrap();
    assert_eq!(points.len(), 8);
    for p in &points {
        assert!(p.clean(), "{p:?}");
        assert!(p.error_c.iter().all(|e| e.is_finite()), "{p:?}");
    }
    for sp in [140.0, 250.0] {
        let error = |step: f64| {
            points
                .iter()
                .find(|p| p.integrator == Integrator::BackwardEuler && p.max_step_s == step && p.setpoint_c == sp)
                .unwrap()
                .error_c[0]
        };
        assert!(
            error(5.0) > 2.0 * error(1.0),
            "backward Euler at {sp} °C: {} vs {}",
            error(5.0),
            error(1.0)
        );
    }
    let table = markdown(&points, &grid);
    println!("{table}");
    assert_eq!(
        table.lines().count(),
        2 + 4,
        "a header, a rule and a row per integrator and step"
    );
}

/// Goal: random scenes within the documented ranges — product 5–40 mm thick and 30–150 mm
/// across, burger or gel, H_c 50–2000 W/m²K, setpoint 100–300 °C, hob power 1–5 kW, largest step
/// 0.5–30 s, initial product 2–40 °C, air 15–35 °C — keep every invariant of [`stress`] over
/// their first 120 s on the pan. Deterministic (a fixed seed) so that CI is repeatable;
/// `RANDOM_SCENE_CASES=500 cargo test --release random_scenes` runs a longer search.
#[test]
fn random_scenes_within_the_documented_ranges_keep_every_invariant() {
    let cases = std::env::var("RANDOM_SCENE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12u32);
    let mut draw = common::Cases::seeded(20261215);
    for case in 0..cases {
        let gel = draw.coin();
        let height_m = draw.range(0.005, 0.04);
        let radius_m = draw.range(0.015, 0.075);
        let hc = draw.range(50.0, 2000.0);
        let setpoint_c = draw.range(100.0, 300.0);
        let power_w = draw.range(1000.0, 5000.0);
        let max_step_s = draw.range(0.5, 30.0);
        let product_c = draw.range(2.0, 40.0);
        let air_c = draw.range(15.0, 35.0);
        let mut scene = common::shipped(if gel { "gel-f2.toml" } else { "burger-f2.toml" });
        scene.product.height_m = height_m;
        scene.product.radius_m = radius_m;
        scene.probes.core_height_m = None;
        scene.doneness.cold_spot_skin_m = scene.doneness.cold_spot_skin_m.min(0.2 * height_m);
        scene.product.initial_temperature_c = product_c;
        scene.air.temperature_c = air_c;
        scene.contact.conductance_w_m2k = Some(hc);
        scene.time.max_step_s = max_step_s;
        scene.time.first_step_s = scene.time.first_step_s.min(max_step_s);
        hob(&mut scene).target_c = setpoint_c;
        hob(&mut scene).max_power_w = power_w;
        let name = format!(
            "case {case}: {} {:.1} mm × {:.0} mm, Hc {hc:.0}, {setpoint_c:.0} °C, {power_w:.0} W, steps ≤ {max_step_s:.1} s, \
             product {product_c:.1} °C, air {air_c:.1} °C",
            if gel { "gel" } else { "burger" },
            height_m * 1e3,
            radius_m * 2e3
        );
        let mut twin = Twin::new(scene).unwrap_or_else(|e| panic!("{name}: {e}"));
        twin.preheat_and_place().unwrap_or_else(|e| panic!("{name}: {e}"));
        let call_s = max_step_s.max(5.0);
        stress(&name, &mut twin, 120.0, every(call_s));
    }
}
