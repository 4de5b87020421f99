//! The 1D tier's own solver ([`hobtwin::twin::column`]) against the same column solved by `Twin` (one
//! Q9 element across, a symmetry side): the same model, so the same numbers up to the Newton
//! tolerance and the Q9 column's radial round-off; and its own energy and water balances.

use crate::common;

use hobtwin::scene::Scene;
use hobtwin::studies::simulate::Row;

fn column_scene(name: &str) -> Scene {
    let mut s = Scene::load(std::path::Path::new(&format!("twin-config/{name}.toml"))).unwrap();
    s.mesh.column = true;
    s.mechanics = None;
    s
}

/// Largest |difference| over the rows of core, z2mm, top (°C), weight loss and the three
/// moisture zones (%).
fn largest_differences(a: &[Row], b: &[Row]) -> [f64; 5] {
    assert_eq!(a.len(), b.len());
    let mut worst = [0.0f64; 5];
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (&x.outputs, &y.outputs);
        assert!(
            (x.time_s - y.time_s).abs() < 1e-9,
            "rows at {} and {}",
            x.time_s,
            y.time_s
        );
        assert_eq!(
            x.weight_loss_pct.is_some(),
            y.weight_loss_pct.is_some(),
            "both tiers model the water, or neither"
        );
        // Neither has the water outputs: their differences count as 0.
        let difference = |p: Option<f64>, q: Option<f64>| p.zip(q).map_or(0.0, |(p, q)| (p - q).abs());
        let zones = [
            difference(x.moisture_lower_pct, y.moisture_lower_pct),
            difference(x.moisture_center_pct, y.moisture_center_pct),
            difference(x.moisture_upper_pct, y.moisture_upper_pct),
        ];
        let d = [
            (x.core_c - y.core_c).abs(),
            (x.z2mm_c - y.z2mm_c).abs(),
            (x.top_c - y.top_c).abs(),
            difference(x.weight_loss_pct, y.weight_loss_pct),
            zones.iter().cloned().fold(0.0, f64::max),
        ];
        for (w, v) in worst.iter_mut().zip(d) {
            assert!(v.is_finite(), "a non-finite output at t = {}", x.time_s);
            *w = w.max(v);
        }
    }
    worst
}

#[test]
fn the_1d_solver_matches_the_column_solved_by_the_2d_twin() {
    for name in [
        "burger-f2",
        "burger-f5",
        "gel-f2",
        "gel-f5",
        "mechanisms/burger-f2-swelling",
        "mechanisms/burger-f5-vapour",
        "mechanisms/burger-f2-cushion",
        "mechanisms/gel-f2-drainage",
        "mechanisms/burger-f2-diffusion",
        "mechanisms/gel-f5-diffusion",
    ] {
        let scene = column_scene(name);
        let lean = hobtwin::studies::simulate::simulate(&scene, |_| {}).unwrap();
        let q9 = hobtwin::studies::simulate::simulate_with_forecasts(&scene, None, |_| {}).unwrap();
        let d = largest_differences(&lean.rows, &q9.rows);
        println!(
            "{name}: 1D solver {:.4} s ({} unknowns, {} steps), 2D twin's column {:.4} s ({} unknowns); largest \
             differences: core {:.4} °C, z2mm {:.4} °C, top {:.4} °C, weight loss {:.4} %, moisture {:.4} %",
            lean.wall_time_s, lean.unknowns, lean.steps, q9.wall_time_s, q9.unknowns, d[0], d[1], d[2], d[3], d[4]
        );
        // The same 1D model: the Q9 column is uniform along r (its side a symmetry face), so the
        // two differ by the Newton tolerance's effect (10⁻⁴ K per step).
        assert!(d[0] < 0.005, "{name}: core differs by {} °C", d[0]);
        assert!(d[1] < 0.005, "{name}: z2mm differs by {} °C", d[1]);
        assert!(d[2] < 0.005, "{name}: top differs by {} °C", d[2]);
        assert!(d[3] < 0.002, "{name}: weight loss differs by {} %", d[3]);
        assert!(d[4] < 0.005, "{name}: moisture differs by {} %", d[4]);
        // Energies: the hob's since placement (whole hob) and the product's (scaled to the whole product).
        let (a, b) = (&lean.rows.last().unwrap().outputs, &q9.rows.last().unwrap().outputs);
        let (a_hob_j, b_hob_j) = (a.energy_j.unwrap(), b.energy_j.unwrap());
        assert!((a_hob_j - b_hob_j).abs() < 1e-4 * b_hob_j, "{name}: hob energy");
        assert!(
            (a.absorbed_energy_j - b.absorbed_energy_j).abs() < 1e-4 * b.absorbed_energy_j,
            "{name}: absorbed {} vs {}",
            a.absorbed_energy_j,
            b.absorbed_energy_j
        );
        assert!(
            lean.unknowns * 3 <= q9.unknowns,
            "the 1D solver has a third of the unknowns"
        );
    }
}

/// With the burger's `[mechanics]` too: the shrinking column's balances close as the rigid one's.
#[test]
fn the_1d_solver_conserves_energy_and_water() {
    let mut shrinking = Scene::load(std::path::Path::new("twin-config/burger-f5.toml")).unwrap();
    shrinking.mesh.column = true;
    let scenes = [
        "burger-f5",
        "gel-f5",
        "mechanisms/burger-f2-swelling",
        "mechanisms/burger-f5-vapour",
        "mechanisms/burger-f5-cushion",
        "mechanisms/gel-f5-drainage",
    ]
    .map(|name| (name.to_string(), column_scene(name)))
    .into_iter()
    .chain([("burger-f5, shrinking".to_string(), shrinking)]);
    for (name, scene) in scenes {
        let sim = hobtwin::studies::simulate::simulate(&scene, |_| {}).unwrap();
        if scene.mechanics.is_some() {
            let shrinkage = sim.rows.last().and_then(|r| r.outputs.shrinkage_pct);
            assert!(shrinkage.is_some_and(|s| s > 1.0), "{name}: {shrinkage:?}");
        }
        let (energy, water) = (sim.energy_balance, sim.water_balance.unwrap());
        // Exact but for the Newton tolerance (10⁻⁴ K on every step), as the 2D twin's. The 1D
        // solver reports its balances scaled to the whole product, and so is the bound.
        let whole = Scene {
            mesh: hobtwin::scene::MeshConfig {
                column: false,
                ..scene.mesh.clone()
            },
            ..scene.clone()
        };
        let (energy_bound, water_bound) = (
            common::newton_energy_bound_j(&whole, sim.steps),
            common::newton_water_bound_kg(&whole, sim.steps),
        );
        println!(
            "{name}: energy residual {:.2e} J ({:.1e} of supplied; bound {energy_bound:.1e} J), water {:.2e} kg \
             ({:.1e} of initial; bound {water_bound:.1e} kg)",
            energy.residual_j, energy.residual_fraction, water.residual_kg, water.residual_fraction
        );
        assert!(
            energy.residual_j.abs() <= energy_bound,
            "{name}: energy residual {energy:?}"
        );
        assert!(
            water.residual_kg.abs() <= water_bound,
            "{name}: water residual {water:?}"
        );
        assert!(energy.evaporation_j > 0.0 && water.evaporated_kg > 0.0);
    }
}

#[test]
fn the_1d_solver_on_a_measured_pan_matches_the_2d_twin() {
    let scene = column_scene("burger-f5");
    // A pan that heats, holds and sags (°C every second).
    let series: Vec<(f64, f64)> = (0..300)
        .map(|i| {
            let t = i as f64;
            (
                1.0,
                120.0 + 80.0 * (1.0 - (-t / 40.0).exp()) - 0.05 * (t - 150.0).max(0.0),
            )
        })
        .collect();
    let lean = hobtwin::studies::simulate::simulate_measured_pan(&scene, &series).unwrap();
    let q9 = {
        let mut twin = hobtwin::Twin::new(scene.with_measured_pan(series[0].1)).unwrap();
        twin.place_product().unwrap();
        series
            .iter()
            .map(|&(dt, pan_c)| {
                twin.step(
                    dt,
                    &hobtwin::Inputs {
                        pan_temperature_k: Some(pan_c + 273.15),
                        ..Default::default()
                    },
                )
                .unwrap()
            })
            .collect::<Vec<_>>()
    };
    let rows = |o: &[hobtwin::Outputs]| o.iter().map(Row::from_outputs).collect::<Vec<_>>();
    let d = largest_differences(&rows(&lean), &rows(&q9));
    println!(
        "measured pan: core {:.4} °C, z2mm {:.4} °C, top {:.4} °C, weight loss {:.4} %",
        d[0], d[1], d[2], d[3]
    );
    assert!(d[0] < 0.005 && d[1] < 0.005 && d[2] < 0.005 && d[3] < 0.002, "{d:?}");
}

#[test]
fn a_column_scene_runs_on_the_1d_solver_offline() {
    let scene = column_scene("gel-f2");
    let sim = hobtwin::studies::simulate::simulate(&scene, |_| {}).unwrap();
    let lean = hobtwin::twin::column::ColumnModel::new(&scene).unwrap();
    assert_eq!(sim.unknowns, lean.unknowns(), "the 1D solver's unknowns");
    let q9 = hobtwin::studies::simulate::simulate_with_forecasts(&scene, None, |_| {}).unwrap();
    assert_ne!(sim.unknowns, q9.unknowns, "not the Q9 column's");
    // Built in code with mechanics, the column shrinks (as the disc's axis); a scene file asking
    // for a shrinking column is refused with the reason, since the live 2D twin would solve it
    // as a narrow column.
    let mut with_mechanics = column_scene("burger-f2");
    with_mechanics.mechanics = Scene::load(std::path::Path::new("twin-config/burger-f2.toml"))
        .unwrap()
        .mechanics;
    let shrunk = hobtwin::studies::simulate::simulate(&with_mechanics, |_| {}).unwrap();
    let shrinkage = shrunk.rows.last().and_then(|r| r.outputs.shrinkage_pct);
    assert!(shrinkage.is_some_and(|s| s > 1.0), "{shrinkage:?}");
    let text = std::fs::read_to_string("twin-config/burger-f2.toml").unwrap().replacen(
        "[mesh]\n",
        "[mesh]\ncolumn = true\n",
        1,
    );
    let path = common::temp_path("shrinking-column.toml");
    std::fs::write(&path, text).unwrap();
    let err = Scene::load(&path).unwrap_err().to_string();
    assert!(err.contains("mesh.column") && err.contains("mechanics"), "{err}");
}

#[test]
fn a_slow_step_growth_still_reaches_the_largest_step() {
    // Growth 1.3 and 5 s output rows: rounding 5 s into pieces of the wanted 3.25 s gave two of
    // 2.5 s for ever, so `max_step_s = 5` never took effect. Both solvers now reach it.
    let mut b1 = Scene::load(std::path::Path::new("twin-config/bench/b1-f2.toml")).unwrap();
    assert_eq!(b1.time.step_growth, 1.3);
    b1.time.max_step_s = 5.0;
    let twin = hobtwin::studies::simulate::simulate(&b1, |_| {}).unwrap();
    let mut column = column_scene("gel-f2");
    column.time.step_growth = 1.3;
    column.time.max_step_s = 5.0;
    let lean = hobtwin::studies::simulate::simulate(&column, |_| {}).unwrap();
    // The ramp from 0.01 s to 5 s at ×1.3 takes 24 steps; then one step per 5 s row.
    for (what, steps, duration) in [("2D twin", twin.steps, 660.0), ("1D solver", lean.steps, 660.0 + 110.0)] {
        println!("{what}: {steps} steps");
        assert!(
            (steps as f64) < duration / 5.0 + 2.0 * 30.0,
            "{what}: {steps} steps: the step stays below max_step_s"
        );
    }
}

#[test]
fn the_1d_solver_matches_the_2d_twin_without_water_and_on_a_thicker_pan_mesh() {
    // Heat only (the water held, the evaporation sink at the contact as heat), and the pan on
    // five elements through its thickness (its sensor column then lies outside the band of the
    // rest and is applied by Sherman–Morrison).
    let mut heat_only = column_scene("burger-f5");
    heat_only.moisture = None;
    let mut thick_pan = column_scene("gel-f2");
    thick_pan.mesh.pan_axial = 5;
    for (what, scene) in [("heat only", heat_only), ("pan on 5 elements", thick_pan)] {
        let lean = hobtwin::studies::simulate::simulate(&scene, |_| {}).unwrap();
        let q9 = hobtwin::studies::simulate::simulate_with_forecasts(&scene, None, |_| {}).unwrap();
        let d = largest_differences(&lean.rows, &q9.rows);
        println!("{what}: core {:.4} °C, z2mm {:.4} °C, top {:.4} °C", d[0], d[1], d[2]);
        assert!(d[0] < 0.005 && d[1] < 0.005 && d[2] < 0.005, "{what}: {d:?}");
        assert!(lean.energy_balance.residual_fraction.abs() < 1e-5, "{what}");
    }
}

#[test]
fn the_1d_solver_refuses_bad_inputs_and_a_second_placement() {
    let scene = column_scene("burger-f2");
    let mut twin = hobtwin::twin::column::ColumnTwin::new(hobtwin::twin::column::ColumnModel::new(&scene).unwrap());
    for (dt, inputs, what) in [
        (f64::NAN, hobtwin::Inputs::default(), "step length"),
        (
            1.0,
            hobtwin::Inputs {
                power_w: Some(-5.0),
                ..Default::default()
            },
            "power_w",
        ),
        (
            1.0,
            hobtwin::Inputs {
                pan_temperature_k: Some(f64::INFINITY),
                ..Default::default()
            },
            "pan_temperature_k",
        ),
    ] {
        let err = twin.step(dt, &inputs).unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    }
    twin.place_product().unwrap();
    assert!(matches!(twin.place_product(), Err(hobtwin::TwinError::AlreadyPlaced)));
}

/// Goal: with the burger's `[mechanics]`, the 1D solver shrinks the column as the disc's axis (a
/// plate: one in-plane stretch, each layer free along z; `physics::solid::plate`) and, on a
/// measured pan, follows the 2D twin's core within 0.3 °C and z2mm within 0.1 °C over 900 s,
/// where the rigid column falls more than 2 °C behind; the axis's thickness agrees within 0.5 %.
/// (The core's 0.3 °C: 0.23 on the shipped mesh, 0.26 on 12 uniform elements along r, so it is the
/// plate's own difference from the disc, not the mesh's.)
#[test]
fn the_shrinking_column_follows_the_2d_twins_axis() {
    use hobtwin::physics::material::ZERO_CELSIUS_K;
    use hobtwin::twin::column::{ColumnModel, ColumnTwin};
    use hobtwin::twin::{Inputs, Twin};
    let pan = 137.0;
    let scene = Scene::load(std::path::Path::new("twin-config/burger-f2.toml"))
        .unwrap()
        .with_measured_pan(pan);
    let mut twin = Twin::new(scene.clone()).unwrap();
    let column_of = |mechanics: bool| {
        let mut s = scene.clone();
        s.mesh.column = true;
        if !mechanics {
            s.mechanics = None;
        }
        ColumnTwin::new(ColumnModel::new(&s).unwrap())
    };
    let (mut shrinking, mut rigid) = (column_of(true), column_of(false));
    twin.place_product().unwrap();
    shrinking.place_product().unwrap();
    rigid.place_product().unwrap();
    let inputs = Inputs {
        pan_temperature_k: Some(pan + ZERO_CELSIUS_K),
        ..Default::default()
    };
    let mut worst = [0.0f64; 2];
    for _ in 0..900 {
        let a = twin.step(1.0, &inputs).unwrap();
        shrinking.step(1.0, &inputs).unwrap();
        rigid.step(1.0, &inputs).unwrap();
        let b = shrinking.outputs();
        worst[0] = worst[0].max((a.core_c - b.core_c).abs());
        worst[1] = worst[1].max((a.z2mm_c - b.z2mm_c).abs());
    }
    let (a, b, c) = (twin.outputs(), shrinking.outputs(), rigid.outputs());
    // The 2D axis's thickness: its top node, displaced.
    let axis_top = twin
        .snapshot()
        .into_iter()
        .filter(|n| n.r_m.abs() < 1e-12)
        .map(|n| n.z_m + n.displacement_z_m)
        .fold(f64::NEG_INFINITY, f64::max);
    let thickness = shrinking.shape().unwrap().mean_thickness_m;
    println!(
        "over 900 s the shrinking column's core within {:.3} °C and z2mm within {:.3} °C of the 2D twin; at 900 s \
         core 2D {:.2}, shrinking {:.2}, rigid {:.2} °C; axis thickness 2D {:.3} mm, column {:.3} mm",
        worst[0],
        worst[1],
        a.core_c,
        b.core_c,
        c.core_c,
        1e3 * axis_top,
        1e3 * thickness
    );
    assert!(worst[0] <= 0.3 && worst[1] <= 0.1, "{worst:?}");
    assert!(
        a.core_c - c.core_c > 2.0,
        "the rigid column lags: {} vs {}",
        c.core_c,
        a.core_c
    );
    assert!((thickness / axis_top - 1.0).abs() < 0.005, "{thickness} vs {axis_top}");
}

/// Goal: a column started from a 2D twin's axis (`ColumnTwin::from_axis`) forecasts that axis: run
/// side by side for 600 s on the held pan, from F2 and F5 states before and after a turn, burger and
/// gel, its core stays within 0.3 °C of the twin's (burger-f2 from 120 s: 0.20 on the shipped mesh,
/// 0.22 on 12 uniform elements along r: the column's own physics), and the coldest point of the axis 3 mm inside
/// the faces (the cold spot's search line) within 0.6 °C (0.05–0.51 °C: the column runs cooler
/// near a drying face late in the cook).
#[test]
fn a_column_started_from_the_twins_axis_follows_the_twin() {
    use hobtwin::physics::material::ZERO_CELSIUS_K;
    use hobtwin::twin::column::{ColumnModel, ColumnTwin};
    use hobtwin::twin::{Inputs, Twin};
    for (name, pan, at, flip) in [
        ("burger-f2", 137.0, 120.0, None),
        ("burger-f5", 200.0, 330.0, Some(300.0)),
        ("gel-f2", 137.0, 240.0, None),
        ("gel-f5", 200.0, 330.0, Some(300.0)),
    ] {
        let scene = Scene::load(std::path::Path::new(&format!("twin-config/{name}.toml")))
            .unwrap()
            .with_measured_pan(pan);
        let inputs = Inputs {
            pan_temperature_k: Some(pan + ZERO_CELSIUS_K),
            ..Default::default()
        };
        let mut twin = Twin::new(scene.clone()).unwrap();
        twin.place_product().unwrap();
        while twin.outputs().time_s < at - 1e-9 {
            twin.step(1.0, &inputs).unwrap();
            if flip.is_some_and(|f| (twin.outputs().time_s - f).abs() < 1e-9) {
                twin.flip_product().unwrap();
            }
        }
        let mut column_scene = scene.clone();
        column_scene.mesh.column = true;
        let mut column = ColumnTwin::from_axis(ColumnModel::new(&column_scene).unwrap(), &twin).unwrap();
        assert!(
            (column.outputs().core_c - twin.outputs().core_c).abs() < 1e-9,
            "{name}: the same start"
        );
        let interior = |fields: Vec<hobtwin::twin::NodeSample>| {
            let axis: Vec<_> = fields
                .into_iter()
                .filter(|n| n.r_m.abs() < 1e-12 && n.body == hobtwin::fem::mesh::Body::Product)
                .collect();
            let top = axis.iter().map(|n| n.z_m).fold(0.0, f64::max);
            axis.iter()
                .filter(|n| n.z_m >= 3e-3 && n.z_m <= top - 3e-3)
                .map(|n| n.temperature_c)
                .fold(f64::INFINITY, f64::min)
        };
        let mut worst = [0.0f64; 2];
        for _ in 0..60 {
            let a = twin.step(10.0, &inputs).unwrap();
            let b = column.step(10.0, &inputs).map(|()| column.outputs()).unwrap();
            worst[0] = worst[0].max((a.core_c - b.core_c).abs());
            worst[1] = worst[1].max((interior(twin.snapshot()) - interior(column.snapshot())).abs());
        }
        println!(
            "{name} from {at} s: over 600 s the column's core within {:.3} °C, the axis's coldest interior point within \
             {:.3} °C",
            worst[0], worst[1]
        );
        assert!(worst[0] <= 0.3 && worst[1] <= 0.6, "{name}: {worst:?}");
    }
}
