//! Joint friction (`[[force]] kind = "friction"`, `mbd::force::friction`) against closed
//! forms: a block on an incline (stick with the creep speed the regularisation implies,
//! slide with `a = g (sin theta - mu cos theta)`, viscous slide), a pendulum with Coulomb
//! pin friction (amplitude decrement per swing and where it stops), the energy balance,
//! the evaluation allocating nothing, and the errors of bad specs.

mod common;
use common::*;
use std::cell::Cell;

// A per-thread allocation counter (the tests run in parallel threads; each counts its own).
struct Counting;
thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

const G: f64 = 9.81;

/// A block (mass 2) on a translational joint to ground along a slope of `theta_deg`
/// (downhill direction `(cos theta, 0, -sin theta)`), released with `v0` downhill, the
/// joint at its centre of mass; `friction` the extra keys of the friction element.
fn incline(theta_deg: f64, v0: f64, end: f64, friction: &str) -> String {
    let th = theta_deg.to_radians();
    let (dx, dz) = (th.cos(), -th.sin());
    format!(
        r#"[simulation]
end_time = {end}
output_step = 0.01
rtol = 1e-10
atol = 1e-12
[effects]
gravity = [0.0, 0.0, -{G}]
[[body]]
name = "block"
mass = 2.0
inertia = [0.1, 0.1, 0.1]
position = [0.0, 0.0, 0.0]
velocity = [{vx}, 0.0, {vz}]
[[joint]]
name = "slide"
kind = "translational"
body1 = "ground"
body2 = "block"
point = [0.0, 0.0, 0.0]
axis = [{dx}, 0.0, {dz}]
[[force]]
kind = "friction"
joint = "slide"
{friction}
"#,
        vx = v0 * dx,
        vz = v0 * dz,
    )
}

/// Downhill displacement and velocity of the block per row.
fn downhill(run: &Run, theta_deg: f64) -> (Vec<f64>, Vec<f64>) {
    let th = theta_deg.to_radians();
    let (dx, dz) = (th.cos(), -th.sin());
    let (x, z, vx, vz) = (
        run.col("block.x"),
        run.col("block.z"),
        run.col("block.vx"),
        run.col("block.vz"),
    );
    (
        (0..x.len()).map(|i| x[i] * dx + z[i] * dz).collect(),
        (0..x.len()).map(|i| vx[i] * dx + vz[i] * dz).collect(),
    )
}

#[test]
fn block_on_incline_sticks_with_the_creep_speed_the_regularisation_implies() {
    // tan 20 deg = 0.364 < mu_s = 0.5: it sticks. With tanh(u / v_eps) the stick is a
    // creep at the speed where friction balances the downhill pull,
    // mu(u) N tanh(u / v_eps) = m g sin theta, N = m g cos theta (closed form root of one
    // scalar equation, bisection): v_eps atanh(tan theta / mu_s) = 0.92 v_eps to a relative
    // (u / v_s)^2 = 1e-4, and below v_eps atanh(tan theta / mu_c) = 1.5 v_eps whatever v_s.
    let (theta, mu, mu_s, v_s, eps) = (20.0f64, 0.4, 0.5, 1e-2, 1e-4);
    let keys = format!(
        "mu = {mu}\nmu_static = {mu_s}\nstribeck_velocity = {v_s}\nstiction_velocity = {eps}"
    );
    let run = simulate(&incline(theta, 0.0, 0.5, &keys));
    let (_, v) = downhill(&run, theta);
    let tan = theta.to_radians().tan();
    let mu_of = |u: f64| mu + (mu_s - mu) * (-(u / v_s).powi(2)).exp();
    let (mut lo, mut hi) = (0.0, 10.0 * eps);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mu_of(mid) * (mid / eps).tanh() < tan {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let creep = 0.5 * (lo + hi);
    let estimate = eps * (tan / mu_s).atanh();
    let bound = eps * (tan / mu).atanh();
    let v_end = *v.last().unwrap();
    let v_max = v.iter().cloned().fold(0.0f64, f64::max);
    eprintln!(
        "stick: creep {creep:.6e} (estimate {estimate:.6e}, bound {bound:.6e}), simulated end \
         {v_end:.6e}, max {v_max:.6e}"
    );
    assert!((creep - estimate).abs() < 1e-4 * estimate);
    // The creep settles with the time constant m v_eps / (mu_s N) ~ 2e-5 s: at 0.5 s the
    // velocity is the root to the integration tolerance (rtol 1e-10; 1e-6 relative kept).
    assert!(
        (v_end - creep).abs() < 1e-6 * creep,
        "end velocity {v_end} vs creep {creep}"
    );
    assert!(
        v_max <= bound * (1.0 + 1e-6),
        "max {v_max} above the bound {bound}"
    );
    // The implicit integrator (esdirk4, error-controlled) does not need the stick's
    // time constant as its step: the same creep, in far fewer steps than dopri5.
    let implicit = incline(theta, 0.0, 0.5, &keys).replace(
        "atol = 1e-12",
        "atol = 1e-12\nintegrator = \"esdirk4\"\nadaptive = true",
    );
    let run_i = simulate(&implicit);
    let (_, vi) = downhill(&run_i, theta);
    let vi_end = *vi.last().unwrap();
    eprintln!(
        "stick, esdirk4: end {vi_end:.6e} in {} steps (dopri5: {})",
        run_i.summary.steps, run.summary.steps
    );
    assert!(
        (vi_end - creep).abs() < 1e-6 * creep,
        "esdirk4 end velocity {vi_end}"
    );
    assert!(run_i.summary.steps * 5 < run.summary.steps);
}

#[test]
fn block_on_incline_slides_with_the_coulomb_acceleration() {
    // tan 30 deg = 0.577 > mu_s = 0.4 > mu = 0.3: it slides, a = g (sin - mu cos) once
    // the surface speed is far beyond v_s (the Stribeck excess exp(-(u/v_s)^2) and
    // 1 - tanh(u/v_eps) vanish below 1e-300 at u = 0.5 m/s).
    let (theta, mu, mu_s, v_s, eps) = (30.0f64, 0.3, 0.4, 1e-3, 1e-5);
    let th = theta.to_radians();
    let a = G * (th.sin() - mu * th.cos());
    let keys = format!(
        "mu = {mu}\nmu_static = {mu_s}\nstribeck_velocity = {v_s}\nstiction_velocity = {eps}"
    );
    // Released at v0 = 0.5 m/s: x(t) = v0 t + a t^2 / 2 (closed form), to the
    // integration tolerance (rtol 1e-10, 1e-8 relative checked).
    let v0 = 0.5;
    let run = simulate(&incline(theta, v0, 1.0, &keys));
    let (x, v) = downhill(&run, theta);
    let t = run.time();
    let mut worst = 0.0f64;
    for i in 0..t.len() {
        let xe = v0 * t[i] + 0.5 * a * t[i] * t[i];
        worst = worst.max((x[i] - xe).abs() / xe.max(1e-3));
        assert!(
            (v[i] - v0 - a * t[i]).abs() < 1e-8 * (v0 + a),
            "v at {}",
            t[i]
        );
    }
    eprintln!("slide from 0.5 m/s: a = {a:.6}, worst relative position error {worst:.3e}");
    assert!(worst < 1e-8, "position error {worst}");
    // The element's output columns: the Coulomb force -mu N along the slide (N = m g
    // cos theta, the joint's own reaction), no torque (closed form, 1e-9).
    let col = |suffix: &str| {
        let name = run
            .columns
            .iter()
            .find(|c| c.starts_with("friction") && c.ends_with(suffix))
            .unwrap_or_else(|| panic!("a friction {suffix} column in {:?}", run.columns));
        run.col(name)
    };
    let n = 2.0 * G * th.cos();
    for (f, tq) in col(".force").iter().zip(col(".torque")) {
        assert!(
            (f + mu * n).abs() < 1e-9 * mu * n,
            "friction force {f} vs {}",
            -mu * n
        );
        assert_eq!(tq, 0.0);
    }
    // From rest: the Stribeck peak (mu_s) holds it back only while u ~ v_s (a few ms);
    // after that the acceleration is a exactly (checked on [0.2, 1] s to 1e-7), and the
    // position lags the closed form by at most (mu_s - mu) g cos theta times the
    // transient (u < 5 v_s, at most 5 v_s / (g (sin - mu_s cos)) = 3.3 ms) times t.
    let run = simulate(&incline(theta, 0.0, 1.0, &keys));
    let (x, v) = downhill(&run, theta);
    let t = run.time();
    let (i1, i2) = (20, t.len() - 1);
    let a_sim = (v[i2] - v[i1]) / (t[i2] - t[i1]);
    let t_tr = 5.0 * v_s / (G * (th.sin() - mu_s * th.cos()));
    let lag_bound = (mu_s - mu) * G * th.cos() * t_tr * t[i2];
    let lag = 0.5 * a * t[i2] * t[i2] - x[i2];
    eprintln!("slide from rest: a {a_sim:.9} vs {a:.9}, lag {lag:.3e} m (bound {lag_bound:.3e})");
    assert!((a_sim - a).abs() < 1e-7 * a, "acceleration {a_sim} vs {a}");
    assert!(
        lag > 0.0 && lag < lag_bound,
        "lag {lag} vs bound {lag_bound}"
    );
}

#[test]
fn viscous_slide_approaches_its_terminal_speed() {
    // With viscous c: m v' = m a - c v (u >> v_s throughout), v(t) = v_inf + (v0 - v_inf)
    // exp(-c t / m), v_inf = m a / c (closed form; 1e-8 relative).
    let (theta, mu, c, m) = (30.0f64, 0.3, 4.0, 2.0);
    let th = theta.to_radians();
    let a = G * (th.sin() - mu * th.cos());
    let keys =
        format!("mu = {mu}\nstribeck_velocity = 1e-3\nstiction_velocity = 1e-5\ndamping = {c}");
    let v0 = 0.2;
    let run = simulate(&incline(theta, v0, 2.0, &keys));
    let (_, v) = downhill(&run, theta);
    let t = run.time();
    let v_inf = m * a / c;
    for i in 0..t.len() {
        let ve = v_inf + (v0 - v_inf) * (-c * t[i] / m).exp();
        assert!(
            (v[i] - ve).abs() < 1e-8 * v_inf,
            "t {}: {} vs {ve}",
            t[i],
            v[i]
        );
    }
}

/// A bob (mass 1, centre of mass 1 m below the pin, inertia 1e-4 about its centre) on a
/// revolute about y, released at rest at `a0` rad; pin friction `mu`, radius 0.01,
/// `v_eps` given.
fn pendulum(a0: f64, mu: f64, eps: f64, end: f64) -> String {
    format!(
        r#"[simulation]
end_time = {end}
output_step = 0.01
rtol = 1e-10
atol = 1e-12
[effects]
gravity = [0.0, 0.0, -{G}]
[[body]]
name = "bob"
mass = 1.0
inertia = [1e-4, 1e-4, 1e-4]
position = [{x}, 0.0, {z}]
[[joint]]
name = "pin"
kind = "revolute"
body1 = "ground"
body2 = "bob"
point = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]
[[force]]
kind = "friction"
joint = "pin"
mu = {mu}
radius = 0.01
stiction_velocity = {eps}
"#,
        x = a0.sin(),
        z = -a0.cos(),
    )
}

#[test]
fn pendulum_with_pin_friction_decays_and_stops_where_theory_says() {
    // Reference: a constant friction torque T = mu r m g on a pendulum (m, L, I_p = m L^2
    // + I_c) takes 2 theta_f per half swing, theta_f = T / (m g L) = mu r / L, and it stops
    // at the first turning point with |theta| <= theta_f (mu_s = mu). The pin load is not
    // constant: |F_radial| = m g cos theta + m L omega^2 to first order, on average
    // m g (1 + A^2 / 2) over a swing of amplitude A, and the exact energy balance
    // m g L (cos A2 - cos A1) = mu r m g (1 + (A1^2 + A2^2) / 4) (A1 + A2) gives each
    // turning point from the one before (solved by bisection): the closed form for this
    // load model, its neglected terms O(A^4) and O(theta_f^2) relative.
    let (a0, mu, r, l, eps) = (0.1f64, 0.23, 0.01, 1.0, 1e-7);
    let end = 26.0;
    let run = simulate(&pendulum(a0, mu, eps, end));
    let (x, z) = (run.col("bob.x"), run.col("bob.z"));
    let th: Vec<f64> = (0..x.len()).map(|i| x[i].atan2(-z[i])).collect();
    // Turning points: extrema of theta, parabola through the three samples.
    let mut turns = vec![a0];
    for i in 1..th.len() - 1 {
        let (p, c, n) = (th[i - 1], th[i], th[i + 1]);
        let is_max = c > p && c >= n && c > 0.0;
        let is_min = c < p && c <= n && c < 0.0;
        if (is_max || is_min) && (c.abs() > 1e-3) {
            let den = p - 2.0 * c + n;
            let s = 0.5 * (p - n) / den;
            turns.push(c - 0.25 * (p - n) * s);
        }
    }
    let theta_f = mu * r / l;
    let next = |a1: f64| -> f64 {
        // Magnitude of the next turning point (0 < A2 < A1).
        let f = |a2: f64| {
            l * (a2.cos() - a1.cos()) - mu * r * (1.0 + (a1 * a1 + a2 * a2) / 4.0) * (a1 + a2)
        };
        let (mut lo, mut hi) = (0.0, a1);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // Turning points in the reference: a full swing to the far side while |p| > 2 theta_f,
    // else it stops on the same side at 2 theta_f - |p| (linear balance); it stays at the
    // first one with |p| <= theta_f.
    let mut predicted = vec![a0];
    // Turning points reached by a swing (the last stop on the same side is none).
    let mut full = 1;
    while predicted.last().unwrap().abs() > theta_f {
        let p: f64 = *predicted.last().unwrap();
        let q = if p.abs() > 2.0 * theta_f {
            full += 1;
            -p.signum() * next(p.abs())
        } else {
            p.signum() * (2.0 * theta_f - p.abs())
        };
        predicted.push(q);
    }
    let rest = *predicted.last().unwrap();
    // (The simulated ones are taken beyond 1e-3 rad.)
    let full = predicted[..full]
        .iter()
        .take_while(|p| p.abs() > 1e-3)
        .count();
    assert!(
        turns.len() >= full && turns.len() <= full + 1,
        "{} turning points simulated, {full} predicted: {turns:?} vs {predicted:?}",
        turns.len()
    );
    let mut worst = 0.0f64;
    for k in 1..full {
        assert!(
            turns[k].signum() == predicted[k].signum(),
            "side of turn {k}"
        );
        let d_sim = turns[k - 1].abs() - turns[k].abs();
        let d_ref = predicted[k - 1].abs() - predicted[k].abs();
        worst = worst.max((d_sim - d_ref).abs() / d_ref);
    }
    let th_end = *th.last().unwrap();
    // Creep after it stops: at most (v_eps / r) atanh(|rest| / theta_f) rad/s.
    let creep = eps / r * (rest.abs() / theta_f).min(0.999).atanh();
    eprintln!(
        "pendulum: {} turning points simulated, {} predicted ({full} full); worst decrement \
         error {worst:.3e} (of 2 theta_f = {:.4e}); rest {rest:.6e} predicted, {th_end:.6e} at \
         {end} s; creep bound {creep:.2e} rad/s",
        turns.len(),
        predicted.len(),
        2.0 * theta_f
    );
    // Decrements to 0.1 % (the neglected terms of the load model, O(A^4) and
    // O(theta_f A), are about 1e-4 here; without the load correction the first ones
    // would be off by (2/3) A^2 = 0.7 %).
    assert!(worst < 1e-3, "decrement error {worst}");
    // Where it stops: the accumulated decrement error (1e-3 of the 0.1 rad it lost) plus
    // the creep over the time since it stopped (< 26 s).
    let tol = 1e-3 * a0 + creep * end;
    assert!(
        (th_end - rest).abs() < tol,
        "stopped at {th_end}, theory {rest} (tolerance {tol})"
    );
}

#[test]
fn energy_balance_holds_with_friction() {
    // kinetic + potential + dissipated is constant to the integration tolerance (rtol
    // 1e-10): checked to 1e-7 of the energy the friction takes. Pendulum with pin friction,
    // and a cylindrical joint on a tilted axis, spinning and sliding at once (the
    // friction circle), with Stribeck and viscous parts. Dissipation never decreases.
    let run = simulate(&pendulum(0.3, 0.2, 1e-6, 6.0));
    let e = run.total_energy();
    let d = run.col("energy.dissipated");
    let span = *d.last().unwrap();
    let drift = e.iter().map(|v| (v - e[0]).abs()).fold(0.0, f64::max);
    eprintln!("pendulum: dissipated {span:.6e} J, energy drift {drift:.3e} J");
    assert!(span > 1e-3, "dissipated {span}");
    assert!(
        drift < 1e-7 * span,
        "energy drift {drift} vs dissipated {span}"
    );
    assert!(d.windows(2).all(|w| w[1] >= w[0] - 1e-15));

    let cyl = format!(
        r#"[simulation]
end_time = 2.0
output_step = 0.01
rtol = 1e-10
atol = 1e-12
[effects]
gravity = [0.0, 0.0, -{G}]
[[body]]
name = "sleeve"
mass = 1.5
inertia = [0.02, 0.02, 0.01]
position = [0.0, 0.0, 0.0]
velocity = [0.2, 0.0, 0.2]
angular_velocity = [3.0, 0.0, 3.0]
[[joint]]
name = "shaft"
kind = "cylindrical"
body1 = "ground"
body2 = "sleeve"
point = [0.0, 0.0, 0.0]
axis = [0.7071067811865476, 0.0, 0.7071067811865476]
[[force]]
kind = "friction"
joint = "shaft"
mu = 0.15
mu_static = 0.25
stribeck_velocity = 0.01
stiction_velocity = 1e-4
radius = 0.02
damping = 0.05
"#
    );
    let run = simulate(&cyl);
    let e = run.total_energy();
    let d = run.col("energy.dissipated");
    let span = *d.last().unwrap();
    let drift = e.iter().map(|v| (v - e[0]).abs()).fold(0.0, f64::max);
    eprintln!("cylindrical: dissipated {span:.6e} J, energy drift {drift:.3e} J");
    assert!(span > 1e-2, "dissipated {span}");
    assert!(
        drift < 1e-7 * span,
        "energy drift {drift} vs dissipated {span}"
    );
    assert!(d.windows(2).all(|w| w[1] >= w[0] - 1e-15));
}

#[test]
fn evaluation_with_friction_allocates_nothing() {
    use mbd::dae::{self, Workspace};
    let scene =
        mbd::scene::Scene::from_toml(&pendulum(0.3, 0.2, 1e-6, 1.0), "t.toml".as_ref()).unwrap();
    let (model, init) = scene.build("t.toml").unwrap();
    let mut ws = Workspace::new(&model);
    let state = mbd::state::State::new(&model);
    let mut y = mbd::simulate::initial_vector(&model, &init, &ws);
    let mut dy = vec![0.0; y.len()];
    let w = ws.layout.w(0);
    assert!(dae::derivative(&model, &state, 0.0, &y, &mut dy, &mut ws));
    let before = ALLOCATIONS.with(|c| c.get());
    for k in 0..200 {
        y[w + 1] = 0.01 * (k as f64 - 100.0); // turning both ways through rest
        assert!(dae::derivative(&model, &state, 0.0, &y, &mut dy, &mut ws));
    }
    let after = ALLOCATIONS.with(|c| c.get());
    assert_eq!(after - before, 0, "allocations in 200 evaluations");
}

fn build_error(force: &str, joint_kind: &str) -> String {
    let toml = format!(
        r#"[simulation]
end_time = 1.0
output_step = 0.1
[[body]]
name = "b"
mass = 1.0
inertia = [1.0, 1.0, 1.0]
position = [0.0, 0.0, 0.0]
[[joint]]
name = "j"
kind = "{joint_kind}"
body1 = "ground"
body2 = "b"
point = [0.0, 0.0, 0.0]
[[force]]
kind = "friction"
{force}
"#
    );
    let scene = mbd::scene::Scene::from_toml(&toml, "s.toml".as_ref()).unwrap();
    match scene.build("s.toml") {
        Ok(_) => panic!("accepted: {force}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_friction_specs_name_the_key() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "joint = \"j\"\nmu = -0.1\nradius = 0.01",
            "revolute",
            &["force[0].mu", "zero or positive", "-0.1"],
        ),
        (
            "joint = \"nope\"\nmu = 0.1",
            "revolute",
            &["force[0].joint", "unknown joint \"nope\""],
        ),
        (
            "joint = \"j\"\nmu = 0.1",
            "spherical",
            &[
                "force[0].joint",
                "spherical",
                "revolute, cylindrical and translational",
            ],
        ),
        ("mu = 0.1", "revolute", &["force[0]", "needs joint"]),
        (
            "joint = \"j\"\nradius = 0.01",
            "revolute",
            &["force[0]", "needs mu"],
        ),
        (
            "joint = \"j\"\nmu = 0.1",
            "revolute",
            &["force[0]", "needs radius"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nmu_static = 0.2\nradius = 0.01",
            "revolute",
            &["force[0].mu_static", "at least mu"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nstiction_velocity = 0.0",
            "translational",
            &["force[0].stiction_velocity", "positive"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nstribeck_velocity = -1.0",
            "translational",
            &["force[0].stribeck_velocity", "positive"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nradius = 0.01",
            "translational",
            &["force[0].radius", "translational"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nradius = 0.01\nbearing_radius = 0.02",
            "cylindrical",
            &["force[0].bearing_radius", "revolute joints only"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\ndamping = -1.0",
            "translational",
            &["force[0]", "damping"],
        ),
        (
            "joint = \"j\"\nmu = 0.3\nstiffness = 5.0",
            "translational",
            &["force[0]", "no stiffness"],
        ),
    ];
    for (keys, kind, want) in cases {
        let msg = build_error(keys, kind);
        for w in *want {
            assert!(msg.contains(w), "{keys:?} on {kind}: {msg:?} lacks {w:?}");
        }
    }
}
