//! Joint reactions from the multipliers: per joint (with the locking torque of its
//! kinematic latches), per group of joints between the same two bodies (a coaxial hinge
//! pair, determinate even when the split is not), and which components redundant
//! equations leave undetermined.
//!
//! The reaction of the rows `R` of a joint on body i is `-sum_{r in R} Phi_q[r, i]^T
//! lambda_r` (generalised force; docs/theory.md section 8), turned into a force and a torque about the
//! joint point in world axes.

use crate::data::Workspace;
use crate::joint::{joint_angle_full, joint_rows, marker_state, record_interface_load, Row};
use crate::model::{BodyRef, LatchKind, Marker, Model};
use crate::redundancy;
use crate::state::State;
use nalgebra::{Matrix3, Vector3};

/// Constraint row of latch `k` when it is a kinematic latch (after every joint row, in
/// latch order).
pub fn lock_row(model: &Model, k: usize) -> Option<usize> {
    (model.latches[k].kind == LatchKind::Kinematic).then(|| {
        model.rows
            + model.latches[..k]
                .iter()
                .filter(|l| l.kind == LatchKind::Kinematic)
                .count()
    })
}

/// Reaction on body2 at the joint point, world axes: (force, torque). A kinematic latch
/// on the joint that has locked holds its angle through its own row, and that torque is
/// the joint's too (what holds a deployment spring after lock-up).
pub fn reaction(
    model: &Model,
    st: &State,
    j: usize,
    y: &[f64],
    ws: &Workspace,
) -> (Vector3<f64>, Vector3<f64>) {
    reaction_for(model, st, j, y, ws, &ws.lambda)
}

/// [`reaction`] for the multipliers `lambda` (one per constraint row).
pub fn reaction_for(
    model: &Model,
    st: &State,
    j: usize,
    y: &[f64],
    ws: &Workspace,
    lambda: &[f64],
) -> (Vector3<f64>, Vector3<f64>) {
    let joint = &model.joints[j];
    let l = ws.layout;
    let locks = model
        .latches
        .iter()
        .enumerate()
        .filter(|(k, latch)| latch.joint == j && st.lock_on[*k])
        .filter_map(|(k, _)| lock_row(model, k));
    let rows: Vec<usize> = (joint.row0..joint.row0 + joint.rows())
        .chain(locks)
        .collect();
    let on = |b: BodyRef| -> Option<(Vector3<f64>, Vector3<f64>)> {
        let BodyRef::Body(i) = b else { return None };
        let mut f = [0.0; 6];
        for &r in &rows {
            for k in 0..6 {
                f[k] -= ws.phi_q[(r, 6 * i + k)] * lambda[r];
            }
        }
        let view = l.view(y, b);
        let fw = Vector3::new(f[0], f[1], f[2]);
        let t_cm = view.a * Vector3::new(f[3], f[4], f[5]);
        Some((fw, t_cm))
    };
    let (b1, b2) = (l.view(y, joint.m1.body), l.view(y, joint.m2.body));
    // The joint point where it is now (on a flexible body: the deformed interface).
    let p2 = crate::joint::marker_state(model, &l, y, &joint.m2).0.p;
    if let Some((f, t_cm)) = on(joint.m2.body) {
        (f, t_cm - (p2 - b2.r).cross(&f))
    } else {
        let (f, t_cm) = on(joint.m1.body).expect("a joint has a body");
        let p1 = crate::joint::marker_state(model, &l, y, &joint.m1).0.p;
        (-f, -(t_cm - (p1 - b1.r).cross(&f)))
    }
}

/// Adds the reactions of the joints (their drivers and locked kinematic latches with
/// them) on interfaces with load states to their loads (`FlexWork::interface_loads`):
/// `W -= lambda_r w_r` over the joint's rows r, `w_r` the row gradient's load at the
/// interface (`joint::interface_wrench`), from the multipliers `ws.lambda`.
/// Allocation-free.
pub fn add_interface_reactions(model: &Model, st: &State, t: f64, y: &[f64], ws: &mut Workspace) {
    let loaded = |ws: &Workspace, m: &Marker| match (m.body, m.interface) {
        (BodyRef::Body(b), Some(_)) => model.bodies[b]
            .flex
            .is_some_and(|f| !ws.flex[f].interface_loads.is_empty()),
        _ => false,
    };
    let l = ws.layout;
    for (jn, joint) in model.joints.iter().enumerate() {
        if !loaded(ws, &joint.m1) && !loaded(ws, &joint.m2) {
            continue;
        }
        let (s1, f1) = marker_state(model, &l, y, &joint.m1);
        let (s2, f2) = marker_state(model, &l, y, &joint.m2);
        let mut rows = [Row::default(); 7];
        let n = joint_rows(joint, &s1, &s2, t, &mut rows);
        for (k, r) in rows[..n].iter().enumerate() {
            let lambda = ws.lambda[joint.row0 + k];
            record_interface_load(model, ws, &joint.m1, &f1, &r.g1, -lambda);
            record_interface_load(model, ws, &joint.m2, &f2, &r.g2, -lambda);
        }
        for (k, latch) in model.latches.iter().enumerate() {
            let Some(row) = lock_row(model, k).filter(|_| latch.joint == jn && st.lock_on[k])
            else {
                continue;
            };
            let (_, _, r, f) = joint_angle_full(model, joint, y, ws, st.angle_ref[jn]);
            let lambda = ws.lambda[row];
            record_interface_load(model, ws, &joint.m1, &f[0], &r.g1, -lambda);
            record_interface_load(model, ws, &joint.m2, &f[1], &r.g2, -lambda);
        }
    }
}

/// Total reaction of a group of joints between the same two bodies on the first joint's
/// body2, at its point, world axes.
pub fn group_reaction(
    model: &Model,
    st: &State,
    group: &[usize],
    y: &[f64],
    ws: &Workspace,
) -> (Vector3<f64>, Vector3<f64>) {
    let l = ws.layout;
    let j0 = &model.joints[group[0]];
    let (s0, _) = crate::joint::marker_state(model, &l, y, &j0.m2);
    let (mut f, mut tq) = (Vector3::zeros(), Vector3::zeros());
    for &jn in group {
        let j = &model.joints[jn];
        let (fj, tj) = reaction(model, st, jn, y, ws);
        // reaction() acts on body2 of joint jn; flip if its bodies run the other way.
        let sign = if j.m2.body == j0.m2.body { 1.0 } else { -1.0 };
        let (sj, _) = crate::joint::marker_state(model, &l, y, &j.m2);
        f += sign * fj;
        tq += sign * (tj + (sj.p - s0.p).cross(&fj));
    }
    (f, tq)
}

/// The load at joint `j` that an event reports: the joint's own reaction, or, when it is
/// one of a group between the same two bodies, the group's determinate total:
/// (force, torque), world axes.
pub fn event_load(
    model: &Model,
    st: &State,
    j: usize,
    y: &[f64],
    ws: &Workspace,
) -> (Vector3<f64>, Vector3<f64>) {
    match model.joint_groups.iter().find(|g| g.contains(&j)) {
        Some(g) => group_reaction(model, st, g, y, ws),
        None => reaction(model, st, j, y, ws),
    }
}

/// `R_WJ`: the joint frame of body1 in world axes at y.
pub fn joint_frame(model: &Model, j: usize, y: &[f64], ws: &Workspace) -> Matrix3<f64> {
    let joint = &model.joints[j];
    ws.layout.view(y, joint.m1.body).a * joint.m1.frame_b
}

/// Which reaction components the dependent rows leave undetermined, per joint, in its
/// joint frame J (`jfx jfy jfz jtx jty jtz`): the frame turns with body1, so the mask
/// stays true while the bodies move; world components follow from `R_WJ` at each row
/// ([`Indeterminacy::world_mask`]).
#[derive(Clone, Debug, Default)]
pub struct Indeterminacy {
    /// Joints with an indeterminate component (owners of a dependent row and of the rows
    /// that combine into it).
    pub joints: Vec<usize>,
    pub joint_frame: Vec<[bool; 6]>,
}

impl Indeterminacy {
    /// Along each null direction of `Phi_q^T` (a dependent row minus its combination of
    /// independent rows), a joint-frame component that changes is indeterminate; one that
    /// does not (the torque about a hinge pair's free axis, a component a flexible body's
    /// static modes pin down) is determinate.
    pub fn new(
        model: &Model,
        st: &State,
        ws: &Workspace,
        y: &[f64],
        independent: &[usize],
        dependent: &[usize],
    ) -> Self {
        let nj = model.joints.len();
        let mut mask = vec![[false; 6]; nj];
        let mut joints = Vec::new();
        let mut lam = vec![0.0; ws.rows];
        for &d in dependent {
            lam.iter_mut().for_each(|v| *v = 0.0);
            lam[d] = 1.0;
            let coeffs = redundancy::dependency_coefficients(model, ws, independent, d);
            for &(r, c) in &coeffs {
                lam[r] -= c;
            }
            let mut touched: Vec<usize> = coeffs
                .iter()
                .filter_map(|&(r, _)| row_owner(model, r))
                .collect();
            touched.extend(row_owner(model, d));
            touched.sort_unstable();
            touched.dedup();
            joints.extend(&touched);
            let vals: Vec<[f64; 6]> = touched
                .iter()
                .map(|&jn| {
                    let (f, t) = reaction_for(model, st, jn, y, ws, &lam);
                    let r_wj = joint_frame(model, jn, y, ws);
                    let (fj, tj) = (r_wj.transpose() * f, r_wj.transpose() * t);
                    [fj[0], fj[1], fj[2], tj[0], tj[1], tj[2]]
                })
                .collect();
            let scale = vals.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for (k, &jn) in touched.iter().enumerate() {
                for c in 0..6 {
                    if vals[k][c].abs() > 1e-9 * scale {
                        mask[jn][c] = true;
                    }
                }
            }
        }
        joints.sort_unstable();
        joints.dedup();
        Self {
            joints,
            joint_frame: mask,
        }
    }

    /// The twelve output components of joint `jn` (`fx fy fz tx ty tz` world, then the
    /// joint frame's), true where indeterminate: a world component is indeterminate when
    /// an indeterminate joint-frame axis enters it with a weight `|R_WJ[k][c]|` above
    /// [`MIXING`].
    pub fn world_mask(&self, jn: usize, r_wj: &Matrix3<f64>) -> [bool; 12] {
        let jf = self.joint_frame[jn];
        let mut out = [false; 12];
        for k in 0..3 {
            out[k] = (0..3).any(|c| jf[c] && r_wj[(k, c)].abs() > MIXING);
            out[3 + k] = (0..3).any(|c| jf[3 + c] && r_wj[(k, c)].abs() > MIXING);
        }
        out[6..].copy_from_slice(&jf);
        out
    }

    /// `JOINT.fx` ... `JOINT.jtz` for every indeterminate component at frame `r_wj(j)`.
    pub fn component_names(&self, model: &Model, frames: &[Matrix3<f64>]) -> Vec<String> {
        let names = [
            "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
        ];
        let mut out = Vec::new();
        for (jn, j) in model.joints.iter().enumerate() {
            let mask = self.world_mask(jn, &frames[jn]);
            for c in 0..12 {
                if mask[c] {
                    out.push(format!("{}.{}", j.name, names[c]));
                }
            }
        }
        out
    }
}

/// Weight above which an indeterminate joint-frame component makes a world component
/// indeterminate: a frame turned by more than 1e-3 rad (0.06 deg) from the world axes. A
/// flexible panel's interface tilts its hinge frame by 1e-6 to 1e-4 rad, which mixes in
/// at most that fraction of the indeterminate split; the pipeline's body-axis components
/// use the same weight.
pub const MIXING: f64 = 1e-3;

/// The joint a constraint row belongs to (lock rows: the latch's joint).
pub fn row_owner(model: &Model, r: usize) -> Option<usize> {
    if r < model.rows {
        return model
            .joints
            .iter()
            .position(|j| r >= j.row0 && r < j.row0 + j.rows());
    }
    (0..model.latches.len())
        .find(|&k| lock_row(model, k) == Some(r))
        .map(|k| model.latches[k].joint)
}
