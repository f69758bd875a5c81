//! The satellite's geometric-stiffening runs (`[stiffening]` of the configuration) and
//! the deployed system's modes, a pipeline stage after the paper's runs:
//!
//! - the normal-modes panel (the converged count) reduced once more with the load
//!   states' geometric stiffness (`[geometric_stiffness]`, docs/stiffening.md);
//! - the orbit deployment with `geometric_stiffening` off and on, as it is (a slow
//!   deployment: the difference is expected small) and spin-stabilised (every body
//!   turning at `spin_rpm` about world z at the start, a rigid rotation the joints
//!   allow: the panels then deploy against centrifugal loads that stiffen them);
//! - the deployed satellite's system modes: `mbd::linearize` of the orbit run at its end
//!   (latched, spring latches engaged), with the residual vibration it still has.

use crate::satellite::{self, Config, Kind, PanelUse};
use crate::util::AnyResult;
use procedure::{FlexUse, Job, Report, Run, Workspace};
use std::time::Instant;

pub const STAGE: &str = "stiffening runs";

/// One run of the comparison.
pub struct SpinRun {
    pub spin_rpm: f64,
    pub stiffening: bool,
    pub run: Run,
}

/// What the stage gives the report.
pub struct StiffeningRuns {
    pub runs: Vec<SpinRun>,
    pub system: Option<mbd::linearize::Linearization>,
    pub system_error: Option<String>,
    pub normal: usize,
    /// Latch events of a complete deployment.
    pub latches: usize,
    /// The stiffened panel's first frequency, Hz.
    pub first_hz: f64,
    pub seconds: f64,
}

/// The orbit scene with the panels `f`, stiffening `on`, every body spinning at `rpm`.
fn scene(cfg: &Config, f: &FlexUse, end_time: f64, on: bool, rpm: f64) -> mbd::scene::Scene {
    let mut s = satellite::scene(cfg, Kind::Orbit, &PanelUse::of(f), end_time);
    s.effects.geometric_stiffening = Some(on);
    // The stiffened panel carries no stress modes: these runs compare motions.
    s.outputs.stress.clear();
    if rpm != 0.0 {
        let w = rpm * std::f64::consts::PI / 30.0;
        let c = s
            .body
            .iter()
            .find(|b| b.name == "main")
            .map_or([0.0; 3], |b| b.position);
        for b in &mut s.body {
            let r = [b.position[0] - c[0], b.position[1] - c[1]];
            b.angular_velocity = Some([0.0, 0.0, w]);
            // w z x r of the body's reference point (centre of mass or FE origin).
            b.velocity = Some([-w * r[1], w * r[0], 0.0]);
        }
    }
    s
}

/// Reduces the stiffened panel and runs the comparison and the linearisation.
pub fn runs(
    ws: &mut Workspace,
    cfg: &Config,
    p: &procedure::Procedure,
    r: &Report,
    end_time: f64,
) -> AnyResult<Option<StiffeningRuns>> {
    let st = &cfg.stiffening;
    if !st.enabled {
        return Ok(None);
    }
    let t = Instant::now();
    let reducer =
        procedure::steps::Reducer::new(&p.flexible.model_file).map_err(|e| e.to_string())?;
    let normal = st.normal_modes.clamp(1, r.normal);
    let body = procedure::body_file(&reducer.model_abs, &p.flexible.interfaces, normal, &[])
        + "[geometric_stiffness]\nenabled = true\n";
    let stiff = ws
        .reduce("panel_stiff", &body, &reducer.inputs, STAGE)
        .map_err(|e| e.to_string())?;
    let first_hz = stiff.modes.first().map_or(f64::NAN, |m| m.frequency_hz);
    let flex = FlexUse {
        modal: "panel_stiff.modal".into(),
        modes: mbd::scene::ModesSpec::Named("all".into()),
        flexible: true,
        implicit: None,
        body: &r.normal_body,
    };
    let deps = vec![ws.dir.join("panel_stiff.modal")];
    let cases: Vec<(f64, bool)> = [0.0, st.spin_rpm]
        .into_iter()
        .flat_map(|rpm| [(rpm, false), (rpm, true)])
        .collect();
    let jobs: Vec<Job> = cases
        .iter()
        .map(|&(rpm, on)| {
            let name = format!(
                "orbit_spin{rpm}_stiffening_{}",
                if on { "on" } else { "off" }
            );
            Job::new(name, scene(cfg, &flex, end_time, on, rpm), deps.clone())
        })
        .collect();
    let done = ws.run_jobs(&jobs, STAGE).map_err(|e| e.to_string())?;
    let runs: Vec<SpinRun> = cases
        .iter()
        .zip(done)
        .map(|(&(spin_rpm, stiffening), run)| SpinRun {
            spin_rpm,
            stiffening,
            run,
        })
        .collect();
    let mut deployed = scene(cfg, &flex, end_time, false, 0.0);
    deployed.base_dir = ws.dir.clone();
    let orbit = &runs.first().expect("the orbit run").run;
    let (system, system_error) = match deployed_modes(&deployed, orbit) {
        Ok(l) => (Some(l), None),
        Err(e) => (None, Some(e.to_string())),
    };
    Ok(Some(StiffeningRuns {
        runs,
        system,
        system_error,
        normal,
        latches: p.latches,
        first_hz,
        seconds: t.elapsed().as_secs_f64(),
    }))
}

/// The deployed satellite at rest: the orbit scene with every body where the run `done`
/// left it (its last row), velocities and modal coordinates zero, every hinge a fixed
/// joint at its point and axis carried with body 1 (body 2 on ground), and no hinge
/// springs or latches: the latched structure, a free-floating one.
fn deployed_scene(base: &mbd::scene::Scene, done: &Run) -> mbd::scene::Scene {
    use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector4};
    let last = |c: String| done.col(&c).last().copied().unwrap_or(f64::NAN);
    let mut s = base.clone();
    let mut moved: std::collections::BTreeMap<String, (Vector3<f64>, Matrix3<f64>)> =
        Default::default();
    for b in &mut s.body {
        let q0 = b.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0]);
        let r0 = mbd::kinematics::rotation(&Vector4::from(q0).normalize());
        let p1 = Vector3::new(
            last(format!("{}.x", b.name)),
            last(format!("{}.y", b.name)),
            last(format!("{}.z", b.name)),
        );
        let q1 = ["e0", "e1", "e2", "e3"].map(|e| last(format!("{}.{e}", b.name)));
        let r1 =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q1[0], q1[1], q1[2], q1[3]))
                .to_rotation_matrix()
                .into_inner();
        // x1 = p1 + R1 R0^T (x0 - p0) for every point of the body.
        let turn = r1 * r0.transpose();
        moved.insert(
            b.name.clone(),
            (p1 - turn * Vector3::from(b.position), turn),
        );
        b.position = p1.into();
        b.orientation = Some(q1);
        (b.velocity, b.angular_velocity) = (None, None);
        (b.modal_coordinates, b.modal_velocities) = (None, None);
    }
    for j in &mut s.joint {
        let on = if j.body1 == "ground" {
            &j.body2
        } else {
            &j.body1
        };
        let Some((shift, turn)) = moved.get(on) else {
            continue;
        };
        if let Some(p) = j.point {
            j.point = Some((shift + turn * Vector3::from(p)).into());
        }
        j.axis = (turn * Vector3::from(j.axis)).into();
        if j.kind == "revolute" {
            j.kind = "fixed".into();
        }
        (j.driver, j.spin_up) = (None, None);
    }
    s.force.clear();
    s.latch.clear();
    s
}

/// The deployed satellite's modes: [`deployed_scene`] linearised at rest.
fn deployed_modes(
    base: &mbd::scene::Scene,
    done: &Run,
) -> mbd::Result<mbd::linearize::Linearization> {
    mbd::linearize::linearize_scene(&deployed_scene(base, done), "orbit (deployed)", 0.0)
}

/// The report's section.
pub fn markdown(cfg: &Config, x: &StiffeningRuns) -> String {
    let latches = x.latches;
    let mut s = format!("\n## Geometric stiffening and the deployed system\n\nThe orbit deployment with the normal-modes panels ({} fixed-interface modes, reduced with the load states' geometric stiffness, docs/stiffening.md), `[effects] geometric_stiffening` off and on; as it is, and spin-stabilised (every body turning at {} rpm about world z at the start). Difference: the largest change of the main body's yaw over the run, and of the time the last latch engages.\n\n| spin rpm | stiffening | final yaw deg | deployed at s | steps | wall s | yaw change deg | deployment change s |\n|---:|---|---:|---:|---:|---:|---:|---:|\n", x.normal, cfg.stiffening.spin_rpm);
    for pair in x.runs.chunks(2) {
        let (off, on) = (&pair[0], &pair[1]);
        let (y0, y1) = (
            crate::pipeline::yaw(&off.run),
            crate::pipeline::yaw(&on.run),
        );
        let dyaw = y0
            .iter()
            .zip(&y1)
            .fold(0.0f64, |m, (a, b)| m.max(unwrap_deg(a - b).abs()));
        let t0 = crate::paper::deployment_time(&off.run, latches);
        let t1 = crate::paper::deployment_time(&on.run, latches);
        for (k, r) in [off, on].into_iter().enumerate() {
            let yaw = if k == 0 { &y0 } else { &y1 };
            let dep = crate::paper::deployment_time(&r.run, latches)
                .map_or("-".into(), |v| format!("{v:.3}"));
            let change = if k == 1 {
                let dt = t0
                    .zip(t1)
                    .map_or("-".into(), |(a, b)| format!("{:+.4}", b - a));
                format!("{dyaw:.3e} | {dt}")
            } else {
                "- | -".into()
            };
            s += &format!(
                "| {} | {} | {:.3} | {dep} | {} | {:.2} | {change} |\n",
                r.spin_rpm,
                if r.stiffening { "on" } else { "off" },
                yaw.last().copied().unwrap_or(f64::NAN),
                r.run.summary.steps,
                r.run.summary.wall_s
            );
        }
    }
    let ratio = (cfg.stiffening.spin_rpm / 60.0 / x.first_hz).powi(2);
    s += &format!("\nThe panel's first fixed-interface frequency is {:.3} Hz: spinning at {} rpm, `(Omega / omega_1)^2` = {ratio:.2e}, the scale of what the centrifugal stiffening changes (it matters as the spin nears the first frequency: docs/stiffening.md).\n", x.first_hz, cfg.stiffening.spin_rpm);
    s += &system_modes(cfg, x);
    s
}

/// An angle difference in (-180, 180].
fn unwrap_deg(d: f64) -> f64 {
    d - 360.0 * (d / 360.0).round()
}

/// The deployed system's first modes.
fn system_modes(cfg: &Config, x: &StiffeningRuns) -> String {
    let Some(l) = &x.system else {
        return format!(
            "\nThe deployed system's modes: not available ({}).\n",
            x.system_error.as_deref().unwrap_or("no linearisation")
        );
    };
    let mut s = format!("\nThe deployed satellite's first system modes (`mbd::linearize` of the latched structure at rest where the orbit run ends, every hinge a fixed joint, the hinge springs and latches gone: {} generalised coordinates, {} independent, {} rigid-body modes of the free-floating system; residual acceleration {:.2e}):\n\n| mode | frequency Hz | damping ratio |\n|---:|---:|---:|\n", l.dofs, l.coordinates, l.rigid_modes, l.residual_acceleration);
    for (i, m) in l.modes.iter().take(cfg.stiffening.system_modes).enumerate() {
        s += &format!(
            "| {} | {:.4} | {:.4} |\n",
            i + 1,
            m.frequency_hz,
            m.damping_ratio
        );
    }
    s
}
