//! The structured Jacobian (`mbd::jacobian`) against central differences of the whole
//! derivative (`dae::derivative`), on a scene with every body, joint and force kind whose
//! loads do not depend on the constraint solution: rigid and flexible bodies; revolute,
//! spherical, universal, cylindrical, translational and fixed joints, a driver; rotational
//! and translational spring-dampers, a taut cable; a locked spring latch and a locked
//! kinematic latch; gravity. Reference: central differences with step
//! `1e-5 max(|y_c|, 1)` (truncation error about 1e-10 of the column's scale), independent of
//! the structure the tested code uses. Tolerance: 1e-5 of the column's largest entry (of 1e-9 of the
//! matrix's for a column on which nothing depends), not the 1e-6 an analytic Jacobian
//! would meet: the structured Jacobian's forward differences come back amplified by the
//! conditioning of the Schur complement, since the constraint forces cancel most of a
//! stiff body's held-multiplier sensitivity (module docs of `mbd::jacobian`; measured
//! 2.1e-6 at t = 0.15, where an entry 1e-2 of its column's scale is 2e-4 off, and 2.9e-7
//! at t = 0.3; central differences of the held evaluation with an exact solve still leave
//! 1e-7, so this is the formulation's, not a slip). The Newton iteration needs far less:
//! the second test.
//! Then the same scene integrated with sdirk2 and esdirk4 under both Jacobians, against a
//! dopri5 run at rtol 1e-11.

use mbd::dae::{derivative, Workspace};
use mbd::jacobian::StructuredJacobian;
use mbd::scene::Scene;
use mbd::simulate::{state_at, Settings};
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-jac-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A strip (1 m x 0.1 m) with root and tip interfaces: 4 fixed-interface modes and the
/// tip's Z and RY constraint modes.
fn strip(dir: &Path) {
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.1, nx = 10, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.004\n";
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let body = "model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = 4\n[[static_mode]]\nkind = \"constraint\"\ntip = [\"fixed\", \"fixed\", \"unit\", \"fixed\", \"fixed\", \"fixed\"]\n[[static_mode]]\nkind = \"constraint\"\ntip = [\"fixed\", \"fixed\", \"fixed\", \"fixed\", \"unit\", \"fixed\"]\n[damping]\nratio = 0.02\n";
    std::fs::write(dir.join("strip.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("strip.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("strip.modal"), &r.body).unwrap();
}

const SCENE: &str = r#"
[simulation]
end_time = 0.2
output_step = 0.01
integrator = "INTEGRATOR"
jacobian = "JACOBIAN"
adaptive = true
rtol = 1e-6
atol = 1e-8
[effects]
gravity = [0.3, 0.0, -9.81]

[[body]]
name = "arm"
mass = 2.0
inertia = [0.02, 0.15, 0.16, 0.002, 0.001, 0.003]
position = [0.5, 0.0, 0.0]
velocity = [0.0, 1.0, 0.0]
angular_velocity = [0.0, 0.0, 2.0]
[[joint]]
name = "base"
kind = "revolute"
body1 = "ground"
body2 = "arm"
point = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
[[force]]
kind = "rsda"
joint = "base"
stiffness = 5.0
damping = 0.1
[[latch]]
joint = "base"
angle_deg = 10.0
kind = "spring"
stiffness = 500.0
damping = 2.0

[[body]]
name = "panel"
kind = "flexible"
modal = "strip.modal"
position = [1.0, -0.05, 0.0]
velocity = [0.0, 2.0, 0.0]
angular_velocity = [0.0, 0.0, 2.0]
[[joint]]
name = "hinge"
kind = "revolute"
body1 = "arm"
body2 = "panel"
interface2 = "root"
axis = [0.0, 1.0, 0.0]
[[latch]]
joint = "hinge"
angle_deg = 2.0
kind = "kinematic"

[[body]]
name = "ball"
mass = 0.5
inertia = [0.002, 0.003, 0.0025]
position = [0.5, 0.0, -0.4]
velocity = [0.0, 1.0, 0.0]
angular_velocity = [0.0, 0.0, 2.0]
[[joint]]
name = "ball_joint"
kind = "spherical"
body1 = "arm"
body2 = "ball"
point = [0.5, 0.0, -0.2]

[[body]]
name = "slider"
mass = 0.7
inertia = [0.001, 0.001, 0.001]
position = [2.5, 0.0, 0.0]
[[joint]]
name = "rail"
kind = "translational"
body1 = "ground"
body2 = "slider"
point = [2.5, 0.0, 0.0]
axis = [1.0, 0.0, 0.0]
[[force]]
kind = "tsda"
body1 = "slider"
point1 = [2.5, 0.0, 0.0]
body2 = "panel"
interface2 = "tip"
stiffness = 20.0
damping = 0.5
free_length = 0.4

[[body]]
name = "link"
mass = 0.3
inertia = [0.004, 0.005, 0.001]
position = [2.5, 0.0, -0.3]
[[joint]]
name = "cross"
kind = "universal"
body1 = "slider"
body2 = "link"
point = [2.5, 0.0, 0.0]
axis = [1.0, 0.0, 0.0]
axis2 = [0.0, 1.0, 0.0]

[[body]]
name = "roller"
mass = 1.2
inertia = [0.02, 0.02, 0.01]
position = [-1.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 3.0]
[[joint]]
name = "spindle"
kind = "cylindrical"
body1 = "ground"
body2 = "roller"
point = [-1.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
[[force]]
kind = "cable"
body = "roller"
point = [-1.0, 0.1, 0.0]
anchor = [-1.0, 0.1, 1.0]
ea = 2000.0
damping = 5.0
length = 0.98

[[body]]
name = "cap"
mass = 0.2
inertia = [0.001, 0.001, 0.001]
position = [-1.0, 0.0, 0.1]
angular_velocity = [0.0, 0.0, 3.0]
[[joint]]
name = "weld"
kind = "fixed"
body1 = "roller"
body2 = "cap"
point = [-1.0, 0.0, 0.05]

[[body]]
name = "crank"
mass = 0.4
inertia = [0.002, 0.003, 0.004]
position = [0.0, 1.0, 0.1]
angular_velocity = [0.0, 0.0, 0.0872664626]
velocity = [-0.0087266463, 0.0, 0.0]
[[joint]]
name = "turn"
kind = "revolute"
body1 = "ground"
body2 = "crank"
point = [0.0, 1.0, 0.0]
axis = [0.0, 0.0, 1.0]
driver = [0.0, 5.0, 0.0]
"#;

fn scene(dir: &Path, integrator: &str, jacobian: &str) -> Scene {
    let text = SCENE
        .replace("INTEGRATOR", integrator)
        .replace("JACOBIAN", jacobian);
    Scene::from_toml(&text, &dir.join("scene.toml")).unwrap()
}

/// The structured Jacobian at `(t, y)` against central differences of the whole
/// derivative (module docs: step, tolerance); returns the largest difference.
fn assert_matches_differences(
    model: &mbd::model::Model,
    st: &mbd::state::State,
    (t, y): (f64, &[f64]),
    sj: &mut StructuredJacobian,
    tolerance: f64,
) -> f64 {
    let mut ws = Workspace::new(model);
    let n = y.len();
    let (nq, nv) = (ws.layout.vel0(), model.dofs());
    let mut jac = faer::Mat::<f64>::zeros(n, n);
    let mut f0 = vec![0.0; n];
    assert!(sj.evaluate(model, st, (t, y), &mut f0, &mut ws, &mut jac));
    let (mut yp, mut fp, mut fm) = (y.to_vec(), vec![0.0; n], vec![0.0; n]);
    // A column on which nothing depends is compared on the matrix's scale.
    let global = (0..nq + nv)
        .flat_map(|c| (0..nq + nv).map(move |r| (r, c)))
        .fold(0.0f64, |m, (r, c)| m.max(jac[(r, c)].abs()));
    let mut worst = 0.0f64;
    for c in 0..nq + nv {
        let h = 1e-5 * y[c].abs().max(1.0);
        yp.copy_from_slice(y);
        yp[c] += h;
        assert!(derivative(model, st, t, &yp, &mut fp, &mut ws));
        yp[c] -= 2.0 * h;
        assert!(derivative(model, st, t, &yp, &mut fm, &mut ws));
        let want: Vec<f64> = (0..nq + nv).map(|r| (fp[r] - fm[r]) / (2.0 * h)).collect();
        let scale = want.iter().fold(1e-9 * global, |m, v| m.max(v.abs()));
        for (r, w) in want.iter().enumerate() {
            let err = (jac[(r, c)] - w).abs() / scale.max(1e-300);
            worst = worst.max(err);
            assert!(
                err < tolerance,
                "column {c} row {r}: {} vs {w} (column scale {scale})",
                jac[(r, c)]
            );
        }
    }
    eprintln!("largest difference: {worst:.1e} of the column scale");
    worst
}

#[test]
fn the_structured_jacobian_equals_the_differences_of_the_derivative() {
    let dir = temp_dir("kinds");
    strip(&dir);
    let scene = scene(&dir, "sdirk2", "structured");
    let (model, init) = scene.build("scene.toml").unwrap();
    let settings = Settings::from_spec(&scene.simulation);
    let (st, y) = state_at(&model, &init, &settings, 0.15).unwrap();
    assert!(
        st.lock_on.iter().all(|&on| on),
        "both latches locked by t = 0.15"
    );
    let mut sj = StructuredJacobian::new(&model);
    let coordinates = 2 * model.dofs() + model.bodies.len();
    assert!(sj.colours() < coordinates, "{} colours", sj.colours());
    assert_matches_differences(&model, &st, (0.15, &y), &mut sj, 1e-5);
}

/// The held-solution partials `d(a_lambda, c)/dy` by central differences of
/// `frozen_derivative` (the reference for `StructuredJacobian::held_partials`): step
/// 1e-6 on positions and modal coordinates, 1e-3 on velocities, on which the held
/// evaluation is quadratic (central differences exact but for roundoff).
fn central_held_partials(
    model: &mbd::model::Model,
    st: &mbd::state::State,
    (t, y): (f64, &[f64]),
) -> faer::Mat<f64> {
    let mut ws = Workspace::new(model);
    let n = y.len();
    let (nq, nv, m) = (ws.layout.vel0(), model.dofs(), st.n_active);
    let mut f0 = vec![0.0; n];
    assert!(derivative(model, st, t, y, &mut f0, &mut ws));
    let lambda0 = ws.lambda.clone();
    let (mut dp, mut dm) = (vec![0.0; n], vec![0.0; n]);
    let (mut rp, mut rm) = (vec![0.0; lambda0.len()], vec![0.0; lambda0.len()]);
    let mut out = faer::Mat::zeros(nv + lambda0.len(), n);
    let mut yp = y.to_vec();
    for c in 0..nq + nv {
        let h = if c < nq { 1e-6 } else { 1e-3 };
        yp[c] = y[c] + h;
        assert!(mbd::dae::frozen_derivative(
            model, st, t, &yp, &f0, &lambda0, &mut dp, &mut rp, &mut ws
        ));
        yp[c] = y[c] - h;
        assert!(mbd::dae::frozen_derivative(
            model, st, t, &yp, &f0, &lambda0, &mut dm, &mut rm, &mut ws
        ));
        yp[c] = y[c];
        for d in 0..nv {
            out[(d, c)] = (dp[nq + d] - dm[nq + d]) / (2.0 * h);
        }
        for r in 0..m {
            out[(nv + r, c)] = (rp[r] - rm[r]) / (2.0 * h);
        }
    }
    out
}

/// A plate (0.6 m x 0.4 m) with a root and a tip interface and `normal` fixed-interface
/// modes plus the tip's six constraint modes: more modes than its two interfaces have
/// motions (12), so the Jacobian takes its modal columns through the interfaces.
fn plate(dir: &Path, normal: usize) {
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 0.6, ly = 0.4, nx = 8, ny = 6 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.003\n";
    std::fs::write(dir.join("plate.toml"), plate).unwrap();
    let mut body = format!("model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = {normal}\n");
    for k in 0..6 {
        let mut dofs = ["\"fixed\""; 6];
        dofs[k] = "\"unit\"";
        body += &format!(
            "[[static_mode]]\nkind = \"constraint\"\ntip = [{}]\n",
            dofs.join(", ")
        );
    }
    body += "[damping]\nratio = 0.01\n";
    std::fs::write(dir.join("plate.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("plate.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("plate.modal"), &r.body).unwrap();
}

/// A spinning arm carrying the plate on a hinge at its root interface, a spring-damper
/// from the plate's tip interface to a slider, a cable from the world to the tip, a
/// second plate hung from the first's tip by a spherical joint; gravity.
const PLATES: &str = r#"
[simulation]
end_time = 0.1
output_step = 0.01
integrator = "sdirk2"
adaptive = true
rtol = 1e-6
atol = 1e-8
[effects]
gravity = [0.4, -0.2, -9.81]
SECOND
[[body]]
name = "arm"
mass = 2.0
inertia = [0.02, 0.15, 0.16, 0.002, 0.001, 0.003]
position = [0.0, 0.0, 0.0]
angular_velocity = [0.0, 0.0, 3.0]
[[joint]]
name = "base"
kind = "revolute"
body1 = "ground"
body2 = "arm"
point = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
[[body]]
name = "plate"
kind = "flexible"
modal = "plate.modal"
position = [0.3, -0.2, 0.0]
angular_velocity = [0.5, 0.0, 3.0]
velocity = [0.6, 0.9, 0.0]
[[joint]]
name = "hinge"
kind = "revolute"
body1 = "arm"
body2 = "plate"
interface2 = "root"
axis = [0.0, 1.0, 0.0]
[[body]]
name = "slider"
mass = 0.7
inertia = [0.001, 0.001, 0.001]
position = [1.5, 0.0, 0.0]
[[joint]]
name = "rail"
kind = "translational"
body1 = "ground"
body2 = "slider"
point = [1.5, 0.0, 0.0]
axis = [1.0, 0.0, 0.0]
[[force]]
kind = "tsda"
body1 = "slider"
point1 = [1.5, 0.0, 0.0]
body2 = "plate"
interface2 = "tip"
stiffness = 40.0
damping = 0.8
free_length = 0.5
[[force]]
kind = "cable"
body = "plate"
interface = "tip"
anchor = [0.9, 0.0, 1.0]
ea = 3000.0
damping = 4.0
length = 0.9
[[body]]
name = "tail"
kind = "flexible"
modal = "plate.modal"
position = [0.9, -0.2, 0.0]
angular_velocity = [0.0, 0.2, 3.0]
[[joint]]
name = "knuckle"
kind = "spherical"
body1 = "plate"
interface1 = "tip"
body2 = "tail"
interface2 = "root"
"#;

/// The interface reduction (`mbd::jacobian`'s `interface` module) is an identity on the
/// held-solution partials, so it must be as accurate as differencing coordinate by
/// coordinate (`with_interface_reduction(false)`): both are compared with an independent
/// reference, central differences of the held evaluation (`central_held_partials`) and of
/// the whole derivative, and the reduced one must be within 1.5x of the other's error on
/// each measure (measured: positions' partials 1.0e-6 against 1.1e-6 of the column
/// scale, velocities' 2.0e-4 against 4.4e-4, the whole Jacobian 1.5e-4 against 1.6e-4).
/// Both are far from the 1e-5 the strip scene above meets: the plate's stiff tip
/// constraint modes make `a_lambda` of order 1e7, and a forward difference with a step of
/// 1.5e-8 of a modal unit (1e-2 here) keeps `eps |a_lambda| / step` of roundoff, which
/// in the modal-rate columns (entries of order 1 to 100) is 1e-4 to 4e-3 of the column
/// (the absolute bound, 1e-2, is set there). Without second-order coupling the tail's
/// mass matrix is indefinite past 0.9% of deflection (reached by 1.5 ms): that variant
/// is taken at 1 ms.
#[test]
fn modal_columns_through_the_interfaces_equal_the_differences_of_the_derivative() {
    let dir = temp_dir("interfaces");
    plate(&dir, 14);
    for second in ["", "second_order_coupling = false"] {
        let text = PLATES.replace("SECOND", second);
        let scene = Scene::from_toml(&text, &dir.join("scene.toml")).unwrap();
        let (model, init) = scene.build("scene.toml").unwrap();
        let settings = Settings::from_spec(&scene.simulation);
        let t = if second.is_empty() { 0.05 } else { 1e-3 };
        if !second.is_empty() {
            // Past it the run stops with the body's own reason, also when a reduced
            // body's own-term difference is where it shows first (fuzz-scenes seed 2212
            // scene 32 got a bare "not positive definite at a difference step").
            let e = state_at(&model, &init, &settings, 0.05)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("\"tail\"") && e.contains("second_order_coupling"),
                "{e}"
            );
        }
        let (st, y) = state_at(&model, &init, &settings, t).unwrap();
        let mut reduced = StructuredJacobian::new(&model);
        let mut full = StructuredJacobian::with_interface_reduction(&model, false);
        // Craig-Bampton modes hold the root interfaces still: the plate's tip has 6
        // motions, the tail's root none. So the plate takes 7 + 6 + 6 + 6 held
        // evaluations instead of its 53 coordinates, the tail only its 13 frame ones;
        // every body shares the plate as a neighbour, so each is its own colour (the
        // rigid arm and slider 13 each), plus the base state's.
        assert_eq!(reduced.colours(), 1 + 25 + 13 + 13 + 13);
        assert_eq!(full.colours(), 1 + 53 + 53 + 13 + 13);
        let e_full = assert_matches_differences(&model, &st, (t, &y), &mut full, 1e-2);
        let e_reduced = assert_matches_differences(&model, &st, (t, &y), &mut reduced, 1e-2);
        assert!(
            e_reduced <= 1.5 * e_full,
            "{e_reduced:e} against {e_full:e}"
        );
        let (a, b) = (reduced.held_partials(), full.held_partials());
        let reference = central_held_partials(&model, &st, (t, &y));
        let nq = 7 * model.bodies.len() + (model.dofs() - 6 * model.bodies.len());
        let mut worst = [[0.0f64; 2]; 2];
        for c in 0..a.ncols() {
            let want = reference.col(c);
            let scale = (0..want.nrows()).fold(1e-300f64, |m, r| m.max(want[r].abs()));
            for r in 0..want.nrows() {
                let k = usize::from(c >= nq);
                worst[k][0] = worst[k][0].max((a[(r, c)] - want[r]).abs() / scale);
                worst[k][1] = worst[k][1].max((b[(r, c)] - want[r]).abs() / scale);
            }
        }
        eprintln!(
            "{second}: held partials against central differences, (reduced, full): positions {:?}, velocities {:?}",
            worst[0], worst[1]
        );
        for [reduced, full] in worst {
            assert!(
                reduced <= 1.5 * full.max(1e-9),
                "{reduced:e} against {full:e}"
            );
        }
    }
}

#[test]
fn the_implicit_integrators_give_the_same_motion_with_either_jacobian() {
    let dir = temp_dir("runs");
    strip(&dir);
    let reference = {
        let text = SCENE.replace("INTEGRATOR", "dopri5").replace(
            "jacobian = \"JACOBIAN\"\nadaptive = true\nrtol = 1e-6\natol = 1e-8",
            "rtol = 1e-11\natol = 1e-13",
        );
        let scene = Scene::from_toml(&text, &dir.join("scene.toml")).unwrap();
        let (model, init) = scene.build("scene.toml").unwrap();
        state_at(&model, &init, &Settings::from_spec(&scene.simulation), 0.2)
            .unwrap()
            .1
    };
    for integrator in ["sdirk2", "esdirk4"] {
        let mut end = Vec::new();
        let mut counts = Vec::new();
        for jacobian in ["structured", "differences"] {
            let scene = scene(&dir, integrator, jacobian);
            let (model, init) = scene.build("scene.toml").unwrap();
            let settings = Settings::from_spec(&scene.simulation);
            let summary = mbd::simulate::run(&model, &init, &settings, &mut |_| Ok(())).unwrap();
            counts.push((summary.evaluations, summary.jacobians));
            end.push(state_at(&model, &init, &settings, 0.2).unwrap().1);
        }
        let diff = end[0]
            .iter()
            .zip(&end[1])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let err = |e: &[f64]| {
            e.iter()
                .zip(&reference)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        };
        let (e_structured, e_differences) = (err(&end[0]), err(&end[1]));
        eprintln!("{integrator}: runs differ by {diff:.2e}; errors {e_structured:.2e} and {e_differences:.2e}; (evaluations, Jacobians) {counts:?}");
        // Either Jacobian is the derivative's to its differences' accuracy: the runs
        // agree within their own error against the reference (the Newton iterates stop
        // at KAPPA of the tolerance, not at the same point).
        assert!(
            diff <= 0.5 * e_differences.max(e_structured),
            "{integrator}: {diff:e}"
        );
        assert!(
            e_structured <= 1.1 * e_differences,
            "{integrator}: no less accurate"
        );
        assert!(counts[0].0 < counts[1].0, "{integrator}: {counts:?}");
    }
}
