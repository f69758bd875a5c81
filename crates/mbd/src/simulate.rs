//! The simulation driver: integrates the model, locates latch events with the
//! integrator's dense output, writes one output row per output step (state, reactions,
//! energies, constraint violation) and the run summary.

use crate::dae::{self, Workspace};
use crate::integrate::{
    dopri5::Dopri5,
    sdirk::{Sdirk, ESDIRK4, SDIRK2},
    Stats, Step, StepError, System,
};
use crate::joint::joint_angle;
use crate::model::{BodyRef, LatchKind, Model};
use crate::scene::InitialState;
use crate::{force, MbdError, Result};
use nalgebra::{Vector3, Vector4};
use std::time::Instant;

/// Run settings (from the scene's `[simulation]`).
#[derive(Clone, Debug)]
pub struct Settings {
    pub end_time: f64,
    pub output_step: f64,
    pub integrator: String,
    pub rtol: f64,
    pub atol: f64,
    pub max_step: f64,
    pub projection: bool,
    /// sdirk2, esdirk4: error-controlled step instead of the fixed `max_step`.
    pub adaptive: bool,
}

impl Settings {
    /// The run settings of a scene's `[simulation]` table.
    pub fn from_spec(s: &crate::scene::SimulationSpec) -> Self {
        Self {
            end_time: s.end_time,
            output_step: s.output_step,
            integrator: s.integrator.clone(),
            rtol: s.rtol,
            atol: s.atol,
            max_step: s.max_step.unwrap_or(s.output_step),
            projection: s.projection,
            adaptive: s.adaptive,
        }
    }
}

/// A discrete event of the run.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Event {
    pub time: f64,
    pub kind: String,
    pub joint: String,
    /// Largest reaction force magnitude at that joint (or, for a joint of a group between
    /// the same two bodies, the group's determinate total) over the following 0.1 s,
    /// sampled on the integrator's own steps (dense output, [`PEAK_SAMPLES`] per step),
    /// whatever the output step.
    pub peak_reaction: f64,
    /// The same for the reaction torque (with the locking torque of a kinematic latch).
    #[serde(default)]
    pub peak_torque: f64,
    /// Spring latch: the largest latch torque `|k (theta - angle) + c theta_dot|` over the
    /// window; 0 for a kinematic latch.
    #[serde(default)]
    pub peak_latch_torque: f64,
    /// Spring latch: the largest angle past the latch angle, degrees.
    #[serde(default)]
    pub peak_overshoot_deg: f64,
    /// Kinematic latch: the angular impulse of the plastic impact about the joint axis
    /// (the lock row's multiplier impulse, torque x time).
    #[serde(default)]
    pub lock_impulse: f64,
    /// Kinematic latch: kinetic energy lost in the plastic impact (added to
    /// `energy.dissipated`).
    #[serde(default)]
    pub energy_lost: f64,
    /// What the peaks refer to: the joint, or its group `J1+J2`.
    #[serde(default)]
    pub load_of: String,
}

/// Dense-output samples per integrator step in an event's watch window.
pub const PEAK_SAMPLES: usize = 8;

/// The run summary (`summary.json`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    /// Finite-difference Jacobians formed (sdirk2, esdirk4; each costs one evaluation per
    /// position and velocity).
    #[serde(default)]
    pub jacobians: usize,
    /// LU factorisations of the implicit integrators' iteration matrix (0 for dopri5).
    #[serde(default)]
    pub factorizations: usize,
    pub wall_s: f64,
    pub redundant_constraints: Vec<String>,
    pub indeterminate_joints: Vec<String>,
    /// The reaction components (`JOINT.fx` ... `.jtz`) the redundant equations leave
    /// undetermined: reported NaN; the others of an indeterminate joint are numbers.
    #[serde(default)]
    pub indeterminate_components: Vec<String>,
    /// The same at the end of the run (the mask is rebuilt when the rank changes or a
    /// lock row becomes active, and world components follow the joint frames).
    #[serde(default)]
    pub indeterminate_components_final: Vec<String>,
    /// Largest `abs(Phi)` over every equation (joints, drivers, locks in effect),
    /// dependent ones left out of the solve included, at the output rows.
    pub max_constraint_violation: f64,
    pub events: Vec<Event>,
    pub effects_wall_s: std::collections::BTreeMap<String, f64>,
    pub integrator: String,
    pub baumgarte: crate::model::Baumgarte,
    pub energy_initial: f64,
    pub energy_final: f64,
    pub completed: bool,
    pub end_time: f64,
    /// Times at which the run-time rank check changed the set of independent equations,
    /// with the new number of redundant ones.
    pub rank_changes: Vec<(f64, usize)>,
    /// Time of the last output row when the run was stopped early (Ctrl-C).
    pub stopped_at: Option<f64>,
}

struct Sys<'a> {
    model: &'a Model,
    ws: &'a mut Workspace,
}

impl System for Sys<'_> {
    fn dim(&self) -> usize {
        self.ws.layout.len()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool {
        dae::derivative(self.model, t, y, dy, self.ws)
    }
    /// y = (positions, velocities, dissipated energy): the positions' rates are the
    /// velocities through the Euler-parameter map, the dissipated energy a quadrature.
    fn second_order(&self) -> Option<(usize, usize)> {
        let l = &self.ws.layout;
        Some((l.vel0(), l.dissipated() - l.vel0()))
    }
}

// One per run, never in a collection: the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum Integrator {
    Dopri(Dopri5),
    Sdirk(Sdirk),
}

impl Integrator {
    fn step(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> std::result::Result<(), StepError> {
        match self {
            Self::Dopri(d) => d.step(sys, t, y, t_end),
            Self::Sdirk(s) => s.step(sys, t, y, t_end),
        }
    }
    fn dense(&self) -> &dyn Step {
        match self {
            Self::Dopri(d) => d,
            Self::Sdirk(s) => s,
        }
    }
    fn reset(&mut self) {
        match self {
            Self::Dopri(d) => d.reset(),
            Self::Sdirk(s) => s.reset(),
        }
    }
    fn stats(&self) -> Stats {
        match self {
            Self::Dopri(d) => d.stats,
            Self::Sdirk(s) => s.stats,
        }
    }
}

/// The output row's column names.
pub fn columns(model: &Model) -> Vec<String> {
    let mut c = vec!["time".to_string()];
    for b in &model.bodies {
        for s in [
            "x", "y", "z", "e0", "e1", "e2", "e3", "vx", "vy", "vz", "wx", "wy", "wz",
        ] {
            c.push(format!("{}.{s}", b.name));
        }
    }
    for fb in &model.flexible {
        for k in &fb.mode_numbers {
            c.push(format!("{}.q{k}", fb.name));
        }
        for i in &fb.interfaces {
            for s in ["ux", "uy", "uz", "rx", "ry", "rz"] {
                c.push(format!("{}.{}.{s}", fb.name, i.name));
            }
        }
    }
    for j in &model.joints {
        for s in [
            "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
        ] {
            c.push(format!("{}.{s}", j.name));
        }
        if j.kind.has_angle() {
            c.push(format!("{}.angle", j.name));
        }
    }
    for g in &model.joint_groups {
        let name = group_name(model, g);
        for s in [
            "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
        ] {
            c.push(format!("{name}.{s}"));
        }
    }
    for s in [
        "energy.kinetic",
        "energy.potential",
        "energy.dissipated",
        "constraint.violation",
        "momentum.px",
        "momentum.py",
        "momentum.pz",
        "momentum.hx",
        "momentum.hy",
        "momentum.hz",
    ] {
        c.push(s.to_string());
    }
    c
}

/// The initial ODE vector.
pub fn initial_vector(model: &Model, init: &InitialState, ws: &Workspace) -> Vec<f64> {
    let l = ws.layout;
    let mut y = vec![0.0; l.len()];
    for b in 0..model.bodies.len() {
        for k in 0..3 {
            y[l.r(b) + k] = init.r[b][k];
            y[l.v(b) + k] = init.v[b][k];
            y[l.w(b) + k] = init.w_b[b][k];
        }
        for k in 0..4 {
            y[l.p(b) + k] = init.p[b][k];
        }
    }
    for (f, fb) in model.flexible.iter().enumerate() {
        let (e, ed, n) = (l.eta(fb), l.eta_dot(fb), fb.modes());
        y[e..e + n].copy_from_slice(&init.eta[f]);
        y[ed..ed + n].copy_from_slice(&init.eta_dot[f]);
    }
    y
}

use crate::reactions::{event_load, group_reaction, joint_frame, lock_row, Indeterminacy};
pub use crate::reactions::{reaction, reaction_for};

fn normalize_quaternions(model: &Model, y: &mut [f64], ws: &Workspace) {
    for b in 0..model.bodies.len() {
        let i = ws.layout.p(b);
        let n = Vector4::new(y[i], y[i + 1], y[i + 2], y[i + 3]).norm();
        for k in 0..4 {
            y[i + k] /= n;
        }
    }
}

/// `S = Phi_a M^-1 Phi_a^T` on the active rows and `M^-1 Phi_a^T` (zero-initialised, so
/// every entry is defined), for the projections. Events and projections are rare: these
/// small buffers may allocate.
fn active_schur(model: &Model, y: &[f64], ws: &mut Workspace) -> (faer::Mat<f64>, faer::Mat<f64>) {
    let (m, n) = (ws.n_active, model.dofs());
    let mut minv_phit = faer::Mat::<f64>::zeros(n, m);
    dae::update_flexible_mass(model, y, ws);
    dae::minv_phi_t(
        model,
        &ws.phi_q,
        &ws.row_bodies,
        &ws.active[..m],
        &mut ws.flex,
        minv_phit.as_mut(),
    );
    let s = faer::Mat::<f64>::from_fn(m, m, |r, c| {
        (0..n)
            .map(|d| ws.phi_q[(ws.active[r], d)] * minv_phit[(d, c)])
            .sum()
    });
    (s, minv_phit)
}

/// Velocity projection onto the active constraints: `v <- v - M^-1 Phi^T S^-1 Phi v`
/// (mass-weighted least change: a perfectly plastic impact when a lock engages).
fn project_velocities(model: &Model, t: f64, y: &mut [f64], ws: &mut Workspace) -> Vec<f64> {
    dae::constraints(model, t, y, ws);
    let m = ws.n_active;
    if m == 0 {
        return Vec::new();
    }
    let v0 = ws.layout.vel0();
    let n = model.dofs();
    let (s, minv_phit) = active_schur(model, y, ws);
    let rhs = faer::Mat::<f64>::from_fn(m, 1, |r, _| {
        (0..n)
            .map(|d| ws.phi_q[(ws.active[r], d)] * y[v0 + d])
            .sum()
    });
    let Ok(f) = s.llt(faer::Side::Lower) else {
        return vec![0.0; m];
    };
    let x = faer::linalg::solvers::Solve::solve(&f, rhs.as_ref());
    for d in 0..n {
        let dv: f64 = (0..m).map(|c| minv_phit[(d, c)] * x[(c, 0)]).sum();
        y[v0 + d] -= dv;
    }
    // x is the impulse of each row: delta v = -M^-1 Phi^T x.
    (0..m).map(|c| x[(c, 0)]).collect()
}

/// Position projection onto the active constraints (two Gauss-Newton iterations in the
/// mass metric): `dq = -M^-1 Phi_q^T S^-1 Phi`, applied as `dr` and a body-axes rotation
/// `dpi` (`p <- p + 1/2 L(p)^T dpi`, renormalised).
fn project_positions(model: &Model, t: f64, y: &mut [f64], ws: &mut Workspace) {
    let l = ws.layout;
    for _ in 0..2 {
        dae::constraints(model, t, y, ws);
        let m = ws.n_active;
        if m == 0 {
            return;
        }
        let (s, minv_phit) = active_schur(model, y, ws);
        let rhs = faer::Mat::<f64>::from_fn(m, 1, |r, _| ws.phi[ws.active[r]]);
        let Ok(f) = s.llt(faer::Side::Lower) else {
            return;
        };
        let x = faer::linalg::solvers::Solve::solve(&f, rhs.as_ref());
        for b in 0..model.bodies.len() {
            let dq: Vec<f64> = (0..6)
                .map(|k| {
                    -(0..m)
                        .map(|c| minv_phit[(6 * b + k, c)] * x[(c, 0)])
                        .sum::<f64>()
                })
                .collect();
            for k in 0..3 {
                y[l.r(b) + k] += dq[k];
            }
            let i = l.p(b);
            let p = Vector4::new(y[i], y[i + 1], y[i + 2], y[i + 3]);
            let pn = p + 0.5
                * crate::kinematics::l_matrix(&p).transpose()
                * Vector3::new(dq[3], dq[4], dq[5]);
            let pn = pn / pn.norm();
            for k in 0..4 {
                y[i + k] = pn[k];
            }
        }
        let nb6 = 6 * model.bodies.len();
        for fb in &model.flexible {
            let e = l.eta(fb);
            for a in 0..fb.modes() {
                let d = nb6 + fb.eta0 + a;
                y[e + a] -= (0..m).map(|c| minv_phit[(d, c)] * x[(c, 0)]).sum::<f64>();
            }
        }
    }
}

/// Integrates; `row` receives every output row (the columns of [`columns`]).
pub fn run(
    model: &Model,
    init: &InitialState,
    settings: &Settings,
    row: &mut dyn FnMut(&[f64]) -> Result<()>,
) -> Result<Summary> {
    run_until(model, init, settings, row, &|| false)
}

/// Like [`run`], checking `stop` after every step: when it returns true the run ends at
/// the last output row written, with `completed = false` and `stopped_at` set.
pub fn run_until(
    model: &Model,
    init: &InitialState,
    settings: &Settings,
    row: &mut dyn FnMut(&[f64]) -> Result<()>,
    stop: &dyn Fn() -> bool,
) -> Result<Summary> {
    let wall = Instant::now();
    let mut ws = Workspace::new(model);
    ws.timing = true;
    let mut y = initial_vector(model, init, &ws);
    // Initial consistency and the independent rows.
    dae::constraints(model, 0.0, &y, &mut ws);
    let scale = init.r.iter().map(|r| r.norm()).fold(1.0, f64::max);
    for j in &model.joints {
        for r in j.row0..j.row0 + j.rows() {
            if ws.phi[r].abs() > 1e-6 * scale {
                return Err(MbdError::Input {
                    context: format!("joint \"{}\"", j.name),
                    message: format!("the initial positions violate the joint by {:.3e} (equation {}); place the bodies so that the joint is assembled", ws.phi[r], r - j.row0),
                });
            }
        }
    }
    let all: Vec<usize> = (0..model.rows).collect();
    let (ind, dep) = dae::independent_rows(model, &ws, &all);
    let row_owner = |r: usize| crate::reactions::row_owner(model, r).expect("a joint row");
    let redundant: Vec<String> = dep
        .iter()
        .map(|&r| {
            format!(
                "{} equation {}",
                model.joints[row_owner(r)].name,
                r - model.joints[row_owner(r)].row0
            )
        })
        .collect();
    let mut indet = Indeterminacy::new(model, &ws, &y, &ind, &dep);
    let frames = |y: &[f64], ws: &Workspace| -> Vec<nalgebra::Matrix3<f64>> {
        (0..model.joints.len())
            .map(|jn| joint_frame(model, jn, y, ws))
            .collect()
    };
    let indeterminate_components = indet.component_names(model, &frames(&y, &ws));
    ws.active[..ind.len()].copy_from_slice(&ind);
    ws.n_active = ind.len();
    for (k, j) in model.joints.iter().enumerate() {
        if j.kind.has_angle() {
            ws.angle_ref[k] = joint_angle(model, j, &y, &ws, 0.0).0;
        }
    }
    let mut integ = match settings.integrator.as_str() {
        name @ ("sdirk2" | "esdirk4") => Integrator::Sdirk(Sdirk::new(
            if name == "sdirk2" { &SDIRK2 } else { &ESDIRK4 },
            y.len(),
            settings.max_step,
            settings.rtol,
            settings.atol,
            settings.adaptive,
            Sys { model, ws: &mut ws }.second_order(),
        )),
        _ => Integrator::Dopri(Dopri5::new(
            y.len(),
            settings.rtol,
            settings.atol,
            settings.max_step,
        )),
    };
    let cols = columns(model);
    let energy_col = cols.iter().position(|c| c == "energy.kinetic").unwrap();
    let mut out = vec![0.0; cols.len()];
    let mut yi = vec![0.0; y.len()];
    let mut dy = vec![0.0; y.len()];
    let mut summary = Summary {
        steps: 0,
        rejected_steps: 0,
        evaluations: 0,
        jacobians: 0,
        factorizations: 0,
        wall_s: 0.0,
        redundant_constraints: redundant,
        indeterminate_joints: indet
            .joints
            .iter()
            .map(|&j| model.joints[j].name.clone())
            .collect(),
        indeterminate_components,
        indeterminate_components_final: Vec::new(),
        max_constraint_violation: 0.0,
        events: Vec::new(),
        effects_wall_s: Default::default(),
        integrator: settings.integrator.clone(),
        baumgarte: model.baumgarte,
        energy_initial: 0.0,
        energy_final: 0.0,
        completed: false,
        end_time: settings.end_time,
        rank_changes: Vec::new(),
        stopped_at: None,
    };
    let emit = |t: f64,
                yv: &[f64],
                ws: &mut Workspace,
                indet: &Indeterminacy,
                summary: &mut Summary,
                out: &mut Vec<f64>,
                dy: &mut Vec<f64>|
     -> Result<()> {
        dae::derivative(model, t, yv, dy, ws); // multipliers at this state
        let mut k = 0;
        out[k] = t;
        k += 1;
        let l = ws.layout;
        for (b, body) in model.bodies.iter().enumerate() {
            let view = l.view(yv, BodyRef::Body(b));
            // The reported point: the body origin (a flexible body's FE origin).
            let off = view.a * body.output_point_b;
            let w = view.a * view.w_b;
            let (r, v) = (view.r + off, view.v + w.cross(&off));
            let p = Vector4::new(yv[l.p(b)], yv[l.p(b) + 1], yv[l.p(b) + 2], yv[l.p(b) + 3])
                .normalize();
            for q in 0..3 {
                out[k + q] = r[q];
                out[k + 7 + q] = v[q];
                out[k + 10 + q] = w[q];
            }
            for q in 0..4 {
                out[k + 3 + q] = p[q];
            }
            k += 13;
        }
        for fb in &model.flexible {
            let (eta, _) = l.modal(yv, fb);
            out[k..k + eta.len()].copy_from_slice(eta);
            k += eta.len();
            for i in &fb.interfaces {
                let (mut u, mut th) = (Vector3::zeros(), Vector3::zeros());
                for a in 0..eta.len() {
                    u += i.phi_t[a] * eta[a];
                    th += i.phi_r[a] * eta[a];
                }
                out[k..k + 3].copy_from_slice(u.as_slice());
                out[k + 3..k + 6].copy_from_slice(th.as_slice());
                k += 6;
            }
        }
        for (jn, j) in model.joints.iter().enumerate() {
            let (f, tq) = reaction(model, jn, yv, ws);
            let r_wj = joint_frame(model, jn, yv, ws);
            let (fj, tj) = (r_wj.transpose() * f, r_wj.transpose() * tq);
            let vals = [
                f[0], f[1], f[2], tq[0], tq[1], tq[2], fj[0], fj[1], fj[2], tj[0], tj[1], tj[2],
            ];
            let mask = indet.world_mask(jn, &r_wj);
            for (q, v) in vals.iter().enumerate() {
                out[k + q] = if mask[q] { f64::NAN } else { *v };
            }
            k += 12;
            if j.kind.has_angle() {
                out[k] = joint_angle(model, j, yv, ws, ws.angle_ref[jn])
                    .0
                    .to_degrees();
                k += 1;
            }
        }
        // Total reaction of each group of joints between the same two bodies (determinate
        // even when the split between them is not), at the first joint's point.
        for g in &model.joint_groups {
            let (f, tq) = group_reaction(model, g, yv, ws);
            let r_wj = joint_frame(model, g[0], yv, ws);
            let (fj, tj) = (r_wj.transpose() * f, r_wj.transpose() * tq);
            let vals = [
                f[0], f[1], f[2], tq[0], tq[1], tq[2], fj[0], fj[1], fj[2], tj[0], tj[1], tj[2],
            ];
            out[k..k + 12].copy_from_slice(&vals);
            k += 12;
        }
        let ke = force::kinetic(model, yv, ws);
        let pe = force::potential(model, yv, ws);
        let viol = violation(model, t, yv, ws);
        summary.max_constraint_violation = summary.max_constraint_violation.max(viol);
        out[k] = ke;
        out[k + 1] = pe;
        out[k + 2] = yv[l.dissipated()];
        out[k + 3] = viol;
        let (pm, hm) = force::momentum(model, yv, ws);
        out[k + 4..k + 7].copy_from_slice(pm.as_slice());
        out[k + 7..k + 10].copy_from_slice(hm.as_slice());
        Ok(())
    };
    emit(0.0, &y, &mut ws, &indet, &mut summary, &mut out, &mut dy)?;
    summary.energy_initial = out[energy_col] + out[energy_col + 1];
    row(&out)?;
    let mut t = 0.0;
    let mut next_out = 1usize;
    let n_out = (settings.end_time / settings.output_step).round() as usize;
    let out_time = |k: usize| (k as f64 * settings.output_step).min(settings.end_time);
    let mut watch: Vec<Watch> = Vec::new();
    let mut crossings: Vec<(f64, usize)> = Vec::with_capacity(model.latches.len());
    let mut y_prev = vec![0.0; y.len()];
    let mut checked_out = 0usize;
    let mut stopped = false;
    while t < settings.end_time * (1.0 - 1e-14) {
        let t_prev = t;
        y_prev.copy_from_slice(&y);
        {
            let mut sys = Sys { model, ws: &mut ws };
            integ
                .step(&mut sys, t, &mut y, settings.end_time)
                .map_err(|e| {
                    MbdError::Integration(match &ws.failure {
                        Some(why) => format!("{e}: {why}"),
                        None => e.to_string(),
                    })
                })?;
        }
        let t1 = integ.dense().t1();
        // Latch crossings in (t_prev, t1]: locate the earliest by bisection on the dense output.
        let mut event: Option<(f64, usize)> = None;
        crossings.clear();
        for (k, latch) in model.latches.iter().enumerate() {
            if ws.lock_on[k] {
                continue;
            }
            let j = &model.joints[latch.joint];
            let a0 = joint_angle(model, j, &y_prev, &ws, ws.angle_ref[latch.joint]).0 - latch.angle;
            let a1 = joint_angle(model, j, &y, &ws, ws.angle_ref[latch.joint]).0 - latch.angle;
            if a0 == 0.0 || a0.signum() == a1.signum() || !latch.direction.engages(a0) {
                continue;
            }
            let (mut lo, mut hi) = (t_prev, t1);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                integ.dense().interpolate(mid, &mut yi);
                let am = joint_angle(model, j, &yi, &ws, ws.angle_ref[latch.joint]).0 - latch.angle;
                if am.signum() == a0.signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-13 * t1.max(1.0) {
                    break;
                }
            }
            crossings.push((hi, k));
            if event.is_none_or(|(te, _)| hi < te) {
                event = Some((hi, k));
            }
        }
        let t_stop = event.map_or(t1, |e| e.0);
        // Event peaks on the integrator's own step, then outputs up to t_stop.
        watch.retain(|w| w.until > t_prev);
        for w in &watch {
            let end = t_stop.min(w.until);
            for i in 1..=PEAK_SAMPLES {
                let s = t_prev + (end - t_prev) * i as f64 / PEAK_SAMPLES as f64;
                integ.dense().interpolate(s, &mut yi);
                sample_peaks(
                    model,
                    s,
                    &yi,
                    &mut ws,
                    &mut dy,
                    w.latch,
                    &mut summary.events[w.event],
                );
            }
        }
        while next_out <= n_out && out_time(next_out) <= t_stop * (1.0 + 1e-14) {
            let to = out_time(next_out);
            integ.dense().interpolate(to, &mut yi);
            emit(to, &yi, &mut ws, &indet, &mut summary, &mut out, &mut dy)?;
            row(&out)?;
            next_out += 1;
        }
        if let Some((te, _)) = event {
            integ.dense().interpolate(te, &mut y);
            // Every latch crossing within the location tolerance of the first fires now
            // (symmetric wings lock together; restarted at te, a latch already a hair past
            // its angle would never see its crossing again).
            let tol = 4e-13 * t1.max(1.0);
            for &(_, k) in crossings.iter().filter(|(tk, _)| *tk <= te + tol) {
                ws.lock_on[k] = true;
                let latch = &model.latches[k];
                let (mut lock_impulse, mut energy_lost) = (0.0, 0.0);
                if let Some(lock) = lock_row(model, k) {
                    dae::constraints(model, te, &y, &mut ws);
                    let mut cand: Vec<usize> = ws.active[..ws.n_active].to_vec();
                    cand.push(lock);
                    let (ind2, _) = dae::independent_rows(model, &ws, &cand);
                    ws.active[..ind2.len()].copy_from_slice(&ind2);
                    ws.n_active = ind2.len();
                    // The plastic impact: the kinetic energy it takes goes to
                    // energy.dissipated, so the balance holds across the lock.
                    let ke0 = force::kinetic(model, &y, &ws);
                    let impulses = project_velocities(model, te, &mut y, &mut ws);
                    energy_lost = ke0 - force::kinetic(model, &y, &ws);
                    y[ws.layout.dissipated()] += energy_lost;
                    lock_impulse = ws.active[..ws.n_active]
                        .iter()
                        .position(|&r| r == lock)
                        .map_or(0.0, |c| impulses[c].abs());
                    let all: Vec<usize> = (0..model.rows).chain(lock_rows_on(model, &ws)).collect();
                    let (ind3, dep3) = dae::independent_rows(model, &ws, &all);
                    indet = Indeterminacy::new(model, &ws, &y, &ind3, &dep3);
                }
                summary.events.push(Event {
                    time: te,
                    kind: format!(
                        "latch ({})",
                        if latch.kind == LatchKind::Kinematic {
                            "kinematic"
                        } else {
                            "spring"
                        }
                    ),
                    joint: model.joints[latch.joint].name.clone(),
                    peak_reaction: 0.0,
                    peak_torque: 0.0,
                    peak_latch_torque: 0.0,
                    peak_overshoot_deg: 0.0,
                    lock_impulse,
                    energy_lost,
                    load_of: load_name(model, latch.joint),
                });
                let event = summary.events.len() - 1;
                sample_peaks(
                    model,
                    te,
                    &y,
                    &mut ws,
                    &mut dy,
                    k,
                    &mut summary.events[event],
                );
                watch.push(Watch {
                    event,
                    latch: k,
                    until: te + 0.1,
                });
            }
            integ.reset();
            t = te;
        } else {
            t = t1;
        }
        normalize_quaternions(model, &mut y, &ws);
        if stop() {
            stopped = true;
            summary.stopped_at = Some(out_time(next_out - 1));
            break;
        }
        // Run-time rank check at output steps (outside the step loop): a mechanism passing
        // through a special configuration can gain or lose redundant equations.
        if next_out > checked_out {
            checked_out = next_out;
            dae::constraints(model, t, &y, &mut ws);
            let mut cand: Vec<usize> = (0..model.rows).collect();
            cand.extend(
                ws.active[..ws.n_active]
                    .iter()
                    .copied()
                    .filter(|&r| r >= model.rows),
            );
            let (ind2, dep2) = dae::independent_rows(model, &ws, &cand);
            if ind2[..] != ws.active[..ws.n_active] {
                ws.active[..ind2.len()].copy_from_slice(&ind2);
                ws.n_active = ind2.len();
                summary.rank_changes.push((t, dep2.len()));
                indet = Indeterminacy::new(model, &ws, &y, &ind2, &dep2);
                integ.reset();
            }
        }
        if settings.projection {
            project_positions(model, t, &mut y, &mut ws);
            let _ = project_velocities(model, t, &mut y, &mut ws);
            integ.reset();
        }
        for (k, j) in model.joints.iter().enumerate() {
            if j.kind.has_angle() {
                ws.angle_ref[k] = joint_angle(model, j, &y, &ws, ws.angle_ref[k]).0;
            }
        }
    }
    let stats = integ.stats();
    summary.indeterminate_components_final = indet.component_names(model, &frames(&y, &ws));
    summary.completed = !stopped;
    summary.steps = stats.steps;
    summary.rejected_steps = stats.rejected_steps;
    summary.evaluations = stats.evaluations;
    summary.jacobians = stats.jacobians;
    summary.factorizations = stats.factorizations;
    summary.energy_final = out[energy_col] + out[energy_col + 1];
    summary.wall_s = wall.elapsed().as_secs_f64();
    if model.gravity.is_some() {
        summary
            .effects_wall_s
            .insert("gravity".into(), ws.effect_time[0]);
    }
    for (e, fe) in model.forces.iter().enumerate() {
        let name = match fe {
            crate::model::ForceElement::Tsda { name, .. }
            | crate::model::ForceElement::Rsda { name, .. }
            | crate::model::ForceElement::Cable { name, .. } => name.clone(),
        };
        summary.effects_wall_s.insert(name, ws.effect_time[1 + e]);
    }
    if !model.flexible.is_empty() {
        summary
            .effects_wall_s
            .insert("flexible bodies".into(), ws.effect_time[ws.flex_time]);
    }
    summary
        .effects_wall_s
        .insert("constraints".into(), ws.constraint_time);
    Ok(summary)
}

/// An event whose peaks are being sampled until `until`.
struct Watch {
    event: usize,
    latch: usize,
    until: f64,
}

/// Rows of the kinematic latches that have locked.
fn lock_rows_on<'a>(model: &'a Model, ws: &'a Workspace) -> impl Iterator<Item = usize> + 'a {
    (0..model.latches.len())
        .filter(|&k| ws.lock_on[k])
        .filter_map(|k| lock_row(model, k))
}

/// `max abs(Phi)` over every joint equation and every lock in effect at (t, y).
fn violation(model: &Model, t: f64, y: &[f64], ws: &mut Workspace) -> f64 {
    dae::constraints(model, t, y, ws);
    (0..model.rows)
        .chain(lock_rows_on(model, ws))
        .map(|r| ws.phi[r].abs())
        .fold(0.0, f64::max)
}

/// The joint, or the group `J1+J2` it belongs to, whose load an event reports.
fn load_name(model: &Model, j: usize) -> String {
    match model.joint_groups.iter().find(|g| g.contains(&j)) {
        Some(g) => group_name(model, g),
        None => model.joints[j].name.clone(),
    }
}

/// Updates an event's peaks with the state (s, y): the joint's (or group's) reaction
/// force and torque, and for a spring latch its torque and overshoot.
fn sample_peaks(
    model: &Model,
    s: f64,
    y: &[f64],
    ws: &mut Workspace,
    dy: &mut [f64],
    latch: usize,
    event: &mut Event,
) {
    dae::derivative(model, s, y, dy, ws); // multipliers at this state
    let l = &model.latches[latch];
    let (f, tq) = event_load(model, l.joint, y, ws);
    event.peak_reaction = event.peak_reaction.max(f.norm());
    event.peak_torque = event.peak_torque.max(tq.norm());
    if let LatchKind::Spring { stiffness, damping } = l.kind {
        let j = &model.joints[l.joint];
        let (theta, rate) = joint_angle(model, j, y, ws, ws.angle_ref[l.joint]);
        let torque = (stiffness * (theta - l.angle) + damping * rate).abs();
        event.peak_latch_torque = event.peak_latch_torque.max(torque);
        event.peak_overshoot_deg = event
            .peak_overshoot_deg
            .max((theta - l.angle).abs().to_degrees());
    }
}

/// The column prefix of a joint group: its joints' names joined by `+`.
pub fn group_name(model: &Model, group: &[usize]) -> String {
    group
        .iter()
        .map(|&j| model.joints[j].name.as_str())
        .collect::<Vec<_>>()
        .join("+")
}
