//! The spin-up beam of Kane, Ryan and Banerjee ("Dynamics of a cantilever beam attached
//! to a moving base", *J. Guidance* 10, 1987, sec. VI): the linear floating frame without
//! geometric stiffening diverges once the spin passes the first frequency; with the
//! stiffening of `[effects] geometric_stiffening` the tip deflection stays bounded and
//! follows a geometrically exact reference (to 1% of its peak): Exudyn 1.13.6's `ObjectBeamGeometricallyExact2D`
//! (finite rotations, no floating frame, no geometric stiffness), 40 elements,
//! `fixtures/spinup_beam/exudyn_spinup.py`, its output `spinup.csv` stored beside it.
//!
//! The beam, `L = 10 m, EA = 2.8e7 N, EI = 1.4e4 N m^2, rho A = 1.2 kg/m`, is a shell strip
//! with Poisson's ratio 0 (t = sqrt(12 EI / EA), width 0.1 m) turned about an axis in its
//! plane through its root, so that it bends in the plane of rotation as a plate; the hub
//! follows `theta(t) = (Omega/T) [t^2/2 + (T/2 pi)^2 (cos(2 pi t/T) - 1)]` to
//! `Omega = 6 rad/s` at `T = 15 s` (the driver's `spin_up`).

use mbd::scene::{BodySpec, EffectsSpec, JointSpec, Scene, SimulationSpec};
use mbd::simulate::{Settings, Summary};
use std::path::{Path, PathBuf};

const L: f64 = 10.0;
const EA: f64 = 2.8e7;
const EI: f64 = 1.4e4;
const RHO_A: f64 = 1.2;
const WIDTH: f64 = 0.1;
const OMEGA: f64 = 6.0;
const RAMP: f64 = 15.0;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-spinup-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The beam's modal file: the strip clamped at x = 0 (rigid spider), 8 fixed-interface
/// modes, undamped, with the load states' geometric stiffness.
fn beam(dir: &Path) -> modal::ModalBody {
    let t = (12.0 * EI / EA).sqrt();
    let e = EA / (WIDTH * t);
    let rho = RHO_A / (WIDTH * t);
    let plate = format!("units = \"SI\"\n[mesh]\nrect = {{ lx = {L}, ly = {WIDTH}, nx = 40, ny = 2 }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {e:e}\nnu = 0.0\ndensity = {rho:e}\nthickness = {t:e}\n");
    std::fs::write(dir.join("beam.toml"), plate).unwrap();
    let body = "model = \"beam.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 8\n[damping]\nratio = 0.0\n[geometric_stiffness]\nenabled = true\n";
    std::fs::write(dir.join("beam.body.toml"), body).unwrap();
    let spec = modes::BodySpec::from_file(dir.join("beam.body.toml")).unwrap();
    let r = modes::reduce(&spec).unwrap();
    modes::modal_file::codec::write(&dir.join("beam.modal"), &r.body).unwrap();
    r.body
}

/// The tip's deflection over a spin-up to `end`, with or without stiffening, stopped
/// early once `|v|` passes `stop_at`: the output times, `v` at them and the run's
/// summary. The axis is -y, so that the tip moves along +z: `v` is the z displacement of
/// the tip node on the centre line in the beam's axes, `sum_a Phi_a,z(tip) q_a`.
fn spin_up(
    dir: &Path,
    file: &modal::ModalBody,
    end: f64,
    stiffening: bool,
    stop_at: f64,
) -> mbd::Result<(Vec<f64>, Vec<f64>, Summary)> {
    let mut sim = SimulationSpec::new(end, 0.05);
    sim.rtol = 1e-7;
    sim.atol = 1e-9;
    let scene = Scene::new(sim)
        .base_dir(dir)
        .effects(EffectsSpec::default().geometric_stiffening(stiffening))
        .body(BodySpec::flexible("beam", "beam.modal", [0.0; 3]))
        .joint(
            JointSpec::new("hub", "revolute", "ground", "beam")
                .interface2("root")
                .axis([0.0, -1.0, 0.0])
                .spin_up(OMEGA.to_degrees(), RAMP),
        );
    let (model, init) = scene.build("test")?;
    let columns = mbd::simulate::columns(&model);
    let q: Vec<usize> = (1..=file.modes.len())
        .map(|a| {
            let name = format!("beam.q{a}");
            columns
                .iter()
                .position(|c| *c == name)
                .expect("modal column")
        })
        .collect();
    let mesh = &file.mesh;
    let tip = mesh
        .nodes
        .iter()
        .position(|x| (x[0] - L).abs() < 1e-9 && (x[1] - 0.5 * WIDTH).abs() < 1e-9)
        .expect("a tip node on the centre line");
    let nn = mesh.nodes.len();
    let shape: Vec<f64> = (0..q.len())
        .map(|a| mesh.shapes[(a * nn + tip) * 6 + 2])
        .collect();
    let (mut t, mut v) = (Vec::new(), Vec::new());
    let past = std::cell::Cell::new(false);
    let summary = mbd::simulate::run_until(
        &model,
        &init,
        &Settings::from_spec(&scene.simulation),
        &mut |row| {
            let vi: f64 = q.iter().zip(&shape).map(|(&c, s)| s * row[c]).sum();
            past.set(past.get() || vi.abs() > stop_at);
            t.push(row[0]);
            v.push(vi);
            Ok(())
        },
        &|| past.get(),
    )?;
    Ok((t, v, summary))
}

/// The stored reference: `(t, tip_v)` rows of `fixtures/spinup_beam/spinup.csv`.
fn reference() -> Vec<(f64, f64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/spinup_beam/spinup.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], v[2])
        })
        .collect()
}

#[test]
fn without_stiffening_the_spun_up_beam_diverges() {
    // Past the first frequency (3.80 rad/s) the linear floating frame has no restoring
    // stiffness in the plane of rotation: the tip runs away (Kane et al.'s Fig. 7, the
    // "conventional" curve). Its tip passes half the beam's length before 10 s, and the
    // run then stops, once the deflection exceeds the body's size, with the reason and
    // the missing effect named.
    let dir = temp_dir("off");
    let file = beam(&dir);
    let (t, v, summary) = spin_up(&dir, &file, 30.0, false, 0.5 * L).unwrap();
    let peak = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let at = *t.last().unwrap();
    eprintln!("unstiffened: |v| {peak:.3e} m by t = {at}");
    assert!(
        peak > 0.5 * L && at < 10.0 && !summary.completed,
        "{peak} m at {at}"
    );
    let e = spin_up(&dir, &file, 30.0, false, f64::INFINITY)
        .expect_err("the run stops")
        .to_string();
    assert!(
        e.contains("deforms by") && e.contains("geometric_stiffening = true"),
        "{e}"
    );
}

#[test]
fn with_stiffening_the_spun_up_beam_follows_the_geometrically_exact_reference() {
    // Bounded (the reference peaks at 0.57 m, 6% of the length, at t = 7 s) and within
    // 1% of that peak over the whole run, the spin-up and the steady spin after it (the
    // issue asks 5%; measured: 0.1%, 0.6 mm).
    let dir = temp_dir("on");
    let file = beam(&dir);
    let refs = reference();
    let end = refs.last().unwrap().0;
    let (t, v, summary) = spin_up(&dir, &file, end, true, f64::INFINITY).unwrap();
    assert!(summary.completed);
    let peak = refs.iter().fold(0.0f64, |m, r| m.max(r.1.abs()));
    assert!(peak > 0.1 && peak < 1.0, "reference peak {peak}");
    let mut worst = (0.0f64, 0.0);
    for (tr, vr) in &refs {
        let i = t
            .iter()
            .position(|x| (x - tr).abs() < 1e-9)
            .expect("the same output times");
        let err = (v[i] - vr).abs();
        if err > worst.0 {
            worst = (err, *tr);
        }
    }
    let mine = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    eprintln!(
        "stiffened: peak {mine:.4e} m (reference {peak:.4e}), largest difference {:.4e} m at t = {}, {} steps",
        worst.0, worst.1, summary.steps
    );
    assert!(
        worst.0 < 0.01 * peak,
        "largest difference {:.4e} m at t = {} against a peak of {peak:.4e} m",
        worst.0,
        worst.1
    );
}
