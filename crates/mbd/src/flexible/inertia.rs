//! The floating-frame equations of one flexible body from its invariants.
//!
//! A point of the body at `s` (B axes, undeformed) moves to `r + A u`, `u = s + Phi eta`.
//! With the generalised velocities `v = (r_dot in W, w_B, eta_dot)` and `v_B = A^T r_dot`,
//! the kinetic energy is `T = 1/2 vbar^T M(eta) vbar`, `vbar = (v_B, w_B, eta_dot)`, with
//!
//! ```text
//!        [ m I     -S~(eta)    L_t          ]     S(eta) = S0 + L_t eta
//! M  =   [ S~      J(eta)      M_we(eta)    ]     J(eta) = J0 + sum_a eta_a (2 tr P_a I - P_a - P_a^T)
//!        [ L_t^T   M_we^T      I            ]            + sum_ab eta_a eta_b (tr S_ab I - S_ab)
//!                                                  M_we[:, a] = L_r[a] + sum_b eta_b (integral rho Phi_b x Phi_a)
//! ```
//!
//! (Shabana 2005, 5.4-5.5; Wallrapp 1994). The quadratic-velocity forces follow from the
//! acceleration of a material point, `A (w~ w~ u + 2 w~ Phi eta_dot)` beyond the terms in
//! the accelerations, by virtual work over the mass (the invariants' integrals):
//!
//! ```text
//! Q_r (B axes) = -(w x (w x S) + 2 w x (L_t eta_dot))
//! Q_w          = -(w x (J w) + 2 (tr(G) w - G w) + w x (L_rot eta_dot))
//!                  G = integral rho (Phi eta_dot) u^T
//! Q_eta_a      = -(w^T H_a w - |w|^2 tr(H_a) + 2 w . sum_b eta_dot_b integral rho Phi_b x Phi_a)
//!                  H_a = integral rho Phi_a u^T
//! ```
//!
//! The shell's nodal rotary inertia is kept in `J0`, `L_r` and the modal mass (`I`); it
//! is treated as fixed in B (its share `L_rot` of `L_r` gives the gyroscopic term
//! `w x (L_rot eta_dot)`), which keeps `M` and the forces derived from one kinetic
//! energy, so the body conserves energy and momentum. Leaving out second-order coupling
//! drops exactly the terms quadratic in the deformation (`S_ab`), again consistently.

use super::FlexibleBody;
use crate::kinematics::skew;
use nalgebra::{Matrix3, Vector3};

/// Preallocated buffers of one flexible body: its factored mass matrix and a right-hand
/// side, `6 + n` square.
pub struct FlexWork {
    /// The Cholesky factor of `M(eta)` at the last [`FlexWork::factor`] (column-major).
    pub factor: Vec<f64>,
    pub rhs: Vec<f64>,
    pub n: usize,
    pub ok: bool,
    /// The body's A at the last factorisation.
    pub rotation: Matrix3<f64>,
    /// `S(eta)` and `J(eta)` at the last factorisation (shared with the forces).
    pub s: Vector3<f64>,
    pub j: Matrix3<f64>,
}

impl FlexWork {
    pub fn new(fb: &FlexibleBody) -> Self {
        let n = 6 + fb.modes();
        Self {
            factor: vec![0.0; n * n],
            rhs: vec![0.0; n],
            n,
            ok: false,
            rotation: Matrix3::identity(),
            s: Vector3::zeros(),
            j: Matrix3::zeros(),
        }
    }

    /// Forms and factors `M(eta)` (with `self.s`, `self.j` already at eta).
    pub fn factor(&mut self, fb: &FlexibleBody, eta: &[f64]) -> bool {
        mass_matrix(fb, eta, &self.s, &self.j, &mut self.factor);
        self.ok = crate::dense::cholesky_in_place(&mut self.factor, self.n);
        if self.ok {
            crate::dense::prepare_solve(&mut self.factor, self.n);
        }
        self.ok
    }

    /// `x <- M^-1 x` in the body's `(v_B, w_B, eta)` coordinates (in `self.rhs`).
    pub fn solve_rhs(&mut self) {
        crate::dense::solve_in_place(&self.factor, self.n, &mut self.rhs);
    }
}

/// `S(eta) = S0 + L_t eta`.
pub fn first_moment(fb: &FlexibleBody, eta: &[f64]) -> Vector3<f64> {
    let mut s = fb.s0;
    for (a, e) in eta.iter().enumerate() {
        s += fb.lt[a] * *e;
    }
    s
}

/// `L_t x`.
fn lt_times(fb: &FlexibleBody, x: &[f64]) -> Vector3<f64> {
    let mut s = Vector3::zeros();
    for (a, e) in x.iter().enumerate() {
        s += fb.lt[a] * *e;
    }
    s
}

/// `J(eta)` about the B origin.
pub fn inertia(fb: &FlexibleBody, eta: &[f64]) -> Matrix3<f64> {
    let mut j = fb.j0;
    for (a, e) in eta.iter().enumerate() {
        let pa = &fb.p[a];
        j += *e * (Matrix3::from_diagonal_element(2.0 * fb.p_trace[a]) - pa - pa.transpose());
    }
    if let Some(so) = &fb.second_order {
        let n = eta.len();
        for a in 0..n {
            for b in 0..n {
                let c = eta[a] * eta[b];
                if c != 0.0 {
                    let k = a * n + b;
                    j += c * (Matrix3::from_diagonal_element(so.trace[k]) - so.s[k]);
                }
            }
        }
    }
    j
}

/// Column a of `M_we(eta)`.
fn coupling_column(fb: &FlexibleBody, eta: &[f64], a: usize) -> Vector3<f64> {
    let mut c = fb.lr[a];
    if let Some(so) = &fb.second_order {
        let n = eta.len();
        for b in 0..n {
            c += so.cross[b * n + a] * eta[b];
        }
    }
    c
}

/// `M(eta)` in `(v_B, w_B, eta_dot)` coordinates into the column-major `out`
/// ((6 + n) square), given `s = S(eta)` and `j = J(eta)`.
pub fn mass_matrix(
    fb: &FlexibleBody,
    eta: &[f64],
    s: &Vector3<f64>,
    j: &Matrix3<f64>,
    out: &mut [f64],
) {
    let n = fb.modes();
    let dim = 6 + n;
    out.iter_mut().for_each(|v| *v = 0.0);
    let mut put = |r: usize, c: usize, v: f64| out[c * dim + r] = v;
    let st = skew(s);
    for k in 0..3 {
        put(k, k, fb.mass);
        for l in 0..3 {
            put(k, 3 + l, -st[(k, l)]);
            put(3 + l, k, -st[(k, l)]);
            put(3 + k, 3 + l, j[(k, l)]);
        }
    }
    for a in 0..n {
        let c = coupling_column(fb, eta, a);
        for k in 0..3 {
            put(k, 6 + a, fb.lt[a][k]);
            put(6 + a, k, fb.lt[a][k]);
            put(3 + k, 6 + a, c[k]);
            put(6 + a, 3 + k, c[k]);
        }
        put(6 + a, 6 + a, 1.0);
    }
}

/// The quadratic-velocity forces (module docs), added to `q_r_b` (B axes), `q_w` and
/// `q_eta`, given `s = S(eta)` and `j = J(eta)`.
#[allow(clippy::too_many_arguments)]
pub fn add_quadratic_velocity_forces(
    fb: &FlexibleBody,
    eta: &[f64],
    eta_dot: &[f64],
    w: &Vector3<f64>,
    s: &Vector3<f64>,
    j: &Matrix3<f64>,
    q_r_b: &mut Vector3<f64>,
    q_w: &mut Vector3<f64>,
    q_eta: &mut [f64],
) {
    let n = eta.len();
    let sd = lt_times(fb, eta_dot);
    *q_r_b -= w.cross(&w.cross(s)) + 2.0 * w.cross(&sd);
    // G = sum_a eta_dot_a P_a^T (+ sum_ab eta_dot_a eta_b S_ab); rotary gyroscopic term.
    let mut g = Matrix3::zeros();
    let mut l_rot = Vector3::zeros();
    for a in 0..n {
        g += eta_dot[a] * fb.p[a].transpose();
        l_rot += fb.lr_rotary[a] * eta_dot[a];
    }
    if let Some(so) = &fb.second_order {
        for a in 0..n {
            for b in 0..n {
                let c = eta_dot[a] * eta[b];
                if c != 0.0 {
                    g += c * so.s[a * n + b];
                }
            }
        }
    }
    *q_w -= w.cross(&(j * w)) + 2.0 * (g.trace() * w - g * w) + w.cross(&l_rot);
    let ww = w.norm_squared();
    for a in 0..n {
        // H_a = P_a^T (+ sum_b eta_b S_ab).
        let pa = &fb.p[a];
        let mut whw = w.dot(&(pa.transpose() * w));
        let mut tr = fb.p_trace[a];
        let mut cor = 0.0;
        if let Some(so) = &fb.second_order {
            for b in 0..n {
                let k = a * n + b;
                if eta[b] != 0.0 {
                    whw += eta[b] * w.dot(&(so.s[k] * w));
                    tr += eta[b] * so.trace[k];
                }
                cor += eta_dot[b] * w.dot(&so.cross[b * n + a]);
            }
        }
        q_eta[a] -= whw - ww * tr + 2.0 * cor;
    }
}

/// Gravity `g_b` (B axes) on the body: force `m g` (returned in B axes), torque
/// `S(eta) x g_b`, modal forces `L_t^T g_b` (added).
pub fn add_gravity(
    fb: &FlexibleBody,
    eta: &[f64],
    g_b: &Vector3<f64>,
    q_w: &mut Vector3<f64>,
    q_eta: &mut [f64],
) {
    *q_w += first_moment(fb, eta).cross(g_b);
    for (a, q) in q_eta.iter_mut().enumerate() {
        *q += fb.lt[a].dot(g_b);
    }
}

/// Kinetic energy `1/2 vbar^T M(eta) vbar`, without forming M.
pub fn kinetic_energy(
    fb: &FlexibleBody,
    eta: &[f64],
    eta_dot: &[f64],
    v_b: &Vector3<f64>,
    w: &Vector3<f64>,
) -> f64 {
    let s = first_moment(fb, eta);
    let j = inertia(fb, eta);
    let mut e = 0.5 * fb.mass * v_b.norm_squared()
        + v_b.dot(&w.cross(&s))
        + v_b.dot(&lt_times(fb, eta_dot))
        + 0.5 * w.dot(&(j * w));
    for a in 0..eta.len() {
        e += w.dot(&coupling_column(fb, eta, a)) * eta_dot[a] + 0.5 * eta_dot[a] * eta_dot[a];
    }
    e
}

/// Linear momentum and angular momentum about the B origin, both in B axes:
/// the first two block rows of `M vbar`.
pub fn momentum_b(
    fb: &FlexibleBody,
    eta: &[f64],
    eta_dot: &[f64],
    v_b: &Vector3<f64>,
    w: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let s = first_moment(fb, eta);
    let p = fb.mass * v_b + w.cross(&s) + lt_times(fb, eta_dot);
    let mut h = s.cross(v_b) + inertia(fb, eta) * w;
    for a in 0..eta.len() {
        h += coupling_column(fb, eta, a) * eta_dot[a];
    }
    (p, h)
}
