//! The highest elastic frequency a flexible body can oscillate at in any mechanism: the
//! bound an explicit integrator's step must respect (`simulate::stability`).
//!
//! Free-floating, undeformed, the body's velocities `(v_o, w, eta_dot)` (B axes) carry the
//! mass matrix (Shabana, *Dynamics of Multibody Systems*, 3rd ed., sec. 5.5)
//!
//! ```text
//!     M = [ m I      -[S0]x   L_t ]        K = diag(0, 0, Omega^2)
//!         [ [S0]x     J0      L_r ]
//!         [ L_t^T     L_r^T   I   ]
//! ```
//!
//! (mass-normalised modes, `L_t`, `L_r` the modal participations). The frame DOFs carry no
//! stiffness, so the non-zero eigenvalues of `(K, M)` are those of `Omega^2` against the
//! condensed mass `M_c = I - L^T M_rr^-1 L`. Joints are constraints, and a constraint
//! cannot raise the highest eigenvalue of a system (Rayleigh's theorem of constraint, the
//! interlacing of its eigenvalues), so the largest of them bounds the body's frequencies
//! in every mechanism it is jointed into.

use super::FlexibleBody;
use nalgebra::{DMatrix, Matrix6};

impl FlexibleBody {
    /// The highest free-floating elastic frequency (rad/s; 0 without modes): a bound on
    /// the body's frequencies in any mechanism. Falls back to the largest fixed-frame
    /// `omega_a` when the mass matrix cannot be condensed (a frame inertia that is not
    /// positive definite).
    pub fn highest_frequency(&self) -> f64 {
        let n = self.modes();
        if n == 0 {
            return 0.0;
        }
        let fixed = self.stiffness.iter().fold(0.0f64, |w, &k| w.max(k)).sqrt();
        self.condensed_highest(n).unwrap_or(fixed).max(fixed)
    }

    /// The smallest modal damping ratio `zeta_a = c_a / (2 omega_a)` of the elastic modes
    /// (0 without any).
    pub fn smallest_damping_ratio(&self) -> f64 {
        let zeta = (0..self.modes())
            .filter(|&a| self.stiffness[a] > 0.0)
            .map(|a| self.damping[a] / (2.0 * self.stiffness[a].sqrt()))
            .fold(f64::INFINITY, f64::min);
        if zeta.is_finite() {
            zeta
        } else {
            0.0
        }
    }

    /// `sqrt(lambda_max(Omega^2, M_c))`, None if `M_rr` or `M_c` is not positive definite.
    fn condensed_highest(&self, n: usize) -> Option<f64> {
        let s = self.s0.cross_matrix();
        let mut m_rr = Matrix6::<f64>::zeros();
        m_rr.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(nalgebra::Matrix3::identity() * self.mass));
        m_rr.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s));
        m_rr.fixed_view_mut::<3, 3>(3, 0).copy_from(&s);
        m_rr.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.j0);
        let m_rr = m_rr.cholesky()?;
        let l = DMatrix::from_fn(6, n, |r, a| {
            if r < 3 {
                self.lt[a][r]
            } else {
                self.lr[a][r - 3]
            }
        });
        let m_c = DMatrix::<f64>::identity(n, n) - l.transpose() * m_rr.solve(&l);
        // lambda(K, M_c) = lambda(R^-1 K R^-T) with M_c = R R^T.
        let r = m_c.cholesky()?.l();
        let k = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.stiffness));
        let rinv = r.try_inverse()?;
        let a = &rinv * k * rinv.transpose();
        let a = (&a + a.transpose()) * 0.5;
        let top = a.symmetric_eigenvalues().max();
        (top.is_finite() && top >= 0.0).then(|| top.sqrt())
    }
}
