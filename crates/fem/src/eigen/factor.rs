//! Sparse factorisations of `A = K - sigma M` on faer's supernodal Cholesky:
//! `P A P^T = L L^T` (A must be positive definite) with separate forward and backward
//! triangular solves, which the symmetric shift-invert operator `L^-1 P M P^T L^-T`
//! needs; and `P A P^T = L D L^T` for the inertia (Sturm) count of an indefinite A.

use crate::{FemError, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, supernodal::SupernodalLltRef,
    supernodal::SymbolicSupernodalCholesky, CholeskySymbolicParams, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, SparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// The fill-reducing ordering and supernodal structure of a pattern, reusable for every
/// matrix with that pattern (every shift).
pub struct SymbolicFactor {
    symbolic: SymbolicCholesky<usize>,
}

impl SymbolicFactor {
    /// AMD ordering and supernodal symbolic factorisation of a symmetric pattern (the
    /// lower triangle is read).
    pub fn new(a: SparseColMatRef<'_, usize, f64>) -> Result<Self> {
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(a.symbolic(), Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(|e| FemError::Numeric(format!("symbolic Cholesky: {e:?}")))?;
        Ok(Self { symbolic })
    }

    /// Number of stored values of the factor L (supernodal, including dense padding).
    pub fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Floating-point operations of one numeric factorisation (a multiply and an add
    /// count as two): per supernode of `w` columns with `r` rows below its diagonal
    /// block, `w^3 / 3` (dense Cholesky of the block) + `r w^2` (triangular solve of the
    /// rows below) + `r^2 w` (their update of the trailing matrix).
    pub fn factor_flops(&self) -> f64 {
        let s = self.supernodal();
        (0..s.n_supernodes())
            .map(|k| {
                let w = (s.supernode_end()[k] - s.supernode_begin()[k]) as f64;
                let r = s.supernode(k).pattern().len() as f64;
                w * w * w / 3.0 + r * w * w + r * r * w
            })
            .sum()
    }

    fn supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("supernodal factorisation was forced")
            }
        }
    }

    /// Forward permutation: row i of the permuted matrix is row `fwd[i]` of A.
    fn fwd(&self) -> Vec<usize> {
        match self.symbolic.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..self.symbolic.nrows()).collect(),
        }
    }

    /// Numeric `L L^T` of a positive definite A with this pattern. A pivot that is
    /// negative, or below `1e-13` of its diagonal entry (roundoff level, the signature of a
    /// singular matrix), is reported as not positive definite.
    pub fn llt(&self, a: SparseColMatRef<'_, usize, f64>, par: Par) -> Result<LltFactor<'_>> {
        let mut values = vec![0.0; self.symbolic.len_val()];
        let req = self
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(par, Default::default());
        let mut buf = MemBuffer::try_new(req).map_err(|_| {
            FemError::Numeric("out of memory for the factorisation workspace".into())
        })?;
        self.symbolic
            .factorize_numeric_llt(
                &mut values,
                a,
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|_| {
                FemError::NotPositiveDefinite(
                    "a pivot of the Cholesky factorisation is not positive".into(),
                )
            })?;
        let fwd = self.fwd();
        let diag = diagonal(a);
        let f = LltFactor {
            sym: self,
            values,
            fwd,
            par,
        };
        let (worst, at) = f.min_pivot_ratio(&diag);
        if worst < 1e-13 {
            return Err(FemError::NotPositiveDefinite(format!(
                "the matrix is singular to working precision (pivot ratio {worst:.1e} at DOF {at}, 0-based free numbering)"
            )));
        }
        Ok(f)
    }

    /// Inertia count of a symmetric (possibly indefinite) A with this pattern: the number
    /// of negative pivots of `L D L^T`, which by Sylvester's law of inertia equals the
    /// number of negative eigenvalues of A. `None` if a pivot is exactly zero.
    pub fn negative_pivots(
        &self,
        a: SparseColMatRef<'_, usize, f64>,
        par: Par,
    ) -> Result<Option<usize>> {
        let mut values = vec![0.0; self.symbolic.len_val()];
        let req = self
            .symbolic
            .factorize_numeric_ldlt_scratch::<f64>(par, Default::default());
        let mut buf = MemBuffer::try_new(req).map_err(|_| {
            FemError::Numeric("out of memory for the factorisation workspace".into())
        })?;
        let r = self.symbolic.factorize_numeric_ldlt(
            &mut values,
            a,
            Side::Lower,
            LdltRegularization::default(),
            par,
            MemStack::new(&mut buf),
            Default::default(),
        );
        if r.is_err() {
            return Ok(None);
        }
        let s = self.supernodal();
        let mut negative = 0;
        for sn in 0..s.n_supernodes() {
            let node = SupernodalLltRef::new(s, &values).supernode(sn);
            let m = node.val();
            for j in 0..m.ncols() {
                let d = m[(j, j)];
                if d == 0.0 || !d.is_finite() {
                    return Ok(None);
                }
                if d < 0.0 {
                    negative += 1;
                }
            }
        }
        Ok(Some(negative))
    }
}

pub(crate) fn diagonal(a: SparseColMatRef<'_, usize, f64>) -> Vec<f64> {
    let mut d = vec![0.0; a.nrows()];
    for (j, dj) in d.iter_mut().enumerate() {
        for (i, v) in a.row_idx_of_col(j).zip(a.val_of_col(j)) {
            if i == j {
                *dj += *v;
            }
        }
    }
    d
}

/// A numeric Cholesky factor `P A P^T = L L^T`.
pub struct LltFactor<'a> {
    sym: &'a SymbolicFactor,
    values: Vec<f64>,
    /// Forward permutation.
    pub fwd: Vec<usize>,
    par: Par,
}

impl LltFactor<'_> {
    fn l(&self) -> SupernodalLltRef<'_, usize, f64> {
        SupernodalLltRef::new(self.sym.supernodal(), &self.values)
    }

    fn min_pivot_ratio(&self, diag: &[f64]) -> (f64, usize) {
        let s = self.sym.supernodal();
        let l = self.l();
        let mut worst = (f64::INFINITY, 0);
        for sn in 0..s.n_supernodes() {
            let node = l.supernode(sn);
            let m = node.val();
            for j in 0..m.ncols() {
                let col = node.start() + j;
                let a = diag[self.fwd[col]].abs();
                let r = m[(j, j)] * m[(j, j)] / a.max(f64::MIN_POSITIVE);
                if r < worst.0 {
                    worst = (r, self.fwd[col]);
                }
            }
        }
        worst
    }

    /// Workspace for triangular solves with `ncols` right-hand sides.
    pub fn workspace(&self, ncols: usize) -> MemBuffer {
        MemBuffer::new(
            self.sym
                .supernodal()
                .solve_in_place_scratch::<f64>(ncols, self.par),
        )
    }

    /// `x <- L^-1 x` (permuted space).
    pub fn forward(&self, x: MatMut<'_, f64>, work: &mut MemBuffer) {
        self.l()
            .l_solve_with_conj(Conj::No, x, self.par, MemStack::new(work));
    }

    /// `x <- L^-T x` (permuted space).
    pub fn backward(&self, x: MatMut<'_, f64>, work: &mut MemBuffer) {
        self.l()
            .l_transpose_solve_with_conj(Conj::No, x, self.par, MemStack::new(work));
    }

    #[cfg(test)]
    pub(crate) fn symbolic_supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        self.sym.supernodal()
    }

    #[cfg(test)]
    pub(crate) fn values(&self) -> &[f64] {
        &self.values
    }

    /// `x <- L^-1 x` for a block of `B` right-hand sides stored interleaved (row i is
    /// `x[i]`; permuted ordering): [`super::interleaved`], the Lanczos operator's kernel.
    pub fn forward_interleaved<const B: usize>(&self, x: &mut [[f64; B]]) {
        assert_eq!(x.len(), self.fwd.len(), "one row per unknown");
        super::interleaved::forward(self.sym.supernodal(), &self.values, x);
    }

    /// `x <- L^-T x` for an interleaved block ([`Self::forward_interleaved`]).
    pub fn backward_interleaved<const B: usize>(&self, x: &mut [[f64; B]]) {
        assert_eq!(x.len(), self.fwd.len(), "one row per unknown");
        super::interleaved::backward(self.sym.supernodal(), &self.values, x);
    }

    /// Solves `A X = B` for a block of right-hand sides in the original ordering, in place.
    pub fn solve_block(&self, mut b: MatMut<'_, f64>) {
        let (n, k) = (b.nrows(), b.ncols());
        let mut x = faer::Mat::<f64>::zeros(n, k);
        for c in 0..k {
            for i in 0..n {
                x[(i, c)] = b[(self.fwd[i], c)];
            }
        }
        let mut work = self.workspace(k);
        self.forward(x.as_mut(), &mut work);
        self.backward(x.as_mut(), &mut work);
        for c in 0..k {
            for i in 0..n {
                b[(self.fwd[i], c)] = x[(i, c)];
            }
        }
    }

    /// Solves `A x = b` in the original ordering, in place.
    pub fn solve(&self, b: &mut [f64]) {
        let n = b.len();
        let mut x = faer::Mat::<f64>::zeros(n, 1);
        for i in 0..n {
            x[(i, 0)] = b[self.fwd[i]];
        }
        let mut work = self.workspace(1);
        self.forward(x.as_mut(), &mut work);
        self.backward(x.as_mut(), &mut work);
        for i in 0..n {
            b[self.fwd[i]] = x[(i, 0)];
        }
    }
}

/// `P M P^T` as a sparse matrix in the factor's ordering (full symmetric storage).
pub fn permute_symmetric(
    m: &SparseColMat<usize, f64>,
    fwd: &[usize],
) -> Result<SparseColMat<usize, f64>> {
    let n = m.nrows();
    let mut inv = vec![0usize; n];
    for (i, &f) in fwd.iter().enumerate() {
        inv[f] = i;
    }
    let mr = m.as_ref();
    let mut trip = Vec::with_capacity(mr.compute_nnz());
    for j in 0..n {
        for (i, v) in mr.row_idx_of_col(j).zip(mr.val_of_col(j)) {
            if *v != 0.0 {
                trip.push(faer::sparse::Triplet::new(inv[i], inv[j], *v));
            }
        }
    }
    SparseColMat::try_new_from_triplets(n, n, &trip)
        .map_err(|e| FemError::Numeric(format!("permuting M: {e:?}")))
}
