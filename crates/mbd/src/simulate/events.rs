//! Latch events: crossings located on the integrator's dense output, latches engaged
//! (a kinematic lock adds its row and takes a perfectly plastic impact), and the loads
//! of each event sampled on the integrator's own steps for 0.1 s.

use super::projection::project_velocities;
use super::recorder::lock_rows_on;
use super::{group_name, Event, PEAK_SAMPLES};
use crate::dae;
use crate::data::Workspace;
use crate::force;
use crate::integrate::Step;
use crate::joint::joint_angle;
use crate::model::{LatchKind, Model};
use crate::reactions::{event_load, lock_row, Indeterminacy};
use crate::state::State;

/// The latch crossings in (t_prev, t1]: every latch not yet engaged whose angle passes
/// its latch angle in its direction, located by bisection on the dense output (to 1e-13
/// s relative), into `crossings`; returns the earliest.
#[allow(clippy::too_many_arguments)]
pub(super) fn locate_crossings(
    model: &Model,
    st: &State,
    ws: &Workspace,
    dense: &dyn Step,
    (t_prev, y_prev): (f64, &[f64]),
    (t1, y1): (f64, &[f64]),
    yi: &mut [f64],
    crossings: &mut Vec<(f64, usize)>,
) -> Option<(f64, usize)> {
    crossings.clear();
    let mut first: Option<(f64, usize)> = None;
    for (k, latch) in model.latches.iter().enumerate() {
        if st.lock_on[k] {
            continue;
        }
        let j = &model.joints[latch.joint];
        let reference = st.angle_ref[latch.joint];
        let past = |y: &[f64]| joint_angle(model, j, y, ws, reference).0 - latch.angle;
        let (a0, a1) = (past(y_prev), past(y1));
        if a0 == 0.0 || a0.signum() == a1.signum() || !latch.direction.engages(a0) {
            continue;
        }
        let (mut lo, mut hi) = (t_prev, t1);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            dense.interpolate(mid, yi);
            if past(yi).signum() == a0.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-13 * t1.max(1.0) {
                break;
            }
        }
        crossings.push((hi, k));
        if first.is_none_or(|(te, _)| hi < te) {
            first = Some((hi, k));
        }
    }
    first
}

/// Engages latch k at (te, y). A kinematic latch adds its lock row to the independent
/// rows, projects the velocities (the plastic impact: its kinetic-energy loss goes to
/// `energy.dissipated`, its impulse is the lock row's) and returns the rebuilt mask of
/// indeterminate components. The event's peaks start from the state after the impact.
pub(super) fn engage(
    model: &Model,
    st: &mut State,
    ws: &mut Workspace,
    y: &mut [f64],
    dy: &mut [f64],
    te: f64,
    k: usize,
) -> (Event, Option<Indeterminacy>) {
    st.lock_on[k] = true;
    let latch = &model.latches[k];
    let (mut lock_impulse, mut energy_lost, mut mask) = (0.0, 0.0, None);
    if let Some(lock) = lock_row(model, k) {
        dae::constraints(model, st, te, y, ws);
        let mut cand: Vec<usize> = st.active[..st.n_active].to_vec();
        cand.push(lock);
        let (ind, _) = dae::independent_rows(model, ws, &cand);
        st.active[..ind.len()].copy_from_slice(&ind);
        st.n_active = ind.len();
        let ke0 = force::kinetic(model, y, ws);
        let impulses = project_velocities(model, st, te, y, ws);
        energy_lost = ke0 - force::kinetic(model, y, ws);
        y[ws.layout.dissipated()] += energy_lost;
        lock_impulse = st.active[..st.n_active]
            .iter()
            .position(|&r| r == lock)
            .map_or(0.0, |c| impulses[c].abs());
        let all: Vec<usize> = (0..model.rows).chain(lock_rows_on(model, st)).collect();
        let (ind, dep) = dae::independent_rows(model, ws, &all);
        mask = Some(Indeterminacy::new(model, st, ws, y, &ind, &dep));
    }
    let mut event = Event {
        time: te,
        kind: format!(
            "latch ({})",
            if latch.kind == LatchKind::Kinematic {
                "kinematic"
            } else {
                "spring"
            }
        ),
        joint: model.joints[latch.joint].name.clone(),
        peak_reaction: 0.0,
        peak_torque: 0.0,
        peak_latch_torque: 0.0,
        peak_overshoot_deg: 0.0,
        lock_impulse,
        energy_lost,
        load_of: load_name(model, latch.joint),
        stress: Vec::new(),
    };
    sample_peaks(model, st, (te, y), ws, dy, k, &mut event);
    (event, mask)
}

/// Samples every watched event's loads on the step (t_prev, t_stop]: [`PEAK_SAMPLES`]
/// dense-output points, up to each event's window end; drops finished windows.
#[allow(clippy::too_many_arguments)]
pub(super) fn sample_step(
    model: &Model,
    st: &State,
    ws: &mut Workspace,
    dense: &dyn Step,
    (t_prev, t_stop): (f64, f64),
    watch: &mut Vec<Watch>,
    yi: &mut [f64],
    dy: &mut [f64],
    events: &mut [Event],
) {
    watch.retain(|w| w.until > t_prev);
    for w in watch.iter() {
        let end = t_stop.min(w.until);
        for i in 1..=PEAK_SAMPLES {
            let s = t_prev + (end - t_prev) * i as f64 / PEAK_SAMPLES as f64;
            dense.interpolate(s, yi);
            sample_peaks(model, st, (s, yi), ws, dy, w.latch, &mut events[w.event]);
        }
    }
}

/// An event whose peaks are being sampled until `until`.
pub(super) struct Watch {
    pub event: usize,
    pub latch: usize,
    pub until: f64,
}

/// The joint, or the group `J1+J2` it belongs to, whose load an event reports.
fn load_name(model: &Model, j: usize) -> String {
    match model.joint_groups.iter().find(|g| g.contains(&j)) {
        Some(g) => group_name(model, g),
        None => model.joints[j].name.clone(),
    }
}

/// Updates an event's peaks with the state (s, y): the joint's (or group's) reaction
/// force and torque, and for a spring latch its torque and overshoot.
fn sample_peaks(
    model: &Model,
    st: &State,
    (s, y): (f64, &[f64]),
    ws: &mut Workspace,
    dy: &mut [f64],
    latch: usize,
    event: &mut Event,
) {
    dae::derivative(model, st, s, y, dy, ws); // multipliers at this state
    let l = &model.latches[latch];
    let (f, tq) = event_load(model, st, l.joint, y, ws);
    event.peak_reaction = event.peak_reaction.max(f.norm());
    event.peak_torque = event.peak_torque.max(tq.norm());
    if let LatchKind::Spring { stiffness, damping } = l.kind {
        let j = &model.joints[l.joint];
        let (theta, rate) = joint_angle(model, j, y, ws, st.angle_ref[l.joint]);
        let torque = (stiffness * (theta - l.angle) + damping * rate).abs();
        event.peak_latch_torque = event.peak_latch_torque.max(torque);
        event.peak_overshoot_deg = event
            .peak_overshoot_deg
            .max((theta - l.angle).abs().to_degrees());
    }
}
