//! The geometric (stress) stiffness of the flat shell under a membrane stress field:
//! the second-order work of the in-plane stress resultants `N = [Nxx, Nyy, Nxy]` (force
//! per length, element axes) on the displacement gradients,
//!
//! ```text
//! U_G = 1/2 int_A  sum_{u in (u, v, w)}  grad(u)^T [Nxx Nxy; Nxy Nyy] grad(u)  dA,
//! K_G[a i, b i] = int_A  grad(N_a)^T [Nxx Nxy; Nxy Nyy] grad(N_b)  dA   (i = u, v, w)
//! ```
//!
//! with the bilinear shape functions N_a and 2x2 Gauss (Cook, Malkus, Plesha and Witt,
//! *Concepts and Applications of Finite Element Analysis*, 4th ed., sec. 18.3). The
//! in-plane translations carry the same term as w, so a rigid rotation of the prestressed
//! element stores no energy to first order. Rotations carry none (the thin-plate form).

use super::{jacobian, shape, ElementMatrix, GAUSS2, NODE_DOFS};

/// `K_G` of one element (element axes, `xy` its nodes in the element plane) under the
/// uniform membrane resultants `n = [Nxx, Nyy, Nxy]`.
pub fn geometric_stiffness(xy: &[[f64; 2]; 4], n: [f64; 3]) -> ElementMatrix {
    let mut k = [[0.0; 24]; 24];
    for &(xi, eta) in &GAUSS2 {
        let (_, dxi, deta) = shape(xi, eta);
        let j = jacobian(xy, &dxi, &deta);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        // grad N = J^-1 [dN/dxi, dN/deta].
        let mut gx = [0.0; 4];
        let mut gy = [0.0; 4];
        for a in 0..4 {
            gx[a] = (j[1][1] * dxi[a] - j[0][1] * deta[a]) / det;
            gy[a] = (-j[1][0] * dxi[a] + j[0][0] * deta[a]) / det;
        }
        for a in 0..4 {
            for b in 0..4 {
                let s = (gx[a] * (n[0] * gx[b] + n[2] * gy[b])
                    + gy[a] * (n[2] * gx[b] + n[1] * gy[b]))
                    * det;
                for i in 0..3 {
                    k[NODE_DOFS * a + i][NODE_DOFS * b + i] += s;
                }
            }
        }
    }
    k
}
