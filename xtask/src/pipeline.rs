//! `cargo xtask pipeline`: the paper's procedure (its Fig. 2) on the satellite deployment
//! of `fixtures/satellite/satellite.toml`, each stage timed, everything into one folder:
//!
//! 1. panel mesh -> `fem` modes of the panel with its hinge nodes held;
//! 2. the modal body file with the fixed-interface normal modes (`modes`);
//! 3. the rigid run (panels as rigid bodies): the redundant hinge equations and the
//!    indeterminate reactions;
//! 4. the normal-modes-only flexible run;
//! 5. static-mode selection: every hinge pair's reaction components on its panel, ranked
//!    over the run; those above the threshold get constraint modes (the paper's Table 1);
//! 6. the convergence test on the number of normal modes (with the chosen static modes);
//! 7. the final runs: orbit and ground test (two cable lengths), rigid and flexible;
//! 8. `report.md` with tables and PNG plots, and a VTK series of the deployment.

use crate::plot::{lines, loglog, Series};
use crate::satellite::{self, Config, Kind, LoadCase, PanelUse, COMPONENTS};
use crate::util::{write_text, AnyResult};
use clap::Args;
use fem::analysis::{modal_analysis, EigenReport};
use fem::eigen::EigenOptions;
use fem::io::vtk;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct PipelineArgs {
    /// Output folder.
    #[arg(long, default_value = "out/pipeline")]
    pub out: PathBuf,
    /// Panel mesh: the built-in mesher or the gmsh mesh in fixtures/satellite.
    #[arg(long, value_parser = ["built-in", "gmsh"], default_value = "built-in")]
    pub mesh: String,
    /// Normal modes per panel (default: the configuration's `panel.normal_modes`).
    #[arg(long)]
    pub modes: Option<usize>,
    /// The satellite configuration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Simulated time of every run (default: the configuration's `simulation.end_time`).
    #[arg(long)]
    pub end_time: Option<f64>,
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/satellite")
}

/// A finished run in memory (and on disk under `runs/NAME/`).
pub struct Run {
    pub cols: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub summary: mbd::simulate::Summary,
}

impl Run {
    pub fn col(&self, name: &str) -> Vec<f64> {
        match self.cols.iter().position(|c| c == name) {
            Some(k) => self.rows.iter().map(|r| r[k]).collect(),
            None => vec![f64::NAN; self.rows.len()],
        }
    }
    fn time(&self) -> Vec<f64> {
        self.col("time")
    }
}

/// The content-hash cache of the expensive stages (reductions and runs). An entry's key is
/// the FNV-1a hash of everything its result depends on (the body file and the model and
/// mesh bytes; the scene text and the modal files it reads) and this build's version; the
/// entry also records the hashes of its output files, so a truncated or edited output is a
/// miss and is recomputed, never used.
#[derive(Default)]
pub(crate) struct Cache {
    hits: usize,
    misses: usize,
}

fn hash(parts: &[&[u8]]) -> u64 {
    let version = concat!(
        env!("CARGO_PKG_NAME"),
        " ",
        env!("CARGO_PKG_VERSION"),
        " cache 1"
    );
    let mut all: Vec<&[u8]> = vec![version.as_bytes()];
    all.extend_from_slice(parts);
    modes::modal_file::fnv1a64(&all)
}

fn file_hash(path: &Path) -> Option<u64> {
    std::fs::read(path)
        .ok()
        .map(|b| modes::modal_file::fnv1a64(&[&b]))
}

impl Cache {
    /// True if `meta` records `key` and every output still has its recorded hash.
    fn valid(&self, meta: &Path, key: u64, outputs: &[&Path]) -> bool {
        let Ok(text) = std::fs::read_to_string(meta) else {
            return false;
        };
        let mut words = text.split_whitespace();
        if words.next() != Some(format!("{key:016x}").as_str()) {
            return false;
        }
        outputs.iter().all(|o| match (words.next(), file_hash(o)) {
            (Some(w), Some(h)) => w == format!("{h:016x}"),
            _ => false,
        })
    }
    fn record(&self, meta: &Path, key: u64, outputs: &[&Path]) -> AnyResult<()> {
        let mut text = format!("{key:016x}");
        for o in outputs {
            text.push_str(&format!(
                " {:016x}",
                file_hash(o).ok_or("cache: an output vanished")?
            ));
        }
        write_text(meta, &text)
    }
}

/// Reads a cached run back.
fn load_run(rd: &Path) -> AnyResult<Run> {
    let csv = std::fs::read_to_string(rd.join("results.csv"))?;
    let mut lines = csv.lines();
    let cols: Vec<String> = lines
        .next()
        .ok_or("empty results.csv")?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for l in lines {
        let r: Result<Vec<f64>, _> = l.split(',').map(|x| x.parse::<f64>()).collect();
        let r = r?;
        if r.len() != cols.len() {
            return Err("results.csv: a short row".into());
        }
        rows.push(r);
    }
    let summary = serde_json::from_str(&std::fs::read_to_string(rd.join("summary.json"))?)?;
    Ok(Run {
        cols,
        rows,
        summary,
    })
}

/// A run's cache entry: its folder `dir/runs/NAME`, the key of its inputs (scene text,
/// the VTK flag, the bytes of the modal files it reads) and the outputs the key file
/// records the hashes of.
struct RunEntry {
    dir: PathBuf,
    key: u64,
    meta: PathBuf,
    outputs: Vec<PathBuf>,
}

impl RunEntry {
    fn new(
        dir: &Path,
        name: &str,
        text: &str,
        vtk_dir: Option<&Path>,
        deps: &[PathBuf],
    ) -> AnyResult<Self> {
        let rd = dir.join("runs").join(name);
        std::fs::create_dir_all(&rd)?;
        let dep_bytes: Vec<Vec<u8>> = deps
            .iter()
            .map(|d| std::fs::read(d).unwrap_or_default())
            .collect();
        let flag: &[u8] = if vtk_dir.is_some() { b"vtk" } else { b"" };
        let mut parts: Vec<&[u8]> = vec![text.as_bytes(), flag];
        parts.extend(dep_bytes.iter().map(|b| b.as_slice()));
        let mut outputs: Vec<PathBuf> = vec![rd.join("results.csv"), rd.join("summary.json")];
        outputs.extend(vtk_dir.map(|d| d.join("deployment.pvd")));
        Ok(Self {
            key: hash(&parts),
            meta: rd.join("cache.key"),
            dir: rd,
            outputs,
        })
    }

    /// The cached run if its key and every output's hash still match and it reads back;
    /// otherwise counts a miss and drops the stale key file.
    fn cached(&self, cache: &mut Cache) -> Option<Run> {
        let out_refs: Vec<&Path> = self.outputs.iter().map(PathBuf::as_path).collect();
        if cache.valid(&self.meta, self.key, &out_refs) {
            if let Ok(run) = load_run(&self.dir) {
                cache.hits += 1;
                return Some(run);
            }
        }
        cache.misses += 1;
        std::fs::remove_file(&self.meta).ok();
        None
    }
}

/// Runs a scene written into `dir/runs/name/scene.toml` (modal paths relative to `dir`),
/// or reads it back from the cache when neither the scene nor its modal files changed.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_scene(
    dir: &Path,
    name: &str,
    text: &str,
    vtk_dir: Option<&Path>,
    stage: &str,
    deps: &[PathBuf],
    cache: &mut Cache,
) -> AnyResult<Run> {
    let entry = RunEntry::new(dir, name, text, vtk_dir, deps)?;
    if let Some(run) = entry.cached(cache) {
        return Ok(run);
    }
    let (rd, meta, key) = (&entry.dir, &entry.meta, entry.key);
    let out_refs: Vec<&Path> = entry.outputs.iter().map(PathBuf::as_path).collect();
    let path = dir.join(format!("{name}.scene.toml"));
    write_text(&path, text)?;
    write_text(&rd.join("scene.toml"), text)?;
    let ctx = |e: &dyn std::fmt::Display| format!("stage \"{stage}\", run {name}: {e}");
    let scene = mbd::scene::Scene::from_file(&path).map_err(|e| ctx(&e))?;
    let (model, init) = scene
        .build(&path.display().to_string())
        .map_err(|e| ctx(&e))?;
    let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
    let cols = mbd::simulate::columns(&model);
    let mut series = match vtk_dir {
        Some(d) if !model.flexible.is_empty() => {
            Some(crate::vtk_series::VtkSeries::new(&model, &cols, d)?)
        }
        _ => None,
    };
    let mut rows = Vec::new();
    let mut vtk_err = None;
    let summary = mbd::simulate::run(&model, &init, &settings, &mut |r| {
        if let Some(s) = series.as_mut() {
            // Every tenth output row: enough to animate, a fraction of the bytes.
            if rows.len() % 10 == 0 {
                if let Err(e) = s.write_row(&model, r) {
                    vtk_err.get_or_insert(e.to_string());
                }
            }
        }
        rows.push(r.to_vec());
        Ok(())
    })
    .map_err(|e| ctx(&e))?;
    if let Some(e) = vtk_err {
        return Err(ctx(&e).into());
    }
    if let Some(s) = &series {
        s.finish()?;
    }
    std::fs::remove_file(&path).ok();
    let mut csv = cols.join(",");
    csv.push('\n');
    for r in &rows {
        csv.push_str(
            &r.iter()
                .map(|v| format!("{v:.9e}"))
                .collect::<Vec<_>>()
                .join(","),
        );
        csv.push('\n');
    }
    write_text(&rd.join("results.csv"), &csv)?;
    write_text(
        &rd.join("summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    cache.record(meta, key, &out_refs)?;
    Ok(Run {
        cols,
        rows,
        summary,
    })
}

/// `run_scene` for a scene another run of this pipeline (`source`, same text and
/// modal files) has already simulated: its results are copied under `name` and the VTK
/// series written from its output rows, instead of simulating again. Cached and checked
/// like a run.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reuse_run(
    dir: &Path,
    source: &str,
    name: &str,
    text: &str,
    vtk_dir: Option<&Path>,
    stage: &str,
    deps: &[PathBuf],
    cache: &mut Cache,
) -> AnyResult<Run> {
    let src = dir.join("runs").join(source);
    let same = std::fs::read_to_string(src.join("scene.toml")).is_ok_and(|t| t == text);
    let Ok(run) = load_run(&src).and_then(|r| if same { Ok(r) } else { Err("".into()) }) else {
        return run_scene(dir, name, text, vtk_dir, stage, deps, cache);
    };
    let entry = RunEntry::new(dir, name, text, vtk_dir, deps)?;
    if let Some(run) = entry.cached(cache) {
        return Ok(run);
    }
    let (rd, meta, key) = (&entry.dir, &entry.meta, entry.key);
    let out_refs: Vec<&Path> = entry.outputs.iter().map(PathBuf::as_path).collect();
    write_text(&rd.join("scene.toml"), text)?;
    for f in ["results.csv", "summary.json"] {
        let bytes = std::fs::read(src.join(f))?;
        let tmp = rd.join(format!("{f}.tmp"));
        std::fs::write(&tmp, bytes)?;
        std::fs::rename(&tmp, rd.join(f))?;
    }
    if let Some(d) = vtk_dir {
        let ctx = |e: &dyn std::fmt::Display| format!("stage \"{stage}\", run {name}: {e}");
        // The model is rebuilt from the scene (its modal paths are relative to `dir`).
        let path = dir.join(format!("{name}.scene.toml"));
        write_text(&path, text)?;
        let built = mbd::scene::Scene::from_file(&path)
            .map_err(|e| ctx(&e))
            .and_then(|scene| {
                scene
                    .build(&path.display().to_string())
                    .map_err(|e| ctx(&e))
            });
        std::fs::remove_file(&path).ok();
        let (model, _) = built?;
        if !model.flexible.is_empty() {
            let mut series = crate::vtk_series::VtkSeries::new(&model, &run.cols, d)?;
            // Every tenth output row, as a streamed run writes it.
            for row in run.rows.iter().step_by(10) {
                series.write_row(&model, row)?;
            }
            series.finish()?;
        }
    }
    cache.record(meta, key, &out_refs)?;
    Ok(run)
}

/// The main body's yaw (rotation about world z, degrees) from its Euler parameters.
pub(crate) fn yaw(run: &Run) -> Vec<f64> {
    let (e0, e1, e2, e3) = (
        run.col("main.e0"),
        run.col("main.e1"),
        run.col("main.e2"),
        run.col("main.e3"),
    );
    (0..e0.len())
        .map(|i| {
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                e0[i], e1[i], e2[i], e3[i],
            ));
            q.euler_angles().2.to_degrees()
        })
        .collect()
}

/// The reaction of a hinge pair on its panel (body2), in the panel's axes (FE x span,
/// FE y hinge line, FE z normal): `[X, Y, Z, RX, RY, RZ]` per output row.
pub(crate) fn pair_on_panel(run: &Run, wing: &str, fold: usize) -> Vec<[f64; 6]> {
    let g = format!(
        "{}+{}",
        satellite::hinge_name(wing, fold, 0),
        satellite::hinge_name(wing, fold, 1)
    );
    let panel = if fold == 1 {
        format!("panel1_{wing}")
    } else {
        format!("panel2_{wing}")
    };
    joint_on_panel(run, &g, &panel)
}

/// A joint's (or joint group's) reaction on `panel` (its body 2), in the panel's axes:
/// [X, Y, Z, RX, RY, RZ] per output row; NaN where a component is indeterminate.
pub(crate) fn joint_on_panel(run: &Run, g: &str, panel: &str) -> Vec<[f64; 6]> {
    let f: Vec<Vec<f64>> = ["fx", "fy", "fz", "tx", "ty", "tz"]
        .iter()
        .map(|c| run.col(&format!("{g}.{c}")))
        .collect();
    let e: Vec<Vec<f64>> = ["e0", "e1", "e2", "e3"]
        .iter()
        .map(|c| run.col(&format!("{panel}.{c}")))
        .collect();
    (0..run.rows.len())
        .map(|i| {
            let a = mbd::kinematics::rotation(
                &nalgebra::Vector4::new(e[0][i], e[1][i], e[2][i], e[3][i]).normalize(),
            );
            let fb = to_axes(&a, [f[0][i], f[1][i], f[2][i]]);
            let tb = to_axes(&a, [f[3][i], f[4][i], f[5][i]]);
            [fb[0], fb[1], fb[2], tb[0], tb[1], tb[2]]
        })
        .collect()
}

/// One simulation of the pipeline: run name, scene text, VTK folder, the files it reads.
pub(crate) struct Job {
    pub name: String,
    pub text: String,
    pub vtk: Option<PathBuf>,
    pub deps: Vec<PathBuf>,
}

/// Runs independent jobs on the machine's cores (each simulation is sequential) and
/// returns their runs in the jobs' order; the first failure, by job order, is the error.
pub(crate) fn run_jobs(
    dir: &Path,
    jobs: Vec<Job>,
    stage: &str,
    cache: &mut Cache,
) -> AnyResult<Vec<Run>> {
    use rayon::prelude::*;
    let results: Vec<(Result<Run, String>, Cache)> = jobs
        .par_iter()
        .with_max_len(1)
        .map(|j| {
            let mut c = Cache::default();
            let r = run_scene(
                dir,
                &j.name,
                &j.text,
                j.vtk.as_deref(),
                stage,
                &j.deps,
                &mut c,
            )
            .map_err(|e| e.to_string());
            (r, c)
        })
        .collect();
    let mut runs = Vec::new();
    for (r, c) in results {
        cache.hits += c.hits;
        cache.misses += c.misses;
        runs.push(r?);
    }
    Ok(runs)
}

/// `A^T x` where some world components of x may be indeterminate (NaN): a body-axis
/// component is NaN only if an indeterminate one enters it with a weight above 1e-3.
/// The deformed panel's frame tilts against the hinge axis by 1e-6 to 1e-5 rad; the
/// indeterminate axial split would leak into its span and normal components by that
/// fraction, and is left out of them (the solver's own split, multiplier 0 on the
/// dependent row, is what they contain).
fn to_axes(a: &nalgebra::Matrix3<f64>, x: [f64; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        for (l, &xl) in x.iter().enumerate() {
            let w = a[(l, k)];
            if xl.is_finite() {
                *o += w * xl;
            } else if w.abs() > 1e-3 {
                *o = f64::NAN;
            }
        }
    }
    out
}

/// The scene's `modes` value for a body: every mode at or below `cutoff` Hz, and how many
/// were left out.
pub(crate) fn modes_below(body: &modes::modal_file::ModalBody, cutoff: f64) -> (String, usize) {
    let kept: Vec<String> = body
        .modes
        .iter()
        .enumerate()
        .filter(|(_, m)| m.frequency_hz <= cutoff)
        .map(|(k, _)| (k + 1).to_string())
        .collect();
    let dropped = body.modes.len() - kept.len();
    if dropped == 0 {
        ("\"all\"".into(), 0)
    } else {
        (format!("[{}]", kept.join(", ")), dropped)
    }
}

fn peak(v: &[f64]) -> f64 {
    v.iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Relative difference of two histories: max |a - b| / max |b|.
pub(crate) fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let d = (0..n).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    d / peak(b).max(1e-300)
}

struct Stage {
    name: &'static str,
    seconds: f64,
}

pub fn run(a: PipelineArgs) -> AnyResult<()> {
    let t_total = Instant::now();
    let config_path = a
        .config
        .clone()
        .unwrap_or_else(|| fixtures().join("satellite.toml"));
    let cfg = Config::load(&config_path)?;
    let out = &a.out;
    std::fs::create_dir_all(out)?;
    let normal = a.modes.unwrap_or(cfg.panel.normal_modes);
    if normal == 0 {
        return Err("--modes must be at least 1".into());
    }
    let end_time = a.end_time.unwrap_or(cfg.simulation.end_time);
    let model_file = cfg.dir.join(if a.mesh == "gmsh" {
        &cfg.panel.gmsh_model
    } else {
        &cfg.panel.model
    });
    let names = [
        "panel modes (fem)",
        "modal body, normal modes",
        "rigid run",
        "normal-modes run",
        "static-mode selection",
        "convergence test",
        "final runs",
        "report",
    ];
    let bar = ProgressBar::new(names.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").unwrap());
    let mut stages: Vec<Stage> = Vec::new();
    let mut md = String::new();
    let stage_err = |name: &str, e: &dyn std::fmt::Display| format!("stage \"{name}\": {e}");

    // 1. Panel modes (fem), hinge nodes held.
    bar.set_message(names[0]);
    let t = Instant::now();
    let mut model = fem::Model::from_file(&model_file).map_err(|e| stage_err(names[0], &e))?;
    for set in ["r1", "r2", "r3", "r4"] {
        let nodes = model
            .mesh
            .node_sets
            .get(set)
            .ok_or_else(|| {
                stage_err(
                    names[0],
                    &format!(
                        "{}: node set \"{set}\" missing (the four hinge nodes r1..r4)",
                        model_file.display()
                    ),
                )
            })?
            .clone();
        for n in nodes {
            for q in 0..6 {
                model.fixed[6 * n + q] = true;
            }
        }
    }
    let opts = EigenOptions {
        modes: normal,
        ..Default::default()
    };
    let r = modal_analysis(&model, &opts).map_err(|e| stage_err(names[0], &e))?;
    let report = EigenReport::new(
        &r.solution,
        r.system.dofs.free,
        r.assembly_s,
        r.total_s,
        &model.units,
    );
    write_text(
        &out.join("panel_modes.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    write_text(&out.join("panel_modes.csv"), &report.to_csv())?;
    let mut entries = Vec::new();
    for c in 0..r.solution.vectors.ncols().min(10) {
        let col: Vec<f64> = (0..r.solution.vectors.nrows())
            .map(|i| r.solution.vectors[(i, c)])
            .collect();
        let full = r.system.dofs.expand(&col);
        let name = format!("mode_{:03}.vtu", c + 1);
        vtk::write_vtu(
            &out.join("vtk").join(&name),
            &model.mesh,
            &[vtk::NodalField {
                name: "mode".into(),
                values: &full,
            }],
        )?;
        entries.push(((c + 1) as f64, name));
    }
    vtk::write_pvd(&out.join("vtk/modes.pvd"), &entries)?;
    stages.push(Stage {
        name: names[0],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 2. The modal body with the fixed-interface normal modes.
    bar.set_message(names[1]);
    let t = Instant::now();
    let model_rel = std::path::absolute(&model_file)?;
    // The model's bytes and its mesh file's, for the cache keys.
    let mut model_bytes = std::fs::read(&model_file)?;
    let mesh_file = std::str::from_utf8(&model_bytes)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("mesh")?.get("file")?.as_str().map(str::to_string));
    if let Some(f) = mesh_file {
        let dir = model_file.parent().unwrap_or(Path::new("."));
        model_bytes.extend(std::fs::read(dir.join(f)).unwrap_or_default());
    }
    let mut cache = Cache::default();
    let reduce = |name: &str,
                  n: usize,
                  cases: &[LoadCase],
                  stage: &str,
                  cache: &mut Cache|
     -> AnyResult<modes::modal_file::ModalBody> {
        let body = satellite::body_file(&model_rel.display().to_string(), n, cases);
        let path = out.join(format!("{name}.body.toml"));
        let modal = out.join(format!("{name}.modal"));
        let meta = out.join(format!("{name}.modal.key"));
        let key = hash(&[body.as_bytes(), &model_bytes]);
        if cache.valid(&meta, key, &[&modal]) {
            // The codec checks the magic, version and checksum too.
            if let Ok(b) = modes::modal_file::codec::read(&modal) {
                cache.hits += 1;
                return Ok(b);
            }
        }
        cache.misses += 1;
        std::fs::remove_file(&meta).ok();
        write_text(&path, &body)?;
        let spec = modes::BodySpec::from_file(&path).map_err(|e| stage_err(stage, &e))?;
        let r = modes::reduce(&spec).map_err(|e| stage_err(stage, &e))?;
        modes::modal_file::codec::write(&modal, &r.body).map_err(|e| stage_err(stage, &e))?;
        cache.record(&meta, key, &[&modal])?;
        Ok(r.body)
    };
    let normal_body = reduce("panel_normal", normal, &[], names[1], &mut cache)?;
    let cutoff = cfg.pipeline.frequency_cutoff;
    let (normal_sel, normal_cut) = modes_below(&normal_body, cutoff);
    let panel_mass = normal_body.invariants.mass;
    stages.push(Stage {
        name: names[1],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    let itf_x = |name: &str| {
        normal_body
            .interface(name)
            .map(|i| i.position[0])
            .ok_or_else(|| stage_err(names[1], &format!("the panel body has no interface {name}")))
    };
    let (root_x, tip_x) = (itf_x("R1")?, itf_x("R3")?);
    let use_modal = |modal: &str, modes: &str, flexible: bool| PanelUse {
        modal: modal.into(),
        modes: modes.into(),
        flexible,
        implicit: None,
        mass: panel_mass,
        root_x,
        tip_x,
    };

    // 3. Rigid run.
    bar.set_message(names[2]);
    let t = Instant::now();
    let rigid = run_scene(
        out,
        "orbit_rigid",
        &satellite::scene(
            &cfg,
            Kind::Orbit,
            &use_modal("panel_normal.modal", "\"all\"", false),
            end_time,
        ),
        None,
        names[2],
        &[out.join("panel_normal.modal")],
        &mut cache,
    )?;
    check_latches(&rigid, names[2], end_time)?;
    stages.push(Stage {
        name: names[2],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 4. Normal-modes-only flexible run.
    bar.set_message(names[3]);
    let t = Instant::now();
    let normal_run = run_scene(
        out,
        "orbit_normal",
        &satellite::scene(
            &cfg,
            Kind::Orbit,
            &use_modal("panel_normal.modal", &normal_sel, true),
            end_time,
        ),
        None,
        names[3],
        &[out.join("panel_normal.modal")],
        &mut cache,
    )?;
    check_latches(&normal_run, names[3], end_time)?;
    stages.push(Stage {
        name: names[3],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 5. Static-mode selection: peak of each pair's reaction components on its panel.
    bar.set_message(names[4]);
    let t = Instant::now();
    let mut peaks: Vec<(String, &str, [f64; 6])> = Vec::new(); // (pair, edge, peaks)
    for wing in ["a", "b"] {
        for fold in [1usize, 2] {
            let r = pair_on_panel(&normal_run, wing, fold);
            let mut p = [0.0f64; 6];
            for c in 0..6 {
                p[c] = peak(&r.iter().map(|x| x[c]).collect::<Vec<_>>());
            }
            peaks.push((
                format!(
                    "{}+{}",
                    satellite::hinge_name(wing, fold, 0),
                    satellite::hinge_name(wing, fold, 1)
                ),
                "root",
                p,
            ));
        }
    }
    // Forces and moments ranked separately (different units); RY is the hinge axis (the
    // RSDA's, not a reaction).
    let fmax = peaks
        .iter()
        .flat_map(|p| p.2[..3].iter().copied())
        .fold(0.0f64, f64::max);
    let mmax = peaks
        .iter()
        .flat_map(|p| [p.2[3], p.2[5]])
        .fold(0.0f64, f64::max);
    let th = cfg.pipeline.static_threshold;
    let mut chosen: Vec<usize> = Vec::new();
    for c in [0usize, 1, 2, 3, 5] {
        let scale = if c < 3 { fmax } else { mmax };
        if peaks.iter().any(|p| p.2[c] >= th * scale && scale > 0.0) {
            chosen.push(c);
        }
    }
    // Table-1 cases: per chosen component, a unit displacement at each hinge node of each
    // edge, every other hinge DOF held (see `table1_cases` for why RY is held too).
    let cases = satellite::table1_cases(&chosen);
    // The modal file with the chosen static modes beside the normal ones.
    let static_body = reduce("panel_static", normal, &cases, names[4], &mut cache)?;
    let static_kept = static_body.modes.len().saturating_sub(normal);
    let static_max_hz = static_body
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    stages.push(Stage {
        name: names[4],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 6. Convergence test on the number of normal modes, each with the chosen static
    // modes: the paper's step 5. The static modes reach kHz (in-plane, thin skins), so
    // these runs use the error-controlled implicit integrator, whose L-stability damps
    // what it does not resolve; the runs are independent and share the cores.
    bar.set_message(names[5]);
    let t = Instant::now();
    let implicit = satellite::Implicit {
        rtol: cfg.pipeline.static_rtol,
        atol: cfg.pipeline.static_atol,
        max_step: cfg.pipeline.static_max_step,
    };
    let with_static = |modal: &str| PanelUse {
        implicit: Some(implicit),
        ..use_modal(modal, "\"all\"", true)
    };
    let mut counts: Vec<usize> = cfg
        .pipeline
        .convergence_modes
        .iter()
        .copied()
        .filter(|&n| n <= normal)
        .collect();
    if !counts.contains(&normal) {
        counts.push(normal);
    }
    counts.sort_unstable();
    counts.dedup();
    let static_file = |n: usize| {
        // The largest set is stage 5's file: same name and content, so the cache serves it.
        if n == normal {
            "panel_static".to_string()
        } else {
            format!("panel_s{n}")
        }
    };
    let mut jobs = Vec::new();
    let mut simulated = Vec::new();
    for &n in &counts {
        let name = static_file(n);
        let body = reduce(&name, n, &cases, names[5], &mut cache)?;
        simulated.push(body.modes.len());
        jobs.push(Job {
            name: format!("orbit_s{n}"),
            text: satellite::scene(
                &cfg,
                Kind::Orbit,
                &with_static(&format!("{name}.modal")),
                end_time,
            ),
            vtk: None,
            deps: vec![out.join(format!("{name}.modal"))],
        });
    }
    // The largest first: it is the longest, and the others fill the other core.
    jobs.reverse();
    let mut conv_runs = run_jobs(out, jobs, names[5], &mut cache)?;
    conv_runs.reverse();
    let conv: Vec<(usize, usize, Run)> = counts
        .iter()
        .zip(&simulated)
        .zip(conv_runs)
        .map(|((&n, &m), r)| (n, m, r))
        .collect();
    let reference = &conv.last().unwrap().2;
    let ref_yaw = yaw(reference);
    // With static modes each hinge's reaction is determinate in the chosen components:
    // the error is measured on the first hinge alone (h10_a), or on its pair where a
    // component stayed indeterminate.
    let first_hinge = satellite::hinge_name("a", 1, 0);
    let ref_hinge = joint_on_panel(reference, &first_hinge, "panel1_a");
    let ref_pair = pair_on_panel(reference, "a", 1);
    let metric = |run: &Run| -> (f64, f64) {
        let y = yaw(run);
        let h = joint_on_panel(run, &first_hinge, "panel1_a");
        let p = pair_on_panel(run, "a", 1);
        let mut e = 0.0f64;
        for &c in &chosen {
            let determinate = ref_hinge.iter().all(|x| x[c].is_finite());
            let (mine, theirs) = if determinate {
                (&h, &ref_hinge)
            } else {
                (&p, &ref_pair)
            };
            let a: Vec<f64> = mine.iter().map(|x| x[c]).collect();
            let b: Vec<f64> = theirs.iter().map(|x| x[c]).collect();
            e = e.max(rel_diff(&a, &b));
        }
        (e, rel_diff(&y, &ref_yaw))
    };
    let conv_rows: Vec<(usize, usize, f64, f64, f64, usize)> = conv
        .iter()
        .map(|(n, m, r)| {
            let (er, ey) = metric(r);
            (*n, *m, er, ey, r.summary.wall_s, r.summary.steps)
        })
        .collect();
    let hinge_determinate: Vec<&str> = chosen
        .iter()
        .filter(|&&c| ref_hinge.iter().all(|x| x[c].is_finite()))
        .map(|&c| COMPONENTS[c])
        .collect();
    let tol = cfg.pipeline.convergence_tolerance;
    let picked = conv_rows
        .iter()
        .find(|r| r.2 <= tol && r.3 <= tol)
        .map(|r| r.0)
        .unwrap_or(normal);
    stages.push(Stage {
        name: names[5],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 7. Final runs: the picked set with its static modes (the orthonormalised file),
    // orbit and ground test, flexible and rigid.
    bar.set_message(names[6]);
    let t = Instant::now();
    let final_modal = format!("{}.modal", static_file(picked));
    let final_body = conv
        .iter()
        .find(|c| c.0 == picked)
        .map(|c| c.1)
        .unwrap_or(0);
    let final_deps = vec![out.join(&final_modal)];
    // The flexible orbit run of the picked set is the convergence test's run of it: its
    // results are reused, with the VTK series written from them.
    let orbit = reuse_run(
        out,
        &format!("orbit_s{picked}"),
        "orbit_final",
        &satellite::scene(&cfg, Kind::Orbit, &with_static(&final_modal), end_time),
        Some(&out.join("vtk/deployment")),
        names[6],
        &final_deps,
        &mut cache,
    )?;
    check_latches(&orbit, names[6], end_time)?;
    let mut jobs = Vec::new();
    let mut tags = Vec::new();
    for &len in &cfg.ground_test.cable_lengths {
        let k = Kind::Ground { cable_length: len };
        let tag = format!("{:.0}m", len * 0.0254);
        jobs.push(Job {
            name: format!("ground_{tag}"),
            text: satellite::scene(&cfg, k, &with_static(&final_modal), end_time),
            vtk: None,
            deps: final_deps.clone(),
        });
        jobs.push(Job {
            name: format!("ground_{tag}_rigid"),
            text: satellite::scene(
                &cfg,
                k,
                &use_modal(&final_modal, "\"all\"", false),
                end_time,
            ),
            vtk: None,
            deps: final_deps.clone(),
        });
        tags.push((len, tag));
    }
    let mut finals = run_jobs(out, jobs, names[6], &mut cache)?.into_iter();
    let mut ground = Vec::new();
    for (len, tag) in tags {
        let flex = finals.next().expect("ground run");
        check_latches(&flex, names[6], end_time)?;
        let rig = finals.next().expect("rigid ground run");
        ground.push((len, tag, flex, rig));
    }
    stages.push(Stage {
        name: names[6],
        seconds: t.elapsed().as_secs_f64(),
    });
    bar.inc(1);

    // 8. Report.
    bar.set_message(names[7]);
    let t = Instant::now();
    md.push_str("# flexmb pipeline report: satellite solar-array deployment\n\n");
    md.push_str(&format!("Configuration: `{}` (every assumed value, with its reason: `fixtures/satellite/README.md`). Panel model: `{}` ({} nodes, {} elements, {} free DOFs with the hinge nodes held, units {}). Simulated time {end_time} s per run.\n\n", config_path.display(), model_file.display(), model.mesh.nodes.len(), model.mesh.elements.len(), report.dofs, model.units));
    md.push_str("## 1. Panel modes (hinge nodes held)\n\n| mode | frequency Hz | residual |\n|---:|---:|---:|\n");
    for (i, m) in report.modes.iter().take(10).enumerate() {
        md.push_str(&format!(
            "| {} | {:.3} | {:.1e} |\n",
            i + 1,
            m.frequency_hz,
            m.residual
        ));
    }
    if let Some(st) = &report.sturm {
        md.push_str(&format!(
            "\nSturm check: {} eigenvalues below {:.4e}, {} returned ({}).\n",
            st.below,
            st.tau,
            st.returned,
            if st.ok { "complete" } else { "MISMATCH" }
        ));
    }
    md.push_str("\nThe paper reports panel modes at 53.0 and 61.5 Hz without the panel's size, hinge positions or boundary conditions. With the reading of Table A1 stated in the README (skin moduli in MPa, core shear moduli in lb/in^2) and the panel held at its four hinge nodes, this model's frequencies are the ones above; nothing was tuned towards the paper's.\n\n");
    md.push_str(&format!("## 2. Modal body, normal modes\n\n{} fixed-interface modes, {:.3} to {:.3} Hz; panel mass {:.5} lbf s^2/in ({:.2} lb). The normal-modes run of stage 4 (explicit dopri5, whose step the highest mode bounds) keeps the modes at or below {cutoff} Hz (`[pipeline] frequency_cutoff`): {} of the normal modes are left out there. The runs with static modes (stages 6 and 7) keep every mode.\n\n", normal_body.modes.len(), normal_body.modes[0].frequency_hz, normal_body.modes.last().unwrap().frequency_hz, panel_mass, panel_mass * satellite::G, normal_cut));
    md.push_str("## 3. Rigid run\n\n");
    md.push_str(&format!("{} redundant hinge equations: {}.\n\nIndeterminate reactions (reported NaN in results.csv; each pair's total, `J1+J2.*`, is determinate): {}.\n\n{} steps, {:.2} s, {} latch events.\n\n", rigid.summary.redundant_constraints.len(), rigid.summary.redundant_constraints.join(", "), rigid.summary.indeterminate_joints.join(", "), rigid.summary.steps, rigid.summary.wall_s, rigid.summary.events.len()));
    md.push_str("## 4. Normal-modes run\n\n");
    md.push_str(&format!("{} redundant equations ({}): with fixed-interface modes the hinge nodes do not deform, so every coaxial pair stays as redundant as on rigid bodies. {} steps, {:.2} s.\n\n", normal_run.summary.redundant_constraints.len(), if normal_run.summary.redundant_constraints.is_empty() { "none".to_string() } else { "the same pairs".to_string() }, normal_run.summary.steps, normal_run.summary.wall_s));
    md.push_str("## 5. Static-mode selection\n\nPeak reaction of each hinge pair on its panel over the normal-modes run, panel axes (X span, Y hinge line, Z normal; RY is the hinge axis, carried by the spring):\n\n| pair | X lbf | Y lbf | Z lbf | RX lbf in | RZ lbf in |\n|---|---:|---:|---:|---:|---:|\n");
    for (name, _, p) in &peaks {
        md.push_str(&format!(
            "| {name} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |\n",
            p[0], p[1], p[2], p[3], p[5]
        ));
    }
    md.push_str(&format!("\nThreshold: {:.0}% of the largest force ({:.3e} lbf) or moment ({:.3e} lbf in) peak. Chosen components: {}.\n\nLoad cases (the paper's Table 1 form; 1 = unit, 0 = fixed, free; interfaces not listed are fixed):\n\n| case | interface | X | Y | Z | RX | RY | RZ |\n|---|---|---|---|---|---|---|---|\n", th * 100.0, fmax, mmax, chosen.iter().map(|&c| COMPONENTS[c]).collect::<Vec<_>>().join(", ")));
    for (k, c) in cases.iter().enumerate() {
        for (i, (itf, row)) in c.rows.iter().enumerate() {
            let cells: Vec<&str> = row
                .iter()
                .map(|x| match *x {
                    "unit" => "1",
                    "fixed" => "0",
                    _ => "free",
                })
                .collect();
            md.push_str(&format!(
                "| {} | {itf} | {} |\n",
                if i == 0 {
                    (k + 1).to_string()
                } else {
                    String::new()
                },
                cells.join(" | ")
            ));
        }
    }
    md.push_str(&format!("\nThe `[[static_mode]]` tables are in `panel_static.body.toml`, the modal file `panel_static.modal`. In the floating frame the rigid-body motions these cases span (a unit at all four nodes is a translation) are removed by the orthonormalisation: {} cases leave {} static modes beside the {normal} normal ones; the stiffest reaches {static_max_hz:.0} Hz.\n\nThese runs (stages 6 and 7) use `integrator = \"sdirk2\"` with `adaptive = true` (rtol {:e}, atol {:e}, max_step {} s; `[pipeline] static_*`): the static modes are too stiff for the explicit method (about 1e5 steps per simulated second), and the L-stable implicit method damps what its step does not resolve. With them the hinge equations of each panel are no longer redundant in {}: each hinge's reaction in those components is determinate, not only its pair's. The components without a static mode stay indeterminate (NaN in `results.csv`, listed in `summary.json`).\n\n", cases.len(), static_kept, implicit.rtol, implicit.atol, implicit.max_step, if hinge_determinate.is_empty() { "no component".to_string() } else { hinge_determinate.join(", ") }));
    md.push_str("## 6. Convergence on the number of normal modes\n\nEach set with the chosen static modes, orthonormalised together (the paper's step 5). Error against the largest set: the reaction of the first hinge h10_a on panel1_a in the chosen components (its pair h10_a+h11_a where a component stays indeterminate), and the main-body yaw; max difference over the run relative to the reference's peak. Wall time: the simulation alone.\n\n| normal modes | static modes | modes simulated | reaction error | yaw error | steps | wall s |\n|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &conv_rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {} | {:.2} |\n",
            r.0,
            r.1.saturating_sub(r.0),
            r.1,
            r.2,
            r.3,
            r.5,
            r.4
        ));
    }
    md.push_str(&format!("\nPicked: {picked} normal modes with the static modes ({final_body} modes simulated per panel, `{final_modal}`), the smallest set within {:.0}% of the reference in both.\n\n", tol * 100.0));
    md.push_str("## 7. Final runs\n\nFlexible runs: the picked set with its static modes; rigid runs: the same file with `flexibility = false`. The hinge h10_a alone is indeterminate on rigid panels (shown as NaN).\n\n| run | steps | wall s | latch events | redundant equations | max violation | peak pair reaction X on panel1_a lbf | peak h10_a reaction X lbf | final yaw deg |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    let mut row = |name: &str, r: &Run| {
        let p = pair_on_panel(r, "a", 1);
        let h = joint_on_panel(r, &first_hinge, "panel1_a");
        let hx: Vec<f64> = h.iter().map(|x| x[0]).collect();
        let y = yaw(r);
        md.push_str(&format!(
            "| {name} | {} | {:.2} | {} | {} | {:.1e} | {:.3e} | {} | {:.4} |\n",
            r.summary.steps,
            r.summary.wall_s,
            r.summary.events.len(),
            r.summary.redundant_constraints.len(),
            r.summary.max_constraint_violation,
            peak(&p.iter().map(|x| x[0]).collect::<Vec<_>>()),
            if hx.iter().all(|v| v.is_finite()) {
                format!("{:.3e}", peak(&hx))
            } else {
                "NaN".to_string()
            },
            y.last().copied().unwrap_or(f64::NAN)
        ));
    };
    row("orbit, rigid", &rigid);
    row("orbit, flexible", &orbit);
    for (_, tag, f, r) in &ground {
        row(&format!("ground test {tag}, flexible"), f);
        row(&format!("ground test {tag}, rigid"), r);
    }
    md.push_str("\nLatch events (orbit, flexible):\n\n| time s | joint | peak reaction lbf |\n|---:|---|---:|\n");
    for e in &orbit.summary.events {
        md.push_str(&format!(
            "| {:.4} | {} | {:.3e} |\n",
            e.time, e.joint, e.peak_reaction
        ));
    }
    // Plots.
    let ts = |r: &Run, v: &[f64]| -> Vec<(f64, f64)> {
        r.time().into_iter().zip(v.iter().copied()).collect()
    };
    let events: Vec<f64> = orbit.summary.events.iter().map(|e| e.time).collect();
    for (c, file, label) in [
        (0usize, "reaction_x.png", "X (span) force lbf"),
        (1, "reaction_y.png", "Y (hinge line) force lbf"),
        (3, "reaction_torque.png", "RX torque lbf in"),
    ] {
        let pr = pair_on_panel(&rigid, "a", 1);
        let pf = pair_on_panel(&orbit, "a", 1);
        let hf = joint_on_panel(&orbit, &first_hinge, "panel1_a");
        let mut series = vec![
            Series {
                label: "pair, rigid".into(),
                points: ts(&rigid, &pr.iter().map(|x| x[c]).collect::<Vec<_>>()),
            },
            Series {
                label: "pair, flexible".into(),
                points: ts(&orbit, &pf.iter().map(|x| x[c]).collect::<Vec<_>>()),
            },
        ];
        // The single hinge where the static modes make it determinate.
        if hf.iter().all(|x| x[c].is_finite()) {
            series.push(Series {
                label: "h10_a alone, flexible".into(),
                points: ts(&orbit, &hf.iter().map(|x| x[c]).collect::<Vec<_>>()),
            });
        }
        lines(
            &out.join(file),
            &format!("First hinges on panel1_a (pair h10_a+h11_a): {label}"),
            "time [s]",
            label,
            &series,
            &events,
        )?;
    }
    let mut yaw_series = vec![
        Series {
            label: "orbit, rigid".into(),
            points: ts(&rigid, &yaw(&rigid)),
        },
        Series {
            label: "orbit, flexible".into(),
            points: ts(&orbit, &yaw(&orbit)),
        },
    ];
    for (_, tag, f, _) in &ground {
        yaw_series.push(Series {
            label: format!("ground {tag} (fixture holds it)"),
            points: ts(f, &yaw(f)),
        });
    }
    lines(
        &out.join("yaw.png"),
        "Main-body yaw",
        "time [s]",
        "yaw [deg]",
        &yaw_series,
        &events,
    )?;
    let angle_series: Vec<Series> = (0..3)
        .map(|k| {
            let n = satellite::hinge_name("a", k, 0);
            Series {
                label: n.clone(),
                points: ts(&orbit, &orbit.col(&format!("{n}.angle"))),
            }
        })
        .collect();
    lines(
        &out.join("hinge_angles.png"),
        "Hinge angles, wing a (orbit, flexible); grey: latch events",
        "time [s]",
        "angle [deg]",
        &angle_series,
        &events,
    )?;
    let cable_series: Vec<Series> = ground
        .iter()
        .flat_map(|(_, tag, f, _)| {
            (1..3).map(move |k| {
                let n = satellite::hinge_name("a", k, 0);
                Series {
                    label: format!("{n}, {tag} cables"),
                    points: ts(f, &f.col(&format!("{n}.angle"))),
                }
            })
        })
        .collect();
    if !cable_series.is_empty() {
        lines(
            &out.join("cables.png"),
            "Ground test: panel hinge angles for the two cable lengths",
            "time [s]",
            "angle [deg]",
            &cable_series,
            &[],
        )?;
    }
    loglog(
        &out.join("convergence.png"),
        "Convergence on the number of normal modes (with static modes)",
        "normal modes per panel",
        "error vs largest set (reaction, yaw)",
        &[
            Series {
                label: "reaction".into(),
                points: conv_rows
                    .iter()
                    .filter(|r| r.2 > 0.0)
                    .map(|r| (r.0 as f64, r.2))
                    .collect(),
            },
            Series {
                label: "yaw".into(),
                points: conv_rows
                    .iter()
                    .filter(|r| r.3 > 0.0)
                    .map(|r| (r.0 as f64, r.3))
                    .collect(),
            },
            Series {
                label: "wall time [s]".into(),
                points: conv_rows.iter().map(|r| (r.0 as f64, r.4)).collect(),
            },
        ],
        true,
    )
    .ok();
    md.push_str("\nPlots: `reaction_x.png`, `reaction_y.png`, `reaction_torque.png` (first hinge pair, rigid vs flexible), `yaw.png`, `hinge_angles.png` (with latch events), `cables.png` (12 m vs 18 m), `convergence.png`. VTK: `vtk/deployment/deployment.pvd` (the flexible orbit run, every tenth output row) and `vtk/modes.pvd` (panel modes). Every run's scene, results.csv and summary.json: `runs/`.\n\n");
    stages.push(Stage {
        name: names[7],
        seconds: t.elapsed().as_secs_f64(),
    });
    md.push_str("## Stage times\n\n| stage | s |\n|---|---:|\n");
    for s in &stages {
        md.push_str(&format!("| {} | {:.2} |\n", s.name, s.seconds));
    }
    md.push_str(&format!(
        "| total | {:.2} |\n",
        t_total.elapsed().as_secs_f64()
    ));
    md.push_str(&format!("\nCache: {} of {} reductions and runs reused (content hash of their inputs; their outputs checked by hash), {} recomputed.\n", cache.hits, cache.hits + cache.misses, cache.misses));
    write_text(&out.join("report.md"), &md)?;
    bar.inc(1);
    bar.finish_and_clear();
    for s in &stages {
        eprintln!("{:<28} {:8.2} s", s.name, s.seconds);
    }
    eprintln!(
        "first panel modes: {}",
        report
            .modes
            .iter()
            .take(4)
            .map(|m| format!("{:.2} Hz", m.frequency_hz))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!("cache: {} reused, {} recomputed", cache.hits, cache.misses);
    eprintln!(
        "wrote {} (total {:.1} s)",
        out.join("report.md").display(),
        t_total.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A run whose hinges do not all latch within the simulated time is a configuration error.
fn check_latches(run: &Run, stage: &str, end_time: f64) -> AnyResult<()> {
    let want = 6;
    if run.summary.events.len() < want {
        let fired: Vec<&str> = run
            .summary
            .events
            .iter()
            .map(|e| e.joint.as_str())
            .collect();
        return Err(format!("stage \"{stage}\": only {} of {want} latches fired within {end_time} s (fired: {}); a hinge never reaches its lock angle: check [hinge] torque_table against [fold], or give a longer simulation.end_time", run.summary.events.len(), if fired.is_empty() { "none".into() } else { fired.join(", ") }).into());
    }
    Ok(())
}
