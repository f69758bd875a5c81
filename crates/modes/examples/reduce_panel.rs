//! A flexible body from a mesh: a hinged aluminium panel reduced by Craig-Bampton to a
//! `.modal` file, with its rigid-body invariants against the closed form of a plate.
//!
//! `cargo run -p flexmb-modes --example reduce_panel [OUT_DIR]`
//!
//! The panel (1.0 m x 0.6 m x 5 mm, 20 x 12 MITC4 shells) hangs on two hinge points of its
//! `x = 0` edge. The body file asks for a constraint mode per DOF of both hinges and six
//! fixed-interface normal modes; the reduction orthonormalises them, removes the six
//! rigid-body combinations the constraint modes span and computes the floating-frame
//! invariants. The model, body and `.modal` files go to `OUT_DIR` (default: a folder in
//! the system's temporary directory).

use modes::modal_file::codec;
use modes::{reduce, BodySpec};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("flexmb-reduce-panel"));
    std::fs::create_dir_all(&out)?;
    let (a, b, t, rho) = (1.0, 0.6, 0.005, 2700.0);

    // The FE model (docs/model-file.md): the built-in rectangle mesher and two named
    // hinge nodes on the root edge. No [[fix]]: the body is free, the hinges are where the
    // multibody scene will attach it.
    let model = format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = {a}, ly = {b}, nx = 20, ny = 12 }}
[[node_set]]
name = "hinge_a"
near = [0.0, 0.1, 0.0]
[[node_set]]
name = "hinge_b"
near = [0.0, 0.5, 0.0]
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = {rho}
thickness = {t}
"#
    );
    // The body file (docs/body-file.md): interfaces and the modes wanted.
    let body = r#"model = "panel.toml"
craig_bampton = true
[[interface]]
name = "hinge_a"
nodes = "hinge_a"
[[interface]]
name = "hinge_b"
nodes = "hinge_b"
[normal_modes]
count = 6
interfaces = "fixed"
"#;
    std::fs::write(out.join("panel.toml"), model)?;
    std::fs::write(out.join("body.toml"), body)?;
    let spec = BodySpec::from_file(out.join("body.toml"))?;
    let r = reduce(&spec)?;

    println!(
        "{} free DOFs -> {} modes ({} normal + {} static vectors, {} rigid combinations removed)",
        r.free_dofs,
        r.body.modes.len(),
        r.normal_count,
        r.static_count,
        r.body.rigid_removed
    );
    println!(
        "orthonormality error {:.1e}, stiffness off-diagonal {:.1e}, {:.3} s",
        r.orthonormality_error, r.k_offdiagonal, r.timing.total
    );
    println!(" mode  frequency (Hz)  origin   normal mass fraction");
    for (i, m) in r.body.modes.iter().enumerate() {
        println!(
            "{:>5}  {:>14.3}  {:<7}  {:>6.3}",
            i + 1,
            m.frequency_hz,
            format!("{:?}", m.origin).to_lowercase(),
            m.normal_fraction
        );
    }

    // Rigid-body invariants against the uniform plate: m = rho t a b, centre of mass at
    // the middle, J_zz = m (a^2 + b^2) / 12 about it (J_xx and J_yy add the shell's
    // rotary inertia m t^2 / 12).
    let inv = &r.body.invariants;
    let m = rho * t * a * b;
    let rows = [
        ("mass (kg)", inv.mass, m),
        ("x_cm (m)", inv.center_of_mass[0], a / 2.0),
        ("y_cm (m)", inv.center_of_mass[1], b / 2.0),
        (
            "J_xx (kg m^2)",
            inv.inertia_cm[0][0],
            m * (b * b + t * t) / 12.0,
        ),
        (
            "J_yy (kg m^2)",
            inv.inertia_cm[1][1],
            m * (a * a + t * t) / 12.0,
        ),
        (
            "J_zz (kg m^2)",
            inv.inertia_cm[2][2],
            m * (a * a + b * b) / 12.0,
        ),
    ];
    println!("invariant        reduced       closed form   relative error");
    for (name, got, want) in rows {
        println!(
            "{name:<14} {got:>12.6}  {want:>12.6}   {:.1e}",
            (got - want).abs() / want
        );
    }

    let path = out.join("panel.modal");
    codec::write(&path, &r.body)?;
    let back = codec::read(&path)?;
    assert_eq!(back, r.body, "the .modal file reads back as written");
    println!("wrote {}", path.display());
    Ok(())
}
