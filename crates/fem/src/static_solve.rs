//! Linear static analysis `K u = f` with the model's nodal loads and pressures.

use crate::assembly::{assemble, load_vector};
use crate::eigen::SymbolicFactor;
use crate::model::Model;
use crate::{FemError, Result};
use faer::Par;

/// Displacements of a static solve, on all nodal DOFs (`6 * node + k`; held DOFs zero).
pub struct StaticSolution {
    pub displacements: Vec<f64>,
    /// Relative residual `||K u - f|| / ||f||`.
    pub residual: f64,
    /// Normwise backward error `||K u - f|| / (||K||_1 ||u|| + ||f||)`, ~1e-16 for a
    /// backward-stable solve; the relative residual has a floor of eps cond(K).
    pub backward_error: f64,
    pub free_dofs: usize,
}

/// Solves the model's static load case.
pub fn solve_static(model: &Model) -> Result<StaticSolution> {
    let sys = assemble(model);
    let f = load_vector(model, &sys.dofs);
    let symbolic = SymbolicFactor::new(sys.k.as_ref())?;
    let factor = symbolic.llt(sys.k.as_ref(), Par::Seq).map_err(|e| {
        FemError::NotPositiveDefinite(format!(
            "the stiffness matrix is not positive definite ({e}): the model has a mechanism; add [[fix]] entries so that no rigid-body motion is free"
        ))
    })?;
    let mut u = f.clone();
    factor.solve(&mut u);
    // Iterative refinement: thin shells make K ill-conditioned (membrane vs bending
    // stiffness); refinement makes the solve componentwise backward stable.
    let mut r = residual(&sys.k, &u, &f);
    for _ in 0..2 {
        let mut du = r.clone();
        factor.solve(&mut du);
        for (ui, di) in u.iter_mut().zip(&du) {
            *ui += di;
        }
        r = residual(&sys.k, &u, &f);
    }
    let fnorm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
    let rnorm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
    let unorm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
    let kr = sys.k.as_ref();
    let knorm = (0..u.len())
        .map(|j| kr.val_of_col(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    Ok(StaticSolution {
        displacements: sys.dofs.expand(&u),
        residual: if fnorm > 0.0 { rnorm / fnorm } else { rnorm },
        backward_error: rnorm / (knorm * unorm + fnorm).max(f64::MIN_POSITIVE),
        free_dofs: sys.dofs.free,
    })
}

/// `f - K u`.
fn residual(k: &faer::sparse::SparseColMat<usize, f64>, u: &[f64], f: &[f64]) -> Vec<f64> {
    let kr = k.as_ref();
    let mut r = f.to_vec();
    for j in 0..u.len() {
        for (i, v) in kr.row_idx_of_col(j).zip(kr.val_of_col(j)) {
            r[i] -= v * u[j];
        }
    }
    r
}
