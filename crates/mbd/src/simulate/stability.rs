//! The explicit integrator's step bound. DOPRI5 amplifies an undamped mode once
//! `h omega` passes about 0.99 ([`crate::integrate::dopri5::stable_h_omega`]), and at
//! loose tolerances its error estimate still accepts such steps: a hinged panel run at
//! rtol 1e-2 gained 9 kJ in a second from rest. The scene's highest elastic frequency
//! sets the bound.
//!
//! That frequency is the largest eigenvalue of the constrained system's `(K, M)` at the
//! start: in the mechanism's motions `M a = -K eta - Phi_q^T lambda`, `Phi_q a = 0`,
//! i.e. `a = -B K eta` with `B = M^-1 - M^-1 Phi_q^T S^-1 Phi_q M^-1` (symmetric, positive
//! semi-definite; `S = Phi_q M^-1 Phi_q^T`). Only modal coordinates carry stiffness, so the
//! non-zero eigenvalues `omega^2` are those of `K^1/2 B_ee K^1/2` on the modal block,
//! found by power iteration with each product one re-solve of the start's constraint
//! solve (the factor kept: `dae::resolve_accelerations`). The Rayleigh quotient rises to
//! `omega_max^2` from below.
//!
//! Force elements are left out (a stiff spring or latch is a case for the implicit
//! integrators), and so are the velocity terms (gyroscopic, centrifugal softening: small
//! against the elastic ones at the frequencies that set a bound).

use crate::data::Workspace;
use crate::integrate::dopri5::stable_h_omega;
use crate::model::Model;
use crate::state::State;

/// Fraction of the stability boundary used: margin for the power iteration's estimate
/// from below and for the velocity terms left out.
const SAFETY: f64 = 0.9;

/// Power iterations at most, and the relative change of the Rayleigh quotient that ends
/// them.
const ITERATIONS: usize = 300;
const CONVERGED: f64 = 1e-4;

/// The step bound and what sets it.
#[derive(Clone, Debug, PartialEq)]
pub struct StepLimit {
    /// Largest explicit step (s).
    pub h: f64,
    /// The constrained system's highest elastic frequency (rad/s).
    pub omega: f64,
    /// What sets it, for the summary.
    pub source: String,
}

/// `SAFETY * stable_h_omega(zeta) / omega_max` with `zeta` the smallest modal damping
/// ratio of the scene, None without elastic modes (or if the start cannot be evaluated:
/// the run reports that itself).
pub fn explicit_step_limit(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    ws: &mut Workspace,
) -> Option<StepLimit> {
    if model.flexible.iter().all(|f| f.modes() == 0) {
        return None;
    }
    // Set-up work, not an effect of the run: untimed.
    let timing = std::mem::replace(&mut ws.timing, false);
    let omega = constrained_highest_frequency(model, st, t, y, ws);
    ws.timing = timing;
    let omega = omega?;
    let zeta = model
        .flexible
        .iter()
        .map(|f| f.smallest_damping_ratio())
        .fold(f64::INFINITY, f64::min);
    Some(StepLimit {
        h: SAFETY * stable_h_omega(zeta) / omega,
        omega,
        source: format!(
            "highest elastic frequency of the mechanism {:.1} Hz (smallest damping ratio {zeta:.3})",
            omega / (2.0 * std::f64::consts::PI)
        ),
    })
}

/// `omega_max` of the constrained system at (t, y) (module docs), None if the start
/// cannot be evaluated or has no elastic stiffness.
pub fn constrained_highest_frequency(
    model: &Model,
    st: &State,
    t: f64,
    y: &[f64],
    ws: &mut Workspace,
) -> Option<f64> {
    let mut base = vec![0.0; y.len()];
    if !crate::dae::derivative(model, st, t, y, &mut base, ws) {
        return None;
    }
    // The modal DOFs (in `tau` numbering) with their stiffness' square roots.
    let modal: Vec<(usize, f64)> = model
        .flexible
        .iter()
        .flat_map(|f| {
            let c0 = 6 * model.bodies.len() + f.eta0;
            (0..f.modes()).map(move |a| (c0 + a, f.stiffness[a].max(0.0).sqrt()))
        })
        .collect();
    let vel0 = ws.layout.vel0();
    ws.tau.iter_mut().for_each(|v| *v = 0.0);
    crate::dae::resolve_accelerations(model, st, &mut base, ws);
    let mut dy = base.clone();
    // A start with every mode in it (not one a symmetry could leave out).
    let mut z: Vec<f64> = (0..modal.len())
        .map(|i| 1.0 + 0.5 * (1.7 * i as f64 + 0.3).sin())
        .collect();
    let mut rayleigh = 0.0;
    for _ in 0..ITERATIONS {
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0) {
            return None;
        }
        z.iter_mut().for_each(|v| *v /= norm);
        for (&(d, s), zi) in modal.iter().zip(&z) {
            ws.tau[d] = s * zi;
        }
        crate::dae::resolve_accelerations(model, st, &mut dy, ws);
        let mut next_rayleigh = 0.0;
        for (&(d, s), zi) in modal.iter().zip(z.iter_mut()) {
            let az = s * (dy[vel0 + d] - base[vel0 + d]);
            next_rayleigh += *zi * az;
            *zi = az;
        }
        let done = (next_rayleigh - rayleigh).abs() <= CONVERGED * next_rayleigh.abs();
        rayleigh = next_rayleigh;
        if done {
            break;
        }
    }
    (rayleigh > 0.0).then(|| rayleigh.sqrt())
}
