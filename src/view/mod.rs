//! The live view (issue #23): a web page served by the twin's own process, showing each hob's
//! section (temperature and water maps on the deformed shape, the pan below), its temperatures
//! over time with the forecast drawn ahead, and its doneness; a list of the hobs for a fleet.
//!
//! The view is a Zenoh client like any other ([`hub`]): it subscribes to the twins' outputs, and
//! to a hob's `twin/{id}/section` only while a browser watches that hob, so that a twin draws its
//! section only then ([`crate::twin::section`]). The page and its script are compiled into the
//! binary ([`http`]): no CDN, no files, works offline. A recorded session is shown the same way
//! ([`recorded`]): its inputs replayed through the hob's driver, played back on the page.

pub mod foxglove;
pub mod http;
pub mod hub;
pub mod recorded;

use std::net::SocketAddr;
use std::sync::Arc;

use zenoh::Session;

use crate::live::LiveError;

/// Errors of the view.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("the view's address '{addr}': {reason}")]
    Address { addr: String, reason: String },
    #[error("serving the view on {addr}: {cause}")]
    Io { addr: String, cause: std::io::Error },
    #[error(transparent)]
    Live(#[from] LiveError),
    #[error("the view's server task ended abnormally: {0}")]
    Task(String),
}

/// A running view; [`View::stop`] ends it.
pub struct View {
    /// Where the page is, e.g. `http://127.0.0.1:8123/`.
    pub url: String,
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

/// Starts the view of the twins under `prefix` on `session`, serving HTTP on `addr`
/// (`host:port`; port 0 picks a free one).
pub async fn start(session: &Session, prefix: &str, addr: &str) -> Result<View, ViewError> {
    let listener = bind(addr).await?;
    let hub = hub::Hub::start(session, prefix).await?;
    serve_on(listener, addr, http::Source::Live(hub))
}

/// Starts the view of a recorded session on `addr`.
pub async fn start_recorded(recorded: recorded::Recorded, addr: &str) -> Result<View, ViewError> {
    let listener = bind(addr).await?;
    serve_on(listener, addr, http::Source::Recorded(Arc::new(recorded)))
}

async fn bind(addr: &str) -> Result<tokio::net::TcpListener, ViewError> {
    let socket: SocketAddr = addr.parse().map_err(|e| ViewError::Address {
        addr: addr.to_string(),
        reason: format!("{e} (expected host:port, e.g. 127.0.0.1:8123)"),
    })?;
    tokio::net::TcpListener::bind(socket)
        .await
        .map_err(|cause| ViewError::Io {
            addr: addr.to_string(),
            cause,
        })
}

fn serve_on(listener: tokio::net::TcpListener, addr: &str, source: http::Source) -> Result<View, ViewError> {
    let bound = listener.local_addr().map_err(|cause| ViewError::Io {
        addr: addr.to_string(),
        cause,
    })?;
    let (stop, stopping) = tokio::sync::watch::channel(false);
    let app = http::router(http::ViewState {
        source,
        stopping: stopping.clone(),
    });
    let mut until = stopping;
    let task = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                let _ = until.wait_for(|stopped| *stopped).await;
            })
            .await
    });
    // A server on every interface is reached on loopback from this machine.
    let shown = if bound.ip().is_unspecified() {
        SocketAddr::from(([127, 0, 0, 1], bound.port()))
    } else {
        bound
    };
    Ok(View {
        url: format!("http://{shown}/"),
        stop,
        task,
    })
}

impl View {
    /// Ends the event streams and the server.
    pub async fn stop(self) -> Result<(), ViewError> {
        let _ = self.stop.send(true);
        let addr = self.url.clone();
        self.task
            .await
            .map_err(|e| ViewError::Task(e.to_string()))?
            .map_err(|cause| ViewError::Io { addr, cause })
    }
}
