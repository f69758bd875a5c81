//! The named inputs and outputs of the linearised system: `B`, `C`, `D` of
//!
//! ```text
//! x' = A x + B u,   y = C x + D u,     x = [z; z_dot]
//! ```
//!
//! - **Inputs** (unit generalised forces `g_i`, their directions at the state): per angle
//!   joint (revolute, cylindrical) `JOINT.torque`, a torque about its axis on body 2
//!   (and its reaction on body 1), `g = dtheta/dq` as an RSDA applies it; per sliding
//!   joint (translational, cylindrical) `JOINT.force` along its axis, `g = ds/dq`; per
//!   body `BODY.fx, fy, fz` (a world force at its reported point) and `BODY.mx, my, mz`
//!   (a world torque). Column i of B is `[0; N^T da/du_i]`, the accelerations differenced
//!   with `+-eps g_i` added to the applied forces.
//! - **Outputs** `h(y)`: per body `BODY.x, y, z` and `vx, vy, vz` (its reported point,
//!   as results.csv), `rx, ry, rz` (the small rotation from the state's orientation,
//!   world axes) and `wx, wy, wz` (world); per flexible-body interface `BODY.IFACE.ux ..
//!   rz` (body axes, as results.csv); per angle joint `JOINT.angle`, `JOINT.rate`; per
//!   sliding joint `JOINT.displacement`, `JOINT.speed`. Row j of C is `dh_j/dx` along
//!   the tangent columns T (central differences); the outputs are positions and
//!   velocities, so D = 0.

use super::{accelerations, displaced, Tangent, STEP};
use crate::dae::Workspace;
use crate::joint::{self, MarkerState};
use crate::model::{JointKind, Model};
use crate::state::State;
use crate::Result;
use faer::Mat;
use nalgebra::{Matrix3, Vector3};

/// The named input directions: unit generalised forces at the state `y`.
pub(super) fn inputs(model: &Model, y: &[f64], ws: &Workspace) -> Vec<(String, Vec<f64>)> {
    let n = model.dofs();
    let l = ws.layout;
    let mut out = Vec::new();
    for j in &model.joints {
        let (s1, f1) = joint::marker::marker_state(model, &l, y, &j.m1);
        let (s2, f2) = joint::marker::marker_state(model, &l, y, &j.m2);
        let mut push = |name: String, row: joint::Row| {
            let mut g = vec![0.0; n];
            joint::marker::for_each_dof(model, &j.m1, &f1, &row.g1, 1.0, |c, v| g[c] += v);
            joint::marker::for_each_dof(model, &j.m2, &f2, &row.g2, 1.0, |c, v| g[c] += v);
            out.push((name, g));
        };
        if j.kind.has_angle() {
            push(format!("{}.torque", j.name), angle_row(&s1, &s2));
        }
        if matches!(j.kind, JointKind::Translational | JointKind::Cylindrical) {
            push(format!("{}.force", j.name), slide_row(&s1, &s2));
        }
    }
    for (b, body) in model.bodies.iter().enumerate() {
        let view = l.view(y, crate::model::BodyRef::Body(b));
        let arm = view.a * body.output_point_b;
        for k in 0..3 {
            // A world force e_k at the reported point: on r, and its moment in body axes.
            let mut g = vec![0.0; n];
            g[6 * b + k] = 1.0;
            let m_b = view.a.transpose() * arm.cross(&Vector3::ith(k, 1.0));
            for i in 0..3 {
                g[6 * b + 3 + i] = m_b[i];
            }
            out.push((format!("{}.f{}", body.name, axis_name(k)), g));
        }
        for k in 0..3 {
            let mut g = vec![0.0; n];
            let m_b = view.a.transpose() * Vector3::ith(k, 1.0);
            for i in 0..3 {
                g[6 * b + 3 + i] = m_b[i];
            }
            out.push((format!("{}.m{}", body.name, axis_name(k)), g));
        }
    }
    out
}

fn axis_name(k: usize) -> char {
    ['x', 'y', 'z'][k]
}

/// The angle row of an angle joint (`joint::primitives::angle`).
fn angle_row(s1: &MarkerState, s2: &MarkerState) -> joint::Row {
    joint::primitives::angle(s1, s2).1
}

/// The displacement along the axis of a sliding joint, `(p2 - p1) . z1`.
fn slide_row(s1: &MarkerState, s2: &MarkerState) -> joint::Row {
    joint::primitives::dot2(s1, 2, s2)
}

/// B (2k x inputs): `[0; N^T da/du_i]`.
pub(super) fn input_matrix(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    tan: &Tangent,
    inputs: &[(String, Vec<f64>)],
    ws: &mut Workspace,
) -> Result<Mat<f64>> {
    let (null, k, n) = (&tan.null, tan.null.ncols(), model.dofs());
    let mut b = Mat::zeros(2 * k, inputs.len());
    for (c, (_, g)) in inputs.iter().enumerate() {
        ws.applied = g.iter().map(|x| STEP * x).collect();
        let ap = accelerations(model, st, t, y, ws);
        ws.applied.iter_mut().for_each(|x| *x = -*x);
        let am = accelerations(model, st, t, y, ws);
        ws.applied.clear();
        let (ap, am) = (ap?, am?);
        for i in 0..k {
            b[(k + i, c)] = (0..n)
                .map(|d| null[(d, i)] * (ap[d] - am[d]) / (2.0 * STEP))
                .sum::<f64>();
        }
    }
    Ok(b)
}

/// The outputs' names.
pub(super) fn output_names(model: &Model) -> Vec<String> {
    let mut out = Vec::new();
    for b in &model.bodies {
        for s in [
            "x", "y", "z", "rx", "ry", "rz", "vx", "vy", "vz", "wx", "wy", "wz",
        ] {
            out.push(format!("{}.{s}", b.name));
        }
    }
    for fb in &model.flexible {
        for i in &fb.interfaces {
            for s in ["ux", "uy", "uz", "rx", "ry", "rz"] {
                out.push(format!("{}.{}.{s}", fb.name, i.name));
            }
        }
    }
    for j in &model.joints {
        if j.kind.has_angle() {
            out.push(format!("{}.angle", j.name));
            out.push(format!("{}.rate", j.name));
        }
        if matches!(j.kind, JointKind::Translational | JointKind::Cylindrical) {
            out.push(format!("{}.displacement", j.name));
            out.push(format!("{}.speed", j.name));
        }
    }
    out
}

/// `h(y)` in the order of [`output_names`]; rotations relative to `r0` (per body, the
/// state's `R_WB`).
fn outputs(model: &Model, st: &State, y: &[f64], r0: &[Matrix3<f64>], ws: &Workspace) -> Vec<f64> {
    let l = ws.layout;
    let mut out = Vec::new();
    for (b, body) in model.bodies.iter().enumerate() {
        let v = l.view(y, crate::model::BodyRef::Body(b));
        let p = v.r + v.a * body.output_point_b;
        // The small rotation from the skew part of R R0^T (sin|th| th/|th|): exact to
        // O(th^3), where the angle from the trace (an acos near 1) keeps only 1e-8.
        let d = v.a * r0[b].transpose();
        let rot = 0.5
            * Vector3::new(
                d[(2, 1)] - d[(1, 2)],
                d[(0, 2)] - d[(2, 0)],
                d[(1, 0)] - d[(0, 1)],
            );
        let w = v.a * v.w_b;
        let vp = v.v + v.a * v.w_b.cross(&body.output_point_b);
        for x in [p, rot, vp, w] {
            out.extend(x.iter());
        }
    }
    for fb in &model.flexible {
        let (eta, _) = l.modal(y, fb);
        for i in &fb.interfaces {
            let (mut u, mut r) = (Vector3::zeros(), Vector3::zeros());
            for (a, e) in eta.iter().enumerate() {
                u += i.phi_t[a] * *e;
                r += i.phi_r[a] * *e;
            }
            out.extend(u.iter().chain(r.iter()));
        }
    }
    for (k, j) in model.joints.iter().enumerate() {
        if j.kind.has_angle() {
            let (a, rate) = joint::joint_angle(model, j, y, ws, st.angle_ref[k]);
            out.extend([a, rate]);
        }
        if matches!(j.kind, JointKind::Translational | JointKind::Cylindrical) {
            let (s1, _) = joint::marker::marker_state(model, &l, y, &j.m1);
            let (s2, _) = joint::marker::marker_state(model, &l, y, &j.m2);
            let row = slide_row(&s1, &s2);
            out.extend([row.phi, row.rate(&s1, &s2)]);
        }
    }
    out
}

/// C (outputs x 2k): the outputs differenced along the tangent columns.
pub(super) fn output_matrix(
    model: &Model,
    st: &State,
    y: &[f64],
    tan: &Tangent,
    ws: &Workspace,
) -> Mat<f64> {
    let l = ws.layout;
    let (k, n) = (tan.null.ncols(), model.dofs());
    let r0: Vec<Matrix3<f64>> = (0..model.bodies.len())
        .map(|b| l.view(y, crate::model::BodyRef::Body(b)).a)
        .collect();
    let names = output_names(model).len();
    let mut c = Mat::zeros(names, 2 * k);
    let col = |m: &Mat<f64>, j: usize| -> Vec<f64> { (0..n).map(|d| m[(d, j)]).collect() };
    let zero = vec![0.0; n];
    for j in 0..2 * k {
        let (dq, dv) = if j < k {
            (col(&tan.null, j), col(&tan.c, j))
        } else {
            (zero.clone(), col(&tan.null, j - k))
        };
        let hp = outputs(model, st, &displaced(model, y, &dq, &dv, STEP, l), &r0, ws);
        let hm = outputs(model, st, &displaced(model, y, &dq, &dv, -STEP, l), &r0, ws);
        for (i, (p, m)) in hp.iter().zip(&hm).enumerate() {
            c[(i, j)] = (p - m) / (2.0 * STEP);
        }
    }
    c
}
