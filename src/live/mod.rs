//! The live twin: the Zenoh topics' payloads, one hob's driver (shared with the offline replay),
//! the service that runs a twin per hob on the wall clock, and the hob emulator.

#[cfg(feature = "service")]
pub mod demo;
pub mod driver;
#[cfg(feature = "service")]
pub mod emulator;
mod error;
pub mod forecast_pool;
pub mod payload;
#[cfg(feature = "service")]
pub mod service;
#[cfg(feature = "service")]
pub mod session;

pub use error::LiveError;
#[cfg(feature = "service")]
pub(crate) use error::{invalid_unless, to_json};
