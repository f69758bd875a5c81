//! The Sturm-sequence check: by Sylvester's law of inertia, the negative pivots of
//! `K - tau M = L D L^T` count the eigenvalues below tau. With tau just above the highest
//! returned mode, the count equals the number of modes returned exactly when none below
//! it was missed.
//!
//! The check needs one more factorisation, as long as the one Lanczos uses. It need not
//! wait for Lanczos: the `nev`-th Ritz value only moves down in lambda over the restarts
//! ([`super::lanczos::RitzEstimate`]), so once it has nearly converged, a tau just above it
//! is above the final highest mode, and the count at that tau proves the same thing. The
//! solve starts the count then, on a second thread ([`Speculation`]), and Lanczos
//! finishes beside it. The count is accepted only if its tau lies between half the
//! margin and [`ACCEPT_MARGINS`] margins above the final highest mode and the count
//! matches; otherwise (an estimate that moved further, a close pair straddling tau, a
//! real miss) the check runs again at the final tau, as it would without the second
//! thread. The verdict is therefore that of a count at a tau between 0.5 and 10
//! margins (5e-7 to 1e-5 of the pencil's scale) above the highest mode, which differs
//! from the one-thread check's (1e-6) only if an eigenvalue lies in that sliver above
//! the highest returned mode. A solve whose Lanczos fails returns its error after the
//! count's thread has finished.

use super::{SturmCheck, SymbolicFactor};
use crate::{FemError, Result};
use faer::sparse::SparseColMat;
use faer::Par;
use std::thread::{Scope, ScopedJoinHandle};
use std::time::Instant;

/// tau sits this far above the highest mode, relative to the pencil's scale there
/// (`max(|lambda|, |sigma|)`): far outside the modes' own error (Lanczos' tolerance 1e-11)
/// and inside any gap that would let a missed mode hide.
const TAU_MARGIN: f64 = 1e-6;

/// The count starts early when the `nev`-th Ritz value's relative residual is this small:
/// its eigenvalue is then within about `residual^2 / gap` of the final one (Kato-Temple),
/// 1e-4 relative for a gap of 1e-2, so tau rarely passes the next mode. Earlier would
/// hide more of the count behind Lanczos on large models and slows small ones, whose count
/// finishes early anyway and shares the memory bandwidth longer (measured on the
/// bench panel: 1e-3 hides it fully at 100k DOF and all but 0.8 s of 4.8 s at 400k; 1e-4
/// left 1.7 s at 400k, 1e-2 cost 0.3 s at 100k).
pub(crate) const SPECULATE_RESIDUAL: f64 = 1e-3;

/// A speculative count settles the check only if its tau is at most this many margins
/// above the final highest mode (module docs).
const ACCEPT_MARGINS: f64 = 10.0;

/// The pencil's scale at lambda, against which tau's margin is measured.
fn scale(lambda: f64, sigma: f64) -> f64 {
    lambda.abs().max(sigma.abs()).max(f64::MIN_POSITIVE)
}

/// The tau of the check for a highest mode at `top`.
pub(crate) fn tau_above(top: f64, sigma: f64) -> f64 {
    top + TAU_MARGIN * scale(top, sigma)
}

/// Eigenvalues of `(K, M)` below tau, stepping tau up a little (four tries) past a pivot
/// that is exactly zero. Returns the tau used and the count.
pub(crate) fn count_below(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    symbolic: &SymbolicFactor,
    tau: f64,
    sigma: f64,
) -> Result<(f64, usize)> {
    let mut tau = tau;
    for _ in 0..4 {
        let at = crate::assembly::shifted(k, m, tau);
        if let Some(below) = symbolic.negative_pivots(at.as_ref(), Par::Seq)? {
            return Ok((tau, below));
        }
        tau += 0.1 * TAU_MARGIN * scale(tau, sigma);
    }
    // A check that cannot run is an error, never a silent skip.
    Err(FemError::Numeric(format!(
        "the Sturm check could not run: K - tau M has an exactly zero pivot at every tau tried up to {tau:e}"
    )))
}

/// A count started on a second thread from a Ritz estimate of the highest mode.
pub(crate) struct Speculation<'scope> {
    handle: ScopedJoinHandle<'scope, (Result<(f64, usize)>, f64)>,
}

/// What the check cost: its own factorisation's time (the accepted count's: a
/// speculative count that was not accepted is not in it), and how long the solve waited
/// for the check after Lanczos (all of it when it ran after, less when it ran beside; a
/// rejected speculation's rerun included).
pub(crate) struct SturmTiming {
    pub own: f64,
    pub wait: f64,
}

impl<'scope> Speculation<'scope> {
    /// Starts the count at tau above `lambda_estimate` on a thread of `scope`.
    pub(crate) fn start<'env>(
        scope: &'scope Scope<'scope, 'env>,
        k: &'env SparseColMat<usize, f64>,
        m: &'env SparseColMat<usize, f64>,
        symbolic: &'env SymbolicFactor,
        lambda_estimate: f64,
        sigma: f64,
    ) -> Self {
        let tau = tau_above(lambda_estimate, sigma);
        let handle = scope.spawn(move || {
            let t = Instant::now();
            let r = count_below(k, m, symbolic, tau, sigma);
            (r, t.elapsed().as_secs_f64())
        });
        Self { handle }
    }
}

/// The check for the highest returned mode `top` of `returned`: the speculative count if
/// one ran and it settles the question (module docs), else a count at `top`'s own tau.
pub(crate) fn check(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    symbolic: &SymbolicFactor,
    (top, sigma, returned): (f64, f64, usize),
    speculation: Option<Speculation<'_>>,
) -> Result<(SturmCheck, SturmTiming)> {
    let t = Instant::now();
    let verdict = |tau, below| SturmCheck {
        tau,
        below,
        returned,
        ok: below == returned,
    };
    if let Some(s) = speculation {
        let (r, own) = s.handle.join().expect("the Sturm count's thread panicked");
        let wait = t.elapsed().as_secs_f64();
        if let Ok((tau, below)) = r {
            let above = (tau - top) / (TAU_MARGIN * scale(top, sigma));
            if (0.5..=ACCEPT_MARGINS).contains(&above) && below == returned {
                return Ok((verdict(tau, below), SturmTiming { own, wait }));
            }
        }
    }
    let t_own = Instant::now();
    let (tau, below) = count_below(k, m, symbolic, tau_above(top, sigma), sigma)?;
    let own = t_own.elapsed().as_secs_f64();
    let wait = t.elapsed().as_secs_f64();
    Ok((verdict(tau, below), SturmTiming { own, wait }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::Triplet;
    use faer::{Mat, Side};

    /// A fixed-free chain of 12 unequal springs and lumped masses (lower triangles), and its
    /// eigenvalues from the dense symmetric problem `M^-1/2 K M^-1/2` (an independent
    /// computation of what the count must see).
    fn chain() -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>, Vec<f64>) {
        let n = 12;
        let spring = |i: usize| 1.0e3 * (1.0 + 0.37 * i as f64);
        let mass: Vec<f64> = (0..n).map(|i| 2.0 + 0.11 * (i * i) as f64).collect();
        let mut dense = Mat::<f64>::zeros(n, n);
        let (mut kt, mut mt) = (Vec::new(), Vec::new());
        for i in 0..n {
            let diag = spring(i) + if i + 1 < n { spring(i + 1) } else { 0.0 };
            kt.push(Triplet::new(i, i, diag));
            mt.push(Triplet::new(i, i, mass[i]));
            dense[(i, i)] = diag / mass[i];
            if i + 1 < n {
                kt.push(Triplet::new(i + 1, i, -spring(i + 1)));
                mt.push(Triplet::new(i + 1, i, 0.0)); // K's pattern, as an assembly gives
                let off = -spring(i + 1) / (mass[i] * mass[i + 1]).sqrt();
                (dense[(i + 1, i)], dense[(i, i + 1)]) = (off, off);
            }
        }
        let k = SparseColMat::try_new_from_triplets(n, n, &kt).unwrap();
        let m = SparseColMat::try_new_from_triplets(n, n, &mt).unwrap();
        let evd = dense.self_adjoint_eigen(Side::Lower).unwrap();
        let mut lambda: Vec<f64> = (0..n).map(|i| evd.S().column_vector()[i]).collect();
        lambda.sort_by(f64::total_cmp);
        (k, m, lambda)
    }

    /// The check from a speculation started at `estimate`, for `returned` modes whose
    /// highest is `top`.
    fn checked(estimate: f64, top: f64, returned: usize) -> (SturmCheck, f64) {
        let (k, m, _) = chain();
        let symbolic = SymbolicFactor::new(k.as_ref()).unwrap();
        std::thread::scope(|scope| {
            let s = Speculation::start(scope, &k, &m, &symbolic, estimate, 0.0);
            let (c, _) = check(&k, &m, &symbolic, (top, 0.0, returned), Some(s)).unwrap();
            (c, tau_above(top, 0.0))
        })
    }

    #[test]
    fn a_speculative_count_settles_the_check_only_when_its_tau_is_in_the_gap_above_the_top() {
        let (_, _, lambda) = chain();
        let nev = 5;
        let (top, next) = (lambda[nev - 1], lambda[nev]);
        // Estimate a little above the top (a Ritz value not yet converged): its tau, 6
        // margins above the top, is used.
        let (c, _) = checked(top * (1.0 + 5e-6), top, nev);
        assert!(c.ok && c.below == nev);
        assert_eq!(c.tau, tau_above(top * (1.0 + 5e-6), 0.0));
        // Estimate further above (101 margins, still below the next eigenvalue): not
        // accepted, the check runs at the top's own tau.
        assert!(top * (1.0 + 1e-4) < next);
        let (c, own) = checked(top * (1.0 + 1e-4), top, nev);
        assert!(c.ok && c.below == nev);
        assert_eq!(c.tau, own);
        // Estimate past the next eigenvalue: the count sees nev + 1, the check runs again
        // at the top's own tau and passes.
        let (c, own) = checked(0.5 * (next + lambda[nev + 1]), top, nev);
        assert!(c.ok && c.below == nev);
        assert_eq!(c.tau, own);
        // Estimate below the final top (never from Lanczos, handled anyway): again at the top.
        let (c, own) = checked(top * (1.0 - 1e-3), top, nev);
        assert!(c.ok);
        assert_eq!(c.tau, own);
        // A missed mode (the 6 returned modes' top is the 7th eigenvalue): the check fails
        // whichever tau it used.
        for estimate in [lambda[6] * (1.0 + 1e-5), lambda[8]] {
            let (c, _) = checked(estimate, lambda[6], 6);
            assert!(!c.ok && c.below == 7, "{c:?}");
        }
    }
}
