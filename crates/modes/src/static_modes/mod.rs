//! Static modes: constraint modes `Psi = -K_II^-1 K_IB` (Craig & Bampton, *AIAA J.* 6,
//! 1968), the condensed interface stiffness `Khat = K_BB + K_BI Psi`, and the load cases
//! of the paper's Table 1 solved in that small space.
//!
//! Every case loads or displaces only interface DOFs, so its response lies in the span of
//! the constraint modes: `u = [Psi u_B; u_B]` with u_B from the condensed problem. A case
//! that leaves rigid-body freedom (its "free" DOFs let the body move) makes `Khat`
//! singular there; it gets an inertia-relief attachment mode: the load minus its
//! rigid-body inertia part, `F - M R (R^T M R)^-1 R^T F`, and the response M-orthogonal
//! to the rigid modes R (MSC Nastran's inertia relief, Craig & Kurdila 2006 ch. 17).

use crate::body_file::{CaseKind, DofCondition, LoadCase};
use crate::space::BodySpace;
use crate::{ModesError, Result};
use faer::linalg::matmul::matmul;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::{Accum, Mat, Par, Side};
use fem::eigen::LltFactor;
use rayon::prelude::*;

/// Constraint modes (interior part, n_I x n_B) and the condensed interface stiffness.
pub struct Condensation {
    pub psi: Mat<f64>,
    pub khat: Mat<f64>,
}

impl Condensation {
    /// `Psi = -K_II^-1 K_IB` with the factor of K_II; `Khat = K_BB + K_IB^T Psi`.
    pub fn new(factor: &LltFactor<'_>, k_ib: &Mat<f64>, k_bb: &Mat<f64>) -> Self {
        let mut psi = k_ib.clone();
        factor.solve_block(psi.as_mut());
        psi *= faer::Scale(-1.0);
        let mut khat = k_bb.clone();
        matmul(
            khat.as_mut(),
            Accum::Add,
            k_ib.transpose(),
            psi.as_ref(),
            1.0,
            Par::Seq,
        );
        // Symmetrise: the product carries roundoff asymmetry.
        let nb = khat.nrows();
        for r in 0..nb {
            for c in r + 1..nb {
                let v = 0.5 * (khat[(r, c)] + khat[(c, r)]);
                khat[(r, c)] = v;
                khat[(c, r)] = v;
            }
        }
        Self { psi, khat }
    }

    /// Dimension of the body's rigid-body freedom with every interface free: the null
    /// space of Khat (K_II is positive definite, so null(K) and null(Khat) correspond).
    pub fn rigid_body_freedom(&self) -> usize {
        let all: Vec<usize> = (0..self.khat.nrows()).collect();
        let (vals, _) = sub_eigen(&self.khat, &all);
        let vmax = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        vals.iter().filter(|&&l| l <= SINGULAR * vmax).count()
    }

    /// How many rigid-body motions lie in the span of the static modes `modes` (with
    /// fixed-interface normal modes, which vanish on the interfaces, beside them): the
    /// dimension of `span(u_B of the modes) ∩ null(Khat)`, counted by the principal
    /// cosines between the two subspaces. Inertia-relief modes are M-orthogonal to the
    /// rigid motions and are left out. A case set that holds some interface in every
    /// case (a cantilever's root) spans no rigid motion, however free the body is.
    pub fn rigid_motions_in_span(&self, space: &BodySpace, modes: &[StaticMode]) -> usize {
        let nb = space.b.len();
        let cols: Vec<&StaticMode> = modes.iter().filter(|m| !m.inertia_relief).collect();
        if nb == 0 || cols.is_empty() {
            return 0;
        }
        let all: Vec<usize> = (0..nb).collect();
        let (vals, vecs) = sub_eigen(&self.khat, &all);
        let vmax = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let null: Vec<usize> = (0..nb).filter(|&c| vals[c] <= SINGULAR * vmax).collect();
        if null.is_empty() {
            return 0;
        }
        let u = Mat::<f64>::from_fn(nb, cols.len(), |r, c| cols[c].vector[space.b[r]]);
        let svd = u.thin_svd().expect("dense SVD");
        let sv: Vec<f64> = svd.S().column_vector().iter().copied().collect();
        let smax = sv.iter().fold(0.0f64, |m, v| m.max(*v));
        let range: Vec<usize> = (0..sv.len()).filter(|&k| sv[k] > 1e-10 * smax).collect();
        // Cosines: singular values of N^T Q_U (both orthonormal).
        let c = Mat::<f64>::from_fn(null.len(), range.len(), |i, j| {
            (0..nb)
                .map(|r| vecs[(r, null[i])] * svd.U()[(r, range[j])])
                .sum()
        });
        let cos = c.singular_values().expect("dense SVD");
        cos.iter().filter(|&&x| x > 1.0 - 1e-6).count()
    }

    /// The space vector `[Psi u_B; u_B]` of boundary displacements `u_b`.
    pub fn expand(&self, space: &BodySpace, u_b: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; space.n];
        for (kb, &d) in space.b.iter().enumerate() {
            u[d] = u_b[kb];
        }
        for (ki, &d) in space.i.iter().enumerate() {
            u[d] = (0..u_b.len()).map(|kb| self.psi[(ki, kb)] * u_b[kb]).sum();
        }
        u
    }
}

/// A static mode and how it was obtained.
pub struct StaticMode {
    pub vector: Vec<f64>,
    pub label: String,
    pub inertia_relief: bool,
}

/// Which interface DOF condition each B DOF has in a case (unlisted interfaces: fixed).
fn conditions(space: &BodySpace, case: &LoadCase, context: &str) -> Result<Vec<DofCondition>> {
    let mut cond = Vec::with_capacity(space.b.len());
    for itf in &space.interfaces {
        let row = case
            .rows
            .get(&itf.name)
            .copied()
            .unwrap_or([DofCondition::Fixed; 6]);
        for q in 0..6 {
            match itf.dofs[q] {
                Some(_) => cond.push(row[q]),
                None if row[q] == DofCondition::Unit => {
                    return Err(ModesError::input(
                        format!("{context}: {}.{}", case.label, itf.name),
                        format!(
                            "\"unit\" on DOF {} ({}), which the model's [[fix]] holds",
                            q + 1,
                            ["X", "Y", "Z", "RX", "RY", "RZ"][q]
                        ),
                    ))
                }
                None => {}
            }
        }
    }
    Ok(cond)
}

/// Checks every case against the interfaces (a "unit" on a DOF the model holds).
pub fn validate_cases(space: &BodySpace, cases: &[LoadCase], context: &str) -> Result<()> {
    for c in cases {
        conditions(space, c, context)?;
    }
    Ok(())
}

/// Eigen decomposition of a small symmetric matrix restricted to index set `s`.
fn sub_eigen(a: &Mat<f64>, s: &[usize]) -> (Vec<f64>, Mat<f64>) {
    let sub = Mat::<f64>::from_fn(s.len(), s.len(), |i, j| a[(s[i], s[j])]);
    if s.is_empty() {
        return (vec![], sub);
    }
    let evd = sub
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    let vals = evd.S().column_vector().iter().copied().collect();
    (vals, evd.U().to_owned())
}

/// Pseudo-inverse solve `A_ss x = g` dropping eigen directions below `tol * max`.
fn solve_small(vals: &[f64], vecs: &Mat<f64>, g: &[f64], tol: f64) -> Vec<f64> {
    let vmax = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut x = vec![0.0; g.len()];
    for (c, &l) in vals.iter().enumerate() {
        if l.abs() <= tol * vmax {
            continue;
        }
        let coef: f64 = (0..g.len()).map(|r| vecs[(r, c)] * g[r]).sum::<f64>() / l;
        for r in 0..g.len() {
            x[r] += coef * vecs[(r, c)];
        }
    }
    x
}

/// Relative eigenvalue below which the condensed stiffness is singular (rigid freedom).
const SINGULAR: f64 = 1e-10;

/// Solves every load case (cases are independent: one factorisation serves all).
pub fn solve_cases(
    space: &BodySpace,
    cond: &Condensation,
    factor: &LltFactor<'_>,
    cases: &[LoadCase],
    context: &str,
) -> Result<Vec<StaticMode>> {
    // Cases are independent: solved in parallel on the one factorisation.
    cases.par_iter().map(|case| -> Result<StaticMode> {
        let c = conditions(space, case, context)?;
        let idx =
            |want: DofCondition| -> Vec<usize> { (0..c.len()).filter(|&k| c[k] == want).collect() };
        let (unit, free) = (idx(DofCondition::Unit), idx(DofCondition::Free));
        let nb = space.b.len();
        let mut u_b = vec![0.0; nb];
        let mut relief = false;
        let vector = match case.kind {
            CaseKind::Constraint => {
                for &k in &unit {
                    u_b[k] = 1.0;
                }
                let (vals, vecs) = sub_eigen(&cond.khat, &free);
                let vmax = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if vals.iter().any(|&l| l <= SINGULAR * vmax) {
                    return Err(ModesError::input(
                        format!("{context}: {}", case.label),
                        "the \"free\" DOFs of this constraint case leave a mechanism; fix some of them or use an attachment case",
                    ));
                }
                let g: Vec<f64> = free
                    .iter()
                    .map(|&f| -unit.iter().map(|&u| cond.khat[(f, u)]).sum::<f64>())
                    .collect();
                let x = solve_small(&vals, &vecs, &g, 0.0);
                for (q, &f) in free.iter().enumerate() {
                    u_b[f] = x[q];
                }
                cond.expand(space, &u_b)
            }
            CaseKind::Attachment => {
                let s: Vec<usize> = (0..nb).filter(|&k| c[k] != DofCondition::Fixed).collect();
                let (vals, vecs) = sub_eigen(&cond.khat, &s);
                let vmax = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let null: Vec<usize> = (0..vals.len())
                    .filter(|&q| vals[q] <= SINGULAR * vmax)
                    .collect();
                let g: Vec<f64> = s
                    .iter()
                    .map(|&k| if c[k] == DofCondition::Unit { 1.0 } else { 0.0 })
                    .collect();
                if null.is_empty() {
                    let x = solve_small(&vals, &vecs, &g, 0.0);
                    for (q, &k) in s.iter().enumerate() {
                        u_b[k] = x[q];
                    }
                    cond.expand(space, &u_b)
                } else {
                    relief = true;
                    inertia_relief(space, cond, factor, &s, &vals, &vecs, &null, &g)
                }
            }
        };
        if vector.iter().any(|v| !v.is_finite()) {
            return Err(ModesError::Numeric(format!(
                "{context}: {}: the static mode is not finite",
                case.label
            )));
        }
        Ok(StaticMode {
            vector,
            label: case.label.clone(),
            inertia_relief: relief,
        })
    })
    .collect()
}

/// Craig-Bampton: a constraint mode for every interface DOF, `[Psi e_k; e_k]`.
pub fn craig_bampton(space: &BodySpace, cond: &Condensation) -> Vec<StaticMode> {
    let nb = space.b.len();
    let mut out = Vec::with_capacity(nb);
    let mut k = 0;
    for itf in &space.interfaces {
        for q in 0..6 {
            if itf.dofs[q].is_none() {
                continue;
            }
            let mut e = vec![0.0; nb];
            e[k] = 1.0;
            out.push(StaticMode {
                vector: cond.expand(space, &e),
                label: format!(
                    "constraint {}.{}",
                    itf.name,
                    ["X", "Y", "Z", "RX", "RY", "RZ"][q]
                ),
                inertia_relief: false,
            });
            k += 1;
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn inertia_relief(
    space: &BodySpace,
    cond: &Condensation,
    factor: &LltFactor<'_>,
    s: &[usize],
    vals: &[f64],
    vecs: &Mat<f64>,
    null: &[usize],
    g: &[f64],
) -> Vec<f64> {
    let nb = space.b.len();
    let n = space.n;
    // Rigid modes R of the body with the case's fixed DOFs held.
    let r = null.len();
    let mut rig = Mat::<f64>::zeros(n, r);
    for (c, &q) in null.iter().enumerate() {
        let mut u_b = vec![0.0; nb];
        for (p, &k) in s.iter().enumerate() {
            u_b[k] = vecs[(p, q)];
        }
        let v = cond.expand(space, &u_b);
        for i in 0..n {
            rig[(i, c)] = v[i];
        }
    }
    let mut m_rig = Mat::<f64>::zeros(n, r);
    sparse_dense_matmul(
        m_rig.as_mut(),
        Accum::Replace,
        space.m.as_ref(),
        rig.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut mr = Mat::<f64>::zeros(r, r);
    matmul(
        mr.as_mut(),
        Accum::Replace,
        rig.transpose(),
        m_rig.as_ref(),
        1.0,
        Par::Seq,
    );
    let mr_inv = invert_spd(&mr);
    // Full load F (unit at the case's unit DOFs) and its relieved form.
    let mut f = vec![0.0; n];
    for (p, &k) in s.iter().enumerate() {
        f[space.b[k]] = g[p];
    }
    let rtf: Vec<f64> = (0..r)
        .map(|c| (0..n).map(|i| rig[(i, c)] * f[i]).sum())
        .collect();
    let coef: Vec<f64> = (0..r)
        .map(|a| (0..r).map(|b| mr_inv[(a, b)] * rtf[b]).sum())
        .collect();
    for i in 0..n {
        f[i] -= (0..r).map(|c| m_rig[(i, c)] * coef[c]).sum::<f64>();
    }
    // Interior response to the interior loads, and the condensed boundary load.
    let mut f_i = Mat::<f64>::from_fn(space.i.len(), 1, |ki, _| f[space.i[ki]]);
    let mut gb: Vec<f64> = s.iter().map(|&k| f[space.b[k]]).collect();
    for (p, &k) in s.iter().enumerate() {
        gb[p] += (0..space.i.len())
            .map(|ki| cond.psi[(ki, k)] * f_i[(ki, 0)])
            .sum::<f64>();
    }
    factor.solve_block(f_i.as_mut());
    let x = solve_small(vals, vecs, &gb, SINGULAR);
    let mut u_b = vec![0.0; nb];
    for (p, &k) in s.iter().enumerate() {
        u_b[k] = x[p];
    }
    let mut u = cond.expand(space, &u_b);
    for (ki, &d) in space.i.iter().enumerate() {
        u[d] += f_i[(ki, 0)];
    }
    // Make the response M-orthogonal to the rigid modes.
    let rtmu: Vec<f64> = (0..r)
        .map(|c| (0..n).map(|i| m_rig[(i, c)] * u[i]).sum())
        .collect();
    let coef: Vec<f64> = (0..r)
        .map(|a| (0..r).map(|b| mr_inv[(a, b)] * rtmu[b]).sum())
        .collect();
    for i in 0..n {
        u[i] -= (0..r).map(|c| rig[(i, c)] * coef[c]).sum::<f64>();
    }
    u
}

/// Inverse of a small symmetric positive definite matrix by its eigen decomposition.
pub(crate) fn invert_spd(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let evd = a
        .self_adjoint_eigen(Side::Lower)
        .expect("dense symmetric eigen");
    let vals = evd.S().column_vector();
    let u = evd.U();
    Mat::from_fn(n, n, |i, j| {
        (0..n).map(|k| u[(i, k)] * u[(j, k)] / vals[k]).sum()
    })
}
