//! The scene file (`SCENE.toml`, contract in docs/scene-file.md): bodies, joints, force
//! elements, latches, effects, simulation settings. [`Scene::build`] validates it and
//! returns the immutable [`Model`] with only the effects the scene names.

use crate::kinematics::{frame_from_axis, rotation};
use crate::model::*;
use crate::{MbdError, Result};
use nalgebra::{Matrix3, Vector3, Vector4};
use serde::Deserialize;
use std::path::Path;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default = "default_units")]
    pub units: String,
    pub simulation: SimulationSpec,
    #[serde(default)]
    pub effects: EffectsSpec,
    #[serde(default)]
    pub body: Vec<BodySpec>,
    #[serde(default)]
    pub joint: Vec<JointSpec>,
    #[serde(default)]
    pub force: Vec<ForceSpec>,
    #[serde(default)]
    pub latch: Vec<LatchSpec>,
}

fn default_units() -> String {
    "SI".into()
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    pub end_time: f64,
    pub output_step: f64,
    #[serde(default = "default_integrator")]
    pub integrator: String,
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    #[serde(default = "default_atol")]
    pub atol: f64,
    /// Largest step (dopri5) or the fixed step (sdirk2); default: the output step.
    pub max_step: Option<f64>,
    /// Baumgarte alpha and beta (1/s); default `1 / min(output_step, 0.1)` for both.
    pub baumgarte_alpha: Option<f64>,
    pub baumgarte_beta: Option<f64>,
    /// Project positions and velocities onto the constraints after every step.
    #[serde(default)]
    pub projection: bool,
}

fn default_integrator() -> String {
    "dopri5".into()
}
fn default_rtol() -> f64 {
    1e-8
}
fn default_atol() -> f64 {
    1e-10
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    pub gravity: Option<[f64; 3]>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    #[serde(default = "default_kind")]
    pub kind: String,
    pub mass: f64,
    pub inertia: Vec<f64>,
    pub position: [f64; 3],
    pub orientation: Option<[f64; 4]>,
    pub velocity: Option<[f64; 3]>,
    pub angular_velocity: Option<[f64; 3]>,
}

fn default_kind() -> String {
    "rigid".into()
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    pub name: String,
    pub kind: String,
    pub body1: String,
    pub body2: String,
    pub point: [f64; 3],
    #[serde(default = "default_axis")]
    pub axis: [f64; 3],
    /// Second axis (on body2) for universal joints.
    pub axis2: Option<[f64; 3]>,
    /// Prescribed motion `[a0, a1, a2]`: angle (deg) or displacement `a0 + a1 t + a2 t^2`.
    pub driver: Option<[f64; 3]>,
}

fn default_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    pub kind: String,
    pub name: Option<String>,
    pub joint: Option<String>,
    pub body1: Option<String>,
    pub body2: Option<String>,
    pub body: Option<String>,
    pub point1: Option<[f64; 3]>,
    pub point2: Option<[f64; 3]>,
    pub point: Option<[f64; 3]>,
    pub anchor: Option<[f64; 3]>,
    #[serde(default)]
    pub stiffness: f64,
    #[serde(default)]
    pub damping: f64,
    pub free_length: Option<f64>,
    #[serde(default)]
    pub actuator: f64,
    #[serde(default)]
    pub angle0_deg: f64,
    pub torque_table: Option<Vec<[f64; 2]>>,
    pub ea: Option<f64>,
    pub length: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatchSpec {
    pub joint: String,
    pub angle_deg: f64,
    #[serde(default = "default_latch")]
    pub kind: String,
    #[serde(default)]
    pub stiffness: f64,
    #[serde(default)]
    pub damping: f64,
}

fn default_latch() -> String {
    "spring".into()
}

/// Initial state of each body: position, orientation, velocity, angular velocity (body axes).
#[derive(Clone, Debug)]
pub struct InitialState {
    pub r: Vec<Vector3<f64>>,
    pub p: Vec<Vector4<f64>>,
    pub v: Vec<Vector3<f64>>,
    pub w_b: Vec<Vector3<f64>>,
}

fn bad(ctx: &str, msg: impl Into<String>) -> MbdError {
    MbdError::Input {
        context: ctx.to_string(),
        message: msg.into(),
    }
}

fn finite(ctx: &str, key: &str, v: &[f64]) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(bad(ctx, format!("{key} must be finite")))
    }
}

impl Scene {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| MbdError::Io {
            path: path.into(),
            source: e,
        })?;
        Self::from_toml(&text, path)
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        toml::from_str(text).map_err(|e| {
            bad(
                &path.display().to_string(),
                e.to_string().trim_end().to_string(),
            )
        })
    }

    /// Validates the scene and builds the model and the initial state. `file` labels errors.
    pub fn build(&self, file: &str) -> Result<(Model, InitialState)> {
        let sim = &self.simulation;
        let c = |k: &str| format!("{file}: {k}");
        if !(sim.end_time.is_finite() && sim.end_time > 0.0) {
            return Err(bad(
                &c("simulation.end_time"),
                format!("must be positive, got {}", sim.end_time),
            ));
        }
        if !(sim.output_step.is_finite()
            && sim.output_step > 0.0
            && sim.output_step <= sim.end_time)
        {
            return Err(bad(
                &c("simulation.output_step"),
                format!("must lie in (0, end_time], got {}", sim.output_step),
            ));
        }
        if !["dopri5", "sdirk2"].contains(&sim.integrator.as_str()) {
            return Err(bad(
                &c("simulation.integrator"),
                format!(
                    "unknown integrator \"{}\"; available: dopri5, sdirk2",
                    sim.integrator
                ),
            ));
        }
        let mut bodies = Vec::new();
        let mut init = InitialState {
            r: vec![],
            p: vec![],
            v: vec![],
            w_b: vec![],
        };
        for (i, b) in self.body.iter().enumerate() {
            let ctx = c(&format!("body[{i}] \"{}\"", b.name));
            if b.name == "ground" {
                return Err(bad(&ctx, "\"ground\" is reserved for the fixed frame"));
            }
            if bodies.iter().any(|x: &RigidBody| x.name == b.name) {
                return Err(bad(&ctx, "a body of this name already exists"));
            }
            if b.kind != "rigid" {
                return Err(bad(
                    &ctx,
                    format!(
                        "kind \"{}\" is not available yet; this build simulates rigid bodies",
                        b.kind
                    ),
                ));
            }
            if !(b.mass.is_finite() && b.mass > 0.0) {
                return Err(bad(&ctx, format!("mass must be positive, got {}", b.mass)));
            }
            let j = match b.inertia.len() {
                3 => {
                    Matrix3::from_diagonal(&Vector3::new(b.inertia[0], b.inertia[1], b.inertia[2]))
                }
                6 => {
                    let (xx, yy, zz, xy, yz, zx) = (
                        b.inertia[0],
                        b.inertia[1],
                        b.inertia[2],
                        b.inertia[3],
                        b.inertia[4],
                        b.inertia[5],
                    );
                    Matrix3::new(xx, xy, zx, xy, yy, yz, zx, yz, zz)
                }
                n => {
                    return Err(bad(
                        &ctx,
                        format!(
                        "inertia needs 3 (Ixx, Iyy, Izz) or 6 (+ Ixy, Iyz, Izx) values, got {n}"
                    ),
                    ))
                }
            };
            finite(&ctx, "inertia", &b.inertia)?;
            let eig = j.symmetric_eigenvalues();
            if eig.iter().any(|&l| l <= 0.0) {
                return Err(bad(
                    &ctx,
                    format!(
                        "inertia is not positive definite (principal moments {:?})",
                        eig.as_slice()
                    ),
                ));
            }
            let (e1, e2, e3) = (eig[0], eig[1], eig[2]);
            if e1 + e2 < e3 * (1.0 - 1e-12)
                || e2 + e3 < e1 * (1.0 - 1e-12)
                || e1 + e3 < e2 * (1.0 - 1e-12)
            {
                return Err(bad(&ctx, "inertia violates the triangle inequality (no physical body has these principal moments)"));
            }
            let p = match b.orientation {
                None => Vector4::new(1.0, 0.0, 0.0, 0.0),
                Some(q) => {
                    let q = Vector4::new(q[0], q[1], q[2], q[3]);
                    if !(q.norm() > 0.0) || !q.iter().all(|x| x.is_finite()) {
                        return Err(bad(
                            &ctx,
                            "orientation must be a non-zero finite [e0, e1, e2, e3]",
                        ));
                    }
                    q / q.norm()
                }
            };
            finite(&ctx, "position", &b.position)?;
            let a = rotation(&p);
            let v = b.velocity.unwrap_or([0.0; 3]);
            let w = b.angular_velocity.unwrap_or([0.0; 3]);
            finite(&ctx, "velocity", &v)?;
            finite(&ctx, "angular_velocity", &w)?;
            init.r.push(Vector3::from(b.position));
            init.p.push(p);
            init.v.push(Vector3::from(v));
            init.w_b.push(a.transpose() * Vector3::from(w));
            bodies.push(RigidBody {
                name: b.name.clone(),
                mass: b.mass,
                inertia_b: j,
                inertia_b_inv: j.try_inverse().unwrap(),
            });
        }
        let body_ref = |name: &str, ctx: &str| -> Result<BodyRef> {
            if name == "ground" {
                return Ok(BodyRef::Ground);
            }
            bodies
                .iter()
                .position(|b| b.name == name)
                .map(BodyRef::Body)
                .ok_or_else(|| {
                    bad(
                        ctx,
                        format!(
                            "unknown body \"{name}\" (bodies: ground, {})",
                            bodies
                                .iter()
                                .map(|b| b.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })
        };
        let marker = |b: BodyRef, p_w: Vector3<f64>, frame_w: Matrix3<f64>| -> Marker {
            match b {
                BodyRef::Ground => Marker {
                    body: b,
                    s_b: p_w,
                    frame_b: frame_w,
                },
                BodyRef::Body(i) => {
                    let a = rotation(&init.p[i]);
                    Marker {
                        body: b,
                        s_b: a.transpose() * (p_w - init.r[i]),
                        frame_b: a.transpose() * frame_w,
                    }
                }
            }
        };
        let mut joints: Vec<Joint> = Vec::new();
        let mut row = 0;
        for (i, js) in self.joint.iter().enumerate() {
            let ctx = c(&format!("joint[{i}] \"{}\"", js.name));
            if joints.iter().any(|j| j.name == js.name) {
                return Err(bad(&ctx, "a joint of this name already exists"));
            }
            let kind = match js.kind.as_str() {
                "revolute" => JointKind::Revolute,
                "cylindrical" => JointKind::Cylindrical,
                "translational" => JointKind::Translational,
                "spherical" => JointKind::Spherical,
                "universal" => JointKind::Universal,
                "fixed" => JointKind::Fixed,
                k => return Err(bad(&ctx, format!("unknown kind \"{k}\"; available: revolute, cylindrical, translational, spherical, universal, fixed"))),
            };
            let (b1, b2) = (body_ref(&js.body1, &ctx)?, body_ref(&js.body2, &ctx)?);
            if b1 == b2 {
                return Err(bad(&ctx, "body1 and body2 are the same body"));
            }
            finite(&ctx, "point", &js.point)?;
            let axis = Vector3::from(js.axis);
            if !(axis.norm() > 1e-12) || !axis.iter().all(|x| x.is_finite()) {
                return Err(bad(&ctx, "axis must be a non-zero finite vector"));
            }
            let f1 = frame_from_axis(&axis);
            let f2 = match (kind, js.axis2) {
                (JointKind::Universal, Some(a2)) => {
                    let a2 = Vector3::from(a2);
                    if !(a2.norm() > 1e-12) || (a2.normalize().dot(&axis.normalize())).abs() > 1e-9
                    {
                        return Err(bad(
                            &ctx,
                            "axis2 of a universal joint must be non-zero and perpendicular to axis",
                        ));
                    }
                    frame_from_axis(&a2)
                }
                (JointKind::Universal, None) => {
                    return Err(bad(
                        &ctx,
                        "a universal joint needs axis2 (on body2, perpendicular to axis)",
                    ))
                }
                _ => f1,
            };
            let p = Vector3::from(js.point);
            let driver = match js.driver {
                None => None,
                Some(d) => {
                    let scale = match kind {
                        JointKind::Revolute => std::f64::consts::PI / 180.0,
                        JointKind::Translational => 1.0,
                        _ => return Err(bad(&ctx, "drivers exist for revolute (angle) and translational (displacement) joints")),
                    };
                    finite(&ctx, "driver", &d)?;
                    Some(Driver {
                        coefficients: d.map(|x| x * scale),
                    })
                }
            };
            let j = Joint {
                name: js.name.clone(),
                kind,
                m1: marker(b1, p, f1),
                m2: marker(b2, p, f2),
                driver,
                row0: row,
            };
            row += j.rows();
            joints.push(j);
        }
        let joint_index = |name: &str, ctx: &str| -> Result<usize> {
            joints
                .iter()
                .position(|j| j.name == name)
                .ok_or_else(|| bad(ctx, format!("unknown joint \"{name}\"")))
        };
        let mut forces = Vec::new();
        for (i, f) in self.force.iter().enumerate() {
            let ctx = c(&format!("force[{i}]"));
            let name = f.name.clone().unwrap_or_else(|| format!("{}{i}", f.kind));
            finite(
                &ctx,
                "stiffness/damping",
                &[f.stiffness, f.damping, f.actuator],
            )?;
            if f.stiffness < 0.0 || f.damping < 0.0 {
                return Err(bad(&ctx, "stiffness and damping must be zero or positive"));
            }
            match f.kind.as_str() {
                "rsda" => {
                    let jn = f
                        .joint
                        .as_deref()
                        .ok_or_else(|| bad(&ctx, "an rsda needs joint = \"NAME\""))?;
                    let j = joint_index(jn, &ctx)?;
                    if !joints[j].kind.has_angle() {
                        return Err(bad(&ctx, format!("joint \"{jn}\" has no rotation angle (use a revolute or cylindrical joint)")));
                    }
                    let table = match &f.torque_table {
                        None => None,
                        Some(t) => {
                            if t.len() < 2
                                || t.windows(2).any(|w| !(w[1][0] > w[0][0]))
                                || t.iter().flatten().any(|v| !v.is_finite())
                            {
                                return Err(bad(&ctx, "torque_table needs at least two [angle_deg, torque] rows with increasing angles"));
                            }
                            Some(Table {
                                x: t.iter().map(|r| r[0].to_radians()).collect(),
                                y: t.iter().map(|r| r[1]).collect(),
                            })
                        }
                    };
                    forces.push(ForceElement::Rsda {
                        name,
                        joint: j,
                        stiffness: f.stiffness,
                        damping: f.damping,
                        angle0: f.angle0_deg.to_radians(),
                        table,
                    });
                }
                "tsda" => {
                    let b1 = body_ref(f.body1.as_deref().unwrap_or("ground"), &ctx)?;
                    let b2 = body_ref(
                        f.body2
                            .as_deref()
                            .ok_or_else(|| bad(&ctx, "a tsda needs body2"))?,
                        &ctx,
                    )?;
                    let (p1, p2) = (
                        f.point1.ok_or_else(|| bad(&ctx, "a tsda needs point1"))?,
                        f.point2.ok_or_else(|| bad(&ctx, "a tsda needs point2"))?,
                    );
                    let (p1, p2) = (Vector3::from(p1), Vector3::from(p2));
                    let l0 = f.free_length.unwrap_or((p2 - p1).norm());
                    forces.push(ForceElement::Tsda {
                        name,
                        m1: marker(b1, p1, Matrix3::identity()),
                        m2: marker(b2, p2, Matrix3::identity()),
                        stiffness: f.stiffness,
                        damping: f.damping,
                        free_length: l0,
                        actuator: f.actuator,
                    });
                }
                "cable" => {
                    let b = body_ref(
                        f.body
                            .as_deref()
                            .ok_or_else(|| bad(&ctx, "a cable needs body"))?,
                        &ctx,
                    )?;
                    let anchor =
                        Vector3::from(f.anchor.ok_or_else(|| {
                            bad(&ctx, "a cable needs anchor = [x, y, z] (world)")
                        })?);
                    let p = Vector3::from(f.point.ok_or_else(|| {
                        bad(&ctx, "a cable needs point (on the body, world at t = 0)")
                    })?);
                    let ea =
                        f.ea.ok_or_else(|| bad(&ctx, "a cable needs ea (axial stiffness E A)"))?;
                    let length = f.length.unwrap_or((p - anchor).norm());
                    if !(ea > 0.0 && length > 0.0) {
                        return Err(bad(&ctx, "a cable needs ea > 0 and length > 0"));
                    }
                    forces.push(ForceElement::Cable {
                        name,
                        anchor_w: anchor,
                        m: marker(b, p, Matrix3::identity()),
                        ea,
                        damping: f.damping,
                        length,
                    });
                }
                k => {
                    return Err(bad(
                        &ctx,
                        format!("unknown force kind \"{k}\"; available: rsda, tsda, cable"),
                    ))
                }
            }
        }
        let mut latches = Vec::new();
        for (i, l) in self.latch.iter().enumerate() {
            let ctx = c(&format!("latch[{i}]"));
            let j = joint_index(&l.joint, &ctx)?;
            if !joints[j].kind.has_angle() {
                return Err(bad(
                    &ctx,
                    format!("joint \"{}\" has no rotation angle", l.joint),
                ));
            }
            let kind = match l.kind.as_str() {
                "spring" => {
                    if !(l.stiffness > 0.0) {
                        return Err(bad(&ctx, "a spring latch needs stiffness > 0"));
                    }
                    LatchKind::Spring {
                        stiffness: l.stiffness,
                        damping: l.damping,
                    }
                }
                "kinematic" => LatchKind::Kinematic,
                k => {
                    return Err(bad(
                        &ctx,
                        format!("unknown latch kind \"{k}\"; available: spring, kinematic"),
                    ))
                }
            };
            latches.push(Latch {
                joint: j,
                angle: l.angle_deg.to_radians(),
                kind,
            });
        }
        let gravity = self.effects.gravity.map(Vector3::from);
        let alpha = sim
            .baumgarte_alpha
            .unwrap_or(1.0 / sim.output_step.min(0.1));
        let beta = sim.baumgarte_beta.unwrap_or(alpha);
        let model = Model {
            bodies,
            joints,
            forces,
            latches,
            gravity,
            baumgarte: Baumgarte { alpha, beta },
            rows: row,
            units: self.units.clone(),
        };
        Ok((model, init))
    }
}
