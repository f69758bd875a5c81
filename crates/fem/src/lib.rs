//! # fem: orthotropic and sandwich flat-shell finite elements
//!
//! The first frequency of a simply supported steel plate (1 m x 0.8 m x 10 mm) against
//! Kirchhoff theory, `f_11 = pi/2 (1/a^2 + 1/b^2) sqrt(D / rho t)` (Leissa, *Vibration of
//! Plates*, NASA SP-160, 1969, 4.1); 20 x 16 MITC4 shells give it to 0.33%:
//!
//! ```
//! use fem::{analysis::modal_analysis, eigen::EigenOptions, mesh::rect::Rect};
//! use fem::{model::FixSpec, section::SectionSpec, Model};
//! use std::f64::consts::PI;
//! let (a, b, t, e, nu, rho) = (1.0, 0.8, 0.01, 2.1e11, 0.3, 7850.0);
//! let mesh = Rect { lx: a, ly: b, nx: 20, ny: 16 }.mesh()?;
//! let steel = SectionSpec::Isotropic { elements: "all".into(), e, nu, density: rho,
//!                                       thickness: t };
//! let fix = |nodes: &str, dofs: &[u8]| FixSpec { nodes: nodes.into(), dofs: dofs.to_vec() };
//! // w and the rotation about the edge held on each edge; u, v, drilling held everywhere.
//! let fixes = [fix("x0", &[3, 4]), fix("x1", &[3, 4]), fix("y0", &[3, 5]), fix("y1", &[3, 5]),
//!              fix("all", &[1, 2, 6])];
//! let model = Model::new(mesh, &[steel], &fixes, "plate".into())?;
//! let modes = modal_analysis(&model, &EigenOptions { modes: 4, ..Default::default() })?;
//! let f1 = modes.solution.frequencies_hz()[0];
//! let d = e * t.powi(3) / (12.0 * (1.0 - nu * nu)); // flexural rigidity
//! let f_ref = PI / 2.0 * (1.0 / (a * a) + 1.0 / (b * b)) * (d / (rho * t)).sqrt();
//! assert!((f1 / f_ref - 1.0).abs() < 0.005, "{f1} Hz vs Kirchhoff {f_ref} Hz");
//! assert!(modes.solution.sturm.unwrap().ok); // no mode below the fourth one is missing
//! # Ok::<(), fem::FemError>(())
//! ```
//!
//! Usable on its own for modal and static analysis of shells:
//!
//! - [`mesh`]: gmsh `.msh` reader (2.2, 4.1) and the built-in rectangle mesher;
//! - [`section`]: isotropic, orthotropic and sandwich sections (laminate A, B, D, H);
//! - [`element`]: the 4-node MITC4 flat shell with drilling stiffness, consistent and
//!   lumped mass;
//! - [`assembly`]: parallel assembly into faer sparse matrices on the free DOFs;
//! - [`eigen`]: shift-invert block Lanczos with a Sturm-sequence completeness check;
//! - [`static_solve`]: `K u = f`;
//! - [`model`]: the model file; [`io`]: Matrix Market, VTK and result files.
//!
//! Examples (`cargo run -p flexmb-fem --example NAME`):
//! - `plate_modes` (`crates/fem/examples/plate_modes.rs`): the lowest eight modes of the
//!   plate above against Kirchhoff theory, for a mesh given on the command line.

pub mod analysis;
pub mod assembly;
pub mod eigen;
pub mod element;
mod error;
pub mod io;
pub mod machine;
pub mod mesh;
pub mod model;
mod model_file;
pub mod section;
pub mod static_solve;
pub mod stress;

pub use error::{FemError, Result};
pub use model::Model;
