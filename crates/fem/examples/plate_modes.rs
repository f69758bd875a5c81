//! The lowest modes of a simply supported steel plate, against Kirchhoff plate theory.
//!
//! `cargo run -p flexmb-fem --example plate_modes [NX NY]`
//!
//! The plate is 1 m x 0.8 m x 10 mm, meshed with `NX` x `NY` MITC4 shells (default
//! 40 x 32). The reference is the Navier solution of the thin (Kirchhoff) plate,
//! `omega_mn = pi^2 (m^2/a^2 + n^2/b^2) sqrt(D / rho t)` (Leissa, *Vibration of Plates*,
//! NASA SP-160, 1969, 4.1). The error column is the mesh error (bilinear elements
//! converge from above) together with the small shear-deformation effect (h/a = 0.01)
//! that Kirchhoff theory leaves out.

use fem::analysis::modal_analysis;
use fem::eigen::EigenOptions;
use fem::mesh::rect::Rect;
use fem::model::FixSpec;
use fem::section::SectionSpec;
use fem::Model;
use std::f64::consts::PI;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).map(|s| s.parse::<usize>());
    let nx = args.next().transpose()?.unwrap_or(40);
    let ny = args.next().transpose()?.unwrap_or(32);
    let (a, b, t) = (1.0, 0.8, 0.01);
    let (e, nu, rho) = (2.1e11, 0.3, 7850.0);

    let mesh = Rect {
        lx: a,
        ly: b,
        nx,
        ny,
    }
    .mesh()?;
    let steel = SectionSpec::Isotropic {
        elements: "all".into(),
        e,
        nu,
        density: rho,
        thickness: t,
    };
    let fix = |nodes: &str, dofs: &[u8]| FixSpec {
        nodes: nodes.into(),
        dofs: dofs.to_vec(),
    };
    // Simply supported: w and the rotation about each edge held on the edges; the
    // in-plane DOFs (u, v, drilling) held everywhere, as they decouple from bending.
    let fixes = [
        fix("x0", &[3, 4]),
        fix("x1", &[3, 4]),
        fix("y0", &[3, 5]),
        fix("y1", &[3, 5]),
        fix("all", &[1, 2, 6]),
    ];
    let model = Model::new(mesh, &[steel], &fixes, "plate_modes example".into())?;

    let count = 8;
    let opts = EigenOptions {
        modes: count,
        ..Default::default()
    };
    let result = modal_analysis(&model, &opts)?;
    let sturm = result
        .solution
        .sturm
        .expect("the Sturm check runs by default");

    // Kirchhoff frequencies, lowest first, with their half-wave numbers.
    let d = e * t.powi(3) / (12.0 * (1.0 - nu * nu));
    let mut reference: Vec<(f64, usize, usize)> = (1..=8)
        .flat_map(|m| (1..=8).map(move |n| (m, n)))
        .map(|(m, n)| {
            let k = (m as f64 / a).powi(2) + (n as f64 / b).powi(2);
            (PI / 2.0 * k * (d / (rho * t)).sqrt(), m, n)
        })
        .collect();
    reference.sort_by(|x, y| x.0.total_cmp(&y.0));

    println!(
        "simply supported plate {a} m x {b} m x {} mm, {nx} x {ny} elements, {} free DOFs",
        t * 1e3,
        result.system.k.nrows()
    );
    println!(" mode  (m,n)   FE (Hz)   Kirchhoff (Hz)   error");
    for (i, f) in result.solution.frequencies_hz().iter().enumerate() {
        let (r, m, n) = reference[i];
        println!(
            "{:>5}  ({m},{n})  {f:>9.3}  {r:>14.3}  {:>+7.3}%",
            i + 1,
            100.0 * (f / r - 1.0)
        );
    }
    println!(
        "Sturm check: {} eigenvalues below {:.4e}, {} returned ({}); {:.3} s",
        sturm.below,
        sturm.tau,
        sturm.returned,
        if sturm.ok { "complete" } else { "INCOMPLETE" },
        result.total_s
    );
    Ok(())
}
