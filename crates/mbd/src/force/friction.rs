//! Joint friction (`[[force]] kind = "friction"`): Coulomb friction from the joint's own
//! reaction, with a Stribeck peak, a viscous part and a regularised stick.
//!
//! The contact slides at the surface speed `u`: `u = r omega` for the rotation of a
//! revolute or cylindrical joint (pin radius r, omega the joint angle's rate) and
//! `u = s_dot` for the slide of a cylindrical or translational joint (s the displacement
//! `z1 . (p2 - p1)` along the axis). With
//!
//! ```text
//! mu(u) = mu_c + (mu_s - mu_c) exp(-(u / v_s)^2)          (Stribeck)
//! revolute:       T = -mu(|u|) (r |F_rad| + r_b |F_ax|) tanh(u / v_eps) - c omega
//! translational:  F = -mu(|u|) |F_rad| tanh(u / v_eps) - c s_dot
//! cylindrical:    (T / r, F) = -mu(|u|) |F_rad| tanh(|u| / v_eps) (r omega, s_dot) / |u|
//!                              - c (omega / r, s_dot),    |u| = |(r omega, s_dot)|
//! ```
//!
//! T is the torque on body2 about the axis (generalised force `T d theta / d q`), F the
//! force on body2 along it (`F d s / d q`); their power `T omega + F s_dot` is exactly what
//! they do on the bodies, and `-(T omega + F s_dot) >= 0` goes into `energy.dissipated`. A
//! cylindrical joint's contact slides in both directions at once: one friction force of
//! magnitude `mu |F_rad|` opposes the combined surface velocity (the friction circle), so
//! neither component alone reaches `mu |F_rad|` while the other moves.
//!
//! Normal loads: the reaction force of the joint's own rows on body2 (`-Phi_q^T lambda`
//! on its translation columns, as [`crate::reactions`] forms it), split along the joint
//! axis z1 (marker 1's z): `F_rad` the part perpendicular to the axis, `F_ax` the part
//! along it (a revolute's thrust; a cylindrical or translational joint carries none). The
//! thrust enters only a revolute's torque and only with a bearing radius `r_b > 0`.
//! Reaction moments (a pin's bending moment, a slider's tilting moment) load no contact
//! here; a redundant joint's dependent rows carry lambda = 0, so its friction sees only
//! the share the solve gives it.
//!
//! Stick: `tanh(u / v_eps)` replaces `sign(u)`. Friction is then a smooth function of
//! the state and the ODE stays smooth for the error-controlled integrators (no event per
//! stick-slip transition, no set-valued law, no chatter of the step control on a
//! discontinuous right-hand side); the price is that sticking is a slow creep. Where the
//! other loads need a friction force `F_a <= mu_s N` to hold (N the normal load times the
//! lever), the creep speed solves `mu(u) N tanh(u / v_eps) + c u = F_a`: for
//! `v_eps << v_s` it is `u = v_eps atanh(F_a / (mu_s N))` (to a relative `(u / v_s)^2`;
//! viscous damping only slows it): below `v_eps` for `F_a < 0.76 mu_s N`, `1.5 v_eps` at
//! 0.9, `2.6 v_eps` at 0.99; whatever `v_s`, it stays below
//! `v_eps atanh(F_a / (mu_c N))` when `F_a < mu_c N` (a revolute creeps at `u / r`
//! rad/s). The regularisation is stiff: at rest the friction force grows by
//! `mu_s N / v_eps` per unit speed, a time constant `m_eff v_eps / (mu_s N)`, which an
//! explicit method resolves with steps of that size while the joint sticks (the implicit
//! ones do not need to). Default `v_eps` [`DEFAULT_STICTION_VELOCITY`], `v_s`
//! [`DEFAULT_STRIBECK_VELOCITY`].
//!
//! The reaction depends on the accelerations and these on the friction. Inside one
//! evaluation ([`resolve`], after the first constraint solve): friction from the
//! multipliers of the last solve, applied, solved again, until no element's torque or
//! force moves by more than [`TOLERANCE`] of its capacity `mu_s N` (plus its size), at
//! most [`MAX_PASSES`] solves. The iteration contracts by about `mu r / l` (l the lever
//! from the joint to the mass it carries): measured 1.0 extra solve per evaluation on a
//! block on an incline (the normal load does not depend on the friction there), 2.9 on
//! a pendulum with pin friction, the limit never reached (tests/friction.rs). The right-hand side stays
//! a function of (t, y): nothing is carried between evaluations. Only a model with a
//! friction element runs the passes, and they allocate nothing (the workspace's
//! preallocated `friction_loads`).

use super::axis_torque;
use crate::data::Workspace;
use crate::joint::{marker_state, primitives, MarkerFrame, Row};
use crate::model::{BodyRef, ForceElement, Friction, Joint, JointKind, Model};
use nalgebra::Vector3;

/// At most this many extra constraint solves per evaluation.
pub const MAX_PASSES: usize = 8;
/// The passes stop when every element's torque and force moved by at most this fraction
/// of its capacity plus its size.
pub const TOLERANCE: f64 = 1e-12;
/// Default regularisation speed `v_eps` (surface speed, length/s; SI: 0.1 mm/s).
pub const DEFAULT_STICTION_VELOCITY: f64 = 1e-4;
/// Default Stribeck speed `v_s` (surface speed, length/s; SI: 10 mm/s).
pub const DEFAULT_STRIBECK_VELOCITY: f64 = 1e-2;

/// The friction elements: (joint, friction).
fn elements(model: &Model) -> impl Iterator<Item = (&Joint, &Friction)> {
    model.forces.iter().filter_map(move |fe| match fe {
        ForceElement::Friction {
            joint, friction, ..
        } => Some((&model.joints[*joint], friction)),
        _ => None,
    })
}

/// The names of the friction elements, in the order of `Workspace::friction_loads`.
pub fn names(model: &Model) -> impl Iterator<Item = &str> {
    model.forces.iter().filter_map(|fe| match fe {
        ForceElement::Friction { name, .. } => Some(name.as_str()),
        _ => None,
    })
}

/// Whether the model has a friction element.
pub fn present(model: &Model) -> bool {
    elements(model).next().is_some()
}

/// `mu(u) = mu_c + (mu_s - mu_c) exp(-(u / v_s)^2)` at the surface speed `u >= 0`.
pub fn stribeck(fr: &Friction, u: f64) -> f64 {
    fr.mu + (fr.mu_static - fr.mu) * (-(u / fr.stribeck_velocity).powi(2)).exp()
}

/// `tanh(u / eps) / u`, smooth through u = 0 (`1 / eps` there).
fn tanh_over(u: f64, eps: f64) -> f64 {
    let x = u / eps;
    if x.abs() < 1e-4 {
        (1.0 - x * x / 3.0) / eps
    } else {
        x.tanh() / u
    }
}

/// The friction law (module docs): `[torque about the axis, force along it]` on body2 of
/// a `kind` joint turning at `omega` and sliding at `s_dot` under the normal loads
/// `radial` (reaction force perpendicular to the axis) and `axial` (along it).
pub fn law(
    fr: &Friction,
    kind: JointKind,
    omega: f64,
    s_dot: f64,
    radial: f64,
    axial: f64,
) -> [f64; 2] {
    let eps = fr.stiction_velocity;
    match kind {
        JointKind::Revolute => {
            let u = fr.radius * omega;
            let lever = fr.radius * radial + fr.bearing_radius * axial;
            let t = -stribeck(fr, u.abs()) * lever * (u / eps).tanh() - fr.viscous * omega;
            [t, 0.0]
        }
        JointKind::Translational => {
            let u = s_dot;
            let f = -stribeck(fr, u.abs()) * radial * (u / eps).tanh() - fr.viscous * s_dot;
            [0.0, f]
        }
        JointKind::Cylindrical => {
            let (ur, us) = (fr.radius * omega, s_dot);
            let u = ur.hypot(us);
            let g = stribeck(fr, u) * radial * tanh_over(u, eps);
            [
                -fr.radius * g * ur - fr.viscous * omega,
                -g * us - fr.viscous * s_dot,
            ]
        }
        _ => [0.0, 0.0],
    }
}

/// A joint's relative motion: the rates and rows of its angle and its axial slide (zero
/// where the kind has none), the markers' frames and the axis z1 in W.
struct Motion {
    omega: f64,
    turn: Row,
    s_dot: f64,
    slide: Row,
    frames: [MarkerFrame; 2],
    axis: Vector3<f64>,
}

fn motion(model: &Model, j: &Joint, y: &[f64], ws: &Workspace) -> Motion {
    let l = ws.layout;
    let (s1, f1) = marker_state(model, &l, y, &j.m1);
    let (s2, f2) = marker_state(model, &l, y, &j.m2);
    let (omega, turn) = if j.kind.has_angle() {
        let (_, r) = primitives::angle(&s1, &s2);
        (r.rate(&s1, &s2), r)
    } else {
        (0.0, Row::default())
    };
    let (s_dot, slide) = if matches!(j.kind, JointKind::Cylindrical | JointKind::Translational) {
        let r = primitives::dot2(&s1, 2, &s2);
        (r.rate(&s1, &s2), r)
    } else {
        (0.0, Row::default())
    };
    Motion {
        omega,
        turn,
        s_dot,
        slide,
        frames: [f1, f2],
        axis: s1.axes[2],
    }
}

/// `(|F_rad|, |F_ax|)`: the reaction force of joint `j`'s rows (from `ws.lambda` and
/// `ws.phi_q` of the last solve) on body2 (or on body1, the same magnitudes), split along
/// `axis`.
fn normal_loads(ws: &Workspace, j: &Joint, axis: &Vector3<f64>) -> (f64, f64) {
    let b = match (j.m2.body, j.m1.body) {
        (BodyRef::Body(b), _) | (BodyRef::Ground, BodyRef::Body(b)) => b,
        _ => return (0.0, 0.0),
    };
    let mut f = Vector3::zeros();
    for r in j.row0..j.row0 + j.rows() {
        for k in 0..3 {
            f[k] -= ws.phi_q[(r, 6 * b + k)] * ws.lambda[r];
        }
    }
    let ax = f.dot(axis);
    ((f - ax * axis).norm(), ax.abs())
}

/// The friction loads of the multipliers already in `ws.lambda`, applied once (no
/// passes): the friction of a state whose reactions are held fixed
/// (`dae::frozen_derivative`). Returns their power, which the run dissipates.
pub fn apply_at_multipliers(model: &Model, y: &[f64], ws: &mut Workspace) -> f64 {
    let mut power = 0.0;
    for (j, fr) in elements(model) {
        let m = motion(model, j, y, ws);
        let (radial, axial) = normal_loads(ws, j, &m.axis);
        let [torque, force] = law(fr, j.kind, m.omega, m.s_dot, radial, axial);
        if torque != 0.0 {
            axis_torque(model, ws, j, &m.turn, &m.frames, torque);
        }
        if force != 0.0 {
            axis_torque(model, ws, j, &m.slide, &m.frames, force);
        }
        power -= torque * m.omega + force * m.s_dot;
    }
    power
}

/// The friction passes of one evaluation (module docs), after the first constraint solve
/// left multipliers and accelerations in `ws` and `dy`: `solve(ws, dy)` re-solves with
/// the forces in `ws.tau`. Adds the friction power to `dy[dissipated]`. False if a solve
/// failed.
pub fn resolve(
    model: &Model,
    y: &[f64],
    dy: &mut [f64],
    ws: &mut Workspace,
    mut solve: impl FnMut(&mut Workspace, &mut [f64]) -> bool,
) -> bool {
    // Per element: the applied and the next [torque about the axis, force along it], in
    // the workspace's preallocated buffer (taken out for the passes: `solve` needs `ws`).
    let mut loads = std::mem::take(&mut ws.friction_loads);
    loads.iter_mut().for_each(|l| *l = [[0.0; 2]; 2]);
    let ok = passes(model, y, dy, ws, &mut loads, &mut solve);
    ws.friction_loads = loads;
    ok
}

/// The passes of [`resolve`]; `loads[k] = [applied, next]` of friction element k.
fn passes(
    model: &Model,
    y: &[f64],
    dy: &mut [f64],
    ws: &mut Workspace,
    loads: &mut [[[f64; 2]; 2]],
    solve: &mut impl FnMut(&mut Workspace, &mut [f64]) -> bool,
) -> bool {
    let mut passes = 0;
    loop {
        let mut converged = true;
        let mut power = 0.0;
        for (k, (j, fr)) in elements(model).enumerate() {
            let m = motion(model, j, y, ws);
            let (radial, axial) = normal_loads(ws, j, &m.axis);
            loads[k][1] = law(fr, j.kind, m.omega, m.s_dot, radial, axial);
            let capacity = [
                fr.mu_static * (fr.radius * radial + fr.bearing_radius * axial),
                fr.mu_static * radial,
            ];
            for c in 0..2 {
                let [applied, next] = loads[k];
                let size = capacity[c] + next[c].abs();
                converged &= (next[c] - applied[c]).abs() <= TOLERANCE * size;
            }
            power -= loads[k][0][0] * m.omega + loads[k][0][1] * m.s_dot;
        }
        if converged || passes == MAX_PASSES {
            // `dy` and `ws` hold the solve with `applied`: its power is the one dissipated.
            dy[ws.layout.dissipated()] += power;
            return true;
        }
        for (k, (j, _)) in elements(model).enumerate() {
            let m = motion(model, j, y, ws);
            let [applied, next] = loads[k];
            let [dt, df] = [next[0] - applied[0], next[1] - applied[1]];
            if dt != 0.0 {
                axis_torque(model, ws, j, &m.turn, &m.frames, dt);
            }
            if df != 0.0 {
                axis_torque(model, ws, j, &m.slide, &m.frames, df);
            }
            loads[k][0] = next;
        }
        if !solve(ws, dy) {
            return false;
        }
        passes += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fr() -> Friction {
        Friction {
            mu: 0.3,
            mu_static: 0.5,
            stribeck_velocity: 0.01,
            viscous: 0.0,
            stiction_velocity: 1e-4,
            radius: 0.02,
            bearing_radius: 0.0,
        }
    }

    #[test]
    fn law_opposes_motion_and_saturates() {
        let f = fr();
        // Sliding fast: Coulomb mu_c N; at the Stribeck speed mu_c + (mu_s - mu_c) / e.
        let [_, s] = law(&f, JointKind::Translational, 0.0, 1.0, 10.0, 0.0);
        assert!((s + 3.0).abs() < 1e-12, "{s}");
        let [_, s] = law(&f, JointKind::Translational, 0.0, -0.01, 10.0, 0.0);
        let want = 10.0 * (0.3 + 0.2 / std::f64::consts::E);
        assert!((s - want).abs() < 1e-9, "{s} vs {want}");
        // Revolute: torque mu r N; the bearing adds mu r_b |F_ax|.
        let g = Friction {
            bearing_radius: 0.05,
            ..f
        };
        let [t, _] = law(&g, JointKind::Revolute, 100.0, 0.0, 10.0, 4.0);
        assert!((t + 0.3 * (0.02 * 10.0 + 0.05 * 4.0)).abs() < 1e-12, "{t}");
        // Cylindrical: one force on the friction circle against (r omega, s_dot).
        let [t, s] = law(&f, JointKind::Cylindrical, 30.0, 0.8, 10.0, 0.0);
        let (ur, us) = (0.6, 0.8);
        assert!((t / f.radius + 3.0 * ur).abs() < 1e-12 && (s + 3.0 * us).abs() < 1e-12);
        // Smooth through rest: zero at zero, slope mu_s N / v_eps.
        let [t0, s0] = law(&f, JointKind::Cylindrical, 0.0, 0.0, 10.0, 0.0);
        assert_eq!((t0, s0), (0.0, 0.0));
        let [_, s] = law(&f, JointKind::Cylindrical, 0.0, 1e-9, 10.0, 0.0);
        assert!((s / 1e-9 + 0.5 * 10.0 / 1e-4).abs() < 1e-6 * 5e4, "{s}");
    }
}
