//! The installed tool: the `flexmb` binary runs the user commands, checked against facts
//! from outside the code (the rotor's reference frequencies, a pendulum's equations).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn flexmb() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flexmb"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-bin-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json_of(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is exactly one JSON object")
}

#[test]
fn help_lists_the_user_commands_only() {
    let out = flexmb().arg("--help").output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for c in [
        "eigen",
        "modes",
        "inspect",
        "simulate",
        "static",
        "procedure",
        "sweep",
        "linearize",
    ] {
        assert!(
            help.lines().any(|l| l.trim_start().starts_with(c)),
            "{c}: {help}"
        );
    }
    // The satellite preset and the developer tasks are `cargo xtask`'s.
    for c in ["pipeline", "study", "bench", "fuzz-scenes"] {
        assert!(
            !help.lines().any(|l| l.trim_start().starts_with(c)),
            "{c}: {help}"
        );
    }
}

/// The rotor of fixtures/rotor (Abaqus K and M): six rigid-body modes, then the ten
/// frequencies of its README (dense LAPACK on the same files), to 1e-8.
#[test]
fn eigen_json_of_the_rotor_matrices_matches_the_reference_frequencies() {
    let k = root().join("fixtures/rotor/K.mtx");
    let m = root().join("fixtures/rotor/M.mtx");
    let out = flexmb()
        .args([
            "eigen",
            "--matrices",
            k.to_str().unwrap(),
            m.to_str().unwrap(),
            "--modes",
            "16",
            "--shift",
            "-1e6",
            "--json",
        ])
        .output()
        .unwrap();
    let v = json_of(&out);
    let f: Vec<f64> = v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 16);
    assert_eq!(v["dofs"].as_u64(), Some(345));
    for (i, &fi) in f[..6].iter().enumerate() {
        assert!(fi.abs() < 1.0, "rigid-body mode {}: {fi} Hz", i + 1);
    }
    let reference = [
        1046.370133,
        1046.370133,
        1878.240902,
        2123.297030,
        2245.521147,
        2386.879290,
        2842.047262,
        2842.047262,
        3945.717064,
        3945.717064,
    ];
    for (i, (&fi, &r)) in f[6..].iter().zip(&reference).enumerate() {
        assert!((fi - r).abs() / r < 1e-8, "mode {}: {fi} vs {r}", i + 7);
    }
}

/// results.csv: the header and the rows, read by column name.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        Csv { header, rows }
    }
    fn at(&self, name: &str, i: usize) -> f64 {
        let c = self.header.iter().position(|h| h == name).expect(name);
        self.rows[i][c]
    }
}

/// fixtures/scenes/pendulum.toml: a uniform rod (m = 2 kg, L = 1.2 m) on a revolute at
/// its top end, released from rest 30 degrees from the vertical, driven by the RSDA's
/// torque table (1 N m at 0 degrees, falling linearly to 0.2 N m at 180) and damped by
/// 0.05 N m s, latched at 20 degrees of swing.
const M: f64 = 2.0;
const G: f64 = 9.81;
const L: f64 = 1.2;
/// About the pivot: m L^2 / 3 (the scene's 0.24 about the centre plus m (L/2)^2).
const I_PIVOT: f64 = M * L * L / 3.0;

/// Angular acceleration of the rod at swing angle `th` (rad) and rate `w`: gravity's
/// moment about the pivot plus the RSDA's table torque and damping, over I_PIVOT.
fn swing_acceleration(th: f64, w: f64) -> f64 {
    let deg = th.to_degrees();
    let table = 1.0 - 0.8 * deg.abs() / 180.0;
    (M * G * L / 2.0 * (30f64.to_radians() - th).sin() + table - 0.05 * w) / I_PIVOT
}

/// Time at which the swing reaches 20 degrees, by RK4 on the one-coordinate equation.
fn latch_time() -> f64 {
    let (mut th, mut w, mut t, h) = (0.0f64, 0.0f64, 0.0f64, 1e-5);
    let target = 20f64.to_radians();
    loop {
        let f = |th: f64, w: f64| (w, swing_acceleration(th, w));
        let k1 = f(th, w);
        let k2 = f(th + h / 2.0 * k1.0, w + h / 2.0 * k1.1);
        let k3 = f(th + h / 2.0 * k2.0, w + h / 2.0 * k2.1);
        let k4 = f(th + h * k3.0, w + h * k3.1);
        let th1 = th + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        let w1 = w + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        if th1 >= target {
            return t + h * (target - th) / (th1 - th);
        }
        (th, w, t) = (th1, w1, t + h);
    }
}

#[test]
fn simulate_the_pendulum_against_its_equations() {
    let dir = temp_dir("pendulum");
    let scene = root().join("fixtures/scenes/pendulum.toml");
    let out = flexmb()
        .args([
            "simulate",
            scene.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    let v = json_of(&out);
    assert_eq!(v["completed"].as_bool(), Some(true));
    let csv = Csv::read(&dir.join("results.csv"));
    assert_eq!(csv.rows.len(), 201, "2 s at 0.01 s and the initial row");
    // The revolute: the rod's centre stays L/2 from the pivot, in the x-z plane, and
    // turns about y only.
    for i in 0..csv.rows.len() {
        let r = [csv.at("rod.x", i), csv.at("rod.y", i), csv.at("rod.z", i)];
        let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        assert!((d - L / 2.0).abs() < 1e-9, "row {i}: {d}");
        assert!(r[1].abs() < 1e-12 && csv.at("rod.e1", i).abs() < 1e-12);
        assert!(csv.at("rod.e3", i).abs() < 1e-12);
    }
    // Released from rest: the centre's acceleration is alpha x r, so the pivot's force on
    // the rod is m (alpha x r) - m g (Newton-Euler about the fixed pivot).
    let alpha = swing_acceleration(0.0, 0.0);
    let (x0, z0) = (csv.at("rod.x", 0), csv.at("rod.z", 0));
    let fx = M * alpha * z0;
    let fz = -M * alpha * x0 + M * G;
    assert!((csv.at("pivot.fx", 0) - fx).abs() < 1e-8 * fx.abs(), "{fx}");
    assert!((csv.at("pivot.fz", 0) - fz).abs() < 1e-8 * fz.abs(), "{fz}");
    // The latch closes when the one-coordinate equation reaches 20 degrees.
    assert_eq!(v["events"][0]["joint"].as_str(), Some("pivot"));
    let t_event = v["events"][0]["time"].as_f64().unwrap();
    let t_ref = latch_time();
    assert!(
        (t_event - t_ref).abs() < 1e-7 * t_ref,
        "{t_event} vs {t_ref}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn errors_name_the_problem_and_exit_with_status_1() {
    let out = flexmb()
        .args(["inspect", "/nonexistent/flexmb-none.modal"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: ") && err.contains("flexmb-none.modal"),
        "{err}"
    );
}
