//! The ODE of one run as the integrator sees it ([`System`]): the model and the discrete
//! state are fixed over a step, the workspace is the evaluation's scratch, and the
//! structured Jacobian ([`crate::jacobian`]) replaces the integrator's differences when
//! the run has one.

use crate::dae;
use crate::data::Workspace;
use crate::integrate::System;
use crate::jacobian::StructuredJacobian;
use crate::model::Model;
use crate::state::State;

pub(super) struct Sys<'a> {
    pub model: &'a Model,
    pub state: &'a State,
    pub ws: &'a mut Workspace,
    pub jacobian: Option<&'a mut StructuredJacobian>,
}

impl Sys<'_> {
    /// y = (positions, velocities, dissipated energy): the positions' rates are the
    /// velocities through the Euler-parameter map, the dissipated energy a quadrature.
    pub fn second_order_of(ws: &Workspace) -> Option<(usize, usize)> {
        let l = &ws.layout;
        Some((l.vel0(), l.dissipated() - l.vel0()))
    }
}

impl System for Sys<'_> {
    fn dim(&self) -> usize {
        self.ws.layout.len()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool {
        dae::derivative(self.model, self.state, t, y, dy, self.ws)
    }
    fn second_order(&self) -> Option<(usize, usize)> {
        Self::second_order_of(self.ws)
    }
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        f0: &mut [f64],
        jac: &mut faer::Mat<f64>,
    ) -> Option<Result<usize, ()>> {
        let sj = self.jacobian.as_deref_mut()?;
        let before = sj.frozen_evaluations;
        if !sj.evaluate(self.model, self.state, (t, y), f0, self.ws, jac) {
            return Some(Err(()));
        }
        Some(Ok(1 + sj.frozen_evaluations - before))
    }
}
