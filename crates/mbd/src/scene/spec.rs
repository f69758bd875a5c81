//! The scene's values, as the scene file spells them (docs/scene-file.md): the serde
//! types of `SCENE.toml`, with the file reader's defaults. Their constructors, to build a
//! scene in Rust without TOML, are in `builders.rs`; nothing is checked until
//! [`Scene::build`].

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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
    #[serde(default, skip_serializing_if = "OutputsSpec::is_empty")]
    pub outputs: OutputsSpec,
    /// Folder that `modal` paths are relative to (the scene file's folder).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// `[outputs]`: what a run computes beyond the state and the reactions (absent: nothing).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsSpec {
    /// Flexible bodies whose stresses are recovered from their stress modes (the modal
    /// file's `[stress]` section): the peak face-sheet von Mises and core shear per row,
    /// and over the run on the integrator's steps.
    #[serde(default)]
    pub stress: Vec<String>,
}

impl OutputsSpec {
    pub fn is_empty(&self) -> bool {
        self.stress.is_empty()
    }
}

pub(super) fn default_units() -> String {
    "SI".into()
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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
    /// Baumgarte alpha and beta (1/s); default [`default_baumgarte`](super::default_baumgarte)
    /// for both.
    pub baumgarte_alpha: Option<f64>,
    pub baumgarte_beta: Option<f64>,
    /// Project positions and velocities onto the constraints after every step.
    #[serde(default)]
    pub projection: bool,
    /// sdirk2 and esdirk4: control the step by the embedded error estimate (rtol, atol), up to
    /// `max_step`, instead of the fixed step `max_step`.
    #[serde(default)]
    pub adaptive: bool,
    /// sdirk2 and esdirk4: how the Jacobian is formed, `"structured"` (default: the
    /// constraint solve's implicit function, one evaluation per colour of the body graph,
    /// `mbd::jacobian`, a flexible body's modal columns through its interfaces),
    /// `"structured-coordinates"` (the same, every coordinate differenced on its own) or
    /// `"differences"` (forward differences of the whole derivative, one evaluation per
    /// coordinate).
    #[serde(default = "default_jacobian")]
    pub jacobian: String,
}

pub(super) fn default_jacobian() -> String {
    "structured".into()
}

pub(super) fn default_integrator() -> String {
    "dopri5".into()
}
pub(super) fn default_rtol() -> f64 {
    1e-8
}
pub(super) fn default_atol() -> f64 {
    1e-10
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    pub gravity: Option<[f64; 3]>,
    /// false: every flexible body moves as the rigid body of its mass properties.
    pub flexibility: Option<bool>,
    /// false: the inertia terms quadratic in the deformation are left out.
    pub second_order_coupling: Option<bool>,
    /// true: flexible bodies are stiffened by the membrane stress of their inertia loads
    /// (the modal files must carry it: `[geometric_stiffness]` in the body file).
    pub geometric_stiffening: Option<bool>,
}

/// `modes = "all"` or a list of 1-based mode numbers.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum ModesSpec {
    Named(String),
    List(Vec<usize>),
}

/// One damping ratio for every mode or one per active mode.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum RatioSpec {
    One(f64),
    List(Vec<f64>),
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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

pub(super) fn default_kind() -> String {
    "rigid".into()
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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
    /// A smooth spin-up `[rate, ramp_time]` (deg/s or length/s, s) added to the driver
    /// (Kane, Ryan and Banerjee's law, `model::spin_up`).
    pub spin_up: Option<[f64; 2]>,
}

pub(super) fn default_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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
    /// friction: Coulomb coefficient, static coefficient (default `mu`), Stribeck and
    /// regularisation speeds, pin radius, thrust-bearing radius (`damping` is the
    /// viscous coefficient).
    pub mu: Option<f64>,
    pub mu_static: Option<f64>,
    pub stribeck_velocity: Option<f64>,
    pub stiction_velocity: Option<f64>,
    pub radius: Option<f64>,
    pub bearing_radius: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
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

pub(super) fn default_latch() -> String {
    "spring".into()
}
