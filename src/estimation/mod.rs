//! Estimating the product actually in the pan from the hob's own signals (issue #24).
//!
//! The twin is told the nominal scene; the burger in the pan came from the fridge or not, is
//! thinner or thicker, pressed on harder. The hob measures its pan and the power it needs to hold
//! it, so through the pan's energy balance ([`pan`]) it measures the heat the food draws, which
//! depends on the food. The estimator fits the product's parameters θ (initial temperature,
//! height, contact factor, initial water, and the pan's glass-loss factor) to that heat:
//!
//! - observations: y_j = E(t_j), the heat into the food since placement by the lumped balance on
//!   the measured pan and power every `observe_every_s`, and before placement the empty pan's
//!   excess over the nominal pan's (which fixes the loss factor f_L);
//! - the model: h_j(θ) = r_j E_col(θ, t_j) + (f_L − 1) B_j, with E_col the heat through the
//!   bottom of a 1D column of product θ on the measured pan ([`members`]), B_j the glass loss
//!   since placement (the balance books the nominal glass loss; a pan losing f_L times it sends
//!   (f_L − 1) B to the glass that the balance counts as gone into the food), and
//!   r_j = Ê(t_j)/Ê_col(t_j) the lumped balance's structural ratio: the same balance on the
//!   nominal scene's own simulated 2D pan (driven by the measured power) over the heat a nominal
//!   column on that pan draws. It carries what the lumped pan misses (the pan under the product is
//!   cooler than at its rim) and the 1D column's share of the 2D product's;
//! - the fit: maximum a posteriori with the scene's uniform prior as a Gaussian of its moments
//!   ([`fit`]), by Gauss–Newton with secant Jacobians from members at θ̂ + δσ_i, every
//!   `update_interval_s`; the posterior covariance from the Hessian (Laplace). The model's error
//!   is correlated in time (a smooth bias of each cook), so the cooking observations enter by
//!   generalised least squares with that covariance, as measured by `bench estimation`;
//! - a top-surface infrared thermometer, where the hob has one: the top face's mean temperature
//!   against the members' top, corrected by the nominal 2D twin's difference to the nominal column
//!   there (the reference twin's area-weighted top against the reference column's);
//! - a food probe, where the hob has one: its reading `depth_m` below the top against the
//!   members' temperature there.
//!
//! Between fits the members step on with the pan; the core's estimate is the θ̂ member's, its
//! spread the secants' linearisation over the posterior. docs/model.md, "the product in the pan",
//! records the choices and the measurements behind them.

pub mod fit;
pub mod members;
mod outlook;
pub mod pan;
mod readings;

pub use outlook::Arrivals;

use serde::Serialize;

use crate::scene::{ProductDraw, Scene};
use crate::twin::column::ColumnTwin;
use crate::twin::{Inputs, Twin, TwinError};
use pan::{PanBalance, PanLedger};

/// z of the two-sided 90 % interval of a Gaussian.
pub const Z90: f64 = 1.644_853_6;

/// The ends of a uniform prior in units of its σ: ±√3.
const Z_LIMIT: f64 = 1.732_050_807_568_877_2;

/// The parameters, in the order of [`crate::scene::ProductPrior::NAMES`].
const PARAMETERS: usize = 5;
/// The ones a column member carries (all but the pan's loss factor, which is linear in h).
const PRODUCT_PARAMETERS: usize = 4;

/// How the estimator runs.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// Time between fits after placement (s).
    pub update_interval_s: f64,
    /// The members' step (s): the pan held at the latest sample over it.
    pub member_step_s: f64,
    /// Time between observations (s), a multiple of `member_step_s`.
    pub observe_every_s: f64,
    /// σ of the thermocouple's noise (K).
    pub thermocouple_noise_k: f64,
    /// Relative error of the observation model (–): the spread of the lumped balance's
    /// structural ratio over the prior, measured (docs/model.md).
    pub model_error_fraction: f64,
    /// The share of that error's variance that is independent from one observation to the next
    /// (–); the rest is correlated as e^(−Δt/τ) with τ = `model_error_correlation_s` (s). Measured
    /// by `bench estimation` as the residual's autocorrelation at the truth (docs/model.md).
    pub model_error_white_share: f64,
    pub model_error_correlation_s: f64,
    /// σ of the 1D column's core against the 2D twin's (K).
    pub column_error_k: f64,
    /// σ of a food probe's reading (K), beside the column's error.
    pub probe_noise_k: f64,
    /// σ of a top-surface infrared reading (K), beside the column's error.
    pub top_noise_k: f64,
    /// The share of the top readings' error variance that is independent from one reading to the
    /// next (–); the rest is correlated as e^(−Δt/τ) with τ = `top_error_correlation_s` (s): the
    /// correction from the axis to the top's mean is a smooth bias of each product. Measured by
    /// `bench estimation --top-ir` as the readings' autocorrelation at the truth (docs/model.md).
    pub top_error_white_share: f64,
    pub top_error_correlation_s: f64,
    /// Gauss–Newton steps per fit.
    pub iterations: usize,
    /// Secant step in units of the prior's σ (–).
    pub secant: f64,
    /// A probe reading further than this many standard deviations from the members' prediction
    /// is refused (–): a probe that slipped out, or touches the pan.
    pub probe_gate_sigmas: f64,
    /// A pan reading repeated exactly more than this many times in a row is taken for a stuck
    /// sensor and treated as missing (a thermocouple with `thermocouple_noise_k` of noise does not
    /// repeat itself; 0 turns the check off).
    pub stuck_after_repeats: usize,
    /// The first pan sample may differ this much from the scene's pan at switch-on (K): the
    /// estimator's reference pan starts from switch-on, so it needs the preheat from there.
    pub switch_on_tolerance_k: f64,
}

impl EstimatorConfig {
    /// The defaults with `scene`'s measured observation error, if it states one.
    pub fn for_scene(scene: &Scene) -> EstimatorConfig {
        let mut config = EstimatorConfig::default();
        if let Some(o) = scene.estimation.as_ref().and_then(|e| e.observation_error) {
            config.model_error_fraction = o.fraction;
            config.model_error_white_share = o.white_share;
            config.model_error_correlation_s = o.correlation_s;
        }
        config
    }
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            update_interval_s: 30.0,
            member_step_s: 2.0,
            observe_every_s: 10.0,
            thermocouple_noise_k: 0.2,
            model_error_fraction: 0.012,
            model_error_white_share: 0.3,
            model_error_correlation_s: 320.0,
            column_error_k: 0.2,
            probe_noise_k: 0.2,
            top_noise_k: 0.4,
            top_error_white_share: 0.17,
            top_error_correlation_s: 335.0,
            iterations: 3,
            secant: 0.5,
            probe_gate_sigmas: 5.0,
            stuck_after_repeats: 5,
            switch_on_tolerance_k: 10.0,
        }
    }
}

/// One parameter's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParameterEstimate {
    pub name: &'static str,
    /// Posterior mean (the parameter's unit: °C, m or –).
    pub mean: f64,
    /// Posterior standard deviation (same unit).
    pub std: f64,
}

/// What the estimator knows now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Time since placement (s).
    pub time_s: f64,
    pub parameters: Vec<ParameterEstimate>,
    /// Core temperature, mean and 90 % interval (°C).
    pub core_c: f64,
    pub core_low_c: f64,
    pub core_high_c: f64,
    /// Fits so far.
    pub fits: usize,
    /// The factor the last fit widened the posterior covariance by, because its data disagreed
    /// with the model beyond their stated error (–; 1: they did not, [`fit::inflation`]).
    pub error_inflation: f64,
}

/// Counters of the estimator's work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EstimatorStats {
    pub fits: usize,
    /// Columns re-run from placement.
    pub member_runs: usize,
    /// Member steps, re-runs and live ones.
    pub member_steps: usize,
    /// Pan samples refused as a jump the pan cannot make (a spike): treated as missing.
    pub refused_pan_samples: usize,
    /// Pan samples refused as a stuck sensor's (the same reading repeated): treated as missing.
    pub stuck_pan_samples: usize,
    /// Probe readings refused as inconsistent with the members (a probe out of the product).
    pub refused_probe_readings: usize,
    /// Top-surface readings refused likewise (an infrared thermometer seeing the pan, say).
    pub refused_top_readings: usize,
}

#[derive(Debug, Clone, Copy)]
struct Observation {
    /// Time since placement (s), and which of the members' observation points it is (a missing
    /// pan reading skips one).
    at_s: f64,
    index: usize,
    /// Measured heat into the food since placement (J).
    food_j: f64,
    /// Structural ratio r_j (–).
    ratio: f64,
    /// Glass loss since placement (J).
    glass_j: f64,
}

/// Rows of the fit: residuals y − h, their Jacobian rows ∂h/∂z and weights 1/σ².
#[derive(Default)]
struct Rows {
    residual: Vec<f64>,
    jacobian: Vec<Vec<f64>>,
    weight: Vec<f64>,
}

impl Rows {
    fn push(&mut self, residual: f64, row: Vec<f64>, weight: f64) {
        self.residual.push(residual);
        self.jacobian.push(row);
        self.weight.push(weight);
    }
}

/// The estimator of one cook.
pub struct Estimator {
    config: EstimatorConfig,
    scene: Scene,
    mean: [f64; PARAMETERS],
    sigma: [f64; PARAMETERS],
    measured: PanLedger,
    /// C, the pan's heat capacity (J/K).
    capacity_j_k: f64,
    /// The nominal scene's simulated pan and product, driven by the measured power.
    reference: Twin,
    reference_ledger: PanLedger,
    /// The clock of the first sample (s): the reference starts there.
    start_s: Option<f64>,
    /// The latest measured pan (°C).
    latest_pan_c: f64,
    /// The latest accepted sample (clock s, pan °C), and the fastest the pan can change (K/s).
    last_accepted: Option<(f64, f64)>,
    /// The clock of the latest sample, good or not (s).
    last_clock_s: Option<f64>,
    max_rate_k_s: f64,
    /// The latest pan reading and how many times in a row it came.
    repeated: (f64, usize),
    /// The last fit's widening of the covariance (–).
    inflation: f64,
    placed: Option<Placed>,
    /// Empty-pan observations: (measured − reference heat "into the food", glass loss) (J).
    preheat: Vec<(f64, f64)>,
    next_preheat_s: f64,
    z: [f64; PARAMETERS],
    covariance: [[f64; PARAMETERS]; PARAMETERS],
    stats: EstimatorStats,
}

/// A probe's or the top thermometer's reading at an observation step: where, its value as the
/// column would read it (°C), its σ (K), and whether it is the top thermometer's.
#[derive(Debug, Clone, Copy)]
struct Reading {
    at: members::ProbeAt,
    value_c: f64,
    sigma_k: f64,
    top: bool,
}

/// The cook after placement.
struct Placed {
    clock_s: f64,
    first_pan_c: f64,
    /// The ledgers at placement.
    measured_j: (f64, f64),
    reference_j: f64,
    /// The measured pan per member step since placement (°C).
    grid_c: Vec<f64>,
    /// The product was turned over after these many member steps.
    flips: Vec<usize>,
    /// Off the pan, resting: the members rest too, and nothing more is observed or fitted.
    resting: bool,
    observations: Vec<Observation>,
    /// A nominal column on the reference's pan (for r) and one on the measured pan (for the 2D
    /// twin's correction).
    reference_column: ColumnTwin,
    nominal_column: ColumnTwin,
    /// θ̂'s member, then the secants', stepping with the pan.
    members: Vec<ColumnTwin>,
    /// The probe's and the top thermometer's readings at observation steps, and the latest of each
    /// not yet taken.
    probes: Vec<Reading>,
    latest_probe: Option<(f64, f64)>,
    latest_top_c: Option<f64>,
    next_fit_s: f64,
}

impl Estimator {
    /// An estimator of `scene`'s product (a simulated pan and hob, and an `[estimation]` prior).
    pub fn new(scene: &Scene, config: EstimatorConfig) -> Result<Estimator, TwinError> {
        let prior = scene.estimation.as_ref().map(|e| e.prior.clone()).ok_or_else(|| {
            TwinError::InvalidInput(format!(
                "scene '{}' has no [estimation.prior] to estimate from",
                scene.name
            ))
        })?;
        let balance = PanBalance::of(scene).ok_or_else(|| {
            TwinError::InvalidInput(format!(
                "estimating needs the scene's simulated pan and hob (its heat capacity and losses); scene '{}' has none",
                scene.name
            ))
        })?;
        let steps = config.observe_every_s / config.member_step_s;
        if !(config.member_step_s > 0.0 && steps >= 1.0 && (steps - steps.round()).abs() < 1e-9) {
            return Err(TwinError::InvalidInput(format!(
                "the estimator's observation interval ({} s) must be a multiple of its step ({} s)",
                config.observe_every_s, config.member_step_s
            )));
        }
        let ranges = prior.ranges();
        let mut covariance = [[0.0; PARAMETERS]; PARAMETERS];
        for (k, row) in covariance.iter_mut().enumerate() {
            row[k] = 1.0;
        }
        Ok(Estimator {
            mean: ranges.map(|[lo, hi]| 0.5 * (lo + hi)),
            sigma: ranges.map(|[lo, hi]| (hi - lo) / 12f64.sqrt()),
            measured: PanLedger::new(balance),
            capacity_j_k: balance.capacity_j_k,
            reference: Twin::new(scene.clone())?,
            reference_ledger: PanLedger::new(balance),
            scene: scene.clone(),
            config,
            start_s: None,
            latest_pan_c: f64::NAN,
            last_accepted: None,
            last_clock_s: None,
            // Twice what the hob can supply, or a cold product can draw, through the pan's
            // capacity: a faster change is the sensor's, not the pan's.
            max_rate_k_s: 2.0 * balance.max_supply_w / balance.capacity_j_k,
            repeated: (f64::NAN, 0),
            inflation: 1.0,
            placed: None,
            preheat: Vec::new(),
            next_preheat_s: 0.0,
            z: [0.0; PARAMETERS],
            covariance,
            stats: EstimatorStats::default(),
        })
    }

    pub fn stats(&self) -> EstimatorStats {
        self.stats
    }

    fn draw(&self, z: &[f64; PARAMETERS]) -> ProductDraw {
        let mut v = [0.0; PARAMETERS];
        for k in 0..PARAMETERS {
            let [lo, hi] = self.scene.estimation.as_ref().expect("checked in new").prior.ranges()[k];
            v[k] = (self.mean[k] + self.sigma[k] * z[k]).clamp(lo, hi);
        }
        ProductDraw::from_array(v)
    }

    /// A pan sample and the power since the last one, at `clock_s` (s since switch-on). A pan
    /// reading that moved faster than the pan can (a spike) is refused and counted, its sample
    /// treated as missing, as are readings that repeat a stuck sensor's; the first sample must be
    /// the pan at switch-on.
    pub fn add_sample(&mut self, clock_s: f64, pan_c: f64, power_w: f64) -> Result<(), TwinError> {
        if !(clock_s.is_finite() && pan_c.is_finite() && power_w.is_finite()) {
            return Err(TwinError::InvalidInput(format!(
                "estimator sample at {clock_s} s: pan {pan_c} °C, power {power_w} W is not finite"
            )));
        }
        if let Some(last_s) = self.last_clock_s {
            if clock_s <= last_s {
                return Err(TwinError::InvalidInput(format!(
                    "estimator sample at {clock_s} s is not after the last one at {last_s} s"
                )));
            }
        }
        let fresh = self.pan_is_fresh(clock_s, pan_c)?;
        // A refused reading is missing: the pan is held at the last good one, whose power and
        // losses are still booked, and no observation is taken until a good one comes.
        let pan_c = match (fresh, self.last_accepted) {
            (true, _) => {
                self.last_accepted = Some((clock_s, pan_c));
                pan_c
            }
            (false, Some((_, held_c))) => held_c,
            (false, None) => return Ok(()),
        };
        self.last_clock_s = Some(clock_s);
        let start = *self.start_s.get_or_insert(clock_s);
        self.latest_pan_c = pan_c;
        let covered = self.placed.is_some();
        self.measured.add(clock_s, pan_c, power_w, covered);
        let dt = clock_s - start - self.reference.state().clock_s;
        if dt > 1e-9 {
            let inputs = Inputs {
                power_w: Some(power_w),
                ..Inputs::default()
            };
            self.reference.step(dt, &inputs)?;
        }
        let reference_c = self.reference.outputs().pan_sensor_c;
        self.reference_ledger.add(clock_s, reference_c, power_w, covered);
        let Some(p) = self.placed.as_mut() else {
            if fresh && clock_s - start >= self.next_preheat_s - 1e-9 {
                let excess = self.measured.food_since_first_j() - self.reference_ledger.food_since_first_j();
                self.preheat.push((excess, self.measured.glass_j));
                self.next_preheat_s += self.config.observe_every_s;
            }
            return Ok(());
        };
        let step = self.config.member_step_s;
        let every = (self.config.observe_every_s / step).round() as usize;
        let since = clock_s - p.clock_s;
        while since >= (p.grid_c.len() + 1) as f64 * step - 1e-9 {
            p.grid_c.push(pan_c);
            members::step_on_pan(&mut p.reference_column, step, reference_c)?;
            members::step_on_pan(&mut p.nominal_column, step, pan_c)?;
            for m in &mut p.members {
                members::step_on_pan(m, step, pan_c)?;
            }
            self.stats.member_steps += 2 + p.members.len();
            if p.grid_c.len() % every == 0 {
                let steps = p.grid_c.len();
                let sigma = |noise_k: f64| noise_k.hypot(self.config.column_error_k);
                if let Some((probe_c, depth_m)) = p.latest_probe.take() {
                    let at = members::ProbeAt { steps, depth_m };
                    p.probes.push(Reading {
                        at,
                        value_c: probe_c,
                        sigma_k: sigma(self.config.probe_noise_k),
                        top: false,
                    });
                }
                if let Some(top_c) = p.latest_top_c.take() {
                    let at = members::ProbeAt { steps, depth_m: 0.0 };
                    p.probes.push(Reading {
                        at,
                        value_c: top_c,
                        sigma_k: sigma(self.config.top_noise_k),
                        top: true,
                    });
                }
                if !fresh || p.resting {
                    continue;
                }
                let reference_j = self.reference_ledger.food_since_first_j() - p.reference_j;
                let column_j = p.reference_column.contact_heat_since_placement_j();
                p.observations.push(Observation {
                    at_s: p.grid_c.len() as f64 * step,
                    index: p.grid_c.len() / every - 1,
                    food_j: self.measured.food_since_first_j() - p.measured_j.0,
                    ratio: if column_j > 0.0 { reference_j / column_j } else { 1.0 },
                    glass_j: self.measured.glass_j - p.measured_j.1,
                });
            }
        }
        if !p.resting && since >= p.next_fit_s - 1e-9 {
            p.next_fit_s += self.config.update_interval_s;
            self.fit()?;
        }
        Ok(())
    }

    /// Whether the pan reading `pan_c` (°C) at `clock_s` (s) is good: not a stuck sensor's repeat,
    /// not a jump the pan cannot make; the first must be the pan at switch-on.
    fn pan_is_fresh(&mut self, clock_s: f64, pan_c: f64) -> Result<bool, TwinError> {
        if pan_c == self.repeated.0 {
            self.repeated.1 += 1;
        } else {
            self.repeated = (pan_c, 1);
        }
        let stuck = self.config.stuck_after_repeats;
        if stuck > 0 && self.config.thermocouple_noise_k > 0.0 && self.repeated.1 > stuck {
            self.stats.stuck_pan_samples += 1;
            return Ok(false);
        }
        let Some((last_s, last_c)) = self.last_accepted else {
            let switch_on_c = self.reference.outputs().pan_sensor_c;
            if (pan_c - switch_on_c).abs() > self.config.switch_on_tolerance_k {
                return Err(TwinError::InvalidInput(format!(
                    "the first pan sample, {pan_c:.1} °C at {clock_s} s, is more than {} K from the scene's pan \
                     at switch-on ({switch_on_c:.1} °C): the estimator needs the preheat from switch-on",
                    self.config.switch_on_tolerance_k
                )));
            }
            return Ok(true);
        };
        let bound = self.max_rate_k_s * (clock_s - last_s) + 6.0 * self.config.thermocouple_noise_k;
        if (pan_c - last_c).abs() > bound {
            self.stats.refused_pan_samples += 1;
            return Ok(false);
        }
        Ok(true)
    }

    /// The product is placed at the latest sample.
    pub fn place(&mut self) -> Result<(), TwinError> {
        if self.placed.is_some() {
            return Err(TwinError::AlreadyPlaced);
        }
        let clock_s = self.start_s.unwrap_or(0.0) + self.reference.state().clock_s;
        self.reference.place_product()?;
        if self.start_s.is_none() {
            return Err(TwinError::InvalidInput(
                "the estimator needs a pan sample before the product is placed".into(),
            ));
        }
        let first_pan_c = self.latest_pan_c;
        let reference_c = self.reference.outputs().pan_sensor_c;
        let nominal = ProductDraw::nominal(&self.scene);
        // The preheat's observations fix the loss factor before the product's are fitted.
        self.fit_losses();
        let z = self.z;
        let mut members = Vec::with_capacity(1 + PRODUCT_PARAMETERS);
        for point in self.member_points(&z) {
            members.push(members::placed_column(&self.scene, &self.draw(&point), first_pan_c)?);
        }
        self.placed = Some(Placed {
            clock_s,
            first_pan_c,
            measured_j: (self.measured.food_since_first_j(), self.measured.glass_j),
            reference_j: self.reference_ledger.food_since_first_j(),
            grid_c: Vec::new(),
            flips: Vec::new(),
            resting: false,
            observations: Vec::new(),
            reference_column: members::placed_column(&self.scene, &nominal, reference_c)?,
            nominal_column: members::placed_column(&self.scene, &nominal, first_pan_c)?,
            members,
            probes: Vec::new(),
            latest_probe: None,
            latest_top_c: None,
            next_fit_s: self.config.update_interval_s,
        });
        Ok(())
    }

    /// The product is turned over at the latest sample: the reference twin, the nominal columns and
    /// the members turn with it, and the members re-run at each fit turn at the same step (the
    /// member step the turn fell in, at most `member_step_s` early).
    pub fn flip(&mut self) -> Result<(), TwinError> {
        let p = self.on_pan_event("turn it over", Twin::flip_product, ColumnTwin::flip_product)?;
        p.flips.push(p.grid_c.len());
        Ok(())
    }

    /// The product comes off the pan to rest at the latest sample: the reference twin, the nominal
    /// columns and the members rest too (every face convecting), stepping on with the samples'
    /// clock; the fit stops, since the pan no longer sees the food and its balance says nothing
    /// more of it: the estimate through the rest is the posterior at the removal carried forward.
    pub fn remove(&mut self) -> Result<(), TwinError> {
        let p = self.on_pan_event("take it off the pan", Twin::remove_product, ColumnTwin::remove_product)?;
        p.resting = true;
        Ok(())
    }

    /// An event of the product on the pan (`what` it does), applied to the reference twin and to
    /// every column.
    fn on_pan_event(
        &mut self,
        what: &'static str,
        twin: fn(&mut Twin) -> Result<(), TwinError>,
        column: fn(&mut ColumnTwin) -> Result<(), TwinError>,
    ) -> Result<&mut Placed, TwinError> {
        let Some(p) = self.placed.as_mut().filter(|p| !p.resting) else {
            return Err(TwinError::NotOnPan(what));
        };
        twin(&mut self.reference)?;
        column(&mut p.reference_column)?;
        column(&mut p.nominal_column)?;
        for m in &mut p.members {
            column(m)?;
        }
        Ok(p)
    }

    /// Whether the product is resting off the pan.
    pub fn resting(&self) -> bool {
        self.placed.as_ref().is_some_and(|p| p.resting)
    }

    /// The secant step of each product parameter at `z` (units of the prior's σ): `secant` up, or
    /// down where up would leave the prior's range (a secant clamped to the range's end would
    /// see no change, and the fit would take the parameter for unobserved).
    pub(super) fn secant_steps(&self, z: &[f64; PARAMETERS]) -> [f64; PRODUCT_PARAMETERS] {
        let d = self.config.secant;
        std::array::from_fn(|k| if z[k] + d > Z_LIMIT + 1e-12 { -d } else { d })
    }

    /// θ̂ and its secant points.
    fn member_points(&self, z: &[f64; PARAMETERS]) -> Vec<[f64; PARAMETERS]> {
        let steps = self.secant_steps(z);
        let mut points = vec![*z];
        for k in 0..PRODUCT_PARAMETERS {
            let mut p = *z;
            p[k] += steps[k];
            points.push(p);
        }
        points
    }

    /// σ of an empty-pan observation of `heat_j` (J): the thermocouple's noise at both ends of
    /// C ΔT and the model's error.
    fn observation_sigma_j(&self, heat_j: f64) -> f64 {
        let c = self.capacity_j_k;
        (2.0 * (c * self.config.thermocouple_noise_k).powi(2)
            + (self.config.model_error_fraction * heat_j).powi(2)
            + 25.0_f64.powi(2))
        .sqrt()
    }

    /// Covariance of the cooking observations (J²): the thermocouple's noise, independent, and
    /// the model's relative error ε y, a share a of its variance independent and the rest
    /// correlated as e^(−Δt/τ).
    fn observation_covariance(&self, observations: &[Observation]) -> Vec<Vec<f64>> {
        let c = self.capacity_j_k;
        let noise = 2.0 * (c * self.config.thermocouple_noise_k).powi(2) + 25.0_f64.powi(2);
        let eps = self.config.model_error_fraction;
        let tau = self.config.model_error_correlation_s.max(1e-9);
        (0..observations.len())
            .map(|i| {
                (0..observations.len())
                    .map(|j| {
                        let shared = eps * eps * observations[i].food_j * observations[j].food_j;
                        let white = self.config.model_error_white_share;
                        let apart_s = (observations[i].at_s - observations[j].at_s).abs();
                        let rho = (1.0 - white) * (-apart_s / tau).exp();
                        shared * rho + if i == j { noise + white * shared } else { 0.0 }
                    })
                    .collect()
            })
            .collect()
    }

    /// The empty pan's rows of the fit at `z` (residual, Jacobian row, weight): the measured excess
    /// over the nominal pan is (f_L − 1) B.
    fn preheat_rows(&self, z: &[f64; PARAMETERS]) -> Rows {
        let k = PARAMETERS - 1;
        let f = self.mean[k] + self.sigma[k] * z[k];
        let mut rows = Rows::default();
        for &(excess, glass) in &self.preheat {
            let mut row = vec![0.0; PARAMETERS];
            row[k] = glass * self.sigma[k];
            rows.push(
                excess - (f - 1.0) * glass,
                row,
                self.observation_sigma_j(glass).powi(-2),
            );
        }
        rows
    }

    /// The loss factor alone from the empty pan (linear: one step is the answer).
    fn fit_losses(&mut self) {
        let k = PARAMETERS - 1;
        let Rows {
            residual,
            jacobian,
            weight,
        } = self.preheat_rows(&self.z);
        if let Some((step, cov)) = fit::map_step(&self.z, &residual, &jacobian, &weight) {
            self.z[k] += step[k];
            self.covariance[k][k] = cov[k][k];
        }
    }

    /// Re-fits θ to every observation so far.
    fn fit(&mut self) -> Result<(), TwinError> {
        let Some(p) = self.placed.as_ref() else { return Ok(()) };
        if p.observations.is_empty() {
            return Ok(());
        }
        let (grid, flips, first_pan_c) = (p.grid_c.clone(), p.flips.clone(), p.first_pan_c);
        let cook = members::CookHistory {
            first_pan_c,
            grid_c: &grid,
            flips: &flips,
        };
        let observations = p.observations.clone();
        let probe_at: Vec<members::ProbeAt> = p.probes.iter().map(|r| r.at).collect();
        let k_loss = PARAMETERS - 1;
        let mut runs: Option<(Vec<ColumnTwin>, [f64; PARAMETERS])> = None;
        let mut misfit = (0.0, 0);
        for _ in 0..self.config.iterations {
            let z = self.z;
            let steps = self.secant_steps(&z);
            let mut columns = Vec::new();
            let mut heat = Vec::new();
            let mut probes = Vec::new();
            for run in self.run_members(&z, cook, &probe_at)? {
                columns.push(run.column);
                heat.push(run.heat_j);
                probes.push(run.probe_c);
            }
            let f_loss = self.mean[k_loss] + self.sigma[k_loss] * z[k_loss];
            let Rows {
                mut residual,
                mut jacobian,
                mut weight,
            } = self.preheat_rows(&z);
            // The cooking observations share the model's error over its correlation time:
            // generalised least squares with that covariance.
            let mut cook = Rows::default();
            for o in &observations {
                let model = |h: &[f64]| o.ratio * h[o.index] + (f_loss - 1.0) * o.glass_j;
                let at = model(&heat[0]);
                let mut row = vec![0.0; PARAMETERS];
                for k in 0..PRODUCT_PARAMETERS {
                    row[k] = (model(&heat[1 + k]) - at) / steps[k];
                }
                row[k_loss] = o.glass_j * self.sigma[k_loss];
                cook.push(o.food_j - at, row, 1.0);
            }
            let covariance = self.observation_covariance(&observations);
            let Some((white_residual, white_rows)) = fit::whiten(&cook.residual, &cook.jacobian, &covariance) else {
                break;
            };
            for (r, row) in white_residual.into_iter().zip(white_rows) {
                residual.push(r);
                jacobian.push(row);
                weight.push(1.0);
            }
            let Some(readings) = self.reading_rows(&probes, &steps) else {
                break;
            };
            residual.extend(readings.residual);
            jacobian.extend(readings.jacobian);
            weight.extend(readings.weight);
            let Some((step, covariance)) = fit::map_step(&z, &residual, &jacobian, &weight) else {
                break;
            };
            misfit = (
                fit::chi_square_after(&residual, &jacobian, &weight, &step),
                residual.len(),
            );
            let mut moved = 0.0_f64;
            for k in 0..PARAMETERS {
                let next = (z[k] + step[k]).clamp(-Z_LIMIT, Z_LIMIT);
                moved = moved.max((next - z[k]).abs());
                self.z[k] = next;
                for (l, c) in covariance[k].iter().enumerate() {
                    self.covariance[k][l] = *c;
                }
            }
            runs = Some((columns, z));
            if moved < 0.02 {
                break;
            }
        }
        self.stats.fits += 1;
        self.inflation = fit::inflation(misfit.0, misfit.1);
        for row in self.covariance.iter_mut() {
            for c in row.iter_mut() {
                *c *= self.inflation;
            }
        }
        // The members at the fitted point: the last runs if the fit stayed there.
        let z = self.z;
        let stayed = runs
            .as_ref()
            .is_some_and(|(_, at)| at.iter().zip(&z).all(|(a, b)| (a - b).abs() < 0.02));
        let members = match runs {
            Some((columns, _)) if stayed => columns,
            _ => {
                let runs = self.run_members(&z, cook, &[])?;
                runs.into_iter().map(|r| r.column).collect()
            }
        };
        self.placed.as_mut().expect("placed").members = members;
        Ok(())
    }

    /// θ̂'s member and the secants' at `z`, re-run from placement.
    fn run_members(
        &mut self,
        z: &[f64; PARAMETERS],
        cook: members::CookHistory,
        probes: &[members::ProbeAt],
    ) -> Result<Vec<members::Run>, TwinError> {
        let every = (self.config.observe_every_s / self.config.member_step_s).round() as usize;
        let mut runs = Vec::new();
        for point in self.member_points(z) {
            let draw = self.draw(&point);
            runs.push(members::run(
                &self.scene,
                &draw,
                cook,
                self.config.member_step_s,
                every,
                probes,
            )?);
            self.stats.member_runs += 1;
            self.stats.member_steps += cook.grid_c.len();
        }
        Ok(runs)
    }
}
