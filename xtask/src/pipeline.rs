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
//! 8. the runs of the paper's figures (`paper.rs`): its 2 + 4 mode set, the ground test
//!    with friction and the friction study;
//! 9. `report.md` with tables and PNG plots (section 8: the paper figure by figure), and
//!    a VTK series of the deployment.

//!
//! The computation is the `procedure` crate's (`procedure::steps::run` on the satellite
//! preset `satellite::procedure`); this file runs it and renders its `Report`.

use crate::plot::{lines, loglog, Series};
use crate::satellite::{self, Config, COMPONENTS};
use crate::util::{write_text, AnyResult};
use clap::Args;
use flexmb_cli::procedure_cmd::{md_fe_modes, md_load_cases, md_stage_times, write_panel_modes};
use flexmb_cli::vtk_series::VtkWriter;
use indicatif::{ProgressBar, ProgressStyle};
use procedure::reactions::{component, joint_on_body, peak};
use procedure::steps::{Observer, PanelModes, Report, STAGES};
use procedure::{Procedure, Run};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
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

/// The built-in satellite configuration, `fixtures/satellite/satellite.toml`.
pub fn default_config() -> PathBuf {
    fixtures().join("satellite.toml")
}

/// The runs' columns and summary, as the `procedure` crate reads them.
pub use procedure::reactions::{modes_below, rel_diff};

/// The main body's yaw (rotation about world z, degrees) from its Euler parameters.
pub(crate) fn yaw(run: &Run) -> Vec<f64> {
    procedure::reactions::yaw(run, "main")
}

/// The reaction of a hinge pair on its panel (body2), in the panel's axes (FE x span,
/// FE y hinge line, FE z normal): `[X, Y, Z, RX, RY, RZ]` per output row.
pub(crate) fn pair_on_panel(run: &Run, wing: &str, fold: usize) -> Vec<[f64; 6]> {
    let g = format!(
        "{}+{}",
        satellite::hinge_name(wing, fold, 0),
        satellite::hinge_name(wing, fold, 1)
    );
    joint_on_body(run, &g, &format!("panel{fold}_{wing}"))
}

/// The progress bar, and the FE modes written as soon as they are known.
struct Progress<'a> {
    bar: ProgressBar,
    out: &'a Path,
}

impl Observer for Progress<'_> {
    fn stage(&mut self, index: usize) {
        if index > 0 {
            self.bar.inc(1);
        }
        self.bar.set_message(STAGES[index]);
    }
    fn panel_modes(&mut self, m: &PanelModes) -> procedure::Result<()> {
        write_panel_modes(self.out, m).map_err(|e| e.to_string())?;
        Ok(())
    }
}

pub fn run(a: PipelineArgs) -> AnyResult<()> {
    run_with_stop(a, Default::default())
}

/// [`run`], ended at the next run or reduction once `stop` is set (the Python package's
/// Ctrl-C).
pub fn run_with_stop(a: PipelineArgs, stop: Arc<AtomicBool>) -> AnyResult<()> {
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
    let proc_ = satellite::procedure(&cfg, &model_file, normal, end_time);
    let scenes = satellite::Scenes {
        config: &cfg,
        end_time,
    };
    let bar = ProgressBar::new(STAGES.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").unwrap());
    let mut ws = procedure::Workspace::new(out)
        .map_err(|e| e.to_string())?
        .with_writer(Box::new(VtkWriter))
        .with_stop(stop);
    let mut progress = Progress { bar, out };
    let series = out.join("vtk/deployment");
    let report = procedure::steps::run(
        &mut ws,
        &proc_,
        &scenes,
        normal,
        Some(&series),
        &mut progress,
    )
    .map_err(|e| e.to_string())?;
    progress.bar.set_message(crate::paper::STAGE);
    let extra = crate::paper::runs(&mut ws, &cfg, &proc_, &scenes, &report)?;
    progress.bar.set_message(crate::stiffening_runs::STAGE);
    let stiff = crate::stiffening_runs::runs(&mut ws, &cfg, &proc_, &report, end_time)?;
    let t = Instant::now();
    let c = Ctx {
        config_path: &config_path,
        model_file: &model_file,
        p: &proc_,
        r: &report,
    };
    let mut md = String::new();
    md.push_str(&md_modes(&c));
    md.push_str(&md_selection(&c));
    md.push_str(&md_convergence(&c));
    md.push_str(&md_finals(&c));
    md.push_str(&crate::design_loads::markdown(&cfg, &report));
    let paper = crate::paper::Paper {
        cfg: &cfg,
        p: &proc_,
        r: &report,
        x: &extra,
    };
    md.push_str(&crate::paper::markdown(&paper));
    if let Some(x) = &stiff {
        md.push_str(&crate::stiffening_runs::markdown(&cfg, x));
    }
    plots(out, &c)?;
    crate::paper::plots(out, &paper)?;
    md.push_str("\nPlots: `reaction_x.png`, `reaction_y.png`, `reaction_torque.png` (first hinge pair, rigid vs flexible), `yaw.png`, `hinge_angles.png` (with latch events), `cables.png` (12 m vs 18 m), `convergence.png`. VTK: `vtk/deployment/deployment.pvd` (the flexible orbit run, every tenth output row) and `vtk/modes.pvd` (panel modes). Every run's scene, results.csv and summary.json: `runs/`.\n\n");
    let report_s = t.elapsed().as_secs_f64();
    md.push_str(&md_stage_times(
        &report,
        &[
            procedure::StageTime {
                name: crate::paper::STAGE,
                seconds: extra.seconds,
            },
            procedure::StageTime {
                name: crate::stiffening_runs::STAGE,
                seconds: stiff.as_ref().map_or(0.0, |x| x.seconds),
            },
        ],
        ws.cache,
        report_s,
        t_total.elapsed().as_secs_f64(),
    ));
    let cache = ws.cache;
    write_text(&out.join("report.md"), &md)?;
    progress.bar.inc(1);
    progress.bar.finish_and_clear();
    for s in &report.stages {
        eprintln!("{:<28} {:8.2} s", s.name, s.seconds);
    }
    eprintln!("{:<28} {:8.2} s", crate::paper::STAGE, extra.seconds);
    if let Some(x) = &stiff {
        eprintln!("{:<28} {:8.2} s", crate::stiffening_runs::STAGE, x.seconds);
    }
    eprintln!("{:<28} {:8.2} s", STAGES[7], report_s);
    eprintln!(
        "first panel modes: {}",
        report
            .panel
            .report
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

/// What the report renders: the procedure's inputs and its result.
struct Ctx<'a> {
    config_path: &'a Path,
    model_file: &'a Path,
    p: &'a Procedure,
    r: &'a Report,
}

/// The title and sections 1 and 2: the FE modes and the normal-modes body.
fn md_modes(c: &Ctx) -> String {
    let mut md = String::new();
    let (model, report, end_time) = (&c.r.panel.model, &c.r.panel.report, c.p.end_time);
    let normal_body = &c.r.normal_body;
    let (cutoff, normal_cut) = (c.p.thresholds.frequency_cutoff, c.r.normal_run.left_out);
    let panel_mass = normal_body.invariants.mass;
    md.push_str("# flexmb pipeline report: satellite solar-array deployment\n\n");
    md.push_str(&format!("Configuration: `{}` (every assumed value, with its reason: `fixtures/satellite/README.md`). Panel model: `{}` ({} nodes, {} elements, {} free DOFs with the hinge nodes held, units {}). Simulated time {end_time} s per run.\n\n", c.config_path.display(), c.model_file.display(), model.mesh.nodes.len(), model.mesh.elements.len(), report.dofs, model.units));
    md.push_str("## 1. Panel modes (hinge nodes held)\n\n| mode | frequency Hz | residual |\n|---:|---:|---:|\n");
    md.push_str(&md_fe_modes(report));
    md.push_str("\nThe paper reports panel modes at 53.0 and 61.5 Hz without the panel's size, hinge positions or boundary conditions. With the reading of Table A1 stated in the README (skin moduli in MPa, core shear moduli in lb/in^2) and the panel held at its four hinge nodes, this model's frequencies are the ones above; nothing was tuned towards the paper's.\n\n");
    md.push_str(&format!("## 2. Modal body, normal modes\n\n{} fixed-interface modes, {:.3} to {:.3} Hz; panel mass {:.5} lbf s^2/in ({:.2} lb). The normal-modes run of stage 4 (explicit dopri5, whose step the highest mode bounds) keeps the modes at or below {cutoff} Hz (`[pipeline] frequency_cutoff`): {} of the normal modes are left out there. The runs with static modes (stages 6 and 7) keep every mode.\n\n", normal_body.modes.len(), normal_body.modes[0].frequency_hz, normal_body.modes.last().unwrap().frequency_hz, panel_mass, panel_mass * satellite::G, normal_cut));
    md
}

/// Sections 3 to 5: the rigid and normal-modes runs, the static-mode selection.
fn md_selection(c: &Ctx) -> String {
    let mut md = String::new();
    let (rigid, normal_run) = (&c.r.rigid, &c.r.normal_run.run);
    let (ranking, sel, sb) = (&c.r.ranking, &c.r.selection, &c.r.static_body);
    let implicit = c.p.thresholds.implicit;
    md.push_str("## 3. Rigid run\n\n");
    md.push_str(&format!("{} redundant hinge equations: {}.\n\nIndeterminate reactions (reported NaN in results.csv; each pair's total, `J1+J2.*`, is determinate): {}.\n\n{} steps, {:.2} s, {} latch events.\n\n", rigid.redundancy.equations.len(), rigid.redundancy.equations.join(", "), rigid.redundancy.indeterminate.join(", "), rigid.run.summary.steps, rigid.run.summary.wall_s, rigid.run.summary.events.len()));
    md.push_str("## 4. Normal-modes run\n\n");
    md.push_str(&format!("{} redundant equations ({}): with fixed-interface modes the hinge nodes do not deform, so every coaxial pair stays as redundant as on rigid bodies. {} steps, {:.2} s.\n\n", normal_run.summary.redundant_constraints.len(), if normal_run.summary.redundant_constraints.is_empty() { "none".to_string() } else { "the same pairs".to_string() }, normal_run.summary.steps, normal_run.summary.wall_s));
    md.push_str("## 5. Static-mode selection\n\nPeak reaction of each hinge pair on its panel over the normal-modes run, panel axes (X span, Y hinge line, Z normal; RY is the hinge axis, carried by the spring):\n\n| pair | X lbf | Y lbf | Z lbf | RX lbf in | RZ lbf in |\n|---|---:|---:|---:|---:|---:|\n");
    for (name, p) in &ranking.peaks {
        md.push_str(&format!(
            "| {name} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |\n",
            p[0], p[1], p[2], p[3], p[5]
        ));
    }
    md.push_str(&format!("\nThreshold: {:.0}% of the largest force ({:.3e} lbf) or moment ({:.3e} lbf in) peak. Chosen components: {}.\n\nLoad cases (the paper's Table 1 form; 1 = unit, 0 = fixed, free; interfaces not listed are fixed):\n\n| case | interface | X | Y | Z | RX | RY | RZ |\n|---|---|---|---|---|---|---|---|\n", sel.threshold * 100.0, ranking.force_max, ranking.moment_max, sel.chosen.iter().map(|&c| COMPONENTS[c]).collect::<Vec<_>>().join(", ")));
    md.push_str(&md_load_cases(&sel.cases));
    let hinge_determinate = &c.r.convergence.joint_determinate;
    md.push_str(&format!("\nThe `[[static_mode]]` tables are in `panel_static.body.toml`, the modal file `panel_static.modal`. In the floating frame the rigid-body motions these cases span (a unit at all four nodes is a translation) are removed by the orthonormalisation: {} cases leave {} static modes beside the {} normal ones; the stiffest reaches {:.0} Hz.\n\nThese runs (stages 6 and 7) use `integrator = \"{}\"` with `adaptive = true` (rtol {:e}, atol {:e}, max_step {} s; `[pipeline] static_*`): the static modes are too stiff for the explicit method (about 1e5 steps per simulated second), and the L-stable implicit method damps what its step does not resolve. With them the hinge equations of each panel are no longer redundant in {}: each hinge's reaction in those components is determinate, not only its pair's. The components without a static mode stay indeterminate (NaN in `results.csv`, listed in `summary.json`).\n\n", sel.cases.len(), sb.kept, c.r.normal, sb.max_hz, implicit.integrator.name(), implicit.rtol, implicit.atol, implicit.max_step, if hinge_determinate.is_empty() { "no component".to_string() } else { hinge_determinate.join(", ") }));
    md
}

/// Section 6: the convergence test.
fn md_convergence(c: &Ctx) -> String {
    let mut md = String::new();
    let conv = &c.r.convergence;
    md.push_str("## 6. Convergence on the number of normal modes\n\nEach set with the chosen static modes, orthonormalised together (the paper's step 5). Error against the largest set: the reaction of the first hinge h10_a on panel1_a in the chosen components (its pair h10_a+h11_a where a component stays indeterminate), and the main-body yaw; max difference over the run relative to the reference's peak. Wall time: the simulation alone.\n\n| normal modes | static modes | modes simulated | reaction error | yaw error | steps | wall s |\n|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &conv.rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {} | {:.2} |\n",
            r.normal,
            r.simulated.saturating_sub(r.normal),
            r.simulated,
            r.reaction_error,
            r.yaw_error,
            r.steps,
            r.wall_s
        ));
    }
    md.push_str(&format!("\nPicked: {} normal modes with the static modes ({} modes simulated per panel, `{}`), the smallest set within {:.0}% of the reference in both.\n\n", conv.picked, c.r.finals.simulated, c.r.finals.modal, conv.tolerance * 100.0));
    md
}

/// Section 7: the final runs and the latch events of the flexible orbit run.
fn md_finals(c: &Ctx) -> String {
    let mut md = String::new();
    let m = &c.p.monitor;
    md.push_str("## 7. Final runs\n\nFlexible runs: the picked set with its static modes; rigid runs: the same file with `flexibility = false`. The hinge h10_a alone is indeterminate on rigid panels (shown as NaN).\n\n| run | steps | wall s | latch events | redundant equations | max violation | peak pair reaction X on panel1_a lbf | peak h10_a reaction X lbf | final yaw deg |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    let mut row = |name: &str, r: &Run| {
        let p = joint_on_body(r, &m.group, &m.body);
        let hx = component(&joint_on_body(r, &m.joint, &m.body), 0);
        let y = yaw(r);
        md.push_str(&format!(
            "| {name} | {} | {:.2} | {} | {} | {:.1e} | {:.3e} | {} | {:.4} |\n",
            r.summary.steps,
            r.summary.wall_s,
            r.summary.events.len(),
            r.summary.redundant_constraints.len(),
            r.summary.max_constraint_violation,
            peak(&component(&p, 0)),
            if hx.iter().all(|v| v.is_finite()) {
                format!("{:.3e}", peak(&hx))
            } else {
                "NaN".to_string()
            },
            y.last().copied().unwrap_or(f64::NAN)
        ));
    };
    row("orbit, rigid", &c.r.rigid.run);
    row("orbit, flexible", &c.r.finals.primary);
    for g in &c.r.finals.cases {
        row(&format!("ground test {}, flexible", g.label), &g.flexible);
        row(&format!("ground test {}, rigid", g.label), &g.rigid);
    }
    md.push_str("\nLatch events (orbit, flexible):\n\n| time s | joint | peak reaction lbf |\n|---:|---|---:|\n");
    for e in &c.r.finals.primary.summary.events {
        md.push_str(&format!(
            "| {:.4} | {} | {:.3e} |\n",
            e.time, e.joint, e.peak_reaction
        ));
    }
    md
}

/// A history against the run's time.
fn ts(r: &Run, v: &[f64]) -> Vec<(f64, f64)> {
    r.time().into_iter().zip(v.iter().copied()).collect()
}

/// The report's PNG plots.
fn plots(out: &Path, c: &Ctx) -> AnyResult<()> {
    let (rigid, orbit) = (&c.r.rigid.run, &c.r.finals.primary);
    let m = &c.p.monitor;
    let events: Vec<f64> = orbit.summary.events.iter().map(|e| e.time).collect();
    for (k, file, label) in [
        (0usize, "reaction_x.png", "X (span) force lbf"),
        (1, "reaction_y.png", "Y (hinge line) force lbf"),
        (3, "reaction_torque.png", "RX torque lbf in"),
    ] {
        let pr = joint_on_body(rigid, &m.group, &m.body);
        let pf = joint_on_body(orbit, &m.group, &m.body);
        let hf = joint_on_body(orbit, &m.joint, &m.body);
        let mut series = vec![
            Series {
                label: "pair, rigid".into(),
                points: ts(rigid, &component(&pr, k)),
            },
            Series {
                label: "pair, flexible".into(),
                points: ts(orbit, &component(&pf, k)),
            },
        ];
        // The single hinge where the static modes make it determinate.
        if hf.iter().all(|x| x[k].is_finite()) {
            series.push(Series {
                label: "h10_a alone, flexible".into(),
                points: ts(orbit, &component(&hf, k)),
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
            points: ts(rigid, &yaw(rigid)),
        },
        Series {
            label: "orbit, flexible".into(),
            points: ts(orbit, &yaw(orbit)),
        },
    ];
    for g in &c.r.finals.cases {
        yaw_series.push(Series {
            label: format!("ground {}", g.label),
            points: ts(&g.flexible, &yaw(&g.flexible)),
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
    angle_plots(out, c, &events)?;
    convergence_plot(out, c);
    Ok(())
}

/// The hinge angles of the orbit run and of the ground tests.
fn angle_plots(out: &Path, c: &Ctx, events: &[f64]) -> AnyResult<()> {
    let orbit = &c.r.finals.primary;
    let angle_series: Vec<Series> = (0..3)
        .map(|k| {
            let n = satellite::hinge_name("a", k, 0);
            Series {
                label: n.clone(),
                points: ts(orbit, &orbit.col(&format!("{n}.angle"))),
            }
        })
        .collect();
    lines(
        &out.join("hinge_angles.png"),
        "Hinge angles, wing a (orbit, flexible); grey: latch events",
        "time [s]",
        "angle [deg]",
        &angle_series,
        events,
    )?;
    let cable_series: Vec<Series> =
        c.r.finals
            .cases
            .iter()
            .flat_map(|g| {
                (1..3).map(move |k| {
                    let n = satellite::hinge_name("a", k, 0);
                    Series {
                        label: format!("{n}, {} cables", g.label),
                        points: ts(&g.flexible, &g.flexible.col(&format!("{n}.angle"))),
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
    Ok(())
}

/// Error and wall time against the number of normal modes (best effort, as before).
fn convergence_plot(out: &Path, c: &Ctx) {
    let rows = &c.r.convergence.rows;
    loglog(
        &out.join("convergence.png"),
        "Convergence on the number of normal modes (with static modes)",
        "normal modes per panel",
        "error vs largest set (reaction, yaw)",
        &[
            Series {
                label: "reaction".into(),
                points: rows
                    .iter()
                    .filter(|r| r.reaction_error > 0.0)
                    .map(|r| (r.normal as f64, r.reaction_error))
                    .collect(),
            },
            Series {
                label: "yaw".into(),
                points: rows
                    .iter()
                    .filter(|r| r.yaw_error > 0.0)
                    .map(|r| (r.normal as f64, r.yaw_error))
                    .collect(),
            },
            Series {
                label: "wall time [s]".into(),
                points: rows.iter().map(|r| (r.normal as f64, r.wall_s)).collect(),
            },
        ],
        true,
    )
    .ok();
}
