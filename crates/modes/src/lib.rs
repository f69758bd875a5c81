//! # modes: from an FE model to a modal body a multibody solver can trust
//!
//! A flexible body from a mesh: an aluminium panel (1 m x 0.6 m x 5 mm, 10 x 6 shells)
//! whose root edge `x0` is one interface (a rigid spider), reduced by Craig-Bampton. Its
//! rigid-body invariants are those of a uniform plate, `m = rho t a b` and
//! `J_zz = m (a^2 + b^2) / 12` about the centre of mass, to roundoff:
//!
//! ```
//! use modes::{reduce, BodySpec};
//! let dir = std::env::temp_dir().join(format!("flexmb-modes-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! std::fs::write(dir.join("panel.toml"), r#"
//!     mesh.rect = { lx = 1.0, ly = 0.6, nx = 10, ny = 6 }
//!     [[section]]
//!     elements = "all"
//!     kind = "isotropic"
//!     E = 7.0e10
//!     nu = 0.3
//!     density = 2700.0
//!     thickness = 0.005
//! "#)?;
//! let body = r#"
//!     model = "panel.toml"       # relative to the body file's folder
//!     craig_bampton = true       # six constraint modes of the root
//!     interface = [{ name = "root", nodes = "x0", spider = "rigid" }]
//!     normal_modes = { count = 4 } # of the panel clamped at the root
//! "#;
//! let r = reduce(&BodySpec::from_toml(body, &dir.join("body.toml"))?)?;
//! std::fs::remove_dir_all(&dir)?;
//! assert_eq!((r.body.modes.len(), r.body.rigid_removed), (4, 6)); // 4 + 6 - 6 rigid
//! let (inv, m) = (&r.body.invariants, 2700.0 * 0.005 * 1.0 * 0.6);
//! assert!((inv.mass - m).abs() < 1e-12 * m);
//! assert!((inv.inertia_cm[2][2] - m * (1.0 + 0.36) / 12.0).abs() < 1e-12 * m);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The paper's DMAP step, done properly:
//! - [`body_file`]: the body file (interfaces, normal modes, Table-1 load cases);
//! - [`space`]: interfaces (single nodes, rigid spiders) and the interface/interior split;
//! - [`static_modes`]: constraint modes, condensed interface stiffness, attachment and
//!   constraint load cases, inertia relief;
//! - [`orthonormalize`]: the reduced eigenproblem on the combined basis;
//! - [`invariants`]: floating-frame inertia invariants;
//! - [`modal_file`]: the versioned `.modal` file;
//! - [`reduce`]: all of it in order.
//!
//! Examples (`cargo run -p flexmb-modes --example NAME`):
//! - `reduce_panel` (`crates/modes/examples/reduce_panel.rs`): a free panel with two
//!   hinge points reduced to a `.modal` file; the mode table and the invariants against
//!   the closed form of a plate.

pub mod body_file;
mod error;
pub mod geometric;
pub mod invariants;
pub mod modal_file;
pub mod orthonormalize;
pub mod reduce;
pub mod space;
pub mod static_modes;
pub mod stress_modes;

pub use body_file::BodySpec;
pub use error::{ModesError, Result};
pub use modal_file::ModalBody;
pub use reduce::{reduce, reduce_model, Reduction};
