//! The bodies stage of [`Scene::build`](super::Scene::build): rigid bodies, flexible
//! bodies from their modal files (each file read once), and their initial state.

use super::{bad, finite, BodyInfo, BodySpec, Builder, ModesSpec, RatioSpec};
use crate::flexible::{FlexibleBody, ModeSelection};
use crate::kinematics::rotation;
use crate::model::RigidBody;
use crate::Result;
use modal::ModalBody;
use nalgebra::{Matrix3, Vector3, Vector4};
use std::sync::Arc;

/// A body's initial pose and motion as the scene gives it (world).
struct Start {
    r: Vector3<f64>,
    /// Normalised Euler parameters.
    p: Vector4<f64>,
    /// `A(p)`.
    a: Matrix3<f64>,
    v: Vector3<f64>,
    w_w: Vector3<f64>,
}

impl Builder<'_> {
    /// Adds `[[body]]` number `i`.
    pub(super) fn add_body(&mut self, i: usize, b: &BodySpec) -> Result<()> {
        let ctx = self.ctx(&format!("body[{i}] \"{}\"", b.name));
        if b.name == "ground" {
            return Err(bad(&ctx, "\"ground\" is reserved for the fixed frame"));
        }
        if self.bodies.iter().any(|x: &RigidBody| x.name == b.name) {
            return Err(bad(&ctx, "a body of this name already exists"));
        }
        let p = orientation(&ctx, b.orientation)?;
        finite(&ctx, "position", &b.position)?;
        let v = b.velocity.unwrap_or([0.0; 3]);
        let w = b.angular_velocity.unwrap_or([0.0; 3]);
        finite(&ctx, "velocity", &v)?;
        finite(&ctx, "angular_velocity", &w)?;
        let start = Start {
            r: Vector3::from(b.position),
            p,
            a: rotation(&p),
            v: Vector3::from(v),
            w_w: Vector3::from(w),
        };
        match b.kind.as_str() {
            "rigid" => self.add_rigid(&ctx, b, &start),
            "flexible" => self.add_flexible(&ctx, b, &start),
            k => Err(bad(
                &ctx,
                format!("unknown kind \"{k}\"; available: rigid, flexible"),
            )),
        }
    }

    /// A rigid body: its mass and inertia, frame at the centre of mass.
    fn add_rigid(&mut self, ctx: &str, b: &BodySpec, s: &Start) -> Result<()> {
        for key in [
            ("modal", b.modal.is_some()),
            ("modes", b.modes.is_some()),
            ("damping_ratio", b.damping_ratio.is_some()),
            ("modal_coordinates", b.modal_coordinates.is_some()),
            ("modal_velocities", b.modal_velocities.is_some()),
        ] {
            if key.1 {
                return Err(bad(
                    ctx,
                    format!(
                        "{} is a key of flexible bodies (kind = \"flexible\")",
                        key.0
                    ),
                ));
            }
        }
        let mass = b.mass.ok_or_else(|| bad(ctx, "a rigid body needs mass"))?;
        let inertia = b.inertia.as_ref().ok_or_else(|| {
            bad(
                ctx,
                "a rigid body needs inertia = [Ixx, Iyy, Izz] (about the centre of mass)",
            )
        })?;
        let j = rigid_inertia(ctx, mass, inertia)?;
        self.push_start(s.r, s.v, s);
        self.bodies.push(RigidBody {
            name: b.name.clone(),
            mass,
            inertia_b: j,
            inertia_b_inv: j.try_inverse().unwrap(),
            output_point_b: Vector3::zeros(),
            flex: None,
        });
        self.infos.push(BodyInfo {
            modal: None,
            frame_offset: Vector3::zeros(),
            flexible: false,
        });
        Ok(())
    }

    /// A flexible body: its modal file, the active modes and their initial values; with
    /// no active mode or under `flexibility = false`, the rigid body of the file's mass
    /// properties.
    fn add_flexible(&mut self, ctx: &str, b: &BodySpec, s: &Start) -> Result<()> {
        for key in [("mass", b.mass.is_some()), ("inertia", b.inertia.is_some())] {
            if key.1 {
                return Err(bad(
                    ctx,
                    format!(
                        "{}: a flexible body's mass properties come from its modal file",
                        key.0
                    ),
                ));
            }
        }
        let file = self.modal_file(ctx, b)?;
        let sel = ModeSelection {
            modes: mode_numbers(ctx, b)?,
            damping_ratio: b.damping_ratio.as_ref().map(|r| match r {
                RatioSpec::One(x) => vec![*x],
                RatioSpec::List(l) => l.clone(),
            }),
            second_order: self.second_order,
            geometric_stiffening: self.geometric_stiffening,
        };
        let mut fb = FlexibleBody::from_modal(
            &b.name,
            self.bodies.len(),
            self.modal_dofs,
            &file,
            &sel,
            ctx,
        )?;
        if self.scene.outputs.stress.contains(&b.name) {
            let Some(sm) = &file.stress_modes else {
                return Err(bad(
                    &format!("{}: outputs.stress", self.file),
                    format!("body \"{}\": its modal file has no stress modes (give the body file a [stress] table and reduce it again)", b.name),
                ));
            };
            fb.stress = Some(Arc::new(crate::flexible::stress::StressTable::new(
                sm,
                &fb.file_modes,
            )));
        }
        let n = fb.modes();
        let eta0 = b.modal_coordinates.clone().unwrap_or(vec![0.0; n]);
        let etad0 = b.modal_velocities.clone().unwrap_or(vec![0.0; n]);
        for (key, vals) in [("modal_coordinates", &eta0), ("modal_velocities", &etad0)] {
            if vals.len() != n {
                return Err(bad(
                    &format!("{ctx}.{key}"),
                    format!("needs one value per active mode ({n}), got {}", vals.len()),
                ));
            }
            finite(ctx, key, vals)?;
        }
        if self.flexibility && n > 0 {
            self.push_start(s.r, s.v, s);
            self.init.eta.push(eta0);
            self.init.eta_dot.push(etad0);
            self.bodies.push(RigidBody {
                name: b.name.clone(),
                mass: file.invariants.mass,
                inertia_b: fb.j0,
                inertia_b_inv: fb.j0.try_inverse().unwrap_or(Matrix3::identity()),
                output_point_b: Vector3::zeros(),
                flex: Some(self.flexible.len()),
            });
            self.modal_dofs += n;
            self.flexible.push(fb);
            self.infos.push(BodyInfo {
                modal: Some(file),
                frame_offset: Vector3::zeros(),
                flexible: true,
            });
            Ok(())
        } else {
            self.add_rigidised(ctx, b, s, file)
        }
    }

    /// A flexible body simulated as the rigid body of the file's mass properties: frame
    /// at the centre of mass, axes parallel to the FE axes.
    fn add_rigidised(
        &mut self,
        ctx: &str,
        b: &BodySpec,
        s: &Start,
        file: Arc<ModalBody>,
    ) -> Result<()> {
        let inv = &file.invariants;
        let cm = Vector3::from(inv.center_of_mass);
        let j = Matrix3::from_fn(|r, c| inv.inertia_cm[r][c]);
        let j_inv = j.try_inverse().ok_or_else(|| {
            bad(
                ctx,
                "the modal file's inertia about the centre of mass is singular",
            )
        })?;
        self.push_start(s.r + s.a * cm, s.v + s.w_w.cross(&(s.a * cm)), s);
        self.bodies.push(RigidBody {
            name: b.name.clone(),
            mass: inv.mass,
            inertia_b: j,
            inertia_b_inv: j_inv,
            output_point_b: -cm,
            flex: None,
        });
        self.infos.push(BodyInfo {
            modal: Some(file),
            frame_offset: cm,
            flexible: false,
        });
        Ok(())
    }

    /// The body frame's initial position `r` and velocity `v` (world), with the start's
    /// orientation and angular velocity (body axes).
    fn push_start(&mut self, r: Vector3<f64>, v: Vector3<f64>, s: &Start) {
        self.init.r.push(r);
        self.init.p.push(s.p);
        self.init.v.push(v);
        self.init.w_b.push(s.a.transpose() * s.w_w);
    }

    /// The body's modal file, read once per path (relative to the scene's folder).
    fn modal_file(&mut self, ctx: &str, b: &BodySpec) -> Result<Arc<ModalBody>> {
        let rel = b.modal.as_deref().ok_or_else(|| {
            bad(
                ctx,
                "a flexible body needs modal = \"FILE.modal\" (relative to the scene file)",
            )
        })?;
        let path = self.scene.base_dir.join(rel);
        if let Some(f) = self.files.get(&path) {
            return Ok(f.clone());
        }
        let f = Arc::new(
            modal::codec::read(&path).map_err(|e| bad(&format!("{ctx}.modal"), e.to_string()))?,
        );
        self.files.insert(path, f.clone());
        Ok(f)
    }
}

/// Normalised Euler parameters; identity when not given.
fn orientation(ctx: &str, q: Option<[f64; 4]>) -> Result<Vector4<f64>> {
    match q {
        None => Ok(Vector4::new(1.0, 0.0, 0.0, 0.0)),
        Some(q) => {
            let q = Vector4::new(q[0], q[1], q[2], q[3]);
            if !(q.norm() > 0.0) || !q.iter().all(|x| x.is_finite()) {
                return Err(bad(
                    ctx,
                    "orientation must be a non-zero finite [e0, e1, e2, e3]",
                ));
            }
            Ok(q / q.norm())
        }
    }
}

/// `modes`: `None` for all of the file's modes, else the 1-based numbers.
fn mode_numbers(ctx: &str, b: &BodySpec) -> Result<Option<Vec<usize>>> {
    match &b.modes {
        None => Ok(None),
        Some(ModesSpec::Named(n)) if n == "all" => Ok(None),
        Some(ModesSpec::Named(n)) => Err(bad(
            &format!("{ctx}.modes"),
            format!("\"{n}\": give \"all\" or a list of mode numbers (1-based)"),
        )),
        Some(ModesSpec::List(l)) => Ok(Some(l.clone())),
    }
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
