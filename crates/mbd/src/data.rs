//! The evaluation's data: the layout of the ODE vector y, a body's frame read from it,
//! and [`Workspace`], every buffer an evaluation writes (constraint rows, Jacobian,
//! forces, the Schur complement, multipliers), preallocated so an evaluation allocates
//! nothing. The stages (constraints in `joint`, forces in `force`, the dynamics in
//! `dae`, reactions and the rank test after them) read the model and write here; this
//! module imports none of them.

use crate::flexible::inertia::FlexWork;
use crate::flexible::FlexibleBody;
use crate::kinematics::rotation;
use crate::model::{BodyRef, Model};
use faer::dyn_stack::MemBuffer;
use faer::linalg::cholesky::llt;
use faer::{Mat, Par};
use nalgebra::{Vector3, Vector4};

/// Layout of the ODE vector y: per body r (3) and p (4), then every flexible body's
/// eta; then the generalised velocities in column order (per body v (3) and w_B (3),
/// then every flexible body's eta_dot); then the energy dissipated so far.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub bodies: usize,
    /// Total number of modal coordinates.
    pub modal: usize,
}

impl Layout {
    pub fn len(&self) -> usize {
        13 * self.bodies + 2 * self.modal + 1
    }
    /// Index in y of generalised velocity 0 (velocity column d is at `vel0() + d`).
    pub fn vel0(&self) -> usize {
        7 * self.bodies + self.modal
    }
    /// First position index of a flexible body's eta.
    pub fn eta(&self, fb: &FlexibleBody) -> usize {
        7 * self.bodies + fb.eta0
    }
    /// First index of a flexible body's eta_dot.
    pub fn eta_dot(&self, fb: &FlexibleBody) -> usize {
        self.vel0() + 6 * self.bodies + fb.eta0
    }
    /// A flexible body's (eta, eta_dot) in y.
    pub fn modal<'y>(&self, y: &'y [f64], fb: &FlexibleBody) -> (&'y [f64], &'y [f64]) {
        let n = fb.modes();
        let (e, ed) = (self.eta(fb), self.eta_dot(fb));
        (&y[e..e + n], &y[ed..ed + n])
    }
    pub fn is_empty(&self) -> bool {
        false
    }
    pub fn r(&self, b: usize) -> usize {
        7 * b
    }
    pub fn p(&self, b: usize) -> usize {
        7 * b + 3
    }
    pub fn v(&self, b: usize) -> usize {
        self.vel0() + 6 * b
    }
    pub fn w(&self, b: usize) -> usize {
        self.vel0() + 6 * b + 3
    }
    pub fn dissipated(&self) -> usize {
        13 * self.bodies + 2 * self.modal
    }
    pub fn view(&self, y: &[f64], b: BodyRef) -> BodyView {
        match b {
            BodyRef::Ground => BodyView::GROUND,
            BodyRef::Body(i) => {
                let p = Vector4::new(
                    y[self.p(i)],
                    y[self.p(i) + 1],
                    y[self.p(i) + 2],
                    y[self.p(i) + 3],
                );
                BodyView {
                    r: Vector3::new(y[self.r(i)], y[self.r(i) + 1], y[self.r(i) + 2]),
                    a: rotation(&(p / p.norm())),
                    v: Vector3::new(y[self.v(i)], y[self.v(i) + 1], y[self.v(i) + 2]),
                    w_b: Vector3::new(y[self.w(i)], y[self.w(i) + 1], y[self.w(i) + 2]),
                }
            }
        }
    }
}

/// The state of one body's frame: `A`, position, world velocity of its origin, body
/// angular velocity.
#[derive(Clone, Copy, Debug)]
pub struct BodyView {
    pub r: Vector3<f64>,
    pub a: nalgebra::Matrix3<f64>,
    pub v: Vector3<f64>,
    pub w_b: Vector3<f64>,
}

impl BodyView {
    pub const GROUND: Self = Self {
        r: Vector3::new(0.0, 0.0, 0.0),
        a: nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        v: Vector3::new(0.0, 0.0, 0.0),
        w_b: Vector3::new(0.0, 0.0, 0.0),
    };
}

/// Effects are timed on one evaluation in this many (`Workspace::timing`): reading the
/// clock around every effect of every evaluation cost 3% of a small model's run (the
/// bench-flex pendulum), the sampled estimate is within a few percent of it on any run
/// of more than a few hundred evaluations.
pub const TIMING_STRIDE: u64 = 8;

/// Preallocated buffers of one evaluation.
pub struct Workspace {
    pub layout: Layout,
    /// Constraint rows (all joints, then kinematic latch locks).
    pub rows: usize,
    pub phi: Vec<f64>,
    /// Explicit time derivative of each row (drivers).
    pub phi_t: Vec<f64>,
    pub gamma: Vec<f64>,
    /// Phi_q, rows x 6 nb.
    pub phi_q: Mat<f64>,
    /// Generalised applied force `tau` (the paper's Q of A9; `q` is the coordinates
    /// there): per body the force in W and the torque in B, then every modal force.
    pub tau: Vec<f64>,
    /// M^-1 Phi_q^T on the active rows.
    pub minv_phit: Mat<f64>,
    /// The active rows of `phi_q` as columns (n x rows), on their bodies' DOFs.
    pub phi_rows: Mat<f64>,
    pub schur: Mat<f64>,
    pub rhs: Mat<f64>,
    /// The Schur complement column-major (leading dimension m) and its right-hand side.
    pub schur_small: Vec<f64>,
    pub rhs_small: Vec<f64>,
    /// Which active rows the last dense Schur factor dropped as dependent
    /// (`dense::cholesky_dropping_in_place`), and in how many evaluations one was.
    pub schur_dropped: Vec<bool>,
    pub dropped_solves: usize,
    /// The active rows' Gram matrix in the rank test's metric (`Phi_q D^2 Phi_q^T`, D the
    /// rank scale, per DOF in `rank_weight` = D^2), formed only when the Schur factor
    /// meets a near-zero pivot, to decide which row is dependent.
    pub gram_small: Vec<f64>,
    pub rank_weight: Vec<f64>,
    /// The sparse Schur complement's analysis of the active rows (many rows, few
    /// couplings: `sparse_schur`), and whether the last solve factored it.
    pub(crate) sparse_schur: Option<crate::sparse_schur::SparseSchur>,
    pub(crate) schur_in_sparse: bool,
    /// Per joint friction element: the applied and the next [torque, force] of the
    /// evaluation's friction passes (`force::friction::resolve`).
    pub friction_loads: Vec<[[f64; 2]; 2]>,
    /// One stress row of the largest stress table (`[outputs] stress`; empty without).
    pub stress_row: Vec<f64>,
    /// The acceleration-level right-hand side `gamma - 2 alpha Phi_dot - beta^2 Phi` of
    /// each active row (in solve order), for the refinement.
    pub gamma_hat: Vec<f64>,
    /// Multipliers of every row (zero for inactive or dependent rows).
    pub lambda: Vec<f64>,
    /// The (at most two) bodies each row touches, `usize::MAX` for ground.
    pub row_bodies: Vec<[usize; 2]>,
    /// Per body, every row touching it (`row_bodies` inverted): the products with
    /// `Phi_q^T` and the zeroing of `Phi_q` visit these blocks only, O(rows) not
    /// O(rows x DOFs).
    pub body_rows: Vec<Vec<usize>>,
    pub(crate) stack: MemBuffer,
    /// Accumulated wall time per force element and for the constraint solve.
    pub effect_time: Vec<f64>,
    pub constraint_time: f64,
    /// Whether effects are timed (`summary.effects_wall_s`): on every
    /// [`TIMING_STRIDE`]-th evaluation, each sample counted that many times.
    pub timing: bool,
    /// Evaluations until the next timed one, and whether the current one is timed.
    until_sample: u64,
    sampled: bool,
    /// Per flexible body: its factored mass matrix.
    pub flex: Vec<FlexWork>,
    /// Index in `effect_time` of the flexible bodies' inertia and elastic terms.
    pub flex_time: usize,
    /// Why the last failed evaluation failed.
    pub failure: Option<String>,
    /// Generalised forces added to every evaluation's applied forces (the input columns
    /// of `linearize::state_space`); empty, and never read, otherwise.
    pub applied: Vec<f64>,
}

impl Workspace {
    /// Starts an evaluation: whether its effects are timed this time.
    pub(crate) fn begin_evaluation(&mut self) {
        self.sampled = self.timing && self.until_sample == 0;
        self.until_sample = self
            .until_sample
            .checked_sub(1)
            .unwrap_or(TIMING_STRIDE - 1);
    }

    /// The start of a timed effect, on sampled evaluations.
    pub(crate) fn timer(&self) -> Option<std::time::Instant> {
        self.sampled.then(std::time::Instant::now)
    }

    /// The time since `t0` counted for every evaluation its sample stands for.
    pub(crate) fn timed(&self, t0: std::time::Instant) -> f64 {
        t0.elapsed().as_secs_f64() * TIMING_STRIDE as f64
    }

    pub fn new(model: &Model) -> Self {
        let layout = Layout {
            bodies: model.bodies.len(),
            modal: model.modal_dofs,
        };
        let n = model.dofs();
        let locks = model
            .latches
            .iter()
            .filter(|l| matches!(l.kind, crate::model::LatchKind::Kinematic))
            .count();
        let rows = model.rows + locks;
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            rows.max(1),
            Par::Seq,
            Default::default(),
        )
        .or(llt::solve::solve_in_place_scratch::<f64>(
            rows.max(1),
            1,
            Par::Seq,
        ));
        Self {
            layout,
            rows,
            phi: vec![0.0; rows],
            phi_t: vec![0.0; rows],
            gamma: vec![0.0; rows],
            phi_q: Mat::zeros(rows, n),
            tau: vec![0.0; n],
            minv_phit: Mat::zeros(n, rows),
            phi_rows: Mat::zeros(n, rows),
            schur: Mat::zeros(rows, rows),
            rhs: Mat::zeros(rows, 1),
            schur_small: vec![0.0; rows * rows],
            rhs_small: vec![0.0; rows],
            schur_dropped: vec![false; rows],
            dropped_solves: 0,
            gram_small: vec![0.0; rows * rows],
            friction_loads: vec![
                [[0.0; 2]; 2];
                model
                    .forces
                    .iter()
                    .filter(|f| matches!(f, crate::model::ForceElement::Friction { .. }))
                    .count()
            ],
            stress_row: vec![
                0.0;
                model
                    .flexible
                    .iter()
                    .filter_map(|f| f.stress.as_ref().map(|s| s.row))
                    .max()
                    .unwrap_or(0)
            ],
            sparse_schur: None,
            schur_in_sparse: false,
            rank_weight: model.rank_scale().into_iter().map(|d| d * d).collect(),
            gamma_hat: vec![0.0; rows],
            lambda: vec![0.0; rows],
            row_bodies: row_bodies(model, rows),
            body_rows: body_rows(model, &row_bodies(model, rows)),
            stack: MemBuffer::new(req),
            effect_time: vec![0.0; model.forces.len() + 2],
            constraint_time: 0.0,
            timing: false,
            until_sample: 0,
            sampled: false,
            flex: model.flexible.iter().map(FlexWork::new).collect(),
            flex_time: model.forces.len() + 1,
            failure: None,
            applied: Vec::new(),
        }
    }
}

/// Per body, the rows whose `row_bodies` name it.
fn body_rows(model: &Model, row_bodies: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); model.bodies.len()];
    for (r, bodies) in row_bodies.iter().enumerate() {
        for &b in bodies.iter().filter(|&&b| b != usize::MAX) {
            if out[b].last() != Some(&r) {
                out[b].push(r);
            }
        }
    }
    out
}

/// The (at most two) bodies each constraint row touches (`usize::MAX` for ground).
pub(crate) fn row_bodies(model: &Model, rows: usize) -> Vec<[usize; 2]> {
    let id = |b: BodyRef| match b {
        BodyRef::Body(i) => i,
        BodyRef::Ground => usize::MAX,
    };
    let mut out = vec![[usize::MAX; 2]; rows];
    for j in &model.joints {
        for r in j.row0..j.row0 + j.rows() {
            out[r] = [id(j.m1.body), id(j.m2.body)];
        }
    }
    let mut r = model.rows;
    for latch in &model.latches {
        if latch.kind == crate::model::LatchKind::Kinematic {
            let j = &model.joints[latch.joint];
            out[r] = [id(j.m1.body), id(j.m2.body)];
            r += 1;
        }
    }
    out
}
