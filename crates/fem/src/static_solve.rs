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
    let mut ku = vec![0.0; u.len()];
    let kr = sys.k.as_ref();
    for j in 0..u.len() {
        for (i, v) in kr.row_idx_of_col(j).zip(kr.val_of_col(j)) {
            ku[i] += v * u[j];
        }
    }
    let fnorm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
    let rnorm = ku.iter().zip(&f).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    Ok(StaticSolution {
        displacements: sys.dofs.expand(&u),
        residual: if fnorm > 0.0 { rnorm / fnorm } else { rnorm },
        free_dofs: sys.dofs.free,
    })
}
