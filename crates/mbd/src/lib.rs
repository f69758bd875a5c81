//! # mbd: multibody dynamics with Lagrange multipliers
//!
//! A pendulum scene: a 1 kg bob on a massless 1 m arm, released from rest 2 degrees
//! from the vertical. Its period is the small-amplitude `2 pi sqrt(L/g)` to 2e-4 (the
//! amplitude itself lengthens it by `theta0^2 / 16` = 8e-5) and its energy is conserved:
//!
//! ```
//! use mbd::{scene::Scene, simulate};
//! let (l, g, theta0, h) = (1.0_f64, 9.81, 2.0_f64.to_radians(), 0.01);
//! let (x0, z0) = (l * theta0.sin(), -l * theta0.cos());
//! let scene = Scene::from_toml(&format!(r#"
//!     simulation = {{ end_time = 4.5, output_step = {h} }}
//!     effects = {{ gravity = [0.0, 0.0, -{g}] }}
//!     [[body]]
//!     name = "bob"
//!     mass = 1.0
//!     inertia = [1e-6, 1e-6, 1e-6]
//!     position = [{x0}, 0.0, {z0}]
//!     [[joint]]
//!     name = "pivot"
//!     kind = "revolute"
//!     body1 = "ground"
//!     body2 = "bob"
//!     point = [0.0, 0.0, 0.0]
//!     axis = [0.0, 1.0, 0.0]
//! "#), "pendulum.toml".as_ref())?;
//! let (model, init) = scene.build("pendulum.toml")?;
//! let x = simulate::columns(&model).iter().position(|c| c == "bob.x").unwrap();
//! let settings = simulate::Settings::from_spec(&scene.simulation);
//! let mut rows: Vec<Vec<f64>> = Vec::new(); // one every h seconds; column 0 is the time
//! let summary = simulate::run(&model, &init, &settings, &mut |row| {
//!     rows.push(row.to_vec());
//!     Ok(())
//! })?;
//! // Downward crossings of x = 0, interpolated between rows, are one period apart.
//! let t: Vec<f64> = (1..rows.len()).filter(|&k| rows[k - 1][x] > 0.0 && rows[k][x] <= 0.0)
//!     .map(|k| rows[k - 1][0] + h * rows[k - 1][x] / (rows[k - 1][x] - rows[k][x]))
//!     .collect();
//! let period = 2.0 * std::f64::consts::PI * (l / g).sqrt();
//! assert!(((t[1] - t[0]) / period - 1.0).abs() < 2e-4, "{} s vs {period} s", t[1] - t[0]);
//! assert!((summary.energy_final - summary.energy_initial).abs() < 1e-9 * g * l);
//! # Ok::<(), mbd::MbdError>(())
//! ```
//!
//! The step pipeline, in files:
//! - [`scene`]: the scene file -> [`model::Model`] (immutable) + initial state;
//! - [`kinematics`]: Euler parameters;
//! - [`flexible`]: floating-frame flexible bodies from `.modal` files (mass matrix,
//!   quadratic-velocity forces from the invariants);
//! - [`joint`]: constraint equations, Jacobians and gamma (Nikravesh);
//! - [`force`]: gravity, TSDA, RSDA with torque tables, cables, latch springs, energies;
//! - [`dae`]: the saddle-point solve (A9-A11) with Baumgarte stabilisation, redundancy;
//!   its Schur complement dense ([`dense`]) or, for many rows with few couplings (long
//!   chains), sparse (`sparse_schur.rs`);
//! - [`integrate`]: Dormand-Prince 5(4) with dense output, SDIRK2 and ESDIRK4 for stiff scenes;
//! - [`simulate`]: events (latches), output rows, reactions, the run summary.
//!
//! Examples (`cargo run -p flexmb-mbd --example NAME`):
//! - `pendulum` (`crates/mbd/examples/pendulum.rs`): the pendulum above released at 2 to
//!   150 degrees, its period against the exact (elliptic-integral) period and its energy
//!   drift;
//! - `flexible_pendulum` (`crates/mbd/examples/flexible_pendulum.rs`): a flexible body
//!   from a mesh end to end: a panel reduced by [`modes`] to a `.modal` file, swung on a
//!   revolute at its root, rigid and flexible, against the compound pendulum's period.

pub mod dae;
pub mod data;
pub mod dense;
mod error;
pub mod flexible;
pub mod force;
pub mod integrate;
pub mod jacobian;
pub mod joint;
pub mod kinematics;
pub mod linearize;
pub mod model;
pub mod reactions;
pub mod redundancy;
pub mod scene;
pub mod simulate;
pub(crate) mod sparse_schur;
pub mod state;

pub use error::{MbdError, Result};
