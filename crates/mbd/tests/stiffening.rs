//! Geometric stiffening (`[effects] geometric_stiffening`, `modes::geometric`,
//! `mbd::flexible::geometric`) on the rotating uniform cantilever: a shell strip (Poisson's
//! ratio 0, so that it bends as a beam) clamped to a hub driven at constant rate,
//! linearised about the steady spin (`mbd::linearize`).
//!
//! Reference: the first flapwise frequency of a rotating uniform cantilever with zero hub
//! radius (Wright, Smith, Thresher and Wang, "Vibration modes of centrifugally stiffened
//! beams", *J. Appl. Mech.* 49, 1982, table 1; the same values in Hodges and Rutkowski,
//! *AIAA J.* 19, 1981), nondimensional `w / sqrt(EI / (m L^4))` against the spin
//! `lambda = Omega / sqrt(EI / (m L^4))`. The values below were checked against an
//! independent Rayleigh-Ritz solution (14 clamped-free eigenfunctions,
//! `fixtures/rotating_beam/ritz.py`), which agrees to 1e-4. For zero hub radius the
//! in-plane (chordwise, lead-lag) frequency of the same beam is `sqrt(w_f^2 - lambda^2)`
//! (the centrifugal softening of the in-plane motion), which the tests use with the
//! spin axis in the strip's plane.

use mbd::scene::{BodySpec, EffectsSpec, JointSpec, Scene, SimulationSpec};
use mbd::simulate::{state_at, Settings};
use std::path::{Path, PathBuf};

/// Wright et al. (1982), first flapwise mode, hub radius 0: (lambda, w / w_ref).
const WRIGHT: [(f64, f64); 7] = [
    (0.0, 3.5160),
    (1.0, 3.6816),
    (2.0, 4.1373),
    (4.0, 5.5850),
    (6.0, 7.3604),
    (9.0, 10.2257),
    (12.0, 13.1702),
];

const L: f64 = 1.0;
const B: f64 = 0.05;
const T: f64 = 0.002;
const E: f64 = 7.0e10;
const RHO: f64 = 2700.0;

/// `sqrt(EI / (m L^4))` of the strip.
fn w_ref() -> f64 {
    let ei = E * B * T.powi(3) / 12.0;
    let m = RHO * B * T;
    (ei / (m * L.powi(4))).sqrt()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-stiff-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The strip's modal file (root edge x = 0 on a rigid spider, 8 fixed-interface modes,
/// undamped, so that a divergence's rate is the table's; the load states' geometric
/// stiffness).
fn blade(dir: &Path) {
    let plate = format!("units = \"SI\"\n[mesh]\nrect = {{ lx = {L}, ly = {B}, nx = 40, ny = 2 }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {E:e}\nnu = 0.0\ndensity = {RHO}\nthickness = {T}\n");
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let body = "model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 8\n[damping]\nratio = 0.0\n[geometric_stiffness]\nenabled = true\n";
    std::fs::write(dir.join("blade.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("blade.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("blade.modal"), &r.body).unwrap();
}

/// The strip on a hub turning at `omega` (rad/s) about `axis` through its root.
fn rotor(dir: &Path, axis: [f64; 3], omega: f64, stiffening: bool) -> Scene {
    Scene::new(SimulationSpec::new(1.0, 0.01))
        .base_dir(dir)
        .effects(EffectsSpec::default().geometric_stiffening(stiffening))
        .body(
            // The velocities of the steady spin about the axis through the root's centre
            // (0, B/2, 0): the FE origin moves at w x (0, -B/2, 0).
            BodySpec::flexible("blade", "blade.modal", [0.0; 3])
                .angular_velocity(axis.map(|a| a * omega))
                .velocity([axis[2] * omega * B / 2.0, 0.0, -axis[0] * omega * B / 2.0]),
        )
        .joint(
            JointSpec::new("hub", "revolute", "ground", "blade")
                .interface2("root")
                .axis(axis)
                .driver([0.0, omega.to_degrees(), 0.0]),
        )
}

/// The lowest mode of the steady spin at `lambda`, over `w_ref`: its frequency, or minus
/// the growth rate of a divergent mode.
fn lowest(dir: &Path, axis: [f64; 3], lambda: f64, stiffening: bool) -> f64 {
    let scene = rotor(dir, axis, lambda * w_ref(), stiffening);
    let (model, init) = scene.build("test").unwrap();
    let at = 0.05;
    let (st, y) = state_at(&model, &init, &Settings::from_spec(&scene.simulation), at).unwrap();
    let lin = mbd::linearize::linearize(&model, &st, at, &y).unwrap();
    assert_eq!(lin.coordinates, 8, "the blade's modes are the only freedom");
    assert!(lin.constraint_rate < 1e-7, "{}", lin.constraint_rate);
    assert!(
        lin.unsteadiness < 1e-6,
        "a steady spin: {}",
        lin.unsteadiness
    );
    let growth = lin.modes.iter().fold(0.0f64, |g, m| g.max(m.re));
    if growth > 1e-9 * lin.modes[0].frequency_hz {
        return -growth / w_ref();
    }
    lin.modes[0].frequency_hz * 2.0 * std::f64::consts::PI / w_ref()
}

#[test]
fn a_spinning_cantilever_stiffens_as_the_rotating_beam_tables_say() {
    // Flapwise: the strip in the x-y plane spun about z bends out of the plane of
    // rotation. With stiffening: Wright's table within 1%. Without it the linear floating
    // frame has no flapwise term at all: the frequency stays the non-rotating one.
    let dir = temp_dir("flap");
    blade(&dir);
    let z = [0.0, 0.0, 1.0];
    for (lambda, want) in WRIGHT {
        let got = lowest(&dir, z, lambda, true);
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "flapwise at lambda {lambda}: {got} vs {want}"
        );
        let unstiffened = lowest(&dir, z, lambda, false);
        assert!(
            (unstiffened / WRIGHT[0].1 - 1.0).abs() < 0.01,
            "flapwise without stiffening at lambda {lambda}: {unstiffened}"
        );
    }
}

#[test]
fn in_the_plane_of_rotation_the_unstiffened_beam_softens_and_diverges() {
    // Chordwise: spun about y (in the strip's plane), the strip bends in the plane of
    // rotation. With stiffening the frequency is sqrt(w_f^2 - lambda^2) of Wright's w_f
    // (1%); without it sqrt(w_0^2 - lambda^2), which falls with the spin and past
    // lambda = w_0 = 3.516 is a divergence (Kane, Ryan and Banerjee's inconsistency of
    // the linear floating frame): a real eigenvalue of rate sqrt(lambda^2 - w_0^2).
    let dir = temp_dir("chord");
    blade(&dir);
    let y = [0.0, 1.0, 0.0];
    let w0 = WRIGHT[0].1;
    for (lambda, wf) in WRIGHT {
        let want = (wf * wf - lambda * lambda).sqrt();
        let got = lowest(&dir, y, lambda, true);
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "chordwise at lambda {lambda}: {got} vs {want}"
        );
        let unstiffened = lowest(&dir, y, lambda, false);
        let soft = w0 * w0 - lambda * lambda;
        let want = if soft > 0.0 {
            soft.sqrt()
        } else {
            -(-soft).sqrt()
        };
        assert!(
            (unstiffened / want - 1.0).abs() < 0.01,
            "chordwise without stiffening at lambda {lambda}: {unstiffened} vs {want}"
        );
    }
}
