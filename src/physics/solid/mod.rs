//! The shrinking solid: the shrinkage laws (J_M, λ(T), G′(T): Eqs. 3, 6, 33), the neo-Hookean law
//! with growth (Eqs. 2–12), the quasi-static equilibrium on the product mesh, and on the axis as a
//! plate (the 1D column's shape).

pub mod hyperelastic;
pub mod mechanics;
pub mod plate;
pub mod shrinkage;
