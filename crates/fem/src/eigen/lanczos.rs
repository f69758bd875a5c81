//! Thick-restart block Lanczos for the largest eigenvalues of a symmetric positive
//! semi-definite operator C (here `L^-1 P M P^T L^-T`, whose largest eigenvalues
//! `theta = 1/(lambda - sigma)` are the modes nearest above the shift).
//!
//! - Blocks of `b` vectors: a block Krylov space holds up to `b` copies of a repeated
//!   eigenvalue from the start, which single-vector Lanczos only finds by roundoff (the
//!   failure DESIGN.md 3 records for faer's own Krylov solvers).
//! - Full re-orthogonalisation (classical Gram-Schmidt twice, "twice is enough", Giraud et
//!   al. 2005), and the projected matrix `H = V^T C V` is kept explicitly, so no loss of
//!   orthogonality can create ghost copies.
//! - Thick restart (Wu & Simon, *SIAM J. Matrix Anal. Appl.* 22, 2000; block form as in
//!   Zhou & Saad 2008): the best `k` Ritz vectors and the residual block are kept; the
//!   restarted space is still a Krylov space, so convergence continues.
//!
//! Ritz pair (theta, y) residual: `||C y - theta y|| = ||R s_last||`, with R the coupling of
//! the last block to the residual block and s_last the last block rows of the Ritz vector.

use faer::linalg::matmul::matmul;
use faer::reborrow::*;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};

/// A symmetric operator applied to blocks of vectors.
pub trait BlockOperator {
    fn dim(&self) -> usize;
    /// `y = C x` for a block x.
    fn apply(&mut self, x: MatRef<'_, f64>, y: MatMut<'_, f64>);
}

/// Settings of the block Lanczos iteration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LanczosSettings {
    /// Block size (>= the largest multiplicity that must be caught).
    pub block: usize,
    /// Maximum basis size before a restart (0: automatic, `max(2 nev + 3 b, nev + 4 b)`:
    /// measured on the 100k-DOF panel, 30 modes, this needs 2 restarts where
    /// `max(2 nev, nev + 3 b)` needed 15, for 25% less time).
    pub max_basis: usize,
    /// Convergence: `||C y - theta y|| <= tol * theta`.
    pub tol: f64,
    /// Restart budget.
    pub max_restarts: usize,
    /// Seed of the random start block.
    pub seed: u64,
}

impl Default for LanczosSettings {
    fn default() -> Self {
        Self {
            block: 8,
            max_basis: 0,
            tol: 1e-11,
            max_restarts: 200,
            seed: 0x5eed_f1e7,
        }
    }
}

/// Converged Ritz pairs, largest theta first.
pub struct LanczosResult {
    pub theta: Vec<f64>,
    /// Ritz vectors, one per column, orthonormal.
    pub vectors: Mat<f64>,
    /// Ritz estimates of the next eigenvalues below the returned ones (not converged).
    pub next_theta: Vec<f64>,
    pub restarts: usize,
    pub operator_applications: usize,
}

/// Outcome when the budget runs out.
#[derive(Debug)]
pub struct NotConverged {
    pub converged: usize,
    pub wanted: usize,
    pub restarts: usize,
}

/// The `nev`-th largest Ritz value after a Rayleigh-Ritz step, what a caller can act on
/// before the iteration ends (the eigen solve starts its Sturm check from it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RitzEstimate {
    /// The `nev`-th largest Ritz value. It never decreases over the restarts (the kept
    /// space holds the previous Ritz vectors: Courant-Fischer), so `sigma + 1 / theta`
    /// bounds the final `nev`-th eigenvalue from above, up to roundoff.
    pub theta: f64,
    /// Its residual over itself, `||C y - theta y|| / theta`.
    pub relative_residual: f64,
}

/// The `nev` largest eigenpairs of `op` by thick-restart block Lanczos.
pub fn largest(
    op: &mut dyn BlockOperator,
    nev: usize,
    s: &LanczosSettings,
) -> Result<LanczosResult, NotConverged> {
    largest_observed(op, nev, s, &mut |_| {})
}

/// [`largest`], reporting the `nev`-th Ritz value to `observe` after every Rayleigh-Ritz
/// step (once per restart and once at the end).
pub fn largest_observed(
    op: &mut dyn BlockOperator,
    nev: usize,
    s: &LanczosSettings,
    observe: &mut dyn FnMut(RitzEstimate),
) -> Result<LanczosResult, NotConverged> {
    let n = op.dim();
    let b = s.block.max(1).min(n);
    let mut m = if s.max_basis == 0 {
        (2 * nev + 3 * b).max(nev + 4 * b)
    } else {
        s.max_basis
    };
    m = m.max(nev + 2 * b).min(n.saturating_sub(b));
    assert!(
        m >= nev + b,
        "problem too small for Lanczos; use the dense path"
    );
    let mut rng = XorShift(s.seed | 1);
    let mut v = Mat::<f64>::zeros(n, m + b);
    let mut h = Mat::<f64>::zeros(m, m);
    let mut w = Mat::<f64>::zeros(n, b);
    let mut coef = Mat::<f64>::zeros(m + b, b);
    let mut coef2 = Mat::<f64>::zeros(m + b, b);
    let mut r = Mat::<f64>::zeros(b, b);
    let mut applications = 0;
    let mut kept: Option<Mat<f64>> = None;

    // Start block: random, orthonormalised.
    for j in 0..b {
        for i in 0..n {
            v[(i, j)] = rng.normal();
        }
    }
    orthonormalise_block(&mut v, 0, b, &mut r, &mut rng);
    let mut p = 0; // first column of the newest (unexpanded) block
    let mut j = b; // basis size
    let mut restarts = 0;
    loop {
        // Expand until the basis is full.
        loop {
            op.apply(v.as_ref().subcols(p, b), w.as_mut());
            applications += 1;
            // Project out the basis twice; accumulate H's column block.
            let basis = v.as_ref().subcols(0, j);
            matmul(
                coef.as_mut().subrows_mut(0, j),
                Accum::Replace,
                basis.transpose(),
                w.as_ref(),
                1.0,
                Par::Seq,
            );
            matmul(
                w.as_mut(),
                Accum::Add,
                basis,
                coef.as_ref().subrows(0, j),
                -1.0,
                Par::Seq,
            );
            matmul(
                coef2.as_mut().subrows_mut(0, j),
                Accum::Replace,
                basis.transpose(),
                w.as_ref(),
                1.0,
                Par::Seq,
            );
            matmul(
                w.as_mut(),
                Accum::Add,
                basis,
                coef2.as_ref().subrows(0, j),
                -1.0,
                Par::Seq,
            );
            for c in 0..b {
                for i in 0..j {
                    let val = coef[(i, c)] + coef2[(i, c)];
                    h[(i, p + c)] = val;
                    h[(p + c, i)] = val;
                }
            }
            for c1 in 0..b {
                for c2 in c1 + 1..b {
                    let avg = 0.5 * (h[(p + c1, p + c2)] + h[(p + c2, p + c1)]);
                    h[(p + c1, p + c2)] = avg;
                    h[(p + c2, p + c1)] = avg;
                }
            }
            // The new block: orthonormalise w against the basis and itself.
            for c in 0..b {
                for i in 0..n {
                    v[(i, j + c)] = w[(i, c)];
                }
            }
            orthonormalise_block(&mut v, j, b, &mut r, &mut rng);
            if j + b > m {
                break;
            }
            for c1 in 0..b {
                for c2 in 0..b {
                    h[(j + c1, p + c2)] = r[(c1, c2)];
                    h[(p + c2, j + c1)] = r[(c1, c2)];
                }
            }
            p = j;
            j += b;
        }
        // Rayleigh-Ritz on the basis.
        let hj = h.as_ref().submatrix(0, 0, j, j).to_owned();
        let evd = hj
            .self_adjoint_eigen(Side::Lower)
            .expect("dense symmetric eigen of the projected matrix");
        let vals = evd.S().column_vector();
        let mut order: Vec<usize> = (0..j).collect();
        order.sort_by(|&x, &y| vals[y].total_cmp(&vals[x]));
        let u = evd.U();
        // Residual norms ||R s_last||.
        let mut res = vec![0.0; j];
        for (rank, &col) in order.iter().enumerate() {
            let mut sq = 0.0;
            for r1 in 0..b {
                let mut acc = 0.0;
                for c in 0..b {
                    acc += r[(r1, c)] * u[(p + c, col)];
                }
                sq += acc * acc;
            }
            res[rank] = sq.sqrt();
        }
        let theta_max = vals[order[0]].abs().max(f64::MIN_POSITIVE);
        let converged = (0..nev)
            .take_while(|&k| res[k] <= s.tol * vals[order[k]].abs().max(1e-3 * theta_max))
            .count();
        let last = vals[order[nev - 1]];
        observe(RitzEstimate {
            theta: last,
            relative_residual: res[nev - 1] / last.abs().max(f64::MIN_POSITIVE),
        });
        let done = converged >= nev;
        if done || restarts >= s.max_restarts {
            if !done {
                return Err(NotConverged {
                    converged,
                    wanted: nev,
                    restarts,
                });
            }
            let mut sel = Mat::<f64>::zeros(j, nev);
            for (c, &col) in order.iter().take(nev).enumerate() {
                for i in 0..j {
                    sel[(i, c)] = u[(i, col)];
                }
            }
            let mut y = Mat::<f64>::zeros(n, nev);
            matmul(
                y.as_mut(),
                Accum::Replace,
                v.as_ref().subcols(0, j),
                sel.as_ref(),
                1.0,
                Par::Seq,
            );
            return Ok(LanczosResult {
                theta: order.iter().take(nev).map(|&c| vals[c]).collect(),
                vectors: y,
                next_theta: order.iter().skip(nev).take(b).map(|&c| vals[c]).collect(),
                restarts,
                operator_applications: applications,
            });
        }
        // Thick restart: keep the best k Ritz vectors and the residual block.
        restarts += 1;
        let k = (nev + (m - nev) / 2).min(m - b).max(nev.min(m - b));
        let mut sel = Mat::<f64>::zeros(j, k);
        for (c, &col) in order.iter().take(k).enumerate() {
            for i in 0..j {
                sel[(i, c)] = u[(i, col)];
            }
        }
        // The kept vectors into scratch allocated once (an n x k block per restart would
        // be fresh, page-faulted memory each time), then back into the basis.
        let kept = kept.get_or_insert_with(|| Mat::<f64>::zeros(n, k));
        matmul(
            kept.as_mut(),
            Accum::Replace,
            v.as_ref().subcols(0, j),
            sel.as_ref(),
            1.0,
            Par::Seq,
        );
        w.copy_from(v.as_ref().subcols(j, b)); // the residual block
        v.as_mut().subcols_mut(0, k).copy_from(kept.as_ref());
        v.as_mut().subcols_mut(k, b).copy_from(w.as_ref());
        h.fill(0.0);
        for (c, &col) in order.iter().take(k).enumerate() {
            h[(c, c)] = vals[col];
        }
        p = k;
        j = k + b;
    }
}

/// Orthonormalises columns `start..start + b` of `v` against columns `0..start` and among
/// themselves (CGS2 per column), writing the triangular coefficients of the new block to
/// `r` (`W = Q R` restricted to the part outside the basis). A column that is (nearly) in
/// the span of the others is replaced by a random orthogonal one with a zero R column:
/// the Krylov space is then invariant in that direction.
fn orthonormalise_block(
    v: &mut Mat<f64>,
    start: usize,
    b: usize,
    r: &mut Mat<f64>,
    rng: &mut XorShift,
) {
    let n = v.nrows();
    r.fill(0.0);
    for c in 0..b {
        let col = start + c;
        let norm0 = v.as_ref().col(col).norm_l2();
        let mut tries = 0;
        loop {
            // Two passes of classical Gram-Schmidt: against the block's earlier columns
            // (the caller has already projected the block off the basis twice, so those
            // columns are orthogonal to it), or against everything before `col` for a
            // random replacement.
            let from = if tries == 0 { start } else { 0 };
            for _ in 0..2 {
                let (before, mut rest) = v.as_mut().split_at_col_mut(col);
                let before = before.into_const().subcols(from, col - from);
                let mut x = rest.rb_mut().col_mut(0);
                let proj = before.transpose() * x.rb();
                x -= before * &proj;
                if tries == 0 {
                    for i in start..col {
                        r[(i - start, c)] += proj[i - from];
                    }
                }
            }
            let norm = v.as_ref().col(col).norm_l2();
            if tries == 0 && norm > 1e-10 * norm0 && norm > 0.0 {
                r[(c, c)] = norm;
                let inv = 1.0 / norm;
                for i in 0..n {
                    v[(i, col)] *= inv;
                }
                break;
            }
            if tries > 0 && norm > 1e-3 {
                let inv = 1.0 / norm;
                for i in 0..n {
                    v[(i, col)] *= inv;
                }
                break;
            }
            // Deflate: this direction adds nothing; continue with a random vector.
            tries += 1;
            for i in 0..n {
                v[(i, col)] = rng.normal();
            }
            let nn = v.as_ref().col(col).norm_l2();
            for i in 0..n {
                v[(i, col)] /= nn;
            }
            assert!(
                tries < 10,
                "cannot extend an orthonormal basis: the space is exhausted"
            );
        }
    }
}

/// A small, fast, reproducible generator for start vectors (xorshift64*).
pub(crate) struct XorShift(pub u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// Standard normal by Box-Muller.
    pub(crate) fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}
