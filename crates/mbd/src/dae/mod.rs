//! The equations of motion (the paper's A9-A11, Nikravesh's form): for generalised
//! velocities v (per body: `r_dot` in W, `w_B`),
//!
//! ```text
//! [ M  Phi_q^T ] [ v_dot  ]   [ tau                                ]
//! [ Phi_q   0  ] [ lambda ] = [ gamma - 2 alpha Phi_dot - beta^2 Phi ]
//! ```
//!
//! with `M = diag(m I, J_B)` for a rigid body and `tau` (the paper's Q; `Workspace::tau`)
//! the applied forces plus the
//! gyroscopic torque `-w_B x J_B w_B`; a flexible body adds its modal rates and brings
//! its own dense `M(eta)` block and quadratic-velocity forces ([`crate::flexible`]).
//! M is block diagonal by body, so the system is solved through the Schur
//! complement `S = Phi_q M^-1 Phi_q^T` on the independent constraint rows (a rank-revealing
//! selection made at set-up: dependent rows of redundant joints get lambda = 0 and are
//! reported indeterminate). Every buffer lives in [`Workspace`]: an evaluation allocates
//! nothing.

mod frozen;
mod solve;

pub use crate::data::{BodyView, Layout, Workspace};
use crate::flexible::geometric;
use crate::flexible::inertia;
use crate::force;
use crate::joint;
use crate::kinematics::{l_matrix, rotation};
use crate::model::Model;
pub use crate::redundancy::{dependency_coefficients, dependency_partners, independent_rows};
use crate::state::State;
pub use frozen::frozen_derivative;
use nalgebra::{Vector3, Vector4};
pub use solve::minv_phi_t;
pub(crate) use solve::resolve_accelerations;
use solve::solve_accelerations;
pub(crate) use solve::{solve_with_schur_factor, SMALL_SCHUR};

/// Fills phi, Phi_q and gamma for every row (joints, drivers, locks in effect).
pub fn constraints(model: &Model, st: &State, t: f64, y: &[f64], ws: &mut Workspace) {
    // Only a row's bodies' blocks are ever written (`row_bodies`).
    for (b, rows) in ws.body_rows.iter().enumerate() {
        let (rigid, modal) = model.body_dofs(b);
        for &row in rows {
            for d in rigid.clone().chain(modal.clone()) {
                ws.phi_q[(row, d)] = 0.0;
            }
        }
    }
    for j in &model.joints {
        joint::rows(model, j, t, y, ws);
    }
    joint::lock_rows(model, st, y, ws);
}

/// `y_dot = f(t, y)`: kinematics and accelerations, stage after stage (velocity
/// kinematics, applied and gyroscopic forces of the effects in the model, the flexible
/// bodies' terms, the constraint solve and, with joint friction, its fixed-point
/// re-solves), each effect timed when `ws.timing`. Returns false if the evaluation broke
/// down (`ws.failure` says why).
pub fn derivative(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    dy: &mut [f64],
    ws: &mut Workspace,
) -> bool {
    ws.begin_evaluation();
    kinematics(model, y, dy, ws.layout);
    let Some(power_dissipated) = applied_forces(model, st, y, ws) else {
        return false;
    };
    dy[ws.layout.dissipated()] = power_dissipated;
    let t0 = ws.timer();
    let mut ok = solve_accelerations(model, st, t, y, dy, ws);
    // The re-solves below change the forces only: the first solve's factor serves.
    if ok && add_solved_stiffening(model, st, t, y, dy, ws) {
        resolve_accelerations(model, st, dy, ws);
    }
    if ok && force::friction::present(model) {
        // Joint friction from the reactions: fixed-point re-solves (`force::friction`).
        ok = force::friction::resolve(model, y, dy, ws, |ws, dy| {
            resolve_accelerations(model, st, dy, ws);
            true
        });
    }
    if let Some(t0) = t0 {
        ws.constraint_time += ws.timed(t0);
    }
    ok
}

/// The stages before the constraint solve, into `ws.tau` (zeroed first) and the
/// flexible bodies' factored mass matrices: gravity, force elements, latch springs, the
/// input forces, gyroscopic and flexible terms, each timed when `ws.timing`. Returns the
/// power dissipated, `None` if a flexible mass matrix is not positive definite
/// (`ws.failure` says why).
pub(crate) fn applied_forces(
    model: &Model,
    st: &State,
    y: &[f64],
    ws: &mut Workspace,
) -> Option<f64> {
    ws.tau.iter_mut().for_each(|v| *v = 0.0);
    for fw in &mut ws.flex {
        fw.interface_loads.iter_mut().for_each(|w| *w = [0.0; 6]);
    }
    let mut power_dissipated = 0.0;
    if let Some(g) = model.gravity {
        let t0 = ws.timer();
        add_gravity(model, &g, y, ws);
        if let Some(t0) = t0 {
            ws.effect_time[0] += ws.timed(t0);
        }
    }
    for (e, fe) in model.forces.iter().enumerate() {
        let t0 = ws.timer();
        power_dissipated += force::apply(model, fe, st, y, ws);
        if let Some(t0) = t0 {
            ws.effect_time[1 + e] += ws.timed(t0);
        }
    }
    power_dissipated += force::latch_springs(model, st, y, ws);
    if !ws.applied.is_empty() {
        ws.tau
            .iter_mut()
            .zip(&ws.applied)
            .for_each(|(t, f)| *t += f);
    }
    add_rigid_gyroscopic(model, y, ws);
    if !model.flexible.is_empty() {
        let t0 = ws.timer();
        match flexible_terms(model, y, ws) {
            Some(p) => power_dissipated += p,
            None => {
                let l = ws.layout;
                ws.failure = model
                    .flexible
                    .iter()
                    .zip(&ws.flex)
                    .find(|(_, w)| !w.ok)
                    .map(|(f, _)| f.indefinite_mass_reason(l.modal(y, f).0));
                return None;
            }
        }
        if let Some(t0) = t0 {
            ws.effect_time[ws.flex_time] += ws.timed(t0);
        }
    }
    Some(power_dissipated)
}

/// The geometric stiffening of the load states whose amplitudes come from the solution
/// just found (`flexible::geometric`): the acceleration states from `dy` (`a_O = A^T
/// r_ddot`, `alpha = w_dot`) and the interface states from the interface loads (the
/// force elements' recorded ones plus the reactions of `ws.lambda`), into `ws.tau`.
/// Whether any body has such states (then the accelerations are solved again).
pub(crate) fn add_solved_stiffening(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    dy: &[f64],
    ws: &mut Workspace,
) -> bool {
    let l = ws.layout;
    let t0 = ws.timer();
    let mut any = false;
    let mut reactions = false;
    for (fi, fb) in model.flexible.iter().enumerate() {
        let Some(gs) = fb.geometric.as_ref().filter(|g| g.needs_solution()) else {
            continue;
        };
        if !gs.loaded.is_empty() && !reactions {
            crate::reactions::add_interface_reactions(model, st, t, y, ws);
            reactions = true;
        }
        let b = fb.body;
        let (eta, _) = l.modal(y, fb);
        let c0 = 6 * l.bodies + fb.eta0;
        let q_eta = &mut ws.tau[c0..c0 + fb.modes()];
        if gs.acceleration_states {
            let a = rotation(&quat(y, l.p(b)).normalize());
            let (v0, w0) = (l.v(b), l.w(b));
            let a_o = a.transpose() * Vector3::new(dy[v0], dy[v0 + 1], dy[v0 + 2]);
            let alpha = Vector3::new(dy[w0], dy[w0 + 1], dy[w0 + 2]);
            let zero = Vector3::zeros();
            let c = geometric::amplitudes(&a_o, &zero, &alpha, &zero);
            gs.add_forces(&c, 0..6, eta, q_eta);
        }
        gs.add_interface_forces(&ws.flex[fi].interface_loads, eta, q_eta);
        any = true;
    }
    if let Some(t0) = t0.filter(|_| any) {
        ws.effect_time[ws.flex_time] += ws.timed(t0);
    }
    any
}

/// The position rates: `r_dot = v`, `p_dot = 1/2 L^T w_B` (Nikravesh 1988, eq. 6.95),
/// `eta_dot`.
pub(crate) fn kinematics(model: &Model, y: &[f64], dy: &mut [f64], l: Layout) {
    for b in 0..l.bodies {
        for k in 0..3 {
            dy[l.r(b) + k] = y[l.v(b) + k];
        }
        let p = Vector4::new(y[l.p(b)], y[l.p(b) + 1], y[l.p(b) + 2], y[l.p(b) + 3]);
        let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
        let pd = 0.5 * l_matrix(&p).transpose() * w;
        for k in 0..4 {
            dy[l.p(b) + k] = pd[k];
        }
    }
    for fb in &model.flexible {
        let (e, ed, n) = (l.eta(fb), l.eta_dot(fb), fb.modes());
        dy[e..e + n].copy_from_slice(&y[ed..ed + n]);
    }
}

/// Gravity `g` (world) into `ws.tau`: `m g` on every body; on a flexible body also the
/// torque of its deformed first moment and the modal forces (`inertia::add_gravity`).
fn add_gravity(model: &Model, g: &Vector3<f64>, y: &[f64], ws: &mut Workspace) {
    let l = ws.layout;
    for (b, body) in model.bodies.iter().enumerate() {
        for k in 0..3 {
            ws.tau[6 * b + k] += body.mass * g[k];
        }
        let Some(f) = body.flex else { continue };
        let fb = &model.flexible[f];
        let c0 = 6 * l.bodies + fb.eta0;
        let (frame_part, modal_part) = ws.tau.split_at_mut(c0);
        let frame = &mut frame_part[6 * b..6 * b + 6];
        add_flexible_gravity(fb, l, g, y, frame, &mut modal_part[..fb.modes()]);
    }
}

/// Gravity's terms on a flexible body beyond `m g`, which depend on its own coordinates:
/// the torque of its deformed first moment into `frame[3..6]` and the modal forces into
/// `q_eta` (`inertia::add_gravity`).
pub(crate) fn add_flexible_gravity(
    fb: &crate::flexible::FlexibleBody,
    l: Layout,
    g: &Vector3<f64>,
    y: &[f64],
    frame: &mut [f64],
    q_eta: &mut [f64],
) {
    let a = rotation(&quat(y, l.p(fb.body)).normalize());
    let (eta, _) = l.modal(y, fb);
    let mut q_w = Vector3::zeros();
    inertia::add_gravity(fb, eta, &(a.transpose() * g), &mut q_w, q_eta);
    for k in 0..3 {
        frame[3 + k] += q_w[k];
    }
}

/// The gyroscopic torque `-w_B x (J w_B)` of every rigid body (a flexible body's is in
/// its quadratic-velocity forces).
fn add_rigid_gyroscopic(model: &Model, y: &[f64], ws: &mut Workspace) {
    let l = ws.layout;
    for (b, body) in model.bodies.iter().enumerate() {
        if body.flex.is_some() {
            continue;
        }
        let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
        let gyro = -w.cross(&(body.inertia_b * w));
        for k in 0..3 {
            ws.tau[6 * b + 3 + k] += gyro[k];
        }
    }
}

fn quat(y: &[f64], i: usize) -> Vector4<f64> {
    Vector4::new(y[i], y[i + 1], y[i + 2], y[i + 3])
}

/// `x_r <- A^T x_r` on the first three entries (W to B axes).
pub(crate) fn to_body_axes(a: &nalgebra::Matrix3<f64>, x: &mut [f64]) {
    let v = a.transpose() * Vector3::new(x[0], x[1], x[2]);
    x[..3].copy_from_slice(v.as_slice());
}

/// `x_r <- A x_r` on the first three entries (B to W axes).
pub(crate) fn from_body_axes(a: &nalgebra::Matrix3<f64>, x: &mut [f64]) {
    let v = a * Vector3::new(x[0], x[1], x[2]);
    x[..3].copy_from_slice(v.as_slice());
}

/// Forms and factors every flexible body's `M(eta)` at y (and keeps its A); false if
/// one is not positive definite.
pub fn update_flexible_mass(model: &Model, y: &[f64], ws: &mut Workspace) -> bool {
    let l = ws.layout;
    let mut ok = true;
    for (fi, fb) in model.flexible.iter().enumerate() {
        let (eta, _) = l.modal(y, fb);
        let fw = &mut ws.flex[fi];
        fw.rotation = rotation(&quat(y, l.p(fb.body)).normalize());
        fw.prepare(fb, eta, None);
        ok &= fw.factor(fb);
    }
    ok
}

/// The flexible bodies' quadratic-velocity, elastic and damping forces into `ws.tau`, and
/// their factored mass matrices; returns the modal damping power, `None` if a mass
/// matrix is not positive definite.
fn flexible_terms(model: &Model, y: &[f64], ws: &mut Workspace) -> Option<f64> {
    let l = ws.layout;
    let mut power = 0.0;
    for (fi, fb) in model.flexible.iter().enumerate() {
        // The body's frame entries come before every modal one (`6 b + 6 <= 6 nb`).
        let c0 = 6 * l.bodies + fb.eta0;
        let (frame_part, modal_part) = ws.tau.split_at_mut(c0);
        let frame = &mut frame_part[6 * fb.body..6 * fb.body + 6];
        let fw = &mut ws.flex[fi];
        power +=
            add_flexible_body_forces(model, fb, l, y, fw, frame, &mut modal_part[..fb.modes()]);
        if !fw.factor(fb) {
            return None;
        }
    }
    Some(power)
}

/// One flexible body's forces that depend on its own coordinates and velocities only,
/// added to `frame` (force in W axes, torque in B) and `q_eta`: the quadratic-velocity
/// forces (`inertia`), the modal stiffness and damping, geometric stiffening's velocity
/// and gravity load states. Prepares `fw` (A, the mode-mode contractions) for the factor
/// of `M(eta)`; returns the modal damping power.
pub(crate) fn add_flexible_body_forces(
    model: &Model,
    fb: &crate::flexible::FlexibleBody,
    l: Layout,
    y: &[f64],
    fw: &mut inertia::FlexWork,
    frame: &mut [f64],
    q_eta: &mut [f64],
) -> f64 {
    let (eta, eta_dot) = l.modal(y, fb);
    fw.prepare(fb, eta, Some(eta_dot));
    add_prepared_body_forces(model, fb, l, y, fw, frame, q_eta)
}

/// [`add_flexible_body_forces`] with `fw` already prepared at y (its contractions, `S`,
/// `J`).
pub(crate) fn add_prepared_body_forces(
    model: &Model,
    fb: &crate::flexible::FlexibleBody,
    l: Layout,
    y: &[f64],
    fw: &mut inertia::FlexWork,
    frame: &mut [f64],
    q_eta: &mut [f64],
) -> f64 {
    let b = fb.body;
    let (eta, eta_dot) = l.modal(y, fb);
    let a = rotation(&quat(y, l.p(b)).normalize());
    let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
    let (mut q_r, mut q_w) = (Vector3::zeros(), Vector3::zeros());
    fw.rotation = a;
    inertia::add_quadratic_velocity_forces(
        fb,
        eta,
        eta_dot,
        &w,
        &fw.s,
        &fw.j,
        Some(&fw.terms),
        &mut q_r,
        &mut q_w,
        q_eta,
    );
    let mut power = 0.0;
    for a in 0..fb.modes() {
        let fd = fb.damping[a] * eta_dot[a];
        q_eta[a] -= fb.stiffness[a] * eta[a] + fd;
        power += fd * eta_dot[a];
    }
    if let Some(gs) = &fb.geometric {
        // The velocity and gravity states; the acceleration ones after the solve.
        let g_b = model
            .gravity
            .map_or(Vector3::zeros(), |g| a.transpose() * g);
        let c = geometric::amplitudes(&Vector3::zeros(), &g_b, &Vector3::zeros(), &w);
        gs.add_forces(&c, 0..geometric::STATES, eta, q_eta);
    }
    let q_r = a * q_r;
    for k in 0..3 {
        frame[k] += q_r[k];
        frame[3 + k] += q_w[k];
    }
    power
}
