//! The basic constraint equations of Nikravesh (1988, ch. 7) between two bodies i and j,
//! with Jacobian rows with respect to each body's `(delta r_W, delta pi_B)` (translation
//! in world axes, virtual rotation in body axes) and the acceleration right-hand side
//! gamma with `Phi_q v_dot = gamma`.
//!
//! For a body point with body vector s_B: `p_W = r + A s_B`, `delta p_W = delta r - A s~ delta pi`,
//! `p_W'' = r'' - A s~ w_dot + A w~ w~ s`. For a body vector a_B: `delta a_W = -A a~ delta pi`,
//! `a_W' = A w~ a`, `a_W'' = -A a~ w_dot + A w~ w~ a`.

use nalgebra::{Matrix3, RowVector3, Vector3};

/// The state of one body as seen by a constraint: `A`, position, body angular velocity,
/// world velocity of its origin.
#[derive(Clone, Copy, Debug)]
pub struct BodyView {
    pub r: Vector3<f64>,
    pub a: Matrix3<f64>,
    pub v: Vector3<f64>,
    pub w_b: Vector3<f64>,
}

impl BodyView {
    pub const GROUND: Self = Self {
        r: Vector3::new(0.0, 0.0, 0.0),
        a: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        v: Vector3::new(0.0, 0.0, 0.0),
        w_b: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn point(&self, s_b: &Vector3<f64>) -> Vector3<f64> {
        self.r + self.a * s_b
    }
    pub fn point_velocity(&self, s_b: &Vector3<f64>) -> Vector3<f64> {
        self.v + self.a * self.w_b.cross(s_b)
    }
    /// `A w~ w~ s`: the velocity-dependent acceleration of a body point.
    pub fn centripetal(&self, s_b: &Vector3<f64>) -> Vector3<f64> {
        self.a * self.w_b.cross(&self.w_b.cross(s_b))
    }
    pub fn vector(&self, a_b: &Vector3<f64>) -> Vector3<f64> {
        self.a * a_b
    }
    pub fn vector_rate(&self, a_b: &Vector3<f64>) -> Vector3<f64> {
        self.a * self.w_b.cross(a_b)
    }
}

/// One scalar constraint row: value, Jacobian blocks for bodies i and j, gamma.
#[derive(Clone, Copy, Debug, Default)]
pub struct Row {
    pub phi: f64,
    pub dr_i: RowVector3<f64>,
    pub dpi_i: RowVector3<f64>,
    pub dr_j: RowVector3<f64>,
    pub dpi_j: RowVector3<f64>,
    pub gamma: f64,
    /// Explicit time derivative of phi (non-zero for drivers): `Phi_dot = Phi_q v + phi_t`.
    pub phi_t: f64,
}

fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    crate::kinematics::skew(a)
}

/// Spherical: `p_j - p_i = 0`, three rows (world x, y, z).
pub fn spherical(bi: &BodyView, si: &Vector3<f64>, bj: &BodyView, sj: &Vector3<f64>) -> [Row; 3] {
    let d = bj.point(sj) - bi.point(si);
    let ji = bi.a * skew(si); // d/d pi_i of +p_i is -A s~; of -p_i is +A s~
    let jj = -(bj.a * skew(sj));
    let g = -(bj.centripetal(sj) - bi.centripetal(si));
    let mut rows = [Row::default(); 3];
    for k in 0..3 {
        let mut e = RowVector3::zeros();
        e[k] = 1.0;
        rows[k] = Row {
            phi: d[k],
            dr_i: -e,
            dpi_i: ji.row(k).into_owned(),
            dr_j: e,
            dpi_j: jj.row(k).into_owned(),
            gamma: g[k],
            phi_t: 0.0,
        };
    }
    rows
}

/// Dot-1: `a_i . b_j = 0` for body vectors a (on i) and b (on j).
pub fn dot1(bi: &BodyView, a_b: &Vector3<f64>, bj: &BodyView, b_b: &Vector3<f64>) -> Row {
    let (a, b) = (bi.vector(a_b), bj.vector(b_b));
    let (ad, bd) = (bi.vector_rate(a_b), bj.vector_rate(b_b));
    let dpi_i = -(b.transpose() * bi.a * skew(a_b));
    let dpi_j = -(a.transpose() * bj.a * skew(b_b));
    let gamma = -(b.dot(&bi.centripetal(a_b)) + a.dot(&bj.centripetal(b_b)) + 2.0 * ad.dot(&bd));
    Row {
        phi_t: 0.0,
        phi: a.dot(&b),
        dr_i: RowVector3::zeros(),
        dpi_i,
        dr_j: RowVector3::zeros(),
        dpi_j,
        gamma,
    }
}

/// Dot-2: `a_i . d = 0`, `d = p_j - p_i` between body points.
pub fn dot2(
    bi: &BodyView,
    a_b: &Vector3<f64>,
    si: &Vector3<f64>,
    bj: &BodyView,
    sj: &Vector3<f64>,
) -> Row {
    let a = bi.vector(a_b);
    let ad = bi.vector_rate(a_b);
    let d = bj.point(sj) - bi.point(si);
    let dd = bj.point_velocity(sj) - bi.point_velocity(si);
    let at = a.transpose();
    let dpi_i = -(d.transpose() * bi.a * skew(a_b)) + at * bi.a * skew(si);
    let dpi_j = -(at * bj.a * skew(sj));
    let gamma = -(d.dot(&bi.centripetal(a_b))
        + 2.0 * ad.dot(&dd)
        + a.dot(&(bj.centripetal(sj) - bi.centripetal(si))));
    Row {
        phi_t: 0.0,
        phi: a.dot(&d),
        dr_i: -at,
        dpi_i,
        dr_j: at,
        dpi_j,
        gamma,
    }
}

/// Relative rotation angle about the joint axis: `theta = atan2(y_i . x_j, x_i . x_j)` with
/// x_i, y_i, z_i on body i and x_j on body j; Jacobian `z_W . (A_j d pi_j - A_i d pi_i)`;
/// gamma for the prescribed `theta''`: `-(w_i x z) . (w_j - w_i)` (world angular velocities).
pub fn angle(
    bi: &BodyView,
    x_i: &Vector3<f64>,
    y_i: &Vector3<f64>,
    z_i: &Vector3<f64>,
    bj: &BodyView,
    x_j: &Vector3<f64>,
) -> (f64, Row) {
    let (xi, yi, zi, xj) = (
        bi.vector(x_i),
        bi.vector(y_i),
        bi.vector(z_i),
        bj.vector(x_j),
    );
    let theta = yi.dot(&xj).atan2(xi.dot(&xj));
    let wi = bi.a * bi.w_b;
    let wj = bj.a * bj.w_b;
    let zt = zi.transpose();
    let row = Row {
        phi_t: 0.0,
        phi: theta,
        dr_i: RowVector3::zeros(),
        dpi_i: -(zt * bi.a),
        dr_j: RowVector3::zeros(),
        dpi_j: zt * bj.a,
        gamma: -(wi.cross(&zi)).dot(&(wj - wi)),
    };
    (theta, row)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{p_dot, rotation};
    use nalgebra::Vector4;

    /// A body moving with constant body rates: positions and velocities at t from exact
    /// integration are compared with Phi, Phi_q v and gamma by finite differences.
    fn body_at(
        t: f64,
        r0: Vector3<f64>,
        v: Vector3<f64>,
        p0: Vector4<f64>,
        w_b: Vector3<f64>,
    ) -> BodyView {
        // Constant w_B: p(t) by RK4 substeps (exact enough for differences).
        let mut p = p0;
        let n = 200;
        let h = t / n as f64;
        for _ in 0..n {
            let k1 = p_dot(&p, &w_b);
            let k2 = p_dot(&(p + 0.5 * h * k1), &w_b);
            let k3 = p_dot(&(p + 0.5 * h * k2), &w_b);
            let k4 = p_dot(&(p + h * k3), &w_b);
            p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        BodyView {
            r: r0 + v * t,
            a: rotation(&p.normalize()),
            v,
            w_b,
        }
    }

    #[test]
    fn gamma_and_jacobian_match_finite_differences() {
        // With constant velocities (zero accelerations), Phi'' = -gamma and Phi' = Phi_q v.
        let p0 = Vector4::new(0.9, 0.1, -0.3, 0.2).normalize();
        let q0 = Vector4::new(0.7, -0.4, 0.5, 0.3).normalize();
        let (wi, wj) = (Vector3::new(0.3, -0.8, 1.1), Vector3::new(-0.5, 0.2, 0.9));
        let (vi, vj) = (Vector3::new(0.1, 0.2, -0.3), Vector3::new(-0.2, 0.4, 0.1));
        let bi = |t| body_at(t, Vector3::new(0.1, 0.2, 0.3), vi, p0, wi);
        let bj = |t| body_at(t, Vector3::new(-0.4, 0.5, 0.2), vj, q0, wj);
        let (si, sj) = (Vector3::new(0.3, -0.2, 0.5), Vector3::new(-0.1, 0.4, 0.2));
        let (a, b) = (Vector3::new(0.0, 0.6, 0.8), Vector3::new(1.0, 0.0, 0.0));
        let rows = |t: f64| -> Vec<Row> {
            let (x, y) = (bi(t), bj(t));
            let mut v = spherical(&x, &si, &y, &sj).to_vec();
            v.push(dot1(&x, &a, &y, &b));
            v.push(dot2(&x, &a, &si, &y, &sj));
            v
        };
        let h = 1e-4;
        let (r0, rp, rm) = (rows(0.0), rows(h), rows(-h));
        let b0 = bi(0.0);
        let c0 = bj(0.0);
        for (k, row) in r0.iter().enumerate() {
            let rate = (rp[k].phi - rm[k].phi) / (2.0 * h);
            let jv = row.dr_i.dot(&b0.v.transpose())
                + row.dpi_i.dot(&b0.w_b.transpose())
                + row.dr_j.dot(&c0.v.transpose())
                + row.dpi_j.dot(&c0.w_b.transpose());
            assert!(
                (rate - jv).abs() < 1e-7,
                "row {k}: Phi' {rate} vs Phi_q v {jv}"
            );
            let acc = (rp[k].phi - 2.0 * row.phi + rm[k].phi) / (h * h);
            assert!(
                (acc + row.gamma).abs() < 1e-5,
                "row {k}: Phi'' {acc} vs -gamma {}",
                -row.gamma
            );
        }
    }
}
