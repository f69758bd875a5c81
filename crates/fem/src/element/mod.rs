//! The 4-node flat shell element: frame, stiffness (MITC4 bending + bilinear membrane +
//! drilling), mass (consistent with rotary inertia, or lumped) and the geometric
//! stiffness of a membrane stress field.
//!
//! Each node has 6 DOFs: translations u, v, w and rotations theta_x, theta_y, theta_z.
//! Element matrices are formed in the element frame `E` (x, y in the element's mean plane,
//! z its normal) and turned into global axes `W` by `K_W = T^T K_E T`, with `T` the
//! block-diagonal of `R_EW` (rows: the element axes in W).

mod frame;
mod geometric;
mod mass;
mod stiffness;

pub use frame::{ElementFrame, FrameError};
pub use geometric::geometric_stiffness;
pub use mass::{consistent_mass, lumped_mass};
pub use stiffness::stiffness;
pub(crate) use stiffness::{strain_rows, tying_rows};

/// DOFs per node.
pub const NODE_DOFS: usize = 6;
/// DOFs per element (4 nodes x 6).
pub const ELEMENT_DOFS: usize = 24;
/// A dense element matrix in row-major order.
pub type ElementMatrix = [[f64; ELEMENT_DOFS]; ELEMENT_DOFS];

/// Default drilling stiffness factor alpha: the drilling penalty is
/// `alpha * max(A66, 1e-3 max(A11, A22)) * area / 4` (element::stiffness; the floor keeps
/// it positive for laminates with a vanishing in-plane shear stiffness).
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

/// Warped quadrilaterals: the flat element lives on the mean plane and each node sits a
/// height `h_i` above it. Rigid links carry the node's motion to the plane,
/// `u_flat = u - h theta_y`, `v_flat = v + h theta_x` (element axes), so that rigid-body
/// motions of the warped nodes stay strain-free (MacNeal, *Nucl. Eng. Des.* 70, 1982;
/// Taylor's projection). Returns `W^T K W`.
pub fn warp_correction(k: &ElementMatrix, warp: &[f64; 4]) -> ElementMatrix {
    // W = I + sum_i h_i (e_{u_i} (x) -e_{theta_y,i} + e_{v_i} (x) e_{theta_x,i}).
    let mut kw = *k; // K W: column theta_y_i gets -h_i * column u_i, theta_x_i gets +h_i * column v_i
    for i in 0..4 {
        let h = warp[i];
        for r in 0..ELEMENT_DOFS {
            kw[r][6 * i + 4] -= h * k[r][6 * i];
            kw[r][6 * i + 3] += h * k[r][6 * i + 1];
        }
    }
    let mut out = kw; // W^T (K W): same on rows
    for i in 0..4 {
        let h = warp[i];
        for c in 0..ELEMENT_DOFS {
            out[6 * i + 4][c] -= h * kw[6 * i][c];
            out[6 * i + 3][c] += h * kw[6 * i + 1][c];
        }
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    fn rigid(x: &[[f64; 3]; 4], u0: [f64; 3], th: [f64; 3]) -> [f64; 24] {
        let mut u = [0.0; 24];
        for i in 0..4 {
            let p = x[i];
            let r = [
                th[1] * p[2] - th[2] * p[1],
                th[2] * p[0] - th[0] * p[2],
                th[0] * p[1] - th[1] * p[0],
            ];
            for k in 0..3 {
                u[6 * i + k] = u0[k] + r[k];
                u[6 * i + 3 + k] = th[k];
            }
        }
        u
    }

    #[test]
    fn rigid_motions_cost_nothing_on_a_warped_element() {
        let c = 0.3;
        let z = |p: [f64; 2]| [p[0], p[1], c * p[0] * p[1]];
        for x in [
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.1, 0.05],
                [1.1, 0.9, -0.04],
                [-0.1, 1.0, 0.06],
            ],
            [
                z([0.5, 0.5]),
                z([0.66, 0.5]),
                z([0.66, 0.66]),
                z([0.5, 0.66]),
            ],
        ] {
            let f = ElementFrame::new(&x).unwrap();
            let a = [[7.7e8, 2.3e8, 0.0], [2.3e8, 7.7e8, 0.0], [0.0, 0.0, 2.7e8]];
            let d = [[6.4e3, 1.9e3, 0.0], [1.9e3, 6.4e3, 0.0], [0.0, 0.0, 2.2e3]];
            let h = [[2.2e8, 0.0], [0.0, 2.2e8]];
            let k = to_global(
                &warp_correction(&stiffness(&f.xy, &a, &[[0.0; 3]; 3], &d, &h, 1e-3), &f.warp),
                &f.r_ew,
            );
            for (u0, th) in [
                ([1.0, 0.0, 0.0], [0.0; 3]),
                ([0.0; 3], [1.0, 0.0, 0.0]),
                ([0.0; 3], [0.0, 1.0, 0.0]),
                ([0.0; 3], [0.0, 0.0, 1.0]),
            ] {
                let u = rigid(&x, u0, th);
                let worst = (0..24)
                    .map(|r| (0..24).map(|c| k[r][c] * u[c]).sum::<f64>().abs())
                    .fold(0.0, f64::max);
                assert!(worst < 1e-6, "u0 {u0:?} theta {th:?}: force {worst:e}");
            }
        }
    }
}
