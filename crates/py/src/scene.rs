//! mbd from Python: `Scene` (docs/scene-file.md) from a file, TOML text or a dict, with
//! values set at paths; `simulate` (rows as one numpy array, the summary as JSON); the
//! sweep's case runner (`run_case`, `case_key`: flexmb_cli::sweep, as `flexmb sweep`).

use crate::interrupt;
use mbd::scene::Scene;
use mbd::simulate::{columns, run_until, Settings};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

/// A multibody scene: bodies, joints, forces, latches, effects, simulation settings.
#[pyclass(name = "Scene", module = "flexmb._flexmb", frozen)]
#[derive(Clone)]
pub struct PyScene {
    pub inner: Scene,
}

#[pymethods]
impl PyScene {
    /// Reads a scene file; its `modal` paths are relative to its folder.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: Scene::from_file(&path).map_err(crate::error)?,
        })
    }

    /// Parses a scene from TOML text; `path` labels errors and its folder anchors
    /// `modal` paths.
    #[staticmethod]
    #[pyo3(signature = (text, path = PathBuf::from("scene.toml")))]
    fn from_toml(text: &str, path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: Scene::from_toml(text, &path).map_err(crate::error)?,
        })
    }

    /// A scene from a dict shaped as the scene file (`{"simulation": {...}, "body":
    /// [...], ...}`); `base_dir` anchors `modal` paths. Errors are the file reader's.
    #[staticmethod]
    #[pyo3(signature = (d, base_dir = PathBuf::from(".")))]
    fn from_dict(d: &Bound<'_, PyAny>, base_dir: PathBuf) -> PyResult<Self> {
        let text = crate::model::toml_of_dict(d)?;
        Self::from_toml(&text, base_dir.join("scene.toml"))
    }

    /// The scene as a dict (the scene file's keys).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = self.to_json()?;
        py.import("json")?.call_method1("loads", (json,))
    }

    /// Writes the scene file (temporary file, then rename).
    fn to_file(&self, path: PathBuf) -> PyResult<()> {
        let text = self.to_toml()?;
        fem::io::write_atomic(&path, text.as_bytes()).map_err(crate::error)
    }

    /// The scene as TOML text (what `to_file` writes, what a case's key hashes).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(crate::error)
    }

    /// The scene as JSON text (the Python layer's `to_dict`): the scene file's keys, an
    /// absent value left out (as in TOML, not null).
    fn to_json(&self) -> PyResult<String> {
        let t = toml::Value::try_from(&self.inner).map_err(crate::error)?;
        serde_json::to_string(&t).map_err(crate::error)
    }

    /// The folder `modal` paths are relative to.
    #[getter]
    fn base_dir(&self) -> PathBuf {
        self.inner.base_dir.clone()
    }

    /// This scene with values set at paths (flexmb_cli::sweep's paths:
    /// `joint.hinge.stiffness`, `force.0.length`), in the order given: `values` a dict
    /// (path -> value; numpy values taken as their values).
    fn with_values(&self, values: &Bound<'_, PyAny>) -> PyResult<Self> {
        let pairs = values.call_method0("items")?.try_iter()?;
        let mut params = Vec::new();
        for item in pairs {
            let (k, v): (String, Bound<'_, PyAny>) = item?.extract()?;
            params.push((k, v));
        }
        let params = params
            .into_iter()
            .map(|(k, v)| {
                let j: serde_json::Value =
                    serde_json::from_str(&crate::model::json_of(&v)?).map_err(crate::error)?;
                let t = crate::model::toml_value(&k, j)?;
                Ok((k, t))
            })
            .collect::<PyResult<Vec<_>>>()?;
        let s = flexmb_cli::sweep::scene_with(&self.inner, &params).map_err(crate::error)?;
        Ok(Self { inner: s })
    }

    /// This scene with its bodies' modal paths absolute (what a sweep case runs).
    fn resolved(&self) -> Self {
        Self {
            inner: flexmb_cli::sweep::resolved(&self.inner).0,
        }
    }

    /// The content address of this scene as a sweep case (scene text, modal bytes).
    fn case_key(&self) -> PyResult<String> {
        flexmb_cli::sweep::case_key(&self.inner).map_err(crate::error)
    }

    /// Checks the scene as `simulate` would (every body, joint and effect); raises
    /// `FlexmbError` naming the field.
    fn check(&self) -> PyResult<()> {
        self.inner.build("scene").map(|_| ()).map_err(crate::error)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "Scene({} bodies, {} joints, {} forces, {} latches, end_time {})",
            s.body.len(),
            s.joint.len(),
            s.force.len(),
            s.latch.len(),
            s.simulation.end_time
        )
    }
}

/// Simulates `scene`: `(columns, rows, summary_json)`, rows a (rows, columns) array of
/// the `results.csv` values (docs/scene-file.md). Ctrl-C stops the run at its next
/// step and raises KeyboardInterrupt.
#[pyfunction]
fn simulate<'py>(
    py: Python<'py>,
    scene: &PyScene,
) -> PyResult<(Vec<String>, Bound<'py, PyArray2<f64>>, String)> {
    let scene = scene.inner.clone();
    let (cols, data, summary) = interrupt::run(py, move |stop| {
        let label = scene.base_dir.join("scene.toml").display().to_string();
        let (model, init) = scene.build(&label).map_err(|e| e.to_string())?;
        let settings = Settings::from_spec(&scene.simulation);
        let cols = columns(&model);
        let mut data: Vec<f64> = Vec::new();
        let summary = run_until(
            &model,
            &init,
            &settings,
            &mut |row| {
                data.extend_from_slice(row);
                Ok(())
            },
            &|| stop.load(Ordering::Relaxed),
        )
        .map_err(|e| e.to_string())?;
        let n = data.len() / cols.len().max(1);
        let a = Array2::from_shape_vec((n, cols.len()), data).map_err(|e| e.to_string())?;
        let json = serde_json::to_string(&summary).map_err(|e| e.to_string())?;
        Ok((cols, a, json))
    })?;
    Ok((cols, data.into_pyarray(py), summary))
}

/// Writes a run as `simulate --out` does: `dir/results.csv` and `dir/summary.json`
/// (each through a temporary file), with mbd's one `results.csv` writer.
#[pyfunction]
fn write_results(
    dir: PathBuf,
    columns: Vec<String>,
    rows: numpy::PyReadonlyArray2<'_, f64>,
    summary_json: &str,
) -> PyResult<()> {
    let a = rows.as_array();
    let run = procedure::Run {
        columns,
        rows: a.outer_iter().map(|r| r.to_vec()).collect(),
        summary: serde_json::from_str(summary_json).map_err(crate::error)?,
    };
    std::fs::create_dir_all(&dir).map_err(crate::error)?;
    procedure::run::write(&run, &dir).map_err(crate::error)
}

/// Runs one sweep case (the scene, values already set) into `cache` or reads it back:
/// its row as JSON (flexmb_cli::sweep::case_row: parameters, peak joint loads, latch
/// times, final attitudes, counts). `params_json` is what the row reports.
#[pyfunction]
fn run_case(
    py: Python<'_>,
    scene: &PyScene,
    params_json: &str,
    cache: PathBuf,
) -> PyResult<String> {
    let scene = scene.inner.clone();
    let params: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(params_json).map_err(crate::error)?;
    interrupt::run(py, move |stop| {
        let row = flexmb_cli::sweep::run_case(&scene, &params, &cache, stop)
            .map_err(|e| e.to_string())?;
        Ok(row.to_string())
    })
}

/// The linearised system about the scene's state at time `at` (at rest):
/// `(result_json, A, N, B, C, D)` as `flexmb linearize --json` and its `.mtx` files.
#[pyfunction]
#[pyo3(signature = (scene, at = 0.0))]
#[allow(clippy::type_complexity)] // the JSON and the five matrices
fn linearize<'py>(
    py: Python<'py>,
    scene: &PyScene,
    at: f64,
) -> PyResult<(String, Vec<Bound<'py, PyArray2<f64>>>)> {
    let scene = scene.inner.clone();
    let (json, mats) = interrupt::run(py, move |_| {
        if !(at >= 0.0) {
            return Err(format!("at = {at}: expected a time >= 0"));
        }
        let label = scene.base_dir.join("scene.toml").display().to_string();
        let lin = mbd::linearize::linearize_scene(&scene, &label, at).map_err(|e| e.to_string())?;
        let dense =
            |m: &faer::Mat<f64>| Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]);
        let json = flexmb_cli::linearize_cmd::to_json(&lin).to_string();
        let mats = [&lin.a, &lin.null_space, &lin.b, &lin.c, &lin.d].map(dense);
        Ok((json, mats))
    })?;
    Ok((json, mats.into_iter().map(|m| m.into_pyarray(py)).collect()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(linearize, m)?)?;
    m.add_class::<PyScene>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(write_results, m)?)?;
    m.add_function(wrap_pyfunction!(run_case, m)?)?;
    Ok(())
}
