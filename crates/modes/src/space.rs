//! The body's DOF space: the model's free DOFs with every rigid spider's member nodes
//! replaced by one new interface node (RBE2-like), split into interface DOFs B and
//! interior DOFs I.
//!
//! A rigid spider ties member node j to the interface node m at the set's centroid:
//! `u_j = u_m + theta_m x r_j`, `theta_j = theta_m`, `r_j = x_j - x_m`. With the
//! transformation `u_model = T u_space`, `K_space = T^T K T` and `M_space = T^T M T`.

use crate::body_file::{InterfaceSpec, Spider};
use crate::{ModesError, Result};
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;
use fem::assembly::{DofMap, SystemMatrices};
use fem::Model;

/// The interior-interior block (sparse) and the interior-interface and
/// interface-interface blocks (dense) of a space matrix.
pub type Blocks = (SparseColMat<usize, f64>, Mat<f64>, Mat<f64>);

/// One interface after resolution.
#[derive(Clone, Debug)]
pub struct ResolvedInterface {
    pub name: String,
    /// Position of the interface node, model coordinates.
    pub position: [f64; 3],
    /// The model node if the interface is a single node.
    pub node: Option<usize>,
    pub spider: Option<Spider>,
    /// Member nodes of a spider (the single node otherwise).
    pub members: Vec<usize>,
    /// Space DOF of each of the six interface DOFs, `None` if the model holds it.
    pub dofs: [Option<usize>; 6],
}

/// The body's DOF space and its matrices.
pub struct BodySpace {
    pub n: usize,
    /// For every model free DOF, its expression in space DOFs.
    pub t_rows: Vec<Vec<(usize, f64)>>,
    pub k: SparseColMat<usize, f64>,
    pub m: SparseColMat<usize, f64>,
    pub interfaces: Vec<ResolvedInterface>,
    /// `b[k]` is the space DOF of interface DOF k (over all interfaces, in order).
    pub b: Vec<usize>,
    /// Interior space DOFs.
    pub i: Vec<usize>,
    /// For each space DOF: `Ok(index in I)` or `Err(index in B)`.
    pub part: Vec<std::result::Result<usize, usize>>,
    /// For each space DOF: the point it moves (model coordinates) and its component
    /// (0-2 translation x y z, 3-5 rotation), for the rigid-body fields.
    pub sites: Vec<([f64; 3], usize)>,
}

impl BodySpace {
    pub fn new(
        model: &Model,
        sys: &SystemMatrices,
        specs: &[InterfaceSpec],
        context: &str,
    ) -> Result<Self> {
        let dofs: &DofMap = &sys.dofs;
        let mut r = Resolution::new(model, dofs, specs, context)?;
        let (index, n) = r.number(context)?;
        let node_of = node_of(dofs);
        let sites = r.sites(model, &index, &node_of, n);
        let t_rows = r.t_rows(model, &index, &node_of);
        let (k, m) = if r.spiders.is_empty() && r.averages.is_empty() {
            (sys.k.clone(), sys.m.clone()) // T = I
        } else {
            (
                transform(&sys.k, &t_rows, n)?,
                transform(&sys.m, &t_rows, n)?,
            )
        };
        let (b, i, part) = partition(&r.interfaces, n, context)?;
        Ok(Self {
            n,
            t_rows,
            k,
            m,
            interfaces: r.interfaces,
            b,
            i,
            part,
            sites,
        })
    }

    /// The six rigid-body fields on the space DOFs: unit translations along x, y, z, then
    /// unit rotations about the axes through the model origin (translations `e_k x X`,
    /// rotations `e_k`). Spiders carry rigid motion exactly, so these are the model's
    /// rigid motions in space coordinates (on the DOFs the model's `[[fix]]` leaves free).
    pub fn rigid_motions(&self) -> Mat<f64> {
        Mat::from_fn(self.n, 6, |d, k| {
            let (x, q) = self.sites[d];
            match (k, q) {
                (0..=2, 0..=2) => f64::from(u8::from(k == q)),
                (0..=2, _) => 0.0,
                (_, 0..=2) => {
                    // (e_a x X)_q with a = k - 3.
                    let a = k - 3;
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    if q == b {
                        -x[c]
                    } else if q == c {
                        x[b]
                    } else {
                        0.0
                    }
                }
                _ => f64::from(u8::from(k - 3 == q - 3)),
            }
        })
    }

    /// Expands space vectors (columns) to the model's free DOFs: `T X`.
    pub fn to_model(&self, x: &Mat<f64>) -> Mat<f64> {
        let mut out = Mat::<f64>::zeros(self.t_rows.len(), x.ncols());
        for c in 0..x.ncols() {
            for (e, row) in self.t_rows.iter().enumerate() {
                out[(e, c)] = row.iter().map(|&(s, v)| v * x[(s, c)]).sum();
            }
        }
        out
    }

    /// The I-I block as a sparse matrix and the I-B, B-B blocks dense.
    pub fn blocks(&self, a: &SparseColMat<usize, f64>) -> Result<Blocks> {
        let ar = a.as_ref();
        let (ni, nb) = (self.i.len(), self.b.len());
        let mut ib = Mat::<f64>::zeros(ni, nb);
        let mut bb = Mat::<f64>::zeros(nb, nb);
        for j in 0..self.n {
            if let Err(cb) = self.part[j] {
                for (r, v) in ar.row_idx_of_col(j).zip(ar.val_of_col(j)) {
                    match self.part[r] {
                        Ok(ri) => ib[(ri, cb)] += v,
                        Err(rb) => bb[(rb, cb)] += v,
                    }
                }
            }
        }
        let keep: Vec<Option<usize>> = self.part.iter().map(|p| p.ok()).collect();
        Ok((fem::assembly::restrict(a, &keep, ni), ib, bb))
    }
}

/// The interfaces resolved on the model's free DOFs, and which DOFs spiders make
/// dependent.
struct Resolution {
    interfaces: Vec<ResolvedInterface>,
    /// Model free DOF -> the rigid spider it is a member of (`usize::MAX`: none).
    dependent: Vec<usize>,
    /// Interfaces with a new node (rigid or average spiders).
    spiders: Vec<usize>,
    averages: Vec<(usize, AverageSpider)>,
    /// Model free DOF -> (average spider, its row) for the DOFs an average spider fixes.
    avg_dep: Vec<Option<(usize, usize)>>,
}

impl Resolution {
    /// Resolves every interface: a single node, a rigid spider (RBE2-like) or an
    /// averaging spider (RBE3-like).
    fn new(model: &Model, dofs: &DofMap, specs: &[InterfaceSpec], context: &str) -> Result<Self> {
        let nf = dofs.free;
        let mut r = Self {
            interfaces: Vec::new(),
            dependent: vec![usize::MAX; nf],
            spiders: Vec::new(),
            averages: Vec::new(),
            avg_dep: vec![None; nf],
        };
        for (k, s) in specs.iter().enumerate() {
            let c = format!("{context}: interface[{k}] \"{}\"", s.name);
            let nodes = model.mesh.node_set(&s.nodes, &c)?.to_vec();
            if nodes.is_empty() {
                return Err(ModesError::input(
                    c,
                    format!("node set \"{}\" is empty", s.nodes),
                ));
            }
            // One member with a centre elsewhere is a rigid offset link (a one-grid RBE2).
            let offset = nodes.len() == 1
                && s.centre.is_some_and(|c| {
                    let x = model.mesh.nodes[nodes[0]];
                    (0..3).map(|q| (c[q] - x[q]).powi(2)).sum::<f64>().sqrt()
                        > 1e-9 * (1.0 + x.iter().map(|v| v.abs()).fold(0.0, f64::max))
                });
            if nodes.len() == 1 && s.spider != Some(Spider::Average) && !offset {
                let n = nodes[0];
                r.interfaces.push(ResolvedInterface {
                    name: s.name.clone(),
                    position: model.mesh.nodes[n],
                    node: Some(n),
                    spider: None,
                    members: nodes,
                    dofs: [0, 1, 2, 3, 4, 5].map(|q| dofs.equation[6 * n + q]),
                });
                continue;
            }
            match s.spider {
                None => {
                    return Err(ModesError::input(
                        c,
                        format!(
                            "node set \"{}\" has {} nodes: give spider = \"rigid\" or \"average\"",
                            s.nodes,
                            nodes.len()
                        ),
                    ))
                }
                Some(Spider::Average) => r.add_average(model, dofs, s, nodes, &c)?,
                Some(Spider::Rigid) => r.add_rigid(model, dofs, s, nodes, &c)?,
            }
        }
        Ok(r)
    }

    fn taken(&self, e: usize) -> bool {
        self.dependent[e] != usize::MAX || self.avg_dep[e].is_some()
    }

    fn add_average(
        &mut self,
        model: &Model,
        dofs: &DofMap,
        spec: &InterfaceSpec,
        nodes: Vec<usize>,
        c: &str,
    ) -> Result<()> {
        let name = &spec.name;
        let avg = average_spider(model, dofs, &nodes, spec.centre, c)?;
        for (k, &e) in avg.dependent.iter().enumerate() {
            if self.taken(e) {
                return Err(ModesError::input(c, "a member node belongs to two spiders"));
            }
            self.avg_dep[e] = Some((self.averages.len(), k));
        }
        self.spiders.push(self.interfaces.len());
        self.interfaces.push(ResolvedInterface {
            name: name.to_string(),
            position: avg.centre,
            node: None,
            spider: Some(Spider::Average),
            members: nodes,
            dofs: [None; 6],
        });
        self.averages.push((self.interfaces.len() - 1, avg));
        Ok(())
    }

    fn add_rigid(
        &mut self,
        model: &Model,
        dofs: &DofMap,
        spec: &InterfaceSpec,
        nodes: Vec<usize>,
        c: &str,
    ) -> Result<()> {
        let name = &spec.name;
        let mut centroid = [0.0; 3];
        for &n in &nodes {
            for q in 0..3 {
                centroid[q] += model.mesh.nodes[n][q] / nodes.len() as f64;
            }
        }
        let centroid = spec.centre.unwrap_or(centroid);
        for &n in &nodes {
            for q in 0..6 {
                let Some(e) = dofs.equation[6 * n + q] else {
                    return Err(ModesError::input(
                        c,
                        format!("member node {n} has DOF {} held by the model's [[fix]]; a rigid spider needs free member nodes", q + 1),
                    ));
                };
                if self.taken(e) {
                    return Err(ModesError::input(
                        c,
                        format!("member node {n} belongs to two spiders"),
                    ));
                }
                self.dependent[e] = self.interfaces.len();
            }
        }
        self.spiders.push(self.interfaces.len());
        self.interfaces.push(ResolvedInterface {
            name: name.to_string(),
            position: centroid,
            node: None,
            spider: Some(Spider::Rigid),
            members: nodes,
            dofs: [None; 6],
        });
        Ok(())
    }

    /// Numbers the space: the independent model DOFs, then six DOFs per spider node;
    /// single-node interfaces, resolved to model equations, are renumbered. Returns the
    /// model-DOF -> space-DOF index (`usize::MAX`: dependent) and the space size.
    fn number(&mut self, context: &str) -> Result<(Vec<usize>, usize)> {
        let nf = self.dependent.len();
        let mut index = vec![usize::MAX; nf];
        let mut n = 0;
        for e in 0..nf {
            if !self.taken(e) {
                index[e] = n;
                n += 1;
            }
        }
        for itf in self.interfaces.iter_mut().filter(|i| i.spider.is_none()) {
            for d in itf.dofs.iter_mut().flatten() {
                if index[*d] == usize::MAX {
                    return Err(ModesError::input(
                        format!("{context}: interface \"{}\"", itf.name),
                        "its node is also a member of a spider; give it its own node",
                    ));
                }
                *d = index[*d];
            }
        }
        for &r in &self.spiders {
            self.interfaces[r].dofs = [0, 1, 2, 3, 4, 5].map(|q| Some(n + q));
            n += 6;
        }
        Ok((index, n))
    }

    /// For each space DOF: the point it moves (model coordinates) and its component.
    fn sites(
        &self,
        model: &Model,
        index: &[usize],
        node_of: &[(usize, usize)],
        n: usize,
    ) -> Vec<([f64; 3], usize)> {
        let mut sites = vec![([0.0; 3], 0usize); n];
        for (e, &d) in index.iter().enumerate() {
            if d != usize::MAX {
                let (node, q) = node_of[e];
                sites[d] = (model.mesh.nodes[node], q);
            }
        }
        for &r in &self.spiders {
            for q in 0..6 {
                sites[self.interfaces[r].dofs[q].unwrap()] = (self.interfaces[r].position, q);
            }
        }
        sites
    }

    /// Every model free DOF in space DOFs (`u_model = T u_space`): itself, a rigid
    /// spider member `u_j = u_m + theta_m x r_j`, `theta_j = theta_m`, or an averaging
    /// spider's dependent DOF `u_d = Gd^-1 (u_ref - G_o u_o)`.
    fn t_rows(
        &self,
        model: &Model,
        index: &[usize],
        node_of: &[(usize, usize)],
    ) -> Vec<Vec<(usize, f64)>> {
        (0..index.len())
            .map(|e| {
                let row = if let Some((a, k)) = self.avg_dep[e] {
                    let (r, avg) = &self.averages[a];
                    let m0 = self.interfaces[*r].dofs[0].unwrap();
                    let mut row: Vec<(usize, f64)> =
                        (0..6).map(|j| (m0 + j, avg.gd_inv[k][j])).collect();
                    for (o, col) in &avg.others {
                        row.push((index[*o], col[k]));
                    }
                    row
                } else if self.dependent[e] == usize::MAX {
                    vec![(index[e], 1.0)]
                } else {
                    let itf = &self.interfaces[self.dependent[e]];
                    let m0 = itf.dofs[0].unwrap();
                    let (node, q) = node_of[e];
                    let x = model.mesh.nodes[node];
                    let r = [
                        x[0] - itf.position[0],
                        x[1] - itf.position[1],
                        x[2] - itf.position[2],
                    ];
                    match q {
                        0 => vec![(m0, 1.0), (m0 + 4, r[2]), (m0 + 5, -r[1])],
                        1 => vec![(m0 + 1, 1.0), (m0 + 5, r[0]), (m0 + 3, -r[2])],
                        2 => vec![(m0 + 2, 1.0), (m0 + 3, r[1]), (m0 + 4, -r[0])],
                        _ => vec![(m0 + q, 1.0)],
                    }
                };
                row.into_iter().filter(|&(_, v)| v != 0.0).collect()
            })
            .collect()
    }
}

/// Model node and component of each free DOF.
fn node_of(dofs: &DofMap) -> Vec<(usize, usize)> {
    let mut node_of = vec![(0usize, 0usize); dofs.free];
    for (g, e) in dofs.equation.iter().enumerate() {
        if let Some(e) = e {
            node_of[*e] = (g / 6, g % 6);
        }
    }
    node_of
}

/// The interface DOFs B (in interface order) and the interior DOFs I, with each space
/// DOF's place: `Ok(index in I)` or `Err(index in B)`.
#[allow(clippy::type_complexity)]
fn partition(
    interfaces: &[ResolvedInterface],
    n: usize,
    context: &str,
) -> Result<(
    Vec<usize>,
    Vec<usize>,
    Vec<std::result::Result<usize, usize>>,
)> {
    let b: Vec<usize> = interfaces
        .iter()
        .flat_map(|itf| itf.dofs.iter().flatten().copied())
        .collect();
    let mut part = vec![Ok(usize::MAX); n];
    for (kb, &d) in b.iter().enumerate() {
        if part[d] != Ok(usize::MAX) {
            return Err(ModesError::input(
                context,
                "two interfaces share a node; give each interface its own node",
            ));
        }
        part[d] = Err(kb);
    }
    let mut i = Vec::with_capacity(n - b.len());
    for d in 0..n {
        if part[d] == Ok(usize::MAX) {
            part[d] = Ok(i.len());
            i.push(d);
        }
    }
    Ok((b, i, part))
}

/// `T^T A T` by expanding triplets; duplicates are summed.
fn transform(
    a: &SparseColMat<usize, f64>,
    t: &[Vec<(usize, f64)>],
    n: usize,
) -> Result<SparseColMat<usize, f64>> {
    let ar = a.as_ref();
    let mut trip = Vec::with_capacity(ar.compute_nnz());
    for j in 0..a.ncols() {
        for (i, v) in ar.row_idx_of_col(j).zip(ar.val_of_col(j)) {
            for &(si, ti) in &t[i] {
                for &(sj, tj) in &t[j] {
                    trip.push(Triplet::new(si, sj, ti * tj * v));
                }
            }
        }
    }
    SparseColMat::try_new_from_triplets(n, n, &trip)
        .map_err(|e| ModesError::Numeric(format!("spider transformation: {e:?}")))
}

/// An averaging (RBE3-like) spider: the interface node moves as the members' average,
/// `u_ref = G u_members` with translations the mean of the member translations (carried
/// to the interface node at `x_ref` as a rigid motion, `u_ref = u_c + theta x (x_ref - c)`,
/// as NASTRAN's RBE3 does for a REFGRID off the centroid c) and the
/// rotation the least-squares rotation of the members about their centroid,
/// `theta = J_e^-1 (sum r_i x u_i + eps sum theta_i)`, `J_e = sum (|r|^2 I - r r^T) + eps n I`
/// (unit weights; eps = 1e-6 of the mean of J's diagonal, so a collinear set takes the
/// member rotations about its line). Adds no stiffness: six member DOFs (chosen by
/// pivoting on G) become dependent, `u_d = G_d^-1 (u_ref - G_o u_o)`, a change of
/// variables of the same structure (MSC Nastran RBE3 with UM; the interface node is
/// independent so it can carry constraint modes).
struct AverageSpider {
    /// The interface node: `x_ref`, the centroid by default.
    centre: [f64; 3],
    /// Model free DOFs that become dependent.
    dependent: [usize; 6],
    gd_inv: [[f64; 6]; 6],
    /// Other member DOFs and their coefficients in the six dependent rows: `-Gd^-1 G_o`.
    others: Vec<(usize, [f64; 6])>,
}

fn average_spider(
    model: &Model,
    dofs: &DofMap,
    nodes: &[usize],
    x_ref: Option<[f64; 3]>,
    c: &str,
) -> Result<AverageSpider> {
    let nm = nodes.len() as f64;
    let mut centroid = [0.0; 3];
    for &n in nodes {
        for q in 0..3 {
            centroid[q] += model.mesh.nodes[n][q] / nm;
        }
    }
    let rel = |n: usize| [0, 1, 2].map(|q| model.mesh.nodes[n][q] - centroid[q]);
    let mut j = [[0.0f64; 3]; 3];
    for &n in nodes {
        let r = rel(n);
        let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        for a in 0..3 {
            for b in 0..3 {
                j[a][b] += if a == b { rr } else { 0.0 } - r[a] * r[b];
            }
        }
    }
    let eps = 1e-6 * (j[0][0] + j[1][1] + j[2][2]) / 3.0 / nm + 1e-12;
    let je = Mat::<f64>::from_fn(3, 3, |a, b| j[a][b] + if a == b { eps * nm } else { 0.0 });
    let je_inv = invert(&je);
    let centre = x_ref.unwrap_or(centroid);
    let d = [0, 1, 2].map(|q| centre[q] - centroid[q]);
    // theta x d = -skew(d) theta: the translation rows gain -skew(d) times the rotation's.
    let offset = |g: &mut [f64; 6]| {
        let t = [g[3], g[4], g[5]];
        g[0] += t[1] * d[2] - t[2] * d[1];
        g[1] += t[2] * d[0] - t[0] * d[2];
        g[2] += t[0] * d[1] - t[1] * d[0];
    };
    // Columns of G over the members' free DOFs.
    let mut cols: Vec<(usize, [f64; 6])> = Vec::new();
    for &n in nodes {
        let r = rel(n);
        let rt = [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]; // r x u = rt u
        for q in 0..6 {
            let Some(e) = dofs.equation[6 * n + q] else {
                continue;
            };
            let mut g = [0.0; 6];
            if q < 3 {
                g[q] = 1.0 / nm;
                for a in 0..3 {
                    g[3 + a] = (0..3).map(|b| je_inv[(a, b)] * rt[b][q]).sum();
                }
            } else {
                for a in 0..3 {
                    g[3 + a] = eps * je_inv[(a, q - 3)];
                }
            }
            offset(&mut g);
            cols.push((e, g));
        }
    }
    if cols.len() < 6 {
        return Err(ModesError::input(
            c,
            "an averaging spider needs at least six free member DOFs",
        ));
    }
    let chosen = pivot_columns(&cols, c)?;
    let gd = Mat::<f64>::from_fn(6, 6, |r, k| cols[chosen[k]].1[r]);
    let gdi = invert(&gd);
    let mut gd_inv = [[0.0; 6]; 6];
    for r in 0..6 {
        for k in 0..6 {
            gd_inv[r][k] = gdi[(r, k)];
        }
    }
    let others = cols
        .iter()
        .enumerate()
        .filter(|(i, _)| !chosen.contains(i))
        .map(|(_, (e, g))| {
            let mut col = [0.0; 6];
            for r in 0..6 {
                col[r] = -(0..6).map(|k| gd_inv[r][k] * g[k]).sum::<f64>();
            }
            (*e, col)
        })
        .collect();
    Ok(AverageSpider {
        centre,
        dependent: chosen
            .iter()
            .map(|&i| cols[i].0)
            .collect::<Vec<_>>()
            .try_into()
            .unwrap(),
        gd_inv,
        others,
    })
}

/// Six well-conditioned columns of G (pivoted Gram-Schmidt on the 6-vectors, each column
/// scaled to unit norm first so translations and rotations compare): the member DOFs an
/// averaging spider makes dependent.
fn pivot_columns(cols: &[(usize, [f64; 6])], c: &str) -> Result<Vec<usize>> {
    let norms: Vec<f64> = cols
        .iter()
        .map(|(_, g)| g.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect();
    let mut work: Vec<[f64; 6]> = cols
        .iter()
        .zip(&norms)
        .map(|((_, g), nrm)| g.map(|v| v / nrm.max(1e-300)))
        .collect();
    let mut chosen = Vec::with_capacity(6);
    for _ in 0..6 {
        let (best, bn) = work
            .iter()
            .enumerate()
            .filter(|(i, _)| !chosen.contains(i))
            .map(|(i, w)| (i, w.iter().map(|v| v * v).sum::<f64>()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        if bn < 1e-20 {
            return Err(ModesError::input(
                c,
                "the averaging spider's members do not determine all six interface motions",
            ));
        }
        chosen.push(best);
        let q = work[best].map(|v| v / bn.sqrt());
        for w in work.iter_mut() {
            let d: f64 = (0..6).map(|k| w[k] * q[k]).sum();
            for k in 0..6 {
                w[k] -= d * q[k];
            }
        }
    }
    Ok(chosen)
}

/// Inverse of a small dense matrix (partial-pivoting LU).
fn invert(a: &Mat<f64>) -> Mat<f64> {
    use faer::linalg::solvers::DenseSolveCore;
    faer::linalg::solvers::PartialPivLu::new(a.as_ref()).inverse()
}
