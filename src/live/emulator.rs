//! A hob controller emulator: the BSH-style hob of the paper — pan, induction and the
//! frying-sensor control of Eq. 29 — with its own product model (a full twin of the scene),
//! publishing the pan thermocouple and the power like a real hob, and obeying setpoint changes.
//!
//! Timeline: switch-on and preheat (`hob.preheat_s` of the scene), a `placed` event, the cook
//! (`duration_s`, with a `flipped` event at each of `flip_at_s`), a `removed` event, and, for
//! `rest_s`, the hob still on with the pan empty. At `speed` X, one simulated second takes 1/X s of
//! wall time.

use std::time::Duration;

use zenoh::Session;

use crate::live::payload::{
    Event, EventKind, PanTemperature, Power, ProbeTemperature, Setpoint, TopTemperature, TruthProduct,
    TruthTemperatures,
};
use crate::live::session::{Running, Shutdown};
use crate::live::{invalid_unless, to_json, LiveError};
use crate::numerics::random::Xorshift;
use crate::physics::material::ZERO_CELSIUS_K;
use crate::scene::{ProductDraw, Scene};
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
    /// Seed of the thermocouple noise: the same seed, the same samples.
    pub seed: u64,
    /// Turn the product over at these times since placement (s), ascending.
    pub flip_at_s: Vec<f64>,
    /// After `removed`, go on publishing this long with the pan empty (s): the twin follows the
    /// product's rest on those samples.
    pub rest_s: f64,
    /// Cook a product drawn with this seed from the scene's `[estimation.prior]` instead of the
    /// nominal one (the `placed` event still names the scene), and publish what it is and its
    /// temperatures under `truth/{id}/…`.
    pub vary: Option<u64>,
    /// Publish a food probe at the core thermocouple's height, with its depth below the top,
    /// while the product is on the pan (its noise that of the thermocouple).
    pub probe: bool,
    /// A top-surface infrared thermometer: the top face's area-weighted mean temperature (the
    /// paper's infrared camera, Sect. 3.5) while the product is on the pan, its noise that of the
    /// thermocouple, published on `hob/{id}/top/temperature`.
    pub top_ir: bool,
}

impl EmulatorConfig {
    /// Hob `hob_id` emulating `scene` at the scene's own objective: a sample every 0.5 s in real
    /// time, no noise, the pan thermocouple published, no flip, no rest; the seed from the id.
    pub fn new(scene: Scene, hob_id: &str) -> EmulatorConfig {
        EmulatorConfig {
            prefix: String::new(),
            hob_id: hob_id.into(),
            scene_name: scene.name.clone(),
            scene,
            sample_interval_s: 0.5,
            speed: 1.0,
            noise_k: 0.0,
            target_c: None,
            publish_pan: true,
            seed: 0x9E37_79B9_7F4A_7C15 ^ hob_id.len() as u64,
            flip_at_s: Vec::new(),
            rest_s: 0.0,
            vary: None,
            probe: false,
            top_ir: false,
        }
    }
}

/// One published pan sample, as the emulator sent it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SentSample {
    pub source_time_s: f64,
    pub pan_c: f64,
    pub power_w: f64,
    /// The emulated product's core temperature then (°C).
    pub core_c: f64,
    /// The probe's reading as sent (°C), with a probe and the product on the pan.
    pub probe_c: Option<f64>,
    /// The top-surface infrared reading (°C), with `top_ir` and the product on the pan.
    pub top_c: Option<f64>,
}

/// What the emulator did.
#[derive(Debug, Clone, Default)]
pub struct EmulatorReport {
    pub placed_at_s: Option<f64>,
    /// The probe's depth below the product's top (m), with a probe.
    pub probe_depth_m: Option<f64>,
    pub samples: Vec<SentSample>,
}

/// The emulated hob, independent of how its samples travel (sans IO): the live [`run`] publishes
/// them on Zenoh paced by the wall clock, `sessions::emulated::write_session` writes them
/// to an MCAP file at once.
pub struct HobEmulator {
    twin: Twin,
    inputs: Inputs,
    noise: Xorshift,
    preheat_s: f64,
    end_s: f64,
    noise_k: f64,
    scene_name: String,
    publish_pan: bool,
    /// The last sample has been sent.
    done: bool,
    /// The `removed` event has been sent.
    removed: bool,
    flips: std::collections::VecDeque<f64>,
    rest_s: f64,
    /// The drawn product and its seed (`vary`).
    truth: Option<(u64, ProductDraw)>,
    probe: bool,
    top_ir: bool,
    report: EmulatorReport,
}

/// One message of the emulated hob: its topic and JSON payload.
#[derive(Debug, Clone, PartialEq)]
pub struct HobMessage {
    pub topic: HobTopic,
    pub payload: Vec<u8>,
}

/// Where an emulated hob's message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HobTopic {
    /// What the hob publishes, `hob/{id}/<suffix>`.
    Hob(&'static str),
    /// What the emulated product is, `truth/{id}/<suffix>`: for tests, never read by a twin.
    Truth(&'static str),
}

impl HobTopic {
    /// The key expression of this topic for hob `hob_id` under `prefix`.
    pub fn key(self, prefix: &str, hob_id: &str) -> String {
        match self {
            HobTopic::Hob(suffix) => format!("{prefix}hob/{hob_id}/{suffix}"),
            HobTopic::Truth(suffix) => format!("{prefix}truth/{hob_id}/{suffix}"),
        }
    }
}

fn message(topic: HobTopic, what: &str, payload: &impl serde::Serialize) -> Result<HobMessage, LiveError> {
    Ok(HobMessage {
        topic,
        payload: to_json(what, payload)?,
    })
}

impl HobEmulator {
    pub fn new(config: &EmulatorConfig) -> Result<HobEmulator, LiveError> {
        invalid_unless!(
            config.scene.hob.is_some(),
            "the emulator needs a scene with a simulated pan and a [hob]"
        );
        invalid_unless!(
            config.speed.is_finite() && config.speed > 0.0 && config.sample_interval_s > 0.0,
            "speed and sample interval must be positive"
        );
        invalid_unless!(
            config.rest_s.is_finite() && config.rest_s >= 0.0,
            "the rest after removal must be ≥ 0 s (got {})",
            config.rest_s
        );
        for (k, &t) in config.flip_at_s.iter().enumerate() {
            invalid_unless!(
                t.is_finite() && t > 0.0 && t < config.scene.duration_s,
                "flip times must lie within the cook, 0 < t < {} s (got {t} s)",
                config.scene.duration_s
            );
            invalid_unless!(
                k == 0 || t > config.flip_at_s[k - 1],
                "flip times must increase (got {} s after {} s)",
                t,
                config.flip_at_s[k - 1]
            );
        }
        let truth = match config.vary {
            None => None,
            Some(seed) => {
                let Some(estimation) = &config.scene.estimation else {
                    return Err(LiveError::Invalid(format!(
                        "--vary needs the scene's [estimation.prior] to draw from; scene '{}' has none",
                        config.scene.name
                    )));
                };
                Some((seed, estimation.prior.draw(seed)))
            }
        };
        // The drawn product is the emulator's own; the `placed` event names the nominal scene.
        let twin = match truth {
            None => Twin::new(config.scene.clone())?,
            Some((_, draw)) => {
                let mut twin = Twin::new(draw.apply(&config.scene))?;
                twin.set_contact_conductance_factor(draw.contact_factor);
                twin
            }
        };
        Ok(HobEmulator {
            twin,
            inputs: Inputs {
                setpoint_k: config.target_c.map(|t| t + ZERO_CELSIUS_K),
                ..Inputs::default()
            },
            noise: Xorshift::seeded(config.seed),
            preheat_s: config.scene.hob.as_ref().map_or(0.0, |h| h.preheat_s),
            end_s: config.scene.hob.as_ref().map_or(0.0, |h| h.preheat_s) + config.scene.duration_s,
            noise_k: config.noise_k,
            scene_name: config.scene_name.clone(),
            publish_pan: config.publish_pan,
            done: false,
            removed: false,
            flips: config.flip_at_s.iter().copied().collect(),
            rest_s: config.rest_s,
            truth,
            probe: config.probe,
            top_ir: config.top_ir,
            report: EmulatorReport::default(),
        })
    }

    /// What the emulator did so far.
    pub fn report(&self) -> &EmulatorReport {
        &self.report
    }

    /// Ends the emulation: what it did.
    pub fn into_report(self) -> EmulatorReport {
        self.report
    }

    /// The hob's clock: time since switch-on (s).
    pub fn clock_s(&self) -> f64 {
        self.twin.state().clock_s
    }

    fn set_target_c(&mut self, target_c: f64) {
        self.inputs.setpoint_k = Some(target_c + ZERO_CELSIUS_K);
    }

    /// The messages of the current instant (the placement, the samples, or the removal); `None`
    /// once the cook is over.
    pub fn sample(&mut self) -> Result<Option<Vec<HobMessage>>, LiveError> {
        if self.done {
            return Ok(None);
        }
        let clock = self.clock_s();
        let mut out = Vec::new();
        if self.report.placed_at_s.is_none() && clock >= self.preheat_s - 1e-9 {
            self.twin.place_product()?;
            self.report.placed_at_s = Some(clock);
            let event = Event {
                event: EventKind::Placed,
                scene: Some(self.scene_name.clone()),
                source_time_s: clock,
            };
            out.push(message(HobTopic::Hob("event"), "the event payload", &event)?);
            if let Some((seed, d)) = self.truth {
                let product = TruthProduct {
                    seed,
                    initial_temperature_c: d.initial_temperature_c,
                    height_m: d.height_m,
                    contact_factor: d.contact_factor,
                    water_volume_fraction: d.water_volume_fraction,
                    pan_loss_factor: d.pan_loss_factor,
                    source_time_s: clock,
                };
                out.push(message(HobTopic::Truth("product"), "the truth payload", &product)?);
            }
        }
        if let Some(placed) = self.report.placed_at_s {
            if !self.removed && self.flips.front().is_some_and(|&f| clock - placed >= f - 1e-9) {
                self.flips.pop_front();
                self.twin.flip_product()?;
                let event = Event {
                    event: EventKind::Flipped,
                    scene: None,
                    source_time_s: clock,
                };
                out.push(message(HobTopic::Hob("event"), "the event payload", &event)?);
            }
        }
        let o = self.twin.outputs();
        let pan_c = o.pan_sensor_c + self.noise_k * self.noise.gaussian();
        if self.publish_pan {
            let pan = PanTemperature {
                temperature_c: pan_c,
                source_time_s: clock,
            };
            out.push(message(HobTopic::Hob("pan/temperature"), "the pan payload", &pan)?);
        }
        // The emulated pan is always simulated with its hob: its power is known.
        let power_w = o.power_w.unwrap_or(0.0).max(0.0);
        let power = Power {
            power_w,
            source_time_s: clock,
        };
        out.push(message(HobTopic::Hob("power"), "the power payload", &power)?);
        let on_pan = self.report.placed_at_s.is_some() && !self.removed;
        let mut probe_c = None;
        if self.probe && on_pan {
            let scene = &self.twin.model().scene;
            let depth_m = scene.product.height_m - scene.core_probe_height_m();
            self.report.probe_depth_m = Some(depth_m);
            let reading = o.core_c + self.noise_k * self.noise.gaussian();
            probe_c = Some(reading);
            let probe = ProbeTemperature {
                temperature_c: reading,
                depth_m,
                source_time_s: clock,
            };
            out.push(message(
                HobTopic::Hob("probe/temperature"),
                "the probe payload",
                &probe,
            )?);
        }
        let top_c = (self.top_ir && on_pan).then(|| o.top_c + self.noise_k * self.noise.gaussian());
        if let Some(temperature_c) = top_c {
            let top = TopTemperature {
                temperature_c,
                source_time_s: clock,
            };
            out.push(message(HobTopic::Hob("top/temperature"), "the top payload", &top)?);
        }
        if self.truth.is_some() && on_pan {
            let truth = TruthTemperatures {
                core_temperature_c: o.core_c,
                z2mm_temperature_c: o.z2mm_c,
                top_temperature_c: o.top_c,
                source_time_s: clock,
            };
            out.push(message(HobTopic::Truth("temperatures"), "the truth payload", &truth)?);
        }
        self.report.samples.push(SentSample {
            source_time_s: clock,
            pan_c,
            power_w,
            core_c: o.core_c,
            probe_c,
            top_c,
        });
        // The last samples, then the product comes off; the hob may stay on a while.
        if !self.removed && clock >= self.end_s - 1e-9 {
            let event = Event {
                event: EventKind::Removed,
                scene: None,
                source_time_s: clock,
            };
            out.push(message(HobTopic::Hob("event"), "the event payload", &event)?);
            self.removed = true;
            if self.rest_s > 0.0 {
                self.twin.remove_product()?;
            }
        }
        if clock >= self.end_s + self.rest_s - 1e-9 {
            self.done = true;
        }
        Ok(Some(out))
    }

    /// Advances the hob by `dt` (s), not beyond the end of the session.
    pub fn advance(&mut self, dt: f64) -> Result<(), LiveError> {
        let dt = dt.min(self.end_s + self.rest_s - self.clock_s());
        if dt > 0.0 {
            self.twin.step(dt, &self.inputs)?;
        }
        Ok(())
    }
}

/// Runs the emulated hob until its cook ends or `shutdown` completes.
pub fn run(
    session: &Session,
    config: EmulatorConfig,
    shutdown: Shutdown,
) -> Running<'_, Result<EmulatorReport, LiveError>> {
    Box::pin(emulate(session, config, shutdown))
}

async fn emulate(session: &Session, config: EmulatorConfig, shutdown: Shutdown) -> Result<EmulatorReport, LiveError> {
    let mut hob = HobEmulator::new(&config)?;
    let setpoint_key = HobTopic::Hob("setpoint").key(&config.prefix, &config.hob_id);
    let setpoints = session
        .declare_subscriber(&setpoint_key)
        .await
        .map_err(|e| LiveError::zenoh(format!("subscribing to {setpoint_key}"), e))?;
    // Samples on a grid of the wall clock: a late sample is followed by a longer step, so the
    // emulated hob keeps time with the wall clock as the twin does.
    let period = Duration::from_secs_f64(config.sample_interval_s / config.speed);
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let start = std::time::Instant::now();
    let mut keys = crate::live::session::DeclaredKeys::<HobTopic>::default();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            Ok(sample) = setpoints.recv_async() => {
                match Setpoint::parse_target_c(&sample.payload().to_bytes()) {
                    Ok((target_c, _)) => hob.set_target_c(target_c),
                    Err(e) => tracing::warn!(hob = config.hob_id, "setpoint ignored: {e}"),
                }
            }
            _ = ticker.tick() => {
                let Some(messages) = hob.sample()? else { break };
                for m in messages {
                    let key = keys.get(session, m.topic, || m.topic.key(&config.prefix, &config.hob_id)).await?;
                    session
                        .put(&key, m.payload)
                        .await
                        .map_err(|e| LiveError::zenoh(format!("publishing {key}"), e))?;
                }
                // Up to the next grid point after the wall clock's simulated time.
                let clock = hob.clock_s();
                let wall_s = start.elapsed().as_secs_f64() * config.speed;
                let next = ((wall_s / config.sample_interval_s).floor() + 1.0) * config.sample_interval_s;
                let dt = (next - clock).max(config.sample_interval_s);
                tokio::task::block_in_place(|| hob.advance(dt))?;
            }
        }
    }
    Ok(hob.report)
}
