//! The element frame E of a (possibly warped) quadrilateral.

/// Element axes and the nodes' coordinates in them.
#[derive(Clone, Copy, Debug)]
pub struct ElementFrame {
    /// `R_EW`: rows are the element's x, y, z axes expressed in world components.
    pub r_ew: [[f64; 3]; 3],
    /// Nodal coordinates projected on the mean plane, relative to the centroid.
    pub xy: [[f64; 2]; 4],
    /// Height of each node above the mean plane (warping), in length units.
    pub warp: [f64; 4],
}

/// Why an element frame cannot be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameError {
    /// The diagonals are parallel or zero: the element has no area.
    Degenerate,
    /// The element is folded or its nodes are ordered so that a Jacobian is not positive.
    Inverted,
}

impl ElementFrame {
    /// The normal is the cross product of the diagonals (the mean plane of a warped
    /// quad); x is the direction from the 1-4 edge midpoint to the 2-3 edge midpoint,
    /// made orthogonal to the normal. For a triangle stored as `[a, b, c, c]` the same
    /// rules give its own plane.
    pub fn new(x: &[[f64; 3]; 4]) -> Result<Self, FrameError> {
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let d13 = sub(x[2], x[0]);
        let d24 = sub(x[3], x[1]);
        let mut n = cross(d13, d24);
        let area2 = norm(n);
        let scale = norm(d13).max(norm(d24));
        if area2.is_nan() || area2 <= 1e-12 * scale * scale {
            return Err(FrameError::Degenerate);
        }
        n = scaled(n, 1.0 / area2);
        let v = [
            0.5 * (x[1][0] + x[2][0] - x[0][0] - x[3][0]),
            0.5 * (x[1][1] + x[2][1] - x[0][1] - x[3][1]),
            0.5 * (x[1][2] + x[2][2] - x[0][2] - x[3][2]),
        ];
        let vn = dot(v, n);
        let mut e1 = [v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]];
        let l1 = norm(e1);
        if l1.is_nan() || l1 <= 1e-12 * scale {
            return Err(FrameError::Degenerate);
        }
        e1 = scaled(e1, 1.0 / l1);
        let e2 = cross(n, e1);
        let c = [0, 1, 2].map(|k| 0.25 * (x[0][k] + x[1][k] + x[2][k] + x[3][k]));
        let mut xy = [[0.0; 2]; 4];
        let mut warp = [0.0; 4];
        for i in 0..4 {
            let d = sub(x[i], c);
            xy[i] = [dot(d, e1), dot(d, e2)];
            warp[i] = dot(d, n);
        }
        // Every corner Jacobian must be positive (convex, counter-clockwise about n);
        // a collapsed corner of a triangle has zero Jacobian there, which is allowed.
        for i in 0..4 {
            let a = xy[(i + 3) % 4];
            let b = xy[i];
            let cc = xy[(i + 1) % 4];
            let cross_z = (b[0] - a[0]) * (cc[1] - b[1]) - (b[1] - a[1]) * (cc[0] - b[0]);
            if cross_z < -1e-12 * scale * scale {
                return Err(FrameError::Inverted);
            }
        }
        Ok(Self {
            r_ew: [e1, e2, n],
            xy,
            warp,
        })
    }
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
#[inline]
fn scaled(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
