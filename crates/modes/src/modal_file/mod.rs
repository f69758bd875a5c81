//! The modal body file (`.modal`), defined in the `modal` crate (which the multibody
//! runtime reads without the FE code); re-exported here at its old paths, with the
//! atomic writer, which needs `fem::io`.

pub mod codec;

pub use modal::{fnv1a64, InterfaceRecord, MeshRecord, ModalBody, ModeRecord, FORMAT_VERSION};
