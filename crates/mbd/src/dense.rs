//! Small dense symmetric positive definite systems: a flexible body's mass matrix
//! (6 + modes, a few dozen) is factored and solved several times per evaluation. At these
//! sizes faer's blocked, SIMD-dispatched kernels spend more time choosing a path than
//! computing (measured: the 14 x 14 factor and 7 solves of a flexible pendulum took 40%
//! of an evaluation), so this is the textbook column Cholesky `A = L L^T` (Golub & Van
//! Loan, alg. 4.2.1) on a column-major slice, and its two triangular solves, both written
//! as axpys down contiguous columns so they vectorise.

/// Factors the n x n column-major `a` in place (lower triangle becomes L; the upper is
/// left as it was). False if a pivot is not positive.
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let (_, d) = eliminate_column(a, n, j);
        if !(d > 0.0) {
            return false;
        }
        scale_column(a, n, j, d);
    }
    true
}

/// [`cholesky_in_place`] that drops, instead of failing on, a pivot at or below `tol`
/// times its column's diagonal (the row is then a combination of the earlier ones to
/// that accuracy): its column of L is zeroed and its diagonal set to infinity, so the
/// solves give that unknown 0 and the rest the solution of the system without it (the
/// later columns see no update from it: exactly the factor of the reduced matrix).
/// `dropped[j]` says which; returns how many. A non-finite pivot fails (`None`).
pub fn cholesky_dropping_in_place(
    a: &mut [f64],
    n: usize,
    tol: f64,
    dropped: &mut [bool],
) -> Option<usize> {
    let mut count = 0;
    for j in 0..n {
        let (diag, d) = eliminate_column(a, n, j);
        if !d.is_finite() {
            return None;
        }
        dropped[j] = !(d > tol * diag.abs());
        if dropped[j] {
            count += 1;
            drop_column(a, n, j);
        } else {
            scale_column(a, n, j, d);
        }
    }
    Some(count)
}

/// Factors `a` (the system) and `g` (a Gram matrix of the same rows in another metric)
/// together, column by column, dropping from both the rows that `g` finds dependent on
/// the earlier kept ones (pivot at or below `g_tol` times its diagonal), as
/// [`cholesky_dropping_in_place`] does. So which rows a solve leaves out is decided in
/// `g`'s metric, whatever `a`'s conditioning. Fails (`None`) if a row `g` keeps has no
/// positive pivot in `a`.
pub fn cholesky_pair_dropping_in_place(
    a: &mut [f64],
    g: &mut [f64],
    n: usize,
    g_tol: f64,
    dropped: &mut [bool],
) -> Option<usize> {
    let mut count = 0;
    for j in 0..n {
        let (_, d) = eliminate_column(a, n, j);
        let (g_diag, g_d) = eliminate_column(g, n, j);
        dropped[j] = !(g_d > g_tol * g_diag.abs());
        if dropped[j] {
            count += 1;
            drop_column(a, n, j);
            drop_column(g, n, j);
        } else if d > 0.0 && d.is_finite() {
            scale_column(a, n, j, d);
            scale_column(g, n, j, g_d);
        } else {
            return None;
        }
    }
    Some(count)
}

/// Column j of the Cholesky elimination: `a[j.., j] -= L[j.., k] L[j, k]` for k < j
/// (axpy on contiguous columns); returns (the original diagonal, the pivot).
fn eliminate_column(a: &mut [f64], n: usize, j: usize) -> (f64, f64) {
    let diag = a[j * n + j];
    let (done, rest) = a.split_at_mut(j * n);
    let col_j = &mut rest[j..n];
    for k in 0..j {
        let col_k = &done[k * n + j..(k + 1) * n];
        let ljk = col_k[0];
        if ljk != 0.0 {
            for (c, l) in col_j.iter_mut().zip(col_k) {
                *c -= l * ljk;
            }
        }
    }
    (diag, col_j[0])
}

/// Column j of L from its pivot `d > 0`.
fn scale_column(a: &mut [f64], n: usize, j: usize, d: f64) {
    let col_j = &mut a[j * n + j..(j + 1) * n];
    let s = d.sqrt();
    col_j[0] = s;
    let inv = 1.0 / s;
    for v in &mut col_j[1..] {
        *v *= inv;
    }
}

/// Column j of L for a dropped row: zero below, infinite diagonal (the solves give 0).
fn drop_column(a: &mut [f64], n: usize, j: usize) {
    let col_j = &mut a[j * n + j..(j + 1) * n];
    col_j[0] = f64::INFINITY;
    col_j[1..].iter_mut().for_each(|v| *v = 0.0);
}

/// Readies a factor for [`solve_in_place`]: copies L^T into the upper triangle (so both
/// solves run down contiguous columns; column j then holds row j of L in its first j + 1
/// entries) and replaces the diagonal by its reciprocals (a division's latency would
/// otherwise serialise each solve).
pub fn prepare_solve(a: &mut [f64], n: usize) {
    for j in 0..n {
        for i in 0..j {
            a[j * n + i] = a[i * n + j];
        }
        a[j * n + j] = 1.0 / a[j * n + j];
    }
}

/// Solves `L L^T x = b` in place with the factor of [`cholesky_in_place`] readied by
/// [`prepare_solve`].
pub fn solve_in_place(l: &[f64], n: usize, x: &mut [f64]) {
    // L y = b, column oriented: after y_j, subtract y_j L[j+1.., j].
    for j in 0..n {
        let col = &l[j * n + j..(j + 1) * n];
        let yj = x[j] * col[0];
        x[j] = yj;
        for (xi, li) in x[j + 1..n].iter_mut().zip(&col[1..]) {
            *xi -= li * yj;
        }
    }
    // L^T x = y, column oriented on U = L^T (the mirrored upper triangle).
    for j in (0..n).rev() {
        let col = &l[j * n..j * n + j + 1];
        let xj = x[j] * col[j];
        x[j] = xj;
        for (xi, ui) in x[..j].iter_mut().zip(&col[..j]) {
            *xi -= ui * xj;
        }
    }
}

/// [`solve_in_place`] for a size known at compile time (the 6 x 6 frame Schur complement
/// of every flexible body, solved several times per evaluation): the loops unroll, where
/// the general one spends most of its time on loop control at this size.
pub fn solve_fixed<const N: usize>(l: &[f64], x: &mut [f64; N]) {
    let l = &l[..N * N];
    for j in 0..N {
        let yj = x[j] * l[j * N + j];
        x[j] = yj;
        for i in j + 1..N {
            x[i] -= l[j * N + i] * yj;
        }
    }
    for j in (0..N).rev() {
        let xj = x[j] * l[j * N + j];
        x[j] = xj;
        for i in 0..j {
            x[i] -= l[j * N + i] * xj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fixed_size_solve_equals_the_general_one() {
        // A general SPD 6 x 6 (diagonally dominant, unequal entries).
        let n = 6;
        let mut a: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                let v = 0.3 + 0.1 * ((i * 7 + j * 7 + i * j) % 5) as f64;
                v + if i == j { 4.0 + i as f64 } else { 0.0 }
            })
            .collect();
        assert!(cholesky_in_place(&mut a, n));
        prepare_solve(&mut a, n);
        let b = [1.5, -2.0, 0.25, 3.0, -0.75, 1.0];
        let mut general = b.to_vec();
        solve_in_place(&a, n, &mut general);
        let mut fixed = b;
        solve_fixed::<6>(&a, &mut fixed);
        for (g, f) in general.iter().zip(&fixed) {
            assert!((g - f).abs() <= 1e-15 * g.abs().max(1.0), "{g} {f}");
        }
    }

    #[test]
    fn solves_a_general_spd_system_like_faer() {
        // Reference: faer's dense Cholesky on the same matrix.
        let n = 11;
        let b = faer::Mat::<f64>::from_fn(n, n, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 1.7 + if i == j { 0.3 } else { 0.0 }
        });
        let a = &b * b.transpose() + faer::Mat::<f64>::identity(n, n);
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut f: Vec<f64> = (0..n * n).map(|k| a[(k % n, k / n)]).collect();
        assert!(cholesky_in_place(&mut f, n));
        prepare_solve(&mut f, n);
        let mut x = rhs.clone();
        solve_in_place(&f, n, &mut x);
        let llt = a.llt(faer::Side::Lower).unwrap();
        let r = faer::Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
        let y = faer::linalg::solvers::Solve::solve(&llt, r.as_ref());
        for i in 0..n {
            assert!(
                (x[i] - y[(i, 0)]).abs() < 1e-12 * y[(i, 0)].abs().max(1.0),
                "{i}: {} vs {}",
                x[i],
                y[(i, 0)]
            );
        }
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut bad, 2));
    }

    #[test]
    fn a_dependent_row_is_dropped_and_the_rest_solved_exactly() {
        // A = B B^T with row 2 of B = 0.6 row 0 - 1.3 row 4 (so A is singular, rank 4 of
        // 5): the factor meets the dependency at the last of the three, row 4. Reference:
        // faer's Cholesky of A without row and column 4; the dropped unknown must be 0.
        let (n, k) = (5, 7);
        let mut b = faer::Mat::<f64>::from_fn(n, k, |i, j| ((i * 5 + j * 3) % 7) as f64 - 2.9);
        for j in 0..k {
            b[(2, j)] = 0.6 * b[(0, j)] - 1.3 * b[(4, j)];
        }
        let a = &b * b.transpose();
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.91 + 0.2).cos()).collect();
        let mut f: Vec<f64> = (0..n * n).map(|q| a[(q % n, q / n)]).collect();
        let mut dropped = vec![false; n];
        assert_eq!(
            cholesky_dropping_in_place(&mut f, n, 1e-10, &mut dropped),
            Some(1)
        );
        assert_eq!(dropped, [false, false, false, false, true]);
        prepare_solve(&mut f, n);
        let mut x = rhs.clone();
        solve_in_place(&f, n, &mut x);
        let keep = [0usize, 1, 2, 3];
        let ar = faer::Mat::<f64>::from_fn(4, 4, |i, j| a[(keep[i], keep[j])]);
        let r = faer::Mat::<f64>::from_fn(4, 1, |i, _| rhs[keep[i]]);
        let y =
            faer::linalg::solvers::Solve::solve(&ar.llt(faer::Side::Lower).unwrap(), r.as_ref());
        assert_eq!(x[4], 0.0);
        for (i, &q) in keep.iter().enumerate() {
            assert!(
                (x[q] - y[(i, 0)]).abs() < 1e-9 * y[(i, 0)].abs().max(1.0),
                "{q}"
            );
        }
    }
}
