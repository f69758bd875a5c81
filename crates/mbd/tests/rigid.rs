//! Rigid multibody dynamics against closed-form solutions and conservation laws.

mod common;
use common::*;

/// A uniform rod (mass m, length L) hanging from a revolute at its top end.
fn rod_pendulum(theta0_deg: f64, end: f64, extra: &str) -> String {
    let (l, m) = (1.2f64, 2.0f64);
    let th = theta0_deg.to_radians();
    let (cx, cz) = (0.5 * l * th.sin(), -0.5 * l * th.cos());
    let i = m * l * l / 12.0;
    // Orientation: rotation by theta about +y (Euler parameters).
    let (e0, e2) = ((th / 2.0).cos(), (th / 2.0).sin());
    format!(
        r#"units = "SI"
[simulation]
end_time = {end}
output_step = 0.01
rtol = 1e-10
atol = 1e-12
[effects]
gravity = [0.0, 0.0, -9.81]
[[body]]
name = "rod"
mass = {m}
inertia = [{i}, {i}, 1e-4]
position = [{cx}, 0.0, {cz}]
orientation = [{e0}, 0.0, {e2}, 0.0]
[[joint]]
name = "pivot"
kind = "revolute"
body1 = "ground"
body2 = "rod"
point = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]
{extra}"#
    )
}

#[test]
fn rod_pendulum_small_amplitude_period() {
    // T = 2 pi sqrt(I_pivot / (m g d)), I_pivot = m L^2 / 3, d = L / 2 (compound
    // pendulum); at 1 degree the amplitude correction (1 + theta^2/16) is 2e-5.
    let run = simulate(&rod_pendulum(1.0, 4.0, ""));
    // The joint angle is measured from the initial configuration: the swing is centred
    // on minus the release angle. Crossings of the centre, linearly interpolated.
    let a0 = run.col("pivot.angle");
    let mid = 0.5
        * (a0.iter().cloned().fold(f64::MIN, f64::max)
            + a0.iter().cloned().fold(f64::MAX, f64::min));
    let a: Vec<f64> = a0.iter().map(|v| v - mid).collect();
    let t = run.col("time");
    let mut crossings = Vec::new();
    for k in 1..a.len() {
        if a[k - 1] > 0.0 && a[k] <= 0.0 || a[k - 1] < 0.0 && a[k] >= 0.0 {
            crossings.push(t[k - 1] + (t[k] - t[k - 1]) * a[k - 1] / (a[k - 1] - a[k]));
        }
    }
    let period =
        2.0 * (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let l = 1.2f64;
    let exact = 2.0
        * std::f64::consts::PI
        * ((l * l / 3.0) / (9.81 * l / 2.0)).sqrt()
        * (1.0 + (1f64.to_radians()).powi(2) / 16.0);
    assert!(
        (period - exact).abs() / exact < 1e-4,
        "period {period} vs {exact}"
    );
}

#[test]
fn rod_pendulum_reaction_at_the_bottom_from_energy() {
    // Released from 90 degrees: at the bottom omega^2 = m g d / I_pivot * 2 (energy) and
    // the pivot pulls up with m g + m omega^2 d (no tangential force at the bottom).
    let run = simulate(&rod_pendulum(90.0, 1.5, ""));
    // The bottom: the centre of mass crosses x = 0.
    let a = run.col("rod.x");
    let fz = run.col("pivot.fz");
    let k = (1..a.len())
        .find(|&k| a[k - 1] > 0.0 && a[k] <= 0.0)
        .expect("reaches the bottom");
    let (l, m, g) = (1.2f64, 2.0f64, 9.81f64);
    let w2 = m * g * (l / 2.0) / (m * l * l / 3.0) * 2.0;
    let exact = m * g + m * w2 * l / 2.0; // = 2.5 m g
                                          // The reaction peaks at the bottom: interpolate it quadratically (samples k-1, k, k+1)
                                          // to the crossing time.
    let t = run.col("time");
    let tc = t[k - 1] + (t[k] - t[k - 1]) * a[k - 1] / (a[k - 1] - a[k]);
    let (t0, t1, t2) = (t[k - 1], t[k], t[k + 1]);
    let f = fz[k - 1] * (tc - t1) * (tc - t2) / ((t0 - t1) * (t0 - t2))
        + fz[k] * (tc - t0) * (tc - t2) / ((t1 - t0) * (t1 - t2))
        + fz[k + 1] * (tc - t0) * (tc - t1) / ((t2 - t0) * (t2 - t1));
    // Reaction on the rod at the pivot points up (+z).
    assert!(
        (f - exact).abs() / exact < 1e-4,
        "bottom reaction {f} vs {exact}"
    );
    let e = run.total_energy();
    let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / (m * g * l / 2.0);
    assert!(drift < 1e-8, "energy drift {drift}");
}

fn chain(n: usize, end: f64, rtol: f64, alpha: Option<f64>) -> String {
    // n links of length 0.5 hanging from ground by revolutes about y, released horizontal.
    let mut s = format!(
        "units = \"SI\"\n[simulation]\nend_time = {end}\noutput_step = 0.01\nrtol = {rtol}\natol = {}\n{}[effects]\ngravity = [0.0, 0.0, -9.81]\n",
        rtol * 1e-2,
        alpha.map_or(String::new(), |a| format!("baumgarte_alpha = {a}\nbaumgarte_beta = {a}\n"))
    );
    let l = 0.5;
    for k in 0..n {
        let x0 = k as f64 * l;
        s.push_str(&format!(
            "[[body]]\nname = \"link{k}\"\nmass = {}\ninertia = [1e-3, {}, {}]\nposition = [{}, 0.0, 0.0]\n",
            1.0 + 0.1 * k as f64,
            (1.0 + 0.1 * k as f64) * l * l / 12.0,
            (1.0 + 0.1 * k as f64) * l * l / 12.0,
            x0 + l / 2.0
        ));
        let prev = if k == 0 {
            "ground".to_string()
        } else {
            format!("link{}", k - 1)
        };
        s.push_str(&format!("[[joint]]\nname = \"j{k}\"\nkind = \"revolute\"\nbody1 = \"{prev}\"\nbody2 = \"link{k}\"\npoint = [{x0}, 0.0, 0.0]\naxis = [0.0, 1.0, 0.0]\n"));
    }
    s
}

#[test]
fn the_output_step_never_changes_the_solution() {
    // Rows every 10 ms and every 1 ms of the same chaotic double pendulum (rtol 1e-6,
    // max_step 0.01 s in both): the same Baumgarte rates (they come from the scene, not
    // from the sampling; before, 1 / output_step gave 100 and 1000 /s) and, at the common
    // times, the same states within the integrator's tolerance (10 rtol of the 1 m
    // scale, 3 s, past the onset of chaos where any change in the dynamics shows).
    let scene = |step: f64| {
        chain(2, 3.0, 1e-6, None).replace(
            "output_step = 0.01\n",
            &format!("output_step = {step}\nmax_step = 0.01\n"),
        )
    };
    let (coarse, fine) = (simulate(&scene(0.01)), simulate(&scene(0.001)));
    assert_eq!(
        (
            coarse.summary.baumgarte.alpha,
            coarse.summary.baumgarte.beta
        ),
        (fine.summary.baumgarte.alpha, fine.summary.baumgarte.beta)
    );
    let (tc, tf) = (coarse.col("time"), fine.col("time"));
    for name in ["link1.x", "link1.z", "link0.x", "link0.z"] {
        let (c, f) = (coarse.col(name), fine.col(name));
        for (i, t) in tc.iter().enumerate() {
            let j = tf
                .iter()
                .position(|x| (x - t).abs() < 1e-9)
                .expect("common time");
            assert!(
                (c[i] - f[j]).abs() < 1e-5,
                "{name} at t = {t}: {} vs {}",
                c[i],
                f[j]
            );
        }
    }
}

#[test]
fn double_pendulum_and_ten_body_chain_conserve_energy() {
    // Conservative: kinetic + potential constant. Tolerance 1e-7 relative to the
    // energy scale m g L over 10 s at rtol 1e-10.
    for n in [2usize, 10] {
        let run = simulate(&chain(n, if n == 2 { 10.0 } else { 3.0 }, 1e-10, None));
        let e = run.total_energy();
        let scale: f64 = (0..n).map(|k| (1.0 + 0.1 * k as f64) * 9.81 * 0.5).sum();
        let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / scale;
        assert!(drift < 1e-7, "{n} bodies: energy drift {drift:e}");
        assert!(
            run.summary.max_constraint_violation < 1e-8,
            "{n} bodies: violation {}",
            run.summary.max_constraint_violation
        );
        assert!(run.summary.redundant_constraints.is_empty());
    }
}

#[test]
fn baumgarte_bounds_the_drift_that_plain_index_one_lets_grow() {
    // At a loose tolerance, without stabilisation the position-level violation drifts;
    // Baumgarte (alpha = beta = 100/s) keeps it orders of magnitude smaller.
    let loose = simulate(&chain(3, 5.0, 1e-5, Some(0.0)));
    let stab = simulate(&chain(3, 5.0, 1e-5, Some(100.0)));
    let (a, b) = (
        loose.summary.max_constraint_violation,
        stab.summary.max_constraint_violation,
    );
    assert!(b < a / 10.0, "Baumgarte {b:e} vs none {a:e}");
}

#[test]
fn torque_free_body_keeps_its_angular_momentum_through_the_flip() {
    // Spin about the intermediate axis (Dzhanibekov): the body flips, the world
    // angular momentum J_W w_W stays constant (1e-9 relative) and so does the energy.
    let scene = r#"units = "SI"
[simulation]
end_time = 20.0
output_step = 0.05
rtol = 1e-12
atol = 1e-14
[[body]]
name = "tbar"
mass = 1.0
inertia = [1.0, 2.0, 3.0]
position = [0.0, 0.0, 0.0]
angular_velocity = [0.01, 3.0, 0.0]
"#;
    let run = simulate(scene);
    let (e0, e1, e2, e3) = (
        run.col("tbar.e0"),
        run.col("tbar.e1"),
        run.col("tbar.e2"),
        run.col("tbar.e3"),
    );
    let (wx, wy, wz) = (run.col("tbar.wx"), run.col("tbar.wy"), run.col("tbar.wz"));
    let j = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 2.0, 3.0));
    let h = |k: usize| {
        let p = nalgebra::Vector4::new(e0[k], e1[k], e2[k], e3[k]);
        let a = mbd::kinematics::rotation(&p);
        a * j * a.transpose() * nalgebra::Vector3::new(wx[k], wy[k], wz[k])
    };
    let h0 = h(0);
    let mut worst = 0.0f64;
    let mut flipped = false;
    for k in 0..e0.len() {
        worst = worst.max((h(k) - h0).norm() / h0.norm());
        let p = nalgebra::Vector4::new(e0[k], e1[k], e2[k], e3[k]);
        let y_body = mbd::kinematics::rotation(&p) * nalgebra::Vector3::y();
        flipped |= y_body.y < -0.9;
    }
    assert!(worst < 1e-9, "angular momentum drift {worst:e}");
    assert!(flipped, "the intermediate axis must flip");
}

#[test]
fn redundant_coaxial_hinges_are_detected_and_move_like_one_hinge() {
    let single = rod_pendulum(30.0, 1.0, "");
    let double = rod_pendulum(
        30.0,
        1.0,
        "[[joint]]\nname = \"pivot2\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"rod\"\npoint = [0.0, 0.3, 0.0]\naxis = [0.0, 1.0, 0.0]\n",
    );
    let (a, b) = (simulate(&single), simulate(&double));
    assert!(a.summary.redundant_constraints.is_empty());
    assert_eq!(
        b.summary.redundant_constraints.len(),
        5,
        "{:?}",
        b.summary.redundant_constraints
    );
    assert!(
        b.summary
            .indeterminate_joints
            .contains(&"pivot".to_string())
            && b.summary
                .indeterminate_joints
                .contains(&"pivot2".to_string())
    );
    let (xa, xb) = (a.col("rod.x"), b.col("rod.x"));
    for (p, q) in xa.iter().zip(&xb) {
        assert!((p - q).abs() < 1e-9, "{p} vs {q}");
    }
    assert!(
        b.col("pivot2.fz").iter().all(|v| v.is_nan()),
        "indeterminate reactions are reported as NaN, not numbers"
    );
    // Per component: the split of the forces and of the bending torques is indeterminate,
    // the torque about the free axis (world y here) is not: it is zero at both hinges.
    let ic = &b.summary.indeterminate_components;
    assert!(
        ic.contains(&"pivot2.fx".to_string()) && ic.contains(&"pivot.tx".to_string()),
        "{ic:?}"
    );
    assert!(
        !ic.contains(&"pivot2.ty".to_string()) && !ic.contains(&"pivot.ty".to_string()),
        "{ic:?}"
    );
    assert!(
        b.col("pivot2.ty").iter().all(|v| v.abs() < 1e-9),
        "no torque about the hinge axis"
    );
    // The pair's total is determinate: it equals the single hinge's reaction (the pair's
    // second point is on the axis, so forces and torques about the first point agree).
    for c in ["fx", "fy", "fz", "tx", "ty", "tz"] {
        let (one, pair) = (
            a.col(&format!("pivot.{c}")),
            b.col(&format!("pivot+pivot2.{c}")),
        );
        for (p, q) in one.iter().zip(&pair) {
            assert!(
                (p - q).abs() < 1e-8 * (1.0 + p.abs()),
                "{c}: single {p} vs pair total {q}"
            );
        }
    }
}

#[test]
fn rsda_driven_hinge_latches_at_the_analytic_time() {
    // No gravity, constant torque tau on a rod about its end: theta = tau t^2 / (2 I),
    // the latch at 60 degrees fires at t = sqrt(2 theta I / tau).
    let extra = "[[force]]\nkind = \"rsda\"\njoint = \"pivot\"\ntorque_table = [[-360.0, 0.5], [360.0, 0.5]]\n[[latch]]\njoint = \"pivot\"\nangle_deg = 60.0\nkind = \"spring\"\nstiffness = 1e4\ndamping = 5.0\n";
    let scene = rod_pendulum(0.0, 3.0, extra).replace("gravity = [0.0, 0.0, -9.81]", "");
    let run = simulate(&scene);
    let ev = &run.summary.events;
    assert_eq!(ev.len(), 1, "{ev:?}");
    let (m, l) = (2.0f64, 1.2f64);
    let i = m * l * l / 3.0;
    let exact = (2.0 * 60f64.to_radians() * i / 0.5).sqrt();
    assert!(
        (ev[0].time - exact).abs() < 1e-8,
        "event at {} vs {exact}",
        ev[0].time
    );
    assert!(ev[0].peak_reaction > 0.0);
    // After locking the hinge stays near 60 degrees (spring latch).
    let a = run.col("pivot.angle");
    assert!(
        (a[a.len() - 1] - 60.0).abs() < 1.0,
        "final angle {}",
        a[a.len() - 1]
    );
}

#[test]
fn stiff_spring_is_stable_with_the_implicit_integrator() {
    // A rod on a pivot held by a TSDA 1e6 times stiffer than gravity's m g / L: the
    // explicit stability limit is ~2.8 / omega = 1e-3 s; SDIRK2 at h = 0.01 stays bounded
    // and its energy does not grow (L-stable damping of the fast mode).
    let k = 1e6 * 2.0 * 9.81 / 1.2;
    let extra = format!("[[force]]\nkind = \"tsda\"\nbody1 = \"ground\"\nbody2 = \"rod\"\npoint1 = [0.3, 0.0, -0.6]\npoint2 = [0.0, 0.0, -0.6]\nstiffness = {k}\nfree_length = 0.3\n");
    let scene = rod_pendulum(1.0, 1.0, &extra).replace(
        "rtol = 1e-10",
        "integrator = \"sdirk2\"\nmax_step = 0.01\nrtol = 1e-10",
    );
    let run = simulate(&scene);
    let e = run.total_energy();
    assert!(e.iter().all(|x| x.is_finite()));
    assert!(
        e.iter().all(|x| *x <= e[0] + 1e-9 * e[0].abs()),
        "energy must not grow: {:?}",
        &e[..5]
    );
    assert!(run.summary.steps <= 101);
}

#[test]
fn bad_scenes_get_clear_errors() {
    let base = rod_pendulum(10.0, 1.0, "");
    let err = |s: String| match try_simulate(&s) {
        Ok(_) => panic!("must be rejected:\n{s}"),
        Err(e) => e.to_string(),
    };
    let e = err(base.replace("body2 = \"rod\"", "body2 = \"rdo\""));
    assert!(e.contains("unknown body \"rdo\""), "{e}");
    let e = err(base.replace("axis = [0.0, 1.0, 0.0]", "axis = [0.0, 0.0, 0.0]"));
    assert!(e.contains("axis must be a non-zero"), "{e}");
    let e = err(base.replace("mass = 2", "mass = -2"));
    assert!(e.contains("mass must be positive"), "{e}");
    let e = err(base.replace("inertia = [", "inertia = [-1.0, "));
    assert!(e.contains("inertia"), "{e}");
    // A driver whose initial angle disagrees with the bodies' placement.
    let e = err(base.replace(
        "axis = [0.0, 1.0, 0.0]",
        "axis = [0.0, 1.0, 0.0]\ndriver = [10.0, 0.0, 0.0]",
    ));
    assert!(e.contains("pivot") && e.contains("violate"), "{e}");
    let e = err(base.replace("kind = \"revolute\"", "kind = \"hinge\""));
    assert!(e.contains("unknown kind \"hinge\""), "{e}");
    let e = err(base.replace(
        "output_step = 0.01",
        "output_step = 0.01\nintegrator = \"rk4\"",
    ));
    assert!(
        e.contains("simulation.integrator") && e.contains("dopri5, sdirk2, esdirk4"),
        "{e}"
    );
    // Error control is the implicit integrators' option; dopri5 always has it.
    let e = err(base.replace("output_step = 0.01", "output_step = 0.01\nadaptive = true"));
    assert!(
        e.contains("simulation.adaptive") && e.contains("dopri5"),
        "{e}"
    );
}

#[test]
fn the_implicit_integrators_follow_the_explicit_one() {
    // The same pendulum by dopri5 (rtol 1e-10) and by error-controlled sdirk2 and
    // esdirk4 at rtol 1e-6: the swing angle agrees to well within their tolerance, and
    // esdirk4 (order 4) takes fewer steps than sdirk2 (order 2).
    let reference = simulate(&rod_pendulum(30.0, 2.0, ""));
    let mut steps = Vec::new();
    for name in ["sdirk2", "esdirk4"] {
        let scene = rod_pendulum(30.0, 2.0, "").replace(
            "rtol = 1e-10",
            &format!("rtol = 1e-6\nintegrator = \"{name}\"\nadaptive = true\nmax_step = 0.05"),
        );
        let run = simulate(&scene);
        let (a, b) = (reference.col("rod.x"), run.col("rod.x"));
        let diff = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-4, "{name}: rod.x differs by {diff:e}");
        steps.push(run.summary.steps);
    }
    assert!(steps[1] < steps[0], "steps sdirk2, esdirk4: {steps:?}");
}

#[test]
fn spherical_pendulum_steady_cone() {
    // A body with isotropic inertia on a spherical joint at distance L: the steady conical
    // motion has Omega^2 = g / (L cos theta) whatever the (isotropic) inertia (the orbital
    // angular momentum balances gravity's torque). Started on it, the cone angle stays
    // constant (1e-7 rad) and the azimuth turns at Omega (1e-7 relative).
    let (l, th, g) = (0.8f64, 35f64.to_radians(), 9.81f64);
    let omega = (g / (l * th.cos())).sqrt();
    let (x, z) = (l * th.sin(), -l * th.cos());
    let scene = format!(
        "[simulation]\nend_time = 5.0\noutput_step = 0.01\nrtol = 1e-11\natol = 1e-13\n[effects]\ngravity = [0.0, 0.0, -{g}]\n[[body]]\nname = \"bob\"\nmass = 1.5\ninertia = [0.01, 0.01, 0.01]\nposition = [{x}, 0.0, {z}]\nvelocity = [0.0, {}, 0.0]\nangular_velocity = [0.0, 0.0, {omega}]\n[[joint]]\nname = \"ball\"\nkind = \"spherical\"\nbody1 = \"ground\"\nbody2 = \"bob\"\npoint = [0.0, 0.0, 0.0]\n",
        omega * x
    );
    let run = simulate(&scene);
    let (xs, ys, zs, t) = (
        run.col("bob.x"),
        run.col("bob.y"),
        run.col("bob.z"),
        run.col("time"),
    );
    for k in 0..t.len() {
        let cone = (xs[k].hypot(ys[k])).atan2(-zs[k]);
        assert!(
            (cone - th).abs() < 1e-7,
            "cone angle {cone} at t = {}",
            t[k]
        );
    }
    // Azimuth after 0.5 s (under half a turn: Omega = 3.9 rad/s).
    let k = 50;
    let az = ys[k].atan2(xs[k]);
    assert!(
        (az - omega * t[k]).abs() / (omega * t[k]) < 1e-7,
        "azimuth {az} vs {}",
        omega * t[k]
    );
}

#[test]
fn kinematic_latch_holds_the_angle_and_takes_energy_out() {
    // A kinematic lock is a perfectly plastic impact: after the event the hinge angle
    // stays at the lock angle (1e-6 deg, Baumgarte-held) and kinetic energy drops to 0.
    let extra = "[[force]]\nkind = \"rsda\"\njoint = \"pivot\"\ntorque_table = [[-360.0, 0.5], [360.0, 0.5]]\n[[latch]]\njoint = \"pivot\"\nangle_deg = 60.0\nkind = \"kinematic\"\n";
    let scene = rod_pendulum(0.0, 3.0, extra).replace("gravity = [0.0, 0.0, -9.81]", "");
    let run = simulate(&scene);
    let te = run.summary.events[0].time;
    let (a, t, ke) = (
        run.col("pivot.angle"),
        run.col("time"),
        run.col("energy.kinetic"),
    );
    for k in 0..t.len() {
        if t[k] > te + 1e-9 {
            assert!((a[k] - 60.0).abs() < 1e-6, "angle {} at t = {}", a[k], t[k]);
            assert!(ke[k] < 1e-12, "kinetic energy {} after the lock", ke[k]);
        }
    }
}

#[test]
fn heavy_symmetric_top_precesses_steadily_at_the_theoretical_rate() {
    // Top on a spherical joint at its tip, centre of mass at d along the symmetry axis,
    // moments about the tip A = I1 + m d^2 (transverse), C = I3. Steady precession at
    // nutation theta: m g d = Omega (C w3 - A Omega cos theta), with w3 the total axial
    // rate (Goldstein, *Classical Mechanics*, 5.7). Started on the slow root, the angle
    // stays at theta (1e-6 rad), the azimuth turns at Omega (1e-6 relative), and the
    // vertical angular momentum about the tip is conserved (1e-9).
    let (m, d, i1, i3, g) = (1.0f64, 0.1f64, 0.002f64, 0.004f64, 9.81f64);
    let (th, w3) = (30f64.to_radians(), 150.0f64);
    let (a, c) = (i1 + m * d * d, i3);
    // Slow root of A cos(th) W^2 - C w3 W + m g d = 0.
    let qa = a * th.cos();
    let omega = (c * w3 - ((c * w3).powi(2) - 4.0 * qa * m * g * d).sqrt()) / (2.0 * qa);
    let e3 = nalgebra::Vector3::new(th.sin(), 0.0, th.cos());
    let spin = w3 - omega * th.cos();
    let w = nalgebra::Vector3::new(0.0, 0.0, omega) + spin * e3;
    let r = d * e3;
    let v = w.cross(&r);
    // Body z along e3: rotation by theta about y.
    let (q0, q2) = ((th / 2.0).cos(), (th / 2.0).sin());
    let scene = format!(
        "[simulation]\nend_time = 2.0\noutput_step = 0.01\nrtol = 1e-12\natol = 1e-14\nmax_step = 0.002\n[effects]\ngravity = [0.0, 0.0, -{g}]\n[[body]]\nname = \"top\"\nmass = {m}\ninertia = [{i1}, {i1}, {i3}]\nposition = [{}, 0.0, {}]\norientation = [{q0}, 0.0, {q2}, 0.0]\nvelocity = [{}, {}, {}]\nangular_velocity = [{}, {}, {}]\n[[joint]]\nname = \"tip\"\nkind = \"spherical\"\nbody1 = \"ground\"\nbody2 = \"top\"\npoint = [0.0, 0.0, 0.0]\n",
        r.x, r.z, v.x, v.y, v.z, w.x, w.y, w.z
    );
    let run = simulate(&scene);
    let (x, y, z, t) = (
        run.col("top.x"),
        run.col("top.y"),
        run.col("top.z"),
        run.col("time"),
    );
    for k in 0..t.len() {
        let nut = (x[k].hypot(y[k])).atan2(z[k]);
        assert!(
            (nut - th).abs() < 1e-6,
            "nutation {nut} vs {th} at t = {}",
            t[k]
        );
    }
    let k = 100; // t = 1 s: azimuth Omega t, under half a turn
    let az = y[k].atan2(x[k]);
    assert!(
        (az - omega * t[k]).abs() / (omega * t[k]) < 1e-6,
        "azimuth {az} vs {}",
        omega * t[k]
    );
    // Vertical angular momentum about the tip: J_W w + m r x v.
    let (e0, e1, e2, e3c) = (
        run.col("top.e0"),
        run.col("top.e1"),
        run.col("top.e2"),
        run.col("top.e3"),
    );
    let (wx, wy, wz) = (run.col("top.wx"), run.col("top.wy"), run.col("top.wz"));
    let (vx, vy, vz) = (run.col("top.vx"), run.col("top.vy"), run.col("top.vz"));
    let lz = |k: usize| {
        let rot = mbd::kinematics::rotation(&nalgebra::Vector4::new(e0[k], e1[k], e2[k], e3c[k]));
        let j = rot
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(i1, i1, i3))
            * rot.transpose();
        let wv = nalgebra::Vector3::new(wx[k], wy[k], wz[k]);
        let rr = nalgebra::Vector3::new(x[k], y[k], z[k]);
        (j * wv + m * rr.cross(&nalgebra::Vector3::new(vx[k], vy[k], vz[k]))).z
    };
    let l0 = lz(0);
    for k in 0..t.len() {
        assert!(
            (lz(k) - l0).abs() / l0.abs() < 1e-9,
            "L_z {} vs {l0}",
            lz(k)
        );
    }
}

#[test]
fn revolute_driver_prescribes_the_angle_and_reports_the_driving_torque() {
    // No gravity; the driver theta = 20 t^2 (deg) on the rod's pivot. The angle follows
    // the driver (1e-7 deg) and the reaction torque about the axis is I_pivot theta''
    // (1e-6 relative), I_pivot = m L^2 / 3.
    let scene = rod_pendulum(0.0, 1.0, "")
        .replace("gravity = [0.0, 0.0, -9.81]", "")
        .replace(
            "axis = [0.0, 1.0, 0.0]\n",
            "axis = [0.0, 1.0, 0.0]\ndriver = [0.0, 0.0, 20.0]\n",
        );
    let run = simulate(&scene);
    let (t, a, tz) = (
        run.col("time"),
        run.col("pivot.angle"),
        run.col("pivot.jtz"),
    );
    let (m, l) = (2.0f64, 1.2f64);
    let torque = m * l * l / 3.0 * 40f64.to_radians();
    for k in 0..t.len() {
        assert!(
            (a[k] - 20.0 * t[k] * t[k]).abs() < 1e-7,
            "angle {} vs {}",
            a[k],
            20.0 * t[k] * t[k]
        );
        assert!(
            (tz[k].abs() - torque).abs() / torque < 1e-6,
            "torque {} vs {torque}",
            tz[k]
        );
    }
}

/// A four-bar in the x-z plane (ground 2, crank 1, coupler 2.2, rocker 1.5), crank at 60
/// degrees turning at 2 rad/s, under gravity. `kinds` gives the joints at A, B, C, D.
fn four_bar(kinds: [&str; 4]) -> String {
    let (a, d) = ([0.0f64, 0.0], [2.0f64, 0.0]);
    let phi = 60f64.to_radians();
    let b = [phi.cos(), phi.sin()];
    // C: |C - B| = 2.2, |C - D| = 1.5 (upper intersection).
    let (r1, r2) = (2.2f64, 1.5f64);
    let dx = [d[0] - b[0], d[1] - b[1]];
    let dist = dx[0].hypot(dx[1]);
    let along = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist);
    let h = (r1 * r1 - along * along).sqrt();
    let c = [
        b[0] + along * dx[0] / dist - h * dx[1] / dist,
        b[1] + along * dx[1] / dist + h * dx[0] / dist,
    ];
    let rod = |name: &str, p: [f64; 2], q: [f64; 2], m: f64| {
        let (mx, mz) = (0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]));
        let len = (q[0] - p[0]).hypot(q[1] - p[1]);
        // Body x along the rod: rotation about y by -atan2(dz, dx).
        let ang = -(q[1] - p[1]).atan2(q[0] - p[0]);
        let i = m * len * len / 12.0;
        format!("[[body]]\nname = \"{name}\"\nmass = {m}\ninertia = [1e-4, {i}, {i}]\nposition = [{mx}, 0.0, {mz}]\norientation = [{}, 0.0, {}, 0.0]\n", (ang / 2.0).cos(), (ang / 2.0).sin())
    };
    // Initial velocities: the crank turns at w about +y... consistent rates follow from a
    // velocity projection-free start: give all bodies zero velocity and let gravity act.
    let mut s = String::from("[simulation]\nend_time = 2.0\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[effects]\ngravity = [0.0, 0.0, -9.81]\n");
    s.push_str(&rod("crank", a, b, 1.0));
    s.push_str(&rod("coupler", b, c, 2.2));
    s.push_str(&rod("rocker", d, c, 1.5));
    let joint = |name: &str, kind: &str, b1: &str, b2: &str, p: [f64; 2]| {
        format!("[[joint]]\nname = \"{name}\"\nkind = \"{kind}\"\nbody1 = \"{b1}\"\nbody2 = \"{b2}\"\npoint = [{}, 0.0, {}]\naxis = [0.0, 1.0, 0.0]\n", p[0], p[1])
    };
    s.push_str(&joint("A", kinds[0], "ground", "crank", a));
    s.push_str(&joint("B", kinds[1], "crank", "coupler", b));
    s.push_str(&joint("C", kinds[2], "coupler", "rocker", c));
    s.push_str(&joint("D", kinds[3], "ground", "rocker", d));
    s
}

#[test]
fn spatial_four_bar_with_all_revolutes_is_redundant_and_moves_like_rssr() {
    // Four parallel revolutes close a loop that only needs 17 of its 20 equations: three
    // are redundant. The R-S-S-R linkage (two spherical joints) has none and the same
    // motion (1e-8), so the redundant model's motion is correct.
    let rrrr = simulate(&four_bar(["revolute", "revolute", "revolute", "revolute"]));
    let rssr = simulate(&four_bar([
        "revolute",
        "spherical",
        "spherical",
        "revolute",
    ]));
    assert_eq!(
        rrrr.summary.redundant_constraints.len(),
        3,
        "{:?}",
        rrrr.summary.redundant_constraints
    );
    assert!(
        rssr.summary.redundant_constraints.is_empty(),
        "{:?}",
        rssr.summary.redundant_constraints
    );
    for name in [
        "crank.x",
        "crank.z",
        "rocker.x",
        "rocker.z",
        "coupler.x",
        "coupler.z",
    ] {
        let (p, q) = (rrrr.col(name), rssr.col(name));
        for (a, b) in p.iter().zip(&q) {
            assert!((a - b).abs() < 1e-8, "{name}: {a} vs {b}");
        }
    }
    let moved = rrrr.col("crank.x");
    assert!(
        (moved[moved.len() - 1] - moved[0]).abs() > 0.05,
        "the linkage must move"
    );
    assert!(rrrr.summary.max_constraint_violation < 1e-8);
}

#[test]
fn projection_removes_the_drift_of_an_unstabilised_run() {
    // Without Baumgarte (alpha = beta = 0) at a loose tolerance the constraint drifts;
    // projecting positions and velocities after every step removes the accumulation. The
    // output rows interpolate within a step (dense output), so what remains is one step's
    // drift: measured 1.3e-4 without, 8e-7 with projection.
    let free = simulate(&chain(3, 5.0, 1e-5, Some(0.0)));
    let projected = simulate(
        &chain(3, 5.0, 1e-5, Some(0.0)).replace("[effects]", "projection = true\n[effects]"),
    );
    let (a, b) = (
        free.summary.max_constraint_violation,
        projected.summary.max_constraint_violation,
    );
    assert!(b < a / 100.0, "projected {b:e} vs free {a:e}");
}

#[test]
fn mirror_image_latches_lock_together() {
    // Two mirror-image rods driven by the same constant torque reach their latch angles
    // at the same instant (the analytic time of the single-rod test): both must fire.
    // One event restarting the integration exactly at the other's crossing once hid it.
    let rod = |name: &str, y: f64, axis: f64| {
        format!(
            "[[body]]\nname = \"{name}\"\nmass = 2.0\ninertia = [1e-3, 0.24, 0.24]\nposition = [0.6, {y}, 0.0]\n[[joint]]\nname = \"{name}_pivot\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"{name}\"\npoint = [0.0, {y}, 0.0]\naxis = [0.0, 0.0, {axis}]\n[[force]]\nkind = \"rsda\"\njoint = \"{name}_pivot\"\ntorque_table = [[-360.0, 0.5], [360.0, 0.5]]\n[[latch]]\njoint = \"{name}_pivot\"\nangle_deg = 60.0\nkind = \"spring\"\nstiffness = 1e4\ndamping = 5.0\n"
        )
    };
    let scene = format!(
        "[simulation]\nend_time = 3.0\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n{}{}",
        rod("left", 1.0, 1.0),
        rod("right", -1.0, -1.0)
    );
    let run = simulate(&scene);
    let ev = &run.summary.events;
    assert_eq!(ev.len(), 2, "{ev:?}");
    let i = 2.0 * 1.2f64 * 1.2 / 3.0;
    let exact = (2.0 * 60f64.to_radians() * i / 0.5).sqrt();
    for e in ev {
        assert!((e.time - exact).abs() < 1e-8, "event {e:?} vs {exact}");
    }
}

#[test]
fn the_constraint_violation_covers_the_equations_left_out_of_the_solve() {
    // A door on two revolutes whose axes differ by 2e-7 rad: hinge hb's orientation rows
    // are dependent to within the rank tolerance and left out of the solve, so nothing
    // holds them, and as the door turns by 90 deg they are violated by about 2e-7 (the
    // angle between the axes times sin of the turn). The reported violation must show
    // it (before, it covered only the equations in the solve: 1e-12).
    let scene = "[simulation]\nend_time = 1.0\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[[body]]\nname = \"door\"\nmass = 3.0\ninertia = [0.3, 0.2, 0.25]\nposition = [0.5, 0.0, 0.0]\nvelocity = [0.0, 1.0, 0.0]\nangular_velocity = [0.0, 0.0, 2.0]\n[[joint]]\nname = \"ha\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"door\"\npoint = [0.0, 0.0, -0.5]\naxis = [0.0, 0.0, 1.0]\n[[joint]]\nname = \"hb\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"door\"\npoint = [0.0, 0.0, 0.5]\naxis = [2e-7, 0.0, 1.0]\n";
    let run = simulate(scene);
    assert!(!run.summary.redundant_constraints.is_empty());
    let v = run.summary.max_constraint_violation;
    assert!(v > 5e-8 && v < 1e-6, "max violation {v:e}");
}
