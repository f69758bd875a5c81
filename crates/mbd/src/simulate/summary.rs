//! What a run reports beside its rows: the latch events with their loads, and the run
//! summary (`summary.json`, docs/scene-file.md).

use super::Settings;
use crate::model::Model;

/// A discrete event of the run.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Event {
    pub time: f64,
    pub kind: String,
    pub joint: String,
    /// Largest reaction force magnitude at that joint (or, for a joint of a group between
    /// the same two bodies, the group's determinate total) over the following 0.1 s,
    /// sampled on the integrator's own steps (dense output, [`PEAK_SAMPLES`] per step),
    /// whatever the output step.
    pub peak_reaction: f64,
    /// The same for the reaction torque (with the locking torque of a kinematic latch).
    #[serde(default)]
    pub peak_torque: f64,
    /// Spring latch: the largest latch torque `|k (theta - angle) + c theta_dot|` over the
    /// window; 0 for a kinematic latch.
    #[serde(default)]
    pub peak_latch_torque: f64,
    /// Spring latch: the largest angle past the latch angle, degrees.
    #[serde(default)]
    pub peak_overshoot_deg: f64,
    /// Kinematic latch: the angular impulse of the plastic impact about the joint axis
    /// (the lock row's multiplier impulse, torque x time).
    #[serde(default)]
    pub lock_impulse: f64,
    /// Kinematic latch: kinetic energy lost in the plastic impact (added to
    /// `energy.dissipated`).
    #[serde(default)]
    pub energy_lost: f64,
    /// What the peaks refer to: the joint, or its group `J1+J2`.
    #[serde(default)]
    pub load_of: String,
    /// With `[outputs] stress`: per body, its largest face von Mises and core shear over
    /// the same window, on the integrator's steps.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stress: Vec<StressPeak>,
}

/// Dense-output samples per integrator step in an event's watch window.
pub const PEAK_SAMPLES: usize = 8;

/// The run summary (`summary.json`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    /// Jacobians formed (sdirk2, esdirk4): by differences, one evaluation per position
    /// and velocity each; structured, `jacobian_colours` evaluations with the constraint
    /// solution held (counted in `evaluations` as whole ones).
    #[serde(default)]
    pub jacobians: usize,
    /// How the Jacobians were formed: `"structured"`, `"structured-coordinates"`,
    /// `"differences"`, or empty (dopri5).
    #[serde(default)]
    pub jacobian: String,
    /// Evaluations per structured Jacobian (one per colour of the body graph, and one at
    /// the base state); 0 otherwise.
    #[serde(default)]
    pub jacobian_colours: usize,
    /// Per structured Jacobian, evaluations of a single flexible body's own terms (its
    /// inertia, elastic and gravity forces and mass factor), which take its modal
    /// columns through its interfaces (`mbd::jacobian`): one at the base state and one
    /// per interface direction, `O(n^2)` each, and one per modal coordinate and rate,
    /// `O(n)` each; not counted in `evaluations`. 0 when no body is reduced.
    #[serde(default)]
    pub jacobian_own_evaluations: usize,
    /// dopri5: the step bound the scene's highest elastic frequency sets (s), when it is
    /// below `max_step` (`simulate::stability`); 0 otherwise.
    #[serde(default)]
    pub explicit_step_limit: f64,
    /// What sets `explicit_step_limit` (the body and its frequency); empty without one.
    #[serde(default)]
    pub explicit_step_limit_source: String,
    /// LU factorisations of the implicit integrators' iteration matrix (0 for dopri5).
    #[serde(default)]
    pub factorizations: usize,
    pub wall_s: f64,
    pub redundant_constraints: Vec<String>,
    pub indeterminate_joints: Vec<String>,
    /// The reaction components (`JOINT.fx` ... `.jtz`) the redundant equations leave
    /// undetermined: reported NaN; the others of an indeterminate joint are numbers.
    #[serde(default)]
    pub indeterminate_components: Vec<String>,
    /// The same at the end of the run (the mask is rebuilt when the rank changes or a
    /// lock row becomes active, and world components follow the joint frames).
    #[serde(default)]
    pub indeterminate_components_final: Vec<String>,
    /// Largest `abs(Phi)` over every equation (joints, drivers, locks in effect),
    /// dependent ones left out of the solve included, at the output rows.
    pub max_constraint_violation: f64,
    pub events: Vec<Event>,
    pub effects_wall_s: std::collections::BTreeMap<String, f64>,
    pub integrator: String,
    pub baumgarte: crate::model::Baumgarte,
    pub energy_initial: f64,
    pub energy_final: f64,
    pub completed: bool,
    pub end_time: f64,
    /// Times at which the run-time rank check changed the set of independent equations,
    /// with the new number of redundant ones.
    pub rank_changes: Vec<(f64, usize)>,
    /// Evaluations whose constraint solve dropped an active equation that had become
    /// dependent since the last rank check (its multiplier 0 for that evaluation).
    #[serde(default)]
    pub dependent_row_solves: usize,
    /// Time of the last output row when the run was stopped early (Ctrl-C).
    pub stopped_at: Option<f64>,
    /// Per body of `[outputs] stress`: the run's peaks, over the output rows and, in the
    /// latch events' windows, every integrator step.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stress_peaks: Vec<StressPeak>,
}

/// A body's largest face-sheet von Mises stress and core shear over the run, with the
/// time and the element of each.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressPeak {
    pub body: String,
    pub face_vm: f64,
    pub face_time: f64,
    pub face_elem: u32,
    pub core_shear: f64,
    pub core_time: f64,
    pub core_elem: u32,
}

impl StressPeak {
    /// No peak yet, for `body`.
    pub fn zero(body: &str) -> Self {
        Self {
            body: body.to_string(),
            face_vm: 0.0,
            face_time: 0.0,
            face_elem: 0,
            core_shear: 0.0,
            core_time: 0.0,
            core_elem: 0,
        }
    }

    /// Takes the larger of each peak with `p` at time `t`.
    pub fn update(&mut self, p: &crate::flexible::stress::StressPeaks, t: f64) {
        if p.face_vm > self.face_vm {
            (self.face_vm, self.face_time, self.face_elem) = (p.face_vm, t, p.face_elem);
        }
        if p.core_shear > self.core_shear {
            (self.core_shear, self.core_time, self.core_elem) = (p.core_shear, t, p.core_elem);
        }
    }
}

/// The summary of a run before its first step: the start's redundancy and
/// indeterminacy, every count zero.
pub(super) fn new_summary(
    model: &Model,
    settings: &Settings,
    redundant: &[String],
    indeterminate_joints: &[usize],
    components: Vec<String>,
) -> Summary {
    Summary {
        steps: 0,
        rejected_steps: 0,
        evaluations: 0,
        jacobians: 0,
        factorizations: 0,
        wall_s: 0.0,
        redundant_constraints: redundant.to_vec(),
        indeterminate_joints: indeterminate_joints
            .iter()
            .map(|&j| model.joints[j].name.clone())
            .collect(),
        indeterminate_components: components,
        indeterminate_components_final: Vec::new(),
        max_constraint_violation: 0.0,
        events: Vec::new(),
        effects_wall_s: Default::default(),
        integrator: settings.integrator.clone(),
        jacobian: match (settings.integrator.as_str(), settings.structured_jacobian) {
            ("dopri5", _) => String::new(),
            (_, true) if settings.interface_reduction => "structured".into(),
            (_, true) => "structured-coordinates".into(),
            (_, false) => "differences".into(),
        },
        jacobian_colours: 0,
        jacobian_own_evaluations: 0,
        explicit_step_limit: 0.0,
        explicit_step_limit_source: String::new(),
        baumgarte: model.baumgarte,
        energy_initial: 0.0,
        energy_final: 0.0,
        completed: false,
        end_time: settings.end_time,
        rank_changes: Vec::new(),
        dependent_row_solves: 0,
        stopped_at: None,
        stress_peaks: model
            .flexible
            .iter()
            .filter(|f| f.stress.is_some())
            .map(|f| StressPeak::zero(&f.name))
            .collect(),
    }
}
