//! Orthonormalisation of the combined basis (the DMAP step): the small problem
//! `(Phi^T K Phi) x = lambda (Phi^T M Phi) x` on normal + static modes gives vectors that are
//! M-orthonormal and K-diagonal.
//!
//! First the mass Gram matrix, scaled to unit diagonal, is diagonalised: directions with
//! an eigenvalue below `dependence_tol` are nearly dependent combinations of the inputs
//! and are dropped, each named by the input vector that dominates it. Then the stiffness
//! is diagonalised in the kept space, less its rigid-body combinations: a floating body's
//! static modes (or free-interface normal modes) may span rigid-body motions, which the
//! floating frame already carries. They are found geometrically, as the directions of the
//! kept space at principal angle zero (cosine above `1 - RIGID_COSINE`) to the six
//! rigid-body fields in the mass inner product, however the interfaces and cases span them,
//! whose stiffness is also at the assembly's roundoff (as the exact rigid fields' is).
//! What is kept must be elastic (positive stiffness), or the reduction fails. (A threshold on
//! lambda alone would be wrong: in-plane static modes reach 1e5 Hz, and a soft first mode
//! would fall under it.)

use crate::Result;
use faer::linalg::matmul::matmul;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, Par, Side};

pub use modal::Origin;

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
    rigid: &Mat<f64>,
) -> Result<Orthonormal> {
    let (n, p) = (basis.nrows(), basis.ncols());
    // K Phi and M Phi concurrently (two memory-bound passes over the same pattern).
    let (kb, mb) = rayon::join(
        || sparse_product(k, basis.as_ref()),
        || sparse_product(m, basis.as_ref()),
    );
    let mut kr = product(basis.transpose(), kb.as_ref());
    let mut mr = product(basis.transpose(), mb.as_ref());
    symmetrize(&mut kr);
    symmetrize(&mut mr);
    let (w, dropped) = independent_directions(&mr, labels, dependence_tol);
    let mut kq = congruence(kr.as_ref(), w.as_ref());
    symmetrize(&mut kq);
    // Split off the rigid-body combinations, then diagonalise K on the rest.
    let split = split_rigid(k, m, basis, &mb, &w, rigid);
    let mut ke = congruence(kq.as_ref(), split.elastic.as_ref());
    symmetrize(&mut ke);
    let (lam, u) = eigen(&ke);
    let mut order: Vec<usize> = (0..ke.nrows()).collect();
    order.sort_by(|&a, &b| lam[a].total_cmp(&lam[b]));
    let eigenvalues: Vec<f64> = order.iter().map(|&i| lam[i]).collect();
    check_elastic(&eigenvalues, labels)?;
    let we = split.elastic_in(&w);
    let u_sorted = Mat::<f64>::from_fn(we.ncols(), order.len(), |i, j| u[(i, order[j])]);
    let x = product(we.as_ref(), u_sorted.as_ref());
    let mut vectors = Mat::<f64>::zeros(n, order.len());
    matmul(
        vectors.as_mut(),
        Accum::Replace,
        basis.as_ref(),
        x.as_ref(),
        1.0,
        Par::rayon(0),
    );
    let (normal_fraction, origin) = origins(&x, &mr, n_normal, p);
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
        rigid_removed: split.rigid,
        orthonormality_error,
        k_offdiagonal,
    })
}

/// The mass Gram matrix `Mr`, scaled to unit diagonal (so the test is scale-free), is
/// diagonalised: directions with an eigenvalue below `dependence_tol` are nearly
/// dependent combinations and are dropped, each named by the input vector that dominates
/// it. Returns `W` (p x q, `W^T Mr W = I`) and the dropped labels.
fn independent_directions(
    mr: &Mat<f64>,
    labels: &[String],
    dependence_tol: f64,
) -> (Mat<f64>, Vec<String>) {
    let p = mr.nrows();
    let d: Vec<f64> = (0..p)
        .map(|i| 1.0 / mr[(i, i)].abs().max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let ms = Mat::<f64>::from_fn(p, p, |i, j| mr[(i, j)] * d[i] * d[j]);
    let (gvals, gvecs) = eigen(&ms);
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
    // In the scaled coordinates, undone with d.
    let w = Mat::<f64>::from_fn(p, keep.len(), |i, j| {
        d[i] * gvecs[(i, keep[j])] / gvals[keep[j]].sqrt()
    });
    (w, dropped)
}

/// Per final vector (combination `x` of the inputs, the first `n_normal` normal modes):
/// the mass share of its normal-mode part, and its origin (normal above 99%, static
/// below 1%, mixed between).
fn origins(x: &Mat<f64>, mr: &Mat<f64>, n_normal: usize, p: usize) -> (Vec<f64>, Vec<Origin>) {
    (0..x.ncols())
        .map(|c| {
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
            let origin = if frac > 0.99 {
                Origin::Normal
            } else if frac < 0.01 {
                Origin::Static
            } else {
                Origin::Mixed
            };
            (frac, origin)
        })
        .unzip()
}

/// Cosine deficit below which a direction of the basis is geometrically a rigid-body
/// motion: exact rigid combinations of static modes reach it to roundoff, free-interface
/// rigid modes from the eigen solver to its accuracy (about 1e-12).
const RIGID_COSINE: f64 = 1e-8;

/// A geometrically rigid direction is rigid only if its stiffness quotient
/// `v^T K v / v^T diag(K) v` is also at most this many times the roundoff floor of the
/// model's exact rigid fields (a soft mode pinned at one node is nearly rigid in shape,
/// `1 - cos^2 ~ 1e-9`, yet has a quotient ~1e-7; a rigid combination has ~1e-15).
const RIGID_FLOOR_MARGIN: f64 = 1e4;

/// Rigid fields whose stiffness quotient exceeds this are held by the model's `[[fix]]`:
/// the body does not float, and no direction is removed.
const HELD: f64 = 1e-9;

/// The kept space (M-orthonormal coordinates of `W`) split into its rigid-body directions
/// and their orthogonal complement, both with orthonormal columns.
struct RigidSplit {
    rigid: usize,
    elastic: Mat<f64>,
}

impl RigidSplit {
    /// `W E`: the elastic directions as combinations of the input vectors.
    fn elastic_in(&self, w: &Mat<f64>) -> Mat<f64> {
        product(w.as_ref(), self.elastic.as_ref())
    }
}

fn product(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul(c.as_mut(), Accum::Replace, a, b, 1.0, Par::Seq);
    c
}

/// `A X` for a sparse A.
fn sparse_product(a: &SparseColMat<usize, f64>, x: faer::MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::<f64>::zeros(a.nrows(), x.ncols());
    sparse_dense_matmul(c.as_mut(), Accum::Replace, a.as_ref(), x, 1.0, Par::Seq);
    c
}

/// Orthonormal eigenvectors of a small symmetric matrix, with their eigenvalues.
fn eigen(a: &Mat<f64>) -> (Vec<f64>, Mat<f64>) {
    let mut a = a.clone();
    symmetrize(&mut a);
    let e = a
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    (
        e.S().column_vector().iter().copied().collect(),
        e.U().to_owned(),
    )
}

/// Largest stiffness quotient `v^T K v / v^T D v` (D = diag K) over the columns of `v`.
fn stiffness_quotients(k: &SparseColMat<usize, f64>, d: &[f64], v: &Mat<f64>) -> Vec<f64> {
    let kv = sparse_product(k, v.as_ref());
    (0..v.ncols())
        .map(|c| {
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..v.nrows() {
                num += v[(i, c)] * kv[(i, c)];
                den += d[i] * v[(i, c)] * v[(i, c)];
            }
            num.abs() / den.max(f64::MIN_POSITIVE)
        })
        .collect()
}

/// The rigid-body directions of the kept space `span(basis W)` (M-orthonormal), in two
/// tests. Geometry: with `R_o = R (R^T M R)^-1/2`, the principal cosines to the rigid
/// fields are the singular values of `C = W^T (M basis)^T R_o`, so the eigenvectors of
/// `C C^T` with squared cosine above `1 - 2 RIGID_COSINE` are the candidates. Stiffness:
/// in the candidates' span, the directions whose quotient `v^T K v / v^T diag(K) v` is
/// within [`RIGID_FLOOR_MARGIN`] of the exact rigid fields' own (the assembly's roundoff).
fn split_rigid(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    basis: &Mat<f64>,
    mb: &Mat<f64>,
    w: &Mat<f64>,
    rigid: &Mat<f64>,
) -> RigidSplit {
    let q = w.ncols();
    let keep_all = || RigidSplit {
        rigid: 0,
        elastic: Mat::identity(q, q),
    };
    // (R^T M R)^-1/2 on its range.
    let (rv, ru) = eigen(&product(
        rigid.transpose(),
        sparse_product(m, rigid.as_ref()).as_ref(),
    ));
    let rmax = rv.iter().fold(0.0f64, |a, v| a.max(*v));
    let range: Vec<usize> = (0..rv.len()).filter(|&j| rv[j] > 1e-12 * rmax).collect();
    let inv_sqrt = Mat::<f64>::from_fn(rv.len(), range.len(), |i, j| {
        ru[(i, range[j])] / rv[range[j]].sqrt()
    });
    let r_o = product(rigid.as_ref(), inv_sqrt.as_ref());
    let d: Vec<f64> = diagonal(k);
    let floor = stiffness_quotients(k, &d, &r_o)
        .into_iter()
        .fold(0.0f64, f64::max);
    if range.is_empty() || !(floor < HELD) {
        return keep_all();
    }
    // Geometric candidates: C = W^T (M basis)^T R_o.
    let c = product(
        w.transpose(),
        product(mb.transpose(), r_o.as_ref()).as_ref(),
    );
    let (cos2, g) = eigen(&product(c.as_ref(), c.transpose()));
    let cand: Vec<usize> = (0..q)
        .filter(|&j| cos2[j] > 1.0 - 2.0 * RIGID_COSINE)
        .collect();
    if cand.is_empty() {
        return keep_all();
    }
    let gc = Mat::<f64>::from_fn(q, cand.len(), |i, j| g[(i, cand[j])]);
    // Stiffness test in the candidates' span: eigenvectors of (G^T V^T K V G, G^T V^T D V G).
    let v = product(basis.as_ref(), product(w.as_ref(), gc.as_ref()).as_ref());
    let kv = sparse_product(k, v.as_ref());
    let dv = Mat::<f64>::from_fn(v.nrows(), v.ncols(), |i, j| d[i] * v[(i, j)]);
    let (dvals, dvecs) = eigen(&product(v.transpose(), dv.as_ref()));
    let dinv = Mat::<f64>::from_fn(cand.len(), cand.len(), |i, j| {
        dvecs[(i, j)] / dvals[j].sqrt()
    });
    let (kvals, kvecs) = eigen(&product(
        dinv.transpose(),
        product(product(v.transpose(), kv.as_ref()).as_ref(), dinv.as_ref()).as_ref(),
    ));
    let tol = RIGID_FLOOR_MARGIN * floor.max(1e-16);
    let rig: Vec<usize> = (0..cand.len()).filter(|&j| kvals[j].abs() <= tol).collect();
    if rig.is_empty() {
        return keep_all();
    }
    // Rigid directions in the kept coordinates, orthonormalised; the elastic space is the
    // orthogonal complement (eigenvalue 1 of I - Q Q^T).
    let y = product(
        gc.as_ref(),
        product(
            dinv.as_ref(),
            Mat::from_fn(cand.len(), rig.len(), |i, j| kvecs[(i, rig[j])]).as_ref(),
        )
        .as_ref(),
    );
    let (yv, yu) = eigen(&product(y.transpose(), y.as_ref()));
    let qr = product(
        y.as_ref(),
        Mat::from_fn(rig.len(), rig.len(), |i, j| yu[(i, j)] / yv[j].sqrt()).as_ref(),
    );
    let proj = Mat::<f64>::from_fn(q, q, |i, j| {
        f64::from(u8::from(i == j)) - (0..rig.len()).map(|c| qr[(i, c)] * qr[(j, c)]).sum::<f64>()
    });
    let (pv, pu) = eigen(&proj);
    let cols: Vec<usize> = (0..q).filter(|&j| pv[j] > 0.5).collect();
    RigidSplit {
        rigid: q - cols.len(),
        elastic: Mat::from_fn(q, cols.len(), |i, j| pu[(i, cols[j])]),
    }
}

fn diagonal(a: &SparseColMat<usize, f64>) -> Vec<f64> {
    let ar = a.as_ref();
    (0..a.ncols())
        .map(|j| {
            ar.row_idx_of_col(j)
                .zip(ar.val_of_col(j))
                .filter(|(i, _)| *i == j)
                .map(|(_, v)| *v)
                .sum()
        })
        .collect()
}

/// Every kept direction must be elastic: a zero or negative eigenvalue left after the
/// rigid directions are removed is a mechanism, and `mbd` would refuse the file. (Not a
/// threshold relative to the largest: in-plane static modes at adjacent nodes reach 1e14
/// while the first bending mode is 1e2.)
fn check_elastic(lam: &[f64], labels: &[String]) -> Result<()> {
    let lmax = lam.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if let Some(c) = lam.iter().position(|&l| !(l > 0.0 && l.is_finite())) {
        return Err(crate::ModesError::Numeric(format!(
            "combination {} of the basis ({} input vectors) has stiffness lambda = {:.3e} (largest {lmax:.3e}): \
             a mechanism or a rigid-body motion that is not removable; check the interfaces and [[fix]] of the model",
            c + 1,
            labels.len(),
            lam[c]
        )));
    }
    Ok(())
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
