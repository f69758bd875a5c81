//! Euler-parameter kinematics (Nikravesh, *Computer-Aided Analysis of Mechanical Systems*,
//! 1988, ch. 6). A body's orientation is `p = [e0, e1, e2, e3]`, |p| = 1; `R_WB = A(p)`.
//! Angular velocity is kept in body components `w_B` (Nikravesh's omega'), so the
//! body inertia is constant; `p_dot = 1/2 L(p)^T w_B`.

use nalgebra::{Matrix3, Matrix3x4, Quaternion, UnitQuaternion, Vector3, Vector4};

/// `A(p)`: body components to world components.
pub fn rotation(p: &Vector4<f64>) -> Matrix3<f64> {
    let (e0, e) = (p[0], Vector3::new(p[1], p[2], p[3]));
    let ee = e * e.transpose();
    (2.0 * e0 * e0 - 1.0) * Matrix3::identity() + 2.0 * (ee + e0 * skew(&e))
}

/// `L(p) = [-e, -e~ + e0 I]` (3 x 4), with `w_B = 2 L p_dot`.
pub fn l_matrix(p: &Vector4<f64>) -> Matrix3x4<f64> {
    let (e0, e1, e2, e3) = (p[0], p[1], p[2], p[3]);
    Matrix3x4::new(-e1, e0, e3, -e2, -e2, -e3, e0, e1, -e3, e2, -e1, e0)
}

/// `p_dot = 1/2 L(p)^T w_B`.
pub fn p_dot(p: &Vector4<f64>, w_b: &Vector3<f64>) -> Vector4<f64> {
    0.5 * l_matrix(p).transpose() * w_b
}

/// The skew matrix `a~` with `a~ b = a x b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// Euler parameters of a rotation matrix (Shepperd's method via nalgebra), e0 >= 0.
pub fn from_rotation(r: &Matrix3<f64>) -> Vector4<f64> {
    // Shepperd's closed form for a rotation matrix: exact to roundoff. (`from_matrix`
    // is an iterative projection that stops at about 1e-10, which a central difference
    // of 1e-6 turns into errors of 1e-4.)
    let q = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r));
    let mut p = Vector4::new(q.w, q.i, q.j, q.k);
    if p[0] < 0.0 {
        p = -p;
    }
    p
}

/// Euler parameters as a nalgebra unit quaternion (w, i, j, k).
pub fn quaternion(p: &Vector4<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(p[0], p[1], p[2], p[3]))
}

/// An orthonormal frame whose z axis is `z` (unit): x is the world axis least aligned
/// with z made orthogonal to it. Columns x, y, z.
pub fn frame_from_axis(z: &Vector3<f64>) -> Matrix3<f64> {
    let zu = z.normalize();
    let trial = if zu.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let x = (trial - zu * zu.dot(&trial)).normalize();
    let y = zu.cross(&x);
    Matrix3::from_columns(&[x, y, zu])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rotation_matches_nalgebra_and_l_gives_body_rates() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
        let p = Vector4::new(q.w, q.i, q.j, q.k);
        assert_relative_eq!(
            rotation(&p),
            q.to_rotation_matrix().into_inner(),
            epsilon = 1e-14
        );
        // w_B = 2 L p_dot for p_dot = 1/2 L^T w_B, since L L^T = I and L p = 0.
        let w = Vector3::new(0.4, -1.3, 2.2);
        let pd = p_dot(&p, &w);
        assert_relative_eq!(2.0 * l_matrix(&p) * pd, w, epsilon = 1e-14);
        assert_relative_eq!(l_matrix(&p) * p, Vector3::zeros(), epsilon = 1e-15);
        assert_relative_eq!(from_rotation(&rotation(&p)), p, epsilon = 1e-12);
    }
}
