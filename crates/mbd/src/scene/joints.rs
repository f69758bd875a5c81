//! The joints stage of [`Scene::build`](super::Scene::build): body references, markers
//! (on a body point or on a flexible body's interface), joints and their drivers, and
//! the groups of joints that connect the same two bodies.

use super::{bad, finite, Builder, JointSpec};
use crate::kinematics::{frame_from_axis, rotation};
use crate::model::{BodyRef, Driver, Joint, JointKind, Marker};
use crate::Result;
use nalgebra::{Matrix3, Vector3};

impl Builder<'_> {
    /// `"ground"` or a body built so far.
    pub(super) fn body_ref(&self, name: &str, ctx: &str) -> Result<BodyRef> {
        if name == "ground" {
            return Ok(BodyRef::Ground);
        }
        self.bodies
            .iter()
            .position(|b| b.name == name)
            .map(BodyRef::Body)
            .ok_or_else(|| {
                bad(
                    ctx,
                    format!(
                        "unknown body \"{name}\" (bodies: ground, {})",
                        self.bodies
                            .iter()
                            .map(|b| b.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }

    /// The marker on body `b` at the world point `p_w` with the world frame `frame_w`
    /// (t = 0).
    pub(super) fn marker(&self, b: BodyRef, p_w: Vector3<f64>, frame_w: Matrix3<f64>) -> Marker {
        match b {
            BodyRef::Ground => Marker {
                body: b,
                s0_b: p_w,
                frame_b: frame_w,
                interface: None,
            },
            BodyRef::Body(i) => {
                let a = rotation(&self.init.p[i]);
                Marker {
                    body: b,
                    s0_b: a.transpose() * (p_w - self.init.r[i]),
                    frame_b: a.transpose() * frame_w,
                    interface: None,
                }
            }
        }
    }

    /// An interface of a flexible body: its world point at t = 0 (deformed by the
    /// initial modal coordinates) and the marker on it for a given world frame. `key`
    /// names the scene key in errors.
    pub(super) fn interface_marker(
        &self,
        b: BodyRef,
        name: &str,
        key: &str,
        frame_w: Matrix3<f64>,
        ctx: &str,
    ) -> Result<(Vector3<f64>, Marker)> {
        let BodyRef::Body(i) = b else {
            return Err(bad(
                ctx,
                format!("{key} = \"{name}\": ground has no interfaces"),
            ));
        };
        let (body, info) = (&self.bodies[i], &self.infos[i]);
        let Some(file) = &info.modal else {
            return Err(bad(ctx, format!("{key} = \"{name}\": body \"{}\" is rigid; interfaces belong to flexible bodies", body.name)));
        };
        let Some(k) = file.interfaces.iter().position(|f| f.name == name) else {
            return Err(bad(ctx, format!("{key} = \"{name}\": the modal file of \"{}\" has no such interface (interfaces: {})", body.name, file.interfaces.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", "))));
        };
        let a = rotation(&self.init.p[i]);
        let s0 = Vector3::from(file.interfaces[k].position) - info.frame_offset;
        if let (true, Some(f)) = (info.flexible, body.flex) {
            let fb = &self.flexible[f];
            let eta = &self.init.eta[f];
            let mut s = s0;
            for a_ in 0..fb.modes() {
                s += fb.interfaces[k].phi_t[a_] * eta[a_];
            }
            let m = Marker {
                body: b,
                s0_b: s0,
                frame_b: a.transpose() * frame_w,
                interface: Some(k),
            };
            Ok((self.init.r[i] + a * s, m))
        } else {
            let p_w = self.init.r[i] + a * s0;
            Ok((p_w, self.marker(b, p_w, frame_w)))
        }
    }

    /// Adds `[[joint]]` number `i` (after every body).
    pub(super) fn add_joint(&mut self, i: usize, js: &JointSpec) -> Result<()> {
        let ctx = self.ctx(&format!("joint[{i}] \"{}\"", js.name));
        if self.joints.iter().any(|j| j.name == js.name) {
            return Err(bad(&ctx, "a joint of this name already exists"));
        }
        let kind = joint_kind(&ctx, &js.kind)?;
        let (b1, b2) = (
            self.body_ref(&js.body1, &ctx)?,
            self.body_ref(&js.body2, &ctx)?,
        );
        if b1 == b2 {
            return Err(bad(&ctx, "body1 and body2 are the same body"));
        }
        let (f1, f2) = joint_frames(&ctx, kind, js)?;
        if let Some(p) = &js.point {
            finite(&ctx, "point", p)?;
        }
        let sides = [
            (b1, js.interface1.as_deref(), "interface1", f1),
            (b2, js.interface2.as_deref(), "interface2", f2),
        ];
        let mut placed: [Option<(Vector3<f64>, Marker)>; 2] = [None, None];
        for (k, (b, iface, key, f)) in sides.iter().enumerate() {
            if let Some(name) = iface {
                placed[k] = Some(self.interface_marker(*b, name, key, *f, &ctx)?);
            }
        }
        let p = joint_point(&ctx, js, &placed)?;
        let driver = driver(&ctx, kind, js.driver, js.spin_up)?;
        let j = Joint {
            name: js.name.clone(),
            kind,
            m1: placed[0].map_or_else(|| self.marker(b1, p, f1), |x| x.1),
            m2: placed[1].map_or_else(|| self.marker(b2, p, f2), |x| x.1),
            driver,
            row0: self.rows,
        };
        self.rows += j.rows();
        self.joints.push(j);
        Ok(())
    }

    /// The index of the joint `name`.
    pub(super) fn joint_index(&self, name: &str, ctx: &str) -> Result<usize> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| bad(ctx, format!("unknown joint \"{name}\"")))
    }
}

fn joint_kind(ctx: &str, kind: &str) -> Result<JointKind> {
    Ok(match kind {
        "revolute" => JointKind::Revolute,
        "cylindrical" => JointKind::Cylindrical,
        "translational" => JointKind::Translational,
        "spherical" => JointKind::Spherical,
        "universal" => JointKind::Universal,
        "fixed" => JointKind::Fixed,
        k => return Err(bad(ctx, format!("unknown kind \"{k}\"; available: revolute, cylindrical, translational, spherical, universal, fixed"))),
    })
}

/// The joint frames on body1 and body2 (world, t = 0): z along `axis`, and for a
/// universal joint z of the second along `axis2`.
fn joint_frames(
    ctx: &str,
    kind: JointKind,
    js: &JointSpec,
) -> Result<(Matrix3<f64>, Matrix3<f64>)> {
    let axis = Vector3::from(js.axis);
    if !(axis.norm() > 1e-12) || !axis.iter().all(|x| x.is_finite()) {
        return Err(bad(ctx, "axis must be a non-zero finite vector"));
    }
    let f1 = frame_from_axis(&axis);
    let f2 = match (kind, js.axis2) {
        (JointKind::Universal, Some(a2)) => {
            let a2 = Vector3::from(a2);
            if !(a2.norm() > 1e-12) || (a2.normalize().dot(&axis.normalize())).abs() > 1e-9 {
                return Err(bad(
                    ctx,
                    "axis2 of a universal joint must be non-zero and perpendicular to axis",
                ));
            }
            frame_from_axis(&a2)
        }
        (JointKind::Universal, None) => {
            return Err(bad(
                ctx,
                "a universal joint needs axis2 (on body2, perpendicular to axis)",
            ))
        }
        _ => f1,
    };
    Ok((f1, f2))
}

/// The joint point: `point`, else the first interface's; every interface must sit on it.
fn joint_point(
    ctx: &str,
    js: &JointSpec,
    placed: &[Option<(Vector3<f64>, Marker)>; 2],
) -> Result<Vector3<f64>> {
    let p = match (js.point.map(Vector3::from), &placed[0], &placed[1]) {
        (Some(p), ..) => p,
        (None, Some((q, _)), _) | (None, None, Some((q, _))) => *q,
        (None, None, None) => {
            return Err(bad(
                ctx,
                "needs point = [x, y, z] (W, t = 0) or an interface1/interface2 that gives it",
            ))
        }
    };
    let tol = 1e-6 * p.norm().max(1.0);
    for (key, pl) in ["interface1", "interface2"].iter().zip(placed) {
        if let Some((q, _)) = pl {
            if (q - p).norm() > tol {
                return Err(bad(ctx, format!("{key} sits at [{:.6}, {:.6}, {:.6}] at t = 0, {:.3e} away from the joint point [{:.6}, {:.6}, {:.6}]", q[0], q[1], q[2], (q - p).norm(), p[0], p[1], p[2])));
            }
        }
    }
    Ok(p)
}

/// `driver = [a0, a1, a2]` and `spin_up = [rate, ramp_time]`: degrees for a revolute,
/// lengths for a translational joint.
fn driver(
    ctx: &str,
    kind: JointKind,
    d: Option<[f64; 3]>,
    spin: Option<[f64; 2]>,
) -> Result<Option<Driver>> {
    if d.is_none() && spin.is_none() {
        return Ok(None);
    }
    let d = d.unwrap_or([0.0; 3]);
    let scale = match kind {
        JointKind::Revolute => std::f64::consts::PI / 180.0,
        JointKind::Translational => 1.0,
        _ => {
            return Err(bad(
                ctx,
                "drivers exist for revolute (angle) and translational (displacement) joints",
            ))
        }
    };
    finite(ctx, "driver", &d)?;
    if let Some(sp) = spin {
        finite(ctx, "spin_up", &sp)?;
        if !(sp[1] > 0.0) {
            return Err(bad(
                ctx,
                format!(
                    "spin_up = [rate, ramp_time]: the ramp time must be > 0, got {}",
                    sp[1]
                ),
            ));
        }
    }
    Ok(Some(Driver {
        coefficients: d.map(|x| x * scale),
        spin_up: spin.map(|[r, t]| [r * scale, t]),
    }))
}

/// Joints grouped by the (unordered) pair of bodies they connect; groups of two or more.
pub(super) fn joint_groups(joints: &[Joint]) -> Vec<Vec<usize>> {
    let key = |j: &Joint| {
        let id = |b: BodyRef| match b {
            BodyRef::Ground => usize::MAX,
            BodyRef::Body(i) => i,
        };
        let (a, b) = (id(j.m1.body), id(j.m2.body));
        (a.min(b), a.max(b))
    };
    let mut groups: Vec<((usize, usize), Vec<usize>)> = Vec::new();
    for (k, j) in joints.iter().enumerate() {
        match groups.iter_mut().find(|(g, _)| *g == key(j)) {
            Some((_, v)) => v.push(k),
            None => groups.push((key(j), vec![k])),
        }
    }
    groups
        .into_iter()
        .map(|(_, v)| v)
        .filter(|v| v.len() > 1)
        .collect()
}
