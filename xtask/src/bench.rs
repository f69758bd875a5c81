//! `cargo xtask bench eigen`: flexmb's modal analysis against scipy's `eigsh` (ARPACK,
//! shift-invert) on the same matrices in the same run, at several sizes, with the fitted
//! growth exponent of each phase. Results: a Markdown table on stdout and in
//! `OUT/eigen.md`, raw numbers in `OUT/eigen.json`.

use crate::util::{write_text, AnyResult};
use clap::Args;
use fem::io::mtx;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Target free-DOF counts of `bench eigen` and `bench modes`.
const DEFAULT_SIZES: [usize; 3] = [25_000, 100_000, 400_000];

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Which benchmark: `eigen`, `modes`, `mbd`, `flex`, `deploy`, `jacobian` or
    /// `kernels`.
    #[arg(default_value = "eigen")]
    pub name: String,
    /// Target free-DOF counts (comma separated); default 25000,100000,400000 (eigen,
    /// modes) or 10000,40000,160000 (kernels).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Modes per solve.
    #[arg(long, default_value_t = 30)]
    pub modes: usize,
    /// Skip the scipy column.
    #[arg(long)]
    pub no_scipy: bool,
    /// Output folder.
    #[arg(long, default_value = "target/bench")]
    pub out: PathBuf,
    /// Stop the scipy run after this many seconds (its column then says so).
    #[arg(long, default_value_t = 900)]
    pub peer_timeout: u64,
    /// `flex`: run only these cases (comma separated: `pendulum`, `pendulum-30`,
    /// `double`, `deploy`); default all.
    #[arg(long, value_delimiter = ',')]
    pub cases: Option<Vec<String>>,
}

/// The benchmark panel: a sandwich panel 2.2 m x 1.2 m clamped along x = 0, SI units.
pub(crate) fn panel_model(nx: usize, ny: usize) -> String {
    format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = 2.2, ly = 1.2, nx = {nx}, ny = {ny} }}
[[section]]
elements = "all"
kind = "sandwich"
skin = {{ E1 = 7.0e10, E2 = 7.0e10, nu12 = 0.3, G12 = 2.69e10, density = 2700.0, thickness = 0.0003 }}
core = {{ G13 = 1.5e8, G23 = 1.0e8, density = 32.0, thickness = 0.015 }}
[[fix]]
nodes = "x0"
dofs = [1, 2, 3, 4, 5, 6]
"#
    )
}

/// Mesh divisions for about `dofs` free DOFs: 6 nx (ny + 1), nx / ny = 2.2 / 1.2.
pub(crate) fn divisions(dofs: usize) -> (usize, usize) {
    let r = 2.2 / 1.2;
    let ny = (((dofs as f64) / (6.0 * r)).sqrt()).round().max(1.0) as usize;
    let nx = ((dofs as f64) / (6.0 * (ny as f64 + 1.0))).round().max(1.0) as usize;
    (nx, ny)
}

pub fn run(a: BenchArgs) -> AnyResult<()> {
    match a.name.as_str() {
        "eigen" => {}
        "modes" => return bench_modes(&a),
        "mbd" => return bench_mbd(&a),
        "flex" => return crate::bench_flex::bench_flex(&a.out, a.cases.as_deref()),
        "kernels" => {
            let sizes = a.sizes.clone().unwrap_or(vec![10_000, 40_000, 160_000]);
            return crate::bench_kernels::bench_kernels(&a.out, &sizes, a.modes);
        }
        "deploy" => {
            let t = crate::bench_flex::bench_deploy(&a.out)?;
            println!("{t}");
            return Ok(());
        }
        "jacobian" => {
            let t = crate::bench_jacobian::bench_jacobian(&a.out)?;
            println!("{t}");
            return Ok(());
        }
        other => {
            return Err(format!(
                "unknown benchmark \"{other}\"; available: eigen, modes, mbd, flex, deploy, jacobian, kernels"
            )
            .into())
        }
    }
    std::fs::create_dir_all(&a.out)?;
    let python = if a.no_scipy {
        Err("skipped (--no-scipy)".to_string())
    } else {
        find_scipy(&a.out)
    };
    if let Err(why) = &python {
        eprintln!("scipy column: {why}");
    }
    let exe = std::env::current_exe()?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/eigsh.py");
    let mut rows = Vec::new();
    for &target in &a.sizes.clone().unwrap_or(DEFAULT_SIZES.to_vec()) {
        let (nx, ny) = divisions(target);
        let dir = a.out.join(format!("panel-{target}"));
        std::fs::create_dir_all(&dir)?;
        let model_path = dir.join("panel.toml");
        write_text(&model_path, &panel_model(nx, ny))?;
        eprintln!("== {target} DOF target: mesh {nx} x {ny}");
        // Matrices for the peer, written before timing anything.
        let model = fem::Model::from_file(&model_path)?;
        let sys = fem::assembly::assemble(&model);
        mtx::write_symmetric(&dir.join("K.mtx"), &sys.k, "flexmb bench panel")?;
        mtx::write_symmetric(&dir.join("M.mtx"), &sys.m, "flexmb bench panel")?;
        drop(sys);
        drop(model);
        // flexmb in its own process, so peak memory is its own.
        let out = Command::new(&exe)
            .args([
                "eigen",
                model_path.to_str().unwrap(),
                "--modes",
                &a.modes.to_string(),
                "--json",
            ])
            .output()?;
        if !out.status.success() {
            return Err(format!(
                "flexmb eigen failed: {}",
                String::from_utf8_lossy(&out.stderr)
            )
            .into());
        }
        let ours: Value = serde_json::from_slice(&out.stdout)?;
        // The peer's configurations: eigsh's default (sigma = 0, SuperLU), a shift below
        // the lowest eigenvalue (K - sigma M positive definite: ARPACK converges faster),
        // and the same shift with CHOLMOD as the solve.
        let lambda1 = {
            let f1 = ours["modes"][0]["frequency_hz"].as_f64().unwrap_or(1.0);
            (2.0 * std::f64::consts::PI * f1).powi(2)
        };
        let shift = format!("{:e}", -0.01 * lambda1);
        let mut peers = Vec::new();
        for (sigma, solver) in [
            ("0.0", "superlu"),
            (shift.as_str(), "superlu"),
            (shift.as_str(), "cholmod"),
        ] {
            peers.push(match &python {
                Ok(py) => run_eigsh(py, &script, &dir, &a, sigma, solver)?,
                Err(_) => None,
            });
        }
        let _ = std::fs::remove_file(dir.join("K.mtx"));
        let _ = std::fs::remove_file(dir.join("M.mtx"));
        let mut row = Row::new(&ours, peers[0].as_ref());
        row.shifted = peers[1].as_ref().and_then(|p| p["time_s"].as_f64());
        row.cholmod = match &peers[2] {
            Some(p) => match p["time_s"].as_f64() {
                Some(t) => Ok(t),
                None => Err(p["unavailable"].as_str().unwrap_or("failed").to_string()),
            },
            None => Err("not run".into()),
        };
        rows.push(row);
        eprintln!("   {}", rows.last().unwrap().line());
    }
    let table = render(&rows, python.as_ref().err());
    println!("{table}");
    write_text(&a.out.join("eigen.md"), &table)?;
    let raw: Vec<Value> = rows.iter().map(|r| r.raw.clone()).collect();
    write_text(
        &a.out.join("eigen.json"),
        &serde_json::to_string_pretty(&raw)?,
    )?;
    Ok(())
}

/// One eigsh run of the peer (one BLAS thread): its JSON, `timeout_s` when stopped,
/// None when it failed.
fn run_eigsh(
    py: &Path,
    script: &Path,
    dir: &Path,
    a: &BenchArgs,
    sigma: &str,
    solver: &str,
) -> AnyResult<Option<Value>> {
    eprintln!("   scipy eigsh sigma {sigma} {solver} ...");
    let mut cmd = Command::new("timeout");
    for var in ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"] {
        cmd.env(var, "1");
    }
    let out = cmd
        .arg(a.peer_timeout.to_string())
        .arg(py)
        .arg(script)
        .args([dir.join("K.mtx"), dir.join("M.mtx")])
        .args([a.modes.to_string(), sigma.to_string(), solver.to_string()])
        .output()?;
    Ok(if out.status.success() {
        Some(serde_json::from_slice::<Value>(&out.stdout)?)
    } else if out.status.code() == Some(124) {
        eprintln!("   scipy stopped after {} s", a.peer_timeout);
        Some(serde_json::json!({ "timeout_s": a.peer_timeout }))
    } else {
        eprintln!("   scipy failed: {}", String::from_utf8_lossy(&out.stderr));
        None
    })
}

struct Row {
    /// The peer with a shift below the lowest eigenvalue (SuperLU), and with CHOLMOD (or
    /// why it did not run).
    shifted: Option<f64>,
    cholmod: Result<f64, String>,
    dofs: f64,
    factor_nnz: f64,
    assembly: f64,
    factor: f64,
    lanczos: f64,
    sturm: f64,
    /// What the Sturm check added after Lanczos (less than `sturm` when it ran beside it).
    sturm_wait: f64,
    ours_solve: f64,
    max_residual: f64,
    peak: f64,
    peer_time: Option<f64>,
    peer_peak: Option<f64>,
    freq_diff: Option<f64>,
    sturm_ok: bool,
    /// The peer was stopped after this many seconds.
    peer_timeout: Option<f64>,
    raw: Value,
}

impl Row {
    fn new(ours: &Value, peer: Option<&Value>) -> Self {
        let t = &ours["timing_s"];
        let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
        let modes = ours["modes"].as_array().cloned().unwrap_or_default();
        let our_f: Vec<f64> = modes.iter().map(|m| f(&m["frequency_hz"])).collect();
        let max_residual = modes.iter().map(|m| f(&m["residual"])).fold(0.0, f64::max);
        let (factor, lanczos) = (f(&t["factorization"]), f(&t["eigensolve"]));
        let timed_out = peer.and_then(|p| p["timeout_s"].as_f64());
        let peer = peer.filter(|p| p.get("timeout_s").is_none());
        let freq_diff = peer.map(|p| {
            let pf: Vec<f64> = p["frequencies_hz"]
                .as_array()
                .unwrap()
                .iter()
                .map(f)
                .collect();
            our_f
                .iter()
                .zip(&pf)
                .map(|(a, b)| ((a - b) / b).abs())
                .fold(0.0, f64::max)
        });
        Self {
            shifted: None,
            cholmod: Err("not run".into()),
            dofs: f(&ours["dofs"]),
            factor_nnz: f(&ours["factor_nnz"]),
            assembly: f(&t["assembly"]),
            factor,
            lanczos,
            sturm: f(&t["sturm"]),
            // Reports before the field: the check ran after Lanczos.
            sturm_wait: t["sturm_wait"].as_f64().unwrap_or(f(&t["sturm"])),
            ours_solve: factor + lanczos,
            max_residual,
            peak: f(&ours["peak_rss_mib"]),
            peer_time: peer.map(|p| f(&p["time_s"])),
            peer_peak: peer.map(|p| f(&p["peak_rss_mib"])),
            freq_diff,
            sturm_ok: ours["sturm"]["ok"].as_bool().unwrap_or(false),
            peer_timeout: timed_out,
            raw: serde_json::json!({ "flexmb": ours, "scipy": peer }),
        }
    }
    fn line(&self) -> String {
        format!(
            "dofs {} factor+lanczos {:.3}s scipy {}",
            self.dofs,
            self.ours_solve,
            self.peer_time.map_or("-".into(), |t| format!("{t:.3}s"))
        )
    }
}

fn fmt_opt(v: Option<f64>, p: usize) -> String {
    v.map_or("n/a".into(), |x| format!("{x:.p$}"))
}

/// Least-squares slope of log(y) against log(x).
/// Least-squares slope of log y against log x: the p of y ~ x^p.
pub(crate) fn growth(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

fn render(rows: &[Row], scipy_missing: Option<&String>) -> String {
    let mut s = String::new();
    s.push_str("| DOF | nnz(L) | assembly s | factor s | Lanczos s | Sturm s | Sturm waited for s | flexmb factor+Lanczos s | scipy eigsh s | scipy / flexmb | assembly share | max rel. freq. diff | max residual | Sturm | peak MiB flexmb | peak MiB scipy |\n");
    s.push_str(
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:--:|---:|---:|\n",
    );
    for r in rows {
        let total = r.assembly + r.ours_solve + r.sturm_wait;
        s.push_str(&format!(
            "| {} | {:.3e} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {:.1}% | {} | {:.1e} | {} | {:.0} | {} |\n",
            r.dofs,
            r.factor_nnz,
            r.assembly,
            r.factor,
            r.lanczos,
            r.sturm,
            r.sturm_wait,
            r.ours_solve,
            r.peer_timeout.map_or(fmt_opt(r.peer_time, 3), |t| format!("> {t:.0} (stopped)")),
            r.peer_timeout.map_or(fmt_opt(r.peer_time.map(|p| p / r.ours_solve), 2), |t| format!("> {:.0}", t / r.ours_solve)),
            100.0 * r.assembly / total,
            r.freq_diff.map_or("n/a".into(), |d| format!("{d:.1e}")),
            r.max_residual,
            if r.sturm_ok { "ok" } else { "FAIL" },
            r.peak,
            fmt_opt(r.peer_peak, 0),
        ));
    }
    if rows.len() >= 2 {
        let x: Vec<f64> = rows.iter().map(|r| r.dofs).collect();
        let col = |f: &dyn Fn(&Row) -> f64| growth(&x, &rows.iter().map(f).collect::<Vec<_>>());
        s.push_str(&format!(
            "\nGrowth exponent p (time ~ DOF^p): assembly {:.2}, factorization {:.2}, Lanczos {:.2}, Sturm {:.2}, flexmb {:.2}",
            col(&|r| r.assembly),
            col(&|r| r.factor),
            col(&|r| r.lanczos),
            col(&|r| r.sturm),
            col(&|r| r.ours_solve)
        ));
        if rows.iter().all(|r| r.peer_time.is_some()) {
            s.push_str(&format!(", scipy {:.2}", col(&|r| r.peer_time.unwrap())));
        }
        s.push_str(&format!(", nnz(L) {:.2}\n", col(&|r| r.factor_nnz)));
    }
    if let Some(why) = scipy_missing {
        s.push_str(&format!("\nscipy column: {why}\n"));
    }
    s.push_str("\nThe peer's best configuration, each with one BLAS thread, in the same run: eigsh at sigma = 0 (its default), at a shift sigma = -0.01 lambda_1 below the lowest eigenvalue (SuperLU), and with that shift on CHOLMOD (scikit-sparse) as `OPinv`.\n\n| DOF | flexmb factor+Lanczos s | scipy sigma = 0 s | scipy shifted s | CHOLMOD + ARPACK s | best peer / flexmb |\n|---:|---:|---:|---:|---:|---:|\n");
    let mut unavailable = None;
    for r in rows {
        let cholmod = r.cholmod.as_ref().ok().copied();
        if let Err(why) = &r.cholmod {
            unavailable = Some(why.clone());
        }
        let best = [r.peer_time, r.shifted, cholmod]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min);
        s.push_str(&format!(
            "| {} | {:.3} | {} | {} | {} | {} |\n",
            r.dofs,
            r.ours_solve,
            fmt_opt(r.peer_time, 3),
            fmt_opt(r.shifted, 3),
            fmt_opt(cholmod, 3),
            if best.is_finite() {
                format!("{:.2}", best / r.ours_solve)
            } else {
                "n/a".into()
            },
        ));
    }
    if let Some(why) = unavailable {
        s.push_str(&format!("\nCHOLMOD column: {why}\n"));
    }
    s.push_str("\nflexmb time = supernodal Cholesky (symbolic + numeric) + block Lanczos incl. eigenvectors and residuals; the Sturm check is an extra LDL^T scipy does not do, run beside Lanczos on the second core (the column Sturm waited for: what it added after Lanczos). scipy time = the eigsh call (SuperLU factorisation + ARPACK), matrices already in memory. Same matrices (exported by flexmb), sigma = 0.\n");
    s
}

/// A Python with scipy: the system one, or a venv under OUT installed with pip.
fn find_scipy(out: &Path) -> Result<PathBuf, String> {
    let has_scipy = |py: &Path| {
        Command::new(py)
            .args(["-c", "import scipy"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    for py in ["python3", "python"] {
        if has_scipy(Path::new(py)) {
            return Ok(PathBuf::from(py));
        }
    }
    let venv = std::path::absolute(out.join("venv")).map_err(|e| e.to_string())?;
    let py = venv.join("bin/python");
    if has_scipy(&py) {
        return Ok(py);
    }
    eprintln!("installing scipy into {} with pip ...", venv.display());
    let ok = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
        && Command::new(&py)
            .args(["-m", "pip", "install", "-q", "scipy", "numpy"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
    if ok && has_scipy(&py) {
        // CHOLMOD for the peer's third configuration, where it builds (it needs
        // SuiteSparse's headers and library on the machine): its absence only empties that
        // column.
        let cholmod = Command::new(&py)
            .args(["-m", "pip", "install", "-q", "scikit-sparse"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !cholmod {
            eprintln!("scikit-sparse did not install: no CHOLMOD column");
        }
        Ok(py)
    } else {
        Err("scipy is not installed and pip could not install it".into())
    }
}

/// The modes benchmark panel: the same sandwich, free except at two hinge nodes on x = 0.
pub(crate) fn hinged_panel_model(nx: usize, ny: usize) -> String {
    let m = panel_model(nx, ny);
    let cut = m.find("[[fix]]").expect("panel has a fix");
    format!(
        "{}[[node_set]]\nname = \"hinge3\"\nnear = [0.0, 0.24, 0.0]\n[[node_set]]\nname = \"hinge4\"\nnear = [0.0, 0.96, 0.0]\n",
        &m[..cut]
    )
}

/// The body file of `bench modes`: `model` (a [`hinged_panel_model`]) with interfaces
/// R3, R4 at its hinge nodes, `modes` normal modes and 8 attachment modes (a unit in each
/// of X, Y, Z, RX at each interface, RZ free).
pub(crate) fn modes_body_with_static(model: &str, modes: usize) -> String {
    let mut cases = String::new();
    for itf in ["R3", "R4"] {
        for q in 0..4 {
            let row: Vec<&str> = (0..6)
                .map(|k| {
                    if k == q {
                        "\"unit\""
                    } else if k == 5 {
                        "\"free\""
                    } else {
                        "\"fixed\""
                    }
                })
                .collect();
            cases.push_str(&format!(
                "[[static_mode]]\nkind = \"attachment\"\n{itf} = [{}]\n",
                row.join(", ")
            ));
        }
    }
    format!(
        "model = \"{model}\"\n[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[[interface]]\nname = \"R4\"\nnodes = \"hinge4\"\n[normal_modes]\ncount = {modes}\n{cases}"
    )
}

/// `cargo xtask bench modes`: 30 normal + 8 static modes, orthonormalised and written,
/// against the eigen solve alone of the same fixed-interface problem, in separate
/// processes of the same run.
fn bench_modes(a: &BenchArgs) -> AnyResult<()> {
    std::fs::create_dir_all(&a.out)?;
    let exe = std::env::current_exe()?;
    let mut table = String::from("| DOF | eigen alone s | modes (30 normal + 8 static, orthonormalised, written) s | ratio | factor s | normal s | static s | orthonormalisation s | invariants s | write s | peak MiB |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for &target in &a.sizes.clone().unwrap_or(DEFAULT_SIZES.to_vec()) {
        let (nx, ny) = divisions(target);
        let dir = a.out.join(format!("modes-{target}"));
        std::fs::create_dir_all(&dir)?;
        write_text(&dir.join("panel.toml"), &hinged_panel_model(nx, ny))?;
        // Eigen alone: the same K_II (hinge nodes held), 30 modes.
        let fixed = format!(
            "{}[[fix]]\nnodes = \"hinge3\"\ndofs = [1, 2, 3, 4, 5, 6]\n[[fix]]\nnodes = \"hinge4\"\ndofs = [1, 2, 3, 4, 5, 6]\n",
            hinged_panel_model(nx, ny)
        );
        write_text(&dir.join("panel-fixed.toml"), &fixed)?;
        let body = modes_body_with_static("panel.toml", a.modes);
        write_text(&dir.join("body.toml"), &body)?;
        eprintln!("== {target} DOF target: mesh {nx} x {ny}");
        let run = |args: &[&str]| -> AnyResult<Value> {
            let out = Command::new(&exe).args(args).output()?;
            if !out.status.success() {
                return Err(
                    format!("{args:?} failed: {}", String::from_utf8_lossy(&out.stderr)).into(),
                );
            }
            Ok(serde_json::from_slice(&out.stdout)?)
        };
        let e = run(&[
            "eigen",
            dir.join("panel-fixed.toml").to_str().unwrap(),
            "--modes",
            &a.modes.to_string(),
            "--json",
        ])?;
        let m = run(&[
            "modes",
            dir.join("body.toml").to_str().unwrap(),
            "--out",
            dir.join("panel.modal").to_str().unwrap(),
            "--json",
        ])?;
        let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
        let et = &e["timing_s"];
        let eigen_alone = f(&et["assembly"])
            + f(&et["factorization"])
            + f(&et["eigensolve"])
            + f(&et["sturm_wait"]);
        let mt = &m["timing_s"];
        let modes_total = f(&mt["total"]) + f(&mt["write"]);
        table.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} |\n",
            m["dofs"], eigen_alone, modes_total, modes_total / eigen_alone, f(&mt["factorization"]), f(&mt["normal_modes"]),
            f(&mt["static_modes"]), f(&mt["orthonormalization"]), f(&mt["invariants"]), f(&mt["write"]), f(&m["peak_rss_mib"])
        ));
        let _ = std::fs::remove_file(dir.join("panel.modal"));
    }
    table.push_str("\neigen alone = assembly + factorisation + Lanczos + Sturm check of the fixed-interface problem; modes = the whole reduction including its own assembly, the same solve (factor reused for the static modes), static modes, orthonormalisation, invariants and the atomic file write.\n");
    println!("{table}");
    write_text(&a.out.join("modes.md"), &table)?;
    Ok(())
}

/// The n-link chain of `bench mbd` (same as xtask/bench/exudyn_chain.py): links of
/// length 0.5, masses 1 + 0.1 k, released horizontal under gravity.
pub(crate) fn chain_scene(n: usize, t_end: f64, rtol: f64) -> String {
    toml::to_string(&chain(n, t_end, rtol)).expect("a scene serialises to TOML")
}

/// [`chain_scene`] as a value.
pub(crate) fn chain(n: usize, t_end: f64, rtol: f64) -> mbd::scene::Scene {
    use mbd::scene::{BodySpec, JointSpec, Scene, SimulationSpec};
    let sim = SimulationSpec::new(t_end, t_end)
        .max_step(0.05)
        .tolerances(rtol, rtol * 1e-2);
    let mut s = Scene::new(sim).gravity([0.0, 0.0, -9.81]);
    let l = 0.5;
    for k in 0..n {
        let m = 1.0 + 0.1 * k as f64;
        let i = m * l * l / 12.0;
        let prev = if k == 0 {
            "ground".to_string()
        } else {
            format!("link{}", k - 1)
        };
        let x = k as f64 * l;
        s = s
            .body(BodySpec::rigid(
                format!("link{k}"),
                m,
                [1e-3, i, i],
                [x + l / 2.0, 0.0, 0.0],
            ))
            .joint(
                JointSpec::new(format!("j{k}"), "revolute", prev, format!("link{k}"))
                    .point([x, 0.0, 0.0])
                    .axis([0.0, 1.0, 0.0]),
            );
    }
    s
}

/// `cargo xtask bench mbd`: the 10-body chain against Exudyn (same run, same model) and
/// the 7-body deployment-like scene; error of the last body's position at t_end against a
/// flexmb reference at rtol 1e-12.
fn bench_mbd(a: &BenchArgs) -> AnyResult<()> {
    std::fs::create_dir_all(&a.out)?;
    let exe = std::env::current_exe()?;
    let (n, t_end) = (10usize, 3.0f64);
    let run_ours = |rtol: f64| -> AnyResult<(f64, usize, [f64; 3], f64)> {
        let dir = a.out.join(format!("chain-{rtol:e}"));
        std::fs::create_dir_all(&dir)?;
        let scene = dir.join("chain.toml");
        write_text(&scene, &chain_scene(n, t_end, rtol))?;
        let out = Command::new(&exe)
            .args([
                "simulate",
                scene.to_str().unwrap(),
                "--out",
                dir.to_str().unwrap(),
                "--json",
            ])
            .output()?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).to_string().into());
        }
        let v: Value = serde_json::from_slice(&out.stdout)?;
        let csv = std::fs::read_to_string(dir.join("results.csv"))?;
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let last: Vec<f64> = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()];
        let name = format!("link{}", n - 1);
        let p = [
            col(&format!("{name}.x")),
            col(&format!("{name}.y")),
            col(&format!("{name}.z")),
        ];
        Ok((
            v["wall_s"].as_f64().unwrap_or(f64::NAN),
            v["steps"].as_u64().unwrap_or(0) as usize,
            p,
            v["peak_rss_mib"].as_f64().unwrap_or(f64::NAN),
        ))
    };
    eprintln!("reference: flexmb dopri5 rtol 1e-12");
    let (_, _, reference, _) = run_ours(1e-12)?;
    let err = |p: [f64; 3]| {
        ((p[0] - reference[0]).powi(2)
            + (p[1] - reference[1]).powi(2)
            + (p[2] - reference[2]).powi(2))
        .sqrt()
    };
    let mut table = format!("10-body chain, {t_end} s, error = |last body position - reference| (m), reference: flexmb dopri5 at rtol 1e-12.\n\n| solver | setting | steps | wall s | steps/s | error m | peak MiB |\n|---|---|---:|---:|---:|---:|---:|\n");
    let mut ours = Vec::new();
    for rtol in [1e-4, 1e-6, 1e-8] {
        let (wall, steps, p, peak) = run_ours(rtol)?;
        table.push_str(&format!(
            "| flexmb dopri5 | rtol {rtol:e} | {steps} | {wall:.4} | {:.0} | {:.2e} | {peak:.0} |\n",
            steps as f64 / wall,
            err(p)
        ));
        ours.push((err(p), wall));
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/exudyn_chain.py");
    let python = crate::bench_flex::exudyn_python(&a.out);
    let mut peer = Vec::new();
    match &python {
        Some(py) => {
            for h in [1e-2, 1e-3, 1e-4] {
                let out = Command::new(py)
                    .arg(&script)
                    .args([n.to_string(), t_end.to_string(), h.to_string()])
                    .output()?;
                if !out.status.success() {
                    table.push_str(&format!(
                        "| Exudyn gen-alpha | h {h:e} | - | failed | - | - | - |\n"
                    ));
                    continue;
                }
                let v: Value = serde_json::from_slice(&out.stdout)?;
                let p = v["last_body_position"].as_array().unwrap();
                let p = [
                    p[0].as_f64().unwrap(),
                    p[1].as_f64().unwrap(),
                    p[2].as_f64().unwrap(),
                ];
                let wall = v["wall_s"].as_f64().unwrap();
                let steps = v["steps"].as_f64().unwrap();
                table.push_str(&format!(
                    "| Exudyn {} gen-alpha | h {h:e} | {steps} | {wall:.4} | {:.0} | {:.2e} | {:.0} |\n",
                    v["exudyn"].as_str().unwrap_or(""),
                    steps / wall,
                    err(p),
                    v["peak_rss_mib"].as_f64().unwrap_or(f64::NAN)
                ));
                peer.push((err(p), wall));
            }
        }
        None => table.push_str("| Exudyn | - | - | not installed (pip failed) | - | - | - |\n"),
    }
    // Ratio at comparable accuracy: for each Exudyn run, the cheapest flexmb run at least as accurate.
    for (e, w) in &peer {
        if let Some((oe, ow)) = ours
            .iter()
            .filter(|(oe, _)| oe <= e)
            .min_by(|x, y| x.1.total_cmp(&y.1))
        {
            table.push_str(&format!("\nExudyn error {e:.1e} in {w:.3} s; flexmb reaches {oe:.1e} in {ow:.3} s: {:.1}x faster.", w / ow));
        }
    }
    table.push('\n');
    // The deployment-like scene.
    let deploy = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/scenes/deploy7.toml");
    if deploy.exists() {
        let dir = a.out.join("deploy7");
        let out = Command::new(&exe)
            .args([
                "simulate",
                deploy.to_str().unwrap(),
                "--out",
                dir.to_str().unwrap(),
                "--json",
            ])
            .output()?;
        if out.status.success() {
            let v: Value = serde_json::from_slice(&out.stdout)?;
            let (w, s) = (
                v["wall_s"].as_f64().unwrap_or(f64::NAN),
                v["steps"].as_f64().unwrap_or(f64::NAN),
            );
            table.push_str(&format!("\n7-body deployment-like scene (fixtures/scenes/deploy7.toml): {s} steps in {w:.3} s ({:.0} steps/s), {} latch events.\n", s / w, v["events"].as_array().map_or(0, |e| e.len())));
        }
    }
    println!("{table}");
    write_text(&a.out.join("mbd.md"), &table)?;
    Ok(())
}
