//! The scene file (`SCENE.toml`, contract in docs/scene-file.md): bodies, joints, force
//! elements, latches, effects, simulation settings. [`Scene::build`] validates it and
//! returns the immutable [`Model`] with only the effects the scene names.
//!
//! The values are in `spec.rs` (built in Rust with their constructors, or read from TOML
//! by [`Scene::from_toml`] / [`Scene::from_file`]); `build` runs one stage after another
//! on a private builder: the simulation settings here, the bodies and their modal files
//! (`bodies.rs`), markers and joints (`joints.rs`), force elements and latches
//! (`forces.rs`).
//!
//! A pendulum from values:
//!
//! ```
//! use mbd::scene::{BodySpec, JointSpec, Scene, SimulationSpec};
//! let scene = Scene::new(SimulationSpec::new(2.0, 0.01))
//!     .gravity([0.0, 0.0, -9.81])
//!     .body(BodySpec::rigid("bob", 1.0, [1e-6; 3], [0.0, 0.0, -1.0]))
//!     .joint(JointSpec::new("pivot", "revolute", "ground", "bob").point([0.0; 3]).axis([0.0, 1.0, 0.0]));
//! let (model, _init) = scene.build("pendulum")?;
//! assert_eq!(model.rows, 5);
//! # Ok::<(), mbd::MbdError>(())
//! ```

mod bodies;
mod builders;
mod forces;
mod joints;
mod spec;

pub use spec::{
    BodySpec, EffectsSpec, ForceSpec, JointSpec, LatchSpec, ModesSpec, OutputsSpec, RatioSpec,
    Scene, SimulationSpec,
};

use crate::flexible::FlexibleBody;
use crate::model::{Baumgarte, ForceElement, Joint, Latch, Model, RigidBody};
use crate::{MbdError, Result};
use modal::ModalBody;
use nalgebra::{Vector3, Vector4};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
        check_simulation(&self.simulation, file)?;
        let mut b = Builder::new(self, file);
        for (i, body) in self.body.iter().enumerate() {
            b.add_body(i, body)?;
        }
        if let Some(name) = self.outputs.stress.iter().find(|n| {
            !self
                .body
                .iter()
                .any(|x| &x.name == *n && x.kind == "flexible")
        }) {
            return Err(bad(
                &format!("{file}: outputs.stress"),
                format!("\"{name}\" is not a flexible body of the scene"),
            ));
        }
        for (i, joint) in self.joint.iter().enumerate() {
            b.add_joint(i, joint)?;
        }
        let forces = self
            .force
            .iter()
            .enumerate()
            .map(|(i, f)| b.force(i, f))
            .collect::<Result<_>>()?;
        let latches = self
            .latch
            .iter()
            .enumerate()
            .map(|(i, l)| b.latch(i, l))
            .collect::<Result<_>>()?;
        Ok(b.finish(forces, latches))
    }
}

/// `[simulation]`: the run's span, the integrator and its options.
fn check_simulation(sim: &SimulationSpec, file: &str) -> Result<()> {
    let c = |k: &str| format!("{file}: {k}");
    if !(sim.end_time.is_finite() && sim.end_time > 0.0) {
        return Err(bad(
            &c("simulation.end_time"),
            format!("must be positive, got {}", sim.end_time),
        ));
    }
    if !(sim.output_step.is_finite() && sim.output_step > 0.0 && sim.output_step <= sim.end_time) {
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
    if !["structured", "structured-coordinates", "differences"].contains(&sim.jacobian.as_str()) {
        return Err(bad(
            &c("simulation.jacobian"),
            format!(
                "unknown Jacobian \"{}\"; available: structured, structured-coordinates, differences",
                sim.jacobian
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
    Ok(())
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

/// What [`Scene::build`] has built so far: the bodies (bodies.rs), then the joints
/// (joints.rs), which the force elements and latches (forces.rs) refer to.
struct Builder<'s> {
    scene: &'s Scene,
    /// Labels the errors: `"{file}: {key}"`.
    file: &'s str,
    /// `effects.flexibility`, `effects.second_order_coupling` (default true).
    flexibility: bool,
    second_order: bool,
    /// `effects.geometric_stiffening` (default false).
    geometric_stiffening: bool,
    bodies: Vec<RigidBody>,
    infos: Vec<BodyInfo>,
    flexible: Vec<FlexibleBody>,
    modal_dofs: usize,
    /// Modal files read so far, by path (a file that several bodies name is read once).
    files: BTreeMap<PathBuf, Arc<ModalBody>>,
    init: InitialState,
    joints: Vec<Joint>,
    /// Constraint rows of the joints so far.
    rows: usize,
}

impl<'s> Builder<'s> {
    fn new(scene: &'s Scene, file: &'s str) -> Self {
        Self {
            scene,
            file,
            flexibility: scene.effects.flexibility.unwrap_or(true),
            second_order: scene.effects.second_order_coupling.unwrap_or(true),
            geometric_stiffening: scene.effects.geometric_stiffening.unwrap_or(false),
            bodies: Vec::new(),
            infos: Vec::new(),
            flexible: Vec::new(),
            modal_dofs: 0,
            files: BTreeMap::new(),
            init: InitialState {
                r: vec![],
                p: vec![],
                v: vec![],
                w_b: vec![],
                eta: vec![],
                eta_dot: vec![],
            },
            joints: Vec::new(),
            rows: 0,
        }
    }

    /// The error context of a key of the scene: `"{file}: {key}"`.
    fn ctx(&self, key: &str) -> String {
        format!("{}: {key}", self.file)
    }

    /// The model of what was built, with the effects and the Baumgarte rates.
    fn finish(self, forces: Vec<ForceElement>, latches: Vec<Latch>) -> (Model, InitialState) {
        let (sim, effects) = (&self.scene.simulation, &self.scene.effects);
        let gravity = effects.gravity.map(Vector3::from);
        let alpha = sim
            .baumgarte_alpha
            .unwrap_or_else(|| default_baumgarte(sim.end_time));
        let beta = sim.baumgarte_beta.unwrap_or(alpha);
        let joint_groups = joints::joint_groups(&self.joints);
        let model = Model {
            bodies: self.bodies,
            flexible: self.flexible,
            modal_dofs: self.modal_dofs,
            joints: self.joints,
            forces,
            latches,
            gravity,
            baumgarte: Baumgarte { alpha, beta },
            rows: self.rows,
            joint_groups,
            units: self.scene.units.clone(),
        };
        (model, self.init)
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
