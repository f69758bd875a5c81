//! The basic constraint equations of Nikravesh (1988, ch. 7), written on marker
//! kinematics: each is a scalar function of the two markers' points and axes in W, and
//! returns its value, its gradient with respect to those points and axes
//! ([`MarkerGrad`]) and the acceleration right-hand side gamma with
//! `Phi_q v_dot = gamma`. How a point or axis moves with a body's coordinates (rigid or
//! flexible) is [`super::marker`]'s business, so every joint works on every body.

use nalgebra::Vector3;

/// A marker's point and axes in W, their rates, and the velocity-dependent part of
/// their accelerations (`p'' = J v_dot + pq`).
#[derive(Clone, Copy, Debug, Default)]
pub struct MarkerState {
    pub p: Vector3<f64>,
    pub pd: Vector3<f64>,
    pub pq: Vector3<f64>,
    /// Joint-frame axes x, y, z.
    pub axes: [Vector3<f64>; 3],
    pub axes_d: [Vector3<f64>; 3],
    pub axes_q: [Vector3<f64>; 3],
}

/// Gradient of a scalar with respect to a marker's point (`dp`) and axes (`da`), W.
#[derive(Clone, Copy, Debug, Default)]
pub struct MarkerGrad {
    pub dp: Vector3<f64>,
    pub da: [Vector3<f64>; 3],
}

/// One scalar constraint row.
#[derive(Clone, Copy, Debug, Default)]
pub struct Row {
    pub phi: f64,
    pub g1: MarkerGrad,
    pub g2: MarkerGrad,
    pub gamma: f64,
    /// Explicit time derivative of phi (non-zero for drivers): `Phi_dot = Phi_q v + phi_t`.
    pub phi_t: f64,
}

impl Row {
    /// `Phi_dot - phi_t` from the markers' rates.
    pub fn rate(&self, m1: &MarkerState, m2: &MarkerState) -> f64 {
        let side = |g: &MarkerGrad, m: &MarkerState| {
            g.dp.dot(&m.pd) + (0..3).map(|k| g.da[k].dot(&m.axes_d[k])).sum::<f64>()
        };
        side(&self.g1, m1) + side(&self.g2, m2)
    }
}

/// Spherical: `p2 - p1 = 0`, three rows (world x, y, z).
pub fn spherical(m1: &MarkerState, m2: &MarkerState) -> [Row; 3] {
    let d = m2.p - m1.p;
    let g = -(m2.pq - m1.pq);
    let mut rows = [Row::default(); 3];
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = 1.0;
        rows[k] = Row {
            phi: d[k],
            g1: MarkerGrad {
                dp: -e,
                ..Default::default()
            },
            g2: MarkerGrad {
                dp: e,
                ..Default::default()
            },
            gamma: g[k],
            phi_t: 0.0,
        };
    }
    rows
}

/// Dot-1: `a . b = 0` for axis `i` of marker 1 and axis `j` of marker 2.
pub fn dot1(m1: &MarkerState, i: usize, m2: &MarkerState, j: usize) -> Row {
    let (a, b) = (m1.axes[i], m2.axes[j]);
    let mut g1 = MarkerGrad::default();
    let mut g2 = MarkerGrad::default();
    g1.da[i] = b;
    g2.da[j] = a;
    Row {
        phi: a.dot(&b),
        g1,
        g2,
        gamma: -(m1.axes_q[i].dot(&b)
            + a.dot(&m2.axes_q[j])
            + 2.0 * m1.axes_d[i].dot(&m2.axes_d[j])),
        phi_t: 0.0,
    }
}

/// Dot-2: `a . d = 0` for axis `i` of marker 1 and `d = p2 - p1`.
pub fn dot2(m1: &MarkerState, i: usize, m2: &MarkerState) -> Row {
    let a = m1.axes[i];
    let d = m2.p - m1.p;
    let dd = m2.pd - m1.pd;
    let mut g1 = MarkerGrad {
        dp: -a,
        ..Default::default()
    };
    g1.da[i] = d;
    let g2 = MarkerGrad {
        dp: a,
        ..Default::default()
    };
    Row {
        phi: a.dot(&d),
        g1,
        g2,
        gamma: -(m1.axes_q[i].dot(&d) + a.dot(&(m2.pq - m1.pq)) + 2.0 * m1.axes_d[i].dot(&dd)),
        phi_t: 0.0,
    }
}

/// Relative rotation angle about the joint axis, `theta = atan2(s, c)` with
/// `s = y1 . x2`, `c = x1 . x2`: exact gradient and gamma from the second derivatives of
/// atan2 (`theta'' = (c s'' - s c'')/n - 2 (c s' - s c')(c c' + s s')/n^2`, `n = c^2 + s^2`).
pub fn angle(m1: &MarkerState, m2: &MarkerState) -> (f64, Row) {
    let (x1, y1, x2) = (m1.axes[0], m1.axes[1], m2.axes[0]);
    let (x1d, y1d, x2d) = (m1.axes_d[0], m1.axes_d[1], m2.axes_d[0]);
    let (s, c) = (y1.dot(&x2), x1.dot(&x2));
    let n = (s * s + c * c).max(1e-300);
    let theta = s.atan2(c);
    let sd = y1d.dot(&x2) + y1.dot(&x2d);
    let cd = x1d.dot(&x2) + x1.dot(&x2d);
    let sq = m1.axes_q[1].dot(&x2) + y1.dot(&m2.axes_q[0]) + 2.0 * y1d.dot(&x2d);
    let cq = m1.axes_q[0].dot(&x2) + x1.dot(&m2.axes_q[0]) + 2.0 * x1d.dot(&x2d);
    let quad = (c * sq - s * cq) / n - 2.0 * (c * sd - s * cd) * (c * cd + s * sd) / (n * n);
    let mut g1 = MarkerGrad::default();
    let mut g2 = MarkerGrad::default();
    g1.da[0] = -s / n * x2;
    g1.da[1] = c / n * x2;
    g2.da[0] = (c * y1 - s * x1) / n;
    (
        theta,
        Row {
            phi: theta,
            g1,
            g2,
            gamma: -quad,
            phi_t: 0.0,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, UnitQuaternion};

    /// A marker moving with constant body rates: its state at t from the exact rotation
    /// `exp(t w~)`; points accelerate only through the rotation.
    fn marker_at(
        t: f64,
        r0: Vector3<f64>,
        v: Vector3<f64>,
        q0: UnitQuaternion<f64>,
        w_w: Vector3<f64>,
        s: Vector3<f64>,
    ) -> MarkerState {
        let rot = UnitQuaternion::from_scaled_axis(w_w * t) * q0;
        let a: Matrix3<f64> = rot.to_rotation_matrix().into_inner();
        let sw = a * s;
        let mut m = MarkerState {
            p: r0 + v * t + sw,
            pd: v + w_w.cross(&sw),
            pq: w_w.cross(&w_w.cross(&sw)),
            ..Default::default()
        };
        for k in 0..3 {
            let f = a.column(k).into_owned();
            m.axes[k] = f;
            m.axes_d[k] = w_w.cross(&f);
            m.axes_q[k] = w_w.cross(&w_w.cross(&f));
        }
        m
    }

    #[test]
    fn gamma_and_gradients_match_finite_differences() {
        // With constant velocities, Phi'' = -gamma and Phi' = gradient . rates.
        let q1 = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
        let q2 = UnitQuaternion::from_euler_angles(-0.4, 0.2, 0.9);
        let m1 = |t| {
            marker_at(
                t,
                Vector3::new(0.1, 0.2, 0.3),
                Vector3::new(0.1, 0.2, -0.3),
                q1,
                Vector3::new(0.3, -0.8, 1.1),
                Vector3::new(0.3, -0.2, 0.5),
            )
        };
        let m2 = |t| {
            marker_at(
                t,
                Vector3::new(-0.4, 0.5, 0.2),
                Vector3::new(-0.2, 0.4, 0.1),
                q2,
                Vector3::new(-0.5, 0.2, 0.9),
                Vector3::new(-0.1, 0.4, 0.2),
            )
        };
        let rows = |t: f64| -> Vec<Row> {
            let (a, b) = (m1(t), m2(t));
            let mut v = spherical(&a, &b).to_vec();
            v.push(dot1(&a, 0, &b, 2));
            v.push(dot1(&a, 1, &b, 1));
            v.push(dot2(&a, 0, &b));
            v.push(dot2(&a, 2, &b));
            v.push(angle(&a, &b).1);
            v
        };
        let h = 1e-4;
        let (r0, rp, rm) = (rows(0.0), rows(h), rows(-h));
        let (a0, b0) = (m1(0.0), m2(0.0));
        for (k, row) in r0.iter().enumerate() {
            let rate = (rp[k].phi - rm[k].phi) / (2.0 * h);
            let jv = row.rate(&a0, &b0);
            assert!(
                (rate - jv).abs() < 1e-7,
                "row {k}: Phi' {rate} vs gradient . rates {jv}"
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
