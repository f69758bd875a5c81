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

/// Runs the reduction of a body file: its FE model read from `spec.model`, and the
/// content hash of both files recorded in the modal body.
pub fn reduce(spec: &BodySpec) -> Result<Reduction> {
    let model = fem::Model::from_file(&spec.model)?;
    let mut r = reduce_model(&model, spec)?;
    r.body.input_hash = fnv1a64(&[&file_bytes(&spec.source), &file_bytes(&spec.model)]);
    Ok(r)
}

/// The reduction of a model given as a value, the stages in the order of the paper's
/// Fig. 2 (DMAP's part): assembly and interfaces, one factorisation of `K_II`, normal
/// modes, static modes, orthonormalisation, invariants. `spec.model` and `spec.source`
/// only label messages and the file; the input hash is 0 (no files were read).
pub fn reduce_model(model: &fem::Model, spec: &BodySpec) -> Result<Reduction> {
    let t_total = Instant::now();
    let ctx = spec.source.display().to_string();
    let mut timing = ReductionTiming::default();
    let t = Instant::now();
    let stage = Assembled::new(model, spec, &ctx)?;
    timing.assembly = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let symbolic = SymbolicFactor::new(stage.k_ii.as_ref())?;
    let factor = interior_factor(&stage, spec, &symbolic, &ctx)?;
    timing.factorization = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut basis = Basis::default();
    normal_modes(&stage, spec, &symbolic, factor.as_ref(), &ctx, &mut basis)?;
    let normal_count = basis.cols.len();
    timing.normal_modes = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let static_count = static_modes(&stage, spec, factor.as_ref(), &ctx, &mut basis)?;
    timing.static_modes = t.elapsed().as_secs_f64();
    if basis.cols.is_empty() {
        return Err(ModesError::input(ctx, "no modes requested: give [normal_modes] count > 0, [[static_mode]] tables or craig_bampton = true"));
    }
    let t = Instant::now();
    let reduced = final_basis(&stage.space, spec, basis, normal_count, &ctx)?;
    timing.orthonormalization = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut body = modal_body(model, spec, &stage, &reduced);
    if let Some(st) = &spec.stress {
        let shapes = &body.mesh.shapes;
        body.stress_modes = Some(crate::stress_modes::stress_modes(
            model,
            &st.elements,
            shapes,
            body.modes.len(),
            &ctx,
        )?);
    }
    if spec.geometric_stiffness.enabled {
        let factor = factor
            .as_ref()
            .expect("K_II is factored for the load states");
        let phi = stage.space.to_model(&reduced.vectors);
        let stiffness = crate::geometric::Stiffness {
            factor,
            k_ib: &stage.k_ib,
            k_bb: &stage.k_bb,
        };
        body.geometric_stiffness = Some(crate::geometric::load_states(
            model,
            &stage.sys,
            &stage.space,
            &stiffness,
            &spec.geometric_stiffness.interface_forces,
            &phi,
            &ctx,
        )?);
    }
    timing.invariants = t.elapsed().as_secs_f64();
    timing.total = t_total.elapsed().as_secs_f64();
    Ok(Reduction {
        body,
        timing,
        orthonormality_error: reduced.orthonormality_error,
        k_offdiagonal: reduced.k_offdiagonal,
        normal_count,
        static_count,
        free_dofs: stage.sys.dofs.free,
    })
}

/// The assembled model, its unconstrained mass, the body's DOF space and its blocks.
struct Assembled {
    sys: fem::assembly::SystemMatrices,
    all: fem::assembly::SystemMatrices,
    space: BodySpace,
    k_ii: faer::sparse::SparseColMat<usize, f64>,
    m_ii: faer::sparse::SparseColMat<usize, f64>,
    k_ib: Mat<f64>,
    k_bb: Mat<f64>,
}

impl Assembled {
    fn new(model: &fem::Model, spec: &BodySpec, ctx: &str) -> Result<Self> {
        let (sys, all) = assemble_with_unconstrained(model);
        let interfaces = spec.interfaces_on(model);
        if interfaces.is_empty() && spec.craig_bampton {
            return Err(ModesError::input(
                format!("{ctx}: interface"),
                "static modes need at least one [[interface]] (or a model connector: NASTRAN RBE2/RBE3)",
            ));
        }
        let space = BodySpace::new(model, &sys, &interfaces, ctx)?;
        let (kb, mb) = rayon::join(|| space.blocks(&space.k), || space.blocks(&space.m));
        let ((k_ii, k_ib, k_bb), (m_ii, _, _)) = (kb?, mb?);
        Ok(Self {
            sys,
            all,
            space,
            k_ii,
            m_ii,
            k_ib,
            k_bb,
        })
    }
}

/// Whether the fixed-interface eigen solve runs at sigma = 0 (and can reuse K_II's factor).
fn fixed_at_zero(spec: &BodySpec) -> bool {
    let nm = &spec.normal_modes;
    nm.count > 0 && nm.interfaces == InterfaceCondition::Fixed && nm.shift.unwrap_or(0.0) == 0.0
}

/// `K_II` factored once (sigma = 0) for the fixed-interface eigen solve and the static
/// modes; free-interface normal modes alone do not need it (a body with no interface
/// held is free, and its K_II singular).
fn interior_factor<'s>(
    stage: &Assembled,
    spec: &BodySpec,
    symbolic: &'s SymbolicFactor,
    ctx: &str,
) -> Result<Option<fem::eigen::LltFactor<'s>>> {
    if !fixed_at_zero(spec)
        && !spec.craig_bampton
        && spec.cases.is_empty()
        && !spec.geometric_stiffness.enabled
    {
        return Ok(None);
    }
    if spec.geometric_stiffness.enabled && stage.space.b.is_empty() {
        return Err(ModesError::input(
            format!("{ctx}: geometric_stiffness.enabled"),
            "the load states' stresses are those of the body held at its interfaces, and this body has no interface DOF to hold: give it an [[interface]] (where its joint attaches), or set enabled = false",
        ));
    }
    let factor = symbolic.llt(stage.k_ii.as_ref(), Par::Seq).map_err(|e| {
        ModesError::Numeric(format!(
            "{ctx}: the interior stiffness K_II (interfaces held) is not positive definite ({e}); the body still has a mechanism with its interfaces fixed"
        ))
    })?;
    Ok(Some(factor))
}

/// The input vectors of the orthonormalisation (space DOFs), with their labels.
#[derive(Default)]
struct Basis {
    cols: Vec<Vec<f64>>,
    labels: Vec<String>,
}

/// `[normal_modes]`: fixed-interface (on K_II, reusing its factor at sigma 0) or
/// free-interface modes, complete by the Sturm check.
fn normal_modes(
    stage: &Assembled,
    spec: &BodySpec,
    symbolic: &SymbolicFactor,
    factor: Option<&fem::eigen::LltFactor<'_>>,
    ctx: &str,
    basis: &mut Basis,
) -> Result<()> {
    let nm = &spec.normal_modes;
    if nm.count == 0 {
        return Ok(());
    }
    let opts = EigenOptions {
        modes: nm.count,
        shift: nm.shift,
        ..Default::default()
    };
    let space = &stage.space;
    let sol = match (nm.interfaces, factor) {
        (InterfaceCondition::Fixed, Some(factor)) if fixed_at_zero(spec) => {
            eigen::solve_with_factor(
                &stage.k_ii,
                &stage.m_ii,
                &opts,
                symbolic,
                factor,
                EigenTiming::default(),
            )?
        }
        (InterfaceCondition::Fixed, _) => eigen::solve(&stage.k_ii, &stage.m_ii, &opts)?,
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
            InterfaceCondition::Free => v.copy_from_slice(sol.vectors.col_as_slice(c)),
        }
        basis.cols.push(v);
        basis.labels.push(format!("normal {}", c + 1));
    }
    Ok(())
}

/// Craig-Bampton constraint modes and the `[[static_mode]]` cases; their count.
fn static_modes(
    stage: &Assembled,
    spec: &BodySpec,
    factor: Option<&fem::eigen::LltFactor<'_>>,
    ctx: &str,
    basis: &mut Basis,
) -> Result<usize> {
    let space = &stage.space;
    if !spec.craig_bampton && spec.cases.is_empty() {
        return Ok(0);
    }
    if space.b.is_empty() {
        // Still validate the cases: a "unit" on a held DOF is the likely mistake.
        crate::static_modes::validate_cases(space, &spec.cases, ctx)?;
        return Err(ModesError::input(
            ctx,
            "static modes requested but every interface DOF is held by the model's [[fix]]",
        ));
    }
    let factor = factor.expect("K_II is factored for static modes");
    let cond = Condensation::new(factor, &stage.k_ib, &stage.k_bb);
    let mut modes = if spec.craig_bampton {
        craig_bampton(space, &cond)
    } else {
        Vec::new()
    };
    modes.extend(solve_cases(space, &cond, factor, &spec.cases, ctx)?);
    let count = modes.len();
    for m in modes {
        basis.labels.push(if m.inertia_relief {
            format!("{} (inertia relief)", m.label)
        } else {
            m.label
        });
        basis.cols.push(m.vector);
    }
    Ok(count)
}

/// The final vectors and what the orthonormalisation says of them.
struct Reduced {
    vectors: Mat<f64>,
    eigenvalues: Vec<f64>,
    fractions: Vec<f64>,
    origins: Vec<Origin>,
    dropped: Vec<String>,
    rigid_removed: usize,
    orthonormality_error: f64,
    k_offdiagonal: f64,
}

/// Orthonormalised (the DMAP step; whatever rigid-body motions the basis spans are
/// removed, since the floating frame carries them), or, with `enabled = false`, the raw
/// basis if it already is what `mbd` assumes.
fn final_basis(
    space: &BodySpace,
    spec: &BodySpec,
    basis: Basis,
    normal_count: usize,
    ctx: &str,
) -> Result<Reduced> {
    let p = basis.cols.len();
    let vectors = Mat::<f64>::from_fn(space.n, p, |i, j| basis.cols[j][i]);
    drop(basis.cols);
    if spec.orthonormalize.enabled {
        let o = orthonormalize(
            &space.k,
            &space.m,
            &vectors,
            normal_count,
            &basis.labels,
            spec.orthonormalize.dependence_tol,
            &space.rigid_motions(),
        )
        .map_err(|e| ModesError::Numeric(format!("{ctx}: {e}")))?;
        return Ok(Reduced {
            vectors: o.vectors,
            eigenvalues: o.eigenvalues,
            fractions: o.normal_fraction,
            origins: o.origin,
            dropped: o.dropped,
            rigid_removed: o.rigid_removed,
            orthonormality_error: o.orthonormality_error,
            k_offdiagonal: o.k_offdiagonal,
        });
    }
    // Raw basis: Rayleigh quotients as "eigenvalues", origin by position.
    let (ortho, koff) = check(&space.k, &space.m, &vectors);
    let lam: Vec<f64> = (0..p)
        .map(|c| {
            let col = Mat::<f64>::from_fn(space.n, 1, |i, _| vectors[(i, c)]);
            let (kk, mm) = quad(space, &col);
            kk / mm
        })
        .collect();
    check_raw_basis(ctx, ortho, koff, &lam)?;
    let normal = |c: usize| c < normal_count;
    Ok(Reduced {
        vectors,
        eigenvalues: lam,
        fractions: (0..p).map(|c| f64::from(u8::from(normal(c)))).collect(),
        origins: (0..p)
            .map(|c| {
                if normal(c) {
                    Origin::Normal
                } else {
                    Origin::Static
                }
            })
            .collect(),
        dropped: vec![],
        rigid_removed: 0,
        orthonormality_error: ortho,
        k_offdiagonal: koff,
    })
}

/// The modal body: invariants on every nodal DOF with the unconstrained model's mass,
/// mode records, interface rows, the mesh and its mode shapes.
fn modal_body(model: &fem::Model, spec: &BodySpec, stage: &Assembled, r: &Reduced) -> ModalBody {
    let (sys, space) = (&stage.sys, &stage.space);
    let (vectors, eigenvalues) = (&r.vectors, &r.eigenvalues);
    let (origins, fractions) = (&r.origins, &r.fractions);
    let p = vectors.ncols();
    let on_model = space.to_model(vectors);
    let n_all = 6 * model.mesh.nodes.len();
    let mut phi_all = Mat::<f64>::zeros(n_all, p);
    for (g, e) in sys.dofs.equation.iter().enumerate() {
        if let Some(e) = e {
            for c in 0..p {
                phi_all[(g, c)] = on_model[(*e, c)];
            }
        }
    }
    let inv = invariants(&stage.all.m, &model.mesh.nodes, &phi_all);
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
    ModalBody {
        units: model.units.clone(),
        source: format!(
            "body {} with model {}",
            spec.source.display(),
            spec.model.display()
        ),
        input_hash: 0,
        producer: format!("flexmb-modes {}", env!("CARGO_PKG_VERSION")),
        modes,
        invariants: inv,
        interfaces,
        mesh,
        dropped: r.dropped.clone(),
        rigid_removed: r.rigid_removed,
        stress_modes: None,
        geometric_stiffness: None,
    }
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
