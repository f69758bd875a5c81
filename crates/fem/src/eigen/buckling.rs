//! Linear buckling: the load factors `lambda` of `K phi = lambda (-K_G) phi`, with `K_G`
//! the geometric stiffness of a reference membrane stress field (`assemble_geometric`).
//!
//! `-K_G` of a compressive field is only positive semidefinite (rotations carry none), and
//! the Lanczos iteration needs a definite right-hand matrix, so the pencil is shifted
//! exactly: with `B = -K_G + eps K`, `K phi = mu B phi` has `mu = lambda / (1 + eps lambda)`
//! and the same vectors, and `lambda = mu / (1 - eps mu)` (Bathe, *Finite Element
//! Procedures*, sec. 11.2 on shifting). `eps` is a tenth of the ratio of the two
//! matrices' diagonal sums: `B` is definite and the transformed spectrum well scaled.

use super::{solve, EigenOptions, EigenSolution};
use crate::Result;
use faer::sparse::SparseColMat;

/// The lowest buckling load factors (`eigenvalues` of the result) and mode shapes of `k`
/// (SPD) against the geometric stiffness `kg` on its pattern (as `assemble` and
/// `assemble_geometric` give them). The reference stress field must be compressive where
/// it matters: `-K_G + eps K` has to be definite.
pub fn buckling(
    k: &SparseColMat<usize, f64>,
    kg: &SparseColMat<usize, f64>,
    opts: &EigenOptions,
) -> Result<EigenSolution> {
    assert_eq!(
        k.symbolic().col_ptr(),
        kg.symbolic().col_ptr(),
        "K and K_G share a pattern"
    );
    assert_eq!(
        k.symbolic().row_idx(),
        kg.symbolic().row_idx(),
        "K and K_G share a pattern"
    );
    let diag = |a: &SparseColMat<usize, f64>| -> f64 {
        let r = a.as_ref();
        (0..a.ncols())
            .map(|j| {
                r.row_idx_of_col(j)
                    .zip(r.val_of_col(j))
                    .filter(|(i, _)| *i == j)
                    .map(|(_, v)| v.abs())
                    .sum::<f64>()
            })
            .sum()
    };
    let eps = 0.1 * diag(kg) / diag(k).max(f64::MIN_POSITIVE);
    let b: Vec<f64> = k
        .val()
        .iter()
        .zip(kg.val())
        .map(|(kv, g)| -g + eps * kv)
        .collect();
    let b = SparseColMat::new(
        k.symbolic()
            .to_owned()
            .map_err(|e| crate::FemError::Numeric(format!("{e:?}")))?,
        b,
    );
    let mut sol = solve(k, &b, opts)?;
    for mu in &mut sol.eigenvalues {
        *mu /= 1.0 - eps * *mu;
    }
    Ok(sol)
}
