//! `flexmb procedure PROC.toml [--out DIR]` (= `cargo xtask procedure`): the paper's
//! Fig. 2 procedure on the structure of a procedure file (docs/procedure-file.md):
//! `procedure::file` reads it into the typed `Procedure` and the generic `FileScenes`,
//! `procedure::steps::run` runs every step into `DIR` (the reductions, `runs/NAME/`, the
//! cache), and this file renders the `Report` as `DIR/report.md`. The satellite's own
//! renderer is `xtask/src/pipeline.rs`, which shares [`write_panel_modes`],
//! [`md_load_cases`] and [`VtkWriter`] with this one.

use crate::util::{write_text, AnyResult};
use crate::vtk_series::VtkWriter;
use clap::Args;
use fem::io::vtk;
use procedure::reactions::{component, joint_on_body, peak, yaw};
use procedure::steps::{Observer, PanelModes, Report, STAGES};
use procedure::{ProcedureFile, Run, COMPONENTS};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct ProcedureArgs {
    /// The procedure file (docs/procedure-file.md).
    pub file: PathBuf,
    /// Output folder (default: out/procedure/NAME, NAME the flexible component's).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Normal modes of the largest set (default: the file's `flexible.normal_modes`).
    #[arg(long)]
    pub modes: Option<usize>,
}

/// Each stage on stderr as it starts; the FE modes written as soon as they are known.
struct Log<'a> {
    out: &'a Path,
}

impl Observer for Log<'_> {
    fn stage(&mut self, index: usize) {
        eprintln!("[{}/{}] {}", index + 1, STAGES.len(), STAGES[index]);
    }
    fn panel_modes(&mut self, m: &PanelModes) -> procedure::Result<()> {
        write_panel_modes(self.out, m).map_err(|e| e.to_string())?;
        Ok(())
    }
}

pub fn run(a: ProcedureArgs) -> AnyResult<()> {
    run_with_stop(a, Default::default()).map(|_| ())
}

/// [`run`], ended at the next run or reduction once `stop` is set (the Python package's
/// Ctrl-C); returns the output folder.
pub fn run_with_stop(a: ProcedureArgs, stop: Arc<AtomicBool>) -> AnyResult<PathBuf> {
    let t_total = Instant::now();
    let pf = procedure::file::from_file(&a.file).map_err(|e| e.to_string())?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out/procedure").join(&pf.procedure.flexible.name));
    std::fs::create_dir_all(&out)?;
    let normal = a.modes.unwrap_or(pf.procedure.flexible.normal_modes);
    if normal == 0 {
        return Err("--modes must be at least 1".into());
    }
    let mut ws = procedure::Workspace::new(&out)
        .map_err(|e| e.to_string())?
        .with_writer(Box::new(VtkWriter))
        .with_stop(stop);
    let series = out.join("vtk/deployment");
    let report = procedure::steps::run(
        &mut ws,
        &pf.procedure,
        &pf.scenes,
        normal,
        Some(&series),
        &mut Log { out: &out },
    )
    .map_err(|e| e.to_string())?;
    let t = Instant::now();
    let mut md = String::new();
    md.push_str(&md_modes(&pf, &report));
    md.push_str(&md_selection(&pf, &report));
    md.push_str(&md_convergence(&report));
    md.push_str(&md_finals(&pf, &report));
    md.push_str("\nVTK: `vtk/deployment/deployment.pvd` (the final primary run, every tenth output row) and `vtk/modes.pvd` (FE modes). Every run's scene, results.csv and summary.json: `runs/`.\n\n");
    md.push_str(&md_stage_times(
        &report,
        &[],
        report.cache,
        t.elapsed().as_secs_f64(),
        t_total.elapsed().as_secs_f64(),
    ));
    let cache = report.cache;
    write_text(&out.join("report.md"), &md)?;
    eprintln!("cache: {} reused, {} recomputed", cache.hits, cache.misses);
    eprintln!(
        "wrote {} (total {:.1} s)",
        out.join("report.md").display(),
        t_total.elapsed().as_secs_f64()
    );
    Ok(out)
}

/// The title, the inputs, and sections 1 and 2: the FE modes and the normal-modes body.
fn md_modes(pf: &ProcedureFile, r: &Report) -> String {
    let p = &pf.procedure;
    let (model, report) = (&r.panel.model, &r.panel.report);
    let mut md = format!("# flexmb procedure report: {}\n\n", pf.title);
    let scenes: Vec<String> = pf
        .scenes
        .files
        .iter()
        .map(|f| format!("`{}`", f.display()))
        .collect();
    md.push_str(&format!("Procedure file: `{}`. Scenes: {} (primary: {}). Flexible component `{}`: FE model `{}` ({} nodes, {} elements, {} free DOFs with the interface nodes held, units {}), used by the bodies {}. Simulated time {} s per run.\n\n", pf.path.display(), scenes.join(", "), pf.primary_label, p.flexible.name, p.flexible.model_file.display(), model.mesh.nodes.len(), model.mesh.elements.len(), report.dofs, model.units, pf.scenes.bodies.join(", "), p.end_time));
    md.push_str("## 1. FE modes (interface nodes held)\n\n| mode | frequency Hz | residual |\n|---:|---:|---:|\n");
    md.push_str(&md_fe_modes(report));
    let b = &r.normal_body;
    md.push_str(&format!("\n## 2. Modal body, normal modes\n\n{} fixed-interface modes, {:.3} to {:.3} Hz; mass {:.6}. The normal-modes run (explicit dopri5) keeps the modes at or below {} Hz (`thresholds.frequency_cutoff`): {} left out there. The runs with static modes keep every mode.\n\n", b.modes.len(), b.modes[0].frequency_hz, b.modes.last().map_or(f64::NAN, |m| m.frequency_hz), b.invariants.mass, p.thresholds.frequency_cutoff, r.normal_run.left_out));
    md
}

/// Sections 3 to 5: the rigid and normal-modes runs, the static-mode selection.
fn md_selection(pf: &ProcedureFile, r: &Report) -> String {
    let p = &pf.procedure;
    let (rigid, normal_run) = (&r.rigid, &r.normal_run.run);
    let (ranking, sel, sb) = (&r.ranking, &r.selection, &r.static_body);
    let none = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let mut md = String::from("## 3. Rigid run\n\n");
    md.push_str(&format!("{} redundant constraint equations: {}.\n\nIndeterminate reactions (NaN in results.csv; a coaxial group's total, `J1+J2.*`, is determinate): {}.\n\n{} steps, {:.2} s, {} latch events.\n\n", rigid.redundancy.equations.len(), none(&rigid.redundancy.equations), none(&rigid.redundancy.indeterminate), rigid.run.summary.steps, rigid.run.summary.wall_s, rigid.run.summary.events.len()));
    md.push_str("## 4. Normal-modes run\n\n");
    md.push_str(&format!("{} redundant constraint equations (fixed-interface modes leave the interface nodes undeformed). {} steps, {:.2} s, {} latch events.\n\n", normal_run.summary.redundant_constraints.len(), normal_run.summary.steps, normal_run.summary.wall_s, normal_run.summary.events.len()));
    md.push_str("## 5. Static-mode selection\n\nPeak reaction of each ranked joint group on its body over the normal-modes run, in the body's axes (the body's FE axes):\n\n| joints | body | X | Y | Z | RX | RY | RZ |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
    for ((name, pk), g) in ranking.peaks.iter().zip(&p.ranked) {
        md.push_str(&format!(
            "| {name} | {} | {:.4e} | {:.4e} | {:.4e} | {:.4e} | {:.4e} | {:.4e} |\n",
            g.body, pk[0], pk[1], pk[2], pk[3], pk[4], pk[5]
        ));
    }
    let chosen: Vec<&str> = sel.chosen.iter().map(|&c| COMPONENTS[c]).collect();
    md.push_str(&format!("\nThreshold: {:.0}% of the largest force ({:.4e}) or moment ({:.4e}) peak; RY (the hinge axis, carried by the spring) is not ranked. Chosen components: {}.\n\nLoad cases (the paper's Table 1 form; 1 = unit, 0 = fixed, free; interfaces not listed are fixed):\n\n| case | interface | X | Y | Z | RX | RY | RZ |\n|---|---|---|---|---|---|---|---|\n", sel.threshold * 100.0, ranking.force_max, ranking.moment_max, if chosen.is_empty() { "none".to_string() } else { chosen.join(", ") }));
    md.push_str(&md_load_cases(&sel.cases));
    let det = &r.convergence.joint_determinate;
    md.push_str(&format!("\n{} load cases leave {} static modes beside the {} normal ones (`{}_static.modal`); the stiffest reaches {:.0} Hz. The runs with static modes use `integrator = \"sdirk2\"`, `adaptive = true` (rtol {:e}, atol {:e}, max_step {} s; `[thresholds.implicit]`). With them `{}` alone is determinate in: {}.\n\n", sel.cases.len(), sb.kept, r.normal, p.flexible.name, sb.max_hz, p.thresholds.implicit.rtol, p.thresholds.implicit.atol, p.thresholds.implicit.max_step, p.monitor.joint, if det.is_empty() { "no component".to_string() } else { det.join(", ") }));
    md
}

/// Section 6: the convergence test.
fn md_convergence(r: &Report) -> String {
    let conv = &r.convergence;
    let mut md = String::from("## 6. Convergence on the number of normal modes\n\nEach set with the chosen static modes, orthonormalised together. Error against the largest set: the monitored reaction in the chosen components and the monitored yaw, max difference over the run relative to the reference's peak.\n\n| normal modes | static modes | modes simulated | reaction error | yaw error | steps | wall s |\n|---:|---:|---:|---:|---:|---:|---:|\n");
    for c in &conv.rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {} | {:.2} |\n",
            c.normal,
            c.simulated.saturating_sub(c.normal),
            c.simulated,
            c.reaction_error,
            c.yaw_error,
            c.steps,
            c.wall_s
        ));
    }
    md.push_str(&format!("\nPicked: {} normal modes with the static modes ({} modes simulated per body, `{}`), the smallest set within {:.0}% of the reference in both.\n\n", conv.picked, r.finals.simulated, r.finals.modal, conv.tolerance * 100.0));
    md
}

/// Largest change of a 3-vector history `NAME.x, .y, .z` from its first row.
fn drift(run: &Run, prefix: &str, axes: [&str; 3]) -> f64 {
    let c: Vec<Vec<f64>> = axes
        .iter()
        .map(|a| run.col(&format!("{prefix}.{a}")))
        .collect();
    (0..c[0].len())
        .map(|i| {
            (0..3)
                .map(|k| (c[k][i] - c[k][0]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Section 7: the final runs, their momentum, and the latch events of the primary run.
fn md_finals(pf: &ProcedureFile, r: &Report) -> String {
    let m = &pf.procedure.monitor;
    let mut md = format!("## 7. Final runs\n\nFlexible runs: the picked set with its static modes; rigid runs: the same modal file with `flexibility = false`. Momentum: the largest change of the total linear momentum `p` and angular momentum `h` (about the world origin) from their initial values (both conserved when no external force acts).\n\n| run | steps | wall s | latch events | redundant equations | max violation | peak {} X on {} | max abs(p - p0) | max abs(h - h0) | final {} yaw deg |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n", m.group, m.body, m.yaw_body);
    let mut row = |name: &str, run: &Run| {
        let g = joint_on_body(run, &m.group, &m.body);
        md.push_str(&format!(
            "| {name} | {} | {:.2} | {} | {} | {:.1e} | {:.4e} | {:.3e} | {:.3e} | {:.4} |\n",
            run.summary.steps,
            run.summary.wall_s,
            run.summary.events.len(),
            run.summary.redundant_constraints.len(),
            run.summary.max_constraint_violation,
            peak(&component(&g, 0)),
            drift(run, "momentum", ["px", "py", "pz"]),
            drift(run, "momentum", ["hx", "hy", "hz"]),
            yaw(run, &m.yaw_body).last().copied().unwrap_or(f64::NAN)
        ));
    };
    row(&format!("{}, rigid", pf.primary_label), &r.rigid.run);
    row(
        &format!("{}, flexible", pf.primary_label),
        &r.finals.primary,
    );
    for g in &r.finals.cases {
        row(&format!("{}, flexible", g.label), &g.flexible);
        row(&format!("{}, rigid", g.label), &g.rigid);
    }
    md.push_str(&format!(
        "\nLatch events ({}, flexible):\n\n| time s | joint | peak reaction |\n|---:|---|---:|\n",
        pf.primary_label
    ));
    for e in &r.finals.primary.summary.events {
        md.push_str(&format!(
            "| {:.4} | {} | {:.4e} |\n",
            e.time, e.joint, e.peak_reaction
        ));
    }
    md
}

/// `panel_modes.json` and `.csv` (the `eigen --json` contract) and `vtk/modes.pvd`.
pub fn write_panel_modes(out: &Path, m: &PanelModes) -> AnyResult<()> {
    write_text(
        &out.join("panel_modes.json"),
        &serde_json::to_string_pretty(&m.report)?,
    )?;
    write_text(&out.join("panel_modes.csv"), &m.report.to_csv())?;
    let r = &m.analysis;
    let mut entries = Vec::new();
    for c in 0..r.solution.vectors.ncols().min(10) {
        let col: Vec<f64> = (0..r.solution.vectors.nrows())
            .map(|i| r.solution.vectors[(i, c)])
            .collect();
        let full = r.system.dofs.expand(&col);
        let name = format!("mode_{:03}.vtu", c + 1);
        vtk::write_vtu(
            &out.join("vtk").join(&name),
            &m.model.mesh,
            &[vtk::NodalField {
                name: "mode".into(),
                values: &full,
            }],
        )?;
        entries.push(((c + 1) as f64, name));
    }
    vtk::write_pvd(&out.join("vtk/modes.pvd"), &entries)?;
    Ok(())
}

/// The rows of the Table-1 load-case table (1 = unit, 0 = fixed, free), one per case and
/// interface.
pub fn md_load_cases(cases: &[procedure::LoadCase]) -> String {
    let mut md = String::new();
    for (k, case) in cases.iter().enumerate() {
        for (i, (itf, row)) in case.rows.iter().enumerate() {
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
    md
}

/// The report's stage-time table (with the rendering stage, `report_s`, and the whole
/// run's `total_s`) and its cache line; the pipeline's report shares it.
/// The stage-time table: the procedure's stages, the caller's `extra` stages, the report,
/// the total, and the workspace's `cache` counts.
pub fn md_stage_times(
    report: &Report,
    extra: &[procedure::StageTime],
    cache: procedure::Cache,
    report_s: f64,
    total_s: f64,
) -> String {
    let mut md = String::from("## Stage times\n\n| stage | s |\n|---|---:|\n");
    let last = procedure::StageTime {
        name: STAGES[7],
        seconds: report_s,
    };
    for s in report
        .stages
        .iter()
        .chain(extra)
        .chain(std::iter::once(&last))
    {
        md.push_str(&format!("| {} | {:.2} |\n", s.name, s.seconds));
    }
    md.push_str(&format!("| total | {total_s:.2} |\n"));
    md.push_str(&format!("\nCache: {} of {} reductions and runs reused (content hash of their inputs; their outputs checked by hash), {} recomputed.\n", cache.hits, cache.hits + cache.misses, cache.misses));
    md
}

/// The FE modes' table rows (the first ten: frequency, residual) and the Sturm check
/// line, shared by the procedure's and the pipeline's reports.
pub fn md_fe_modes(report: &fem::analysis::EigenReport) -> String {
    let mut md = String::new();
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
    md
}
