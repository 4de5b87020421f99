//! The view's HTTP side: the page and its script from inside the binary, the hob list, and each
//! hob's live state as Server-Sent Events.
//!
//! | path | answer |
//! |---|---|
//! | `/` | the page (`?hob=ID` to open a hob, `?updates=N` to stop after N updates) |
//! | `/view.js` | its script |
//! | `/api/hobs` | the hobs seen: id, health, time, core temperature, doneness state (JSON) |
//! | `/api/hobs/{id}/events?updates=N` | `snapshot`, then `update` events with what changed |
//! | `/api/recording` | a recorded session's steps, their points and payloads (`hobtwin view FILE`) |
//! | `/api/recording/section/{step}` | the section of one recorded step, drawn on request |
//!
//! Nothing is read from the file system, so no path reaches outside the page. An unknown hob is
//! a 404 naming the known ones; a malformed id or `updates` a 400 saying why; another path a 404
//! listing these. A viewer gets at most one event per [`MIN_EVENT_INTERVAL`]; one that reads
//! slowly skips to the newest state, and one that goes away ends its watch.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode, Uri};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use serde::Serialize;

use super::hub::{Hub, Point, Watch};
use super::recorded::Recorded;

const PAGE: &str = include_str!("page/index.html");
const SCRIPT: &str = include_str!("page/view.js");

/// A viewer gets at most one event this often: a twin stepped 30 times a second (the demo) is
/// shown at 10 frames a second.
pub const MIN_EVENT_INTERVAL: Duration = Duration::from_millis(100);

/// A viewer may ask to stop after at most this many updates (`?updates=N`).
const MAX_UPDATES: u64 = 1_000_000;

/// What the view's handlers share: the live hobs, or a recorded one.
#[derive(Clone)]
pub struct ViewState {
    pub source: Source,
    /// Fires when the view stops: the event streams end, so the server can.
    pub stopping: tokio::sync::watch::Receiver<bool>,
}

/// The view's routes.
pub fn router(state: ViewState) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/view.js", get(script))
        .route("/api/hobs", get(hobs))
        .route("/api/hobs/{id}/events", get(events))
        .route("/api/recording", get(recording))
        .route("/api/recording/section/{step}", get(recording_section))
        .fallback(not_found)
        .with_state(state)
}

async fn page() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
}

async fn script() -> Response {
    ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], SCRIPT).into_response()
}

async fn not_found(uri: Uri) -> Response {
    problem(
        StatusCode::NOT_FOUND,
        format!(
            "no such page: {}; the view serves /, /view.js, /api/hobs, /api/hobs/{{id}}/events, /api/recording and \
             /api/recording/section/{{step}}",
            uri.path()
        ),
    )
}

/// A JSON error body: `{"error": message}`.
fn problem(status: StatusCode, message: String) -> Response {
    #[derive(Serialize)]
    struct Problem {
        error: String,
    }
    (status, axum::Json(Problem { error: message })).into_response()
}

/// One row of the hob list.
#[derive(Serialize)]
struct HobRow {
    hob: String,
    health: Option<String>,
    time_s: Option<f64>,
    core_c: Option<f64>,
    state: Option<String>,
}

async fn hobs(State(state): State<ViewState>) -> Response {
    let hub = match &state.source {
        Source::Live(hub) => hub,
        Source::Recorded(r) => {
            let (point, latest) = r.last().unzip();
            let text = |topic: &str, field: &str| {
                let raw = latest?.get(topic)?;
                let value: serde_json::Value = serde_json::from_str(raw).ok()?;
                value.get(field)?.as_str().map(str::to_string)
            };
            let row = HobRow {
                hob: r.hob.clone(),
                health: Some("recorded".into()),
                time_s: point.map(|p| p.time_s),
                core_c: point.map(|p| p.core_c),
                state: text("doneness", "state"),
            };
            return axum::Json(vec![row]).into_response();
        }
    };
    let rows = hub.read_all(|(id, hob)| {
        let last = hob.series.last();
        HobRow {
            hob: id.clone(),
            health: hob.text_field("status", "health"),
            time_s: last.map(|p| p.time_s),
            core_c: last.map(|p| p.core_c),
            state: hob.text_field("doneness", "state"),
        }
    });
    axum::Json(rows).into_response()
}

/// Where the view's hobs come from.
#[derive(Clone)]
pub enum Source {
    /// The twins' topics on Zenoh.
    Live(Arc<Hub>),
    /// A recorded session, replayed ([`Recorded`]).
    Recorded(Arc<Recorded>),
}

async fn recording(State(state): State<ViewState>) -> Response {
    match &state.source {
        Source::Recorded(r) => ([(header::CONTENT_TYPE, "application/json")], r.timeline_json()).into_response(),
        Source::Live(_) => problem(
            StatusCode::NOT_FOUND,
            "this view is live: there is no recording (hobtwin view FILE.mcap plays one)".into(),
        ),
    }
}

async fn recording_section(State(state): State<ViewState>, Path(step): Path<String>) -> Response {
    let Source::Recorded(r) = &state.source else {
        return problem(StatusCode::NOT_FOUND, "this view is live: there is no recording".into());
    };
    let Ok(k) = step.parse::<usize>() else {
        return problem(
            StatusCode::BAD_REQUEST,
            format!("a step is a whole number from 0 (got '{step}')"),
        );
    };
    let recorded = r.clone();
    // Drawing takes a millisecond or two: off the executor's threads.
    let drawn = tokio::task::spawn_blocking(move || recorded.section_json(k)).await;
    match drawn {
        Ok(Some(json)) => ([(header::CONTENT_TYPE, "application/json")], json).into_response(),
        Ok(None) => problem(
            StatusCode::NOT_FOUND,
            format!(
                "no step {k}: the recording has {} steps (0 to {})",
                r.len(),
                r.len().saturating_sub(1)
            ),
        ),
        Err(e) => problem(StatusCode::INTERNAL_SERVER_ERROR, format!("drawing step {k}: {e}")),
    }
}

/// Hob ids are one key-expression chunk: none of these.
fn check_hob_id(id: &str) -> Result<(), String> {
    if id.is_empty() || id.contains(['*', '$', '?', '#', '/']) {
        return Err(format!(
            "'{id}' is not a hob id: an id is one non-empty key-expression chunk, without '*', '$', '?', '#' or '/'"
        ));
    }
    Ok(())
}

fn updates_asked(query: &HashMap<String, String>) -> Result<Option<u64>, String> {
    let Some(text) = query.get("updates") else {
        return Ok(None);
    };
    match text.parse::<u64>() {
        Ok(n) if (1..=MAX_UPDATES).contains(&n) => Ok(Some(n)),
        _ => Err(format!(
            "updates must be a whole number from 1 to {MAX_UPDATES} (got '{text}')"
        )),
    }
}

async fn events(
    State(state): State<ViewState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    if let Err(reason) = check_hob_id(&id) {
        return problem(StatusCode::BAD_REQUEST, reason);
    }
    let updates = match updates_asked(&query) {
        Ok(n) => n,
        Err(reason) => return problem(StatusCode::BAD_REQUEST, reason),
    };
    let hub = match &state.source {
        Source::Live(hub) => hub.clone(),
        Source::Recorded(r) => {
            return problem(
                StatusCode::NOT_FOUND,
                format!(
                    "this view plays the recording {} (hob '{}'), not live hobs: its steps are at /api/recording",
                    r.source, r.hob
                ),
            )
        }
    };
    let watch = match hub.watch(&id).await {
        Ok(Some(watch)) => watch,
        Ok(None) => {
            let known = hub.known();
            let listed = if known.is_empty() {
                "none yet".to_string()
            } else {
                known.iter().take(20).cloned().collect::<Vec<_>>().join(", ")
            };
            return problem(
                StatusCode::NOT_FOUND,
                format!("no hob '{id}' has been seen on the twin's topics (known: {listed})"),
            );
        }
        Err(e) => return problem(StatusCode::SERVICE_UNAVAILABLE, e.to_string()),
    };
    let viewer = Viewer {
        id,
        changes: hub.changes(),
        hub,
        stopping: state.stopping.clone(),
        sent: None,
        left: updates,
        _watch: watch,
    };
    let stream = futures_util::stream::unfold(viewer, |mut viewer| async move {
        let event = viewer.next().await?;
        Some((Ok::<Event, std::convert::Infallible>(event), viewer))
    });
    Sse::new(stream).keep_alive(KeepAlive::default()).into_response()
}

/// What a viewer was last sent: the cook, how many of its points, how many sections.
#[derive(Clone, Copy, PartialEq)]
struct Sent {
    cook: u64,
    points: usize,
    sections: u64,
}

/// One viewer's event stream.
struct Viewer {
    id: String,
    hub: Arc<Hub>,
    changes: tokio::sync::watch::Receiver<u64>,
    stopping: tokio::sync::watch::Receiver<bool>,
    sent: Option<Sent>,
    /// Updates still to send (`?updates=N`); `None`: no end.
    left: Option<u64>,
    _watch: Watch,
}

/// The JSON of an event: the hob, the points since the last event (all of the cook's in a
/// snapshot), the latest outputs and, when a new one arrived, the section (raw JSON).
fn event_json(id: &str, points: &[Point], latest: &BTreeMap<&str, Arc<str>>, section: Option<&str>) -> String {
    let points = serde_json::to_string(points).unwrap_or_else(|_| "[]".into());
    let section = section.unwrap_or("null");
    let hob = serde_json::to_string(id).unwrap_or_default();
    let latest = super::hub::latest_json(latest);
    format!(r#"{{"hob":{hob},"points":{points},"latest":{latest},"section":{section}}}"#)
}

impl Viewer {
    /// The next event: the first at once (a snapshot), then one per change, at most one per
    /// [`MIN_EVENT_INTERVAL`]; `None` ends the stream.
    async fn next(&mut self) -> Option<Event> {
        if self.left == Some(0) || *self.stopping.borrow() {
            return None;
        }
        if self.sent.is_some() {
            tokio::time::sleep(MIN_EVENT_INTERVAL).await;
            loop {
                let now = self.current()?;
                if Some(now) != self.sent {
                    break;
                }
                tokio::select! {
                    changed = self.changes.changed() => changed.ok()?,
                    _ = self.stopping.changed() => return None,
                }
            }
        }
        let (kind, json, now) = self.hub.read(&self.id, |hob| {
            let now = Sent {
                cook: hob.cook,
                points: hob.dropped + hob.series.len(),
                sections: hob.sections,
            };
            let (kind, from) = match self.sent {
                Some(s) if s.cook == hob.cook && s.points >= hob.dropped => ("update", s.points - hob.dropped),
                _ => ("snapshot", 0),
            };
            let fresh_section = self
                .sent
                .is_none_or(|s| s.sections != hob.sections || kind == "snapshot");
            let section = if fresh_section { hob.section.as_deref() } else { None };
            (
                kind,
                event_json(&self.id, &hob.series[from..], &hob.latest, section),
                now,
            )
        })?;
        self.sent = Some(now);
        if let Some(left) = &mut self.left {
            *left -= 1;
        }
        Some(Event::default().event(kind).data(json))
    }

    fn current(&self) -> Option<Sent> {
        self.hub.read(&self.id, |hob| Sent {
            cook: hob.cook,
            points: hob.dropped + hob.series.len(),
            sections: hob.sections,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hob_ids_and_update_counts_are_checked_with_a_reason() {
        assert!(check_hob_id("kitchen-7").is_ok());
        for bad in ["", "a*", "a/b", "$x", "a?b", "a#"] {
            let e = check_hob_id(bad).unwrap_err();
            assert!(e.contains("not a hob id"), "{bad}: {e}");
        }
        let q = |v: &str| HashMap::from([("updates".to_string(), v.to_string())]);
        assert_eq!(updates_asked(&HashMap::new()), Ok(None));
        assert_eq!(updates_asked(&q("12")), Ok(Some(12)));
        for bad in ["0", "-3", "x", "1.5", "99999999999"] {
            let e = updates_asked(&q(bad)).unwrap_err();
            assert!(e.contains("whole number") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn an_event_carries_the_hob_the_points_the_outputs_and_the_raw_section() {
        let points = [Point {
            time_s: 1.0,
            core_c: 5.5,
            z2mm_c: 30.0,
            top_c: 5.0,
            pan_c: None,
        }];
        let latest: BTreeMap<&str, Arc<str>> = BTreeMap::from([("doneness", r#"{"state": "heating"}"#.into())]);
        let json = event_json("h\"1", &points, &latest, Some(r#"{"width_px":2}"#));
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["hob"], "h\"1");
        assert_eq!(v["points"][0]["core_c"], 5.5);
        assert!(v["points"][0]["pan_c"].is_null());
        assert_eq!(v["latest"]["doneness"]["state"], "heating");
        assert_eq!(v["section"]["width_px"], 2);
        let none: serde_json::Value = serde_json::from_str(&event_json("h", &[], &latest, None)).unwrap();
        assert!(none["section"].is_null());
    }
}
