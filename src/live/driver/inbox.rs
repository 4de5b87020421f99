//! A hob's inputs as they arrive: their topics, validated payloads and the inbox that queues
//! them in arrival order between two steps (the source clocks of each stream must increase).

use std::time::Instant;

use crate::live::payload::{
    Event, EventKind, PanTemperature, Power, ProbeTemperature, Setpoint, SourceClock, TopTemperature,
};

/// A sample more than this after the twin's time is refused (s): a hob's clock does not jump,
/// and catching up an hour would stall every twin of the service. A `reset` event restarts.
pub const MAX_INPUT_GAP_S: f64 = 3600.0;

/// At most this many inputs wait for one hob between two steps; more are refused.
pub const MAX_QUEUED_INPUTS: usize = 100_000;

/// Reasons of refused inputs kept (and logged) per hob between two steps; the rest are counted.
pub const KEPT_REJECTIONS: usize = 16;

/// The input topics of a hob, `hob/{id}/<suffix>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputTopic {
    PanTemperature,
    Power,
    Setpoint,
    Event,
    /// A food probe's reading, where the hob has one (used by the estimator, issue #24).
    Probe,
    /// A top-surface infrared reading, where the hob has one (used by the estimator).
    Top,
}

impl InputTopic {
    pub const ALL: [InputTopic; 6] = [
        InputTopic::PanTemperature,
        InputTopic::Power,
        InputTopic::Setpoint,
        InputTopic::Event,
        InputTopic::Probe,
        InputTopic::Top,
    ];

    /// The key after `hob/{id}/`.
    pub fn suffix(self) -> &'static str {
        match self {
            InputTopic::PanTemperature => "pan/temperature",
            InputTopic::Power => "power",
            InputTopic::Setpoint => "setpoint",
            InputTopic::Event => "event",
            InputTopic::Probe => "probe/temperature",
            InputTopic::Top => "top/temperature",
        }
    }

    /// The hob id and input topic of `{prefix}hob/{id}/<suffix>`.
    pub fn parse_key<'a>(prefix: &str, key: &'a str) -> Option<(&'a str, InputTopic)> {
        let rest = key.strip_prefix(prefix)?.strip_prefix("hob/")?;
        let (id, suffix) = rest.split_once('/')?;
        let topic = InputTopic::ALL.into_iter().find(|t| t.suffix() == suffix)?;
        Some((id, topic))
    }
}

/// A validated input.
#[derive(Debug, Clone, PartialEq)]
pub enum HobInput {
    Pan {
        temperature_c: f64,
        source_time_s: f64,
    },
    Power {
        power_w: f64,
        source_time_s: f64,
    },
    /// A food probe `depth_m` (m) below the product's top.
    Probe {
        temperature_c: f64,
        depth_m: f64,
        source_time_s: f64,
    },
    /// The product's top face, its mean temperature by infrared.
    Top {
        temperature_c: f64,
        source_time_s: f64,
    },
    Event(Event),
}

/// What arrived for one hob since the last step, validated as it arrived: the sensor streams'
/// source times must increase (a `reset` event restarts them).
#[derive(Debug, Default)]
pub struct HobInbox {
    pub inputs: Vec<HobInput>,
    /// Inputs refused since the last [`HobInbox::take`].
    pub rejected: u64,
    /// `"{key}: {reason}"` of the latest refused inputs, at most [`KEPT_REJECTIONS`]: a flood of
    /// bad messages is counted in full, but neither its reasons nor its log lines grow without
    /// bound.
    pub rejections: Vec<String>,
    pub last_input: Option<Instant>,
    pan_clock: SourceClock,
    power_clock: SourceClock,
    probe_clock: SourceClock,
    top_clock: SourceClock,
}

impl HobInbox {
    /// Validates `bytes` from `topic` and queues it, or files the reason it was refused.
    pub fn file(&mut self, topic: InputTopic, key: &str, bytes: &[u8]) {
        self.last_input = Some(Instant::now());
        if let Err(reason) = self.try_file(topic, bytes) {
            self.rejected += 1;
            if self.rejections.len() < KEPT_REJECTIONS {
                tracing::warn!(key, %reason, "input rejected");
            } else {
                self.rejections.remove(0);
            }
            self.rejections.push(format!("{key}: {reason}"));
        }
    }

    fn try_file(&mut self, topic: InputTopic, bytes: &[u8]) -> Result<(), String> {
        if self.inputs.len() >= MAX_QUEUED_INPUTS {
            return Err(format!("more than {MAX_QUEUED_INPUTS} inputs wait for one step"));
        }
        let input = match topic {
            InputTopic::PanTemperature => {
                let p = PanTemperature::parse(bytes).map_err(|e| e.to_string())?;
                self.pan_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
                HobInput::Pan {
                    temperature_c: p.temperature_c,
                    source_time_s: p.source_time_s,
                }
            }
            InputTopic::Power => {
                let p = Power::parse(bytes).map_err(|e| e.to_string())?;
                self.power_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
                HobInput::Power {
                    power_w: p.power_w,
                    source_time_s: p.source_time_s,
                }
            }
            InputTopic::Probe => {
                let p = ProbeTemperature::parse(bytes).map_err(|e| e.to_string())?;
                self.probe_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
                HobInput::Probe {
                    temperature_c: p.temperature_c,
                    depth_m: p.depth_m,
                    source_time_s: p.source_time_s,
                }
            }
            InputTopic::Top => {
                let p = TopTemperature::parse(bytes).map_err(|e| e.to_string())?;
                self.top_clock.accept(p.source_time_s).map_err(|e| e.to_string())?;
                HobInput::Top {
                    temperature_c: p.temperature_c,
                    source_time_s: p.source_time_s,
                }
            }
            InputTopic::Setpoint => {
                // For the hob's controller; validated so that a bad one is reported.
                Setpoint::parse_target_c(bytes).map_err(|e| e.to_string())?;
                return Ok(());
            }
            InputTopic::Event => {
                let e = Event::parse(bytes).map_err(|e| e.to_string())?;
                if e.event == EventKind::Reset {
                    self.pan_clock.reset();
                    self.power_clock.reset();
                    self.probe_clock.reset();
                    self.top_clock.reset();
                }
                HobInput::Event(e)
            }
        };
        self.inputs.push(input);
        Ok(())
    }

    /// Appends what arrived after this (from a later [`HobInbox::take`]).
    pub fn absorb(&mut self, later: HobInbox) {
        self.inputs.extend(later.inputs);
        self.rejected += later.rejected;
        self.rejections.extend(later.rejections);
        let excess = self.rejections.len().saturating_sub(KEPT_REJECTIONS);
        self.rejections.drain(..excess);
        self.last_input = later.last_input.or(self.last_input);
    }

    /// Takes what arrived, keeping the source clocks.
    pub fn take(&mut self) -> HobInbox {
        HobInbox {
            inputs: std::mem::take(&mut self.inputs),
            rejected: std::mem::take(&mut self.rejected),
            rejections: std::mem::take(&mut self.rejections),
            last_input: self.last_input.take(),
            ..HobInbox::default()
        }
    }
}
