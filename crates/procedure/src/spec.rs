//! The procedure's inputs as typed values: the flexible component (its FE model and
//! interfaces), the joints whose reactions are ranked, the monitored quantities of the
//! convergence test, the thresholds and tolerances, and the [`Scenes`] that place the
//! bodies (the structure itself).

pub use crate::criteria::Criterion;
use std::path::PathBuf;

/// An interface of the flexible component: a node set of its FE model tied to one
/// interface node (`spider`: "rigid" or "average", docs/body-file.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Interface {
    pub name: String,
    pub nodes: String,
    pub spider: String,
}

/// Two interfaces on one joint line (a coaxial hinge pair's fittings): the Table-1 cases
/// put a unit at each with the other held.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    pub name: String,
    pub interfaces: [String; 2],
}

/// The flexible component: one FE model, reduced once and used by every flexible body
/// of the scenes (their `modal` file).
#[derive(Clone, Debug, PartialEq)]
pub struct FlexibleModel {
    /// Prefix of the workspace's files (`NAME_normal.modal`, `NAME_static.modal`, ...).
    pub name: String,
    /// The FE model file (fem's MODEL.toml).
    pub model_file: PathBuf,
    pub interfaces: Vec<Interface>,
    pub edges: Vec<Edge>,
    /// Fixed-interface normal modes of the largest set.
    pub normal_modes: usize,
    /// The element set whose stress modes the modal files store (`[stress]`), for
    /// stress recovery in the runs; none without.
    pub stress: Option<String>,
}

/// A joint (or a coaxial group `J1+J2`, the prefix of its reaction columns) and the body
/// (its body 2) in whose axes its reaction is taken.
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionGroup {
    pub joints: String,
    pub body: String,
}

/// What the convergence test compares between mode counts: the reaction of `joint` on
/// `body` (of its group `group` where a component stays indeterminate), and the yaw of
/// `yaw_body`.
#[derive(Clone, Debug, PartialEq)]
pub struct Monitor {
    pub joint: String,
    pub group: String,
    pub body: String,
    pub yaw_body: String,
}

/// Integrator settings of a run with stiff (static) modes: `integrator` (sdirk2 or
/// esdirk4), `adaptive = true`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Implicit {
    pub rtol: f64,
    pub atol: f64,
    pub max_step: f64,
    pub integrator: ImplicitMethod,
}

/// The L-stable implicit method of the runs with static modes (`mbd::integrate::sdirk`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImplicitMethod {
    Sdirk2,
    Esdirk4,
}

impl ImplicitMethod {
    /// The runs' default: sdirk2, with which the satellite's convergence study and the
    /// paper's comparisons were checked. esdirk4 needs a 10x tighter rtol for the same
    /// reaction accuracy and is then 1.1x to 1.9x faster on the satellite
    /// (docs/performance.md, "Static modes").
    pub const DEFAULT: Self = Self::Sdirk2;

    /// The scene file's name of the method.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sdirk2 => "sdirk2",
            Self::Esdirk4 => "esdirk4",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "sdirk2" => Some(Self::Sdirk2),
            "esdirk4" => Some(Self::Esdirk4),
            _ => None,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Thresholds {
    /// A reaction component gets static modes when its peak reaches this fraction of the
    /// largest force (or moment) peak.
    pub static_threshold: f64,
    /// Normal-mode counts of the convergence test (the largest set is always run).
    pub convergence_modes: Vec<usize>,
    /// The smallest set within this relative error of the largest in every monitored
    /// quantity is picked.
    pub convergence_tolerance: f64,
    /// Which comparison decides the pick (the others are reported beside it).
    pub convergence_criterion: Criterion,
    /// Seconds: the smooth criterion's averaging window (and the transient it cuts out
    /// after each latch event spans 1.5 of it).
    pub convergence_window: f64,
    /// Hz: modes above it are left out of the (explicit) normal-modes run.
    pub frequency_cutoff: f64,
    /// The runs with static modes.
    pub implicit: Implicit,
}

/// A final run beside the primary scene's: run `NAME` (flexible) and `NAME_rigid`.
#[derive(Clone, Debug, PartialEq)]
pub struct FinalCase {
    pub name: String,
    pub label: String,
}

/// Everything the procedure needs besides the scenes.
#[derive(Clone, Debug, PartialEq)]
pub struct Procedure {
    pub flexible: FlexibleModel,
    /// The joints whose reactions are ranked for static modes.
    pub ranked: Vec<ReactionGroup>,
    pub monitor: Monitor,
    /// Run-name prefix of the primary scene (`NAME_rigid`, `NAME_normal`, `NAME_sN`,
    /// `NAME_final`).
    pub primary: String,
    /// Latch events every run of the primary scene and every flexible final run must have.
    pub latches: usize,
    /// Appended to the error when a run has fewer latch events: what to check.
    pub latch_hint: String,
    /// Simulated time of every run (the scenes' `end_time`).
    pub end_time: f64,
    pub thresholds: Thresholds,
    pub final_cases: Vec<FinalCase>,
}

/// Which scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Case {
    /// The primary scene (the satellite's orbit deployment).
    Primary,
    /// `Procedure::final_cases[k]`.
    Final(usize),
}

/// How the flexible bodies enter a scene.
#[derive(Clone, Debug)]
pub struct FlexUse<'a> {
    /// The modal file, relative to the workspace.
    pub modal: String,
    /// The scene's `modes` value: all, or a list of mode numbers.
    pub modes: mbd::scene::ModesSpec,
    /// false: the `flexibility = false` effect (rigid bodies of the same mass properties).
    pub flexible: bool,
    /// Some: integrate with the error-controlled implicit method (static modes).
    pub implicit: Option<Implicit>,
    /// The normal-modes body (its mass and interface positions place the bodies).
    pub body: &'a modes::ModalBody,
}

/// The structure: the scene of a case with the flexible bodies as given (a value; the
/// workspace writes it as `runs/NAME/scene.toml`, modal paths relative to the workspace).
pub trait Scenes: Sync {
    fn scene(&self, case: Case, flex: &FlexUse) -> mbd::scene::Scene;
}
