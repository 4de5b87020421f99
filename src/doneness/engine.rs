//! The checked column engine (issue #22): the forecast made on the 1D column started from the
//! twin's axis, which reports how far it trusts itself by comparing itself with the fork of the 2D
//! twin now and then, and hands over to the fork while the two disagree.
//!
//! A check makes both forecasts of the same state and compares every nominal arrival (the core,
//! the cold spot, the lethality target, the removal time): they agree when each pair is within
//! [`AGREEMENT_S`] or [`AGREEMENT_FRACTION`] of the fork's time, and when both or neither reach it
//! within the horizon (or the one that does, at the horizon's edge, within that tolerance). The published forecast is then the column's if they agree and the fork's if
//! not. Between checks the column's is published as it is, carrying the last check.
use super::forecast::{column_forecast, forecast, EngineCheck, Forecast};
use super::{DonenessTracker, ForecastEngine, REST_CHECK_INTERVAL_S};
use crate::twin::column::ColumnModel;
use crate::twin::{Inputs, Twin, TwinError};

/// Two arrivals agree within this many seconds (s) ...
pub const AGREEMENT_S: f64 = 5.0;
/// ... or within this fraction of the fork's time since placement (–): issue #22's accuracy.
pub const AGREEMENT_FRACTION: f64 = 0.01;

/// What the driver asks of the column engine for one forecast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnPlan {
    /// Make the fork too and compare (the first of a cook, every `forecast_check_every`-th).
    pub check: bool,
    /// The last check agreed: without a check this time, the column's forecast is published.
    pub trusted: bool,
}

/// The column's and the fork's forecasts compared (module doc). An arrival one of them reaches
/// and the other does not agrees if it lies within the tolerance of the horizon's end; the removal
/// time, found on the look-ahead's rest checks, agrees within one check interval too.
pub fn compare(column: &Forecast, fork: &Forecast) -> EngineCheck {
    let end_s = fork.made_at_s + fork.horizon_s;
    let tolerance = |t: f64| AGREEMENT_S.max(AGREEMENT_FRACTION * t.abs());
    let pairs = [
        (column.core.at_s, fork.core.at_s, 0.0),
        (column.cold_spot.at_s, fork.cold_spot.at_s, 0.0),
        (column.safe.at_s, fork.safe.at_s, 0.0),
        (column.remove_at_s, fork.remove_at_s, REST_CHECK_INTERVAL_S),
    ];
    let mut agrees = true;
    let (mut difference_s, mut difference_fraction) = (0.0f64, 0.0f64);
    for (c, f, resolution_s) in pairs {
        match (c, f) {
            (Some(c), Some(f)) => {
                let d = c - f;
                let fraction = if f.abs() > 0.0 { d / f.abs() } else { 0.0 };
                if d.abs() > difference_s.abs() {
                    (difference_s, difference_fraction) = (d, fraction);
                }
                agrees &= d.abs() <= tolerance(f).max(resolution_s);
            }
            (Some(t), None) | (None, Some(t)) => agrees &= t >= end_s - tolerance(t),
            (None, None) => {}
        }
    }
    EngineCheck {
        made_at_s: fork.made_at_s,
        difference_s,
        difference_fraction,
        agrees,
    }
}

/// The column engine's forecast of `twin` as `plan` asks: the column's alone when trusted and not
/// checked; else both, compared, and the column's published if they agree, the fork's if not. The
/// work counted is every look-ahead's, so a check defers the next forecast as its cost asks.
pub fn checked_column_forecast(
    twin: &Twin,
    tracker: &DonenessTracker,
    inputs: &Inputs,
    column: &ColumnModel,
    plan: ColumnPlan,
) -> Result<Forecast, TwinError> {
    let by_column = match column_forecast(twin, tracker, inputs, column) {
        Ok(made) if plan.trusted && !plan.check => return Ok(made),
        other => other,
    };
    let by_fork = forecast(twin, tracker, inputs)?;
    Ok(match by_column {
        Ok(by_column) => {
            let check = compare(&by_column, &by_fork);
            let work = by_column.newton_iterations + by_fork.newton_iterations;
            let published = if check.agrees { by_column } else { by_fork };
            Forecast {
                check: Some(check),
                newton_iterations: work,
                ..published
            }
        }
        // A column that cannot start or run leaves the forecast to the fork, unchecked.
        Err(e) => {
            tracing::debug!("the column forecast failed, the fork's is published: {e}");
            Forecast {
                engine: ForecastEngine::Fork,
                ..by_fork
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doneness::Arrival;

    fn at(core: Option<f64>, cold: Option<f64>) -> Forecast {
        let arrival = |t: Option<f64>| Arrival {
            at_s: t,
            earliest_s: t,
            latest_s: t,
        };
        Forecast {
            made_at_s: 120.0,
            horizon_s: 1800.0,
            core: arrival(core),
            cold_spot: arrival(cold),
            safe: arrival(cold),
            rest_now: None,
            remove_at_s: cold,
            newton_iterations: 0,
            engine: ForecastEngine::Column,
            check: None,
            confirmed: None,
        }
    }

    #[test]
    fn arrivals_agree_within_one_percent_or_five_seconds_and_both_or_neither_reached() {
        let fork = at(Some(800.0), Some(1800.0));
        // 1 % of 1800 s is 18 s; 5 s at the core's 800 s (1 % would be 8 s).
        let within = compare(&at(Some(807.0), Some(1816.0)), &fork);
        assert!(within.agrees, "{within:?}");
        assert_eq!((within.difference_s, within.made_at_s), (16.0, 120.0));
        let late = compare(&at(Some(800.0), Some(1820.0)), &fork);
        assert!(
            !late.agrees && (late.difference_fraction - 20.0 / 1800.0).abs() < 1e-12,
            "{late:?}"
        );
        let core_off = compare(&at(Some(809.0), Some(1800.0)), &fork);
        assert!(!core_off.agrees, "9 s at 800 s is over both bounds: {core_off:?}");
        let missing = compare(&at(Some(800.0), None), &fork);
        assert!(!missing.agrees, "the column misses what the fork reaches: {missing:?}");
        // The horizon ends at 1920 s: an arrival 5 s before it and none are the same at 1 %.
        let edge = compare(&at(Some(800.0), None), &at(Some(800.0), Some(1915.0)));
        assert!(edge.agrees, "{edge:?}");
        let removal = at(Some(800.0), Some(1800.0));
        let one_check_later = Forecast {
            remove_at_s: Some(1830.0),
            ..removal
        };
        assert!(compare(&one_check_later, &removal).agrees, "within one rest check");
        assert!(compare(&at(None, None), &at(None, None)).agrees);
    }
}
