//! The Jacobian `df/dy` of the equations of motion for the implicit integrators, by
//! their structure instead of `n + 1` full evaluations.
//!
//! The accelerations solve `[M Phi_q^T; Phi_q 0] [a; lambda] = [Q; gamma_hat]`. With the
//! solution `(a0, lambda0)` at y held, the remaining dependence on the state is local
//! (`dae::frozen_derivative`): `a_lambda = M^-1 (Q - Phi_q^T lambda0)` of a body moves
//! only with its own coordinates and those of the bodies it shares a joint or a force
//! element with (its neighbours), the residual `c = Phi_q a0 - gamma_hat` of a row only
//! with its two bodies. Differentiating the solve (the implicit function theorem),
//!
//! ```text
//! S dlambda = Phi_q da_lambda + dc,       S = Phi_q M^-1 Phi_q^T (factored already)
//! da        = da_lambda - (M^-1 Phi_q^T) dlambda
//! ```
//!
//! so a column needs `da_lambda` and `dc` on its body's neighbourhood only, then one solve
//! with the evaluation's Schur factor and one product with its `M^-1 Phi_q^T`. Bodies
//! with no neighbour in common touch disjoint parts of `(a_lambda, c)`, so one frozen
//! evaluation perturbs the k-th coordinate of each of them at once (Curtis, Powell and
//! Reid's column grouping, *IMA J. Appl. Math.* 13, 1974, on the body graph): the
//! Jacobian costs one frozen evaluation per colour, `sum over groups of the largest
//! body's coordinate count`, instead of one full evaluation per coordinate. The position
//! rates `q' = G(q) v` of a body depend on its own coordinates only.
//!
//! The partial derivatives are forward differences (step `sqrt(eps) max(|y_c|, 1)`): the
//! result agrees with the differences of the full derivative to
//! about `cond(S) sqrt(eps)` of a column (the partial derivatives of a stiff body's
//! `a_lambda` are large, and the constraint forces cancel most of them: 2e-6 of the column's
//! scale in the worst column of `crates/mbd/tests/jacobian.rs`, far inside what the simplified Newton
//! iteration tolerates), except where a load depends on the solution itself (geometric
//! stiffening's acceleration and interface states, joint friction's normal loads), which
//! is evaluated at the held solution. The energy quadrature's row is left zero (nothing
//! depends on it; its Newton increments then follow the positions' and velocities').

use crate::dae::{derivative, frozen_derivative, solve_with_schur_factor, Workspace};
use crate::model::{BodyRef, ForceElement, Model};
use crate::state::State;
use faer::Mat;

/// The relative difference step, `sqrt(eps)`, on `max(|y_c|, unit_c)`: a coordinate near
/// zero (a position on an axis, a modal coordinate) is stepped by 1.5e-8 of its unit,
/// which keeps the roundoff of the difference near `sqrt(eps)` of the column (a step
/// proportional to a tiny `|y_c|` lets it grow as `eps / |y_c|`) and its truncation
/// `h f''/2` at `sqrt(eps)` of the scale on which the equations are nonlinear.
const DIFFERENCE_STEP: f64 = 1.49e-8;

/// The body graph's colouring and the frozen evaluations' scratch (allocated once).
pub struct StructuredJacobian {
    /// Per body: itself and the bodies it shares a joint or a force element with, sorted.
    neighbours: Vec<Vec<usize>>,
    /// Bodies perturbed together: no two share a neighbour.
    groups: Vec<Vec<usize>>,
    /// Per body: its coordinates in y (positions, then velocities).
    columns: Vec<Vec<usize>>,
    /// Per coordinate of y: the unit its difference step is relative to ([`unit`]).
    units: Vec<f64>,
    ws: Workspace,
    y: Vec<f64>,
    dy: Vec<f64>,
    dy_base: Vec<f64>,
    res: Vec<f64>,
    res_base: Vec<f64>,
    lambda0: Vec<f64>,
    step: Vec<f64>,
    da: Vec<f64>,
    near: Vec<bool>,
    /// Frozen evaluations over all Jacobians (the full ones are counted by the caller).
    pub frozen_evaluations: usize,
}

impl StructuredJacobian {
    pub fn new(model: &Model) -> Self {
        let ws = Workspace::new(model);
        let (n, rows, bodies) = (ws.layout.len(), ws.rows, model.bodies.len());
        let neighbours = neighbours(model);
        let columns: Vec<Vec<usize>> = (0..bodies).map(|b| body_columns(model, &ws, b)).collect();
        let groups = colour(&neighbours, &columns);
        Self {
            neighbours,
            groups,
            columns,
            units: units(model, &ws),
            ws,
            y: vec![0.0; n],
            dy: vec![0.0; n],
            dy_base: vec![0.0; n],
            res: vec![0.0; rows],
            res_base: vec![0.0; rows],
            lambda0: vec![0.0; rows],
            step: vec![0.0; bodies],
            da: vec![0.0; model.dofs()],
            near: vec![false; bodies],
            frozen_evaluations: 0,
        }
    }

    /// Frozen evaluations per Jacobian: one per colour, and one at the base state.
    pub fn colours(&self) -> usize {
        1 + self
            .groups
            .iter()
            .map(|g| g.iter().map(|&b| self.columns[b].len()).max().unwrap_or(0))
            .sum::<usize>()
    }

    /// The difference step of coordinate `c` at `y`: `DIFFERENCE_STEP max(|y_c|, unit_c)`.
    /// A column's roundoff is about `eps A / step` for terms of size A.
    pub fn step_of(&self, y: &[f64], c: usize) -> f64 {
        DIFFERENCE_STEP * y[c].abs().max(self.units[c])
    }

    /// `jac = df/dy` at `(t, y)` (every entry written) and `f0 = f(t, y)`, with `ws` left
    /// holding that evaluation. False if an evaluation broke down (`ws.failure`).
    pub fn evaluate(
        &mut self,
        model: &Model,
        st: &State,
        (t, y): (f64, &[f64]),
        f0: &mut [f64],
        ws: &mut Workspace,
        jac: &mut Mat<f64>,
    ) -> bool {
        if !derivative(model, st, t, y, f0, ws) {
            return false;
        }
        self.lambda0.copy_from_slice(&ws.lambda);
        let ok = frozen_derivative(
            model,
            st,
            t,
            y,
            f0,
            &self.lambda0,
            &mut self.dy_base,
            &mut self.res_base,
            &mut self.ws,
        );
        self.frozen_evaluations += 1;
        if !ok {
            ws.failure = self.ws.failure.take();
            return false;
        }
        jac.fill(0.0);
        for g in 0..self.groups.len() {
            let widest = self.groups[g].iter().map(|&b| self.columns[b].len()).max();
            for k in 0..widest.unwrap_or(0) {
                self.y.copy_from_slice(y);
                for &b in &self.groups[g] {
                    if let Some(&c) = self.columns[b].get(k) {
                        self.step[b] = DIFFERENCE_STEP * y[c].abs().max(self.units[c]);
                        self.y[c] += self.step[b];
                    }
                }
                let ok = frozen_derivative(
                    model,
                    st,
                    t,
                    &self.y,
                    f0,
                    &self.lambda0,
                    &mut self.dy,
                    &mut self.res,
                    &mut self.ws,
                );
                self.frozen_evaluations += 1;
                if !ok {
                    ws.failure = self.ws.failure.take();
                    return false;
                }
                for i in 0..self.groups[g].len() {
                    let b = self.groups[g][i];
                    if let Some(&c) = self.columns[b].get(k) {
                        self.column(model, st, (b, c), ws, jac);
                    }
                }
            }
        }
        true
    }

    /// Column c (a coordinate of body b) from the frozen evaluation in `dy`, `res`.
    fn column(
        &mut self,
        model: &Model,
        st: &State,
        (b, c): (usize, usize),
        ws: &mut Workspace,
        jac: &mut Mat<f64>,
    ) {
        let (l, h, m) = (ws.layout, self.step[b], st.n_active);
        let vel0 = l.vel0();
        for &x in &self.neighbours[b] {
            self.near[x] = true;
        }
        // The position rates of body b, and da_lambda on its neighbourhood.
        for &i in self.columns[b].iter().filter(|&&i| i < vel0) {
            jac[(i, c)] = (self.dy[i] - self.dy_base[i]) / h;
        }
        self.da.iter_mut().for_each(|v| *v = 0.0);
        for &x in &self.neighbours[b] {
            let (rigid, modal) = model.body_dofs(x);
            for d in rigid.chain(modal) {
                self.da[d] = (self.dy[vel0 + d] - self.dy_base[vel0 + d]) / h;
            }
        }
        // S dlambda = Phi_q da_lambda + dc.
        for (r, &row) in st.active[..m].iter().enumerate() {
            let bodies = ws.row_bodies[row];
            let mut s = 0.0;
            if !(m <= crate::dae::SMALL_SCHUR && ws.schur_dropped[r]) {
                let pr = ws.phi_rows.col_as_slice(r);
                for &x in bodies.iter().filter(|&&x| x != usize::MAX && self.near[x]) {
                    let (rigid, modal) = model.body_dofs(x);
                    for d in rigid.chain(modal) {
                        s += pr[d] * self.da[d];
                    }
                }
                if bodies.contains(&b) {
                    s += (self.res[r] - self.res_base[r]) / h;
                }
            }
            ws.rhs_small[r] = s;
        }
        if m > 0 {
            solve_with_schur_factor(ws, m);
        }
        // da = da_lambda - M^-1 Phi_q^T dlambda.
        for (r, &row) in st.active[..m].iter().enumerate() {
            let dl = ws.rhs_small[r];
            let xr = ws.minv_phit.col_as_slice(r);
            for &x in ws.row_bodies[row].iter().filter(|&&x| x != usize::MAX) {
                let (rigid, modal) = model.body_dofs(x);
                for d in rigid.chain(modal) {
                    self.da[d] -= xr[d] * dl;
                }
            }
        }
        for (d, v) in self.da.iter().enumerate() {
            jac[(vel0 + d, c)] = *v;
        }
        for &x in &self.neighbours[b] {
            self.near[x] = false;
        }
    }
}

/// Per body: itself and every body it shares a joint (with its latches and friction) or
/// a force element with.
fn neighbours(model: &Model) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = (0..model.bodies.len()).map(|b| vec![b]).collect();
    let mut link = |a: BodyRef, b: BodyRef| {
        if let (BodyRef::Body(a), BodyRef::Body(b)) = (a, b) {
            if !out[a].contains(&b) {
                out[a].push(b);
                out[b].push(a);
            }
        }
    };
    for j in &model.joints {
        link(j.m1.body, j.m2.body);
    }
    for fe in &model.forces {
        if let ForceElement::Tsda { m1, m2, .. } = fe {
            link(m1.body, m2.body);
        }
        // Cables end on ground; rotational springs and friction act on a joint's bodies.
    }
    out.iter_mut().for_each(|n| n.sort_unstable());
    out
}

/// Body b's coordinates in y: position r, Euler parameters, modal coordinates; then its
/// velocities and modal rates.
fn body_columns(model: &Model, ws: &Workspace, b: usize) -> Vec<usize> {
    let l = ws.layout;
    let mut cols: Vec<usize> = (l.r(b)..l.r(b) + 7).collect();
    let flexible = model.bodies[b].flex.map(|f| &model.flexible[f]);
    if let Some(fb) = flexible {
        cols.extend(l.eta(fb)..l.eta(fb) + fb.modes());
    }
    cols.extend(l.v(b)..l.v(b) + 6);
    if let Some(fb) = flexible {
        cols.extend(l.eta_dot(fb)..l.eta_dot(fb) + fb.modes());
    }
    cols
}

/// The scale on which the equations are nonlinear in each coordinate of y: 1 for
/// positions, Euler parameters and rigid velocities (lengths and angles of order one in
/// the model's units), and for a modal coordinate and its rate the amplitude that deflects
/// the body by its own size, `size / reach_a` (a light body's mass-normalised modes reach
/// far per unit amplitude: 1 would be a deflection of many body lengths).
fn units(model: &Model, ws: &Workspace) -> Vec<f64> {
    let l = ws.layout;
    let mut u = vec![1.0; l.len()];
    for fb in &model.flexible {
        for a in 0..fb.modes() {
            let unit = if fb.reach[a] > 0.0 && fb.size > 0.0 {
                (fb.size / fb.reach[a]).min(1.0)
            } else {
                1.0
            };
            u[l.eta(fb) + a] = unit;
            u[l.eta_dot(fb) + a] = unit;
        }
    }
    u
}

/// Greedy colouring, widest bodies first: a body joins the first group none of whose
/// members shares a neighbour with it (distance 3 or more in the body graph).
fn colour(neighbours: &[Vec<usize>], columns: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..neighbours.len()).collect();
    order.sort_by_key(|&b| std::cmp::Reverse(columns[b].len()));
    let apart = |a: usize, b: usize| !neighbours[a].iter().any(|x| neighbours[b].contains(x));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for b in order {
        match groups.iter_mut().find(|g| g.iter().all(|&o| apart(o, b))) {
            Some(g) => g.push(b),
            None => groups.push(vec![b]),
        }
    }
    groups
}
