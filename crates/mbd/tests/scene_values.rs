//! Scenes built from values (the spec constructors) are the scenes the file reader gives:
//! the same spec, the same model (rows, masses, joint kinds, every field), the same
//! initial state and, bit for bit, the same simulated rows.

use mbd::scene::{
    BodySpec, EffectsSpec, ForceSpec, JointSpec, LatchSpec, ModesSpec, RatioSpec, Scene,
    SimulationSpec,
};
use mbd::simulate::{columns, run, Settings, Summary};
use std::path::Path;

/// Builds and runs a scene: its model, initial state, column names, rows and summary.
fn build_and_run(
    scene: &Scene,
) -> (
    mbd::model::Model,
    mbd::scene::InitialState,
    Vec<String>,
    Vec<Vec<f64>>,
    Summary,
) {
    let (model, init) = scene.build("scene").unwrap();
    let mut rows = Vec::new();
    let summary = run(
        &model,
        &init,
        &Settings::from_spec(&scene.simulation),
        &mut |r| {
            rows.push(r.to_vec());
            Ok(())
        },
    )
    .unwrap();
    (model.clone(), init, columns(&model), rows, summary)
}

/// The value scene and the TOML scene agree as specs, as models and as runs.
fn assert_same(values: &Scene, toml: &str) -> Summary {
    let parsed = Scene::from_toml(toml, Path::new("scene.toml")).unwrap();
    assert_eq!(values, &parsed, "the specs differ");
    let (m1, i1, c1, r1, s1) = build_and_run(values);
    let (m2, i2, c2, r2, s2) = build_and_run(&parsed);
    assert_eq!(m1.rows, m2.rows);
    let masses = |m: &mbd::model::Model| {
        m.bodies
            .iter()
            .map(|b| b.mass.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(masses(&m1), masses(&m2));
    let kinds = |m: &mbd::model::Model| m.joints.iter().map(|j| j.kind).collect::<Vec<_>>();
    assert_eq!(kinds(&m1), kinds(&m2));
    // Every other field (Debug prints each f64 exactly: shortest round-trip digits).
    assert_eq!(format!("{m1:?}"), format!("{m2:?}"));
    assert_eq!(format!("{i1:?}"), format!("{i2:?}"));
    assert_eq!(c1, c2);
    assert!(r1.len() > 10, "{} rows", r1.len());
    assert_eq!(r1.len(), r2.len());
    for (a, b) in r1.iter().zip(&r2) {
        let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a), bits(b), "rows at t = {} differ", a[0]);
    }
    assert_eq!(s1.events.len(), s2.events.len());
    assert_eq!(s1.steps, s2.steps);
    s1
}

/// Euler parameters of a rotation by `angle` about y.
fn about_y(angle: f64) -> [f64; 4] {
    [(angle / 2.0).cos(), 0.0, (angle / 2.0).sin(), 0.0]
}

#[test]
fn pendulum_from_values_is_the_fixture() {
    // fixtures/scenes/pendulum.toml, which spells out most defaults (units, kind,
    // integrator, tolerances): the constructors' defaults must be the reader's.
    let toml = include_str!("../../../fixtures/scenes/pendulum.toml");
    let scene = Scene::new(SimulationSpec::new(2.0, 0.01))
        .gravity([0.0, 0.0, -9.81])
        .body(
            BodySpec::rigid(
                "rod",
                2.0,
                [0.24, 0.24, 1e-4],
                [0.3, 0.0, -0.5196152422706632],
            )
            .orientation([0.9659258262890683, 0.0, 0.25881904510252074, 0.0]),
        )
        .joint(
            JointSpec::new("pivot", "revolute", "ground", "rod")
                .point([0.0, 0.0, 0.0])
                .axis([0.0, 1.0, 0.0]),
        )
        .force(ForceSpec::rsda("pivot", 0.0, 0.05).torque_table([
            [-180.0, 0.2],
            [0.0, 1.0],
            [180.0, 0.2],
        ]))
        .latch(LatchSpec::spring("pivot", 20.0, 1e4, 10.0));
    let summary = assert_same(&scene, toml);
    assert!(!summary.events.is_empty(), "the latch must engage");
}

/// A slider-crank in the x-z plane: crank (0.3 m, at 30 degrees) on a revolute at the
/// origin, a spherical joint to the connecting rod (0.8 m), a universal joint to the
/// slider, which slides along x. Gravity, a torsion spring on the crank, a spring-damper
/// actuator on the slider, a cable on the rod, a kinematic latch on the crank at 15
/// degrees (reached near 0.1 s); or, when `driven`, the crank turned by a driver
/// (`200 t^2` degrees) instead of the spring and the latch.
fn slider_crank(driven: bool) -> (Scene, String) {
    let (r, l, phi) = (0.3f64, 0.8f64, 30f64.to_radians());
    let b = [r * phi.cos(), 0.0, r * phi.sin()];
    let c = [b[0] + (l * l - b[2] * b[2]).sqrt(), 0.0, 0.0];
    let mid = |p: [f64; 3], q: [f64; 3]| [0.5 * (p[0] + q[0]), 0.0, 0.5 * (p[2] + q[2])];
    let (crank_at, rod_at) = (mid([0.0; 3], b), mid(b, c));
    let crank_q = about_y(-phi);
    let rod_q = about_y(-(c[2] - b[2]).atan2(c[0] - b[0]));
    let (i_crank, i_rod) = (1.0 * r * r / 12.0, 0.5 * l * l / 12.0);
    let mut scene = Scene::new(
        SimulationSpec::new(0.4, 0.005)
            .tolerances(1e-9, 1e-11)
            .max_step(0.0025)
            .baumgarte(50.0, 40.0),
    )
    .units("SI")
    .effects(EffectsSpec::default().gravity([0.0, 0.0, -9.81]))
    .body(BodySpec::rigid("crank", 1.0, [1e-4, i_crank, i_crank], crank_at).orientation(crank_q))
    .body(
        BodySpec::rigid("rod", 0.5, vec![1e-5, i_rod, i_rod, 0.0, 0.0, 0.0], rod_at)
            .orientation(rod_q),
    )
    .body(BodySpec::rigid("slider", 0.4, [1e-3, 1e-3, 1e-3], c).velocity([0.0; 3]))
    .joint(
        JointSpec::new("crank_pin", "revolute", "ground", "crank")
            .point([0.0; 3])
            .axis([0.0, 1.0, 0.0]),
    )
    .joint(JointSpec::new("B", "spherical", "crank", "rod").point(b))
    .joint(
        JointSpec::new("C", "universal", "rod", "slider")
            .point(c)
            .axis([0.0, 1.0, 0.0])
            .axis2([0.0, 0.0, 1.0]),
    )
    .joint(
        JointSpec::new("slide", "translational", "ground", "slider")
            .point(c)
            .axis([1.0, 0.0, 0.0]),
    )
    .force(
        ForceSpec::tsda("ground", "slider", 50.0, 0.5)
            .name("return_spring")
            .point1([1.5, 0.0, 0.0])
            .point2(c)
            .free_length(0.3)
            .actuator(1.0),
    )
    .force(
        ForceSpec::cable("rod", [0.6, 0.0, 0.5], 1e3)
            .point(rod_at)
            .damping(0.1)
            .length(0.45),
    );
    let mut toml = format!(
        r#"units = "SI"
[simulation]
end_time = 0.4
output_step = 0.005
rtol = 1e-9
atol = 1e-11
max_step = 0.0025
baumgarte_alpha = 50.0
baumgarte_beta = 40.0
[effects]
gravity = [0.0, 0.0, -9.81]
[[body]]
name = "crank"
mass = 1.0
inertia = [1e-4, {i_crank:?}, {i_crank:?}]
position = {crank_at:?}
orientation = {crank_q:?}
[[body]]
name = "rod"
kind = "rigid"
mass = 0.5
inertia = [1e-5, {i_rod:?}, {i_rod:?}, 0.0, 0.0, 0.0]
position = {rod_at:?}
orientation = {rod_q:?}
[[body]]
name = "slider"
mass = 0.4
inertia = [1e-3, 1e-3, 1e-3]
position = {c:?}
velocity = [0.0, 0.0, 0.0]
[[joint]]
name = "crank_pin"
kind = "revolute"
body1 = "ground"
body2 = "crank"
point = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]
{driver}
[[joint]]
name = "B"
kind = "spherical"
body1 = "crank"
body2 = "rod"
point = {b:?}
[[joint]]
name = "C"
kind = "universal"
body1 = "rod"
body2 = "slider"
point = {c:?}
axis = [0.0, 1.0, 0.0]
axis2 = [0.0, 0.0, 1.0]
[[joint]]
name = "slide"
kind = "translational"
body1 = "ground"
body2 = "slider"
point = {c:?}
axis = [1.0, 0.0, 0.0]
[[force]]
kind = "tsda"
name = "return_spring"
body1 = "ground"
body2 = "slider"
point1 = [1.5, 0.0, 0.0]
point2 = {c:?}
stiffness = 50.0
damping = 0.5
free_length = 0.3
actuator = 1.0
[[force]]
kind = "cable"
body = "rod"
anchor = [0.6, 0.0, 0.5]
point = {rod_at:?}
ea = 1e3
damping = 0.1
length = 0.45
"#,
        driver = if driven {
            "driver = [0.0, 0.0, 200.0]"
        } else {
            ""
        },
    );
    if driven {
        scene.joint[0] = scene.joint[0].clone().driver([0.0, 0.0, 200.0]);
    } else {
        scene = scene
            .force(
                ForceSpec::rsda("crank_pin", 2.0, 0.01)
                    .name("crank_spring")
                    .angle0_deg(10.0),
            )
            .latch(LatchSpec::kinematic("crank_pin", 15.0).direction("both"));
        toml.push_str(
            r#"[[force]]
kind = "rsda"
name = "crank_spring"
joint = "crank_pin"
stiffness = 2.0
damping = 0.01
angle0_deg = 10.0
[[latch]]
joint = "crank_pin"
angle_deg = 15.0
kind = "kinematic"
direction = "both"
"#,
        );
    }
    (scene, toml)
}

#[test]
fn slider_crank_from_values_is_the_toml_scene() {
    let (scene, toml) = slider_crank(false);
    let summary = assert_same(&scene, &toml);
    assert_eq!(
        summary.events.len(),
        1,
        "the latch must engage: {:?}",
        summary.events
    );
}

#[test]
fn driven_slider_crank_from_values_is_the_toml_scene() {
    let (scene, toml) = slider_crank(true);
    let summary = assert_same(&scene, &toml);
    // At rest at t = 0, as the driver 200 t^2 degrees starts: consistent, so the
    // constraints hold from the first row.
    assert!(
        summary.max_constraint_violation < 1e-8,
        "{}",
        summary.max_constraint_violation
    );
}

#[test]
fn flexible_keys_from_values_are_the_file_keys() {
    // No modal file is read here: the specs themselves must agree.
    let scene = Scene::new(
        SimulationSpec::new(1.0, 0.01)
            .integrator("sdirk2")
            .adaptive(true)
            .projection(true),
    )
    .base_dir("")
    .effects(
        EffectsSpec::default()
            .flexibility(false)
            .second_order_coupling(false),
    )
    .body(
        BodySpec::flexible("panel", "panel.modal", [0.0, 0.0, 1.0])
            .modes([1, 2])
            .damping_ratios([0.01, 0.02])
            .modal_coordinates([0.0, 1e-3])
            .modal_velocities([0.0, 0.0])
            .angular_velocity([0.0, 0.0, 0.1]),
    )
    .body(BodySpec::flexible("arm", "arm.modal", [1.0, 0.0, 0.0]).damping_ratio(0.005))
    .joint(
        JointSpec::new("hinge", "revolute", "panel", "arm")
            .interfaces(Some("tip"), Some("root"))
            .axis([0.0, 1.0, 0.0]),
    )
    .joint(JointSpec::new("mount", "fixed", "ground", "panel").interface2("base"))
    .force(
        ForceSpec::tsda("panel", "arm", 10.0, 0.0)
            .interface1("tip")
            .interface2("root")
            .stiffness(20.0),
    )
    .force(ForceSpec::cable("arm", [2.0, 0.0, 0.0], 1e4).interface("root"));
    let toml = r#"
[simulation]
end_time = 1.0
output_step = 0.01
integrator = "sdirk2"
adaptive = true
projection = true
[effects]
flexibility = false
second_order_coupling = false
[[body]]
name = "panel"
kind = "flexible"
modal = "panel.modal"
position = [0.0, 0.0, 1.0]
modes = [1, 2]
damping_ratio = [0.01, 0.02]
modal_coordinates = [0.0, 1e-3]
modal_velocities = [0.0, 0.0]
angular_velocity = [0.0, 0.0, 0.1]
[[body]]
name = "arm"
kind = "flexible"
modal = "arm.modal"
position = [1.0, 0.0, 0.0]
damping_ratio = 0.005
[[joint]]
name = "hinge"
kind = "revolute"
body1 = "panel"
body2 = "arm"
interface1 = "tip"
interface2 = "root"
axis = [0.0, 1.0, 0.0]
[[joint]]
name = "mount"
kind = "fixed"
body1 = "ground"
body2 = "panel"
interface2 = "base"
[[force]]
kind = "tsda"
body1 = "panel"
body2 = "arm"
interface1 = "tip"
interface2 = "root"
stiffness = 20.0
[[force]]
kind = "cable"
body = "arm"
anchor = [2.0, 0.0, 0.0]
interface = "root"
ea = 1e4
"#;
    let parsed = Scene::from_toml(toml, Path::new("scene.toml")).unwrap();
    assert_eq!(scene, parsed);
    assert_eq!(parsed.body[0].modes, Some(ModesSpec::List(vec![1, 2])));
    assert_eq!(parsed.body[1].damping_ratio, Some(RatioSpec::One(0.005)));
    // A value scene fails where its file fails, with the same words.
    let err = |s: &Scene| s.build("scene.toml").unwrap_err().to_string();
    assert_eq!(err(&scene), err(&parsed));
    assert!(
        err(&scene).contains("body[0] \"panel\".modal"),
        "{}",
        err(&scene)
    );
}
