//! The run's discrete state beside the ODE vector y (which the integrator owns): which
//! constraint rows are in the solve, which latches have engaged, the joint angles'
//! unwrapping references. It changes only between steps (events, rank checks); an
//! evaluation reads it. The model is immutable, the scratch data is in `data`.

use crate::model::Model;

#[derive(Clone, Debug)]
pub struct State {
    /// Rows used in the solve (independent, active), the first `n_active` entries.
    pub active: Vec<usize>,
    pub n_active: usize,
    /// Latches that have engaged (a kinematic one adds its lock row).
    pub lock_on: Vec<bool>,
    /// Unwrapped joint angles from the last accepted step (RSDA, latches, output).
    pub angle_ref: Vec<f64>,
}

impl State {
    /// Every joint row active, no latch engaged, angles unwrapped from 0.
    pub fn new(model: &Model) -> Self {
        let locks = model
            .latches
            .iter()
            .filter(|l| l.kind == crate::model::LatchKind::Kinematic)
            .count();
        Self {
            active: (0..model.rows + locks).collect(),
            n_active: model.rows,
            lock_on: vec![false; model.latches.len()],
            angle_ref: vec![0.0; model.joints.len()],
        }
    }

    /// The active rows.
    pub fn active(&self) -> &[usize] {
        &self.active[..self.n_active]
    }
}
