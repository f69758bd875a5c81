//! `cargo xtask study NAME [--quick] [--out DIR]`: what accuracy costs in time. Each study
//! writes `DIR/NAME/table.md`, `DIR/NAME/data.json` and `DIR/NAME/plot.png`, and prints the
//! table. Errors are against a closed form or a finer reference computed by the same code,
//! named in each table. `all` runs every study.

use crate::plot::{loglog, Series};
use crate::util::{write_text, AnyResult};
use clap::Args;
use mbd::scene::{BodySpec, ForceSpec, JointSpec, Scene, SimulationSpec};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// `mesh`, `eigen`, `integrator`, `baumgarte`, `coupling`, `modes`, `stiffening` or
    /// `all`.
    pub name: String,
    /// Small sizes (seconds; what CI runs).
    #[arg(long)]
    pub quick: bool,
    #[arg(long, default_value = "out/studies")]
    pub out: PathBuf,
}

pub fn run(a: StudyArgs) -> AnyResult<()> {
    let names: Vec<&str> = match a.name.as_str() {
        "all" => vec!["mesh", "eigen", "integrator", "baumgarte", "coupling", "modes", "stiffening"],
        n @ ("mesh" | "eigen" | "integrator" | "baumgarte" | "coupling" | "modes" | "stiffening") => vec![n],
        other => return Err(format!("unknown study \"{other}\"; available: mesh, eigen, integrator, baumgarte, coupling, modes, stiffening, all").into()),
    };
    for n in names {
        let dir = a.out.join(n);
        std::fs::create_dir_all(&dir)?;
        let table = match n {
            "mesh" => mesh(&dir, a.quick)?,
            "eigen" => eigen(&dir, a.quick)?,
            "integrator" => integrator(&dir, a.quick)?,
            "coupling" => coupling(&dir, a.quick)?,
            "modes" => modes_study(&dir, a.quick)?,
            "stiffening" => crate::study_stiffening::study(&dir, a.quick)?,
            _ => baumgarte(&dir, a.quick)?,
        };
        println!("{table}");
        write_text(&dir.join("table.md"), &table)?;
    }
    Ok(())
}

fn save(dir: &Path, rows: &[Value]) -> AnyResult<()> {
    write_text(&dir.join("data.json"), &serde_json::to_string_pretty(rows)?)
}

/// Simply supported square aluminium plate (1 m, h = 10 mm): first ten frequencies against
/// the Navier solution of Mindlin theory and against the finest mesh.
fn mesh(dir: &Path, quick: bool) -> AnyResult<String> {
    let sizes: &[usize] = if quick {
        &[8, 16, 32]
    } else {
        &[8, 16, 32, 64, 128]
    };
    let (e, nu, rho, h) = (7.0e10f64, 0.3f64, 2700.0f64, 0.01f64);
    let d = e * h.powi(3) / (12.0 * (1.0 - nu * nu));
    let s = 5.0 / 6.0 * e / (2.0 * (1.0 + nu)) * h;
    let exact = crate::analytic::navier_mindlin(
        1.0,
        1.0,
        [d, nu * d, d, (1.0 - nu) / 2.0 * d],
        [s, s],
        rho * h,
        rho * h.powi(3) / 12.0,
        10,
    );
    let mut results = Vec::new();
    for &n in sizes {
        let toml = format!(
            "[mesh]\nrect = {{ lx = 1.0, ly = 1.0, nx = {n}, ny = {n} }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {e}\nnu = {nu}\ndensity = {rho}\nthickness = {h}\n[[fix]]\nnodes = \"x0\"\ndofs = [3, 4]\n[[fix]]\nnodes = \"x1\"\ndofs = [3, 4]\n[[fix]]\nnodes = \"y0\"\ndofs = [3, 5]\n[[fix]]\nnodes = \"y1\"\ndofs = [3, 5]\n[[fix]]\nnodes = \"all\"\ndofs = [1, 2, 6]\n"
        );
        let model = fem::Model::from_toml(&toml, Path::new("study-mesh.toml"))?;
        let t = Instant::now();
        let r = fem::analysis::modal_analysis(
            &model,
            &fem::eigen::EigenOptions {
                modes: 10,
                ..Default::default()
            },
        )?;
        let time = t.elapsed().as_secs_f64();
        let w: Vec<f64> = r
            .solution
            .eigenvalues
            .iter()
            .map(|l| l.max(0.0).sqrt())
            .collect();
        results.push((n, r.system.dofs.free, w, time));
    }
    let finest = results.last().unwrap().2.clone();
    let mut table = String::from("Mesh density vs error of the first ten frequencies of a simply supported square plate (1 m, h/a = 0.01, MITC4). Reference: Navier solution of Mindlin theory (closed form) and the finest mesh.\n\n| n x n | DOF | max error vs Navier | rate | max error vs finest | assembly + eigen s |\n|---:|---:|---:|---:|---:|---:|\n");
    let mut rows = Vec::new();
    let (mut s1, mut s2) = (
        Series {
            label: "vs Navier (closed form)".into(),
            points: vec![],
        },
        Series {
            label: "vs finest mesh".into(),
            points: vec![],
        },
    );
    let mut prev: Option<f64> = None;
    for (k, (n, dofs, w, time)) in results.iter().enumerate() {
        let err: f64 = w
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0, f64::max);
        let errf: f64 = w
            .iter()
            .zip(&finest)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0, f64::max);
        let rate = prev.map(|p| (p / err).log2());
        prev = Some(err);
        table.push_str(&format!(
            "| {n} | {dofs} | {err:.3e} | {} | {} | {time:.3} |\n",
            rate.map_or("-".into(), |r| format!("{r:.2}")),
            if k + 1 == results.len() {
                "(reference)".into()
            } else {
                format!("{errf:.3e}")
            }
        ));
        s1.points.push((*time, err));
        if k + 1 < results.len() {
            s2.points.push((*time, errf));
        }
        rows.push(json!({"n": n, "dofs": dofs, "error_navier": err, "error_finest": errf, "time_s": time, "rate": rate}));
    }
    save(dir, &rows)?;
    loglog(
        &dir.join("plot.png"),
        "Mesh: frequency error vs time",
        "assembly + eigen time [s]",
        "max relative error, first 10 modes",
        &[s1, s2],
        true,
    )?;
    Ok(table)
}

/// Lanczos settings on the cantilevered sandwich panel: modes requested, block size and
/// tolerance vs time and the largest residual.
fn eigen(dir: &Path, quick: bool) -> AnyResult<String> {
    let (nx, ny) = if quick { (36, 20) } else { (174, 95) };
    let model = fem::Model::from_toml(
        &crate::bench::panel_model(nx, ny),
        Path::new("study-eigen.toml"),
    )?;
    let sys = fem::assembly::assemble(&model);
    let mut table = format!("Lanczos settings vs time and residual, cantilevered sandwich panel, {} DOF. Residual: max over modes of ||K phi - lambda M phi|| / ||K phi|| (floor ~ eps ||K|| / lambda).\n\n| modes | block | tol | eigensolve s | restarts | block applications | max residual |\n|---:|---:|---:|---:|---:|---:|---:|\n", sys.dofs.free);
    let mut rows = Vec::new();
    let mut by_tol = Series {
        label: "tolerance sweep (30 modes, block 8)".into(),
        points: vec![],
    };
    let configs: Vec<(usize, usize, f64)> = vec![
        (10, 8, 1e-11),
        (30, 8, 1e-11),
        (60, 8, 1e-11),
        (30, 4, 1e-11),
        (30, 16, 1e-11),
        (30, 8, 1e-5),
        (30, 8, 1e-8),
    ];
    for (modes, block, tol) in configs {
        let opts = fem::eigen::EigenOptions {
            modes,
            lanczos: fem::eigen::LanczosSettings {
                block,
                tol,
                ..Default::default()
            },
            dense_below: 0,
            sturm_check: false,
            ..Default::default()
        };
        let sol = fem::eigen::solve(&sys.k, &sys.m, &opts)?;
        let res = sol.residuals.iter().fold(0.0f64, |m, v| m.max(*v));
        let t = sol.timing.eigensolve + sol.timing.factorization + sol.timing.symbolic;
        table.push_str(&format!(
            "| {modes} | {block} | {tol:.0e} | {t:.3} | {} | {} | {res:.2e} |\n",
            sol.restarts, sol.operator_applications
        ));
        if modes == 30 && block == 8 {
            by_tol.points.push((t, res));
        }
        rows.push(json!({"modes": modes, "block": block, "tol": tol, "time_s": t, "restarts": sol.restarts, "applications": sol.operator_applications, "max_residual": res}));
    }
    by_tol.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    save(dir, &rows)?;
    loglog(
        &dir.join("plot.png"),
        "Eigen: residual vs time (tolerance sweep)",
        "factor + Lanczos time [s]",
        "max residual",
        &[by_tol],
        true,
    )?;
    Ok(table)
}

fn simulate_scene(
    scene: &mbd::scene::Scene,
) -> AnyResult<(mbd::simulate::Summary, Vec<f64>, Vec<String>)> {
    let (model, init) = scene.build("study.toml")?;
    let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
    let mut last = Vec::new();
    let summary = mbd::simulate::run(&model, &init, &settings, &mut |r| {
        last = r.to_vec();
        Ok(())
    })?;
    Ok((summary, last, mbd::simulate::columns(&model)))
}

/// Work-precision diagram: error of the last body's position at t_end vs wall time, for
/// DOPRI5 over tolerances and SDIRK2 over steps, on the smooth chain and on a stiff scene.
fn integrator(dir: &Path, quick: bool) -> AnyResult<String> {
    let n = if quick { 3 } else { 10 };
    let t_end = 2.0;
    let pos = |last: &[f64], cols: &[String], body: &str| -> [f64; 3] {
        let c = |s: &str| {
            last[cols
                .iter()
                .position(|x| x == &format!("{body}.{s}"))
                .unwrap()]
        };
        [c("x"), c("y"), c("z")]
    };
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let last_body = format!("link{}", n - 1);
    let base = crate::bench::chain(n, t_end, 1e-12);
    let (_, last, cols) = simulate_scene(&base)?;
    let reference = pos(&last, &cols, &last_body);
    let mut table = format!("Work-precision, {n}-link chain, {t_end} s: error = |last body position - reference| (m); reference: DOPRI5 at rtol 1e-12.\n\n| scene | integrator | setting | steps | wall s | error m |\n|---|---|---:|---:|---:|---:|\n");
    let mut rows = Vec::new();
    let mut sd = Series {
        label: "DOPRI5 (rtol 1e-3 .. 1e-10)".into(),
        points: vec![],
    };
    let mut ss = Series {
        label: "SDIRK2 (fixed step)".into(),
        points: vec![],
    };
    let rtols: &[f64] = if quick {
        &[1e-3, 1e-5, 1e-7, 1e-9]
    } else {
        &[1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    };
    for &rtol in rtols {
        let (s, last, cols) = simulate_scene(&crate::bench::chain(n, t_end, rtol))?;
        let e = dist(pos(&last, &cols, &last_body), reference);
        table.push_str(&format!(
            "| chain | dopri5 | rtol {rtol:.0e} | {} | {:.4} | {e:.3e} |\n",
            s.steps, s.wall_s
        ));
        sd.points.push((s.wall_s, e));
        rows.push(json!({"scene": "chain", "integrator": "dopri5", "rtol": rtol, "steps": s.steps, "wall_s": s.wall_s, "error": e}));
    }
    let steps: &[f64] = if quick {
        &[4e-3, 2e-3, 1e-3]
    } else {
        &[8e-3, 4e-3, 2e-3, 1e-3]
    };
    for &h in steps {
        let mut scene = crate::bench::chain(n, t_end, 1e-8);
        scene.simulation = scene.simulation.max_step(h).integrator("sdirk2");
        let (s, last, cols) = simulate_scene(&scene)?;
        let e = dist(pos(&last, &cols, &last_body), reference);
        table.push_str(&format!(
            "| chain | sdirk2 | h {h:.1e} | {} | {:.4} | {e:.3e} |\n",
            s.steps, s.wall_s
        ));
        ss.points.push((s.wall_s, e));
        rows.push(json!({"scene": "chain", "integrator": "sdirk2", "h": h, "steps": s.steps, "wall_s": s.wall_s, "error": e}));
    }
    let adaptive_rtols: &[f64] = if quick {
        &[1e-3, 1e-5]
    } else {
        &[1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
    };
    // Both implicit tableaus under error control: second order (sdirk2) and fourth
    // (esdirk4), whose steps grow as tol^(1/4) instead of tol^(1/2).
    let mut adaptive = Vec::new();
    for (name, label) in [
        ("sdirk2", "SDIRK2 (error-controlled)"),
        ("esdirk4", "ESDIRK4 (error-controlled)"),
    ] {
        let mut series = Series {
            label: label.into(),
            points: vec![],
        };
        for &rtol in adaptive_rtols {
            let mut scene = crate::bench::chain(n, t_end, rtol);
            scene.simulation = scene.simulation.integrator(name).adaptive(true);
            let (s, last, cols) = simulate_scene(&scene)?;
            let e = dist(pos(&last, &cols, &last_body), reference);
            table.push_str(&format!(
                "| chain | {name} adaptive | rtol {rtol:.0e} | {} | {:.4} | {e:.3e} |\n",
                s.steps, s.wall_s
            ));
            series.points.push((s.wall_s, e));
            rows.push(json!({"scene": "chain", "integrator": format!("{name}-adaptive"), "rtol": rtol, "steps": s.steps, "wall_s": s.wall_s, "error": e}));
        }
        adaptive.push(series);
    }
    // Stiff scene: a rod on a pivot held by a spring 1e6 x stiffer than gravity's m g / L.
    // DOPRI5's step count stops falling as the tolerance loosens: it is then limited by
    // stability (h ~ 3.3 / omega), not accuracy.
    let k: f64 = 1e6 * 2.0 * 9.81 / 1.2;
    let omega = (k * 0.36 / (2.0 * 1.44 / 3.0)).sqrt();
    table.push_str(&format!("\nStiff scene: rod pendulum with a spring of stiffness {k:.2e} N/m (fast mode omega ~ {omega:.0} rad/s, explicit stability limit ~ {:.1e} s, {:.0} steps per second of simulated time).\n\n| integrator | setting | steps (1 s) | wall s | stability-limited |\n|---|---:|---:|---:|:-:|\n", 3.3 / omega, omega / 3.3));
    let stiff = |integrator: &str, setting: &dyn Fn(SimulationSpec) -> SimulationSpec| {
        let sim = setting(SimulationSpec::new(1.0, 0.01).integrator(integrator));
        Scene::new(sim)
            .gravity([0.0, 0.0, -9.81])
            .body(
                BodySpec::rigid("rod", 2.0, [0.24, 0.24, 1e-4], [0.0, 0.0, -0.6])
                    .angular_velocity([0.0, 0.5, 0.0])
                    .velocity([-0.3, 0.0, 0.0]),
            )
            .joint(
                JointSpec::new("pivot", "revolute", "ground", "rod")
                    .point([0.0; 3])
                    .axis([0.0, 1.0, 0.0]),
            )
            .force(
                ForceSpec::tsda("ground", "rod", k, 0.0)
                    .point1([0.3, 0.0, -0.6])
                    .point2([0.0, 0.0, -0.6])
                    .free_length(0.3),
            )
    };
    for rtol in [1e-2, 1e-4, 1e-6] {
        let (s, _, _) = simulate_scene(&stiff("dopri5", &|m| m.tolerances(rtol, rtol * 1e-2)))?;
        // Within 3x of the stability count: the step is set by stability, not accuracy.
        let limited = (s.steps as f64) < 3.0 * omega / 3.3;
        table.push_str(&format!(
            "| dopri5 | rtol {rtol:.0e} | {} | {:.4} | {} |\n",
            s.steps,
            s.wall_s,
            if limited { "yes" } else { "no" }
        ));
        rows.push(json!({"scene": "stiff", "integrator": "dopri5", "rtol": rtol, "steps": s.steps, "wall_s": s.wall_s, "stability_limited": limited}));
    }
    for h in [1e-2, 1e-3] {
        let (s, _, _) = simulate_scene(&stiff("sdirk2", &|m| m.max_step(h)))?;
        table.push_str(&format!(
            "| sdirk2 | h {h:.0e} | {} | {:.4} | no |\n",
            s.steps, s.wall_s
        ));
        rows.push(json!({"scene": "stiff", "integrator": "sdirk2", "h": h, "steps": s.steps, "wall_s": s.wall_s}));
    }
    let stiff_rtols: &[f64] = if quick { &[1e-4] } else { &[1e-4, 1e-6] };
    for name in ["sdirk2", "esdirk4"] {
        for &rtol in stiff_rtols {
            let (s, _, _) = simulate_scene(&stiff(name, &|m| {
                m.adaptive(true)
                    .max_step(0.01)
                    .tolerances(rtol, rtol * 1e-2)
            }))?;
            table.push_str(&format!(
                "| {name} adaptive | rtol {rtol:.0e} | {} | {:.4} | no |\n",
                s.steps, s.wall_s
            ));
            rows.push(json!({"scene": "stiff", "integrator": format!("{name}-adaptive"), "rtol": rtol, "steps": s.steps, "wall_s": s.wall_s}));
        }
    }
    save(dir, &rows)?;
    loglog(
        &dir.join("plot.png"),
        "Integrators: work-precision (chain)",
        "wall time [s]",
        "error [m]",
        &[sd, ss].into_iter().chain(adaptive).collect::<Vec<_>>(),
        true,
    )?;
    Ok(table)
}

/// Baumgarte alpha = beta and projection vs constraint drift and step count (3-link chain,
/// loose tolerance rtol 1e-5, 5 s).
fn baumgarte(dir: &Path, quick: bool) -> AnyResult<String> {
    let t_end = if quick { 2.0 } else { 10.0 };
    let mut table = format!("Baumgarte stabilisation vs constraint drift, 3-link chain, {t_end} s, DOPRI5 rtol 1e-5. Drift: max |Phi| over the output rows.\n\n| alpha = beta 1/s | projection | steps | max violation | wall s |\n|---:|:-:|---:|---:|---:|\n");
    let mut rows = Vec::new();
    let mut sv = Series {
        label: "max violation".into(),
        points: vec![],
    };
    for (alpha, proj) in [
        (0.0, false),
        (1.0, false),
        (10.0, false),
        (100.0, false),
        (1000.0, false),
        (0.0, true),
    ] {
        let mut scene = crate::bench::chain(3, t_end, 1e-5);
        scene.simulation.output_step = 0.01;
        scene.simulation = scene.simulation.baumgarte(alpha, alpha).projection(proj);
        let (s, _, _) = simulate_scene(&scene)?;
        table.push_str(&format!(
            "| {alpha} | {} | {} | {:.3e} | {:.4} |\n",
            if proj { "on" } else { "off" },
            s.steps,
            s.max_constraint_violation,
            s.wall_s
        ));
        if !proj && alpha > 0.0 {
            sv.points.push((alpha, s.max_constraint_violation));
        }
        rows.push(json!({"alpha": alpha, "projection": proj, "steps": s.steps, "max_violation": s.max_constraint_violation, "wall_s": s.wall_s}));
    }
    save(dir, &rows)?;
    loglog(
        &dir.join("plot.png"),
        "Baumgarte: drift vs alpha = beta",
        "alpha = beta [1/s]",
        "max constraint violation",
        &[sv],
        true,
    )?;
    Ok(table)
}

/// What each inertia-coupling level and optional effect of the flexible bodies buys and
/// costs, on one wing of the folded deployment (2 flexible panels of 6 modes, free-floating, so
/// the main body turns):
/// change of the main body's attitude and of the panels' hinge-interface deformation
/// against the full model, and wall time.
fn coupling(dir: &Path, quick: bool) -> AnyResult<String> {
    let t_end = if quick { 1.0 } else { 10.0 };
    // The panel's model, body and modal files are work files, not results.
    let work = std::env::temp_dir().join(format!("flexmb-study-coupling-{}", std::process::id()));
    crate::bench_flex::prepare_deploy_panel(&work)?;
    let mut base = crate::bench_flex::deployment("dopri5", t_end, 1).base_dir(&work);
    base.simulation = base.simulation.tolerances(1e-9, 1e-11);
    let with_effects = |e: mbd::scene::EffectsSpec| base.clone().effects(e);
    let mut undamped = base.clone();
    for b in undamped.body.iter_mut().filter(|b| b.kind == "flexible") {
        b.damping_ratio = Some(mbd::scene::RatioSpec::One(0.0));
    }
    let effects = mbd::scene::EffectsSpec::default;
    let variants: Vec<(&str, mbd::scene::Scene)> = vec![
        ("full (reference)", base.clone()),
        (
            "no second-order coupling",
            with_effects(effects().second_order_coupling(false)),
        ),
        ("no modal damping", undamped),
        (
            "rigid panels (flexibility = false)",
            with_effects(effects().flexibility(false)),
        ),
    ];
    let run = |scene: &mbd::scene::Scene| -> AnyResult<(mbd::simulate::Summary, Vec<String>, Vec<Vec<f64>>)> {
        let (model, init) = scene.build("deploy.toml")?;
        let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
        let mut rows = Vec::new();
        let s = mbd::simulate::run(&model, &init, &settings, &mut |r| {
            rows.push(r.to_vec());
            Ok(())
        })?;
        Ok((s, mbd::simulate::columns(&model), rows))
    };
    let attitude = |cols: &[String], row: &[f64]| {
        let c = |n: &str| row[cols.iter().position(|x| x == n).unwrap()];
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            c("main.e0"),
            c("main.e1"),
            c("main.e2"),
            c("main.e3"),
        ))
    };
    let (ref_s, ref_cols, ref_rows) = run(&variants[0].1)?;
    let deform =
        |cols: &[String], row: &[f64]| cols.iter().position(|x| x == "panel2_a.q1").map(|k| row[k]);
    let ref_scale = ref_rows
        .iter()
        .filter_map(|r| deform(&ref_cols, r))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let mut table = format!("Inertia coupling and optional effects on one wing of the folded deployment of `bench flex` (main body, yoke, 2 flexible panels x 6 modes, free-floating so the main body turns, {t_end} s, DOPRI5 rtol 1e-9 so integration error is far below every effect). Attitude change: largest rotation between the main body's orientation and the reference's over the run. Deformation change: largest difference of the outer panel's first modal coordinate, relative to its largest value in the reference ({ref_scale:.3e}).\n\n| model | attitude change deg | deformation change | steps | wall s | flexible-body terms s |\n|---|---:|---:|---:|---:|---:|\n");
    let mut rows_json = Vec::new();
    let mut pts = Vec::new();
    for (k, (name, toml)) in variants.iter().enumerate() {
        let (s, cols, rows) = if k == 0 {
            (ref_s.clone(), ref_cols.clone(), ref_rows.clone())
        } else {
            run(toml)?
        };
        let n = rows.len().min(ref_rows.len());
        let mut att = 0.0f64;
        let mut def = 0.0f64;
        for i in 0..n {
            att = att.max(
                attitude(&cols, &rows[i])
                    .angle_to(&attitude(&ref_cols, &ref_rows[i]))
                    .to_degrees(),
            );
            let d = deform(&cols, &rows[i]).unwrap_or(0.0);
            def = def.max(
                (d - deform(&ref_cols, &ref_rows[i]).unwrap_or(0.0)).abs() / ref_scale.max(1e-300),
            );
        }
        let flex_t = s
            .effects_wall_s
            .get("flexible bodies")
            .copied()
            .unwrap_or(0.0);
        table.push_str(&format!(
            "| {name} | {att:.3e} | {def:.3e} | {} | {:.3} | {flex_t:.3} |\n",
            s.steps, s.wall_s
        ));
        rows_json.push(json!({"model": name, "attitude_change_deg": att, "deformation_change": def, "steps": s.steps, "wall_s": s.wall_s, "flexible_terms_s": flex_t}));
        if k > 0 {
            pts.push((s.wall_s, att.max(1e-12)));
        }
    }
    save(dir, &rows_json)?;
    std::fs::remove_dir_all(&work).ok();
    loglog(
        &dir.join("plot.png"),
        "Coupling level / effect: attitude change vs time",
        "wall time [s]",
        "main-body attitude change vs full model [deg]",
        &[Series {
            label: "no 2nd order, no damping, rigid".into(),
            points: pts,
        }],
        true,
    )?;
    Ok(table)
}

/// The paper's convergence test as a curve, and the choice of static modes: the
/// satellite orbit deployment with 1 to N fixed-interface normal modes per panel, alone
/// (dopri5, modes up to the configuration's frequency cutoff, as the pipeline's stage 4)
/// and with static modes (the pipeline's choice X, Z, RX, RZ, or X, Z only; sdirk2 with
/// error control at the pipeline's tolerances, every mode). Error of the first hinge
/// pair's total reaction (X, Z, RX, RZ on its panel) and of the main-body yaw against the
/// largest set with the full static set, and the run time.
fn modes_study(dir: &Path, quick: bool) -> AnyResult<String> {
    use crate::pipeline::{modes_below, pair_on_panel, rel_diff, yaw};
    use crate::satellite::{self, Config, Kind, PanelUse};
    let mut cfg = Config::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/satellite/satellite.toml"),
    )?;
    // The study compares responses, not stresses: its body files have no [stress], so
    // its scenes recover none.
    cfg.stress = None;
    // (normal modes, static components): [] = normal modes only.
    let full: Vec<usize> = vec![0, 2, 3, 5];
    let xz: Vec<usize> = vec![0, 2];
    let (sets, end_time): (Vec<(usize, Vec<usize>)>, f64) = if quick {
        (
            vec![
                (1, vec![]),
                (2, vec![]),
                (5, vec![]),
                (1, full.clone()),
                (5, xz.clone()),
                (5, full.clone()),
            ],
            8.0,
        )
    } else {
        let mut v: Vec<(usize, Vec<usize>)> = [1, 2, 3, 5, 10, 20, 30]
            .iter()
            .map(|&n| (n, vec![]))
            .collect();
        v.extend([1, 2, 5, 10].iter().map(|&n| (n, xz.clone())));
        v.extend([1, 2, 5, 10, 30].iter().map(|&n| (n, full.clone())));
        (v, cfg.simulation.end_time)
    };
    let work = std::env::temp_dir().join(format!("flexmb-study-modes-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let model = std::path::absolute(cfg.dir.join(&cfg.panel.model))?;
    let implicit = cfg.pipeline.implicit();
    let label = |c: &[usize]| -> String {
        if c.is_empty() {
            "none".into()
        } else {
            c.iter()
                .map(|&k| satellite::COMPONENTS[k])
                .collect::<Vec<_>>()
                .join(" ")
        }
    };
    let mut ws = procedure::Workspace::new(&work).map_err(|e| e.to_string())?;
    let mut runs = Vec::new();
    for (n, comps) in &sets {
        let tag = format!("n{n}_{}", label(comps).replace(' ', ""));
        let body_path = work.join(format!("panel_{tag}.body.toml"));
        let cases = satellite::table1_cases(comps);
        write_text(
            &body_path,
            &satellite::body_file(&model.display().to_string(), *n, &cases),
        )?;
        let body = modes::reduce(&modes::BodySpec::from_file(&body_path)?)?.body;
        let modal = work.join(format!("panel_{tag}.modal"));
        modes::modal_file::codec::write(&modal, &body)?;
        // Normal modes alone: dopri5 under the cutoff; with static modes: every mode.
        let (sel, kept, implicit) = if comps.is_empty() {
            let (sel, cut) = modes_below(&body, cfg.pipeline.frequency_cutoff);
            (sel, body.modes.len() - cut, None)
        } else {
            (
                mbd::scene::ModesSpec::Named("all".into()),
                body.modes.len(),
                Some(implicit),
            )
        };
        let root = |name: &str| body.interface(name).map(|i| i.position[0]).unwrap_or(0.0);
        let use_ = PanelUse {
            modal: format!("panel_{tag}.modal"),
            modes: sel,
            flexible: true,
            implicit,
            mass: body.invariants.mass,
            root_x: root("R1"),
            tip_x: root("R3"),
        };
        let t = Instant::now();
        let job = procedure::Job::new(
            format!("orbit_{tag}"),
            satellite::scene(&cfg, Kind::Orbit, &use_, end_time),
            vec![modal],
        );
        let run = ws
            .run_scene(&job, "study modes")
            .map_err(|e| e.to_string())?;
        runs.push((*n, label(comps), kept, run, t.elapsed().as_secs_f64()));
    }
    let reference = &runs.last().unwrap().3;
    let (ref_yaw, ref_pair) = (yaw(reference), pair_on_panel(reference, "a", 1));
    let mut table = format!("Satellite orbit deployment (fixtures/satellite, {end_time} s). Reference: {} normal modes with static modes on {} (the largest set). Normal modes alone: dopri5, modes above {} Hz left out (the pipeline's stage 4); with static modes: {} with error control (rtol {:e}), every mode. Reaction error: largest over X, Z, RX, RZ of the first hinge pair's total reaction on panel1_a, max difference over the run relative to the reference's peak; yaw error likewise for the main body's yaw.\n\n| normal modes | static modes on | simulated | reaction error | yaw error | steps | wall s |\n|---:|---|---:|---:|---:|---:|---:|\n", runs.last().unwrap().0, runs.last().unwrap().1, cfg.pipeline.frequency_cutoff, implicit.integrator.name(), implicit.rtol);
    let mut rows = Vec::new();
    // Per family: (label, (wall, reaction error) points, (wall, yaw error) points).
    type Family = (String, Vec<(f64, f64)>, Vec<(f64, f64)>);
    let mut series: Vec<Family> = Vec::new();
    let last = runs.len() - 1;
    for (k, (n, comps, kept, run, wall)) in runs.iter().enumerate() {
        let p = pair_on_panel(run, "a", 1);
        let er = [0usize, 2, 3, 5]
            .iter()
            .map(|&c| {
                rel_diff(
                    &p.iter().map(|x| x[c]).collect::<Vec<_>>(),
                    &ref_pair.iter().map(|x| x[c]).collect::<Vec<_>>(),
                )
            })
            .fold(0.0, f64::max);
        let ey = rel_diff(&yaw(run), &ref_yaw);
        table.push_str(&format!(
            "| {n} | {comps} | {kept} | {er:.3e} | {ey:.3e} | {} | {wall:.2} |\n",
            run.summary.steps
        ));
        rows.push(json!({"normal_modes": n, "static_modes_on": comps, "simulated": kept, "reaction_error": er, "yaw_error": ey, "steps": run.summary.steps, "wall_s": wall}));
        if k != last {
            let name = if comps == "none" {
                "normal modes only".to_string()
            } else {
                format!("+ static on {comps}")
            };
            if !series.iter().any(|s| s.0 == name) {
                series.push((name.clone(), Vec::new(), Vec::new()));
            }
            let s = series.iter_mut().find(|s| s.0 == name).unwrap();
            s.1.push((*wall, er.max(1e-16)));
            s.2.push((*wall, ey.max(1e-16)));
        }
    }
    save(dir, &rows)?;
    std::fs::remove_dir_all(&work).ok();
    let mut plot = Vec::new();
    for (name, r, y) in series {
        plot.push(Series {
            label: format!("reaction, {name}"),
            points: r,
        });
        plot.push(Series {
            label: format!("yaw, {name}"),
            points: y,
        });
    }
    loglog(
        &dir.join("plot.png"),
        "Normal and static modes per panel: error vs time (satellite orbit)",
        "wall time [s]",
        "error vs the largest set",
        &plot,
        true,
    )?;
    Ok(table)
}
