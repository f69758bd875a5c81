//! Latches and the loads they cause against closed forms and statics: the torque a lock
//! holds, the energy and impulse of a plastic lock, the peak of a spring latch whatever
//! the output step, the locking direction, and which reaction components a turning or
//! doubly locked hinge pair leaves undetermined.

mod common;
use common::*;

/// A uniform rod (m = 2 kg, L = 1.2 m) hanging along -z from a revolute about y at the
/// origin, no gravity, turning at `omega` rad/s; J about the pivot = m L^2 / 3 = 0.96.
fn rod(omega: f64, step: f64, extra: &str) -> String {
    let (l, m) = (1.2f64, 2.0f64);
    let i = m * l * l / 12.0;
    format!(
        "[simulation]\nend_time = 1.0\noutput_step = {step}\nrtol = 1e-10\natol = 1e-12\n[[body]]\nname = \"rod\"\nmass = {m}\ninertia = [{i}, {i}, 1e-4]\nposition = [0.0, 0.0, {}]\nvelocity = [{}, 0.0, 0.0]\nangular_velocity = [0.0, {omega}, 0.0]\n[[joint]]\nname = \"pivot\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"rod\"\npoint = [0.0, 0.0, 0.0]\naxis = [0.0, 1.0, 0.0]\n{extra}",
        -l / 2.0,
        -omega * l / 2.0
    )
}

const J: f64 = 0.96;
const TORQUE: &str =
    "[[force]]\nkind = \"rsda\"\njoint = \"pivot\"\ntorque_table = [[-360.0, 0.5], [360.0, 0.5]]\n";

#[test]
fn a_locked_hinge_reports_the_torque_that_holds_its_spring_and_the_impact() {
    // A constant 0.5 N m drives the rod from rest into a kinematic lock at 60 degrees.
    // Statics after the lock: the rod is at rest, so the hinge's reaction torque about
    // its axis is -0.5 N m (before, the lock row's torque was missing from the hinge).
    // The plastic impact takes all the kinetic energy, tau theta = 0.5 pi/3 J, and its
    // angular impulse is the angular momentum J omega = sqrt(2 tau theta J); the energy
    // balance (kinetic + potential + dissipated) holds across the lock to 1e-9.
    let scene = rod(
        0.0,
        0.01,
        &format!("{TORQUE}[[latch]]\njoint = \"pivot\"\nangle_deg = 60.0\nkind = \"kinematic\"\n"),
    )
    .replace("end_time = 1.0", "end_time = 3.0");
    let run = simulate(&scene);
    let ev = &run.summary.events;
    assert_eq!(ev.len(), 1, "{ev:?}");
    let work = 0.5 * 60f64.to_radians();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(
        rel(ev[0].energy_lost, work) < 1e-8,
        "energy lost {} vs {work}",
        ev[0].energy_lost
    );
    let impulse = (2.0 * work * J).sqrt();
    assert!(
        rel(ev[0].lock_impulse, impulse) < 1e-8,
        "impulse {} vs {impulse}",
        ev[0].lock_impulse
    );
    let (t, jtz) = (run.col("time"), run.col("pivot.jtz"));
    for k in 0..t.len() {
        if t[k] > ev[0].time + 1e-6 {
            assert!(
                (jtz[k] + 0.5).abs() < 1e-8,
                "t = {}: hinge torque {}",
                t[k],
                jtz[k]
            );
        }
    }
    let e = run.total_energy();
    let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max);
    assert!(
        drift < 1e-9 * work,
        "energy balance off by {drift:e} J across the lock"
    );
}

#[test]
fn a_bar_into_a_spring_latch_has_the_closed_form_peak_at_a_coarse_output_step() {
    // The rod at 2 rad/s meets a spring latch (k = 2000 N m/rad, no damping) at 30 deg:
    // it overshoots by theta_max = omega sqrt(J / k) = 2.51 deg, a quarter period
    // (34 ms) later, with latch torque k theta_max = omega sqrt(J k) and hinge force
    // m (L/2) k theta_max / J (the tangential m r alpha at rest). Rows every 0.1 s
    // miss that instant; the event's peaks come from the integrator's steps: 1%.
    let (omega, k) = (2.0f64, 2000.0f64);
    let scene = rod(
        omega,
        0.1,
        &format!(
            "[[latch]]\njoint = \"pivot\"\nangle_deg = 30.0\nkind = \"spring\"\nstiffness = {k}\n"
        ),
    );
    let run = simulate(&scene);
    let ev = &run.summary.events;
    assert_eq!(ev.len(), 1, "{ev:?}");
    let theta_max = omega * (J / k).sqrt();
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(
        rel(ev[0].peak_overshoot_deg, theta_max.to_degrees()) < 0.01,
        "overshoot {} deg vs {}",
        ev[0].peak_overshoot_deg,
        theta_max.to_degrees()
    );
    assert!(
        rel(ev[0].peak_latch_torque, k * theta_max) < 0.01,
        "latch torque {}",
        ev[0].peak_latch_torque
    );
    let force = 2.0 * 0.6 * k * theta_max / J;
    assert!(
        rel(ev[0].peak_reaction, force) < 0.01,
        "hinge force {} vs {force}",
        ev[0].peak_reaction
    );
}

#[test]
fn latches_engage_only_when_the_angle_passes_in_their_direction() {
    // An RSDA (4 N m/rad about 0) makes the rod a harmonic oscillator,
    // theta = (omega / W) sin(W t), W = sqrt(4 / J), amplitude 56 deg. A latch at 20 deg
    // is first passed increasing at t1 = asin(20 deg W / omega) / W, then decreasing at
    // pi / W - t1. Default (from the sign of angle_deg) and "increasing" fire at t1,
    // "decreasing" at pi / W - t1, "both" at t1 (before, every latch fired at t1).
    let omega = 2.0f64;
    let w = (4.0 / J).sqrt();
    let t1 = (20f64.to_radians() * w / omega).asin() / w;
    for (direction, want) in [
        ("", t1),
        ("direction = \"increasing\"\n", t1),
        (
            "direction = \"decreasing\"\n",
            std::f64::consts::PI / w - t1,
        ),
        ("direction = \"both\"\n", t1),
    ] {
        let scene = rod(
            omega,
            0.01,
            &format!("[[force]]\nkind = \"rsda\"\njoint = \"pivot\"\nstiffness = 4.0\n[[latch]]\njoint = \"pivot\"\nangle_deg = 20.0\nkind = \"spring\"\nstiffness = 1.0\n{direction}"),
        )
        .replace("end_time = 1.0", "end_time = 2.0");
        let run = simulate(&scene);
        let ev = &run.summary.events;
        assert_eq!(ev.len(), 1, "{direction}: {ev:?}");
        assert!(
            (ev[0].time - want).abs() < 1e-8,
            "{direction}: event at {} vs {want}",
            ev[0].time
        );
    }
    let bad = rod(0.0, 0.01, "[[latch]]\njoint = \"pivot\"\nangle_deg = 20.0\nkind = \"spring\"\nstiffness = 1.0\ndirection = \"up\"\n");
    let e = try_simulate(&bad)
        .expect_err("a bad direction is refused")
        .to_string();
    assert!(
        e.contains("latch[0].direction") && e.contains("increasing"),
        "{e}"
    );
}

#[test]
fn a_driven_joint_keeps_its_law_through_another_joints_lock() {
    // A rod swings down about the ground hinge (axis z, gravity -y) into a kinematic lock
    // at -10 deg; a second rod on its tip is driven relative to it, theta_1 = -100 t^2
    // deg (`driver = [0, 0, -100]`). The lock's plastic impact changes the velocities,
    // but the driven joint's velocity is prescribed: through and after the impact its
    // angle is -100 t^2 deg (the closed form; before, the projection took the driver's
    // rate to zero and the joint fell off its law by 1e-3 deg, 2.5e-5 of constraint
    // violation). Tolerance 1e-7 deg, and the run's violation below 1e-9.
    let (l, m) = (0.5f64, 1.0f64);
    let i = m * l * l / 12.0;
    let scene = format!(
        "[simulation]\nend_time = 0.6\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[effects]\ngravity = [0.0, -9.81, 0.0]\n[[body]]\nname = \"upper\"\nmass = {m}\ninertia = [1e-4, {i}, {i}]\nposition = [{h}, 0.0, 0.0]\n[[joint]]\nname = \"shoulder\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"upper\"\npoint = [0.0, 0.0, 0.0]\naxis = [0.0, 0.0, 1.0]\n[[body]]\nname = \"lower\"\nmass = {m}\ninertia = [1e-4, {i}, {i}]\nposition = [{x}, 0.0, 0.0]\n[[joint]]\nname = \"elbow\"\nkind = \"revolute\"\nbody1 = \"upper\"\nbody2 = \"lower\"\npoint = [{l}, 0.0, 0.0]\naxis = [0.0, 0.0, 1.0]\ndriver = [0.0, 0.0, -100.0]\n[[latch]]\njoint = \"shoulder\"\nangle_deg = -10.0\nkind = \"kinematic\"\n",
        h = l / 2.0,
        x = 1.5 * l,
    );
    let run = simulate(&scene);
    assert_eq!(run.summary.events.len(), 1, "{:?}", run.summary.events);
    let te = run.summary.events[0].time;
    assert!(te > 0.05 && te < 0.5, "the lock engages mid-run: {te}");
    let mut after = 0;
    for i in 0..run.rows.len() {
        let t = run.at(i, "time");
        let angle = run.at(i, "elbow.angle");
        assert!(
            (angle + 100.0 * t * t).abs() < 1e-7,
            "t = {t}: elbow at {angle} deg vs {}",
            -100.0 * t * t
        );
        after += usize::from(t > te);
    }
    assert!(after > 10, "rows after the lock: {after}");
    assert!(
        run.summary.max_constraint_violation < 1e-9,
        "{}",
        run.summary.max_constraint_violation
    );
}

/// A rotor on a revolute about world x, spinning at 3 rad/s, carrying a flap on two
/// coaxial hinges along the rotor's z (world z at t = 0), 0.4 m apart.
fn rotor_with_flap(extra: &str) -> String {
    format!(
        "[simulation]\nend_time = 1.0\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[[body]]\nname = \"rotor\"\nmass = 5.0\ninertia = [0.2, 0.3, 0.25]\nposition = [0.0, 0.0, 0.0]\nangular_velocity = [3.0, 0.0, 0.0]\n[[body]]\nname = \"flap\"\nmass = 1.0\ninertia = [0.02, 0.01, 0.015]\nposition = [0.0, 0.3, 0.0]\nvelocity = [0.0, 0.0, 0.9]\nangular_velocity = [3.0, 0.0, 0.0]\n[[joint]]\nname = \"spin\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"rotor\"\npoint = [0.0, 0.0, 0.0]\naxis = [1.0, 0.0, 0.0]\n[[joint]]\nname = \"ha\"\nkind = \"revolute\"\nbody1 = \"rotor\"\nbody2 = \"flap\"\npoint = [0.0, 0.1, -0.2]\naxis = [0.0, 0.0, 1.0]\n[[joint]]\nname = \"hb\"\nkind = \"revolute\"\nbody1 = \"rotor\"\nbody2 = \"flap\"\npoint = [0.0, 0.1, 0.2]\naxis = [0.0, 0.0, 1.0]\n{extra}"
    )
}

#[test]
fn a_turning_hinge_pair_never_prints_its_indeterminate_split_as_numbers() {
    // The pair's axial force split is indeterminate (jfz NaN); as the rotor turns, the
    // hinge axis leaves world z, and every world component that takes a part of an
    // indeterminate joint-frame axis (weight above 1e-3) must be NaN in that row. The
    // joint frame is R_WJ = A_rotor frame_from_axis(z) (the rotor starts at identity).
    let run = simulate(&rotor_with_flap(""));
    let names = ["fx", "fy", "fz", "tx", "ty", "tz"];
    let jnames = ["jfx", "jfy", "jfz", "jtx", "jty", "jtz"];
    let e: Vec<Vec<f64>> = ["e0", "e1", "e2", "e3"]
        .iter()
        .map(|c| run.col(&format!("rotor.{c}")))
        .collect();
    let r0 = mbd::kinematics::frame_from_axis(&nalgebra::Vector3::z());
    let mut turned = 0;
    for h in ["ha", "hb"] {
        let jf: Vec<Vec<f64>> = jnames
            .iter()
            .map(|c| run.col(&format!("{h}.{c}")))
            .collect();
        let wf: Vec<Vec<f64>> = names.iter().map(|c| run.col(&format!("{h}.{c}"))).collect();
        assert!(
            jf[2].iter().all(|v| v.is_nan()),
            "{h}.jfz is the indeterminate axial split"
        );
        assert!(
            jf[5].iter().all(|v| !v.is_nan()),
            "{h}.jtz, the torque about the free axis, is determinate"
        );
        for i in 0..e[0].len() {
            let q = nalgebra::Vector4::new(e[0][i], e[1][i], e[2][i], e[3][i]);
            let r = mbd::kinematics::rotation(&q.normalize()) * r0;
            for k in 0..3 {
                for (off, what) in [(0, "force"), (3, "torque")] {
                    let mixed = (0..3).any(|c| jf[off + c][i].is_nan() && r[(k, c)].abs() > 1e-3);
                    assert_eq!(
                        wf[off + k][i].is_nan(),
                        mixed,
                        "row {i}: {h}.{} ({what}) NaN should be {mixed}",
                        names[off + k]
                    );
                    turned += usize::from(mixed && k < 2 && off == 0);
                }
            }
        }
    }
    assert!(turned > 0, "the axis must leave world z during the run");
}

#[test]
fn two_locks_on_one_coaxial_pair_leave_their_split_indeterminate_and_the_total_held() {
    // A door on two coaxial hinges to ground (axis z), driven by 0.5 N m on hinge ha,
    // kinematic latches on both hinges at 45 deg: both lock at once, and the second
    // lock row is dependent on the first. From then on each hinge's torque about the
    // axis is an indeterminate split (NaN; before, the t = 0 mask printed it as numbers)
    // while the pair's total holds the drive: -0.5 N m (statics, 1e-8).
    let scene = "[simulation]\nend_time = 2.0\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[[body]]\nname = \"door\"\nmass = 3.0\ninertia = [0.3, 0.2, 0.25]\nposition = [0.5, 0.0, 0.0]\n[[joint]]\nname = \"ha\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"door\"\npoint = [0.0, 0.0, -0.5]\naxis = [0.0, 0.0, 1.0]\n[[joint]]\nname = \"hb\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"door\"\npoint = [0.0, 0.0, 0.5]\naxis = [0.0, 0.0, 1.0]\n[[force]]\nkind = \"rsda\"\njoint = \"ha\"\ntorque_table = [[-360.0, 0.5], [360.0, 0.5]]\n[[latch]]\njoint = \"ha\"\nangle_deg = 45.0\nkind = \"kinematic\"\n[[latch]]\njoint = \"hb\"\nangle_deg = 45.0\nkind = \"kinematic\"\n";
    let run = simulate(scene);
    let ev = &run.summary.events;
    assert_eq!(ev.len(), 2, "{ev:?}");
    let te = ev[0].time;
    let t = run.col("time");
    let (a, b, total) = (run.col("ha.jtz"), run.col("hb.jtz"), run.col("ha+hb.jtz"));
    let mut after = 0;
    for k in 0..t.len() {
        if t[k] < te {
            assert!(
                !a[k].is_nan() && !b[k].is_nan(),
                "t = {}: before the lock jtz is free and 0",
                t[k]
            );
        } else if t[k] > te + 1e-6 {
            after += 1;
            assert!(
                a[k].is_nan() && b[k].is_nan(),
                "t = {}: the lock split must be NaN",
                t[k]
            );
            assert!(
                (total[k] + 0.5).abs() < 1e-8,
                "t = {}: pair torque {}",
                t[k],
                total[k]
            );
        }
    }
    assert!(after > 10);
    assert!(run
        .summary
        .indeterminate_components_final
        .iter()
        .any(|c| c == "ha.jtz"));
}
