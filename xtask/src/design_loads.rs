//! The pipeline report's design loads (section 7b): for every latch event of the
//! flexible final runs, the peak hinge load and each panel's peak face-sheet von Mises
//! stress and core shear in the event's window, with their elements and the margins of
//! safety against `[stress]`'s allowables. The stresses are the runs' recovery from the
//! panels' stress modes (`[outputs] stress`, docs/stress-output.md).

use crate::satellite::{Config, StressSettings};
use mbd::simulate::StressPeak;
use procedure::steps::Report;
use procedure::Run;

/// Margin of safety `allowable / (factor peak) - 1`.
fn margin(allowable: f64, factor: f64, peak: f64) -> f64 {
    if peak > 0.0 {
        allowable / (factor * peak) - 1.0
    } else {
        f64::INFINITY
    }
}

fn cells(p: &StressPeak, st: &StressSettings) -> String {
    format!(
        "{:.4e} @{} | {:+.2} | {:.4e} @{} | {:+.2}",
        p.face_vm,
        p.face_elem,
        margin(st.face_allowable, st.factor_of_safety, p.face_vm),
        p.core_shear,
        p.core_elem,
        margin(st.core_allowable, st.factor_of_safety, p.core_shear)
    )
}

/// The rows of one run: one per latch event and panel, then the run's peaks.
fn run_rows(label: &str, run: &Run, st: &StressSettings) -> String {
    let mut md = String::new();
    for e in &run.summary.events {
        for p in &e.stress {
            md.push_str(&format!(
                "| {label} | {:.4} {} | {:.3e} | {} | {} |\n",
                e.time,
                e.joint,
                e.peak_reaction,
                p.body,
                cells(p, st)
            ));
        }
    }
    for p in &run.summary.stress_peaks {
        md.push_str(&format!(
            "| {label} | whole run (face at {:.4} s, core at {:.4} s) | | {} | {} |\n",
            p.face_time,
            p.core_time,
            p.body,
            cells(p, st)
        ));
    }
    md
}

/// The mode-count study of the stresses: per convergence run, the relative error of each
/// panel's run peaks (face von Mises, core shear) against the largest set, beside the
/// monitored reaction's error and the run's cost.
fn convergence(r: &Report) -> String {
    let conv = &r.convergence;
    let Some(reference) = conv.runs.last() else {
        return String::new();
    };
    let mut md = String::from("\nHow many modes the stresses need (the convergence runs of section 6, each with the chosen static modes): the error of each panel's run peaks against the largest set, beside the first hinge's reaction error under section 6's max and peak criteria (the stresses are peaks, so the peak criterion is the like-for-like one).\n\n| normal modes | modes simulated | reaction error, max | reaction error, peak |");
    for p in &reference.summary.stress_peaks {
        md.push_str(&format!(" {} face | {} core |", p.body, p.body));
    }
    md.push_str(" wall s |\n|---:|---:|---:|---:|");
    for _ in &reference.summary.stress_peaks {
        md.push_str("---:|---:|");
    }
    md.push_str("---:|\n");
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
    for (row, run) in conv.rows.iter().zip(&conv.runs) {
        let peak = row.under(procedure::Criterion::Peak).reaction;
        md.push_str(&format!(
            "| {} | {} | {:.2e} | {peak:.2e} |",
            row.normal, row.simulated, row.reaction_error
        ));
        for (p, q) in run
            .summary
            .stress_peaks
            .iter()
            .zip(&reference.summary.stress_peaks)
        {
            md.push_str(&format!(
                " {:.2e} | {:.2e} |",
                rel(p.face_vm, q.face_vm),
                rel(p.core_shear, q.core_shear)
            ));
        }
        md.push_str(&format!(" {:.2} |\n", row.wall_s));
    }
    md
}

/// Section 7b, empty without `[stress]` in the configuration.
pub fn markdown(cfg: &Config, r: &Report) -> String {
    let Some(st) = &cfg.stress else {
        return String::new();
    };
    let mut md = format!("## 7b. Design loads at latch-up\n\nEvery latch event of the flexible final runs: the peak hinge load over the 0.1 s after it (lbf) and, over the same window on every integrator step, each panel's largest face-sheet von Mises stress and core shear (lbf/in^2, recovered from the panels' stress modes at the element centroids; `@` the element). Margins of safety `allowable / ({} peak) - 1` against face {:.0} and core {:.0} lbf/in^2 (`[stress]` in the configuration; assumed values, `fixtures/satellite/README.md`). Wing b mirrors wing a.\n\n| run | event | peak hinge load | panel | face von Mises | MS | core shear | MS |\n|---|---|---:|---|---:|---:|---:|---:|\n", st.factor_of_safety, st.face_allowable, st.core_allowable);
    md.push_str(&run_rows("orbit, flexible", &r.finals.primary, st));
    for g in &r.finals.cases {
        md.push_str(&run_rows(
            &format!("ground {}, flexible", g.label),
            &g.flexible,
            st,
        ));
    }
    md.push_str(&convergence(r));
    md.push('\n');
    md
}
