//! Element stiffness in the element frame.
//!
//! - Membrane: bilinear, eps = [u,x, v,y, u,y + v,x], 2x2 Gauss.
//! - Bending (Mindlin, u = z theta_y, v = -z theta_x): kappa = [theta_y,x, -theta_x,y,
//!   theta_y,y - theta_x,x], membrane-bending coupling B included, 2x2 Gauss.
//! - Transverse shear by MITC4 (Dvorkin & Bathe, *Eng. Comput.* 1, 1984): the covariant
//!   shear strains are sampled at the edge midpoints, gamma_xi at (0, -1), (0, 1) and
//!   gamma_eta at (-1, 0), (1, 0), interpolated linearly across the element and mapped
//!   to Cartesian strains with the inverse Jacobian. This removes shear locking of thin
//!   plates without spurious zero-energy modes.
//! - Drilling: a penalty `alpha A66 area / 4 * sum_i (theta_z,i - omega_c)^2` tying each
//!   nodal drilling rotation to the in-plane rotation `omega = (v,x - u,y)/2` at the
//!   centre. Rigid rotations cost nothing; with alpha = 1e-3 the membrane response is
//!   changed by about 1e-3 and every theta_z has stiffness, so K stays non-singular.

use super::{jacobian, shape, ElementMatrix, ELEMENT_DOFS, GAUSS2};

/// Element stiffness (element frame) from nodal coordinates `xy` and the section matrices
/// in element axes.
pub fn stiffness(
    xy: &[[f64; 2]; 4],
    a: &[[f64; 3]; 3],
    b: &[[f64; 3]; 3],
    d: &[[f64; 3]; 3],
    h: &[[f64; 2]; 2],
    drilling: f64,
) -> ElementMatrix {
    let mut k = [[0.0; ELEMENT_DOFS]; ELEMENT_DOFS];
    let ties = tying_rows(xy);
    let mut area = 0.0;
    for &(xi, eta) in &GAUSS2 {
        let (bm, det) = strain_rows(xy, &ties, xi, eta);
        area += det;
        // Generalised constitutive matrix (8x8), symmetric.
        let mut c8 = [[0.0; 8]; 8];
        for i in 0..3 {
            for jj in 0..3 {
                c8[i][jj] = a[i][jj];
                c8[i][jj + 3] = b[i][jj];
                c8[i + 3][jj] = b[jj][i];
                c8[i + 3][jj + 3] = d[i][jj];
            }
        }
        for i in 0..2 {
            for jj in 0..2 {
                c8[6 + i][6 + jj] = h[i][jj];
            }
        }
        // k += B^T C B det, exploiting the sparsity of B's rows.
        let mut cb = [[0.0; ELEMENT_DOFS]; 8];
        for r in 0..8 {
            for s in 0..8 {
                let cv = c8[r][s] * det;
                if cv != 0.0 {
                    for col in 0..ELEMENT_DOFS {
                        cb[r][col] += cv * bm[s][col];
                    }
                }
            }
        }
        for r in 0..8 {
            for p in 0..ELEMENT_DOFS {
                let bp = bm[r][p];
                if bp != 0.0 {
                    let row = &mut k[p];
                    for q in 0..ELEMENT_DOFS {
                        row[q] += bp * cb[r][q];
                    }
                }
            }
        }
    }

    // Drilling penalty, in-plane rotation at the centre.
    let (_, dxi, deta) = shape(0.0, 0.0);
    let j = jacobian(xy, &dxi, &deta);
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let inv = [
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ];
    let mut omega = [0.0; ELEMENT_DOFS];
    for i in 0..4 {
        let nx = inv[0][0] * dxi[i] + inv[0][1] * deta[i];
        let ny = inv[1][0] * dxi[i] + inv[1][1] * deta[i];
        omega[6 * i] = -0.5 * ny;
        omega[6 * i + 1] = 0.5 * nx;
    }
    let g_scale = a[2][2].max(1e-3 * a[0][0].max(a[1][1]));
    let kd = drilling * g_scale * area / 4.0;
    for i in 0..4 {
        let mut row = omega.map(|v| -v);
        row[6 * i + 5] += 1.0;
        for p in 0..ELEMENT_DOFS {
            if row[p] != 0.0 {
                for q in 0..ELEMENT_DOFS {
                    k[p][q] += kd * row[p] * row[q];
                }
            }
        }
    }
    k
}

/// The covariant transverse shear strain rows at MITC4's four tying points: gamma_xi at
/// (0, -1) and (0, 1), gamma_eta at (-1, 0) and (1, 0).
pub(crate) fn tying_rows(xy: &[[f64; 2]; 4]) -> [[f64; ELEMENT_DOFS]; 4] {
    let tie = |xi: f64, eta: f64, along_xi: bool| -> [f64; ELEMENT_DOFS] {
        let (n, dxi, deta) = shape(xi, eta);
        let j = jacobian(xy, &dxi, &deta);
        let (dn, xd, yd) = if along_xi {
            (dxi, j[0][0], j[0][1])
        } else {
            (deta, j[1][0], j[1][1])
        };
        let mut row = [0.0; ELEMENT_DOFS];
        for i in 0..4 {
            row[6 * i + 2] = dn[i];
            row[6 * i + 3] = -n[i] * yd;
            row[6 * i + 4] = n[i] * xd;
        }
        row
    };
    [
        tie(0.0, -1.0, true),
        tie(0.0, 1.0, true),
        tie(-1.0, 0.0, false),
        tie(1.0, 0.0, false),
    ]
}

/// The generalised strain-displacement rows at (xi, eta) (element axes, element DOFs):
/// 0..3 membrane `[u,x, v,y, u,y + v,x]`, 3..6 curvature `[theta_y,x, -theta_x,y,
/// theta_y,y - theta_x,x]`, 6..8 MITC4 transverse shear `[gamma_xz, gamma_yz]`; and the
/// Jacobian's determinant.
pub(crate) fn strain_rows(
    xy: &[[f64; 2]; 4],
    ties: &[[f64; ELEMENT_DOFS]; 4],
    xi: f64,
    eta: f64,
) -> ([[f64; ELEMENT_DOFS]; 8], f64) {
    let [g_xi_a, g_xi_c, g_eta_b, g_eta_d] = ties;
    let (_, dxi, deta) = shape(xi, eta);
    let j = jacobian(xy, &dxi, &deta);
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let inv = [
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ];
    let mut nx = [0.0; 4];
    let mut ny = [0.0; 4];
    for i in 0..4 {
        nx[i] = inv[0][0] * dxi[i] + inv[0][1] * deta[i];
        ny[i] = inv[1][0] * dxi[i] + inv[1][1] * deta[i];
    }
    let mut bm = [[0.0; ELEMENT_DOFS]; 8];
    for i in 0..4 {
        let c = 6 * i;
        bm[0][c] = nx[i];
        bm[1][c + 1] = ny[i];
        bm[2][c] = ny[i];
        bm[2][c + 1] = nx[i];
        bm[3][c + 4] = nx[i];
        bm[4][c + 3] = -ny[i];
        bm[5][c + 4] = ny[i];
        bm[5][c + 3] = -nx[i];
    }
    let (wa, wc) = (0.5 * (1.0 - eta), 0.5 * (1.0 + eta));
    let (wb, wd) = (0.5 * (1.0 - xi), 0.5 * (1.0 + xi));
    for c in 0..ELEMENT_DOFS {
        let gxi = wa * g_xi_a[c] + wc * g_xi_c[c];
        let geta = wb * g_eta_b[c] + wd * g_eta_d[c];
        bm[6][c] = inv[0][0] * gxi + inv[0][1] * geta;
        bm[7][c] = inv[1][0] * gxi + inv[1][1] * geta;
    }
    (bm, det)
}
