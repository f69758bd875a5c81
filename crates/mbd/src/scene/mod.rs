//! The scene file (`SCENE.toml`, contract in docs/scene-file.md): bodies, joints, force
//! elements, latches, effects, simulation settings. [`Scene::build`] validates it and
//! returns the immutable [`Model`] with only the effects the scene names.

use crate::flexible::{FlexibleBody, ModeSelection};
use crate::kinematics::{frame_from_axis, rotation};
use crate::model::*;
use crate::{MbdError, Result};
use modes::modal_file::ModalBody;
use nalgebra::{Matrix3, Vector3, Vector4};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    /// Folder that `modal` paths are relative to (the scene file's folder).
    #[serde(skip)]
    pub base_dir: PathBuf,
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
    /// Largest step (dopri5) or the fixed step (sdirk2, esdirk4); default: the output
    /// step.
    pub max_step: Option<f64>,
    /// Baumgarte alpha and beta (1/s); default [`default_baumgarte`] for both.
    pub baumgarte_alpha: Option<f64>,
    pub baumgarte_beta: Option<f64>,
    /// Project positions and velocities onto the constraints after every step.
    #[serde(default)]
    pub projection: bool,
    /// sdirk2 and esdirk4: control the step by the embedded error estimate (rtol, atol), up to
    /// `max_step`, instead of the fixed step `max_step`.
    #[serde(default)]
    pub adaptive: bool,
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
    /// false: every flexible body moves as the rigid body of its mass properties.
    pub flexibility: Option<bool>,
    /// false: the inertia terms quadratic in the deformation are left out.
    pub second_order_coupling: Option<bool>,
}

/// `modes = "all"` or a list of 1-based mode numbers.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum ModesSpec {
    Named(String),
    List(Vec<usize>),
}

/// One damping ratio for every mode or one per active mode.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum RatioSpec {
    One(f64),
    List(Vec<f64>),
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    #[serde(default = "default_kind")]
    pub kind: String,
    /// Rigid bodies: mass and inertia about the centre of mass (body axes).
    pub mass: Option<f64>,
    pub inertia: Option<Vec<f64>>,
    /// Rigid: the centre of mass; flexible: where the FE model's origin goes (W).
    pub position: [f64; 3],
    pub orientation: Option<[f64; 4]>,
    pub velocity: Option<[f64; 3]>,
    pub angular_velocity: Option<[f64; 3]>,
    /// Flexible bodies: the `.modal` file, relative to the scene file.
    pub modal: Option<String>,
    pub modes: Option<ModesSpec>,
    pub damping_ratio: Option<RatioSpec>,
    /// Initial modal coordinates and rates, one per active mode (default zero).
    pub modal_coordinates: Option<Vec<f64>>,
    pub modal_velocities: Option<Vec<f64>>,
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
    /// Joint point (W, t = 0); optional when an interface gives it.
    pub point: Option<[f64; 3]>,
    /// Interface names on flexible bodies (the joint sits on that interface node).
    pub interface1: Option<String>,
    pub interface2: Option<String>,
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
    /// Interfaces of flexible bodies carrying the points (tsda: 1 and 2; cable: one).
    pub interface1: Option<String>,
    pub interface2: Option<String>,
    pub interface: Option<String>,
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
    /// `"increasing"`, `"decreasing"` or `"both"`; default: the way from the initial pose
    /// (angle 0) to `angle_deg`, `"both"` for 0.
    #[serde(default)]
    pub direction: Option<String>,
}

fn default_latch() -> String {
    "spring".into()
}

/// Initial state of each body: position, orientation, velocity, angular velocity (body
/// axes); per flexible body its modal coordinates and rates.
#[derive(Clone, Debug)]
pub struct InitialState {
    pub r: Vec<Vector3<f64>>,
    pub p: Vec<Vector4<f64>>,
    pub v: Vec<Vector3<f64>>,
    pub w_b: Vec<Vector3<f64>>,
    pub eta: Vec<Vec<f64>>,
    pub eta_dot: Vec<Vec<f64>>,
}

/// A body as the scene builder sees it: its file data when flexible and how its
/// reference frame sits relative to the FE origin (the centre of mass when simulated as
/// rigid).
struct BodyInfo {
    modal: Option<Arc<ModalBody>>,
    /// FE-origin to body-frame offset in body axes (c when rigidised, else 0).
    frame_offset: Vector3<f64>,
    /// Whether the body keeps modal coordinates.
    flexible: bool,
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

    /// Parses a scene; `path` labels errors and its folder anchors `modal` paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let mut scene: Self = toml::from_str(text).map_err(|e| {
            bad(
                &path.display().to_string(),
                e.to_string().trim_end().to_string(),
            )
        })?;
        scene.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(scene)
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
        if !["dopri5", "sdirk2", "esdirk4"].contains(&sim.integrator.as_str()) {
            return Err(bad(
                &c("simulation.integrator"),
                format!(
                    "unknown integrator \"{}\"; available: dopri5, sdirk2, esdirk4",
                    sim.integrator
                ),
            ));
        }
        if sim.adaptive && sim.integrator == "dopri5" {
            return Err(bad(
                &c("simulation.adaptive"),
                "applies to the implicit integrators (sdirk2, esdirk4) only: dopri5 always \
                 controls its step"
                    .to_string(),
            ));
        }
        let mut bodies: Vec<RigidBody> = Vec::new();
        let mut infos: Vec<BodyInfo> = Vec::new();
        let mut flexible: Vec<FlexibleBody> = Vec::new();
        let mut modal_dofs = 0;
        let mut files: BTreeMap<PathBuf, Arc<ModalBody>> = BTreeMap::new();
        let flexibility = self.effects.flexibility.unwrap_or(true);
        let second_order = self.effects.second_order_coupling.unwrap_or(true);
        let mut init = InitialState {
            r: vec![],
            p: vec![],
            v: vec![],
            w_b: vec![],
            eta: vec![],
            eta_dot: vec![],
        };
        for (i, b) in self.body.iter().enumerate() {
            let ctx = c(&format!("body[{i}] \"{}\"", b.name));
            if b.name == "ground" {
                return Err(bad(&ctx, "\"ground\" is reserved for the fixed frame"));
            }
            if bodies.iter().any(|x: &RigidBody| x.name == b.name) {
                return Err(bad(&ctx, "a body of this name already exists"));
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
            let (r0, v0, w_w) = (
                Vector3::from(b.position),
                Vector3::from(v),
                Vector3::from(w),
            );
            match b.kind.as_str() {
                "rigid" => {
                    for key in [
                        ("modal", b.modal.is_some()),
                        ("modes", b.modes.is_some()),
                        ("damping_ratio", b.damping_ratio.is_some()),
                        ("modal_coordinates", b.modal_coordinates.is_some()),
                        ("modal_velocities", b.modal_velocities.is_some()),
                    ] {
                        if key.1 {
                            return Err(bad(
                                &ctx,
                                format!(
                                    "{} is a key of flexible bodies (kind = \"flexible\")",
                                    key.0
                                ),
                            ));
                        }
                    }
                    let mass = b.mass.ok_or_else(|| bad(&ctx, "a rigid body needs mass"))?;
                    let inertia = b.inertia.as_ref().ok_or_else(|| bad(&ctx, "a rigid body needs inertia = [Ixx, Iyy, Izz] (about the centre of mass)"))?;
                    let j = rigid_inertia(&ctx, mass, inertia)?;
                    init.r.push(r0);
                    init.p.push(p);
                    init.v.push(v0);
                    init.w_b.push(a.transpose() * w_w);
                    bodies.push(RigidBody {
                        name: b.name.clone(),
                        mass,
                        inertia_b: j,
                        inertia_b_inv: j.try_inverse().unwrap(),
                        output_point_b: Vector3::zeros(),
                        flex: None,
                    });
                    infos.push(BodyInfo {
                        modal: None,
                        frame_offset: Vector3::zeros(),
                        flexible: false,
                    });
                }
                "flexible" => {
                    for key in [("mass", b.mass.is_some()), ("inertia", b.inertia.is_some())] {
                        if key.1 {
                            return Err(bad(&ctx, format!("{}: a flexible body's mass properties come from its modal file", key.0)));
                        }
                    }
                    let rel = b.modal.as_deref().ok_or_else(|| bad(&ctx, "a flexible body needs modal = \"FILE.modal\" (relative to the scene file)"))?;
                    let path = self.base_dir.join(rel);
                    let file = match files.get(&path) {
                        Some(f) => f.clone(),
                        None => {
                            let f = Arc::new(
                                modes::modal_file::codec::read(&path)
                                    .map_err(|e| bad(&format!("{ctx}.modal"), e.to_string()))?,
                            );
                            files.insert(path.clone(), f.clone());
                            f
                        }
                    };
                    let modes_sel = match &b.modes {
                        None => None,
                        Some(ModesSpec::Named(n)) if n == "all" => None,
                        Some(ModesSpec::Named(n)) => {
                            return Err(bad(
                                &format!("{ctx}.modes"),
                                format!(
                                    "\"{n}\": give \"all\" or a list of mode numbers (1-based)"
                                ),
                            ))
                        }
                        Some(ModesSpec::List(l)) => Some(l.clone()),
                    };
                    let sel = ModeSelection {
                        modes: modes_sel,
                        damping_ratio: b.damping_ratio.as_ref().map(|r| match r {
                            RatioSpec::One(x) => vec![*x],
                            RatioSpec::List(l) => l.clone(),
                        }),
                        second_order,
                    };
                    let fb = FlexibleBody::from_modal(
                        &b.name,
                        bodies.len(),
                        modal_dofs,
                        &file,
                        &sel,
                        &ctx,
                    )?;
                    let n = fb.modes();
                    let eta0 = b.modal_coordinates.clone().unwrap_or(vec![0.0; n]);
                    let etad0 = b.modal_velocities.clone().unwrap_or(vec![0.0; n]);
                    for (key, vals) in [("modal_coordinates", &eta0), ("modal_velocities", &etad0)]
                    {
                        if vals.len() != n {
                            return Err(bad(
                                &format!("{ctx}.{key}"),
                                format!(
                                    "needs one value per active mode ({n}), got {}",
                                    vals.len()
                                ),
                            ));
                        }
                        finite(&ctx, key, vals)?;
                    }
                    let inv = &file.invariants;
                    if flexibility && n > 0 {
                        init.r.push(r0);
                        init.p.push(p);
                        init.v.push(v0);
                        init.w_b.push(a.transpose() * w_w);
                        init.eta.push(eta0);
                        init.eta_dot.push(etad0);
                        bodies.push(RigidBody {
                            name: b.name.clone(),
                            mass: inv.mass,
                            inertia_b: fb.j0,
                            inertia_b_inv: fb.j0.try_inverse().unwrap_or(Matrix3::identity()),
                            output_point_b: Vector3::zeros(),
                            flex: Some(flexible.len()),
                        });
                        modal_dofs += n;
                        flexible.push(fb);
                        infos.push(BodyInfo {
                            modal: Some(file),
                            frame_offset: Vector3::zeros(),
                            flexible: true,
                        });
                    } else {
                        // Simulated as the rigid body of the file's mass properties: frame
                        // at the centre of mass, axes parallel to the FE axes.
                        let cm = Vector3::from(inv.center_of_mass);
                        let j = Matrix3::from_fn(|r, c| inv.inertia_cm[r][c]);
                        init.r.push(r0 + a * cm);
                        init.p.push(p);
                        init.v.push(v0 + w_w.cross(&(a * cm)));
                        init.w_b.push(a.transpose() * w_w);
                        bodies.push(RigidBody {
                            name: b.name.clone(),
                            mass: inv.mass,
                            inertia_b: j,
                            inertia_b_inv: j.try_inverse().ok_or_else(|| {
                                bad(
                                    &ctx,
                                    "the modal file's inertia about the centre of mass is singular",
                                )
                            })?,
                            output_point_b: -cm,
                            flex: None,
                        });
                        infos.push(BodyInfo {
                            modal: Some(file),
                            frame_offset: cm,
                            flexible: false,
                        });
                    }
                }
                k => {
                    return Err(bad(
                        &ctx,
                        format!("unknown kind \"{k}\"; available: rigid, flexible"),
                    ))
                }
            }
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
                    interface: None,
                },
                BodyRef::Body(i) => {
                    let a = rotation(&init.p[i]);
                    Marker {
                        body: b,
                        s_b: a.transpose() * (p_w - init.r[i]),
                        frame_b: a.transpose() * frame_w,
                        interface: None,
                    }
                }
            }
        };
        // An interface of a flexible body: its world point at t = 0 (deformed by the
        // initial modal coordinates) and the marker on it for a given world frame.
        let interface_marker = |b: BodyRef,
                                name: &str,
                                key: &str,
                                frame_w: Matrix3<f64>,
                                ctx: &str|
         -> Result<(Vector3<f64>, Marker)> {
            let BodyRef::Body(i) = b else {
                return Err(bad(
                    ctx,
                    format!("{key} = \"{name}\": ground has no interfaces"),
                ));
            };
            let Some(file) = &infos[i].modal else {
                return Err(bad(ctx, format!("{key} = \"{name}\": body \"{}\" is rigid; interfaces belong to flexible bodies", bodies[i].name)));
            };
            let Some(k) = file.interfaces.iter().position(|f| f.name == name) else {
                return Err(bad(ctx, format!("{key} = \"{name}\": the modal file of \"{}\" has no such interface (interfaces: {})", bodies[i].name, file.interfaces.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", "))));
            };
            let a = rotation(&init.p[i]);
            let s0 = Vector3::from(file.interfaces[k].position) - infos[i].frame_offset;
            if let (true, Some(f)) = (infos[i].flexible, bodies[i].flex) {
                let fb = &flexible[f];
                let eta = &init.eta[f];
                let mut s = s0;
                for a_ in 0..fb.modes() {
                    s += fb.interfaces[k].phi_t[a_] * eta[a_];
                }
                let m = Marker {
                    body: b,
                    s_b: s0,
                    frame_b: a.transpose() * frame_w,
                    interface: Some(k),
                };
                Ok((init.r[i] + a * s, m))
            } else {
                let p_w = init.r[i] + a * s0;
                Ok((p_w, marker(b, p_w, frame_w)))
            }
        };
        let tol = |p: &Vector3<f64>| 1e-6 * p.norm().max(1.0);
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
                    placed[k] = Some(interface_marker(*b, name, key, *f, &ctx)?);
                }
            }
            let p = match (js.point.map(Vector3::from), &placed[0], &placed[1]) {
                (Some(p), ..) => p,
                (None, Some((q, _)), _) | (None, None, Some((q, _))) => *q,
                (None, None, None) => return Err(bad(
                    &ctx,
                    "needs point = [x, y, z] (W, t = 0) or an interface1/interface2 that gives it",
                )),
            };
            for (k, pl) in placed.iter().enumerate() {
                if let Some((q, _)) = pl {
                    if (q - p).norm() > tol(&p) {
                        return Err(bad(&ctx, format!("{} sits at [{:.6}, {:.6}, {:.6}] at t = 0, {:.3e} away from the joint point [{:.6}, {:.6}, {:.6}]", sides[k].2, q[0], q[1], q[2], (q - p).norm(), p[0], p[1], p[2])));
                    }
                }
            }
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
                m1: placed[0].map_or_else(|| marker(b1, p, f1), |x| x.1),
                m2: placed[1].map_or_else(|| marker(b2, p, f2), |x| x.1),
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
                    let end = |b: BodyRef,
                               point: Option<[f64; 3]>,
                               iface: Option<&str>,
                               key: &str|
                     -> Result<(Vector3<f64>, Marker)> {
                        match (point, iface) {
                            (_, Some(name)) => interface_marker(
                                b,
                                name,
                                &format!("interface{key}"),
                                Matrix3::identity(),
                                &ctx,
                            ),
                            (Some(p), None) => {
                                finite(&ctx, &format!("point{key}"), &p)?;
                                Ok((
                                    Vector3::from(p),
                                    marker(b, Vector3::from(p), Matrix3::identity()),
                                ))
                            }
                            (None, None) => Err(bad(
                                &ctx,
                                format!("a tsda needs point{key} or interface{key}"),
                            )),
                        }
                    };
                    let (p1, mk1) = end(b1, f.point1, f.interface1.as_deref(), "1")?;
                    let (p2, mk2) = end(b2, f.point2, f.interface2.as_deref(), "2")?;
                    let l0 = f.free_length.unwrap_or((p2 - p1).norm());
                    forces.push(ForceElement::Tsda {
                        name,
                        m1: mk1,
                        m2: mk2,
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
                    let (p, mk) =
                        match (f.point, f.interface.as_deref()) {
                            (_, Some(name)) => {
                                interface_marker(b, name, "interface", Matrix3::identity(), &ctx)?
                            }
                            (Some(p), None) => {
                                finite(&ctx, "point", &p)?;
                                (
                                    Vector3::from(p),
                                    marker(b, Vector3::from(p), Matrix3::identity()),
                                )
                            }
                            (None, None) => return Err(bad(
                                &ctx,
                                "a cable needs point (on the body, world at t = 0) or interface",
                            )),
                        };
                    let ea =
                        f.ea.ok_or_else(|| bad(&ctx, "a cable needs ea (axial stiffness E A)"))?;
                    let length = f.length.unwrap_or((p - anchor).norm());
                    if !(ea > 0.0 && length > 0.0) {
                        return Err(bad(&ctx, "a cable needs ea > 0 and length > 0"));
                    }
                    forces.push(ForceElement::Cable {
                        name,
                        anchor_w: anchor,
                        m: mk,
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
            let direction = match l.direction.as_deref() {
                Some("increasing") => LatchDirection::Increasing,
                Some("decreasing") => LatchDirection::Decreasing,
                Some("both") => LatchDirection::Both,
                None if l.angle_deg > 0.0 => LatchDirection::Increasing,
                None if l.angle_deg < 0.0 => LatchDirection::Decreasing,
                None => LatchDirection::Both,
                Some(d) => {
                    return Err(bad(
                        &format!("{ctx}.direction"),
                        format!(
                            "unknown direction \"{d}\"; available: increasing, decreasing, both"
                        ),
                    ))
                }
            };
            latches.push(Latch {
                joint: j,
                angle: l.angle_deg.to_radians(),
                kind,
                direction,
            });
        }
        let gravity = self.effects.gravity.map(Vector3::from);
        let alpha = sim
            .baumgarte_alpha
            .unwrap_or_else(|| default_baumgarte(sim.end_time));
        let beta = sim.baumgarte_beta.unwrap_or(alpha);
        let joint_groups = joint_groups(&joints);
        let model = Model {
            bodies,
            flexible,
            modal_dofs,
            joints,
            forces,
            latches,
            gravity,
            baumgarte: Baumgarte { alpha, beta },
            rows: row,
            joint_groups,
            units: self.units.clone(),
        };
        Ok((model, init))
    }
}

/// The default Baumgarte rate `1 / tau`, `tau = min(end_time / 100, 0.01 s)`: constraint
/// errors decay (critically damped) over a hundredth of the run, and at most 10 ms, so a
/// run of seconds gets 100 /s. It depends on the scene, never on `output_step`, which only
/// samples the solution (before, `1 / min(output_step, 0.1)` made rows every 1 ms
/// simulate other dynamics than rows every 10 ms).
pub fn default_baumgarte(end_time: f64) -> f64 {
    1.0 / (end_time / 100.0).min(0.01)
}

/// The inertia matrix of a rigid body from 3 or 6 values, checked: positive mass,
/// positive definite, the triangle inequality.
fn rigid_inertia(ctx: &str, mass: f64, inertia: &[f64]) -> Result<Matrix3<f64>> {
    if !(mass.is_finite() && mass > 0.0) {
        return Err(bad(ctx, format!("mass must be positive, got {mass}")));
    }
    let j = match inertia.len() {
        3 => Matrix3::from_diagonal(&Vector3::new(inertia[0], inertia[1], inertia[2])),
        6 => {
            let (xx, yy, zz, xy, yz, zx) = (
                inertia[0], inertia[1], inertia[2], inertia[3], inertia[4], inertia[5],
            );
            Matrix3::new(xx, xy, zx, xy, yy, yz, zx, yz, zz)
        }
        n => {
            return Err(bad(
                ctx,
                format!("inertia needs 3 (Ixx, Iyy, Izz) or 6 (+ Ixy, Iyz, Izx) values, got {n}"),
            ))
        }
    };
    finite(ctx, "inertia", inertia)?;
    let eig = j.symmetric_eigenvalues();
    if eig.iter().any(|&l| l <= 0.0) {
        return Err(bad(
            ctx,
            format!(
                "inertia is not positive definite (principal moments {:?})",
                eig.as_slice()
            ),
        ));
    }
    let (e1, e2, e3) = (eig[0], eig[1], eig[2]);
    if e1 + e2 < e3 * (1.0 - 1e-12) || e2 + e3 < e1 * (1.0 - 1e-12) || e1 + e3 < e2 * (1.0 - 1e-12)
    {
        return Err(bad(ctx, "inertia violates the triangle inequality (no physical body has these principal moments)"));
    }
    Ok(j)
}

/// Joints grouped by the (unordered) pair of bodies they connect; groups of two or more.
fn joint_groups(joints: &[Joint]) -> Vec<Vec<usize>> {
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
