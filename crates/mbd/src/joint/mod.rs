//! Joints as sets of basic constraints between two markers (Nikravesh 1988, 7.3):
//!
//! | joint | equations |
//! |---|---|
//! | spherical | points coincide (3) |
//! | revolute | spherical + z2 _|_ x1, z2 _|_ y1 (5) |
//! | cylindrical | z2 _|_ x1, z2 _|_ y1, d _|_ x1, d _|_ y1 (4) |
//! | translational | cylindrical + y2 _|_ x1 (5) |
//! | universal | spherical + z1 _|_ z2 (4) |
//! | fixed | revolute + y2 _|_ x1 (6) |
//!
//! with x, y, z the joint-frame axes of marker 1 (on body1) and 2 (on body2) and d the
//! vector from point 1 to point 2. A driver adds the angle (revolute) or the axial
//! displacement (translational) as a function of time.

pub mod primitives;

pub use primitives::{BodyView, Row};

use crate::dae::Workspace;
use crate::model::{BodyRef, Joint, JointKind, LatchKind, Marker, Model};
use nalgebra::Vector3;

fn col(m: &Marker, k: usize) -> Vector3<f64> {
    m.frame_b.column(k).into_owned()
}

/// The constraint rows of one joint, unscattered.
pub fn joint_rows(j: &Joint, b1: &BodyView, b2: &BodyView, t: f64, out: &mut [Row; 7]) -> usize {
    let (m1, m2) = (&j.m1, &j.m2);
    let (x1, y1, z1) = (col(m1, 0), col(m1, 1), col(m1, 2));
    let (y2, z2) = (col(m2, 1), col(m2, 2));
    let mut n = 0;
    let mut push = |r: Row, out: &mut [Row; 7]| {
        out[n] = r;
        n += 1;
    };
    use primitives::{dot1, dot2, spherical};
    let sph = |out: &mut [Row; 7], push: &mut dyn FnMut(Row, &mut [Row; 7])| {
        for r in spherical(b1, &m1.s_b, b2, &m2.s_b) {
            push(r, out);
        }
    };
    match j.kind {
        JointKind::Spherical => sph(out, &mut push),
        JointKind::Revolute => {
            sph(out, &mut push);
            push(dot1(b1, &x1, b2, &z2), out);
            push(dot1(b1, &y1, b2, &z2), out);
        }
        JointKind::Cylindrical | JointKind::Translational => {
            push(dot1(b1, &x1, b2, &z2), out);
            push(dot1(b1, &y1, b2, &z2), out);
            push(dot2(b1, &x1, &m1.s_b, b2, &m2.s_b), out);
            push(dot2(b1, &y1, &m1.s_b, b2, &m2.s_b), out);
            if j.kind == JointKind::Translational {
                push(dot1(b1, &x1, b2, &y2), out);
            }
        }
        JointKind::Universal => {
            sph(out, &mut push);
            push(dot1(b1, &z1, b2, &z2), out);
        }
        JointKind::Fixed => {
            sph(out, &mut push);
            push(dot1(b1, &x1, b2, &z2), out);
            push(dot1(b1, &y1, b2, &z2), out);
            push(dot1(b1, &x1, b2, &y2), out);
        }
    }
    if let Some(d) = j.driver {
        let (value, rate, acc) = d.value(t);
        match j.kind {
            JointKind::Translational => {
                // s = z1 . d - s(t); Jacobian of dot2 with a = z1.
                let mut r = dot2(b1, &z1, &m1.s_b, b2, &m2.s_b);
                r.phi -= value;
                r.phi_t = -rate;
                r.gamma += acc;
                push(r, out);
            }
            _ => {
                let x2 = col(m2, 0);
                let (theta, mut r) = primitives::angle(b1, &x1, &y1, &z1, b2, &x2);
                r.phi = wrap(theta - value);
                r.phi_t = -rate;
                r.gamma += acc;
                push(r, out);
            }
        }
    }
    n
}

/// Angle difference wrapped to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = a % two_pi;
    if x > std::f64::consts::PI {
        x -= two_pi;
    } else if x <= -std::f64::consts::PI {
        x += two_pi;
    }
    x
}

/// Scatters a joint's rows into the workspace (Phi, Phi_q, gamma).
pub fn rows(model: &Model, j: &Joint, t: f64, y: &[f64], ws: &mut Workspace) {
    let l = ws.layout;
    let (b1, b2) = (l.view(y, j.m1.body), l.view(y, j.m2.body));
    let mut buf = [Row::default(); 7];
    let n = joint_rows(j, &b1, &b2, t, &mut buf);
    scatter(ws, j.row0, &buf[..n], j.m1.body, j.m2.body);
    let _ = model;
}

fn scatter(ws: &mut Workspace, row0: usize, rows: &[Row], b1: BodyRef, b2: BodyRef) {
    for (k, r) in rows.iter().enumerate() {
        let row = row0 + k;
        ws.phi[row] = r.phi;
        ws.phi_t[row] = r.phi_t;
        ws.gamma[row] = r.gamma;
        if let BodyRef::Body(i) = b1 {
            for c in 0..3 {
                ws.phi_q[(row, 6 * i + c)] += r.dr_i[c];
                ws.phi_q[(row, 6 * i + 3 + c)] += r.dpi_i[c];
            }
        }
        if let BodyRef::Body(i) = b2 {
            for c in 0..3 {
                ws.phi_q[(row, 6 * i + c)] += r.dr_j[c];
                ws.phi_q[(row, 6 * i + 3 + c)] += r.dpi_j[c];
            }
        }
    }
}

/// The unwrapped angle of an angle joint (revolute, cylindrical): the branch of
/// `atan2(y1 . x2, x1 . x2)` nearest `reference`, with its rate.
pub fn joint_angle(j: &Joint, y: &[f64], ws: &Workspace, reference: f64) -> (f64, f64, Row) {
    let l = ws.layout;
    let (b1, b2) = (l.view(y, j.m1.body), l.view(y, j.m2.body));
    let (x1, y1, z1, x2) = (col(&j.m1, 0), col(&j.m1, 1), col(&j.m1, 2), col(&j.m2, 0));
    let (theta, row) = primitives::angle(&b1, &x1, &y1, &z1, &b2, &x2);
    let unwrapped = reference + wrap(theta - reference);
    let rate = row.dpi_i.dot(&b1.w_b.transpose()) + row.dpi_j.dot(&b2.w_b.transpose());
    (unwrapped, rate, row)
}

/// Rows of kinematic latches that have locked: `theta - theta_lock = 0`.
pub fn lock_rows(model: &Model, y: &[f64], ws: &mut Workspace) {
    let mut row = model.rows;
    for (k, latch) in model.latches.iter().enumerate() {
        if latch.kind != LatchKind::Kinematic {
            continue;
        }
        if ws.lock_on[k] {
            let j = &model.joints[latch.joint];
            let (theta, _, mut r) = joint_angle(j, y, ws, ws.angle_ref[latch.joint]);
            r.phi = theta - latch.angle;
            scatter(ws, row, &[r], j.m1.body, j.m2.body);
        }
        row += 1;
    }
}
