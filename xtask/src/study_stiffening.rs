//! `cargo xtask study stiffening`: what geometric stiffening costs in time against what it
//! changes, on Kane, Ryan and Banerjee's spin-up beam (the scene of
//! `crates/mbd/tests/spinup.rs`; reference: Exudyn's geometrically exact beam,
//! `fixtures/spinup_beam/spinup.csv`) and on the rotating cantilever's linearisation
//! (reference: Wright et al. 1982, `fixtures/rotating_beam/README.md`).

use crate::util::{write_text, AnyResult};
use mbd::scene::{BodySpec, EffectsSpec, JointSpec, Scene, SimulationSpec};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

const L: f64 = 10.0;
const EA: f64 = 2.8e7;
const EI: f64 = 1.4e4;
const RHO_A: f64 = 1.2;
const WIDTH: f64 = 0.1;

/// The beam's modal file in `dir` (the strip of the test: 40 x 2 shells, `modes` modes).
fn beam(dir: &Path, modes: usize) -> AnyResult<modal::ModalBody> {
    let t = (12.0 * EI / EA).sqrt();
    let (e, rho) = (EA / (WIDTH * t), RHO_A / (WIDTH * t));
    std::fs::write(dir.join("beam.toml"), format!("units = \"SI\"\n[mesh]\nrect = {{ lx = {L}, ly = {WIDTH}, nx = 40, ny = 2 }}\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = {e:e}\nnu = 0.0\ndensity = {rho:e}\nthickness = {t:e}\n"))?;
    std::fs::write(dir.join("beam.body.toml"), format!("model = \"beam.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = {modes}\n[damping]\nratio = 0.0\n[geometric_stiffness]\nenabled = true\n"))?;
    let r = modes::reduce(&modes::BodySpec::from_file(dir.join("beam.body.toml"))?)?;
    modes::modal_file::codec::write(&dir.join("beam.modal"), &r.body)?;
    Ok(r.body)
}

/// One spin-up to `omega` (rad/s): the tip deflection at the output times, the summary
/// (or the error).
fn spin_up(
    dir: &Path,
    file: &modal::ModalBody,
    end: f64,
    omega: f64,
    on: bool,
) -> (Vec<f64>, Result<mbd::simulate::Summary, String>) {
    let mut sim = SimulationSpec::new(end, 0.05);
    sim.rtol = 1e-7;
    sim.atol = 1e-9;
    let scene = Scene::new(sim)
        .base_dir(dir)
        .effects(EffectsSpec::default().geometric_stiffening(on))
        .body(BodySpec::flexible("beam", "beam.modal", [0.0; 3]))
        .joint(
            JointSpec::new("hub", "revolute", "ground", "beam")
                .interface2("root")
                .axis([0.0, -1.0, 0.0])
                .spin_up(omega.to_degrees(), 15.0),
        );
    let built = match scene.build("spinup") {
        Ok(b) => b,
        Err(e) => return (vec![], Err(e.to_string())),
    };
    let (model, init) = built;
    let cols = mbd::simulate::columns(&model);
    let mesh = &file.mesh;
    let nn = mesh.nodes.len();
    let tip = mesh
        .nodes
        .iter()
        .position(|x| (x[0] - L).abs() < 1e-9 && (x[1] - 0.5 * WIDTH).abs() < 1e-9)
        .expect("tip node");
    let q: Vec<(usize, f64)> = (0..file.modes.len())
        .map(|a| {
            let c = cols
                .iter()
                .position(|c| *c == format!("beam.q{}", a + 1))
                .unwrap();
            (c, mesh.shapes[(a * nn + tip) * 6 + 2])
        })
        .collect();
    let mut v = Vec::new();
    let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
    let s = mbd::simulate::run(&model, &init, &settings, &mut |row| {
        v.push(q.iter().map(|(c, s)| s * row[*c]).sum());
        Ok(())
    });
    (v, s.map_err(|e| e.to_string()))
}

/// The table, data.json and the spin-up rows.
pub fn study(dir: &Path, quick: bool) -> AnyResult<String> {
    let work = std::env::temp_dir().join(format!("flexmb-study-stiffening-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let reference = read_reference()?;
    let end = if quick {
        15.0
    } else {
        reference.last().map_or(30.0, |r| r.0)
    };
    let peak_ref = reference
        .iter()
        .filter(|r| r.0 <= end + 1e-9)
        .fold(0.0f64, |m, r| m.max(r.1.abs()));
    let mut table = format!("Kane, Ryan and Banerjee's spin-up beam (L = 10 m, to 6 rad/s over 15 s; {end} s), DOPRI5 rtol 1e-7, against Exudyn 1.13.6's geometrically exact beam (`fixtures/spinup_beam`, peak tip deflection {peak_ref:.4} m). Error: the largest difference of the tip deflection over the run, relative to the reference's peak. Time: the whole run, and the stiffening's share (`effects_wall_s`, the second solve of the acceleration states included in \"constraints\").\n\n| modes | stiffening | peak tip m | error | steps | evaluations | wall s | flexible-body terms s | constraints s |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|\n");
    let mut rows = Vec::new();
    let mut series = vec![crate::plot::Series {
        label: "Exudyn, geometrically exact".into(),
        points: reference
            .iter()
            .filter(|r| r.0 <= end + 1e-9)
            .copied()
            .collect(),
    }];
    for modes in if quick { vec![4] } else { vec![4, 8] } {
        let file = beam(&work, modes)?;
        for on in [false, true] {
            let t0 = Instant::now();
            let (v, s) = spin_up(&work, &file, end, 6.0, on);
            let wall = t0.elapsed().as_secs_f64();
            let peak = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let err = reference
                .iter()
                .take(v.len())
                .zip(&v)
                .fold(0.0f64, |m, (r, x)| m.max((x - r.1).abs()))
                / peak_ref;
            let (steps, evals, flex, cons, status) = match &s {
                Ok(s) => (
                    s.steps,
                    s.evaluations,
                    s.effects_wall_s
                        .get("flexible bodies")
                        .copied()
                        .unwrap_or(0.0),
                    s.effects_wall_s.get("constraints").copied().unwrap_or(0.0),
                    "completed".to_string(),
                ),
                Err(e) => (0, 0, 0.0, 0.0, e.clone()),
            };
            let label = if on { "on" } else { "off" };
            // The divergent run is drawn while it stays within the plot (twice the peak).
            series.push(crate::plot::Series {
                label: format!("flexmb, {modes} modes, stiffening {label}"),
                points: v
                    .iter()
                    .enumerate()
                    .map(|(i, x)| (0.05 * i as f64, *x))
                    .take_while(|p| p.1.abs() < 2.0 * peak_ref)
                    .collect(),
            });
            let shown_err = if s.is_ok() {
                format!("{err:.2e}")
            } else {
                format!("stopped at row {}: deforms beyond its size", v.len())
            };
            table.push_str(&format!("| {modes} | {label} | {peak:.4} | {shown_err} | {steps} | {evals} | {wall:.3} | {flex:.3} | {cons:.3} |\n"));
            rows.push(json!({"study": "spinup", "modes": modes, "stiffening": on, "peak_tip_m": peak, "error": err, "steps": steps, "evaluations": evals, "wall_s": wall, "flexible_terms_s": flex, "constraints_s": cons, "status": status}));
        }
    }
    table.push_str("\nWithout stiffening the beam diverges once the spin passes its first frequency (3.8 rad/s): the error column says where the run stopped.\n");
    slow_spin(&work, end, &mut table, &mut rows)?;
    crate::plot::lines(
        &dir.join("plot.png"),
        "Spin-up beam: tip deflection in the rotating frame",
        "t [s]",
        "tip deflection [m]",
        &series,
        &[],
    )?;
    write_text(
        &dir.join("data.json"),
        &serde_json::to_string_pretty(&Value::Array(rows))?,
    )?;
    let _ = std::fs::remove_dir_all(&work);
    Ok(table)
}

/// The cost of the effect where both models run: the same beam spun up to 3 rad/s, below
/// its first frequency, with and without stiffening (8 modes).
fn slow_spin(work: &Path, end: f64, table: &mut String, rows: &mut Vec<Value>) -> AnyResult<()> {
    let file = beam(work, 8)?;
    let mut runs = Vec::new();
    for on in [false, true] {
        let t0 = Instant::now();
        let (v, s) = spin_up(work, &file, end, 3.0, on);
        let s = s.map_err(|e| format!("slow spin-up, stiffening {on}: {e}"))?;
        runs.push((v, s, t0.elapsed().as_secs_f64()));
    }
    let peak = runs[1].0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let change = runs[0]
        .0
        .iter()
        .zip(&runs[1].0)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / peak;
    table.push_str(&format!("\nThe cost where both run: the same beam (8 modes) spun up to 3 rad/s over 15 s ({end} s), below its first frequency. Change: the largest difference between the two runs' tip deflection, relative to the stiffened peak ({peak:.4} m).\n\n| stiffening | change | steps | evaluations | wall s | flexible-body terms s | constraints s | wall / off |\n|---|---:|---:|---:|---:|---:|---:|---:|\n"));
    let base = runs[0].2;
    for (k, (_, s, wall)) in runs.iter().enumerate() {
        let on = k == 1;
        let get = |n: &str| s.effects_wall_s.get(n).copied().unwrap_or(0.0);
        let ch = if on {
            format!("{change:.2e}")
        } else {
            "-".into()
        };
        table.push_str(&format!(
            "| {} | {ch} | {} | {} | {wall:.3} | {:.3} | {:.3} | {:.2} |\n",
            if on { "on" } else { "off" },
            s.steps,
            s.evaluations,
            get("flexible bodies"),
            get("constraints"),
            wall / base
        ));
        rows.push(json!({"study": "slow_spin", "stiffening": on, "change": if on { change } else { 0.0 }, "steps": s.steps, "evaluations": s.evaluations, "wall_s": wall, "status": "completed"}));
    }
    Ok(())
}

/// `(t, tip_v)` of the stored reference.
fn read_reference() -> AnyResult<Vec<(f64, f64)>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/spinup_beam/spinup.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (i, l) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.starts_with('t'))
    {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}:{}: {e}", path.display(), i + 1))?;
        if v.len() < 3 {
            return Err(format!("{}:{}: expected t,theta,tip_v", path.display(), i + 1).into());
        }
        out.push((v[0], v[2]));
    }
    Ok(out)
}
