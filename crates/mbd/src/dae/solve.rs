//! The constraint solve of an evaluation: the Schur complement `S = Phi_q M^-1 Phi_q^T`
//! on the active rows, its factor (dense below [`SMALL_SCHUR`] rows, faer's beyond), the
//! multipliers with their refinement, and the accelerations `M^-1 (Q - Phi_q^T lambda)`.

use super::{constraints, from_body_axes, to_body_axes, Workspace};
use crate::flexible::inertia::{dot, FlexWork};
use crate::model::Model;
use crate::sparse_schur::SparseSchur;
use crate::state::State;
use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt;
use faer::reborrow::*;
use faer::{Conj, Mat, Par};
use nalgebra::Vector3;

/// Accelerations and multipliers through the Schur complement on the active rows.
pub(crate) fn solve_accelerations(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    dy: &mut [f64],
    ws: &mut Workspace,
) -> bool {
    let l = ws.layout;
    ws.lambda.iter_mut().for_each(|v| *v = 0.0);
    ws.schur_in_sparse = false;
    let m = st.n_active;
    if m > 0 {
        constraints(model, st, t, y, ws);
        // Each row touches at most two bodies (`row_bodies`): M^-1 Phi_a^T, Phi_dot, the
        // Schur complement and Phi M^-1 Q are formed on those 6-column blocks only (the
        // rest of Phi_q is zero), O(m^2) instead of O(m^2 n).
        minv_phi_t(
            model,
            &ws.phi_q,
            &ws.row_bodies,
            &st.active[..m],
            &mut ws.flex,
            ws.minv_phit.as_mut(),
        );
        // The active rows' gradients as contiguous columns (phi_q is row-strided), on
        // their bodies' DOFs only: every product below is a dot of contiguous slices.
        for (r, &row) in st.active[..m].iter().enumerate() {
            let br = ws.row_bodies[row];
            let col = ws.phi_rows.col_as_slice_mut(r);
            for &b in br.iter().filter(|&&b| b != usize::MAX) {
                let (rigid, modal) = model.body_dofs(b);
                for d in rigid.chain(modal) {
                    col[d] = ws.phi_q[(row, d)];
                }
            }
        }
        if m > SMALL_SCHUR && sparse_schur_applies(model, st, ws) {
            form_rhs(model, st, &y[l.vel0()..], ws, m);
            if !factor_sparse_schur(model, ws) {
                ws.failure = Some(format!(
                    "singular constraint Jacobian ({m} independent equations in use)"
                ));
                return false;
            }
            solve_with_schur_factor(ws, m);
            for (r, &row) in st.active[..m].iter().enumerate() {
                ws.lambda[row] = ws.rhs_small[r];
            }
        } else if m <= SMALL_SCHUR {
            form_schur(model, st, &y[l.vel0()..], ws, m);
            if !factor_small_schur(model, st, y, ws, m) {
                ws.failure = Some(format!("singular constraint Jacobian ({m} independent equations in use; a special configuration or nearly dependent equations)"));
                return false;
            }
            crate::dense::prepare_solve(&mut ws.schur_small[..m * m], m);
            crate::dense::solve_in_place(&ws.schur_small[..m * m], m, &mut ws.rhs_small[..m]);
            for (r, &row) in st.active[..m].iter().enumerate() {
                ws.lambda[row] = ws.rhs_small[r];
            }
        } else {
            form_schur(model, st, &y[l.vel0()..], ws, m);
            if !solve_schur_faer(ws, st, m) {
                ws.failure = Some(format!(
                    "singular constraint Jacobian ({m} independent equations in use)"
                ));
                return false;
            }
        }
    }
    accelerations_from_multipliers(model, dy, ws);
    if m > 0 {
        refine_multipliers(model, st, dy, ws);
    }
    true
}

/// The accelerations and multipliers again at the state of the last
/// [`solve_accelerations`] after only the forces `ws.tau` changed (geometric stiffening's
/// solved states, joint friction's passes): its rows, `M^-1 Phi_q^T`, `gamma_hat` and
/// Schur factor serve as they are, and only the right-hand side `Phi_q M^-1 Q - gamma_hat`
/// is formed anew, O(m n_row) instead of the complement's O(m^2 n_row) and its factor.
pub(crate) fn resolve_accelerations(model: &Model, st: &State, dy: &mut [f64], ws: &mut Workspace) {
    ws.lambda.iter_mut().for_each(|v| *v = 0.0);
    let m = st.n_active;
    if m > 0 {
        for (r, &row) in st.active[..m].iter().enumerate() {
            let xr = ws.minv_phit.col_as_slice(r);
            let mut pq = 0.0;
            for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
                let (rigid, modal) = model.body_dofs(b);
                for range in [rigid, modal] {
                    pq += dot(&xr[range.clone()], &ws.tau[range]);
                }
            }
            ws.rhs_small[r] = pq - ws.gamma_hat[r];
        }
        // A row the factor dropped gets 0 from the solve (its pivot is infinite).
        solve_with_schur_factor(ws, m);
        for (r, &row) in st.active[..m].iter().enumerate() {
            ws.lambda[row] = ws.rhs_small[r];
        }
    }
    accelerations_from_multipliers(model, dy, ws);
    if m > 0 {
        refine_multipliers(model, st, dy, ws);
    }
}

/// The Schur complement `Phi_q M^-1 Phi_q^T` of the active rows (both triangles) into
/// `schur_small`, and the right-hand side ([`form_rhs`]); `v` the velocities.
fn form_schur(model: &Model, st: &State, v: &[f64], ws: &mut Workspace, m: usize) {
    form_rhs(model, st, v, ws, m);
    for (r, &row) in st.active[..m].iter().enumerate() {
        let pr = ws.phi_rows.col_as_slice(r);
        // The Schur complement is symmetric: the lower triangle, mirrored.
        for (c, &col) in st.active[..=r].iter().enumerate() {
            let sum = shared_dot(model, ws, [row, col], pr, ws.minv_phit.col_as_slice(c));
            ws.schur_small[c * m + r] = sum;
            ws.schur_small[r * m + c] = sum;
        }
    }
}

/// The right-hand side `Phi_q M^-1 Q - gamma_hat` into `rhs_small` and `gamma_hat`
/// (Baumgarte's `gamma - 2 alpha Phi_dot - beta^2 Phi`), from `minv_phit` and
/// `phi_rows`; `v` the velocities.
fn form_rhs(model: &Model, st: &State, v: &[f64], ws: &mut Workspace, m: usize) {
    let baum = model.baumgarte;
    for (r, &row) in st.active[..m].iter().enumerate() {
        let mut phidot = ws.phi_t[row];
        let mut pq = 0.0;
        let pr = ws.phi_rows.col_as_slice(r);
        let xr = ws.minv_phit.col_as_slice(r);
        for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
            let (rigid, modal) = model.body_dofs(b);
            for range in [rigid, modal] {
                phidot += dot(&pr[range.clone()], &v[range.clone()]);
                pq += dot(&xr[range.clone()], &ws.tau[range]);
            }
        }
        let gamma = ws.gamma[row] - 2.0 * baum.alpha * phidot - baum.beta * baum.beta * ws.phi[row];
        ws.rhs_small[r] = pq - gamma;
        ws.gamma_hat[r] = gamma;
    }
}

/// Whether this evaluation's Schur complement goes through [`SparseSchur`]: the analysis
/// of the active rows is redone when they changed (outside the steps' evaluations: at
/// the first one after a lock or a rank change), and says whether it is sparse enough.
fn sparse_schur_applies(model: &Model, st: &State, ws: &mut Workspace) -> bool {
    let active = &st.active[..st.n_active];
    if !ws.sparse_schur.as_ref().is_some_and(|s| s.is_for(active)) {
        ws.sparse_schur = Some(SparseSchur::analyse(model, &ws.row_bodies, active));
    }
    ws.sparse_schur.as_ref().is_some_and(|s| s.worth_it)
}

/// Forms and factors the sparse Schur complement; false if it is not positive definite.
fn factor_sparse_schur(model: &Model, ws: &mut Workspace) -> bool {
    let mut sparse = ws
        .sparse_schur
        .take()
        .expect("analysed by sparse_schur_applies");
    let ok = sparse.factor(model, &ws.phi_rows, &ws.minv_phit);
    ws.schur_in_sparse = ok;
    ws.sparse_schur = Some(sparse);
    ok
}

/// `x . y` over the DOFs of the bodies rows `rows[0]` and `rows[1]` share (the only
/// ones where both are non-zero).
fn shared_dot(model: &Model, ws: &Workspace, rows: [usize; 2], x: &[f64], y: &[f64]) -> f64 {
    let (br, bc) = (ws.row_bodies[rows[0]], ws.row_bodies[rows[1]]);
    let mut sum = 0.0;
    for &b in br
        .iter()
        .filter(|&&b| b != usize::MAX && (b == bc[0] || b == bc[1]))
    {
        let (rigid, modal) = model.body_dofs(b);
        sum += dot(&x[rigid.clone()], &y[rigid]);
        sum += dot(&x[modal.clone()], &y[modal]);
    }
    sum
}

/// Factors the dense Schur complement. A row the rank test kept can become dependent
/// between its checks (a loop passing a configuration where a flexible mode stops
/// resolving a redundancy), and its pivot then falls to roundoff. A pivot below
/// [`SCHUR_DROP`] of its diagonal is only a hint (in the `M^-1` metric a point mass's
/// tiny inertia makes independent rows look dependent): the rows' Gram matrix in the
/// rank test's metric decides, factored beside a fresh Schur complement, and a row it
/// finds dependent (independent by less than `RANK_TOL`) is left out of this
/// evaluation's solve, its multiplier 0. False if the factor fails otherwise.
fn factor_small_schur(model: &Model, st: &State, y: &[f64], ws: &mut Workspace, m: usize) -> bool {
    let s = &mut ws.schur_small[..m * m];
    match crate::dense::cholesky_dropping_in_place(s, m, SCHUR_DROP, &mut ws.schur_dropped[..m]) {
        None => return false,
        Some(0) => return true,
        Some(_) => {}
    }
    form_schur(model, st, &y[ws.layout.vel0()..], ws, m);
    for (r, &row) in st.active[..m].iter().enumerate() {
        for (c, &col) in st.active[..=r].iter().enumerate() {
            let (pr, pc) = (ws.phi_rows.col_as_slice(r), ws.phi_rows.col_as_slice(c));
            let mut sum = 0.0;
            let (br, bc) = (ws.row_bodies[row], ws.row_bodies[col]);
            for &b in br
                .iter()
                .filter(|&&b| b != usize::MAX && (b == bc[0] || b == bc[1]))
            {
                let (rigid, modal) = model.body_dofs(b);
                for d in rigid.chain(modal) {
                    sum += pr[d] * ws.rank_weight[d] * pc[d];
                }
            }
            ws.gram_small[c * m + r] = sum;
            ws.gram_small[r * m + c] = sum;
        }
    }
    let tol = crate::redundancy::RANK_TOL * crate::redundancy::RANK_TOL;
    match crate::dense::cholesky_pair_dropping_in_place(
        &mut ws.schur_small[..m * m],
        &mut ws.gram_small[..m * m],
        m,
        tol,
        &mut ws.schur_dropped[..m],
    ) {
        None => false,
        Some(dropped) => {
            ws.dropped_solves += usize::from(dropped > 0);
            true
        }
    }
}

/// Iterative refinement of the multipliers on the acceleration-level constraint
/// `Phi_q v_dot = gamma_hat`, with the Schur factor already computed. Forming
/// `S = Phi_q M^-1 Phi_q^T` squares the conditioning: a point mass (J = 1e-12 m L^2)
/// puts `L^2 / J` beside `1 / m` in one entry, and the multipliers' roundoff, divided by
/// J, returns as spin accelerations of 1e-3 rad/s^2 that no constraint holds. Each step
/// solves `S dlambda = Phi_q v_dot - gamma_hat` and corrects
/// `v_dot -= M^-1 Phi_q^T dlambda`; it converges while `cond(S) eps < 1` (to J/(m L^2) of
/// about 1e-15) and leaves `Phi_q v_dot = gamma_hat` to roundoff in the accelerations'
/// own scale. A well-conditioned system already meets the test and costs one residual.
fn refine_multipliers(model: &Model, st: &State, dy: &mut [f64], ws: &mut Workspace) {
    let vel0 = ws.layout.vel0();
    let m = st.n_active;
    for _ in 0..REFINEMENTS {
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for r in 0..m {
            if m <= SMALL_SCHUR && ws.schur_dropped[r] {
                ws.rhs_small[r] = 0.0;
                continue;
            }
            let row = st.active[r];
            let pr = ws.phi_rows.col_as_slice(r);
            let (mut s, mut size) = (0.0, ws.gamma_hat[r].abs());
            for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
                let (rigid, modal) = model.body_dofs(b);
                // Each range as a pair of slices: a loop without index checks.
                for dofs in [rigid, modal] {
                    let a = &dy[vel0 + dofs.start..vel0 + dofs.end];
                    for (p, a) in pr[dofs].iter().zip(a) {
                        let term = p * a;
                        s += term;
                        size += term.abs();
                    }
                }
            }
            let res = s - ws.gamma_hat[r];
            ws.rhs_small[r] = res;
            worst = worst.max(res.abs());
            scale = scale.max(size);
        }
        if !(worst > 8.0 * f64::EPSILON * scale) {
            return;
        }
        solve_with_schur_factor(ws, m);
        for r in 0..m {
            let row = st.active[r];
            let dl = ws.rhs_small[r];
            ws.lambda[row] += dl;
            let xr = ws.minv_phit.col_as_slice(r);
            for &b in ws.row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
                let (rigid, modal) = model.body_dofs(b);
                for dofs in [rigid, modal] {
                    let a = &mut dy[vel0 + dofs.start..vel0 + dofs.end];
                    for (a, x) in a.iter_mut().zip(&xr[dofs]) {
                        *a -= x * dl;
                    }
                }
            }
        }
    }
}

/// At most this many refinement steps (each gains a factor `1 / (cond(S) eps)`).
const REFINEMENTS: usize = 2;

/// `rhs_small <- S^-1 rhs_small` with the factor the last solve left (dense or faer).
pub(crate) fn solve_with_schur_factor(ws: &mut Workspace, m: usize) {
    if m > SMALL_SCHUR && ws.schur_in_sparse {
        if let Some(sparse) = ws.sparse_schur.as_mut() {
            sparse.solve(&mut ws.rhs_small[..m]);
            return;
        }
    }
    if m <= SMALL_SCHUR {
        crate::dense::solve_in_place(&ws.schur_small[..m * m], m, &mut ws.rhs_small[..m]);
        return;
    }
    for r in 0..m {
        ws.rhs[(r, 0)] = ws.rhs_small[r];
    }
    let stack = MemStack::new(&mut ws.stack);
    llt::solve::solve_in_place_with_conj(
        ws.schur.as_ref().submatrix(0, 0, m, m),
        Conj::No,
        ws.rhs.as_mut().subrows_mut(0, m),
        Par::Seq,
        stack,
    );
    for r in 0..m {
        ws.rhs_small[r] = ws.rhs[(r, 0)];
    }
}

/// A Schur pivot at or below this fraction of its diagonal (a row independent of the
/// others by less than 1e-5 in the `M^-1` metric; its multiplier would carry roundoff
/// amplified by 1e10) sends the factor to the rank test's metric to decide
/// ([`factor_small_schur`]).
const SCHUR_DROP: f64 = 1e-10;

/// Up to this many active rows the Schur complement goes through [`crate::dense`]; beyond,
/// faer's blocked Cholesky wins.
pub(crate) const SMALL_SCHUR: usize = 48;

/// The Schur solve through faer (large m): from the column-major buffer into the faer
/// matrix, factor, solve, multipliers.
fn solve_schur_faer(ws: &mut Workspace, st: &State, m: usize) -> bool {
    for c in 0..m {
        for r in 0..m {
            ws.schur[(r, c)] = ws.schur_small[c * m + r];
        }
        ws.rhs[(c, 0)] = ws.rhs_small[c];
    }
    {
        let mut s = ws.schur.as_mut().submatrix_mut(0, 0, m, m);
        let stack = MemStack::new(&mut ws.stack);
        if llt::factor::cholesky_in_place(
            s.rb_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_err()
        {
            return false;
        }
        let stack = MemStack::new(&mut ws.stack);
        llt::solve::solve_in_place_with_conj(
            s.rb(),
            Conj::No,
            ws.rhs.as_mut().subrows_mut(0, m),
            Par::Seq,
            stack,
        );
        for (r, &row) in st.active[..m].iter().enumerate() {
            ws.lambda[row] = ws.rhs[(r, 0)];
        }
    }
    true
}

/// `v_dot = M^-1 (Q - Phi_q^T lambda)` per body.
pub(crate) fn accelerations_from_multipliers(model: &Model, dy: &mut [f64], ws: &mut Workspace) {
    let l = ws.layout;
    for (b, body) in model.bodies.iter().enumerate() {
        if let Some(fi) = body.flex {
            let fb = &model.flexible[fi];
            let fw = &mut ws.flex[fi];
            // A, like the factor, from this evaluation's `flexible_terms`.
            let a = fw.rotation;
            let (rigid, modal) = model.body_dofs(b);
            // `lambda` is 0 on the rows not in the solve.
            for (i, d) in rigid.chain(modal).enumerate() {
                let mut s = ws.tau[d];
                for &row in &ws.body_rows[b] {
                    s -= ws.phi_q[(row, d)] * ws.lambda[row];
                }
                fw.rhs[i] = s;
            }
            to_body_axes(&a, &mut fw.rhs);
            fw.solve_rhs();
            from_body_axes(&a, &mut fw.rhs);
            for k in 0..3 {
                dy[l.v(b) + k] = fw.rhs[k];
                dy[l.w(b) + k] = fw.rhs[3 + k];
            }
            let ed = l.eta_dot(fb);
            let nm = fb.modes();
            dy[ed..ed + nm].copy_from_slice(&fw.rhs[6..6 + nm]);
            continue;
        }
        let mut f = [0.0; 6];
        for k in 0..6 {
            let mut s = ws.tau[6 * b + k];
            for &row in &ws.body_rows[b] {
                s -= ws.phi_q[(row, 6 * b + k)] * ws.lambda[row];
            }
            f[k] = s;
        }
        for k in 0..3 {
            dy[l.v(b) + k] = f[k] / body.mass;
        }
        let wd = body.inertia_b_inv * Vector3::new(f[3], f[4], f[5]);
        for k in 0..3 {
            dy[l.w(b) + k] = wd[k];
        }
    }
}

/// `M^-1 Phi_a^T` for the given rows into `out` (column c for `rows[c]`): for a rigid
/// body translational entries divided by the mass, rotational ones through the inverse
/// body inertia; for a flexible body through its factored `M(eta)` (in `flex`, set by
/// [`update_flexible_mass`]). Only the blocks of each row's (at most two) bodies are
/// written; the rest of the column is zero in `Phi_q` and left as it is in `out`.
pub fn minv_phi_t(
    model: &Model,
    phi_q: &Mat<f64>,
    row_bodies: &[[usize; 2]],
    rows: &[usize],
    flex: &mut [FlexWork],
    mut out: faer::MatMut<'_, f64>,
) {
    for (c, &row) in rows.iter().enumerate() {
        for &b in row_bodies[row].iter().filter(|&&b| b != usize::MAX) {
            let body = &model.bodies[b];
            if let Some(fi) = body.flex {
                let fw = &mut flex[fi];
                let (rigid, modal) = model.body_dofs(b);
                for (i, d) in rigid.clone().chain(modal.clone()).enumerate() {
                    fw.rhs[i] = phi_q[(row, d)];
                }
                let a = fw.rotation;
                to_body_axes(&a, &mut fw.rhs);
                fw.solve_rhs();
                from_body_axes(&a, &mut fw.rhs);
                for (i, d) in rigid.chain(modal).enumerate() {
                    out[(d, c)] = fw.rhs[i];
                }
                continue;
            }
            for k in 0..3 {
                out[(6 * b + k, c)] = phi_q[(row, 6 * b + k)] / body.mass;
            }
            let rot = Vector3::new(
                phi_q[(row, 6 * b + 3)],
                phi_q[(row, 6 * b + 4)],
                phi_q[(row, 6 * b + 5)],
            );
            let x = body.inertia_b_inv * rot;
            for k in 0..3 {
                out[(6 * b + 3 + k, c)] = x[k];
            }
        }
    }
}
