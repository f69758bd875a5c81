//! Force elements. Each adds its generalised force to `ws.q` (per body: force in W on the
//! centre of mass, torque in B) and returns the power its dampers dissipate.

use crate::dae::Workspace;
use crate::joint::{joint_angle, BodyView};
use crate::model::{BodyRef, ForceElement, LatchKind, Marker, Model};
use nalgebra::Vector3;

/// Adds a world force `f_w` applied at body point `s_b` of `body`.
fn add_point_force(
    ws: &mut Workspace,
    body: BodyRef,
    view: &BodyView,
    s_b: &Vector3<f64>,
    f_w: &Vector3<f64>,
) {
    if let BodyRef::Body(i) = body {
        let torque_b = s_b.cross(&(view.a.transpose() * f_w));
        for k in 0..3 {
            ws.q[6 * i + k] += f_w[k];
            ws.q[6 * i + 3 + k] += torque_b[k];
        }
    }
}

/// Adds a world torque to a body.
fn add_torque(ws: &mut Workspace, body: BodyRef, view: &BodyView, t_w: &Vector3<f64>) {
    if let BodyRef::Body(i) = body {
        let t_b = view.a.transpose() * t_w;
        for k in 0..3 {
            ws.q[6 * i + 3 + k] += t_b[k];
        }
    }
}

/// Length, rate and unit vector of the line from marker point 1 to point 2.
fn line(
    ws: &Workspace,
    y: &[f64],
    m1: &Marker,
    m2: &Marker,
) -> (f64, f64, Vector3<f64>, BodyView, BodyView) {
    let (b1, b2) = (ws.layout.view(y, m1.body), ws.layout.view(y, m2.body));
    let d = b2.point(&m2.s_b) - b1.point(&m1.s_b);
    let len = d.norm();
    let u = if len > 0.0 { d / len } else { Vector3::zeros() };
    let rate = u.dot(&(b2.point_velocity(&m2.s_b) - b1.point_velocity(&m1.s_b)));
    (len, rate, u, b1, b2)
}

pub fn apply(model: &Model, fe: &ForceElement, y: &[f64], ws: &mut Workspace) -> f64 {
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
            let (len, rate, u, b1, b2) = line(ws, y, m1, m2);
            let tension = stiffness * (len - free_length) + damping * rate - actuator;
            add_point_force(ws, m1.body, &b1, &m1.s_b, &(tension * u));
            add_point_force(ws, m2.body, &b2, &m2.s_b, &(-tension * u));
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
            let b = ws.layout.view(y, m.body);
            let d = b.point(&m.s_b) - anchor_w;
            let len = d.norm();
            if len <= *length || len == 0.0 {
                return 0.0; // slack
            }
            let u = d / len;
            let rate = u.dot(&b.point_velocity(&m.s_b));
            let tension = (ea / length * (len - length) + damping * rate).max(0.0);
            add_point_force(ws, m.body, &b, &m.s_b, &(-tension * u));
            if tension > 0.0 {
                damping * rate * rate
            } else {
                0.0
            }
        }
        ForceElement::Rsda {
            joint,
            stiffness,
            damping,
            angle0,
            table,
            ..
        } => {
            let j = &model.joints[*joint];
            let (theta, rate, _) = joint_angle(j, y, ws, ws.angle_ref[*joint]);
            let mut torque = -stiffness * (theta - angle0) - damping * rate;
            if let Some(tab) = table {
                torque += tab.eval(theta);
            }
            axis_torque(ws, y, j, torque);
            damping * rate * rate
        }
    }
}

/// Equal and opposite torques about the joint axis (marker 1's z): +torque on body2.
fn axis_torque(ws: &mut Workspace, y: &[f64], j: &crate::model::Joint, torque: f64) {
    let (b1, b2) = (ws.layout.view(y, j.m1.body), ws.layout.view(y, j.m2.body));
    let z = b1.vector(&j.m1.frame_b.column(2).into_owned());
    add_torque(ws, j.m2.body, &b2, &(torque * z));
    add_torque(ws, j.m1.body, &b1, &(-torque * z));
}

/// Torques of spring latches that have locked; returns their damping power.
pub fn latch_springs(model: &Model, y: &[f64], ws: &mut Workspace) -> f64 {
    let mut power = 0.0;
    for (k, latch) in model.latches.iter().enumerate() {
        if let LatchKind::Spring { stiffness, damping } = latch.kind {
            if ws.lock_on[k] {
                let j = &model.joints[latch.joint];
                let (theta, rate, _) = joint_angle(j, y, ws, ws.angle_ref[latch.joint]);
                let torque = -stiffness * (theta - latch.angle) - damping * rate;
                axis_torque(ws, y, j, torque);
                power += damping * rate * rate;
            }
        }
    }
    power
}

/// Potential energy of the springs, gravity and torque tables at state y.
pub fn potential(model: &Model, y: &[f64], ws: &Workspace) -> f64 {
    let mut v = 0.0;
    if let Some(g) = model.gravity {
        for (b, body) in model.bodies.iter().enumerate() {
            let r = ws.layout.r(b);
            v -= body.mass * (g[0] * y[r] + g[1] * y[r + 1] + g[2] * y[r + 2]);
        }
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
                let (len, ..) = line(ws, y, m1, m2);
                v += 0.5 * stiffness * (len - free_length).powi(2) - actuator * len;
            }
            ForceElement::Cable {
                anchor_w,
                m,
                ea,
                length,
                ..
            } => {
                let b = ws.layout.view(y, m.body);
                let len = (b.point(&m.s_b) - anchor_w).norm();
                if len > *length {
                    v += 0.5 * ea / length * (len - length).powi(2);
                }
            }
            ForceElement::Rsda {
                joint,
                stiffness,
                angle0,
                table,
                ..
            } => {
                let (theta, ..) = joint_angle(&model.joints[*joint], y, ws, ws.angle_ref[*joint]);
                v += 0.5 * stiffness * (theta - angle0).powi(2);
                if let Some(tab) = table {
                    v -= tab.integral(theta);
                }
            }
        }
    }
    for (k, latch) in model.latches.iter().enumerate() {
        if let LatchKind::Spring { stiffness, .. } = latch.kind {
            if ws.lock_on[k] {
                let (theta, ..) =
                    joint_angle(&model.joints[latch.joint], y, ws, ws.angle_ref[latch.joint]);
                v += 0.5 * stiffness * (theta - latch.angle).powi(2);
            }
        }
    }
    v
}

/// Kinetic energy `sum 1/2 m v^2 + 1/2 w_B^T J_B w_B`.
pub fn kinetic(model: &Model, y: &[f64], ws: &Workspace) -> f64 {
    let l = ws.layout;
    let mut e = 0.0;
    for (b, body) in model.bodies.iter().enumerate() {
        let v = Vector3::new(y[l.v(b)], y[l.v(b) + 1], y[l.v(b) + 2]);
        let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
        e += 0.5 * body.mass * v.norm_squared() + 0.5 * w.dot(&(body.inertia_b * w));
    }
    e
}
