//! Geometric stiffening (`[effects] geometric_stiffening`): the membrane stress that the
//! frame's motion puts in a flexible body stiffens its modes. The `.modal` file holds the
//! modal geometric stiffness `K_G,j` of twelve reference load states
//! (`modal::INERTIA_LOAD_STATES`, computed by `modes::geometric`); at amplitudes
//!
//! ```text
//! c = [a_O - g; alpha; wx^2, wy^2, wz^2, wx wy, wy wz, wz wx]      (body axes)
//! Q_eta -= (sum_j c_j K_G,j) eta
//! ```
//!
//! with `a_O = A^T r_ddot` the body origin's acceleration, `alpha = w_dot` and `w` the
//! frame's (Wallrapp's SID first-order terms; Shabana, *Dynamics of Multibody Systems*,
//! 3rd ed., sec. 6.10). This is the term whose absence makes the linear floating frame
//! wrong for spinning bodies: the centrifugal softening of the quadratic-velocity forces
//! without the centrifugal tension that compensates it (Kane, Ryan and Banerjee, *J.
//! Guidance* 10, 1987). The velocity states are known from the state; the acceleration
//! states need the accelerations being solved for, so an evaluation solves once with
//! `a_O = alpha = 0` and, if the body has acceleration states, adds their term from that
//! solve's accelerations and solves again (`dae::derivative`): the one-pass error is the
//! stiffening of the acceleration change, second order in the prestress.
//!
//! A body file's `interface_forces` adds six states per listed interface, unit loads at
//! the interface node (`modes::geometric`). Their amplitudes are the interface's load in
//! body axes, `W = (A^T F, M)` about the interface node: the force elements' loads there
//! (recorded as they are applied) and the reactions of the joints and locked latches
//! attached there, `W = -sum_r lambda_r w_r` over their rows r (`w_r` the row's gradient
//! at the interface, `joint::marker::interface_wrench`), known after the first solve like
//! the acceleration states. Joint friction, which follows the reactions, is not in it.

use nalgebra::Vector3;

/// The modal geometric stiffness of one body on its active modes.
#[derive(Clone, Debug)]
pub struct GeometricStiffening {
    /// Active modes n.
    pub n: usize,
    /// `k[(j * n + a) * n + b]`: load state j's entry (a, b), the active modes' block;
    /// the [`STATES`] inertia states, then six per loaded interface.
    pub k: Vec<f64>,
    /// Whether the acceleration states (0-5) are non-zero (else the second solve is
    /// skipped).
    pub acceleration_states: bool,
    /// The interfaces with load states (indices in `FlexibleBody::interfaces`), in the
    /// order of their states.
    pub loaded: Vec<usize>,
}

/// Number of inertia load states.
pub const STATES: usize = 12;

impl GeometricStiffening {
    /// The block of the active modes `idx` (0-based file indices) of the file's matrices;
    /// `interfaces` names the body's interfaces, which its interface states must be.
    pub fn new(
        file: &modal::GeometricStiffness,
        idx: &[usize],
        interfaces: &[String],
    ) -> Result<Self, String> {
        let mut loaded = Vec::new();
        for (name, first) in file.loaded_interfaces() {
            let Some(i) = interfaces.iter().position(|f| f == name) else {
                return Err(format!("the geometric stiffness has load states of interface \"{name}\", which the file does not have"));
            };
            let want = modal::INTERFACE_LOAD_COMPONENTS.map(|c| format!("{name}.{c}"));
            if file.states[first..first + 6] != want {
                return Err(format!(
                    "the geometric stiffness's states {first}.. are not {want:?}"
                ));
            }
            loaded.push(i);
        }
        let states = STATES + 6 * loaded.len();
        if file.states.len() != states || file.matrices.len() != states * file.modes * file.modes {
            return Err(format!(
                "the geometric stiffness has {} states and {} values, not {states} states of {} modes",
                file.states.len(),
                file.matrices.len(),
                file.modes
            ));
        }
        let (p, n) = (file.modes, idx.len());
        let mut k = vec![0.0; states * n * n];
        for j in 0..states {
            let m = file.matrix(j);
            for (a, &fa) in idx.iter().enumerate() {
                for (b, &fb) in idx.iter().enumerate() {
                    k[(j * n + a) * n + b] = m[fa * p + fb];
                }
            }
        }
        let acceleration_states = k[..6 * n * n].iter().any(|v| *v != 0.0);
        Ok(Self {
            n,
            k,
            acceleration_states,
            loaded,
        })
    }

    /// Whether the amplitudes of some states come from the accelerations and reactions
    /// being solved for (then the constraint solve runs twice).
    pub fn needs_solution(&self) -> bool {
        self.acceleration_states || !self.loaded.is_empty()
    }

    /// `q_eta -= sum_j c_j K_G,j eta` over the inertia states `states` (allocation-free).
    pub fn add_forces(
        &self,
        c: &[f64; STATES],
        states: std::ops::Range<usize>,
        eta: &[f64],
        q_eta: &mut [f64],
    ) {
        for j in states {
            self.add_state(j, c[j], eta, q_eta);
        }
    }

    /// `q_eta -= sum_q W_q K_G,(l, q) eta` of the loaded interfaces' loads `loads`
    /// (indexed by interface, body axes: force, then moment).
    pub fn add_interface_forces(&self, loads: &[[f64; 6]], eta: &[f64], q_eta: &mut [f64]) {
        for (l, &i) in self.loaded.iter().enumerate() {
            for q in 0..6 {
                self.add_state(STATES + 6 * l + q, loads[i][q], eta, q_eta);
            }
        }
    }

    fn add_state(&self, j: usize, c: f64, eta: &[f64], q_eta: &mut [f64]) {
        if c == 0.0 {
            return;
        }
        let n = self.n;
        let kj = &self.k[j * n * n..(j + 1) * n * n];
        for (a, q) in q_eta.iter_mut().enumerate() {
            let row = &kj[a * n..(a + 1) * n];
            *q -= c * row.iter().zip(eta).map(|(k, e)| k * e).sum::<f64>();
        }
    }
}

/// The amplitudes of the load states: `a_O - g` and `alpha` (body axes), then the
/// products of `w`.
pub fn amplitudes(
    a_o: &Vector3<f64>,
    g_b: &Vector3<f64>,
    alpha: &Vector3<f64>,
    w: &Vector3<f64>,
) -> [f64; STATES] {
    let d = a_o - g_b;
    [
        d.x,
        d.y,
        d.z,
        alpha.x,
        alpha.y,
        alpha.z,
        w.x * w.x,
        w.y * w.y,
        w.z * w.z,
        w.x * w.y,
        w.y * w.z,
        w.z * w.x,
    ]
}
