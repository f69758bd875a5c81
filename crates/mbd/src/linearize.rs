//! The linearised system: the small-motion modes of a constrained system about a state
//! at rest (a static equilibrium), in independent coordinates through the constraint
//! null space.
//!
//! With `v` the generalised velocities (per body `r_dot` in W and `w_B`, then the modal
//! rates) and `G = Phi_q` the active constraint rows at the state, the motions the
//! constraints allow to first order are `dx = N z`, `N` an orthonormal basis of the null
//! space of `G` (its right singular vectors of zero singular value). Perturbing the
//! positions along `N` (translations added, rotations composed in body axes
//! `R_WB exp(dtheta_B~)`, modal coordinates added) and the velocities by `N z_dot`, the
//! DAE's accelerations `a` are differenced centrally: `K = da/dz`, `C = da/dz_dot`
//! (n x k). Their constraint part lies in the span of `M^-1 G^T`: the projection
//! `P = I - M^-1 G^T (G M^-1 G^T)^-1 G` removes it (`G P = 0`), so
//!
//! ```text
//! z_ddot = N^T P K z + N^T P C z_dot,     A = [ 0  I ; N^T P K   N^T P C ]
//! ```
//!
//! and the eigenvalues `lambda` of A are the system's: undamped frequency `|lambda|`,
//! damping ratio `-Re(lambda) / |lambda|`, damped frequency `|Im(lambda)|`. At rest the
//! velocity-quadratic terms and `gamma` vanish to first order and the central difference
//! cancels the Baumgarte terms (`Phi` is second order along `N`, `Phi_dot = G N z_dot = 0`).
//! About steady motion (a spinning body) the moving null space adds terms this does not
//! carry: [`linearize`] refuses a state that is not at rest.

use crate::dae::{self, Workspace};
use crate::model::Model;
use crate::state::State;
use crate::{MbdError, Result};
use faer::linalg::solvers::Solve;
use faer::Mat;
use nalgebra::{Matrix3, Rotation3, Vector3, Vector4};

/// One system mode: a complex-conjugate pair of A's eigenvalues (or a real one).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SystemMode {
    /// The eigenvalue `lambda = re + i im` (im >= 0), rad/s.
    pub re: f64,
    pub im: f64,
    /// `|lambda| / 2 pi`.
    pub frequency_hz: f64,
    /// `|Im(lambda)| / 2 pi`.
    pub damped_frequency_hz: f64,
    /// `-Re(lambda) / |lambda|` (0 for a rigid mode).
    pub damping_ratio: f64,
    /// The mode's generalised coordinates `N Re(u)` (u the eigenvector's position part,
    /// scaled to unit largest entry): per body `dr_W`, `dtheta_B`, then modal coordinates.
    pub shape: Vec<f64>,
}

/// The linearisation of a model about a state.
#[derive(Clone, Debug)]
pub struct Linearization {
    pub t: f64,
    /// Generalised velocities n, independent coordinates k (n minus the active rows).
    pub dofs: usize,
    pub coordinates: usize,
    /// N (n x k), orthonormal columns.
    pub null_space: Mat<f64>,
    /// A (2k x 2k): `[z; z_dot]' = A [z; z_dot]`.
    pub a: Mat<f64>,
    /// Zero eigenvalue pairs: rigid-body (or mechanism) modes, `|lambda|` below 1e-6 of
    /// the largest.
    pub rigid_modes: usize,
    /// The other modes by frequency, one per conjugate pair or real eigenvalue.
    pub modes: Vec<SystemMode>,
    /// Largest acceleration at the state itself (0 at an equilibrium).
    pub residual_acceleration: f64,
}

/// Central-difference step in the independent coordinates (m, rad, unit-mass modal).
const STEP: f64 = 1e-6;

/// `y` moved by `eps * dx` (generalised coordinates, body-axes rotations).
fn perturbed(model: &Model, y0: &[f64], dx: &[f64], eps: f64, l: dae::Layout) -> Vec<f64> {
    let mut y = y0.to_vec();
    for b in 0..model.bodies.len() {
        for k in 0..3 {
            y[l.r(b) + k] += eps * dx[6 * b + k];
        }
        let p0 = Vector4::new(y0[l.p(b)], y0[l.p(b) + 1], y0[l.p(b) + 2], y0[l.p(b) + 3]);
        let th = eps * Vector3::new(dx[6 * b + 3], dx[6 * b + 4], dx[6 * b + 5]);
        let r: Matrix3<f64> = crate::kinematics::rotation(&p0) * Rotation3::new(th).matrix();
        let mut p = crate::kinematics::from_rotation(&r);
        if p.dot(&p0) < 0.0 {
            p = -p;
        }
        for k in 0..4 {
            y[l.p(b) + k] = p[k];
        }
        let (_, modal) = model.body_dofs(b);
        if let Some(f) = model.bodies[b].flex {
            let e0 = l.eta(&model.flexible[f]);
            for (i, d) in modal.enumerate() {
                y[e0 + i] += eps * dx[d];
            }
        }
    }
    y
}

/// The accelerations `v_dot` at `y`.
fn accelerations(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    ws: &mut Workspace,
) -> Result<Vec<f64>> {
    let mut dy = vec![0.0; y.len()];
    if !dae::derivative(model, st, t, y, &mut dy, ws) {
        let why = ws
            .failure
            .clone()
            .unwrap_or_else(|| "the constraint solve failed".into());
        return Err(MbdError::Integration(format!(
            "linearize at t = {t}: {why}"
        )));
    }
    let v0 = ws.layout.vel0();
    Ok(dy[v0..v0 + model.dofs()].to_vec())
}

/// The linearisation of `scene` about its state at time `at` (the run integrated to it,
/// [`crate::simulate::state_at`]); `file` labels errors. What `flexmb linearize` and the
/// Python package call.
pub fn linearize_scene(scene: &crate::scene::Scene, file: &str, at: f64) -> Result<Linearization> {
    if !(at >= 0.0) {
        return Err(MbdError::Integration(format!(
            "linearize at t = {at}: expected a time >= 0"
        )));
    }
    let (model, init) = scene.build(file)?;
    let settings = crate::simulate::Settings::from_spec(&scene.simulation);
    let (st, y) = crate::simulate::state_at(&model, &init, &settings, at)?;
    linearize(&model, &st, at, &y)
}

/// The linearisation about the state `(st, y)` at time `t` (see the module's equations).
/// Errors if the state is moving (velocities above 1e-9).
pub fn linearize(model: &Model, st: &State, t: f64, y: &[f64]) -> Result<Linearization> {
    let mut ws = Workspace::new(model);
    let l = ws.layout;
    let n = model.dofs();
    let vmax = y[l.vel0()..l.vel0() + n]
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    if vmax > 1e-9 {
        return Err(MbdError::Integration(format!(
            "linearize at t = {t}: the state moves (velocities up to {vmax:.3e}); only a state at rest (a static equilibrium) is linearised so far"
        )));
    }
    let a0 = accelerations(model, st, t, y, &mut ws)?;
    let residual = a0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    dae::constraints(model, st, t, y, &mut ws);
    let rows: Vec<usize> = st.active().to_vec();
    let m = rows.len();
    let g = Mat::from_fn(m, n, |i, d| ws.phi_q[(rows[i], d)]);
    let null = null_space(&g)?;
    let k = null.ncols();
    // M^-1 G^T (n x m) at the state (the flexible mass factors are set by `accelerations`).
    let mut w_gt = Mat::zeros(n, m);
    dae::update_flexible_mass(model, y, &mut ws);
    dae::minv_phi_t(
        model,
        &ws.phi_q,
        &ws.row_bodies,
        &rows,
        &mut ws.flex,
        w_gt.as_mut(),
    );
    // G M^-1 G^T, factored once for every column's projection.
    let s_lu = (&g * &w_gt).full_piv_lu();
    let project = |da: &mut [f64]| {
        if m == 0 {
            return;
        }
        let gd = Mat::from_fn(m, 1, |i, _| (0..n).map(|d| g[(i, d)] * da[d]).sum::<f64>());
        let mu = s_lu.solve(&gd);
        for d in 0..n {
            da[d] -= (0..m).map(|i| w_gt[(d, i)] * mu[(i, 0)]).sum::<f64>();
        }
    };
    let mut kz = Mat::zeros(k, k);
    let mut cz = Mat::zeros(k, k);
    for j in 0..k {
        let dx: Vec<f64> = (0..n).map(|d| null[(d, j)]).collect();
        let ap = accelerations(model, st, t, &perturbed(model, y, &dx, STEP, l), &mut ws)?;
        let am = accelerations(model, st, t, &perturbed(model, y, &dx, -STEP, l), &mut ws)?;
        let mut dk: Vec<f64> = (0..n).map(|d| (ap[d] - am[d]) / (2.0 * STEP)).collect();
        let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
        for d in 0..n {
            yp[l.vel0() + d] += STEP * dx[d];
            ym[l.vel0() + d] -= STEP * dx[d];
        }
        let vp = accelerations(model, st, t, &yp, &mut ws)?;
        let vm = accelerations(model, st, t, &ym, &mut ws)?;
        let mut dc: Vec<f64> = (0..n).map(|d| (vp[d] - vm[d]) / (2.0 * STEP)).collect();
        project(&mut dk);
        project(&mut dc);
        for i in 0..k {
            kz[(i, j)] = (0..n).map(|d| null[(d, i)] * dk[d]).sum::<f64>();
            cz[(i, j)] = (0..n).map(|d| null[(d, i)] * dc[d]).sum::<f64>();
        }
    }
    let a = Mat::from_fn(2 * k, 2 * k, |i, j| match (i < k, j < k) {
        (true, true) => 0.0,
        (true, false) => f64::from(u8::from(j - k == i)),
        (false, true) => kz[(i - k, j)],
        (false, false) => cz[(i - k, j - k)],
    });
    let (rigid_modes, modes) = system_modes(&a, &null)?;
    Ok(Linearization {
        t,
        dofs: n,
        coordinates: k,
        null_space: null,
        a,
        rigid_modes,
        modes,
        residual_acceleration: residual,
    })
}

/// An orthonormal basis of the null space of `g` (m x n): the right singular vectors of
/// the singular values below 1e-10 of the largest (and those beyond m).
fn null_space(g: &Mat<f64>) -> Result<Mat<f64>> {
    let n = g.ncols();
    if g.nrows() == 0 {
        return Ok(Mat::identity(n, n));
    }
    let svd = g.svd().map_err(|e| {
        MbdError::Integration(format!(
            "linearize: the SVD of the constraint Jacobian failed: {e:?}"
        ))
    })?;
    let s = svd.S().column_vector();
    let smax = (0..s.nrows()).fold(0.0f64, |a, i| a.max(s[i]));
    let rank = (0..s.nrows()).filter(|&i| s[i] > 1e-10 * smax).count();
    let v = svd.V();
    Ok(Mat::from_fn(n, n - rank, |d, j| v[(d, rank + j)]))
}

/// The eigenvalues of `a` as modes: near-zero pairs counted as rigid modes, the others
/// one per conjugate pair (im >= 0), by frequency.
fn system_modes(a: &Mat<f64>, null: &Mat<f64>) -> Result<(usize, Vec<SystemMode>)> {
    let k = null.ncols();
    if k == 0 {
        return Ok((0, Vec::new()));
    }
    let evd = a.eigen().map_err(|e| {
        MbdError::Integration(format!("linearize: the eigenvalues of A failed: {e:?}"))
    })?;
    let (vals, vecs) = (evd.S().column_vector(), evd.U());
    let big = (0..vals.nrows()).fold(0.0f64, |m, i| m.max(vals[i].norm()));
    let zero = 1e-6 * big.max(1e-300);
    let mut rigid = 0usize;
    let mut modes = Vec::new();
    for i in 0..vals.nrows() {
        let (re, im) = (vals[i].re, vals[i].im);
        let mag = (re * re + im * im).sqrt();
        if mag <= zero {
            rigid += 1;
            continue;
        }
        if im < 0.0 {
            continue;
        }
        let u: Vec<f64> = (0..k).map(|j| vecs[(j, i)].re).collect();
        let mut shape: Vec<f64> = (0..null.nrows())
            .map(|d| (0..k).map(|j| null[(d, j)] * u[j]).sum())
            .collect();
        let top = shape
            .iter()
            .fold(0.0f64, |a, v| if v.abs() > a.abs() { *v } else { a });
        if top != 0.0 {
            shape.iter_mut().for_each(|v| *v /= top);
        }
        let tau = 2.0 * std::f64::consts::PI;
        modes.push(SystemMode {
            re,
            im,
            frequency_hz: mag / tau,
            damped_frequency_hz: im.abs() / tau,
            damping_ratio: -re / mag,
            shape,
        });
    }
    modes.sort_by(|x, y| x.frequency_hz.total_cmp(&y.frequency_hz));
    Ok((rigid / 2, modes))
}
