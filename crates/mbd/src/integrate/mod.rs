//! Time integrators behind one interface: a step from (t, y) with dense output over it.
//!
//! - [`dopri5`]: Dormand-Prince 5(4), adaptive (error per component
//!   `atol + rtol |y|`), FSAL, 4th-order dense output (Hairer, Norsett & Wanner,
//!   *Solving ODEs I*, II.5 and II.6).
//! - [`sdirk`]: singly diagonally implicit Runge-Kutta from a Butcher tableau: SDIRK2, a
//!   2-stage L-stable method of order 2 (Alexander 1977), and ESDIRK4, Kennedy &
//!   Carpenter's ESDIRK4(3)6L[2]SA (order 4, L-stable, embedded order 3); fixed step
//!   `h = max_step` or error-controlled, simplified Newton with a kept Jacobian (the
//!   system's own or forward differences), reduced to the velocity unknowns: for stiff scenes (stiff latches,
//!   high-frequency static modes) where the explicit method's stability limit, not
//!   accuracy, would set the step. Dense output: cubic Hermite.

pub mod dopri5;
pub mod sdirk;

/// The right-hand side `y' = f(t, y)`; returns false if it cannot be evaluated.
pub trait System {
    fn dim(&self) -> usize;
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool;
    /// A second-order structure `y = (q, v, x)`, returned as `(nq, nv)`: `q' = G(q) v`
    /// with G varying slowly (kinematic rates), `v' = a(q, v)`, and trailing quadratures
    /// x (`x' = c(q, v)`, nothing depends on x). The implicit integrator then solves its
    /// Newton systems on the nv velocity unknowns. `None`: a general first-order system.
    fn second_order(&self) -> Option<(usize, usize)> {
        None
    }
    /// `jac = df/dy` at (t, y) (every entry written) and `f0 = f(t, y)`, when the system
    /// has a cheaper way than forward differences of `rhs`: `Some(Ok(evaluations))` with
    /// the evaluations it took in `rhs`-equivalents, `Some(Err(()))` if an evaluation
    /// failed, `None` to let the integrator difference `rhs` (the default).
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _f0: &mut [f64],
        _jac: &mut faer::Mat<f64>,
    ) -> Option<Result<usize, ()>> {
        None
    }
}

/// A completed step with its dense output.
pub trait Step {
    fn t0(&self) -> f64;
    fn t1(&self) -> f64;
    /// The state at `t` in [t0, t1].
    fn interpolate(&self, t: f64, out: &mut [f64]);
    fn y1(&self) -> &[f64];
}

/// Integrator statistics.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Stats {
    pub steps: usize,
    pub rejected_steps: usize,
    pub evaluations: usize,
    pub jacobians: usize,
    /// LU factorisations of the implicit integrators' iteration matrix (a new Jacobian
    /// or a new step size).
    pub factorizations: usize,
}

/// Why a step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    StepTooSmall(f64),
    Evaluation(f64),
    Newton(f64),
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::StepTooSmall(t) => write!(f, "step size underflow at t = {t}: the scene is too stiff for this integrator or its tolerance (try integrator = \"sdirk2\" or \"esdirk4\")"),
            Self::Evaluation(t) => write!(f, "the equations of motion could not be solved at t = {t}"),
            Self::Newton(t) => write!(f, "Newton iteration of the implicit step did not converge at t = {t}; reduce max_step"),
        }
    }
}
