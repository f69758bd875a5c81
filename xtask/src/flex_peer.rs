//! Flexible cases run by flexmb and by Exudyn on the same mesh, mass and modes
//! (`cargo xtask bench flex`): each code's error against its own converged run, wall
//! time, and the ratio at equal accuracy.

use crate::bench_flex::{exudyn_python, simulate, T_END};
use crate::util::{write_text, AnyResult};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One run's result: wall time, steps, tip world position, modal coordinates.
/// (wall s, steps, tip position, modal coordinates, peak MiB of the process).
type Outcome = (f64, usize, [f64; 3], Vec<f64>, f64);

/// A case both codes run.
pub(crate) struct PeerCase {
    /// Its folder, holding the modal file, `exudyn_input.json` and the runs.
    pub dir: PathBuf,
    /// The reduced body whose tip is compared (every body of a chain is this one).
    pub body: modes::modal_file::ModalBody,
    /// The compared tip node (mesh numbering) and body (its results columns `NAME.x`, ...).
    pub tip: usize,
    pub compared: String,
    /// The scene for an integrator and a relative tolerance.
    pub scene: fn(&str, f64) -> String,
    /// What the case is, the table's first sentence.
    pub title: String,
}

impl PeerCase {
    /// The case in `dir`, whose `exudyn_input.json` (written already) names the tip node.
    pub fn in_dir(
        dir: &Path,
        body: modes::modal_file::ModalBody,
        compared: &str,
        scene: fn(&str, f64) -> String,
        title: String,
    ) -> AnyResult<Self> {
        let input: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("exudyn_input.json"))?)?;
        let tip = input["tip_node"]
            .as_u64()
            .ok_or("exudyn_input.json: no tip_node")? as usize;
        Ok(Self {
            dir: dir.to_path_buf(),
            body,
            tip,
            compared: compared.to_string(),
            scene,
            title,
        })
    }
}

/// World position of body `name`'s tip node from a results row.
fn tip_position(
    body: &modes::modal_file::ModalBody,
    name: &str,
    tip: usize,
    header: &[&str],
    row: &[f64],
) -> [f64; 3] {
    let col = |c: &str| {
        let column = format!("{name}.{c}");
        row[header.iter().position(|h| *h == column).unwrap()]
    };
    let r = nalgebra::Vector3::new(col("x"), col("y"), col("z"));
    let p = nalgebra::Vector4::new(col("e0"), col("e1"), col("e2"), col("e3"));
    let a = mbd::kinematics::rotation(&p.normalize());
    let nn = body.mesh.nodes.len();
    let mut u = nalgebra::Vector3::from(body.mesh.nodes[tip]);
    for k in 0..body.modes.len() {
        let q = col(&format!("q{}", k + 1));
        for c in 0..3 {
            u[c] += body.mesh.shapes[(k * nn + tip) * 6 + c] * q;
        }
    }
    let x = r + a * u;
    [x[0], x[1], x[2]]
}

/// One case, flexmb against the peer: its table and the ratios at equal accuracy.
pub(crate) fn compare(out: &Path, case: &PeerCase) -> AnyResult<String> {
    let exe = std::env::current_exe()?;
    let (dir, body, tip, name) = (&case.dir, &case.body, case.tip, case.compared.as_str());
    let nmodes = body.modes.len();
    let nn = body.mesh.nodes.len();
    let run_with = |integrator: &str, rtol: f64| -> AnyResult<Outcome> {
        let scene = dir.join(format!("case-{integrator}-{rtol:e}.toml"));
        write_text(&scene, &(case.scene)(integrator, rtol))?;
        let run_dir = dir.join(format!("run-{integrator}-{rtol:e}"));
        let (v, header, last) = simulate(&exe, &scene, &run_dir)?;
        let h: Vec<&str> = header.iter().map(String::as_str).collect();
        let q = (1..=nmodes)
            .map(|k| last[h.iter().position(|c| *c == format!("{name}.q{k}")).unwrap()])
            .collect();
        Ok((
            v["wall_s"].as_f64().unwrap_or(f64::NAN),
            v["steps"].as_u64().unwrap_or(0) as usize,
            tip_position(body, name, tip, &h, &last),
            q,
            v["peak_rss_mib"].as_f64().unwrap_or(f64::NAN),
        ))
    };
    // The tip's elastic deflection (body axes): sum_a Phi_tip,a q_a.
    let deflection = |q: &[f64]| -> [f64; 3] {
        let mut d = [0.0f64; 3];
        for a in 0..nmodes {
            for c in 0..3 {
                d[c] += body.mesh.shapes[(a * nn + tip) * 6 + c] * q[a];
            }
        }
        d
    };
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    eprintln!("reference: flexmb dopri5 rtol 1e-12");
    let ours_ref = run_with("dopri5", 1e-12)?;
    let freqs: Vec<String> = body
        .modes
        .iter()
        .map(|m| format!("{:.1}", m.frequency_hz))
        .collect();
    // Each code against its own converged run (the two models differ slightly: Exudyn's
    // FFRFreducedOrder takes the translational mass only, without the shell's rotary
    // inertia), so accuracy is what the integrator achieves on its own model.
    let mut rows: Vec<(String, String, usize, f64, f64, f64, f64)> = Vec::new();
    let mut ours = Vec::new();
    // DOPRI5 over the whole range; ESDIRK4 (L-stable: its steps are not bounded by the
    // 401 Hz top mode that bounds DOPRI5's, `summary.explicit_step_limit`) where the
    // peer's coarse steps are.
    let settings = [1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10]
        .map(|r| ("dopri5", r))
        .into_iter()
        .chain([1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5].map(|r| ("esdirk4", r)));
    for (integrator, rtol) in settings {
        // Best of three: one short run's wall time is noisy on a shared machine.
        let mut best = run_with(integrator, rtol)?;
        for _ in 0..2 {
            let again = run_with(integrator, rtol)?;
            if again.0 < best.0 {
                best = again;
            }
        }
        let (wall, steps, p, q, peak) = best;
        let (ep, ed) = (
            dist(p, ours_ref.2),
            dist(deflection(&q), deflection(&ours_ref.3)),
        );
        rows.push((
            format!("flexmb {integrator}"),
            format!("rtol {rtol:e}"),
            steps,
            wall,
            ep,
            ed,
            peak,
        ));
        ours.push((ep.max(ed), wall));
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/exudyn_ffrf.py");
    let mut peer = Vec::new();
    let mut notes = String::new();
    match exudyn_python(out) {
        Some(py) => {
            let run_peer = |h: f64| -> AnyResult<(Value, Outcome)> {
                let o = Command::new(&py)
                    .arg(&script)
                    .arg(dir.join("exudyn_input.json"))
                    .arg(h.to_string())
                    .output()?;
                if !o.status.success() {
                    return Err(String::from_utf8_lossy(&o.stderr)
                        .lines()
                        .last()
                        .unwrap_or("failed")
                        .to_string()
                        .into());
                }
                let v: Value = serde_json::from_slice(&o.stdout)?;
                let p = v["tip_position"].as_array().ok_or("no tip_position")?;
                let p = [
                    p[0].as_f64().unwrap(),
                    p[1].as_f64().unwrap(),
                    p[2].as_f64().unwrap(),
                ];
                let q: Vec<f64> = v["modal_coordinates"]
                    .as_array()
                    .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                    .unwrap_or_default();
                let outcome = (
                    v["wall_s"].as_f64().unwrap_or(f64::NAN),
                    v["steps"].as_u64().unwrap_or(0) as usize,
                    p,
                    q,
                    v["peak_rss_mib"].as_f64().unwrap_or(f64::NAN),
                );
                Ok((v, outcome))
            };
            eprintln!("reference: Exudyn h 1e-5");
            match run_peer(1e-5) {
                Ok((v, peer_ref)) => {
                    let version = v["exudyn"].as_str().unwrap_or("").to_string();
                    notes.push_str(&format!(
                        "\nModel difference (the two references): tip position {:.2e} m, tip deflection {:.2e} m of {:.3e} m.\n",
                        dist(peer_ref.2, ours_ref.2),
                        dist(deflection(&peer_ref.3), deflection(&ours_ref.3)),
                        dist(deflection(&ours_ref.3), [0.0; 3])
                    ));
                    for h in [1e-2, 3e-3, 1e-3, 3e-4, 1e-4] {
                        match run_peer(h) {
                            Ok((_, (wall, steps, p, q, peak))) => {
                                let (ep, ed) = (
                                    dist(p, peer_ref.2),
                                    dist(deflection(&q), deflection(&peer_ref.3)),
                                );
                                rows.push((
                                    format!("Exudyn {version} FFRFreducedOrder gen-alpha"),
                                    format!("h {h:e}"),
                                    steps,
                                    wall,
                                    ep,
                                    ed,
                                    peak,
                                ));
                                peer.push((ep.max(ed), wall));
                            }
                            Err(e) => notes.push_str(&format!("\nExudyn at h {h:e} failed: {e}\n")),
                        }
                    }
                }
                Err(e) => notes.push_str(&format!("\nExudyn reference run failed: {e}\n")),
            }
        }
        None => notes.push_str("\nExudyn: not installed (pip failed); no peer column.\n"),
    }
    let mut table = format!(
        "{} Modes per body: {} ({} Hz). Same mesh, mass and modes in both codes. Errors at {T_END} s, each code against its own converged run (flexmb dopri5 rtol 1e-12; Exudyn gen-alpha h 1e-5): the tip node's world position, and the tip's elastic deflection (the modal part, the harder one: the rigid swing dominates the position).\n\n| solver | setting | steps | wall s | tip position error m | tip deflection error m | peak MiB |\n|---|---|---:|---:|---:|---:|---:|\n",
        case.title,
        nmodes,
        freqs.join(", ")
    );
    for (solver, setting, steps, wall, ep, ed, peak) in &rows {
        table.push_str(&format!(
            "| {solver} | {setting} | {steps} | {wall:.4} | {ep:.2e} | {ed:.2e} | {peak:.0} |\n"
        ));
    }
    table.push_str(&notes);
    for (e, w) in &peer {
        match ours.iter().filter(|(oe, _)| oe <= e).min_by(|x, y| x.1.total_cmp(&y.1)) {
            Some((oe, ow)) => table.push_str(&format!("\nExudyn error {e:.1e} (the larger of the two) in {w:.3} s; flexmb reaches {oe:.1e} in {ow:.3} s: {:.1}x {}.", (w / ow).max(ow / w), if w >= ow { "faster" } else { "slower" })),
            None => table.push_str(&format!("\nExudyn error {e:.1e} in {w:.3} s: no flexmb run here is that accurate.")),
        }
    }
    Ok(table)
}
