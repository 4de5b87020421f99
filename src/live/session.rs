//! Zenoh sessions as the commands open them: the embedded default (a peer on loopback, no
//! multicast, nothing to install), a client of a router, or a configuration file passed through.

use std::future::Future;
use std::path::PathBuf;
use std::pin::Pin;

use crate::live::{invalid_unless, LiveError};

/// The future a long-running entry point (service, emulator, recorder, replay, demo) stops on.
/// Boxed, like the entry point's own future ([`Running`]): each entry point is then compiled
/// once, in the library, instead of once per caller's future type in every binary that calls it
/// (docs/performance.md, "Build").
pub type Shutdown = Pin<Box<dyn Future<Output = ()> + Send + 'static>>;

/// The future of a long-running entry point, boxed (see [`Shutdown`]).
pub type Running<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// Where a session connects (the CLI's zenoh options, flattened into every live command).
#[derive(Debug, Clone, Default)]
pub struct SessionOptions {
    /// Connect as a client to these routers, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// Listen on these endpoints.
    pub listen: Vec<String>,
    /// A zenoh configuration file (JSON5), passed through.
    pub config_file: Option<PathBuf>,
    /// `peer`, `client` or `router` (default: client with `connect`, else peer).
    pub mode: Option<String>,
}

impl SessionOptions {
    /// The zenoh configuration of these options.
    pub fn config(&self) -> Result<zenoh::Config, LiveError> {
        session_config_with_mode(
            self.mode.as_deref(),
            &self.connect,
            &self.listen,
            self.config_file.as_deref(),
        )
    }

    /// Opens the session. A refused connection says where to look: zenoh gives the reason (an
    /// unknown certificate authority, a missing client certificate, a wrong password) only in the
    /// warning it logs just before.
    pub async fn open(&self) -> Result<zenoh::Session, LiveError> {
        let config = self.config()?;
        let secured = self.config_file.is_some()
            || self
                .connect
                .iter()
                .any(|e| e.starts_with("tls/") || e.starts_with("quic/"));
        zenoh::open(config).await.map_err(|e| {
            let what = match (&self.config_file, secured) {
                (Some(f), _) => format!(
                    "opening the zenoh session of {} (a refused connection: the warning above gives zenoh's reason, \
                     e.g. a certificate not of the router's CA, no client certificate, a wrong user or password; \
                     docs/security.md)",
                    f.display()
                ),
                (None, true) => "opening the zenoh session (a refused TLS connection: see the warning above)".into(),
                (None, false) => "opening the zenoh session".into(),
            };
            LiveError::zenoh(what, e)
        })
    }
}

/// Key expressions declared to Zenoh at their first use, by topic: a declared key travels as a
/// number, and each router on the way matches it against its routes and its access control once,
/// at the declaration, instead of at every put (issue #25 measured what a string key costs).
pub struct DeclaredKeys<K>(std::collections::HashMap<K, zenoh::key_expr::KeyExpr<'static>>);

impl<K> Default for DeclaredKeys<K> {
    fn default() -> Self {
        DeclaredKeys(std::collections::HashMap::new())
    }
}

impl<K: std::hash::Hash + Eq> DeclaredKeys<K> {
    /// The key of `topic`, declared as `name()` on first use.
    pub async fn get(
        &mut self,
        session: &zenoh::Session,
        topic: K,
        name: impl FnOnce() -> String,
    ) -> Result<zenoh::key_expr::KeyExpr<'static>, LiveError> {
        if let Some(key) = self.0.get(&topic) {
            return Ok(key.clone());
        }
        let name = name();
        let key = session
            .declare_keyexpr(name.clone())
            .await
            .map_err(|e| LiveError::zenoh(format!("declaring the key {name}"), e))?;
        self.0.insert(topic, key.clone());
        Ok(key)
    }

    /// Undeclares them (the owner, a twin say, is gone).
    pub async fn undeclare(self, session: &zenoh::Session) {
        for (_, key) in self.0 {
            if let Err(e) = session.undeclare(key).await {
                tracing::debug!("undeclaring a key: {e}");
            }
        }
    }
}

/// Closes a session before the runtime stops (ECOSYSTEM.md), saying so if it fails.
pub async fn close(session: &zenoh::Session) -> Result<(), LiveError> {
    session
        .close()
        .await
        .map_err(|e| LiveError::zenoh("closing the zenoh session", e))
}

/// Completes on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => {
                let _ = ctrl_c.await;
                return;
            }
        };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

/// A JSON list of endpoints (strings always encode).
fn endpoints(list: &[String]) -> String {
    serde_json::to_string(list).expect("a list of strings encodes as JSON")
}

/// The session configuration: the embedded default is a peer on loopback with multicast scouting
/// off (nothing else to install or start); `connect` makes it a client of a zenohd router unless
/// `mode` says otherwise (`peer`, `client`, `router`); `listen` adds endpoints to listen on; `file`
/// is a zenoh configuration file passed through.
pub fn session_config(
    connect: &[String],
    listen: &[String],
    file: Option<&std::path::Path>,
) -> Result<zenoh::Config, LiveError> {
    session_config_with_mode(None, connect, listen, file)
}

/// [`session_config`] with an explicit mode.
pub fn session_config_with_mode(
    mode: Option<&str>,
    connect: &[String],
    listen: &[String],
    file: Option<&std::path::Path>,
) -> Result<zenoh::Config, LiveError> {
    if let Some(m) = mode {
        invalid_unless!(
            ["peer", "client", "router"].contains(&m),
            "zenoh mode must be peer, client or router (got {m})"
        );
    }
    let mut config = match file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| LiveError::zenoh(format!("zenoh configuration {}", path.display()), e))?,
        None => zenoh::Config::default(),
    };
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| LiveError::zenoh(format!("zenoh configuration {key} = {value}"), e))
    };
    if file.is_none() {
        set(&mut config, "scouting/multicast/enabled", "false".into())?;
    }
    let mode = match (mode, file) {
        (Some(m), _) => Some(m),
        (None, None) if connect.is_empty() => Some("peer"),
        (None, None) => Some("client"),
        (None, Some(_)) => None,
    };
    if let Some(m) = mode {
        set(&mut config, "mode", format!("\"{m}\""))?;
    }
    if !connect.is_empty() {
        set(&mut config, "connect/endpoints", endpoints(connect))?;
    }
    if !listen.is_empty() {
        set(&mut config, "listen/endpoints", endpoints(listen))?;
    } else if file.is_none() && connect.is_empty() && mode != Some("client") {
        // A peer that listens only on loopback, on a port the OS picks.
        set(&mut config, "listen/endpoints", r#"["tcp/127.0.0.1:0"]"#.into())?;
    }
    Ok(config)
}
