//! External matrices (Abaqus rotor), gmsh fixtures, Lanczos completeness, bad input.

mod common;
use common::*;
use fem::eigen::{self, EigenOptions, LanczosSettings};
use fem::io::mtx;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

/// Reference frequencies (Hz) of the Abaqus C3D8 rotor (fixtures/rotor/README.md).
const ROTOR_HZ: [f64; 10] = [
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

fn rotor_modes(opts: &EigenOptions) -> eigen::EigenSolution {
    let k = mtx::read(&fixtures().join("rotor/K.mtx")).unwrap();
    let m = mtx::read(&fixtures().join("rotor/M.mtx")).unwrap();
    let (k, m) = mtx::on_common_pattern(&k, &m).unwrap();
    assert_eq!(k.nrows(), 345);
    eigen::solve(&k, &m, opts).unwrap()
}

fn check_rotor(sol: &eigen::EigenSolution) {
    let f = sol.frequencies_hz();
    // Six rigid-body modes, then the listed frequencies to 1e-8 relative (the reference
    // is printed to 10 significant digits, i.e. 5e-10 relative).
    for (i, fi) in f.iter().take(6).enumerate() {
        assert!(fi.abs() < 1e-3, "rigid mode {} at {fi} Hz", i + 1);
    }
    for (i, (got, want)) in f[6..].iter().zip(ROTOR_HZ).enumerate() {
        assert!(
            (got - want).abs() / want < 1e-8,
            "mode {}: {got:.9} Hz vs {want} Hz",
            i + 7
        );
    }
    let s = sol.sturm.unwrap();
    assert!(s.ok && s.below == 16, "{s:?}");
}

#[test]
fn abaqus_rotor_dense_path_matches_reference() {
    check_rotor(&rotor_modes(&EigenOptions {
        modes: 16,
        shift: Some(-1e6),
        ..Default::default()
    }));
}

#[test]
fn abaqus_rotor_block_lanczos_matches_reference() {
    // Force the Lanczos path on the small problem: six equal rigid modes and three
    // double eigenvalues must all come out (block size 6).
    let opts = EigenOptions {
        modes: 16,
        shift: Some(-1e6),
        dense_below: 0,
        lanczos: LanczosSettings {
            block: 6,
            ..Default::default()
        },
        ..Default::default()
    };
    let sol = rotor_modes(&opts);
    check_rotor(&sol);
    assert!(sol.restarts > 0 || sol.operator_applications > 1);
}

#[test]
fn abaqus_free_rotor_needs_no_shift() {
    // The free rotor given as matrices, no shift: the automatic one (reported, negative)
    // gives the six rigid modes and Abaqus's frequencies to the same 1e-8, on both the
    // dense and the block Lanczos paths, with the Sturm check.
    for dense_below in [usize::MAX, 0] {
        let sol = rotor_modes(&EigenOptions {
            modes: 16,
            shift: None,
            dense_below,
            lanczos: LanczosSettings {
                block: 6,
                ..Default::default()
            },
            ..Default::default()
        });
        assert!(
            sol.shift_automatic && sol.shift < 0.0,
            "shift {}",
            sol.shift
        );
        check_rotor(&sol);
    }
}

#[test]
fn lanczos_finds_repeated_frequencies_of_a_square_plate() {
    // SS square plate: modes (1,2) and (2,1) are equal, as are (1,3)/(3,1). Lanczos must
    // return both copies; compare with the dense solution of the same matrices.
    let model = ss_plate(1.0, 1.0, 12, 12, isotropic(2.1e11, 0.3, 7850.0, 0.01));
    let sys = fem::assembly::assemble(&model);
    let dense = eigen::solve(
        &sys.k,
        &sys.m,
        &EigenOptions {
            modes: 8,
            dense_below: usize::MAX,
            ..Default::default()
        },
    )
    .unwrap();
    let lanczos = eigen::solve(
        &sys.k,
        &sys.m,
        &EigenOptions {
            modes: 8,
            dense_below: 0,
            ..Default::default()
        },
    )
    .unwrap();
    for (a, b) in dense.eigenvalues.iter().zip(&lanczos.eigenvalues) {
        assert!((a - b).abs() / a < 1e-10, "dense {a} vs Lanczos {b}");
    }
    let l = &lanczos.eigenvalues;
    assert!(
        (l[1] - l[2]).abs() / l[1] < 1e-6,
        "(1,2) and (2,1) are a pair: {} {}",
        l[1],
        l[2]
    );
    assert!(lanczos.sturm.unwrap().ok);
}

#[test]
fn gmsh_v22_and_v41_read_to_the_same_model() {
    let a = fem::mesh::gmsh::read(fixtures().join("plate/plate-v22.msh")).unwrap();
    let b = fem::mesh::gmsh::read(fixtures().join("plate/plate-v41.msh")).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.elements.len(), 12 * 8);
    assert_eq!(a.nodes.len(), 13 * 9);
    assert_eq!(a.node_sets["clamped"].len(), 9);
    assert_eq!(a.node_sets["hinge"].len(), 1);
    assert_eq!(a.element_sets["panel"].len(), 96);
    let hinge = a.nodes[a.node_sets["hinge"][0]];
    assert_eq!(hinge, [0.6, 0.4, 0.0]);
}

#[test]
fn gmsh_model_file_cantilever_matches_built_in_mesh() {
    // The same plate from the gmsh file and from the built-in mesher: same frequencies.
    let dir = fixtures().join("plate");
    let text = |mesh: &str, clamp: &str| {
        format!(
            "units = \"SI\"\n[mesh]\n{mesh}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.004\n[[fix]]\nnodes = \"{clamp}\"\ndofs = [1, 2, 3, 4, 5, 6]\n"
        )
    };
    let from_file = fem::Model::from_toml(
        &text("file = \"plate-v41.msh\"", "clamped"),
        &dir.join("m.toml"),
    )
    .unwrap();
    let built_in = fem::Model::from_toml(
        &text("rect = { lx = 0.6, ly = 0.4, nx = 12, ny = 8 }", "x0"),
        &dir.join("m.toml"),
    )
    .unwrap();
    let a = omegas(&from_file, 5, None);
    let b = omegas(&built_in, 5, None);
    assert_close_rel(&a, &b, 1e-9, "gmsh vs built-in mesh");
}

fn model_error(toml: &str) -> String {
    fem::Model::from_toml(toml, &fixtures().join("plate/bad.toml"))
        .expect_err("must be rejected")
        .to_string()
}

const GOOD: &str = "[mesh]\nrect = { lx = 1.0, ly = 1.0, nx = 2, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.004\n";

#[test]
fn bad_inputs_get_clear_errors() {
    assert!(fem::Model::from_toml(GOOD, Path::new("good.toml")).is_ok());
    let e = fem::Model::from_file("/nonexistent/model.toml")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("/nonexistent/model.toml") && e.contains("No such file"),
        "{e}"
    );
    let e = model_error(&GOOD.replace("thickness = 0.004", "thickness = -0.004"));
    assert!(
        e.contains("section[0]") && e.contains("thickness must be positive"),
        "{e}"
    );
    let e = model_error(&GOOD.replace("elements = \"all\"", "elements = \"skin\""));
    assert!(
        e.contains("unknown element set \"skin\"") && e.contains("known: all"),
        "{e}"
    );
    let e = model_error(&format!("{GOOD}[[fix]]\nnodes = \"edge7\"\ndofs = [1]\n"));
    assert!(
        e.contains("fix[0]") && e.contains("unknown node set \"edge7\""),
        "{e}"
    );
    let e = model_error(&format!("{GOOD}[[fix]]\nnodes = \"x0\"\ndofs = [7]\n"));
    assert!(e.contains("dofs must list numbers 1 to 6"), "{e}");
    let e = model_error(&GOOD.replace("thickness = 0.004", "thicknes = 0.004"));
    assert!(e.contains("bad.toml") && e.contains("thicknes"), "{e}");
    let ortho = "[mesh]\nrect = { lx = 1.0, ly = 1.0, nx = 2, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"orthotropic\"\nE1 = 1e9\nE2 = 1e8\nnu12 = 3.5\nG12 = 1e8\nG13 = 1e8\nG23 = 1e8\ndensity = 1.0\nthickness = 0.01\n";
    let e = model_error(ortho);
    assert!(
        e.contains("not positive definite") && e.contains("nu12"),
        "{e}"
    );
    let e = model_error(&GOOD.replace(
        "rect = { lx = 1.0, ly = 1.0, nx = 2, ny = 2 }",
        "file = \"missing.msh\"",
    ));
    assert!(e.contains("missing.msh"), "{e}");
    let e = model_error(&GOOD.replace(
        "[mesh]\nrect = { lx = 1.0, ly = 1.0, nx = 2, ny = 2 }\n",
        "[mesh]\n",
    ));
    assert!(e.contains("mesh") && e.contains("exactly one of"), "{e}");
}

#[test]
fn malformed_msh_fixture_names_file_and_line() {
    let good = std::fs::read_to_string(fixtures().join("plate/plate-v41.msh")).unwrap();
    let dir = std::env::temp_dir().join(format!("flexmb-msh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cut = dir.join("cut.msh");
    // Cut at a line boundary: the reader reports where it expected more.
    let half = good[..good.len() / 2].rfind('\n').unwrap() + 1;
    std::fs::write(&cut, &good[..half]).unwrap();
    let e = fem::mesh::gmsh::read(&cut).err().unwrap().to_string();
    let line = good[..half].lines().count() + 1;
    assert!(
        e.starts_with(&format!("{}:{line}:", cut.display())) && e.contains("file ends early"),
        "{e}"
    );
    // Cut inside a line: the incomplete line is named.
    std::fs::write(&cut, &good[..half - 3]).unwrap();
    let e = fem::mesh::gmsh::read(&cut).err().unwrap().to_string();
    assert!(
        e.starts_with(&format!("{}:{}:", cut.display(), line - 1)),
        "{e}"
    );
    let lines: Vec<&str> = good.lines().collect();
    let mut bad = lines.clone();
    let at = lines.iter().position(|l| *l == "$Elements").unwrap() + 3;
    bad[at] = "1 2 x 4 5";
    std::fs::write(&cut, bad.join("\n")).unwrap();
    let e = fem::mesh::gmsh::read(&cut).err().unwrap().to_string();
    assert!(
        e.contains(&format!(":{}:", at + 1)),
        "line {} expected in: {e}",
        at + 1
    );
    std::fs::remove_dir_all(&dir).ok();
}
