//! The reduction, end to end: FE model -> interfaces -> normal modes -> static modes ->
//! orthonormal basis -> invariants -> [`ModalBody`]. One factorisation of `K_II` serves the
//! fixed-interface eigen solve (shift 0) and every static mode.

use crate::body_file::{BodySpec, InterfaceCondition};
use crate::invariants::invariants;
use crate::modal_file::{fnv1a64, InterfaceRecord, MeshRecord, ModalBody, ModeRecord};
use crate::orthonormalize::{check, orthonormalize, Origin};
use crate::space::BodySpace;
use crate::static_modes::{craig_bampton, solve_cases, Condensation};
use crate::{ModesError, Result};
use faer::{Mat, Par};
use fem::assembly::assemble_with_unconstrained;
use fem::eigen::{self, EigenOptions, EigenTiming, SymbolicFactor};
use std::time::Instant;

/// Wall time of each stage, seconds.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ReductionTiming {
    pub assembly: f64,
    pub factorization: f64,
    pub normal_modes: f64,
    pub static_modes: f64,
    pub orthonormalization: f64,
    pub invariants: f64,
    pub total: f64,
}

/// What the reduction did, beside the body itself.
pub struct Reduction {
    pub body: ModalBody,
    pub timing: ReductionTiming,
    pub orthonormality_error: f64,
    pub k_offdiagonal: f64,
    pub normal_count: usize,
    pub static_count: usize,
    pub free_dofs: usize,
}

fn file_bytes(path: &std::path::Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_default()
}

/// Runs the reduction of a body file.
pub fn reduce(spec: &BodySpec) -> Result<Reduction> {
    let t_total = Instant::now();
    let ctx = spec.source.display().to_string();
    let mut timing = ReductionTiming::default();
    let model = fem::Model::from_file(&spec.model)?;
    let t = Instant::now();
    let (sys, all) = assemble_with_unconstrained(&model);
    let space = BodySpace::new(&model, &sys, &spec.interfaces, &ctx)?;
    let (kb, mb) = rayon::join(|| space.blocks(&space.k), || space.blocks(&space.m));
    let ((k_ii, k_ib, k_bb), (m_ii, _, _)) = (kb?, mb?);
    timing.assembly = t.elapsed().as_secs_f64();

    // Factor K_II once (sigma = 0) for the fixed-interface eigen solve and the static
    // modes; free-interface normal modes alone do not need it (a body with no interface
    // held is free, and its K_II singular).
    let t = Instant::now();
    let nm = &spec.normal_modes;
    let fixed_at_zero = nm.count > 0
        && nm.interfaces == InterfaceCondition::Fixed
        && nm.shift.unwrap_or(0.0) == 0.0;
    let symbolic = SymbolicFactor::new(k_ii.as_ref())?;
    let factor = if fixed_at_zero || spec.craig_bampton || !spec.cases.is_empty() {
        Some(symbolic.llt(k_ii.as_ref(), Par::Seq).map_err(|e| {
            ModesError::Numeric(format!(
                "{ctx}: the interior stiffness K_II (interfaces held) is not positive definite ({e}); the body still has a mechanism with its interfaces fixed"
            ))
        })?)
    } else {
        None
    };
    timing.factorization = t.elapsed().as_secs_f64();

    // Normal modes.
    let t = Instant::now();
    let mut basis_cols: Vec<Vec<f64>> = Vec::new();
    let mut labels = Vec::new();
    if nm.count > 0 {
        let opts = EigenOptions {
            modes: nm.count,
            shift: nm.shift,
            ..Default::default()
        };
        let sol = match (nm.interfaces, &factor) {
            (InterfaceCondition::Fixed, Some(factor)) if fixed_at_zero => eigen::solve_with_factor(
                &k_ii,
                &m_ii,
                &opts,
                &symbolic,
                factor,
                EigenTiming::default(),
            )?,
            (InterfaceCondition::Fixed, _) => eigen::solve(&k_ii, &m_ii, &opts)?,
            (InterfaceCondition::Free, _) => eigen::solve(&space.k, &space.m, &opts)?,
        };
        if let Some(s) = sol.sturm {
            if !s.ok {
                return Err(ModesError::Numeric(format!(
                    "{ctx}: normal modes incomplete (Sturm count {} below tau, {} returned)",
                    s.below, s.returned
                )));
            }
        }
        for c in 0..sol.vectors.ncols() {
            let mut v = vec![0.0; space.n];
            match nm.interfaces {
                InterfaceCondition::Fixed => {
                    for (ki, &d) in space.i.iter().enumerate() {
                        v[d] = sol.vectors[(ki, c)];
                    }
                }
                InterfaceCondition::Free => {
                    for d in 0..space.n {
                        v[d] = sol.vectors[(d, c)];
                    }
                }
            }
            basis_cols.push(v);
            labels.push(format!("normal {}", c + 1));
        }
    }
    let normal_count = basis_cols.len();
    timing.normal_modes = t.elapsed().as_secs_f64();

    // Static modes.
    let t = Instant::now();
    let mut static_count = 0;
    if (spec.craig_bampton || !spec.cases.is_empty()) && space.b.is_empty() {
        // Still validate the cases: a "unit" on a held DOF is the likely mistake.
        crate::static_modes::validate_cases(&space, &spec.cases, &ctx)?;
        return Err(ModesError::input(
            ctx,
            "static modes requested but every interface DOF is held by the model's [[fix]]",
        ));
    }
    if !space.b.is_empty() && (spec.craig_bampton || !spec.cases.is_empty()) {
        let factor = factor.as_ref().expect("K_II is factored for static modes");
        let cond = Condensation::new(factor, &k_ib, &k_bb);
        let mut modes = if spec.craig_bampton {
            craig_bampton(&space, &cond)
        } else {
            Vec::new()
        };
        modes.extend(solve_cases(&space, &cond, factor, &spec.cases, &ctx)?);
        static_count = modes.len();
        for m in modes {
            labels.push(if m.inertia_relief {
                format!("{} (inertia relief)", m.label)
            } else {
                m.label
            });
            basis_cols.push(m.vector);
        }
    }
    timing.static_modes = t.elapsed().as_secs_f64();
    if basis_cols.is_empty() {
        return Err(ModesError::input(ctx, "no modes requested: give [normal_modes] count > 0, [[static_mode]] tables or craig_bampton = true"));
    }
    let basis = Mat::<f64>::from_fn(space.n, basis_cols.len(), |i, j| basis_cols[j][i]);
    drop(basis_cols);

    // Orthonormalisation.
    let t = Instant::now();
    let (vectors, eigenvalues, fractions, origins, dropped, rigid_removed, ortho, koff) =
        if spec.orthonormalize.enabled {
            // Whatever rigid-body motions the basis spans (static modes of free interfaces,
            // free-interface rigid modes) are removed: the floating frame carries them.
            let o = orthonormalize(
                &space.k,
                &space.m,
                &basis,
                normal_count,
                &labels,
                spec.orthonormalize.dependence_tol,
                &space.rigid_motions(),
            )
            .map_err(|e| ModesError::Numeric(format!("{ctx}: {e}")))?;
            (
                o.vectors,
                o.eigenvalues,
                o.normal_fraction,
                o.origin,
                o.dropped,
                o.rigid_removed,
                o.orthonormality_error,
                o.k_offdiagonal,
            )
        } else {
            // Raw basis: Rayleigh quotients as "eigenvalues", origin by position.
            let (ortho, koff) = check(&space.k, &space.m, &basis);
            let p = basis.ncols();
            let mut lam = Vec::with_capacity(p);
            for c in 0..p {
                let col = Mat::<f64>::from_fn(space.n, 1, |i, _| basis[(i, c)]);
                let (kk, mm) = quad(&space, &col);
                lam.push(kk / mm);
            }
            check_raw_basis(&ctx, ortho, koff, &lam)?;
            let origins = (0..p)
                .map(|c| {
                    if c < normal_count {
                        Origin::Normal
                    } else {
                        Origin::Static
                    }
                })
                .collect();
            let fr = (0..p)
                .map(|c| if c < normal_count { 1.0 } else { 0.0 })
                .collect();
            (basis, lam, fr, origins, vec![], 0, ortho, koff)
        };
    timing.orthonormalization = t.elapsed().as_secs_f64();

    // Invariants on every nodal DOF, with the mass of the unconstrained model.
    let t = Instant::now();
    let p = vectors.ncols();
    let on_model = space.to_model(&vectors);
    let n_all = 6 * model.mesh.nodes.len();
    let mut phi_all = Mat::<f64>::zeros(n_all, p);
    for (g, e) in sys.dofs.equation.iter().enumerate() {
        if let Some(e) = e {
            for c in 0..p {
                phi_all[(g, c)] = on_model[(*e, c)];
            }
        }
    }
    let inv = invariants(&all.m, &model.mesh.nodes, &phi_all);
    timing.invariants = t.elapsed().as_secs_f64();

    let two_pi = 2.0 * std::f64::consts::PI;
    let modes: Vec<ModeRecord> = (0..p)
        .map(|c| {
            let f = eigenvalues[c].max(0.0).sqrt() / two_pi;
            ModeRecord {
                frequency_hz: f,
                eigenvalue: eigenvalues[c],
                origin: origins[c],
                normal_fraction: fractions[c],
                damping_ratio: spec.damping.ratio_at(f),
            }
        })
        .collect();
    let interfaces = space
        .interfaces
        .iter()
        .map(|itf| InterfaceRecord {
            name: itf.name.clone(),
            position: itf.position,
            node: itf.node.map(|n| n as u32),
            spider: itf.spider.map(|s| match s {
                crate::body_file::Spider::Rigid => "rigid".to_string(),
                crate::body_file::Spider::Average => "average".to_string(),
            }),
            members: itf.members.iter().map(|&n| n as u32).collect(),
            rows: (0..p)
                .map(|c| {
                    let mut r = [0.0; 6];
                    for q in 0..6 {
                        if let Some(d) = itf.dofs[q] {
                            r[q] = vectors[(d, c)];
                        }
                    }
                    r
                })
                .collect(),
        })
        .collect();
    let nn = model.mesh.nodes.len();
    let mut shapes = vec![0.0; p * nn * 6];
    for c in 0..p {
        for g in 0..n_all {
            shapes[c * n_all + g] = phi_all[(g, c)];
        }
    }
    let mesh = MeshRecord {
        nodes: model.mesh.nodes.clone(),
        elements: model
            .mesh
            .elements
            .iter()
            .map(|e| e.nodes.map(|n| n as u32))
            .collect(),
        shapes,
    };
    // Content hash of the inputs: body file, model file, mesh file if any.
    let body_bytes = file_bytes(&spec.source);
    let model_bytes = file_bytes(&spec.model);
    let input_hash = fnv1a64(&[&body_bytes, &model_bytes]);
    let body = ModalBody {
        units: model.units.clone(),
        source: format!(
            "body {} with model {}",
            spec.source.display(),
            spec.model.display()
        ),
        input_hash,
        producer: format!("flexmb-modes {}", env!("CARGO_PKG_VERSION")),
        modes,
        invariants: inv,
        interfaces,
        mesh,
        dropped,
        rigid_removed,
        stress_modes: None,
    };
    timing.total = t_total.elapsed().as_secs_f64();
    Ok(Reduction {
        body,
        timing,
        orthonormality_error: ortho,
        k_offdiagonal: koff,
        normal_count,
        static_count,
        free_dofs: sys.dofs.free,
    })
}

/// Largest `|Phi^T M Phi - I|` and relative off-diagonal of `Phi^T K Phi` that a basis
/// written without the orthonormalisation may have: the floating-frame equations of
/// `mbd` take unit modal mass and diagonal modal stiffness `omega^2` from the file.
const RAW_BASIS_TOLERANCE: f64 = 1e-8;

/// `[orthonormalize] enabled = false` writes the basis as it is, so it must already be
/// what `mbd` assumes (normal modes alone are): never a file that is silently wrong.
fn check_raw_basis(ctx: &str, ortho: f64, koff: f64, lam: &[f64]) -> Result<()> {
    let lmax = lam.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let rigid = lam.iter().position(|&l| !(l > 1e-10 * lmax));
    if ortho > RAW_BASIS_TOLERANCE || koff > RAW_BASIS_TOLERANCE || rigid.is_some() {
        let why = match rigid {
            Some(c) => format!("vector {} is a rigid-body mode (lambda = {:.3e})", c + 1, lam[c]),
            None => format!(
                "max |Phi^T M Phi - I| = {ortho:.2e}, relative off-diagonal of Phi^T K Phi = {koff:.2e}, above {RAW_BASIS_TOLERANCE:e}"
            ),
        };
        return Err(ModesError::input(
            format!("{ctx}: orthonormalize.enabled"),
            format!(
                "the basis is not mass-orthonormal, stiffness-diagonal and elastic ({why}); the multibody equations assume unit modal mass and diagonal stiffness, so this file would be simulated wrongly. Set [orthonormalize] enabled = true"
            ),
        ));
    }
    Ok(())
}

fn quad(space: &BodySpace, col: &Mat<f64>) -> (f64, f64) {
    use faer::sparse::linalg::matmul::sparse_dense_matmul;
    let mut t = Mat::<f64>::zeros(space.n, 1);
    sparse_dense_matmul(
        t.as_mut(),
        faer::Accum::Replace,
        space.k.as_ref(),
        col.as_ref(),
        1.0,
        Par::Seq,
    );
    let kk: f64 = (0..space.n).map(|i| t[(i, 0)] * col[(i, 0)]).sum();
    sparse_dense_matmul(
        t.as_mut(),
        faer::Accum::Replace,
        space.m.as_ref(),
        col.as_ref(),
        1.0,
        Par::Seq,
    );
    let mm: f64 = (0..space.n).map(|i| t[(i, 0)] * col[(i, 0)]).sum();
    (kk, mm)
}
