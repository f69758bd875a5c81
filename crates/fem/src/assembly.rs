//! Global stiffness and mass: element matrices in parallel (rayon), scattered into 6x6
//! node blocks, then compressed to the free DOFs (held DOFs are eliminated, not penalised).
//! K and M share one sparsity pattern, so `K - sigma M` is a sum of value arrays.

use crate::element::{self, consistent_mass, lumped_mass, ElementMatrix, NODE_DOFS};
use crate::model::{MassKind, Model};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use rayon::prelude::*;

/// Numbering of the free DOFs: `equation[6 * node + k]` is the free index of DOF k of the
/// node, or `None` if it is held.
#[derive(Clone, Debug)]
pub struct DofMap {
    pub equation: Vec<Option<usize>>,
    pub free: usize,
}

impl DofMap {
    pub fn new(fixed: &[bool]) -> Self {
        let mut free = 0;
        let equation = fixed
            .iter()
            .map(|&f| {
                if f {
                    None
                } else {
                    free += 1;
                    Some(free - 1)
                }
            })
            .collect();
        Self { equation, free }
    }

    /// Expands a free-DOF vector to all nodal DOFs (held DOFs are zero).
    pub fn expand(&self, x: &[f64]) -> Vec<f64> {
        self.equation
            .iter()
            .map(|e| e.map_or(0.0, |i| x[i]))
            .collect()
    }
}

/// Stiffness and mass on the free DOFs, full symmetric storage, one shared pattern.
pub struct SystemMatrices {
    pub k: SparseColMat<usize, f64>,
    pub m: SparseColMat<usize, f64>,
    pub dofs: DofMap,
}

impl SystemMatrices {
    /// `K - sigma M` with the shared pattern.
    pub fn shifted(&self, sigma: f64) -> SparseColMat<usize, f64> {
        shifted(&self.k, &self.m, sigma)
    }
}

/// `K - sigma M` for two matrices with the same pattern.
pub fn shifted(
    k: &SparseColMat<usize, f64>,
    m: &SparseColMat<usize, f64>,
    sigma: f64,
) -> SparseColMat<usize, f64> {
    assert_eq!(
        k.symbolic().row_idx(),
        m.symbolic().row_idx(),
        "K and M must share a pattern"
    );
    let vals: Vec<f64> = k
        .val()
        .iter()
        .zip(m.val())
        .map(|(a, b)| a - sigma * b)
        .collect();
    SparseColMat::new(k.symbolic().to_owned().expect("pattern copy"), vals)
}

/// Element stiffness and mass in global axes.
pub fn element_matrices(model: &Model, e: usize) -> (ElementMatrix, ElementMatrix) {
    let f = &model.frames[e];
    let (a, b, d, h) = model.element_section(e);
    let s = &model.sections[model.element_section[e]];
    let mut k = element::stiffness(&f.xy, &a, &b, &d, &h, model.drilling);
    let mut m = match model.mass {
        MassKind::Consistent => consistent_mass(&f.xy, s.m0, s.m1, s.m2),
        MassKind::Lumped => lumped_mass(&f.xy, s.m0, s.m1, s.m2),
    };
    if f.warp.iter().any(|&h| h != 0.0) {
        k = element::warp_correction(&k, &f.warp);
        m = element::warp_correction(&m, &f.warp);
    }
    (
        element::to_global(&k, &f.r_ew),
        element::to_global(&m, &f.r_ew),
    )
}

/// The geometric stiffness `K_G` of the membrane stress resultants `n[e] = [Nxx, Nyy,
/// Nxy]` of each element (element axes, force per length; `element::geometric_stiffness`),
/// on the free DOFs and the pattern of [`assemble`]'s K: `K + K_G` is the prestressed
/// stiffness, and `K phi = lambda (-K_G) phi` gives the buckling load factors.
pub fn assemble_geometric(model: &Model, n: &[[f64; 3]]) -> SparseColMat<usize, f64> {
    assert_eq!(
        n.len(),
        model.mesh.elements.len(),
        "one resultant per element"
    );
    let conn: Vec<[usize; 4]> = model.mesh.elements.iter().map(|e| e.nodes).collect();
    let pattern = BlockPattern::new(model.mesh.nodes.len(), &conn);
    let mut gb = vec![0.0; 36 * pattern.nbr.len()];
    for (e, nodes) in conn.iter().enumerate() {
        let f = &model.frames[e];
        let mut kg = element::geometric_stiffness(&f.xy, n[e]);
        if f.warp.iter().any(|&h| h != 0.0) {
            kg = element::warp_correction(&kg, &f.warp);
        }
        let kg = element::to_global(&kg, &f.r_ew);
        for (lb, &b) in nodes.iter().enumerate() {
            for (la, &a) in nodes.iter().enumerate() {
                let off = 36 * pattern.block(a, b);
                for c in 0..6 {
                    for r in 0..6 {
                        gb[off + 6 * c + r] += kg[6 * la + r][6 * lb + c];
                    }
                }
            }
        }
    }
    let dofs = DofMap::new(&model.fixed);
    compress(&pattern, &gb, &gb, &dofs).0
}

/// Node adjacency in block-CSC form: `nbr[ptr[b]..ptr[b + 1]]` are the nodes coupled to
/// node b (sorted, including b).
struct BlockPattern {
    ptr: Vec<usize>,
    nbr: Vec<usize>,
}

impl BlockPattern {
    fn new(n_nodes: usize, elements: &[[usize; 4]]) -> Self {
        let mut lists: Vec<Vec<usize>> = vec![Vec::new(); n_nodes];
        for el in elements {
            for &a in el {
                for &b in el {
                    lists[b].push(a);
                }
            }
        }
        let mut ptr = Vec::with_capacity(n_nodes + 1);
        let mut nbr = Vec::new();
        ptr.push(0);
        for l in &mut lists {
            l.sort_unstable();
            l.dedup();
            nbr.extend_from_slice(l);
            ptr.push(nbr.len());
        }
        Self { ptr, nbr }
    }
    fn block(&self, row_node: usize, col_node: usize) -> usize {
        let s = &self.nbr[self.ptr[col_node]..self.ptr[col_node + 1]];
        self.ptr[col_node] + s.binary_search(&row_node).expect("node pair in pattern")
    }
}

/// Assembles K and M of a model on its free DOFs (point masses added to M).
pub fn assemble(model: &Model) -> SystemMatrices {
    let n_nodes = model.mesh.nodes.len();
    let conn: Vec<[usize; 4]> = model.mesh.elements.iter().map(|e| e.nodes).collect();
    let pattern = BlockPattern::new(n_nodes, &conn);
    let nblocks = pattern.nbr.len();
    let mut kb = vec![0.0; 36 * nblocks];
    let mut mb = vec![0.0; 36 * nblocks];
    // Elements in chunks: matrices in parallel, scatter sequentially (no write conflicts).
    const CHUNK: usize = 2048;
    for start in (0..conn.len()).step_by(CHUNK) {
        let end = (start + CHUNK).min(conn.len());
        let mats: Vec<(ElementMatrix, ElementMatrix)> = (start..end)
            .into_par_iter()
            .map(|e| element_matrices(model, e))
            .collect();
        for (e, (ke, me)) in (start..end).zip(&mats) {
            let nodes = conn[e];
            for (lb, &b) in nodes.iter().enumerate() {
                for (la, &a) in nodes.iter().enumerate() {
                    let off = 36 * pattern.block(a, b);
                    for c in 0..6 {
                        for r in 0..6 {
                            kb[off + 6 * c + r] += ke[6 * la + r][6 * lb + c];
                            mb[off + 6 * c + r] += me[6 * la + r][6 * lb + c];
                        }
                    }
                }
            }
        }
    }
    for (node, pm) in &model.point_masses {
        let off = 36 * pattern.block(*node, *node);
        for c in 0..6 {
            for r in 0..6 {
                mb[off + 6 * c + r] += pm[r][c];
            }
        }
    }
    let dofs = DofMap::new(&model.fixed);
    let (k, m) = compress(&pattern, &kb, &mb, &dofs);
    SystemMatrices { k, m, dofs }
}

fn compress(
    p: &BlockPattern,
    kb: &[f64],
    mb: &[f64],
    dofs: &DofMap,
) -> (SparseColMat<usize, f64>, SparseColMat<usize, f64>) {
    let n = dofs.free;
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::new();
    let mut kv = Vec::new();
    let mut mv = Vec::new();
    col_ptr.push(0);
    let n_nodes = p.ptr.len() - 1;
    for b in 0..n_nodes {
        for c in 0..NODE_DOFS {
            if dofs.equation[6 * b + c].is_none() {
                continue;
            }
            for blk in p.ptr[b]..p.ptr[b + 1] {
                let a = p.nbr[blk];
                for r in 0..NODE_DOFS {
                    if let Some(i) = dofs.equation[6 * a + r] {
                        row_idx.push(i);
                        kv.push(kb[36 * blk + 6 * c + r]);
                        mv.push(mb[36 * blk + 6 * c + r]);
                    }
                }
            }
            col_ptr.push(row_idx.len());
        }
    }
    let sym = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    (
        SparseColMat::new(sym.clone(), kv),
        SparseColMat::new(sym, mv),
    )
}

/// The load vector on the free DOFs: nodal loads plus consistent nodal forces of the
/// pressures (`f_i = int N_i p n dA`, exact for flat elements with 2x2 Gauss).
pub fn load_vector(model: &Model, dofs: &DofMap) -> Vec<f64> {
    let mut full = vec![0.0; 6 * model.mesh.nodes.len()];
    for &(node, f) in &model.nodal_loads {
        for k in 0..6 {
            full[6 * node + k] += f[k];
        }
    }
    for &(e, p) in &model.pressures {
        let fr = &model.frames[e];
        let n = fr.r_ew[2];
        for &(xi, eta) in &element::GAUSS2 {
            let (nn, dxi, deta) = element::shape(xi, eta);
            let j = element::jacobian(&fr.xy, &dxi, &deta);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            for (i, &node) in model.mesh.elements[e].nodes.iter().enumerate() {
                for k in 0..3 {
                    full[6 * node + k] += nn[i] * p * det * n[k];
                }
            }
        }
    }
    let mut f = vec![0.0; dofs.free];
    for (g, e) in dofs.equation.iter().enumerate() {
        if let Some(i) = e {
            f[*i] = full[g];
        }
    }
    f
}

/// The submatrix of a square sparse matrix on the DOFs `keep[i] = Some(new index)`,
/// numbered monotonically (so row order within columns is preserved, no sorting).
pub fn restrict(
    a: &SparseColMat<usize, f64>,
    keep: &[Option<usize>],
    n: usize,
) -> SparseColMat<usize, f64> {
    let ar = a.as_ref();
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut rows = Vec::new();
    let mut vals = Vec::new();
    col_ptr.push(0);
    for j in 0..a.ncols() {
        if keep[j].is_none() {
            continue;
        }
        for (i, v) in ar.row_idx_of_col(j).zip(ar.val_of_col(j)) {
            if let Some(r) = keep[i] {
                rows.push(r);
                vals.push(*v);
            }
        }
        col_ptr.push(rows.len());
    }
    SparseColMat::new(
        SymbolicSparseColMat::new_checked(n, n, col_ptr, None, rows),
        vals,
    )
}

/// K and M on every nodal DOF (no DOF eliminated) and, restricted from them, on the
/// model's free DOFs: one assembly for both (the unconstrained mass gives a body's
/// inertia invariants, the free-DOF matrices its modes).
pub fn assemble_with_unconstrained(model: &Model) -> (SystemMatrices, SystemMatrices) {
    let mut free_model = model.clone();
    free_model.fixed.iter_mut().for_each(|f| *f = false);
    let all = assemble(&free_model);
    let dofs = DofMap::new(&model.fixed);
    let keep = &dofs.equation;
    let (k, m) = rayon::join(
        || restrict(&all.k, keep, dofs.free),
        || restrict(&all.m, keep, dofs.free),
    );
    let sys = SystemMatrices { k, m, dofs };
    (sys, all)
}
