//! Dormand-Prince 5(4) with dense output (coefficients of Hairer's DOPRI5).

use super::{Stats, Step, StepError, System};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The integrator with its buffers (no allocation per step).
pub struct Dopri5 {
    pub rtol: f64,
    pub atol: f64,
    pub max_step: f64,
    pub h: f64,
    k: [Vec<f64>; 7],
    ytmp: Vec<f64>,
    y1: Vec<f64>,
    cont: [Vec<f64>; 5],
    t0: f64,
    t1: f64,
    fsal_valid: bool,
    pub stats: Stats,
}

impl Dopri5 {
    pub fn new(n: usize, rtol: f64, atol: f64, max_step: f64) -> Self {
        let v = || vec![0.0; n];
        Self {
            rtol,
            atol,
            max_step,
            h: 0.0,
            k: [v(), v(), v(), v(), v(), v(), v()],
            ytmp: v(),
            y1: v(),
            cont: [v(), v(), v(), v(), v()],
            t0: 0.0,
            t1: 0.0,
            fsal_valid: false,
            stats: Stats::default(),
        }
    }

    /// Forget the FSAL derivative (after a discontinuity: event, velocity jump).
    pub fn reset(&mut self) {
        self.fsal_valid = false;
    }

    fn initial_step(&mut self, sys: &mut dyn System, t: f64, y: &[f64]) -> Result<f64, StepError> {
        // Hairer's starting step heuristic.
        let n = y.len();
        let sc = |i: usize, y: &[f64]| self.atol + self.rtol * y[i].abs();
        let d0 = (0..n)
            .map(|i| (y[i] / sc(i, y)).powi(2))
            .sum::<f64>()
            .sqrt()
            / (n as f64).sqrt();
        let d1 = (0..n)
            .map(|i| (self.k[0][i] / sc(i, y)).powi(2))
            .sum::<f64>()
            .sqrt()
            / (n as f64).sqrt();
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(self.max_step);
        for i in 0..n {
            self.ytmp[i] = y[i] + h0 * self.k[0][i];
        }
        let (ytmp, k1) = (&self.ytmp, &mut self.k[1]);
        if !sys.rhs(t + h0, ytmp, k1) {
            return Err(StepError::Evaluation(t));
        }
        self.stats.evaluations += 1;
        let d2 = (0..n)
            .map(|i| ((self.k[1][i] - self.k[0][i]) / sc(i, y)).powi(2))
            .sum::<f64>()
            .sqrt()
            / (n as f64).sqrt()
            / h0;
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(0.2)
        };
        Ok((100.0 * h0).min(h1).min(self.max_step))
    }

    /// One accepted step from (t, y), not beyond `t_end`. On return `y` holds y1.
    pub fn step(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> Result<(), StepError> {
        let n = y.len();
        if !self.fsal_valid {
            if !sys.rhs(t, y, &mut self.k[0]) {
                return Err(StepError::Evaluation(t));
            }
            self.stats.evaluations += 1;
            self.fsal_valid = true;
            if self.h <= 0.0 {
                self.h = self.initial_step(sys, t, y)?;
            }
        }
        loop {
            let mut h = self.h.min(self.max_step);
            let mut last = false;
            if t + h >= t_end - 1e-12 * t_end.abs().max(1.0) {
                h = t_end - t;
                last = true;
            }
            if h < 1e-14 * t.abs().max(1.0) {
                return Err(StepError::StepTooSmall(t));
            }
            let stages: [(f64, &[f64]); 5] = [
                (C2, &[A21]),
                (C3, &[A31, A32]),
                (C4, &[A41, A42, A43]),
                (C5, &[A51, A52, A53, A54]),
                (1.0, &[A61, A62, A63, A64, A65]),
            ];
            for (s, (c, a)) in stages.iter().enumerate() {
                for i in 0..n {
                    let mut acc = 0.0;
                    for (j, aj) in a.iter().enumerate() {
                        acc += aj * self.k[j][i];
                    }
                    self.ytmp[i] = y[i] + h * acc;
                }
                let (ytmp, k) = (&self.ytmp, &mut self.k[s + 1]);
                if !sys.rhs(t + c * h, ytmp, k) {
                    return Err(StepError::Evaluation(t + c * h));
                }
            }
            for i in 0..n {
                self.y1[i] = y[i]
                    + h * (A71 * self.k[0][i]
                        + A73 * self.k[2][i]
                        + A74 * self.k[3][i]
                        + A75 * self.k[4][i]
                        + A76 * self.k[5][i]);
            }
            {
                let (y1, k6) = (&self.y1, &mut self.k[6]);
                if !sys.rhs(t + h, y1, k6) {
                    return Err(StepError::Evaluation(t + h));
                }
            }
            self.stats.evaluations += 6;
            let mut err = 0.0;
            for i in 0..n {
                let e = h
                    * (E1 * self.k[0][i]
                        + E3 * self.k[2][i]
                        + E4 * self.k[3][i]
                        + E5 * self.k[4][i]
                        + E6 * self.k[5][i]
                        + E7 * self.k[6][i]);
                let sc = self.atol + self.rtol * y[i].abs().max(self.y1[i].abs());
                err += (e / sc).powi(2);
            }
            let err = (err / n as f64).sqrt();
            let fac = (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
            if err <= 1.0 {
                // Dense output coefficients.
                for i in 0..n {
                    let ydiff = self.y1[i] - y[i];
                    let bspl = h * self.k[0][i] - ydiff;
                    self.cont[0][i] = y[i];
                    self.cont[1][i] = ydiff;
                    self.cont[2][i] = bspl;
                    self.cont[3][i] = ydiff - h * self.k[6][i] - bspl;
                    self.cont[4][i] = h
                        * (D1 * self.k[0][i]
                            + D3 * self.k[2][i]
                            + D4 * self.k[3][i]
                            + D5 * self.k[4][i]
                            + D6 * self.k[5][i]
                            + D7 * self.k[6][i]);
                }
                self.t0 = t;
                self.t1 = if last { t_end } else { t + h };
                y.copy_from_slice(&self.y1);
                self.k.swap(0, 6); // FSAL
                self.stats.steps += 1;
                self.h = if last { self.h } else { h * fac };
                return Ok(());
            }
            self.stats.rejected_steps += 1;
            self.h = h * fac.min(1.0);
        }
    }

    /// Replaces the end state (after a projection) and invalidates FSAL.
    pub fn set_state_changed(&mut self) {
        self.fsal_valid = false;
    }
}

impl Step for Dopri5 {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        let h = self.t1 - self.t0;
        let s = if h > 0.0 { (t - self.t0) / h } else { 1.0 };
        let s1 = 1.0 - s;
        for i in 0..out.len() {
            out[i] = self.cont[0][i]
                + s * (self.cont[1][i]
                    + s1 * (self.cont[2][i] + s * (self.cont[3][i] + s1 * self.cont[4][i])));
        }
    }
    fn y1(&self) -> &[f64] {
        &self.y1
    }
}

/// The stability function `R(z) = 1 + z b^T (I - z A)^-1 1` of the 5th-order solution: a
/// step multiplies a linear mode `y' = lambda y` by `R(h lambda)`.
pub fn stability_function(z: nalgebra::Complex<f64>) -> nalgebra::Complex<f64> {
    let a: [&[f64]; 6] = [
        &[],
        &[A21],
        &[A31, A32],
        &[A41, A42, A43],
        &[A51, A52, A53, A54],
        &[A61, A62, A63, A64, A65],
    ];
    let mut g = [nalgebra::Complex::new(0.0, 0.0); 6];
    for (i, row) in a.iter().enumerate() {
        let mut acc = nalgebra::Complex::new(1.0, 0.0);
        for (j, aj) in row.iter().enumerate() {
            acc += z * *aj * g[j];
        }
        g[i] = acc;
    }
    let b = [A71, 0.0, A73, A74, A75, A76];
    let mut acc = nalgebra::Complex::new(1.0, 0.0);
    for (bi, gi) in b.iter().zip(g) {
        acc += z * *bi * gi;
    }
    acc
}

/// The largest `h omega` at which a mode of frequency omega and damping ratio zeta
/// (`lambda = omega (-zeta + i sqrt(1 - zeta^2))`) is not amplified, `|R(h lambda)| <= 1`.
///
/// DOPRI5's stability region only grazes the imaginary axis: an undamped mode is
/// amplified once `h omega` passes about 0.99 (by 3% a step at 2), well inside the range
/// where the embedded error estimate still accepts steps at loose tolerances. The first
/// crossing along the ray, by marching in steps of 0.01 and bisecting.
pub fn stable_h_omega(zeta: f64) -> f64 {
    let zeta = zeta.clamp(0.0, 1.0);
    let dir = nalgebra::Complex::new(-zeta, (1.0 - zeta * zeta).sqrt());
    let amplifies = |x: f64| stability_function(dir * x).norm() > 1.0 + 1e-13;
    let mut lo = 0.0;
    while lo < 3.4 && !amplifies(lo + 0.01) {
        lo += 0.01;
    }
    let mut hi = lo + 0.01;
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if amplifies(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Oscillator;
    impl System for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> bool {
            dy[0] = y[1];
            dy[1] = -y[0];
            true
        }
    }

    #[test]
    fn harmonic_oscillator_and_dense_output() {
        // y = (cos t, -sin t): global error within the tolerance, dense output 4th order.
        let mut d = Dopri5::new(2, 1e-10, 1e-12, 1.0);
        let mut y = [1.0, 0.0];
        let mut t = 0.0;
        let mut worst_dense = 0.0f64;
        let mut out = [0.0; 2];
        while t < 10.0 {
            d.step(&mut Oscillator, t, &mut y, 10.0).unwrap();
            for k in 1..4 {
                let tm = d.t0() + (d.t1() - d.t0()) * k as f64 / 4.0;
                d.interpolate(tm, &mut out);
                worst_dense = worst_dense
                    .max((out[0] - tm.cos()).abs())
                    .max((out[1] + tm.sin()).abs());
            }
            t = d.t1();
        }
        assert!(
            (y[0] - 10f64.cos()).abs() < 1e-8 && (y[1] + 10f64.sin()).abs() < 1e-8,
            "{y:?}"
        );
        assert!(worst_dense < 1e-8, "dense output error {worst_dense}");
    }

    #[test]
    fn stability_function_and_its_imaginary_axis_boundary() {
        use nalgebra::Complex;
        // R(z) agrees with exp(z) to 5th order: |R - e^z| ~ z^6 / 6! for small z, and
        // R(-3.3) is inside the real-axis stability interval (Hairer & Wanner II.IV.2,
        // Fig. 2.1: DOPRI5's interval is [-3.3, 0]).
        let z = Complex::new(-0.05, 0.03);
        assert!((stability_function(z) - z.exp()).norm() < 1e-9);
        assert!(stability_function(Complex::new(-3.2, 0.0)).norm() < 1.0);
        assert!(stability_function(Complex::new(-3.4, 0.0)).norm() > 1.0);
        // On the imaginary axis the region ends near 1 (|R(iy)| - 1 changes sign there),
        // and damping widens it.
        let undamped = stable_h_omega(0.0);
        assert!((0.9..1.0).contains(&undamped), "{undamped}");
        let r = |y: f64| stability_function(Complex::new(0.0, y)).norm();
        assert!(r(undamped * 0.999) <= 1.0 && r(undamped * 1.01) > 1.0);
        assert!(stable_h_omega(0.05) > undamped);
    }
}
