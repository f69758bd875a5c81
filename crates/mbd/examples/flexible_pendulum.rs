//! A flexible body from a mesh, end to end: an aluminium panel (1 m x 0.6 m x 5 mm)
//! reduced by `modes` to a `.modal` file, then hung on a revolute at its root edge and
//! released 20 degrees from the vertical, once flexible and once rigid
//! (`effects.flexibility = false`). The rigid run's period is compared with the compound
//! pendulum's exact period, `T = 2 pi sqrt(I_O / (m g d)) / AGM(1, cos(theta0/2))` with
//! `I_O = m a^2 / 3 + m t^2 / 12` and `d = a / 2`; the flexible one with the rigid one (its
//! lowest mode, some 27 Hz, is far above the swing's 0.7 Hz).
//!
//! `cargo run -p flexmb-mbd --example flexible_pendulum [OUT_DIR]`

use mbd::scene::Scene;
use mbd::simulate::{columns, run, Settings};
use modes::modal_file::codec;
use modes::{reduce, BodySpec};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const A: f64 = 1.0;
const B: f64 = 0.6;
const T: f64 = 0.005;
const G: f64 = 9.81;

/// The FE model and the body file, reduced and written to `dir/panel.modal`.
fn reduce_panel(dir: &Path) -> Result<modes::ModalBody, Box<dyn std::error::Error>> {
    let model = format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = {A}, ly = {B}, nx = 20, ny = 12 }}
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = {T}
"#
    );
    // The root edge is one interface (a rigid spider to its midpoint); its six
    // constraint modes are the rigid-body modes and are removed, leaving the four
    // clamped-root normal modes.
    let body = r#"model = "panel.toml"
craig_bampton = true
[[interface]]
name = "root"
nodes = "x0"
spider = "rigid"
[normal_modes]
count = 4
[damping]
ratio = 0.01
"#;
    std::fs::write(dir.join("panel.toml"), model)?;
    std::fs::write(dir.join("body.toml"), body)?;
    let r = reduce(&BodySpec::from_file(dir.join("body.toml"))?)?;
    codec::write(&dir.join("panel.modal"), &r.body)?;
    Ok(r.body)
}

/// The scene: the panel's FE x axis turned from straight down by `theta0` about the
/// hinge axis y, released from rest.
fn scene(theta0: f64, end_time: f64, flexible: bool) -> String {
    let phi = PI / 2.0 - theta0; // rotation about y taking the FE x axis to the panel's
    let (e0, e2) = ((phi / 2.0).cos(), (phi / 2.0).sin());
    format!(
        r#"units = "SI"
[simulation]
end_time = {end_time}
output_step = 0.005
rtol = 1e-9
atol = 1e-11
[effects]
gravity = [0.0, 0.0, -{G}]
flexibility = {flexible}
[[body]]
name = "panel"
kind = "flexible"
modal = "panel.modal"
position = [0.0, 0.0, 0.0]
orientation = [{e0}, 0.0, {e2}, 0.0]
[[joint]]
name = "hinge"
kind = "revolute"
body1 = "ground"
body2 = "panel"
interface2 = "root"
axis = [0.0, 1.0, 0.0]
"#
    )
}

struct Swing {
    period: f64,
    energy_drift: f64,
    max_modal: f64,
    steps: usize,
}

fn swing(dir: &Path, theta0: f64, end_time: f64, flexible: bool) -> mbd::Result<Swing> {
    let path = dir.join("scene.toml");
    let scene = Scene::from_toml(&scene(theta0, end_time, flexible), &path)?;
    let (model, init) = scene.build(&path.display().to_string())?;
    let names = columns(&model);
    let col = |name: &str| names.iter().position(|c| c == name);
    let angle = col("hinge.angle").expect("a revolute has an angle column");
    let (ke, pe, de) = (
        col("energy.kinetic").unwrap(),
        col("energy.potential").unwrap(),
        col("energy.dissipated").unwrap(),
    );
    let modal: Vec<usize> = (1..=4)
        .filter_map(|k| col(&format!("panel.q{k}")))
        .collect();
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
    // The joint angle is measured from the release pose: it swings between 0 and about
    // 2 theta0, and its downward crossings of the mid-value are one period apart.
    let (lo, hi) = rows.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| {
        (lo.min(r[angle]), hi.max(r[angle]))
    });
    let mid = 0.5 * (lo + hi);
    let crossings: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[0][angle] > mid && w[1][angle] <= mid)
        .map(|w| {
            let (a0, a1) = (w[0][angle] - mid, w[1][angle] - mid);
            w[0][0] + (w[1][0] - w[0][0]) * a0 / (a0 - a1)
        })
        .collect();
    let energy = |r: &Vec<f64>| r[ke] + r[pe] + r[de];
    let e0 = energy(&rows[0]);
    Ok(Swing {
        period: crossings[1] - crossings[0],
        energy_drift: rows
            .iter()
            .map(|r| (energy(r) - e0).abs())
            .fold(0.0, f64::max),
        max_modal: rows
            .iter()
            .flat_map(|r| modal.iter().map(|&k| r[k].abs()))
            .fold(0.0, f64::max),
        steps: summary.steps,
    })
}

fn agm(mut a: f64, mut b: f64) -> f64 {
    while (a - b).abs() > 1e-15 * a {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    a
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("flexmb-flexible-pendulum"));
    std::fs::create_dir_all(&dir)?;
    let body = reduce_panel(&dir)?;
    let m = body.invariants.mass;
    let freqs: Vec<String> = body
        .modes
        .iter()
        .map(|x| format!("{:.2}", x.frequency_hz))
        .collect();
    println!(
        "panel.modal: {m:.3} kg, {} modes at {} Hz",
        body.modes.len(),
        freqs.join(", ")
    );

    let theta0 = 20f64.to_radians();
    let i_o = m * A * A / 3.0 + m * T * T / 12.0;
    let exact = 2.0 * PI * (i_o / (m * G * A / 2.0)).sqrt() / agm(1.0, (theta0 / 2.0).cos());
    let end = 2.3 * exact;
    let rigid = swing(&dir, theta0, end, false)?;
    let flexible = swing(&dir, theta0, end, true)?;
    println!("compound pendulum, exact period {exact:.6} s");
    for (name, s) in [("rigid", &rigid), ("flexible", &flexible)] {
        println!(
            "{name:>9}: period {:.6} s ({:+.1e} relative), energy drift {:.1e} J, max |q| {:.2e}, {} steps",
            s.period,
            s.period / exact - 1.0,
            s.energy_drift,
            s.max_modal,
            s.steps
        );
    }
    println!("files in {}", dir.display());
    Ok(())
}
