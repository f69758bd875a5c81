//! Flexible bodies against outside references: the rigid body of the same mass
//! properties, conservation of momentum and energy, the `fem` static and modal solutions
//! of the same plate, and the rigid limit of a stiff pendulum.

mod common;

use common::{run_scene_at, Run, RunExt};
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-flex-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An aluminium plate 1.0 x 0.4 x `t` m, 10 x 4 quads, with node sets at the root edge
/// (`x0`) and the tip centre; `extra` is appended (fixes, loads).
fn plate_model(t: f64, e: f64, extra: &str) -> String {
    format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = 1.0, ly = 0.4, nx = 10, ny = 4 }}
[[node_set]]
name = "tip"
near = [1.0, 0.2, 0.0]
[[section]]
elements = "all"
kind = "isotropic"
E = {e:e}
nu = 0.3
density = 2700.0
thickness = {t}
{extra}"#
    )
}

/// The cantilever body: fixed-interface normal modes (root and tip held) plus the six
/// tip constraint modes (root held), orthonormalised; `ratio` modal damping.
fn cantilever_body(normal: usize, ratio: f64) -> String {
    let mut s = format!(
        "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"tip\"\n[normal_modes]\ncount = {normal}\n[damping]\nratio = {ratio}\n"
    );
    for k in 0..6 {
        let mut row = ["\"fixed\""; 6];
        row[k] = "\"unit\"";
        s += &format!(
            "[[static_mode]]\nkind = \"constraint\"\ntip = [{}]\n",
            row.join(", ")
        );
    }
    s
}

/// Reduces `body` on `model` in `dir` and writes `name.modal`.
fn make_modal(dir: &Path, name: &str, model: &str, body: &str) -> modes::modal_file::ModalBody {
    std::fs::write(dir.join("plate.toml"), model).unwrap();
    std::fs::write(dir.join(format!("{name}.body.toml")), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join(format!("{name}.body.toml"))).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join(format!("{name}.modal")), &r.body).unwrap();
    r.body
}

#[test]
fn with_every_mode_off_a_flexible_body_is_the_rigid_body_of_its_mass_properties() {
    // Reference: a rigid body given by hand with the file's mass, centre of mass and
    // inertia about it, hung from the same pivot. Tumbling in 3-D under gravity; the FE
    // origin's trajectory and the orientation agree to 1e-12.
    let dir = temp_dir("rigid");
    let file = make_modal(
        &dir,
        "plate",
        &plate_model(0.01, 7e10, ""),
        &cantilever_body(4, 0.01),
    );
    let inv = &file.invariants;
    let c = inv.center_of_mass;
    let j = inv.inertia_cm;
    let sim = "[simulation]\nend_time = 2.0\noutput_step = 0.01\nrtol = 1e-11\natol = 1e-13\n[effects]\ngravity = [0.0, 0.0, -9.81]\n";
    // Both bodies start rotated and spinning; a spherical joint at the plate's root corner.
    let q = "orientation = [0.9, 0.3, -0.2, 0.1]";
    let flex = format!(
        "{sim}[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"plate.modal\"\nmodes = []\nposition = [0.0, 0.0, 0.0]\n{q}\nangular_velocity = [0.3, -1.1, 0.7]\n[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\nbody1 = \"ground\"\nbody2 = \"panel\"\npoint = [0.0, 0.0, 0.0]\n"
    );
    let a = mbd::kinematics::rotation(&nalgebra::Vector4::new(0.9, 0.3, -0.2, 0.1).normalize());
    let cw = a * nalgebra::Vector3::from(c);
    let w = nalgebra::Vector3::new(0.3, -1.1, 0.7);
    let vcm = w.cross(&cw);
    let rigid = format!(
        "{sim}[[body]]\nname = \"panel\"\nmass = {}\ninertia = [{}, {}, {}, {}, {}, {}]\nposition = [{}, {}, {}]\n{q}\nvelocity = [{}, {}, {}]\nangular_velocity = [0.3, -1.1, 0.7]\n[[joint]]\nname = \"pivot\"\nkind = \"spherical\"\nbody1 = \"ground\"\nbody2 = \"panel\"\npoint = [0.0, 0.0, 0.0]\n",
        inv.mass, j[0][0], j[1][1], j[2][2], j[0][1], j[1][2], j[2][0], cw[0], cw[1], cw[2], vcm[0], vcm[1], vcm[2]
    );
    let f = run_scene_at(&flex, &dir.join("flex.toml")).unwrap();
    let r = run_scene_at(&rigid, &dir.join("rigid.toml")).unwrap();
    // The rigid body reports its centre of mass; map to the FE origin r - A c.
    let n = f.rows.len();
    let mut worst = 0.0f64;
    for i in 0..n {
        let p = nalgebra::Vector4::new(
            r.at(i, "panel.e0"),
            r.at(i, "panel.e1"),
            r.at(i, "panel.e2"),
            r.at(i, "panel.e3"),
        );
        let ai = mbd::kinematics::rotation(&p);
        let o = nalgebra::Vector3::new(r.at(i, "panel.x"), r.at(i, "panel.y"), r.at(i, "panel.z"))
            - ai * nalgebra::Vector3::from(c);
        for (k, s) in ["x", "y", "z"].iter().enumerate() {
            worst = worst.max((f.at(i, &format!("panel.{s}")) - o[k]).abs());
        }
        for s in ["e0", "e1", "e2", "e3", "wx", "wy", "wz"] {
            let key = format!("panel.{s}");
            worst = worst.max((f.at(i, &key) - r.at(i, &key)).abs());
        }
        for s in ["fx", "fy", "fz"] {
            let key = format!("pivot.{s}");
            worst = worst.max((f.at(i, &key) - r.at(i, &key)).abs() / (inv.mass * 9.81));
        }
    }
    assert!(
        worst < 1e-12,
        "flexible-with-no-modes vs rigid: {worst:.3e}"
    );
    // And flexibility = false gives the same run with modes listed.
    let off = flex
        .replace("modes = []", "modes = \"all\"")
        .replace("[effects]\n", "[effects]\nflexibility = false\n");
    let o = run_scene_at(&off, &dir.join("off.toml")).unwrap();
    assert_eq!(o.columns, f.columns);
    for i in 0..n {
        for (k, v) in o.rows[i].iter().enumerate() {
            assert_eq!(
                *v, f.rows[i][k],
                "flexibility = false differs from modes = [] in {}",
                o.columns[k]
            );
        }
    }
}

/// A free-free plate (its root edge a rigid spider): the eight lowest elastic
/// free-interface modes, the six rigid ones removed.
fn free_body() -> String {
    "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 14\ninterfaces = \"free\"\nshift = -100.0\n[damping]\nratio = 0.0\n".to_string()
}

#[test]
fn a_free_floating_spinning_vibrating_body_conserves_momentum_and_energy() {
    // Conservation laws: no external force, no damping. Linear and angular momentum
    // (about the W origin, from the body's mass matrix rows) to 1e-9 of their size and
    // energy to 1e-7 over 10 s at rtol 1e-11, with and without second-order coupling
    // (both are consistent truncations of one kinetic energy).
    let dir = temp_dir("free");
    let file = make_modal(&dir, "free", &plate_model(0.004, 7e10, ""), &free_body());
    assert_eq!(file.rigid_removed, 6);
    let n = file.modes.len();
    eprintln!(
        "free plate modes (Hz): {:?}",
        file.modes
            .iter()
            .map(|m| m.frequency_hz)
            .collect::<Vec<_>>()
    );
    let eta: Vec<String> = (0..n)
        .map(|a| {
            format!(
                "{:.6}",
                0.004 * (1.0 + a as f64).recip() * if a % 2 == 0 { 1.0 } else { -1.0 }
            )
        })
        .collect();
    let etad: Vec<String> = (0..n)
        .map(|a| format!("{:.6}", 0.03 * ((a as f64) * 0.7).cos()))
        .collect();
    for second in [true, false] {
        let scene = format!(
            "[simulation]\nend_time = 10.0\noutput_step = 0.05\nrtol = 1e-11\natol = 1e-13\n[effects]\nsecond_order_coupling = {second}\n[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"free.modal\"\nposition = [0.3, -0.2, 0.5]\norientation = [0.9, 0.1, 0.3, -0.2]\nvelocity = [0.1, 0.2, -0.1]\nangular_velocity = [0.4, -0.3, 2.0]\nmodal_coordinates = [{}]\nmodal_velocities = [{}]\n",
            eta.join(", "),
            etad.join(", ")
        );
        let run = run_scene_at(&scene, &dir.join("free.toml")).unwrap();
        let names = [
            "momentum.px",
            "momentum.py",
            "momentum.pz",
            "momentum.hx",
            "momentum.hy",
            "momentum.hz",
        ];
        let first: Vec<f64> = names.iter().map(|c| run.at(0, c)).collect();
        let p_scale = first[..3].iter().map(|x| x * x).sum::<f64>().sqrt();
        let h_scale = first[3..].iter().map(|x| x * x).sum::<f64>().sqrt();
        let e = run.total_energy();
        let (mut dp, mut dh, mut de) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..run.rows.len() {
            for k in 0..3 {
                dp = dp.max((run.at(i, names[k]) - first[k]).abs() / p_scale);
                dh = dh.max((run.at(i, names[3 + k]) - first[3 + k]).abs() / h_scale);
            }
            de = de.max((e[i] - e[0]).abs() / e[0]);
        }
        // The modes really vibrate and the body really turns.
        let q1 = run.col("panel.q1");
        let amp = q1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(amp > 1e-3, "mode 1 amplitude {amp}");
        eprintln!("second_order = {second}: momentum {dp:.2e}, angular momentum {dh:.2e}, energy {de:.2e}, {} steps", run.summary.steps);
        assert!(dp < 1e-9, "linear momentum drift {dp:.3e}");
        assert!(dh < 1e-9, "angular momentum drift {dh:.3e}");
        assert!(de < 1e-7, "energy drift {de:.3e}");
    }
}

const CLAMP: &str = "[[fix]]\nnodes = \"x0\"\ndofs = [1, 2, 3, 4, 5, 6]\n";

/// The `fem` static solution of the clamped plate with `load` appended; the tip node's
/// six displacements.
fn fem_tip_static(dir: &Path, load: &str) -> [f64; 6] {
    let path = dir.join("fem-static.toml");
    std::fs::write(&path, plate_model(0.01, 7e10, &format!("{CLAMP}{load}"))).unwrap();
    let model = fem::Model::from_file(&path).unwrap();
    let tip = model.mesh.node_sets["tip"][0];
    let u = fem::static_solve::solve_static(&model)
        .unwrap()
        .displacements;
    std::array::from_fn(|k| u[6 * tip + k])
}

/// A cantilever scene: the panel clamped to ground at its root interface by a fixed
/// joint; `extra` adds effects, forces and initial modal state.
fn cantilever_scene(sim: &str, body_extra: &str, extra: &str) -> String {
    format!(
        "{sim}[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"cantilever.modal\"\nposition = [0.0, 0.0, 0.0]\n{body_extra}\n[[joint]]\nname = \"clamp\"\nkind = \"fixed\"\nbody1 = \"ground\"\nbody2 = \"panel\"\ninterface2 = \"root\"\n{extra}"
    )
}

#[test]
fn a_damped_cantilever_settles_to_the_fem_static_deflection() {
    // Reference: fem::static_solve of the same plate clamped at x0. Under a tip force the
    // static (constraint) modes span the load: exact to 1e-8. Under gravity (a distributed
    // load no interface mode spans) 10 modes give the tip deflection within 1%.
    let dir = temp_dir("static");
    let file = make_modal(
        &dir,
        "cantilever",
        &plate_model(0.01, 7e10, ""),
        &cantilever_body(10, 1.0),
    );
    assert_eq!(file.modes.len(), 16);
    // The root is held in every case: no rigid motion in the basis, none removed.
    assert_eq!(file.rigid_removed, 0);
    let sim = "[simulation]\nend_time = 1.5\noutput_step = 0.05\nintegrator = \"sdirk2\"\nmax_step = 1e-3\n";
    // Tip force -50 N z through a force-only TSDA (k = 0) from an anchor below the tip.
    let tsda = "[[force]]\nkind = \"tsda\"\nbody1 = \"ground\"\npoint1 = [1.0, 0.2, -10.0]\nbody2 = \"panel\"\ninterface2 = \"tip\"\nactuator = -50.0\n";
    let run = run_scene_at(
        &cantilever_scene(sim, "damping_ratio = 1.0", tsda),
        &dir.join("tip.toml"),
    )
    .unwrap();
    let reference = fem_tip_static(
        &dir,
        "[[load]]\nnodes = \"tip\"\nforce = [0.0, 0.0, -50.0, 0.0, 0.0, 0.0]\n",
    );
    let last = run.rows.len() - 1;
    let got: Vec<f64> = ["ux", "uy", "uz", "rx", "ry", "rz"]
        .iter()
        .map(|c| run.at(last, &format!("panel.tip.{c}")))
        .collect();
    let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..6 {
        let err = (got[k] - reference[k]).abs() / scale;
        assert!(
            err < 1e-8,
            "tip DOF {k}: {} vs fem {} ({err:.2e})",
            got[k],
            reference[k]
        );
    }
    // The clamp carries the load: reaction on the panel +50 N z, moment about y.
    assert!(
        (run.at(last, "clamp.fz") - 50.0).abs() < 1e-6 * 50.0,
        "clamp fz {}",
        run.at(last, "clamp.fz")
    );
    // Gravity with the 10 lowest modes.
    let g = "[effects]\ngravity = [0.0, 0.0, -9.81]\n";
    let run = run_scene_at(
        &cantilever_scene(
            &format!("{sim}{g}"),
            "damping_ratio = 1.0\nmodes = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]",
            "",
        ),
        &dir.join("gravity.toml"),
    )
    .unwrap();
    let reference = fem_tip_static(
        &dir,
        &format!(
            "[[pressure]]\nelements = \"all\"\nvalue = {}\n",
            -2700.0 * 0.01 * 9.81
        ),
    );
    let uz = run.at(run.rows.len() - 1, "panel.tip.uz");
    let err = (uz - reference[2]).abs() / reference[2].abs();
    eprintln!(
        "gravity: tip uz {uz:.6e} vs fem {:.6e} ({err:.2e})",
        reference[2]
    );
    assert!(
        err < 0.01,
        "gravity tip deflection {uz} vs fem {} ({err:.2e})",
        reference[2]
    );
    // The whole weight goes through the clamp.
    let w = 2700.0 * 0.01 * 0.4 * 9.81;
    assert!((run.at(run.rows.len() - 1, "clamp.fz") - w).abs() < 1e-6 * w);
}

#[test]
fn released_from_a_deformed_shape_the_tip_oscillates_at_the_fem_first_frequency() {
    // Reference: the first frequency of the clamped plate from fem::modal_analysis (the
    // full model, no reduction). The panel starts in its static tip-load shape (a
    // deformed shape, not a mode) and swings freely, no damping; the tip's period is
    // measured over its upward zero crossings.
    let dir = temp_dir("freq");
    let file = make_modal(
        &dir,
        "cantilever",
        &plate_model(0.01, 7e10, ""),
        &cantilever_body(10, 0.0),
    );
    // The static shape of a 50 N tip load in modal coordinates: eta_a = phi_a(tip)^T F / omega_a^2.
    let tip = file.interface("tip").unwrap();
    let eta: Vec<String> = (0..file.modes.len())
        .map(|a| format!("{:e}", tip.rows[a][2] * -50.0 / file.modes[a].eigenvalue))
        .collect();
    // The tip constraint modes reach 190 kHz: the implicit integrator steps over them
    // (SDIRK2's phase error at h = 2e-4 s is (omega h)^2 / 12 = 2e-6 on mode 1).
    let sim = "[simulation]\nend_time = 2.0\noutput_step = 2e-4\nintegrator = \"sdirk2\"\n";
    let run = run_scene_at(
        &cantilever_scene(
            sim,
            &format!("modal_coordinates = [{}]", eta.join(", ")),
            "",
        ),
        &dir.join("freq.toml"),
    )
    .unwrap();
    let t = run.col("time");
    let uz = run.col("panel.tip.uz");
    let mut ups = Vec::new();
    for i in 1..uz.len() {
        if uz[i - 1] < 0.0 && uz[i] >= 0.0 {
            ups.push(t[i - 1] + (t[i] - t[i - 1]) * (-uz[i - 1]) / (uz[i] - uz[i - 1]));
        }
    }
    let f_sim = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
    let path = dir.join("fem-modal.toml");
    std::fs::write(&path, plate_model(0.01, 7e10, CLAMP)).unwrap();
    let model = fem::Model::from_file(&path).unwrap();
    let opts = fem::eigen::EigenOptions {
        modes: 3,
        ..Default::default()
    };
    let lambda = fem::analysis::modal_analysis(&model, &opts)
        .unwrap()
        .solution
        .eigenvalues[0];
    let f_fem = lambda.sqrt() / (2.0 * std::f64::consts::PI);
    let err = (f_sim - f_fem).abs() / f_fem;
    eprintln!(
        "tip frequency {f_sim:.5} Hz vs fem {f_fem:.5} Hz ({err:.2e}), {} periods",
        ups.len() - 1
    );
    assert!(ups.len() > 10);
    assert!(err < 0.005, "tip frequency {f_sim} vs fem {f_fem}");
}

/// A plate hinged along its root edge about y, released horizontal under gravity.
fn pendulum_scene(modal: &str, modes: &str, flexibility: bool) -> String {
    format!(
        "[simulation]\nend_time = 0.8\noutput_step = 0.005\nrtol = 1e-9\natol = 1e-12\n[effects]\ngravity = [0.0, 0.0, -9.81]\nflexibility = {flexibility}\n[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"{modal}\"\nmodes = {modes}\nposition = [0.0, 0.0, 0.0]\n[[joint]]\nname = \"hinge\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"panel\"\ninterface2 = \"root\"\naxis = [0.0, 1.0, 0.0]\n"
    )
}

/// Difference of the hinge reaction force over the run relative to `reference`: the
/// largest (`rms = false`) or the root-mean-square over the output rows.
fn reaction_difference(run: &Run, reference: &Run, rms: bool) -> f64 {
    let (mut scale, mut diff) = (0.0f64, 0.0f64);
    for c in ["hinge.fx", "hinge.fy", "hinge.fz"] {
        let (a, b) = (run.col(c), reference.col(c));
        for i in 0..a.len() {
            if rms {
                scale += b[i] * b[i];
                diff += (a[i] - b[i]).powi(2);
            } else {
                scale = scale.max(b[i].abs());
                diff = diff.max((a[i] - b[i]).abs());
            }
        }
    }
    if rms {
        (diff / scale).sqrt()
    } else {
        diff / scale
    }
}

#[test]
fn a_flexible_pendulum_converges_in_modes_and_tends_to_the_rigid_one_as_e_grows() {
    // References: the run with every mode (convergence in the number of modes), and the
    // rigid pendulum of the same mass properties (the limit E -> infinity).
    let dir = temp_dir("pendulum");
    let body = "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 8\n";
    make_modal(&dir, "soft", &plate_model(0.005, 7e10, ""), body);
    let all = run_scene_at(
        &pendulum_scene("soft.modal", "\"all\"", true),
        &dir.join("all.toml"),
    )
    .unwrap();
    let mut errors = Vec::new();
    for modes in ["[1]", "[1, 2]", "[1, 2, 3, 4]", "[1, 2, 3, 4, 5, 6]"] {
        let run = run_scene_at(
            &pendulum_scene("soft.modal", modes, true),
            &dir.join("m.toml"),
        )
        .unwrap();
        errors.push(reaction_difference(&run, &all, false));
    }
    eprintln!("reaction error against 8 modes with 1, 2, 4, 6 modes: {errors:.3?}");
    // Mode 2 is torsion, which the symmetric swing does not excite: it changes nothing.
    for w in errors.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-6),
            "reaction errors grow as modes are added: {errors:?}"
        );
    }
    assert!(errors[3] < 0.1 * errors[0], "{errors:?}");
    // Stiffer and stiffer panels (same mass): the flexible motion approaches the rigid
    // one, the swing-angle difference falling like 1/E (the deflection). The reactions
    // do not converge pointwise: a panel released undeformed vibrates with a force
    // amplitude k * (g-sag ~ 1/k) that is independent of E, only faster.
    let mut gaps = Vec::new();
    for (k, factor) in [1.0, 10.0, 100.0].iter().enumerate() {
        let name = format!("e{k}");
        make_modal(&dir, &name, &plate_model(0.005, 7e10 * factor, ""), body);
        let flex = run_scene_at(
            &pendulum_scene(&format!("{name}.modal"), "\"all\"", true),
            &dir.join("f.toml"),
        )
        .unwrap();
        let rigid = run_scene_at(
            &pendulum_scene(&format!("{name}.modal"), "\"all\"", false),
            &dir.join("r.toml"),
        )
        .unwrap();
        let (a, b) = (flex.col("hinge.angle"), rigid.col("hinge.angle"));
        gaps.push(
            (0..a.len())
                .map(|i| (a[i] - b[i]).abs())
                .fold(0.0, f64::max),
        );
    }
    eprintln!("flexible vs rigid swing angle difference (deg) for E x 1, 10, 100: {gaps:.3?}");
    assert!(
        gaps[0] > 0.05,
        "the soft panel should swing visibly differently: {gaps:?}"
    );
    assert!(
        gaps[1] < 0.2 * gaps[0] && gaps[2] < 0.2 * gaps[1],
        "{gaps:?}"
    );
}

#[test]
fn bad_flexible_scenes_get_clear_errors() {
    let dir = temp_dir("bad");
    let body = "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 4\n";
    make_modal(&dir, "p", &plate_model(0.005, 7e10, ""), body);
    let err = |scene: &str| -> String {
        match run_scene_at(scene, &dir.join("bad.toml")) {
            Ok(_) => panic!("scene accepted:\n{scene}"),
            Err(e) => e.to_string(),
        }
    };
    let good = pendulum_scene("p.modal", "\"all\"", true);
    // An interface the file lacks: named, with the ones it has.
    let e = err(&good.replace("interface2 = \"root\"", "interface2 = \"R3\""));
    assert!(
        e.contains("\"R3\"") && e.contains("no such interface") && e.contains("root"),
        "{e}"
    );
    // A mode number out of range.
    let e = err(&good.replace("modes = \"all\"", "modes = [1, 7]"));
    assert!(e.contains("mode number 7") && e.contains("1..=4"), "{e}");
    let e = err(&good.replace("modes = \"all\"", "modes = \"some\""));
    assert!(e.contains("modes") && e.contains("\"all\""), "{e}");
    // A .modal file of another format version.
    let mut bytes = std::fs::read(dir.join("p.modal")).unwrap();
    bytes[8..12].copy_from_slice(&7u32.to_le_bytes());
    std::fs::write(dir.join("v7.modal"), &bytes).unwrap();
    let e = err(&good.replace("p.modal", "v7.modal"));
    assert!(
        e.contains("v7.modal") && e.contains("format version 7") && e.contains("body[0]"),
        "{e}"
    );
    // A missing file, an interface on a rigid body, rigid keys on a flexible body.
    let e = err(&good.replace("p.modal", "none.modal"));
    assert!(e.contains("none.modal"), "{e}");
    let e = err(&good.replace("modes = \"all\"", "modes = \"all\"\nmass = 3.0"));
    assert!(e.contains("mass") && e.contains("modal file"), "{e}");
    let e = err(&good.replace(
        "modes = \"all\"",
        "modes = \"all\"\nmodal_coordinates = [0.1]",
    ));
    assert!(e.contains("modal_coordinates") && e.contains("(4)"), "{e}");
    let e = err(&format!("{good}[[body]]\nname = \"box\"\nmass = 1.0\ninertia = [1.0, 1.0, 1.0]\nposition = [0.0, 0.0, 0.0]\n[[joint]]\nname = \"j\"\nkind = \"spherical\"\nbody1 = \"box\"\nbody2 = \"panel\"\ninterface1 = \"root\"\ninterface2 = \"root\"\n"));
    assert!(e.contains("interface1") && e.contains("rigid"), "{e}");
    // A joint point that is not at the interface node.
    let e = err(&good.replace(
        "interface2 = \"root\"",
        "interface2 = \"root\"\npoint = [0.0, 0.3, 0.0]",
    ));
    assert!(
        e.contains("interface2") && e.contains("away from the joint point"),
        "{e}"
    );
}

#[test]
fn every_joint_kind_and_force_element_works_on_a_flexible_body() {
    // Conservation law: with every joint kind at the root interface and a TSDA, a cable,
    // an RSDA with a torque table and a spring latch acting on the panel's interfaces,
    // kinetic + potential + dissipated energy stays constant and the joints hold.
    let dir = temp_dir("kinds");
    make_modal(
        &dir,
        "cantilever",
        &plate_model(0.005, 7e10, ""),
        &cantilever_body(8, 0.02),
    );
    let modes: Vec<String> = (1..=13).map(|k| k.to_string()).collect();
    let forces = "[[force]]\nkind = \"tsda\"\nbody1 = \"ground\"\npoint1 = [1.2, 0.5, -0.3]\nbody2 = \"panel\"\ninterface2 = \"tip\"\nstiffness = 40.0\ndamping = 2.0\nfree_length = 0.3\n[[force]]\nkind = \"cable\"\nbody = \"panel\"\ninterface = \"tip\"\nanchor = [1.0, 0.2, 1.0]\nea = 2000.0\ndamping = 1.0\nlength = 1.1\n";
    let angle = "[[force]]\nkind = \"rsda\"\njoint = \"root\"\nstiffness = 5.0\ndamping = 0.5\ntorque_table = [[-90.0, -3.0], [0.0, 2.0], [90.0, 1.0]]\n[[latch]]\njoint = \"root\"\nangle_deg = 4.0\nstiffness = 500.0\ndamping = 1.0\n";
    for (kind, axes, with_angle) in [
        ("revolute", "axis = [0.0, 1.0, 0.0]", true),
        ("cylindrical", "axis = [0.0, 1.0, 0.0]", true),
        ("translational", "axis = [0.0, 0.0, 1.0]", false),
        ("spherical", "", false),
        (
            "universal",
            "axis = [0.0, 1.0, 0.0]\naxis2 = [1.0, 0.0, 0.0]",
            false,
        ),
        ("fixed", "", false),
    ] {
        let scene = format!(
            "[simulation]\nend_time = 0.6\noutput_step = 0.01\nrtol = 1e-10\natol = 1e-12\n[effects]\ngravity = [0.0, 0.0, -9.81]\n[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"cantilever.modal\"\nmodes = [{}]\nposition = [0.0, 0.0, 0.0]\n[[joint]]\nname = \"root\"\nkind = \"{kind}\"\nbody1 = \"ground\"\nbody2 = \"panel\"\ninterface2 = \"root\"\n{axes}\n{forces}{}",
            modes.join(", "),
            if with_angle { angle } else { "" }
        );
        let run = run_scene_at(&scene, &dir.join(format!("{kind}.toml"))).unwrap();
        let e = run.total_energy();
        let scale = 2700.0 * 0.005 * 0.4 * 9.81 * 1.0;
        let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / scale;
        let moved = run
            .col("panel.tip.uz")
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let dissipated = run.col("energy.dissipated").last().copied().unwrap();
        eprintln!(
            "{kind}: energy drift {drift:.2e}, max violation {:.2e}, tip deformation {moved:.2e}, dissipated {dissipated:.3e}, {} events, {} steps",
            run.summary.max_constraint_violation,
            run.summary.events.len(),
            run.summary.steps
        );
        assert!(drift < 1e-6, "{kind}: energy balance off by {drift:.3e}");
        assert!(run.summary.max_constraint_violation < 1e-6, "{kind}");
        assert!(
            moved > 1e-5 && dissipated > 0.0,
            "{kind}: the panel must deform and dampers work"
        );
        if with_angle {
            assert_eq!(run.summary.events.len(), 1, "{kind}: the latch fires once");
        }
    }
}

#[test]
fn the_mass_matrix_from_invariants_is_the_fe_kinetic_energy() {
    // Independent computation: the kinetic energy 1/2 xdot^T M xdot of the assembled FE
    // mass with every node's velocity from the floating-frame motion,
    // xdot_i = (v_B + w x u_i + Phi_t,i eta_dot, w + Phi_r,i eta_dot), u_i = X_i + Phi_t,i eta.
    // The invariants' M(eta) must give the same number for any state (general values, a
    // deformed body).
    let dir = temp_dir("mass");
    let file = make_modal(&dir, "free", &plate_model(0.004, 7e10, ""), &free_body());
    let n = file.modes.len();
    let model = fem::Model::from_file(dir.join("plate.toml")).unwrap();
    let sys = fem::assembly::assemble(&model);
    let nn = file.mesh.nodes.len();
    let shape = |a: usize, i: usize, q: usize| file.mesh.shapes[(a * nn + i) * 6 + q];
    let eta: Vec<f64> = (0..n).map(|a| 0.01 * (a as f64 + 1.3).sin()).collect();
    let etad: Vec<f64> = (0..n).map(|a| 0.2 * (a as f64 * 0.9 + 0.4).cos()).collect();
    let v_b = nalgebra::Vector3::new(0.3, -0.7, 0.2);
    let w = nalgebra::Vector3::new(1.1, 0.4, -2.3);
    {
        let sel = mbd::flexible::ModeSelection {
            modes: None,
            damping_ratio: None,
            second_order: true,
            geometric_stiffening: false,
        };
        let fb =
            mbd::flexible::FlexibleBody::from_modal("free", 0, 0, &file, &sel, "test").unwrap();
        let t_inv = mbd::flexible::inertia::kinetic_energy(&fb, &eta, &etad, &v_b, &w);
        // Direct: every node's velocity on the FE mass.
        let mut xdot = vec![0.0; 6 * nn];
        for i in 0..nn {
            let mut u = nalgebra::Vector3::from(file.mesh.nodes[i]);
            let mut ut = nalgebra::Vector3::zeros();
            let mut rt = nalgebra::Vector3::zeros();
            for a in 0..n {
                let phi_t = nalgebra::Vector3::new(shape(a, i, 0), shape(a, i, 1), shape(a, i, 2));
                u += phi_t * eta[a];
                ut += phi_t * etad[a];
                rt += nalgebra::Vector3::new(shape(a, i, 3), shape(a, i, 4), shape(a, i, 5))
                    * etad[a];
            }
            let vt = v_b + w.cross(&u) + ut;
            let vr = w + rt;
            xdot[6 * i..6 * i + 3].copy_from_slice(vt.as_slice());
            xdot[6 * i + 3..6 * i + 6].copy_from_slice(vr.as_slice());
        }
        let x: Vec<f64> = sys
            .dofs
            .equation
            .iter()
            .enumerate()
            .filter_map(|(g, e)| e.map(|_| xdot[g]))
            .collect();
        let xm = faer::Mat::<f64>::from_fn(x.len(), 1, |i, _| x[i]);
        let mut mx = faer::Mat::<f64>::zeros(x.len(), 1);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            mx.as_mut(),
            faer::Accum::Replace,
            sys.m.as_ref(),
            xm.as_ref(),
            1.0,
            faer::Par::Seq,
        );
        let t_fe = 0.5 * (0..x.len()).map(|i| x[i] * mx[(i, 0)]).sum::<f64>();
        let err = (t_inv - t_fe).abs() / t_fe;
        assert!(
            err < 1e-12,
            "kinetic energy {t_inv} vs FE {t_fe} ({err:.1e})"
        );
    }
}

/// The hinged panel's planar Lagrange model, derived independently of `mbd`: a flat panel
/// in the body x-y plane turning about the hinge (body y) with out-of-plane bending modes
/// has the kinetic energy
///   T = 1/2 th'^2 (J0 + eta^T G eta) + th' c . eta' + 1/2 eta'^T eta',
///   G_ab = S_ab,xx + S_ab,zz,  c_a = L_r[a]_y,
/// and V = 1/2 eta^T Lambda eta + g (-S_x sin th + cos th l . eta), l_a = L_t[a]_z.
struct PlanarPendulum {
    n: usize,
    lam: Vec<f64>,
    c: Vec<f64>,
    l: Vec<f64>,
    g_ab: nalgebra::DMatrix<f64>,
    j0: f64,
    sx: f64,
    sz: f64,
}

impl PlanarPendulum {
    fn new(file: &modes::modal_file::ModalBody) -> Self {
        let inv = &file.invariants;
        let n = file.modes.len();
        Self {
            n,
            lam: file.modes.iter().map(|m| m.eigenvalue).collect(),
            c: (0..n).map(|a| inv.rotation_coupling[a][1]).collect(),
            l: (0..n).map(|a| inv.participation[a][2]).collect(),
            g_ab: nalgebra::DMatrix::from_fn(n, n, |a, b| {
                inv.mode_mode(0, 0, a, b) + inv.mode_mode(2, 2, a, b)
            }),
            j0: inv.inertia_origin[1][1],
            sx: inv.first_moment[0],
            sz: inv.first_moment[2],
        }
    }

    /// The mass matrix of `[th, eta]` at `eta`.
    fn mass(&self, eta: &[f64]) -> nalgebra::DMatrix<f64> {
        let n = self.n;
        let ge = &self.g_ab * nalgebra::DVector::from_column_slice(eta);
        let mut a = nalgebra::DMatrix::<f64>::zeros(1 + n, 1 + n);
        a[(0, 0)] = self.j0 + ge.dot(&nalgebra::DVector::from_column_slice(eta));
        for k in 0..n {
            a[(0, 1 + k)] = self.c[k];
            a[(1 + k, 0)] = self.c[k];
            a[(1 + k, 1 + k)] = 1.0;
        }
        a
    }

    /// `[th, th', eta, eta']'` under gravity 9.81.
    fn derivative(&self, y: &[f64]) -> Vec<f64> {
        let (n, g) = (self.n, 9.81);
        let (th, thd) = (y[0], y[1]);
        let (eta, etad) = (&y[2..2 + n], &y[2 + n..]);
        let ge = &self.g_ab * nalgebra::DVector::from_column_slice(eta);
        let egd: f64 = (0..n).map(|a| etad[a] * ge[a]).sum();
        let le: f64 = (0..n).map(|a| self.l[a] * eta[a]).sum();
        let mut rhs = nalgebra::DVector::<f64>::zeros(1 + n);
        rhs[0] = -2.0 * thd * egd + g * (th.cos() * self.sx + th.sin() * (self.sz + le));
        for k in 0..n {
            rhs[1 + k] = thd * thd * ge[k] - self.lam[k] * eta[k] - g * th.cos() * self.l[k];
        }
        let x = self.mass(eta).lu().solve(&rhs).unwrap();
        let mut d = vec![thd, x[0]];
        d.extend_from_slice(etad);
        d.extend(x.iter().skip(1));
        d
    }

    /// Released at rest, integrated by classical RK4 at h = 2e-5 s to `t_end`: the state
    /// every 0.05 s.
    fn history(&self, t_end: f64) -> Vec<(f64, Vec<f64>)> {
        let h = 2e-5;
        let mut y = vec![0.0; 2 + 2 * self.n];
        let steps = (t_end / h).round() as usize;
        let mut history = Vec::new();
        for k in 0..steps {
            if k % 2500 == 0 {
                history.push((k as f64 * h, y.clone()));
            }
            let k1 = self.derivative(&y);
            let y2: Vec<f64> = (0..y.len()).map(|i| y[i] + 0.5 * h * k1[i]).collect();
            let k2 = self.derivative(&y2);
            let y3: Vec<f64> = (0..y.len()).map(|i| y[i] + 0.5 * h * k2[i]).collect();
            let k3 = self.derivative(&y3);
            let y4: Vec<f64> = (0..y.len()).map(|i| y[i] + h * k3[i]).collect();
            let k4 = self.derivative(&y4);
            for i in 0..y.len() {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        history.push((t_end, y));
        history
    }
}

/// The hinged panel of the planar tests: 8 fixed-interface modes, undamped.
fn planar_panel(dir: &Path) -> modes::modal_file::ModalBody {
    let body = "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 8\n[damping]\nratio = 0.0\n";
    make_modal(dir, "panel", &plate_model(0.005, 7e10, ""), body)
}

/// Largest deviation of a run's hinge angle (rad) and modal coordinates (over the
/// largest |q1| of the reference) from the planar reference's history.
fn planar_deviation(run: &Run, history: &[(f64, Vec<f64>)], n: usize) -> (f64, f64) {
    let q_scale = history.iter().map(|(_, y)| y[2].abs()).fold(0.0, f64::max);
    assert!(q_scale > 1e-4, "the panel bends ({q_scale:e})");
    let (mut angle, mut modal) = (0.0f64, 0.0f64);
    for (i, (t, yp)) in history.iter().enumerate() {
        assert!((run.at(i, "time") - t).abs() < 1e-12);
        angle = angle.max((run.at(i, "hinge.angle").to_radians() - yp[0]).abs());
        for a in 0..n {
            let q = run.at(i, &format!("panel.q{}", a + 1));
            modal = modal.max((q - yp[2 + a]).abs() / q_scale);
        }
    }
    (angle, modal)
}

#[test]
fn the_flexible_pendulum_follows_the_planar_lagrange_equations() {
    // The planar Lagrange model (`PlanarPendulum`, RK4) against the general 3-D
    // floating-frame model with a revolute joint and DOPRI5: 1e-8 rad in the angle, 1e-6
    // of the largest modal amplitude in every mode.
    let dir = temp_dir("planar");
    let file = planar_panel(&dir);
    let history = PlanarPendulum::new(&file).history(0.5);
    let scene = pendulum_scene("panel.modal", "\"all\"", true).replace(
        "end_time = 0.8\noutput_step = 0.005\nrtol = 1e-9\natol = 1e-12",
        "end_time = 0.5\noutput_step = 0.05\nrtol = 1e-11\natol = 1e-14",
    );
    let run = run_scene_at(&scene, &dir.join("pendulum.toml")).unwrap();
    let (angle, modal) = planar_deviation(&run, &history, file.modes.len());
    assert!(
        angle < 1e-8,
        "angle off the Lagrange model by {angle:e} rad"
    );
    assert!(modal < 1e-6, "modes off the Lagrange model by {modal:e}");
}

#[test]
fn at_loose_tolerances_the_explicit_step_stays_inside_the_highest_modes_stability() {
    // DOPRI5's stability region grazes the imaginary axis up to h omega ~ 0.99 only; the
    // panel's undamped modes, at rtol 1e-2, used to be amplified step after step while
    // the error estimate accepted them (9 kJ gained from rest in 1 s, the panel bent by
    // half a metre). The run bounds the step by the mechanism's highest elastic
    // frequency. Reference for that frequency: the planar model's linearised
    // (stiffness, mass) pencil at rest, diag(0, Lambda) against its mass matrix, an
    // independent derivation; the bound reported is 0.9 * 0.99 / omega_max, within 1e-3
    // (measured 3e-7: the power iteration converges from below).
    let dir = temp_dir("loose");
    let file = planar_panel(&dir);
    let planar = PlanarPendulum::new(&file);
    let n = file.modes.len();
    let mass = planar.mass(&vec![0.0; n]);
    let chol = mass.clone().cholesky().unwrap();
    let linv = chol.l().try_inverse().unwrap();
    let mut k = nalgebra::DMatrix::<f64>::zeros(1 + n, 1 + n);
    for a in 0..n {
        k[(1 + a, 1 + a)] = planar.lam[a];
    }
    let a = &linv * k * linv.transpose();
    let omega = ((&a + a.transpose()) * 0.5)
        .symmetric_eigenvalues()
        .max()
        .sqrt();
    let fixed = planar.lam.iter().cloned().fold(0.0, f64::max).sqrt();
    assert!(
        omega > 1.5 * fixed,
        "the hinge raises the top frequency: {omega} vs {fixed}"
    );
    // And releasing the other five frame DOFs raises it further (constraints only lower
    // the top eigenvalue): the free-floating bound of `FlexibleBody::highest_frequency`.
    let sel = mbd::flexible::ModeSelection::default();
    let free = mbd::flexible::FlexibleBody::from_modal("panel", 0, 0, &file, &sel, "test")
        .unwrap()
        .highest_frequency();
    assert!(
        free > 1.05 * omega,
        "free-floating {free} vs hinged {omega}"
    );
    let expected = 0.9 * mbd::integrate::dopri5::stable_h_omega(0.0) / omega;
    let history = planar.history(1.0);
    // The tolerances of `cargo xtask bench flex`'s loosest row.
    let scene = pendulum_scene("panel.modal", "\"all\"", true).replace(
        "end_time = 0.8\noutput_step = 0.005\nrtol = 1e-9\natol = 1e-12",
        "end_time = 1.0\noutput_step = 0.05\nrtol = 1e-2\natol = 1e-4",
    );
    let run = run_scene_at(&scene, &dir.join("pendulum.toml")).unwrap();
    let h = run.summary.explicit_step_limit;
    assert!(
        (h / expected - 1.0).abs() < 1e-3,
        "step bound {h:e} vs {expected:e}"
    );
    // Now the loose run is a solution at its tolerance: measured 7e-6 rad and 2.3e-3 of
    // the largest modal amplitude (rtol 1e-2); the energy (0 at release) stays at 1e-7 J
    // of the 26 J the swing exchanges.
    let (angle, modal) = planar_deviation(&run, &history, n);
    assert!(
        angle < 1e-3,
        "angle off the Lagrange model by {angle:e} rad"
    );
    assert!(modal < 1e-2, "modes off the Lagrange model by {modal:e}");
    assert!(
        run.summary.energy_final.abs() < 1e-3,
        "{}",
        run.summary.energy_final
    );
}

#[test]
fn the_per_evaluation_fast_paths_equal_the_term_by_term_equations() {
    // The evaluation solves M(eta) through its 6 x 6 frame Schur complement and takes
    // the second-order sums from per-state contractions. Reference: the same equations
    // term by term (inertia(), the loops of add_quadratic_velocity_forces without
    // contractions) and the full (6 + n) mass matrix of mass_matrix(), multiplied back.
    // General values, a deformed and spinning body.
    let dir = temp_dir("fastpaths");
    let file = make_modal(&dir, "free", &plate_model(0.004, 7e10, ""), &free_body());
    let n = file.modes.len();
    let sel = mbd::flexible::ModeSelection {
        modes: None,
        damping_ratio: None,
        second_order: true,
        geometric_stiffening: false,
    };
    let fb = mbd::flexible::FlexibleBody::from_modal("free", 0, 0, &file, &sel, "test").unwrap();
    let eta: Vec<f64> = (0..n)
        .map(|a| 0.02 * (a as f64 * 1.7 + 0.3).sin())
        .collect();
    let etad: Vec<f64> = (0..n).map(|a| 0.5 * (a as f64 * 0.6 + 1.1).cos()).collect();
    let w = nalgebra::Vector3::new(0.7, -1.3, 2.1);
    let mut fw = mbd::flexible::inertia::FlexWork::new(&fb);
    fw.prepare(&fb, &eta, Some(&etad));
    let j_ref = mbd::flexible::inertia::inertia(&fb, &eta);
    assert!(
        (fw.j - j_ref).norm() < 1e-13 * j_ref.norm(),
        "J {} vs {}",
        fw.j,
        j_ref
    );
    let forces = |terms: Option<&mbd::flexible::inertia::ModalContractions>| {
        let (mut qr, mut qw) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
        let mut qe = vec![0.0; n];
        mbd::flexible::inertia::add_quadratic_velocity_forces(
            &fb, &eta, &etad, &w, &fw.s, &fw.j, terms, &mut qr, &mut qw, &mut qe,
        );
        (qr, qw, qe)
    };
    let (r1, w1, e1) = forces(Some(&fw.terms));
    let (r0, w0, e0) = forces(None);
    let scale = e0.iter().fold(w0.norm(), |m, v| m.max(v.abs()));
    assert!((r1 - r0).norm() <= 1e-12 * r0.norm().max(1e-300));
    assert!((w1 - w0).norm() <= 1e-12 * scale, "{w1} vs {w0}");
    for a in 0..n {
        assert!((e1[a] - e0[a]).abs() <= 1e-12 * scale, "mode {a}");
    }
    // M^-1 b through the Schur complement, times the full M, gives b back.
    assert!(fw.factor(&fb));
    let dim = 6 + n;
    let mut m = vec![0.0; dim * dim];
    mbd::flexible::inertia::mass_matrix(&fb, &eta, &fw.s, &fw.j, &mut m);
    let b: Vec<f64> = (0..dim).map(|i| (i as f64 * 0.37 + 0.2).sin()).collect();
    fw.rhs.copy_from_slice(&b);
    fw.solve_rhs();
    for r in 0..dim {
        let mx: f64 = (0..dim).map(|c| m[c * dim + r] * fw.rhs[c]).sum();
        assert!((mx - b[r]).abs() < 1e-10, "row {r}: {mx} vs {}", b[r]);
    }
}

#[test]
fn a_one_interface_craig_bampton_body_clamped_vibrates_at_the_fem_first_frequency() {
    // A free panel with one rigid-spider interface (the root edge) and craig_bampton =
    // true: its six constraint modes are exactly the rigid motions, and all six must be
    // removed (before, three 0 Hz modes stayed and `simulate` refused the file). Clamped
    // through a `fixed` joint at that interface, the one fixed-interface normal mode is
    // the system's only motion: released undeformed under gravity, the modal coordinate
    // oscillates about the static sag at the first frequency of the FE model clamped at
    // the root ([[fix]], full model, no reduction): 0.1%.
    let dir = temp_dir("cb1");
    let body = "model = \"plate.toml\"\ncraig_bampton = true\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 1\n[damping]\nratio = 0.0\n";
    let file = make_modal(&dir, "cantilever", &plate_model(0.01, 7e10, ""), body);
    assert_eq!(file.rigid_removed, 6);
    assert_eq!(file.modes.len(), 1);
    assert!(file.modes[0].eigenvalue > 0.0);
    let sim = "[simulation]\nend_time = 2.0\noutput_step = 1e-3\n[effects]\ngravity = [0.0, 0.0, -9.81]\n";
    let run = run_scene_at(&cantilever_scene(sim, "", ""), &dir.join("cb1.toml")).unwrap();
    let t = run.col("time");
    let q = run.col("panel.q1");
    let (lo, hi) = q
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(hi - lo > 0.0);
    let q: Vec<f64> = q.iter().map(|v| v - 0.5 * (lo + hi)).collect();
    let mut ups = Vec::new();
    for i in 1..q.len() {
        if q[i - 1] < 0.0 && q[i] >= 0.0 {
            ups.push(t[i - 1] + (t[i] - t[i - 1]) * (-q[i - 1]) / (q[i] - q[i - 1]));
        }
    }
    assert!(ups.len() > 5, "{} upward crossings", ups.len());
    let f_sim = (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0]);
    let path = dir.join("fem-modal.toml");
    std::fs::write(&path, plate_model(0.01, 7e10, CLAMP)).unwrap();
    let model = fem::Model::from_file(&path).unwrap();
    let opts = fem::eigen::EigenOptions {
        modes: 1,
        ..Default::default()
    };
    let lambda = fem::analysis::modal_analysis(&model, &opts)
        .unwrap()
        .solution
        .eigenvalues[0];
    let f_fem = lambda.sqrt() / (2.0 * std::f64::consts::PI);
    let err = (f_sim - f_fem).abs() / f_fem;
    assert!(
        err < 1e-3,
        "clamped frequency {f_sim} Hz vs fem {f_fem} Hz ({err:.1e})"
    );
}

#[test]
fn pin_friction_on_a_flexible_bodys_interface_balances_the_energy() {
    // Reference: conservation of energy. The flexible pendulum with Coulomb friction in
    // its hinge (on the panel's root spider), the normal load the hinge's own reaction:
    // kinetic + potential (gravity and strain) + dissipated (the friction's work) stays
    // its initial value to the integration tolerance, the friction work grows
    // monotonically, and the swing is lower than the frictionless one.
    let dir = temp_dir("flex-friction");
    let body = "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 4\n";
    make_modal(&dir, "soft", &plate_model(0.005, 7e10, ""), body);
    let free = pendulum_scene("soft.modal", "\"all\"", true);
    let with = format!("{free}[[force]]\nkind = \"friction\"\njoint = \"hinge\"\nmu = 0.3\nradius = 0.02\nstiction_velocity = 1e-3\n");
    let runs = [&free, &with].map(|s| run_scene_at(s, &dir.join("f.toml")).unwrap());
    let e = |r: &Run, k: usize| {
        r.col("energy.kinetic")[k] + r.col("energy.potential")[k] + r.col("energy.dissipated")[k]
    };
    let r = &runs[1];
    let ke_max = r
        .col("energy.kinetic")
        .iter()
        .fold(0.0f64, |m, v| m.max(*v));
    let d = r.col("energy.dissipated");
    for k in 0..d.len() {
        assert!(
            (e(r, k) - e(r, 0)).abs() < 1e-6 * ke_max,
            "row {k}: {} vs {}",
            e(r, k),
            e(r, 0)
        );
        if k > 0 {
            assert!(
                d[k] >= d[k - 1] - 1e-9 * ke_max,
                "row {k}: dissipation falls"
            );
        }
    }
    assert!(
        d[d.len() - 1] > 1e-3 * ke_max,
        "friction does work: {}",
        d[d.len() - 1]
    );
    // The friction run's kinetic energy at the bottom of the swing is lower.
    let ke_peak = |r: &Run| {
        r.col("energy.kinetic")
            .iter()
            .fold(0.0f64, |m, v| m.max(*v))
    };
    assert!(
        ke_peak(&runs[1]) < ke_peak(&runs[0]),
        "{} vs {}",
        ke_peak(&runs[1]),
        ke_peak(&runs[0])
    );
}

#[test]
fn recovered_stresses_of_a_settled_cantilever_are_fems_static_stresses() {
    // Reference: fem::stress of the full static solve under the same -50 N tip force.
    // The tip constraint modes span the static response (previous tests: 1e-8), stresses
    // are linear in it, so the run's recovered peak von Mises and transverse shear
    // (`[outputs] stress`, from the file's stress modes) equal fem's centroid peaks
    // once the damped cantilever has settled (1e-6: the settling left at 1.5 s), at the
    // same element. The summary's peaks, taken on every step, are at least the rows'.
    let dir = temp_dir("stress");
    let body = format!("{}[stress]\nelements = \"all\"\n", cantilever_body(4, 1.0));
    make_modal(&dir, "cantilever", &plate_model(0.01, 7e10, ""), &body);
    let sim = "[simulation]\nend_time = 1.5\noutput_step = 0.05\nintegrator = \"sdirk2\"\nmax_step = 1e-3\n[outputs]\nstress = [\"panel\"]\n";
    let tsda = "[[force]]\nkind = \"tsda\"\nbody1 = \"ground\"\npoint1 = [1.0, 0.2, -10.0]\nbody2 = \"panel\"\ninterface2 = \"tip\"\nactuator = -50.0\n";
    let run = run_scene_at(
        &cantilever_scene(sim, "damping_ratio = 1.0", tsda),
        &dir.join("s.toml"),
    )
    .unwrap();
    let path = dir.join("fem-static.toml");
    std::fs::write(
        &path,
        plate_model(
            0.01,
            7e10,
            &format!(
                "{CLAMP}[[load]]\nnodes = \"tip\"\nforce = [0.0, 0.0, -50.0, 0.0, 0.0, 0.0]\n"
            ),
        ),
    )
    .unwrap();
    let model = fem::Model::from_file(&path).unwrap();
    let u = fem::static_solve::solve_static(&model)
        .unwrap()
        .displacements;
    let (mut vm, mut vm_e, mut sh) = (0.0f64, 0usize, 0.0f64);
    for e in 0..model.mesh.elements.len() {
        let p = fem::stress::centroid_stress(&model, e, &u);
        if p.peak_von_mises() > vm {
            (vm, vm_e) = (p.peak_von_mises(), e);
        }
        sh = sh.max(p.shear_magnitude());
    }
    let last = run.rows.len() - 1;
    let got = run.at(last, "panel.stress.face_vm");
    assert!(
        (got - vm).abs() < 1e-6 * vm,
        "recovered von Mises {got} vs fem {vm}"
    );
    assert_eq!(run.at(last, "panel.stress.face_elem") as usize, vm_e);
    let got = run.at(last, "panel.stress.core_shear");
    assert!(
        (got - sh).abs() < 1e-6 * sh,
        "recovered shear {got} vs fem {sh}"
    );
    let peak = &run.summary.stress_peaks[0];
    assert_eq!(peak.body, "panel");
    let rows_max = run
        .col("panel.stress.face_vm")
        .iter()
        .fold(0.0f64, |m, v| m.max(*v));
    assert!(
        peak.face_vm >= rows_max && peak.face_time > 0.0,
        "{peak:?} vs rows {rows_max}"
    );
    // A body the scene does not name costs nothing and has no columns; naming a rigid
    // one, or one whose file has no stress modes, is an error naming the key.
    let plain = run_scene_at(
        &cantilever_scene(
            &sim.replace("[outputs]\nstress = [\"panel\"]\n", ""),
            "damping_ratio = 1.0",
            tsda,
        ),
        &dir.join("p.toml"),
    )
    .unwrap();
    assert!(
        plain.columns.iter().all(|c| !c.contains(".stress."))
            && plain.summary.stress_peaks.is_empty()
    );
    let e = run_scene_at(
        &cantilever_scene(
            &sim.replace("[\"panel\"]", "[\"ground\"]"),
            "damping_ratio = 1.0",
            tsda,
        ),
        &dir.join("g.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("outputs.stress") && e.contains("ground"), "{e}");
}
