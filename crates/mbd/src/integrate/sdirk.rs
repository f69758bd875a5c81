//! 2-stage L-stable SDIRK, order 2 (Alexander, *SIAM J. Numer. Anal.* 14, 1977):
//! `gamma = 1 - 1/sqrt(2)`, `k1 = f(y + h gamma k1)`, `k2 = f(y + h (1 - gamma) k1 + h gamma k2)`,
//! `y1 = y + h (1 - gamma) k1 + h gamma k2`. Fixed step; the Jacobian is formed by forward
//! differences and `I - h gamma J` is LU-factored (faer) for both stages' simplified
//! Newton iterations, reused for up to 20 steps (refreshed at once when Newton fails). Dense output: cubic Hermite from y0, f0, y1, f1.

use super::{Stats, Step, StepError, System};
use faer::linalg::solvers::PartialPivLu;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// Steps between refreshes of the iteration matrix.
const REFRESH: usize = 20;

pub struct Sdirk2 {
    pub h: f64,
    pub newton_tol: f64,
    gamma: f64,
    jac: Mat<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    y0: Vec<f64>,
    y1: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    rhs: Mat<f64>,
    lu: Option<PartialPivLu<f64>>,
    lu_h: f64,
    lu_age: usize,
    t0: f64,
    t1: f64,
    pub stats: Stats,
}

impl Sdirk2 {
    pub fn new(n: usize, h: f64) -> Self {
        let v = || vec![0.0; n];
        Self {
            h,
            newton_tol: 1e-10,
            gamma: 1.0 - std::f64::consts::FRAC_1_SQRT_2,
            jac: Mat::zeros(n, n),
            k1: v(),
            k2: v(),
            f0: v(),
            f1: v(),
            y0: v(),
            y1: v(),
            tmp: v(),
            tmp2: v(),
            rhs: Mat::zeros(n, 1),
            lu: None,
            lu_h: 0.0,
            lu_age: 0,
            t0: 0.0,
            t1: 0.0,
            stats: Stats::default(),
        }
    }

    /// One step of size `min(h, t_end - t)`; `y` becomes y1.
    pub fn step(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> Result<(), StepError> {
        let n = y.len();
        let h = self.h.min(t_end - t);
        if h <= 0.0 {
            return Err(StepError::StepTooSmall(t));
        }
        self.y0.copy_from_slice(y);
        if !sys.rhs(t, y, &mut self.f0) {
            return Err(StepError::Evaluation(t));
        }
        self.stats.evaluations += 1;
        // The iteration matrix I - h gamma J is kept across steps (simplified Newton):
        // refreshed when h changes, every REFRESH steps, or when Newton fails with a stale
        // one. A finite-difference Jacobian costs n + 1 evaluations and an n x n LU.
        let hg = h * self.gamma;
        let mut fresh = false;
        if self.lu.is_none() || self.lu_h != h || self.lu_age >= REFRESH {
            self.refresh(sys, t, y, h)?;
            fresh = true;
        }
        // Stage 1: k1 = f(t + gamma h, y + h gamma k1), start from f0.
        self.k1.copy_from_slice(&self.f0);
        let lu = self.lu.take().expect("iteration matrix");
        let mut r = self.newton(sys, &lu, t + hg, h, true);
        self.lu = Some(lu);
        if r.is_err() && !fresh {
            self.refresh(sys, t, y, h)?;
            fresh = true;
            self.k1.copy_from_slice(&self.f0);
            let lu = self.lu.take().expect("iteration matrix");
            r = self.newton(sys, &lu, t + hg, h, true);
            self.lu = Some(lu);
        }
        r?;
        self.lu_age += 1;
        // Stage 2.
        self.k2.copy_from_slice(&self.k1);
        let lu = self.lu.take().expect("iteration matrix");
        let mut r = self.newton(sys, &lu, t + h, h, false);
        self.lu = Some(lu);
        if r.is_err() && !fresh {
            // Redo the whole step with a fresh iteration matrix.
            self.refresh(sys, t, y, h)?;
            self.k1.copy_from_slice(&self.f0);
            let lu = self.lu.take().expect("iteration matrix");
            self.newton(sys, &lu, t + hg, h, true)?;
            self.k2.copy_from_slice(&self.k1);
            r = self.newton(sys, &lu, t + h, h, false);
            self.lu = Some(lu);
        }
        r?;
        for i in 0..n {
            self.y1[i] =
                self.y0[i] + h * ((1.0 - self.gamma) * self.k1[i] + self.gamma * self.k2[i]);
        }
        y.copy_from_slice(&self.y1);
        // f1 = k2 (the stage ends at y1: stiffly accurate).
        self.f1.copy_from_slice(&self.k2);
        self.t0 = t;
        self.t1 = t + h;
        self.stats.steps += 1;
        Ok(())
    }

    /// f0 at (t, y), the forward-difference Jacobian and the LU of `I - h gamma J`.
    fn refresh(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &[f64],
        h: f64,
    ) -> Result<(), StepError> {
        let n = y.len();
        for c in 0..n {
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
        self.stats.evaluations += n;
        self.stats.jacobians += 1;
        let hg = h * self.gamma;
        let iter = Mat::<f64>::from_fn(
            n,
            n,
            |r, c| if r == c { 1.0 } else { 0.0 } - hg * self.jac[(r, c)],
        );
        self.lu = Some(PartialPivLu::new(iter.as_ref()));
        self.lu_h = h;
        self.lu_age = 0;
        Ok(())
    }

    fn newton(
        &mut self,
        sys: &mut dyn System,
        lu: &PartialPivLu<f64>,
        ts: f64,
        h: f64,
        first: bool,
    ) -> Result<(), StepError> {
        let n = self.y0.len();
        let g = self.gamma;
        for _ in 0..20 {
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
            let mut norm = 0.0f64;
            let mut scale = 0.0f64;
            for i in 0..n {
                let k = if first { self.k1[i] } else { self.k2[i] };
                self.rhs[(i, 0)] = self.tmp2[i] - k;
                norm = norm.max(self.rhs[(i, 0)].abs());
                scale = scale.max(k.abs());
            }
            if norm <= self.newton_tol * scale.max(1.0) {
                return Ok(());
            }
            // (I - h gamma J) dk = f - k
            let dk = lu.solve(self.rhs.as_ref());
            // Converged when the stage state moves by less than 1e-12 of its size: the
            // residual of a stiff force has a roundoff floor (k x differences) above any
            // fixed residual tolerance.
            let ymax = self.y0.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let step = (0..n)
                .map(|i| (h * g * dk[(i, 0)]).abs())
                .fold(0.0, f64::max);
            for i in 0..n {
                if first {
                    self.k1[i] += dk[(i, 0)];
                } else {
                    self.k2[i] += dk[(i, 0)];
                }
            }
            if step <= 1e-12 * ymax {
                return Ok(());
            }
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
