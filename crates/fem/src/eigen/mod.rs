//! Lowest modes of `K phi = lambda M phi` by shift-invert block Lanczos.
//!
//! With a shift sigma below the lowest eigenvalue, `K - sigma M = P^T L L^T P` (faer's
//! supernodal Cholesky) and the operator `C = L^-1 P M P^T L^-T` is symmetric in the
//! ordinary inner product, with eigenvalues `theta = 1/(lambda - sigma)` and eigenvectors
//! `y = L^T P phi` (DESIGN.md 3). One factorisation and one product with M per block;
//! M may be singular (massless drilling DOFs give theta = 0, never wanted).
//!
//! Completeness is proved, not assumed: the Sturm count (negative pivots of
//! `L D L^T` of `K - tau M`, tau just above the highest returned mode) must equal the
//! number of modes returned.

mod factor;
pub mod lanczos;

pub use factor::{permute_symmetric, LltFactor, SymbolicFactor};
pub use lanczos::{BlockOperator, LanczosSettings};

use crate::{FemError, Result};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};
use std::time::Instant;

/// What to compute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EigenOptions {
    /// Number of modes (lowest above the shift).
    pub modes: usize,
    /// Shift sigma; must lie below the lowest eigenvalue (e.g. negative for free bodies).
    pub shift: f64,
    pub lanczos: LanczosSettings,
    /// Problems with at most this many DOFs are solved densely (same operator).
    pub dense_below: usize,
    /// Whether to run the Sturm-sequence check (one extra LDL^T factorisation).
    pub sturm_check: bool,
}

impl Default for EigenOptions {
    fn default() -> Self {
        Self {
            modes: 10,
            shift: 0.0,
            lanczos: LanczosSettings::default(),
            dense_below: 400,
            sturm_check: true,
        }
    }
}

/// The Sturm-sequence check: eigenvalues below `tau` versus modes returned.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SturmCheck {
    pub tau: f64,
    pub below: usize,
    pub returned: usize,
    pub ok: bool,
}

/// Wall time of each phase, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct EigenTiming {
    pub symbolic: f64,
    pub factorization: f64,
    pub eigensolve: f64,
    pub sturm: f64,
}

/// Modes in ascending order, mass-normalised (`phi^T M phi = 1`), on the free DOFs.
pub struct EigenSolution {
    pub eigenvalues: Vec<f64>,
    pub vectors: Mat<f64>,
    /// `||K phi - lambda M phi|| / max(||K phi||, |sigma| ||M phi||)` per mode; the
    /// denominator is `||K phi||` for every mode with lambda > |sigma| and stays
    /// meaningful for rigid-body modes, whose `K phi` is roundoff.
    pub residuals: Vec<f64>,
    /// Normwise backward error `||K phi - lambda M phi|| / ((||K||_1 + |lambda| ||M||_1) ||phi||)`
    /// (Higham & Tisseur): the meaningful accuracy measure of rigid-body modes, whose
    /// residual above is the roundoff of `K phi` over a tiny `||K phi||`.
    pub backward_errors: Vec<f64>,
    pub sturm: Option<SturmCheck>,
    pub timing: EigenTiming,
    /// Stored values of the Cholesky factor.
    pub factor_len: usize,
    /// Floating-point operations of its numeric factorisation (see
    /// [`SymbolicFactor::factor_flops`]).
    pub factor_flops: f64,
    /// Lanczos block size (vectors per operator application).
    pub block: usize,
    pub restarts: usize,
    pub operator_applications: usize,
    pub shift: f64,
}

impl EigenSolution {
    /// `f = sign(lambda) sqrt(|lambda|) / 2 pi`, so rigid modes show as tiny +-f.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.eigenvalues
            .iter()
            .map(|&l| l.signum() * l.abs().sqrt() / (2.0 * std::f64::consts::PI))
            .collect()
    }
}

/// The symmetric shift-invert operator `C = L^-1 (P M P^T) L^-T`.
struct ShiftInvert<'a> {
    factor: &'a LltFactor<'a>,
    mp: SparseColMat<usize, f64>,
    work: faer::dyn_stack::MemBuffer,
    z: Mat<f64>,
}

impl BlockOperator for ShiftInvert<'_> {
    fn dim(&self) -> usize {
        self.mp.nrows()
    }
    fn apply(&mut self, x: MatRef<'_, f64>, mut y: MatMut<'_, f64>) {
        let b = x.ncols();
        let mut z = self.z.as_mut().subcols_mut(0, b);
        z.copy_from(x);
        self.factor.backward(z.rb_mut(), &mut self.work);
        sparse_dense_matmul(
            y.rb_mut(),
            Accum::Replace,
            self.mp.as_ref(),
            z.rb(),
            1.0,
            Par::Seq,
        );
        self.factor.forward(y, &mut self.work);
    }
}

use faer::reborrow::*;

/// Lowest `opts.modes` eigenpairs of `(K, M)` above `opts.shift`.
pub fn solve(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
) -> Result<EigenSolution> {
    let n = k.nrows();
    if opts.modes == 0 || opts.modes > n {
        return Err(FemError::input(
            "eigen",
            format!(
                "--modes must lie in 1..={n} (the free DOF count), got {}",
                opts.modes
            ),
        ));
    }
    if !opts.shift.is_finite() {
        return Err(FemError::input("eigen", "the shift must be finite"));
    }
    let sigma = opts.shift;
    let mut timing = EigenTiming::default();
    let t = Instant::now();
    let a = crate::assembly::shifted(k, m, sigma);
    let symbolic = SymbolicFactor::new(a.as_ref())?;
    timing.symbolic = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let factor = symbolic.llt(a.as_ref(), Par::Seq).map_err(|e| match e {
        FemError::NotPositiveDefinite(why) => FemError::NotPositiveDefinite(format!(
            "K - sigma M is not positive definite at sigma = {sigma:e} ({why}). Either the model has a mechanism \
             (a free rigid-body motion or an unsupported DOF: add [[fix]] entries) or sigma is not below the lowest \
             eigenvalue; for a free-floating body pass a negative shift, e.g. --shift -1"
        )),
        other => other,
    })?;
    timing.factorization = t.elapsed().as_secs_f64();
    solve_with_factor(k, m, opts, &symbolic, &factor, timing)
}

/// The eigen solve with an existing factorisation of `K - opts.shift M` (for callers that
/// reuse the factor, such as the static modes of `modes`, which need `K_II^-1` at sigma 0).
pub fn solve_with_factor(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
    symbolic: &SymbolicFactor,
    factor: &LltFactor<'_>,
    mut timing: EigenTiming,
) -> Result<EigenSolution> {
    let n = k.nrows();
    let sigma = opts.shift;
    if opts.modes == 0 || opts.modes > n {
        return Err(FemError::input(
            "eigen",
            format!(
                "--modes must lie in 1..={n} (the free DOF count), got {}",
                opts.modes
            ),
        ));
    }
    let t = Instant::now();
    let mp = permute_symmetric(m, &factor.fwd)?;
    let b = opts.lanczos.block.max(1).min(n);
    let nev = opts.modes;
    let dense = n <= opts.dense_below || n < nev + 4 * b + 1;
    let zcols = if dense { n.min(256) } else { b };
    let mut op = ShiftInvert {
        factor,
        work: factor.workspace(zcols),
        z: Mat::zeros(n, zcols),
        mp,
    };
    let (theta, y, next_theta, restarts, applications) = if dense {
        let (theta, y) = dense_largest(&mut op, nev);
        (theta.clone(), y, vec![], 0, 1)
    } else {
        let r = lanczos::largest(&mut op, nev, &opts.lanczos).map_err(|e| {
            FemError::NoConvergence(format!(
                "{} of {} modes converged after {} restarts; raise max_restarts or the basis size",
                e.converged, e.wanted, e.restarts
            ))
        })?;
        (
            r.theta,
            r.vectors,
            r.next_theta,
            r.restarts,
            r.operator_applications,
        )
    };
    let _ = next_theta;
    // phi = P^T L^-T y, then mass-normalise.
    let mut phi_p = y;
    let mut work = factor.workspace(nev);
    factor.backward(phi_p.as_mut(), &mut work);
    let mut phi = Mat::<f64>::zeros(n, nev);
    for c in 0..nev {
        for i in 0..n {
            phi[(factor.fwd[i], c)] = phi_p[(i, c)];
        }
    }
    drop(phi_p);
    let mut kphi = Mat::<f64>::zeros(n, nev);
    let mut mphi = Mat::<f64>::zeros(n, nev);
    sparse_dense_matmul(
        kphi.as_mut(),
        Accum::Replace,
        k.as_ref(),
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    sparse_dense_matmul(
        mphi.as_mut(),
        Accum::Replace,
        m.as_ref(),
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut pairs: Vec<(f64, usize)> = Vec::with_capacity(nev);
    let mut residuals_by_col = vec![0.0; nev];
    let mut backward_by_col = vec![0.0; nev];
    let (knorm, mnorm) = (norm_1(k), norm_1(m));
    for c in 0..nev {
        let mass = phi.as_ref().col(c).transpose() * mphi.as_ref().col(c);
        let scale = 1.0 / mass.abs().sqrt();
        let lambda = sigma + 1.0 / theta[c];
        let mut rr = 0.0;
        let mut kk = 0.0;
        let mut mm = 0.0;
        for i in 0..n {
            let (kv, mv) = (kphi[(i, c)] * scale, mphi[(i, c)] * scale);
            rr += (kv - lambda * mv).powi(2);
            kk += kv * kv;
            mm += mv * mv;
            phi[(i, c)] *= scale;
        }
        residuals_by_col[c] = rr.sqrt()
            / kk.sqrt()
                .max(sigma.abs() * mm.sqrt())
                .max(f64::MIN_POSITIVE);
        let phinorm = phi.as_ref().col(c).norm_l2();
        backward_by_col[c] =
            rr.sqrt() / ((knorm + lambda.abs() * mnorm) * phinorm).max(f64::MIN_POSITIVE);
        pairs.push((lambda, c));
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let eigenvalues: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let mut vectors = Mat::<f64>::zeros(n, nev);
    for (new, &(_, old)) in pairs.iter().enumerate() {
        vectors
            .as_mut()
            .col_mut(new)
            .copy_from(phi.as_ref().col(old));
    }
    let residuals = pairs.iter().map(|p| residuals_by_col[p.1]).collect();
    let backward_errors = pairs.iter().map(|p| backward_by_col[p.1]).collect();
    timing.eigensolve = t.elapsed().as_secs_f64();

    let sturm = if opts.sturm_check {
        let t = Instant::now();
        let top = *eigenvalues.last().expect("at least one mode");
        let scale = top.abs().max(sigma.abs()).max(f64::MIN_POSITIVE);
        let mut tau = top + 1e-6 * scale;
        let mut below = None;
        for _ in 0..4 {
            let at = crate::assembly::shifted(k, m, tau);
            below = symbolic.negative_pivots(at.as_ref(), Par::Seq)?;
            if below.is_some() {
                break;
            }
            tau += 1e-7 * scale; // an exactly zero pivot: move tau a little
        }
        timing.sturm = t.elapsed().as_secs_f64();
        below.map(|below| SturmCheck {
            tau,
            below,
            returned: nev,
            ok: below == nev,
        })
    } else {
        None
    };
    Ok(EigenSolution {
        eigenvalues,
        vectors,
        residuals,
        backward_errors,
        sturm,
        timing,
        factor_len: symbolic.factor_len(),
        factor_flops: symbolic.factor_flops(),
        block: b,
        restarts,
        operator_applications: applications,
        shift: sigma,
    })
}

/// Maximum absolute column sum.
fn norm_1(a: &SparseColMat<usize, f64>) -> f64 {
    let ar = a.as_ref();
    (0..a.ncols())
        .map(|j| ar.val_of_col(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Small problems: form C column by column and take its dense eigen decomposition.
fn dense_largest(op: &mut ShiftInvert<'_>, nev: usize) -> (Vec<f64>, Mat<f64>) {
    let n = op.dim();
    let mut c = Mat::<f64>::zeros(n, n);
    let id = Mat::<f64>::identity(n, n);
    let step = op.z.ncols().min(n);
    let mut start = 0;
    while start < n {
        let w = step.min(n - start);
        op.apply(
            id.as_ref().subcols(start, w),
            c.as_mut().subcols_mut(start, w),
        );
        start += w;
    }
    let sym = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (c[(i, j)] + c[(j, i)]));
    let evd = sym
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    let vals = evd.S().column_vector();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&x, &y| vals[y].total_cmp(&vals[x]));
    let mut y = Mat::<f64>::zeros(n, nev);
    for (k, &col) in order.iter().take(nev).enumerate() {
        y.as_mut().col_mut(k).copy_from(evd.U().col(col));
    }
    (order.iter().take(nev).map(|&c| vals[c]).collect(), y)
}
