//! Force elements. Each adds its generalised force to `ws.tau` (per body: force in W at the
//! body origin, which is the centre of mass of a rigid body and the FE origin of a
//! flexible one, torque in B; modal forces of a flexible body) and returns the power its
//! dampers dissipate. Joint friction ([`friction`]) depends on the constraint reactions
//! and is added by the constraint solve (`dae::derivative`), not here.

pub mod friction;

use crate::data::Workspace;
use crate::flexible::inertia;
use crate::joint::{
    for_each_dof, joint_angle, joint_angle_full, marker_state, record_interface_load, MarkerGrad,
};
use crate::model::{ForceElement, LatchKind, Marker, Model};
use crate::state::State;
use nalgebra::Vector3;

/// Adds the generalised force of a world force `f_w` applied at a marker's point.
fn add_point_force(model: &Model, ws: &mut Workspace, y: &[f64], m: &Marker, f_w: &Vector3<f64>) {
    let (_, frame) = marker_state(model, &ws.layout, y, m);
    let g = MarkerGrad {
        dp: *f_w,
        ..Default::default()
    };
    let tau = &mut ws.tau;
    for_each_dof(model, m, &frame, &g, 1.0, |c, v| tau[c] += v);
    record_interface_load(model, ws, m, &frame, &g, 1.0);
}

/// Length, rate and unit vector of the line from marker point 1 to point 2.
fn line(
    model: &Model,
    ws: &Workspace,
    y: &[f64],
    m1: &Marker,
    m2: &Marker,
) -> (f64, f64, Vector3<f64>) {
    let (s1, _) = marker_state(model, &ws.layout, y, m1);
    let (s2, _) = marker_state(model, &ws.layout, y, m2);
    let d = s2.p - s1.p;
    let len = d.norm();
    let u = if len > 0.0 { d / len } else { Vector3::zeros() };
    (len, u.dot(&(s2.pd - s1.pd)), u)
}

/// Length and rate of a cable from a world anchor to a marker point.
fn cable_line(
    model: &Model,
    ws: &Workspace,
    y: &[f64],
    anchor: &Vector3<f64>,
    m: &Marker,
) -> (f64, f64, Vector3<f64>) {
    let (st, _) = marker_state(model, &ws.layout, y, m);
    let d = st.p - anchor;
    let len = d.norm();
    let u = if len > 0.0 { d / len } else { Vector3::zeros() };
    (len, u.dot(&st.pd), u)
}

pub fn apply(model: &Model, fe: &ForceElement, st: &State, y: &[f64], ws: &mut Workspace) -> f64 {
    match fe {
        ForceElement::Tsda {
            m1,
            m2,
            stiffness,
            damping,
            free_length,
            actuator,
            ..
        } => {
            let (len, rate, u) = line(model, ws, y, m1, m2);
            let tension = stiffness * (len - free_length) + damping * rate - actuator;
            add_point_force(model, ws, y, m1, &(tension * u));
            add_point_force(model, ws, y, m2, &(-tension * u));
            damping * rate * rate
        }
        ForceElement::Cable {
            anchor_w,
            m,
            ea,
            damping,
            length,
            ..
        } => {
            let (len, rate, u) = cable_line(model, ws, y, anchor_w, m);
            if len <= *length || len == 0.0 {
                return 0.0; // slack
            }
            let spring = ea / length * (len - length);
            let tension = (spring + damping * rate).max(0.0);
            add_point_force(model, ws, y, m, &(-tension * u));
            // The damper carries `tension - spring` (all of the spring force while the
            // clip holds the tension at zero in a fast contraction): its power is dissipated.
            (tension - spring) * rate
        }
        // Friction: from the reactions, in `dae::derivative` after the first solve.
        ForceElement::Friction { .. } => 0.0,
        ForceElement::Rsda {
            joint,
            stiffness,
            damping,
            angle0,
            table,
            ..
        } => {
            let j = &model.joints[*joint];
            let reference = st.angle_ref[*joint];
            let (theta, rate, row, f) = joint_angle_full(model, j, y, ws, reference);
            let mut torque = -stiffness * (theta - angle0) - damping * rate;
            if let Some(tab) = table {
                torque += tab.eval(theta);
            }
            axis_torque(model, ws, j, &row, &f, torque);
            damping * rate * rate
        }
    }
}

/// A torque driving the joint angle: generalised force `torque * d theta / d q` (equal
/// and opposite torques about the axis on rigid bodies; on a flexible body it also
/// loads the modes through the interface rotation).
/// `row` and `f` are the angle's row and marker frames from [`joint_angle_full`].
pub(crate) fn axis_torque(
    model: &Model,
    ws: &mut Workspace,
    j: &crate::model::Joint,
    row: &crate::joint::Row,
    f: &[crate::joint::MarkerFrame; 2],
    torque: f64,
) {
    let tau = &mut ws.tau;
    for_each_dof(model, &j.m1, &f[0], &row.g1, torque, |c, v| tau[c] += v);
    for_each_dof(model, &j.m2, &f[1], &row.g2, torque, |c, v| tau[c] += v);
    record_interface_load(model, ws, &j.m1, &f[0], &row.g1, torque);
    record_interface_load(model, ws, &j.m2, &f[1], &row.g2, torque);
}

/// Torques of spring latches that have locked; returns their damping power.
pub fn latch_springs(model: &Model, st: &State, y: &[f64], ws: &mut Workspace) -> f64 {
    let mut power = 0.0;
    for (k, latch) in model.latches.iter().enumerate() {
        if let LatchKind::Spring { stiffness, damping } = latch.kind {
            if st.lock_on[k] {
                let j = &model.joints[latch.joint];
                let reference = st.angle_ref[latch.joint];
                let (theta, rate, row, f) = joint_angle_full(model, j, y, ws, reference);
                let torque = -stiffness * (theta - latch.angle) - damping * rate;
                axis_torque(model, ws, j, &row, &f, torque);
                power += damping * rate * rate;
            }
        }
    }
    power
}

/// Potential energy of the springs, gravity and torque tables at state y.
pub fn potential(model: &Model, st: &State, y: &[f64], ws: &Workspace) -> f64 {
    let mut v = 0.0;
    let l = ws.layout;
    if let Some(g) = model.gravity {
        for (b, body) in model.bodies.iter().enumerate() {
            let r = l.r(b);
            v -= body.mass * (g[0] * y[r] + g[1] * y[r + 1] + g[2] * y[r + 2]);
            if let Some(f) = body.flex {
                let fb = &model.flexible[f];
                let view = l.view(y, crate::model::BodyRef::Body(b));
                v -= g.dot(&(view.a * inertia::first_moment(fb, l.modal(y, fb).0)));
            }
        }
    }
    for fb in &model.flexible {
        let (eta, _) = l.modal(y, fb);
        v += 0.5
            * eta
                .iter()
                .zip(&fb.stiffness)
                .map(|(e, k)| k * e * e)
                .sum::<f64>();
    }
    for fe in &model.forces {
        match fe {
            ForceElement::Tsda {
                m1,
                m2,
                stiffness,
                free_length,
                actuator,
                ..
            } => {
                let (len, ..) = line(model, ws, y, m1, m2);
                v += 0.5 * stiffness * (len - free_length).powi(2) - actuator * len;
            }
            ForceElement::Cable {
                anchor_w,
                m,
                ea,
                length,
                ..
            } => {
                let (len, ..) = cable_line(model, ws, y, anchor_w, m);
                if len > *length {
                    v += 0.5 * ea / length * (len - length).powi(2);
                }
            }
            ForceElement::Friction { .. } => {}
            ForceElement::Rsda {
                joint,
                stiffness,
                angle0,
                table,
                ..
            } => {
                let (theta, _) =
                    joint_angle(model, &model.joints[*joint], y, ws, st.angle_ref[*joint]);
                v += 0.5 * stiffness * (theta - angle0).powi(2);
                if let Some(tab) = table {
                    v -= tab.integral(theta);
                }
            }
        }
    }
    for (k, latch) in model.latches.iter().enumerate() {
        if let LatchKind::Spring { stiffness, .. } = latch.kind {
            if st.lock_on[k] {
                let (theta, _) = joint_angle(
                    model,
                    &model.joints[latch.joint],
                    y,
                    ws,
                    st.angle_ref[latch.joint],
                );
                v += 0.5 * stiffness * (theta - latch.angle).powi(2);
            }
        }
    }
    v
}

/// Kinetic energy: `1/2 m v^2 + 1/2 w_B^T J_B w_B` per rigid body, `1/2 v^T M(eta) v`
/// per flexible body.
pub fn kinetic(model: &Model, y: &[f64], ws: &Workspace) -> f64 {
    let l = ws.layout;
    let mut e = 0.0;
    for (b, body) in model.bodies.iter().enumerate() {
        let v = Vector3::new(y[l.v(b)], y[l.v(b) + 1], y[l.v(b) + 2]);
        let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
        match body.flex {
            None => e += 0.5 * body.mass * v.norm_squared() + 0.5 * w.dot(&(body.inertia_b * w)),
            Some(f) => {
                let fb = &model.flexible[f];
                let (eta, eta_dot) = l.modal(y, fb);
                let a = l.view(y, crate::model::BodyRef::Body(b)).a;
                e += inertia::kinetic_energy(fb, eta, eta_dot, &(a.transpose() * v), &w);
            }
        }
    }
    e
}

/// Total linear momentum and angular momentum about the W origin, both in W.
pub fn momentum(model: &Model, y: &[f64], ws: &Workspace) -> (Vector3<f64>, Vector3<f64>) {
    let l = ws.layout;
    let (mut p, mut h) = (Vector3::zeros(), Vector3::zeros());
    for (b, body) in model.bodies.iter().enumerate() {
        let view = l.view(y, crate::model::BodyRef::Body(b));
        let (pb, hb) = match body.flex {
            None => (body.mass * view.v, view.a * (body.inertia_b * view.w_b)),
            Some(f) => {
                let fb = &model.flexible[f];
                let (eta, eta_dot) = l.modal(y, fb);
                let (pb, hb) = inertia::momentum_b(
                    fb,
                    eta,
                    eta_dot,
                    &(view.a.transpose() * view.v),
                    &view.w_b,
                );
                (view.a * pb, view.a * hb)
            }
        };
        p += pb;
        h += view.r.cross(&pb) + hb;
    }
    (p, h)
}
