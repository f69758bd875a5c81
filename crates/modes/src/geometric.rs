//! The modal geometric stiffness of a body's reference load states (`[geometric_stiffness]`
//! in the body file): what the first-order terms of Wallrapp's standard input data carry
//! (Wallrapp, "Standardization of flexible body modeling in multibody system codes",
//! *Mech. Struct. Mach.* 22, 1994; Shabana, *Dynamics of Multibody Systems*, 3rd ed.,
//! sec. 6.10), for a floating frame whose motion loads the body by inertia.
//!
//! A material point at `s` (body axes) of a frame moving with origin acceleration `a_O`,
//! angular acceleration `alpha` and angular velocity `w` accelerates by
//! `a_O + alpha x s + w x (w x s)`: linear in the twelve amplitudes
//! `c = [a_O - g; alpha; wx^2, wy^2, wz^2, wx wy, wy wz, wz wx]`
//! (`modal::INERTIA_LOAD_STATES`). Load state j is the body under the inertia load
//! `f_j = -M a_j` of the acceleration field `a_j` of unit amplitude j, held at its
//! interfaces (the support its constraint modes already assume): `K_II u_I = f_I`,
//! `u_B = 0`. Its centroid membrane resultants `N_j` (`fem::stress::membrane_resultants`)
//! give the shell's geometric stiffness `K_G(N_j)` (`fem::assembly::assemble_geometric`),
//! and the body file stores its projection on the final modes,
//!
//! ```text
//! K_G,j = Phi^T K_G(N_j) Phi        (p x p, symmetric)
//! ```
//!
//! The stresses are linear in the loads, so a run's stiffening at amplitudes c is
//! `sum_j c_j K_G,j` (`mbd::flexible::geometric`).
//!
//! **Interface loads** (`interface_forces = ["C", ...]`): a joint's reaction prestresses
//! the body too (a column under an axial load, a tie rod between two joints), and held
//! at every interface the inertia states cannot see it. The listed interfaces L are then
//! released: every state holds only the others H (the first interface when L is all of
//! them), and six more states per loaded interface are its unit loads (force along and
//! moment about each body axis at the interface node). In the condensed interface space
//! (`static_modes::Condensation`, `Khat = K_BB + K_BI Psi`) a load `f` gives
//!
//! ```text
//! u = u_held + [Psi; I] x,    Khat_LL x = f_L + (Psi^T f_I)_L
//! ```
//!
//! with `u_held` the response held at every interface (zero for the unit interface
//! loads). A run's amplitudes of these states are the interface's current load in body
//! axes (joint reactions from the multipliers, force elements). With H a single
//! interface the support is statically determinate and the stress of inertia plus
//! interface loads is exact: H's reaction is what the body's equilibrium leaves.

use crate::space::BodySpace;
use crate::static_modes::{Condensation, SubEigen};
use crate::{ModesError, Result};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, Mat, Par};
use fem::assembly::{assemble_geometric, SystemMatrices};
use fem::eigen::LltFactor;
use modal::{GeometricStiffness, INERTIA_LOAD_STATES, INTERFACE_LOAD_COMPONENTS};
use rayon::prelude::*;

/// The body's stiffness blocks and `K_II`'s factor, what the static solves need.
pub struct Stiffness<'a, 'f> {
    pub factor: &'a LltFactor<'f>,
    pub k_ib: &'a Mat<f64>,
    pub k_bb: &'a Mat<f64>,
}

/// The support of the load states with interface loads: the loaded interfaces (indices
/// in `space.interfaces`), the B DOFs released (`free`, indices in `space.b`) and the
/// condensed stiffness on them.
struct Released {
    loaded: Vec<usize>,
    held: Vec<usize>,
    free: Vec<usize>,
    cond: Condensation,
    sub: SubEigen,
}

impl Released {
    /// The support for the interfaces `names`: the others held, or the first one when
    /// `names` lists every interface.
    fn new(space: &BodySpace, k: &Stiffness<'_, '_>, names: &[String], ctx: &str) -> Result<Self> {
        let key = format!("{ctx}: geometric_stiffness.interface_forces");
        let mut loaded = Vec::with_capacity(names.len());
        for name in names {
            let Some(i) = space.interfaces.iter().position(|f| &f.name == name) else {
                let known: Vec<&str> = space.interfaces.iter().map(|f| f.name.as_str()).collect();
                return Err(ModesError::input(
                    key,
                    format!(
                        "unknown interface \"{name}\" (interfaces: {})",
                        known.join(", ")
                    ),
                ));
            };
            if loaded.contains(&i) {
                return Err(ModesError::input(
                    key,
                    format!("\"{name}\" is listed twice"),
                ));
            }
            loaded.push(i);
        }
        let mut held: Vec<usize> = (0..space.interfaces.len())
            .filter(|i| !loaded.contains(i))
            .collect();
        if held.is_empty() {
            held.push(loaded[0]);
        }
        let free: Vec<usize> = space
            .interfaces
            .iter()
            .enumerate()
            .filter(|(i, _)| !held.contains(i))
            .flat_map(|(_, f)| f.dofs.iter().flatten())
            .filter_map(|&d| space.part[d].err())
            .collect();
        let cond = Condensation::new(k.factor, k.k_ib, k.k_bb);
        let sub = cond.sub_eigen(&free);
        if !sub.null().is_empty() {
            let names: Vec<&str> = held
                .iter()
                .map(|&i| space.interfaces[i].name.as_str())
                .collect();
            return Err(ModesError::input(
                key,
                format!("held at {} only, the body can still move as a rigid body: leave an interface that holds all six DOFs out of the list", names.join(", ")),
            ));
        }
        Ok(Self {
            loaded,
            held,
            free,
            cond,
            sub,
        })
    }

    /// `[Psi; I] x` of the released DOFs' solve `Khat_LL x = g`.
    fn response(&self, space: &BodySpace, g: &[f64]) -> Vec<f64> {
        let x = self.sub.solve(g);
        let mut u_b = vec![0.0; space.b.len()];
        for (r, &kb) in self.free.iter().enumerate() {
            u_b[kb] = x[r];
        }
        self.cond.expand(space, &u_b)
    }

    /// The support's name, for the file.
    fn describe(&self, space: &BodySpace) -> String {
        let names = |v: &[usize]| -> String {
            v.iter()
                .map(|&i| space.interfaces[i].name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "held: {}; loaded: {}",
            names(&self.held),
            names(&self.loaded)
        )
    }
}

/// The centrifugal acceleration of space DOF `(x, q)` (its point and component) in load
/// state `j` (6-11) at unit amplitude: `e_i x_k + e_k x_i` for the product `wi wk`,
/// `e_i x_i - x` for the square `wi^2`; none on the rotation DOFs. (States 0-5, the
/// translations `t_k` and the rotations `e_k x x`, are the space's rigid motions.)
fn centrifugal(j: usize, x: [f64; 3], q: usize) -> f64 {
    if q >= 3 {
        return 0.0;
    }
    let unit = |a: usize, b: usize| f64::from(u8::from(a == b));
    if j < 9 {
        let i = j - 6;
        unit(q, i) * x[i] - x[q]
    } else {
        let (i, k) = [(0, 1), (1, 2), (2, 0)][j - 9];
        unit(q, i) * x[k] + unit(q, k) * x[i]
    }
}

/// The displacements of the body held at its interfaces under every inertia load state
/// (space DOFs x 12), and the inertia loads themselves.
fn held_displacements(space: &BodySpace, factor: &LltFactor<'_>) -> (Mat<f64>, Mat<f64>) {
    let states = INERTIA_LOAD_STATES.len();
    let rigid = space.rigid_motions();
    let a = Mat::<f64>::from_fn(space.n, states, |d, j| {
        if j < 6 {
            return rigid[(d, j)];
        }
        let (x, q) = space.sites[d];
        centrifugal(j, x, q)
    });
    let mut f = Mat::<f64>::zeros(space.n, states);
    sparse_dense_matmul(
        f.as_mut(),
        Accum::Replace,
        space.m.as_ref(),
        a.as_ref(),
        -1.0,
        Par::Seq,
    );
    let mut u_i = Mat::<f64>::from_fn(space.i.len(), states, |ki, j| f[(space.i[ki], j)]);
    factor.solve_block(u_i.as_mut());
    let mut u = Mat::<f64>::zeros(space.n, states);
    for (ki, &d) in space.i.iter().enumerate() {
        for j in 0..states {
            u[(d, j)] = u_i[(ki, j)];
        }
    }
    (u, f)
}

/// Every load state's displacements (space DOFs x states): the inertia states, released
/// at the loaded interfaces if any, then the loaded interfaces' unit loads.
fn load_state_displacements(
    space: &BodySpace,
    factor: &LltFactor<'_>,
    released: Option<&Released>,
) -> Mat<f64> {
    let (held, f) = held_displacements(space, factor);
    let Some(rel) = released else { return held };
    let inertia = INERTIA_LOAD_STATES.len();
    let mut u = Mat::<f64>::zeros(space.n, inertia + 6 * rel.loaded.len());
    for j in 0..inertia {
        // The condensed load on the released DOFs: f_B + Psi^T f_I.
        let g: Vec<f64> = rel
            .free
            .iter()
            .map(|&kb| {
                let interior: f64 = space
                    .i
                    .iter()
                    .enumerate()
                    .map(|(ki, &d)| rel.cond.psi[(ki, kb)] * f[(d, j)])
                    .sum();
                f[(space.b[kb], j)] + interior
            })
            .collect();
        let du = rel.response(space, &g);
        for d in 0..space.n {
            u[(d, j)] = held[(d, j)] + du[d];
        }
    }
    for (l, &i) in rel.loaded.iter().enumerate() {
        for (q, dof) in space.interfaces[i].dofs.iter().enumerate() {
            // A DOF the model holds, or one of the held interface's: its load goes
            // straight into the support and stresses nothing.
            let Some(r) = dof
                .and_then(|d| space.part[d].err())
                .and_then(|kb| rel.free.iter().position(|&f| f == kb))
            else {
                continue;
            };
            let mut g = vec![0.0; rel.free.len()];
            g[r] = 1.0;
            let du = rel.response(space, &g);
            for d in 0..space.n {
                u[(d, inertia + 6 * l + q)] = du[d];
            }
        }
    }
    u
}

/// `K_G,j = Phi^T K_G(N_j) Phi` of every load state (the inertia states, then six per
/// interface of `interface_forces`), with `phi` the final modes on the model's free DOFs
/// (`sys.dofs`). `ctx` labels errors.
pub fn load_states(
    model: &fem::Model,
    sys: &SystemMatrices,
    space: &BodySpace,
    stiffness: &Stiffness<'_, '_>,
    interface_forces: &[String],
    phi: &Mat<f64>,
    ctx: &str,
) -> Result<GeometricStiffness> {
    let released = (!interface_forces.is_empty())
        .then(|| Released::new(space, stiffness, interface_forces, ctx))
        .transpose()?;
    let u = space.to_model(&load_state_displacements(
        space,
        stiffness.factor,
        released.as_ref(),
    ));
    let mut states: Vec<String> = INERTIA_LOAD_STATES.iter().map(|s| s.to_string()).collect();
    if let Some(rel) = &released {
        for &i in &rel.loaded {
            let name = &space.interfaces[i].name;
            states.extend(
                INTERFACE_LOAD_COMPONENTS
                    .iter()
                    .map(|c| format!("{name}.{c}")),
            );
        }
    }
    let p = phi.ncols();
    let per_state: Vec<Vec<f64>> = (0..states.len())
        .into_par_iter()
        .map(|j| project(model, sys, &u, j, phi))
        .collect();
    Ok(GeometricStiffness {
        states,
        support: released.map_or("interfaces held".into(), |r| r.describe(space)),
        modes: p,
        matrices: per_state.concat(),
    })
}

/// `Phi^T K_G(N) Phi` (row-major, symmetrised) of the membrane resultants N of column j
/// of the model-DOF displacements `u`.
fn project(
    model: &fem::Model,
    sys: &SystemMatrices,
    u: &Mat<f64>,
    j: usize,
    phi: &Mat<f64>,
) -> Vec<f64> {
    let p = phi.ncols();
    let mut nodal = vec![0.0; 6 * model.mesh.nodes.len()];
    for (g, e) in sys.dofs.equation.iter().enumerate() {
        if let Some(e) = e {
            nodal[g] = u[(*e, j)];
        }
    }
    let n = fem::stress::membrane_resultants(model, &nodal);
    let kg = assemble_geometric(model, &n);
    let mut kphi = Mat::<f64>::zeros(phi.nrows(), p);
    sparse_dense_matmul(
        kphi.as_mut(),
        Accum::Replace,
        kg.as_ref(),
        phi.as_ref(),
        1.0,
        Par::Seq,
    );
    let g = phi.transpose() * &kphi;
    let mut out = vec![0.0; p * p];
    for a in 0..p {
        for b in 0..p {
            // Symmetrised: the products carry roundoff asymmetry.
            out[a * p + b] = 0.5 * (g[(a, b)] + g[(b, a)]);
        }
    }
    out
}
