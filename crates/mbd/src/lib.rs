//! # mbd: multibody dynamics with Lagrange multipliers
//!
//! The step pipeline, in files:
//! - [`scene`]: the scene file -> [`model::Model`] (immutable) + initial state;
//! - [`kinematics`]: Euler parameters;
//! - [`flexible`]: floating-frame flexible bodies from `.modal` files (mass matrix,
//!   quadratic-velocity forces from the invariants);
//! - [`joint`]: constraint equations, Jacobians and gamma (Nikravesh);
//! - [`force`]: gravity, TSDA, RSDA with torque tables, cables, latch springs, energies;
//! - [`dae`]: the saddle-point solve (A9-A11) with Baumgarte stabilisation, redundancy;
//! - [`integrate`]: Dormand-Prince 5(4) with dense output, SDIRK2 for stiff scenes;
//! - [`simulate`]: events (latches), output rows, reactions, the run summary.

pub mod dae;
pub mod dense;
mod error;
pub mod flexible;
pub mod force;
pub mod integrate;
pub mod joint;
pub mod kinematics;
pub mod model;
pub mod reactions;
pub mod scene;
pub mod simulate;

pub use error::{MbdError, Result};
