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
    /// `1 / sqrt(K_BB,kk)`: Khat's null space and solves are taken in the coordinates
    /// `D Khat D` (D = diag of these), whose diagonal is at most 1 whatever the units
    /// and however many of Khat's directions are rigid (a one-interface body's Khat is
    /// all roundoff, so a threshold relative to Khat's own largest eigenvalue fails).
    pub scale: Vec<f64>,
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
        let scale = (0..nb)
            .map(|k| {
                let d = k_bb[(k, k)];
                if d > 0.0 {
                    1.0 / d.sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        Self { psi, khat, scale }
    }

    /// Eigen decomposition of Khat restricted to the interface DOFs `s`, scaled.
    pub(crate) fn sub_eigen(&self, s: &[usize]) -> SubEigen {
        let d: Vec<f64> = s.iter().map(|&k| self.scale[k]).collect();
        let sub = Mat::<f64>::from_fn(s.len(), s.len(), |i, j| {
            d[i] * self.khat[(s[i], s[j])] * d[j]
        });
        if s.is_empty() {
            return SubEigen {
                d,
                vals: vec![],
                vecs: sub.clone(),
                scaled: sub,
            };
        }
        let evd = sub
            .self_adjoint_eigen(Side::Lower)
            .expect("dense symmetric eigen");
        SubEigen {
            d,
            vals: evd.S().column_vector().iter().copied().collect(),
            vecs: evd.U().to_owned(),
            scaled: sub,
        }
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

/// `D Khat_ss D = V diag(vals) V^T` on an interface DOF set s, with `d` the scale of each.
pub(crate) struct SubEigen {
    d: Vec<f64>,
    vals: Vec<f64>,
    vecs: Mat<f64>,
    /// `D Khat_ss D` itself, for the direct solve.
    scaled: Mat<f64>,
}

impl SubEigen {
    /// The rigid directions: eigenvalues at roundoff level of the unit diagonal.
    pub(crate) fn null(&self) -> Vec<usize> {
        (0..self.vals.len())
            .filter(|&q| self.vals[q] <= SINGULAR)
            .collect()
    }

    /// `Khat_ss x = g` on the non-null directions (`x = D V diag(1/vals) V^T D g`): the
    /// exact solve when Khat_ss is regular, the minimum-norm one in the scaled
    /// coordinates when its null part is loaded out by inertia relief.
    pub(crate) fn solve(&self, g: &[f64]) -> Vec<f64> {
        let n = g.len();
        let gs: Vec<f64> = (0..n).map(|r| self.d[r] * g[r]).collect();
        if self.null().is_empty() {
            // Regular: Cholesky, backward stable (the eigen form loses eps cond(Khat)).
            if let Ok(llt) = self.scaled.llt(Side::Lower) {
                use faer::linalg::solvers::Solve;
                let x = llt.solve(Mat::<f64>::from_fn(n, 1, |r, _| gs[r]));
                return (0..n).map(|r| self.d[r] * x[(r, 0)]).collect();
            }
        }
        let mut x = vec![0.0; n];
        for (c, &l) in self.vals.iter().enumerate() {
            if l <= SINGULAR {
                continue;
            }
            let coef: f64 = (0..n).map(|r| self.vecs[(r, c)] * gs[r]).sum::<f64>() / l;
            for r in 0..n {
                x[r] += coef * self.vecs[(r, c)];
            }
        }
        (0..n).map(|r| self.d[r] * x[r]).collect()
    }
}

/// Eigenvalue of the scaled condensed stiffness `D Khat D` (unit diagonal scale) below
/// which a direction is rigid: roundoff is ~1e-14 there, and a real interface stiffness
/// of a slender body, ~(h/L)^3 of the element stiffness, stays above it for L/h < 1e3.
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
                let sub = cond.sub_eigen(&free);
                if !sub.null().is_empty() {
                    return Err(ModesError::input(
                        format!("{context}: {}", case.label),
                        "the \"free\" DOFs of this constraint case leave a mechanism; fix some of them or use an attachment case",
                    ));
                }
                let g: Vec<f64> = free
                    .iter()
                    .map(|&f| -unit.iter().map(|&u| cond.khat[(f, u)]).sum::<f64>())
                    .collect();
                let x = sub.solve(&g);
                for (q, &f) in free.iter().enumerate() {
                    u_b[f] = x[q];
                }
                cond.expand(space, &u_b)
            }
            CaseKind::Attachment => {
                let s: Vec<usize> = (0..nb).filter(|&k| c[k] != DofCondition::Fixed).collect();
                let sub = cond.sub_eigen(&s);
                let null = sub.null();
                let g: Vec<f64> = s
                    .iter()
                    .map(|&k| if c[k] == DofCondition::Unit { 1.0 } else { 0.0 })
                    .collect();
                if null.is_empty() {
                    let x = sub.solve(&g);
                    for (q, &k) in s.iter().enumerate() {
                        u_b[k] = x[q];
                    }
                    cond.expand(space, &u_b)
                } else {
                    relief = true;
                    inertia_relief(space, cond, factor, &s, &sub, &g)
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

fn inertia_relief(
    space: &BodySpace,
    cond: &Condensation,
    factor: &LltFactor<'_>,
    s: &[usize],
    sub: &SubEigen,
    g: &[f64],
) -> Vec<f64> {
    let null = sub.null();
    let nb = space.b.len();
    let n = space.n;
    // Rigid modes R of the body with the case's fixed DOFs held.
    let r = null.len();
    let mut rig = Mat::<f64>::zeros(n, r);
    for (c, &q) in null.iter().enumerate() {
        let mut u_b = vec![0.0; nb];
        for (p, &k) in s.iter().enumerate() {
            u_b[k] = sub.d[p] * sub.vecs[(p, q)];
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
    let x = sub.solve(&gb);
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
