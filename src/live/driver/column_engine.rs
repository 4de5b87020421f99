//! The column forecast engine's state over one cook (issue #22): built at the first forecast
//! that asks for it, checked against the fork every `doneness.forecast_check_every` forecasts
//! and after every disagreement (`doneness::checked_column_forecast`).

use std::sync::Arc;

use crate::doneness::{ColumnPlan, EngineCheck, Forecast, ForecastBy};
use crate::twin::column::ColumnModel;
use crate::twin::Twin;

/// The column engine's state over a cook: its model, how many forecasts it was asked for, and the
/// last comparison with the fork (whether it is trusted; `doneness::checked_column_forecast`).
#[derive(Default)]
pub(super) enum ColumnEngine {
    /// Not asked for yet this cook.
    #[default]
    Unbuilt,
    Built {
        model: Arc<ColumnModel>,
        asked: usize,
        check: Option<EngineCheck>,
    },
    /// The twin's scene has no column (its error logged once): the fork makes the forecasts.
    Unavailable,
}

impl ColumnEngine {
    /// The engine for the next forecast of `twin`, checked every `every` forecasts and whenever
    /// the last check disagreed.
    pub(super) fn next(&mut self, twin: &Twin, every: usize) -> ForecastBy {
        if matches!(self, ColumnEngine::Unbuilt) {
            *self = match ColumnModel::axis_of(&twin.model().scene) {
                Ok(model) => ColumnEngine::Built {
                    model: Arc::new(model),
                    asked: 0,
                    check: None,
                },
                Err(e) => {
                    tracing::warn!("no column engine for this cook, the fork makes its forecasts: {e}");
                    ColumnEngine::Unavailable
                }
            };
        }
        match self {
            ColumnEngine::Built { model, asked, check } => {
                let trusted = check.is_some_and(|c| c.agrees);
                let plan = ColumnPlan {
                    check: !trusted || *asked % every.max(1) == 0,
                    trusted,
                };
                *asked += 1;
                ForecastBy::Column(model.clone(), plan)
            }
            _ => ForecastBy::Fork,
        }
    }

    /// Takes a made forecast's check, or gives it the last one.
    pub(super) fn note(&mut self, forecast: &mut Forecast) {
        if let ColumnEngine::Built { check, .. } = self {
            match forecast.check {
                Some(made) => *check = Some(made),
                None => forecast.check = *check,
            }
        }
    }

    /// The next forecast is checked (a turn, a removal: the column starts from a new situation).
    pub(super) fn distrust(&mut self) {
        if let ColumnEngine::Built { check, .. } = self {
            *check = None;
        }
    }
}
