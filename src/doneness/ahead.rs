//! What a forecast runs ahead: a fork of the 2D twin (the reference), or the 1D column started
//! from its axis (the cheap engine, docs/model.md "a cheaper forecast engine"). Both give the
//! forecast what it reads: the time, the core's three probes, the centre line's temperatures for
//! the cold spot and the lethality, and copies of themselves for the rest checks.

use std::sync::Arc;

use crate::physics::lethality::{LethalityLedger, ThermalDeath};
use crate::twin::column::ColumnTwin;
use crate::twin::{CentreLine, Inputs, LookAhead, SolverStats, Twin, TwinError, TwinState};

use super::DonenessTracker;

/// A look-ahead a forecast can run: forked, stepped with the inputs held, taken off the pan.
pub(super) trait Ahead: Sized {
    /// What a rest check keeps of a look-ahead.
    type Kept;
    fn fork(&self) -> Self;
    /// Steps up to `max_step_s`, converged for a look-ahead.
    fn look_ahead(&mut self, numerics: LookAhead);
    fn set_contact_conductance_factor(&mut self, factor: f64);
    /// Follows another member's shape instead of solving its own (where shapes are solved by
    /// a costly solid; a plate solves its own).
    fn hold_shape(&mut self);
    fn impose_displacement(&mut self, displacement_m: &[f64]) -> Result<(), TwinError>;
    /// The displacement a member's followers impose (empty where there is none to follow).
    fn displacement_m(&self) -> &[f64];
    /// Advances `dt_s`; the time since placement after it (s).
    fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<f64, TwinError>;
    /// Time since placement (s), clock since switch-on (s), and when the product came off.
    fn time_s(&self) -> f64;
    fn clock_s(&self) -> f64;
    fn removed_at_s(&self) -> Option<f64>;
    fn resting(&self) -> bool {
        self.removed_at_s().is_some()
    }
    fn remove_product(&mut self) -> Result<(), TwinError>;
    /// The core's position − 1 mm, at it, + 1 mm (°C).
    fn probes_c(&self) -> [f64; 3];
    /// The centre line's temperatures (°C) at the doneness tracker's points, into `out`.
    fn line_c(&self, out: &mut Vec<f64>);
    fn stats(&self) -> SolverStats;
    fn keep(&self) -> Self::Kept;
    fn kept_clock_s(kept: &Self::Kept) -> f64;
    fn resume(&self, kept: &Self::Kept) -> Result<Self, TwinError>;
}

/// The lethality along the centre line, as the tracker integrates it (temperatures linear in
/// time between updates).
#[derive(Debug, Clone)]
pub(super) struct Lethality {
    pub(super) pathogen: ThermalDeath,
    pub(super) ledgers: Vec<LethalityLedger>,
    pub(super) last_time_s: Option<f64>,
}

impl Lethality {
    /// Adds the segment to `time_s` with the line's temperatures `line_c` there.
    pub(super) fn advance(&mut self, time_s: f64, line_c: &[f64]) {
        let dt = self.last_time_s.map_or(0.0, |t| (time_s - t).max(0.0));
        self.last_time_s = Some(time_s);
        for (ledger, &t_c) in self.ledgers.iter_mut().zip(line_c) {
            ledger.advance(&self.pathogen, t_c, dt);
        }
    }

    /// The least-treated point's log reduction so far.
    pub(super) fn least_log_reduction(&self) -> f64 {
        self.ledgers
            .iter()
            .map(|l| l.log_reduction)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The coldest of the line's temperatures (°C).
pub(super) fn cold_spot_c(line_c: &[f64]) -> f64 {
    line_c.iter().fold(f64::INFINITY, |a, &b| if b < a { b } else { a })
}

/// A fork of the 2D twin and the tracker's centre line.
pub(super) struct TwinAhead {
    twin: Twin,
    line: Arc<CentreLine>,
}

impl TwinAhead {
    pub(super) fn new(twin: &Twin, tracker: &DonenessTracker) -> TwinAhead {
        TwinAhead {
            twin: twin.fork(),
            line: Arc::new(tracker.line.clone()),
        }
    }
}

impl Ahead for TwinAhead {
    type Kept = TwinState;
    fn fork(&self) -> Self {
        TwinAhead {
            twin: self.twin.fork(),
            line: self.line.clone(),
        }
    }
    fn look_ahead(&mut self, numerics: LookAhead) {
        self.twin.look_ahead(numerics);
    }
    fn set_contact_conductance_factor(&mut self, factor: f64) {
        self.twin.set_contact_conductance_factor(factor);
    }
    fn hold_shape(&mut self) {
        self.twin.hold_shape();
    }
    fn impose_displacement(&mut self, displacement_m: &[f64]) -> Result<(), TwinError> {
        self.twin.impose_displacement(displacement_m)
    }
    fn displacement_m(&self) -> &[f64] {
        &self.twin.state().displacement_m
    }
    fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<f64, TwinError> {
        Ok(self.twin.step(dt_s, inputs)?.time_s)
    }
    fn time_s(&self) -> f64 {
        self.twin.outputs().time_s
    }
    fn clock_s(&self) -> f64 {
        self.twin.state().clock_s
    }
    fn removed_at_s(&self) -> Option<f64> {
        self.twin.state().removed_at_s
    }
    fn remove_product(&mut self) -> Result<(), TwinError> {
        self.twin.remove_product()
    }
    fn probes_c(&self) -> [f64; 3] {
        let [lo, hi] = self.twin.core_band_c();
        [lo, self.twin.outputs().core_c, hi]
    }
    fn line_c(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.twin.centre_line_temperatures(&self.line).map(|(t, _)| t));
    }
    fn stats(&self) -> SolverStats {
        self.twin.state().stats
    }
    fn keep(&self) -> TwinState {
        self.twin.state().clone()
    }
    fn kept_clock_s(kept: &TwinState) -> f64 {
        kept.clock_s
    }
    fn resume(&self, kept: &TwinState) -> Result<Self, TwinError> {
        Ok(TwinAhead {
            twin: self.twin.with_state(kept.clone())?,
            line: self.line.clone(),
        })
    }
}

/// The 1D column started from the twin's axis, and the heights of the tracker's centre line.
#[derive(Clone)]
pub(super) struct ColumnAhead {
    column: ColumnTwin,
    heights_m: Arc<Vec<f64>>,
}

impl ColumnAhead {
    pub(super) fn new(column: ColumnTwin, tracker: &DonenessTracker) -> ColumnAhead {
        ColumnAhead {
            column,
            heights_m: Arc::new(tracker.line.heights_m().collect()),
        }
    }
}

impl Ahead for ColumnAhead {
    type Kept = ColumnTwin;
    fn fork(&self) -> Self {
        self.clone()
    }
    fn look_ahead(&mut self, numerics: LookAhead) {
        self.column.look_ahead(numerics);
    }
    fn set_contact_conductance_factor(&mut self, factor: f64) {
        self.column.set_contact_conductance_factor(factor);
    }
    fn hold_shape(&mut self) {}
    fn impose_displacement(&mut self, _displacement_m: &[f64]) -> Result<(), TwinError> {
        Ok(())
    }
    fn displacement_m(&self) -> &[f64] {
        &[]
    }
    fn step(&mut self, dt_s: f64, inputs: &Inputs) -> Result<f64, TwinError> {
        self.column.step(dt_s, inputs)?;
        Ok(self.time_s())
    }
    fn time_s(&self) -> f64 {
        self.column.time_since_placement_s()
    }
    fn clock_s(&self) -> f64 {
        self.column.clock_s()
    }
    fn removed_at_s(&self) -> Option<f64> {
        self.column.removed_at_s()
    }
    fn remove_product(&mut self) -> Result<(), TwinError> {
        self.column.remove_product()
    }
    fn probes_c(&self) -> [f64; 3] {
        let [lo, hi] = self.column.core_band_c();
        [lo, self.column.core_c(), hi]
    }
    fn line_c(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.column.axis_temperatures_c(&self.heights_m));
    }
    fn stats(&self) -> SolverStats {
        self.column.stats()
    }
    fn keep(&self) -> ColumnTwin {
        self.column.clone()
    }
    fn kept_clock_s(kept: &ColumnTwin) -> f64 {
        kept.clock_s()
    }
    fn resume(&self, kept: &ColumnTwin) -> Result<Self, TwinError> {
        Ok(ColumnAhead {
            column: kept.clone(),
            heights_m: self.heights_m.clone(),
        })
    }
}
