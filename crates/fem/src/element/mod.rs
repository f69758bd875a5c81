//! The 4-node flat shell element: frame, stiffness (MITC4 bending + bilinear membrane +
//! drilling) and mass (consistent with rotary inertia, or lumped).
//!
//! Each node has 6 DOFs: translations u, v, w and rotations theta_x, theta_y, theta_z.
//! Element matrices are formed in the element frame `E` (x, y in the element's mean plane,
//! z its normal) and turned into global axes `W` by `K_W = T^T K_E T`, with `T` the
//! block-diagonal of `R_EW` (rows: the element axes in W).

mod frame;
mod mass;
mod stiffness;

pub use frame::{ElementFrame, FrameError};
pub use mass::{consistent_mass, lumped_mass};
pub use stiffness::stiffness;

/// DOFs per node.
pub const NODE_DOFS: usize = 6;
/// DOFs per element (4 nodes x 6).
pub const ELEMENT_DOFS: usize = 24;
/// A dense element matrix in row-major order.
pub type ElementMatrix = [[f64; ELEMENT_DOFS]; ELEMENT_DOFS];

/// Default drilling stiffness factor: the drilling penalty is `alpha * A66 * area`.
pub const DEFAULT_DRILLING: f64 = 1e-3;

/// Gauss points and weights of the 2x2 rule on [-1, 1]^2.
pub(crate) const GAUSS2: [(f64, f64); 4] = {
    const G: f64 = 0.577_350_269_189_625_8; // 1/sqrt(3)
    [(-G, -G), (G, -G), (G, G), (-G, G)]
};

/// Natural coordinates of the four nodes.
pub(crate) const XI: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
pub(crate) const ETA: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];

/// Bilinear shape functions and their natural derivatives at (xi, eta).
#[inline]
pub(crate) fn shape(xi: f64, eta: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let mut n = [0.0; 4];
    let mut dxi = [0.0; 4];
    let mut deta = [0.0; 4];
    for i in 0..4 {
        n[i] = 0.25 * (1.0 + XI[i] * xi) * (1.0 + ETA[i] * eta);
        dxi[i] = 0.25 * XI[i] * (1.0 + ETA[i] * eta);
        deta[i] = 0.25 * ETA[i] * (1.0 + XI[i] * xi);
    }
    (n, dxi, deta)
}

/// Jacobian `[[x_xi, y_xi], [x_eta, y_eta]]` of the planar map at a point.
#[inline]
pub(crate) fn jacobian(xy: &[[f64; 2]; 4], dxi: &[f64; 4], deta: &[f64; 4]) -> [[f64; 2]; 2] {
    let mut j = [[0.0; 2]; 2];
    for i in 0..4 {
        j[0][0] += dxi[i] * xy[i][0];
        j[0][1] += dxi[i] * xy[i][1];
        j[1][0] += deta[i] * xy[i][0];
        j[1][1] += deta[i] * xy[i][1];
    }
    j
}

/// Rotates an element matrix from element axes to global axes: `T^T K T`, and makes it
/// exactly symmetric (the products above differ in the last bit between `ij` and `ji`; a
/// bitwise symmetric K is what the Cholesky factor, which reads one triangle, solves).
pub(crate) fn to_global(k: &ElementMatrix, r: &[[f64; 3]; 3]) -> ElementMatrix {
    let mut g = rotate(k, r);
    for i in 0..ELEMENT_DOFS {
        for j in i + 1..ELEMENT_DOFS {
            let v = 0.5 * (g[i][j] + g[j][i]);
            g[i][j] = v;
            g[j][i] = v;
        }
    }
    g
}

fn rotate(k: &ElementMatrix, r: &[[f64; 3]; 3]) -> ElementMatrix {
    let mut out = [[0.0; ELEMENT_DOFS]; ELEMENT_DOFS];
    for bi in 0..8 {
        for bj in 0..8 {
            // out_IJ = R^T K_IJ R
            let mut tmp = [[0.0; 3]; 3]; // K_IJ R
            for a in 0..3 {
                for c in 0..3 {
                    let mut s = 0.0;
                    for b in 0..3 {
                        s += k[3 * bi + a][3 * bj + b] * r[b][c];
                    }
                    tmp[a][c] = s;
                }
            }
            for a in 0..3 {
                for c in 0..3 {
                    let mut s = 0.0;
                    for b in 0..3 {
                        s += r[b][a] * tmp[b][c];
                    }
                    out[3 * bi + a][3 * bj + c] = s;
                }
            }
        }
    }
    out
}
