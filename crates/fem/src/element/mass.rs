//! Element mass in the element frame, from the section's through-thickness inertia
//! (`m0 = int rho dz`, `m1 = int rho z dz`, `m2 = int rho z^2 dz`). The kinetic energy
//! of u = u0 + z theta_y, v = v0 - z theta_x, w = w0 is integrated with 2x2 Gauss points,
//! exact for the bilinear products on parallelograms. Drilling rotations carry no mass.

use super::{jacobian, shape, ElementMatrix, ELEMENT_DOFS, GAUSS2};

/// Consistent mass with rotary inertia.
pub fn consistent_mass(xy: &[[f64; 2]; 4], m0: f64, m1: f64, m2: f64) -> ElementMatrix {
    let mut m = [[0.0; ELEMENT_DOFS]; ELEMENT_DOFS];
    for &(xi, eta) in &GAUSS2 {
        let (n, dxi, deta) = shape(xi, eta);
        let j = jacobian(xy, &dxi, &deta);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        for i in 0..4 {
            for jn in 0..4 {
                let w = n[i] * n[jn] * det;
                let (p, q) = (6 * i, 6 * jn);
                for c in 0..3 {
                    m[p + c][q + c] += m0 * w;
                }
                m[p + 3][q + 3] += m2 * w;
                m[p + 4][q + 4] += m2 * w;
                if m1 != 0.0 {
                    m[p][q + 4] += m1 * w;
                    m[p + 4][q] += m1 * w;
                    m[p + 1][q + 3] -= m1 * w;
                    m[p + 3][q + 1] -= m1 * w;
                }
            }
        }
    }
    m
}

/// Lumped (diagonal) mass by HRZ scaling of the consistent diagonal (Hinton, Rock &
/// Zienkiewicz, 1976): each field keeps its total, distributed like the diagonal. The
/// offset inertia `m1` has no diagonal form and is dropped.
pub fn lumped_mass(xy: &[[f64; 2]; 4], m0: f64, _m1: f64, m2: f64) -> ElementMatrix {
    let c = consistent_mass(xy, m0, 0.0, m2);
    let mut area = 0.0;
    for &(xi, eta) in &GAUSS2 {
        let (_, dxi, deta) = shape(xi, eta);
        let j = jacobian(xy, &dxi, &deta);
        area += j[0][0] * j[1][1] - j[0][1] * j[1][0];
    }
    let mut m = [[0.0; ELEMENT_DOFS]; ELEMENT_DOFS];
    let trans: f64 = (0..4).map(|i| c[6 * i][6 * i]).sum();
    let rot: f64 = (0..4).map(|i| c[6 * i + 3][6 * i + 3]).sum();
    for i in 0..4 {
        let p = 6 * i;
        for k in 0..3 {
            if trans > 0.0 {
                m[p + k][p + k] = c[p + k][p + k] * m0 * area / trans;
            }
        }
        for k in 3..5 {
            if rot > 0.0 {
                m[p + k][p + k] = c[p + k][p + k] * m2 * area / rot;
            }
        }
    }
    m
}
