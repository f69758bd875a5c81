//! Parameter sweeps, one case at a time: a case is a scene with values set at paths into
//! it, run into a content-addressed cache folder, and summarised as one tidy row
//! (`case.json`). The Python package's `flexmb.sweep` (Dask) and the `flexmb sweep
//! MANIFEST.csv --index N` command (a Slurm array task) both run their cases through
//! [`run_case`], so they share one cache and one row format (docs/sweeps.md).
//!
//! A path is dot-separated keys into the scene as its TOML spells it. After an array of
//! tables (`body`, `joint`, `force`, `latch`) a segment is an index or the `name` of an
//! element: `joint.hinge.stiffness`, `force.0.length`, `simulation.end_time`.

use crate::util::AnyResult;
use mbd::scene::Scene;
use procedure::{Job, Run, Workspace};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Sets `value` at `path` in `doc` (a scene or any TOML document). The last key may be
/// new; every other must exist. Errors name the path and the segment that failed.
pub fn set_path(doc: &mut toml::Value, path: &str, value: toml::Value) -> Result<(), String> {
    let segments: Vec<&str> = path.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err(format!("path \"{path}\": an empty segment"));
    }
    let mut node = doc;
    for (k, seg) in segments.iter().enumerate() {
        let last = k + 1 == segments.len();
        let at = || segments[..k].join(".");
        node = match node {
            toml::Value::Table(t) => {
                if last {
                    t.insert(seg.to_string(), value);
                    return Ok(());
                }
                if !t.contains_key(*seg) {
                    let keys: Vec<&String> = t.keys().collect();
                    return Err(format!(
                        "path \"{path}\": no key \"{seg}\" at \"{}\" (keys: {keys:?})",
                        at()
                    ));
                }
                t.get_mut(*seg).expect("checked above")
            }
            toml::Value::Array(a) => {
                let i = element(a, seg).ok_or_else(|| {
                    format!(
                        "path \"{path}\": \"{}\" has no element \"{seg}\" (an index below {} or an element's name)",
                        at(),
                        a.len()
                    )
                })?;
                if last {
                    a[i] = value;
                    return Ok(());
                }
                &mut a[i]
            }
            _ => {
                return Err(format!(
                    "path \"{path}\": \"{}\" is a value, not a table or an array",
                    at()
                ))
            }
        };
    }
    unreachable!("the loop returns at the last segment")
}

/// The index of `seg` in `a`: a number, or the element whose `name` is `seg`.
fn element(a: &[toml::Value], seg: &str) -> Option<usize> {
    if let Ok(i) = seg.parse::<usize>() {
        return (i < a.len()).then_some(i);
    }
    a.iter()
        .position(|e| e.get("name").and_then(|n| n.as_str()) == Some(seg))
}

/// A manifest cell as a TOML value: a TOML literal (`12.5`, `true`, `[1, 2]`,
/// `"text"`), else the cell as a string.
pub fn parse_value(cell: &str) -> toml::Value {
    let cell = cell.trim();
    match toml::from_str::<toml::Table>(&format!("v = {cell}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(cell.into())),
        Err(_) => toml::Value::String(cell.into()),
    }
}

/// `scene` with every `(path, value)` of `params` set; errors name the path.
pub fn scene_with(scene: &Scene, params: &[(String, toml::Value)]) -> AnyResult<Scene> {
    let mut doc = toml::Value::try_from(scene)?;
    for (path, value) in params {
        set_path(&mut doc, path, value.clone())?;
    }
    let mut s: Scene = doc
        .try_into()
        .map_err(|e: toml::de::Error| format!("the scene with {params:?}: {}", e.message()))?;
    s.base_dir = scene.base_dir.clone();
    Ok(s)
}

/// The scene with its bodies' modal paths absolute and normalised (a case is run from the
/// cache folder, not from the scene's own; `a/../b` and `b` are one file, one key), and
/// the files it reads.
pub fn resolved(scene: &Scene) -> (Scene, Vec<PathBuf>) {
    let mut s = scene.clone();
    let mut deps = Vec::new();
    for b in &mut s.body {
        if let Some(m) = &mut b.modal {
            let p = scene.base_dir.join(&*m);
            let p = normalised(&std::path::absolute(&p).unwrap_or(p));
            *m = p.display().to_string();
            deps.push(p);
        }
    }
    (s, deps)
}

/// `p` without `.` and `..` components (lexically, as Python's `os.path.abspath`).
fn normalised(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// The case's content address: a hash of the scene text (modal paths absolute), the
/// bytes of every modal file it reads and this build's version, as 16 hex digits.
pub fn case_key(scene: &Scene) -> AnyResult<String> {
    let (s, deps) = resolved(scene);
    let text = toml::to_string(&s)?;
    let mut bytes = Vec::new();
    for d in &deps {
        bytes.push(std::fs::read(d).map_err(|e| format!("{}: {e}", d.display()))?);
    }
    let mut parts: Vec<&[u8]> = vec![text.as_bytes()];
    parts.extend(bytes.iter().map(|b| b.as_slice()));
    Ok(key_of("sweep case 1", &parts))
}

/// A content address: the FNV-1a hash of this build's version, the kind of key and
/// `parts`, as 16 hex digits.
fn key_of(kind: &str, parts: &[&[u8]]) -> String {
    let version = format!("{} {kind}", env!("CARGO_PKG_VERSION"));
    let mut all: Vec<&[u8]> = vec![version.as_bytes()];
    all.extend_from_slice(parts);
    format!("{:016x}", modes::modal_file::fnv1a64(&all))
}

/// Runs one case into `cache/runs/case-KEY/` (scene.toml, results.csv, summary.json,
/// case.json), or reads it back when that folder already holds it. `params` are what the
/// row reports (their values are already in `scene`). Returns the row.
pub fn run_case(
    scene: &Scene,
    params: &Map<String, Value>,
    cache: &Path,
    stop: Arc<AtomicBool>,
) -> AnyResult<Value> {
    let key = case_key(scene)?;
    let (s, deps) = resolved(scene);
    let mut ws = Workspace::new(cache)
        .map_err(|e| e.to_string())?
        .with_stop(stop);
    let name = format!("case-{key}");
    let t0 = std::time::Instant::now();
    let run = ws
        .run_scene(&Job::new(name.clone(), s, deps), "sweep")
        .map_err(|e| e.to_string())?;
    let reused = ws.cache.hits > 0;
    let dir = cache.join("runs").join(&name);
    let case_json = dir.join("case.json");
    // A reused run reports the row its run recorded (computed from the rows in memory,
    // at full precision, not from results.csv's 13 digits): the same row either way.
    if reused {
        if let Some(mut old) = std::fs::read_to_string(&case_json)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .filter(|old| old.get("key") == Some(&json!(key)))
        {
            old["params"] = json!(params);
            old["reused"] = json!(true);
            old["dir"] = json!(dir.display().to_string());
            return Ok(old);
        }
    }
    let mut row = case_row(&run, params);
    row["key"] = json!(key);
    row["dir"] = json!(dir.display().to_string());
    row["reused"] = json!(reused);
    row["run_wall_s"] = json!(t0.elapsed().as_secs_f64());
    crate::util::write_text(&case_json, &serde_json::to_string_pretty(&row)?)?;
    Ok(row)
}

/// The tidy row of a run: its parameters, each joint's (and joint group's) peak reaction
/// force and torque magnitude, each latch's time, each body's final attitude (yaw,
/// pitch, roll about world z, y, x, degrees) and the run's counts.
pub fn case_row(run: &Run, params: &Map<String, Value>) -> Value {
    let s = &run.summary;
    let mut latch = Map::new();
    for e in s.events.iter().filter(|e| e.kind.starts_with("latch")) {
        latch.entry(e.joint.clone()).or_insert(json!(e.time));
    }
    json!({
        "params": params,
        "peak_force": peaks(run, ["fx", "fy", "fz"]),
        "peak_torque": peaks(run, ["tx", "ty", "tz"]),
        "latch_time": latch,
        "final_attitude_deg": attitudes(run),
        "completed": s.completed,
        "end_time": s.end_time,
        "steps": s.steps,
        "evaluations": s.evaluations,
        "wall_s": s.wall_s,
        "max_constraint_violation": s.max_constraint_violation,
    })
}

/// Per joint or group (its `NAME.fx` columns), the largest magnitude of the three world
/// components `c` over the rows where all three are numbers (null where none is: an
/// indeterminate reaction).
fn peaks(run: &Run, c: [&str; 3]) -> Map<String, Value> {
    let mut out = Map::new();
    for name in run.columns.iter().filter_map(|n| n.strip_suffix(".fx")) {
        let idx: Option<Vec<usize>> = c
            .iter()
            .map(|s| run.columns.iter().position(|n| *n == format!("{name}.{s}")))
            .collect();
        let Some(idx) = idx else { continue };
        let peak = run
            .rows
            .iter()
            .map(|r| idx.iter().map(|&i| r[i] * r[i]).sum::<f64>().sqrt())
            .filter(|m| m.is_finite())
            .fold(None, |a: Option<f64>, m| Some(a.map_or(m, |a| a.max(m))));
        out.insert(name.to_string(), json!(peak));
    }
    out
}

/// Each body's attitude in the last row: `[yaw, pitch, roll]` in degrees, the z-y-x
/// angles of its Euler parameters `NAME.e0 ... e3`.
fn attitudes(run: &Run) -> Map<String, Value> {
    let mut out = Map::new();
    let Some(last) = run.rows.last() else {
        return out;
    };
    for name in run.columns.iter().filter_map(|n| n.strip_suffix(".e0")) {
        let e: Option<Vec<f64>> = (0..4)
            .map(|k| {
                let c = format!("{name}.e{k}");
                run.columns.iter().position(|n| *n == c).map(|i| last[i])
            })
            .collect();
        let Some(e) = e else { continue };
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            e[0], e[1], e[2], e[3],
        ));
        let (roll, pitch, yaw) = q.euler_angles();
        out.insert(
            name.to_string(),
            json!([yaw.to_degrees(), pitch.to_degrees(), roll.to_degrees()]),
        );
    }
    out
}

/// One manifest row: the scene (or procedure) file it starts from, the values to set,
/// and the labels (`@NAME` columns: reported in the row, not set).
pub struct ManifestCase {
    pub scene: PathBuf,
    /// The first column is `procedure`: `scene` is a procedure file.
    pub procedure: bool,
    pub params: Vec<(String, toml::Value)>,
    pub labels: Vec<(String, toml::Value)>,
}

/// Reads row `index` (0-based, after the header) of a manifest: a CSV file whose first
/// column `scene` (or `procedure`) names a scene (or procedure) file, relative to the
/// manifest, and whose other columns are paths into it, each cell a TOML value or empty (left as the scene has it). A
/// column `@NAME` is a label: the case's row reports it as parameter NAME, the scene is
/// not changed (the Python package writes its generated scenes' values so).
pub fn manifest_case(manifest: &Path, index: usize) -> AnyResult<ManifestCase> {
    let at = |m: String| format!("{}: {m}", manifest.display());
    let mut r = csv::Reader::from_path(manifest).map_err(|e| at(e.to_string()))?;
    let header: Vec<String> = r
        .headers()
        .map_err(|e| at(e.to_string()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect();
    let procedure = match header.first().map(String::as_str) {
        Some("scene") => false,
        Some("procedure") => true,
        _ => {
            return Err(at(
                "the first column must be `scene` (a scene file per case) or `procedure` (a procedure file)".into(),
            )
            .into())
        }
    };
    let recs: Vec<csv::StringRecord> = r
        .records()
        .collect::<Result<_, _>>()
        .map_err(|e| at(e.to_string()))?;
    let Some(rec) = recs.get(index) else {
        let range = match recs.len() {
            0 => "no case rows".to_string(),
            n => format!("{n} cases (indices 0 to {})", n - 1),
        };
        return Err(at(format!("--index {index}: the manifest has {range}")).into());
    };
    let line = rec.position().map_or(0, |p| p.line());
    let dir = manifest.parent().unwrap_or(Path::new("."));
    let cells: Vec<(String, toml::Value)> = header[1..]
        .iter()
        .zip(rec.iter().skip(1))
        .filter(|(_, cell)| !cell.trim().is_empty())
        .map(|(h, cell)| (h.clone(), parse_value(cell)))
        .collect();
    let (labels, params): (Vec<_>, Vec<_>) =
        cells.into_iter().partition(|(h, _)| h.starts_with('@'));
    let labels = labels
        .into_iter()
        .map(|(h, v)| (h[1..].to_string(), v))
        .collect();
    let scene = rec.get(0).unwrap_or("").trim();
    if scene.is_empty() {
        return Err(at(format!("line {line}: the `{}` cell is empty", header[0])).into());
    }
    Ok(ManifestCase {
        scene: dir.join(scene),
        procedure,
        params,
        labels,
    })
}

/// The procedure's observer of a sweep case: nothing shown.
struct Quiet;
impl procedure::steps::Observer for Quiet {}

/// Runs one procedure case: the procedure file at `path` with every `(path, value)` of
/// `params` set (paths into the procedure file: `flexible.normal_modes`,
/// `thresholds.static_threshold`, `primary.end_time`), its relative paths still relative
/// to `path`'s folder, into `cache/runs/procedure-KEY/` (the case's `procedure.toml`, the
/// procedure's reductions and runs, `case.json`). The key hashes the case's text and
/// `path`; the procedure's own cache re-checks every reduction and run by content, so an
/// edited model or scene file is recomputed. `report` is what the row reports as its
/// parameters. The row: the convergence pick (under every criterion), the static-mode
/// components, and per final run (the primary, each final case flexible and rigid) the
/// scene row of [`case_row`].
pub fn run_procedure_case(
    path: &Path,
    params: &[(String, toml::Value)],
    report: &Map<String, Value>,
    cache: &Path,
    stop: Arc<AtomicBool>,
) -> AnyResult<Value> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut doc: toml::Value = toml::from_str(&text)
        .map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))?;
    for (p, v) in params {
        set_path(&mut doc, p, v.clone()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let case_text = toml::to_string(&doc)?;
    let abs = std::path::absolute(path)?;
    let key = key_of(
        "sweep procedure case 1",
        &[abs.display().to_string().as_bytes(), case_text.as_bytes()],
    );
    let pf = procedure::file::from_toml(&case_text, &abs).map_err(|e| e.to_string())?;
    let dir = cache.join("runs").join(format!("procedure-{key}"));
    let mut ws = Workspace::new(&dir)
        .map_err(|e| e.to_string())?
        .with_stop(stop);
    crate::util::write_text(&dir.join("procedure.toml"), &case_text)?;
    let t0 = std::time::Instant::now();
    let normal = pf.procedure.flexible.normal_modes;
    let r = procedure::steps::run(&mut ws, &pf.procedure, &pf.scenes, normal, None, &mut Quiet)
        .map_err(|e| e.to_string())?;
    let mut runs = Map::new();
    let mut add = |name: String, run: &Run| {
        let mut row = case_row(run, &Map::new());
        row.as_object_mut().map(|o| o.remove("params"));
        runs.insert(name, row);
    };
    add(pf.procedure.primary.clone(), &r.finals.primary);
    for (case, pair) in pf.procedure.final_cases.iter().zip(&r.finals.cases) {
        add(format!("{}_flexible", case.name), &pair.flexible);
        add(format!("{}_rigid", case.name), &pair.rigid);
    }
    let picks: Map<String, Value> = procedure::Criterion::ALL
        .iter()
        .zip(r.convergence.picks)
        .map(|(c, n)| (c.name().to_string(), json!(n)))
        .collect();
    let chosen: Vec<&str> = r
        .selection
        .chosen
        .iter()
        .map(|&c| procedure::COMPONENTS[c])
        .collect();
    let row = json!({
        "params": report,
        "key": key,
        "dir": dir.display().to_string(),
        "reused": r.cache.misses == 0,
        "picked_modes": r.convergence.picked,
        "picks": picks,
        "static_components": chosen,
        "runs": runs,
        "run_wall_s": t0.elapsed().as_secs_f64(),
    });
    crate::util::write_text(&dir.join("case.json"), &serde_json::to_string_pretty(&row)?)?;
    Ok(row)
}
