//! Closed-form reference solutions used by the studies (the tests keep their own copies,
//! so that a mistake here cannot hide one in the solver).

/// Navier solution of a simply supported (hard) Mindlin plate a x b with specially
/// orthotropic constants: the lowest root of the 3x3 problem for each (m, n)
/// (Reddy, *Theory and Analysis of Elastic Plates and Shells*, 10.2). Returns the lowest
/// `count` circular frequencies (rad/s). `d = [D11, D12, D22, D66]`, `s = [S_xz, S_yz]`,
/// `m0` mass and `i2` rotary inertia per area.
pub fn navier_mindlin(
    a: f64,
    b: f64,
    d: [f64; 4],
    s: [f64; 2],
    m0: f64,
    i2: f64,
    count: usize,
) -> Vec<f64> {
    let mut out = Vec::new();
    for m in 1..=12 {
        for n in 1..=12 {
            let al = m as f64 * std::f64::consts::PI / a;
            let be = n as f64 * std::f64::consts::PI / b;
            let k = [
                [s[0] * al * al + s[1] * be * be, s[0] * al, s[1] * be],
                [
                    s[0] * al,
                    d[0] * al * al + d[3] * be * be + s[0],
                    (d[1] + d[3]) * al * be,
                ],
                [
                    s[1] * be,
                    (d[1] + d[3]) * al * be,
                    d[2] * be * be + d[3] * al * al + s[1],
                ],
            ];
            let mass = [m0, i2, i2];
            // Symmetric scaling and the trigonometric solution of the 3x3 eigenproblem.
            let sc = |i: usize, j: usize| k[i][j] / (mass[i] * mass[j]).sqrt();
            let (a11, a22, a33, a12, a13, a23) =
                (sc(0, 0), sc(1, 1), sc(2, 2), sc(0, 1), sc(0, 2), sc(1, 2));
            let q = (a11 + a22 + a33) / 3.0;
            let p1 = a12 * a12 + a13 * a13 + a23 * a23;
            let p = (((a11 - q).powi(2) + (a22 - q).powi(2) + (a33 - q).powi(2) + 2.0 * p1) / 6.0)
                .sqrt();
            let (b11, b22, b33, b12, b13, b23) = (
                (a11 - q) / p,
                (a22 - q) / p,
                (a33 - q) / p,
                a12 / p,
                a13 / p,
                a23 / p,
            );
            let det = b11 * (b22 * b33 - b23 * b23) - b12 * (b12 * b33 - b23 * b13)
                + b13 * (b12 * b23 - b22 * b13);
            let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
            out.push((q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()).sqrt());
        }
    }
    out.sort_by(f64::total_cmp);
    out.truncate(count);
    out
}
