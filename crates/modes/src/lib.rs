//! # modes: from an FE model to a modal body a multibody solver can trust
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

pub mod body_file;
mod error;
pub mod invariants;
pub mod modal_file;
pub mod orthonormalize;
pub mod reduce;
pub mod space;
pub mod static_modes;

pub use body_file::BodySpec;
pub use error::{ModesError, Result};
pub use modal_file::ModalBody;
pub use reduce::{reduce, Reduction};
