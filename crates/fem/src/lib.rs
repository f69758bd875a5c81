//! # fem: orthotropic and sandwich flat-shell finite elements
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

pub mod analysis;
pub mod analytic;
pub mod assembly;
pub mod eigen;
pub mod element;
mod error;
pub mod io;
pub mod machine;
pub mod mesh;
pub mod model;
pub mod section;
pub mod static_solve;

pub use error::{FemError, Result};
pub use model::Model;
