//! 2-stage L-stable SDIRK, order 2 (Alexander, *SIAM J. Numer. Anal.* 14, 1977):
//! `gamma = 1 - 1/sqrt(2)`, `k1 = f(y + h gamma k1)`, `k2 = f(y + h (1 - gamma) k1 + h gamma k2)`,
//! `y1 = y + h (1 - gamma) k1 + h gamma k2`. Dense output: cubic Hermite from y0, f0, y1, f1.
//!
//! Both stages are solved by simplified Newton on `I - h gamma J`, with the stopping rule
//! and Jacobian reuse of Hairer & Wanner, *Solving ODEs II*, IV.8 (RADAU5): the iteration
//! stops when `eta ||dY|| <= kappa`, with `eta = theta / (1 - theta)` from the observed
//! contraction `theta` and the norm scaled by `atol + rtol |y|`; the finite-difference
//! Jacobian (n + 1 evaluations) is kept across steps until the contraction gets slow or
//! an iteration fails, and only the LU is redone when h changes.
//!
//! The Newton systems `(I - h gamma J) dk = r` are solved on the velocity unknowns when
//! the system is second order (`y = (q, v, x)`, `q' = G v`): with `A_q`, `A_v` the
//! Jacobian blocks of `v'` and G the block of `q'` in v (its q-derivative, of the size
//! of the angular rates, is left out of the iteration matrix, which simplified Newton
//! tolerates),
//! `(I - h gamma A_v - (h gamma)^2 A_q G) dk_v = r_v + h gamma A_q r_q`,
//! `dk_q = r_q + h gamma G dk_v`, and the quadratures follow from their rows. The LU is
//! then nv x nv instead of n x n (8x fewer flops with as many positions as velocities),
//! and a new h needs only `I - h gamma A_v - (h gamma)^2 A_q G` from the kept product.
//!
//! The step is fixed (`max_step`) or, with `adaptive`, controlled by the embedded
//! first-order solution `y0 + h k1`: `err = (I - h gamma J)^-1 h gamma (k2 - k1)`. The
//! filter by the iteration matrix (Hairer & Wanner IV.8, eq. 8.20) keeps the estimate
//! bounded on stiff components, which an L-stable method damps correctly, so stiff
//! static modes do not shrink the step. `h_new = h min(4, max(0.2, 0.9 err^-1/2))`,
//! and h is kept while the proposal lies in [1, 1.2] h, so the LU is not redone for a
//! small gain.

use super::{Stats, Step, StepError, System};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::PartialPivLu;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, Par};

/// Newton stops when its estimated remaining error is below `KAPPA` of the tolerance
/// (Hairer & Wanner recommend 0.01 to 0.1; the low end, as the step is not adaptive).
const KAPPA: f64 = 1e-2;
/// A step whose slowest contraction exceeds this gets a fresh Jacobian for the next one
/// (RADAU5's `thet`, raised as they advise when the Jacobian is expensive).
const THETA_REFRESH: f64 = 0.3;
/// Iterations per stage before giving up on the current matrix.
const MAX_ITER: usize = 20;

pub struct Sdirk2 {
    /// The current step (the fixed step when not adaptive).
    pub h: f64,
    h_max: f64,
    adaptive: bool,
    est: Mat<f64>,
    rtol: f64,
    atol: f64,
    gamma: f64,
    /// Positions and velocities of a second-order system (nq = 0, nv = n otherwise).
    nq: usize,
    nv: usize,
    jac: Mat<f64>,
    /// `A_q G` of the kept Jacobian (nv x nv).
    aq_g: Mat<f64>,
    /// The iteration matrix before its LU, and the velocity part of a Newton solve.
    iter: Mat<f64>,
    rhs_v: Mat<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    y0: Vec<f64>,
    y1: Vec<f64>,
    /// Error weights `1 / (atol + rtol |y0|)` of the current step.
    weight: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    rhs: Mat<f64>,
    lu: Option<PartialPivLu<f64>>,
    /// The Jacobian is from the current state's neighbourhood (not yet judged stale).
    jac_fresh: bool,
    /// The step size `lu` was factored for.
    lu_h: f64,
    /// The last step converged slowly: refresh the Jacobian before the next.
    refresh_next: bool,
    /// The last converged iteration's `eta`, the first guess of the next.
    eta: f64,
    /// y0 and f0 of the previous step (its y1, f1 are `y1`, `f1` until the next step
    /// ends): the Hermite polynomial over it, extrapolated, predicts the stage values.
    py0: Vec<f64>,
    pf0: Vec<f64>,
    have_prev: bool,
    t0: f64,
    t1: f64,
    pub stats: Stats,
}

impl Sdirk2 {
    /// Step `h` (the largest step if `adaptive`); `rtol`, `atol` scale the Newton
    /// tolerance and, if `adaptive`, the local error, as they scale dopri5's.
    /// `second_order` is the system's [`System::second_order`].
    pub fn new(
        n: usize,
        h: f64,
        rtol: f64,
        atol: f64,
        adaptive: bool,
        second_order: Option<(usize, usize)>,
    ) -> Self {
        let v = || vec![0.0; n];
        let (nq, nv) = second_order.unwrap_or((0, n));
        assert!(nq + nv <= n, "second-order split larger than the system");
        Self {
            nq,
            nv,
            aq_g: Mat::zeros(nv, nv),
            iter: Mat::zeros(nv, nv),
            rhs_v: Mat::zeros(nv, 1),
            // An adaptive run starts small and grows by up to 4x a step.
            h: if adaptive { h * 1e-3 } else { h },
            h_max: h,
            adaptive,
            est: Mat::zeros(n, 1),
            rtol,
            atol,
            gamma: 1.0 - std::f64::consts::FRAC_1_SQRT_2,
            jac: Mat::zeros(n, n),
            k1: v(),
            k2: v(),
            f0: v(),
            f1: v(),
            y0: v(),
            y1: v(),
            weight: v(),
            tmp: v(),
            tmp2: v(),
            rhs: Mat::zeros(n, 1),
            lu: None,
            jac_fresh: false,
            lu_h: 0.0,
            refresh_next: false,
            eta: 1.0,
            py0: v(),
            pf0: v(),
            have_prev: false,
            t0: 0.0,
            t1: 0.0,
            stats: Stats::default(),
        }
    }

    /// After an event: the next step starts from a small size again (adaptive), as the
    /// solution may have a kink there. The Jacobian is refreshed by the first slow step.
    pub fn reset(&mut self) {
        // The solution may have a kink here: no extrapolation across it.
        self.have_prev = false;
        if self.adaptive {
            self.h = (self.h * 1e-2).max(self.h_max * 1e-6);
        }
    }

    /// One step of size `min(h, t_end - t)` (adaptive: an accepted step of at most that
    /// size, after any rejected tries); `y` becomes y1.
    pub fn step(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> Result<(), StepError> {
        let n = y.len();
        // Keep the previous step's start for the predictor (its end is y1, f1).
        self.have_prev &= self.t1 == t;
        if self.have_prev {
            std::mem::swap(&mut self.py0, &mut self.y0);
            std::mem::swap(&mut self.pf0, &mut self.f0);
        }
        self.y0.copy_from_slice(y);
        for i in 0..n {
            self.weight[i] = 1.0 / (self.atol + self.rtol * y[i].abs());
        }
        if !sys.rhs(t, y, &mut self.f0) {
            return Err(StepError::Evaluation(t));
        }
        self.stats.evaluations += 1;
        if self.lu.is_none() || self.refresh_next {
            self.jacobian(sys, t, y)?;
        }
        loop {
            let h = self.h.min(t_end - t);
            if h <= 0.0 || h < 1e-14 * t.abs().max(self.h_max) {
                return Err(StepError::StepTooSmall(t));
            }
            if self.lu_h != h {
                self.factor(h);
            }
            // The kept Jacobian, then (if it was stale) a fresh one; an adaptive step that
            // still fails is retried at a quarter of the size.
            let theta = match self.stages(sys, t, h) {
                Ok(theta) => theta,
                Err(_) if !self.jac_fresh => {
                    self.jacobian(sys, t, y)?;
                    continue;
                }
                Err(e) => {
                    if self.adaptive {
                        self.h = h * 0.25;
                        self.stats.rejected_steps += 1;
                        continue;
                    }
                    return Err(e);
                }
            };
            if self.adaptive {
                let err = self.error_estimate(h);
                let fac = (0.9 / err.max(1e-10).sqrt()).clamp(0.2, 4.0);
                if err > 1.0 {
                    self.h = h * fac.min(0.9);
                    self.stats.rejected_steps += 1;
                    continue;
                }
                // Keep h (and its LU) unless the change is worth a refactorisation; a
                // step cut short by t_end leaves the running size alone unless it must
                // shrink.
                let proposal = (h * fac).min(self.h_max);
                if proposal < h || (h == self.h && proposal > 1.2 * h) {
                    self.h = proposal;
                }
            }
            // The Jacobian has served a step: from now on it is "kept", and a slow
            // contraction asks for a new one at the next step.
            self.jac_fresh = false;
            self.refresh_next = theta > THETA_REFRESH;
            for i in 0..n {
                self.y1[i] =
                    self.y0[i] + h * ((1.0 - self.gamma) * self.k1[i] + self.gamma * self.k2[i]);
            }
            y.copy_from_slice(&self.y1);
            // f1 = k2 (the stage ends at y1: stiffly accurate).
            self.f1.copy_from_slice(&self.k2);
            self.t0 = t;
            self.t1 = t + h;
            self.have_prev = true;
            self.stats.steps += 1;
            return Ok(());
        }
    }

    /// The filtered local error estimate `(I - h gamma J)^-1 h gamma (k2 - k1)` in the
    /// RMS norm weighted by `atol + rtol max(|y0|, |y1|)`.
    fn error_estimate(&mut self, h: f64) -> f64 {
        let n = self.y0.len();
        let hg = h * self.gamma;
        for i in 0..n {
            self.est[(i, 0)] = hg * (self.k2[i] - self.k1[i]);
        }
        let lu = self.lu.as_ref().expect("iteration matrix");
        Self::solve(
            lu,
            &self.jac,
            (self.nq, self.nv),
            hg,
            &mut self.est,
            &mut self.rhs_v,
        );
        let mut sum = 0.0;
        for i in 0..n {
            let y1 = self.y0[i] + h * ((1.0 - self.gamma) * self.k1[i] + self.gamma * self.k2[i]);
            let sc = self.atol + self.rtol * self.y0[i].abs().max(y1.abs());
            let e = self.est[(i, 0)] / sc;
            sum += e * e;
        }
        let err = (sum / n as f64).sqrt();
        if err.is_finite() {
            err
        } else {
            f64::INFINITY
        }
    }

    /// Both stages from the predictor `k1 = f0`, `k2 = k1`; the slowest contraction.
    fn stages(&mut self, sys: &mut dyn System, t: f64, h: f64) -> Result<f64, StepError> {
        let lu = self.lu.take().expect("iteration matrix");
        // Predictor: the previous step's Hermite polynomial, differentiated and
        // extrapolated to the stage times (the derivative at t + gamma h for k1; for k2,
        // the converged k1 plus the predicted change to t + h). Without a previous step,
        // f0.
        let (hp, t0p) = (self.t1 - self.t0, self.t0);
        let slope = |s: f64| {
            (
                (6.0 * s * s - 6.0 * s) / hp,
                3.0 * s * s - 4.0 * s + 1.0,
                3.0 * s * s - 2.0 * s,
            )
        };
        let (s1, s2) = ((t + self.gamma * h - t0p) / hp, (t + h - t0p) / hp);
        let (a1, b1, c1) = slope(s1);
        let (a2, b2, c2) = slope(s2);
        if self.have_prev {
            for i in 0..self.k1.len() {
                let dy = self.py0[i] - self.y1[i];
                self.k1[i] = a1 * dy + b1 * self.pf0[i] + c1 * self.f1[i];
            }
        } else {
            self.k1.copy_from_slice(&self.f0);
        }
        let r1 = self.newton(sys, &lu, t + h * self.gamma, h, true);
        let r = match r1 {
            Ok(th1) => {
                self.k2.copy_from_slice(&self.k1);
                if self.have_prev {
                    for i in 0..self.k2.len() {
                        let dy = self.py0[i] - self.y1[i];
                        self.k2[i] +=
                            (a2 - a1) * dy + (b2 - b1) * self.pf0[i] + (c2 - c1) * self.f1[i];
                    }
                }
                self.newton(sys, &lu, t + h, h, false)
                    .map(|th2| th1.max(th2))
            }
            Err(e) => Err(e),
        };
        self.lu = Some(lu);
        r
    }

    /// The forward-difference Jacobian at (t, y), f0 being f(t, y).
    fn jacobian(&mut self, sys: &mut dyn System, t: f64, y: &[f64]) -> Result<(), StepError> {
        let n = y.len();
        let (nq, nv) = (self.nq, self.nv);
        // The quadrature columns are zero by the contract of `second_order`.
        for c in 0..nq + nv {
            let d = 1e-7 * y[c].abs().max(1e-5);
            self.tmp.copy_from_slice(y);
            self.tmp[c] += d;
            if !sys.rhs(t, &self.tmp, &mut self.tmp2) {
                return Err(StepError::Evaluation(t));
            }
            for r in 0..n {
                self.jac[(r, c)] = (self.tmp2[r] - self.f0[r]) / d;
            }
        }
        self.stats.evaluations += nq + nv;
        self.stats.jacobians += 1;
        if nq > 0 {
            // A_q G, kept with the Jacobian: the iteration matrix for any h follows.
            let a_q = self.jac.as_ref().submatrix(nq, 0, nv, nq);
            let g = self.jac.as_ref().submatrix(0, nq, nq, nv);
            matmul(self.aq_g.as_mut(), Accum::Replace, a_q, g, 1.0, Par::Seq);
        }
        self.jac_fresh = true;
        self.lu_h = 0.0;
        Ok(())
    }

    /// LU of the iteration matrix `I - h gamma A_v - (h gamma)^2 A_q G` (of
    /// `I - h gamma J` for a first-order system).
    fn factor(&mut self, h: f64) {
        let (nq, nv) = (self.nq, self.nv);
        let hg = h * self.gamma;
        for c in 0..nv {
            for r in 0..nv {
                let id = if r == c { 1.0 } else { 0.0 };
                self.iter[(r, c)] =
                    id - hg * self.jac[(nq + r, nq + c)] - hg * hg * self.aq_g[(r, c)];
            }
        }
        self.lu = Some(PartialPivLu::new(self.iter.as_ref()));
        self.lu_h = h;
    }

    /// `rhs <- (I - h gamma J)^-1 rhs` (reduced to the velocities, see the module doc).
    fn solve(
        lu: &PartialPivLu<f64>,
        jac: &Mat<f64>,
        (nq, nv): (usize, usize),
        hg: f64,
        rhs: &mut Mat<f64>,
        rhs_v: &mut Mat<f64>,
    ) {
        let n = rhs.nrows();
        // rhs_v = r_v + h gamma A_q r_q
        rhs_v.as_mut().copy_from(rhs.as_ref().subrows(nq, nv));
        if nq > 0 {
            matmul(
                rhs_v.as_mut(),
                Accum::Add,
                jac.as_ref().submatrix(nq, 0, nv, nq),
                rhs.as_ref().subrows(0, nq),
                hg,
                Par::Seq,
            );
        }
        lu.solve_in_place(rhs_v.as_mut());
        rhs.as_mut().subrows_mut(nq, nv).copy_from(rhs_v.as_ref());
        if nq > 0 {
            // dk_q = r_q + h gamma G dk_v
            let (mut top, rest) = rhs.as_mut().split_at_row_mut(nq);
            matmul(
                top.as_mut(),
                Accum::Add,
                jac.as_ref().submatrix(0, nq, nq, nv),
                rest.as_ref().subrows(0, nv),
                hg,
                Par::Seq,
            );
        }
        // Quadratures: dk_x = r_x + h gamma (J_xq dk_q + J_xv dk_v).
        for r in nq + nv..n {
            let mut sum = 0.0;
            for c in 0..nq + nv {
                sum += jac[(r, c)] * rhs[(c, 0)];
            }
            rhs[(r, 0)] += hg * sum;
        }
    }

    /// Simplified Newton for one stage; returns the largest observed contraction.
    fn newton(
        &mut self,
        sys: &mut dyn System,
        lu: &PartialPivLu<f64>,
        ts: f64,
        h: f64,
        first: bool,
    ) -> Result<f64, StepError> {
        let n = self.y0.len();
        let g = self.gamma;
        let mut eta = self.eta.max(f64::EPSILON).powf(0.8);
        let mut prev = f64::INFINITY;
        let mut theta_max = 0.0f64;
        for it in 0..MAX_ITER {
            // Stage value and residual F(k) = k - f(ts, base + h gamma k).
            for i in 0..n {
                let base = if first {
                    self.y0[i]
                } else {
                    self.y0[i] + h * (1.0 - g) * self.k1[i]
                };
                let k = if first { self.k1[i] } else { self.k2[i] };
                self.tmp[i] = base + h * g * k;
            }
            if !sys.rhs(ts, &self.tmp, &mut self.tmp2) {
                return Err(StepError::Evaluation(ts));
            }
            self.stats.evaluations += 1;
            for i in 0..n {
                let k = if first { self.k1[i] } else { self.k2[i] };
                self.rhs[(i, 0)] = self.tmp2[i] - k;
            }
            // (I - h gamma J) dk = f - k
            Self::solve(
                lu,
                &self.jac,
                (self.nq, self.nv),
                h * g,
                &mut self.rhs,
                &mut self.rhs_v,
            );
            // The size of the stage-state update h gamma dk in the error norm (RMS of
            // the weighted components, as dopri5 measures its error).
            let mut sum = 0.0;
            for i in 0..n {
                let d = h * g * self.rhs[(i, 0)] * self.weight[i];
                sum += d * d;
            }
            let norm = (sum / n as f64).sqrt();
            if !norm.is_finite() {
                return Err(StepError::Newton(ts));
            }
            for i in 0..n {
                let dk = self.rhs[(i, 0)];
                if first {
                    self.k1[i] += dk;
                } else {
                    self.k2[i] += dk;
                }
            }
            // Below the roundoff floor of the weighted update (about eps / rtol), the
            // contraction is noise: converged.
            let floor = 10.0 * f64::EPSILON / self.rtol.max(f64::MIN_POSITIVE);
            if norm <= floor {
                return Ok(theta_max);
            }
            if it > 0 {
                let theta = norm / prev;
                theta_max = theta_max.max(theta);
                // Diverging: an adaptive step retries smaller. A fixed step cannot, and
                // across a kink of the forces (a spring latch engaging) the iteration
                // can grow once and then settle, so it goes on to MAX_ITER.
                if theta >= 1.0 && self.adaptive {
                    return Err(StepError::Newton(ts));
                }
                let theta = theta.min(0.99);
                eta = theta / (1.0 - theta);
            }
            if eta * norm <= KAPPA {
                self.eta = eta;
                return Ok(theta_max);
            }
            prev = norm;
        }
        Err(StepError::Newton(ts))
    }
}

impl Step for Sdirk2 {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        let h = self.t1 - self.t0;
        let s = if h > 0.0 { (t - self.t0) / h } else { 1.0 };
        let (h00, h10, h01, h11) = (
            2.0 * s * s * s - 3.0 * s * s + 1.0,
            s * s * s - 2.0 * s * s + s,
            -2.0 * s * s * s + 3.0 * s * s,
            s * s * s - s * s,
        );
        for i in 0..out.len() {
            out[i] =
                h00 * self.y0[i] + h10 * h * self.f0[i] + h01 * self.y1[i] + h11 * h * self.f1[i];
        }
    }
    fn y1(&self) -> &[f64] {
        &self.y1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Prothero-Robinson: `y' = lambda (y - sin t) + cos t`, exact `y = sin t` for any
    /// lambda; with lambda = -1e6 an explicit method's stability bound is h < 2e-6.
    struct ProtheroRobinson;
    impl System for ProtheroRobinson {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool {
            dy[0] = -1e6 * (y[0] - t.sin()) + t.cos();
            true
        }
    }

    /// Two uncoupled oscillators in second-order form `y = (q0, q1, v0, v1, x)`: a slow
    /// undamped one (omega 1) and a stiff, damped one (omega 1e4, zeta 0.5), and the
    /// quadrature `x' = v0^2`. Exact: `q0 = cos t`, `x = t/2 - sin(2t)/4`.
    struct TwoOscillators {
        split: bool,
    }
    impl System for TwoOscillators {
        fn dim(&self) -> usize {
            5
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> bool {
            let (w, z) = (1e4, 0.5);
            dy[0] = y[2];
            dy[1] = y[3];
            dy[2] = -y[0];
            dy[3] = -w * w * y[1] - 2.0 * z * w * y[3];
            dy[4] = y[2] * y[2];
            true
        }
        fn second_order(&self) -> Option<(usize, usize)> {
            self.split.then_some((2, 2))
        }
    }

    fn run(sys: &mut dyn System, s: &mut Sdirk2, y: &mut [f64], t_end: f64) {
        let mut t = 0.0;
        while t < t_end {
            s.step(sys, t, y, t_end).unwrap();
            t = s.t1();
        }
    }

    #[test]
    fn adaptive_steps_follow_the_accuracy_not_the_stiffness() {
        // Reference: the exact solution sin t. The step is bounded by accuracy alone:
        // O(100) steps over 2 pi where an explicit method would need over 3e6.
        let (rtol, atol) = (1e-6, 1e-8);
        let mut s = Sdirk2::new(1, 0.5, rtol, atol, true, None);
        let mut y = [0.0];
        let t_end = 2.0 * std::f64::consts::PI;
        run(&mut ProtheroRobinson, &mut s, &mut y, t_end);
        assert!((y[0] - t_end.sin()).abs() < 1e-6, "y = {}", y[0]);
        assert!(s.stats.steps < 2000, "{} steps", s.stats.steps);
    }

    #[test]
    fn the_velocity_reduced_newton_solve_equals_the_full_one() {
        // The same stiff second-order system with and without the (q, v, x) split: the
        // reduced iteration matrix must give the same solution to within the Newton
        // tolerance, and both the closed form (slow oscillator, quadrature) to within
        // the error tolerance, while the stiff one (omega h ~ 100) decays.
        let mut results = Vec::new();
        for split in [false, true] {
            let mut sys = TwoOscillators { split };
            let mut s = Sdirk2::new(5, 0.05, 1e-7, 1e-9, true, sys.second_order());
            let mut y = [1.0, 1.0, 0.0, 0.0, 0.0];
            run(&mut sys, &mut s, &mut y, 5.0);
            assert!(
                (y[0] - 5f64.cos()).abs() < 2e-5,
                "split {split}: q0 {}",
                y[0]
            );
            let x = 2.5 - (10f64).sin() / 4.0;
            assert!((y[4] - x).abs() < 2e-5, "split {split}: x {} vs {x}", y[4]);
            assert!(y[1].abs() < 1e-9 && y[3].abs() < 1e-5, "stiff part {y:?}");
            results.push(y);
        }
        for k in 0..5 {
            assert!(
                (results[0][k] - results[1][k]).abs() < 1e-7,
                "component {k}: {:?} vs {:?}",
                results[0],
                results[1]
            );
        }
    }

    #[test]
    fn the_fixed_step_method_is_second_order() {
        // Halving h divides the error of the slow oscillator at t = 2 by 4 (order 2),
        // the stiff component riding along at omega h >> 1 (L-stability).
        let err = |h: f64| {
            let mut sys = TwoOscillators { split: true };
            let mut s = Sdirk2::new(5, h, 1e-10, 1e-12, false, sys.second_order());
            let mut y = [1.0, 1.0, 0.0, 0.0, 0.0];
            run(&mut sys, &mut s, &mut y, 2.0);
            (y[0] - 2f64.cos()).abs()
        };
        let (e1, e2) = (err(0.02), err(0.01));
        let ratio = e1 / e2;
        assert!((3.6..4.4).contains(&ratio), "{e1:e} / {e2:e} = {ratio}");
    }
}
