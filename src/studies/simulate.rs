//! Offline simulation of a scene: preheat, placement, and a row of outputs every
//! `output_interval_s` of simulated time.

use std::io::Write;
use std::time::Instant;

use serde::Serialize;

use crate::physics::energy::{EnergyBalance, WaterBalance};
use crate::scene::Scene;
use crate::twin::column::{ColumnModel, ColumnTwin};
use crate::twin::{Cook, Inputs, NodeSample, Outputs, Twin, TwinError};

/// One CSV column: its name and its value in a row (`None`: not modelled, or no doneness or
/// forecast yet; written `NaN`).
#[derive(Clone, Copy)]
pub struct Column {
    pub name: &'static str,
    pub value: fn(&Row) -> Option<f64>,
}

/// A forecast's arrival time as a column: `inf` where it found the event not reachable within its
/// horizon.
fn arrival(time: Option<f64>) -> Option<f64> {
    Some(time.unwrap_or(f64::INFINITY))
}

macro_rules! columns {
    ($($name:literal => $value:expr),* $(,)?) => {
        [$(Column { name: $name, value: $value }),*]
    };
}

/// The CSV columns, in order: the twin's [`Outputs`] (Sect. 3.5–3.7), then doneness now and the
/// latest forecast (issue #7).
pub const CSV_COLUMNS: [Column; 30] = columns![
    "t_s" => |r| Some(r.outputs.time_s),
    "pan_sensor_c" => |r| Some(r.outputs.pan_sensor_c),
    "power_w" => |r| r.outputs.power_w,
    "energy_j" => |r| r.outputs.energy_j,
    "core_c" => |r| Some(r.outputs.core_c),
    "z2mm_c" => |r| Some(r.outputs.z2mm_c),
    "top_c" => |r| Some(r.outputs.top_c),
    "absorbed_energy_j" => |r| Some(r.outputs.absorbed_energy_j),
    "weight_loss_pct" => |r| r.outputs.weight_loss_pct,
    "evap_loss_pct" => |r| r.outputs.evap_loss_pct,
    "drip_loss_pct" => |r| r.outputs.drip_loss_pct,
    "shrinkage_pct" => |r| r.outputs.shrinkage_pct,
    "moisture_lower_pct" => |r| r.outputs.moisture_lower_pct,
    "moisture_center_pct" => |r| r.outputs.moisture_center_pct,
    "moisture_upper_pct" => |r| r.outputs.moisture_upper_pct,
    "cold_spot_c" => |r| r.doneness.map(|d| d.cold_spot_c),
    "cold_spot_z_m" => |r| r.doneness.map(|d| d.cold_spot_z_m),
    "percent_to_target_pct" => |r| r.doneness.map(|d| d.percent_to_target),
    "log_reduction" => |r| r.doneness.map(|d| d.log_reduction),
    "seconds_above_threshold_s" => |r| r.doneness.map(|d| d.seconds_above_threshold_s),
    "browning_first_side_s" => |r| r.doneness.map(|d| d.browning_first_side_s),
    "browning_second_side_s" => |r| r.doneness.map(|d| d.browning_second_side_s),
    "water_retained_pct" => |r| r.doneness.map(|d| d.water_retained_pct),
    "energy_supplied_j" => |r| r.doneness.map(|d| d.energy_supplied_j),
    "core_target_at_s" => |r| r.forecast.and_then(|f| arrival(f.core.at_s)),
    "core_target_earliest_s" => |r| r.forecast.and_then(|f| arrival(f.core.earliest_s)),
    "core_target_latest_s" => |r| r.forecast.and_then(|f| arrival(f.core.latest_s)),
    "cold_spot_target_at_s" => |r| r.forecast.and_then(|f| arrival(f.cold_spot.at_s)),
    "cold_spot_target_earliest_s" => |r| r.forecast.and_then(|f| arrival(f.cold_spot.earliest_s)),
    "cold_spot_target_latest_s" => |r| r.forecast.and_then(|f| arrival(f.cold_spot.latest_s)),
];

/// One output row: the twin's outputs, and where doneness is followed, doneness now and the
/// latest forecast.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Row {
    pub outputs: Outputs,
    pub doneness: Option<crate::doneness::DonenessNow>,
    pub forecast: Option<crate::doneness::Forecast>,
}

impl Row {
    fn from_twin(twin: &Twin) -> Row {
        Row::from_outputs(&twin.outputs())
    }

    pub fn from_outputs(o: &Outputs) -> Row {
        Row {
            outputs: *o,
            doneness: None,
            forecast: None,
        }
    }

    /// The row with doneness now and the latest forecast filled in.
    pub fn with_doneness(
        mut self,
        now: &crate::doneness::DonenessNow,
        forecast: Option<&crate::doneness::Forecast>,
    ) -> Row {
        self.doneness = Some(*now);
        self.forecast = forecast.copied();
        self
    }

    /// The row of a driver step (outputs and, for a placed product, doneness).
    pub fn from_step(step: &crate::live::driver::DriverStep) -> Row {
        let row = Row::from_outputs(&step.outputs);
        match &step.doneness {
            Some(d) => row.with_doneness(&d.now, d.forecast.as_ref()),
            None => row,
        }
    }

    /// The value of the column named `name`, if there is such a column (`None` inside: not known).
    pub fn column(&self, name: &str) -> Option<Option<f64>> {
        CSV_COLUMNS.iter().find(|c| c.name == name).map(|c| (c.value)(self))
    }

    /// The values in [`CSV_COLUMNS`] order, `NaN` where not known.
    pub fn values(&self) -> [f64; 30] {
        CSV_COLUMNS.map(|c| (c.value)(self).unwrap_or(f64::NAN))
    }
}

/// The result of a simulation.
#[derive(Debug, Clone, Serialize)]
pub struct Simulation {
    pub rows: Vec<Row>,
    /// Wall time of the whole run, model build included (s).
    pub wall_time_s: f64,
    /// The part of `wall_time_s` that built the model (mesh, sparsity, symbolic factorisation,
    /// element tables) before the first step (s).
    pub model_build_s: f64,
    pub steps: usize,
    pub unknowns: usize,
    pub newton_iterations: usize,
    /// All solver counters (retried steps, positivity restarts, factorisations).
    pub solver: crate::twin::SolverStats,
    /// Time from switch-on to placement (s).
    pub preheat_s: f64,
    pub energy_balance: EnergyBalance,
    /// Present when the scene models moisture.
    pub water_balance: Option<WaterBalance>,
    /// The deformed shape at the end; present when the scene models the mechanics.
    pub shape: Option<crate::physics::solid::mechanics::Shape>,
    /// The nodal fields at the end.
    #[serde(skip)]
    pub final_fields: Vec<NodeSample>,
}

/// Runs `scene` from switch-on to `duration_s` after placement. `progress` is called with the
/// fraction done after each row.
///
/// A column scene (`[mesh] column = true`, the 1D tier) runs on the 1D solver
/// ([`crate::twin::column`]): the same model, without the doneness columns (those need the 2D
/// twin's centre line; `hobtwin simulate` runs a column through [`Twin`] with them).
pub fn simulate(scene: &Scene, progress: impl FnMut(f64)) -> Result<Simulation, TwinError> {
    if scene.mesh.column {
        let start = Instant::now();
        let mut column = ColumnTwin::new(ColumnModel::new(scene)?);
        let model_build_s = start.elapsed().as_secs_f64();
        column.preheat_and_place()?;
        return cook(
            &mut column,
            scene,
            start,
            model_build_s,
            |c| Ok(Row::from_outputs(&c.outputs())),
            progress,
        );
    }
    simulate_with_forecasts(scene, None, progress)
}

/// [`simulate`], with a doneness forecast at the output rows every `forecast_interval_s` of
/// cooking (none: the forecast columns stay NaN).
pub fn simulate_with_forecasts(
    scene: &Scene,
    forecast_interval_s: Option<f64>,
    progress: impl FnMut(f64),
) -> Result<Simulation, TwinError> {
    let start = Instant::now();
    let mut twin = Twin::new(scene.clone())?;
    let model_build_s = start.elapsed().as_secs_f64();
    twin.preheat_and_place()?;
    let mut tracker = crate::doneness::DonenessTracker::new(&scene.doneness, &twin);
    let inputs = Inputs::default();
    let mut forecast = None;
    let mut forecast_at = f64::NEG_INFINITY;
    let row = |twin: &Twin| -> Result<Row, TwinError> {
        let Some(now) = tracker.update(twin) else {
            return Ok(Row::from_twin(twin));
        };
        if let Some(every) = forecast_interval_s.filter(|e| *e > 0.0) {
            if now.time_s - forecast_at >= every - 1e-9 {
                forecast = Some(crate::doneness::forecast(twin, &tracker, &inputs)?);
                forecast_at = now.time_s;
            }
        }
        Ok(Row::from_twin(twin).with_doneness(&now, forecast.as_ref()))
    };
    cook(&mut twin, scene, start, model_build_s, row, progress)
}

/// The offline cook of a just-placed product on either tier: a row at placement, one every output
/// interval, and one at the end.
fn cook<T: Cook>(
    twin: &mut T,
    scene: &Scene,
    start: Instant,
    model_build_s: f64,
    mut row: impl FnMut(&T) -> Result<Row, TwinError>,
    mut progress: impl FnMut(f64),
) -> Result<Simulation, TwinError> {
    let preheat_s = twin.clock_s();
    let interval = scene.output_interval_s;
    let count = (scene.duration_s / interval + 1e-9).floor() as usize;
    let mut rows = Vec::with_capacity(count + 2);
    let inputs = Inputs::default();
    rows.push(row(twin)?);
    for k in 1..=count {
        let target = k as f64 * interval;
        twin.step(target - twin.outputs().time_s, &inputs)?;
        rows.push(row(twin)?);
        progress(target / scene.duration_s);
    }
    let last = twin.outputs().time_s;
    if scene.duration_s - last > 1e-9 * scene.duration_s {
        twin.step(scene.duration_s - last, &inputs)?;
        rows.push(row(twin)?);
    }
    let stats = twin.stats();
    Ok(Simulation {
        rows,
        wall_time_s: start.elapsed().as_secs_f64(),
        model_build_s,
        steps: stats.steps,
        unknowns: twin.unknowns(),
        newton_iterations: stats.newton_iterations,
        solver: stats,
        preheat_s,
        energy_balance: twin.energy_balance(),
        water_balance: twin.water_balance(),
        shape: twin.shape(),
        final_fields: twin.snapshot(),
    })
}

/// Runs `scene`'s product offline on a measured pan-temperature series, as the live twin does with
/// a hob's thermocouple: placed at once, then stepped over each `(step_s, pan_c)` holding that pan
/// temperature (°C). Returns the outputs after every step.
pub fn simulate_measured_pan(scene: &Scene, series: &[(f64, f64)]) -> Result<Vec<Outputs>, TwinError> {
    let first_c = series.first().map_or(scene.product.initial_temperature_c, |s| s.1);
    let scene = scene.with_measured_pan(first_c);
    if scene.mesh.column {
        follow_pan(&mut ColumnTwin::new(ColumnModel::new(&scene)?), series)
    } else {
        follow_pan(&mut Twin::new(scene)?, series)
    }
}

fn follow_pan(twin: &mut impl Cook, series: &[(f64, f64)]) -> Result<Vec<Outputs>, TwinError> {
    twin.place_product()?;
    series
        .iter()
        .map(|&(step_s, pan_c)| {
            twin.step(
                step_s,
                &Inputs {
                    pan_temperature_k: Some(pan_c + crate::physics::material::ZERO_CELSIUS_K),
                    ..Inputs::default()
                },
            )
        })
        .collect()
}

/// The twin on one hob's recorded inputs, as the live service takes them.
#[derive(Debug, Clone, Default)]
pub struct ReplayRun {
    /// Each twin step with the log time (ns) of the input that completed it.
    pub steps: Vec<(u64, crate::live::driver::DriverStep)>,
    /// The hob's input messages fed in.
    pub inputs: u64,
    /// Inputs refused (invalid payload, time going back, unknown scene, …).
    pub rejected: u64,
    pub last_rejection: Option<String>,
    pub wall_time_s: f64,
    /// The solver's work of the twin at the end (its sub-steps and Newton iterations).
    pub solver: Option<crate::twin::SolverStats>,
    /// Where the estimation last stood, where the scene asked for it.
    pub estimation: Option<String>,
}

impl ReplayRun {
    /// The rows of the placed product's steps.
    pub fn rows(&self) -> Vec<Row> {
        self.steps
            .iter()
            .filter(|(_, s)| s.outputs.placed)
            .map(|(_, s)| Row::from_step(s))
            .collect()
    }

    /// One line on the run and one on its last prediction.
    pub fn report(&self, replayed: &str, read: &str, hob: &str) -> String {
        let mut report = format!(
            "replayed {replayed} ({read}): hob {hob}, {} inputs, {} twin steps{}, {} refused{}, wall {:.3} s\n",
            self.inputs,
            self.steps.len(),
            self.solver.map_or(String::new(), |s| format!(
                " ({} solver steps, {} Newton iterations)",
                s.steps, s.newton_iterations
            )),
            self.rejected,
            self.last_rejection
                .as_ref()
                .map_or(String::new(), |r| format!(" (last: {r})")),
            self.wall_time_s
        );
        if let Some((_, last)) = self.steps.iter().rev().find(|(_, s)| s.outputs.placed) {
            let o = &last.outputs;
            report += &format!(
                "  at t = {:.0} s: core {:.2} °C, z2mm {:.2} °C, top {:.2} °C; weight loss {}, shrinkage {}\n",
                o.time_s,
                o.core_c,
                o.z2mm_c,
                o.top_c,
                shown(o.weight_loss_pct, 1.0, "%"),
                shown(o.shrinkage_pct, 1.0, "%")
            );
        }
        if let Some((_, e)) = self
            .steps
            .iter()
            .rev()
            .find_map(|(_, s)| s.estimate.as_ref().map(|e| (s, e)))
        {
            let at = |t: Option<f64>| t.map_or("not within the horizon".to_string(), |t| format!("{t:.0} s"));
            report += &format!(
                "  estimated at t = {:.0} s ({} fits): core {:.2} °C (90 %: {:.2}–{:.2}), cold spot {:.2} °C; core at target {} (90 %: {}–{})\n",
                e.time_s,
                e.fits,
                e.core_c,
                e.core_low_c,
                e.core_high_c,
                e.cold_spot_c,
                at(e.core_target_at_s),
                at(e.core_target_earliest_s),
                at(e.core_target_latest_s),
            );
            let parameters: Vec<String> = e
                .parameters
                .iter()
                .map(|p| format!("{} {:.4} ± {:.4}", p.name, p.mean, p.std))
                .collect();
            report += &format!("  estimated product: {}\n", parameters.join(", "));
        }
        if let Some(status) = &self.estimation {
            report += &format!("  estimation: {status}\n");
        }
        report
    }

    /// Writes the twin's predictions to `out` as the live topics (`{prefix}twin/{hob}/…`), each at
    /// the log time of the input that completed its step.
    #[cfg(feature = "service")]
    pub fn write_predictions(
        &self,
        out: &std::path::Path,
        hob: &str,
        prefix: &str,
        replayed: &str,
    ) -> Result<crate::sessions::recording::WriteReport, crate::sessions::recording::RecordingError> {
        use crate::sessions::recording::{seconds_to_ns, McapWriter, RecordedMessage, WriterOptions};
        let writer = McapWriter::create(
            out,
            WriterOptions {
                metadata: std::collections::BTreeMap::from([
                    ("recorder".to_string(), "hobtwin simulate --replay".to_string()),
                    ("replayed".to_string(), replayed.to_string()),
                    ("hob".to_string(), hob.to_string()),
                ]),
                flush_interval: std::time::Duration::from_secs(24 * 3600),
                ..Default::default()
            },
        )?;
        let sink = writer.sink();
        for (log_time_ns, step) in self.steps.iter().filter(|(_, s)| s.outputs.placed) {
            for (topic, data) in crate::live::service::prediction_payloads(step) {
                sink.send(RecordedMessage {
                    topic: format!("{prefix}twin/{hob}/{topic}").into(),
                    log_time_ns: *log_time_ns,
                    publish_time_ns: seconds_to_ns(step.source_time_s),
                    data,
                });
            }
        }
        drop(sink);
        writer.finish()
    }
}

/// Runs the twin of hob `hob` on the inputs of `recording` (keys `{prefix}hob/{hob}/…`) as fast
/// as it computes: the same driver, in the same order, as a live replay into `hobtwin serve`, so
/// the numbers are the same. `progress` gets the fraction of the messages done, now and then.
pub fn simulate_replay(
    recording: &crate::sessions::recording::Recording,
    hob: &str,
    prefix: &str,
    context: &crate::live::driver::DriverContext,
    mut progress: impl FnMut(f64),
) -> ReplayRun {
    let started = Instant::now();
    let mut run = ReplayRun::default();
    let total = recording.messages.len().max(1);
    let messages = recording.by_log_time();
    let (tally, driver) = crate::live::driver::replay_hob(
        messages.iter().map(|m| (&*m.topic, m.log_time_ns, m.data.as_slice())),
        hob,
        prefix,
        context,
        |log_time_ns, steps, driver| {
            run.steps.extend(steps.into_iter().map(|s| (log_time_ns, s)));
            if let Some(status) = driver.estimation_status() {
                run.estimation = Some(status);
            }
        },
        |k| progress(k as f64 / total as f64),
    );
    run.inputs = tally.inputs;
    run.rejected = tally.rejected;
    run.last_rejection = tally.last_rejection;
    run.wall_time_s = started.elapsed().as_secs_f64();
    run.solver = driver.twin().map(|t| t.stats());
    if let Some(status) = driver.estimation_status() {
        run.estimation = Some(status);
    }
    run
}

/// Writes a field snapshot as CSV: `body, r_m, z_m, temperature_c, water_kg_m3, displacement_r_m,
/// displacement_z_m` (reference positions; the displacement is 0 in the pan and without mechanics).
pub fn write_fields_csv(fields: &[NodeSample], out: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        out,
        "body,r_m,z_m,temperature_c,water_kg_m3,displacement_r_m,displacement_z_m"
    )?;
    for f in fields {
        let body = match f.body {
            crate::fem::mesh::Body::Pan => "pan",
            crate::fem::mesh::Body::Product => "product",
        };
        writeln!(
            out,
            "{body},{:.6e},{:.6e},{},{},{:.6e},{:.6e}",
            f.r_m,
            f.z_m,
            format_number(f.temperature_c),
            format_number(f.water_kg_m3),
            f.displacement_r_m,
            f.displacement_z_m
        )?;
    }
    Ok(())
}

/// Writes the rows as CSV with the header of [`CSV_COLUMNS`].
pub fn write_csv(rows: &[Row], out: &mut impl Write) -> std::io::Result<()> {
    let header: Vec<&str> = CSV_COLUMNS.iter().map(|c| c.name).collect();
    writeln!(out, "{}", header.join(","))?;
    for row in rows {
        let fields: Vec<String> = row.values().iter().map(|v| format_number(*v)).collect();
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

fn format_number(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:.6}")
    }
}

/// The run in a few lines: cost, the probes at the end, the energy since placement and the
/// balances since switch-on, the water.
pub fn report(sim: &Simulation, scene: &Scene, origin: &str) -> String {
    let last = sim.rows.last().expect("a simulation has at least the placement row");
    let e = &sim.energy_balance;
    let mut report = format!(
        "scene {} ({origin}): {} unknowns, {} steps, {} Newton iterations, wall {:.3} s\n",
        scene.name, sim.unknowns, sim.steps, sim.newton_iterations, sim.wall_time_s
    );
    let last = &last.outputs;
    report += &format!("  preheat {:.1} s, then {:.0} s cooking\n", sim.preheat_s, last.time_s);
    report += &format!(
        "  at t = {:.0} s: pan sensor {:.2} °C, core {:.2} °C, z2mm {:.2} °C, top {:.2} °C\n",
        last.time_s, last.pan_sensor_c, last.core_c, last.z2mm_c, last.top_c
    );
    report += &format!(
        "  energy since placement: hob {}, absorbed by product {:.2} kJ\n",
        shown(last.energy_j, 1e-3, "kJ"),
        last.absorbed_energy_j / 1e3
    );
    report += &format!(
        "  energy since switch-on: supplied {:.2} kJ = stored {:.2} kJ (pan {:.2}, product {:.2}) + air {:.2} kJ + evaporation {:.2} kJ + drip {:.2} kJ; residual {:.2e} of supplied\n",
        e.supplied_j / 1e3,
        (e.stored_pan_j + e.stored_product_j) / 1e3,
        e.stored_pan_j / 1e3,
        e.stored_product_j / 1e3,
        e.lost_to_air_j / 1e3,
        e.evaporation_j / 1e3,
        e.drip_j / 1e3,
        e.residual_fraction
    );
    if scene.mesh.column {
        report += "  (the 1D tier: the balance is the column's, the figures since placement the whole product's)\n";
    }
    if let Some(w) = &sim.water_balance {
        report += &format!(
            "  water: weight loss {} (evaporated {}, dripped {}); moisture lower/centre/upper {} / {} / {}; water residual {:.2e}\n",
            shown(last.weight_loss_pct, 1.0, "%"),
            shown(last.evap_loss_pct, 1.0, "%"),
            shown(last.drip_loss_pct, 1.0, "%"),
            shown(last.moisture_lower_pct, 1.0, "%"),
            shown(last.moisture_center_pct, 1.0, "%"),
            shown(last.moisture_upper_pct, 1.0, "%"),
            w.residual_fraction
        );
    }
    report
}

/// `value × scale` with two decimals and its unit, or "not modelled".
fn shown(value: Option<f64>, scale: f64, unit: &str) -> String {
    value.map_or("not modelled".into(), |v| format!("{:.2} {unit}", v * scale))
}

/// The summary document: last row, cost, energy balance and the scene as parsed.
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    pub last_row: std::collections::BTreeMap<&'static str, Option<f64>>,
    /// Wall time of the run, model build included (s).
    pub wall_time_s: f64,
    /// Of which building the model (s).
    pub model_build_s: f64,
    pub steps: usize,
    pub unknowns: usize,
    pub newton_iterations: usize,
    pub solver: crate::twin::SolverStats,
    pub preheat_s: f64,
    pub energy_balance: &'a EnergyBalance,
    pub water_balance: Option<&'a WaterBalance>,
    /// Top radius, largest radius, mean thickness (m), volume ratio and smallest det F.
    pub shape: Option<crate::physics::solid::mechanics::Shape>,
    pub scene: &'a Scene,
}

impl<'a> Summary<'a> {
    pub fn new(sim: &'a Simulation, scene: &'a Scene) -> Summary<'a> {
        let last = sim.rows.last().expect("a simulation has at least the placement row");
        // JSON has no NaN: a value not modelled yet is null.
        let last_row = CSV_COLUMNS
            .iter()
            .map(|c| (c.name, (c.value)(last).filter(|v| v.is_finite())))
            .collect();
        Summary {
            last_row,
            wall_time_s: sim.wall_time_s,
            model_build_s: sim.model_build_s,
            steps: sim.steps,
            unknowns: sim.unknowns,
            newton_iterations: sim.newton_iterations,
            solver: sim.solver,
            preheat_s: sim.preheat_s,
            energy_balance: &sim.energy_balance,
            water_balance: sim.water_balance.as_ref(),
            shape: sim.shape,
            scene,
        }
    }
}
