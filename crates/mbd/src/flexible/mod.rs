//! Flexible bodies in the floating frame of reference (Shabana, *Dynamics of Multibody
//! Systems*, 3rd ed., ch. 5; Wallrapp's SID): a body frame B (r, Euler parameters p) plus
//! modal coordinates eta on the modes of a `.modal` file.
//!
//! - [`FlexibleBody`] (this file): the immutable model of one body, the file's invariants
//!   restricted to the active modes, its interfaces and its modal stiffness and damping;
//! - [`inertia`]: the mass matrix `M(eta)`, the quadratic-velocity forces, gravity,
//!   kinetic energy and momentum from those invariants.

mod frequency;
pub mod geometric;
pub mod inertia;
pub mod stress;

use crate::{MbdError, Result};
use modal::ModalBody;
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

/// An interface node of a flexible body: undeformed position and its mode rows.
#[derive(Clone, Debug)]
pub struct Interface {
    pub name: String,
    /// Undeformed position in B.
    pub s0_b: Vector3<f64>,
    /// Translation of the node in mode a (B axes): `phi_t[a]`.
    pub phi_t: Vec<Vector3<f64>>,
    /// Small rotation of the node in mode a (B axes): `phi_r[a]`.
    pub phi_r: Vec<Vector3<f64>>,
}

/// The mode-mode gyroscopic invariants `cross[a * n + b] = integral rho Phi_a x Phi_b`
/// (Adams' invariant 5): the part of the rotation-mode coupling linear in eta,
/// `M_we[:, a] = L_r[a] + sum_b eta_b cross[b n + a]`. Always part of the model: without it
/// the frame block's Schur complement (the body's residual rigid inertia, what keeps
/// `M(eta)` positive definite) is wrong at first order in eta, and for a slender body
/// whose modes carry almost all of an inertia it turns indefinite at deflections of 1e-5
/// of the body's length (tests/flexible.rs).
#[derive(Clone, Debug)]
pub struct ModeCross {
    pub cross: Vec<Vector3<f64>>,
    /// The same as 3 contiguous n x n matrices (row-major), so the per-evaluation
    /// contractions are mat-vecs: `cross_k[(k n + a) n + b] = cross[b n + a][k]`.
    pub cross_k: Vec<f64>,
}

impl ModeCross {
    /// From the translational mode-mode moments `s[a n + b] = integral rho Phi_a Phi_b^T`
    /// (the axial vector of their skew part).
    pub fn new(s: &[Matrix3<f64>], n: usize) -> Self {
        let cross: Vec<Vector3<f64>> = s
            .iter()
            .map(|m| {
                Vector3::new(
                    m[(1, 2)] - m[(2, 1)],
                    m[(2, 0)] - m[(0, 2)],
                    m[(0, 1)] - m[(1, 0)],
                )
            })
            .collect();
        let mut cross_k = vec![0.0; 3 * n * n];
        for a in 0..n {
            for b in 0..n {
                for k in 0..3 {
                    cross_k[(k * n + a) * n + b] = cross[b * n + a][k];
                }
            }
        }
        Self { cross, cross_k }
    }
}

/// The second-order inertia invariants of the active modes, present only when the scene
/// keeps second-order coupling: the symmetric parts `s[a n + b] = 1/2 (S_ab + S_ab^T)` of
/// `S_ab = integral rho Phi_a Phi_b^T` (translations), which give `J(eta)` its part
/// quadratic in eta. (The skew parts are [`ModeCross`].)
#[derive(Clone, Debug)]
pub struct SecondOrder {
    pub s: Vec<Matrix3<f64>>,
    /// `trace(s[a * n + b])`.
    pub trace: Vec<f64>,
    /// The same as 9 contiguous n x n matrices (row-major), so the per-evaluation
    /// contractions are mat-vecs: `s_kl[((3 k + l) n + a) n + b] = s[a n + b][(k, l)]`.
    pub s_kl: Vec<f64>,
}

impl SecondOrder {
    /// From the translational mode-mode moments `S_ab` (symmetrised here).
    pub fn new(s: &[Matrix3<f64>], n: usize) -> Self {
        let s: Vec<Matrix3<f64>> = s.iter().map(|m| 0.5 * (m + m.transpose())).collect();
        let trace: Vec<f64> = s.iter().map(|m| m.trace()).collect();
        let mut s_kl = vec![0.0; 9 * n * n];
        for a in 0..n {
            for b in 0..n {
                for k in 0..3 {
                    for l in 0..3 {
                        s_kl[((3 * k + l) * n + a) * n + b] = s[a * n + b][(k, l)];
                    }
                }
            }
        }
        Self { s, trace, s_kl }
    }
}

/// What `--vtk` needs to draw the deformed mesh: nodes, quads and the active mode shapes.
#[derive(Clone, Debug)]
pub struct VisualMesh {
    pub nodes: Vec<[f64; 3]>,
    pub elements: Vec<[u32; 4]>,
    /// `shapes[(a * nodes + i) * 6 + q]`: DOF q of node i in active mode a.
    pub shapes: Vec<f64>,
}

/// One flexible body of the model.
#[derive(Clone, Debug)]
pub struct FlexibleBody {
    /// Index in `Model::bodies`.
    pub body: usize,
    pub name: String,
    /// First modal coordinate of this body among all modal coordinates.
    pub eta0: usize,
    /// The active modes by their 1-based number in the file (output names `NAME.qN`).
    pub mode_numbers: Vec<usize>,
    pub mass: f64,
    /// Undeformed first moment `S0 = integral rho s` (B axes, about the B origin).
    pub s0: Vector3<f64>,
    /// Undeformed inertia about the B origin (with the shell's rotary inertia).
    pub j0: Matrix3<f64>,
    /// `L_t[a] = integral rho Phi_a` (translations).
    pub lt: Vec<Vector3<f64>>,
    /// `L_r[a] = integral rho s x Phi_a` + rotary inertia of the nodal rotations.
    pub lr: Vec<Vector3<f64>>,
    /// The rotary-inertia part of `L_r` (`L_r` minus the translational `eps : P_a`).
    pub lr_rotary: Vec<Vector3<f64>>,
    /// `P[a][(k, l)] = integral rho s_k Phi_a,l`.
    pub p: Vec<Matrix3<f64>>,
    pub p_trace: Vec<f64>,
    pub mode_cross: ModeCross,
    pub second_order: Option<SecondOrder>,
    /// Modal stiffness omega_a^2 (mass-normalised modes).
    pub stiffness: Vec<f64>,
    /// Modal damping `2 zeta_a omega_a`.
    pub damping: Vec<f64>,
    pub interfaces: Vec<Interface>,
    pub mesh: Arc<VisualMesh>,
    /// Per active mode, its largest nodal translation `max_i |Phi_t,i|`: with `size`, a
    /// cheap bound `sum_a |eta_a| reach_a` on the deflection, checked every step.
    pub reach: Vec<f64>,
    /// The largest distance of a mesh node from the B origin.
    pub size: f64,
    /// The stress modes on the active modes, when the scene's `[outputs] stress` names
    /// the body (none otherwise: nothing is computed).
    pub stress: Option<Arc<stress::StressTable>>,
    /// The active modes' 0-based indices in the file.
    pub file_modes: Vec<usize>,
    /// The modal geometric stiffness of the load states, when the scene's
    /// `[effects] geometric_stiffening` is on (none otherwise: nothing is computed).
    pub geometric: Option<Arc<geometric::GeometricStiffening>>,
}

/// How a scene selects and damps a body's modes.
#[derive(Clone, Debug, Default)]
pub struct ModeSelection {
    /// 1-based mode numbers; `None` = all.
    pub modes: Option<Vec<usize>>,
    /// Damping ratio per active mode (one value = all); `None` = the file's.
    pub damping_ratio: Option<Vec<f64>>,
    /// Keep the inertia terms quadratic in eta ([`SecondOrder`]).
    pub second_order: bool,
    /// Add the geometric stiffening of the file's load states ([`geometric`]).
    pub geometric_stiffening: bool,
}

impl FlexibleBody {
    /// Builds the model of body `name` from a modal file. `ctx` labels errors.
    pub fn from_modal(
        name: &str,
        body: usize,
        eta0: usize,
        file: &ModalBody,
        sel: &ModeSelection,
        ctx: &str,
    ) -> Result<Self> {
        let bad = |m: String| MbdError::Input {
            context: ctx.to_string(),
            message: m,
        };
        check_consistent(file).map_err(|m| bad(format!("the modal file is inconsistent: {m}")))?;
        let numbers = select_modes(file.modes.len(), sel).map_err(bad)?;
        let idx: Vec<usize> = numbers.iter().map(|k| k - 1).collect();
        let n = idx.len();
        let inv = &file.invariants;
        let v3 = |a: [f64; 3]| Vector3::from(a);
        let m3 = |a: &[[f64; 3]; 3]| Matrix3::from_fn(|i, j| a[i][j]);
        let lt: Vec<Vector3<f64>> = idx.iter().map(|&a| v3(inv.participation[a])).collect();
        let lr: Vec<Vector3<f64>> = idx.iter().map(|&a| v3(inv.rotation_coupling[a])).collect();
        let p: Vec<Matrix3<f64>> = idx
            .iter()
            .map(|&a| m3(&inv.position_mode_moments[a]))
            .collect();
        let lr_rotary = (0..n)
            .map(|a| {
                let pa = &p[a];
                // (integral rho s x Phi_a)_k = eps_klm P_a[(l, m)].
                let trans = Vector3::new(
                    pa[(1, 2)] - pa[(2, 1)],
                    pa[(2, 0)] - pa[(0, 2)],
                    pa[(0, 1)] - pa[(1, 0)],
                );
                lr[a] - trans
            })
            .collect();
        let mut mode_mode = Vec::with_capacity(n * n);
        for &a in &idx {
            for &b in &idx {
                mode_mode.push(Matrix3::from_fn(|k, l| inv.mode_mode(k, l, a, b)));
            }
        }
        let mode_cross = ModeCross::new(&mode_mode, n);
        let second_order = sel.second_order.then(|| SecondOrder::new(&mode_mode, n));
        let ratios = damping_ratios(file, &idx, sel).map_err(bad)?;
        let stiffness: Vec<f64> = idx.iter().map(|&a| file.modes[a].eigenvalue).collect();
        if stiffness.iter().any(|k| !(k.is_finite() && *k >= 0.0)) {
            return Err(bad("the file holds a mode with negative or non-finite stiffness (rigid combinations must be removed by the orthonormalisation)".into()));
        }
        let damping = stiffness
            .iter()
            .zip(&ratios)
            .map(|(k, z)| 2.0 * z * k.sqrt())
            .collect();
        let interfaces: Vec<Interface> =
            file.interfaces.iter().map(|i| interface(i, &idx)).collect();
        let mesh = visual_mesh(file, &idx);
        let (reach, size) = reach_and_size(&mesh, n);
        let geometric = match (&file.geometric_stiffness, sel.geometric_stiffening) {
            (_, false) => None,
            (Some(g), true) => {
                let names: Vec<String> = interfaces.iter().map(|i| i.name.clone()).collect();
                let gs = geometric::GeometricStiffening::new(g, &idx, &names)
                    .map_err(|m| bad(format!("the modal file is inconsistent: {m}")))?;
                Some(Arc::new(gs))
            }
            (None, true) => return Err(bad("effects.geometric_stiffening: the modal file has no geometric stiffness (give its body file [geometric_stiffness] enabled = true and reduce it again)".into())),
        };
        Ok(Self {
            body,
            name: name.to_string(),
            eta0,
            mode_numbers: numbers,
            mass: inv.mass,
            s0: v3(inv.first_moment),
            j0: m3(&inv.inertia_origin),
            lt,
            lr,
            lr_rotary,
            p_trace: p.iter().map(|m| m.trace()).collect(),
            p,
            mode_cross,
            second_order,
            stiffness,
            damping,
            interfaces,
            mesh: Arc::new(mesh),
            reach,
            size,
            stress: None,
            file_modes: idx,
            geometric,
        })
    }

    /// Number of active modes.
    pub fn modes(&self) -> usize {
        self.lt.len()
    }

    /// Why the deformation `eta` is beyond any modal model's range, if it is: its largest
    /// nodal displacement larger than the body itself (a diverging motion; the linear
    /// modal kinematics mean nothing there). O(n) unless the bound
    /// `sum_a |eta_a| reach_a` is that large.
    /// `spin` is the body's angular speed: spinning at a fair part of its lowest
    /// frequency without geometric stiffening, the message names the missing effect.
    pub fn beyond_modal_range(&self, eta: &[f64], spin: f64) -> Option<String> {
        let bound: f64 = eta.iter().zip(&self.reach).map(|(e, r)| e.abs() * r).sum();
        if !(bound > self.size) {
            return None;
        }
        let (u, size) = self.deflection(eta);
        if !(u > size) && u.is_finite() {
            return None;
        }
        let lowest = self
            .stiffness
            .iter()
            .fold(f64::INFINITY, |m, k| m.min(*k))
            .sqrt();
        let hint = if self.geometric.is_none() && spin > 0.3 * lowest {
            format!("; the body spins at {spin:.3e} rad/s, {:.0}% of its lowest frequency, and a spinning body diverges like this without the membrane stiffening of its inertia loads: set [effects] geometric_stiffening = true (docs/stiffening.md)", 100.0 * spin / lowest)
        } else {
            "; the run lost the motion (a configuration where the constraints are nearly dependent, loose tolerances) or the model itself is unstable".into()
        };
        Some(format!(
            "flexible body \"{}\" deforms by {u:.3e}, more than its size {size:.3e}: the motion has left the range of small deformations that a modal model describes{hint}",
            self.name
        ))
    }

    /// The largest nodal displacement `max_i |Phi_t,i eta|` of the mesh at `eta`, and the
    /// body's size (the largest distance of a node from the B origin).
    pub fn deflection(&self, eta: &[f64]) -> (f64, f64) {
        let nn = self.mesh.nodes.len();
        let mut largest = 0.0f64;
        for i in 0..nn {
            let mut u = Vector3::zeros();
            for (a, e) in eta.iter().enumerate() {
                let row = &self.mesh.shapes[(a * nn + i) * 6..(a * nn + i) * 6 + 3];
                u += *e * Vector3::new(row[0], row[1], row[2]);
            }
            largest = largest.max(u.norm());
        }
        (largest, self.size)
    }

    /// Whether the first-order inertia (second-order coupling off) is near its limit at
    /// `eta`: `M(eta)`'s frame pivot ratio ([`inertia::FlexWork::frame_pivot_ratio`])
    /// below 1e-3 of the undeformed one's (a residual rigid inertia a thousand times
    /// smaller than the undeformed body's in some direction), or not positive definite.
    /// Such a matrix makes the equations stiff before it turns indefinite (scene 2294 of
    /// `fuzz-scenes --seed 1000`: dopri5 underflows at 1.5e-4). Allocates (diagnoses
    /// only).
    pub fn near_first_order_limit(&self, eta: &[f64]) -> bool {
        if self.second_order.is_some() {
            return false;
        }
        let ratio = |e: &[f64]| {
            let mut w = inertia::FlexWork::new(self);
            w.prepare(self, e, None);
            if w.factor(self) {
                w.frame_pivot_ratio()
            } else {
                0.0
            }
        };
        ratio(eta) < 1e-3 * ratio(&vec![0.0; eta.len()])
    }

    /// Why `M(eta)` of this body is not positive definite, for the error message.
    pub fn indefinite_mass_reason(&self, eta: &[f64]) -> String {
        let (u, size) = self.deflection(eta);
        let at = format!(
            "at its deformation (largest nodal displacement {u:.3e}, {:.2}% of its size {size:.3e})",
            100.0 * u / size.max(f64::MIN_POSITIVE)
        );
        if self.second_order.is_none() {
            format!("the mass matrix of flexible body \"{}\" without second-order coupling is not positive definite, or nearly singular, {at}: the inertia terms quadratic in the deformation that effects.second_order_coupling = false leaves out are not negligible for this body (its modes carry almost all of an inertia of the frame); set effects.second_order_coupling = true", self.name)
        } else {
            format!("the mass matrix of flexible body \"{}\" is not positive definite {at} (a mode that is, or nearly is, a rigid motion?)", self.name)
        }
    }

    pub fn interface(&self, name: &str) -> Option<usize> {
        self.interfaces.iter().position(|i| i.name == name)
    }
}

/// The 1-based mode numbers a selection takes from a file of `total` modes: all, or the
/// listed ones (each in range, none twice).
fn select_modes(total: usize, sel: &ModeSelection) -> std::result::Result<Vec<usize>, String> {
    let Some(list) = &sel.modes else {
        return Ok((1..=total).collect());
    };
    if let Some(k) = list.iter().find(|&&k| k == 0 || k > total) {
        return Err(format!(
            "mode number {k} is out of range: the file has modes 1..={total}"
        ));
    }
    let mut seen = list.clone();
    seen.sort_unstable();
    seen.dedup();
    if seen.len() != list.len() {
        return Err("modes lists a mode twice".into());
    }
    Ok(list.clone())
}

/// The damping ratio of each active mode (0-based file indices `idx`): the file's, one
/// value for all, or one per active mode; zero or positive.
fn damping_ratios(
    file: &ModalBody,
    idx: &[usize],
    sel: &ModeSelection,
) -> std::result::Result<Vec<f64>, String> {
    let n = idx.len();
    let ratios: Vec<f64> = match &sel.damping_ratio {
        None => idx.iter().map(|&a| file.modes[a].damping_ratio).collect(),
        Some(r) if r.len() == 1 => vec![r[0]; n],
        Some(r) if r.len() == n => r.clone(),
        Some(r) => {
            return Err(format!(
                "damping_ratio has {} values; give one for all modes or one per active mode ({n})",
                r.len()
            ))
        }
    };
    if ratios.iter().any(|z| !(z.is_finite() && *z >= 0.0)) {
        return Err("damping_ratio values must be zero or positive".into());
    }
    Ok(ratios)
}

/// An interface of the file restricted to the active modes `idx`.
fn interface(i: &modal::InterfaceRecord, idx: &[usize]) -> Interface {
    let v3 = |a: [f64; 3]| Vector3::from(a);
    Interface {
        name: i.name.clone(),
        s0_b: v3(i.position),
        phi_t: idx
            .iter()
            .map(|&a| Vector3::new(i.rows[a][0], i.rows[a][1], i.rows[a][2]))
            .collect(),
        phi_r: idx
            .iter()
            .map(|&a| Vector3::new(i.rows[a][3], i.rows[a][4], i.rows[a][5]))
            .collect(),
    }
}

/// The file's mesh with the shapes of the active modes `idx`.
/// Per mode its largest nodal translation, and the body's size (the largest distance of
/// a node from the B origin).
fn reach_and_size(mesh: &VisualMesh, modes: usize) -> (Vec<f64>, f64) {
    let nn = mesh.nodes.len();
    let reach = (0..modes)
        .map(|a| {
            (0..nn)
                .map(|i| {
                    let r = &mesh.shapes[(a * nn + i) * 6..(a * nn + i) * 6 + 3];
                    Vector3::new(r[0], r[1], r[2]).norm()
                })
                .fold(0.0f64, f64::max)
        })
        .collect();
    let size = mesh
        .nodes
        .iter()
        .fold(0.0f64, |m, x| m.max(Vector3::from(*x).norm()));
    (reach, size)
}

fn visual_mesh(file: &ModalBody, idx: &[usize]) -> VisualMesh {
    let nn = file.mesh.nodes.len();
    let mut shapes = Vec::with_capacity(idx.len() * nn * 6);
    for &a in idx {
        shapes.extend_from_slice(&file.mesh.shapes[a * nn * 6..(a + 1) * nn * 6]);
    }
    VisualMesh {
        nodes: file.mesh.nodes.clone(),
        elements: file.mesh.elements.clone(),
        shapes,
    }
}

/// The sizes a modal file's parts must agree on (a decodable file can still be garbage).
fn check_consistent(file: &ModalBody) -> std::result::Result<(), String> {
    let n = file.modes.len();
    let inv = &file.invariants;
    if inv.modes != n
        || inv.participation.len() != n
        || inv.rotation_coupling.len() != n
        || inv.position_mode_moments.len() != n
    {
        return Err(format!("{n} modes but invariants for {}", inv.modes));
    }
    if inv.mode_mode_moments.len() != 9 * n * n {
        return Err(format!(
            "mode-mode moments hold {} values, {} expected",
            inv.mode_mode_moments.len(),
            9 * n * n
        ));
    }
    if !(inv.mass.is_finite() && inv.mass > 0.0) {
        return Err(format!("mass {}", inv.mass));
    }
    for i in &file.interfaces {
        if i.rows.len() != n {
            return Err(format!(
                "interface \"{}\" has {} mode rows for {n} modes",
                i.name,
                i.rows.len()
            ));
        }
    }
    let nn = file.mesh.nodes.len();
    if file.mesh.shapes.len() != n * nn * 6 {
        return Err(format!(
            "{} shape values for {n} modes of {nn} nodes",
            file.mesh.shapes.len()
        ));
    }
    if file
        .mesh
        .elements
        .iter()
        .flatten()
        .any(|&v| v as usize >= nn)
    {
        return Err("an element names a node beyond the mesh".into());
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(&inv.mode_mode_moments)
        || !finite(&file.mesh.shapes)
        || file
            .modes
            .iter()
            .any(|m| !m.eigenvalue.is_finite() || !m.damping_ratio.is_finite())
    {
        return Err("non-finite values".into());
    }
    Ok(())
}
