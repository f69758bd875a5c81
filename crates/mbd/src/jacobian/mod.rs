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

mod interface;

use crate::dae::{derivative, frozen_derivative, solve_with_schur_factor, Workspace};
use crate::model::{BodyRef, ForceElement, Model};
use crate::state::State;
use faer::Mat;
use interface::{InterfaceReduction, Probe};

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
    /// Per body: what its frozen evaluations perturb (its coordinates, or for a flexible
    /// body reduced through its interfaces its frame coordinates and interface
    /// directions: `interface`).
    probes: Vec<Vec<Probe>>,
    /// Per body: its interface reduction, where one applies.
    reductions: Vec<Option<InterfaceReduction>>,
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
    /// A column's held-solution partials: `da_lambda` (generalised velocities) and `dc`
    /// (active rows).
    da: Vec<f64>,
    dc: Vec<f64>,
    /// Every column's `(da_lambda, dc)` of the last Jacobian (`held_partials`).
    partials: Mat<f64>,
    near: Vec<bool>,
    /// Frozen evaluations over all Jacobians (the full ones are counted by the caller).
    pub frozen_evaluations: usize,
    /// Evaluations of single flexible bodies' own terms over all Jacobians (`interface`:
    /// per reduced body and Jacobian one at the base state and one per probe, each an
    /// `O(n^2)` force evaluation and a mass factor, and one per modal coordinate and
    /// rate, `O(n)` each).
    pub own_evaluations: usize,
}

impl StructuredJacobian {
    /// The Jacobian with every flexible body's modal columns taken through its interfaces
    /// where that takes fewer evaluations (`interface`).
    pub fn new(model: &Model) -> Self {
        Self::with_interface_reduction(model, true)
    }

    /// `reduce = false`: every coordinate of every body differenced on its own (what
    /// `new` did before the interface reduction; for comparisons).
    pub fn with_interface_reduction(model: &Model, reduce: bool) -> Self {
        let ws = Workspace::new(model);
        let (n, rows, bodies) = (ws.layout.len(), ws.rows, model.bodies.len());
        let neighbours = neighbours(model);
        let columns: Vec<Vec<usize>> = (0..bodies).map(|b| body_columns(model, &ws, b)).collect();
        let units = units(model, &ws);
        let reductions: Vec<Option<InterfaceReduction>> = (0..bodies)
            .map(|b| {
                reduce
                    .then(|| InterfaceReduction::new(model, ws.layout, b, &units, rows))
                    .flatten()
            })
            .collect();
        let probes: Vec<Vec<Probe>> = (0..bodies)
            .map(|b| match &reductions[b] {
                Some(r) => r.probes(ws.layout),
                None => columns[b].iter().map(|&c| Probe::Coordinate(c)).collect(),
            })
            .collect();
        let groups = colour(&neighbours, &probes);
        Self {
            neighbours,
            groups,
            columns,
            probes,
            reductions,
            units,
            ws,
            y: vec![0.0; n],
            dy: vec![0.0; n],
            dy_base: vec![0.0; n],
            res: vec![0.0; rows],
            res_base: vec![0.0; rows],
            lambda0: vec![0.0; rows],
            step: vec![0.0; bodies],
            da: vec![0.0; model.dofs()],
            dc: vec![0.0; rows],
            partials: Mat::zeros(model.dofs() + rows, n),
            near: vec![false; bodies],
            frozen_evaluations: 0,
            own_evaluations: 0,
        }
    }

    /// Frozen evaluations per Jacobian: one per colour, and one at the base state.
    pub fn colours(&self) -> usize {
        1 + self
            .groups
            .iter()
            .map(|g| g.iter().map(|&b| self.probes[b].len()).max().unwrap_or(0))
            .sum::<usize>()
    }

    /// The last Jacobian's held-solution partials, column c for coordinate c of y: the
    /// generalised velocities' `da_lambda`, then the active rows' `dc` (in solve order;
    /// rows beyond `n_active` zero). Columns of the energy quadrature are zero.
    pub fn held_partials(&self) -> &Mat<f64> {
        &self.partials
    }

    /// Evaluations of single flexible bodies' own terms per Jacobian (`interface`).
    pub fn own_evaluations_per_jacobian(&self) -> usize {
        self.reductions
            .iter()
            .flatten()
            .map(|r| r.own_evaluations())
            .sum()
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
        self.y.copy_from_slice(y);
        if !self.frozen_at_probes(model, st, t, f0, ws) {
            return false;
        }
        std::mem::swap(&mut self.dy, &mut self.dy_base);
        std::mem::swap(&mut self.res, &mut self.res_base);
        for b in 0..self.reductions.len() {
            let Some(r) = self.reductions[b].as_mut() else {
                continue;
            };
            let units = &self.units;
            let step = |c: usize| DIFFERENCE_STEP * y[c].abs().max(units[c]);
            let ok = r.prepare(model, &self.ws, y, &mut self.y, step);
            self.own_evaluations += r.own_evaluations();
            if !ok {
                ws.failure = r.failure.take();
                return false;
            }
        }
        jac.fill(0.0);
        self.partials.fill(0.0);
        for g in 0..self.groups.len() {
            let widest = self.groups[g].iter().map(|&b| self.probes[b].len()).max();
            for k in 0..widest.unwrap_or(0) {
                self.perturb_group(model, ws.layout, (g, k), y);
                if !self.frozen_at_probes(model, st, t, f0, ws) {
                    return false;
                }
                for i in 0..self.groups[g].len() {
                    if !self.probe_columns(model, st, (self.groups[g][i], k), ws, jac) {
                        return false;
                    }
                }
            }
        }
        self.modal_columns(model, st, ws, jac);
        true
    }

    /// `self.y` = y with probe k of every body of group g applied (steps in `self.step`).
    fn perturb_group(
        &mut self,
        model: &Model,
        l: crate::dae::Layout,
        (g, k): (usize, usize),
        y: &[f64],
    ) {
        self.y.copy_from_slice(y);
        for &b in &self.groups[g] {
            match self.probes[b].get(k) {
                Some(&Probe::Coordinate(c)) => {
                    self.step[b] = self.step_of(y, c);
                    self.y[c] += self.step[b];
                }
                Some(&Probe::Interface { rates, i }) => {
                    let r = self.reductions[b].as_ref().expect("a reduced body");
                    self.step[b] = r.perturb(model, l, rates, i, &mut self.y, DIFFERENCE_STEP);
                }
                None => {}
            }
        }
    }

    /// The frozen evaluation at `self.y` into `dy`, `res`; false (with `ws.failure`) if
    /// it broke down.
    fn frozen_at_probes(
        &mut self,
        model: &Model,
        st: &State,
        t: f64,
        f0: &[f64],
        ws: &mut Workspace,
    ) -> bool {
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
        }
        ok
    }

    /// What the frozen evaluation of probe k says about body b: its column (a
    /// coordinate), or an interface direction's partials kept for `modal_columns`.
    fn probe_columns(
        &mut self,
        model: &Model,
        st: &State,
        (b, k): (usize, usize),
        ws: &mut Workspace,
        jac: &mut Mat<f64>,
    ) -> bool {
        let Some(&probe) = self.probes[b].get(k) else {
            return true;
        };
        self.partials_from_differences(model, st, b, ws);
        match probe {
            Probe::Coordinate(c) => {
                // The position rates of body b depend on its own coordinates.
                let h = self.step[b];
                for &i in self.columns[b].iter().filter(|&&i| i < ws.layout.vel0()) {
                    jac[(i, c)] = (self.dy[i] - self.dy_base[i]) / h;
                }
                self.project(model, st, (b, c), ws, jac);
            }
            Probe::Interface { rates, i } => {
                let r = self.reductions[b].as_mut().expect("a reduced body");
                let at = (&self.y[..], self.step[b]);
                if !r.store_probe(model, ws.layout, (rates, i), at, &self.da, &self.dc) {
                    ws.failure = r.failure.take();
                    return false;
                }
            }
        }
        true
    }

    /// The modal columns of the reduced bodies from their probes (`interface`): the
    /// position rates `eta' = eta_dot` exactly, the rest projected as any column.
    fn modal_columns(&mut self, model: &Model, st: &State, ws: &mut Workspace, jac: &mut Mat<f64>) {
        let l = ws.layout;
        for b in 0..self.reductions.len() {
            let Some(f) = model.bodies[b].flex else {
                continue;
            };
            if self.reductions[b].is_none() {
                continue;
            }
            let fb = &model.flexible[f];
            for rates in [false, true] {
                for a in 0..fb.modes() {
                    self.da.iter_mut().for_each(|v| *v = 0.0);
                    self.dc.iter_mut().for_each(|v| *v = 0.0);
                    let r = self.reductions[b].as_ref().expect("a reduced body");
                    r.modal_partials(model, rates, a, &mut self.da, &mut self.dc);
                    let c = if rates {
                        l.eta_dot(fb) + a
                    } else {
                        l.eta(fb) + a
                    };
                    if rates {
                        jac[(l.eta(fb) + a, c)] = 1.0;
                    }
                    self.project(model, st, (b, c), ws, jac);
                }
            }
        }
    }

    /// `da_lambda` on body b's neighbourhood and `dc` on its rows from the frozen
    /// evaluation in `dy`, `res` (step `self.step[b]`) into `self.da`, `self.dc`.
    fn partials_from_differences(&mut self, model: &Model, st: &State, b: usize, ws: &Workspace) {
        let (vel0, h, m) = (ws.layout.vel0(), self.step[b], st.n_active);
        self.da.iter_mut().for_each(|v| *v = 0.0);
        for &x in &self.neighbours[b] {
            let (rigid, modal) = model.body_dofs(x);
            for d in rigid.chain(modal) {
                self.da[d] = (self.dy[vel0 + d] - self.dy_base[vel0 + d]) / h;
            }
        }
        for (r, &row) in st.active[..m].iter().enumerate() {
            self.dc[r] = if ws.row_bodies[row].contains(&b) {
                (self.res[r] - self.res_base[r]) / h
            } else {
                0.0
            };
        }
        self.dc[m..].iter_mut().for_each(|v| *v = 0.0);
    }

    /// Column c (a coordinate of body b, or a modal one of a reduced body) of the
    /// velocity rows from its held-solution partials `self.da`, `self.dc`:
    /// `S dlambda = Phi_q da_lambda + dc`, `da = da_lambda - M^-1 Phi_q^T dlambda`.
    fn project(
        &mut self,
        model: &Model,
        st: &State,
        (b, c): (usize, usize),
        ws: &mut Workspace,
        jac: &mut Mat<f64>,
    ) {
        let (vel0, m) = (ws.layout.vel0(), st.n_active);
        let nv = self.da.len();
        let kept = self.partials.col_as_slice_mut(c);
        kept[..nv].copy_from_slice(&self.da);
        kept[nv..nv + m].copy_from_slice(&self.dc[..m]);
        for &x in &self.neighbours[b] {
            self.near[x] = true;
        }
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
                s += self.dc[r];
            }
            ws.rhs_small[r] = s;
        }
        if m > 0 {
            solve_with_schur_factor(ws, m);
        }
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
fn colour<T>(neighbours: &[Vec<usize>], probes: &[Vec<T>]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..neighbours.len()).collect();
    order.sort_by_key(|&b| std::cmp::Reverse(probes[b].len()));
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
