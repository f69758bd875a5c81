//! Geometric stiffening by joint and force-element loads (the interface load states of
//! `[geometric_stiffness] interface_forces`): a shell strip (Poisson's ratio 0, so that it
//! bends as a beam) clamped at its root and axially loaded at its tip, linearised at
//! rest (`mbd::linearize`).
//!
//! Reference: the Euler-Bernoulli beam under a constant axial compression P,
//! `EI w'''' + P w'' + m w_tt = 0`, whose modes are
//! `w = A cosh s1 x + B sinh s1 x + C cos s2 x + D sin s2 x` with
//! `s1^2, s2^2 = (sqrt(P^2 + 4 EI m w^2) -+ P) / (2 EI)`; the lowest root of the boundary
//! conditions' 2 x 2 determinant (clamped root; free tip under a dead load,
//! `w'' = EI w''' + P w' = 0`, or pinned tip, `w = w'' = 0`) is found by bisection
//! below. At P = 0 they give the textbook `1.87510^2` and `3.92660^2` times
//! `sqrt(EI / (m L^4))`, which the test checks first. Tolerance 1% (the strip's Mindlin
//! shear and the modal truncation are a few 1e-4).

use mbd::scene::{BodySpec, EffectsSpec, ForceSpec, JointSpec, Scene, SimulationSpec};
use std::path::{Path, PathBuf};

const L: f64 = 1.0;
const B: f64 = 0.05;
const T: f64 = 0.002;
const E: f64 = 7.0e10;
const RHO: f64 = 2700.0;

fn ei() -> f64 {
    E * B * T.powi(3) / 12.0
}

fn mass_per_length() -> f64 {
    RHO * B * T
}

/// `sqrt(EI / (m L^4))`.
fn w_ref() -> f64 {
    (ei() / (mass_per_length() * L.powi(4))).sqrt()
}

#[derive(Clone, Copy, PartialEq)]
enum Tip {
    Free,
    Pinned,
}

/// The boundary conditions' determinant at frequency `w` under compression `p`.
fn determinant(tip: Tip, p: f64, w: f64) -> f64 {
    let (ei, m) = (ei(), mass_per_length());
    let root = (p * p + 4.0 * ei * m * w * w).sqrt();
    let s1 = ((root - p) / (2.0 * ei)).sqrt();
    let s2 = ((root + p) / (2.0 * ei)).sqrt();
    // Clamped root: C = -A, D = -B s1 / s2. Columns: the A and B shapes.
    let (ch, sh, c, s) = (
        (s1 * L).cosh(),
        (s1 * L).sinh(),
        (s2 * L).cos(),
        (s2 * L).sin(),
    );
    let r = s1 / s2;
    let w0 = [ch - c, sh - r * s];
    let w1 = [s1 * sh + s2 * s, s1 * ch - r * s2 * c];
    let w2 = [s1 * s1 * ch + s2 * s2 * c, s1 * s1 * sh + r * s2 * s2 * s];
    let w3 = [
        s1.powi(3) * sh - s2.powi(3) * s,
        s1.powi(3) * ch + r * s2.powi(3) * c,
    ];
    let (row1, row2) = match tip {
        Tip::Free => (w2, [ei * w3[0] + p * w1[0], ei * w3[1] + p * w1[1]]),
        Tip::Pinned => (w0, w2),
    };
    row1[0] * row2[1] - row1[1] * row2[0]
}

/// The lowest root of [`determinant`] over `w_ref` (a scan, then bisection).
fn beam_frequency(tip: Tip, p: f64) -> f64 {
    let wr = w_ref();
    let (mut a, step) = (0.05 * wr, 0.01 * wr);
    let mut fa = determinant(tip, p, a);
    loop {
        let b = a + step;
        let fb = determinant(tip, p, b);
        if fa.signum() != fb.signum() {
            let (mut lo, mut hi) = (a, b);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if determinant(tip, p, mid).signum() == fa.signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return 0.5 * (lo + hi) / wr;
        }
        (a, fa) = (b, fb);
        assert!(a < 100.0 * wr, "no root");
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-axial-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The strip's modal file: root and tip (x = L) edges on rigid spiders, 6 fixed-interface
/// modes and the tip's flapwise static modes (Z, RY), the tip's loads as load states.
fn strip(dir: &Path) {
    let plate = format!("units = \"SI\"\n[mesh]\nrect = {{ lx = {L}, ly = {B}, nx = 40, ny = 2 }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {E:e}\nnu = 0.0\ndensity = {RHO}\nthickness = {T}\n");
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let case = |dof: usize| {
        let row: Vec<&str> = (0..6)
            .map(|q| if q == dof { "\"unit\"" } else { "\"fixed\"" })
            .collect();
        format!(
            "[[static_mode]]\nkind = \"constraint\"\ntip = [{}]\n",
            row.join(", ")
        )
    };
    let body = format!("model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = 6\n{}{}[damping]\nratio = 0.0\n[geometric_stiffness]\nenabled = true\ninterface_forces = [\"tip\"]\n", case(2), case(4));
    std::fs::write(dir.join("strip.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("strip.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("strip.modal"), &r.body).unwrap();
}

/// A far anchor on the strip's axis: the line force from it keeps its direction to 1e-9.
const FAR: f64 = 1.0e8;

/// The strip clamped at its root (its centre at (0, B/2, 0)), compressed by `p` at its
/// tip: with a free tip, by a force element at the tip interface (a constant-force
/// spring-damper from a far anchor); pinned, through a spherical joint to a slider on
/// the strip's axis that the same force pushes.
fn scene(dir: &Path, tip: Tip, p: f64, stiffening: bool) -> Scene {
    let pushed = if tip == Tip::Free { "strip" } else { "slider" };
    let mut push = ForceSpec::tsda("ground", pushed, 0.0, 0.0)
        .point1([L + FAR, B / 2.0, 0.0])
        .actuator(p);
    push = if tip == Tip::Free {
        push.interface2("tip")
    } else {
        push.point2([L, B / 2.0, 0.0])
    };
    let mut scene = Scene::new(SimulationSpec::new(0.1, 0.01))
        .base_dir(dir)
        .effects(EffectsSpec::default().geometric_stiffening(stiffening))
        .body(BodySpec::flexible("strip", "strip.modal", [0.0; 3]))
        .joint(JointSpec::new("clamp", "fixed", "ground", "strip").interface2("root"))
        .force(push);
    if tip == Tip::Pinned {
        scene = scene
            .body(BodySpec::rigid(
                "slider",
                0.01,
                [1e-6, 1e-6, 1e-6],
                [L, B / 2.0, 0.0],
            ))
            .joint(
                JointSpec::new("pin", "spherical", "strip", "slider")
                    .interface1("tip")
                    .point([L, B / 2.0, 0.0]),
            )
            .joint(
                JointSpec::new("slide", "translational", "ground", "slider")
                    .point([L, B / 2.0, 0.0])
                    .axis([1.0, 0.0, 0.0]),
            );
    }
    scene
}

/// The lowest flapwise frequency of the linearised scene at rest, over `w_ref`.
fn lowest(dir: &Path, tip: Tip, p: f64, stiffening: bool) -> f64 {
    let scene = scene(dir, tip, p, stiffening);
    let lin = mbd::linearize::linearize_scene(&scene, "test", 0.0).unwrap();
    assert!(lin.unsteadiness < 1e-9, "at rest: {}", lin.unsteadiness);
    let growth = lin.modes.iter().fold(0.0f64, |g, m| g.max(m.re));
    assert!(growth < 1e-9 * lin.modes[0].frequency_hz, "a stable column");
    lin.modes[0].frequency_hz * 2.0 * std::f64::consts::PI / w_ref()
}

#[test]
fn the_closed_form_gives_the_textbook_frequencies_unloaded() {
    for (tip, beta) in [(Tip::Free, 1.875_104_07), (Tip::Pinned, 3.926_602_31)] {
        let got = beam_frequency(tip, 0.0);
        assert!((got / (beta * beta) - 1.0).abs() < 1e-8, "{got}");
    }
    // Below the buckling loads pi^2 EI / (4 L^2) and 20.19 EI / L^2 the frequency stays
    // real and falls toward zero.
    let p_free = std::f64::consts::PI.powi(2) * ei() / (4.0 * L * L);
    assert!(beam_frequency(Tip::Free, 0.99 * p_free) < 0.2 * beam_frequency(Tip::Free, 0.0));
}

#[test]
fn an_axial_tip_load_through_a_force_element_or_a_joint_stiffens_the_strip_as_the_beam() {
    let dir = temp_dir("column");
    strip(&dir);
    let p_free = std::f64::consts::PI.powi(2) * ei() / (4.0 * L * L);
    let p_pinned = 20.19 * ei() / (L * L);
    for (tip, p) in [
        (Tip::Free, 0.5 * p_free),
        (Tip::Free, -2.0 * p_free),
        (Tip::Pinned, 0.5 * p_pinned),
    ] {
        let want = beam_frequency(tip, p);
        let got = lowest(&dir, tip, p, true);
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "P = {p}: {got} vs {want} (P = 0: {})",
            beam_frequency(tip, 0.0)
        );
        // Without the effect the load does not reach the bending stiffness at all.
        let unloaded = beam_frequency(tip, 0.0);
        let off = lowest(&dir, tip, p, false);
        assert!(
            (off / unloaded - 1.0).abs() < 0.01,
            "off: {off} vs {unloaded}"
        );
    }
}
