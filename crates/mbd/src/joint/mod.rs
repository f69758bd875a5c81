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

pub mod marker;
pub mod primitives;

pub use marker::{
    for_each_dof, interface_wrench, marker_state, record_interface_load, MarkerFrame,
};
pub use primitives::{MarkerGrad, MarkerState, Row};

use crate::data::Workspace;
use crate::model::{Joint, JointKind, LatchKind, Model};
use crate::state::State;

/// The constraint rows of one joint, unscattered, from the two markers' states.
pub fn joint_rows(
    j: &Joint,
    m1: &MarkerState,
    m2: &MarkerState,
    t: f64,
    out: &mut [Row; 7],
) -> usize {
    use primitives::{dot1, dot2, spherical};
    const X: usize = 0;
    const Y: usize = 1;
    const Z: usize = 2;
    let mut n = 0;
    let mut push = |r: Row| {
        out[n] = r;
        n += 1;
    };
    match j.kind {
        JointKind::Spherical => spherical(m1, m2).into_iter().for_each(&mut push),
        JointKind::Revolute => {
            spherical(m1, m2).into_iter().for_each(&mut push);
            push(dot1(m1, X, m2, Z));
            push(dot1(m1, Y, m2, Z));
        }
        JointKind::Cylindrical | JointKind::Translational => {
            push(dot1(m1, X, m2, Z));
            push(dot1(m1, Y, m2, Z));
            push(dot2(m1, X, m2));
            push(dot2(m1, Y, m2));
            if j.kind == JointKind::Translational {
                push(dot1(m1, X, m2, Y));
            }
        }
        JointKind::Universal => {
            spherical(m1, m2).into_iter().for_each(&mut push);
            push(dot1(m1, Z, m2, Z));
        }
        JointKind::Fixed => {
            spherical(m1, m2).into_iter().for_each(&mut push);
            push(dot1(m1, X, m2, Z));
            push(dot1(m1, Y, m2, Z));
            push(dot1(m1, X, m2, Y));
        }
    }
    if let Some(d) = j.driver {
        let (value, rate, acc) = d.value(t);
        let mut r = match j.kind {
            // s = z1 . d - s(t).
            JointKind::Translational => {
                let mut r = dot2(m1, Z, m2);
                r.phi -= value;
                r
            }
            _ => {
                let (theta, mut r) = primitives::angle(m1, m2);
                r.phi = wrap(theta - value);
                r
            }
        };
        r.phi_t = -rate;
        r.gamma += acc;
        push(r);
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
    let (s1, f1) = marker_state(model, &l, y, &j.m1);
    let (s2, f2) = marker_state(model, &l, y, &j.m2);
    let mut buf = [Row::default(); 7];
    let n = joint_rows(j, &s1, &s2, t, &mut buf);
    for (k, r) in buf[..n].iter().enumerate() {
        scatter(model, ws, j, j.row0 + k, r, (&f1, &f2));
    }
}

fn scatter(
    model: &Model,
    ws: &mut Workspace,
    j: &Joint,
    row: usize,
    r: &Row,
    f: (&MarkerFrame, &MarkerFrame),
) {
    ws.phi[row] = r.phi;
    ws.phi_t[row] = r.phi_t;
    ws.gamma[row] = r.gamma;
    let phi_q = &mut ws.phi_q;
    for_each_dof(model, &j.m1, f.0, &r.g1, 1.0, |c, v| phi_q[(row, c)] += v);
    for_each_dof(model, &j.m2, f.1, &r.g2, 1.0, |c, v| phi_q[(row, c)] += v);
}

/// The angle of an angle joint (revolute, cylindrical): the branch of
/// `atan2(y1 . x2, x1 . x2)` nearest `reference`, its rate, its row and the markers.
pub fn joint_angle_full(
    model: &Model,
    j: &Joint,
    y: &[f64],
    ws: &Workspace,
    reference: f64,
) -> (f64, f64, Row, [MarkerFrame; 2]) {
    let l = ws.layout;
    let (s1, f1) = marker_state(model, &l, y, &j.m1);
    let (s2, f2) = marker_state(model, &l, y, &j.m2);
    let (theta, row) = primitives::angle(&s1, &s2);
    let unwrapped = reference + wrap(theta - reference);
    (unwrapped, row.rate(&s1, &s2), row, [f1, f2])
}

/// The unwrapped angle of an angle joint nearest `reference` and its rate.
pub fn joint_angle(
    model: &Model,
    j: &Joint,
    y: &[f64],
    ws: &Workspace,
    reference: f64,
) -> (f64, f64) {
    let (a, r, ..) = joint_angle_full(model, j, y, ws, reference);
    (a, r)
}

/// Rows of kinematic latches that have locked: `theta - theta_lock = 0`.
pub fn lock_rows(model: &Model, st: &State, y: &[f64], ws: &mut Workspace) {
    let mut row = model.rows;
    for (k, latch) in model.latches.iter().enumerate() {
        if latch.kind != LatchKind::Kinematic {
            continue;
        }
        if st.lock_on[k] {
            let j = &model.joints[latch.joint];
            let (theta, _, mut r, f) = joint_angle_full(model, j, y, ws, st.angle_ref[latch.joint]);
            r.phi = theta - latch.angle;
            scatter(model, ws, j, row, &r, (&f[0], &f[1]));
        }
        row += 1;
    }
}
