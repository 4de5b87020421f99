//! Cooking sessions in MCAP: the writer (on its own thread, fed by a channel), the Zenoh recorder
//! built on it, and a reader that recovers what a damaged file still holds.
//!
//! Files hold one channel per Zenoh key: `json` messages with the `jsonschema` schemas of
//! `schemas/` (Foxglove opens and plots them), `log_time` = when the message was received and
//! `publish_time` = the source's time (`source_time_s` of the payload, else the receive time),
//! both in ns; zstd chunks closed at least every `flush_interval` so that a killed recorder leaves
//! a file readable up to its last flush; a `hobtwin` metadata record at the start (versions, keys,
//! scene) and a `hobtwin.session` record at the end (hob ids and scenes seen).

mod read;
#[cfg(feature = "service")]
mod record;

pub use read::*;
#[cfg(feature = "service")]
pub use record::*;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};

/// The MCAP profile field: none of the registered ones fits.
const PROFILE: &str = "";

/// The payload schemas by the topic's last part (after `hob/{id}/` or `twin/{id}/`).
pub const SCHEMAS: [(&str, &str, &str); 12] = [
    (
        "pan/temperature",
        "hobtwin.pan_temperature",
        include_str!("../../../schemas/pan_temperature.json"),
    ),
    ("power", "hobtwin.power", include_str!("../../../schemas/power.json")),
    (
        "setpoint",
        "hobtwin.setpoint",
        include_str!("../../../schemas/setpoint.json"),
    ),
    ("event", "hobtwin.event", include_str!("../../../schemas/event.json")),
    (
        "core_temperature",
        "hobtwin.core_temperature",
        include_str!("../../../schemas/core_temperature.json"),
    ),
    (
        "moisture",
        "hobtwin.moisture",
        include_str!("../../../schemas/moisture.json"),
    ),
    (
        "weight_loss",
        "hobtwin.weight_loss",
        include_str!("../../../schemas/weight_loss.json"),
    ),
    (
        "shrinkage",
        "hobtwin.shrinkage",
        include_str!("../../../schemas/shrinkage.json"),
    ),
    (
        "doneness",
        "hobtwin.doneness",
        include_str!("../../../schemas/doneness.json"),
    ),
    ("status", "hobtwin.status", include_str!("../../../schemas/status.json")),
    (
        "section",
        "hobtwin.section",
        include_str!("../../../schemas/section.json"),
    ),
    // Derived by the writer from each recorded section ([`section_image`]).
    (
        "section/image",
        "foxglove.RawImage",
        include_str!("../../../schemas/raw_image.json"),
    ),
];

/// The message encoding of payloads that are not JSON (kept, so nothing on the wire is lost).
pub const RAW_ENCODING: &str = "application/octet-stream";

/// Errors of the MCAP files.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("no hob inputs (hob/{{id}}/…) in the file (read: {read})")]
    NoHobs { read: String },
    #[error("several hobs ({hobs}); choose one")]
    SeveralHobs { hobs: String },
    #[error("no inputs of hob '{hob}' (known: {known})")]
    NoSuchHob { hob: String, known: String },
    /// The live layer's error: a Zenoh operation, an invalid setting, the emulated hob's twin.
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    // The cause is in the message; not also a source (a field named `source` is one), which would
    // print it twice.
    #[error("{path}: {cause}")]
    Io { path: PathBuf, cause: std::io::Error },
    #[error("{path}: not an MCAP file ({reason})")]
    NotMcap { path: PathBuf, reason: String },
    #[error("{path}: MCAP writer: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("the MCAP writer thread of {0} stopped")]
    WriterGone(PathBuf),
}

/// The owner (`hob` or `twin`), id and topic kind of a key `…hob/{id}/<kind>` or
/// `…twin/{id}/<kind>` (the first such chunk, after any prefix).
pub fn split_topic(topic: &str) -> Option<(&str, &str, &str)> {
    let mut offset = 0;
    for chunk in topic.split('/') {
        if chunk == "hob" || chunk == "twin" {
            let rest = topic[offset + chunk.len()..].strip_prefix('/');
            if let Some((id, kind)) = rest.and_then(|r| r.split_once('/')) {
                if !id.is_empty() && !kind.is_empty() {
                    return Some((chunk, id, kind));
                }
            }
        }
        offset += chunk.len() + 1;
    }
    None
}

/// What a recording of hobs `hobs` (a key-expression chunk) holds by default: their inputs and
/// their twins' outputs by name, not the section (a subscription to it makes the twin draw it).
pub fn default_keys(hobs: &str) -> Vec<String> {
    std::iter::once(format!("hob/{hobs}/**"))
        .chain(
            crate::live::payload::TWIN_OUTPUTS
                .iter()
                .map(|t| format!("twin/{hobs}/{t}")),
        )
        .collect()
}

/// The schema (name, JSON) of a topic, if it is one of the twin's.
pub fn schema_for(topic: &str) -> Option<(&'static str, &'static str)> {
    let (owner, _, kind) = split_topic(topic)?;
    let wanted_owner = |k: &str| match k {
        "pan/temperature" | "power" | "setpoint" | "event" => "hob",
        _ => "twin",
    };
    SCHEMAS
        .iter()
        .find(|(k, _, _)| *k == kind && wanted_owner(k) == owner)
        .map(|(_, name, json)| (*name, *json))
}

/// One message of a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    pub topic: Arc<str>,
    /// When it was received (ns since the Unix epoch).
    pub log_time_ns: u64,
    /// The source's time (ns; for the hob's payloads, since the hob was switched on).
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
}

/// The fields of a payload the recorder looks at.
#[derive(Deserialize)]
struct Peek {
    #[serde(default)]
    source_time_s: Option<f64>,
    #[serde(default)]
    event: Option<String>,
    #[serde(default)]
    scene: Option<String>,
}

/// Seconds to ns, clamped to u64's range.
pub fn seconds_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

/// Now, in ns since the Unix epoch.
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// How a file is written.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Close the open chunk (and flush the file) at least this often.
    pub flush_interval: Duration,
    /// Entries of the `hobtwin` metadata record written first.
    pub metadata: BTreeMap<String, String>,
    /// zstd compression threads: 0 compresses on the writer thread, and byte-for-byte the same
    /// file for the same messages.
    pub compression_threads: u32,
    /// Close a chunk once it holds this many bytes (uncompressed).
    pub chunk_size_bytes: u64,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            flush_interval: Duration::from_secs(2),
            metadata: BTreeMap::new(),
            compression_threads: 0,
            chunk_size_bytes: mcap::WriteOptions::DEFAULT_CHUNK_SIZE,
        }
    }
}

/// What a writer wrote.
#[derive(Debug, Clone, Default, Serialize)]
pub struct WriteReport {
    pub messages: u64,
    /// Messages whose payload is not JSON (kept on a `application/octet-stream` channel).
    pub not_json: u64,
    pub channels: usize,
    pub flushes: u64,
    pub bytes: u64,
    pub hobs: BTreeSet<String>,
    pub scenes: BTreeSet<String>,
    /// Log-time range (ns).
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
}

enum Command {
    Message(RecordedMessage),
    Finish,
}

/// Sends messages to a [`McapWriter`]'s thread; cheap to clone, never blocks.
#[derive(Debug, Clone)]
pub struct MessageSink(mpsc::Sender<Command>);

impl std::fmt::Debug for Command {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Command::Message(m) => write!(f, "Message({})", m.topic),
            Command::Finish => write!(f, "Finish"),
        }
    }
}

impl MessageSink {
    /// Queues a message; false if the writer has stopped.
    pub fn send(&self, message: RecordedMessage) -> bool {
        self.0.send(Command::Message(message)).is_ok()
    }
}

/// An MCAP file being written on its own thread.
pub struct McapWriter {
    sink: MessageSink,
    thread: std::thread::JoinHandle<Result<WriteReport, RecordingError>>,
    path: PathBuf,
}

impl McapWriter {
    /// Creates `path` (replacing it) and starts the writer thread.
    pub fn create(path: &Path, options: WriterOptions) -> Result<McapWriter, RecordingError> {
        let io = |cause| RecordingError::Io {
            path: path.to_path_buf(),
            cause,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = std::fs::File::create(path).map_err(io)?;
        let wrap = |source| RecordingError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(options.compression_threads)
            .chunk_size(Some(options.chunk_size_bytes))
            .profile(PROFILE)
            .library(format!("hobtwin {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(wrap)?;
        let mut metadata = options.metadata.clone();
        metadata.insert("hobtwin_version".into(), env!("CARGO_PKG_VERSION").into());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "hobtwin".into(),
                metadata,
            })
            .map_err(wrap)?;
        writer.flush().map_err(wrap)?;
        let (tx, rx) = mpsc::channel();
        let thread_path = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(writer, rx, options.flush_interval, &thread_path))
            .map_err(io)?;
        Ok(McapWriter {
            sink: MessageSink(tx),
            thread,
            path: path.to_path_buf(),
        })
    }

    pub fn sink(&self) -> MessageSink {
        self.sink.clone()
    }

    /// Writes everything queued, the closing metadata and the summary, and closes the file.
    pub fn finish(self) -> Result<WriteReport, RecordingError> {
        let _ = self.sink.0.send(Command::Finish);
        drop(self.sink);
        self.thread
            .join()
            .map_err(|_| RecordingError::WriterGone(self.path.clone()))?
    }
}

struct Channels {
    by_topic: HashMap<(Arc<str>, bool), (u16, u32)>,
    schemas: HashMap<&'static str, u16>,
}

fn write_loop(
    mut writer: mcap::Writer<BufWriter<std::fs::File>>,
    rx: mpsc::Receiver<Command>,
    flush_interval: Duration,
    path: &Path,
) -> Result<WriteReport, RecordingError> {
    let wrap = |source| RecordingError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut report = WriteReport::default();
    let mut channels = Channels {
        by_topic: HashMap::new(),
        schemas: HashMap::new(),
    };
    let mut last_flush = Instant::now();
    let mut unflushed = false;
    loop {
        let wait = flush_interval.saturating_sub(last_flush.elapsed());
        match rx.recv_timeout(wait) {
            Ok(Command::Message(m)) => {
                let image = section_image(&m);
                write_message(&mut writer, &mut channels, &mut report, m).map_err(wrap)?;
                if let Some(image) = image {
                    write_message(&mut writer, &mut channels, &mut report, image).map_err(wrap)?;
                }
                unflushed = true;
            }
            Ok(Command::Finish) | Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if unflushed && last_flush.elapsed() >= flush_interval {
            writer.flush().map_err(wrap)?;
            report.flushes += 1;
            unflushed = false;
            last_flush = Instant::now();
        }
    }
    // Whatever is still queued (the sender may have sent after Finish from another clone).
    while let Ok(Command::Message(m)) = rx.try_recv() {
        write_message(&mut writer, &mut channels, &mut report, m).map_err(wrap)?;
    }
    let join = |set: &BTreeSet<String>| set.iter().cloned().collect::<Vec<_>>().join(",");
    writer
        .write_metadata(&mcap::records::Metadata {
            name: "hobtwin.session".into(),
            metadata: BTreeMap::from([
                ("hobs".to_string(), join(&report.hobs)),
                ("scenes".to_string(), join(&report.scenes)),
                ("messages".to_string(), report.messages.to_string()),
            ]),
        })
        .map_err(wrap)?;
    writer.finish().map_err(wrap)?;
    let mut inner = writer.into_inner();
    inner.flush().map_err(|cause| RecordingError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    report.channels = channels.by_topic.len();
    report.bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    Ok(report)
}

fn write_message(
    writer: &mut mcap::Writer<BufWriter<std::fs::File>>,
    channels: &mut Channels,
    report: &mut WriteReport,
    m: RecordedMessage,
) -> Result<(), mcap::McapError> {
    let peek = serde_json::from_slice::<Peek>(&m.data).ok();
    let is_json = peek.is_some() || serde_json::from_slice::<serde::de::IgnoredAny>(&m.data).is_ok();
    if !is_json {
        report.not_json += 1;
    }
    if let Some((owner, id, kind)) = split_topic(&m.topic) {
        if owner == "hob" || owner == "twin" {
            report.hobs.insert(id.to_string());
        }
        if kind == "event" {
            if let Some(Peek {
                event: Some(e),
                scene: Some(scene),
                ..
            }) = &peek
            {
                if e == "placed" {
                    report.scenes.insert(scene.clone());
                }
            }
        }
    }
    let key = (m.topic.clone(), is_json);
    let (channel_id, sequence) = match channels.by_topic.get_mut(&key) {
        Some((id, seq)) => {
            *seq += 1;
            (*id, *seq)
        }
        None => {
            let schema_id = match (is_json, schema_for(&m.topic)) {
                (true, Some((name, json))) => match channels.schemas.get(name) {
                    Some(id) => *id,
                    None => {
                        let id = writer.add_schema(name, "jsonschema", json.as_bytes())?;
                        channels.schemas.insert(name, id);
                        id
                    }
                },
                _ => 0,
            };
            let encoding = if is_json { "json" } else { RAW_ENCODING };
            let id = writer.add_channel(schema_id, &m.topic, encoding, &BTreeMap::new())?;
            channels.by_topic.insert(key, (id, 1));
            (id, 1)
        }
    };
    writer.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns,
        },
        &m.data,
    )?;
    report.messages += 1;
    report.first_log_time_ns = Some(report.first_log_time_ns.map_or(m.log_time_ns, |t| t.min(m.log_time_ns)));
    report.last_log_time_ns = Some(report.last_log_time_ns.map_or(m.log_time_ns, |t| t.max(m.log_time_ns)));
    Ok(())
}

/// For a recorded `…twin/{id}/section`, the same moment's `…twin/{id}/section/image`: its
/// temperature as Foxglove's RawImage in JSON (rgb8, base64), so that Foxglove's Image panel shows
/// the recording's sections; `None` for any other message, or a section that does not parse.
pub fn section_image(m: &RecordedMessage) -> Option<RecordedMessage> {
    use base64::Engine;
    let (_, _, kind) = split_topic(&m.topic)?;
    if kind != "section" {
        return None;
    }
    let section: crate::twin::section::Section = serde_json::from_slice(&m.data).ok()?;
    let image = serde_json::json!({
        "timestamp": {"sec": m.log_time_ns / 1_000_000_000, "nsec": m.log_time_ns % 1_000_000_000},
        "frame_id": &*m.topic,
        "width": section.width_px,
        "height": section.height_px,
        "encoding": "rgb8",
        "step": 3 * section.width_px,
        "data": base64::engine::general_purpose::STANDARD.encode(section.temperature_rgb8()),
    });
    Some(RecordedMessage {
        topic: format!("{}/image", m.topic).into(),
        log_time_ns: m.log_time_ns,
        publish_time_ns: m.publish_time_ns,
        data: serde_json::to_vec(&image).ok()?,
    })
}

/// The publish time of a payload: its `source_time_s`, else `fallback_ns`.
pub fn publish_time_ns(data: &[u8], fallback_ns: u64) -> u64 {
    match serde_json::from_slice::<Peek>(data) {
        Ok(Peek {
            source_time_s: Some(s), ..
        }) if s.is_finite() => seconds_to_ns(s),
        _ => fallback_ns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_name_owner_id_and_kind() {
        assert_eq!(
            split_topic("hob/a1/pan/temperature"),
            Some(("hob", "a1", "pan/temperature"))
        );
        assert_eq!(split_topic("lab/twin/7/status"), Some(("twin", "7", "status")));
        assert_eq!(split_topic("hob/hob/power"), Some(("hob", "hob", "power")));
        assert_eq!(split_topic("hob/a1"), None);
        assert_eq!(split_topic("other/x"), None);
        assert_eq!(schema_for("hob/a/power").map(|s| s.0), Some("hobtwin.power"));
        assert_eq!(schema_for("twin/a/power"), None);
        assert_eq!(
            schema_for("twin/a/core_temperature").map(|s| s.0),
            Some("hobtwin.core_temperature")
        );
    }

    #[test]
    fn publish_time_is_the_source_time() {
        assert_eq!(publish_time_ns(br#"{"source_time_s": 1.5}"#, 7), 1_500_000_000);
        assert_eq!(publish_time_ns(br#"{"power_w": 1.0}"#, 7), 7);
        assert_eq!(publish_time_ns(b"not json", 7), 7);
        assert_eq!(seconds_to_ns(-1.0), 0);
    }
}
