//! Fig. 2 step 4, the convergence test on the number of normal modes: one run per
//! count, each with the chosen static modes, their errors against the largest set under
//! every criterion ([`crate::criteria`]), and the pick.

use crate::cases::COMPONENTS;
use crate::common::{primary_job, static_file, with_static, Reducer, Selection, STAGES};
use crate::criteria::Criterion;
use crate::reactions::{component, joint_on_body, yaw};
use crate::spec::{Procedure, Scenes};
use crate::workspace::Workspace;
use crate::{Result, Run};
use modes::ModalBody;

/// The reaction and yaw errors of one mode set under one criterion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    pub reaction: f64,
    pub yaw: f64,
}

/// One normal-mode count of the convergence test.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvergenceRow {
    pub normal: usize,
    /// Modes simulated per body (normal and static).
    pub simulated: usize,
    /// The errors under [`Criterion::Max`] (kept under their old names).
    pub reaction_error: f64,
    pub yaw_error: f64,
    /// The errors under every criterion, in [`Criterion::ALL`]'s order.
    pub errors: [Errors; 3],
    pub wall_s: f64,
    pub steps: usize,
}

impl ConvergenceRow {
    /// The errors under `c`.
    pub fn under(&self, c: Criterion) -> Errors {
        self.errors[Criterion::ALL.iter().position(|&k| k == c).unwrap()]
    }
}

pub struct Convergence {
    pub rows: Vec<ConvergenceRow>,
    /// The runs, in the rows' order (the last is the reference).
    pub runs: Vec<Run>,
    /// The pick under `criterion` (`thresholds.convergence_criterion`), the one the final
    /// runs use.
    pub picked: usize,
    pub criterion: Criterion,
    /// The pick under every criterion, in [`Criterion::ALL`]'s order.
    pub picks: [usize; 3],
    pub tolerance: f64,
    /// The chosen components in which the monitored joint alone is determinate.
    pub joint_determinate: Vec<&'static str>,
}

/// The normal-mode counts of the convergence test: the configured ones up to `normal`,
/// and `normal` itself.
pub fn convergence_counts(p: &Procedure, normal: usize) -> Vec<usize> {
    let mut counts: Vec<usize> = p
        .thresholds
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
    counts
}

/// Fig. 2 step 4: one run per normal-mode count, each with the chosen static modes
/// (orthonormalised together, step 5), on all cores; the error of the monitored
/// reaction and yaw against the largest set; the smallest set within the tolerance.
#[allow(clippy::too_many_arguments)]
pub fn convergence_test(
    ws: &mut Workspace,
    p: &Procedure,
    s: &dyn Scenes,
    r: &Reducer,
    normal: usize,
    normal_body: &ModalBody,
    sel: &Selection,
) -> Result<Convergence> {
    let stage = STAGES[5];
    let counts = convergence_counts(p, normal);
    let mut jobs = Vec::new();
    let mut simulated = Vec::new();
    for &n in &counts {
        let name = static_file(p, n, normal);
        let body = r.reduce(ws, p, &name, n, &sel.cases, stage)?;
        simulated.push(body.modes.len());
        let flex = with_static(format!("{name}.modal"), p.thresholds.implicit, normal_body);
        jobs.push(primary_job(p, s, ws, &format!("s{n}"), &flex));
    }
    // The largest first: it is the longest, and the others fill the other core.
    jobs.reverse();
    let mut runs = ws.run_jobs(&jobs, stage)?;
    runs.reverse();
    Ok(convergence_errors(
        p, &counts, &simulated, runs, sel, normal,
    ))
}

/// The errors of the convergence runs against the last (largest) and the pick.
pub fn convergence_errors(
    p: &Procedure,
    counts: &[usize],
    simulated: &[usize],
    runs: Vec<Run>,
    sel: &Selection,
    normal: usize,
) -> Convergence {
    let reference = runs.last().expect("a convergence run");
    let determinate = |c: usize| determinate_in(p, reference, c);
    let rows: Vec<ConvergenceRow> = counts
        .iter()
        .zip(simulated)
        .zip(&runs)
        .map(|((&n, &sim), r)| {
            let errors = set_errors(p, sel, reference, r);
            ConvergenceRow {
                normal: n,
                simulated: sim,
                reaction_error: errors[0].reaction,
                yaw_error: errors[0].yaw,
                errors,
                wall_s: r.summary.wall_s,
                steps: r.summary.steps,
            }
        })
        .collect();
    let joint_determinate = sel
        .chosen
        .iter()
        .filter(|&&c| determinate(c))
        .map(|&c| COMPONENTS[c])
        .collect();
    let tolerance = p.thresholds.convergence_tolerance;
    let pick = |c: Criterion| {
        rows.iter()
            .find(|r| {
                let e = r.under(c);
                e.reaction <= tolerance && e.yaw <= tolerance
            })
            .map_or(normal, |r| r.normal)
    };
    let picks = Criterion::ALL.map(pick);
    Convergence {
        picked: pick(p.thresholds.convergence_criterion),
        criterion: p.thresholds.convergence_criterion,
        picks,
        rows,
        runs,
        tolerance,
        joint_determinate,
    }
}

/// Whether the monitored joint's reaction alone is determinate in component `c` in
/// `run` (with static modes; else its group's is used).
fn determinate_in(p: &Procedure, run: &Run, c: usize) -> bool {
    joint_on_body(run, &p.monitor.joint, &p.monitor.body)
        .iter()
        .all(|x| x[c].is_finite())
}

/// The errors of `run` against `reference` under every criterion (in
/// [`Criterion::ALL`]'s order): the monitored reaction in the chosen components (the
/// joint's where both runs have it determinate, else its group's: a set with other
/// static modes may leave other components indeterminate; the largest over the
/// components) and the monitored yaw. The smooth criterion cuts out both runs' latch
/// events.
pub fn set_errors(p: &Procedure, sel: &Selection, reference: &Run, run: &Run) -> [Errors; 3] {
    let m = &p.monitor;
    let (ref_joint, ref_group) = (
        joint_on_body(reference, &m.joint, &m.body),
        joint_on_body(reference, &m.group, &m.body),
    );
    let (h, g) = (
        joint_on_body(run, &m.joint, &m.body),
        joint_on_body(run, &m.group, &m.body),
    );
    let (ref_yaw, run_yaw) = (yaw(reference, &m.yaw_body), yaw(run, &m.yaw_body));
    let t = run.time();
    let events: Vec<f64> = run
        .summary
        .events
        .iter()
        .chain(&reference.summary.events)
        .map(|e| e.time)
        .collect();
    Criterion::ALL.map(|crit| {
        let err =
            |a: &[f64], b: &[f64]| crit.error(&t, a, b, &events, p.thresholds.convergence_window);
        let mut reaction = 0.0f64;
        for &c in &sel.chosen {
            let (mine, theirs) = if determinate_in(p, reference, c) && determinate_in(p, run, c) {
                (&h, &ref_joint)
            } else {
                (&g, &ref_group)
            };
            reaction = reaction.max(err(&component(mine, c), &component(theirs, c)));
        }
        Errors {
            reaction,
            yaw: err(&run_yaw, &ref_yaw),
        }
    })
}
