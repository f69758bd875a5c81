//! Projections onto the active constraints in the mass metric: velocities (after every
//! step with `projection`, and as the perfectly plastic impact of a locking latch) and
//! positions (Gauss-Newton).

use crate::dae;
use crate::data::Workspace;
use crate::model::Model;
use crate::state::State;
use nalgebra::{Vector3, Vector4};

/// `S = Phi_a M^-1 Phi_a^T` on the active rows and `M^-1 Phi_a^T` (zero-initialised, so
/// every entry is defined), for the projections. Events and projections are rare: these
/// small buffers may allocate.
fn active_schur(
    model: &Model,
    st: &State,
    y: &[f64],
    ws: &mut Workspace,
) -> (faer::Mat<f64>, faer::Mat<f64>) {
    let (m, n) = (st.n_active, model.dofs());
    let mut minv_phit = faer::Mat::<f64>::zeros(n, m);
    dae::update_flexible_mass(model, y, ws);
    dae::minv_phi_t(
        model,
        &ws.phi_q,
        &ws.row_bodies,
        &st.active[..m],
        &mut ws.flex,
        minv_phit.as_mut(),
    );
    let s = faer::Mat::<f64>::from_fn(m, m, |r, c| {
        (0..n)
            .map(|d| ws.phi_q[(st.active[r], d)] * minv_phit[(d, c)])
            .sum()
    });
    (s, minv_phit)
}

/// Velocity projection onto the active constraints' velocity level `Phi_q v + Phi_t = 0`:
/// `v <- v - M^-1 Phi_q^T S^-1 (Phi_q v + Phi_t)` (mass-weighted least change: a perfectly
/// plastic impact when a lock engages). `Phi_t` is a driver's prescribed rate: without it
/// a driven joint would come out of an impact at rest relative to its law.
pub(super) fn project_velocities(
    model: &Model,
    st: &State,
    t: f64,
    y: &mut [f64],
    ws: &mut Workspace,
) -> Vec<f64> {
    dae::constraints(model, st, t, y, ws);
    let m = st.n_active;
    if m == 0 {
        return Vec::new();
    }
    let v0 = ws.layout.vel0();
    let n = model.dofs();
    let (s, minv_phit) = active_schur(model, st, y, ws);
    let rhs = faer::Mat::<f64>::from_fn(m, 1, |r, _| {
        let row = st.active[r];
        ws.phi_t[row] + (0..n).map(|d| ws.phi_q[(row, d)] * y[v0 + d]).sum::<f64>()
    });
    let Ok(f) = s.llt(faer::Side::Lower) else {
        return vec![0.0; m];
    };
    let x = faer::linalg::solvers::Solve::solve(&f, rhs.as_ref());
    for d in 0..n {
        let dv: f64 = (0..m).map(|c| minv_phit[(d, c)] * x[(c, 0)]).sum();
        y[v0 + d] -= dv;
    }
    // x is the impulse of each row: delta v = -M^-1 Phi^T x.
    (0..m).map(|c| x[(c, 0)]).collect()
}

/// Position projection onto the active constraints (two Gauss-Newton iterations in the
/// mass metric): `dq = -M^-1 Phi_q^T S^-1 Phi`, applied as `dr` and a body-axes rotation
/// `dpi` (`p <- p + 1/2 L(p)^T dpi`, renormalised).
pub(super) fn project_positions(
    model: &Model,
    st: &State,
    t: f64,
    y: &mut [f64],
    ws: &mut Workspace,
) {
    let l = ws.layout;
    for _ in 0..2 {
        dae::constraints(model, st, t, y, ws);
        let m = st.n_active;
        if m == 0 {
            return;
        }
        let (s, minv_phit) = active_schur(model, st, y, ws);
        let rhs = faer::Mat::<f64>::from_fn(m, 1, |r, _| ws.phi[st.active[r]]);
        let Ok(f) = s.llt(faer::Side::Lower) else {
            return;
        };
        let x = faer::linalg::solvers::Solve::solve(&f, rhs.as_ref());
        for b in 0..model.bodies.len() {
            let dq: Vec<f64> = (0..6)
                .map(|k| {
                    -(0..m)
                        .map(|c| minv_phit[(6 * b + k, c)] * x[(c, 0)])
                        .sum::<f64>()
                })
                .collect();
            for k in 0..3 {
                y[l.r(b) + k] += dq[k];
            }
            let i = l.p(b);
            let p = Vector4::new(y[i], y[i + 1], y[i + 2], y[i + 3]);
            let pn = p + 0.5
                * crate::kinematics::l_matrix(&p).transpose()
                * Vector3::new(dq[3], dq[4], dq[5]);
            let pn = pn / pn.norm();
            for k in 0..4 {
                y[i + k] = pn[k];
            }
        }
        let nb6 = 6 * model.bodies.len();
        for fb in &model.flexible {
            let e = l.eta(fb);
            for a in 0..fb.modes() {
                let d = nb6 + fb.eta0 + a;
                y[e + a] -= (0..m).map(|c| minv_phit[(d, c)] * x[(c, 0)]).sum::<f64>();
            }
        }
    }
}
