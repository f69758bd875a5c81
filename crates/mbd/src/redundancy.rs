//! Redundant constraints: which rows are independent (a rank test in a mass-independent
//! metric: Gram-Schmidt's, by the envelope Cholesky of the rows' Gram matrix), how a dependent row combines the independent ones, and so
//! which joints share an indeterminate reaction.

use crate::data::Workspace;
use crate::model::Model;
use faer::Mat;

/// A row whose part independent of the earlier rows (mass-scaled) is below this fraction
/// of its norm counts as dependent. A row independent by a fraction `e` puts a pivot of
/// about `e^2` (relative) into the Schur complement, so its multiplier carries roundoff
/// amplified by `1 / e^2`: 1e-8 of the reaction at this tolerance, while below ~1e-8 the
/// Cholesky factor breaks down. Coaxial hinges on a deformed flexible panel are such a
/// case: the hinge nodes' small deflection across the axis makes the rows along the axis
/// "independent" by 1e-6 to 1e-5, which says nothing about how the structure splits that
/// load (no mode deforms the panel along the axis there).
pub(crate) const RANK_TOL: f64 = 1e-4;

/// The scaled row `Phi_q[row] D` with its part in the span of `basis` (orthonormal)
/// removed (two Gram-Schmidt passes), its norm before and after.
fn orthogonal_part(
    ws: &Workspace,
    scale: &[f64],
    basis: &[Vec<f64>],
    row: usize,
) -> (Vec<f64>, f64, f64) {
    let mut v: Vec<f64> = (0..scale.len())
        .map(|d| ws.phi_q[(row, d)] * scale[d])
        .collect();
    let norm0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    for _ in 0..2 {
        for b in basis {
            let c: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
        }
    }
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (v, norm0, norm)
}

/// Chooses the independent constraint rows among `candidates` in the metric of
/// Gram-Schmidt on the rows of `Phi_q` scaled by [`Model::rank_scale`] (earlier rows
/// win); returns (independent, dependent).
///
/// A row is independent when its part orthogonal to the earlier independent rows keeps
/// more than [`RANK_TOL`] of its norm. That squared part is the pivot `d_r` of the
/// Cholesky factor of the rows' Gram matrix `G = Phi_q D^2 Phi_q^T` in candidate order
/// (on the rows kept so far), so the test is `d_r > RANK_TOL^2 G_rr`, factored row by row
/// on G's envelope: `G_rc` is non-zero only for rows sharing a body, and the fill of a
/// Cholesky factor stays inside the envelope (George and Liu, *Computer Solution of Large
/// Sparse Positive Definite Systems*, ch. 4). A chain's envelope is a band, so the test is
/// linear in its length, where Gram-Schmidt on dense rows was O(m^2 n). A pivot near the
/// threshold is beyond what the squared metric resolves: then Gram-Schmidt decides
/// ([`AMBIGUOUS_PIVOTS`]).
pub fn independent_rows(
    model: &Model,
    ws: &Workspace,
    candidates: &[usize],
) -> (Vec<usize>, Vec<usize>) {
    envelope_rank_test(model, ws, candidates)
        .unwrap_or_else(|| gram_schmidt_rank_test(model, ws, candidates))
}

/// A pivot ratio `d_r / G_rr` in this band (a row independent of the earlier ones by
/// 1e-6 to 1e-2 of its norm) is decided by Gram-Schmidt: the Gram matrix squares the
/// conditioning, so a pivot that small carries a relative roundoff of `eps / ratio`, and
/// the rows after it inherit it through the factor (an exactly dependent row whose
/// combination leans on such a row could pass the test). Exactly dependent rows sit at
/// roundoff (1e-16 to 1e-13) and independent ones near 1, outside the band.
const AMBIGUOUS_PIVOTS: std::ops::RangeInclusive<f64> = 1e-12..=1e-4;

/// Gram-Schmidt (twice) on the scaled rows against the kept ones, in order: the
/// reference form of the test, O(m^2 n), for scenes [`envelope_rank_test`] cannot decide.
fn gram_schmidt_rank_test(
    model: &Model,
    ws: &Workspace,
    candidates: &[usize],
) -> (Vec<usize>, Vec<usize>) {
    let scale = model.rank_scale();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    let (mut ind, mut dep) = (Vec::new(), Vec::new());
    for &row in candidates {
        let (mut v, norm0, norm) = orthogonal_part(ws, &scale, &basis, row);
        if norm0 > 0.0 && norm > RANK_TOL * norm0 {
            v.iter_mut().for_each(|x| *x /= norm);
            basis.push(v);
            ind.push(row);
        } else {
            dep.push(row);
        }
    }
    (ind, dep)
}

/// The test on the envelope of the Gram matrix (see [`independent_rows`]); None when a
/// pivot falls in [`AMBIGUOUS_PIVOTS`].
fn envelope_rank_test(
    model: &Model,
    ws: &Workspace,
    candidates: &[usize],
) -> Option<(Vec<usize>, Vec<usize>)> {
    let m = candidates.len();
    // Per body, the candidate positions whose rows touch it (ascending).
    let mut by_body: Vec<Vec<usize>> = vec![Vec::new(); model.bodies.len()];
    for (r, &row) in candidates.iter().enumerate() {
        for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
            if by_body[b].last() != Some(&r) {
                by_body[b].push(r);
            }
        }
    }
    let bodies = |r: usize| {
        let [a, b] = ws.row_bodies[candidates[r]];
        [a, if b == a { usize::MAX } else { b }]
    };
    // Envelope: row r of G (and of L) spans columns first[r]..=r.
    let first: Vec<usize> = (0..m)
        .map(|r| {
            bodies(r)
                .iter()
                .filter(|&&b| b != usize::MAX)
                .map(|&b| by_body[b][0])
                .fold(r, usize::min)
        })
        .collect();
    let gram = |r: usize, c: usize, b: usize| {
        let (rigid, modal) = model.body_dofs(b);
        let (pr, pc) = (candidates[r], candidates[c]);
        rigid
            .chain(modal)
            .map(|d| ws.phi_q[(pr, d)] * ws.rank_weight[d] * ws.phi_q[(pc, d)])
            .sum::<f64>()
    };
    let tol = RANK_TOL * RANK_TOL;
    let mut l: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut kept = vec![false; m];
    let (mut ind, mut dep) = (Vec::new(), Vec::new());
    for r in 0..m {
        let mut row = vec![0.0; r + 1 - first[r]];
        for &b in bodies(r).iter().filter(|&&b| b != usize::MAX) {
            for &c in by_body[b].iter().take_while(|&&c| c <= r) {
                row[c - first[r]] += gram(r, c, b);
            }
        }
        let grr = row[r - first[r]];
        for c in first[r]..r {
            if !kept[c] {
                row[c - first[r]] = 0.0;
                continue;
            }
            let k0 = first[r].max(first[c]);
            let lc = &l[c];
            let s: f64 = (k0..c).map(|k| row[k - first[r]] * lc[k - first[c]]).sum();
            row[c - first[r]] = (row[c - first[r]] - s) / lc[c - first[c]];
        }
        let d = grr - row[..r - first[r]].iter().map(|x| x * x).sum::<f64>();
        if grr > 0.0 && AMBIGUOUS_PIVOTS.contains(&(d / grr)) {
            return None;
        }
        if grr > 0.0 && d > tol * grr {
            row[r - first[r]] = d.sqrt();
            kept[r] = true;
            ind.push(candidates[r]);
        } else {
            row.iter_mut().for_each(|x| *x = 0.0);
            dep.push(candidates[r]);
        }
        l.push(row);
    }
    Some((ind, dep))
}

/// The row among `rows` least independent of the others, in the metric of
/// [`independent_rows`]: `(row, ratio)` with `ratio` the norm of its part orthogonal to
/// the other rows over its norm (1 for a row orthogonal to all others, 0 for a dependent
/// one). Each row is tested against all the others, so the answer does not depend on
/// their order. O(rows^2 n) and allocating: for diagnoses, not the step loop.
pub fn weakest_row(model: &Model, ws: &Workspace, rows: &[usize]) -> Option<(usize, f64)> {
    let mut weakest: Option<(usize, f64)> = None;
    for (k, &row) in rows.iter().enumerate() {
        let mut others: Vec<usize> = rows.to_vec();
        others.remove(k);
        others.push(row);
        let ratio = last_row_ratio(model, ws, &others);
        if weakest.is_none_or(|(_, r)| ratio < r) {
            weakest = Some((row, ratio));
        }
    }
    weakest
}

/// Gram-Schmidt of `rows` (scaled by [`Model::rank_scale`]): the last row's remaining
/// norm over its norm.
fn last_row_ratio(model: &Model, ws: &Workspace, rows: &[usize]) -> f64 {
    let scale = model.rank_scale();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    let mut ratio = 1.0;
    for &row in rows {
        let (mut v, norm0, norm) = orthogonal_part(ws, &scale, &basis, row);
        ratio = if norm0 > 0.0 { norm / norm0 } else { 0.0 };
        if norm > 0.0 {
            v.iter_mut().for_each(|x| *x /= norm);
            basis.push(v);
        }
    }
    ratio
}

/// The combination `Phi_dep = sum_r c_r Phi_r` of the independent rows that gives the
/// dependent row `dep` (least squares): `(row, c_r)` for every row that takes part.
pub fn dependency_coefficients(
    model: &Model,
    ws: &Workspace,
    independent: &[usize],
    dep: usize,
) -> Vec<(usize, f64)> {
    let n = model.dofs();
    let k = independent.len();
    if k == 0 {
        return vec![];
    }
    let a = Mat::<f64>::from_fn(k, n, |r, d| ws.phi_q[(independent[r], d)]);
    let v = Mat::<f64>::from_fn(n, 1, |d, _| ws.phi_q[(dep, d)]);
    let aat = &a * a.transpose();
    let av = &a * &v;
    let Ok(llt) = aat.llt(faer::Side::Lower) else {
        return vec![];
    };
    let c = faer::linalg::solvers::Solve::solve(&llt, av.as_ref());
    let cmax = (0..k).map(|r| c[(r, 0)].abs()).fold(0.0, f64::max);
    (0..k)
        .filter(|&r| c[(r, 0)].abs() > 1e-9 * cmax.max(1e-300))
        .map(|r| (independent[r], c[(r, 0)]))
        .collect()
}

/// The independent rows that combine into dependent row `dep` (least squares in the
/// mass-scaled metric): the joints owning them share the indeterminate reaction.
pub fn dependency_partners(
    model: &Model,
    ws: &Workspace,
    independent: &[usize],
    dep: usize,
) -> Vec<usize> {
    dependency_coefficients(model, ws, independent, dep)
        .into_iter()
        .map(|(r, _)| r)
        .collect()
}
