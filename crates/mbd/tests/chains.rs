//! Long chains, where the constraint solve takes the sparse Schur complement
//! (`mbd/src/sparse_schur.rs`, beyond 48 rows) and the rank test factors the rows' Gram
//! matrix on its envelope (`redundancy::independent_rows`): against closed forms (the
//! weight each joint of a hanging chain carries, Grübler's count of a closed loop's
//! redundant equations) and the conservation of energy.

mod common;

use common::{simulate, RunExt};

const L: f64 = 0.5;
const G: f64 = 9.81;

/// Link k: mass `1 + 0.1 k`, a slender bar's inertia about its centre.
fn link(k: usize, centre: [f64; 3]) -> String {
    let m = 1.0 + 0.1 * k as f64;
    let i = m * L * L / 12.0;
    format!(
        "[[body]]\nname = \"link{k}\"\nmass = {m}\ninertia = [{i}, {i}, 1e-3]\nposition = [{}, {}, {}]\n",
        centre[0], centre[1], centre[2]
    )
}

fn hinge(name: &str, body1: &str, body2: &str, point: [f64; 3]) -> String {
    format!(
        "[[joint]]\nname = \"{name}\"\nkind = \"revolute\"\nbody1 = \"{body1}\"\nbody2 = \"{body2}\"\npoint = [{}, {}, {}]\naxis = [0.0, 1.0, 0.0]\n",
        point[0], point[1], point[2]
    )
}

fn simulation(end_time: f64, rtol: f64) -> String {
    format!(
        "[simulation]\nend_time = {end_time}\noutput_step = {}\nrtol = {rtol:e}\natol = {:e}\n[effects]\ngravity = [0.0, 0.0, -{G}]\n",
        end_time / 4.0,
        rtol * 1e-2
    )
}

#[test]
fn a_hanging_chain_holds_at_each_joint_the_weight_below_it() {
    // 24 links hanging straight down at rest stay at rest; joint k carries
    // g sum_{j >= k} m_j (statics), through the multipliers of a 120-row sparse Schur
    // solve. Tolerance 1e-9 of the top joint's load (roundoff of the refined multipliers).
    let n = 24;
    let mut scene = simulation(0.5, 1e-8);
    for k in 0..n {
        let prev = if k == 0 {
            "ground".to_string()
        } else {
            format!("link{}", k - 1)
        };
        scene += &link(k, [0.0, 0.0, -(k as f64 + 0.5) * L]);
        scene += &hinge(
            &format!("j{k}"),
            &prev,
            &format!("link{k}"),
            [0.0, 0.0, -(k as f64) * L],
        );
    }
    let run = simulate(&scene);
    assert!(run.summary.redundant_constraints.is_empty());
    let top = G * (0..n).map(|j| 1.0 + 0.1 * j as f64).sum::<f64>();
    for i in 0..run.rows.len() {
        for k in 0..n {
            let weight = G * (k..n).map(|j| 1.0 + 0.1 * j as f64).sum::<f64>();
            let f = ["fx", "fy", "fz"].map(|c| run.at(i, &format!("j{k}.{c}")));
            let load = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            assert!(
                (load - weight).abs() < 1e-9 * top,
                "row {i}, joint {k}: {load} vs {weight}"
            );
        }
        let tip = run.at(i, &format!("link{}.z", n - 1));
        assert!(
            (tip + (n as f64 - 0.5) * L).abs() < 1e-9,
            "the chain moved: {tip}"
        );
    }
}

/// A closed loop in the x-z plane: `down` links hanging from the origin, `across` links
/// along x, `down` links back up to a second ground hinge, every hinge about y; each link
/// turned 0.2 rad off its leg's direction, alternately, so no two are collinear (a
/// stretched segment would be a singular configuration).
fn u_loop(down: usize, across: usize) -> (String, usize) {
    let mut scene = simulation(1.0, 1e-10);
    let mut k = 0;
    let mut point = [0.0, 0.0, 0.0];
    let mut prev = "ground".to_string();
    let half_pi = std::f64::consts::FRAC_PI_2;
    for (count, heading) in [(down, -half_pi), (across, 0.0), (down, half_pi)] {
        for i in 0..count {
            let angle: f64 = heading + if i % 2 == 0 { 0.2 } else { -0.2 };
            let dir = [angle.cos(), angle.sin()];
            let centre = [
                point[0] + 0.5 * L * dir[0],
                0.0,
                point[2] + 0.5 * L * dir[1],
            ];
            scene += &link(k, centre);
            scene += &hinge(&format!("j{k}"), &prev, &format!("link{k}"), point);
            point = [point[0] + L * dir[0], 0.0, point[2] + L * dir[1]];
            prev = format!("link{k}");
            k += 1;
        }
    }
    scene += &hinge("closing", &prev, "ground", point);
    (scene, k)
}

#[test]
fn a_closed_loop_of_revolutes_has_three_redundant_equations_and_keeps_its_energy() {
    // Grübler: n links and n + 1 parallel revolutes (5 equations each) leave n - 2
    // planar DOFs, so 6n - (n - 2) = 5n + 2 equations are independent and 3 of the
    // 5(n + 1) redundant (the out-of-plane ones a planar loop repeats). 28 links: 145
    // rows, the sparse Schur solve on the 142 independent ones. Released from its U
    // shape under gravity it swings; kinetic + potential energy is conserved (reference:
    // the conservation law, 1e-7 of the potential energy the swing exchanges at
    // rtol 1e-10).
    let (scene, n) = u_loop(8, 12);
    let run = simulate(&scene);
    assert_eq!(
        run.summary.redundant_constraints.len(),
        3,
        "{:?}",
        run.summary.redundant_constraints
    );
    assert_eq!(5 * (n + 1), 145);
    let energy = run.total_energy();
    let exchanged = run
        .col("energy.potential")
        .iter()
        .map(|p| (p - run.col("energy.potential")[0]).abs())
        .fold(0.0, f64::max);
    assert!(exchanged > 1.0, "the loop swings ({exchanged} J)");
    for e in &energy {
        assert!(
            (e - energy[0]).abs() < 1e-7 * exchanged,
            "energy {e} vs {}",
            energy[0]
        );
    }
    assert!(run.summary.max_constraint_violation < 1e-8);
}
