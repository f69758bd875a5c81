//! A flexible body's modal columns through its interfaces: `2 rho` frozen evaluations
//! instead of `2 n`, where `rho <= 6 x (interfaces in use)` and n is its mode count.
//!
//! Everything outside the body's own terms sees its modal coordinates only through the
//! interface nodes that carry a marker (joints, force elements, and through the joints
//! latches, locks, friction and rotational springs): a marker at interface k moves with
//! `(Phi_t eta, Phi_r eta)` of that node (`joint::marker`), its rates with the same maps
//! of `eta_dot`. With `P` those maps stacked (`6 K x n` for K interfaces in use) and the
//! body's own terms `g(eta, eta_dot)` (inertia, gravity, stiffness, damping, velocity
//! and gravity load states; `dae::add_flexible_body_forces`), the held-solution partials
//! of [`super`] split as
//!
//! ```text
//! d(a_lambda, c)/d eta = B + W P,      B = M^-1 (dg/d eta - dM/d eta a_lambda)  (own rows)
//! ```
//!
//! In the scaled coordinates `xi_a = eta_a / u_a` (the difference steps' units) let Q be
//! an orthonormal basis (`n x rho`) of the row space of `P U`: then `W P = Wq Q^T U^-1`
//! with `Wq = (partials - B) U Q`, the frozen evaluations along the rho directions
//! `U Q[:, i]`, less their own-term share. B itself comes from differences of the body's
//! own terms alone, with everything else held, not of the whole scene: per column the
//! mode-mode contractions step by one column of the invariants (`O(n)`), the forces and
//! (for a modal coordinate, not a rate) the mass factor follow in `O(n)`. The same holds
//! for `eta_dot`.
//! A body whose geometric stiffening takes its loads from the solution (acceleration or
//! interface states) is not reduced (those loads tie the body's own terms to the
//! solution), nor one with `rho >= n` (nothing to gain).

use crate::dae::{
    add_flexible_body_forces, add_flexible_gravity, add_prepared_body_forces, from_body_axes,
    to_body_axes, Layout, Workspace,
};
use crate::flexible::inertia::{FlexWork, ModalContractions};
use crate::flexible::FlexibleBody;
use crate::model::{BodyRef, ForceElement, Marker, Model};
use faer::Mat;

/// What one frozen evaluation perturbs of a body: a coordinate of y, or the i-th
/// interface direction of its modal coordinates (`rates`: of its modal rates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Probe {
    Coordinate(usize),
    Interface { rates: bool, i: usize },
}

/// One flexible body's interface directions, its own terms' partials and the probes'.
pub(super) struct InterfaceReduction {
    pub body: usize,
    flex: usize,
    /// Q: orthonormal basis (`n x rho`) of the interface maps' row space in `xi`.
    basis: Mat<f64>,
    /// `u_a`, the unit of modal coordinate a (and of its rate).
    units: Vec<f64>,
    /// The body's generalised forces at the base state less its own terms, with the
    /// multipliers held (`6 + n`: force in W, torque in B, modal).
    held: Vec<f64>,
    terms: Vec<f64>,
    fw: FlexWork,
    /// The mode-mode contractions at the base state (each own-term difference steps
    /// them by one column).
    base_terms: ModalContractions,
    base: Vec<f64>,
    /// B: the own accelerations' partials, `(6 + n) x 2n` (eta, then eta_dot).
    own: Mat<f64>,
    /// The probes' partials less their own share (`2 rho` columns, positions' first):
    /// `da` over the generalised velocities, `dc` over the active rows.
    probe_da: Mat<f64>,
    probe_dc: Mat<f64>,
    /// Why the last call that returned false failed (the mass matrix at the state).
    pub failure: Option<String>,
}

/// Marker-carrying interfaces of body b: every marker of a joint or force element.
fn interfaces_in_use(model: &Model, b: usize) -> Vec<usize> {
    let mut markers: Vec<&Marker> = Vec::new();
    for j in &model.joints {
        markers.extend([&j.m1, &j.m2]);
    }
    for fe in &model.forces {
        match fe {
            ForceElement::Tsda { m1, m2, .. } => markers.extend([m1, m2]),
            ForceElement::Cable { m, .. } => markers.push(m),
            // Rotational springs and friction act through their joint's markers.
            ForceElement::Rsda { .. } | ForceElement::Friction { .. } => {}
        }
    }
    let mut out: Vec<usize> = markers
        .iter()
        .filter(|m| m.body == BodyRef::Body(b))
        .filter_map(|m| m.interface)
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// Q of the module docs: the left singular vectors of `(P U)^T` above `1e-12` of the
/// largest singular value.
fn interface_basis(fb: &FlexibleBody, interfaces: &[usize], units: &[f64]) -> Mat<f64> {
    let n = fb.modes();
    if interfaces.is_empty() {
        return Mat::zeros(n, 0);
    }
    let pt = Mat::from_fn(n, 6 * interfaces.len(), |a, r| {
        let ifc = &fb.interfaces[interfaces[r / 6]];
        let map = if r % 6 < 3 { &ifc.phi_t } else { &ifc.phi_r };
        map[a][r % 3] * units[a]
    });
    let Ok(svd) = pt.thin_svd() else {
        // No decomposition: every direction kept (the identity is a basis).
        return Mat::identity(n, n);
    };
    let s = svd.S().column_vector();
    let top = (0..s.nrows()).fold(0.0f64, |m, i| m.max(s[i]));
    let keep: Vec<usize> = (0..s.nrows()).filter(|&i| s[i] > 1e-12 * top).collect();
    Mat::from_fn(n, keep.len(), |a, i| svd.U()[(a, keep[i])])
}

impl InterfaceReduction {
    /// The reduction of body b, `None` where it does not apply (module docs). `units`
    /// are the difference steps' units of every coordinate of y.
    pub fn new(model: &Model, l: Layout, b: usize, units: &[f64], rows: usize) -> Option<Self> {
        let flex = model.bodies[b].flex?;
        let fb = &model.flexible[flex];
        if fb.geometric.as_ref().is_some_and(|g| g.needs_solution()) {
            return None;
        }
        let n = fb.modes();
        let units: Vec<f64> = units[l.eta(fb)..l.eta(fb) + n].to_vec();
        let basis = interface_basis(fb, &interfaces_in_use(model, b), &units);
        let rho = basis.ncols();
        if rho >= n {
            return None;
        }
        Some(Self {
            body: b,
            flex,
            basis,
            units,
            held: vec![0.0; 6 + n],
            terms: vec![0.0; 6 + n],
            fw: FlexWork::new(fb),
            base_terms: ModalContractions::new(fb),
            base: vec![0.0; 6 + n],
            own: Mat::zeros(6 + n, 2 * n),
            probe_da: Mat::zeros(model.dofs(), 2 * rho),
            probe_dc: Mat::zeros(rows, 2 * rho),
            failure: None,
        })
    }

    /// The body's frozen-evaluation probes: its frame coordinates one by one (positions,
    /// Euler parameters, velocities, angular velocities), then the interface directions.
    pub fn probes(&self, l: Layout) -> Vec<Probe> {
        let b = self.body;
        let mut out: Vec<Probe> = (l.r(b)..l.r(b) + 7).map(Probe::Coordinate).collect();
        out.extend((0..self.rho()).map(|i| Probe::Interface { rates: false, i }));
        out.extend((l.v(b)..l.v(b) + 6).map(Probe::Coordinate));
        out.extend((0..self.rho()).map(|i| Probe::Interface { rates: true, i }));
        out
    }

    pub fn rho(&self) -> usize {
        self.basis.ncols()
    }

    /// The body's own-term evaluations per Jacobian: one at the base state, one per
    /// modal coordinate and rate, one per probe.
    pub fn own_evaluations(&self) -> usize {
        1 + self.own.ncols() + 2 * self.rho()
    }

    fn fb<'m>(&self, model: &'m Model) -> &'m FlexibleBody {
        &model.flexible[self.flex]
    }

    /// The body's own terms `g(y)` into `self.terms`, its `M(eta)` factored; false if
    /// that is not positive definite. `step`: y is the base state with modal coordinate
    /// c (`rates`: its rate) stepped by h, so the contractions follow from the base's in
    /// `O(n)`, and a rate leaves `M` (and its factor) as it was.
    fn own_terms(
        &mut self,
        model: &Model,
        l: Layout,
        y: &[f64],
        step: Option<(usize, f64, bool)>,
    ) -> bool {
        let fb = &model.flexible[self.flex];
        self.terms.iter_mut().for_each(|v| *v = 0.0);
        let (frame, modal) = self.terms.split_at_mut(6);
        if let Some(g) = model.gravity {
            add_flexible_gravity(fb, l, &g, y, frame, modal);
        }
        match step {
            None => {
                add_flexible_body_forces(model, fb, l, y, &mut self.fw, frame, modal);
            }
            Some((c, h, rates)) => {
                self.fw.terms.copy_from(&self.base_terms);
                self.fw.terms.step_coordinate(fb, c, h, rates);
                self.fw.prepare_from_terms(fb, l.modal(y, fb).0);
                add_prepared_body_forces(model, fb, l, y, &mut self.fw, frame, modal);
                if rates {
                    return true;
                }
            }
        }
        self.fw.factor(fb)
    }

    /// `a = M(eta)^-1 (held + g(y))` of the body into `self.fw.rhs` (v in W, w in B,
    /// modal); false if `M` is not positive definite. `step` as for `own_terms`.
    fn own_accelerations(
        &mut self,
        model: &Model,
        l: Layout,
        y: &[f64],
        step: Option<(usize, f64, bool)>,
    ) -> bool {
        if !self.own_terms(model, l, y, step) {
            let fb = &model.flexible[self.flex];
            self.failure = Some(fb.indefinite_mass_reason(l.modal(y, fb).0));
            return false;
        }
        self.solve_own();
        true
    }

    /// `M^-1 (held + terms)` with the factor in `fw` into `fw.rhs`.
    fn solve_own(&mut self) {
        for (r, (h, t)) in self
            .fw
            .rhs
            .iter_mut()
            .zip(self.held.iter().zip(&self.terms))
        {
            *r = h + t;
        }
        let a = self.fw.rotation;
        to_body_axes(&a, &mut self.fw.rhs);
        self.fw.solve_rhs();
        from_body_axes(&a, &mut self.fw.rhs);
    }

    /// At the base state y, with `ws` holding its frozen evaluation: the held forces and
    /// B (differences of the own terms with the steps `step(c)`). `yp` is scratch of
    /// y's length. False if a mass matrix is not positive definite.
    pub fn prepare(
        &mut self,
        model: &Model,
        ws: &Workspace,
        y: &[f64],
        yp: &mut [f64],
        step: impl Fn(usize) -> f64,
    ) -> bool {
        let l = ws.layout;
        let b = self.body;
        let (rigid, modal) = model.body_dofs(b);
        for (i, d) in rigid.chain(modal).enumerate() {
            let mut s = ws.tau[d];
            for &row in &ws.body_rows[b] {
                s -= ws.phi_q[(row, d)] * ws.lambda[row];
            }
            self.held[i] = s;
        }
        // The own terms at y, taken out of the held forces.
        if !self.own_terms(model, l, y, None) {
            let fb = &model.flexible[self.flex];
            self.failure = Some(fb.indefinite_mass_reason(l.modal(y, fb).0));
            return false;
        }
        self.held
            .iter_mut()
            .zip(&self.terms)
            .for_each(|(h, g)| *h -= g);
        self.solve_own();
        self.base.copy_from_slice(&self.fw.rhs);
        self.base_terms.copy_from(&self.fw.terms);
        let fb = self.fb(model);
        let (n, e, ed) = (fb.modes(), l.eta(fb), l.eta_dot(fb));
        yp.copy_from_slice(y);
        // The rates first: they keep the base state's factor of M.
        for col in (n..2 * n).chain(0..n) {
            let (a, rates) = (col % n, col >= n);
            let c = if rates { ed + a } else { e + a };
            let h = step(c);
            yp[c] = y[c] + h;
            let ok = self.own_accelerations(model, l, yp, Some((a, h, rates)));
            yp[c] = y[c];
            if !ok {
                return false;
            }
            for (i, (a, a0)) in self.fw.rhs.iter().zip(&self.base).enumerate() {
                self.own[(i, col)] = (a - a0) / h;
            }
        }
        true
    }

    /// Steps `y` (holding the base state's modal block) along probe direction i:
    /// `h U Q[:, i]` with `h = diff_step max(|xi . Q[:, i]|, 1)`. Returns h.
    pub fn perturb(
        &self,
        model: &Model,
        l: Layout,
        rates: bool,
        i: usize,
        y: &mut [f64],
        diff_step: f64,
    ) -> f64 {
        let fb = self.fb(model);
        let c0 = if rates { l.eta_dot(fb) } else { l.eta(fb) };
        let q = self.basis.col(i);
        let along = (0..fb.modes())
            .map(|a| y[c0 + a] / self.units[a] * q[a])
            .sum::<f64>();
        let h = diff_step * along.abs().max(1.0);
        for a in 0..fb.modes() {
            y[c0 + a] += h * self.units[a] * q[a];
        }
        h
    }

    /// Keeps probe i's partials `(da, dc)` (from the frozen evaluation at `y`, step h)
    /// less their own share: the own accelerations' difference over the same step, not
    /// `B U Q[:, i]`, so the curvature of the own terms along the direction (M(eta)'s
    /// change times a stiff mode's force: 1e-5 of a column at the probe step) cancels
    /// with the probe's. False if the mass matrix at y is not positive definite.
    #[allow(clippy::too_many_arguments)]
    pub fn store_probe(
        &mut self,
        model: &Model,
        l: Layout,
        (rates, i): (bool, usize),
        (y, h): (&[f64], f64),
        da: &[f64],
        dc: &[f64],
    ) -> bool {
        let p = if rates { self.rho() + i } else { i };
        if !self.own_accelerations(model, l, y, None) {
            return false;
        }
        for (d, v) in da.iter().enumerate() {
            self.probe_da[(d, p)] = *v;
        }
        for (r, v) in dc.iter().enumerate().take(self.probe_dc.nrows()) {
            self.probe_dc[(r, p)] = *v;
        }
        let (rigid, modal) = model.body_dofs(self.body);
        for (row, d) in rigid.chain(modal).enumerate() {
            self.probe_da[(d, p)] -= (self.fw.rhs[row] - self.base[row]) / h;
        }
        true
    }

    /// The held-solution partials of modal coordinate a (`rates`: of its rate) into
    /// `da` (generalised velocities) and `dc` (active rows), both zero on entry:
    /// `B e_a + Wq Q[a, :]^T / u_a`.
    pub fn modal_partials(
        &self,
        model: &Model,
        rates: bool,
        a: usize,
        da: &mut [f64],
        dc: &mut [f64],
    ) {
        let n = self.fb(model).modes();
        let (rho, off) = (self.rho(), if rates { n } else { 0 });
        for i in 0..rho {
            let coef = self.basis[(a, i)] / self.units[a];
            let p = if rates { rho + i } else { i };
            let (pda, pdc) = (self.probe_da.col_as_slice(p), self.probe_dc.col_as_slice(p));
            da.iter_mut().zip(pda).for_each(|(x, v)| *x += coef * v);
            dc.iter_mut().zip(pdc).for_each(|(x, v)| *x += coef * v);
        }
        let (rigid, modal) = model.body_dofs(self.body);
        for (row, d) in rigid.chain(modal).enumerate() {
            da[d] += self.own[(row, off + a)];
        }
    }
}
