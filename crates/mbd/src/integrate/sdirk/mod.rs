//! Singly diagonally implicit Runge-Kutta methods, L-stable and stiffly accurate, from
//! their Butcher tableaus (`Tableau`): stage i solves
//! `k_i = f(t + c_i h, y0 + h sum_{j<i} a_ij k_j + h gamma k_i)`, and `y1` is the last
//! stage value. Two tableaus:
//! - [`SDIRK2`]: 2 stages, order 2 (Alexander, *SIAM J. Numer. Anal.* 14, 1977),
//!   `gamma = 1 - 1/sqrt(2)`, embedded first-order solution `y0 + h k1`;
//! - [`ESDIRK4`]: ARK4(3)6L[2]SA's implicit part (Kennedy & Carpenter, *Appl. Numer.
//!   Math.* 44, 2003, Table 3 of its ESDIRK): 6 stages of which the first is explicit
//!   (`k1 = f(t, y0)`), order 4 with an embedded order-3 solution, `gamma = 1/4`.
//!
//! Dense output: cubic Hermite from y0, f0, y1, f1.
//!
//! The stages are solved by simplified Newton on `I - h gamma J`, with the stopping rule
//! and Jacobian reuse of Hairer & Wanner, *Solving ODEs II*, IV.8 (RADAU5): the iteration
//! stops when `eta ||dY|| <= kappa`, with `eta = theta / (1 - theta)` from the observed
//! contraction `theta` and the norm scaled by `atol + rtol |y|`; the Jacobian (the
//! system's own, [`System::jacobian`], or forward differences, n + 1 evaluations) is kept
//! across steps until the contraction gets slow or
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
//! solution: `err = (I - h gamma J)^-1 h sum_j (b_j - bhat_j) k_j`. The filter by the
//! iteration matrix (Hairer & Wanner IV.8, eq. 8.20) keeps the estimate bounded on stiff
//! components, which an L-stable method damps correctly, so stiff static modes do not
//! shrink the step. `h_new = h min(4, max(0.2, 0.9 err^(-1/(q+1))))` for an embedded
//! order q. An accepted step keeps h unless the proposal exceeds 1.2 h (it is never
//! below 0.9 h), so the LU is not redone for a small change; only a rejection shrinks h,
//! and the step after a rejection does not grow it (Hairer & Wanner IV.8).
//!
//! A limitation of the explicit first stage (ESDIRK4): its term `h e_1 f0` of the
//! estimate, filtered, tends to `-(e_1 / gamma)` times a stiff component's distance from
//! its equilibrium (1.3% of it) instead of vanishing as SDIRK2's does, so a stiff
//! component started away from equilibrium (after an impact) holds the step down until
//! it has decayed.

mod iteration_lu;
mod kinematic;
mod tableau;

pub use tableau::{Tableau, ESDIRK4, SDIRK2};

use super::{Stats, Step, StepError, System};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use iteration_lu::IterationLu;

/// Newton stops when its estimated remaining error is below `KAPPA` of the tolerance
/// (Hairer & Wanner recommend 0.01 to 0.1; the low end, which fixed steps need, and
/// which keeps the Newton error well below the local error of adaptive ones).
const KAPPA: f64 = 1e-2;
/// A step whose slowest contraction exceeds this gets a fresh Jacobian for the next one
/// (RADAU5's `thet`, raised as they advise when the Jacobian is expensive: here it is
/// one evaluation per position and velocity, and on the satellite's 43-mode orbit 0.6
/// instead of 0.3 took 113 Jacobians instead of 182 and 18% fewer evaluations).
const THETA_REFRESH: f64 = 0.6;
/// Iterations per stage before giving up on the current matrix.
const MAX_ITER: usize = 20;

pub struct Sdirk {
    tableau: &'static Tableau,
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
    /// The non-zeros `(row, column, value)` of the kept Jacobian's G block (positions'
    /// rates in the velocities); capacity for a dense block, so refreshing allocates
    /// nothing.
    g_nonzeros: Vec<(u32, u32, f64)>,
    /// `A_q G` of the kept Jacobian (nv x nv).
    aq_g: Mat<f64>,
    /// The velocity part of a Newton solve.
    rhs_v: Mat<f64>,
    /// The stage derivatives `k_i`.
    k: Vec<Vec<f64>>,
    /// `y0 + h sum_{j<i} a_ij k_j` of the stage being solved, and the sum of its terms'
    /// magnitudes (the size its roundoff scales with).
    base: Vec<f64>,
    base_size: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    y0: Vec<f64>,
    y1: Vec<f64>,
    /// Error weights `1 / (atol + rtol |y0|)` of the current step.
    weight: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    rhs: Mat<f64>,
    /// Taken out while the stages borrow it beside `self`; always `Some` between calls.
    lu: Option<IterationLu>,
    /// A Jacobian has been computed (the first step computes one).
    have_jacobian: bool,
    /// `f0` is f(t0, y0) evaluated, not carried over from the step before.
    f0_exact: bool,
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

impl Sdirk {
    /// `tableau`'s method; step `h` (the largest step if `adaptive`); `rtol`, `atol` scale the Newton
    /// tolerance and, if `adaptive`, the local error, as they scale dopri5's.
    /// `second_order` is the system's [`System::second_order`].
    pub fn new(
        tableau: &'static Tableau,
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
            tableau,
            nq,
            nv,
            g_nonzeros: Vec::with_capacity(nq * nv),
            aq_g: Mat::zeros(nv, nv),
            rhs_v: Mat::zeros(nv, 1),
            // An adaptive run starts small and grows by up to 4x a step.
            h: if adaptive { h * 1e-3 } else { h },
            h_max: h,
            adaptive,
            est: Mat::zeros(n, 1),
            rtol,
            atol,
            gamma: tableau.gamma,
            jac: Mat::zeros(n, n),
            k: vec![v(); tableau.stages()],
            base: v(),
            base_size: v(),
            f0: v(),
            f1: v(),
            y0: v(),
            y1: v(),
            weight: v(),
            tmp: v(),
            tmp2: v(),
            rhs: Mat::zeros(n, 1),
            lu: Some(IterationLu::new(nv)),
            have_jacobian: false,
            f0_exact: false,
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
        // f0 = f1 of the step before when this step continues it unchanged (the last
        // stage ends at y1: stiffly accurate), as Newton left it, within KAPPA of the
        // tolerance; that saves one evaluation per step. A Jacobian needs the exact
        // f(t, y) as its base (`jacobian` evaluates it then), and so does a restart.
        // Unchanged: within 1e-6 of the tolerance (the caller renormalises the Euler
        // parameters after each step, a change of the order of roundoff).
        let continues = self.have_prev && {
            let mut sum = 0.0;
            for i in 0..n {
                let d = (y[i] - self.y1[i]) * self.weight[i];
                sum += d * d;
            }
            (sum / n as f64).sqrt() <= 1e-6
        };
        self.f0_exact = !continues;
        if self.f0_exact {
            if !sys.rhs(t, y, &mut self.f0) {
                return Err(StepError::Evaluation(t));
            }
            self.stats.evaluations += 1;
        } else {
            self.f0.copy_from_slice(&self.f1);
        }
        if !self.have_jacobian || self.refresh_next {
            self.jacobian(sys, t, y)?;
        }
        // A rejection within this step: its retry may not grow h.
        let mut rejected = false;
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
                        rejected = true;
                        continue;
                    }
                    return Err(e);
                }
            };
            if self.adaptive {
                let err = self.error_estimate(h);
                let q = self.tableau.embedded_order as f64;
                let fac = (0.9 * err.max(1e-10).powf(-1.0 / (q + 1.0))).clamp(0.2, 4.0);
                if err > 1.0 {
                    self.h = h * fac.min(0.9);
                    self.stats.rejected_steps += 1;
                    rejected = true;
                    continue;
                }
                // Keep h (and its LU) unless growing it is worth a refactorisation. An
                // accepted step proposes at least 0.9 h; shrinking by under 10% would
                // cost an LU (at 200 velocity unknowns, about four evaluations) on
                // every other step of an accuracy-limited run, where an occasional
                // rejection costs less (satellite orbit, 43-mode panels: 5666 LUs
                // became 2427 for 644 more rejections, 12% less time). A step cut
                // short by t_end leaves the running size alone.
                let proposal = (h * fac).min(self.h_max);
                if !rejected && h == self.h && proposal > 1.2 * h {
                    self.h = proposal;
                }
            }
            // The Jacobian has served a step: from now on it is "kept", and a slow
            // contraction asks for a new one at the next step.
            self.jac_fresh = false;
            self.refresh_next = theta > THETA_REFRESH;
            Self::solution(self.tableau, &self.y0, &self.k, h, &mut self.y1);
            y.copy_from_slice(&self.y1);
            // f1 = k_s (the last stage ends at y1: stiffly accurate).
            self.f1.copy_from_slice(&self.k[self.tableau.stages() - 1]);
            self.t0 = t;
            self.t1 = t + h;
            self.have_prev = true;
            self.stats.steps += 1;
            return Ok(());
        }
    }

    /// `y1 = y0 + h sum_j b_j k_j`.
    fn solution(tab: &Tableau, y0: &[f64], k: &[Vec<f64>], h: f64, y1: &mut [f64]) {
        y1.copy_from_slice(y0);
        for (j, kj) in k.iter().enumerate() {
            let hb = h * tab.b(j);
            if hb != 0.0 {
                for (y, &d) in y1.iter_mut().zip(kj) {
                    *y += hb * d;
                }
            }
        }
    }

    /// The filtered local error estimate `(I - h gamma J)^-1 h sum_j e_j k_j` in the
    /// RMS norm weighted by `atol + rtol max(|y0|, |y1|)`.
    fn error_estimate(&mut self, h: f64) -> f64 {
        let n = self.y0.len();
        let tab = self.tableau;
        for i in 0..n {
            self.est[(i, 0)] = 0.0;
        }
        for (j, kj) in self.k.iter().enumerate() {
            let he = h * tab.e[j];
            if he != 0.0 {
                for i in 0..n {
                    self.est[(i, 0)] += he * kj[i];
                }
            }
        }
        let hg = h * self.gamma;
        let lu = self.lu.as_mut().expect("iteration matrix");
        Self::solve(
            lu,
            &self.jac,
            &self.g_nonzeros,
            (self.nq, self.nv),
            hg,
            &mut self.est,
            &mut self.rhs_v,
        );
        // The candidate y1 (in scratch: `y1` still ends the previous step, which the
        // predictor of a retried step needs).
        Self::solution(tab, &self.y0, &self.k, h, &mut self.tmp);
        let mut sum = 0.0;
        for i in 0..n {
            let sc = self.atol + self.rtol * self.y0[i].abs().max(self.tmp[i].abs());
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

    /// All stages; the slowest stage's contraction. Each stage's Newton iteration starts from a
    /// predictor: the previous step's Hermite polynomial, differentiated and extrapolated
    /// to the stage time (for the first stage; later ones add the predicted change since
    /// the stage before to its converged value). Without a previous step, `f0` and the
    /// stage before.
    fn stages(&mut self, sys: &mut dyn System, t: f64, h: f64) -> Result<f64, StepError> {
        let mut lu = self.lu.take().expect("iteration matrix");
        let tab = self.tableau;
        let n = self.y0.len();
        let (hp, t0p) = (self.t1 - self.t0, self.t0);
        let slope = |s: f64| {
            (
                (6.0 * s * s - 6.0 * s) / hp,
                3.0 * s * s - 4.0 * s + 1.0,
                3.0 * s * s - 2.0 * s,
            )
        };
        let mut theta_max = 0.0f64;
        let mut result = Ok(());
        let mut prev_slope = (0.0, 0.0, 0.0);
        for i in 0..tab.stages() {
            let si = slope((t + tab.c[i] * h - t0p) / hp);
            let (done, rest) = self.k.split_at_mut(i);
            let ki = &mut rest[0];
            if i == 0 && tab.explicit_first {
                ki.copy_from_slice(&self.f0);
                prev_slope = si;
                continue;
            }
            if i == 0 {
                if self.have_prev {
                    for r in 0..n {
                        let dy = self.py0[r] - self.y1[r];
                        ki[r] = si.0 * dy + si.1 * self.pf0[r] + si.2 * self.f1[r];
                    }
                } else {
                    ki.copy_from_slice(&self.f0);
                }
            } else {
                ki.copy_from_slice(&done[i - 1]);
                if self.have_prev {
                    let (da, db, dc) = (
                        si.0 - prev_slope.0,
                        si.1 - prev_slope.1,
                        si.2 - prev_slope.2,
                    );
                    for r in 0..n {
                        let dy = self.py0[r] - self.y1[r];
                        ki[r] += da * dy + db * self.pf0[r] + dc * self.f1[r];
                    }
                }
            }
            prev_slope = si;
            self.base.copy_from_slice(&self.y0);
            for (r, m) in self.base_size.iter_mut().enumerate() {
                *m = self.y0[r].abs();
            }
            for (j, kj) in done.iter().enumerate() {
                let ha = h * tab.a[i][j];
                if ha != 0.0 {
                    for r in 0..n {
                        self.base[r] += ha * kj[r];
                        self.base_size[r] += (ha * kj[r]).abs();
                    }
                }
            }
            match self.newton(sys, &mut lu, t + tab.c[i] * h, h, i) {
                Ok(theta) => theta_max = theta_max.max(theta),
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        self.lu = Some(lu);
        result.map(|()| theta_max)
    }

    /// The Jacobian at (t, y): the system's own ([`System::jacobian`], which leaves
    /// f0 = f(t, y) exact too) or forward differences.
    fn jacobian(&mut self, sys: &mut dyn System, t: f64, y: &[f64]) -> Result<(), StepError> {
        let (nq, nv) = (self.nq, self.nv);
        match sys.jacobian(t, y, &mut self.f0, &mut self.jac) {
            Some(Ok(evaluations)) => {
                self.stats.evaluations += evaluations;
                self.f0_exact = true;
            }
            Some(Err(())) => return Err(StepError::Evaluation(t)),
            None => self.differenced_jacobian(sys, t, y)?,
        }
        self.stats.jacobians += 1;
        kinematic::kinematic_block(&self.jac, (nq, nv), &mut self.g_nonzeros, &mut self.aq_g);
        self.jac_fresh = true;
        self.have_jacobian = true;
        self.lu_h = 0.0;
        Ok(())
    }

    /// The forward-difference Jacobian at (t, y), from f0 = f(t, y) (evaluated first if
    /// it was carried over): `nq + nv + 1` evaluations at most.
    fn differenced_jacobian(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &[f64],
    ) -> Result<(), StepError> {
        let n = y.len();
        let (nq, nv) = (self.nq, self.nv);
        if !self.f0_exact {
            if !sys.rhs(t, y, &mut self.f0) {
                return Err(StepError::Evaluation(t));
            }
            self.stats.evaluations += 1;
            self.f0_exact = true;
        }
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
        Ok(())
    }

    /// LU of the iteration matrix `I - h gamma A_v - (h gamma)^2 A_q G` (of
    /// `I - h gamma J` for a first-order system).
    fn factor(&mut self, h: f64) {
        let (nq, nv) = (self.nq, self.nv);
        let hg = h * self.gamma;
        let lu = self.lu.as_mut().expect("iteration matrix");
        for c in 0..nv {
            for r in 0..nv {
                let id = if r == c { 1.0 } else { 0.0 };
                lu.factors[(r, c)] =
                    id - hg * self.jac[(nq + r, nq + c)] - hg * hg * self.aq_g[(r, c)];
            }
        }
        lu.factor();
        self.stats.factorizations += 1;
        self.lu_h = h;
    }

    /// `rhs <- (I - h gamma J)^-1 rhs` (reduced to the velocities, see the module doc).
    fn solve(
        lu: &mut IterationLu,
        jac: &Mat<f64>,
        g_nonzeros: &[(u32, u32, f64)],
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
        // dk_q = r_q + h gamma G dk_v, G from its non-zeros.
        for &(r, c, g) in g_nonzeros {
            let dv = rhs[(nq + c as usize, 0)];
            rhs[(r as usize, 0)] += hg * g * dv;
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

    /// Simplified Newton for stage `i` (stage value `base + h gamma k_i`); returns its
    /// contraction rate (RADAU5's: the geometric mean of the last two ratios).
    fn newton(
        &mut self,
        sys: &mut dyn System,
        lu: &mut IterationLu,
        ts: f64,
        h: f64,
        i: usize,
    ) -> Result<f64, StepError> {
        let n = self.y0.len();
        let hg = h * self.gamma;
        let mut eta = self.eta.max(f64::EPSILON).powf(0.8);
        let mut prev = f64::INFINITY;
        let mut prev_ratio = f64::INFINITY;
        let mut theta = 0.0f64;
        for it in 0..MAX_ITER {
            // Stage value and residual F(k) = k - f(ts, base + h gamma k).
            for r in 0..n {
                self.tmp[r] = self.base[r] + hg * self.k[i][r];
            }
            if !sys.rhs(ts, &self.tmp, &mut self.tmp2) {
                return Err(StepError::Evaluation(ts));
            }
            self.stats.evaluations += 1;
            for r in 0..n {
                self.rhs[(r, 0)] = self.tmp2[r] - self.k[i][r];
            }
            // (I - h gamma J) dk = f - k
            Self::solve(
                lu,
                &self.jac,
                &self.g_nonzeros,
                (self.nq, self.nv),
                hg,
                &mut self.rhs,
                &mut self.rhs_v,
            );
            // The size of the stage-state update h gamma dk in the error norm (RMS of
            // the weighted components, as dopri5 measures its error).
            let (mut sum, mut size) = (0.0, 0.0);
            for r in 0..n {
                let d = hg * self.rhs[(r, 0)] * self.weight[r];
                sum += d * d;
                let m = (self.base_size[r] + (hg * self.k[i][r]).abs()) * self.weight[r];
                size += m * m;
            }
            let norm = (sum / n as f64).sqrt();
            if !norm.is_finite() {
                return Err(StepError::Newton(ts));
            }
            for r in 0..n {
                self.k[i][r] += self.rhs[(r, 0)];
            }
            // Below the roundoff floor of the weighted update, the contraction is noise:
            // converged. The floor is eps times the stage value's size, which is about
            // |y| (at most 1 / rtol weighted) unless a stiff component's large
            // derivatives cancel in the stage sum (an explicit first stage far from
            // equilibrium), then h |a_ij k_j|.
            let size = (size / n as f64).sqrt();
            let relative = if self.rtol > 0.0 {
                1.0 / self.rtol
            } else {
                0.0
            };
            let floor = 10.0 * f64::EPSILON * relative.max(size);
            if norm <= floor {
                return Ok(theta);
            }
            if it > 0 {
                let ratio = norm / prev;
                // The contraction this stage reports (RADAU5's): the last ratio, or the
                // geometric mean of the last two. A kink crossed once inside the
                // iteration (an RSDA table breakpoint, a latch) gives one large ratio
                // and is forgotten; a stale Jacobian keeps every ratio large.
                theta = if prev_ratio.is_finite() {
                    (ratio * prev_ratio).sqrt()
                } else {
                    ratio
                };
                prev_ratio = ratio;
                // Diverging: an adaptive step retries smaller. A fixed step cannot, and
                // across a kink of the forces (a spring latch engaging) the iteration
                // can grow once and then settle, so it goes on to MAX_ITER.
                if theta >= 1.0 && self.adaptive {
                    return Err(StepError::Newton(ts));
                }
                let th = theta.min(0.99);
                eta = th / (1.0 - th);
            }
            if eta * norm <= KAPPA {
                self.eta = eta;
                return Ok(theta);
            }
            prev = norm;
        }
        Err(StepError::Newton(ts))
    }
}

impl Step for Sdirk {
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

    fn run(sys: &mut dyn System, s: &mut Sdirk, y: &mut [f64], t_end: f64) {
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
        let mut s = Sdirk::new(&SDIRK2, 1, 0.5, rtol, atol, true, None);
        let mut y = [0.0];
        let t_end = 2.0 * std::f64::consts::PI;
        run(&mut ProtheroRobinson, &mut s, &mut y, t_end);
        assert!((y[0] - t_end.sin()).abs() < 1e-6, "y = {}", y[0]);
        assert!(s.stats.steps < 2000, "{} steps", s.stats.steps);
    }

    #[test]
    fn the_velocity_reduced_newton_solve_equals_the_full_one() {
        // The same stiff second-order system with and without the (q, v, x) split, for
        // both tableaus: the reduced iteration matrix must give the same solution to
        // within the Newton tolerance, and both the closed form (slow oscillator,
        // quadrature) to within the error tolerance, while the stiff one (omega h ~ 100)
        // decays.
        for tab in [&SDIRK2, &ESDIRK4] {
            let mut results = Vec::new();
            for split in [false, true] {
                let mut sys = TwoOscillators { split };
                let mut s = Sdirk::new(tab, 5, 0.05, 1e-7, 1e-9, true, sys.second_order());
                let mut y = [1.0, 1.0, 0.0, 0.0, 0.0];
                run(&mut sys, &mut s, &mut y, 5.0);
                let name = tab.name;
                assert!(
                    (y[0] - 5f64.cos()).abs() < 2e-5,
                    "{name} split {split}: q0 {}",
                    y[0]
                );
                let x = 2.5 - (10f64).sin() / 4.0;
                assert!(
                    (y[4] - x).abs() < 2e-5,
                    "{name} split {split}: x {} vs {x}",
                    y[4]
                );
                assert!(
                    y[1].abs() < 1e-9 && y[3].abs() < 1e-5,
                    "{name}: stiff part {y:?}"
                );
                results.push(y);
            }
            for k in 0..5 {
                assert!(
                    (results[0][k] - results[1][k]).abs() < 1e-7,
                    "{}: component {k}: {:?} vs {:?}",
                    tab.name,
                    results[0],
                    results[1]
                );
            }
        }
    }

    /// `sum_j w_j prod` over the Butcher-tree elementary weights up to order 4, for
    /// weights `w` (b or bhat) against their exact values 1/gamma(tree).
    fn order_conditions(tab: &Tableau, w: &[f64], order: usize) -> Vec<(String, f64)> {
        let s = tab.stages();
        let c = tab.c;
        let a = |i: usize, j: usize| tab.a_ij(i, j);
        let ac = |i: usize| (0..s).map(|j| a(i, j) * c[j]).sum::<f64>();
        let ac2 = |i: usize| (0..s).map(|j| a(i, j) * c[j] * c[j]).sum::<f64>();
        let aac = |i: usize| (0..s).map(|j| a(i, j) * ac(j)).sum::<f64>();
        let sum = |f: &dyn Fn(usize) -> f64| (0..s).map(|i| w[i] * f(i)).sum::<f64>();
        let mut out = vec![("b".to_string(), sum(&|_| 1.0) - 1.0)];
        if order >= 2 {
            out.push(("bc".into(), sum(&|i| c[i]) - 0.5));
        }
        if order >= 3 {
            out.push(("bc2".into(), sum(&|i| c[i] * c[i]) - 1.0 / 3.0));
            out.push(("bAc".into(), sum(&|i| ac(i)) - 1.0 / 6.0));
        }
        if order >= 4 {
            out.push(("bc3".into(), sum(&|i| c[i].powi(3)) - 0.25));
            out.push(("bcAc".into(), sum(&|i| c[i] * ac(i)) - 0.125));
            out.push(("bAc2".into(), sum(&|i| ac2(i)) - 1.0 / 12.0));
            out.push(("bAAc".into(), sum(&|i| aac(i)) - 1.0 / 24.0));
        }
        out
    }

    #[test]
    fn the_tableaus_satisfy_their_order_conditions() {
        // Reference: the Runge-Kutta order conditions (Butcher trees up to order 4) for
        // b at the method's order and bhat = b - e at the embedded order, and
        // c_i = sum_j a_ij; to roundoff of the published rationals.
        for tab in [&SDIRK2, &ESDIRK4] {
            let s = tab.stages();
            assert_eq!(tab.a.len(), s);
            assert_eq!(tab.e.len(), s);
            for i in 0..s {
                let row: f64 = (0..s).map(|j| tab.a_ij(i, j)).sum();
                assert!((row - tab.c[i]).abs() < 1e-14, "{} row {i}", tab.name);
            }
            let b: Vec<f64> = (0..s).map(|j| tab.b(j)).collect();
            let bhat: Vec<f64> = (0..s).map(|j| b[j] - tab.e[j]).collect();
            for (w, p, what) in [(&b, tab.order, "b"), (&bhat, tab.embedded_order, "bhat")] {
                for (cond, r) in order_conditions(tab, w, p) {
                    assert!(
                        r.abs() < 1e-14,
                        "{} {what} {cond}: residual {r:e}",
                        tab.name
                    );
                }
            }
            // The embedding is of exactly its order: it fails the next condition.
            let next = order_conditions(tab, &bhat, tab.embedded_order + 1);
            assert!(next.iter().any(|(_, r)| r.abs() > 1e-6), "{}", tab.name);
            // A- and L-stability of the stability function R(z) = 1 + z b^T (I - z A)^-1 1
            // (Hairer & Wanner IV.3): |R| <= 1 on the imaginary axis, R -> 0 at -inf.
            let r = |z: faer::c64| {
                // (I - z A) x = 1 by forward substitution (A is lower triangular).
                let mut x = vec![faer::c64::new(0.0, 0.0); s];
                for i in 0..s {
                    let mut rhs = faer::c64::new(1.0, 0.0);
                    for (j, xj) in x.iter().enumerate().take(i) {
                        rhs += z * tab.a_ij(i, j) * xj;
                    }
                    x[i] = rhs / (1.0 - z * tab.a_ij(i, i));
                }
                1.0 + z * (0..s).map(|j| b[j] * x[j]).sum::<faer::c64>()
            };
            for k in 0..=200 {
                let y = 10f64.powf(-3.0 + 0.05 * k as f64);
                let m = r(faer::c64::new(0.0, y)).norm();
                assert!(m <= 1.0 + 1e-12, "{}: |R({y} i)| = {m}", tab.name);
            }
            let far = r(faer::c64::new(-1e8, 0.0)).norm();
            assert!(far < 1e-6, "{}: |R(-1e8)| = {far:e}", tab.name);
        }
    }

    #[test]
    fn esdirk4_adaptive_steps_follow_the_accuracy_not_the_stiffness() {
        // As for sdirk2, and in fewer steps at the same tolerance (order 4), with the
        // step bounded by nothing but the error estimate.
        let (rtol, atol) = (1e-8, 1e-10);
        let t_end = 2.0 * std::f64::consts::PI;
        let mut steps = Vec::new();
        for tab in [&SDIRK2, &ESDIRK4] {
            let mut s = Sdirk::new(tab, 1, t_end, rtol, atol, true, None);
            let mut y = [0.0];
            run(&mut ProtheroRobinson, &mut s, &mut y, t_end);
            assert!(
                (y[0] - t_end.sin()).abs() < 1e-7,
                "{}: y = {}",
                tab.name,
                y[0]
            );
            steps.push(s.stats.steps);
        }
        assert!(steps[1] * 3 < steps[0], "steps sdirk2, esdirk4: {steps:?}");
    }

    /// `y' = -y`.
    struct Decay;
    impl System for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> bool {
            dy[0] = -y[0];
            true
        }
    }

    #[test]
    fn a_state_changed_between_steps_gets_a_fresh_derivative() {
        // f0 is carried over from the step before only while the state continues it.
        // Changed by the caller (a projection, an event), the next step must start from
        // f of the new state: it then equals a fresh integrator's step from there, and
        // the exact 5 e^-0.1 to the method's local error. Carrying f1 over would make
        // esdirk4's explicit first stage 5x off.
        for tab in [&SDIRK2, &ESDIRK4] {
            let mut a = Sdirk::new(tab, 1, 0.1, 1e-10, 1e-12, false, None);
            let mut y = [1.0];
            a.step(&mut Decay, 0.0, &mut y, 1.0).unwrap();
            y[0] = 5.0;
            a.step(&mut Decay, 0.1, &mut y, 1.0).unwrap();
            let mut c = Sdirk::new(tab, 1, 0.1, 1e-10, 1e-12, false, None);
            let mut z = [5.0];
            c.step(&mut Decay, 0.1, &mut z, 1.0).unwrap();
            assert!(
                (y[0] - z[0]).abs() < 1e-9,
                "{}: {} vs {}",
                tab.name,
                y[0],
                z[0]
            );
            let exact = 5.0 * (-0.1f64).exp();
            assert!(
                (y[0] - exact).abs() < 1e-3 * exact,
                "{}: {}",
                tab.name,
                y[0]
            );
        }
    }

    #[test]
    fn the_fixed_step_methods_have_their_order() {
        // Halving h divides the error of the slow oscillator at t = 2 by 2^p: 4 for
        // sdirk2, 16 for esdirk4, the stiff component riding along at omega h >> 1
        // (L-stability).
        for (tab, h, ratios) in [(&SDIRK2, 0.02, 3.6..4.4), (&ESDIRK4, 0.1, 14.0..18.0)] {
            let err = |h: f64| {
                let mut sys = TwoOscillators { split: true };
                let mut s = Sdirk::new(tab, 5, h, 1e-10, 1e-12, false, sys.second_order());
                let mut y = [1.0, 1.0, 0.0, 0.0, 0.0];
                run(&mut sys, &mut s, &mut y, 2.0);
                (y[0] - 2f64.cos()).abs()
            };
            let (e1, e2) = (err(h), err(h / 2.0));
            let ratio = e1 / e2;
            assert!(
                ratios.contains(&ratio),
                "{}: {e1:e} / {e2:e} = {ratio}",
                tab.name
            );
        }
    }
}
