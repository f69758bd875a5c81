//! `cargo xtask bench flex`: flexible bodies.
//!
//! 1. A flexible pendulum (the fixtures/flexible panel hinged at its root edge, 8
//!    fixed-interface modes, no damping, released horizontal, 1 s) against Exudyn's
//!    `ObjectFFRFreducedOrder` on the same mesh, mass and modes (xtask/bench/exudyn_ffrf.py,
//!    installed with pip if missing): error of the tip node's world position at 1 s
//!    against a flexmb reference at rtol 1e-12, wall time, the ratio at equal accuracy.
//! 2. A deployment-like scene: a rigid main body, 2 rigid yokes, 4 flexible panels of 6
//!    modes on coaxial hinge pairs with RSDAs and spring latches, 10 s, with the explicit
//!    and the implicit integrator.

use crate::flex_peer::PeerCase;
use crate::util::{write_text, AnyResult};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pendulum panel, 1.0 x 0.4 x 0.005 m aluminium, on `nx` x `ny` shells.
fn panel_model(nx: usize, ny: usize) -> String {
    format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = 1.0, ly = 0.4, nx = {nx}, ny = {ny} }}
[[node_set]]
name = "tip"
near = [1.0, 0.2, 0.0]
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = 0.005
"#
    )
}

/// The pendulum cases against the peer: the 10 x 4 panel with 8 modes, and a finer
/// 20 x 8 one with 30 (its top fixed-interface modes in the kHz, where an explicit
/// integrator's steps are bounded by stability, not accuracy).
const CASES: [(usize, usize, usize); 2] = [(10, 4, 8), (20, 8, 30)];

/// The pendulum panel's body file with `n` fixed-interface modes at its root edge.
fn panel_body(n: usize) -> String {
    format!("model = \"panel.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = {n}\n[damping]\nratio = 0.0\n")
}

/// The pendulum panel with `n` modes: `dir/panel.toml`, `panel.body.toml`, `panel.modal`.
pub(crate) fn prepare_panel(dir: &Path, n: usize) -> AnyResult<modes::modal_file::ModalBody> {
    prepare_panel_mesh(dir, (10, 4), n)
}

/// [`prepare_panel`] on a `mesh = (nx, ny)` of shells.
fn prepare_panel_mesh(
    dir: &Path,
    mesh: (usize, usize),
    n: usize,
) -> AnyResult<modes::modal_file::ModalBody> {
    std::fs::create_dir_all(dir)?;
    write_text(&dir.join("panel.toml"), &panel_model(mesh.0, mesh.1))?;
    write_text(&dir.join("panel.body.toml"), &panel_body(n))?;
    let spec = modes::BodySpec::from_file(dir.join("panel.body.toml"))?;
    let body = modes::reduce(&spec)?.body;
    modes::modal_file::codec::write(&dir.join("panel.modal"), &body)?;
    Ok(body)
}

pub(crate) const T_END: f64 = 1.0;

/// The flexible pendulum: the panel on a revolute at its root edge, under gravity.
pub(crate) fn pendulum_scene(rtol: f64) -> String {
    pendulum_scene_with("dopri5", rtol)
}

/// The pendulum cases' run: 1 s with `integrator` (sdirk2 and esdirk4 error-controlled,
/// the structured Jacobian), atol = rtol / 100.
fn pendulum_simulation(integrator: &str, rtol: f64) -> mbd::scene::SimulationSpec {
    mbd::scene::SimulationSpec::new(T_END, T_END)
        .integrator(integrator)
        .adaptive(integrator != "dopri5")
        .max_step(0.05)
        .tolerances(rtol, rtol * 1e-2)
}

/// [`pendulum_scene`] with `integrator` ([`pendulum_simulation`]).
fn pendulum_scene_with(integrator: &str, rtol: f64) -> String {
    use mbd::scene::{BodySpec, JointSpec, Scene};
    let scene = Scene::new(pendulum_simulation(integrator, rtol))
        .gravity([0.0, 0.0, -9.81])
        .body(BodySpec::flexible("panel", "panel.modal", [0.0; 3]))
        .joint(
            JointSpec::new("hinge", "revolute", "ground", "panel")
                .interface2("root")
                .axis([0.0, 1.0, 0.0]),
        );
    toml::to_string(&scene).expect("a scene serialises to TOML")
}

/// Builds the panel's modal file in `dir` and the peer's input `dir/exudyn_input.json`:
/// nodes, the translational block of the FE mass (triplets), the modes' translations,
/// their eigenvalues, the root and tip nodes and the scenario.
fn prepare(dir: &Path, mesh: (usize, usize), n: usize) -> AnyResult<modes::modal_file::ModalBody> {
    let body = prepare_panel_mesh(dir, mesh, n)?;
    let input = peer_input(dir, &body)?;
    write_text(
        &dir.join("exudyn_input.json"),
        &serde_json::to_string(&input)?,
    )?;
    Ok(body)
}

/// The peer's input for the panel `body` reduced in `dir` (module docs of the script).
fn peer_input(dir: &Path, body: &modes::modal_file::ModalBody) -> AnyResult<Value> {
    let model = fem::Model::from_file(dir.join("panel.toml"))?;
    let sys = fem::assembly::assemble(&model);
    // Global DOF of each equation (no fixes: every DOF is an equation).
    let mut global = vec![0usize; sys.dofs.free];
    for (g, e) in sys.dofs.equation.iter().enumerate() {
        if let Some(e) = e {
            global[*e] = g;
        }
    }
    let m = sys.m.as_ref();
    let mut triplets = Vec::new();
    for c in 0..m.ncols() {
        let gc = global[c];
        for (r, v) in m.row_idx_of_col(c).zip(m.val_of_col(c)) {
            let gr = global[r];
            if gr % 6 < 3 && gc % 6 < 3 {
                triplets.push(json!([3 * (gr / 6) + gr % 6, 3 * (gc / 6) + gc % 6, v]));
            }
        }
    }
    let nn = body.mesh.nodes.len();
    let modes_t: Vec<Vec<f64>> = (0..body.modes.len())
        .map(|a| {
            (0..nn)
                .flat_map(|i| (0..3).map(move |q| (i, q)))
                .map(|(i, q)| body.mesh.shapes[(a * nn + i) * 6 + q])
                .collect()
        })
        .collect();
    Ok(json!({
        "nodes": body.mesh.nodes,
        "mass_triplets": triplets,
        "modes": modes_t,
        "eigenvalues": body.modes.iter().map(|m| m.eigenvalue).collect::<Vec<_>>(),
        "root_nodes": model.mesh.node_sets["x0"],
        "tip_node": model.mesh.node_sets["tip"][0],
        "hinge_point": [0.0, 0.2, 0.0],
        "hinge_axis": [0.0, 1.0, 0.0],
        "gravity": [0.0, 0.0, -9.81],
        "end_time": T_END,
    }))
}

pub(crate) fn simulate(
    exe: &Path,
    scene: &Path,
    out: &Path,
) -> AnyResult<(Value, Vec<String>, Vec<f64>)> {
    let o = Command::new(exe)
        .args([
            "simulate",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .output()?;
    if !o.status.success() {
        return Err(String::from_utf8_lossy(&o.stderr).to_string().into());
    }
    let v: Value = serde_json::from_slice(&o.stdout)?;
    let csv = std::fs::read_to_string(out.join("results.csv"))?;
    let header = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let last = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    Ok((v, header, last))
}

/// The peer codes' Python: the project-local virtual environment `target/peers-venv`
/// with `peers/requirements.txt` (Exudyn, numpy, scipy: everything the peer scripts
/// import), created with `python3 -m venv` and pip on first use, the same environment
/// `peers/setup.sh` makes. Nothing is ever installed into the system Python. Returns the
/// environment's interpreter once `import exudyn, numpy, scipy` works in it; otherwise
/// None, with the reason on stderr. (`_out`: the benchmark's output folder, not used: the
/// environment is shared by every benchmark and the cross-code suite.)
pub(crate) fn exudyn_python(_out: &Path) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent()?;
    let requirements = root.join("peers/requirements.txt");
    let venv = root.join("target/peers-venv");
    let py = venv.join("bin/python");
    let imports = |py: &Path| {
        Command::new(py)
            .args(["-c", "import exudyn, numpy, scipy"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if imports(&py) {
        return Some(py);
    }
    if !py.exists() {
        eprintln!(
            "creating the peers' Python environment {} ...",
            venv.display()
        );
        let made = Command::new("python3")
            .arg("-m")
            .arg("venv")
            .arg(&venv)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !made {
            eprintln!(
                "python3 -m venv {} failed (is python3 with its venv module installed?)",
                venv.display()
            );
            return None;
        }
    }
    eprintln!(
        "installing {} into {} with pip ...",
        requirements.display(),
        venv.display()
    );
    let installed = Command::new(&py)
        .args(["-m", "pip", "install", "-q", "-r"])
        .arg(&requirements)
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if installed && imports(&py) {
        return Some(py);
    }
    eprintln!(
        "pip could not install {} into {}: no Exudyn column",
        requirements.display(),
        venv.display()
    );
    None
}

/// One pendulum case against the peer: the panel on `mesh` with `n` modes.
fn pendulum_case(out: &Path, dir: &Path, mesh: (usize, usize), n: usize) -> AnyResult<String> {
    let body = prepare(dir, mesh, n)?;
    let title = format!(
        "Flexible pendulum: aluminium panel 1.0 x 0.4 x 0.005 m ({} x {} MITC4 shells, {} nodes), hinged along its root edge, no damping, released horizontal under gravity, {T_END} s, fixed-interface modes.",
        mesh.0,
        mesh.1,
        body.mesh.nodes.len()
    );
    let case = PeerCase::in_dir(dir, body, "panel", pendulum_scene_with, title)?;
    crate::flex_peer::compare(out, &case)
}

/// The double pendulum's panel: fixed-interface modes with both edges held, and the six
/// constraint modes of the edge the second panel hangs from (`link`; root held):
/// Craig-Bampton at the loaded interface, the paper's choice for a joint that carries
/// force (the root's modes vanish there, as the single pendulum's).
fn chain_panel_body(n: usize) -> String {
    let mut s = format!("model = \"panel.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"link\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = {n}\n[damping]\nratio = 0.0\n");
    for unit in 0..6 {
        let dofs: Vec<&str> = (0..6)
            .map(|k| if k == unit { "\"unit\"" } else { "\"fixed\"" })
            .collect();
        s.push_str(&format!(
            "[[static_mode]]\nkind = \"constraint\"\nlink = [{}]\n",
            dofs.join(", ")
        ));
    }
    s
}

/// Two panels in a chain: `upper` hinged to ground at its root edge, `lower` hinged at
/// its root edge to the upper's free edge (`link`), both about y, released horizontal.
fn double_pendulum_scene(integrator: &str, rtol: f64) -> String {
    use mbd::scene::{BodySpec, JointSpec, Scene};
    let scene = Scene::new(pendulum_simulation(integrator, rtol))
        .gravity([0.0, 0.0, -9.81])
        .body(BodySpec::flexible("upper", "panel.modal", [0.0; 3]))
        .body(BodySpec::flexible("lower", "panel.modal", [1.0, 0.0, 0.0]))
        .joint(
            JointSpec::new("hinge", "revolute", "ground", "upper")
                .interface2("root")
                .axis([0.0, 1.0, 0.0]),
        )
        .joint(
            JointSpec::new("elbow", "revolute", "upper", "lower")
                .interface1("link")
                .interface2("root")
                .axis([0.0, 1.0, 0.0]),
        );
    toml::to_string(&scene).expect("a scene serialises to TOML")
}

/// Fixed-interface modes of the double pendulum's panel (besides its 6 constraint modes).
const DOUBLE_PENDULUM_MODES: usize = 6;

/// The double pendulum against the peer (several flexible bodies, coupled through a
/// joint between two flexible interfaces); the lower panel's tip is compared.
fn double_pendulum_case(out: &Path, dir: &Path) -> AnyResult<String> {
    std::fs::create_dir_all(dir)?;
    write_text(&dir.join("panel.toml"), &panel_model(10, 4))?;
    write_text(
        &dir.join("panel.body.toml"),
        &chain_panel_body(DOUBLE_PENDULUM_MODES),
    )?;
    let spec = modes::BodySpec::from_file(dir.join("panel.body.toml"))?;
    let body = modes::reduce(&spec)?.body;
    modes::modal_file::codec::write(&dir.join("panel.modal"), &body)?;
    let mut input = peer_input(dir, &body)?;
    let model = fem::Model::from_file(dir.join("panel.toml"))?;
    input["bodies"] = json!(2);
    input["link_nodes"] = json!(model.mesh.node_sets["x1"]);
    input["link_offset"] = json!([1.0, 0.0, 0.0]);
    write_text(
        &dir.join("exudyn_input.json"),
        &serde_json::to_string(&input)?,
    )?;
    let title = format!(
        "Flexible double pendulum: two of the panels (10 x 4 shells, {} nodes each), the first hinged along its root edge to ground, the second along its root edge to the first's free edge, no damping, released horizontal, {T_END} s; the lower panel's tip compared; each panel {DOUBLE_PENDULUM_MODES} fixed-interface and 6 constraint modes of the free edge, orthonormalised.",
        body.mesh.nodes.len()
    );
    let case = PeerCase::in_dir(dir, body, "lower", double_pendulum_scene, title)?;
    crate::flex_peer::compare(out, &case)
}

/// The cases of `bench flex` by name (`--cases`), in their order.
const FLEX_CASES: [&str; 4] = ["pendulum", "pendulum-30", "double", "deploy"];

pub fn bench_flex(out: &Path, only: Option<&[String]>) -> AnyResult<()> {
    if let Some(unknown) = only
        .into_iter()
        .flatten()
        .find(|c| !FLEX_CASES.contains(&c.as_str()))
    {
        return Err(format!(
            "bench flex --cases: unknown case \"{unknown}\"; available: {}",
            FLEX_CASES.join(", ")
        )
        .into());
    }
    let wanted = |name: &str| only.is_none_or(|o| o.iter().any(|c| c == name));
    let mut table = String::new();
    for (k, &(nx, ny, modes)) in CASES.iter().enumerate() {
        // The first case keeps its folder (`bench jacobian` and the docs name it).
        let (name, dir) = if k == 0 {
            ("pendulum".to_string(), out.join("flex"))
        } else {
            (
                format!("pendulum-{modes}"),
                out.join(format!("flex-{modes}")),
            )
        };
        if wanted(&name) {
            table.push_str(&pendulum_case(out, &dir, (nx, ny), modes)?);
            table.push_str("\n\n");
        }
    }
    if wanted("double") {
        table.push_str(&double_pendulum_case(out, &out.join("flex-double"))?);
        table.push_str("\n\n");
    }
    if wanted("deploy") {
        table.push_str(&bench_deploy(out)?);
    }
    println!("{table}");
    write_text(&out.join("flex.md"), &table)?;
    Ok(())
}

/// The deployment benchmark's panel: 1.0 m (span, FE x) x 0.8 m (hinge line, FE y),
/// 5 mm aluminium, 10 x 8 quads; hinge interfaces at the root (R1, R2) and tip (R3, R4)
/// edges, 0.1 m from the corners; 6 fixed-interface modes.
const DEPLOY_PANEL: &str = r#"units = "SI"
[mesh]
rect = { lx = 1.0, ly = 0.8, nx = 10, ny = 8 }
[[node_set]]
name = "r1"
near = [0.0, 0.1, 0.0]
[[node_set]]
name = "r2"
near = [0.0, 0.7, 0.0]
[[node_set]]
name = "r3"
near = [1.0, 0.1, 0.0]
[[node_set]]
name = "r4"
near = [1.0, 0.7, 0.0]
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = 0.005
"#;

const DEPLOY_BODY: &str = "model = \"deploy_panel.toml\"\n[[interface]]\nname = \"R1\"\nnodes = \"r1\"\n[[interface]]\nname = \"R2\"\nnodes = \"r2\"\n[[interface]]\nname = \"R3\"\nnodes = \"r3\"\n[[interface]]\nname = \"R4\"\nnodes = \"r4\"\n[normal_modes]\ncount = 6\n";

/// A folded two-wing deployment: main body (rigid, free-floating), per wing a rigid yoke
/// and two flexible panels, each fold a coaxial hinge pair along world x with an RSDA
/// on both hinges and a spring latch on the first. Deployed, the wing lies flat in z = 0
/// along +-y; stowed, the yoke is turned -90 deg about its root hinge and each panel a
/// further +-170 deg about its own (a zig-zag). Deployment angles are measured from the
/// stowed pose. `wings = 1` keeps only the +y wing (the main body then turns).
pub(crate) fn deployment_scene(integrator: &str, end_time: f64, wings: usize) -> String {
    toml::to_string(&deployment(integrator, end_time, wings)).expect("a scene serialises to TOML")
}

/// [`deployment_scene`] as a value (modal paths relative to the panel's folder).
pub(crate) fn deployment(integrator: &str, end_time: f64, wings: usize) -> mbd::scene::Scene {
    use crate::fold::{a3, stow, Pose};
    use mbd::scene::{BodySpec, Scene, SimulationSpec};
    use nalgebra::{Matrix3, Rotation3, Vector3};
    // "sdirk2": fixed 1 ms steps; "sdirk2-adaptive": error-controlled up to 10 ms, at
    // rtol 1e-4 (a second-order method: its steps shrink as sqrt(tol));
    // "esdirk4-adaptive": the fourth-order ESDIRK at the same tolerance.
    let (name, adaptive, h, rtol) = match integrator {
        "sdirk2" => ("sdirk2", false, 1e-3, 1e-6),
        "sdirk2-adaptive" => ("sdirk2", true, 0.01, 1e-4),
        "esdirk4-adaptive" => ("esdirk4", true, 0.01, 1e-4),
        other => (other, false, 0.01, 1e-6),
    };
    let sim = SimulationSpec::new(end_time, 0.01)
        .integrator(name)
        .adaptive(adaptive)
        .tolerances(rtol, rtol * 1e-2)
        .max_step(h);
    let mut s = Scene::new(sim).body(BodySpec::rigid("main", 200.0, [60.0, 50.0, 40.0], [0.0; 3]));
    let fold = [-90.0f64, 170.0, -170.0]; // yoke, panel1, panel2 (deg, about +x)
    let hinge_y = [0.5, 1.0, 2.0]; // deployed hinge lines at y = side * hinge_y
    for side in [1.0f64, -1.0].into_iter().take(wings) {
        let w = if side > 0.0 { "a" } else { "b" };
        let hinges: Vec<_> = (0..3)
            .map(|k| {
                (
                    Vector3::new(0.0, side * hinge_y[k], 0.0),
                    Vector3::x(),
                    side * fold[k].to_radians(),
                )
            })
            .collect();
        let poses = stow(&hinges);
        // The yoke: 0.5 m along y, rigid, centre at deployed y = side * 0.75.
        let yoke = poses[0];
        s = s.body(
            BodySpec::rigid(
                format!("yoke_{w}"),
                4.0,
                [0.1, 0.02, 0.1],
                a3(&yoke.apply(&Vector3::new(0.0, side * 0.75, 0.0))),
            )
            .orientation(Pose::quaternion(&yoke.rot)),
        );
        // Panels: FE x along the span (deployed world side * y), FE y along the hinge
        // (world x from -0.4 to 0.4), FE z completing the frame; FE origin at the root
        // corner (x = -0.4 for side +, mirrored for side -).
        let fe = Matrix3::from_columns(&[side * Vector3::y(), -side * Vector3::x(), Vector3::z()]);
        for (k, pose) in poses.iter().enumerate().skip(1) {
            let origin = Vector3::new(side * 0.4, side * hinge_y[k], 0.0);
            s = s.body(
                BodySpec::flexible(
                    format!("panel{k}_{w}"),
                    "deploy_panel.modal",
                    a3(&pose.apply(&origin)),
                )
                .orientation(Pose::quaternion(
                    &(pose.rot * Rotation3::from_matrix_unchecked(fe)),
                )),
            );
        }
        s = deployment_hinges(s, w, side, &fold, &hinge_y, &poses);
    }
    s
}

/// One wing's hinges: main-yoke at the yoke root, yoke-panel1, panel1-panel2; two per
/// fold at x = +-0.3 (on panels: interfaces R1/R2 at the root, R3/R4 at the tip), each
/// with a strain-energy hinge spring (2 N m at the stowed angle falling to 0.5 N m at the
/// deployed one and beyond, pushing towards deployment), a spring latch on the first.
fn deployment_hinges(
    mut s: mbd::scene::Scene,
    w: &str,
    side: f64,
    fold: &[f64; 3],
    hinge_y: &[f64; 3],
    poses: &[crate::fold::Pose],
) -> mbd::scene::Scene {
    use crate::fold::{a3, Pose};
    use mbd::scene::{ForceSpec, JointSpec, LatchSpec};
    use nalgebra::Vector3;
    for k in 0..3 {
        let d = -fold[k];
        let bodies = [
            "main".to_string(),
            format!("yoke_{w}"),
            format!("panel1_{w}"),
            format!("panel2_{w}"),
        ];
        let inboard = if k == 0 { Pose::IDENTITY } else { poses[k - 1] };
        let axis = inboard.rot * (side * Vector3::x());
        let mut rows = [
            [0.0, 2.0 * d.signum()],
            [d, 0.5 * d.signum()],
            [1.5 * d, 0.5 * d.signum()],
        ];
        rows.sort_by(|a, b| a[0].total_cmp(&b[0]));
        for (h, xh) in [(0usize, 0.3f64), (1, -0.3)] {
            let p = inboard.apply(&Vector3::new(xh, side * hinge_y[k], 0.0));
            // Panel interfaces: R1 (FE y 0.1) is at world x = +0.3 for side +, so hinge
            // h = 0 uses R1 / R3 on side + and R2 / R4 on side -.
            let (root, tip) = if (side > 0.0) == (h == 0) {
                ("R1", "R3")
            } else {
                ("R2", "R4")
            };
            let name = format!("h{k}{h}_{w}");
            s = s.joint(
                JointSpec::new(
                    name.clone(),
                    "revolute",
                    bodies[k].clone(),
                    bodies[k + 1].clone(),
                )
                .point(a3(&p))
                .axis(a3(&axis))
                .interfaces((k == 2).then_some(tip), (k >= 1).then_some(root)),
            );
            s = s.force(
                ForceSpec::rsda(name, 0.0, 0.05)
                    .name(format!("spring{k}{h}_{w}"))
                    .torque_table(rows.to_vec()),
            );
        }
        s = s.latch(LatchSpec::spring(format!("h{k}0_{w}"), d, 2e3, 5.0));
    }
    s
}

/// Writes the deployment panel's model, body file and `deploy_panel.modal` into `dir`.
pub(crate) fn prepare_deploy_panel(dir: &Path) -> AnyResult<()> {
    std::fs::create_dir_all(dir)?;
    write_text(&dir.join("deploy_panel.toml"), DEPLOY_PANEL)?;
    write_text(&dir.join("deploy_panel.body.toml"), DEPLOY_BODY)?;
    let spec = modes::BodySpec::from_file(dir.join("deploy_panel.body.toml"))?;
    modes::modal_file::codec::write(&dir.join("deploy_panel.modal"), &modes::reduce(&spec)?.body)?;
    Ok(())
}

/// Runs the deployment-like scene with both integrators.
pub fn bench_deploy(out: &Path) -> AnyResult<String> {
    let exe = std::env::current_exe()?;
    let dir = out.join("deploy");
    prepare_deploy_panel(&dir)?;
    let mut table = String::from("Deployment-like scene: free-floating main body, 2 rigid yokes, 4 flexible panels (1.0 x 0.8 x 0.005 m aluminium, 6 fixed-interface modes each), 6 folds of coaxial hinge pairs (12 revolutes) with 12 RSDAs and 6 spring latches, 10 s.\n\n| integrator | setting | steps | rejected | evaluations | wall s | latch events | redundant equations | max violation | energy balance error |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (integ, setting) in [
        ("dopri5", "rtol 1e-6"),
        ("sdirk2", "h 1e-3"),
        ("sdirk2-adaptive", "rtol 1e-4"),
        ("esdirk4-adaptive", "rtol 1e-4"),
    ] {
        let scene = dir.join(format!("deploy-{integ}.toml"));
        write_text(&scene, &deployment_scene(integ, 10.0, 2))?;
        let (v, header, last) = simulate(&exe, &scene, &dir.join(format!("run-{integ}")))?;
        let col = |n: &str| last[header.iter().position(|h| h == n).unwrap()];
        let e0 = v["energy_initial"].as_f64().unwrap_or(f64::NAN);
        let e1 = col("energy.kinetic") + col("energy.potential") + col("energy.dissipated");
        table.push_str(&format!(
            "| {integ} | {setting} | {} | {} | {} | {:.3} | {} | {} | {:.1e} | {:.2e} |\n",
            v["steps"],
            v["rejected_steps"],
            v["evaluations"],
            v["wall_s"].as_f64().unwrap_or(f64::NAN),
            v["events"].as_array().map_or(0, |e| e.len()),
            v["redundant_constraints"].as_array().map_or(0, |e| e.len()),
            v["max_constraint_violation"].as_f64().unwrap_or(f64::NAN),
            (e1 - e0) / e0.abs().max(1e-30),
        ));
    }
    Ok(table)
}
