//! What the view knows of each hob, filed from the twin's Zenoh topics as they arrive: the cook's
//! temperatures over time, the latest of every other output, and the section while someone
//! watches the hob.
//!
//! The callbacks run on zenoh's threads: they parse, file under a short lock and bump a version
//! number, and never call zenoh or wait for a viewer, so a slow or vanished viewer cannot hold up
//! a twin. Viewers read the hub at their own pace and always get the newest state.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use serde::Serialize;
use zenoh::pubsub::Subscriber;
use zenoh::Session;

use crate::live::payload::{CoreTemperature, PanTemperature, TWIN_OUTPUTS};
use crate::live::LiveError;

/// A hob's history keeps at most this many points (two hours at one step a second); the oldest
/// go first.
const MAX_POINTS: usize = 7200;

/// One step of a cook: the twin's temperatures (°C) and the hob's last measured pan temperature
/// before it (°C; null when the hob publishes none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point {
    pub time_s: f64,
    pub core_c: f64,
    pub z2mm_c: f64,
    pub top_c: f64,
    pub pan_c: Option<f64>,
}

/// One hob as the view knows it.
#[derive(Default)]
pub struct HobView {
    /// The points of the present cook from `dropped` on.
    pub series: Vec<Point>,
    /// Points of the present cook no longer held.
    pub dropped: usize,
    /// Counts the cooks seen (a cook starts when the twin's time goes back).
    pub cook: u64,
    /// The newest payload of each of [`TWIN_OUTPUTS`], as published (JSON text: a viewer's event
    /// carries it as it came; only the core temperature is parsed into values).
    pub latest: BTreeMap<&'static str, Arc<str>>,
    /// The newest `twin/{id}/section` (JSON) and how many have arrived.
    pub section: Option<Arc<str>>,
    pub sections: u64,
    pan_c: Option<f64>,
    /// Viewers watching the hob, and the subscription to its section while there are any.
    watchers: usize,
    section_subscriber: Option<Subscriber<()>>,
}

impl HobView {
    fn file_core(&mut self, core: CoreTemperature) {
        if self.series.last().is_some_and(|last| core.time_s < last.time_s) {
            // A new product: a new cook.
            self.series.clear();
            self.dropped = 0;
            self.cook += 1;
            self.latest.retain(|topic, _| *topic == "status");
            self.section = None;
        }
        self.series.push(Point {
            time_s: core.time_s,
            core_c: core.core_c,
            z2mm_c: core.z2mm_c,
            top_c: core.top_c,
            pan_c: self.pan_c,
        });
        if self.series.len() > MAX_POINTS {
            let excess = self.series.len() - MAX_POINTS;
            self.series.drain(..excess);
            self.dropped += excess;
        }
    }
}

/// The hobs seen on the twin's topics.
pub struct Hub {
    prefix: String,
    session: Session,
    hobs: Mutex<BTreeMap<String, HobView>>,
    /// Bumped on every change; viewers wait on it.
    version: tokio::sync::watch::Sender<u64>,
    subscribers: Mutex<Vec<Subscriber<()>>>,
}

impl Hub {
    /// Subscribes to the twins' outputs under `prefix` on `session`.
    pub async fn start(session: &Session, prefix: &str) -> Result<Arc<Hub>, LiveError> {
        let hub = Arc::new(Hub {
            prefix: prefix.to_string(),
            session: session.clone(),
            hobs: Mutex::default(),
            version: tokio::sync::watch::Sender::new(0),
            subscribers: Mutex::default(),
        });
        let mut subscribers = Vec::new();
        for topic in TWIN_OUTPUTS {
            let key = format!("{prefix}twin/*/{topic}");
            subscribers.push(hub.subscribe(key, move |hob, bytes| hob.file(topic, bytes)).await?);
        }
        let pan = format!("{prefix}hob/*/pan/temperature");
        subscribers.push(
            hub.subscribe(pan, |hob, bytes| {
                if let Ok(p) = serde_json::from_slice::<PanTemperature>(bytes) {
                    hob.pan_c = Some(p.temperature_c);
                }
            })
            .await?,
        );
        *hub.subscribers.lock().expect("view subscribers lock") = subscribers;
        Ok(hub)
    }

    /// A subscriber on `key` that files each sample into its hob (the chunk after `hob/` or
    /// `twin/`) with `file`, then tells the viewers.
    async fn subscribe(
        self: &Arc<Self>,
        key: String,
        file: impl Fn(&mut HobView, &[u8]) + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, LiveError> {
        let hub = Arc::downgrade(self);
        self.session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let Some(hub) = hub.upgrade() else { return };
                let Some(id) = hub.hob_of(sample.key_expr().as_str()) else {
                    return;
                };
                let bytes = sample.payload().to_bytes();
                // Viewers are told only of what they show: a watched hob, or a hob new to the list.
                let tell = hub.with_hob_or_new(id, |hob, new| {
                    file(hob, &bytes);
                    new || hob.watched()
                });
                if tell {
                    hub.version.send_modify(|v| *v += 1);
                }
            })
            .await
            .map_err(|e| LiveError::zenoh(format!("subscribing to {key}"), e))
    }

    /// The hob id in `key` (`{prefix}twin/{id}/…` or `{prefix}hob/{id}/…`).
    fn hob_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        let rest = key.strip_prefix(&self.prefix)?;
        let rest = rest.strip_prefix("twin/").or_else(|| rest.strip_prefix("hob/"))?;
        rest.split('/').next()
    }

    /// Runs `f` on hob `id` (made if it is new, which `f` is told).
    fn with_hob_or_new<T>(&self, id: &str, f: impl FnOnce(&mut HobView, bool) -> T) -> T {
        let mut hobs = self.hobs.lock().expect("view hubs lock");
        let new = !hobs.contains_key(id);
        if new {
            hobs.insert(id.to_string(), HobView::default());
        }
        f(hobs.get_mut(id).expect("inserted above"), new)
    }

    /// Reads hob `id`, if the hub has seen it.
    pub fn read<T>(&self, id: &str, f: impl FnOnce(&HobView) -> T) -> Option<T> {
        self.hobs.lock().expect("view hubs lock").get(id).map(f)
    }

    /// Reads every hob, in id order.
    pub fn read_all<T>(&self, f: impl FnMut((&String, &HobView)) -> T) -> Vec<T> {
        self.hobs.lock().expect("view hubs lock").iter().map(f).collect()
    }

    /// A receiver told of every change.
    pub fn changes(&self) -> tokio::sync::watch::Receiver<u64> {
        self.version.subscribe()
    }

    /// Starts watching hob `id`: the first watcher subscribes to its section (which makes its
    /// twin draw it); the subscription ends with the last [`Watch`]. `None` for a hob not seen.
    pub async fn watch(self: &Arc<Self>, id: &str) -> Result<Option<Watch>, LiveError> {
        let first = {
            let mut hobs = self.hobs.lock().expect("view hubs lock");
            let Some(hob) = hobs.get_mut(id) else { return Ok(None) };
            hob.watchers += 1;
            hob.watchers == 1
        };
        let watch = Watch {
            hub: self.clone(),
            id: id.to_string(),
        };
        if first {
            let key = format!("{}twin/{id}/section", self.prefix);
            let subscriber = self
                .subscribe(key, |hob, bytes| {
                    let Ok(text) = std::str::from_utf8(bytes) else { return };
                    if serde_json::from_str::<serde::de::IgnoredAny>(text).is_ok() {
                        hob.section = Some(text.into());
                        hob.sections += 1;
                    }
                })
                .await?;
            // Kept unless every watcher left while it was declared.
            let mut hobs = self.hobs.lock().expect("view hubs lock");
            if let Some(hob) = hobs.get_mut(id).filter(|h| h.watchers > 0) {
                hob.section_subscriber = Some(subscriber);
            }
        }
        Ok(Some(watch))
    }

    /// The ids seen, for messages.
    pub fn known(&self) -> Vec<String> {
        self.hobs.lock().expect("view hubs lock").keys().cloned().collect()
    }
}

/// A viewer watching one hob; dropping it ends the watch.
pub struct Watch {
    hub: Arc<Hub>,
    id: String,
}

impl Drop for Watch {
    fn drop(&mut self) {
        let subscriber = {
            let mut hobs = self.hub.hobs.lock().expect("view hubs lock");
            let Some(hob) = hobs.get_mut(&self.id) else { return };
            hob.watchers -= 1;
            if hob.watchers > 0 {
                return;
            }
            hob.section = None;
            hob.section_subscriber.take()
        };
        // Undeclared outside the lock: undeclaring waits for the subscriber's running callbacks,
        // which take the lock.
        drop(subscriber);
    }
}

impl HobView {
    fn file(&mut self, topic: &'static str, bytes: &[u8]) {
        if topic == "core_temperature" {
            match serde_json::from_slice::<CoreTemperature>(bytes) {
                Ok(core) => self.file_core(core),
                Err(_) => return,
            }
        }
        // Kept only if it is JSON (checked without building it): a viewer's event embeds it as is.
        let Ok(text) = std::str::from_utf8(bytes) else { return };
        if serde_json::from_str::<serde::de::IgnoredAny>(text).is_ok() {
            self.latest.insert(topic, text.into());
        }
    }

    /// A text field of the newest payload of `topic`, parsed now (for the hob list).
    pub fn text_field(&self, topic: &str, field: &str) -> Option<String> {
        let raw = self.latest.get(topic)?;
        let value: serde_json::Value = serde_json::from_str(raw).ok()?;
        value.get(field)?.as_str().map(str::to_string)
    }

    /// Whether a viewer watches this hob.
    pub fn watched(&self) -> bool {
        self.watchers > 0
    }
}

/// The payloads by topic as one JSON object: each as published (JSON already; a topic name is a
/// plain word).
pub fn latest_json(latest: &BTreeMap<&str, Arc<str>>) -> String {
    let fields: Vec<String> = latest
        .iter()
        .map(|(topic, raw)| format!(r#""{topic}":{raw}"#))
        .collect();
    format!("{{{}}}", fields.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn core(time_s: f64, core_c: f64) -> CoreTemperature {
        CoreTemperature {
            time_s,
            source_time_s: time_s + 100.0,
            core_c,
            z2mm_c: core_c + 20.0,
            top_c: core_c - 1.0,
        }
    }

    #[test]
    fn a_hobs_history_restarts_with_a_new_cook_and_stays_bounded() {
        let mut hob = HobView {
            pan_c: Some(180.0),
            ..HobView::default()
        };
        for k in 0..(MAX_POINTS + 10) {
            hob.file_core(core(k as f64, 5.0 + k as f64 * 0.01));
        }
        assert_eq!(hob.series.len(), MAX_POINTS);
        assert_eq!(hob.dropped, 10);
        assert_eq!(hob.series[0].time_s, 10.0);
        assert_eq!(hob.series[0].pan_c, Some(180.0));
        hob.latest.insert("doneness", r#"{"state": "safe"}"#.into());
        hob.latest.insert("status", r#"{"health": "running"}"#.into());
        hob.file_core(core(0.0, 4.0));
        assert_eq!((hob.series.len(), hob.dropped, hob.cook), (1, 0, 1));
        assert!(hob.latest.contains_key("status") && !hob.latest.contains_key("doneness"));
    }
}
