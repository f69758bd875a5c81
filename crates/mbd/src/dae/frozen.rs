//! The derivative with the constraint solution held: what the structured Jacobian
//! (`mbd::jacobian`) differences. At y, with the multipliers `lambda0` and the
//! accelerations `a0` of a full evaluation at a nearby base state held fixed,
//!
//! ```text
//! a_lambda(y) = M(y)^-1 (Q(y) - Phi_q(y)^T lambda0)            (per body)
//! c(y)        = Phi_q(y) a0 - gamma_hat(y)                    (per active row)
//! ```
//!
//! Both are local: a body's `a_lambda` depends on its own coordinates and those of the
//! bodies it shares a joint or a force element with, a row's `c` on its two bodies. The
//! full derivative follows by the implicit function of the constraint solve,
//! `S dlambda = Phi_q da_lambda + dc`, `da = da_lambda - M^-1 Phi_q^T dlambda`. The
//! states whose loads are the solution itself (geometric stiffening's acceleration and
//! interface states, joint friction's normal loads) are evaluated at the held solution:
//! their dependence on it is left out, second order in a small prestress or a friction
//! coefficient.

use super::solve::accelerations_from_multipliers;
use super::{add_solved_stiffening, applied_forces, constraints, kinematics, Workspace};
use crate::force;
use crate::model::Model;
use crate::state::State;

/// `f` at y with the solution held (module docs): the position rates and `a_lambda` into
/// `dy` (the dissipated power too), `c` of every active row (in solve order) into
/// `residual`. `f0` is the full derivative at the base state (its accelerations are
/// `a0`), `lambda0` its multipliers (one per row). False if the evaluation broke down.
#[allow(clippy::too_many_arguments)]
pub fn frozen_derivative(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    f0: &[f64],
    lambda0: &[f64],
    dy: &mut [f64],
    residual: &mut [f64],
    ws: &mut Workspace,
) -> bool {
    let l = ws.layout;
    kinematics(model, y, dy, l);
    let Some(mut power) = applied_forces(model, st, y, ws) else {
        return false;
    };
    ws.lambda.copy_from_slice(lambda0);
    let m = st.n_active;
    if m > 0 {
        constraints(model, st, t, y, ws);
    }
    add_solved_stiffening(model, st, t, y, f0, ws);
    if force::friction::present(model) {
        power += force::friction::apply_at_multipliers(model, y, ws);
    }
    dy[l.dissipated()] = power;
    accelerations_from_multipliers(model, dy, ws);
    let (v, a0) = (&y[l.vel0()..], &f0[l.vel0()..]);
    let baum = model.baumgarte;
    for (r, &row) in st.active[..m].iter().enumerate() {
        let (mut phidot, mut pa) = (ws.phi_t[row], 0.0);
        for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
            let (rigid, modal) = model.body_dofs(b);
            for d in rigid.chain(modal) {
                phidot += ws.phi_q[(row, d)] * v[d];
                pa += ws.phi_q[(row, d)] * a0[d];
            }
        }
        let gamma_hat =
            ws.gamma[row] - 2.0 * baum.alpha * phidot - baum.beta * baum.beta * ws.phi[row];
        residual[r] = pa - gamma_hat;
    }
    true
}
