//! The modal geometric stiffness of a body's reference load states (`[geometric_stiffness]`
//! in the body file): what the first-order terms of Wallrapp's standard input data carry
//! (Wallrapp, "Standardization of flexible body modeling in multibody system codes",
//! *Mech. Struct. Mach.* 22, 1994; Shabana, *Dynamics of Multibody Systems*, 3rd ed.,
//! sec. 6.10), for a floating frame whose motion loads the body by inertia.
//!
//! A material point at `s` (body axes) of a frame moving with origin acceleration `a_O`,
//! angular acceleration `alpha` and angular velocity `w` accelerates by
//! `a_O + alpha x s + w x (w x s)`: linear in the twelve amplitudes
//! `c = [a_O - g; alpha; wx^2, wy^2, wz^2, wx wy, wy wz, wz wx]`
//! (`modal::INERTIA_LOAD_STATES`). Load state j is the body under the inertia load
//! `f_j = -M a_j` of the acceleration field `a_j` of unit amplitude j, held at its
//! interfaces (the support its constraint modes already assume): `K_II u_I = f_I`,
//! `u_B = 0`. Its centroid membrane resultants `N_j` (`fem::stress::membrane_resultants`)
//! give the shell's geometric stiffness `K_G(N_j)` (`fem::assembly::assemble_geometric`),
//! and the body file stores its projection on the final modes,
//!
//! ```text
//! K_G,j = Phi^T K_G(N_j) Phi        (p x p, symmetric)
//! ```
//!
//! The stresses are linear in the loads, so a run's stiffening at amplitudes c is
//! `sum_j c_j K_G,j` (`mbd::flexible::geometric`).

use crate::space::BodySpace;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, Mat, Par};
use fem::assembly::{assemble_geometric, SystemMatrices};
use fem::eigen::LltFactor;
use modal::{GeometricStiffness, INERTIA_LOAD_STATES};
use rayon::prelude::*;

/// The centrifugal acceleration of space DOF `(x, q)` (its point and component) in load
/// state `j` (6-11) at unit amplitude: `e_i x_k + e_k x_i` for the product `wi wk`,
/// `e_i x_i - x` for the square `wi^2`; none on the rotation DOFs. (States 0-5, the
/// translations `t_k` and the rotations `e_k x x`, are the space's rigid motions.)
fn centrifugal(j: usize, x: [f64; 3], q: usize) -> f64 {
    if q >= 3 {
        return 0.0;
    }
    let unit = |a: usize, b: usize| f64::from(u8::from(a == b));
    if j < 9 {
        let i = j - 6;
        unit(q, i) * x[i] - x[q]
    } else {
        let (i, k) = [(0, 1), (1, 2), (2, 0)][j - 9];
        unit(q, i) * x[k] + unit(q, k) * x[i]
    }
}

/// The displacements of the body held at its interfaces under every load state's
/// inertia load (space DOFs x 12).
fn load_state_displacements(space: &BodySpace, factor: &LltFactor<'_>) -> Mat<f64> {
    let states = INERTIA_LOAD_STATES.len();
    let rigid = space.rigid_motions();
    let a = Mat::<f64>::from_fn(space.n, states, |d, j| {
        if j < 6 {
            return rigid[(d, j)];
        }
        let (x, q) = space.sites[d];
        centrifugal(j, x, q)
    });
    let mut f = Mat::<f64>::zeros(space.n, states);
    sparse_dense_matmul(
        f.as_mut(),
        Accum::Replace,
        space.m.as_ref(),
        a.as_ref(),
        -1.0,
        Par::Seq,
    );
    let mut u_i = Mat::<f64>::from_fn(space.i.len(), states, |ki, j| f[(space.i[ki], j)]);
    factor.solve_block(u_i.as_mut());
    let mut u = Mat::<f64>::zeros(space.n, states);
    for (ki, &d) in space.i.iter().enumerate() {
        for j in 0..states {
            u[(d, j)] = u_i[(ki, j)];
        }
    }
    u
}

/// `K_G,j = Phi^T K_G(N_j) Phi` of every inertia load state, with `phi` the final modes
/// on the model's free DOFs (`sys.dofs`) and `factor` the factor of `K_II`.
pub fn inertia_load_states(
    model: &fem::Model,
    sys: &SystemMatrices,
    space: &BodySpace,
    factor: &LltFactor<'_>,
    phi: &Mat<f64>,
) -> GeometricStiffness {
    let u = space.to_model(&load_state_displacements(space, factor));
    let p = phi.ncols();
    let n_all = 6 * model.mesh.nodes.len();
    let per_state: Vec<Vec<f64>> = (0..INERTIA_LOAD_STATES.len())
        .into_par_iter()
        .map(|j| {
            let mut nodal = vec![0.0; n_all];
            for (g, e) in sys.dofs.equation.iter().enumerate() {
                if let Some(e) = e {
                    nodal[g] = u[(*e, j)];
                }
            }
            let n = fem::stress::membrane_resultants(model, &nodal);
            let kg = assemble_geometric(model, &n);
            let mut kphi = Mat::<f64>::zeros(phi.nrows(), p);
            sparse_dense_matmul(
                kphi.as_mut(),
                Accum::Replace,
                kg.as_ref(),
                phi.as_ref(),
                1.0,
                Par::Seq,
            );
            let g = phi.transpose() * &kphi;
            let mut out = vec![0.0; p * p];
            for a in 0..p {
                for b in 0..p {
                    // Symmetrised: the products carry roundoff asymmetry.
                    out[a * p + b] = 0.5 * (g[(a, b)] + g[(b, a)]);
                }
            }
            out
        })
        .collect();
    GeometricStiffness {
        states: INERTIA_LOAD_STATES.iter().map(|s| s.to_string()).collect(),
        support: "interfaces held".into(),
        modes: p,
        matrices: per_state.concat(),
    }
}
