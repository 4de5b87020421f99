//! How a live-benchmark run's messages travel between the hobs and the twin service: within one
//! session of the process, through a router over plain TCP, or through the secured router of
//! `twin-config/zenoh/` (mutual TLS, user/password, access control) — the last two side by side
//! measure what the recipe of docs/security.md costs the live path (issue #25).
//!
//! ```text
//!   in-process:  feeder ──────── one peer session ──────── service
//!   router:      feeder ─ client ─ tcp ─ router ─ tcp ─ client ─ service
//!   secured:     feeder ─ client ─ quic ─ router ─ quic ─ client ─ service (mTLS + usrpwd + ACL)
//! ```
//!
//! A routed run has its own router on a free loopback port: a `hobtwin router` process of its own
//! as deployed (its CPU reported apart), or a session of this process, whose CPU figure then holds
//! the router's work and the encryption at both ends of both links. The secured links are
//! the recipe's endpoints (QUIC as shipped; `tls/` works the same way), its port replaced.

use std::path::{Path, PathBuf};

use crate::live::session::{close, SessionOptions};
use crate::live::LiveError;

/// The path of a run's messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Route {
    /// One peer session carries the feeder's samples and the service's outputs.
    InProcess,
    /// Feeder and service are clients of a router over plain TCP on loopback.
    Router,
    /// Feeder and service are clients of the secured router of the recipe in `recipe` (its
    /// `router.json5`, `service.json5` and `hob1.json5`), with throwaway certificates its
    /// `make-test-certs.sh` makes for the run; the feeder is a fleet gateway, allowed to publish
    /// every hob's inputs (`hob/**`) and read every twin (`twin/**`).
    Secured { recipe: PathBuf },
}

impl Route {
    /// `in-process`, `router` or `secured` (the recipe in `recipe`).
    pub fn parse(name: &str, recipe: &Path) -> Result<Route, LiveError> {
        match name {
            "in-process" => Ok(Route::InProcess),
            "router" => Ok(Route::Router),
            "secured" => Ok(Route::Secured {
                recipe: recipe.to_path_buf(),
            }),
            other => Err(LiveError::Invalid(format!(
                "--route must be in-process, router or secured (got '{other}')"
            ))),
        }
    }

    /// The name the table shows.
    pub fn name(&self) -> &'static str {
        match self {
            Route::InProcess => "in-process",
            Route::Router => "router (tcp)",
            Route::Secured { .. } => "secured router (mtls+usrpwd+acl)",
        }
    }

    /// The sessions of one run; a routed run's router runs as `router_process router` (a process
    /// of its own, as deployed) when given, else in this process.
    pub async fn open(&self, router_process: Option<&Path>) -> Result<Sessions, LiveError> {
        match self {
            Route::InProcess => {
                let session = SessionOptions::default().open().await?;
                Ok(Sessions {
                    router: Router::None,
                    service: session.clone(),
                    feeder: session,
                    pki: None,
                })
            }
            Route::Router => {
                let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
                let router = Router::start(router_process, "the bench's router", &router_config(&endpoint)?).await?;
                let client = SessionOptions {
                    connect: vec![endpoint.clone()],
                    ..Default::default()
                }
                .config()?;
                Ok(Sessions {
                    service: retrying(|| open("the twin service", &client)).await?,
                    feeder: retrying(|| open("the bench's feeder", &client)).await?,
                    router,
                    pki: None,
                })
            }
            Route::Secured { recipe } => {
                let pki = Pki::make(recipe)?;
                let port = free_port()?;
                let text = |name: &str| pki.recipe_text(recipe, name, port);
                let mut router = config(&text("router")?, "router.json5")?;
                admit_the_feeder(&mut router)?;
                let router = Router::start(router_process, "the bench's secured router", &router).await?;
                let service_config = config(&text("service")?, "service.json5")?;
                let service = retrying(|| open("the twin service", &service_config)).await?;
                let feeder_config = config(&text("hob1")?.replace("hob1", FEEDER), "hob1.json5")?;
                let feeder = retrying(|| open("the bench's feeder", &feeder_config)).await?;
                Ok(Sessions {
                    router,
                    service,
                    feeder,
                    pki: Some(pki),
                })
            }
        }
    }

    /// The prefix of the run's keys: a routed run has a router of its own, and the secured one's
    /// rules are for `hob/**` and `twin/**` as deployed; the in-process runs share the loopback
    /// and keep apart by run.
    pub fn prefix(&self, run: usize) -> String {
        match self {
            Route::InProcess => format!("bench{run}/"),
            Route::Router | Route::Secured { .. } => String::new(),
        }
    }
}

/// The bench's feeder in the secured fleet: a certificate `hob-bench-fleet` and a user
/// `bench-fleet` (the recipe's script makes both, as for a hob of that id).
const FEEDER: &str = "bench-fleet";

/// A run's sessions; closed by [`Sessions::close`].
pub struct Sessions {
    router: Router,
    /// The twin service's (and the web view's).
    pub service: zenoh::Session,
    /// The hobs' samples are put on this one and the predictions read from it.
    pub feeder: zenoh::Session,
    pki: Option<Pki>,
}

impl Sessions {
    /// CPU time (s) of the router's own process so far, if it has one.
    pub fn router_cpu_s(&self) -> Option<f64> {
        match &self.router {
            Router::Process { child, .. } => process_cpu_s(child.id()),
            _ => None,
        }
    }

    /// Closes the feeder, the service and the router, and removes the run's certificates.
    pub async fn close(self) -> Result<(), LiveError> {
        close(&self.feeder).await?;
        close(&self.service).await?;
        if let Router::InProcess(router) = &self.router {
            close(router).await?;
        }
        drop(self.router);
        drop(self.pki);
        Ok(())
    }
}

/// A routed run's router: none, a session of this process, or a `hobtwin router` of its own
/// (stopped and its configuration file removed when dropped).
enum Router {
    None,
    InProcess(zenoh::Session),
    Process {
        child: std::process::Child,
        config_file: PathBuf,
    },
}

impl Router {
    async fn start(binary: Option<&Path>, what: &str, config: &zenoh::Config) -> Result<Router, LiveError> {
        let Some(binary) = binary else {
            return Ok(Router::InProcess(open(what, config).await?));
        };
        let config_file = run_dir("router").with_extension("json5");
        std::fs::write(&config_file, config.to_string()).map_err(|cause| LiveError::Io {
            what: format!("writing {what}'s configuration to {}", config_file.display()),
            cause,
        })?;
        let child = std::process::Command::new(binary)
            .arg("router")
            .arg("--zenoh-config")
            .arg(&config_file)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .map_err(|cause| LiveError::Io {
                what: format!("starting {what} ({} router)", binary.display()),
                cause,
            })?;
        Ok(Router::Process { child, config_file })
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        if let Router::Process { child, config_file } = self {
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(config_file);
        }
    }
}

/// Opens a client session, retrying for a few seconds while a router of its own process starts.
async fn retrying<F, Fut>(mut open: F) -> Result<zenoh::Session, LiveError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<zenoh::Session, LiveError>>,
{
    let mut tries = 0;
    loop {
        match open().await {
            Ok(session) => return Ok(session),
            Err(e) if tries >= 20 => return Err(e),
            Err(_) => {
                tries += 1;
                tokio::time::sleep(std::time::Duration::from_millis(250)).await;
            }
        }
    }
}

/// CPU time (s, user and system) of process `pid` so far, from /proc (Linux).
fn process_cpu_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The fields after the command's closing parenthesis start at field 3; utime is 14, stime 15.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // SAFETY: sysconf reads a constant of the system.
    let per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (per_s > 0.0).then(|| ticks / per_s)
}

/// A fresh path in the temporary directory for this run's `what`.
fn run_dir(what: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "hobtwin-bench-{what}-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ))
}

/// A router on `endpoint`, nothing else (no scouting).
fn router_config(endpoint: &str) -> Result<zenoh::Config, LiveError> {
    config(
        &format!(
            r#"{{ mode: "router", listen: {{ endpoints: ["{endpoint}"] }},
                 scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"#
        ),
        "the bench's router configuration",
    )
}

fn config(text: &str, what: &str) -> Result<zenoh::Config, LiveError> {
    zenoh::Config::from_json5(text).map_err(|e| LiveError::zenoh(format!("reading {what}"), e))
}

async fn open(what: &str, config: &zenoh::Config) -> Result<zenoh::Session, LiveError> {
    zenoh::open(config.clone())
        .await
        .map_err(|e| LiveError::zenoh(format!("opening {what}'s zenoh session"), e))
}

/// Adds the feeder's subject, rules and policy to the secured router's access control: it may
/// put under `hob/**`, subscribe to `twin/**` and be sent what is put there — a fleet gateway's
/// rights, one subject for all the bench's hobs (the recipe has one per hob).
fn admit_the_feeder(router: &mut zenoh::Config) -> Result<(), LiveError> {
    let mut append = |key: &str, items: serde_json::Value| -> Result<(), LiveError> {
        let current = router
            .get_json(key)
            .map_err(|e| LiveError::zenoh(format!("reading the recipe router's {key}"), e))?;
        let mut list: Vec<serde_json::Value> = serde_json::from_str(&current)
            .map_err(|e| LiveError::Invalid(format!("the recipe router's {key} is not a list: {e}")))?;
        list.extend(items.as_array().cloned().unwrap_or_default());
        router
            .insert_json5(key, &serde_json::Value::Array(list).to_string())
            .map_err(|e| LiveError::zenoh(format!("adding the bench's feeder to {key}"), e))
    };
    append(
        "access_control/rules",
        serde_json::json!([
            { "id": "bench-publishes", "messages": ["put"], "flows": ["ingress"],
              "permission": "allow", "key_exprs": ["hob/**"] },
            { "id": "bench-subscribes", "messages": ["declare_subscriber"], "flows": ["ingress"],
              "permission": "allow", "key_exprs": ["twin/**"] },
            { "id": "bench-receives", "messages": ["put"], "flows": ["egress"],
              "permission": "allow", "key_exprs": ["twin/**"] },
        ]),
    )?;
    append(
        "access_control/subjects",
        serde_json::json!([{ "id": FEEDER, "cert_common_names": [format!("hob-{FEEDER}")], "usernames": [FEEDER] }]),
    )?;
    append(
        "access_control/policies",
        serde_json::json!([{ "id": FEEDER, "rules": ["bench-publishes", "bench-subscribes", "bench-receives"],
                             "subjects": [FEEDER] }]),
    )
}

/// A loopback TCP port free right now.
fn free_port() -> Result<u16, LiveError> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|cause| LiveError::Io {
            what: "finding a free loopback port for the bench's router".into(),
            cause,
        })
}

/// A run's throwaway certificates, made by the recipe's script in a directory of their own,
/// removed when dropped.
struct Pki {
    dir: PathBuf,
}

impl Pki {
    fn make(recipe: &Path) -> Result<Pki, LiveError> {
        let script = recipe.join("make-test-certs.sh");
        let dir = run_dir("pki");
        let output = std::process::Command::new("bash")
            .arg(&script)
            .arg(&dir)
            .arg(FEEDER)
            .output()
            .map_err(|cause| LiveError::Io {
                what: format!("running bash {} (bash and openssl are needed)", script.display()),
                cause,
            })?;
        if !output.status.success() {
            return Err(LiveError::Invalid(format!(
                "{} failed ({}): {}",
                script.display(),
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            )));
        }
        Ok(Pki { dir })
    }

    /// The recipe's `name.json5` pointed at these certificates and at `port`.
    fn recipe_text(&self, recipe: &Path, name: &str, port: u16) -> Result<String, LiveError> {
        let path = recipe.join(format!("{name}.json5"));
        let text = std::fs::read_to_string(&path).map_err(|cause| LiveError::Io {
            what: format!("reading {}", path.display()),
            cause,
        })?;
        Ok(text
            .replace("twin-config/zenoh/pki/", &format!("{}/", self.dir.display()))
            .replace("/127.0.0.1:7447", &format!("/127.0.0.1:{port}")))
    }
}

impl Drop for Pki {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_route_is_refused_with_its_name() {
        let err = Route::parse("tls", Path::new("twin-config/zenoh")).unwrap_err();
        assert!(err.to_string().contains("'tls'"), "{err}");
        assert_eq!(Route::parse("router", Path::new(".")).unwrap(), Route::Router);
    }

    #[test]
    fn the_feeder_is_admitted_beside_the_recipes_subjects() {
        let text = std::fs::read_to_string("twin-config/zenoh/router.json5").expect("the recipe's router");
        let mut router = config(&text, "router.json5").expect("the recipe parses");
        let before: Vec<serde_json::Value> =
            serde_json::from_str(&router.get_json("access_control/subjects").unwrap()).unwrap();
        admit_the_feeder(&mut router).expect("the feeder is admitted");
        let subjects: Vec<serde_json::Value> =
            serde_json::from_str(&router.get_json("access_control/subjects").unwrap()).unwrap();
        assert_eq!(subjects.len(), before.len() + 1);
        assert!(subjects.iter().any(|s| s["id"] == FEEDER), "{subjects:?}");
        let policies = router.get_json("access_control/policies").unwrap();
        assert!(
            policies.contains("bench-publishes") && policies.contains("hob1-publishes"),
            "{policies}"
        );
    }
}
