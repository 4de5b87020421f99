//! A recorded session for the view (`hobtwin view FILE.mcap`): one hob's recorded inputs replayed
//! through its driver, as `simulate --replay` does (so the live twin's numbers), every step kept
//! with its payloads and its nodal fields; the page plays them back with a time slider and asks
//! for the section of the step it shows, drawn then.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::hub::Point;
use crate::live::driver::{replay_hob, DriverContext};
use crate::live::service::prediction_payloads;
use crate::sessions::recording::Recording;
use crate::twin::section::{Section, SectionGrid, DEFAULT_WIDTH_PX};
use crate::twin::{Model, NodeSample};

/// One step of the recorded cook.
struct Frame {
    point: Point,
    /// The step's payloads by topic (JSON, as the live twin publishes them).
    latest: BTreeMap<&'static str, Arc<str>>,
    model: Arc<Model>,
    nodes: Vec<NodeSample>,
}

/// The recorded cook of one hob, replayed.
pub struct Recorded {
    pub hob: String,
    /// Where it came from, for the page (the file's name).
    pub source: String,
    frames: Vec<Frame>,
}

impl Recorded {
    /// Replays hob `hob` of `recording` (its inputs under `prefix`) with `context`; `progress`
    /// gets the fraction of the messages done.
    pub fn replay(
        recording: &Recording,
        hob: &str,
        prefix: &str,
        source: &str,
        context: &DriverContext,
        mut progress: impl FnMut(f64),
    ) -> Recorded {
        let total = recording.messages.len().max(1);
        let messages = recording.by_log_time();
        let mut frames = Vec::new();
        replay_hob(
            messages.iter().map(|m| (&*m.topic, m.log_time_ns, m.data.as_slice())),
            hob,
            prefix,
            context,
            |_, steps, driver| {
                let Some(twin) = driver.twin() else { return };
                // The fields after the message's last step (a message completes one step, but a
                // long gap in the hob's clock may take several).
                let Some(last) = steps.iter().rposition(|s| s.outputs.placed) else {
                    return;
                };
                let nodes = twin.snapshot();
                for (k, step) in steps.iter().enumerate().filter(|(_, s)| s.outputs.placed) {
                    let o = &step.outputs;
                    frames.push(Frame {
                        point: Point {
                            time_s: o.time_s,
                            core_c: o.core_c,
                            z2mm_c: o.z2mm_c,
                            top_c: o.top_c,
                            pan_c: o.pan_sensor_c.is_finite().then_some(o.pan_sensor_c),
                        },
                        latest: prediction_payloads(step)
                            .into_iter()
                            .filter_map(|(topic, bytes)| Some((topic, String::from_utf8(bytes).ok()?.into())))
                            .collect(),
                        model: twin.model().clone(),
                        nodes: if k == last { nodes.clone() } else { Vec::new() },
                    });
                }
            },
            |k| progress(k as f64 / total as f64),
        );
        Recorded {
            hob: hob.to_string(),
            source: source.to_string(),
            frames,
        }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The cook's time at its last step (s).
    pub fn duration_s(&self) -> f64 {
        self.frames.last().map_or(0.0, |f| f.point.time_s)
    }

    /// `/api/recording`: `{"hob", "source", "frames": [{"point", "latest"}]}`, every step's point
    /// and payloads (as published), without the sections.
    pub fn timeline_json(&self) -> String {
        let frames: Vec<String> = self
            .frames
            .iter()
            .map(|f| {
                let point = serde_json::to_string(&f.point).unwrap_or_else(|_| "null".into());
                format!(r#"{{"point":{point},"latest":{}}}"#, super::hub::latest_json(&f.latest))
            })
            .collect();
        let text = |s: &str| serde_json::to_string(s).unwrap_or_default();
        format!(
            r#"{{"hob":{},"source":{},"frames":[{}]}}"#,
            text(&self.hob),
            text(&self.source),
            frames.join(",")
        )
    }

    /// The section of step `k` (JSON), drawn now from its nodal fields; `None` past the last
    /// step. A step that shared its message with a later one shows that one's fields.
    pub fn section_json(&self, k: usize) -> Option<String> {
        let frame = self.frames.get(k)?;
        let with_nodes = self.frames[k..].iter().find(|f| !f.nodes.is_empty())?;
        let mesh = &frame.model.mesh;
        let grid = SectionGrid::for_mesh(mesh, DEFAULT_WIDTH_PX);
        let section = Section::of_nodes(mesh, &with_nodes.nodes, &grid, frame.point.time_s);
        serde_json::to_string(&section).ok()
    }

    /// The last step's point and payloads, for the hob list.
    pub fn last(&self) -> Option<(&Point, &BTreeMap<&'static str, Arc<str>>)> {
        self.frames.last().map(|f| (&f.point, &f.latest))
    }
}
