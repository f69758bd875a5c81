//! The kinematic block of a kept Jacobian, what every Newton solve and iteration matrix
//! reuses: the non-zeros of `G = dq'/dv` and the product `A_q G`.

use faer::Mat;

/// From `jac` (`nq` positions, `nv` velocities): G's non-zeros `(row, column, value)`
/// into `g_nonzeros` and `A_q G` (nv x nv) into `aq_g`.
///
/// G is the kinematic map: the identity on translations and modes, the Euler-parameter
/// map on rotations. Its finite differences are exactly zero where q' does not depend on
/// v, so its non-zeros (a few per velocity) replace the dense nq x nv product in every
/// Newton solve, and `A_q G` takes nv x nnz(G) multiply-adds instead of the dense
/// product's nv x nq x nv (2 ms per Jacobian on the satellite's 214 velocities). With
/// `A_q G` kept, the iteration matrix for any h follows.
pub(super) fn kinematic_block(
    jac: &Mat<f64>,
    (nq, nv): (usize, usize),
    g_nonzeros: &mut Vec<(u32, u32, f64)>,
    aq_g: &mut Mat<f64>,
) {
    g_nonzeros.clear();
    for c in 0..nv {
        for r in 0..nq {
            let g = jac[(r, nq + c)];
            if g != 0.0 {
                g_nonzeros.push((r as u32, c as u32, g));
            }
        }
    }
    aq_g.fill(0.0);
    for &(r, c, g) in g_nonzeros.iter() {
        let (r, c) = (r as usize, c as usize);
        for i in 0..nv {
            aq_g[(i, c)] += jac[(nq + i, r)] * g;
        }
    }
}
