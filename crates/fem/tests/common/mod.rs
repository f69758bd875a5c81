//! Closed-form references shared by the plate tests.
#![allow(dead_code)]

use fem::eigen::EigenOptions;
use fem::mesh::rect::Rect;
use fem::model::{FixSpec, Model};
use fem::section::SectionSpec;

/// Bending and shear constants of a specially orthotropic plate (D16 = D26 = 0).
#[derive(Clone, Copy, Debug)]
pub struct PlateConstants {
    pub d11: f64,
    pub d12: f64,
    pub d22: f64,
    pub d66: f64,
    /// Transverse shear stiffness xz and yz (force per length).
    pub s_xz: f64,
    pub s_yz: f64,
    /// Mass per area and rotary inertia per area.
    pub m0: f64,
    pub i2: f64,
}

/// Navier solution of a simply supported (hard, SS2) Mindlin plate a x b: for each
/// (m, n) the lowest root of the 3x3 problem for w = W sin(ax) sin(by),
/// psi_x = X cos(ax) sin(by), psi_y = Y sin(ax) cos(by) (Reddy, *Theory and Analysis of
/// Elastic Plates and Shells*, 2nd ed., 10.2). Returns the lowest `count` omega (rad/s).
pub fn navier_mindlin(a: f64, b: f64, c: &PlateConstants, count: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for m in 1..=12 {
        for n in 1..=12 {
            let al = m as f64 * std::f64::consts::PI / a;
            let be = n as f64 * std::f64::consts::PI / b;
            let k = [
                [
                    c.s_xz * al * al + c.s_yz * be * be,
                    c.s_xz * al,
                    c.s_yz * be,
                ],
                [
                    c.s_xz * al,
                    c.d11 * al * al + c.d66 * be * be + c.s_xz,
                    (c.d12 + c.d66) * al * be,
                ],
                [
                    c.s_yz * be,
                    (c.d12 + c.d66) * al * be,
                    c.d22 * be * be + c.d66 * al * al + c.s_yz,
                ],
            ];
            let mass = [c.m0, c.i2, c.i2];
            out.push(lowest_generalized_3x3(&k, &mass).sqrt());
        }
    }
    out.sort_by(f64::total_cmp);
    out.truncate(count);
    out
}

/// Kirchhoff thin-plate frequencies of the SS plate: omega = pi^2 (m^2/a^2 + n^2/b^2)
/// sqrt(D/rho h) for isotropic D (Leissa, *Vibration of Plates*, NASA SP-160, 1969, 4.1).
pub fn kirchhoff_ss(a: f64, b: f64, d: f64, m0: f64, count: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for m in 1..=12 {
        for n in 1..=12 {
            let k = (m as f64 / a).powi(2) + (n as f64 / b).powi(2);
            out.push(std::f64::consts::PI.powi(2) * k * (d / m0).sqrt());
        }
    }
    out.sort_by(f64::total_cmp);
    out.truncate(count);
    out
}

/// Lowest eigenvalue of K x = w M x with diagonal M, by bisection on det(K - w M)
/// started below the smallest diagonal ratio (the 3x3 is symmetric positive definite).
fn lowest_generalized_3x3(k: &[[f64; 3]; 3], m: &[f64; 3]) -> f64 {
    // Scale to the standard symmetric problem S = M^-1/2 K M^-1/2 and use the
    // trigonometric formula for a symmetric 3x3 (Smith 1961).
    let s = |i: usize, j: usize| k[i][j] / (m[i] * m[j]).sqrt();
    let (a11, a22, a33, a12, a13, a23) = (s(0, 0), s(1, 1), s(2, 2), s(0, 1), s(0, 2), s(1, 2));
    let q = (a11 + a22 + a33) / 3.0;
    let p1 = a12 * a12 + a13 * a13 + a23 * a23;
    let p2 = (a11 - q).powi(2) + (a22 - q).powi(2) + (a33 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = |x: f64, d: f64| (x - d) / p;
    let (b11, b22, b33, b12, b13, b23) =
        (b(a11, q), b(a22, q), b(a33, q), a12 / p, a13 / p, a23 / p);
    let det = b11 * (b22 * b33 - b23 * b23) - b12 * (b12 * b33 - b23 * b13)
        + b13 * (b12 * b23 - b22 * b13);
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
}

/// Simply supported plate on the built-in mesher: w and the tangential rotation held on
/// every edge; in-plane DOFs (1, 2, 6) held everywhere (they decouple from bending for a
/// symmetric section).
pub fn ss_plate(a: f64, b: f64, nx: usize, ny: usize, section: SectionSpec) -> Model {
    let mesh = Rect {
        lx: a,
        ly: b,
        nx,
        ny,
    }
    .mesh()
    .unwrap();
    let fixes = [
        FixSpec {
            nodes: "x0".into(),
            dofs: vec![3, 4],
        },
        FixSpec {
            nodes: "x1".into(),
            dofs: vec![3, 4],
        },
        FixSpec {
            nodes: "y0".into(),
            dofs: vec![3, 5],
        },
        FixSpec {
            nodes: "y1".into(),
            dofs: vec![3, 5],
        },
        FixSpec {
            nodes: "all".into(),
            dofs: vec![1, 2, 6],
        },
    ];
    Model::new(mesh, &[section], &fixes, "test".into()).unwrap()
}

pub fn isotropic(e: f64, nu: f64, density: f64, thickness: f64) -> SectionSpec {
    SectionSpec::Isotropic {
        elements: "all".into(),
        e,
        nu,
        density,
        thickness,
    }
}

/// Lowest `n` angular frequencies (rad/s) of a model, asserting the Sturm check passed.
pub fn omegas(model: &Model, n: usize, shift: Option<f64>) -> Vec<f64> {
    let opts = EigenOptions {
        modes: n,
        shift,
        ..Default::default()
    };
    let r = fem::analysis::modal_analysis(model, &opts).unwrap();
    let s = r.solution.sturm.expect("Sturm check ran");
    assert!(s.ok, "Sturm check failed: {s:?}");
    // Normwise backward error ||K phi - lambda M phi|| / ((||K|| + |lambda| ||M||) ||phi||)
    // <= 1e-12 for every mode: a backward-stable solver reaches ~1e-15. (The relative
    // residual ||.|| / ||K phi|| has a floor of eps ||K|| / lambda, ~1e-8 for the lowest
    // mode of a stiff strip, and is meaningless for rigid modes.)
    for (i, be) in r.solution.backward_errors.iter().enumerate() {
        assert!(
            *be < 1e-12,
            "mode {i} backward error {be} (residual {})",
            r.solution.residuals[i]
        );
    }
    r.solution
        .eigenvalues
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .collect()
}

pub fn assert_close_rel(got: &[f64], want: &[f64], tol: f64, what: &str) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let e = (g - w).abs() / w.abs();
        assert!(
            e < tol,
            "{what}: mode {} got {g:.6e}, reference {w:.6e}, error {e:.3e} > {tol:e}",
            i + 1
        );
    }
}
