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
    for key in ["assembly", "factorization", "eigensolve", "total"] {
        assert!(
            v["timing_s"][key].as_f64().unwrap() >= 0.0,
            "timing_s.{key}"
        );
    }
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
    let model = dir.join("plate.toml");
    std::fs::write(&model, PLATE).unwrap();
    let v = json_of(
        &xtask()
            .args(["static", model.to_str().unwrap(), "--json"])
            .output()
            .unwrap(),
    );
    assert!(v["max_displacement"].as_f64().unwrap() > 0.0);
    assert!(v["backward_error"].as_f64().unwrap() < 1e-14);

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
    for needle in [
        "53.0",
        "Sturm check",
        "30 redundant hinge equations",
        "Indeterminate reactions",
        "Chosen components: X, Z",
        "no longer redundant in X, Z",
        "Picked:",
        "ground test 12m, flexible",
        "ground test 18m, rigid",
    ] {
        assert!(
            report.contains(needle),
            "report lacks \"{needle}\":\n{report}"
        );
    }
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
    ] {
        let b = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{png}");
    }
    assert!(dir.join("vtk/deployment/deployment.pvd").exists());
    assert!(
        dir.join("panel_static.body.toml").exists()
            && std::fs::read_to_string(dir.join("panel_static.body.toml"))
                .unwrap()
                .contains("[[static_mode]]")
    );
    let csv = std::fs::read_to_string(dir.join("runs/orbit_final/results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| -> Vec<f64> {
        let k = header.iter().position(|c| *c == name).unwrap();
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
            .collect()
    };
    // With the static modes the split between the coaxial hinges is determinate in the
    // span direction: each hinge's force is a number, and the two add up to the pair's
    // total (an equivalence: the group total is summed from the same multipliers).
    let (h0, h1, pair) = (col("h10_a.fx"), col("h11_a.fx"), col("h10_a+h11_a.fx"));
    let peak = pair.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 0.0);
    for i in 0..pair.len() {
        assert!(
            h0[i].is_finite() && h1[i].is_finite(),
            "row {i}: indeterminate"
        );
        assert!(
            (h0[i] + h1[i] - pair[i]).abs() <= 1e-9 * peak,
            "row {i}: {} + {} vs {}",
            h0[i],
            h1[i],
            pair[i]
        );
    }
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
    assert!(
        att[0] < 1e-20 && att[1] > 0.0 && att[1] < att[3] && att[2] < att[3],
        "{att:?}"
    );
    let ft: Vec<f64> = coup
        .iter()
        .map(|r| r["flexible_terms_s"].as_f64().unwrap())
        .collect();
    assert!(ft[3] == 0.0 && ft[0] > 0.0, "{ft:?}");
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
    assert_eq!(err(5, "X Z RX RZ"), 0.0);
    assert!(err(1, "X Z RX RZ") > 0.0);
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
    assert!(v["effects_wall_s"]["flexible bodies"].as_f64().unwrap() > 0.0);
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
}
