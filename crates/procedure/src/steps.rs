//! The steps of the paper's Fig. 2, each a function on typed values, and [`run`], their
//! composition into a [`Report`] (docs/theory.md section 11, docs/pipeline.md).

use crate::cases::table1_cases;
use crate::reactions::{component, joint_on_body, modes_below, peak};
use crate::spec::{Case, FlexUse, Procedure, Scenes};
use crate::workspace::{Cache, Job, Workspace};
use crate::{Result, Run};
use fem::analysis::{modal_analysis, EigenReport, ModalAnalysis};
use fem::eigen::EigenOptions;
use mbd::scene::ModesSpec;
use modes::ModalBody;
use std::path::Path;
use std::time::Instant;

pub(crate) use crate::common::{primary_job, stage_err, static_file};
pub use crate::common::{with_static, Reducer, Selection, STAGES};

/// The FE modes of the flexible component with every interface node held.
pub struct PanelModes {
    pub model: fem::Model,
    pub analysis: ModalAnalysis,
    pub report: EigenReport,
}

/// Fig. 2, before step 1: the FE model's lowest `count` modes, its interface node sets
/// held (the fixed-interface modes the reduction keeps).
pub fn panel_modes(p: &Procedure, count: usize) -> Result<PanelModes> {
    let stage = STAGES[0];
    let file = &p.flexible.model_file;
    let mut model = fem::Model::from_file(file).map_err(|e| stage_err(stage, &e))?;
    for itf in &p.flexible.interfaces {
        let set = &itf.nodes;
        let nodes = model.mesh.node_sets.get(set).cloned().ok_or_else(|| {
            let m = format!(
                "{}: node set \"{set}\" missing (the nodes of interface {})",
                file.display(),
                itf.name
            );
            stage_err(stage, &m)
        })?;
        for n in nodes {
            for q in 0..6 {
                model.fixed[6 * n + q] = true;
            }
        }
    }
    let opts = EigenOptions {
        modes: count,
        ..Default::default()
    };
    let analysis = modal_analysis(&model, &opts).map_err(|e| stage_err(stage, &e))?;
    let report = EigenReport::new(
        &analysis.solution,
        analysis.system.dofs.free,
        analysis.assembly_s,
        analysis.total_s,
        &model.units,
    );
    Ok(PanelModes {
        model,
        analysis,
        report,
    })
}

/// Fig. 2, before step 1: the modal body with the fixed-interface normal modes only
/// (`NAME_normal.modal`).
pub fn normal_body(
    ws: &mut Workspace,
    p: &Procedure,
    r: &Reducer,
    normal: usize,
) -> Result<ModalBody> {
    let name = format!("{}_normal", p.flexible.name);
    r.reduce(ws, p, &name, normal, &[], STAGES[1])
}

/// The redundant constraint equations of a run and the joints whose reactions they
/// leave indeterminate (each coaxial group's total stays determinate).
#[derive(Clone, Debug, PartialEq)]
pub struct Redundancy {
    pub equations: Vec<String>,
    pub indeterminate: Vec<String>,
}

/// Fig. 2 step 1's finding: the redundancy of a run's joints.
pub fn redundant_joints(run: &Run) -> Redundancy {
    Redundancy {
        equations: run.summary.redundant_constraints.clone(),
        indeterminate: run.summary.indeterminate_joints.clone(),
    }
}

/// A run whose latches do not all fire within the simulated time is a configuration error.
pub fn check_latches(p: &Procedure, run: &Run, stage: &str) -> Result<()> {
    let end_time = p.end_time;
    let want = p.latches;
    if run.summary.events.len() < want {
        let fired: Vec<&str> = run
            .summary
            .events
            .iter()
            .map(|e| e.joint.as_str())
            .collect();
        let fired = if fired.is_empty() {
            "none".into()
        } else {
            fired.join(", ")
        };
        return Err(format!("stage \"{stage}\": only {} of {want} latches fired within {end_time} s (fired: {fired}); a hinge never reaches its lock angle: {}", run.summary.events.len(), p.latch_hint).into());
    }
    Ok(())
}

pub struct RigidRun {
    pub run: Run,
    pub redundancy: Redundancy,
}

/// Fig. 2 step 1: the primary scene with every body rigid (`flexibility = false`, the
/// normal-modes body's mass properties).
pub fn rigid_run(
    ws: &mut Workspace,
    p: &Procedure,
    s: &dyn Scenes,
    body: &ModalBody,
) -> Result<RigidRun> {
    let flex = FlexUse {
        modal: format!("{}_normal.modal", p.flexible.name),
        modes: ModesSpec::Named("all".into()),
        flexible: false,
        implicit: None,
        body,
    };
    let run = ws.run_scene(&primary_job(p, s, ws, "rigid", &flex), STAGES[2])?;
    check_latches(p, &run, STAGES[2])?;
    let redundancy = redundant_joints(&run);
    Ok(RigidRun { run, redundancy })
}

pub struct NormalRun {
    pub run: Run,
    /// The scene's `modes` value and how many modes it leaves out (above the cutoff).
    pub modes: ModesSpec,
    pub left_out: usize,
}

/// Fig. 2 step 2: the primary scene with the normal modes only (explicit, the modes up
/// to `frequency_cutoff`).
pub fn normal_run(
    ws: &mut Workspace,
    p: &Procedure,
    s: &dyn Scenes,
    body: &ModalBody,
) -> Result<NormalRun> {
    let (modes, left_out) = modes_below(body, p.thresholds.frequency_cutoff);
    let flex = FlexUse {
        modal: format!("{}_normal.modal", p.flexible.name),
        modes: modes.clone(),
        flexible: true,
        implicit: None,
        body,
    };
    let run = ws.run_scene(&primary_job(p, s, ws, "normal", &flex), STAGES[3])?;
    check_latches(p, &run, STAGES[3])?;
    Ok(NormalRun {
        run,
        modes,
        left_out,
    })
}

/// Peaks over a run of each ranked group's reaction on its body, body axes
/// [X, Y, Z, RX, RY, RZ], and the largest force and moment peak.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranking {
    pub peaks: Vec<(String, [f64; 6])>,
    pub force_max: f64,
    pub moment_max: f64,
}

/// Fig. 2 step 3: the reaction components of the ranked joints on their bodies, in the
/// bodies' axes, by their peaks over `run`. Forces and moments are ranked separately
/// (different units); RY, the hinge axis, is the spring's, not a reaction.
pub fn rank_interface_reactions(run: &Run, p: &Procedure) -> Ranking {
    let mut peaks = Vec::new();
    for g in &p.ranked {
        let r = joint_on_body(run, &g.joints, &g.body);
        let mut pk = [0.0f64; 6];
        for (c, v) in pk.iter_mut().enumerate() {
            *v = peak(&component(&r, c));
        }
        peaks.push((g.joints.clone(), pk));
    }
    let force_max = peaks
        .iter()
        .flat_map(|p| p.1[..3].iter().copied())
        .fold(0.0f64, f64::max);
    let moment_max = peaks
        .iter()
        .flat_map(|p| [p.1[3], p.1[5]])
        .fold(0.0f64, f64::max);
    Ranking {
        peaks,
        force_max,
        moment_max,
    }
}

/// Fig. 2 step 3: the components whose peak reaches `static_threshold` of the largest
/// force (or moment) peak, and the Table-1 cases of the flexible component's edges.
pub fn select_load_cases(ranking: &Ranking, p: &Procedure) -> Selection {
    let th = p.thresholds.static_threshold;
    let mut chosen = Vec::new();
    for c in [0usize, 1, 2, 3, 5] {
        let scale = if c < 3 {
            ranking.force_max
        } else {
            ranking.moment_max
        };
        if ranking
            .peaks
            .iter()
            .any(|p| p.1[c] >= th * scale && scale > 0.0)
        {
            chosen.push(c);
        }
    }
    let cases = table1_cases(&p.flexible.edges, &chosen);
    Selection {
        chosen,
        cases,
        threshold: th,
    }
}

pub struct StaticBody {
    pub body: ModalBody,
    /// Static modes kept beside the normal ones (after the rigid combinations are removed).
    pub kept: usize,
    pub max_hz: f64,
}

/// Fig. 2 steps 3 and 5: the largest normal set with the chosen static modes,
/// orthonormalised together (`NAME_static.modal`).
pub fn static_body(
    ws: &mut Workspace,
    p: &Procedure,
    r: &Reducer,
    normal: usize,
    sel: &Selection,
) -> Result<StaticBody> {
    let name = format!("{}_static", p.flexible.name);
    let body = r.reduce(ws, p, &name, normal, &sel.cases, STAGES[4])?;
    let kept = body.modes.len().saturating_sub(normal);
    let max_hz = body
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    Ok(StaticBody { body, kept, max_hz })
}

pub use crate::convergence::{
    convergence_counts, convergence_errors, convergence_test, set_errors, Convergence,
    ConvergenceRow, Errors,
};

/// A final case's flexible run and its rigid twin.
pub struct GroundPair {
    pub label: String,
    pub flexible: Run,
    pub rigid: Run,
}

pub struct FinalRuns {
    /// The primary scene with the picked set (the convergence run of it, reused).
    pub primary: Run,
    /// The picked modal file (relative to the workspace) and its modes per body.
    pub modal: String,
    pub simulated: usize,
    pub cases: Vec<GroundPair>,
}

/// Fig. 2 step 5: the final runs with the picked set and its static modes: the primary
/// scene (the convergence run of the picked set, reused, its row series written into
/// `series`), and every final case flexible and rigid.
pub fn final_runs(
    ws: &mut Workspace,
    p: &Procedure,
    s: &dyn Scenes,
    normal: usize,
    normal_body: &ModalBody,
    conv: &Convergence,
    series: Option<&Path>,
) -> Result<FinalRuns> {
    let stage = STAGES[6];
    let picked = conv.picked;
    let modal = format!("{}.modal", static_file(p, picked, normal));
    let simulated = conv
        .rows
        .iter()
        .find(|c| c.normal == picked)
        .map_or(0, |c| c.simulated);
    let deps = vec![ws.dir.join(&modal)];
    let flex = with_static(modal.clone(), p.thresholds.implicit, normal_body);
    let rigid = FlexUse {
        modes: ModesSpec::Named("all".into()),
        flexible: false,
        implicit: None,
        ..flex.clone()
    };
    let mut job = primary_job(p, s, ws, "final", &flex);
    job.series = series.map(Path::to_path_buf);
    let primary = ws.reuse_run(&format!("{}_s{picked}", p.primary), &job, stage)?;
    check_latches(p, &primary, stage)?;
    let mut jobs = Vec::new();
    for (k, c) in p.final_cases.iter().enumerate() {
        for (suffix, f) in [("", &flex), ("_rigid", &rigid)] {
            jobs.push(Job::new(
                format!("{}{suffix}", c.name),
                s.scene(Case::Final(k), f),
                deps.clone(),
            ));
        }
    }
    let mut runs = ws.run_jobs(&jobs, stage)?.into_iter();
    let mut cases = Vec::new();
    for c in &p.final_cases {
        let flexible = runs.next().expect("flexible final run");
        check_latches(p, &flexible, stage)?;
        let rigid = runs.next().expect("rigid final run");
        cases.push(GroundPair {
            label: c.label.clone(),
            flexible,
            rigid,
        });
    }
    Ok(FinalRuns {
        primary,
        modal,
        simulated,
        cases,
    })
}

#[derive(Clone, Debug, PartialEq)]
pub struct StageTime {
    pub name: &'static str,
    pub seconds: f64,
}

/// Everything the procedure computed, for the caller to render.
pub struct Report {
    pub panel: PanelModes,
    /// Normal modes of the largest set.
    pub normal: usize,
    pub normal_body: ModalBody,
    pub rigid: RigidRun,
    pub normal_run: NormalRun,
    pub ranking: Ranking,
    pub selection: Selection,
    pub static_body: StaticBody,
    pub convergence: Convergence,
    pub finals: FinalRuns,
    /// The computing stages (1 to 7) and their times.
    pub stages: Vec<StageTime>,
    pub cache: Cache,
}

/// What the caller sees while the procedure runs: each stage as it starts, and the FE
/// modes as soon as they are known (to write them before the long stages).
pub trait Observer {
    fn stage(&mut self, _index: usize) {}
    fn panel_modes(&mut self, _modes: &PanelModes) -> Result<()> {
        Ok(())
    }
}

/// The whole procedure with `normal` normal modes in the largest set; `series`: the
/// folder of the final primary run's row series (the workspace's row writer).
pub fn run(
    ws: &mut Workspace,
    p: &Procedure,
    s: &dyn Scenes,
    normal: usize,
    series: Option<&Path>,
    obs: &mut dyn Observer,
) -> Result<Report> {
    if normal == 0 {
        return Err("flexible.normal_modes must be at least 1".into());
    }
    let mut stages = Vec::new();
    let mut t = Instant::now();
    let mut next = |k: usize, obs: &mut dyn Observer, t: &mut Instant| {
        if k > 0 {
            stages.push(StageTime {
                name: STAGES[k - 1],
                seconds: t.elapsed().as_secs_f64(),
            });
        }
        obs.stage(k);
        *t = Instant::now();
    };
    next(0, obs, &mut t);
    let panel = panel_modes(p, normal)?;
    obs.panel_modes(&panel)?;
    next(1, obs, &mut t);
    let reducer = Reducer::new(&p.flexible.model_file)?;
    let normal_body = normal_body(ws, p, &reducer, normal)?;
    next(2, obs, &mut t);
    let rigid = rigid_run(ws, p, s, &normal_body)?;
    next(3, obs, &mut t);
    let normal_run = normal_run(ws, p, s, &normal_body)?;
    next(4, obs, &mut t);
    let ranking = rank_interface_reactions(&normal_run.run, p);
    let selection = select_load_cases(&ranking, p);
    let static_body = static_body(ws, p, &reducer, normal, &selection)?;
    next(5, obs, &mut t);
    let convergence = convergence_test(ws, p, s, &reducer, normal, &normal_body, &selection)?;
    next(6, obs, &mut t);
    let finals = final_runs(ws, p, s, normal, &normal_body, &convergence, series)?;
    next(7, obs, &mut t);
    Ok(Report {
        panel,
        normal,
        normal_body,
        rigid,
        normal_run,
        ranking,
        selection,
        static_body,
        convergence,
        finals,
        stages,
        cache: ws.cache,
    })
}
