//! The paper's procedure from Python: `procedure` (a procedure file, docs/procedure-file.md),
//! `pipeline` (the satellite, `cargo xtask pipeline`'s report), and the satellite's
//! panel body and scenes, to run or sweep one scene of it on its own.

use crate::interrupt;
use crate::scene::PyScene;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use xtask::satellite::{self, Config, Kind, PanelUse};

/// Runs the procedure of a procedure file into `out` (default `out/procedure/NAME`):
/// the reductions, `runs/`, `report.md`. Returns the output folder.
#[pyfunction(name = "procedure")]
#[pyo3(signature = (file, out = None, modes = None))]
fn run_procedure(
    py: Python<'_>,
    file: PathBuf,
    out: Option<PathBuf>,
    modes: Option<usize>,
) -> PyResult<PathBuf> {
    let args = flexmb_cli::procedure_cmd::ProcedureArgs { file, out, modes };
    interrupt::run(py, move |stop| {
        flexmb_cli::procedure_cmd::run_with_stop(args, stop).map_err(|e| e.to_string())
    })
}

/// The main job on the satellite (`cargo xtask pipeline`, docs/pipeline.md): writes
/// `out/report.md`, its plots, every run and the VTK series. Returns `out`.
#[pyfunction]
#[pyo3(signature = (out = PathBuf::from("out/pipeline"), mesh = "built-in".to_string(), modes = None, config = None, end_time = None))]
fn pipeline(
    py: Python<'_>,
    out: PathBuf,
    mesh: String,
    modes: Option<usize>,
    config: Option<PathBuf>,
    end_time: Option<f64>,
) -> PyResult<PathBuf> {
    if mesh != "built-in" && mesh != "gmsh" {
        return Err(crate::error(format!(
            "mesh = \"{mesh}\": expected \"built-in\" or \"gmsh\""
        )));
    }
    let args = xtask::pipeline::PipelineArgs {
        out: out.clone(),
        mesh,
        modes,
        config,
        end_time,
    };
    interrupt::run(py, move |stop| {
        xtask::pipeline::run_with_stop(args, stop).map_err(|e| e.to_string())?;
        Ok(out)
    })
}

fn config(path: Option<PathBuf>) -> Result<Config, String> {
    let p = path.unwrap_or_else(xtask::pipeline::default_config);
    Config::load(&p).map_err(|e| e.to_string())
}

/// The satellite's panel reduced with `modes` fixed-interface normal modes (its four
/// hinge fittings as interfaces R1..R4, no static modes; stress modes with the
/// configuration's `[stress]`) into `out/panel_normal.modal`
/// (cached by content, as the pipeline's reductions are). Returns the modal file.
#[pyfunction]
#[pyo3(signature = (out, modes, config = None, mesh = "built-in".to_string()))]
fn satellite_panel(
    py: Python<'_>,
    out: PathBuf,
    modes: usize,
    config: Option<PathBuf>,
    mesh: String,
) -> PyResult<PathBuf> {
    if mesh != "built-in" && mesh != "gmsh" {
        return Err(crate::error(format!(
            "mesh = \"{mesh}\": expected \"built-in\" or \"gmsh\""
        )));
    }
    interrupt::run(py, move |stop| {
        let c = config_and_check(config, modes)?;
        let model = c.dir.join(if mesh == "gmsh" {
            &c.panel.gmsh_model
        } else {
            &c.panel.model
        });
        let model = std::path::absolute(&model).map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&model).map_err(|e| format!("{}: {e}", model.display()))?;
        // With the configuration's `[stress]`, the stress modes of every element: its
        // flexible scenes recover the panels' stresses, as the pipeline's do.
        let stress = c.stress.as_ref().map(|_| "all");
        let body = ::procedure::body_file_with_stress(
            &model.display().to_string(),
            &satellite::interfaces(),
            modes,
            &[],
            stress,
        );
        let mut ws = ::procedure::Workspace::new(&out)
            .map_err(|e| e.to_string())?
            .with_stop(stop);
        ws.reduce("panel_normal", &body, &bytes, "satellite panel")
            .map_err(|e| e.to_string())?;
        Ok(out.join("panel_normal.modal"))
    })
}

fn config_and_check(path: Option<PathBuf>, modes: usize) -> Result<Config, String> {
    if modes == 0 {
        return Err("modes must be at least 1".into());
    }
    config(path)
}

/// How the panels enter a scene: the modal file (absolute), all its modes.
fn panel_use(modal: &Path, flexible: bool) -> Result<PanelUse, String> {
    let body = modes::modal_file::codec::read(modal).map_err(|e| e.to_string())?;
    let x = |name: &str| {
        body.interface(name).map(|i| i.position[0]).ok_or_else(|| {
            format!(
                "{}: no interface {name} (a satellite panel has R1..R4)",
                modal.display()
            )
        })
    };
    Ok(PanelUse {
        modal: std::path::absolute(modal)
            .map_err(|e| e.to_string())?
            .display()
            .to_string(),
        modes: mbd::scene::ModesSpec::Named("all".into()),
        flexible,
        implicit: None,
        mass: body.invariants.mass,
        root_x: x("R1")?,
        tip_x: x("R3")?,
    })
}

/// One satellite scene: `kind` "orbit" or "ground" (with `cable_length`, and `friction`
/// for Coulomb friction in the hinges and the turntable), the panels of `modal`
/// (flexible, or rigid with its mass properties), `end_time` (default the
/// configuration's).
#[pyfunction]
#[pyo3(signature = (kind, modal, cable_length = None, friction = None, flexible = true, end_time = None, config = None))]
#[allow(clippy::too_many_arguments)]
fn satellite_scene(
    kind: &str,
    modal: PathBuf,
    cable_length: Option<f64>,
    friction: Option<f64>,
    flexible: bool,
    end_time: Option<f64>,
    config: Option<PathBuf>,
) -> PyResult<PyScene> {
    let c = self::config(config).map_err(crate::error)?;
    let kind = match (kind, cable_length) {
        ("orbit", None) => Kind::Orbit,
        ("ground", Some(l)) if l > 0.0 => Kind::Ground {
            cable_length: l,
            friction,
        },
        ("ground", _) => return Err(crate::error(
            "kind \"ground\" needs cable_length > 0 (the anchors' height above the deployed tops)",
        )),
        ("orbit", Some(_)) => return Err(crate::error("kind \"orbit\" takes no cable_length")),
        (k, _) => {
            return Err(crate::error(format!(
                "kind \"{k}\": expected \"orbit\" or \"ground\""
            )))
        }
    };
    let p = panel_use(&modal, flexible).map_err(crate::error)?;
    let t = end_time.unwrap_or(c.simulation.end_time);
    Ok(PyScene {
        inner: satellite::scene(&c, kind, &p, t),
    })
}

/// Runs one procedure sweep case (flexmb_cli::sweep::run_procedure_case): the procedure
/// file at `path` with the values of `params_json` (`[[path, value], ...]`) set in that
/// order, into `cache`;
/// its row as JSON.
#[pyfunction]
fn run_procedure_case(
    py: Python<'_>,
    path: PathBuf,
    params_json: &str,
    cache: PathBuf,
) -> PyResult<String> {
    // `[[path, value], ...]`: the values are set in the order given.
    let pairs: Vec<(String, serde_json::Value)> =
        serde_json::from_str(params_json).map_err(crate::error)?;
    let mut params = Vec::new();
    for (k, v) in &pairs {
        params.push((k.clone(), crate::model::toml_value(k, v.clone())?));
    }
    let report: serde_json::Map<String, serde_json::Value> = pairs.into_iter().collect();
    interrupt::run(py, move |stop| {
        let row = flexmb_cli::sweep::run_procedure_case(&path, &params, &report, &cache, stop)
            .map_err(|e| e.to_string())?;
        Ok(row.to_string())
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_procedure, m)?)?;
    m.add_function(wrap_pyfunction!(run_procedure_case, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline, m)?)?;
    m.add_function(wrap_pyfunction!(satellite_panel, m)?)?;
    m.add_function(wrap_pyfunction!(satellite_scene, m)?)?;
    Ok(())
}
