//! The live service's forecast threads: one per core at the operating system's lowest priority,
//! making the doneness forecasts the twins ask for while the twins' steps go first.
//!
//! A forecast asked for at one step is published a fixed lag of the hob's time later
//! (`doneness.forecast_lag_s`); the pool makes it meanwhile. The step that is to publish it takes
//! it, making it itself if no thread has begun it, so the same forecast reaches the same step in
//! a live run and in an offline replay, which has no pool (docs/model.md, "forecast lag").

use std::sync::{mpsc, Arc, Mutex};

use crate::doneness::PendingForecast;

/// The forecast threads, fed in the order forecasts are asked for; they end when the last handle
/// is dropped.
#[derive(Debug, Clone)]
pub struct ForecastPool {
    queue: mpsc::Sender<Arc<PendingForecast>>,
}

impl ForecastPool {
    /// Starts `threads` forecast threads (at least one).
    pub fn start(threads: usize) -> std::io::Result<ForecastPool> {
        let (queue, asked) = mpsc::channel::<Arc<PendingForecast>>();
        let asked = Arc::new(Mutex::new(asked));
        for k in 0..threads.max(1) {
            let asked = asked.clone();
            std::thread::Builder::new()
                .name(format!("hobtwin-forecast-{k}"))
                .spawn(move || {
                    lowest_priority();
                    loop {
                        let next = asked.lock().unwrap_or_else(|e| e.into_inner()).recv();
                        let Ok(pending) = next else { break };
                        // Dropped by its twin (a flip, a removal, the end of the cook): not wanted.
                        if Arc::strong_count(&pending) > 1 {
                            pending.make();
                        }
                    }
                })?;
        }
        Ok(ForecastPool { queue })
    }

    /// A pool with no threads: what is submitted waits in the returned queue, made by no one
    /// unless the test makes it.
    #[cfg(test)]
    pub(crate) fn without_threads() -> (ForecastPool, mpsc::Receiver<Arc<PendingForecast>>) {
        let (queue, asked) = mpsc::channel();
        (ForecastPool { queue }, asked)
    }

    /// Queues a forecast to be made in the background.
    pub fn submit(&self, pending: Arc<PendingForecast>) {
        // The threads end only with the last handle, so a send cannot fail while this one lives;
        // if one did, the step that publishes the forecast makes it.
        let _ = self.queue.send(pending);
    }
}

/// This thread at nice 19: it runs only on what the twins' steps leave of the cores.
fn lowest_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread's own id; no memory is shared with them.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        if libc::setpriority(libc::PRIO_PROCESS, tid, 19) != 0 {
            tracing::warn!(
                "could not lower the forecast thread's priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
}
