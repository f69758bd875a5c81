//! The recorder: one output row per output step (state, modal coordinates and interface
//! deformations, reactions with their indeterminate components as NaN, group totals,
//! energies, constraint violation, momentum), in the columns of [`columns`].

use super::Summary;
use crate::dae;
use crate::data::Workspace;
use crate::force;
use crate::joint::joint_angle;
use crate::model::{BodyRef, Model};
use crate::reactions::{group_reaction, joint_frame, lock_row, reaction, Indeterminacy};
use crate::state::State;
use nalgebra::{Vector3, Vector4};

/// The output row's column names.
pub fn columns(model: &Model) -> Vec<String> {
    let mut c = vec!["time".to_string()];
    for b in &model.bodies {
        for s in [
            "x", "y", "z", "e0", "e1", "e2", "e3", "vx", "vy", "vz", "wx", "wy", "wz",
        ] {
            c.push(format!("{}.{s}", b.name));
        }
    }
    for fb in &model.flexible {
        for k in &fb.mode_numbers {
            c.push(format!("{}.q{k}", fb.name));
        }
        for i in &fb.interfaces {
            for s in ["ux", "uy", "uz", "rx", "ry", "rz"] {
                c.push(format!("{}.{}.{s}", fb.name, i.name));
            }
        }
    }
    for j in &model.joints {
        for s in [
            "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
        ] {
            c.push(format!("{}.{s}", j.name));
        }
        if j.kind.has_angle() {
            c.push(format!("{}.angle", j.name));
        }
    }
    for g in &model.joint_groups {
        let name = group_name(model, g);
        for s in [
            "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
        ] {
            c.push(format!("{name}.{s}"));
        }
    }
    // The friction elements' applied torque about the joint axis and force along it (only
    // with friction elements: absent effects add no columns).
    for name in force::friction::names(model) {
        c.push(format!("{name}.torque"));
        c.push(format!("{name}.force"));
    }
    // Stress recovery of the bodies `[outputs] stress` names (only those).
    for fb in model.flexible.iter().filter(|f| f.stress.is_some()) {
        for s in ["face_vm", "face_elem", "core_shear", "core_elem"] {
            c.push(format!("{}.stress.{s}", fb.name));
        }
    }
    for s in [
        "energy.kinetic",
        "energy.potential",
        "energy.dissipated",
        "constraint.violation",
        "momentum.px",
        "momentum.py",
        "momentum.pz",
        "momentum.hx",
        "momentum.hy",
        "momentum.hz",
    ] {
        c.push(s.to_string());
    }
    c
}

/// The column prefix of a joint group: its joints' names joined by `+`.
pub fn group_name(model: &Model, group: &[usize]) -> String {
    group
        .iter()
        .map(|&j| model.joints[j].name.as_str())
        .collect::<Vec<_>>()
        .join("+")
}

/// Writes output rows into its buffer; `indeterminacy` is the current mask.
pub(super) struct Recorder {
    pub out: Vec<f64>,
    pub indeterminacy: Indeterminacy,
    energy_col: usize,
}

impl Recorder {
    pub fn new(model: &Model, indeterminacy: Indeterminacy) -> Self {
        let cols = columns(model);
        let energy_col = cols.iter().position(|c| c == "energy.kinetic").unwrap();
        Self {
            out: vec![0.0; cols.len()],
            indeterminacy,
            energy_col,
        }
    }

    /// Kinetic + potential energy of the last row.
    pub fn energy(&self) -> f64 {
        self.out[self.energy_col] + self.out[self.energy_col + 1]
    }

    /// The row at (t, y) into `out`; the constraint violation into `summary`.
    pub fn record(
        &mut self,
        model: &Model,
        st: &State,
        (t, y): (f64, &[f64]),
        ws: &mut Workspace,
        dy: &mut [f64],
        summary: &mut Summary,
    ) {
        dae::derivative(model, st, t, y, dy, ws); // multipliers at this state
        let out = &mut self.out;
        out[0] = t;
        let mut k = bodies(model, y, ws, out, 1);
        k = flexible(model, y, ws, out, k);
        k = joints(model, st, y, ws, &self.indeterminacy, out, k);
        for g in &model.joint_groups {
            let (f, tq) = group_reaction(model, st, g, y, ws);
            k = put_reaction(out, k, f, tq, &joint_frame(model, g[0], y, ws));
        }
        // Written by this row's evaluation's friction passes.
        for l in &ws.friction_loads {
            out[k] = l[0][0];
            out[k + 1] = l[0][1];
            k += 2;
        }
        for (_, p) in stress_peaks(model, y, ws) {
            out[k..k + 4].copy_from_slice(&[
                p.face_vm,
                p.face_elem as f64,
                p.core_shear,
                p.core_elem as f64,
            ]);
            k += 4;
        }
        let viol = violation(model, st, t, y, ws);
        summary.max_constraint_violation = summary.max_constraint_violation.max(viol);
        out[k] = force::kinetic(model, y, ws);
        out[k + 1] = force::potential(model, st, y, ws);
        out[k + 2] = y[ws.layout.dissipated()];
        out[k + 3] = viol;
        let (pm, hm) = force::momentum(model, y, ws);
        out[k + 4..k + 7].copy_from_slice(pm.as_slice());
        out[k + 7..k + 10].copy_from_slice(hm.as_slice());
    }
}

/// Per body: the reported point (the body origin; a flexible body's FE origin), its
/// Euler parameters, velocity and angular velocity, world axes.
fn bodies(model: &Model, y: &[f64], ws: &Workspace, out: &mut [f64], mut k: usize) -> usize {
    let l = ws.layout;
    for (b, body) in model.bodies.iter().enumerate() {
        let view = l.view(y, BodyRef::Body(b));
        let off = view.a * body.output_point_b;
        let w = view.a * view.w_b;
        let (r, v) = (view.r + off, view.v + w.cross(&off));
        let p = Vector4::new(y[l.p(b)], y[l.p(b) + 1], y[l.p(b) + 2], y[l.p(b) + 3]).normalize();
        for q in 0..3 {
            out[k + q] = r[q];
            out[k + 7 + q] = v[q];
            out[k + 10 + q] = w[q];
        }
        for q in 0..4 {
            out[k + 3 + q] = p[q];
        }
        k += 13;
    }
    k
}

/// The stress peaks at `y` of every flexible body with a stress table, in model order.
pub(super) fn stress_peaks<'m>(
    model: &'m Model,
    y: &'m [f64],
    ws: &'m mut Workspace,
) -> impl Iterator<Item = (usize, crate::flexible::stress::StressPeaks)> + 'm {
    let l = ws.layout;
    let row = &mut ws.stress_row;
    model
        .flexible
        .iter()
        .enumerate()
        .filter_map(move |(i, fb)| {
            let table = fb.stress.as_ref()?;
            let (eta, _) = l.modal(y, fb);
            Some((i, table.peaks(eta, row)))
        })
}

/// Per flexible body: its modal coordinates, then each interface node's deformation.
fn flexible(model: &Model, y: &[f64], ws: &Workspace, out: &mut [f64], mut k: usize) -> usize {
    let l = ws.layout;
    for fb in &model.flexible {
        let (eta, _) = l.modal(y, fb);
        out[k..k + eta.len()].copy_from_slice(eta);
        k += eta.len();
        for i in &fb.interfaces {
            let (mut u, mut th) = (Vector3::zeros(), Vector3::zeros());
            for a in 0..eta.len() {
                u += i.phi_t[a] * eta[a];
                th += i.phi_r[a] * eta[a];
            }
            out[k..k + 3].copy_from_slice(u.as_slice());
            out[k + 3..k + 6].copy_from_slice(th.as_slice());
            k += 6;
        }
    }
    k
}

/// Per joint: its reaction (NaN where indeterminate) and its angle.
fn joints(
    model: &Model,
    st: &State,
    y: &[f64],
    ws: &Workspace,
    indeterminacy: &Indeterminacy,
    out: &mut [f64],
    mut k: usize,
) -> usize {
    for (jn, j) in model.joints.iter().enumerate() {
        let (f, tq) = reaction(model, st, jn, y, ws);
        let r_wj = joint_frame(model, jn, y, ws);
        let first = k;
        k = put_reaction(out, k, f, tq, &r_wj);
        let mask = indeterminacy.world_mask(jn, &r_wj);
        for (q, nan) in mask.iter().enumerate() {
            if *nan {
                out[first + q] = f64::NAN;
            }
        }
        if j.kind.has_angle() {
            out[k] = joint_angle(model, j, y, ws, st.angle_ref[jn])
                .0
                .to_degrees();
            k += 1;
        }
    }
    k
}

/// Force and torque in world axes, then in the joint frame `R_WJ`.
fn put_reaction(
    out: &mut [f64],
    k: usize,
    f: Vector3<f64>,
    tq: Vector3<f64>,
    r_wj: &nalgebra::Matrix3<f64>,
) -> usize {
    let (fj, tj) = (r_wj.transpose() * f, r_wj.transpose() * tq);
    for q in 0..3 {
        out[k + q] = f[q];
        out[k + 3 + q] = tq[q];
        out[k + 6 + q] = fj[q];
        out[k + 9 + q] = tj[q];
    }
    k + 12
}

/// Rows of the kinematic latches that have locked.
pub(super) fn lock_rows_on<'a>(
    model: &'a Model,
    st: &'a State,
) -> impl Iterator<Item = usize> + 'a {
    (0..model.latches.len())
        .filter(|&k| st.lock_on[k])
        .filter_map(|k| lock_row(model, k))
}

/// `max abs(Phi)` over every joint equation and every lock in effect at (t, y). The
/// evaluation just made at this state filled `phi` for every row when any row is in
/// the solve; only a scene with none needs its own pass.
fn violation(model: &Model, st: &State, t: f64, y: &[f64], ws: &mut Workspace) -> f64 {
    if st.n_active == 0 {
        dae::constraints(model, st, t, y, ws);
    }
    (0..model.rows)
        .chain(lock_rows_on(model, st))
        .map(|r| ws.phi[r].abs())
        .fold(0.0, f64::max)
}
