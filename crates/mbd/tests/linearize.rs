//! The linearised system (mbd::linearize) against closed forms and the fem eigen solve:
//! a double pendulum's two frequencies, a free body's six rigid modes, a clamped
//! flexible panel's frequencies and damping ratios.

use mbd::scene::{BodySpec, JointSpec, Scene, SimulationSpec};
use mbd::simulate::{state_at, Settings};
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-lin-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn linearize(scene: &Scene) -> mbd::linearize::Linearization {
    let (model, init) = scene.build("test").unwrap();
    let settings = Settings::from_spec(&scene.simulation);
    let (st, y) = state_at(&model, &init, &settings, 0.0).unwrap();
    mbd::linearize::linearize(&model, &st, 0.0, &y).unwrap()
}

#[test]
fn a_double_pendulum_has_the_closed_form_frequencies() {
    // Point masses m1, m2 on massless arms l1, l2, hanging at rest. Closed form of the
    // linearised equations (e.g. Meirovitch, Elements of Vibration Analysis, 2nd ed.):
    // w^2 = g [ (m1+m2)(l1+l2) -+ sqrt((m1+m2)((m1+m2)(l1+l2)^2 - 4 m1 l1 l2)) ] / (2 m1 l1 l2).
    // The bobs' inertia 1e-9 kg m^2 shifts them by about 1e-9; tolerance 1e-6 relative.
    let (m1, m2, l1, l2, g) = (1.5, 0.7, 0.8, 0.5, 9.81);
    let j = [1e-9, 1e-9, 1e-9];
    let scene = Scene::new(SimulationSpec::new(1.0, 0.01))
        .gravity([0.0, 0.0, -g])
        .body(BodySpec::rigid("bob1", m1, j, [0.0, 0.0, -l1]))
        .body(BodySpec::rigid("bob2", m2, j, [0.0, 0.0, -l1 - l2]))
        .joint(
            JointSpec::new("pivot", "revolute", "ground", "bob1")
                .point([0.0; 3])
                .axis([0.0, 1.0, 0.0]),
        )
        .joint(
            JointSpec::new("elbow", "revolute", "bob1", "bob2")
                .point([0.0, 0.0, -l1])
                .axis([0.0, 1.0, 0.0]),
        );
    let lin = linearize(&scene);
    assert_eq!((lin.dofs, lin.coordinates, lin.rigid_modes), (12, 2, 0));
    let (m, l) = (m1 + m2, l1 + l2);
    let root = (m * (m * l * l - 4.0 * m1 * l1 * l2)).sqrt();
    let w = [(m * l - root), (m * l + root)].map(|x| (g * x / (2.0 * m1 * l1 * l2)).sqrt());
    assert_eq!(lin.modes.len(), 2);
    for (mode, w) in lin.modes.iter().zip(w) {
        let f = w / (2.0 * std::f64::consts::PI);
        assert!(
            (mode.frequency_hz / f - 1.0).abs() < 1e-6,
            "{} vs {f}",
            mode.frequency_hz
        );
        assert!(mode.damping_ratio.abs() < 1e-8, "{}", mode.damping_ratio);
    }
    assert!(lin.residual_acceleration < 1e-9);
    // The state-space model: the static compliance G(0) = -C A^-1 B from the joint
    // torques to the joint angles is the inverse of the gravity stiffness in the joint
    // angles, V = 1/2 (m1 + m2) g l1 th_p^2 + 1/2 m2 g l2 (th_p + th_e)^2:
    // dth_p/dtau_p = 1 / ((m1 + m2) g l1) = -dth_e/dtau_p,
    // dth_e/dtau_e = 1 / (m2 g l2) + 1 / ((m1 + m2) g l1). Tolerance 1e-6 relative.
    let g0 = static_gain(&lin);
    let gain = |out: &str, inp: &str| {
        let i = lin.outputs.iter().position(|n| n == out).unwrap();
        let j = lin.inputs.iter().position(|n| n == inp).unwrap();
        g0[(i, j)]
    };
    let c1 = 1.0 / ((m1 + m2) * g * l1);
    let c2 = 1.0 / (m2 * g * l2);
    for (out, inp, want) in [
        ("pivot.angle", "pivot.torque", c1),
        ("elbow.angle", "pivot.torque", -c1),
        ("pivot.angle", "elbow.torque", -c1),
        ("elbow.angle", "elbow.torque", c1 + c2),
    ] {
        let got = gain(out, inp);
        assert!(
            (got / want - 1.0).abs() < 1e-6,
            "{out}/{inp}: {got} vs {want}"
        );
    }
    assert!(lin.d.norm_l2() == 0.0);
}

/// `-C A^-1 B`: the outputs' static response to constant inputs.
fn static_gain(lin: &mbd::linearize::Linearization) -> faer::Mat<f64> {
    use faer::linalg::solvers::Solve;
    let x = lin.a.full_piv_lu().solve(&lin.b);
    -(&lin.c * &x)
}

#[test]
fn a_free_body_has_six_rigid_modes() {
    let scene = Scene::new(SimulationSpec::new(1.0, 0.01)).body(
        BodySpec::rigid(
            "box",
            3.0,
            [0.5, 0.6, 0.9, 0.01, -0.02, 0.03],
            [0.3, -0.2, 1.1],
        )
        .orientation([0.9, 0.1, -0.3, 0.2]),
    );
    let lin = linearize(&scene);
    assert_eq!(
        (lin.coordinates, lin.rigid_modes, lin.modes.len()),
        (6, 6, 0)
    );
    // Newton and Euler: the first Markov parameters C A B of a free body are the inverse
    // mass from a world force to the position of its centre, and the inverse world
    // inertia `R J^-1 R^T` from a world torque to its attitude; C B = 0 (no force moves
    // a body at once). Tolerance 1e-7.
    let cab = &lin.c * &lin.a * &lin.b;
    let cb = &lin.c * &lin.b;
    let at = |m: &faer::Mat<f64>, out: &str, inp: &str| {
        let i = lin.outputs.iter().position(|n| n == out).unwrap();
        let j = lin.inputs.iter().position(|n| n == inp).unwrap();
        m[(i, j)]
    };
    let p = nalgebra::Vector4::new(0.9, 0.1, -0.3, 0.2).normalize();
    let r = mbd::kinematics::rotation(&p);
    // The inertia matrix of [Ixx, Iyy, Izz, Ixy, Iyz, Izx] (docs/scene-file.md).
    let j_b = nalgebra::Matrix3::new(0.5, 0.01, 0.03, 0.01, 0.6, -0.02, 0.03, -0.02, 0.9);
    let j_inv_w = r * j_b.try_inverse().unwrap() * r.transpose();
    let axes = ["x", "y", "z"];
    for (i, a) in axes.iter().enumerate() {
        for (k, b) in axes.iter().enumerate() {
            let force = at(&cab, &format!("box.{a}"), &format!("box.f{b}"));
            let want = if i == k { 1.0 / 3.0 } else { 0.0 };
            assert!((force - want).abs() < 1e-7, "x{a}/f{b}: {force}");
            let torque = at(&cab, &format!("box.r{a}"), &format!("box.m{b}"));
            assert!(
                (torque - j_inv_w[(i, k)]).abs() < 1e-7,
                "r{a}/m{b}: {torque} vs {}",
                j_inv_w[(i, k)]
            );
            assert!(at(&cb, &format!("box.{a}"), &format!("box.f{b}")).abs() < 1e-9);
        }
    }
}

/// A torque-free rigid body spinning at `w` about principal axis 3 (of inertias I1, I2,
/// I3), set in a general orientation and drifting.
fn spinning(i: [f64; 3], w: f64) -> mbd::linearize::Linearization {
    let p = nalgebra::Vector4::new(0.8, -0.3, 0.4, 0.2).normalize();
    let w_w = mbd::kinematics::rotation(&p) * nalgebra::Vector3::new(0.0, 0.0, w);
    let scene = Scene::new(SimulationSpec::new(1.0, 0.01)).body(
        BodySpec::rigid("rotor", 2.5, i, [0.4, -1.2, 0.7])
            .orientation([p[0], p[1], p[2], p[3]])
            .velocity([0.3, 0.1, -0.2])
            .angular_velocity([w_w[0], w_w[1], w_w[2]]),
    );
    let (model, init) = scene.build("test").unwrap();
    let (st, y) = state_at(&model, &init, &Settings::from_spec(&scene.simulation), 0.3).unwrap();
    mbd::linearize::linearize(&model, &st, 0.3, &y).unwrap()
}

#[test]
fn a_spinning_body_nutates_at_eulers_frequency_and_is_unstable_about_its_middle_axis() {
    // Euler's equations linearised about a steady spin w about axis 3:
    // lambda^2 = -w^2 (I3 - I1)(I3 - I2) / (I1 I2) (e.g. Goldstein, Classical Mechanics,
    // sec. 5.6). In body-axes coordinates a tilt of the spin axis also shows as the
    // frequency w itself (dtheta' = dw - w x dtheta); the rest are zero pairs
    // (translations, the spin angle and rate). Tolerance 1e-6 relative.
    let (i1, i2, i3, w) = (0.7, 1.1, 1.6, 5.0);
    let lin = spinning([i1, i2, i3], w);
    let nutation = w * ((i3 - i1) * (i3 - i2) / (i1 * i2)).sqrt();
    let mut f: Vec<f64> = lin.modes.iter().map(|m| m.frequency_hz).collect();
    f.sort_by(f64::total_cmp);
    let mut want = [nutation, w].map(|x| x / (2.0 * std::f64::consts::PI));
    want.sort_by(f64::total_cmp);
    assert_eq!(
        (lin.coordinates, lin.rigid_modes, f.len()),
        (6, 4, 2),
        "{f:?}"
    );
    for (f, want) in f.iter().zip(want) {
        assert!((f / want - 1.0).abs() < 1e-6, "{f} vs {want}");
    }
    assert!(lin.modes.iter().all(|m| m.damping_ratio.abs() < 1e-7));
    // About the middle axis (I1 < I3 < I2): a real pair, rate
    // w sqrt((I3 - I1)(I2 - I3) / (I1 I2)); damping ratio -1 for the growing one.
    let lin = spinning([i1, 1.9, i3], w);
    let rate = w * ((i3 - i1) * (1.9 - i3) / (i1 * 1.9)).sqrt();
    let growing = lin
        .modes
        .iter()
        .find(|m| m.re > 0.0)
        .expect("an unstable mode");
    assert!(
        (growing.re / rate - 1.0).abs() < 1e-6,
        "{} vs {rate}",
        growing.re
    );
    assert!((growing.damping_ratio + 1.0).abs() < 1e-9);
}

#[test]
fn a_clamped_flexible_panel_has_the_fe_frequencies_and_its_modal_damping() {
    // Reference: fem's eigen solve of the same plate clamped along x = 0. The body's
    // fixed-interface normal modes (root edge held by a rigid spider) clamped at that
    // interface are those modes exactly: frequencies to 1e-6 (the finite differences'
    // and the orthonormalisation's roundoff), damping ratios the body file's 0.02.
    let dir = temp_dir("panel");
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.4, nx = 10, ny = 4 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.005\n";
    std::fs::write(dir.join("plate.toml"), plate).unwrap();
    let body = "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 6\n[damping]\nratio = 0.02\n";
    std::fs::write(dir.join("panel.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("panel.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("panel.modal"), &r.body).unwrap();
    let scene = Scene::new(SimulationSpec::new(1.0, 0.01))
        .base_dir(&dir)
        .body(BodySpec::flexible("panel", "panel.modal", [0.0; 3]))
        .joint(JointSpec::new("clamp", "fixed", "ground", "panel").interface2("root"));
    let lin = linearize(&scene);
    assert_eq!(
        (lin.coordinates, lin.rigid_modes, lin.modes.len()),
        (6, 0, 6)
    );
    let clamped = fem::Model::from_toml(
        &format!("{plate}[[fix]]\nnodes = \"x0\"\ndofs = [1, 2, 3, 4, 5, 6]\n"),
        &dir.join("clamped.toml"),
    )
    .unwrap();
    let opts = fem::eigen::EigenOptions {
        modes: 6,
        ..Default::default()
    };
    let fe = fem::analysis::modal_analysis(&clamped, &opts)
        .unwrap()
        .solution
        .frequencies_hz();
    for (mode, f) in lin.modes.iter().zip(&fe) {
        assert!(
            (mode.frequency_hz / f - 1.0).abs() < 1e-6,
            "{} vs {f}",
            mode.frequency_hz
        );
        assert!(
            (mode.damping_ratio - 0.02).abs() < 1e-6,
            "{}",
            mode.damping_ratio
        );
    }
}
