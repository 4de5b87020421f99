//! hobtwin: a real-time digital twin of a burger frying in a pan on an induction hob.
//!
//! The model is the axisymmetric finite-element model of Hernández-Alhambra et al. (the paper in
//! `../shared/paper/burger-pan-frying.md`; equation numbers refer to it): heat in pan and
//! product joined by a contact conductance, the evaporation sink at the contact, convection, the
//! hob's frying-sensor control, water transport with boiling and dripping, and the burger's
//! shrinking solid.
//!
//! # Layout
//! - FE building blocks: [`quadrature`], [`element`] (Q9 and its edge; the 2πr measure),
//!   [`mesh`] (structured graded two-body mesh), [`assembly`] (sparsity once, scatter),
//!   [`solver`] (sparse Cholesky and LU, symbolic factorisation once).
//! - Physics: [`material`] (Eqs. 17–23), [`heat`] (Eq. 16), [`moisture`] (Eqs. 13–16, 25–28) with
//!   [`whc`] (Eqs. 30–31); face integration [`boundary`] and the boundary laws [`contact`]
//!   (Eq. 24), [`evaporation`] (Eqs. 25–26), [`convection`] (Eq. 27); the hob's control [`hob`]
//!   (Eq. 29); [`energy`] and water bookkeeping; the shrinking solid: [`shrinkage`] (J_M, λ(T),
//!   G′(T): Eqs. 3, 6, 33), [`hyperelastic`] (the neo-Hookean law with growth, Eqs. 2–12) and
//!   [`mechanics`] (quasi-static equilibrium on the product mesh, Newton).
//! - The twin: [`scene`] (TOML scenes, validated once), [`twin`] (`Model`, `TwinState`,
//!   `Twin::step`), [`column`] (the 1D tier's own solver: line elements, band LU),
//!   [`simulate`] (offline runs, CSV), [`work_precision`] (tiers, the sweep, error budgets), [`bench`] (refinement studies and timing),
//!   [`stability`] (the integrators' stable region: step × setpoint),
//!   [`calibrate`] (fitting parameters to measured outcomes), [`analytical`] (closed-form
//!   reference solutions).
//! - Live: [`payload`] (the Zenoh topics' JSON and its validation), [`driver`] (one hob's twin
//!   driven by its input stream on a grid of the hob's clock: shared by the live and the offline
//!   replay), [`service`] (the live twin's library `run` with an injected shutdown: a twin per hob,
//!   wall-clock ticks), [`emulator`] (the hob controller emulator, live or written to MCAP).
//! - Doneness: [`lethality`] (the D/z thermal death of a pathogen along a temperature history),
//!   [`doneness`] (cold spot, percent to target, the least-treated point's log reduction, the
//!   state, and the forecast: forked look-aheads with a range, the rest and the removal time).
//!   Flipping and resting are events of the [`twin`] (`Twin::flip_product`, `Twin::remove_product`).
//! - Feature `service` (default): zenoh and tokio, for `service`, `emulator`, `replay` and the
//!   recorder of `recording`; without it (the fuzz build, `fuzz/`) the model and the file formats.
//! - Robustness: [`fuzzing`] (the fuzz targets' entry points and seeds; `fuzz/` runs them).
//! - Sessions: [`recording`] (MCAP writer thread, Zenoh recorder, damage-tolerant reader),
//!   [`replay`] (MCAP → Zenoh in log-time order with playback controls).

// FE kernels index shape functions, nodes and local matrices in lockstep; index loops say that best.
#![allow(clippy::needless_range_loop)]

pub mod analytical;
pub mod assembly;
pub mod bench;
pub mod boundary;
pub mod calibrate;
pub mod column;
pub mod contact;
pub mod convection;
pub mod doneness;
pub mod driver;
pub mod element;
#[cfg(feature = "service")]
pub mod emulator;
pub mod energy;
pub mod evaporation;
pub mod fuzzing;
pub mod heat;
pub mod hob;
pub mod hyperelastic;
pub mod lethality;
pub mod material;
pub mod mechanics;
pub mod mesh;
pub mod moisture;
pub mod payload;
pub mod quadrature;
pub mod recording;
#[cfg(feature = "service")]
pub mod replay;
pub mod scene;
#[cfg(feature = "service")]
pub mod service;
pub mod shrinkage;
pub mod simulate;
pub mod solver;
pub mod stability;
pub mod twin;
pub mod whc;
pub mod work_precision;

pub use scene::Scene;
pub use twin::{Inputs, Outputs, Twin, TwinError, TwinState};

// What crosses threads in the live service must be Send.
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<Twin>();
    assert_send::<TwinState>();
};
