//! `flexmb modes BODY.toml --out FILE.modal` and `flexmb inspect FILE.modal` (= `cargo
//! xtask modes`, `cargo xtask inspect`; contract in docs/body-file.md and docs/modal-file.md).

use crate::util::{peak_rss_mib, AnyResult};
use clap::Args;
use fem::io::vtk;
use modes::modal_file::codec;
use modes::ModalBody;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct ModesArgs {
    /// Body file (TOML).
    pub body: PathBuf,
    /// The modal body file to write (atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object on stdout and nothing else.
    #[arg(long)]
    pub json: bool,
    /// Write the final mode shapes as VTK into this folder.
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A `.modal` file.
    pub file: PathBuf,
    /// Print one JSON object on stdout and nothing else.
    #[arg(long)]
    pub json: bool,
}

/// The JSON summary shared by `modes --json` and `inspect --json`.
pub fn summary(body: &ModalBody) -> Value {
    let inv = &body.invariants;
    json!({
        "modes": body.modes.iter().map(|m| json!({
            "frequency_hz": m.frequency_hz,
            "origin": m.origin,
            "normal_fraction": m.normal_fraction,
            "damping_ratio": m.damping_ratio,
        })).collect::<Vec<_>>(),
        "dropped": body.dropped.len(),
        "dropped_vectors": body.dropped,
        "rigid_removed": body.rigid_removed,
        "stress_modes": body.stress_modes.as_ref().map(|s| json!({
            "elements": s.elements.len(),
            "values_per_mode": s.row_len(),
        })),
        "geometric_stiffness": body.geometric_stiffness.as_ref().map(|g| json!({
            "states": g.states,
            "support": g.support,
        })),
        "mass": inv.mass,
        "center_of_mass": inv.center_of_mass,
        "inertia": inv.inertia_cm,
        "inertia_origin": inv.inertia_origin,
        "interfaces": body.interfaces.iter().map(|i| json!({
            "name": i.name, "position": i.position, "node": i.node, "spider": i.spider, "members": i.members.len(),
        })).collect::<Vec<_>>(),
        "units": body.units,
        "source": body.source,
        "input_hash": format!("{:016x}", body.input_hash),
        "producer": body.producer,
        "nodes": body.mesh.nodes.len(),
    })
}

pub fn run_modes(a: ModesArgs) -> AnyResult<()> {
    let spec = modes::BodySpec::from_file(&a.body)?;
    let r = modes::reduce(&spec)?;
    let t = std::time::Instant::now();
    codec::write(&a.out, &r.body)?;
    let write_s = t.elapsed().as_secs_f64();
    if let Some(dir) = &a.vtk {
        write_vtk(dir, &r.body)?;
    }
    let mut v = summary(&r.body);
    v["orthonormality_error"] = json!(r.orthonormality_error);
    v["stiffness_offdiagonal"] = json!(r.k_offdiagonal);
    v["normal_modes"] = json!(r.normal_count);
    v["static_modes"] = json!(r.static_count);
    v["dofs"] = json!(r.free_dofs);
    let mut timing = serde_json::to_value(&r.timing)?;
    timing["write"] = json!(write_s);
    v["timing_s"] = timing;
    v["peak_rss_mib"] = json!(peak_rss_mib());
    if a.json {
        println!("{}", serde_json::to_string(&v)?);
    } else {
        print_summary(&r.body);
        println!(
            "{} normal + {} static vectors -> {} modes ({} dropped, {} rigid removed); orthonormality error {:.1e}; wrote {}",
            r.normal_count,
            r.static_count,
            r.body.modes.len(),
            r.body.dropped.len(),
            r.body.rigid_removed,
            r.orthonormality_error,
            a.out.display()
        );
    }
    Ok(())
}

pub fn run_inspect(a: InspectArgs) -> AnyResult<()> {
    let body = codec::read(&a.file)?;
    if a.json {
        println!("{}", serde_json::to_string(&summary(&body))?);
    } else {
        println!("{}: {}", a.file.display(), body.source);
        print_summary(&body);
    }
    Ok(())
}

fn print_summary(body: &ModalBody) {
    let inv = &body.invariants;
    println!(
        "units {}, mass {:.6e}, centre of mass {:?}",
        body.units, inv.mass, inv.center_of_mass
    );
    println!("inertia about the centre of mass: {:?}", inv.inertia_cm);
    for i in &body.interfaces {
        println!(
            "interface {:<10} at {:?} ({})",
            i.name,
            i.position,
            i.spider.as_deref().unwrap_or("node")
        );
    }
    println!(
        "{:>5} {:>14} {:>8} {:>9} {:>8}",
        "mode", "frequency Hz", "origin", "normal %", "damping"
    );
    for (k, m) in body.modes.iter().enumerate() {
        println!(
            "{:>5} {:>14.5} {:>8} {:>9.1} {:>8.3}",
            k + 1,
            m.frequency_hz,
            format!("{:?}", m.origin).to_lowercase(),
            100.0 * m.normal_fraction,
            m.damping_ratio
        );
    }
    if !body.dropped.is_empty() {
        println!("dropped as nearly dependent: {}", body.dropped.join(", "));
    }
    match &body.stress_modes {
        Some(s) => println!(
            "stress modes: {} elements, {} values per mode",
            s.elements.len(),
            s.row_len()
        ),
        None => println!("stress modes: none (the body file has no [stress])"),
    }
    match &body.geometric_stiffness {
        Some(g) => println!(
            "geometric stiffness: {} load states ({}), {}",
            g.states.len(),
            g.states.join(" "),
            g.support
        ),
        None => println!(
            "geometric stiffness: none (the body file has no [geometric_stiffness] enabled = true)"
        ),
    }
}

fn write_vtk(dir: &Path, body: &ModalBody) -> AnyResult<()> {
    let mesh = fem::mesh::Mesh {
        nodes: body.mesh.nodes.clone(),
        elements: body
            .mesh
            .elements
            .iter()
            .map(|e| fem::mesh::ShellElement {
                nodes: e.map(|n| n as usize),
            })
            .collect(),
        ..Default::default()
    };
    let n6 = 6 * mesh.nodes.len();
    let mut entries = Vec::new();
    for (a, m) in body.modes.iter().enumerate() {
        let values = &body.mesh.shapes[a * n6..(a + 1) * n6];
        let name = format!("mode_{:03}.vtu", a + 1);
        vtk::write_vtu(
            &dir.join(&name),
            &mesh,
            &[vtk::NodalField {
                name: format!("mode_{:03}_{:.4}Hz", a + 1, m.frequency_hz),
                values,
            }],
        )?;
        entries.push(((a + 1) as f64, name));
    }
    vtk::write_pvd(&dir.join("modes.pvd"), &entries)?;
    Ok(())
}
