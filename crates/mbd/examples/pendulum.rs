//! A pendulum scene: a 1 kg bob on a massless 1 m arm (a revolute at the origin),
//! released from rest at several amplitudes. The measured period is compared with the
//! exact period of the simple pendulum, `T = 2 pi sqrt(L/g) / AGM(1, cos(theta0/2))`
//! (the complete elliptic integral by the arithmetic-geometric mean; `2 pi sqrt(L/g)` at
//! small amplitude), and the total energy with its initial value.
//!
//! `cargo run -p flexmb-mbd --example pendulum`

use mbd::scene::Scene;
use mbd::simulate::{columns, run, Settings};
use std::f64::consts::PI;
use std::path::Path;

const L: f64 = 1.0;
const G: f64 = 9.81;

/// The scene (docs/scene-file.md) with the bob released from `theta0` (rad). The bob's
/// own inertia, 1e-6 kg m^2, is 1e-6 of its inertia about the pivot.
fn scene(theta0: f64, end_time: f64) -> String {
    let (x, z) = (L * theta0.sin(), -L * theta0.cos());
    format!(
        r#"[simulation]
end_time = {end_time}
output_step = 0.005
rtol = 1e-10
atol = 1e-12
[effects]
gravity = [0.0, 0.0, -{G}]
[[body]]
name = "bob"
mass = 1.0
inertia = [1e-6, 1e-6, 1e-6]
position = [{x}, 0.0, {z}]
[[joint]]
name = "pivot"
kind = "revolute"
body1 = "ground"
body2 = "bob"
point = [0.0, 0.0, 0.0]
axis = [0.0, 1.0, 0.0]
"#
    )
}

/// Arithmetic-geometric mean.
fn agm(mut a: f64, mut b: f64) -> f64 {
    while (a - b).abs() > 1e-15 * a {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    a
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let t0 = 2.0 * PI * (L / G).sqrt();
    println!("small-amplitude period 2 pi sqrt(L/g) = {t0:.6} s");
    println!("amplitude   period (s)   exact (s)   rel. error   energy drift / (m g L)   steps");
    for deg in [2.0f64, 30.0, 90.0, 150.0] {
        let theta0 = deg.to_radians();
        let exact = t0 / agm(1.0, (theta0 / 2.0).cos());
        let scene = Scene::from_toml(&scene(theta0, 2.2 * exact), Path::new("pendulum.toml"))?;
        let (model, init) = scene.build("pendulum.toml")?;
        let names = columns(&model);
        let col = |name: &str| names.iter().position(|c| c == name).unwrap();
        let (time, x, ke, pe) = (
            col("time"),
            col("bob.x"),
            col("energy.kinetic"),
            col("energy.potential"),
        );
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let summary = run(
            &model,
            &init,
            &Settings::from_spec(&scene.simulation),
            &mut |r| {
                rows.push(r.to_vec());
                Ok(())
            },
        )?;
        // Downward crossings of x = 0 (linear interpolation between rows) are one period
        // apart.
        let crossings: Vec<f64> = rows
            .windows(2)
            .filter(|w| w[0][x] > 0.0 && w[1][x] <= 0.0)
            .map(|w| w[0][time] + (w[1][time] - w[0][time]) * w[0][x] / (w[0][x] - w[1][x]))
            .collect();
        let period = crossings[1] - crossings[0];
        let e0 = rows[0][ke] + rows[0][pe];
        let drift = rows
            .iter()
            .map(|r| (r[ke] + r[pe] - e0).abs())
            .fold(0.0, f64::max)
            / (G * L);
        println!(
            "{deg:>7.0} deg  {period:>10.6}  {exact:>10.6}   {:>9.1e}   {drift:>22.1e}   {:>5}",
            (period - exact).abs() / exact,
            summary.steps
        );
    }
    Ok(())
}
