//! Cantilevered strip vs Euler-Bernoulli, free-free plate vs Leissa, patch tests, statics.

mod common;
use common::*;
use fem::assembly::assemble;
use fem::mesh::rect::Rect;
use fem::mesh::{Mesh, ShellElement};
use fem::model::{FixSpec, Model};
use fem::static_solve::solve_static;

fn strip(nx: usize, fix_in_plane: bool) -> (Model, f64, f64, f64) {
    // Steel strip L x b x h with nu = 0, so plate and beam bending stiffness agree.
    let (l, b, h, e, rho) = (1.0, 0.05, 0.005, 2.1e11, 7850.0);
    let mesh = Rect {
        lx: l,
        ly: b,
        nx,
        ny: 2,
    }
    .mesh()
    .unwrap();
    let mut fixes = vec![FixSpec {
        nodes: "x0".into(),
        dofs: vec![1, 2, 3, 4, 5, 6],
    }];
    if fix_in_plane {
        fixes.push(FixSpec {
            nodes: "all".into(),
            dofs: vec![1, 2, 6],
        });
    }
    let m = Model::new(mesh, &[isotropic(e, 0.0, rho, h)], &fixes, "strip".into()).unwrap();
    let ei = e * b * h.powi(3) / 12.0;
    (m, ei, rho * b * h, l)
}

#[test]
fn cantilever_strip_matches_euler_bernoulli() {
    // omega_n = (beta_n L)^2 sqrt(EI / (rho A L^4)), beta_n L = 1.87510, 4.69409, 7.85476
    // (Blevins, *Formulas for Natural Frequency and Mode Shape*, table 8-1). L/h = 200:
    // shear and rotary inertia change these by < 0.1%. Tolerance 1%, 40 elements.
    let (model, ei, rho_a, l) = strip(40, true);
    let reference: Vec<f64> = [1.875_104_07, 4.694_091_13, 7.854_757_44]
        .iter()
        .map(|bl: &f64| bl.powi(2) * (ei / (rho_a * l.powi(4))).sqrt())
        .collect();
    let got = omegas(&model, 3, None);
    assert_close_rel(&got, &reference, 0.01, "cantilever strip");
}

#[test]
fn cantilever_tip_load_matches_beam_deflection() {
    // delta = P L^3 / (3 EI) (+ shear P L / (k G A), 0.01% here). Tolerance 0.5%.
    let (mut model, ei, _, l) = strip(40, false);
    let p = -37.0;
    let tip = model.mesh.node_sets["x1"].clone();
    for &n in &tip {
        model
            .nodal_loads
            .push((n, [0.0, 0.0, p / tip.len() as f64, 0.0, 0.0, 0.0]));
    }
    let u = solve_static(&model).unwrap();
    assert!(
        u.backward_error < 1e-14,
        "static backward error {} (residual {})",
        u.backward_error,
        u.residual
    );
    let w: f64 = tip.iter().map(|&n| u.displacements[6 * n + 2]).sum::<f64>() / tip.len() as f64;
    let reference = p * l.powi(3) / (3.0 * ei);
    assert!(
        (w - reference).abs() / reference.abs() < 5e-3,
        "tip {w:e} vs {reference:e}"
    );
}

#[test]
fn ss_square_plate_under_pressure_matches_timoshenko() {
    // w_max = alpha q a^4 / D, alpha = 0.00406 for nu = 0.3 (Timoshenko &
    // Woinowsky-Krieger, *Theory of Plates and Shells*, table 8). Tolerance 1%.
    let (a, e, nu, h, q) = (1.0, 7.0e10, 0.3, 0.005, 2.0e3);
    let mut model = ss_plate(a, a, 32, 32, isotropic(e, nu, 2700.0, h));
    for el in 0..model.mesh.elements.len() {
        model.pressures.push((el, q));
    }
    let u = solve_static(&model).unwrap();
    let d = e * h * h * h / (12.0 * (1.0 - nu * nu));
    let reference = 0.00406 * q * a.powi(4) / d;
    let centre = 16 + 16 * 33;
    let w = u.displacements[6 * centre + 2];
    assert!(
        (w - reference).abs() / reference < 0.01,
        "centre deflection {w:e} vs {reference:e}"
    );
}

/// The free square plate of Leissa (nu = 0.3): first elastic mode
/// `omega a^2 sqrt(rho h / D) = 13.468` (*Vibration of Plates*, NASA SP-160, table 4.60).
/// h/a = 0.01; tolerance 1%. Returns the coefficient and checks the six rigid modes.
fn leissa_free_plate(a: f64, e: f64, rho: f64, shift: Option<f64>) -> f64 {
    let (nu, h) = (0.3, 0.01 * a);
    let mesh = Rect {
        lx: a,
        ly: a,
        nx: 24,
        ny: 24,
    }
    .mesh()
    .unwrap();
    let model = Model::new(mesh, &[isotropic(e, nu, rho, h)], &[], "free".into()).unwrap();
    let w = omegas(&model, 8, shift);
    let d = e * h * h * h / (12.0 * (1.0 - nu * nu));
    let scale = (d / (rho * h)).sqrt() / (a * a);
    for (i, wi) in w.iter().take(6).enumerate() {
        assert!(
            wi.abs() < 1e-3 * w[6],
            "mode {} should be rigid: {wi} vs {}",
            i + 1,
            w[6]
        );
    }
    assert!(w[6] / scale > 1.0, "seventh mode must be elastic");
    w[6] / scale
}

#[test]
fn free_free_plate_has_six_rigid_modes_then_leissa() {
    let c = leissa_free_plate(1.0, 7.0e10, 2700.0, Some(-10.0));
    assert!((c - 13.468).abs() / 13.468 < 0.01, "Leissa coefficient {c}");
}

#[test]
fn free_free_plate_needs_no_shift_in_si_or_inch_pound_units() {
    // No shift given: the solver picks one from the matrices' scale. The same plate in SI
    // (m, Pa, kg/m^3) and in inch-pound-second units (in, psi, lbf s^2/in^4: 1 m =
    // 39.37 in, 1 Pa = 1.4504e-4 psi, 1 kg/m^3 = 9.3577e-8 lbf s^2/in^4), and a soft
    // material (rubber-like E = 1e6 Pa): six rigid modes, then Leissa's 13.468 (1%).
    for (a, e, rho) in [
        (1.0, 7.0e10, 2700.0),
        (39.37, 7.0e10 * 1.4504e-4, 2700.0 * 9.3577e-8),
        (0.05, 1.0e6, 1100.0),
    ] {
        let c = leissa_free_plate(a, e, rho, None);
        assert!(
            (c - 13.468).abs() / 13.468 < 0.01,
            "a = {a}, E = {e}: Leissa coefficient {c}"
        );
    }
}

#[test]
fn free_free_with_a_zero_shift_given_is_a_clear_error() {
    // `--shift 0` given by hand still means sigma = 0: K is singular, and the message
    // says what to do.
    let mesh = Rect {
        lx: 1.0,
        ly: 1.0,
        nx: 4,
        ny: 4,
    }
    .mesh()
    .unwrap();
    let model = Model::new(
        mesh,
        &[isotropic(7e10, 0.3, 2700.0, 0.01)],
        &[],
        "free".into(),
    )
    .unwrap();
    let opts = fem::eigen::EigenOptions {
        modes: 3,
        shift: Some(0.0),
        ..Default::default()
    };
    let e = fem::analysis::modal_analysis(&model, &opts)
        .err()
        .expect("singular K must be refused")
        .to_string();
    assert!(
        e.contains("not positive definite") && e.contains("automatic"),
        "{e}"
    );
}

/// MacNeal & Harder's distorted 5-element patch (0.24 x 0.12, *Finite Elements Anal.
/// Des.* 1, 1985): interior nodes 4..8.
fn patch() -> Mesh {
    let nodes = vec![
        [0.0, 0.0, 0.0],
        [0.24, 0.0, 0.0],
        [0.24, 0.12, 0.0],
        [0.0, 0.12, 0.0],
        [0.04, 0.02, 0.0],
        [0.18, 0.03, 0.0],
        [0.16, 0.08, 0.0],
        [0.08, 0.08, 0.0],
    ];
    let q = |a, b, c, d| ShellElement {
        nodes: [a, b, c, d],
    };
    let mut m = Mesh {
        nodes,
        elements: vec![
            q(0, 1, 5, 4),
            q(1, 2, 6, 5),
            q(2, 3, 7, 6),
            q(3, 0, 4, 7),
            q(4, 5, 6, 7),
        ],
        ..Default::default()
    };
    m.compact();
    m
}

fn patch_residual(field: impl Fn([f64; 3]) -> [f64; 6]) -> (f64, f64) {
    let mesh = patch();
    let model = Model::new(
        mesh.clone(),
        &[isotropic(1e6, 0.25, 1.0, 0.001)],
        &[],
        "patch".into(),
    )
    .unwrap();
    let sys = assemble(&model);
    let u: Vec<f64> = mesh.nodes.iter().flat_map(|&x| field(x)).collect();
    let k = sys.k.as_ref();
    let mut f = vec![0.0; u.len()];
    for j in 0..u.len() {
        for (i, v) in k.row_idx_of_col(j).zip(k.val_of_col(j)) {
            f[i] += v * u[j];
        }
    }
    // Roundoff scale of each interior row: sum_j |K_ij u_j|.
    let mut scale = vec![0.0; u.len()];
    for j in 0..u.len() {
        for (i, v) in k.row_idx_of_col(j).zip(k.val_of_col(j)) {
            scale[i] += (v * u[j]).abs();
        }
    }
    let interior = f[24..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let row_scale = scale[24..].iter().fold(0.0f64, |m, v| m.max(*v));
    (interior, row_scale)
}

#[test]
fn membrane_patch_test_passes_on_distorted_patch() {
    // Linear displacement field with rigid rotation omega = (v,x - u,y)/2 = 1e-3 carried
    // by theta_z: the interior nodal forces must vanish (patch test, Irons & Razzaque 1972).
    let (interior, scale) = patch_residual(|x| {
        [
            1e-3 * (2.0 * x[0] + x[1]),
            1e-3 * (3.0 * x[0] + x[1]),
            0.0,
            0.0,
            0.0,
            1e-3,
        ]
    });
    // Interior nodal forces must vanish to roundoff of the rows' own terms.
    assert!(
        interior < 1e-12 * scale,
        "interior force {interior:e} vs row scale {scale:e}"
    );
}

#[test]
fn bending_patch_test_passes_on_distorted_patch() {
    // Constant curvature w = (kx x^2 + ky y^2 + kxy x y) / 2 with zero transverse shear:
    // theta_x = w,y, theta_y = -w,x. MITC4's edge-midpoint tying reproduces it exactly.
    let (kx, ky, kxy) = (1e-3, 2e-3, 1.5e-3);
    let (interior, scale) = patch_residual(|x| {
        let w = 0.5 * (kx * x[0] * x[0] + ky * x[1] * x[1] + kxy * x[0] * x[1]);
        let wx = kx * x[0] + 0.5 * kxy * x[1];
        let wy = ky * x[1] + 0.5 * kxy * x[0];
        [0.0, 0.0, w, wy, -wx, 0.0]
    });
    // Interior nodal forces must vanish to roundoff of the rows' own terms.
    assert!(
        interior < 1e-12 * scale,
        "interior force {interior:e} vs row scale {scale:e}"
    );
}

#[test]
fn lumped_and_consistent_mass_agree_on_total_mass_and_converge_together() {
    let (mut model, ei, rho_a, l) = strip(40, true);
    let reference = 1.875_104_07f64.powi(2) * (ei / (rho_a * l.powi(4))).sqrt();
    let consistent = omegas(&model, 1, None)[0];
    model.mass = fem::model::MassKind::Lumped;
    let lumped = omegas(&model, 1, None)[0];
    // Consistent mass bounds from above; both within 1% of Euler-Bernoulli.
    assert!(
        (consistent - reference) / reference < 0.01
            && (lumped - reference).abs() / reference < 0.01
    );
    // Total translational mass: sum of a rigid translation through M.
    let sys = assemble(&model);
    let m = sys.m.as_ref();
    let ones: Vec<f64> = (0..sys.dofs.equation.len())
        .map(|g| if g % 6 == 2 { 1.0 } else { 0.0 })
        .collect();
    let mut total = 0.0;
    for (g, e) in sys.dofs.equation.iter().enumerate() {
        let Some(j) = e else { continue };
        for (i, v) in m.row_idx_of_col(*j).zip(m.val_of_col(*j)) {
            let gi = sys
                .dofs
                .equation
                .iter()
                .position(|x| *x == Some(i))
                .unwrap();
            total += ones[gi] * v * ones[g];
        }
    }
    let free_nodes = model.mesh.nodes.len() - 3; // the 3 clamped nodes are eliminated
    let expected = rho_a * l * (free_nodes as f64) / (model.mesh.nodes.len() as f64);
    assert!(
        (total - expected).abs() / expected < 0.05,
        "mass {total} vs about {expected}"
    );
}

/// A twisted (warped) mesh: z = c x y, so every element is a hyperbolic-paraboloid patch.
fn twisted_mesh(c: f64) -> Mesh {
    let mut mesh = Rect {
        lx: 1.0,
        ly: 1.0,
        nx: 6,
        ny: 6,
    }
    .mesh()
    .unwrap();
    for x in &mut mesh.nodes {
        x[2] = c * x[0] * x[1];
    }
    mesh
}

#[test]
fn warped_elements_keep_rigid_body_motions_strain_free() {
    // K times any rigid motion u = u0 + theta x X (rotations theta) must vanish; without
    // the rigid-link warping correction a warped element strains under rigid rotation.
    let mesh = twisted_mesh(0.3);
    let model = Model::new(
        mesh.clone(),
        &[isotropic(7e10, 0.3, 2700.0, 0.01)],
        &[],
        "twist".into(),
    )
    .unwrap();
    let sys = assemble(&model);
    let k = sys.k.as_ref();
    let (u0, th) = ([1e-3, -2e-3, 0.5e-3], [0.7e-3, -1.1e-3, 1.3e-3]);
    let u: Vec<f64> = mesh
        .nodes
        .iter()
        .flat_map(|x| {
            let r = [
                th[1] * x[2] - th[2] * x[1],
                th[2] * x[0] - th[0] * x[2],
                th[0] * x[1] - th[1] * x[0],
            ];
            [
                u0[0] + r[0],
                u0[1] + r[1],
                u0[2] + r[2],
                th[0],
                th[1],
                th[2],
            ]
        })
        .collect();
    let mut f = vec![0.0; u.len()];
    let mut scale = 0.0f64;
    for j in 0..u.len() {
        for (i, v) in k.row_idx_of_col(j).zip(k.val_of_col(j)) {
            f[i] += v * u[j];
            scale = scale.max((v * u[j]).abs());
        }
    }
    let worst = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        worst < 1e-12 * scale,
        "rigid motion force {worst:e} vs term scale {scale:e}"
    );
}

#[test]
fn drilling_stiffness_neither_locks_nor_adds_modes() {
    // In-plane cantilever (beam bending in its own plane): the drilling penalty must not
    // stiffen it (frequency change < 0.1% between alpha = 1e-3 and 1e-6) and a free plate
    // keeps exactly six zero modes for every alpha (tested above with the default).
    let mesh = Rect {
        lx: 1.0,
        ly: 0.1,
        nx: 40,
        ny: 4,
    }
    .mesh()
    .unwrap();
    let fixes = vec![
        FixSpec {
            nodes: "x0".into(),
            dofs: vec![1, 2, 3, 4, 5, 6],
        },
        FixSpec {
            nodes: "all".into(),
            dofs: vec![3, 4, 5],
        },
    ];
    let mut model = Model::new(
        mesh,
        &[isotropic(2.1e11, 0.0, 7850.0, 0.01)],
        &fixes,
        "in-plane".into(),
    )
    .unwrap();
    let stiff = omegas(&model, 2, None);
    model.drilling = 1e-6;
    let soft = omegas(&model, 2, None);
    for (a, b) in stiff.iter().zip(&soft) {
        assert!(
            (a - b).abs() / b < 1e-3,
            "drilling changes in-plane bending: {a} vs {b}"
        );
    }
    // Euler-Bernoulli in-plane (I = t b^3 / 12): bilinear membranes are stiff in bending,
    // within 2% at 4 elements through the depth.
    let (e, t, b, rho): (f64, f64, f64, f64) = (2.1e11, 0.01, 0.1, 7850.0);
    let reference = 1.875_104_07f64.powi(2) * (e * t * b.powi(3) / 12.0 / (rho * t * b)).sqrt();
    assert!(
        (stiff[0] - reference).abs() / reference < 0.02,
        "{} vs {reference}",
        stiff[0]
    );
}
