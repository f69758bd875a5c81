//! Marker kinematics: where a marker's point and axes are, how fast they move, and how a
//! gradient with respect to them maps onto the generalised coordinates of its body.
//!
//! Rigid body (or a body point off any interface): `p = r + A s`, axes `f = A f_B`.
//! Flexible body at interface I (small nodal rotations, DESIGN.md 5):
//!
//! ```text
//! s = s0 + Phi_t eta,     p   = r + A s,      p_dot = r_dot + A (w x s + Phi_t eta_dot)
//! f = f0 + theta x f0,    theta = Phi_r eta,  f_dot = A (w x f + theta_dot x f0)
//! ```
//!
//! and the velocity-dependent accelerations `A (w x (w x s) + 2 w x s_dot)`,
//! `A (w x (w x f) + 2 w x f_dot_B)`. A gradient `(dp, da_k)` in W maps to
//!
//! ```text
//! r: dp     pi (B axes): s x A^T dp + sum_k f_k x A^T da_k
//! eta_a: (A^T dp) . Phi_t[a] + (sum_k f0_k x A^T da_k) . Phi_r[a]
//! ```

use super::primitives::{MarkerGrad, MarkerState};
use crate::data::{Layout, Workspace};
use crate::model::{BodyRef, Marker, Model};
use nalgebra::{Matrix3, Vector3};

/// What the gradient mapping needs besides the state: the body's A and the marker's
/// current and undeformed body-axes point and axes.
#[derive(Clone, Copy, Debug)]
pub struct MarkerFrame {
    pub a: Matrix3<f64>,
    /// The point now, body axes: `s0_b + Phi_t eta` on a flexible interface.
    pub s_b: Vector3<f64>,
    pub axes_b: [Vector3<f64>; 3],
}

/// State and mapping frame of marker `m` at y.
pub fn marker_state(
    model: &Model,
    l: &Layout,
    y: &[f64],
    m: &Marker,
) -> (MarkerState, MarkerFrame) {
    let view = l.view(y, m.body);
    let w = view.w_b;
    let f0 = [
        m.frame_b.column(0).into_owned(),
        m.frame_b.column(1).into_owned(),
        m.frame_b.column(2).into_owned(),
    ];
    let (mut s, mut sd) = (m.s0_b, Vector3::zeros());
    let (mut f, mut fd) = (f0, [Vector3::zeros(); 3]);
    if let (Some(k), BodyRef::Body(b)) = (m.interface, m.body) {
        let fb = &model.flexible[model.bodies[b]
            .flex
            .expect("interface markers sit on flexible bodies")];
        let ifc = &fb.interfaces[k];
        let (eta, eta_dot) = l.modal(y, fb);
        let (mut th, mut thd) = (Vector3::zeros(), Vector3::zeros());
        for a in 0..eta.len() {
            s += ifc.phi_t[a] * eta[a];
            sd += ifc.phi_t[a] * eta_dot[a];
            th += ifc.phi_r[a] * eta[a];
            thd += ifc.phi_r[a] * eta_dot[a];
        }
        for k in 0..3 {
            f[k] = f0[k] + th.cross(&f0[k]);
            fd[k] = thd.cross(&f0[k]);
        }
    }
    let a = view.a;
    let mut st = MarkerState {
        p: view.r + a * s,
        pd: view.v + a * (w.cross(&s) + sd),
        pq: a * (w.cross(&w.cross(&s)) + 2.0 * w.cross(&sd)),
        ..Default::default()
    };
    for k in 0..3 {
        st.axes[k] = a * f[k];
        st.axes_d[k] = a * (w.cross(&f[k]) + fd[k]);
        st.axes_q[k] = a * (w.cross(&w.cross(&f[k])) + 2.0 * w.cross(&fd[k]));
    }
    (
        st,
        MarkerFrame {
            a,
            s_b: s,
            axes_b: f,
        },
    )
}

/// The load that a gradient `g` at interface marker `m` puts on the interface node, body
/// axes: the force `A^T dp` and the moment `sum_k f0_k x A^T da_k` (what the modal
/// columns of [`for_each_dof`] dot with `Phi_t` and `Phi_r`).
pub fn interface_wrench(m: &Marker, frame: &MarkerFrame, g: &MarkerGrad) -> [f64; 6] {
    let at = frame.a.transpose();
    let x = at * g.dp;
    let mut dth = Vector3::zeros();
    for k in 0..3 {
        dth += m.frame_b.column(k).into_owned().cross(&(at * g.da[k]));
    }
    [x.x, x.y, x.z, dth.x, dth.y, dth.z]
}

/// Adds the load of `scale * g` at marker `m` to its interface's load
/// (`FlexWork::interface_loads`) when its body has load states of that interface
/// (geometric stiffening); nothing otherwise.
pub fn record_interface_load(
    model: &Model,
    ws: &mut Workspace,
    m: &Marker,
    frame: &MarkerFrame,
    g: &MarkerGrad,
    scale: f64,
) {
    let (BodyRef::Body(b), Some(k)) = (m.body, m.interface) else {
        return;
    };
    let Some(fi) = model.bodies[b].flex else {
        return;
    };
    let loads = &mut ws.flex[fi].interface_loads;
    if loads.is_empty() {
        return;
    }
    let w = interface_wrench(m, frame, g);
    for q in 0..6 {
        loads[k][q] += scale * w[q];
    }
}

/// Calls `put(column, value)` for every generalised-velocity column of the marker's body
/// that the gradient `g` (scaled by `scale`) touches. Nothing for ground.
pub fn for_each_dof(
    model: &Model,
    m: &Marker,
    frame: &MarkerFrame,
    g: &MarkerGrad,
    scale: f64,
    mut put: impl FnMut(usize, f64),
) {
    let BodyRef::Body(b) = m.body else { return };
    let at = frame.a.transpose();
    let x = at * g.dp;
    let mut dpi = frame.s_b.cross(&x);
    for k in 0..3 {
        dpi += frame.axes_b[k].cross(&(at * g.da[k]));
    }
    for c in 0..3 {
        put(6 * b + c, scale * g.dp[c]);
        put(6 * b + 3 + c, scale * dpi[c]);
    }
    if let Some(k) = m.interface {
        let f = model.bodies[b]
            .flex
            .expect("interface markers sit on flexible bodies");
        let fb = &model.flexible[f];
        let ifc = &fb.interfaces[k];
        let c0 = 6 * model.bodies.len() + fb.eta0;
        let w = interface_wrench(m, frame, g);
        let (x, dth) = (
            Vector3::new(w[0], w[1], w[2]),
            Vector3::new(w[3], w[4], w[5]),
        );
        for a in 0..fb.modes() {
            put(
                c0 + a,
                scale * (x.dot(&ifc.phi_t[a]) + dth.dot(&ifc.phi_r[a])),
            );
        }
    }
}
