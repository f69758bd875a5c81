//! `cargo xtask bench kernels`: every kernel of the chain at three or more sizes, the
//! fitted growth exponent of each (time ~ size^p), the peak memory, and the floor of each
//! kernel on this machine: its flops over the measured dense matrix-multiply rate and its
//! bytes over the measured memory bandwidth, with the ratio of the measured time to it.
//!
//! - Machine (`fem::machine`): `dgemm` (faer, one core, n = 1024) and the memory read
//!   rate (a 256 MB array, one core).
//! - fem (`eigen --json` and `modes --json` in child processes, so each peak is its own):
//!   assembly, the numeric supernodal factorisation (floor: its flops, summed over the
//!   supernodes, at the dgemm rate), one application of the shift-invert operator in
//!   Lanczos (a forward and a backward solve on a block of b vectors: floor the larger of
//!   reading L twice at the read rate and 4 nnz(L) b flops at the dgemm rate), the
//!   whole Lanczos solve, and the static modes.
//! - mbd: the set-up, one evaluation of the equations of motion, one step and a whole run
//!   (2 s) of an N-link rigid chain from 8 to 512 links (m = 5 N rows: the sparse Schur
//!   complement and the envelope rank test make them linear in N), and one evaluation of
//!   a flexible pendulum against its number of modes.
//!
//! Everything runs on one core (the solvers use `Par::Seq`), so the one-core rates are the
//! right denominators. Output: `OUT/kernels.md` and stdout.

use crate::bench::{divisions, growth, hinged_panel_model, modes_body_with_static, panel_model};
use crate::util::{peak_rss_mib, write_text, AnyResult};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

struct FemRow {
    dofs: f64,
    assembly: f64,
    factor: f64,
    factor_flops: f64,
    factor_nnz: f64,
    lanczos: f64,
    /// The part of `lanczos` inside the operator's applications.
    operator: f64,
    applications: f64,
    block: f64,
    static_modes: f64,
    peak_eigen: f64,
    peak_modes: f64,
}

fn child_json(exe: &Path, args: &[&str]) -> AnyResult<Value> {
    let out = Command::new(exe).args(args).output()?;
    if !out.status.success() {
        return Err(format!("{args:?} failed: {}", String::from_utf8_lossy(&out.stderr)).into());
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn fem_row(exe: &Path, dir: &Path, target: usize, modes: usize) -> AnyResult<FemRow> {
    let (nx, ny) = divisions(target);
    std::fs::create_dir_all(dir)?;
    write_text(&dir.join("panel.toml"), &panel_model(nx, ny))?;
    write_text(&dir.join("hinged.toml"), &hinged_panel_model(nx, ny))?;
    write_text(
        &dir.join("body.toml"),
        &modes_body_with_static("hinged.toml", modes),
    )?;
    let e = child_json(
        exe,
        &[
            "eigen",
            dir.join("panel.toml").to_str().unwrap(),
            "--modes",
            &modes.to_string(),
            "--json",
        ],
    )?;
    let m = child_json(
        exe,
        &[
            "modes",
            dir.join("body.toml").to_str().unwrap(),
            "--out",
            dir.join("panel.modal").to_str().unwrap(),
            "--json",
        ],
    )?;
    let _ = std::fs::remove_file(dir.join("panel.modal"));
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let t = &e["timing_s"];
    Ok(FemRow {
        dofs: f(&e["dofs"]),
        assembly: f(&t["assembly"]),
        factor: f(&t["factorization"]) - f(&t["symbolic"]),
        factor_flops: f(&e["factor_flops"]),
        factor_nnz: f(&e["factor_nnz"]),
        lanczos: f(&t["eigensolve"]),
        operator: f(&t["operator"]),
        applications: f(&e["block_applications"]),
        block: f(&e["block_size"]),
        static_modes: f(&m["timing_s"]["static_modes"]),
        peak_eigen: f(&e["peak_rss_mib"]),
        peak_modes: f(&m["peak_rss_mib"]),
    })
}

/// (wall s, steps, evaluations) of a scene text run in `dir`.
fn run_scene(dir: &Path, text: &str) -> AnyResult<(f64, f64, f64)> {
    let path = dir.join("scene.toml");
    write_text(&path, text)?;
    let scene = mbd::scene::Scene::from_file(&path)?;
    let (model, init) = scene.build(&path.display().to_string())?;
    let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
    let s = mbd::simulate::run(&model, &init, &settings, &mut |_| Ok(()))?;
    Ok((s.wall_s, s.steps as f64, s.evaluations as f64))
}

pub fn bench_kernels(out: &Path, sizes: &[usize], modes: usize) -> AnyResult<()> {
    std::fs::create_dir_all(out)?;
    let exe = std::env::current_exe()?;
    eprintln!("machine rates ...");
    let gemm = fem::machine::dgemm_rate();
    let bw = fem::machine::read_rate();
    let mut md = format!(
        "## Machine (one core)\n\n| rate | value |\n|---|---:|\n| dgemm (faer, n = 1024) | {:.1} GFlop/s |\n| memory read (sum of a 256 MB array) | {:.1} GB/s |\n\n",
        gemm * 1e-9,
        bw * 1e-9
    );

    // fem kernels.
    let mut rows = Vec::new();
    for &target in sizes {
        eprintln!("fem at {target} DOF ...");
        rows.push(fem_row(
            &exe,
            &out.join(format!("kernels-{target}")),
            target,
            modes,
        )?);
    }
    md.push_str(&format!("## fem: assembly, factorisation, Lanczos ({modes} modes), static modes\n\nFloors: factorisation = its flops / dgemm rate; one operator application (forward + backward solve on a block of b vectors) = max(2 x 8 nnz(L) bytes / read rate, 4 nnz(L) b flops / dgemm rate). \"operator ms\": one application (the two solves and the product with M); \"Lanczos per application ms\": the whole Lanczos time (with orthogonalisation, restarts, eigenvectors and residuals) over the applications.\n\n| DOF | assembly s | nnz(L) | factor GFlop | factor s | factor floor s | ratio | Lanczos s | applications (b) | operator ms | its floor ms | ratio | Lanczos per application ms | ratio | static modes (8) s | peak MiB eigen | peak MiB modes |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"));
    for r in &rows {
        let ff = r.factor_flops / gemm;
        let (per_app, op) = (r.lanczos / r.applications, r.operator / r.applications);
        let app_floor = (16.0 * r.factor_nnz / bw).max(4.0 * r.factor_nnz * r.block / gemm);
        md.push_str(&format!(
            "| {:.0} | {:.3} | {:.3e} | {:.2} | {:.3} | {:.3} | {:.1} | {:.3} | {:.0} ({:.0}) | {:.3} | {:.3} | {:.1} | {:.3} | {:.1} | {:.3} | {:.0} | {:.0} |\n",
            r.dofs, r.assembly, r.factor_nnz, r.factor_flops * 1e-9, r.factor, ff, r.factor / ff, r.lanczos,
            r.applications, r.block, op * 1e3, app_floor * 1e3, op / app_floor, per_app * 1e3, per_app / app_floor,
            r.static_modes, r.peak_eigen, r.peak_modes
        ));
    }
    if rows.len() >= 2 {
        let x: Vec<f64> = rows.iter().map(|r| r.dofs).collect();
        let p = |f: &dyn Fn(&FemRow) -> f64| growth(&x, &rows.iter().map(f).collect::<Vec<_>>());
        md.push_str(&format!(
            "\nGrowth exponent p (time ~ DOF^p): assembly {:.2}, factorisation {:.2} (its flops {:.2}, nnz(L) {:.2}), Lanczos {:.2}, operator application {:.2}, static modes {:.2}; peak memory {:.2}.\n\n",
            p(&|r| r.assembly),
            p(&|r| r.factor),
            p(&|r| r.factor_flops),
            p(&|r| r.factor_nnz),
            p(&|r| r.lanczos),
            p(&|r| r.operator / r.applications),
            p(&|r| r.static_modes),
            p(&|r| r.peak_eigen)
        ));
    }

    // mbd: rigid chains.
    let dir = out.join("kernels-mbd");
    std::fs::create_dir_all(&dir)?;
    md.push_str("## mbd: an N-link rigid chain (revolute joints, gravity, 2 s, dopri5 rtol 1e-6)\n\nThe Schur complement (m = 5 N rows) goes dense up to 48 rows and sparse beyond (`mbd/src/sparse_schur.rs`: block tridiagonal for a chain, its AMD-ordered Cholesky O(m)); the rank test factors the rows' Gram matrix on its envelope (`redundancy::independent_rows`). Set-up: a run of 1 ms (model checks, rank test, first evaluations); evaluation: the rest of the 2 s run over its evaluations.\n\n| links | rows m | set-up s | evaluation us | per link us | step us | run s | steps |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    let links = [8usize, 16, 32, 64, 128, 256, 512];
    let mut chain = Vec::new();
    for &n in &links {
        eprintln!("chain of {n} ...");
        let (setup, _, setup_evals) = run_scene(&dir, &crate::bench::chain_scene(n, 1e-3, 1e-6))?;
        let (wall, steps, evals) = run_scene(&dir, &crate::bench::chain_scene(n, 2.0, 1e-6))?;
        let evaluation = (wall - setup).max(0.0) / (evals - setup_evals);
        md.push_str(&format!(
            "| {n} | {} | {setup:.3} | {:.1} | {:.2} | {:.1} | {wall:.3} | {steps:.0} |\n",
            5 * n,
            evaluation * 1e6,
            evaluation * 1e6 / n as f64,
            wall / steps * 1e6,
        ));
        chain.push((n as f64, evaluation, setup, wall));
    }
    let x: Vec<f64> = chain.iter().map(|c| c.0).collect();
    md.push_str(&format!(
        "\nGrowth exponent p (time ~ N^p): evaluation {:.2}, set-up {:.2}, run {:.2}.\n\n",
        growth(&x, &chain.iter().map(|c| c.1).collect::<Vec<_>>()),
        growth(&x, &chain.iter().map(|c| c.2).collect::<Vec<_>>()),
        growth(&x, &chain.iter().map(|c| c.3).collect::<Vec<_>>())
    ));

    // mbd: a flexible pendulum against its mode count.
    md.push_str("## mbd: one flexible body against its number of modes (the bench-flex pendulum, 1 s, dopri5 rtol 1e-6)\n\nPer evaluation: the mass matrix is solved through its 6 x 6 frame Schur complement (O(n)), the second-order inertia terms need 15 mat-vecs of n x n (15 n^2 multiply-adds: the floor at the dgemm rate).\n\n| modes n | evaluation us | its floor us | ratio |\n|---:|---:|---:|---:|\n");
    let mut flex = Vec::new();
    for &n in &[8usize, 16, 32, 64] {
        eprintln!("flexible pendulum with {n} modes ...");
        let d = dir.join(format!("flex-{n}"));
        crate::bench_flex::prepare_panel(&d, n)?;
        let (wall, _, evals) = run_scene(&d, &crate::bench_flex::pendulum_scene(1e-6))?;
        let floor = 30.0 * (n * n) as f64 / gemm;
        md.push_str(&format!(
            "| {n} | {:.1} | {:.2} | {:.0} |\n",
            wall / evals * 1e6,
            floor * 1e6,
            wall / evals / floor
        ));
        flex.push((n as f64, wall / evals));
    }
    let x: Vec<f64> = flex.iter().map(|c| c.0).collect();
    md.push_str(&format!(
        "\nGrowth exponent p (evaluation time ~ n^p): {:.2}. Peak memory of this process (all mbd runs): {:.0} MiB.\n",
        growth(&x, &flex.iter().map(|c| c.1).collect::<Vec<_>>()),
        peak_rss_mib()
    ));
    println!("{md}");
    write_text(&out.join("kernels.md"), &md)?;
    Ok(())
}
