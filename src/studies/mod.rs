//! Studies on top of the twin: offline simulation (CSV, summaries), refinement benchmarks, the
//! work-precision sweep, the integrators' stability map, calibration (to the paper's figures or to a
//! recorded cook), and the benchmarks of the
//! live service, the recorder, the forecast and the estimator.

pub mod bench;
pub mod calibrate;
#[cfg(feature = "service")]
pub mod calibrate_recording;
#[cfg(feature = "service")]
pub mod estimation_bench;
pub mod forecast_bench;
#[cfg(feature = "service")]
pub mod live_bench;
#[cfg(feature = "service")]
pub mod record_bench;
pub mod simulate;
pub mod stability;
pub mod work_precision;
