//! The linearised system: the small-motion modes of a constrained system about its state
//! at a time, a static equilibrium or a steady motion (a spinning rotor, a body driven at
//! constant rate), in independent coordinates through the constraint null space.
//!
//! The state is `y = (q, v)`: per body `r` (W) and the rotation `R_WB`, modal coordinates,
//! and the generalised velocities v (per body `r_dot` in W and `w_B`, then the modal
//! rates). A perturbation is `dq` (translations added, rotations composed in body axes
//! `R_WB exp(dtheta_B~)`, modal coordinates added) and `dv`; its flow is
//!
//! ```text
//! dq' = dv + W dq,   W dq = (0, -w_B x dtheta_B, 0) per body        (R' = R w_B~)
//! dv' = K dq + C dv,  K = da/dq, C = da/dv                           (central differences)
//! ```
//!
//! The perturbations that keep the constraints, `G dq = 0` and `G dv + H dq = 0` with
//! `G = Phi_q` (active rows) and `H dq` the change of `Phi_dot = G v + Phi_t` along dq,
//! form the tangent space spanned by the columns of
//!
//! ```text
//! T = [ N   0 ]     N (n x k): orthonormal null space of G (right singular vectors)
//!     [ c   N ]     c = -G^+ H N   (G^+ = G^T (G G^T)^-1)
//! ```
//!
//! With `dy = T(t) z` and `dy' = J dy` the coordinates move by `T z' = (J T - T') z`, and
//! `T^L = diag(N^T, N^T)` is a left inverse of T (`N^T c = 0`), so
//!
//! ```text
//! A = T^L (J T - T'),   [z; z_dot]' = A [z; z_dot]
//! ```
//!
//! `T'` is differenced along the motion: T at `y -+ h y'` (times `t -+ h`), with N carried
//! by the least rotation (the polar factor of its projection on the moving null space),
//! so that directions the constraints turn with the motion (a rotor's angle) stay the same
//! coordinates. At rest (`v = 0`, `y' = 0`) W, c and T' vanish and
//! `A = [0 I; N^T K N  N^T C N]`. In a steady motion the quantities of the rotating bodies
//! (body axes, modal coordinates) are constant, so A is, and its eigenvalues `lambda` are
//! those of the motion: undamped frequency `|lambda|`, damping ratio
//! `-Re(lambda) / |lambda|`, damped frequency `|Im(lambda)|`. Geometric stiffening, when
//! the scene has it, is in the accelerations and so in A.

mod state_space;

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
    /// Largest rate of change of the body-axes velocities at the state
    /// (`A^T r_ddot - w_B x v_B`, `w_dot`, `eta_ddot`): 0 at an equilibrium and in a
    /// steady motion (a relative equilibrium: every body's velocities constant in its own
    /// axes), where the modes are those of the motion; otherwise those of a passing state.
    pub unsteadiness: f64,
    /// The input names (`JOINT.torque`, `JOINT.force`, `BODY.fx .. mz`) and B
    /// (2k x inputs): `[z; z_dot]' = A [z; z_dot] + B u` ([`state_space`]).
    pub inputs: Vec<String>,
    pub b: Mat<f64>,
    /// The output names (`BODY.x .. wz`, `BODY.IFACE.ux .. rz`, `JOINT.angle`, `.rate`,
    /// `.displacement`, `.speed`), C (outputs x 2k) and D (outputs x inputs, zero: the
    /// outputs are positions and velocities): `y = C [z; z_dot] + D u`.
    pub outputs: Vec<String>,
    pub c: Mat<f64>,
    pub d: Mat<f64>,
    /// Largest `|Phi_dot|` of the active rows at the state: 0 on the constraints; a
    /// state whose velocities the drivers or joints do not allow (initial velocities
    /// that do not match a driver's rate, still settling) is not the motion linearised.
    pub constraint_rate: f64,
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

/// The tangent space of the constraints at `(t, y)`: the active rows G, the null space
/// N (carried from `from` by the least rotation when given, else G's own) and
/// `c = -G^+ H N`.
struct Tangent {
    null: Mat<f64>,
    c: Mat<f64>,
}

/// `Phi_dot = G v + Phi_t` of the active rows at `(t, y)`.
fn constraint_rates(model: &Model, st: &State, t: f64, y: &[f64], ws: &mut Workspace) -> Vec<f64> {
    dae::constraints(model, st, t, y, ws);
    let v0 = ws.layout.vel0();
    st.active()
        .iter()
        .map(|&r| {
            ws.phi_t[r]
                + (0..model.dofs())
                    .map(|d| ws.phi_q[(r, d)] * y[v0 + d])
                    .sum::<f64>()
        })
        .collect()
}

fn tangent(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    from: Option<&Mat<f64>>,
    ws: &mut Workspace,
) -> Result<Tangent> {
    let l = ws.layout;
    let n = model.dofs();
    dae::constraints(model, st, t, y, ws);
    let rows: Vec<usize> = st.active().to_vec();
    let m = rows.len();
    let g = Mat::from_fn(m, n, |i, d| ws.phi_q[(rows[i], d)]);
    let own = null_space(&g)?;
    let null = match from {
        Some(n0) => least_rotation(&own, n0)?,
        None => own,
    };
    let k = null.ncols();
    let mut c = Mat::zeros(n, k);
    if m == 0 {
        return Ok(Tangent { null, c });
    }
    let ggt = (&g * g.transpose()).full_piv_lu();
    for j in 0..k {
        let dx: Vec<f64> = (0..n).map(|d| null[(d, j)]).collect();
        let p = constraint_rates(model, st, t, &perturbed(model, y, &dx, STEP, l), ws);
        let q = constraint_rates(model, st, t, &perturbed(model, y, &dx, -STEP, l), ws);
        let h = Mat::from_fn(m, 1, |i, _| (p[i] - q[i]) / (2.0 * STEP));
        let x = g.transpose() * ggt.solve(&h);
        for d in 0..n {
            c[(d, j)] = -x[(d, 0)];
        }
    }
    Ok(Tangent { null, c })
}

/// The orthonormal basis of span(`own`) nearest `n0`: `own Q` with Q the polar factor of
/// `own^T n0` (`U V^T` of its SVD).
fn least_rotation(own: &Mat<f64>, n0: &Mat<f64>) -> Result<Mat<f64>> {
    if own.ncols() != n0.ncols() {
        return Err(MbdError::Integration(format!(
            "linearize: the number of independent coordinates changes along the motion ({} and {}): the state is at a singular configuration",
            own.ncols(),
            n0.ncols()
        )));
    }
    if own.ncols() == 0 {
        return Ok(own.clone());
    }
    let svd = (own.transpose() * n0).svd().map_err(|e| {
        MbdError::Integration(format!(
            "linearize: the SVD of the moving null space failed: {e:?}"
        ))
    })?;
    Ok(own * (svd.U() * svd.V().transpose()))
}

/// `y` moved by `eps (dq, dv)`: positions by [`perturbed`], velocities added.
fn displaced(
    model: &Model,
    y: &[f64],
    dq: &[f64],
    dv: &[f64],
    eps: f64,
    l: dae::Layout,
) -> Vec<f64> {
    let mut out = perturbed(model, y, dq, eps, l);
    for (d, x) in dv.iter().enumerate() {
        out[l.vel0() + d] += eps * x;
    }
    out
}

/// `J (dq, dv)`: the rate of the perturbation, `(dv + W dq, da)`, `da` differenced.
fn flow(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    dq: &[f64],
    dv: &[f64],
    ws: &mut Workspace,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let l = ws.layout;
    let ap = accelerations(model, st, t, &displaced(model, y, dq, dv, STEP, l), ws)?;
    let am = accelerations(model, st, t, &displaced(model, y, dq, dv, -STEP, l), ws)?;
    let da = ap
        .iter()
        .zip(&am)
        .map(|(p, m)| (p - m) / (2.0 * STEP))
        .collect();
    let mut rate = dv.to_vec();
    for b in 0..model.bodies.len() {
        let w = Vector3::new(y[l.w(b)], y[l.w(b) + 1], y[l.w(b) + 2]);
        let th = Vector3::new(dq[6 * b + 3], dq[6 * b + 4], dq[6 * b + 5]);
        let turn = w.cross(&th);
        for k in 0..3 {
            rate[6 * b + 3 + k] -= turn[k];
        }
    }
    Ok((rate, da))
}

/// `T'` along the motion: the tangent at `y -+ h y'`, central difference; `a` the
/// accelerations at `y`.
fn tangent_rate(
    model: &Model,
    st: &State,
    (t, y, a): (f64, &[f64], &[f64]),
    at: &Tangent,
    ws: &mut Workspace,
) -> Result<Tangent> {
    let l = ws.layout;
    let n = model.dofs();
    let v: Vec<f64> = y[l.vel0()..l.vel0() + n].to_vec();
    let speed = v.iter().chain(a).fold(0.0f64, |m, x| m.max(x.abs()));
    if speed == 0.0 {
        return Ok(Tangent {
            null: Mat::zeros(n, at.null.ncols()),
            c: Mat::zeros(n, at.null.ncols()),
        });
    }
    let h = TIME_STEP / speed.max(1.0);
    let ahead = tangent(
        model,
        st,
        t + h,
        &displaced(model, y, &v, a, h, l),
        Some(&at.null),
        ws,
    )?;
    let behind = tangent(
        model,
        st,
        t - h,
        &displaced(model, y, &v, a, -h, l),
        Some(&at.null),
        ws,
    )?;
    let rate = |p: &Mat<f64>, q: &Mat<f64>| {
        Mat::from_fn(p.nrows(), p.ncols(), |i, j| {
            (p[(i, j)] - q[(i, j)]) / (2.0 * h)
        })
    };
    Ok(Tangent {
        null: rate(&ahead.null, &behind.null),
        c: rate(&ahead.c, &behind.c),
    })
}

/// [`Linearization::unsteadiness`] of the state `y` with accelerations `a`.
fn unsteadiness(model: &Model, y: &[f64], a: &[f64], l: dae::Layout) -> f64 {
    let mut worst = 0.0f64;
    for b in 0..model.bodies.len() {
        let p = Vector4::new(y[l.p(b)], y[l.p(b) + 1], y[l.p(b) + 2], y[l.p(b) + 3]);
        let r = crate::kinematics::rotation(&p.normalize());
        let v3 = |k: usize| Vector3::new(y[k], y[k + 1], y[k + 2]);
        let w = v3(l.w(b));
        let v_b = r.transpose() * v3(l.v(b));
        let acc = Vector3::new(a[6 * b], a[6 * b + 1], a[6 * b + 2]);
        let dv_b = r.transpose() * acc - w.cross(&v_b);
        let dw = Vector3::new(a[6 * b + 3], a[6 * b + 4], a[6 * b + 5]);
        worst = worst.max(dv_b.amax()).max(dw.amax());
    }
    a[6 * model.bodies.len()..]
        .iter()
        .fold(worst, |m, x| m.max(x.abs()))
}

/// Step of the motion for `T'`, over the largest rate of the state (s).
const TIME_STEP: f64 = 1e-4;

/// The linearisation about the state `(st, y)` at time `t` (see the module's equations).
pub fn linearize(model: &Model, st: &State, t: f64, y: &[f64]) -> Result<Linearization> {
    let mut ws = Workspace::new(model);
    let n = model.dofs();
    let a0 = accelerations(model, st, t, y, &mut ws)?;
    let residual = a0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let unsteadiness = unsteadiness(model, y, &a0, ws.layout);
    let constraint_rate = constraint_rates(model, st, t, y, &mut ws)
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let tan = tangent(model, st, t, y, None, &mut ws)?;
    let rate = tangent_rate(model, st, (t, y, &a0), &tan, &mut ws)?;
    let (null, k) = (&tan.null, tan.null.ncols());
    let col = |m: &Mat<f64>, j: usize| -> Vec<f64> { (0..n).map(|d| m[(d, j)]).collect() };
    let proj = |x: &[f64], i: usize| (0..n).map(|d| null[(d, i)] * x[d]).sum::<f64>();
    let mut a = Mat::zeros(2 * k, 2 * k);
    for j in 0..k {
        // Position column (N_j, c_j), then velocity column (0, N_j).
        let (nj, cj) = (col(null, j), col(&tan.c, j));
        let (dq, dv) = flow(model, st, t, y, &nj, &cj, &mut ws)?;
        let (nr, cr) = (col(&rate.null, j), col(&rate.c, j));
        for i in 0..k {
            a[(i, j)] = proj(&dq, i) - proj(&nr, i);
            a[(k + i, j)] = proj(&dv, i) - proj(&cr, i);
        }
        let (dq, dv) = flow(model, st, t, y, &vec![0.0; n], &nj, &mut ws)?;
        for i in 0..k {
            a[(i, k + j)] = proj(&dq, i);
            a[(k + i, k + j)] = proj(&dv, i) - proj(&nr, i);
        }
    }
    let (rigid_modes, modes) =
        system_modes(&a, null, rigid_pairs_at_rest(model, ws.layout, y, &a, k)?)?;
    let forces = state_space::inputs(model, y, &ws);
    let b = state_space::input_matrix(model, st, t, y, &tan, &forces, &mut ws)?;
    let c = state_space::output_matrix(model, st, y, &tan, &ws);
    let outputs = state_space::output_names(model);
    let d = Mat::zeros(outputs.len(), forces.len());
    Ok(Linearization {
        t,
        dofs: n,
        coordinates: k,
        null_space: tan.null.clone(),
        a,
        rigid_modes,
        modes,
        residual_acceleration: residual,
        unsteadiness,
        constraint_rate,
        inputs: forces.into_iter().map(|f| f.0).collect(),
        b,
        outputs,
        c,
        d,
    })
}

/// At rest (every velocity zero), the number of rigid-body or mechanism pairs: the
/// dimension of the null space of the stiffness block `N^T K N` of A (singular values
/// below 1e-8 of the largest); `None` for a moving state, where gyroscopic and
/// centripetal terms make zero stiffness and zero frequency differ (a spinning body).
fn rigid_pairs_at_rest(
    model: &Model,
    l: dae::Layout,
    y: &[f64],
    a: &Mat<f64>,
    k: usize,
) -> Result<Option<usize>> {
    if k == 0
        || y[l.vel0()..l.vel0() + model.dofs()]
            .iter()
            .any(|v| *v != 0.0)
    {
        return Ok(None);
    }
    let kz = Mat::from_fn(k, k, |i, j| a[(k + i, j)]);
    let s = kz.singular_values().map_err(|e| {
        MbdError::Integration(format!(
            "linearize: the SVD of the stiffness block failed: {e:?}"
        ))
    })?;
    let top = s.iter().fold(0.0f64, |m, v| m.max(*v));
    Ok(Some(s.iter().filter(|v| **v <= 1e-8 * top).count()))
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
///
/// `rigid_pairs`, when known (a state at rest: the null space of the stiffness block),
/// marks the `2 rigid_pairs` smallest eigenvalues as rigid: a zero pair is a Jordan block,
/// which the differences' roundoff `d` splits to `+-sqrt(d)`, far above `d` itself.
fn system_modes(
    a: &Mat<f64>,
    null: &Mat<f64>,
    rigid_pairs: Option<usize>,
) -> Result<(usize, Vec<SystemMode>)> {
    let k = null.ncols();
    if k == 0 {
        return Ok((0, Vec::new()));
    }
    let evd = a.eigen().map_err(|e| {
        MbdError::Integration(format!("linearize: the eigenvalues of A failed: {e:?}"))
    })?;
    let (vals, vecs) = (evd.S().column_vector(), evd.U());
    let big = (0..vals.nrows()).fold(0.0f64, |m, i| m.max(vals[i].norm()));
    let zero = match rigid_pairs {
        Some(r) => {
            let mut mags: Vec<f64> = (0..vals.nrows()).map(|i| vals[i].norm()).collect();
            mags.sort_by(f64::total_cmp);
            (2 * r).checked_sub(1).map_or(-1.0, |i| mags[i])
        }
        None => 1e-6 * big.max(1e-300),
    };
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
