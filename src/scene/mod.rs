//! Scenes: TOML descriptions of a cook (product, pan, hob, boundaries, resolution).
//!
//! Parsed with `deny_unknown_fields` and validated once on load; every problem is reported with
//! the file, the key and the reason. Temperatures are °C in the file and kelvin inside.

//!
//! The sections live in [`sections`]; [`validate`] checks a scene's values; the `[doneness]` and
//! `[budget]` sections, read by the doneness tracker and the tier choice, are [`DonenessConfig`]
//! and [`ErrorBudget`].

mod budget;
mod doneness;
mod prior;
mod sections;
mod validate;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::physics::material::ZERO_CELSIUS_K;

pub use budget::{ErrorBudget, OUTPUTS};
pub use doneness::{DonenessConfig, ForecastEngine, GROUND_BEEF_TARGET_C};
pub use prior::{enable_estimation, EstimationConfig, ObservationError, ProductDraw, ProductPrior};
pub use sections::*;
pub use validate::MAX_ELEMENTS_PER_DIRECTION;

/// A complete scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name used in reports.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Cooking time after the product is placed (s); the paper cooks 660 s (Sect. 3.5).
    pub duration_s: f64,
    /// Simulated time between output rows (s).
    #[serde(default = "default_output_interval_s")]
    pub output_interval_s: f64,
    pub product: ProductConfig,
    pub pan: PanConfig,
    /// The induction hob and its frying-sensor control (Eq. 29); required with a simulated pan.
    #[serde(default)]
    pub hob: Option<HobConfig>,
    pub contact: ContactConfig,
    /// The evaporation heat sink at the contact (Eqs. 25–26); absent means none.
    #[serde(default)]
    pub evaporation: Option<EvaporationConfig>,
    pub air: AirConfig,
    /// Water transport, dripping and boiling (Eqs. 13–15, 28, 30–31); absent means heat only,
    /// with the water content held at its initial value.
    #[serde(default)]
    pub moisture: Option<MoistureConfig>,
    /// Shrinkage of the solid (Eqs. 2–12, 33); absent means a rigid product (the gel, whose
    /// shrinkage the paper does not model, Sect. 5.2.3).
    #[serde(default)]
    pub mechanics: Option<MechanicsConfig>,
    #[serde(default)]
    pub mesh: MeshConfig,
    #[serde(default)]
    pub time: TimeConfig,
    /// Where the product's thermocouples sit.
    #[serde(default)]
    pub probes: ProbeConfig,
    /// Doneness: target, pathogen, lethality target, forecast and rest (issue #7).
    #[serde(default)]
    pub doneness: DonenessConfig,
    /// The outputs the scene needs and the error it accepts in each: the cheapest measured way of
    /// running it that meets them is chosen (`twin::tier::choose`).
    #[serde(default)]
    pub budget: Option<ErrorBudget>,
    /// The product actually in the pan estimated from the hob's signals, and its prior (issue #24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation: Option<EstimationConfig>,
}

/// One problem found in a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted key path, e.g. `product.radius_m`.
    pub key: String,
    pub reason: String,
}

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file '{path}': {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("scene file '{path}' is not a valid scene: {message}")]
    Parse { path: PathBuf, message: String },
    /// `origin` says where the scene came from: "scene file 'x.toml'", "scene 'x' with the
    /// overrides".
    #[error("{origin} is invalid:{}", problems.iter().map(|p| format!("\n  {p}")).collect::<String>())]
    Invalid { origin: String, problems: Vec<Problem> },
    #[error("cannot read scene directory '{path}': {source}")]
    ReadDir { path: PathBuf, source: std::io::Error },
    #[error("no scenes (*.toml) in {path}")]
    Empty { path: PathBuf },
}

/// Numerical settings that override a scene's (the `simulate` options).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NumericsOverride {
    pub integrator: Option<Integrator>,
    pub linear_solver: Option<crate::numerics::solver::LinearSolverKind>,
    /// Elements per direction × this factor, time steps ÷ it.
    pub refine: Option<f64>,
    pub coupling: Option<Coupling>,
}

/// The key of a scene file that names its base scene ([`Scene::load`]).
const EXTENDS: &str = "extends";

/// How many scene files may extend one another in a chain.
const MAX_EXTENDS_DEPTH: usize = 8;

fn parse_document(text: &str, path: &Path) -> Result<toml::Table, SceneError> {
    text.parse::<toml::Table>().map_err(|e| SceneError::Parse {
        path: path.into(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Puts `over` into `base`: tables merge key by key, every other value replaces the base's.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.key, self.reason)
    }
}

impl Scene {
    /// The contact law of this scene's product ([`ContactConfig::law`]) at its initial density
    /// `density_kg_m3`.
    pub fn contact_law(&self, density_kg_m3: f64) -> crate::physics::laws::contact::ContactConductance {
        let p = &self.product;
        self.contact.law(
            p.radius_m,
            p.height_m,
            density_kg_m3,
            // Without water the cushion is never asked for; 100 °C is T_b at Table 1's 101 kPa.
            self.moisture.as_ref().map_or(100.0, |m| m.boiling_point_c),
            self.evaporation
                .as_ref()
                .map_or(sections::DEFAULT_LATENT_HEAT_J_KG, |e| e.latent_heat_j_kg),
        )
    }

    /// Reads, parses and validates a scene file. A file may start from another scene:
    /// `extends = "base.toml"` (relative to the file) takes every value of the base and replaces
    /// those the file gives, table by table, so that a model variant states only what it changes.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.into(),
            source,
        })?;
        if !parse_document(&text, path)?.contains_key(EXTENDS) {
            return Scene::from_text(&text, path);
        }
        let doc = Scene::document(path, 0)?;
        let scene: Scene = toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| SceneError::Parse {
                path: path.into(),
                message: format!("with its base scene: {}", e.to_string().trim_end()),
            })?;
        scene.check(&format!("scene file '{}'", path.display()))?;
        Ok(scene)
    }

    /// Parses and validates scene text; `path` only names the source in errors. Text cannot
    /// `extends` a base (only a file read by [`Scene::load`] can).
    pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
        if parse_document(text, path)?.contains_key(EXTENDS) {
            return Err(SceneError::Parse {
                path: path.into(),
                message: "'extends' names a base scene file; only a scene read from a file can extend another".into(),
            });
        }
        Scene::from_text(text, path)
    }

    /// Parses and validates scene text that extends no base.
    fn from_text(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: path.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scene.check(&format!("scene file '{}'", path.display()))?;
        Ok(scene)
    }

    /// The TOML document of the scene file at `path` with its bases merged in; `depth` counts the
    /// files that extend this one.
    fn document(path: &Path, depth: usize) -> Result<toml::Table, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.into(),
            source,
        })?;
        let mut doc = parse_document(&text, path)?;
        let Some(base) = doc.remove(EXTENDS) else {
            return Ok(doc);
        };
        let invalid = |message: String| SceneError::Parse {
            path: path.into(),
            message,
        };
        let base = base
            .as_str()
            .ok_or_else(|| invalid(format!("'{EXTENDS}' must be a file name (got {base})")))?;
        if depth >= MAX_EXTENDS_DEPTH {
            return Err(invalid(format!(
                "more than {MAX_EXTENDS_DEPTH} scene files extend each other (a loop?) at '{base}'"
            )));
        }
        let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
        let mut merged = Scene::document(&base_path, depth + 1)?;
        merge_tables(&mut merged, doc);
        Ok(merged)
    }

    /// The same scene with `factor` times the elements in every direction and steps `factor`
    /// times shorter (for refinement studies).
    pub fn refined(&self, factor: f64) -> Scene {
        self.refined_in(Refinement::Both, factor)
    }

    /// The same scene refined by `factor` in space, time or both.
    pub fn refined_in(&self, what: Refinement, factor: f64) -> Scene {
        let mut s = self.clone();
        if what != Refinement::Time {
            let scale = |n: usize| ((n as f64 * factor).round() as usize).max(1);
            s.mesh.product_radial = scale(s.mesh.product_radial);
            s.mesh.product_axial = scale(s.mesh.product_axial);
            s.mesh.pan_outer_radial = scale(s.mesh.pan_outer_radial);
            s.mesh.pan_axial = scale(s.mesh.pan_axial);
        }
        if what != Refinement::Mesh {
            s.time.max_step_s /= factor;
            s.time.first_step_s /= factor;
        }
        s
    }

    /// The scene with `numerics` overriding its own, checked again.
    pub fn with_numerics(&self, numerics: &NumericsOverride) -> Result<Scene, SceneError> {
        let mut scene = match numerics.refine {
            Some(f) if f.is_finite() && f > 0.0 => self.refined(f),
            Some(f) => {
                return Err(SceneError::Invalid {
                    origin: format!("scene '{}' refined", self.name),
                    problems: vec![Problem {
                        key: "refine".into(),
                        reason: format!("must be a positive factor (got {f})"),
                    }],
                })
            }
            None => self.clone(),
        };
        if let Some(i) = numerics.integrator {
            scene.time.integrator = i;
        }
        if let Some(k) = numerics.linear_solver {
            scene.time.linear_solver = k;
        }
        if let Some(c) = numerics.coupling {
            scene.time.coupling = c;
        }
        scene.check(&format!("scene '{}' with the overrides", self.name))?;
        Ok(scene)
    }

    /// The scene's problems as an error naming `origin` (where the scene came from).
    pub fn check(&self, origin: &str) -> Result<(), SceneError> {
        let problems = self.validate();
        if problems.is_empty() {
            Ok(())
        } else {
            Err(SceneError::Invalid {
                origin: origin.into(),
                problems,
            })
        }
    }

    /// Every scene (`*.toml`) of a directory, by name.
    pub fn load_dir(dir: &Path) -> Result<std::collections::BTreeMap<String, Scene>, SceneError> {
        let read = |source| SceneError::ReadDir {
            path: dir.into(),
            source,
        };
        let mut scenes = std::collections::BTreeMap::new();
        for entry in std::fs::read_dir(dir).map_err(read)? {
            let path = entry.map_err(read)?.path();
            if path.extension().is_some_and(|e| e == "toml") {
                let scene = Scene::load(&path)?;
                scenes.insert(scene.name.clone(), scene);
            }
        }
        if scenes.is_empty() {
            return Err(SceneError::Empty { path: dir.into() });
        }
        Ok(scenes)
    }

    /// The scene for a measured pan: the pan thermocouple drives the contact (Eq. 24) at `pan_c`
    /// (°C) until the first sample, so no pan and no controller are simulated.
    pub fn with_measured_pan(&self, pan_c: f64) -> Scene {
        let mut s = self.clone();
        s.pan = PanConfig::Prescribed { temperature_c: pan_c };
        s.hob = None;
        s
    }

    /// Height of the core thermocouple above the product's bottom (m).
    pub fn core_probe_height_m(&self) -> f64 {
        self.probes.core_height_m.unwrap_or(self.product.height_m / 2.0)
    }

    /// Product initial temperature (K).
    pub fn product_initial_temperature_k(&self) -> f64 {
        self.product.initial_temperature_c + ZERO_CELSIUS_K
    }
}

/// What a refinement study refines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Refinement {
    /// Elements per direction only.
    Mesh,
    /// Time steps only.
    Time,
    /// Both together.
    #[default]
    Both,
}

fn default_output_interval_s() -> f64 {
    5.0
}
