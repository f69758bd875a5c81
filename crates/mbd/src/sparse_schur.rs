//! The Schur complement `S = Phi_q M^-1 Phi_q^T` as a sparse matrix, for mechanisms with
//! many rows and few couplings (chains, trees, many-body scenes).
//!
//! `S_rc` is non-zero only when rows r and c share a body: M is block diagonal by body,
//! and a row touches at most two. A chain's S is block tridiagonal, and its dense
//! Cholesky (`m^3 / 3` flops) becomes the whole cost of an evaluation as the chain grows
//! (N^1.7 measured at 64 links). Here the pattern of the active rows is analysed once
//! (AMD ordering and symbolic Cholesky, faer's), each evaluation adds the shared-body dot
//! products into the pattern's slots and factors numerically: O(nnz(L)) work, linear in
//! the length of a chain. The analysis is redone (and allocates) only in the first
//! evaluation after the active rows change (a latch lock, a rank change).

use crate::flexible::inertia::dot;
use crate::model::Model;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, Par, Side};

/// Up to this fraction of the lower triangle's entries a sparse factor pays; beyond, the
/// dense one (`dae/solve.rs`) is faster.
const MAX_DENSITY: f64 = 0.2;

/// One term of `S_rc`: the dot over body `body`'s DOFs of `Phi_r` and `M^-1 Phi_c^T`.
#[derive(Clone, Copy, Debug)]
struct Contribution {
    slot: usize,
    r: u32,
    c: u32,
    body: u32,
}

/// The analysed pattern of one set of active rows and its numeric factor.
pub(crate) struct SparseSchur {
    /// The active rows (in solve order) the analysis is for.
    active: Vec<usize>,
    /// Whether this pattern is sparse enough to use (else the dense path is taken).
    pub(crate) worth_it: bool,
    /// Lower triangle of S on the pattern.
    matrix: SparseColMat<usize, f64>,
    contributions: Vec<Contribution>,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    stack: MemBuffer,
}

impl SparseSchur {
    /// Whether this analysis is for these active rows.
    pub(crate) fn is_for(&self, active: &[usize]) -> bool {
        self.active == active
    }

    /// Analyses the pattern of `active` (rows in solve order): which pairs share a body,
    /// and, when that is sparse enough, the ordering and symbolic factor.
    pub(crate) fn analyse(model: &Model, row_bodies: &[[usize; 2]], active: &[usize]) -> Self {
        let m = active.len();
        // Per body, the solve indices of the active rows touching it.
        let mut rows_of_body: Vec<Vec<u32>> = vec![Vec::new(); model.bodies.len()];
        for (r, &row) in active.iter().enumerate() {
            for &b in row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
                if rows_of_body[b].last() != Some(&(r as u32)) {
                    rows_of_body[b].push(r as u32);
                }
            }
        }
        // The lower-triangle pattern, per column sorted and without repeats.
        let mut columns: Vec<Vec<u32>> = vec![Vec::new(); m];
        for rows in &rows_of_body {
            for (i, &r) in rows.iter().enumerate() {
                for &c in &rows[..=i] {
                    columns[c as usize].push(r);
                }
            }
        }
        let mut col_ptr = Vec::with_capacity(m + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0usize);
        for col in &mut columns {
            col.sort_unstable();
            col.dedup();
            row_idx.extend(col.iter().map(|&r| r as usize));
            col_ptr.push(row_idx.len());
        }
        let nnz = row_idx.len();
        let worth_it = (nnz as f64) < MAX_DENSITY * (m * (m + 1) / 2) as f64;
        let slot = |r: u32, c: u32| {
            let (lo, hi) = (col_ptr[c as usize], col_ptr[c as usize + 1]);
            lo + row_idx[lo..hi]
                .binary_search(&(r as usize))
                .expect("every contribution is in the pattern")
        };
        let mut contributions = Vec::new();
        for (b, rows) in rows_of_body.iter().enumerate() {
            for (i, &r) in rows.iter().enumerate() {
                for &c in &rows[..=i] {
                    contributions.push(Contribution {
                        slot: slot(r, c),
                        r,
                        c,
                        body: b as u32,
                    });
                }
            }
        }
        let symbolic_pattern = SymbolicSparseColMat::new_checked(m, m, col_ptr, None, row_idx);
        let matrix = SparseColMat::new(symbolic_pattern, vec![0.0; nnz]);
        let symbolic = worth_it
            .then(|| {
                factorize_symbolic_cholesky(
                    matrix.symbolic(),
                    Side::Lower,
                    SymmetricOrdering::Amd,
                    Default::default(),
                )
                .ok()
            })
            .flatten();
        let (l_values, stack) = match &symbolic {
            Some(s) => (
                vec![0.0; s.len_val()],
                MemBuffer::new(StackReq::any_of(&[
                    s.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                    s.solve_in_place_scratch::<f64>(1, Par::Seq),
                ])),
            ),
            None => (Vec::new(), MemBuffer::new(StackReq::EMPTY)),
        };
        Self {
            active: active.to_vec(),
            worth_it: symbolic.is_some(),
            matrix,
            contributions,
            symbolic,
            l_values,
            stack,
        }
    }

    /// Forms S on the pattern from the active rows' gradients `phi_rows` and
    /// `minv_phit = M^-1 Phi_q^T` (columns in solve order) and factors it; false if it is
    /// not positive definite.
    pub(crate) fn factor(
        &mut self,
        model: &Model,
        phi_rows: &Mat<f64>,
        minv_phit: &Mat<f64>,
    ) -> bool {
        let values = self.matrix.val_mut();
        values.iter_mut().for_each(|v| *v = 0.0);
        for k in &self.contributions {
            let pr = phi_rows.col_as_slice(k.r as usize);
            let xc = minv_phit.col_as_slice(k.c as usize);
            let (rigid, modal) = model.body_dofs(k.body as usize);
            values[k.slot] +=
                dot(&pr[rigid.clone()], &xc[rigid]) + dot(&pr[modal.clone()], &xc[modal]);
        }
        let Some(symbolic) = &self.symbolic else {
            return false;
        };
        symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                self.matrix.as_ref(),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.stack),
                Default::default(),
            )
            .is_ok()
    }

    /// `rhs <- S^-1 rhs` with the last factor.
    pub(crate) fn solve(&mut self, rhs: &mut [f64]) {
        let Some(symbolic) = &self.symbolic else {
            return;
        };
        let m = rhs.len();
        LltRef::new(symbolic, &self.l_values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, m, 1),
            Par::Seq,
            MemStack::new(&mut self.stack),
        );
    }
}
