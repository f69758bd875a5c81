//! Stress recovery (`fem::stress`) against classical sandwich theory: a sandwich
//! cantilever under a tip load (Allen 1969, Zenkert 1995: face stress `M / (b t_f d)`,
//! core shear `V / (b d)`), and a simply supported sandwich plate under uniform pressure
//! against the Navier series of first-order shear-deformation theory (Reddy 2007, 10.2).

mod common;

use fem::mesh::rect::Rect;
use fem::model::{FixSpec, Model};
use fem::section::{CoreSpec, SectionSpec, SkinSpec};
use fem::static_solve::solve_static;
use fem::stress::{stresses, PointStress};

const E: f64 = 70e9;
const NU: f64 = 0.3;
const TF: f64 = 0.5e-3;
const TC: f64 = 0.02;
const G_CORE: f64 = 100e6;

fn sandwich() -> SectionSpec {
    SectionSpec::Sandwich {
        elements: "all".into(),
        skin: SkinSpec {
            e1: E,
            e2: E,
            nu12: NU,
            g12: E / (2.0 * (1.0 + NU)),
            density: 2700.0,
            thickness: TF,
        },
        core: CoreSpec {
            g13: G_CORE,
            g23: G_CORE,
            density: 50.0,
            thickness: TC,
            e1: None,
            e2: None,
            nu12: None,
            g12: None,
        },
        angle: 0.0,
    }
}

/// The x of element e's centroid.
fn centroid_x(model: &Model, e: usize) -> f64 {
    model.mesh.elements[e]
        .nodes
        .iter()
        .map(|&n| model.mesh.nodes[n][0])
        .sum::<f64>()
        / 4.0
}

/// The mid-plane sigma_11 of the lower (layer 0) and upper (layer 2) face sheets.
fn face_mid_s11(p: &PointStress) -> (f64, f64) {
    let mid = |layer: usize| {
        let s: Vec<f64> = p
            .surfaces
            .iter()
            .filter(|s| s.layer == layer)
            .map(|s| s.s11)
            .collect();
        s.iter().sum::<f64>() / s.len() as f64
    };
    (mid(0), mid(2))
}

/// A 1 m x 0.1 m strip (40 x 4 quads) of `section`, clamped at x = 0, with `f` down at
/// the tip spread over the tip nodes: the model and its static displacements.
fn cantilever(section: SectionSpec, f: f64) -> (Model, Vec<f64>) {
    let mesh = Rect {
        lx: 1.0,
        ly: 0.1,
        nx: 40,
        ny: 4,
    }
    .mesh()
    .unwrap();
    let fix = FixSpec {
        nodes: "x0".into(),
        dofs: vec![1, 2, 3, 4, 5, 6],
    };
    let mut model = Model::new(mesh, &[section], &[fix], "cantilever".into()).unwrap();
    let tip = model.mesh.node_sets["x1"].clone();
    for &n in &tip {
        model
            .nodal_loads
            .push((n, [0.0, 0.0, -f / tip.len() as f64, 0.0, 0.0, 0.0]));
    }
    let u = solve_static(&model).unwrap().displacements;
    (model, u)
}

#[test]
fn sandwich_cantilever_face_stress_and_core_shear_match_sandwich_beam_theory() {
    // 1 m x 0.1 m strip clamped at x = 0, 100 N down at the tip, spread over the tip
    // nodes. At a section x: M = F (L - x), V = F; the faces carry M as +-M / d over
    // b t_f, the core V as V / (b d), d = tc + tf. Checked at every element centroid in
    // 0.2 L <= x <= 0.8 L (away from the clamp's and the load's local effects), 2%.
    let (l, b, f) = (1.0, 0.1, 100.0);
    let (model, u) = cantilever(sandwich(), f);
    let st = stresses(&model, &u);
    let d = TC + TF;
    // Per station x (a column of 4 elements across the width): beam theory gives the
    // resultants, so the faces' stress and the core's shear are averaged over the width.
    // Element by element the faces agree too; the core shear does not: a Mindlin plate
    // with nu != 0 has a shear boundary layer at its free edges (the twisting moment
    // turned into edge shear), +-4.6% here, which the width mean cancels exactly.
    let (mut checked, mut worst_face, mut worst_core) = (0, 0.0f64, 0.0f64);
    let ny = 4;
    for col in 0..st.len() / ny {
        let elems: Vec<usize> = (0..ny).map(|j| col + j * (st.len() / ny)).collect();
        let x = centroid_x(&model, elems[0]);
        if !(0.2 * l..=0.8 * l).contains(&x) {
            continue;
        }
        let face = f * (l - x) / (b * TF * d);
        let core = f / (b * d);
        let mut shear = 0.0;
        for &e in &elems {
            let centre = &st[e][4];
            assert!(centre.core);
            assert!((centroid_x(&model, e) - x).abs() < 1e-12);
            let (lower, upper) = face_mid_s11(centre);
            // Hogging: the upper face in tension, the lower in compression.
            worst_face = worst_face
                .max((upper - face).abs() / face)
                .max((lower + face).abs() / face);
            shear += centre.transverse_shear[0].abs() / ny as f64;
        }
        worst_core = worst_core.max((shear - core).abs() / core);
        checked += 1;
    }
    eprintln!("cantilever: {checked} stations, face stress error {worst_face:.2e}, core shear error {worst_core:.2e}");
    assert!(checked >= 24, "{checked}");
    assert!(worst_face < 0.02, "face stress error {worst_face}");
    assert!(worst_core < 0.02, "core shear error {worst_core}");
}

#[test]
fn simply_supported_sandwich_plate_face_stress_matches_the_navier_fsdt_series() {
    // 1 m square, uniform pressure q, simply supported (SS2). Navier (FSDT): per odd
    // (m, n) the 3x3 system for (W, X, Y) with load 16 q / (pi^2 m n) on w; the centre
    // moment M_x = -(D11 alpha X + D12 beta Y) sin(m pi / 2) sin(n pi / 2), the faces'
    // stress M_x / (t_f d). Against the mean of the four elements at the centre, 2%.
    let (a, q) = (1.0, 1e4);
    let model = {
        let mut m = common::ss_plate(a, a, 24, 24, sandwich());
        m.pressures = (0..m.mesh.elements.len()).map(|e| (e, q)).collect();
        m
    };
    let u = solve_static(&model).unwrap().displacements;
    let st = stresses(&model, &u);
    // The section's constants (classical sandwich, thin faces, the code's own H is the
    // same G d^2 / tc; D from the faces about the mid-plane and about their own axes).
    let d = TC + TF;
    let qbar = E / (1.0 - NU * NU);
    let d11 = qbar * (2.0 * TF * (d / 2.0).powi(2) + 2.0 * TF.powi(3) / 12.0);
    let d12 = NU * d11;
    let d66 = (1.0 - NU) / 2.0 * d11;
    let s = G_CORE * d * d / TC;
    let mut mx = 0.0;
    for m in (1..=79).step_by(2) {
        for n in (1..=79).step_by(2) {
            let (al, be) = (
                m as f64 * std::f64::consts::PI / a,
                n as f64 * std::f64::consts::PI / a,
            );
            let k = [
                [s * al * al + s * be * be, s * al, s * be],
                [
                    s * al,
                    d11 * al * al + d66 * be * be + s,
                    (d12 + d66) * al * be,
                ],
                [
                    s * be,
                    (d12 + d66) * al * be,
                    d11 * be * be + d66 * al * al + s,
                ],
            ];
            let qmn = 16.0 * q / (std::f64::consts::PI.powi(2) * (m * n) as f64);
            let x = solve3(&k, [qmn, 0.0, 0.0]);
            let sign = if ((m + n) / 2) % 2 == 0 { 1.0 } else { -1.0 };
            mx += -(d11 * al * x[1] + d12 * be * x[2]) * sign;
        }
    }
    let face = mx.abs() / (TF * d);
    let centre = [a / 2.0, a / 2.0];
    let near: Vec<usize> = (0..model.mesh.elements.len())
        .filter(|&e| {
            let c = model.mesh.elements[e]
                .nodes
                .iter()
                .fold([0.0; 2], |acc, &n| {
                    [
                        acc[0] + model.mesh.nodes[n][0] / 4.0,
                        acc[1] + model.mesh.nodes[n][1] / 4.0,
                    ]
                });
            (c[0] - centre[0]).abs() < a / 24.0 && (c[1] - centre[1]).abs() < a / 24.0
        })
        .collect();
    assert_eq!(near.len(), 4);
    let mean = near
        .iter()
        .map(|&e| {
            let (lower, upper) = face_mid_s11(&st[e][4]);
            0.5 * (upper - lower).abs()
        })
        .sum::<f64>()
        / 4.0;
    eprintln!("SS plate: centre face stress {mean:.5e} vs Navier FSDT {face:.5e}");
    assert!((mean - face).abs() / face < 0.02, "{mean} vs {face}");
}

/// Solves a 3x3 system by Cramer's rule.
fn solve3(k: &[[f64; 3]; 3], f: [f64; 3]) -> [f64; 3] {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(k);
    [0, 1, 2].map(|c| {
        let mut m = *k;
        for r in 0..3 {
            m[r][c] = f[r];
        }
        det(&m) / d
    })
}

#[test]
fn homogeneous_cantilever_surfaces_carry_the_beam_bending_stress() {
    // One isotropic layer, 4 mm: bottom, middle and top at the centroid; beam theory
    // sigma = +-6 M / (b t^2) on the surfaces (width mean, as above), 0 at the middle;
    // von Mises of the uniaxial state equals |sigma_11| where sigma_22 and tau_12 vanish
    // (the width mean of sigma_22 is zero by equilibrium of the free edges).
    let (l, b, f, t) = (1.0, 0.1, 20.0, 4e-3);
    let (model, u) = cantilever(common::isotropic(E, NU, 2700.0, t), f);
    let st = stresses(&model, &u);
    let ny = 4;
    let mut worst = 0.0f64;
    for col in 0..st.len() / ny {
        let x = centroid_x(&model, col);
        if !(0.2 * l..=0.8 * l).contains(&x) {
            continue;
        }
        let sigma = 6.0 * f * (l - x) / (b * t * t);
        let mut mean = [0.0; 3];
        for j in 0..ny {
            let p = &st[col + j * (st.len() / ny)][4];
            assert_eq!(p.surfaces.len(), 3, "bottom, middle, top");
            assert!(!p.core);
            for (k, s) in p.surfaces.iter().enumerate() {
                mean[k] += s.s11 / ny as f64;
            }
        }
        worst = worst
            .max((mean[0] + sigma).abs() / sigma)
            .max((mean[2] - sigma).abs() / sigma)
            .max(mean[1].abs() / sigma);
    }
    eprintln!("homogeneous cantilever: surface stress error {worst:.2e}");
    assert!(worst < 0.02, "{worst}");
}
