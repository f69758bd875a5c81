//! Triangular solves with the supernodal factor for a block of `B` right-hand sides stored
//! interleaved (row i of the block is `x[i]`, one `[f64; B]`): the Lanczos operator's
//! kernel.
//!
//! faer's supernodal solve calls a dense triangular solve and a matrix product per
//! supernode; a shell model's factor has tens of thousands of supernodes of a few columns,
//! where those calls' set-up costs more than their arithmetic (the application measured
//! at 7-8x its memory floor, docs/performance.md). Here each supernode is one pass over
//! its columns: four columns of L at a time against whole rows of the block, so every
//! value of L is read once from memory per solve and the block's rows stay in cache. The
//! arithmetic per value of L is `B` fused multiply-adds; with `B = 8` the solve is bound by
//! reading L, the floor `8 nnz(L)` bytes per triangular solve.
//!
//! Supernode `s` holds columns `start..start + w` of L as a column-major
//! `(w + p) x w` block: the dense lower triangle on top, then the `p` rows of its pattern.
//!
//! ```text
//! forward  (L x = b):   x_s <- L_ss^-1 x_s;          x_P <- x_P - L_Ps x_s
//! backward (L^T x = b): x_s <- x_s - L_Ps^T x_P;     x_s <- L_ss^-T x_s
//! ```

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::SparseColMatRef;

type Symbolic = SymbolicSupernodalCholesky<usize>;

type Row<const B: usize> = [f64; B];

/// One supernode: its first column, width, pattern and values.
struct Node<'a> {
    start: usize,
    width: usize,
    pattern: &'a [usize],
    values: &'a [f64],
}

fn node<'a>(sym: &'a Symbolic, values: &'a [f64], s: usize) -> Node<'a> {
    let start = sym.supernode_begin()[s];
    let width = sym.supernode_end()[s] - start;
    let pattern = sym.supernode(s).pattern();
    let v = &values[sym.col_ptr_for_val()[s]..sym.col_ptr_for_val()[s + 1]];
    Node {
        start,
        width,
        pattern,
        values: v,
    }
}

/// `a b + c`, fused where the CPU has FMA (`F`; elsewhere `mul_add` would be a library
/// call per element).
#[inline(always)]
fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

#[inline(always)]
fn axpy<const B: usize, const F: bool>(y: &mut Row<B>, a: f64, x: &Row<B>) {
    for c in 0..B {
        y[c] = madd::<F>(-a, x[c], y[c]);
    }
}

/// The values of `D` consecutive columns of a node from row `from` to its end.
#[inline(always)]
fn panel<'a, const D: usize>(n: &Node<'a>, j: usize, from: usize) -> [&'a [f64]; D] {
    let ld = n.width + n.pattern.len();
    std::array::from_fn(|a| &n.values[(j + a) * ld + from..(j + a + 1) * ld])
}

/// `row -= sum_a cols[a][k] xs[a]` for the k-th row of the target set.
#[inline(always)]
fn subtract<const B: usize, const D: usize, const F: bool>(
    row: &mut Row<B>,
    cols: &[&[f64]; D],
    k: usize,
    xs: &[Row<B>; D],
) {
    for c in 0..B {
        let mut acc = row[c];
        for a in 0..D {
            acc = madd::<F>(-cols[a][k], xs[a][c], acc);
        }
        row[c] = acc;
    }
}

/// `acc[a] += cols[a][k] row` for the k-th row of the source set.
#[inline(always)]
fn gather<const B: usize, const D: usize, const F: bool>(
    acc: &mut [Row<B>; D],
    cols: &[&[f64]; D],
    k: usize,
    row: &Row<B>,
) {
    for a in 0..D {
        for c in 0..B {
            acc[a][c] = madd::<F>(cols[a][k], row[c], acc[a][c]);
        }
    }
}

/// A panel's values split into the rest of the diagonal block and the pattern rows,
/// each of the length of its row set (so the loops below index without bounds checks).
#[inline(always)]
fn split<'a, const D: usize>(n: &Node<'a>, j: usize) -> ([&'a [f64]; D], [&'a [f64]; D]) {
    let below = n.width - j - D;
    let cols = panel::<D>(n, j, j + D);
    let inner = cols.map(|c| &c[..below]);
    let outer = cols.map(|c| &c[below..]);
    assert!(outer.iter().all(|c| c.len() == n.pattern.len()));
    (inner, outer)
}

/// `x_t -= sum_a L[t, j + a] x_{j + a}` over the rows t below a panel of `D` columns:
/// the rest of the diagonal block (rows `j + D .. w`), then the pattern.
#[inline(always)]
fn panel_update<const B: usize, const D: usize, const F: bool>(
    n: &Node<'_>,
    j: usize,
    x: &mut [Row<B>],
) {
    let xs: [Row<B>; D] = std::array::from_fn(|a| x[n.start + j + a]);
    let (inner, outer) = split::<D>(n, j);
    let block = &mut x[n.start + j + D..n.start + n.width];
    for (k, row) in block.iter_mut().enumerate() {
        subtract::<B, D, F>(row, &inner, k, &xs);
    }
    for (k, &r) in n.pattern.iter().enumerate() {
        subtract::<B, D, F>(&mut x[r], &outer, k, &xs);
    }
}

/// `x_{j + a} -= sum_t L[t, j + a] x_t` over the rows t below a panel of `D` columns.
#[inline(always)]
fn panel_gather<const B: usize, const D: usize, const F: bool>(
    n: &Node<'_>,
    j: usize,
    x: &mut [Row<B>],
) {
    let (inner, outer) = split::<D>(n, j);
    let mut acc = [[0.0; B]; D];
    let block = &x[n.start + j + D..n.start + n.width];
    for (k, row) in block.iter().enumerate() {
        gather::<B, D, F>(&mut acc, &inner, k, row);
    }
    for (k, &r) in n.pattern.iter().enumerate() {
        gather::<B, D, F>(&mut acc, &outer, k, &x[r]);
    }
    for (a, acc) in acc.iter().enumerate() {
        for c in 0..B {
            x[n.start + j + a][c] -= acc[c];
        }
    }
}

/// Panels of four columns (the last one narrower): enough independent accumulators to
/// keep the multiply-add units busy while each row of the block is read once per panel.
const PANEL: usize = 4;

#[inline(always)]
fn forward_node<const B: usize, const F: bool>(n: &Node<'_>, x: &mut [Row<B>]) {
    let ld = n.width + n.pattern.len();
    let mut j = 0;
    while j < n.width {
        let d = PANEL.min(n.width - j);
        // The panel's own triangle.
        for a in 0..d {
            let col = &n.values[(j + a) * ld..(j + a + 1) * ld];
            let xa = x[n.start + j + a].map(|v| v / col[j + a]);
            x[n.start + j + a] = xa;
            for b in a + 1..d {
                axpy::<B, F>(&mut x[n.start + j + b], col[j + b], &xa);
            }
        }
        match d {
            4 => panel_update::<B, 4, F>(n, j, x),
            3 => panel_update::<B, 3, F>(n, j, x),
            2 => panel_update::<B, 2, F>(n, j, x),
            _ => panel_update::<B, 1, F>(n, j, x),
        }
        j += d;
    }
}

#[inline(always)]
fn backward_node<const B: usize, const F: bool>(n: &Node<'_>, x: &mut [Row<B>]) {
    let ld = n.width + n.pattern.len();
    // The forward pass's panels, last first.
    let mut j = n.width.div_ceil(PANEL) * PANEL;
    while j > 0 {
        j -= PANEL;
        let d = PANEL.min(n.width - j);
        match d {
            4 => panel_gather::<B, 4, F>(n, j, x),
            3 => panel_gather::<B, 3, F>(n, j, x),
            2 => panel_gather::<B, 2, F>(n, j, x),
            _ => panel_gather::<B, 1, F>(n, j, x),
        }
        for a in (0..d).rev() {
            let col = &n.values[(j + a) * ld..(j + a + 1) * ld];
            let mut xa = x[n.start + j + a];
            for b in a + 1..d {
                axpy::<B, F>(&mut xa, col[j + b], &x[n.start + j + b]);
            }
            x[n.start + j + a] = xa.map(|v| v / col[j + a]);
        }
    }
}

/// The kernels over the whole factor and the product, for one instruction set (`F`).
#[inline(always)]
fn forward_all<const B: usize, const F: bool>(sym: &Symbolic, v: &[f64], x: &mut [Row<B>]) {
    for s in 0..sym.n_supernodes() {
        forward_node::<B, F>(&node(sym, v, s), x);
    }
}

#[inline(always)]
fn backward_all<const B: usize, const F: bool>(sym: &Symbolic, v: &[f64], x: &mut [Row<B>]) {
    for s in (0..sym.n_supernodes()).rev() {
        backward_node::<B, F>(&node(sym, v, s), x);
    }
}

/// `y = A x` for a symmetric A in full (both triangles) compressed-column storage, by
/// rows: column j of A is its row j, so `y_j = sum_i A_ij x_i` gathers the rows of x and
/// writes each row of y once (a scatter would read and write a row of y per value).
#[inline(always)]
fn product_all<const B: usize, const F: bool>(
    a: SparseColMatRef<'_, usize, f64>,
    x: &[Row<B>],
    y: &mut [Row<B>],
) {
    for (j, yj) in y.iter_mut().enumerate() {
        let mut acc = [0.0; B];
        for (&i, &v) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
            let xi = &x[i];
            for c in 0..B {
                acc[c] = madd::<F>(v, xi[c], acc[c]);
            }
        }
        *yj = acc;
    }
}

#[cfg(target_arch = "x86_64")]
mod fma {
    use super::*;

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn forward<const B: usize>(sym: &Symbolic, v: &[f64], x: &mut [Row<B>]) {
        forward_all::<B, true>(sym, v, x)
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn backward<const B: usize>(sym: &Symbolic, v: &[f64], x: &mut [Row<B>]) {
        backward_all::<B, true>(sym, v, x)
    }

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn product<const B: usize>(
        a: SparseColMatRef<'_, usize, f64>,
        x: &[Row<B>],
        y: &mut [Row<B>],
    ) {
        product_all::<B, true>(a, x, y)
    }
}

/// Whether this CPU has the vector instructions the fused kernels are compiled for.
fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `x <- L^-1 x` for the interleaved block `x` (permuted ordering).
pub(crate) fn forward<const B: usize>(sym: &Symbolic, values: &[f64], x: &mut [Row<B>]) {
    #[cfg(target_arch = "x86_64")]
    if has_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { fma::forward(sym, values, x) };
    }
    forward_all::<B, false>(sym, values, x)
}

/// `x <- L^-T x` for the interleaved block `x` (permuted ordering).
pub(crate) fn backward<const B: usize>(sym: &Symbolic, values: &[f64], x: &mut [Row<B>]) {
    #[cfg(target_arch = "x86_64")]
    if has_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { fma::backward(sym, values, x) };
    }
    backward_all::<B, false>(sym, values, x)
}

/// `y = A x` for interleaved blocks, A symmetric in full storage (each value read once
/// per block instead of once per vector). A nonsymmetric A gives `A^T x`.
pub(crate) fn product<const B: usize>(
    a: SparseColMatRef<'_, usize, f64>,
    x: &[Row<B>],
    y: &mut [Row<B>],
) {
    assert!(
        x.len() == a.ncols() && y.len() == a.nrows(),
        "one row per unknown"
    );
    #[cfg(target_arch = "x86_64")]
    if has_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { fma::product(a, x, y) };
    }
    product_all::<B, false>(a, x, y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eigen::SymbolicFactor;
    use faer::sparse::{SparseColMat, Triplet};
    use faer::{Mat, Par};

    /// A 2-D 9-point stencil on a 23 x 19 grid with unequal weights (full storage), SPD
    /// by diagonal dominance: its AMD factor has supernodes of one to dozens of columns.
    fn grid() -> SparseColMat<usize, f64> {
        let (nx, ny) = (23, 19);
        let id = |i: usize, j: usize| i * ny + j;
        let mut t = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let mut diag = 0.5 + 0.01 * ((i * 7 + j * 3) % 11) as f64;
                for (di, dj) in [(0, 1), (1, 0), (1, 1), (1, usize::MAX)] {
                    let (i2, j2) = (i + di, j.wrapping_add(dj));
                    if i2 < nx && j2 < ny {
                        let w = -(1.0 + 0.1 * ((i + 2 * j2) % 5) as f64);
                        t.push(Triplet::new(id(i, j), id(i2, j2), w));
                        t.push(Triplet::new(id(i2, j2), id(i, j), w));
                    }
                }
                diag += 8.0 * 1.4;
                t.push(Triplet::new(id(i, j), id(i, j), diag));
            }
        }
        SparseColMat::try_new_from_triplets(nx * ny, nx * ny, &t).unwrap()
    }

    #[test]
    fn interleaved_solves_and_product_match_faers_column_kernels() {
        let a = grid();
        let n = a.nrows();
        let sym = SymbolicFactor::new(a.as_ref()).unwrap();
        let f = sym.llt(a.as_ref(), Par::Seq).unwrap();
        // Every panel width occurs (1 to 4 columns, full and remainder), with pattern rows.
        let s = f.symbolic_supernodal();
        let widths: Vec<usize> = (0..s.n_supernodes())
            .filter(|&k| !s.supernode(k).pattern().is_empty())
            .map(|k| s.supernode_end()[k] - s.supernode_begin()[k])
            .collect();
        for r in 1..4 {
            assert!(
                widths.iter().any(|w| w % 4 == r),
                "no supernode of width {r} mod 4"
            );
        }
        assert!(
            widths.iter().any(|&w| w > 8),
            "no wide supernode: {widths:?}"
        );
        let x = Mat::<f64>::from_fn(n, 8, |i, c| ((i * 31 + c * 17) % 23) as f64 - 11.0);
        let rows = |m: &Mat<f64>| -> Vec<[f64; 8]> {
            (0..n).map(|i| std::array::from_fn(|c| m[(i, c)])).collect()
        };
        let worst = |m: &Mat<f64>, r: &[[f64; 8]]| {
            let mut d: f64 = 0.0;
            for i in 0..n {
                for c in 0..8 {
                    d = d.max((m[(i, c)] - r[i][c]).abs() / m.norm_max());
                }
            }
            d
        };
        // Reference: faer's supernodal solve on the same factor (column storage).
        let mut work = f.workspace(8);
        let (mut fwd, mut bwd) = (x.clone(), x.clone());
        f.forward(fwd.as_mut(), &mut work);
        f.backward(bwd.as_mut(), &mut work);
        let (mut fi, mut bi) = (rows(&x), rows(&x));
        f.forward_interleaved(&mut fi);
        f.backward_interleaved(&mut bi);
        assert!(worst(&fwd, &fi) < 1e-13, "forward {:e}", worst(&fwd, &fi));
        assert!(worst(&bwd, &bi) < 1e-13, "backward {:e}", worst(&bwd, &bi));
        // Reference: faer's sparse-dense product.
        let mut ax = Mat::<f64>::zeros(n, 8);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            ax.as_mut(),
            faer::Accum::Replace,
            a.as_ref(),
            x.as_ref(),
            1.0,
            Par::Seq,
        );
        let mut pi = vec![[0.0; 8]; n];
        product(a.as_ref(), &rows(&x), &mut pi);
        assert!(worst(&ax, &pi) < 1e-14, "product {:e}", worst(&ax, &pi));
        // The kernels without FMA (other CPUs) give the same results.
        let (s, v) = (f.symbolic_supernodal(), f.values());
        let (mut pf, mut pb, mut pp) = (rows(&x), rows(&x), vec![[0.0; 8]; n]);
        forward_all::<8, false>(s, v, &mut pf);
        backward_all::<8, false>(s, v, &mut pb);
        product_all::<8, false>(a.as_ref(), &rows(&x), &mut pp);
        assert!(worst(&fwd, &pf) < 1e-13 && worst(&bwd, &pb) < 1e-13 && worst(&ax, &pp) < 1e-14);
    }
}
