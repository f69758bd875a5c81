//! Shell element against closed-form plate theory (references from outside the team).

mod common;
use common::*;
use fem::section::{CoreSpec, SectionSpec, ShellSection, SkinSpec};

const A: f64 = 1.0;
const B: f64 = 0.8;

fn constants_of(section: &SectionSpec) -> PlateConstants {
    let s: ShellSection = section.build("test").unwrap();
    PlateConstants {
        d11: s.d[0][0],
        d12: s.d[0][1],
        d22: s.d[1][1],
        d66: s.d[2][2],
        s_xz: s.h[0][0],
        s_yz: s.h[1][1],
        m0: s.m0,
        i2: s.m2,
    }
}

/// Reference: Navier solution of Mindlin theory (same D, shear stiffness and rotary
/// inertia). Tolerance 1% on the first six modes, mesh 48 x 40 (bilinear elements: about 6 per half-wave of mode 6 at 24 x 20 gives 1-2%).
fn check_against_navier(section: SectionSpec, what: &str) -> Vec<f64> {
    let reference = navier_mindlin(A, B, &constants_of(&section), 6);
    let model = ss_plate(A, B, 48, 40, section);
    let got = omegas(&model, 6, None);
    assert_close_rel(&got, &reference, 0.01, what);
    reference
}

#[test]
fn ss_isotropic_thin_plate_matches_navier_mindlin() {
    check_against_navier(isotropic(2.1e11, 0.3, 7850.0, 0.01), "isotropic h/a = 0.01");
}

#[test]
fn ss_isotropic_thick_plate_matches_navier_mindlin() {
    // h/a = 0.1: shear deformation lowers the frequencies by several per cent.
    let s = isotropic(2.1e11, 0.3, 7850.0, 0.1);
    let reference = check_against_navier(s.clone(), "isotropic h/a = 0.1");
    let c = constants_of(&s);
    let thin = kirchhoff_ss(A, B, c.d11, c.m0, 6);
    assert!(
        reference[5] < 0.95 * thin[5],
        "shear effect should be visible: {} vs {}",
        reference[5],
        thin[5]
    );
}

#[test]
fn ss_orthotropic_plate_matches_navier_mindlin() {
    // Graphite/epoxy-like, E1/E2 = 14, h/a = 0.02, fibres along x.
    let s = SectionSpec::Orthotropic {
        elements: "all".into(),
        e1: 1.38e11,
        e2: 9.65e9,
        nu12: 0.3,
        g12: 5.24e9,
        g13: 5.24e9,
        g23: 3.24e9,
        density: 1600.0,
        thickness: 0.02,
        angle: 0.0,
    };
    check_against_navier(s, "orthotropic");
}

#[test]
fn ss_orthotropic_rotated_material_is_the_transposed_plate() {
    // Fibres along y on an a x b plate = fibres along x on a b x a plate.
    let mk = |angle: f64| SectionSpec::Orthotropic {
        elements: "all".into(),
        e1: 1.38e11,
        e2: 9.65e9,
        nu12: 0.3,
        g12: 5.24e9,
        g13: 5.24e9,
        g23: 3.24e9,
        density: 1600.0,
        thickness: 0.02,
        angle,
    };
    let c = constants_of(&mk(0.0));
    let swapped = PlateConstants {
        d11: c.d22,
        d22: c.d11,
        s_xz: c.s_yz,
        s_yz: c.s_xz,
        ..c
    };
    let reference = navier_mindlin(A, B, &swapped, 6);
    let got = omegas(&ss_plate(A, B, 48, 40, mk(90.0)), 6, None);
    assert_close_rel(&got, &reference, 0.01, "orthotropic at 90 degrees");
}

fn sandwich() -> SectionSpec {
    SectionSpec::Sandwich {
        elements: "all".into(),
        skin: SkinSpec {
            e1: 7.0e10,
            e2: 7.0e10,
            nu12: 0.3,
            g12: 2.69e10,
            density: 2700.0,
            thickness: 0.5e-3,
        },
        core: CoreSpec {
            g13: 4.0e7,
            g23: 2.5e7,
            density: 48.0,
            thickness: 0.025,
            e1: None,
            e2: None,
            nu12: None,
            g12: None,
        },
        angle: 0.0,
    }
}

#[test]
fn ss_sandwich_plate_matches_navier_and_core_shear_lowers_frequencies() {
    let s = sandwich();
    let reference = check_against_navier(s.clone(), "sandwich");
    // Without core shear flexibility (Kirchhoff) the sixth mode is clearly higher.
    let c = constants_of(&s);
    let rigid_core = PlateConstants {
        s_xz: c.s_xz * 1e6,
        s_yz: c.s_yz * 1e6,
        ..c
    };
    let stiff = navier_mindlin(A, B, &rigid_core, 6);
    assert!(
        reference[5] < 0.9 * stiff[5],
        "core shear lowers mode 6: {} vs {}",
        reference[5],
        stiff[5]
    );
}

#[test]
fn very_thin_plate_does_not_lock_and_meets_kirchhoff() {
    // h/a = 1e-3: a locking element would be orders of magnitude too stiff.
    let (e, nu, rho, h): (f64, f64, f64, f64) = (2.1e11, 0.3, 7850.0, 1e-3);
    let d = e * h.powi(3) / (12.0 * (1.0 - nu * nu));
    let reference = kirchhoff_ss(A, B, d, rho * h, 6);
    let got = omegas(&ss_plate(A, B, 48, 40, isotropic(e, nu, rho, h)), 6, None);
    assert_close_rel(&got, &reference, 0.01, "h/a = 1e-3 vs Kirchhoff");
}

#[test]
fn mesh_convergence_rate_is_quadratic() {
    // Bilinear elements: frequency error O(h^2). Observed rate between meshes 8, 16, 32.
    let (e, nu, rho, h) = (2.1e11, 0.3, 7850.0, 0.01);
    let s = isotropic(e, nu, rho, h);
    let reference = navier_mindlin(A, A, &constants_of(&s), 1)[0];
    let err: Vec<f64> = [8usize, 16, 32]
        .iter()
        .map(|&n| {
            (omegas(&ss_plate(A, A, n, n, s.clone()), 1, None)[0] - reference).abs() / reference
        })
        .collect();
    for w in err.windows(2) {
        let rate = (w[0] / w[1]).log2();
        assert!(
            (1.7..2.4).contains(&rate),
            "observed rate {rate:.2} (errors {err:?})"
        );
    }
}
