//! A forecast asked for at one step and published at a later one (docs/model.md, "the forecasts'
//! place").

use std::sync::Arc;

use super::{checked_column_forecast, forecast, forecast_along, ColumnPlan, DonenessTracker, Forecast, ForecastPath};
use crate::twin::column::ColumnModel;
use crate::twin::{Inputs, Twin};

/// The engine an asked forecast is made by.
#[derive(Debug, Clone)]
pub enum ForecastBy {
    /// The fork of the 2D twin.
    Fork,
    /// The fork of the 2D twin, its path kept for the forecasts that follow (`doneness::path`).
    ForkAlongPath,
    /// The checked column engine (`doneness::checked_column_forecast`) on this column model.
    Column(Arc<ColumnModel>, ColumnPlan),
}

/// A forecast asked for at one state of a twin, made once by whoever comes to it first: a
/// background thread (the live service's forecast threads), or the step that is to
/// publish it and finds it not made yet. Either way it is the same forecast of the same state.
pub struct PendingForecast {
    progress: std::sync::Mutex<Progress>,
    made: std::sync::Condvar,
}

enum Progress {
    Asked(Box<(Twin, DonenessTracker, Inputs, ForecastBy)>),
    Making,
    Made(Box<Result<Made, String>>),
}

/// A made forecast and, by [`ForecastBy::ForkAlongPath`], its path.
pub type Made = (Forecast, Option<Arc<ForecastPath>>);

impl PendingForecast {
    /// A forecast of `twin` as it is now (a fork of it is kept), with `inputs` held, by the fork.
    pub fn ask(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs) -> Arc<PendingForecast> {
        PendingForecast::ask_by(twin, tracker, inputs, ForecastBy::Fork)
    }

    /// [`PendingForecast::ask`] made by the engine `by`.
    pub fn ask_by(twin: &Twin, tracker: &DonenessTracker, inputs: &Inputs, by: ForecastBy) -> Arc<PendingForecast> {
        Arc::new(PendingForecast {
            progress: std::sync::Mutex::new(Progress::Asked(Box::new((twin.fork(), tracker.clone(), *inputs, by)))),
            made: std::sync::Condvar::new(),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Progress> {
        // A panic while making it leaves `Making`; the waiter below then reports it.
        self.progress.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Makes the forecast unless someone has begun it; whether this call made it.
    pub fn make(&self) -> bool {
        let asked = {
            let mut progress = self.lock();
            match std::mem::replace(&mut *progress, Progress::Making) {
                Progress::Asked(asked) => asked,
                other => {
                    *progress = other;
                    return false;
                }
            }
        };
        let (twin, tracker, inputs, by) = *asked;
        let make = || match &by {
            ForecastBy::Fork => forecast(&twin, &tracker, &inputs).map(|f| (f, None)),
            ForecastBy::ForkAlongPath => {
                forecast_along(&twin, &tracker, &inputs).map(|(f, path)| (f, Some(Arc::new(path))))
            }
            ForecastBy::Column(column, plan) => {
                checked_column_forecast(&twin, &tracker, &inputs, column, *plan).map(|f| (f, None))
            }
        };
        // A panic in a look-ahead is reported as this forecast's failure, not left for the
        // waiter to find out by timing out.
        let made = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(make)) {
            Ok(made) => made.map_err(|e| e.to_string()),
            Err(_) => Err("the forecast's look-ahead panicked".to_string()),
        };
        *self.lock() = Progress::Made(Box::new(made));
        self.made.notify_all();
        true
    }

    /// The forecast if it has been made; `None` while it is asked for or being made (nothing is
    /// made or waited for here).
    pub fn try_take(&self) -> Option<Result<Made, String>> {
        match &*self.lock() {
            Progress::Made(made) => Some((**made).clone()),
            Progress::Asked(_) | Progress::Making => None,
        }
    }

    /// The forecast: made here if no one has begun it, else waited for.
    pub fn take(&self) -> Result<Made, String> {
        let mut progress = self.lock();
        loop {
            match &*progress {
                Progress::Made(made) => return (**made).clone(),
                Progress::Asked(_) => {
                    drop(progress);
                    self.make();
                    progress = self.lock();
                }
                Progress::Making => {
                    let (next, timeout) = self
                        .made
                        .wait_timeout(progress, std::time::Duration::from_secs(60))
                        .unwrap_or_else(|e| e.into_inner());
                    if timeout.timed_out() && matches!(&*next, Progress::Making) {
                        return Err("the forecast's thread did not finish it within 60 s".into());
                    }
                    progress = next;
                }
            }
        }
    }
}
