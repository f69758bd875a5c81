//! fem from Python: `Model` (a shell model) and its modes, `eigen_matrices` (external K
//! and M, e.g. scipy.sparse or numpy arrays turned into triplets by the Python layer).

use crate::interrupt;
use fem::analysis::{modal_analysis, EigenReport};
use fem::eigen::{EigenOptions, LanczosSettings};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

/// A shell finite-element model (mesh, sections, supports, loads): docs/model-file.md.
#[pyclass(name = "Model", module = "flexmb._flexmb", frozen)]
pub struct PyModel {
    pub inner: Arc<fem::Model>,
    /// What the model was read from (errors and `repr`).
    pub label: String,
}

#[pymethods]
impl PyModel {
    /// Reads a model file (TOML, docs/model-file.md) or a NASTRAN deck (.bdf, .dat, .nas).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let inner = fem::Model::from_file(&path).map_err(crate::error)?;
        Ok(Self {
            inner: Arc::new(inner),
            label: path.display().to_string(),
        })
    }

    /// Parses a model from TOML text; `path` labels errors and anchors relative mesh paths.
    #[staticmethod]
    #[pyo3(signature = (text, path = PathBuf::from("model.toml")))]
    fn from_toml(text: &str, path: PathBuf) -> PyResult<Self> {
        let inner = fem::Model::from_toml(text, &path).map_err(crate::error)?;
        Ok(Self {
            inner: Arc::new(inner),
            label: path.display().to_string(),
        })
    }

    /// A model from a dict shaped as the model file (`{"units": ..., "mesh": {...},
    /// "section": [...], ...}`); `base_dir` anchors a mesh file path.
    #[staticmethod]
    #[pyo3(signature = (d, base_dir = PathBuf::from(".")))]
    fn from_dict(d: &Bound<'_, PyAny>, base_dir: PathBuf) -> PyResult<Self> {
        let text = toml_of_dict(d)?;
        Self::from_toml(&text, base_dir.join("model.toml"))
    }

    /// The unit system label.
    #[getter]
    fn units(&self) -> String {
        self.inner.units.clone()
    }

    /// Node coordinates, shape (nodes, 3).
    #[getter]
    fn nodes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = &self.inner.mesh.nodes;
        let flat: Vec<f64> = n.iter().flatten().copied().collect();
        Array2::from_shape_vec((n.len(), 3), flat)
            .expect("3 coordinates per node")
            .into_pyarray(py)
    }

    /// Element connectivity (node indices from 0), shape (elements, 4); a triangle
    /// repeats its third node.
    #[getter]
    fn elements<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u64>> {
        let e = &self.inner.mesh.elements;
        let flat: Vec<u64> = e.iter().flat_map(|el| el.nodes.map(|i| i as u64)).collect();
        Array2::from_shape_vec((e.len(), 4), flat)
            .expect("4 nodes per element")
            .into_pyarray(py)
    }

    /// The named node sets: name -> node indices.
    #[getter]
    fn node_sets(&self) -> std::collections::BTreeMap<String, Vec<usize>> {
        self.inner.mesh.node_sets.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Model({}: {} nodes, {} elements, units {})",
            self.label,
            self.inner.mesh.nodes.len(),
            self.inner.mesh.elements.len(),
            self.inner.units
        )
    }
}

fn options(
    modes: usize,
    shift: Option<f64>,
    tol: Option<f64>,
    block: Option<usize>,
) -> EigenOptions {
    let d = LanczosSettings::default();
    EigenOptions {
        modes,
        shift,
        lanczos: LanczosSettings {
            block: block.unwrap_or(d.block),
            tol: tol.unwrap_or(d.tol),
            ..d
        },
        ..Default::default()
    }
}

/// Frequencies, mode shapes and the report's JSON, as `eigen` returns them.
type Modes<'py, S> = (Bound<'py, PyArray1<f64>>, Bound<'py, S>, String);

/// The lowest `modes` modes of `model` (interface and support DOFs as the model holds
/// them): `(frequencies_hz, shapes, report_json)`, shapes of shape (modes, nodes, 6)
/// (u, v, w, theta_x, theta_y, theta_z; mass-normalised), the report the `eigen --json`
/// object (docs/eigen-output.md) with the Sturm check.
#[pyfunction]
#[pyo3(signature = (model, modes, shift = None, tol = None, block = None))]
fn eigen<'py>(
    py: Python<'py>,
    model: &PyModel,
    modes: usize,
    shift: Option<f64>,
    tol: Option<f64>,
    block: Option<usize>,
) -> PyResult<Modes<'py, PyArray3<f64>>> {
    let opts = options(modes, shift, tol, block);
    let m = model.inner.clone();
    let (freq, shapes, report) = interrupt::run(py, move |_| {
        let t0 = std::time::Instant::now();
        let r = modal_analysis(&m, &opts).map_err(|e| e.to_string())?;
        let rep = EigenReport::new(
            &r.solution,
            r.system.dofs.free,
            r.assembly_s,
            t0.elapsed().as_secs_f64(),
            &m.units,
        );
        let v = &r.solution.vectors;
        let nodes = m.mesh.nodes.len();
        let mut flat = Vec::with_capacity(v.ncols() * nodes * 6);
        for c in 0..v.ncols() {
            let col: Vec<f64> = (0..v.nrows()).map(|i| v[(i, c)]).collect();
            flat.extend(r.system.dofs.expand(&col));
        }
        let shapes =
            Array3::from_shape_vec((v.ncols(), nodes, 6), flat).map_err(|e| e.to_string())?;
        let json = serde_json::to_string(&rep).map_err(|e| e.to_string())?;
        Ok((
            rep.modes.iter().map(|m| m.frequency_hz).collect::<Vec<_>>(),
            shapes,
            json,
        ))
    })?;
    Ok((
        Array1::from_vec(freq).into_pyarray(py),
        shapes.into_pyarray(py),
        report,
    ))
}

/// A square matrix of size `n` from triplets (0-based rows and columns, values);
/// duplicates add up. Errors name `which`.
fn from_triplets(
    which: &str,
    n: usize,
    rows: &[i64],
    cols: &[i64],
    vals: &[f64],
) -> Result<faer::sparse::SparseColMat<usize, f64>, String> {
    if rows.len() != cols.len() || rows.len() != vals.len() {
        return Err(format!("{which}: rows, cols and values differ in length"));
    }
    let mut t = Vec::with_capacity(vals.len());
    for k in 0..vals.len() {
        let (r, c, v) = (rows[k], cols[k], vals[k]);
        if r < 0 || c < 0 || r as usize >= n || c as usize >= n {
            return Err(format!(
                "{which}: entry ({r}, {c}) outside the {n} x {n} matrix"
            ));
        }
        if !v.is_finite() {
            return Err(format!(
                "{which}: entry ({r}, {c}) is {v}: values must be finite"
            ));
        }
        t.push(faer::sparse::Triplet::new(r as usize, c as usize, v));
    }
    faer::sparse::SparseColMat::try_new_from_triplets(n, n, &t)
        .map_err(|e| format!("{which}: {e:?}"))
}

/// `max |A - A^T| <= 1e-10 max |A|`, or an error naming `which`: the solver needs the
/// whole symmetric matrix (both triangles), as scipy holds it.
fn check_symmetric(which: &str, a: &faer::sparse::SparseColMat<usize, f64>) -> Result<(), String> {
    let r = a.as_ref();
    let mut entries = std::collections::HashMap::new();
    let mut big = 0.0f64;
    for j in 0..a.ncols() {
        for (i, v) in r.row_idx_of_col(j).zip(r.val_of_col(j)) {
            entries.insert((i, j), *v);
            big = big.max(v.abs());
        }
    }
    for (&(i, j), &v) in &entries {
        let w = entries.get(&(j, i)).copied().unwrap_or(0.0);
        if (v - w).abs() > 1e-10 * big {
            return Err(format!(
                "{which} is not symmetric: ({i}, {j}) = {v:e} but ({j}, {i}) = {w:e} (give both triangles)"
            ));
        }
    }
    Ok(())
}

/// The lowest `modes` modes of external matrices K and M, each as (rows, cols, values)
/// triplets of size n: `(frequencies_hz, vectors (modes, n), report_json)`.
#[pyfunction]
#[pyo3(signature = (n, k, m, modes, shift = None, tol = None, block = None))]
#[allow(clippy::type_complexity, clippy::too_many_arguments)] // (rows, cols, values) per matrix
fn eigen_matrices<'py>(
    py: Python<'py>,
    n: usize,
    k: (
        PyReadonlyArray1<'py, i64>,
        PyReadonlyArray1<'py, i64>,
        PyReadonlyArray1<'py, f64>,
    ),
    m: (
        PyReadonlyArray1<'py, i64>,
        PyReadonlyArray1<'py, i64>,
        PyReadonlyArray1<'py, f64>,
    ),
    modes: usize,
    shift: Option<f64>,
    tol: Option<f64>,
    block: Option<usize>,
) -> PyResult<Modes<'py, PyArray2<f64>>> {
    let kk = from_triplets("K", n, k.0.as_slice()?, k.1.as_slice()?, k.2.as_slice()?)
        .map_err(crate::error)?;
    let mm = from_triplets("M", n, m.0.as_slice()?, m.1.as_slice()?, m.2.as_slice()?)
        .map_err(crate::error)?;
    let opts = options(modes, shift, tol, block);
    let (freq, vectors, report) = interrupt::run(py, move |_| {
        check_symmetric("K", &kk)?;
        check_symmetric("M", &mm)?;
        let t0 = std::time::Instant::now();
        let (kk, mm) = fem::io::mtx::on_common_pattern(&kk, &mm).map_err(|e| e.to_string())?;
        let sol = fem::eigen::solve(&kk, &mm, &opts).map_err(|e| e.to_string())?;
        let rep = EigenReport::new(&sol, n, 0.0, t0.elapsed().as_secs_f64(), "as given");
        let v = &sol.vectors;
        let mut flat = Vec::with_capacity(v.ncols() * n);
        for c in 0..v.ncols() {
            flat.extend((0..n).map(|i| v[(i, c)]));
        }
        let vectors = Array2::from_shape_vec((v.ncols(), n), flat).map_err(|e| e.to_string())?;
        let json = serde_json::to_string(&rep).map_err(|e| e.to_string())?;
        Ok((
            rep.modes.iter().map(|m| m.frequency_hz).collect::<Vec<_>>(),
            vectors,
            json,
        ))
    })?;
    Ok((
        Array1::from_vec(freq).into_pyarray(py),
        vectors.into_pyarray(py),
        report,
    ))
}

/// TOML text of a JSON document (a Python dict through `json.dumps`): models, body files
/// and scenes built as dicts are read by the same TOML readers as files, with the same
/// errors.
#[pyfunction]
pub fn toml_from_json(json: &str) -> PyResult<String> {
    let mut v: serde_json::Value = serde_json::from_str(json).map_err(crate::error)?;
    drop_nulls(&mut v);
    let t: toml::Value = serde_json::from_value(v).map_err(crate::error)?;
    toml::to_string(&t).map_err(crate::error)
}

/// Removes the `null` members of objects (Python's None: the key absent, as TOML has no
/// null); a null inside an array stays and is an error.
fn drop_nulls(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|_, x| !x.is_null());
            m.values_mut().for_each(drop_nulls);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(drop_nulls),
        _ => {}
    }
}

/// A parameter's value as TOML; the error names the parameter `name`.
pub fn toml_value(name: &str, v: serde_json::Value) -> PyResult<toml::Value> {
    serde_json::from_value(v).map_err(|e| crate::error(format!("value of \"{name}\": {e}")))
}

/// The TOML text of a dict (through `json.dumps`, so only JSON values: numbers, strings,
/// booleans, lists, dicts).
pub fn toml_of_dict(d: &Bound<'_, PyAny>) -> PyResult<String> {
    toml_from_json(&json_of(d)?)
}

/// `json.dumps(v)` with numpy scalars and arrays as their values (`.tolist()`); NaN and
/// infinities are refused (TOML and the readers take finite numbers only).
pub fn json_of(v: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = v.py();
    let default = pyo3::types::PyCFunction::new_closure(py, None, None, |args, _kw| {
        let o = args.get_item(0)?;
        if o.hasattr("tolist")? {
            return Ok(o.call_method0("tolist")?.unbind());
        }
        let t = o.get_type().name()?.to_string();
        Err(crate::error(format!(
            "a {t} value: expected numbers, strings, booleans, lists and dicts"
        )))
    })?;
    let kw = pyo3::types::PyDict::new(py);
    kw.set_item("default", default)?;
    kw.set_item("allow_nan", false)?;
    let dumps = py.import("json")?.getattr("dumps")?;
    match dumps.call((v,), Some(&kw)) {
        Ok(s) => s.extract(),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) => Err(crate::error(
            "a value is NaN or infinite: every number must be finite",
        )),
        Err(e) => Err(e),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(eigen, m)?)?;
    m.add_function(wrap_pyfunction!(eigen_matrices, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    Ok(())
}
