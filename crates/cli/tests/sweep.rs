//! `flexmb sweep` and its library (flexmb_cli::sweep): paths into a scene, manifest
//! cells, the content-addressed case folder, errors that name the path and the case.

use flexmb_cli::sweep::{parse_value, scene_with, set_path};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paths_select_tables_array_elements_by_index_or_name_and_errors_name_them() {
    let mut doc: toml::Value = toml::from_str(
        "[simulation]\nend_time = 1.0\n[[joint]]\nname = \"a\"\nk = 1.0\n[[joint]]\nname = \"b\"\nk = 2.0\n",
    )
    .unwrap();
    set_path(&mut doc, "joint.b.k", 5.0.into()).unwrap();
    set_path(&mut doc, "joint.0.k", 7.0.into()).unwrap();
    set_path(&mut doc, "simulation.rtol", 1e-9.into()).unwrap();
    assert_eq!(doc["joint"][1]["k"].as_float(), Some(5.0));
    assert_eq!(doc["joint"][0]["k"].as_float(), Some(7.0));
    assert_eq!(doc["simulation"]["rtol"].as_float(), Some(1e-9));
    let e = set_path(&mut doc, "joint.c.k", 1.0.into()).unwrap_err();
    assert!(
        e.contains("has no element \"c\"") && e.contains("below 2"),
        "{e}"
    );
    let e = set_path(&mut doc, "simulation.end_time.x", 1.0.into()).unwrap_err();
    assert!(e.contains("is a value"), "{e}");
    let e = set_path(&mut doc, "solver.tol", 1.0.into()).unwrap_err();
    assert!(e.contains("no key \"solver\""), "{e}");
    assert!(set_path(&mut doc, "joint..k", 1.0.into()).is_err());
}

#[test]
fn manifest_cells_are_toml_values_or_strings() {
    assert_eq!(parse_value("12.5"), toml::Value::Float(12.5));
    assert_eq!(parse_value(" 3 "), toml::Value::Integer(3));
    assert_eq!(parse_value("true"), toml::Value::Boolean(true));
    assert_eq!(
        parse_value("\"sdirk2\""),
        toml::Value::String("sdirk2".into())
    );
    assert_eq!(parse_value("sdirk2"), toml::Value::String("sdirk2".into()));
    assert_eq!(
        parse_value("[1.0, 2.0]"),
        toml::Value::Array(vec![1.0.into(), 2.0.into()])
    );
}

#[test]
fn scene_values_are_checked_by_the_scene_reader() {
    let base = mbd::scene::Scene::from_file(root().join("fixtures/scenes/pendulum.toml")).unwrap();
    let s = scene_with(&base, &[("body.rod.mass".into(), 3.0.into())]).unwrap();
    assert_eq!(s.body[0].mass, Some(3.0));
    assert_eq!(s.base_dir, base.base_dir);
    let e = scene_with(&base, &[("body.rod.mas".into(), 3.0.into())]).unwrap_err();
    assert!(e.to_string().contains("unknown field `mas`"), "{e}");
}

#[test]
fn flexmb_sweep_runs_a_manifest_case_into_the_cache_and_reuses_it() {
    let d = temp_dir("manifest");
    std::fs::copy(
        root().join("fixtures/scenes/pendulum.toml"),
        d.join("p.toml"),
    )
    .unwrap();
    // A quoted cell (a TOML string with its quotes, as Python's csv module writes it).
    std::fs::write(
        d.join("m.csv"),
        "scene, body.rod.mass ,simulation.integrator,@label\np.toml,2.0,\"\"\"sdirk2\"\"\",one\np.toml,2.0,\"\"\"sdirk2\"\"\",two\n",
    )
    .unwrap();
    let run = |i: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_flexmb"))
            .args([
                "sweep",
                d.join("m.csv").to_str().unwrap(),
                "--index",
                i,
                "--json",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let a = run("0");
    let b = run("1");
    // The same scene: one key, one folder; the second is read back, with its own label.
    assert_eq!(a["key"], b["key"]);
    assert_eq!(
        (a["reused"].as_bool(), b["reused"].as_bool()),
        (Some(false), Some(true))
    );
    assert_eq!(
        (a["params"]["label"].as_str(), b["params"]["label"].as_str()),
        (Some("one"), Some("two"))
    );
    assert_eq!(a["peak_force"], b["peak_force"]);
    assert_eq!(a["params"]["simulation.integrator"], "sdirk2");
    let dir = PathBuf::from(a["dir"].as_str().unwrap());
    for f in ["scene.toml", "results.csv", "summary.json", "case.json"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_flexmb"))
        .args(["sweep", d.join("m.csv").to_str().unwrap(), "--index", "2"])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("the manifest has 2 cases (indices 0 to 1)"),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_flexmb"))
        .args(["sweep", d.join("m.csv").to_str().unwrap()])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("SLURM_ARRAY_TASK_ID"));
    let out = Command::new(env!("CARGO_BIN_EXE_flexmb"))
        .args(["sweep", d.join("m.csv").to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
