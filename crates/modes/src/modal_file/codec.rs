//! The `.modal` codec of the `modal` crate (byte layout in its docs), with the atomic
//! writer of `fem::io` and the errors in this crate's type.

use super::ModalBody;
use crate::Result;
use std::path::Path;

pub use modal::codec::{decode, encode, MAGIC};

/// Writes atomically (temp file + rename).
pub fn write(path: &Path, body: &ModalBody) -> Result<()> {
    fem::io::write_atomic(path, &encode(body)?)?;
    Ok(())
}

/// Reads and verifies a `.modal` file.
pub fn read(path: &Path) -> Result<ModalBody> {
    Ok(modal::codec::read(path)?)
}
