//! The paper's results figure by figure (section 8 of the pipeline report; the mapping is
//! in docs/paper.md): the runs the pipeline adds for them, the plots with the paper's
//! axes and joint names, and the table of the paper's claims beside flexmb's numbers.
//!
//! Mapping (docs/paper.md says why): the paper's R1, R2 are the hinges h10, h11 between
//! the yoke and panel 1 (wing a), its R3, R4 the hinges h20, h21 holding panel 2 (its
//! Table 1 puts panel 2's static modes at "revolute 3, revolute 4"). Its joint axes
//! (x, y, z) are the panel's (X span, Z normal, Y hinge line): its joint z is the hinge
//! axis, so its "x and y forces" are the two force components across the hinge.

use crate::pipeline::yaw;
use crate::plot::{lines, mode_shapes, Series};
use crate::satellite::{self, Config, Kind, PanelUse};
use crate::util::AnyResult;
use procedure::reactions::{component, joint_on_body, peak};
use procedure::steps::{set_errors, with_static, Report};
use procedure::{Case, Errors, FlexUse, Job, Procedure, Run, Scenes, Workspace};
use std::path::Path;
use std::time::Instant;

/// The stage name of these runs (errors and cache messages).
pub const STAGE: &str = "the paper's figures";

/// The runs the figures need beside the procedure's.
pub struct PaperRuns {
    /// The paper's set: 2 normal modes and the static modes of the paper's x and y forces
    /// (the panel's X and Z) at each hinge fitting, in the orbit scene; its modes per
    /// panel and its errors against the reference set, under each criterion.
    pub paper_set: Run,
    pub paper_normal: usize,
    pub paper_modes: usize,
    pub paper_errors: [Errors; 3],
    /// The paper's own comparison: 2 normal modes against 10 (both with the chosen static
    /// modes), when both were run.
    pub two_vs_ten: Option<[Errors; 3]>,
    /// The hinge coefficient of the friction comparison (`[ground_test.hinge_friction]
    /// mu`; the study holds its rigid run), and with `flexible_run = true` the first
    /// ground test, flexible, with hinge and turntable friction at it.
    pub friction_mu: Option<f64>,
    pub friction: Option<(f64, Run)>,
    /// The study: the first ground test with rigid panels at each hinge coefficient.
    pub study: Vec<(f64, Run)>,
    pub seconds: f64,
}

/// The study's coefficients with the comparison's `mu`, ascending.
fn study_mu(f: &satellite::HingeFriction) -> Vec<f64> {
    let mut m = f.study_mu.clone();
    m.push(f.mu);
    m.sort_by(f64::total_cmp);
    m.dedup();
    m
}

impl PaperRuns {
    /// The study's run at `mu`.
    pub fn study_at(&self, mu: f64) -> Option<&Run> {
        self.study.iter().find(|(m, _)| *m == mu).map(|(_, r)| r)
    }
}

/// The paper's x and y force components in the panel's axes ([`procedure::COMPONENTS`]).
const PAPER_XY: [usize; 2] = [0, 2];

/// Runs what the figures need: the paper's 2 + 4 set, the ground test with friction and
/// the friction study (cached in the workspace like every run).
pub fn runs(
    ws: &mut Workspace,
    cfg: &Config,
    p: &Procedure,
    scenes: &satellite::Scenes,
    r: &Report,
) -> AnyResult<PaperRuns> {
    let t = Instant::now();
    let paper_normal = r.normal.min(2);
    let reducer =
        procedure::steps::Reducer::new(&p.flexible.model_file).map_err(|e| e.to_string())?;
    let cases = satellite::table1_cases(&PAPER_XY);
    let body = reducer
        .reduce(ws, p, "panel_paper", paper_normal, &cases, STAGE)
        .map_err(|e| e.to_string())?;
    let implicit = p.thresholds.implicit;
    let paper_flex = with_static("panel_paper.modal".into(), implicit, &r.normal_body);
    let mut jobs = vec![Job::new(
        format!("{}_paper", p.primary),
        scenes.scene(Case::Primary, &paper_flex),
        vec![ws.dir.join("panel_paper.modal")],
    )];
    let finals = with_static(r.finals.modal.clone(), implicit, &r.normal_body);
    // Friction's sticking phases are stiff (the regularised law's slope mu N / v_eps on
    // a light body sliding along its cylindrical hinge): the implicit method for all.
    let rigid = FlexUse {
        flexible: false,
        ..finals.clone()
    };
    let deps = vec![ws.dir.join(&r.finals.modal)];
    let length = cfg.ground_test.cable_lengths.first().copied();
    let friction = cfg.ground_test.hinge_friction.as_ref().zip(length);
    if let Some((f, len)) = friction {
        let ground = |mu: f64, u: &FlexUse| {
            satellite::scene(
                cfg,
                Kind::Ground {
                    cable_length: len,
                    friction: Some(mu),
                },
                &PanelUse::of(u),
                scenes.end_time,
            )
        };
        if f.flexible_run {
            jobs.push(Job::new(
                "ground_friction".into(),
                ground(f.mu, &finals),
                deps.clone(),
            ));
        }
        for &mu in &study_mu(f) {
            jobs.push(Job::new(
                format!("friction_study_mu{mu}"),
                ground(mu, &rigid),
                deps.clone(),
            ));
        }
    }
    let mut runs = ws
        .run_jobs(&jobs, STAGE)
        .map_err(|e| e.to_string())?
        .into_iter();
    let paper_set = runs.next().expect("the paper-set run");
    let conv = &r.convergence;
    let reference = conv.runs.last().expect("a convergence run");
    let paper_errors = set_errors(p, &r.selection, reference, &paper_set);
    let run_of = |n: usize| {
        conv.rows
            .iter()
            .position(|c| c.normal == n)
            .map(|k| &conv.runs[k])
    };
    let two_vs_ten = run_of(2)
        .zip(run_of(10))
        .map(|(two, ten)| set_errors(p, &r.selection, ten, two));
    let (friction, study) = match friction {
        Some((f, _)) => (
            f.flexible_run
                .then(|| (f.mu, runs.next().expect("the friction run"))),
            study_mu(f).into_iter().zip(runs).collect(),
        ),
        None => (None, Vec::new()),
    };
    Ok(PaperRuns {
        paper_set,
        paper_normal,
        paper_modes: body.modes.len(),
        paper_errors,
        two_vs_ten,
        friction_mu: cfg.ground_test.hinge_friction.as_ref().map(|f| f.mu),
        friction,
        study,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// What the section renders.
pub struct Paper<'a> {
    pub cfg: &'a Config,
    pub p: &'a Procedure,
    pub r: &'a Report,
    pub x: &'a PaperRuns,
}

/// A hinge's reaction on its outboard panel (wing a): the paper's R1..R4.
pub(crate) fn paper_joint(run: &Run, r: usize) -> Vec<[f64; 6]> {
    let (fold, h) = ((r - 1) / 2 + 1, (r - 1) % 2);
    joint_on_body(
        run,
        &satellite::hinge_name("a", fold, h),
        &format!("panel{fold}_a"),
    )
}

/// The same fold's pair total (determinate on rigid panels too).
pub(crate) fn paper_pair(run: &Run, r: usize) -> Vec<[f64; 6]> {
    let fold = (r - 1) / 2 + 1;
    crate::pipeline::pair_on_panel(run, "a", fold)
}

/// The time of the last latch event, if every fold latched.
pub fn deployment_time(run: &Run, latches: usize) -> Option<f64> {
    let e = &run.summary.events;
    (e.len() >= latches).then(|| e.iter().map(|e| e.time).fold(0.0, f64::max))
}

/// The first time |v| reaches half its peak (the response's rise time).
pub fn half_rise(t: &[f64], v: &[f64]) -> f64 {
    let half = 0.5 * peak(v);
    t.iter()
        .zip(v)
        .find(|(_, v)| v.abs() >= half && half > 0.0)
        .map_or(f64::NAN, |(t, _)| *t)
}

/// The largest latch reaction of a run (its events' peaks).
pub(crate) fn peak_latch(run: &Run) -> f64 {
    run.summary
        .events
        .iter()
        .fold(0.0, |m, e| m.max(e.peak_reaction))
}

fn ts(r: &Run, v: &[f64]) -> Vec<(f64, f64)> {
    r.time().into_iter().zip(v.iter().copied()).collect()
}

fn series(label: impl Into<String>, r: &Run, v: &[f64]) -> Series {
    Series {
        label: label.into(),
        points: ts(r, v),
    }
}

pub(crate) fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("not deployed".into(), |t| format!("{t:.3}"))
}

pub(crate) fn verdict(agrees: bool) -> &'static str {
    if agrees {
        "agrees"
    } else {
        "differs"
    }
}

pub use crate::paper_md::markdown;

/// The section's plots, in `out/paper/`.
pub fn plots(out: &Path, c: &Paper) -> AnyResult<()> {
    let dir = out.join("paper");
    std::fs::create_dir_all(&dir)?;
    fig4(&dir, c)?;
    figs5to7(&dir, c)?;
    fig8(&dir, c)?;
    fig9(&dir, c)?;
    figs10and12(&dir, c)?;
    friction_plots(&dir, c)?;
    Ok(())
}

/// Fig. 4: the first two panel modes, normal displacement over the panel.
fn fig4(dir: &Path, c: &Paper) -> AnyResult<()> {
    let pm = &c.r.panel;
    let v = &pm.analysis.solution.vectors;
    let shapes: Vec<(String, Vec<f64>)> = (0..v.ncols().min(2))
        .map(|k| {
            let col: Vec<f64> = (0..v.nrows()).map(|i| v[(i, k)]).collect();
            let full = pm.analysis.system.dofs.expand(&col);
            let w = (0..pm.model.mesh.nodes.len())
                .map(|n| full[6 * n + 2])
                .collect();
            let hz = pm.report.modes[k].frequency_hz;
            (
                format!("mode {}: {hz:.1} Hz (paper {})", k + 1, ["53.0", "61.5"][k]),
                w,
            )
        })
        .collect();
    let elements: Vec<[usize; 4]> = pm.model.mesh.elements.iter().map(|e| e.nodes).collect();
    mode_shapes(
        &dir.join("fig04_panel_modes.png"),
        &pm.model.mesh.nodes,
        &elements,
        &shapes,
    )
}

/// Figs. 5-7: the reactions on R3 (h20_a on panel 2) in the orbit run: the paper's x and
/// y forces (the panel's X, Z) and the two constraint torques across the hinge axis.
fn figs5to7(dir: &Path, c: &Paper) -> AnyResult<()> {
    let (rigid, flex) = (&c.r.rigid.run, &c.r.finals.primary);
    let events: Vec<f64> = flex.summary.events.iter().map(|e| e.time).collect();
    for (file, comps, what) in [
        (
            "fig05_r3_x.png",
            &[0usize][..],
            "X force (panel X, span) lbf",
        ),
        ("fig06_r3_y.png", &[2][..], "Y force (panel Z, normal) lbf"),
        (
            "fig07_r3_torque.png",
            &[3, 5][..],
            "torque (panel RX, RZ) lbf in",
        ),
    ] {
        let mut s = Vec::new();
        for &k in comps {
            let name = procedure::COMPONENTS[k];
            let alone = component(&paper_joint(flex, 3), k);
            if alone.iter().all(|v| v.is_finite()) {
                s.push(series(format!("R3 {name}, flexible"), flex, &alone));
            }
            s.push(series(
                format!("R3+R4 {name}, flexible"),
                flex,
                &component(&paper_pair(flex, 3), k),
            ));
            s.push(series(
                format!("R3+R4 {name}, rigid"),
                rigid,
                &component(&paper_pair(rigid, 3), k),
            ));
        }
        lines(
            &dir.join(file),
            &format!("R3 (h20_a on panel2_a), orbit: {what}"),
            "time [s]",
            what,
            &s,
            &events,
        )?;
    }
    Ok(())
}

/// Fig. 8 (the paper's text calls it Fig. 6): the X reaction on R1 for 2, 5, 10 and the
/// largest set of normal modes, each with the chosen static modes.
fn fig8(dir: &Path, c: &Paper) -> AnyResult<()> {
    let conv = &c.r.convergence;
    let s: Vec<Series> = conv
        .rows
        .iter()
        .zip(&conv.runs)
        .filter(|(row, _)| row.normal >= 2)
        .map(|(row, run)| {
            let x = component(&paper_joint(run, 1), 0);
            let x = if x.iter().all(|v| v.is_finite()) {
                x
            } else {
                component(&paper_pair(run, 1), 0)
            };
            series(format!("{} normal modes", row.normal), run, &x)
        })
        .collect();
    lines(
        &dir.join("fig08_r1_x_modes.png"),
        "R1 (h10_a on panel1_a) X force, orbit: normal-mode count",
        "time [s]",
        "X force lbf",
        &s,
        &[],
    )
}

/// Fig. 9: the X reaction on R1, rigid against flexible (the pair total: the hinge alone
/// is indeterminate on rigid panels).
fn fig9(dir: &Path, c: &Paper) -> AnyResult<()> {
    let (rigid, flex) = (&c.r.rigid.run, &c.r.finals.primary);
    let mut s = vec![
        series("R1+R2, rigid", rigid, &component(&paper_pair(rigid, 1), 0)),
        series("R1+R2, flexible", flex, &component(&paper_pair(flex, 1), 0)),
    ];
    let alone = component(&paper_joint(flex, 1), 0);
    if alone.iter().all(|v| v.is_finite()) {
        s.push(series("R1 alone, flexible", flex, &alone));
    }
    lines(
        &dir.join("fig09_r1_x_rigid_flexible.png"),
        "R1 X force, orbit: rigid vs flexible panels",
        "time [s]",
        "X force lbf",
        &s,
        &[],
    )
}

/// Figs. 10 and 12: the main body's yaw, gravity-free (orbit) against the ground test on
/// the turntable, and the ground test for each cable length.
fn figs10and12(dir: &Path, c: &Paper) -> AnyResult<()> {
    let orbit = &c.r.finals.primary;
    let mut s = vec![
        series("orbit (zero g), flexible", orbit, &yaw(orbit)),
        series(
            "orbit (zero g), rigid",
            &c.r.rigid.run,
            &yaw(&c.r.rigid.run),
        ),
    ];
    if let Some(g) = c.r.finals.cases.first() {
        s.push(series(
            format!("ground test {} cables, flexible", g.label),
            &g.flexible,
            &yaw(&g.flexible),
        ));
    }
    lines(
        &dir.join("fig10_yaw.png"),
        "Main-body yaw with cables (ground test) and without (orbit)",
        "time [s]",
        "yaw [deg]",
        &s,
        &[],
    )?;
    let s: Vec<Series> =
        c.r.finals
            .cases
            .iter()
            .flat_map(|g| {
                [
                    series(
                        format!("{} cables, flexible", g.label),
                        &g.flexible,
                        &yaw(&g.flexible),
                    ),
                    series(
                        format!("{} cables, rigid", g.label),
                        &g.rigid,
                        &yaw(&g.rigid),
                    ),
                ]
            })
            .collect();
    if s.is_empty() {
        return Ok(());
    }
    lines(
        &dir.join("fig12_yaw_cables.png"),
        "Ground test: main-body rotation for each cable length",
        "time [s]",
        "yaw [deg]",
        &s,
        &[],
    )
}

/// The hinge angles with and without friction, and the study's deployment time.
fn friction_plots(dir: &Path, c: &Paper) -> AnyResult<()> {
    let Some(g) = c.r.finals.cases.first() else {
        return Ok(());
    };
    let Some((mu, fr)) = c.x.friction_mu.and_then(|mu| Some((mu, c.x.study_at(mu)?))) else {
        return Ok(());
    };
    let mut pairs = vec![("rigid", &g.rigid, fr)];
    if let Some((_, flex)) = &c.x.friction {
        pairs.push(("flexible", &g.flexible, flex));
    }
    let mut s = Vec::new();
    for (what, free, with) in pairs {
        for k in 0..3 {
            let n = satellite::hinge_name("a", k, 0);
            let col = format!("{n}.angle");
            s.push(series(
                format!("{n}, {what}, frictionless"),
                free,
                &free.col(&col),
            ));
            s.push(series(
                format!("{n}, {what}, mu {mu}"),
                with,
                &with.col(&col),
            ));
        }
    }
    lines(
        &dir.join("friction_angles.png"),
        &format!(
            "Ground test {}: hinge angles with and without friction",
            g.label
        ),
        "time [s]",
        "angle [deg]",
        &s,
        &[],
    )?;
    let latches = c.p.latches;
    let pts: Vec<(f64, f64)> =
        c.x.study
            .iter()
            .filter_map(|(mu, r)| Some((*mu, deployment_time(r, latches)?)))
            .collect();
    if pts.is_empty() {
        return Ok(());
    }
    lines(
        &dir.join("friction_study.png"),
        "Ground test, rigid panels: deployment time against hinge friction",
        "hinge friction coefficient",
        "last latch [s]",
        &[Series {
            label: "last latch".into(),
            points: pts,
        }],
        &[],
    )
}
