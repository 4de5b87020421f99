//! A hob controller emulator: the BSH-style hob of the paper — pan, induction and the
//! frying-sensor control of Eq. 29 — with its own product model (a full twin of the scene),
//! publishing the pan thermocouple and the power like a real hob, and obeying setpoint changes.
//!
//! Timeline: switch-on and preheat (`hob.preheat_s` of the scene), a `placed` event, the cook
//! (`duration_s`), a `removed` event. At `speed` X, one simulated second takes 1/X s of wall time.

use std::future::Future;
use std::time::Duration;

use zenoh::Session;

use crate::material::ZERO_CELSIUS_K;
use crate::payload::{Event, EventKind, PanTemperature, Power, Setpoint};
use crate::scene::Scene;
use crate::service::try_put_json;
use crate::twin::{Inputs, Twin};

/// How the emulator runs.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// Put in front of every key expression, as the service's `prefix`.
    pub prefix: String,
    pub hob_id: String,
    /// The scene of the emulated hob and product (a simulated pan with a `[hob]`).
    pub scene: Scene,
    /// The scene name sent with the `placed` event.
    pub scene_name: String,
    /// Simulated seconds between samples (s); a real hob publishes at about 2 Hz.
    pub sample_interval_s: f64,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    /// Standard deviation of the thermocouple noise (K); 0 for none.
    pub noise_k: f64,
    /// Objective pan temperature to start with (°C); the scene's otherwise.
    pub target_c: Option<f64>,
    /// Publish the pan thermocouple (a hob that only reports its power: false).
    pub publish_pan: bool,
}

/// One published pan sample, as the emulator sent it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SentSample {
    pub source_time_s: f64,
    pub pan_c: f64,
    pub power_w: f64,
    /// The emulated product's core temperature then (°C).
    pub core_c: f64,
}

/// What the emulator did.
#[derive(Debug, Clone, Default)]
pub struct EmulatorReport {
    pub placed_at_s: Option<f64>,
    pub samples: Vec<SentSample>,
}

/// A small deterministic generator for the sensor noise (xorshift), so runs repeat.
struct Noise(u64);

impl Noise {
    fn gaussian(&mut self) -> f64 {
        let mut uniform = || {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        };
        // Box–Muller.
        let (u1, u2) = (uniform().max(1e-300), uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Runs the emulated hob until its cook ends or `shutdown` completes.
pub async fn run(
    session: &Session,
    config: EmulatorConfig,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<EmulatorReport> {
    anyhow::ensure!(
        config.scene.hob.is_some(),
        "the emulator needs a scene with a simulated pan and a [hob]"
    );
    anyhow::ensure!(
        config.speed.is_finite() && config.speed > 0.0 && config.sample_interval_s > 0.0,
        "speed and sample interval must be positive"
    );
    let key = |rest: &str| format!("{}hob/{}/{rest}", config.prefix, config.hob_id);
    let setpoints = session
        .declare_subscriber(key("setpoint"))
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to setpoints: {e}"))?;
    let mut twin = Twin::new(config.scene.clone())?;
    let preheat_s = config.scene.hob.as_ref().map_or(0.0, |h| h.preheat_s);
    let end_s = preheat_s + config.scene.duration_s;
    let mut inputs = Inputs {
        setpoint_k: config.target_c.map(|t| t + ZERO_CELSIUS_K),
        ..Inputs::default()
    };
    let mut noise = Noise(0x9E37_79B9_7F4A_7C15 ^ config.hob_id.len() as u64);
    let mut report = EmulatorReport::default();
    // Samples on a grid of the wall clock: a late sample is followed by a longer step, so the
    // emulated hob keeps time with the wall clock as the twin does.
    let period = Duration::from_secs_f64(config.sample_interval_s / config.speed);
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let start = std::time::Instant::now();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            Ok(sample) = setpoints.recv_async() => {
                match Setpoint::parse_target_c(&sample.payload().to_bytes()) {
                    Ok((target_c, _)) => inputs.setpoint_k = Some(target_c + ZERO_CELSIUS_K),
                    Err(e) => tracing::warn!(hob = config.hob_id, "setpoint ignored: {e}"),
                }
            }
            _ = ticker.tick() => {
                let clock = twin.state().clock_s;
                if report.placed_at_s.is_none() && clock >= preheat_s - 1e-9 {
                    twin.place_product()?;
                    report.placed_at_s = Some(clock);
                    try_put_json(session, key("event"), &Event {
                        event: EventKind::Placed,
                        scene: Some(config.scene_name.clone()),
                        source_time_s: clock,
                    }).await?;
                }
                if clock >= end_s - 1e-9 {
                    try_put_json(session, key("event"), &Event {
                        event: EventKind::Removed,
                        scene: None,
                        source_time_s: clock,
                    }).await?;
                    break;
                }
                let o = twin.outputs();
                let pan_c = o.pan_sensor_c + config.noise_k * noise.gaussian();
                if config.publish_pan {
                    try_put_json(session, key("pan/temperature"), &PanTemperature { temperature_c: pan_c, source_time_s: clock }).await?;
                }
                try_put_json(session, key("power"), &Power { power_w: o.power_w.max(0.0), source_time_s: clock }).await?;
                report.samples.push(SentSample { source_time_s: clock, pan_c, power_w: o.power_w, core_c: o.core_c });
                // Up to the next grid point after the wall clock's simulated time.
                let wall_s = start.elapsed().as_secs_f64() * config.speed;
                let next = ((wall_s / config.sample_interval_s).floor() + 1.0) * config.sample_interval_s;
                let dt = (next - clock).max(config.sample_interval_s).min(end_s - clock);
                let step = {
                    let inputs = inputs;
                    tokio::task::block_in_place(|| twin.step(dt, &inputs))
                };
                step?;
            }
        }
    }
    Ok(report)
}
