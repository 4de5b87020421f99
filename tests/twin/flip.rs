//! Turning the product over and resting it off the pan (issue #7): the physics of the events.

use crate::common;

use hobtwin::twin::{Inputs, Twin};

/// Goal: on a mesh symmetric about mid-height, a flip is a permutation: flipping twice gives back
/// the very same fields, and no enthalpy or water is remapped.
#[test]
fn flipping_twice_on_a_symmetric_mesh_restores_every_field() {
    let mut scene = common::shipped("burger-f2.toml");
    scene.mesh.product_axial_grading = 1.0;
    let mut twin = Twin::new(scene).unwrap();
    twin.preheat_and_place().unwrap();
    twin.step(120.0, &Inputs::default()).unwrap();
    let before = twin.state().unknowns.clone();
    let shrink = twin.outputs().shrinkage_pct.expect("a burger models its shrinkage");
    twin.flip_product().unwrap();
    let once = twin.state().unknowns.clone();
    assert!(
        before.iter().zip(&once).any(|(a, b)| (a - b).abs() > 1.0),
        "the first flip changes the field"
    );
    twin.flip_product().unwrap();
    let largest = before
        .iter()
        .zip(&twin.state().unknowns)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let l = twin.state().ledger;
    println!(
        "largest change after two flips {largest:.2e}; remapped {:.2e} J, {:.2e} kg; shrinkage {shrink:.3} -> {:.3} %",
        l.remap_j,
        l.remap_kg,
        twin.outputs().shrinkage_pct.unwrap()
    );
    assert!(largest < 1e-9, "{largest}");
    assert!(l.remap_j.abs() < 1e-6 && l.remap_kg.abs() < 1e-12);
    assert_eq!(twin.state().flips, 2);
}

/// Goal: after a flip on the shipped (graded) mesh the hot face is on top, the pan heats the
/// cooler one, the remapped enthalpy is small and booked, and the balances stay closed.
#[test]
fn a_flip_puts_the_browned_face_on_top_and_keeps_the_balances() {
    let mut twin = Twin::new(common::shipped("burger-f2.toml")).unwrap();
    twin.preheat_and_place().unwrap();
    twin.step(300.0, &Inputs::default()).unwrap();
    let o = twin.outputs();
    let (top_before, z2mm_before) = (o.top_c, o.z2mm_c);
    twin.flip_product().unwrap();
    let o = twin.outputs();
    let product_j = twin.energy_balance().stored_product_j;
    let l = twin.state().ledger;
    println!(
        "top {top_before:.1} -> {:.1} °C, 2 mm {z2mm_before:.1} -> {:.1} °C; remapped {:.1} J ({:.2e} of the stored), {:.2e} kg",
        o.top_c,
        o.z2mm_c,
        l.remap_j,
        l.remap_j / product_j,
        l.remap_kg
    );
    assert!(o.top_c > top_before + 20.0, "the browned face is now the top");
    assert!(o.z2mm_c < z2mm_before - 10.0, "the cool face is now near the pan");
    assert!((l.remap_j / product_j).abs() < 0.01);
    for _ in 0..60 {
        twin.step(5.0, &Inputs::default()).unwrap();
    }
    let o = twin.outputs();
    println!(
        "300 s later: energy residual {:.2e}, water residual {:.2e}",
        o.energy_residual_fraction,
        o.water_residual_fraction.unwrap()
    );
    assert!(o.energy_residual_fraction.abs() < 1e-5);
    let water_residual = o.water_residual_fraction.expect("the burger models its water");
    assert!(water_residual.abs() < 1e-5);
}

/// Goal: off the pan, the product keeps cooking inside (carry-over): the core goes on warming for a
/// while, then everything cools toward the room; no heat comes from the pan.
#[test]
fn a_removed_product_carries_over_then_cools() {
    let mut twin = Twin::new(common::shipped("burger-f2.toml")).unwrap();
    twin.preheat_and_place().unwrap();
    twin.step(660.0, &Inputs::default()).unwrap();
    let at_removal = twin.outputs();
    twin.remove_product().unwrap();
    assert!(twin.resting());
    let mut peak = at_removal.core_c;
    for _ in 0..120 {
        let o = twin.step(5.0, &Inputs::default()).unwrap();
        peak = peak.max(o.core_c);
    }
    let o = twin.outputs();
    let b = twin.energy_balance();
    println!(
        "core {:.2} °C at removal, peak {peak:.2}, {:.2} after 600 s resting; contact since removal: {:.1} J; residual {:.2e}",
        at_removal.core_c, o.core_c, twin.state().ledger.contact_j, b.residual_fraction
    );
    assert!(peak > at_removal.core_c + 1.0, "carry-over");
    assert!(o.core_c < peak, "then it cools");
    assert!(b.residual_fraction.abs() < 1e-5);
    assert!(twin.remove_product().is_err(), "it is already off the pan");
    assert!(
        twin.flip_product().is_err(),
        "a resting product is not flipped by the pan"
    );
}

/// Goal: the 1D column turns over as the 2D twin does: on a mesh symmetric about mid-height the
/// turn maps every node's temperature and water to its mirror's, exactly, and a second turn gives
/// the fields back; on the shipped graded mesh the remapped enthalpy and water are booked and the
/// balances stay closed over the cook after the turn.
#[test]
fn a_turned_column_mirrors_its_fields_and_keeps_the_balances() {
    use hobtwin::twin::column::{ColumnModel, ColumnTwin};
    let axis = |c: &ColumnTwin| -> Vec<(f64, f64, f64)> {
        c.snapshot()
            .into_iter()
            .filter(|n| n.body == hobtwin::fem::mesh::Body::Product)
            .map(|n| (n.z_m, n.temperature_c, n.water_kg_m3))
            .collect()
    };
    for grading in [1.0, 12.0] {
        let mut scene = common::shipped("burger-f2.toml");
        scene.mesh.product_axial_grading = grading;
        let mut column = ColumnTwin::new(ColumnModel::axis_of(&scene).unwrap());
        column.preheat_and_place().unwrap();
        column.step(300.0, &Inputs::default()).unwrap();
        let before = axis(&column);
        let product_j = column.energy_balance().stored_product_j;
        column.flip_product().unwrap();
        let after = axis(&column);
        let height = before.last().unwrap().0;
        let worst = before
            .iter()
            .zip(after.iter().rev())
            .map(|(b, a)| (b.1 - a.1).abs().max((b.2 - a.2).abs()))
            .fold(0.0, f64::max);
        let b = column.energy_balance();
        let w = column.water_balance();
        println!(
            "grading {grading}: energy residual {:.2e}, water residual {:.2e} ({:.2e} of the stored product enthalpy \
             remapped); bottom {:.1} -> {:.1} °C",
            b.residual_fraction,
            w.residual_fraction,
            (b.stored_product_j - product_j) / product_j,
            before[0].1,
            after[0].1
        );
        assert!(before
            .iter()
            .zip(&after)
            .all(|(b, a)| (b.0 - a.0).abs() < 1e-12 * height));
        assert!(after[0].1 < before[0].1 - 20.0, "the cool face is now on the pan");
        if grading == 1.0 {
            println!("  the mirror's largest difference {worst:.2e}");
            assert!(worst < 1e-9, "on a symmetric mesh the turn is a permutation: {worst}");
            column.flip_product().unwrap();
            let twice = axis(&column);
            let back = before
                .iter()
                .zip(&twice)
                .map(|(b, a)| (b.1 - a.1).abs().max((b.2 - a.2).abs()))
                .fold(0.0, f64::max);
            assert!(back < 1e-9, "two turns give the fields back: {back}");
        }
        for _ in 0..60 {
            column.step(5.0, &Inputs::default()).unwrap();
        }
        let (b, w) = (column.energy_balance(), column.water_balance());
        println!(
            "  300 s after the turn: energy residual {:.2e}, water residual {:.2e}",
            b.residual_fraction, w.residual_fraction
        );
        // The 2D twin's bound after a turn (the column's own residual before it is 4e-6).
        assert!(b.residual_fraction.abs() < 1e-5 && w.residual_fraction.abs() < 1e-5);
        assert!(column.flip_product().is_ok());
        column.remove_product().unwrap();
        assert!(
            column.flip_product().is_err(),
            "a resting product is not turned by the pan"
        );
    }
}

/// Goal: a column started from the 2D twin's axis and turned with it follows the turned twin:
/// turned 60 s after it starts and run 600 s on (burger and gel, F2 and F5), its core stays within
/// 0.3 °C of the twin's, as without a turn (`a_column_started_from_the_twins_axis_follows_the_twin`).
#[test]
fn a_column_turned_with_the_twin_follows_it() {
    use hobtwin::physics::material::ZERO_CELSIUS_K;
    use hobtwin::twin::column::{ColumnModel, ColumnTwin};
    for (name, pan) in [
        ("burger-f2", 137.0),
        ("burger-f5", 200.0),
        ("gel-f2", 137.0),
        ("gel-f5", 200.0),
    ] {
        let scene = common::shipped(&format!("{name}.toml")).with_measured_pan(pan);
        let inputs = Inputs {
            pan_temperature_k: Some(pan + ZERO_CELSIUS_K),
            ..Default::default()
        };
        let mut twin = Twin::new(scene.clone()).unwrap();
        twin.place_product().unwrap();
        for _ in 0..240 {
            twin.step(1.0, &inputs).unwrap();
        }
        let mut column = ColumnTwin::from_axis(ColumnModel::axis_of(&scene).unwrap(), &twin).unwrap();
        let mut worst = 0.0f64;
        for k in 0..66 {
            if k == 6 {
                twin.flip_product().unwrap();
                column.flip_product().unwrap();
            }
            let a = twin.step(10.0, &inputs).unwrap();
            column.step(10.0, &inputs).unwrap();
            worst = worst.max((a.core_c - column.outputs().core_c).abs());
        }
        println!("{name}: turned at 300 s with the twin, the column's core within {worst:.3} °C over 600 s after");
        assert!(worst <= 0.3, "{name}: {worst}");
    }
}
