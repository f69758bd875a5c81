//! The modal geometric stiffness of the inertia load states (`modes::geometric`) of a
//! clamped strip against the Euler-Bernoulli cantilever's closed-form integrals: its first
//! mode's entry under unit spin about an axis normal to the strip at the root is
//! `int (L^2 - x^2)/2 phi'^2 = 1.193336` (the Southwell coefficient; for L = 1 and a
//! mass-normalised mode), under unit axial acceleration away from the root (inertia load
//! toward it: compression `-(L - x)`) `-int (L - x) phi'^2 = -1.570878`
//! (`fixtures/rotating_beam/ritz.py`). Tolerance 1e-3 relative (the shell strip's
//! discretisation and its Mindlin shear).

use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-geo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_clamped_strip_has_the_beams_geometric_stiffness_per_load_state() {
    let dir = temp_dir("strip");
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.05, nx = 40, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.0\ndensity = 2700.0\nthickness = 0.002\n";
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let body = "model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 4\n[geometric_stiffness]\nenabled = true\n";
    std::fs::write(dir.join("strip.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("strip.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    let g = r.body.geometric_stiffness.as_ref().expect("asked for");
    assert_eq!(g.states, modal::INERTIA_LOAD_STATES);
    assert_eq!((g.modes, g.matrices.len()), (4, 12 * 16));
    let entry = |state: &str, a: usize, b: usize| {
        let j = g.states.iter().position(|s| s == state).unwrap();
        g.matrix(j)[a * 4 + b]
    };
    let close = |got: f64, want: f64, what: &str| {
        assert!((got / want - 1.0).abs() < 1e-3, "{what}: {got} vs {want}");
    };
    // Spin about z (normal to the strip) and about y (in its plane, across it): the same
    // centrifugal tension along the strip.
    close(entry("wz_wz", 0, 0), 1.193336, "wz^2");
    close(entry("wy_wy", 0, 0), 1.193336, "wy^2");
    close(entry("ax", 0, 0), -1.570878, "a_x");
    // A load normal to the strip bends it: no membrane stress to first order.
    assert!(entry("az", 0, 0).abs() < 1e-9, "{}", entry("az", 0, 0));
    for j in 0..12 {
        let m = g.matrix(j);
        for a in 0..4 {
            for b in 0..4 {
                assert_eq!(m[a * 4 + b], m[b * 4 + a], "symmetric");
            }
        }
    }
    // The file keeps it (format version 3).
    let path = dir.join("strip.modal");
    modes::modal_file::codec::write(&path, &r.body).unwrap();
    assert_eq!(modes::modal_file::codec::read(&path).unwrap(), r.body);
}

#[test]
fn a_body_without_an_interface_to_hold_is_refused_with_the_reason() {
    let dir = temp_dir("free");
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.3, nx = 6, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.004\n";
    std::fs::write(dir.join("free.toml"), plate).unwrap();
    let body = "model = \"free.toml\"\n[normal_modes]\ncount = 3\ninterfaces = \"free\"\n[geometric_stiffness]\nenabled = true\n";
    std::fs::write(dir.join("free.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("free.body.toml")).unwrap();
    let e = modes::reduce(&spec).err().expect("refused").to_string();
    assert!(
        e.contains("free.body.toml: geometric_stiffness.enabled") && e.contains("no interface"),
        "{e}"
    );
}

/// The first clamped-free Euler-Bernoulli mode of a unit-length beam, `int psi'^2` with
/// `int psi^2 = 1` (`psi = cosh bx - cos bx - s (sinh bx - sin bx)`, `b = 1.875104`),
/// by Simpson's rule on 4000 intervals.
fn cantilever_slope_integral() -> f64 {
    let b: f64 = 1.875_104_068_711_961;
    let s = (b.cosh() + b.cos()) / (b.sinh() + b.sin());
    let psi = |x: f64| (b * x).cosh() - (b * x).cos() - s * ((b * x).sinh() - (b * x).sin());
    let dpsi = |x: f64| b * ((b * x).sinh() + (b * x).sin() - s * ((b * x).cosh() - (b * x).cos()));
    let simpson = |f: &dyn Fn(f64) -> f64| {
        let n = 4000;
        let h = 1.0 / n as f64;
        (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * f(i as f64 * h)
            })
            .sum::<f64>()
            * h
            / 3.0
    };
    simpson(&|x| dpsi(x).powi(2)) / simpson(&|x| psi(x).powi(2))
}

#[test]
fn a_tip_interface_load_state_has_the_tension_beams_geometric_stiffness() {
    // The strip clamped at its root and loaded at a tip interface (x = 1), whose static
    // modes (Z, RY) make the first final mode the cantilever's. With the tip listed in
    // interface_forces, the states hold the root only: a unit tip tension gives
    // N = 1 along the strip and the entry `int phi'^2 = (1/m) int psi'^2` (m = rho b t,
    // mass-normalised phi); the axial inertia state is the cantilever's, with the tip
    // free; a transverse tip force only bends it.
    let dir = temp_dir("tip");
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.05, nx = 40, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.0\ndensity = 2700.0\nthickness = 0.002\n";
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let tip_case = |dof: usize| {
        let row: Vec<&str> = (0..6)
            .map(|q| if q == dof { "\"unit\"" } else { "\"fixed\"" })
            .collect();
        format!(
            "[[static_mode]]\nkind = \"constraint\"\ntip = [{}]\n",
            row.join(", ")
        )
    };
    let body = format!("model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = 6\n{}{}[geometric_stiffness]\nenabled = true\ninterface_forces = [\"tip\"]\n", tip_case(2), tip_case(4));
    std::fs::write(dir.join("strip.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("strip.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    let g = r.body.geometric_stiffness.as_ref().expect("asked for");
    assert_eq!(g.support, "held: root; loaded: tip");
    let mut want_states: Vec<String> = modal::INERTIA_LOAD_STATES
        .iter()
        .map(|s| s.to_string())
        .collect();
    want_states.extend(["fx", "fy", "fz", "mx", "my", "mz"].map(|c| format!("tip.{c}")));
    assert_eq!(g.states, want_states);
    assert_eq!(g.loaded_interfaces(), vec![("tip", 12)]);
    let p = g.modes;
    let entry = |state: &str| {
        let j = g.states.iter().position(|s| s == state).unwrap();
        g.matrix(j)[0]
    };
    let m = 2700.0 * 0.05 * 0.002;
    let want = cantilever_slope_integral() / m;
    let got = entry("tip.fx");
    assert!((got / want - 1.0).abs() < 1e-3, "tip.fx: {got} vs {want}");
    let ax = entry("ax");
    assert!(
        (ax / -1.570878 - 1.0).abs() < 1e-3,
        "ax with the tip free: {ax}"
    );
    for state in ["tip.fz", "tip.my"] {
        assert!(
            entry(state).abs() < 1e-9 * want,
            "{state}: {}",
            entry(state)
        );
    }
    assert_eq!(g.matrices.len(), 18 * p * p);
}

#[test]
fn interface_forces_name_known_interfaces_and_leave_one_held() {
    let dir = temp_dir("bad-iface");
    let plate = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.05, nx = 10, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.0\ndensity = 2700.0\nthickness = 0.002\n";
    std::fs::write(dir.join("strip.toml"), plate).unwrap();
    let reduce = |list: &str, enabled: bool| {
        let body = format!("model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 2\n[geometric_stiffness]\nenabled = {enabled}\ninterface_forces = [{list}]\n");
        std::fs::write(dir.join("b.body.toml"), body).unwrap();
        modes::BodySpec::from_file(dir.join("b.body.toml")).and_then(|s| modes::reduce(&s))
    };
    let e = reduce("\"tip\"", true).err().expect("refused").to_string();
    assert!(
        e.contains("geometric_stiffness.interface_forces")
            && e.contains("unknown interface \"tip\" (interfaces: root)"),
        "{e}"
    );
    let e = reduce("\"root\"", false)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("set enabled = true"), "{e}");
    // Listing the only interface: it stays held, its states are zero (its load is what
    // the body's equilibrium leaves).
    let r = reduce("\"root\"", true).unwrap();
    let g = r.body.geometric_stiffness.unwrap();
    assert_eq!(g.support, "held: root; loaded: root");
    assert!(g.matrices[12 * g.modes * g.modes..]
        .iter()
        .all(|v| *v == 0.0));
}
