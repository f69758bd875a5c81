//! modes from Python: `reduce` a body file (normal + static modes, orthonormalised,
//! invariants) to a `ModalBody`, read and write `.modal` files (docs/modal-file.md).

use crate::interrupt;
use modes::ModalBody;
use numpy::ndarray::{Array1, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray3};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

/// A reduced flexible body: its modes, invariants, interfaces and mesh.
#[pyclass(name = "ModalBody", module = "flexmb._flexmb", frozen)]
pub struct PyModalBody {
    pub inner: Arc<ModalBody>,
}

#[pymethods]
impl PyModalBody {
    /// Reads a `.modal` file (its magic, version and checksum checked).
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Self> {
        let b = modes::modal_file::codec::read(&path).map_err(crate::error)?;
        Ok(Self { inner: Arc::new(b) })
    }

    /// Writes the `.modal` file (temporary file, then rename).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        modes::modal_file::codec::write(&path, &self.inner).map_err(crate::error)
    }

    /// The modes' frequencies (Hz): normal modes, then the static modes' after the
    /// orthonormalisation.
    #[getter]
    fn frequencies_hz<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let f: Vec<f64> = self.inner.modes.iter().map(|m| m.frequency_hz).collect();
        Array1::from_vec(f).into_pyarray(py)
    }

    /// Mode shapes on the mesh, shape (modes, nodes, 6).
    #[getter]
    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let mesh = &self.inner.mesh;
        let (m, n) = (self.inner.modes.len(), mesh.nodes.len());
        let a = Array3::from_shape_vec((m, n, 6), mesh.shapes.clone()).map_err(crate::error)?;
        Ok(a.into_pyarray(py))
    }

    /// The `modes --json` / `inspect --json` summary (docs/body-file.md) as JSON text.
    fn summary_json(&self) -> String {
        flexmb_cli::modes_cmd::summary(&self.inner).to_string()
    }

    fn __repr__(&self) -> String {
        format!(
            "ModalBody({}: {} modes, mass {:.6e}, {} interfaces)",
            self.inner.source,
            self.inner.modes.len(),
            self.inner.invariants.mass,
            self.inner.interfaces.len()
        )
    }
}

/// The body of a read body file reduced, and written to `out` if given.
fn reduce_spec(
    spec: modes::Result<modes::BodySpec>,
    out: Option<&std::path::Path>,
) -> Result<ModalBody, String> {
    let spec = spec.map_err(|e| e.to_string())?;
    let r = modes::reduce(&spec).map_err(|e| e.to_string())?;
    if let Some(o) = out {
        modes::modal_file::codec::write(o, &r.body).map_err(|e| e.to_string())?;
    }
    Ok(r.body)
}

/// Reduces the body file at `path` (BODY.toml, docs/body-file.md); with `out`, writes
/// the `.modal` file there too.
#[pyfunction]
#[pyo3(signature = (path, out = None))]
fn reduce(py: Python<'_>, path: PathBuf, out: Option<PathBuf>) -> PyResult<PyModalBody> {
    let body = interrupt::run(py, move |_| {
        reduce_spec(modes::BodySpec::from_file(&path), out.as_deref())
    })?;
    Ok(PyModalBody {
        inner: Arc::new(body),
    })
}

/// Reduces a body given as TOML text; `path` labels errors and anchors its `model` path.
#[pyfunction]
#[pyo3(signature = (text, path, out = None))]
fn reduce_toml(
    py: Python<'_>,
    text: String,
    path: PathBuf,
    out: Option<PathBuf>,
) -> PyResult<PyModalBody> {
    let body = interrupt::run(py, move |_| {
        reduce_spec(modes::BodySpec::from_toml(&text, &path), out.as_deref())
    })?;
    Ok(PyModalBody {
        inner: Arc::new(body),
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModalBody>()?;
    m.add_function(wrap_pyfunction!(reduce, m)?)?;
    m.add_function(wrap_pyfunction!(reduce_toml, m)?)?;
    Ok(())
}
