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
