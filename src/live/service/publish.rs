//! What the service publishes: the predictions, the statuses, the refusals, the state queryable.

use super::*;
use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;
use zenoh::query::Query;
use zenoh::Session;

use crate::live::driver::DriverStep;
use crate::live::payload::{CoreTemperature, Moisture, Shrinkage, WeightLoss};
use crate::live::{to_json, LiveError};
use crate::twin::section::{Section, SectionGrid, DEFAULT_WIDTH_PX};

/// `twin/{id}/section`: drawn and published only while a subscriber matches it (a viewer, a
/// recorder that asked for it), so that a section nobody watches costs nothing.
pub(super) struct SectionFeed {
    publisher: zenoh::pubsub::Publisher<'static>,
    /// Set by Zenoh's matching listener, on its threads.
    watched: Arc<std::sync::atomic::AtomicBool>,
}

impl SectionFeed {
    pub(super) async fn declare(session: &Session, key: String) -> Result<SectionFeed, LiveError> {
        let publisher = session
            .declare_publisher(key.clone())
            .await
            .map_err(|e| LiveError::zenoh(format!("declaring the publisher of {key}"), e))?;
        let watched = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = watched.clone();
        publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), std::sync::atomic::Ordering::Relaxed))
            .background()
            .await
            .map_err(|e| LiveError::zenoh(format!("listening for subscribers of {key}"), e))?;
        Ok(SectionFeed { publisher, watched })
    }

    fn watched(&self) -> bool {
        self.watched.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// A twin's output keys, by topic (after `twin/{id}/`), declared at their first put.
pub(super) type DeclaredKeys = crate::live::session::DeclaredKeys<&'static str>;

/// Removes the twins `keep` rejects, undeclaring their keys.
pub(super) async fn remove_twins(
    session: &Session,
    twins: &mut BTreeMap<String, HobTwin>,
    keep: impl Fn(&HobTwin) -> bool,
) {
    let gone: Vec<String> = twins
        .iter()
        .filter(|(_, h)| !keep(h))
        .map(|(id, _)| id.clone())
        .collect();
    for id in gone {
        if let Some(hob) = twins.remove(&id) {
            hob.keys.undeclare(session).await;
        }
    }
}

/// Publishes the status of each refused hob when it is refused, then every
/// [`REFUSED_STATUS_EVERY_S`] while it still publishes.
pub(super) async fn publish_refused(
    config: &ServeConfig,
    session: &Session,
    admission: &mut Admission,
    now_s: f64,
    overruns: u64,
) {
    let service = session.zid().to_string();
    for (id, refused) in admission.refused.iter_mut() {
        let due = refused
            .announced
            .is_none_or(|at| at.elapsed().as_secs_f64() >= REFUSED_STATUS_EVERY_S && at < refused.last_input);
        if !due {
            continue;
        }
        refused.announced = Some(Instant::now());
        let status = Status {
            service_time_s: now_s,
            health: "refused".into(),
            time_s: None,
            stale_inputs: Vec::new(),
            rejected_inputs: refused.dropped_inputs,
            last_rejection: Some(refused.reason.clone()),
            overruns,
            retried_steps: 0,
            failed_steps: 0,
            mechanics_held: 0,
            queued_inputs: 0,
            real_time_factor: f64::NAN,
            scene: config.default_scene.clone(),
            estimation: None,
            service: service.clone(),
        };
        put_json(session, config.key(&format!("twin/{id}/status")), &status).await;
    }
}

/// Publishes `value` as JSON on `key`.
pub async fn try_put_json(session: &Session, key: String, value: &impl Serialize) -> Result<(), LiveError> {
    let bytes = to_json(&key, value)?;
    session
        .put(key.clone(), bytes)
        .await
        .map_err(|e| LiveError::zenoh(format!("publishing {key}"), e))
}

/// [`try_put_json`] for the service loop: a failed publication is logged, the loop goes on.
pub(super) async fn put_json(session: &Session, key: String, value: &impl Serialize) {
    if let Err(e) = try_put_json(session, key, value).await {
        tracing::warn!("{e}");
    }
}

/// Publishes the predictions of each twin's newest step since the last call, and the section of
/// each watched one; returns how many sections it drew and the wall time they took (s).
pub(super) async fn publish_predictions(
    config: &ServeConfig,
    session: &Session,
    twins: &mut BTreeMap<String, HobTwin>,
) -> (u64, f64) {
    let mut sections = 0;
    let mut section_wall_s = 0.0;
    for (id, hob) in twins.iter_mut() {
        // Predictions only for a new step of a placed product (a power-driven pan preheating
        // cooks nothing yet).
        let Some(step) = hob.fresh.take() else { continue };
        if !step.outputs.placed {
            continue;
        }
        for (topic, bytes) in prediction_payloads(&step) {
            match hob
                .keys
                .get(session, topic, || config.key(&format!("twin/{id}/{topic}")))
                .await
            {
                Ok(key) => {
                    if let Err(e) = session.put(&key, bytes).await {
                        tracing::warn!("publishing {key}: {e}");
                    }
                }
                Err(e) => tracing::warn!(hob = id, "{e}"),
            }
        }
        if let (Some(feed), Some(twin)) = (&hob.section, hob.driver.twin()) {
            if feed.watched() {
                let began = Instant::now();
                let section = Section::of(twin, &SectionGrid::for_mesh(&twin.model().mesh, DEFAULT_WIDTH_PX));
                let bytes = serde_json::to_vec(&section).unwrap_or_default();
                sections += 1;
                if let Err(e) = feed.publisher.put(bytes).await {
                    tracing::warn!(hob = id, "publishing the section: {e}");
                }
                section_wall_s += began.elapsed().as_secs_f64();
            }
        }
    }
    (sections, section_wall_s)
}

/// Publishes every twin's status.
pub(super) async fn publish_statuses(
    config: &ServeConfig,
    session: &Session,
    twins: &mut BTreeMap<String, HobTwin>,
    now_s: f64,
    overruns: u64,
    factor: f64,
) {
    let service = session.zid().to_string();
    for (id, hob) in twins.iter_mut() {
        let status = status_of(hob, &service, now_s, config.stale_after_s, overruns, factor);
        let published = async {
            let key = hob
                .keys
                .get(session, "status", || config.key(&format!("twin/{id}/status")))
                .await?;
            let bytes = to_json(key.as_str(), &status)?;
            session
                .put(&key, bytes)
                .await
                .map_err(|e| LiveError::zenoh(format!("publishing {key}"), e))
        };
        if let Err(e) = published.await {
            tracing::warn!(hob = id, "{e}");
        }
    }
}

/// The prediction topics (after `twin/{id}/`) and JSON payloads of one step: the live service and
/// the offline replay publish the same bytes.
pub fn prediction_payloads(step: &DriverStep) -> Vec<(&'static str, Vec<u8>)> {
    // Plain structs of numbers: serialisation cannot fail.
    pub(super) fn json(value: &impl Serialize) -> Vec<u8> {
        serde_json::to_vec(value).unwrap_or_default()
    }
    let o = &step.outputs;
    let mut out = vec![(
        "core_temperature",
        json(&CoreTemperature {
            time_s: o.time_s,
            source_time_s: step.source_time_s,
            core_c: o.core_c,
            z2mm_c: o.z2mm_c,
            top_c: o.top_c,
        }),
    )];
    if let Some(report) = &step.doneness {
        let mut doneness = crate::live::payload::Doneness::new(report, step.source_time_s);
        doneness.estimate = step.estimate.clone();
        out.push(("doneness", json(&doneness)));
    }
    if let (Some(weight_loss_pct), Some(evap_loss_pct), Some(drip_loss_pct)) =
        (o.weight_loss_pct, o.evap_loss_pct, o.drip_loss_pct)
    {
        out.push((
            "weight_loss",
            json(&WeightLoss {
                time_s: o.time_s,
                weight_loss_pct,
                evap_loss_pct,
                drip_loss_pct,
            }),
        ));
    }
    if let (Some(lower_pct), Some(center_pct), Some(upper_pct)) =
        (o.moisture_lower_pct, o.moisture_center_pct, o.moisture_upper_pct)
    {
        out.push((
            "moisture",
            json(&Moisture {
                time_s: o.time_s,
                lower_pct,
                center_pct,
                upper_pct,
            }),
        ));
    }
    if let (Some(shrinkage_pct), Some(top_radius_m), Some(mean_thickness_m)) =
        (o.shrinkage_pct, o.top_radius_m, o.mean_thickness_m)
    {
        out.push((
            "shrinkage",
            json(&Shrinkage {
                time_s: o.time_s,
                shrinkage_pct,
                top_radius_m,
                mean_thickness_m,
            }),
        ));
    }
    out
}

pub(super) async fn answer_query(
    config: &ServeConfig,
    service: String,
    twins: &BTreeMap<String, HobTwin>,
    query: Query,
    now_s: f64,
    overruns: u64,
) {
    let key = query.key_expr().as_str().to_string();
    let asked = key
        .strip_prefix(&config.prefix)
        .and_then(|k| k.strip_prefix("twin/"))
        .and_then(|k| k.strip_suffix("/state"))
        .unwrap_or("")
        .to_string();
    for (id, hob) in twins {
        let reply_key = config.key(&format!("twin/{id}/state"));
        let matches = zenoh::key_expr::KeyExpr::try_from(reply_key.as_str())
            .map(|k| query.key_expr().intersects(&k))
            .unwrap_or(false);
        if !matches && asked != *id {
            continue;
        }
        let status = status_of(hob, &service, now_s, config.stale_after_s, overruns, f64::NAN);
        let twin = hob.driver.twin();
        let snapshot = StateSnapshot {
            hob: id,
            scene: &hob.driver.scene,
            status: &status,
            outputs: twin.map(|t| t.outputs()),
            estimate: hob.driver.estimate(),
            fields: twin.map_or(Vec::new(), |t| t.snapshot()),
        };
        match serde_json::to_vec(&snapshot) {
            Ok(bytes) => {
                if let Err(e) = query.reply(reply_key, bytes).await {
                    tracing::warn!(hob = id, "state reply failed: {e}");
                }
            }
            Err(e) => tracing::error!(hob = id, "state snapshot: {e}"),
        }
    }
}
