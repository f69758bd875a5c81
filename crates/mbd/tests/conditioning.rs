//! Ill-conditioned bodies against closed forms: a point-mass pendulum (rotational inertia
//! 1e-9 and 1e-12 of m L^2) and a welded two-body pendulum whose masses differ by 1e8,
//! each way round, at rtol 1e-10 with every integrator.
//!
//! Both are pendulums released at rest from the horizontal, so with the composite's mass
//! M, the pivot-to-centre-of-mass distance d and the inertia J about the pivot:
//! - a quarter period is `sqrt(J / (M g d)) K(1/sqrt 2)`, K the complete elliptic
//!   integral of the first kind (K(1/sqrt 2) = 1.854074677301372);
//! - at angle alpha below the horizontal, energy gives `theta_dot^2 = 2 M g d sin(alpha) / J`
//!   and the equation of motion `theta_ddot = M g d cos(alpha) / J`, so the pivot force is
//!   `M (a_cm - g)` and the force on any part of mass m at distance r is `m (a_r - g)`.

mod common;

use common::{simulate, Run};

const G: f64 = 9.81;
const K_HALF: f64 = 1.854_074_677_301_372;

/// A rigid body given by mass and principal inertia at (x, 0, 0).
fn body(name: &str, mass: f64, inertia: [f64; 3], x: f64) -> String {
    format!(
        "[[body]]\nname = \"{name}\"\nkind = \"rigid\"\nmass = {mass:e}\ninertia = [{:e}, {:e}, {:e}]\nposition = [{x}, 0.0, 0.0]\n",
        inertia[0], inertia[1], inertia[2]
    )
}

fn simulation(integrator: &str, end: f64, step: f64) -> String {
    let adaptive = if integrator == "dopri5" {
        ""
    } else {
        "adaptive = true\n"
    };
    format!("[simulation]\nend_time = {end}\noutput_step = {step}\nrtol = 1e-10\natol = 1e-12\nintegrator = \"{integrator}\"\n{adaptive}[effects]\ngravity = [0.0, 0.0, -{G}]\n")
}

const PIVOT: &str = "[[joint]]\nname = \"pivot\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"a\"\npoint = [0.0, 0.0, 0.0]\naxis = [0.0, 1.0, 0.0]\n";

/// The first time x(t) of `body` falls through 0 (a quarter period), by bisection on the
/// cubic through the four output rows around the crossing (interpolation error ~h^4).
fn quarter_period(run: &Run, body: &str) -> f64 {
    let (t, x) = (run.col("time"), run.col(&format!("{body}.x")));
    let i = (1..x.len())
        .find(|&i| x[i - 1] > 0.0 && x[i] <= 0.0)
        .expect("the pendulum passes the bottom");
    let idx = [i - 2, i - 1, i, i + 1];
    let p = |s: f64| -> f64 {
        idx.iter()
            .map(|&a| {
                let l: f64 = idx
                    .iter()
                    .filter(|&&b| b != a)
                    .map(|&b| (s - t[b]) / (t[a] - t[b]))
                    .product();
                l * x[a]
            })
            .sum()
    };
    let (mut lo, mut hi) = (t[i - 1], t[i]);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if p(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Largest relative error of the force on `body` from joint `joint` against
/// `m (a_r - g)`, over the rows where it exceeds a tenth of m g (the start, where it
/// vanishes with alpha, is left out); `r` is the body's distance from the pivot.
fn force_error(run: &Run, joint: &str, body: &str, m: f64, r: f64, mgd_over_j: f64) -> f64 {
    let (x, z) = (run.col(&format!("{body}.x")), run.col(&format!("{body}.z")));
    let f: Vec<[f64; 3]> = {
        let c = ["fx", "fy", "fz"].map(|k| run.col(&format!("{joint}.{k}")));
        (0..x.len()).map(|i| [c[0][i], c[1][i], c[2][i]]).collect()
    };
    let mut worst = 0.0f64;
    for i in 1..x.len() {
        let rr = x[i].hypot(z[i]);
        let (sa, ca) = (-z[i] / rr, x[i] / rr);
        // Unit vectors: radial e_r (pivot to body), tangential e_t (direction of motion).
        let (er, et) = ([ca, -sa], [-sa, -ca]);
        let thd2 = 2.0 * mgd_over_j * sa;
        let thdd = mgd_over_j * ca;
        // a = r theta_ddot e_t - r theta_dot^2 e_r; F = m (a - g), g = (0, -G) in (x, z).
        let a = [
            r * thdd * et[0] - r * thd2 * er[0],
            r * thdd * et[1] - r * thd2 * er[1],
        ];
        let want = [m * a[0], m * (a[1] + G)];
        let norm = want[0].hypot(want[1]);
        if norm < 0.1 * m * G {
            continue;
        }
        let err = (f[i][0] - want[0]).hypot(f[i][2] - want[1]).hypot(f[i][1]) / norm;
        worst = worst.max(err);
    }
    worst
}

#[test]
fn a_point_mass_pendulum_keeps_its_period_and_tension() {
    // m = 1 kg at L = 1 m on a revolute, rotational inertia 1e-9 and 1e-12 of m L^2 (the
    // first failed with "step size underflow" near t = 1 s; the rank test also took a
    // position row for dependent). Reference: the closed forms above with
    // J = m L^2 + I; period to 1e-7 (the request), force to 1e-6 (the multipliers carry
    // the Baumgarte terms of the dense-output state, ~1e-9 of g here).
    for ratio in [1e-9, 1e-12] {
        for integrator in ["dopri5", "sdirk2", "esdirk4"] {
            let scene = format!(
                "{}{}{PIVOT}",
                simulation(integrator, 0.7, 2e-3),
                body("a", 1.0, [ratio, ratio, ratio], 1.0)
            );
            let run = simulate(&scene);
            let j = 1.0 + ratio;
            let want = (j / G).sqrt() * K_HALF;
            let got = quarter_period(&run, "a");
            let err = (got - want).abs() / want;
            assert!(
                err < 1e-7,
                "{integrator}, I = {ratio:e} m L^2: T/4 {got} vs {want} ({err:.1e})"
            );
            let ferr = force_error(&run, "pivot", "a", 1.0, 1.0, G / j);
            assert!(
                ferr < 1e-6,
                "{integrator}, I = {ratio:e}: tension error {ferr:.1e}"
            );
            assert!(run.summary.redundant_constraints.is_empty());
            assert!(run.summary.max_constraint_violation < 1e-9);
        }
    }
}

#[test]
fn welded_bodies_with_masses_1e8_apart_swing_as_one_rigid_pendulum() {
    // Body a at 1 m on the pivot, body b welded to it (fixed joint) at 2 m; masses 1e8
    // and 1 each way round. The rank test must not call the weld redundant (it did when b
    // was the heavy one: b's columns entered the weld rows at 1e-4), and the composite is
    // one physical pendulum. Period to 1e-7; the weld's force on b against
    // m_b (a_b - g) to 1e-6 of its size.
    for (ma, mb) in [(1e8, 1.0), (1.0, 1e8)] {
        let ia = [1e-3 * ma, 2e-3 * ma, 1.5e-3 * ma];
        let ib = [1e-3 * mb, 2e-3 * mb, 1.5e-3 * mb];
        let weld = "[[joint]]\nname = \"weld\"\nkind = \"fixed\"\nbody1 = \"a\"\nbody2 = \"b\"\npoint = [1.5, 0.0, 0.0]\n";
        let total = ma + mb;
        let d = (ma + 2.0 * mb) / total;
        let j = ma + ia[1] + 4.0 * mb + ib[1];
        let mgd_over_j = total * G * d / j;
        for integrator in ["dopri5", "sdirk2", "esdirk4"] {
            let scene = format!(
                "{}{}{}{PIVOT}{weld}",
                simulation(integrator, 0.95, 2e-3),
                body("a", ma, ia, 1.0),
                body("b", mb, ib, 2.0)
            );
            let run = simulate(&scene);
            assert!(
                run.summary.redundant_constraints.is_empty(),
                "{:?}",
                run.summary.redundant_constraints
            );
            let want = (1.0 / mgd_over_j).sqrt() * K_HALF;
            let got = quarter_period(&run, "a");
            let err = (got - want).abs() / want;
            assert!(
                err < 1e-7,
                "{integrator}, masses {ma:e}/{mb:e}: T/4 {got} vs {want} ({err:.1e})"
            );
            let weld_err = force_error(&run, "weld", "b", mb, 2.0, mgd_over_j);
            assert!(
                weld_err < 1e-6,
                "{integrator}, {ma:e}/{mb:e}: weld force error {weld_err:.1e}"
            );
        }
    }
}
