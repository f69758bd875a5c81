//! The command-line contract of `cargo xtask eigen | static | pipeline`, as other tools
//! and users' scripts rely on it (issue 2).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const PLATE: &str = r#"units = "SI"
[mesh]
rect = { lx = 1.0, ly = 0.8, nx = 12, ny = 10 }
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = 0.005
[[fix]]
nodes = "x0"
dofs = [1, 2, 3, 4, 5, 6]
[[load]]
nodes = "x1y1"
force = [0.0, 0.0, -10.0, 0.0, 0.0, 0.0]
"#;

/// A cantilever strip for the closed form of `static`: the PLATE with nu = 0, clamped at
/// x = 0, with a uniform line load of 10 N along the tip edge as consistent nodal forces
/// (1 N at each of the 11 tip nodes, halved at the two corners).
const STRIP: &str = r#"units = "SI"
[mesh]
rect = { lx = 1.0, ly = 0.8, nx = 12, ny = 10 }
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.0
density = 2700.0
thickness = 0.005
[[fix]]
nodes = "x0"
dofs = [1, 2, 3, 4, 5, 6]
[[load]]
nodes = "x1"
force = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
[[load]]
nodes = "x1y0"
force = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
[[load]]
nodes = "x1y1"
force = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
"#;

fn json_of(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is exactly one JSON object")
}

#[test]
fn eigen_json_contract_export_and_external_matrices_agree() {
    let dir = temp_dir("eigen");
    let model = dir.join("plate.toml");
    std::fs::write(&model, PLATE).unwrap();
    let mm = dir.join("mm");
    let vtk = dir.join("vtk");
    let started = std::time::Instant::now();
    let out = xtask()
        .args([
            "eigen",
            model.to_str().unwrap(),
            "--modes",
            "6",
            "--json",
            "--export-mm",
            mm.to_str().unwrap(),
            "--vtk",
            vtk.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let wall = started.elapsed().as_secs_f64();
    let v = json_of(&out);
    assert_eq!(v["dofs"].as_u64().unwrap(), 6 * 12 * 11);
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 6);
    let f: Vec<f64> = modes
        .iter()
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]), "ascending: {f:?}");
    assert!(modes.iter().all(|m| m["residual"].as_f64().unwrap() < 1e-6));
    // The stage times are disjoint parts of the run: each was measured (a real stage
    // of a 792-DOF solve takes microseconds, far above the clock's nanoseconds), they add
    // up to no more than the total, and the total is no more than the process's wall
    // time as this test measures it from outside.
    let t = &v["timing_s"];
    let stage = |k: &str| t[k].as_f64().unwrap_or(0.0);
    for key in ["assembly", "factorization", "eigensolve"] {
        assert!(stage(key) > 0.0, "timing_s.{key} = {}", t[key]);
    }
    let parts: f64 = [
        "assembly",
        "symbolic",
        "factorization",
        "eigensolve",
        "sturm",
    ]
    .iter()
    .map(|k| stage(k))
    .sum();
    let total = t["total"].as_f64().unwrap();
    assert!(
        parts <= total && total <= wall,
        "stages {parts} s, total {total} s, wall time {wall} s: {t}"
    );
    assert_eq!(v["sturm"]["below"].as_u64(), Some(6));
    assert_eq!(v["sturm"]["returned"].as_u64(), Some(6));
    assert_eq!(v["sturm"]["ok"].as_bool(), Some(true));
    assert!(vtk.join("modes.pvd").exists() && vtk.join("mode_006.vtu").exists());

    // The exported matrices, solved as external matrices, give the same frequencies.
    let out = xtask()
        .args([
            "eigen",
            "--matrices",
            mm.join("K.mtx").to_str().unwrap(),
            mm.join("M.mtx").to_str().unwrap(),
            "--modes",
            "6",
            "--json",
        ])
        .output()
        .unwrap();
    let w = json_of(&out);
    for (a, b) in w["modes"].as_array().unwrap().iter().zip(&f) {
        let a = a["frequency_hz"].as_f64().unwrap();
        assert!((a - b).abs() / b < 1e-12, "{a} vs {b}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn eigen_of_the_rotor_matrices_from_another_code() {
    let k = root().join("fixtures/rotor/K.mtx");
    let m = root().join("fixtures/rotor/M.mtx");
    let out = xtask()
        .args([
            "eigen",
            "--matrices",
            k.to_str().unwrap(),
            m.to_str().unwrap(),
            "--modes",
            "7",
            "--shift",
            "-1e6",
            "--json",
        ])
        .output()
        .unwrap();
    let v = json_of(&out);
    let f7 = v["modes"][6]["frequency_hz"].as_f64().unwrap();
    assert!((f7 - 1046.370133).abs() / 1046.370133 < 1e-8, "{f7}");
}

#[test]
fn static_json_and_errors() {
    let dir = temp_dir("static");
    let model = dir.join("strip.toml");
    std::fs::write(&model, STRIP).unwrap();
    let v = json_of(
        &xtask()
            .args(["static", model.to_str().unwrap(), "--json"])
            .output()
            .unwrap(),
    );
    // Reference: the closed form of this cantilever (STRIP: nu = 0, so its bending is
    // cylindrical and the plate is a Timoshenko beam) under the tip line load P = 10 N,
    // with the MITC4 discretisation error written out. Along the span MITC4 is the linear
    // Timoshenko element with constant assumed shear: its nodal rotations are exact (the
    // curvature is M/EI at each element's midpoint, and the midpoint rule integrates the
    // linear M exactly) and w integrates them by the trapezoidal rule, which misses
    // P L h^2 / (12 EI) on n elements of length h = L/n. So
    //   w_tip = P L^3 / (3 E I) (1 - 1 / (4 n^2)) + P L / (5/6 G b t),
    // I = b t^3 / 12, G = E / 2 (nu = 0), n = 12: 5.7044508e-3 m (beam theory alone,
    // 5.7143e-3, is 0.17% off). Tolerance 1e-8 relative (the forward error of a thin
    // shell's solve; measured 2.5e-10). The largest displacement is on the tip edge.
    let (p, l, e, b, t, n) = (10.0, 1.0f64, 7.0e10, 0.8, 0.005, 12.0);
    let i = b * t * t * t / 12.0;
    let w_tip = p * l.powi(3) / (3.0 * e * i) * (1.0 - 1.0 / (4.0 * n * n))
        + p * l / (5.0 / 6.0 * e / 2.0 * b * t);
    let got = v["max_displacement"].as_f64().unwrap();
    assert!(
        (got - w_tip).abs() / w_tip < 1e-8,
        "tip deflection {got} vs closed form {w_tip}"
    );
    let node = v["max_displacement_node"].as_u64().unwrap();
    assert_eq!(
        node % 13,
        12,
        "the largest displacement is on the tip edge x = 1"
    );
    assert!(v["backward_error"].as_f64().unwrap() < 1e-14);
    // Stresses (fem::stress): by the same argument each element's curvature is M / EI at
    // its midpoint, constant over it, so the root element carries the peak surface
    // stress 6 P (L - h/2) / (b t^2) at its bottom and top (nu = 0: uniaxial, von Mises
    // = |sigma_11|), 1e-8.
    let h = l / n;
    let sigma = 6.0 * p * (l - h / 2.0) / (b * t * t);
    let vm = v["stress"]["von_mises"]["value"].as_f64().unwrap();
    assert!(
        (vm - sigma).abs() / sigma < 1e-8,
        "peak von Mises {vm} vs {sigma}"
    );
    let csv_path = dir.join("stress.csv");
    let vtk_dir = dir.join("vtk");
    let out = xtask()
        .args([
            "static",
            model.to_str().unwrap(),
            "--stress",
            csv_path.to_str().unwrap(),
            "--vtk",
            vtk_dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("element,point,layer,z,s11,s22,t12,von_mises,tau13,tau23,core")
    );
    // One homogeneous layer: bottom, middle and top at 4 Gauss points and the centroid.
    let elements = 12 * 10;
    assert_eq!(lines.count(), elements * 5 * 3);
    let vtu = std::fs::read_to_string(vtk_dir.join("static.vtu")).unwrap();
    assert!(vtu.contains("<CellData>") && vtu.contains("Name=\"von_mises_peak\""));

    // A missing file: non-zero exit, the path and the reason on stderr, nothing on stdout.
    let out = xtask()
        .args(["eigen", "/no/such/model.toml", "--modes", "3", "--json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/no/such/model.toml"), "{err}");

    // A free-free model (no [[fix]]): `eigen` needs no shift, it reports the automatic
    // one (negative) and the six rigid modes at about 0 Hz before the elastic ones, with
    // the Sturm check; `static` of the same mechanism stays an error.
    let free = dir.join("free.toml");
    std::fs::write(
        &free,
        PLATE.replace("[[fix]]\nnodes = \"x0\"\ndofs = [1, 2, 3, 4, 5, 6]\n", ""),
    )
    .unwrap();
    let v = json_of(
        &xtask()
            .args(["eigen", free.to_str().unwrap(), "--modes", "7", "--json"])
            .output()
            .unwrap(),
    );
    assert!(v["shift"].as_f64().unwrap() < 0.0 && v["shift_automatic"] == true);
    assert!(v["sturm"]["ok"] == true, "{v}");
    let f: Vec<f64> = v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect();
    assert!(f[..6].iter().all(|x| x.abs() < 1e-3 * f[6]), "{f:?}");
    let out = xtask()
        .args(["static", free.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mechanism"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A `results.csv`: column names and rows (`NaN` cells parse as NaN).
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
        Self { header, rows }
    }
    fn col(&self, name: &str) -> Vec<f64> {
        let k = self
            .header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[k]).collect()
    }
    fn vec3(&self, prefix: &str, i: usize) -> [f64; 3] {
        ["x", "y", "z"].map(|c| self.at(&format!("{prefix}{c}"), i))
    }
    fn at(&self, name: &str, i: usize) -> f64 {
        let k = self
            .header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows[i][k]
    }
    /// The rotation matrix A (body axes to world) from the body's Euler parameters.
    fn rotation(&self, body: &str, i: usize) -> [[f64; 3]; 3] {
        let [e0, e1, e2, e3] = [0, 1, 2, 3].map(|k| self.at(&format!("{body}.e{k}"), i));
        [
            [
                e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3,
                2.0 * (e1 * e2 - e0 * e3),
                2.0 * (e1 * e3 + e0 * e2),
            ],
            [
                2.0 * (e1 * e2 + e0 * e3),
                e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3,
                2.0 * (e2 * e3 - e0 * e1),
            ],
            [
                2.0 * (e1 * e3 - e0 * e2),
                2.0 * (e2 * e3 + e0 * e1),
                e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3,
            ],
        ]
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn summary_of(dir: &Path, run: &str) -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("runs/{run}/summary.json"))).unwrap(),
    )
    .unwrap()
}

/// The components the report says it chose, e.g. `["X", "Z", "RX", "RZ"]`.
fn chosen_components(report: &str) -> Vec<String> {
    let tail = report
        .split("Chosen components: ")
        .nth(1)
        .expect("the report names the chosen components");
    tail[..tail.find('.').unwrap()]
        .split(", ")
        .map(str::to_string)
        .collect()
}

/// The static-mode selection, recomputed from the normal-modes run's `results.csv` by the
/// rule of the satellite README (a pair component gets static modes when its peak over
/// the run is at least `[pipeline] static_threshold` of the largest force, or moment,
/// peak; RY is the hinge axis, carried by the spring): each pair's total reaction on its
/// panel (world axes in the file) turned into the panel's axes here with the panel's
/// Euler parameters. The report's list must be this one. And the physics behind it: the
/// satellite is mirror-symmetric about the plane z = 0 (main body, yokes, panels and
/// hinge pairs; both hinges of a pair carry the same spring) and every hinge axis is
/// vertical, so a pair's total force along its hinge line (panel Y) vanishes: its peak
/// must be roundoff (< 1e-9 of the X peak; measured 1e-12) and Y is never chosen.
fn check_static_mode_selection(dir: &Path, config: &toml::Value, chosen: &[String]) {
    let run = Csv::read(&dir.join("runs/orbit_normal/results.csv"));
    let names = ["X", "Y", "Z", "RX", "RY", "RZ"];
    let mut peaks = Vec::new();
    for wing in ["a", "b"] {
        for fold in [1, 2] {
            let g = format!("h{fold}0_{wing}+h{fold}1_{wing}");
            let panel = format!("panel{fold}_{wing}");
            let mut p = [0.0f64; 6];
            for i in 0..run.rows.len() {
                let a = run.rotation(&panel, i);
                let f = run.vec3(&format!("{g}.f"), i);
                let t = run.vec3(&format!("{g}.t"), i);
                for k in 0..3 {
                    // Body-axes components A^T x.
                    let fb: f64 = (0..3).map(|l| a[l][k] * f[l]).sum();
                    let tb: f64 = (0..3).map(|l| a[l][k] * t[l]).sum();
                    p[k] = p[k].max(fb.abs());
                    p[3 + k] = p[3 + k].max(tb.abs());
                }
            }
            assert!(
                p[1] < 1e-9 * p[0],
                "{g}: the pair's force along the hinge line is {:e} (X {:e}); mirror symmetry makes it zero",
                p[1],
                p[0]
            );
            peaks.push(p);
        }
    }
    let th = config["pipeline"]["static_threshold"].as_float().unwrap();
    let fmax = peaks
        .iter()
        .flat_map(|p| p[..3].to_vec())
        .fold(0.0, f64::max);
    let mmax = peaks.iter().flat_map(|p| [p[3], p[5]]).fold(0.0, f64::max);
    let expected: Vec<String> = [0usize, 1, 2, 3, 5]
        .iter()
        .filter(|&&c| {
            let scale = if c < 3 { fmax } else { mmax };
            peaks.iter().any(|p| p[c] >= th * scale)
        })
        .map(|&c| names[c].to_string())
        .collect();
    assert_eq!(chosen, expected, "pair peaks (panel axes) {peaks:?}");
}

/// Which reaction components the final (static-mode) run can determine, derived from the
/// modes: a coaxial pair's split in a direction is determinate when some mode moves one
/// fitting relative to the other in it. The fixed-interface normal modes do not move the
/// fittings; the Table-1 static modes move each fitting in the chosen components only
/// (panel axes: X span, Y hinge line = world z = the joint axis, Z normal; the deployment
/// turns every panel about world z, so X and Z mix in the horizontal world components).
/// So on the panels' hinges (folds 1 and 2) the axial force (fz, jfz) is determinate
/// only with Y chosen, the horizontal forces (fx, fy, jfx, jfy) only with X and Z, the
/// horizontal torques (tx, ty, jtx, jty) only with RX and RZ; the main body-yoke hinges
/// (fold 0, rigid bodies) are indeterminate in all but the torque about their axis (tz,
/// jtz, free and carried by the spring). `summary.json` must list exactly these, and
/// `results.csv` must hold NaN exactly in them, in every row.
fn check_determinate_components(dir: &Path, chosen: &[String]) {
    let has = |c: &str| chosen.iter().any(|x| x == c);
    let mut flex_nan = Vec::new();
    if !has("Y") {
        flex_nan.extend(["fz", "jfz"]);
    }
    if !(has("X") && has("Z")) {
        flex_nan.extend(["fx", "fy", "jfx", "jfy"]);
    }
    if !(has("RX") && has("RZ")) {
        flex_nan.extend(["tx", "ty", "jtx", "jty"]);
    }
    let rigid_nan = [
        "fx", "fy", "fz", "tx", "ty", "jfx", "jfy", "jfz", "jtx", "jty",
    ];
    let all = [
        "fx", "fy", "fz", "tx", "ty", "tz", "jfx", "jfy", "jfz", "jtx", "jty", "jtz",
    ];
    let summary = summary_of(dir, "orbit_final");
    let listed: Vec<&str> = summary["indeterminate_components"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let run = Csv::read(&dir.join("runs/orbit_final/results.csv"));
    for wing in ["a", "b"] {
        for fold in 0..3 {
            for h in 0..2 {
                let j = format!("h{fold}{h}_{wing}");
                let nan: &[&str] = if fold == 0 { &rigid_nan } else { &flex_nan };
                for c in all {
                    let name = format!("{j}.{c}");
                    let want = nan.contains(&c);
                    assert_eq!(
                        listed.contains(&name.as_str()),
                        want,
                        "summary.json: {name} indeterminate should be {want} (chosen {chosen:?})"
                    );
                    // Joint-frame components (j*) turn with body1, so their mask holds in
                    // every row. A world component is NaN from the row on which its axis
                    // takes a part of an indeterminate joint-frame axis (the main body
                    // yaws, so fold 0's world tz mixes in jtx, jty): at t = 0, where the
                    // frames are the world's, it is exactly the joint-frame mask.
                    let col = run.col(&name);
                    let rows = if c.starts_with('j') || want {
                        &col[..]
                    } else {
                        &col[..1]
                    };
                    assert!(
                        rows.iter().all(|v| v.is_nan() == want),
                        "results.csv: {name} should be {}",
                        if want { "NaN" } else { "a number" }
                    );
                }
            }
        }
    }
}

/// With the static modes each hinge's reaction is determinate, and while the satellite
/// and its loads are mirror-symmetric about the plane z = 0 (module doc of
/// `check_static_mode_selection`) the two hinges of a pair, at z = -h and +h, carry
/// mirror-image reactions: equal horizontal forces (fx, fy) and opposite horizontal
/// torques (tx, ty), i.e. each carries half the pair's horizontal force. That holds until
/// the first latch on a panel hinge fires: latches act on the lower hinge of a pair only.
/// Tolerance 1e-3 of the window's peak horizontal force (for torques times the hinge
/// separation): the symmetry is exact in the equations, and the implicit integrator's
/// finite-difference Jacobians break it at the level of its tolerance (rtol 1e-4;
/// measured <= 2e-4).
fn check_mirror_symmetric_split(dir: &Path, config: &toml::Value) {
    let y: Vec<f64> = config["panel"]["hinge_y"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    let separation = y[1] - y[0];
    let summary = summary_of(dir, "orbit_final");
    let t_sym = summary["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| !e["joint"].as_str().unwrap().starts_with("h0"))
        .map(|e| e["time"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    let run = Csv::read(&dir.join("runs/orbit_final/results.csv"));
    let time = run.col("time");
    let window: Vec<usize> = (0..time.len()).filter(|&i| time[i] < t_sym).collect();
    assert!(
        window.len() > 100,
        "symmetric window of {} rows",
        window.len()
    );
    for wing in ["a", "b"] {
        for fold in [1, 2] {
            let (lo, hi) = (format!("h{fold}0_{wing}"), format!("h{fold}1_{wing}"));
            let c = |j: &str, k: &str| run.col(&format!("{j}.{k}"));
            // In the joint frame of body1 (z along the hinge axis, normal to the mirror
            // plane, so the reflection acts on it as on world axes): the world components
            // take in the indeterminate axial split as soon as the frame turns (NaN).
            let (fx, fy) = (c(&lo, "jfx"), c(&lo, "jfy"));
            let fpk = window
                .iter()
                .map(|&i| fx[i].hypot(fy[i]))
                .fold(0.0, f64::max);
            assert!(fpk > 0.0);
            let mut worst = 0.0f64;
            for (k, sign, scale) in [
                ("jfx", 1.0, fpk),
                ("jfy", 1.0, fpk),
                ("jtx", -1.0, fpk * separation),
                ("jty", -1.0, fpk * separation),
            ] {
                let (a, b) = (c(&lo, k), c(&hi, k));
                for &i in &window {
                    let e = (a[i] - sign * b[i]).abs() / scale;
                    worst = worst.max(e);
                    assert!(
                        e < 1e-3,
                        "t = {}: {lo}.{k} = {} vs {hi}.{k} = {}: not mirror images",
                        time[i],
                        a[i],
                        b[i]
                    );
                }
            }
            eprintln!(
                "{lo}/{hi}: mirror symmetry to {worst:.1e} of the peak force {fpk:.3} before t = {t_sym:.3}"
            );
        }
    }
}

/// The pair reactions against Newton's second law. In orbit nothing but the fold-2 hinge
/// pair pushes on the outer panel (springs and latches act as torques), so that pair's
/// total force on it is m a_cm; the fold-1 pair carries both panels, m (a_cm1 + a_cm2).
/// The rigid run (`flexibility = false`: the same mass properties; `results.csv` reports
/// its FE origin) gives the centre of mass velocity v + w x (A c) with c the panel's
/// centre (44.4, 23.8, 0) in FE axes, and m = rho t a b from panel.toml (4.636e-6
/// lbf s^2/in^4 x 0.5978 in x 88.8 in x 47.6 in). Accelerations by central differences of
/// the output rows (10 ms apart) before the first latch (the 10 Hz latch ringing would
/// need a finer output). Tolerance 1e-3 of the window's peak force: the output
/// velocities carry the integration error (dopri5, rtol 1e-6), differentiated over 20 ms;
/// measured 1e-4.
fn check_newton_on_the_outer_panels(dir: &Path) {
    let m = 4.636e-6 * (0.59 + 2.0 * 0.0039) * 88.8 * 47.6;
    let c_fe = [44.4, 23.8, 0.0];
    let run = Csv::read(&dir.join("runs/orbit_rigid/results.csv"));
    let time = run.col("time");
    let t_latch = summary_of(dir, "orbit_rigid")["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["time"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    let v_cm = |body: &str, i: usize| -> [f64; 3] {
        let a = run.rotation(body, i);
        let ac = [0, 1, 2].map(|k| (0..3).map(|l| a[k][l] * c_fe[l]).sum::<f64>());
        let v = run.vec3(&format!("{body}.v"), i);
        let wc = cross(run.vec3(&format!("{body}.w"), i), ac);
        [v[0] + wc[0], v[1] + wc[1], v[2] + wc[2]]
    };
    for wing in ["a", "b"] {
        let (p1, p2) = (format!("panel1_{wing}"), format!("panel2_{wing}"));
        let (g1, g2) = (
            format!("h10_{wing}+h11_{wing}"),
            format!("h20_{wing}+h21_{wing}"),
        );
        let (mut e1, mut e2, mut pk1, mut pk2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for i in 1..time.len() - 1 {
            if time[i + 1] >= t_latch {
                break;
            }
            let dt = time[i + 1] - time[i - 1];
            let acc = |b: &str| {
                let (a, z) = (v_cm(b, i + 1), v_cm(b, i - 1));
                [0, 1, 2].map(|k| (a[k] - z[k]) / dt)
            };
            let (a1, a2) = (acc(&p1), acc(&p2));
            let (f1, f2) = (
                run.vec3(&format!("{g1}.f"), i),
                run.vec3(&format!("{g2}.f"), i),
            );
            for k in 0..3 {
                e1 = e1.max((f1[k] - m * (a1[k] + a2[k])).abs());
                e2 = e2.max((f2[k] - m * a2[k]).abs());
                pk1 = pk1.max(f1[k].abs());
                pk2 = pk2.max(f2[k].abs());
            }
        }
        eprintln!(
            "wing {wing}, t < {t_latch:.3}: fold-1 pair vs m (a1 + a2): {:.1e} of {pk1:.3} lbf; fold-2 pair vs m a2: {:.1e} of {pk2:.3} lbf",
            e1 / pk1,
            e2 / pk2
        );
        assert!(
            pk1 > 0.1 && pk2 > 0.1,
            "the hinges carry the deployment loads"
        );
        assert!(
            e1 < 1e-3 * pk1 && e2 < 1e-3 * pk2,
            "Newton's second law: {e1:e}, {e2:e}"
        );
    }
}

#[test]
fn pipeline_runs_the_papers_procedure_end_to_end_on_a_coarse_variant() {
    // The satellite with 6 normal modes per panel and 8 s of deployment: the redundancy is
    // reported, static modes are chosen on the expected hinge components, the convergence
    // test picks a set, the free-floating orbit keeps zero angular momentum, every latch
    // fires once.
    let dir = temp_dir("pipeline");
    let out = xtask()
        .args([
            "pipeline",
            "--out",
            dir.to_str().unwrap(),
            "--modes",
            "6",
            "--end-time",
            "8",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    // The report's sections. "30 redundant hinge equations" is the hand count: each of
    // the 6 coaxial hinge pairs (3 folds x 2 wings) imposes 2 x 5 equations of rank 5.
    for needle in [
        "53.0",
        "Sturm check",
        "30 redundant hinge equations",
        "Indeterminate reactions",
        "Picked:",
        "ground test 12m, flexible",
        "ground test 18m, rigid",
        "## 8. The paper, figure by figure",
        "paper's set: 2 + X, Z static",
        "### The paper's claims",
        "friction mu 0.1",
    ] {
        assert!(
            report.contains(needle),
            "report lacks \"{needle}\":\n{report}"
        );
    }
    let config: toml::Value = toml::from_str(
        &std::fs::read_to_string(root().join("fixtures/satellite/satellite.toml")).unwrap(),
    )
    .unwrap();
    let modes: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("panel_modes.json")).unwrap())
            .unwrap();
    assert_eq!(modes["modes"].as_array().unwrap().len(), 6);
    for png in [
        "reaction_x.png",
        "reaction_y.png",
        "reaction_torque.png",
        "yaw.png",
        "hinge_angles.png",
        "cables.png",
        "convergence.png",
        "paper/fig04_panel_modes.png",
        "paper/fig05_r3_x.png",
        "paper/fig06_r3_y.png",
        "paper/fig07_r3_torque.png",
        "paper/fig08_r1_x_modes.png",
        "paper/fig09_r1_x_rigid_flexible.png",
        "paper/fig10_yaw.png",
        "paper/fig12_yaw_cables.png",
        "paper/friction_angles.png",
        "paper/friction_study.png",
    ] {
        let b = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{png}");
    }
    assert!(dir.join("vtk/deployment/deployment.pvd").exists());
    let chosen = chosen_components(&report);
    check_static_mode_selection(&dir, &config, &chosen);
    // The Table-1 cases of the chosen components (satellite README): per component a
    // unit at each of the four hinge fittings, the other fitting of its edge held.
    let static_body = std::fs::read_to_string(dir.join("panel_static.body.toml")).unwrap();
    assert_eq!(
        static_body.matches("[[static_mode]]").count(),
        4 * chosen.len(),
        "{static_body}"
    );
    check_determinate_components(&dir, &chosen);
    check_mirror_symmetric_split(&dir, &config);
    check_newton_on_the_outer_panels(&dir);
    // Angular momentum stays zero to within the integration error. It is quadratic in
    // the state, so no Runge-Kutta method keeps it exactly: its drift is a local-error
    // effect bounded by the tolerance. The normal-modes run (dopri5, rtol 1e-6) must keep
    // it to 1e-6 of its scale (I_zz max |w_z|), the final run with static modes (sdirk2,
    // rtol 1e-4 from satellite.toml) to 10 x its rtol.
    for (run, bound) in [("orbit_normal", 1e-6), ("orbit_final", 10.0 * 1e-4)] {
        let csv = std::fs::read_to_string(dir.join(format!("runs/{run}/results.csv"))).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = |name: &str| -> Vec<f64> {
            let k = header.iter().position(|c| *c == name).unwrap();
            csv.lines()
                .skip(1)
                .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
                .collect()
        };
        let wz = col("main.wz");
        let scale = 1679.0 * wz.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0, "{run}: the main body turns");
        for c in ["momentum.hx", "momentum.hy", "momentum.hz"] {
            let h = col(c).iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                h < bound * scale,
                "{run}: {c} reaches {h:e} (scale {scale:e})"
            );
        }
    }
    // The ground test on the turntable (no friction) and with hinge and turntable friction:
    // kinetic + potential (gravity, cables, springs) + dissipated (dampers, latches,
    // friction) stays its initial value (conservation of energy) to 10 x the runs' rtol
    // (1e-4, sdirk2) of the peak kinetic energy; the main body turns on the turntable.
    for run in ["ground_12m", "friction_study_mu0.1"] {
        let csv = std::fs::read_to_string(dir.join(format!("runs/{run}/results.csv"))).unwrap();
        let (header, rows) = mbd::simulate::read_csv(&csv).unwrap();
        let k = |name: &str| header.iter().position(|c| c == name).unwrap();
        let (ke, pe, de, wz) = (
            k("energy.kinetic"),
            k("energy.potential"),
            k("energy.dissipated"),
            k("main.wz"),
        );
        let e0 = rows[0][ke] + rows[0][pe] + rows[0][de];
        let kmax = rows.iter().fold(0.0f64, |m, r| m.max(r[ke]));
        let drift = rows
            .iter()
            .fold(0.0f64, |m, r| m.max((r[ke] + r[pe] + r[de] - e0).abs()));
        assert!(
            drift < 1e-3 * kmax,
            "{run}: energy drifts {drift:e} of {kmax:e}"
        );
        let turns = rows.iter().fold(0.0f64, |m, r| m.max(r[wz].abs()));
        assert!(
            turns > 1e-3,
            "{run}: the main body turns on the turntable ({turns})"
        );
    }
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("runs/orbit_final/summary.json")).unwrap(),
    )
    .unwrap();
    let mut joints: Vec<&str> = summary["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["joint"].as_str().unwrap())
        .collect();
    joints.sort_unstable();
    assert_eq!(
        joints,
        vec!["h00_a", "h00_b", "h10_a", "h10_b", "h20_a", "h20_b"],
        "every latch once"
    );
    // A second run recomputes nothing; a truncated result and a corrupted modal file are
    // detected and recomputed, not used.
    let again = || {
        let out = xtask()
            .args([
                "pipeline",
                "--out",
                dir.to_str().unwrap(),
                "--modes",
                "6",
                "--end-time",
                "8",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = again();
    assert!(e.contains(" 0 recomputed"), "{e}");
    let results = dir.join("runs/orbit_final/results.csv");
    let full = std::fs::read(&results).unwrap();
    std::fs::write(&results, &full[..full.len() / 2]).unwrap();
    let modal = dir.join("panel_normal.modal");
    let mut bytes = std::fs::read(&modal).unwrap();
    bytes[200] ^= 0xff;
    std::fs::write(&modal, &bytes).unwrap();
    let e = again();
    assert!(e.contains(" 2 recomputed"), "{e}");
    assert_eq!(
        std::fs::read(&results).unwrap(),
        full,
        "the recomputed run is the same run"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn pipeline_bad_configurations_name_the_stage() {
    let dir = temp_dir("pipeline-bad");
    let fix = root().join("fixtures/satellite");
    std::fs::copy(fix.join("panel.toml"), dir.join("panel.toml")).unwrap();
    let good = std::fs::read_to_string(fix.join("satellite.toml")).unwrap();
    let run = |name: &str, text: &str| -> String {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let out = xtask()
            .args([
                "pipeline",
                "--out",
                dir.join("out").to_str().unwrap(),
                "--modes",
                "2",
                "--end-time",
                "8",
                "--config",
                path.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{name} was accepted");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    // A missing file.
    let out = xtask()
        .args([
            "pipeline",
            "--out",
            dir.join("out").to_str().unwrap(),
            "--config",
            dir.join("none.toml").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("none.toml"));
    // A hinge whose spring gives out before the lock angle.
    let e = run(
        "stall.toml",
        &good.replace(
            "torque_table = [[0.0, 12.0], [90.0, 8.0], [180.0, 4.0], [210.0, 4.0]]",
            "torque_table = [[0.0, 12.0], [60.0, 0.0], [210.0, 0.0]]\n",
        ),
    );
    assert!(
        e.contains("stage \"rigid run\"")
            && e.contains("latches fired")
            && e.contains("lock angle"),
        "{e}"
    );
    // Hinges that are not where the panel's fittings are: the joints cannot be assembled.
    let e = run(
        "misplaced.toml",
        &good.replace("hinge_y = [9.52, 38.08]", "hinge_y = [5.0, 38.08]"),
    );
    assert!(
        e.contains("stage \"rigid run\"") && e.contains("away from the joint point"),
        "{e}"
    );
    // An unknown key.
    let e = run(
        "typo.toml",
        &good.replace("half_width = 30.0", "half_width = 30.0\nhalfwidth = 3.0"),
    );
    assert!(e.contains("typo.toml") && e.contains("halfwidth"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn modes_and_inspect_contract_and_no_partial_output() {
    let dir = temp_dir("modes");
    std::fs::write(
        dir.join("plate.toml"),
        PLATE.replace(
            "[[load]]",
            "[[node_set]]\nname = \"hinge3\"\nnear = [1.0, 0.2, 0.0]\n[[load]]",
        ),
    )
    .unwrap();
    let body = "model = \"plate.toml\"\ncraig_bampton = true\n[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[normal_modes]\ncount = 4\n[[static_mode]]\nkind = \"attachment\"\nR3 = [\"unit\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"free\"]\n";
    std::fs::write(dir.join("body.toml"), body).unwrap();
    let out_file = dir.join("plate.modal");
    let v = json_of(
        &xtask()
            .args([
                "modes",
                dir.join("body.toml").to_str().unwrap(),
                "--out",
                out_file.to_str().unwrap(),
                "--json",
            ])
            .output()
            .unwrap(),
    );
    for key in [
        "modes",
        "dropped",
        "orthonormality_error",
        "mass",
        "center_of_mass",
        "inertia",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(
        v["dropped"].as_u64(),
        Some(1),
        "the attachment case duplicates a constraint mode's span: {v}"
    );
    assert!(v["orthonormality_error"].as_f64().unwrap() < 1e-12);
    let origin = v["modes"][0]["origin"].as_str().unwrap();
    assert!(["normal", "static", "mixed"].contains(&origin));
    let w = json_of(
        &xtask()
            .args(["inspect", out_file.to_str().unwrap(), "--json"])
            .output()
            .unwrap(),
    );
    assert_eq!(w["modes"], v["modes"]);
    assert_eq!(w["mass"], v["mass"]);
    // A failing reduction leaves no output file behind.
    let bad = dir.join("bad.modal");
    std::fs::write(dir.join("bad.toml"), body.replace("hinge3", "nowhere")).unwrap();
    let out = xtask()
        .args([
            "modes",
            dir.join("bad.toml").to_str().unwrap(),
            "--out",
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success() && !bad.exists());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown node set \"nowhere\""));
    // A damaged file is refused with its name.
    let mut bytes = std::fs::read(&out_file).unwrap();
    bytes.truncate(bytes.len() - 5);
    std::fs::write(&bad, &bytes).unwrap();
    let out = xtask()
        .args(["inspect", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.modal") && err.contains("truncated"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn simulate_contract_results_and_summary() {
    let dir = temp_dir("sim");
    let scene = root().join("fixtures/scenes/pendulum.toml");
    let out = xtask()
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
    for key in [
        "steps",
        "rejected_steps",
        "wall_s",
        "redundant_constraints",
        "max_constraint_violation",
        "events",
        "effects_wall_s",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(v["events"][0]["joint"].as_str(), Some("pivot"));
    let on_disk: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk["steps"], v["steps"]);
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for c in [
        "time",
        "rod.x",
        "rod.e0",
        "rod.wz",
        "pivot.fx",
        "pivot.tz",
        "pivot.angle",
        "energy.kinetic",
        "energy.potential",
        "energy.dissipated",
        "constraint.violation",
    ] {
        assert!(header.contains(&c), "results.csv lacks {c}");
    }
    assert_eq!(csv.lines().count(), 1 + 201);
    assert!(!dir.join(".results.csv.partial").exists());
    // A bad scene: clear error naming the key, no results left behind.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&scene)
            .unwrap()
            .replace("mass = 2.0", "mass = -2.0"),
    )
    .unwrap();
    let out2 = temp_dir("sim-bad");
    let r = xtask()
        .args([
            "simulate",
            bad.to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("mass must be positive"));
    assert!(!out2.join("results.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&out2).ok();
}

#[test]
fn ctrl_c_keeps_consistent_results_and_says_so() {
    // Kill a long run mid-way with SIGINT: results.csv holds complete rows up to the last
    // output step, summary.json says the run stopped early and where.
    let dir = temp_dir("sigint");
    let scene = std::fs::read_to_string(root().join("fixtures/scenes/pendulum.toml"))
        .unwrap()
        .replace("end_time = 2.0", "end_time = 100000.0");
    std::fs::write(dir.join("long.toml"), scene).unwrap();
    let out = dir.join("out");
    let mut child = xtask()
        .args([
            "simulate",
            dir.join("long.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    assert!(
        exit.success(),
        "a stopped run still exits cleanly: {exit:?}"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["completed"].as_bool(), Some(false));
    let stopped_at = summary["stopped_at"].as_f64().expect("stopped_at");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let width = lines[0].split(',').count();
    assert!(lines.len() > 2);
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), width, "every row is complete");
    }
    let last_t: f64 = lines
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (last_t - stopped_at).abs() < 1e-9,
        "last row at {last_t}, summary says {stopped_at}"
    );
    assert!(!out.join(".results.csv.partial").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn studies_run_quick_with_well_formed_tables_and_falling_errors() {
    let dir = temp_dir("study");
    let out = xtask()
        .args(["study", "all", "--quick", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in [
        "mesh",
        "eigen",
        "integrator",
        "baumgarte",
        "coupling",
        "modes",
        "stiffening",
    ] {
        let table = std::fs::read_to_string(dir.join(name).join("table.md")).unwrap();
        // Every table row has as many cells as its header.
        let rows: Vec<&str> = table.lines().filter(|l| l.starts_with('|')).collect();
        assert!(rows.len() >= 4, "{name}: {table}");
        let png = std::fs::read(dir.join(name).join("plot.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}: plot is a PNG");
    }
    let data = |name: &str| -> Vec<Value> {
        serde_json::from_str(&std::fs::read_to_string(dir.join(name).join("data.json")).unwrap())
            .unwrap()
    };
    // Stiffening: the spin-up beam follows the geometrically exact reference with it (2%
    // of its peak, 4 modes over the 15 s spin-up) and diverges without it.
    let stiff = data("stiffening");
    let spinup = |on: bool| {
        stiff
            .iter()
            .find(|r| r["study"] == "spinup" && r["stiffening"] == on)
            .unwrap()
    };
    let (on, off) = (spinup(true), spinup(false));
    assert!(
        on["status"] == "completed" && on["error"].as_f64().unwrap() < 0.02,
        "{on}"
    );
    assert!(off["status"] != "completed", "{off}");
    // Mesh: the error against the closed form falls as the mesh is refined.
    let mesh = data("mesh");
    let err: Vec<f64> = mesh
        .iter()
        .map(|r| r["error_navier"].as_f64().unwrap())
        .collect();
    assert!(err.windows(2).all(|w| w[1] < w[0]), "mesh errors {err:?}");
    // Integrators: tighter tolerance, smaller error; smaller SDIRK2 step, smaller error.
    let integ = data("integrator");
    let dopri: Vec<f64> = integ
        .iter()
        .filter(|r| r["scene"] == "chain" && r["integrator"] == "dopri5")
        .map(|r| r["error"].as_f64().unwrap())
        .collect();
    let sdirk: Vec<f64> = integ
        .iter()
        .filter(|r| r["scene"] == "chain" && r["integrator"] == "sdirk2")
        .map(|r| r["error"].as_f64().unwrap())
        .collect();
    assert!(
        dopri.windows(2).all(|w| w[1] < w[0]) && sdirk.windows(2).all(|w| w[1] < w[0]),
        "{dopri:?} {sdirk:?}"
    );
    // Error-controlled: a tighter tolerance, a smaller error; the fourth-order ESDIRK
    // needs fewer steps than SDIRK2 at every tolerance.
    let adaptive = |name: &str, key: &str| -> Vec<f64> {
        integ
            .iter()
            .filter(|r| r["scene"] == "chain" && r["integrator"] == name)
            .map(|r| r[key].as_f64().unwrap())
            .collect()
    };
    let (e2, e4) = (
        adaptive("sdirk2-adaptive", "error"),
        adaptive("esdirk4-adaptive", "error"),
    );
    let (n2, n4) = (
        adaptive("sdirk2-adaptive", "steps"),
        adaptive("esdirk4-adaptive", "steps"),
    );
    assert!(e4.len() >= 2 && e4.len() == e2.len(), "{e2:?} {e4:?}");
    assert!(e4.windows(2).all(|w| w[1] < w[0]), "esdirk4 errors {e4:?}");
    assert!(
        n4.iter().zip(&n2).all(|(a, b)| a < b),
        "steps {n4:?} vs {n2:?}"
    );
    // Baumgarte: a stiffer stabilisation gives less drift.
    let baum = data("baumgarte");
    let drift: Vec<f64> = baum
        .iter()
        .filter(|r| r["projection"] == false && r["alpha"].as_f64().unwrap() > 0.0)
        .map(|r| r["max_violation"].as_f64().unwrap())
        .collect();
    assert!(drift.windows(2).all(|w| w[1] < w[0]), "{drift:?}");
    // Eigen: a tighter Lanczos tolerance gives a smaller residual.
    let eig = data("eigen");
    let res = |tol: f64| {
        eig.iter()
            .find(|r| {
                r["modes"] == 30
                    && r["block"] == 8
                    && (r["tol"].as_f64().unwrap() - tol).abs() < tol * 1e-6
            })
            .unwrap()["max_residual"]
            .as_f64()
            .unwrap()
    };
    assert!(res(1e-11) < res(1e-8) && res(1e-8) < res(1e-5));
    // Coupling: dropping more physics changes the result more and costs less time in the
    // flexible-body terms (second order < no damping < rigid; rigid has none).
    let coup = data("coupling");
    let att: Vec<f64> = coup
        .iter()
        .map(|r| r["attitude_change_deg"].as_f64().unwrap())
        .collect();
    // (Row 0 is the reference itself: its zero change tests nothing.)
    assert!(
        att[1] > 0.0 && att[1] < att[3] && att[2] < att[3],
        "{att:?}"
    );
    // The second-order terms are smaller than the first-order inertia coupling by the
    // ratio of deformation to panel size (their integrands carry Phi eta where the
    // first-order ones carry the position; about 1e-4 here: first modal coordinate
    // 2e-4 kg^1/2 m, mode shapes of order 1/sqrt(10.8 kg), on the 1 m panels of
    // `bench flex`), so dropping them changes the outer panel's
    // deformation by that order, relatively: below 1e-3 (measured 3e-5), while dropping
    // the damping changes it by order one (measured 0.6).
    let def: Vec<f64> = coup
        .iter()
        .map(|r| r["deformation_change"].as_f64().unwrap())
        .collect();
    assert!(def[1] < 1e-3 && def[2] > 0.1, "{def:?}");
    // An absent effect costs nothing (rigid panels: no flexible-body terms), and the
    // flexible-body terms are a part of each run's wall time.
    let ft: Vec<f64> = coup
        .iter()
        .map(|r| r["flexible_terms_s"].as_f64().unwrap())
        .collect();
    assert!(ft[3] == 0.0, "{ft:?}");
    for r in &coup {
        let (f, w) = (
            r["flexible_terms_s"].as_f64().unwrap(),
            r["wall_s"].as_f64().unwrap(),
        );
        assert!(f <= w, "flexible-body terms {f} s of a {w} s run");
    }
    // Modes: the last row (5 normal + static modes on X Z RX RZ) is the reference. With
    // normal modes only, more modes come closer to it (mode 2 is the panel's torsion,
    // which the deployment does not excite: 1 and 2 modes agree to the integration
    // tolerance, rtol 1e-6, hence the 1e-6 slack), but the hinge reactions stay far from
    // it; static modes on X Z alone recover most of the difference.
    let m = data("modes");
    let err = |n: u64, on: &str| -> f64 {
        m.iter()
            .find(|r| r["normal_modes"] == n && r["static_modes_on"] == on)
            .unwrap_or_else(|| panic!("no row {n} {on}"))["reaction_error"]
            .as_f64()
            .unwrap()
    };
    let normal_only: Vec<f64> = [1, 2, 5].iter().map(|&n| err(n, "none")).collect();
    assert!(
        normal_only.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-6)),
        "{normal_only:?}"
    );
    // The reference row is the reference (its error against itself, zero, tests
    // nothing); what can be checked is its basis. Simulated modes = normal modes + the
    // static modes left after the orthonormalisation removes the rigid motions the
    // Table-1 cases span. Counted by hand: the cases put units on X, Z, RX, RZ at the
    // four fittings (Y and RY always held), 16 cases; a rigid motion in their span must
    // have zero Y and RY at every fitting: the translations along X and Z and the
    // rotation about X (which moves the fittings, at different FE y, along Z only), not
    // the rotations about Y (RY) or Z (moves them along Y): 3, so 13 static modes. With
    // X, Z only (8 cases) the rotation about X needs RX: 2, so 6 static modes.
    let simulated = |n: u64, on: &str| -> u64 {
        m.iter()
            .find(|r| r["normal_modes"] == n && r["static_modes_on"] == on)
            .unwrap()["simulated"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(simulated(5, "X Z RX RZ"), 5 + 16 - 3);
    assert_eq!(simulated(1, "X Z RX RZ"), 1 + 16 - 3);
    assert_eq!(simulated(5, "X Z"), 5 + 8 - 2);
    // Static modes matter more than normal modes for the reactions (the paper's point):
    // one normal mode with the static set is closer to the reference than five normal
    // modes alone (measured 0.19 against 3.0).
    assert!(
        err(1, "X Z RX RZ") < err(5, "none"),
        "1 + static {} vs 5 normal {}",
        err(1, "X Z RX RZ"),
        err(5, "none")
    );
    assert!(
        err(5, "X Z") < 0.1 * err(5, "none"),
        "static modes on X Z: {} vs normal only {}",
        err(5, "X Z"),
        err(5, "none")
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flexible_pendulum_from_the_fixtures_with_vtk_series() {
    // The user's path: reduce the fixture panel, simulate the scene with --vtk. Results
    // carry the modal coordinates and interface deformations, the series one mesh per
    // output row, and the swinging panel deforms.
    let dir = temp_dir("flex");
    let fix = root().join("fixtures/flexible");
    for f in ["plate.toml", "panel.body.toml", "pendulum.toml"] {
        std::fs::copy(fix.join(f), dir.join(f)).unwrap();
    }
    let out = xtask()
        .args([
            "modes",
            dir.join("panel.body.toml").to_str().unwrap(),
            "--out",
            dir.join("panel.modal").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let vtk = dir.join("vtk");
    let out = xtask()
        .args([
            "simulate",
            dir.join("pendulum.toml").to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
            "--vtk",
            vtk.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    let v = json_of(&out);
    // The flexible-body terms were evaluated and timed, as a part of the run.
    let flex_s = v["effects_wall_s"]["flexible bodies"].as_f64().unwrap();
    assert!(
        flex_s > 0.0 && flex_s <= v["wall_s"].as_f64().unwrap(),
        "{}",
        v["effects_wall_s"]
    );
    let csv = std::fs::read_to_string(dir.join("out/results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for c in [
        "panel.q1",
        "panel.q7",
        "panel.root.ux",
        "panel.tip.uz",
        "panel.tip.rz",
        "hinge.fz",
        "momentum.hy",
    ] {
        assert!(header.contains(&c), "results.csv lacks {c}");
    }
    let rows = csv.lines().count() - 1;
    assert_eq!(rows, 101);
    let k = header.iter().position(|c| *c == "panel.tip.uz").unwrap();
    let max_uz = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(k).unwrap().parse::<f64>().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(
        max_uz > 1e-4,
        "the panel should bend while it swings ({max_uz})"
    );
    let vtus = std::fs::read_dir(&vtk)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "vtu")
        })
        .count();
    assert_eq!(vtus, rows);
    let pvd = std::fs::read_to_string(vtk.join("deployment.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), rows);
    let first = std::fs::read_to_string(vtk.join("step_00000.vtu")).unwrap();
    assert!(first.contains("NumberOfPoints=\"55\"") && first.contains("Name=\"deformation\""));
    assert!(
        !first.contains("<CellData>"),
        "no stress fields unless asked"
    );
    // With the body's stress modes ([stress]) and [outputs] stress: the stress columns,
    // and per mesh the elements' von Mises, whose largest is the row's face_vm.
    let body = std::fs::read_to_string(dir.join("panel.body.toml")).unwrap();
    std::fs::write(
        dir.join("panel.body.toml"),
        format!("{body}[stress]\nelements = \"all\"\n"),
    )
    .unwrap();
    let scene = std::fs::read_to_string(dir.join("pendulum.toml")).unwrap();
    std::fs::write(
        dir.join("stress.toml"),
        format!("{scene}[outputs]\nstress = [\"panel\"]\n"),
    )
    .unwrap();
    let run = |args: &[&str]| {
        let out = xtask().args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let (modal, vtk2) = (dir.join("panel.modal"), dir.join("vtk2"));
    run(&[
        "modes",
        dir.join("panel.body.toml").to_str().unwrap(),
        "--out",
        modal.to_str().unwrap(),
    ]);
    run(&[
        "simulate",
        dir.join("stress.toml").to_str().unwrap(),
        "--out",
        dir.join("out2").to_str().unwrap(),
        "--vtk",
        vtk2.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(dir.join("out2/results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|c| *c == "panel.stress.face_vm")
        .unwrap();
    let row50: f64 = csv
        .lines()
        .nth(51)
        .unwrap()
        .split(',')
        .nth(k)
        .unwrap()
        .parse()
        .unwrap();
    let vtu = std::fs::read_to_string(vtk2.join("step_00050.vtu")).unwrap();
    let cells = vtu
        .split("Name=\"von_mises\" format=\"ascii\">\n")
        .nth(1)
        .unwrap();
    let largest = cells
        .lines()
        .take_while(|l| !l.starts_with('<'))
        .map(|l| l.parse::<f64>().unwrap())
        .fold(0.0f64, f64::max);
    assert!(
        row50 > 0.0 && (largest - row50).abs() <= 1e-11 * row50,
        "{largest} vs {row50}"
    );
}

/// `cargo xtask procedure` on the hinged antenna boom of `fixtures/boom` (the structure
/// of crates/procedure/tests/boom.rs as a procedure file), checked against facts of the
/// structure, not of the code: two coaxial revolutes on one rigid body are 2 x 5
/// equations of rank 5 (5 redundant); the boom, its hub and its hinges are symmetric
/// about the plane y = 0.2 between the hinges, so the pair's total force along the hinge
/// line (Y) vanishes and is never chosen, and its resultant acts on that plane, so the
/// moments of the total about the first hinge (y = 0.1) are 0.1 m times the forces
/// (RX = 0.1 Z, RZ = 0.1 X); the hub floats free without gravity, so the total linear and
/// angular momentum stay at their initial zero; one latch fires; a rerun is all cache.
#[test]
fn procedure_file_runs_the_hinged_boom_through_the_papers_procedure() {
    let dir = temp_dir("procedure-boom");
    let file = root().join("fixtures/boom/boom.procedure.toml");
    let out = xtask()
        .args(["procedure", file.to_str().unwrap(), "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report.contains("5 redundant constraint equations: h1 equation"),
        "{report}"
    );
    let chosen = chosen_components(&report);
    assert!(!chosen.contains(&"Y".to_string()), "{chosen:?}");
    assert!(chosen.contains(&"X".to_string()) && chosen.contains(&"Z".to_string()));
    // The peak row of the pair on the boom: X Y Z RX RY RZ.
    let line = report
        .lines()
        .find(|l| l.starts_with("| h0+h1 | boom |"))
        .expect("the ranking row");
    let pk: Vec<f64> = line
        .split('|')
        .skip(3)
        .filter_map(|c| c.trim().parse().ok())
        .collect();
    assert_eq!(pk.len(), 6, "{line}");
    assert!(pk[1] < 1e-6 * pk[0], "Y force by symmetry: {pk:?}");
    assert!(
        (pk[3] - 0.1 * pk[2]).abs() < 1e-3 * pk[3],
        "RX = 0.1 Z: {pk:?}"
    );
    assert!(
        (pk[5] - 0.1 * pk[0]).abs() < 1e-3 * pk[5],
        "RZ = 0.1 X: {pk:?}"
    );
    // The chosen components are the Table-1 cases: two per component (one per hinge).
    let cases = report
        .lines()
        .filter(|l| {
            let c: Vec<&str> = l.split('|').map(str::trim).collect();
            c.len() == 10 && c[1].parse::<usize>().is_ok() && c[2].starts_with('R')
        })
        .count();
    assert_eq!(cases, 2 * chosen.len(), "{report}");
    // Momentum of the free-floating system, from the final flexible run.
    let csv = std::fs::read_to_string(dir.join("runs/deploy_final/results.csv")).unwrap();
    let mut lines = csv.lines();
    let cols: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let col = |n: &str| cols.iter().position(|c| *c == n).unwrap();
    let norm =
        |r: &[f64], names: [&str; 3]| names.iter().map(|n| r[col(n)].powi(2)).sum::<f64>().sqrt();
    let max = |f: &dyn Fn(&[f64]) -> f64| rows.iter().map(|r| f(r)).fold(0.0, f64::max);
    // The hub's own angular momentum (isotropic inertia 1 kg m^2) and the boom's linear
    // momentum (5.4 kg) set the scales the totals must cancel to.
    let hub_h = max(&|r| norm(r, ["hub.wx", "hub.wy", "hub.wz"]));
    let boom_p = max(&|r| 5.4 * norm(r, ["boom.vx", "boom.vy", "boom.vz"]));
    let h = max(&|r| norm(r, ["momentum.hx", "momentum.hy", "momentum.hz"]));
    let p = max(&|r| norm(r, ["momentum.px", "momentum.py", "momentum.pz"]));
    assert!(hub_h > 0.1 && boom_p > 0.1, "{hub_h} {boom_p}");
    assert!(h < 1e-3 * hub_h, "angular momentum {h} vs hub {hub_h}");
    assert!(p < 1e-3 * boom_p, "linear momentum {p} vs boom {boom_p}");
    let s = summary_of(&dir, "deploy_final");
    let events = s["events"].as_array().unwrap();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0]["joint"], "h0");
    // A rerun recomputes nothing.
    let again = xtask()
        .args(["procedure", file.to_str().unwrap(), "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(again.status.success());
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains(", 0 recomputed."), "{report}");
    // An unknown key is an error naming the file and the key.
    let bad = dir.join("bad.procedure.toml");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("static_threshold = 0.1", "static_treshold = 0.1");
    std::fs::write(&bad, text).unwrap();
    let out = xtask()
        .args(["procedure", bad.to_str().unwrap(), "--out"])
        .arg(dir.join("bad"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.procedure.toml") && err.contains("static_treshold"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
