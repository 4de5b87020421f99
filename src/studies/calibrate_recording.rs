//! `calibrate --recording`: the product of a scene fitted to one recorded cook that carries a food
//! probe (issue #24), with the parameters' posterior uncertainty.
//!
//! The recorded hob inputs go through the twin's driver exactly as `simulate --replay --estimate`
//! (the estimator of [`crate::estimation`], estimation turned on in the scene the cook names); the
//! fit is the cook's last estimate (through its turns, before the removal). A probe is required:
//! from the pan and the power alone the burger's height is not observable within a cook
//! (docs/model.md, "the product in the pan"), so a hob-only fit would return the prior for it.

use crate::live::driver::{replay_hob, DriverContext, InputTopic};
use crate::live::payload::{EstimatedProduct, TruthProduct};
use crate::scene::Scene;
use crate::sessions::recording::Recording;
use std::collections::BTreeMap;

/// Why a recorded cook could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum RecordingFitError {
    #[error(
        "hob '{hob}' has no probe/temperature readings in the recording: without a probe the product's height cannot \
         be fitted (docs/model.md); `simulate --replay --estimate` gives the hob-only estimate"
    )]
    NoProbe { hob: String },
    #[error("hob '{hob}': no estimate came out of the cook ({why})")]
    NoEstimate { hob: String, why: String },
}

/// The fit of one recorded cook.
#[derive(Debug, Clone)]
pub struct RecordingFit {
    pub hob: String,
    /// The scene the cook named (the prior and the nominal product).
    pub scene: String,
    pub probe_readings: u64,
    /// The last estimate of the cook: the parameters with their σ, the core with its interval.
    pub estimate: EstimatedProduct,
    /// What the recording says it cooked (`truth/{id}/product`, an emulated session's), if anything.
    pub truth: Option<TruthProduct>,
    /// Inputs the driver refused, and where the estimation stood at the end.
    pub rejected: u64,
    pub estimation: Option<String>,
}

/// Fits the product of hob `hob`'s cook in `recording` (keys under `prefix`), the scenes by name as
/// `serve --scene-dir` loads them, `default_scene` for a `placed` event naming none.
pub fn fit_recording(
    recording: &Recording,
    hob: &str,
    prefix: &str,
    mut scenes: BTreeMap<String, Scene>,
    default_scene: &str,
) -> Result<RecordingFit, RecordingFitError> {
    let messages = recording.by_log_time();
    let is_hob = |topic: &str, wanted: InputTopic| InputTopic::parse_key(prefix, topic) == Some((hob, wanted));
    let probe_readings = messages.iter().filter(|m| is_hob(&m.topic, InputTopic::Probe)).count() as u64;
    if probe_readings == 0 {
        return Err(RecordingFitError::NoProbe { hob: hob.into() });
    }
    let truth_key = format!("{prefix}truth/{hob}/product");
    let truth = messages
        .iter()
        .find(|m| *m.topic == *truth_key)
        .and_then(|m| serde_json::from_slice::<TruthProduct>(&m.data).ok());
    for scene in scenes.values_mut() {
        if let Some(e) = scene.estimation.as_mut() {
            e.enabled = true;
        }
    }
    // The estimate is what is fitted: no doneness forecasts.
    let context = DriverContext::offline(scenes, default_scene);
    let (mut last, mut scene, mut estimation) = (None, None, None);
    let (tally, _) = replay_hob(
        messages.iter().map(|m| (&*m.topic, m.log_time_ns, m.data.as_slice())),
        hob,
        prefix,
        &context,
        |_, steps, driver| {
            for step in steps {
                if let Some(e) = step.estimate {
                    last = Some(e);
                    scene = Some(driver.scene.clone());
                }
            }
            if let Some(status) = driver.estimation_status() {
                estimation = Some(status);
            }
        },
        |_| {},
    );
    let (Some(estimate), Some(scene)) = (last, scene) else {
        return Err(RecordingFitError::NoEstimate {
            hob: hob.into(),
            why: estimation.unwrap_or_else(|| {
                "no product was placed, or its scene has no [estimation] section with a prior".into()
            }),
        });
    };
    Ok(RecordingFit {
        hob: hob.into(),
        scene,
        probe_readings,
        estimate,
        truth,
        rejected: tally.rejected,
        estimation,
    })
}

impl RecordingFit {
    /// A Markdown report: each parameter with its σ (and the recorded truth, where there is one).
    pub fn report(&self, recording: &str) -> String {
        let e = &self.estimate;
        let mut out = format!(
            "#### The product of hob {} fitted to {recording} (scene {})\n\n{} probe readings, {} fits up to {:.0} s \
             after placement; {} inputs refused; core {:.2} °C (90 %: {:.2}–{:.2}) at the end of the fit\n\n",
            self.hob,
            self.scene,
            self.probe_readings,
            e.fits,
            e.time_s,
            self.rejected,
            e.core_c,
            e.core_low_c,
            e.core_high_c
        );
        let truth = self.truth.as_ref().map(|t| {
            [
                t.initial_temperature_c,
                t.height_m,
                t.contact_factor,
                t.water_volume_fraction,
                t.pan_loss_factor,
            ]
        });
        out += if truth.is_some() {
            "| parameter | fitted | σ | recorded truth | off by σ |\n|---|---|---|---|---|\n"
        } else {
            "| parameter | fitted | σ |\n|---|---|---|\n"
        };
        for (k, p) in e.parameters.iter().enumerate() {
            out += &format!("| {} | {:.5} | {:.2e} |", p.name, p.mean, p.std);
            if let Some(t) = truth {
                let off = if p.std > 0.0 {
                    format!("{:.1}", (p.mean - t[k]) / p.std)
                } else {
                    "–".into()
                };
                out += &format!(" {:.5} | {off} |", t[k]);
            }
            out += "\n";
        }
        if let Some(status) = &self.estimation {
            out += &format!("\nestimation: {status}\n");
        }
        out
    }
}
