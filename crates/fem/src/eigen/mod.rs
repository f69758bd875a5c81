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

mod buckling;
mod factor;
mod interleaved;
pub mod lanczos;
mod sturm;

pub use buckling::buckling;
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
    /// Shift sigma, below the lowest eigenvalue; `None` chooses one from the matrices
    /// ([`automatic_shift`]): 0 when `K` is positive definite, else a negative shift of
    /// the pencil's own scale, so free-free models need no hand-picked value.
    pub shift: Option<f64>,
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
            shift: None,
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
    /// The part of `eigensolve` inside the operator's applications (the two triangular
    /// solves and the product with M, per block of vectors).
    pub operator: f64,
    /// The Sturm check's own factorisation.
    pub sturm: f64,
    /// How long the solve waited for the Sturm check after Lanczos: `sturm` when it ran
    /// after, less when it ran beside Lanczos on a second core.
    pub sturm_wait: f64,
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
    /// The shift used (the given one, or the automatic choice).
    pub shift: f64,
    /// Whether `shift` was chosen automatically.
    pub shift_automatic: bool,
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
    /// Interleaved rows for blocks of [`INTERLEAVED`] vectors (`interleaved` module).
    rows: Vec<[f64; INTERLEAVED]>,
    product: Vec<[f64; INTERLEAVED]>,
    /// Wall time inside [`BlockOperator::apply`] so far.
    seconds: f64,
}

/// The block size the interleaved kernels are compiled for (Lanczos' default); other
/// block sizes take faer's supernodal solve.
const INTERLEAVED: usize = 8;

impl BlockOperator for ShiftInvert<'_> {
    fn dim(&self) -> usize {
        self.mp.nrows()
    }
    fn apply(&mut self, x: MatRef<'_, f64>, y: MatMut<'_, f64>) {
        let t = Instant::now();
        self.apply_untimed(x, y);
        self.seconds += t.elapsed().as_secs_f64();
    }
}

impl ShiftInvert<'_> {
    fn apply_untimed(&mut self, x: MatRef<'_, f64>, mut y: MatMut<'_, f64>) {
        let b = x.ncols();
        if b == INTERLEAVED && self.rows.len() == x.nrows() {
            return self.apply_interleaved(x, y);
        }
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

    /// `y = L^-1 M L^-T x` with the block's rows interleaved: the two solves read each
    /// value of L once, the product each value of M once.
    fn apply_interleaved(&mut self, x: MatRef<'_, f64>, mut y: MatMut<'_, f64>) {
        for (i, row) in self.rows.iter_mut().enumerate() {
            *row = std::array::from_fn(|c| x[(i, c)]);
        }
        self.factor.backward_interleaved(&mut self.rows);
        interleaved::product(self.mp.as_ref(), &self.rows, &mut self.product);
        self.factor.forward_interleaved(&mut self.product);
        for (i, row) in self.product.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                y[(i, c)] = v;
            }
        }
    }
}

use faer::reborrow::*;

/// Lowest `opts.modes` eigenpairs of `(K, M)` above `opts.shift` (or above the automatic
/// shift, see [`automatic_shift`]).
pub fn solve(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
) -> Result<EigenSolution> {
    check_mode_count(k.nrows(), opts.modes)?;
    let mut timing = EigenTiming::default();
    let t = Instant::now();
    let symbolic = SymbolicFactor::new(k.as_ref())?; // K and M share one pattern
    timing.symbolic = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (sigma, factor) = match opts.shift {
        Some(sigma) => (sigma, factor_at(k, m, &symbolic, sigma)?),
        None => automatic_shift(k, m, &symbolic)?,
    };
    timing.factorization = t.elapsed().as_secs_f64();
    let given = EigenOptions {
        shift: Some(sigma),
        ..*opts
    };
    let mut sol = solve_with_factor(k, m, &given, &symbolic, &factor, timing)?;
    sol.shift_automatic = opts.shift.is_none();
    Ok(sol)
}

fn check_mode_count(n: usize, modes: usize) -> Result<()> {
    if modes == 0 || modes > n {
        return Err(FemError::input(
            "eigen: EigenOptions.modes",
            format!("the number of modes must lie in 1..={n} (the free DOF count), got {modes}"),
        ));
    }
    Ok(())
}

/// `K - sigma M = P^T L L^T P`, or a clear error naming the two causes.
fn factor_at<'s>(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    symbolic: &'s SymbolicFactor,
    sigma: f64,
) -> Result<LltFactor<'s>> {
    if !sigma.is_finite() {
        return Err(FemError::input("eigen", "the shift must be finite"));
    }
    let a = crate::assembly::shifted(k, m, sigma);
    symbolic.llt(a.as_ref(), Par::Seq).map_err(|e| match e {
        FemError::NotPositiveDefinite(why) => FemError::NotPositiveDefinite(format!(
            "K - sigma M is not positive definite at sigma = {sigma:e} ({why}): sigma is not below the \
             lowest eigenvalue (give a smaller shift, or none for the automatic choice), or K is \
             indefinite (a negative stiffness)"
        )),
        other => other,
    })
}

/// Fractions of the pencil's scale tried, in order, as the negative automatic shift. The
/// smallest keeps the shift below the lowest elastic eigenvalue of most models (Lanczos
/// converges slowly on modes far below |sigma|) while staying 1e8 above the roundoff of a
/// rigid-body mode's pivot (eps s), and the elastic eigenvalues' relative error
/// `eps lambda / |sigma|` stays below 1e-8 for `lambda < s / 100`.
const AUTOMATIC_SHIFT_FRACTIONS: [f64; 5] = [1e-8, 1e-6, 1e-4, 1e-2, 1.0];

/// The automatic shift (what NASTRAN, Abaqus and ARPACK users expect for free-free runs):
/// sigma = 0 when `K` factors (no pivot at roundoff level, [`SymbolicFactor::llt`]);
/// otherwise `sigma = -f s`, with `s` the median over the massive DOFs of `K_ii / M_ii` (an
/// eigenvalue scale of the model's own units: SI or in-lbf-s alike) and f the first of
/// [`AUTOMATIC_SHIFT_FRACTIONS`] at which `K - sigma M` factors. Rigid-body modes then
/// come out at about 0 Hz above sigma, the elastic ones beside them, and the Sturm check
/// covers both. A model that fails even at `sigma = -s` has negative stiffness. (A free
/// body whose first elastic eigenvalue is below 1e-8 s, a very slender free strip, may
/// need more restarts: give `--shift` near minus that eigenvalue.)
pub fn automatic_shift<'s>(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    symbolic: &'s SymbolicFactor,
) -> Result<(f64, LltFactor<'s>)> {
    if let Ok(f) = symbolic.llt(k.as_ref(), Par::Seq) {
        return Ok((0.0, f));
    }
    let s = pencil_scale(k, m)?;
    for f in AUTOMATIC_SHIFT_FRACTIONS {
        let sigma = -f * s;
        if let Ok(factor) = symbolic.llt(crate::assembly::shifted(k, m, sigma).as_ref(), Par::Seq) {
            return Ok((sigma, factor));
        }
    }
    Err(FemError::NotPositiveDefinite(format!(
        "K - sigma M is not positive definite even at sigma = {:e} (the pencil's scale, median K_ii / M_ii): \
         K has a negative stiffness",
        -s
    )))
}

/// Median of `K_ii / M_ii` over the DOFs with positive mass and stiffness diagonals.
fn pencil_scale(k: &SparseColMat<usize, f64>, m: &SparseColMat<usize, f64>) -> Result<f64> {
    let (dk, dm) = (factor::diagonal(k.as_ref()), factor::diagonal(m.as_ref()));
    let mut ratios: Vec<f64> = dk
        .iter()
        .zip(&dm)
        .filter(|(kk, mm)| **kk > 0.0 && **mm > 0.0)
        .map(|(kk, mm)| kk / mm)
        .filter(|r| r.is_finite())
        .collect();
    if ratios.is_empty() {
        return Err(FemError::input(
            "eigen",
            "no DOF has both a positive stiffness and a positive mass diagonal: the model has no mass",
        ));
    }
    let mid = ratios.len() / 2;
    let (_, median, _) = ratios.select_nth_unstable_by(mid, f64::total_cmp);
    Ok(*median)
}

/// The eigen solve with an existing factorisation of `K - opts.shift M` (`None`: 0), for
/// callers that reuse the factor, such as the static modes of `modes`, which need
/// `K_II^-1` at sigma 0. With a second core the Sturm check's factorisation runs beside
/// the end of Lanczos (`sturm` module docs).
pub fn solve_with_factor(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
    symbolic: &SymbolicFactor,
    factor: &LltFactor<'_>,
    mut timing: EigenTiming,
) -> Result<EigenSolution> {
    let sigma = opts.shift.unwrap_or(0.0);
    check_mode_count(k.nrows(), opts.modes)?;
    let concurrent =
        opts.sturm_check && std::thread::available_parallelism().is_ok_and(|p| p.get() > 1);
    std::thread::scope(|scope| {
        let t = Instant::now();
        let mut speculation = None;
        let mut observe = |e: lanczos::RitzEstimate| {
            if concurrent
                && speculation.is_none()
                && e.relative_residual <= sturm::SPECULATE_RESIDUAL
            {
                let estimate = sigma + 1.0 / e.theta;
                speculation = Some(sturm::Speculation::start(
                    scope, k, m, symbolic, estimate, sigma,
                ));
            }
        };
        let ritz = ritz_pairs(m, opts, factor, &mut observe)?;
        let modes = recover_modes(k, m, factor, sigma, &ritz.theta, ritz.vectors);
        timing.eigensolve = t.elapsed().as_secs_f64();
        timing.operator = ritz.operator_seconds;
        let sturm = if opts.sturm_check {
            let top = *modes.eigenvalues.last().expect("at least one mode");
            let (check, cost) =
                sturm::check(k, m, symbolic, (top, sigma, opts.modes), speculation)?;
            (timing.sturm, timing.sturm_wait) = (cost.own, cost.wait);
            Some(check)
        } else {
            None
        };
        Ok(EigenSolution {
            eigenvalues: modes.eigenvalues,
            vectors: modes.vectors,
            residuals: modes.residuals,
            backward_errors: modes.backward_errors,
            sturm,
            timing,
            factor_len: symbolic.factor_len(),
            factor_flops: symbolic.factor_flops(),
            block: ritz.block,
            restarts: ritz.restarts,
            operator_applications: ritz.applications,
            shift: sigma,
            shift_automatic: false,
        })
    })
}

/// The operator's largest eigenpairs `theta`, `y` (Lanczos, or dense for small problems).
struct RitzPairs {
    theta: Vec<f64>,
    vectors: Mat<f64>,
    block: usize,
    restarts: usize,
    applications: usize,
    /// Time inside the operator's applications.
    operator_seconds: f64,
}

fn ritz_pairs(
    m: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
    factor: &LltFactor<'_>,
    observe: &mut dyn FnMut(lanczos::RitzEstimate),
) -> Result<RitzPairs> {
    let n = m.nrows();
    let mp = permute_symmetric(m, &factor.fwd)?;
    let b = opts.lanczos.block.max(1).min(n);
    let nev = opts.modes;
    let dense = n <= opts.dense_below || n < nev + 4 * b + 1;
    let zcols = if dense { n.min(256) } else { b };
    let interleaved = if !dense && b == INTERLEAVED { n } else { 0 };
    let mut op = ShiftInvert {
        factor,
        work: factor.workspace(zcols),
        z: Mat::zeros(n, zcols),
        mp,
        rows: vec![[0.0; INTERLEAVED]; interleaved],
        product: vec![[0.0; INTERLEAVED]; interleaved],
        seconds: 0.0,
    };
    if dense {
        let (theta, vectors) = dense_largest(&mut op, nev);
        return Ok(RitzPairs {
            theta,
            vectors,
            block: b,
            restarts: 0,
            applications: 1,
            operator_seconds: op.seconds,
        });
    }
    let r = lanczos::largest_observed(&mut op, nev, &opts.lanczos, observe).map_err(|e| {
        FemError::NoConvergence(format!(
            "{} of {} modes converged after {} restarts; raise max_restarts or the basis size",
            e.converged, e.wanted, e.restarts
        ))
    })?;
    Ok(RitzPairs {
        theta: r.theta,
        vectors: r.vectors,
        block: b,
        restarts: r.restarts,
        applications: r.operator_applications,
        operator_seconds: op.seconds,
    })
}

/// Mass-normalised modes in ascending order with their residuals.
struct Modes {
    eigenvalues: Vec<f64>,
    vectors: Mat<f64>,
    residuals: Vec<f64>,
    backward_errors: Vec<f64>,
}

/// `phi = P^T L^-T y`, mass-normalised, `lambda = sigma + 1 / theta`, sorted ascending,
/// with each mode's residual and backward error ([`EigenSolution`]). Eight modes at a
/// time through the interleaved kernels: one pass over L, K and M per eight.
fn recover_modes(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    factor: &LltFactor<'_>,
    sigma: f64,
    theta: &[f64],
    y: Mat<f64>,
) -> Modes {
    const W: usize = INTERLEAVED;
    let (n, nev) = (k.nrows(), theta.len());
    let (knorm, mnorm) = (norm_1(k), norm_1(m));
    let mut phi = Mat::<f64>::zeros(n, nev);
    let (mut rows, mut kx, mut mx) = (vec![[0.0; W]; n], vec![[0.0; W]; n], vec![[0.0; W]; n]);
    let mut residuals_by_col = vec![0.0; nev];
    let mut backward_by_col = vec![0.0; nev];
    for first in (0..nev).step_by(W) {
        let cols = W.min(nev - first);
        // Row i of the permuted solve is DOF fwd[i]; padding columns stay zero.
        let mut permuted: Vec<[f64; W]> = (0..n)
            .map(|i| std::array::from_fn(|c| if c < cols { y[(i, first + c)] } else { 0.0 }))
            .collect();
        factor.backward_interleaved(&mut permuted);
        for (i, row) in permuted.iter().enumerate() {
            rows[factor.fwd[i]] = *row;
        }
        drop(permuted);
        interleaved::product(k.as_ref(), &rows, &mut kx);
        interleaved::product(m.as_ref(), &rows, &mut mx);
        for c in 0..cols {
            let lambda = sigma + 1.0 / theta[first + c];
            let (mut mass, mut rr, mut kk, mut mm, mut pp) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                let (p, kv, mv) = (rows[i][c], kx[i][c], mx[i][c]);
                mass += p * mv;
                rr += (kv - lambda * mv).powi(2);
                kk += kv * kv;
                mm += mv * mv;
                pp += p * p;
            }
            // Everything above scales with phi; normalise to phi^T M phi = 1.
            let scale = 1.0 / mass.abs().sqrt();
            let (r, kn, mn, pn) = (
                rr.sqrt() * scale,
                kk.sqrt() * scale,
                mm.sqrt() * scale,
                pp.sqrt() * scale,
            );
            residuals_by_col[first + c] = r / kn.max(sigma.abs() * mn).max(f64::MIN_POSITIVE);
            backward_by_col[first + c] =
                r / ((knorm + lambda.abs() * mnorm) * pn).max(f64::MIN_POSITIVE);
            for i in 0..n {
                phi[(i, first + c)] = rows[i][c] * scale;
            }
        }
    }
    drop(y);
    let mut pairs: Vec<(f64, usize)> = (0..nev).map(|c| (sigma + 1.0 / theta[c], c)).collect();
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut vectors = Mat::<f64>::zeros(n, nev);
    for (new, &(_, old)) in pairs.iter().enumerate() {
        vectors
            .as_mut()
            .col_mut(new)
            .copy_from(phi.as_ref().col(old));
    }
    Modes {
        eigenvalues: pairs.iter().map(|p| p.0).collect(),
        vectors,
        residuals: pairs.iter().map(|p| residuals_by_col[p.1]).collect(),
        backward_errors: pairs.iter().map(|p| backward_by_col[p.1]).collect(),
    }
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
