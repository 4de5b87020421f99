//! The estimator's members: 1D columns of the product on the measured pan, one per parameter
//! point, re-run from placement over the pan's recorded temperatures.

use crate::physics::material::ZERO_CELSIUS_K;
use crate::scene::{ProductDraw, Scene};
use crate::twin::column::{ColumnModel, ColumnTwin};
use crate::twin::{Inputs, TwinError};

/// A placed column of the product `draw` of `scene` on a measured pan at `pan_c` (°C).
pub fn placed_column(scene: &Scene, draw: &ProductDraw, pan_c: f64) -> Result<ColumnTwin, TwinError> {
    let product = draw.apply(scene).with_measured_pan(pan_c);
    let mut column = ColumnTwin::new(ColumnModel::axis_of(&product)?);
    column.set_contact_conductance_factor(draw.contact_factor);
    column.place_product()?;
    Ok(column)
}

/// One step of `step_s` (s) of a column on the measured pan at `pan_c` (°C), held over it.
pub fn step_on_pan(column: &mut ColumnTwin, step_s: f64, pan_c: f64) -> Result<(), TwinError> {
    let inputs = Inputs {
        pan_temperature_k: Some(pan_c + ZERO_CELSIUS_K),
        ..Inputs::default()
    };
    column.step(step_s, &inputs)
}

/// What a member run gives: the column at the end, its heat through the bottom (J) after every
/// `observe_every` steps, and its temperature (°C) at each probe reading.
pub struct Run {
    pub column: ColumnTwin,
    pub heat_j: Vec<f64>,
    pub probe_c: Vec<f64>,
}

/// A probe's reading as the members see it: after `steps` member steps, `depth_m` (m) below the
/// product's top on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeAt {
    pub steps: usize,
    pub depth_m: f64,
}

/// The temperature (°C) of `column` `depth_m` below the top of a product `height_m` tall.
pub fn probe_c(column: &ColumnTwin, height_m: f64, depth_m: f64) -> f64 {
    let z = (height_m - depth_m).clamp(0.0, height_m);
    column.axis_temperatures_c(&[z]).next().unwrap_or(f64::NAN)
}

/// What a member is re-run over: the measured pan from placement and the turns.
#[derive(Debug, Clone, Copy)]
pub struct CookHistory<'a> {
    /// The pan at placement (°C).
    pub first_pan_c: f64,
    /// The pan held over each member step since placement (°C).
    pub grid_c: &'a [f64],
    /// The product was turned over after these many steps (ascending).
    pub flips: &'a [usize],
}

/// A column of `draw` run from placement over `cook`, in steps of `step_s` (s), observed every
/// `observe_every` steps and at the `probes` (in step order).
pub fn run(
    scene: &Scene,
    draw: &ProductDraw,
    cook: CookHistory,
    step_s: f64,
    observe_every: usize,
    probes: &[ProbeAt],
) -> Result<Run, TwinError> {
    let mut column = placed_column(scene, draw, cook.first_pan_c)?;
    let mut heat_j = Vec::with_capacity(cook.grid_c.len() / observe_every.max(1) + 1);
    let mut probe = Vec::with_capacity(probes.len());
    let mut next = probes.iter().peekable();
    let mut turns = cook.flips.iter().peekable();
    for (k, &pan_c) in cook.grid_c.iter().enumerate() {
        while turns.next_if(|&&f| f == k).is_some() {
            column.flip_product()?;
        }
        step_on_pan(&mut column, step_s, pan_c)?;
        if (k + 1) % observe_every == 0 {
            heat_j.push(column.contact_heat_since_placement_j());
        }
        while let Some(p) = next.next_if(|p| p.steps == k + 1) {
            probe.push(probe_c(&column, draw.height_m, p.depth_m));
        }
    }
    // A turn at the latest step.
    for _ in turns {
        column.flip_product()?;
    }
    Ok(Run {
        column,
        heat_j,
        probe_c: probe,
    })
}

/// Points of a member's centre line searched for its cold spot.
const CENTRE_LINE_POINTS: usize = 21;

/// The coldest temperature (°C) on `column`'s axis at least `skin_m` (m) inside the top and the
/// bottom of a product `height_m` tall, as the doneness tracker's cold spot on the 2D twin's
/// centre line.
pub fn cold_spot_c(column: &ColumnTwin, height_m: f64, skin_m: f64) -> f64 {
    let (low, high) = (skin_m.min(0.5 * height_m), (height_m - skin_m).max(0.5 * height_m));
    let heights: Vec<f64> = (0..CENTRE_LINE_POINTS)
        .map(|k| low + (high - low) * k as f64 / (CENTRE_LINE_POINTS - 1) as f64)
        .collect();
    column.axis_temperatures_c(&heights).fold(f64::INFINITY, f64::min)
}

/// The times since placement (s) at which each of `quantities(column)` (°C) first reaches
/// `target_c` (°C) with the pan held at `pan_c` (°C), looking at most `horizon_s` ahead in steps
/// of `step_s` (linear between steps); `None` for one that does not get there.
pub fn arrivals<const N: usize>(
    column: &ColumnTwin,
    target_c: f64,
    pan_c: f64,
    horizon_s: f64,
    step_s: f64,
    quantities: impl Fn(&ColumnTwin) -> [f64; N],
) -> Result<[Option<f64>; N], TwinError> {
    let mut ahead = column.clone();
    ahead.look_ahead(crate::twin::LookAhead {
        max_step_s: step_s,
        newton_tolerance_factor: 100.0,
        mechanics_interval_s: 60.0,
    });
    let start = ahead.time_since_placement_s();
    let mut before = (start, quantities(&ahead));
    let mut found = before.1.map(|q| (q >= target_c).then_some(start));
    while found.iter().any(Option::is_none) && ahead.time_since_placement_s() < start + horizon_s {
        step_on_pan(&mut ahead, step_s, pan_c)?;
        let now = (ahead.time_since_placement_s(), quantities(&ahead));
        for k in 0..N {
            if found[k].is_none() && now.1[k] >= target_c {
                let f = (target_c - before.1[k]) / (now.1[k] - before.1[k]);
                found[k] = Some(before.0 + f * (now.0 - before.0));
            }
        }
        before = now;
    }
    Ok(found)
}

/// The time since placement (s) at which `column`'s core reaches `target_c` (°C) with the pan
/// held at `pan_c`, looking at most `horizon_s` ahead in steps of `step_s`; `None` if it does not.
pub fn time_to_core(
    column: &ColumnTwin,
    target_c: f64,
    pan_c: f64,
    horizon_s: f64,
    step_s: f64,
) -> Result<Option<f64>, TwinError> {
    Ok(arrivals(column, target_c, pan_c, horizon_s, step_s, |c| [c.core_c()])?[0])
}
