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
//! energy, so the body conserves energy and momentum.
//!
//! Leaving out second-order coupling drops from `M` exactly its terms quadratic in eta,
//! the symmetric parts of `S_ab` in `J(eta)`, and the forces that derive from them, so
//! the model still derives from one kinetic energy (`T` less `1/2 integral rho |w x Phi
//! eta|^2`). The eta-linear coupling `M_we`'s `integral rho Phi_b x Phi_a` (the skew parts
//! of `S_ab`) stays: it is first order in eta in the Schur complement of the frame block
//! (the residual rigid inertia), whose first-order change it cancels with `J`'s. Dropping
//! it too (Adams' "partial coupling") makes that complement wrong at first order, and
//! `M` indefinite at tiny deflections of slender bodies (issue 21's strip, 1e-4 of its
//! length).

use super::{FlexibleBody, ModeCross};
use crate::kinematics::skew;
use nalgebra::{Matrix3, Vector3};

/// The contractions of the mode-mode invariants with the current `eta` and `eta_dot`,
/// computed once per evaluation (6 mat-vecs of n x n, plus 9 with second-order coupling):
/// every mode-mode term of M(eta) and of the quadratic-velocity forces is then `O(n)`.
///
/// `u[k n + a] = sum_b (integral rho Phi_b x Phi_a)_k eta_b` (the eta part of
/// `M_we[:, a]`), `v` the same with `eta_dot`; with second-order coupling
/// `t[(3 k + l) n + a] = sum_b s_ab[(k, l)] eta_b` ([`SecondOrder`](super::SecondOrder)'s symmetric parts).
pub struct ModalContractions {
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub t: Option<Vec<f64>>,
}

impl ModalContractions {
    pub fn new(fb: &FlexibleBody) -> Self {
        let n = fb.modes();
        Self {
            u: vec![0.0; 3 * n],
            v: vec![0.0; 3 * n],
            t: fb.second_order.as_ref().map(|_| vec![0.0; 9 * n]),
        }
    }

    /// Contractions at `eta` (and `eta_dot` if given; `v` is left as it was otherwise).
    pub fn update(&mut self, fb: &FlexibleBody, eta: &[f64], eta_dot: Option<&[f64]>) {
        let mc: &ModeCross = &fb.mode_cross;
        rows_times(&mc.cross_k, eta, &mut self.u);
        if let Some(ed) = eta_dot {
            rows_times(&mc.cross_k, ed, &mut self.v);
        }
        if let (Some(so), Some(t)) = (&fb.second_order, self.t.as_mut()) {
            rows_times(&so.s_kl, eta, t);
        }
    }

    /// The contractions after `eta_c += h` (`rates`: `eta_dot_c += h`) from those
    /// before: one column of each invariant, `O(n)` instead of the `O(n^2)` of
    /// [`ModalContractions::update`] (the Jacobian's differences of a body's own terms).
    pub fn step_coordinate(&mut self, fb: &FlexibleBody, c: usize, h: f64, rates: bool) {
        let n = fb.modes();
        let target = if rates { &mut self.v } else { &mut self.u };
        for (r, x) in target.iter_mut().enumerate() {
            *x += h * fb.mode_cross.cross_k[r * n + c];
        }
        if let (false, Some(so), Some(t)) = (rates, &fb.second_order, self.t.as_mut()) {
            for (r, x) in t.iter_mut().enumerate() {
                *x += h * so.s_kl[r * n + c];
            }
        }
    }

    /// Takes `other`'s contractions (same body).
    pub fn copy_from(&mut self, other: &Self) {
        self.u.copy_from_slice(&other.u);
        self.v.copy_from_slice(&other.v);
        if let (Some(t), Some(o)) = (self.t.as_mut(), other.t.as_ref()) {
            t.copy_from_slice(o);
        }
    }

    /// `sum_ab x_a eta_b s_ab` (with `x = eta`: the quadratic part of J's integrand);
    /// zero without second-order coupling.
    fn s_contracted(&self, x: &[f64]) -> Matrix3<f64> {
        let n = x.len();
        match &self.t {
            Some(t) => Matrix3::from_fn(|k, l| dot(x, &t[(3 * k + l) * n..(3 * k + l + 1) * n])),
            None => Matrix3::zeros(),
        }
    }

    fn u_col(&self, a: usize, n: usize) -> Vector3<f64> {
        Vector3::new(self.u[a], self.u[n + a], self.u[2 * n + a])
    }

    /// `c = sum_a eta_a v_a = sum_ab eta_dot_a eta_b integral rho Phi_a x Phi_b`: the
    /// axial vector of the skew part of `G = integral rho (Phi eta_dot) u^T`.
    fn gyroscopic_axial(&self, eta: &[f64]) -> Vector3<f64> {
        let n = eta.len();
        Vector3::new(
            dot(eta, &self.v[..n]),
            dot(eta, &self.v[n..2 * n]),
            dot(eta, &self.v[2 * n..]),
        )
    }
}

/// `out = A x` for A stored by rows (`out.len()` rows of `x.len()` values), four rows at
/// a time: four independent sums per value of x read. (A dot per row, [`dot`], spends
/// most of its time on loop control for the few modes of a typical body.)
fn rows_times(a: &[f64], x: &[f64], out: &mut [f64]) {
    let n = x.len();
    assert_eq!(a.len(), n * out.len(), "one row of A per output");
    let mut rows = a.chunks_exact(4 * n);
    let mut outs = out.chunks_exact_mut(4);
    for (block, o) in (&mut rows).zip(&mut outs) {
        let (r0, rest) = block.split_at(n);
        let (r1, rest) = rest.split_at(n);
        let (r2, r3) = rest.split_at(n);
        let mut acc = [0.0f64; 4];
        for k in 0..n {
            let xk = x[k];
            acc[0] += r0[k] * xk;
            acc[1] += r1[k] * xk;
            acc[2] += r2[k] * xk;
            acc[3] += r3[k] * xk;
        }
        o.copy_from_slice(&acc);
    }
    for (row, o) in rows.remainder().chunks_exact(n).zip(outs.into_remainder()) {
        *o = dot(row, x);
    }
}

/// `a . b` of equal-length slices (four accumulators, so it vectorises).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut sum = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        sum += x * y;
    }
    sum
}

/// Preallocated buffers of one flexible body: its factored mass matrix and a right-hand
/// side of `6 + n` entries.
///
/// The modal block of `M(eta)` is the identity (unit modal mass, constant in the floating
/// frame), so `M` is solved through its 6 x 6 Schur complement on the frame block,
/// `S_r = M_rr - C C^T` with `C = [L_t; M_we]` (6 x n, the frame-mode coupling):
/// `x_r = S_r^-1 (b_r - C b_e)`, `x_e = b_e - C^T x_r`. A solve is `O(n)` (12 n + 72
/// flops) instead of the `O(n^2)` of a full factor, and `M` is positive definite exactly
/// when `S_r` is.
pub struct FlexWork {
    /// The Cholesky factor of `S_r` (6 x 6, column-major, ready for the solves).
    pub factor: [f64; 36],
    /// `C`, column a = the coupling of mode a with (v_B, w_B) (6 x n, column-major).
    pub coupling: Vec<f64>,
    pub rhs: Vec<f64>,
    pub n: usize,
    pub ok: bool,
    /// The body's A at the last factorisation.
    pub rotation: Matrix3<f64>,
    /// `S(eta)` and `J(eta)` at the last factorisation (shared with the forces).
    pub s: Vector3<f64>,
    pub j: Matrix3<f64>,
    /// The mode-mode contractions at the current state.
    pub terms: ModalContractions,
    /// Per interface, its load in body axes (force, moment about the node) in this
    /// evaluation, for the interface load states of geometric stiffening; empty when
    /// the body has none (nothing is recorded).
    pub interface_loads: Vec<[f64; 6]>,
}

impl FlexWork {
    pub fn new(fb: &FlexibleBody) -> Self {
        let n = 6 + fb.modes();
        Self {
            factor: [0.0; 36],
            coupling: vec![0.0; 6 * fb.modes()],
            rhs: vec![0.0; n],
            n,
            ok: false,
            rotation: Matrix3::identity(),
            s: Vector3::zeros(),
            j: Matrix3::zeros(),
            terms: ModalContractions::new(fb),
            interface_loads: match &fb.geometric {
                Some(g) if !g.loaded.is_empty() => vec![[0.0; 6]; fb.interfaces.len()],
                _ => Vec::new(),
            },
        }
    }

    /// `S(eta)`, the mode-mode contractions (`eta_dot`'s too if given) and `J(eta)` at
    /// the current state: what [`FlexWork::factor`] and the forces share.
    pub fn prepare(&mut self, fb: &FlexibleBody, eta: &[f64], eta_dot: Option<&[f64]>) {
        self.terms.update(fb, eta, eta_dot);
        self.prepare_from_terms(fb, eta);
    }

    /// [`FlexWork::prepare`] with `self.terms` already at the state: `S(eta)`, `J(eta)`.
    pub fn prepare_from_terms(&mut self, fb: &FlexibleBody, eta: &[f64]) {
        self.s = first_moment(fb, eta);
        self.j = inertia_first_order(fb, eta);
        if self.terms.t.is_some() {
            let s2 = self.terms.s_contracted(eta);
            self.j += Matrix3::from_diagonal_element(s2.trace()) - s2;
        }
    }

    /// Forms `C` and `S_r` of `M(eta)` (after [`FlexWork::prepare`] at eta) and
    /// factors `S_r`.
    pub fn factor(&mut self, fb: &FlexibleBody) -> bool {
        let m = fb.modes();
        let st = skew(&self.s);
        let f = &mut self.factor;
        for c in 0..6 {
            for r in 0..6 {
                f[c * 6 + r] = 0.0;
            }
        }
        for k in 0..3 {
            f[k * 6 + k] = fb.mass;
            for l in 0..3 {
                // M_rr = [m I, -S~; S~, J] (S~^T = -S~).
                f[(3 + l) * 6 + k] = -st[(k, l)];
                f[k * 6 + 3 + l] = -st[(k, l)];
                f[(3 + l) * 6 + 3 + k] = self.j[(k, l)];
            }
        }
        for a in 0..m {
            let cw = fb.lr[a] + self.terms.u_col(a, m);
            let col = &mut self.coupling[6 * a..6 * a + 6];
            for k in 0..3 {
                col[k] = fb.lt[a][k];
                col[3 + k] = cw[k];
            }
            // S_r -= c_a c_a^T (lower triangle; the factor reads only that).
            for c in 0..6 {
                for r in c..6 {
                    f[c * 6 + r] -= col[r] * col[c];
                }
            }
        }
        self.ok = crate::dense::cholesky_in_place(f, 6);
        if self.ok {
            crate::dense::prepare_solve(f, 6);
        }
        self.ok
    }

    /// After a successful [`FlexWork::factor`]: the smallest Cholesky pivot of `S_r` over
    /// its diagonal entry, `min_j L_jj^2 / S_jj` (1 for a diagonal `S_r`, 0 at
    /// singularity): how close `M(eta)` is to losing definiteness, scale-free.
    pub fn frame_pivot_ratio(&self) -> f64 {
        let f = &self.factor;
        (0..6)
            .map(|j| {
                // prepare_solve left L's lower triangle and the diagonal's reciprocals.
                let ljj = 1.0 / f[j * 7];
                let sjj: f64 = (0..j).map(|k| f[k * 6 + j].powi(2)).sum::<f64>() + ljj * ljj;
                ljj * ljj / sjj
            })
            .fold(1.0, f64::min)
    }

    /// `x <- M^-1 x` in the body's `(v_B, w_B, eta)` coordinates (in `self.rhs`).
    pub fn solve_rhs(&mut self) {
        let m = self.n - 6;
        let (xr, xe) = self.rhs.split_at_mut(6);
        // x_r = S_r^-1 (b_r - C b_e)
        for a in 0..m {
            let col = &self.coupling[6 * a..6 * a + 6];
            let e = xe[a];
            for k in 0..6 {
                xr[k] -= col[k] * e;
            }
        }
        let xr: &mut [f64; 6] = xr.try_into().expect("six frame unknowns");
        crate::dense::solve_fixed::<6>(&self.factor, xr);
        // x_e = b_e - C^T x_r
        for a in 0..m {
            let col = &self.coupling[6 * a..6 * a + 6];
            let mut d = 0.0;
            for k in 0..6 {
                d += col[k] * xr[k];
            }
            xe[a] -= d;
        }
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

/// `J0 + sum_a eta_a (2 tr P_a I - P_a - P_a^T)`: J without its second-order part.
fn inertia_first_order(fb: &FlexibleBody, eta: &[f64]) -> Matrix3<f64> {
    let mut j = fb.j0;
    for (a, e) in eta.iter().enumerate() {
        let pa = &fb.p[a];
        j += *e * (Matrix3::from_diagonal_element(2.0 * fb.p_trace[a]) - pa - pa.transpose());
    }
    j
}

/// `J(eta)` about the B origin, term by term (the reference for [`FlexWork::prepare`]).
pub fn inertia(fb: &FlexibleBody, eta: &[f64]) -> Matrix3<f64> {
    let mut j = inertia_first_order(fb, eta);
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
    let n = eta.len();
    for b in 0..n {
        c += fb.mode_cross.cross[b * n + a] * eta[b];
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
/// `q_eta`, given `s = S(eta)` and `j = J(eta)`; the mode-mode sums from `terms` (at this
/// eta and eta_dot, `O(n)`), or term by term without (the reference, `O(n^2)`).
#[allow(clippy::too_many_arguments)]
pub fn add_quadratic_velocity_forces(
    fb: &FlexibleBody,
    eta: &[f64],
    eta_dot: &[f64],
    w: &Vector3<f64>,
    s: &Vector3<f64>,
    j: &Matrix3<f64>,
    terms: Option<&ModalContractions>,
    q_r_b: &mut Vector3<f64>,
    q_w: &mut Vector3<f64>,
    q_eta: &mut [f64],
) {
    let n = eta.len();
    let sd = lt_times(fb, eta_dot);
    *q_r_b -= w.cross(&w.cross(s)) + 2.0 * w.cross(&sd);
    // G = integral rho (Phi eta_dot) u^T = sum_a eta_dot_a P_a^T + sum_ab eta_dot_a eta_b
    // S_ab: its symmetric part from P and the second-order s_ab, its skew part (axial
    // vector c) from the mode-mode cross products. The rotary gyroscopic term l_rot.
    let (mut g, c) = match terms {
        Some(t) => (t.s_contracted(eta_dot), t.gyroscopic_axial(eta)),
        None => mode_mode_g(fb, eta, eta_dot),
    };
    let mut l_rot = Vector3::zeros();
    for a in 0..n {
        g += eta_dot[a] * fb.p[a].transpose();
        l_rot += fb.lr_rotary[a] * eta_dot[a];
    }
    // 2 (tr(G) w - G w) with G's skew part (tr 0, G w = 1/2 w x c) is -w x c.
    *q_w -= w.cross(&(j * w)) + 2.0 * (g.trace() * w - g * w) + w.cross(&l_rot) - w.cross(&c);
    let ww = w.norm_squared();
    for a in 0..n {
        // H_a = P_a^T + sum_b eta_b s_ab (its skew part drops out of w^T H_a w and tr).
        let pa = &fb.p[a];
        let (mut whw, mut tr) = (w.dot(&(pa.transpose() * w)), fb.p_trace[a]);
        let cor = match terms {
            Some(t) => {
                if let Some(tt) = &t.t {
                    for k in 0..3 {
                        for l in 0..3 {
                            whw += w[k] * w[l] * tt[(3 * k + l) * n + a];
                        }
                    }
                    tr += tt[a] + tt[4 * n + a] + tt[8 * n + a];
                }
                w[0] * t.v[a] + w[1] * t.v[n + a] + w[2] * t.v[2 * n + a]
            }
            None => {
                let mut cor = 0.0;
                for b in 0..n {
                    cor += eta_dot[b] * w.dot(&fb.mode_cross.cross[b * n + a]);
                }
                if let Some(so) = &fb.second_order {
                    for b in 0..n {
                        let k = a * n + b;
                        whw += eta[b] * w.dot(&(so.s[k] * w));
                        tr += eta[b] * so.trace[k];
                    }
                }
                cor
            }
        };
        q_eta[a] -= whw - ww * tr + 2.0 * cor;
    }
}

/// Term by term: `sum_ab eta_dot_a eta_b s_ab` (second-order coupling) and
/// `c = sum_ab eta_dot_a eta_b integral rho Phi_a x Phi_b`.
fn mode_mode_g(fb: &FlexibleBody, eta: &[f64], eta_dot: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let n = eta.len();
    let (mut g, mut c) = (Matrix3::zeros(), Vector3::zeros());
    for a in 0..n {
        for b in 0..n {
            let x = eta_dot[a] * eta[b];
            if x != 0.0 {
                c += x * fb.mode_cross.cross[a * n + b];
                if let Some(so) = &fb.second_order {
                    g += x * so.s[a * n + b];
                }
            }
        }
    }
    (g, c)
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
