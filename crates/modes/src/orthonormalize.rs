//! Orthonormalisation of the combined basis (the DMAP step): the small problem
//! `(Phi^T K Phi) x = lambda (Phi^T M Phi) x` on normal + static modes gives vectors that are
//! M-orthonormal and K-diagonal.
//!
//! First the mass Gram matrix, scaled to unit diagonal, is diagonalised: directions with
//! an eigenvalue below `dependence_tol` are nearly dependent combinations of the inputs
//! and are dropped, each named by the input vector that dominates it. Then the stiffness
//! is diagonalised in the kept space. A floating body's static modes span its rigid-body
//! motions: the `rigid_count` lowest combinations (the body's rigid-body freedom, counted
//! by the caller from the null space of the condensed stiffness) are removed, since the
//! floating frame carries rigid motion. (A relative threshold on lambda would be wrong:
//! in-plane static modes reach 1e5 Hz, and a soft first mode would fall under it.)

use crate::Result;
use faer::linalg::matmul::matmul;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, Par, Side};

/// Where a final vector comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    Normal,
    Static,
    Mixed,
}

/// The orthonormalised basis.
pub struct Orthonormal {
    /// Final vectors (space DOFs), one per column.
    pub vectors: Mat<f64>,
    /// Their eigenvalues `omega^2` (ascending).
    pub eigenvalues: Vec<f64>,
    /// Mass fraction from the normal modes, per final vector (0..1).
    pub normal_fraction: Vec<f64>,
    pub origin: Vec<Origin>,
    /// Labels of the input vectors dropped as nearly dependent.
    pub dropped: Vec<String>,
    /// Rigid-body combinations removed.
    pub rigid_removed: usize,
    /// `max |Phi^T M Phi - I|` and `max |offdiag(Phi^T K Phi)| / max diag` of the result.
    pub orthonormality_error: f64,
    pub k_offdiagonal: f64,
}

/// Orthonormalises `basis` (columns; the first `n_normal` are normal modes).
pub fn orthonormalize(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    basis: &Mat<f64>,
    n_normal: usize,
    labels: &[String],
    dependence_tol: f64,
    rigid_count: usize,
) -> Result<Orthonormal> {
    let (n, p) = (basis.nrows(), basis.ncols());
    let par = Par::rayon(0);
    // K Phi and M Phi concurrently (two memory-bound passes over the same pattern).
    let (kb, mb) = rayon::join(
        || {
            let mut kb = Mat::<f64>::zeros(n, p);
            sparse_dense_matmul(
                kb.as_mut(),
                Accum::Replace,
                k.as_ref(),
                basis.as_ref(),
                1.0,
                Par::Seq,
            );
            kb
        },
        || {
            let mut mb = Mat::<f64>::zeros(n, p);
            sparse_dense_matmul(
                mb.as_mut(),
                Accum::Replace,
                m.as_ref(),
                basis.as_ref(),
                1.0,
                Par::Seq,
            );
            mb
        },
    );
    let mut kr = Mat::<f64>::zeros(p, p);
    let mut mr = Mat::<f64>::zeros(p, p);
    matmul(
        kr.as_mut(),
        Accum::Replace,
        basis.transpose(),
        kb.as_ref(),
        1.0,
        par,
    );
    matmul(
        mr.as_mut(),
        Accum::Replace,
        basis.transpose(),
        mb.as_ref(),
        1.0,
        par,
    );
    symmetrize(&mut kr);
    symmetrize(&mut mr);
    // Scale to unit mass diagonal so the dependence test is scale-free.
    let d: Vec<f64> = (0..p)
        .map(|i| 1.0 / mr[(i, i)].abs().max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let ms = Mat::<f64>::from_fn(p, p, |i, j| mr[(i, j)] * d[i] * d[j]);
    let gram = ms
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    let gvals = gram.S().column_vector();
    let gvecs = gram.U();
    let mut dropped = Vec::new();
    let mut keep = Vec::new();
    for c in 0..p {
        if gvals[c] < dependence_tol {
            let dominant = (0..p)
                .max_by(|&a, &b| gvecs[(a, c)].abs().total_cmp(&gvecs[(b, c)].abs()))
                .unwrap_or(0);
            dropped.push(labels[dominant].clone());
        } else {
            keep.push(c);
        }
    }
    // W: p x q, W^T Mr W = I (in the scaled coordinates, undone with d).
    let q = keep.len();
    let w = Mat::<f64>::from_fn(p, q, |i, j| {
        d[i] * gvecs[(i, keep[j])] / gvals[keep[j]].sqrt()
    });
    let mut kq = congruence(kr.as_ref(), w.as_ref());
    symmetrize(&mut kq);
    let stiff = kq
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    let lam = stiff.S().column_vector();
    let mut order: Vec<usize> = (0..q).collect();
    order.sort_by(|&a, &b| lam[a].total_cmp(&lam[b]));
    let rigid_removed = rigid_count.min(q);
    let elastic: Vec<usize> = order[rigid_removed..].to_vec();
    let mut x = Mat::<f64>::zeros(p, elastic.len());
    matmul(
        x.as_mut(),
        Accum::Replace,
        w.as_ref(),
        Mat::<f64>::from_fn(q, elastic.len(), |i, j| stiff.U()[(i, elastic[j])]).as_ref(),
        1.0,
        par,
    );
    let mut vectors = Mat::<f64>::zeros(n, elastic.len());
    matmul(
        vectors.as_mut(),
        Accum::Replace,
        basis.as_ref(),
        x.as_ref(),
        1.0,
        par,
    );
    // Origin: mass share of the normal-mode part of each combination.
    let mut normal_fraction = Vec::with_capacity(elastic.len());
    let mut origin = Vec::with_capacity(elastic.len());
    for c in 0..elastic.len() {
        let part = |lo: usize, hi: usize| -> f64 {
            let mut s = 0.0;
            for a in lo..hi {
                for b in lo..hi {
                    s += x[(a, c)] * mr[(a, b)] * x[(b, c)];
                }
            }
            s
        };
        let (sn, ss) = (part(0, n_normal), part(n_normal, p));
        let frac = sn / (sn + ss).max(f64::MIN_POSITIVE);
        normal_fraction.push(frac);
        origin.push(if frac > 0.99 {
            Origin::Normal
        } else if frac < 0.01 {
            Origin::Static
        } else {
            Origin::Mixed
        });
    }
    let eigenvalues: Vec<f64> = elastic.iter().map(|&i| lam[i]).collect();
    // Check through the reduced matrices: Phi^T M Phi = x^T Mr x (no extra pass over the
    // sparse matrices; the tests also check against the assembled K and M).
    let orthonormality_error = max_identity_error(&congruence(mr.as_ref(), x.as_ref()));
    let k_offdiagonal = max_offdiagonal(&congruence(kr.as_ref(), x.as_ref()));
    Ok(Orthonormal {
        vectors,
        eigenvalues,
        normal_fraction,
        origin,
        dropped,
        rigid_removed,
        orthonormality_error,
        k_offdiagonal,
    })
}

/// `max |Phi^T M Phi - I|` and the largest off-diagonal of `Phi^T K Phi` relative to its
/// largest diagonal.
pub fn check(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    phi: &Mat<f64>,
) -> (f64, f64) {
    let (n, p) = (phi.nrows(), phi.ncols());
    let mut t = Mat::<f64>::zeros(n, p);
    let mut g = Mat::<f64>::zeros(p, p);
    sparse_dense_matmul(
        t.as_mut(),
        Accum::Replace,
        m.as_ref(),
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    matmul(
        g.as_mut(),
        Accum::Replace,
        phi.transpose(),
        t.as_ref(),
        1.0,
        Par::Seq,
    );
    let ortho = max_identity_error(&g);
    sparse_dense_matmul(
        t.as_mut(),
        Accum::Replace,
        k.as_ref(),
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    matmul(
        g.as_mut(),
        Accum::Replace,
        phi.transpose(),
        t.as_ref(),
        1.0,
        Par::Seq,
    );
    (ortho, max_offdiagonal(&g))
}

/// `X^T A X` for small dense matrices.
fn congruence(a: faer::MatRef<'_, f64>, x: faer::MatRef<'_, f64>) -> Mat<f64> {
    let mut t = Mat::<f64>::zeros(a.nrows(), x.ncols());
    let mut g = Mat::<f64>::zeros(x.ncols(), x.ncols());
    matmul(t.as_mut(), Accum::Replace, a, x, 1.0, Par::Seq);
    matmul(
        g.as_mut(),
        Accum::Replace,
        x.transpose(),
        t.as_ref(),
        1.0,
        Par::Seq,
    );
    g
}

fn max_identity_error(g: &Mat<f64>) -> f64 {
    let p = g.nrows();
    let mut e = 0.0f64;
    for i in 0..p {
        for j in 0..p {
            e = e.max((g[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    e
}

/// Largest off-diagonal entry relative to the largest diagonal one.
fn max_offdiagonal(g: &Mat<f64>) -> f64 {
    let p = g.nrows();
    let dmax = (0..p)
        .map(|i| g[(i, i)].abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let mut off = 0.0f64;
    for i in 0..p {
        for j in 0..p {
            if i != j {
                off = off.max(g[(i, j)].abs() / dmax);
            }
        }
    }
    off
}

fn symmetrize(a: &mut Mat<f64>) {
    let n = a.nrows();
    for i in 0..n {
        for j in i + 1..n {
            let v = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}
