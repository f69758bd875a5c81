//! `flexmb._flexmb`: the native module of the Python package `flexmb` (crates/py/python),
//! PyO3 bindings on the typed Rust API, one file per stage of the data:
//!
//! | file | what Python gets |
//! |---|---|
//! | `model.rs` | `Model` (fem: a shell model from TOML, a dict or a NASTRAN deck), `eigen`, `eigen_matrices` |
//! | `modal.rs` | `ModalBody` (modes: `reduce` a body file, read a `.modal` file) |
//! | `scene.rs` | `Scene` (mbd: from TOML or a dict, values set at paths), `simulate`, the sweep's `run_case` |
//! | `procedure.rs` | `procedure` (a procedure file), `pipeline` (the satellite), the satellite's scenes |
//! | `interrupt.rs` | long calls off the GIL, ended by Ctrl-C |
//!
//! Arrays cross without a copy (a Rust `Vec` moved into numpy); every error is a
//! `flexmb.FlexmbError` with the command line's message.

mod interrupt;
mod modal;
mod model;
mod procedure;
mod scene;

use pyo3::prelude::*;

pyo3::create_exception!(
    _flexmb,
    FlexmbError,
    pyo3::exceptions::PyRuntimeError,
    "A flexmb error: the message names the file, line or field, as the command line's does."
);

/// A `FlexmbError` with the message of `e`.
pub(crate) fn error(e: impl std::fmt::Display) -> PyErr {
    FlexmbError::new_err(e.to_string())
}

#[pymodule]
fn _flexmb(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("FlexmbError", m.py().get_type::<FlexmbError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    model::register(m)?;
    modal::register(m)?;
    scene::register(m)?;
    procedure::register(m)?;
    Ok(())
}
