//! The reduction against independent computations: full FE static and eigen solutions,
//! closed-form rigid-body inertia, and the algebra of orthonormal bases.

use faer::Mat;
use modes::body_file::BodySpec;
use modes::modal_file::codec;
use modes::orthonormalize::Origin;
use modes::{reduce, Reduction};
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-modes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 2 x 1.2 aluminium plate, 16 x 10 quads; `extra` is appended (fixes, loads).
fn plate_model(extra: &str) -> String {
    format!(
        r#"units = "SI"
[mesh]
rect = {{ lx = 2.0, ly = 1.2, nx = 16, ny = 10 }}
[[node_set]]
name = "hinge3"
near = [2.0, 0.24, 0.0]
[[node_set]]
name = "hinge4"
near = [2.0, 0.96, 0.0]
[[node_set]]
name = "tip_strip"
box = [[1.99, 0.45, -1.0], [2.01, 0.75, 1.0]]
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = 0.01
{extra}"#
    )
}

const CLAMPED: &str = "[[fix]]\nnodes = \"x0\"\ndofs = [1, 2, 3, 4, 5, 6]\n";

fn body(dir: &Path, model: &str, body: &str) -> BodySpec {
    std::fs::write(dir.join("plate.toml"), model).unwrap();
    let text = format!("model = \"plate.toml\"\n{body}");
    std::fs::write(dir.join("body.toml"), &text).unwrap();
    BodySpec::from_file(dir.join("body.toml")).unwrap()
}

const INTERFACES: &str = "[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[[interface]]\nname = \"R4\"\nnodes = \"hinge4\"\n";

/// Reduced static response `Phi diag(1/lambda) Phi^T f` on the model's nodal DOFs.
fn reduced_static(r: &Reduction, node: usize, dof: usize) -> Vec<f64> {
    let b = &r.body;
    let nn = b.mesh.nodes.len();
    let p = b.modes.len();
    let shape = |a: usize, g: usize| b.mesh.shapes[a * nn * 6 + g];
    let mut u = vec![0.0; 6 * nn];
    for a in 0..p {
        let coef = shape(a, 6 * node + dof) / b.modes[a].eigenvalue;
        for g in 0..6 * nn {
            u[g] += coef * shape(a, g);
        }
    }
    u
}

#[test]
fn attachment_mode_reproduces_the_full_static_response() {
    // Reference: the full FE static solve of the same model under a unit force at R3
    // (fem::static_solve). The attachment case puts exactly that load on the body, so the
    // reduced model (normal + static modes, orthonormalised) must reproduce it to 1e-10.
    let dir = temp_dir("static");
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("{INTERFACES}[normal_modes]\ncount = 4\n[[static_mode]]\nkind = \"attachment\"\nR3 = [\"free\", \"free\", \"unit\", \"free\", \"free\", \"free\"]\nR4 = [\"free\", \"free\", \"free\", \"free\", \"free\", \"free\"]\n"),
    );
    let r = reduce(&spec).unwrap();
    let mut model = fem::Model::from_toml(&plate_model(CLAMPED), &dir.join("plate.toml")).unwrap();
    let node = model.mesh.node_sets["hinge3"][0];
    model
        .nodal_loads
        .push((node, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]));
    let full = fem::static_solve::solve_static(&model)
        .unwrap()
        .displacements;
    let reduced = reduced_static(&r, node, 2);
    let norm = full.iter().map(|v| v * v).sum::<f64>().sqrt();
    let err = full
        .iter()
        .zip(&reduced)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
        / norm;
    assert!(err <= 1e-10, "reduced static response error {err:e}");
    assert_eq!(r.static_count, 1);
    assert!(r.body.modes.iter().any(|m| m.origin != Origin::Normal));
}

#[test]
fn craig_bampton_frequencies_converge_from_above() {
    // Reference: the full FE modes of the clamped plate with the interfaces free. The
    // Craig-Bampton basis is a Rayleigh-Ritz subspace, so each reduced frequency is an
    // upper bound and the error falls as normal modes are added.
    let dir = temp_dir("cb");
    let model = plate_model(CLAMPED);
    std::fs::write(dir.join("plate.toml"), &model).unwrap();
    let full_model = fem::Model::from_file(dir.join("plate.toml")).unwrap();
    let full = fem::analysis::modal_analysis(
        &full_model,
        &fem::eigen::EigenOptions {
            modes: 6,
            ..Default::default()
        },
    )
    .unwrap();
    let reference: Vec<f64> = full.solution.frequencies_hz();
    let mut previous = f64::INFINITY;
    let mut errors = Vec::new();
    for count in [2usize, 5, 10, 20] {
        let spec = body(
            &dir,
            &model,
            &format!("craig_bampton = true\n{INTERFACES}[normal_modes]\ncount = {count}\n"),
        );
        let r = reduce(&spec).unwrap();
        assert_eq!(r.static_count, 12);
        let f: Vec<f64> = r.body.modes.iter().map(|m| m.frequency_hz).collect();
        let mut worst = 0.0f64;
        for (got, want) in f.iter().zip(&reference) {
            assert!(
                *got >= want * (1.0 - 1e-9),
                "Rayleigh-Ritz bound violated: {got} < {want}"
            );
            worst = worst.max((got - want) / want);
        }
        assert!(
            worst <= previous * (1.0 + 1e-9),
            "error must not grow: {worst} after {previous}"
        );
        previous = worst;
        errors.push((count, worst));
    }
    eprintln!("Craig-Bampton max frequency error (first 6 modes) by normal-mode count: {errors:?}");
    // Measured: 2 modes 146% (the sixth mode is not in the basis yet), 5: 1.9%, 10: 0.32%,
    // 20: 0.018%.
    assert!(
        errors[3].1 < 1e-3 && errors[3].1 < errors[1].1 / 50.0,
        "{errors:?}"
    );
}

#[test]
fn final_basis_is_mass_orthonormal_and_stiffness_diagonal() {
    let dir = temp_dir("ortho");
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("craig_bampton = true\n{INTERFACES}[normal_modes]\ncount = 10\n"),
    );
    let r = reduce(&spec).unwrap();
    assert!(
        r.orthonormality_error < 1e-12,
        "Phi^T M Phi - I: {:e}",
        r.orthonormality_error
    );
    assert!(
        r.k_offdiagonal < 1e-12,
        "offdiag(Phi^T K Phi): {:e}",
        r.k_offdiagonal
    );
    // Independently: the file's mode shapes against the assembled (unconstrained) K and M.
    let model = fem::Model::from_file(dir.join("plate.toml")).unwrap();
    let (_, all) = fem::assembly::assemble_with_unconstrained(&model);
    let n6 = 6 * r.body.mesh.nodes.len();
    let p = r.body.modes.len();
    let phi = Mat::<f64>::from_fn(n6, p, |g, a| r.body.mesh.shapes[a * n6 + g]);
    let (ortho, koff) = modes::orthonormalize::check(&all.k, &all.m, &phi);
    assert!(
        ortho < 1e-12 && koff < 1e-12,
        "assembled check: {ortho:e}, {koff:e}"
    );
    let f: Vec<f64> = r.body.modes.iter().map(|m| m.frequency_hz).collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn invariants_of_a_rectangular_plate_are_closed_form() {
    // Rigid-body inertia of a rectangular plate a x b x t (centre of mass at the centre):
    // m = rho t a b, J = m/12 diag(b^2 + t^2, a^2 + t^2, a^2 + b^2). Bilinear consistent
    // mass integrates x^2 exactly on a rectangular mesh, and the rotary inertia rho t^3/12
    // of the nodal rotations supplies the t^2 terms, so these hold to roundoff (1e-12).
    let dir = temp_dir("inv");
    let spec = body(
        &dir,
        &plate_model(""),
        "[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[normal_modes]\ncount = 3\n",
    );
    let r = reduce(&spec).unwrap();
    let inv = &r.body.invariants;
    let (a, b, t, rho) = (2.0, 1.2, 0.01, 2700.0);
    let m = rho * t * a * b;
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
    assert!(rel(inv.mass, m) < 1e-12, "mass {} vs {m}", inv.mass);
    for (k, want) in [a / 2.0, b / 2.0].iter().enumerate() {
        assert!(
            rel(inv.center_of_mass[k], *want) < 1e-12,
            "c[{k}] {}",
            inv.center_of_mass[k]
        );
    }
    assert!(inv.center_of_mass[2].abs() < 1e-12);
    let j = [
        m * (b * b + t * t) / 12.0,
        m * (a * a + t * t) / 12.0,
        m * (a * a + b * b) / 12.0,
    ];
    for k in 0..3 {
        assert!(
            rel(inv.inertia_cm[k][k], j[k]) < 1e-12,
            "J[{k}][{k}] {} vs {}",
            inv.inertia_cm[k][k],
            j[k]
        );
        for l in 0..3 {
            if k != l {
                assert!(
                    inv.inertia_cm[k][l].abs() < 1e-12 * j[2],
                    "J[{k}][{l}] {}",
                    inv.inertia_cm[k][l]
                );
            }
        }
    }
    // Mode-mode moments: sum_k S^{kk}_ab is the translational part of Phi^T M Phi (<= I).
    let p = inv.modes;
    for a in 0..p {
        let s: f64 = (0..3).map(|k| inv.mode_mode(k, k, a, a)).sum();
        assert!(s > 0.0 && s <= 1.0 + 1e-12, "translational modal mass {s}");
    }
}

#[test]
fn hard_cases_duplicates_adjacent_nodes_many_modes_free_body() {
    let dir = temp_dir("hard");
    // Duplicate and nearly duplicate load cases: dropped and named, no NaN.
    let dup = "[[static_mode]]\nkind = \"constraint\"\nR3 = [\"unit\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"free\"]\n";
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("{INTERFACES}[normal_modes]\ncount = 5\n{dup}{dup}"),
    );
    let r = reduce(&spec).unwrap();
    assert_eq!(r.body.dropped.len(), 1, "{:?}", r.body.dropped);
    assert!(
        r.body.dropped[0].starts_with("static_mode["),
        "{:?}",
        r.body.dropped
    );
    assert!(r.body.mesh.shapes.iter().all(|v| v.is_finite()));
    // Static modes at adjacent nodes (hinge3 and its neighbour) and 200 normal modes.
    let adjacent = "[[node_set]]\nname = \"next\"\nnear = [2.0, 0.36, 0.0]\n";
    let spec = body(
        &dir,
        &plate_model(&format!("{CLAMPED}{adjacent}")),
        "craig_bampton = true\n[[interface]]\nname = \"A\"\nnodes = \"hinge3\"\n[[interface]]\nname = \"B\"\nnodes = \"next\"\n[normal_modes]\ncount = 200\n",
    );
    let r = reduce(&spec).unwrap();
    assert!(r.body.modes.len() + r.body.dropped.len() == 212);
    assert!(
        r.orthonormality_error < 1e-10,
        "{:e}",
        r.orthonormality_error
    );
    assert!(r
        .body
        .modes
        .iter()
        .all(|m| m.frequency_hz.is_finite() && m.frequency_hz > 0.0));
    // A free-free body: Craig-Bampton modes span the rigid motions, which are removed.
    let spec = body(
        &dir,
        &plate_model(""),
        &format!("craig_bampton = true\n{INTERFACES}[normal_modes]\ncount = 8\n"),
    );
    let r = reduce(&spec).unwrap();
    assert_eq!(r.body.rigid_removed, 6);
    assert_eq!(r.body.modes.len(), 8 + 12 - 6);
    assert!(
        r.body.modes[0].frequency_hz > 1.0,
        "first elastic {}",
        r.body.modes[0].frequency_hz
    );
    // Rigid spider over several nodes.
    let spec = body(&dir, &plate_model(CLAMPED), "craig_bampton = true\n[[interface]]\nname = \"S\"\nnodes = \"tip_strip\"\nspider = \"rigid\"\n[normal_modes]\ncount = 4\n");
    let r = reduce(&spec).unwrap();
    assert_eq!(r.body.interfaces[0].members.len(), 3);
    assert_eq!(r.static_count, 6);
}

#[test]
fn inertia_relief_for_a_case_that_leaves_the_body_free() {
    // A free plate with a unit force at R3 and every other interface DOF free: no
    // support at all, so the attachment mode needs inertia relief. Its response must be
    // finite and M-orthogonal to the six rigid-body modes (checked through the
    // invariants: zero participation and rotation coupling). The one vector is only
    // normalised by the orthonormalisation, and it is not rigid, so none is removed.
    let dir = temp_dir("relief");
    let free = "[\"free\", \"free\", \"free\", \"free\", \"free\", \"free\"]";
    let spec = body(
        &dir,
        &plate_model(""),
        &format!("{INTERFACES}[[static_mode]]\nkind = \"attachment\"\nR3 = [\"free\", \"free\", \"unit\", \"free\", \"free\", \"free\"]\nR4 = {free}\n"),
    );
    let r = reduce(&spec).unwrap();
    assert_eq!((r.body.modes.len(), r.body.rigid_removed), (1, 0));
    let inv = &r.body.invariants;
    let scale = inv.mass.sqrt()
        * r.body
            .mesh
            .shapes
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..3 {
        assert!(
            inv.participation[0][k].abs() < 1e-9 * scale,
            "L_t {:?}",
            inv.participation[0]
        );
        assert!(
            inv.rotation_coupling[0][k].abs() < 1e-9 * scale * 2.0,
            "L_r {:?}",
            inv.rotation_coupling[0]
        );
    }
}

#[test]
fn modal_file_round_trip_and_damaged_files() {
    let dir = temp_dir("file");
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("craig_bampton = true\n{INTERFACES}[normal_modes]\ncount = 3\n"),
    );
    let r = reduce(&spec).unwrap();
    let path = dir.join("plate.modal");
    codec::write(&path, &r.body).unwrap();
    assert_eq!(codec::read(&path).unwrap(), r.body);
    let bytes = std::fs::read(&path).unwrap();
    let try_bytes = |b: &[u8]| {
        let p = dir.join("bad.modal");
        std::fs::write(&p, b).unwrap();
        codec::read(&p).unwrap_err().to_string()
    };
    let e = try_bytes(&bytes[..bytes.len() / 2]);
    assert!(e.contains("bad.modal") && e.contains("truncated"), "{e}");
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    assert!(try_bytes(&flipped).contains("checksum"));
    let mut version = bytes.clone();
    version[8] = 9;
    assert!(try_bytes(&version).contains("format version 9"));
    // Files of versions 1 and 2 (before stress modes had a layout, before the geometric
    // stiffness) still read, to the same body: the layout of version 2 is version 3's
    // without its last field (an absent option, one byte), version 1's stress-mode
    // section was always absent and encodes as version 2's.
    assert_eq!(
        (&r.body.stress_modes, &r.body.geometric_stiffness),
        (&None, &None)
    );
    let payload = &bytes[20..bytes.len() - 8];
    assert_eq!(
        payload.last(),
        Some(&0),
        "an absent option is one zero byte"
    );
    let old = &payload[..payload.len() - 1];
    for v in [1u32, 2] {
        let mut file = codec::MAGIC.to_vec();
        file.extend(v.to_le_bytes());
        file.extend((old.len() as u64).to_le_bytes());
        file.extend(old);
        file.extend(modes::modal_file::fnv1a64(&[old]).to_le_bytes());
        let p = dir.join(format!("v{v}.modal"));
        std::fs::write(&p, &file).unwrap();
        assert_eq!(codec::read(&p).unwrap(), r.body);
    }
    assert!(try_bytes(b"hello world, not a modal file").contains("magic"));
    let _ = Mat::<f64>::zeros(1, 1);
}

#[test]
fn bad_body_files_get_clear_errors() {
    let dir = temp_dir("bad");
    std::fs::write(dir.join("plate.toml"), plate_model(CLAMPED)).unwrap();
    let err = |text: &str| -> String {
        let p = dir.join("body.toml");
        std::fs::write(&p, format!("model = \"plate.toml\"\n{text}")).unwrap();
        match BodySpec::from_file(&p) {
            Err(e) => e.to_string(),
            Ok(spec) => reduce(&spec).err().expect("must fail").to_string(),
        }
    };
    let e = err(&format!("{INTERFACES}[[static_mode]]\nkind = \"attachment\"\nR9 = [\"unit\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"free\"]\n"));
    assert!(
        e.contains("static_mode[0].R9") && e.contains("unknown interface"),
        "{e}"
    );
    let e = err("[[interface]]\nname = \"R3\"\nnodes = \"hinge99\"\n[normal_modes]\ncount = 2\n");
    assert!(e.contains("unknown node set \"hinge99\""), "{e}");
    let e = err(&format!("{INTERFACES}[[static_mode]]\nkind = \"attachment\"\nR3 = [\"unit\", \"fixed\", \"fixed\", \"fixed\", \"free\"]\n"));
    assert!(e.contains("expected six entries"), "{e}");
    // A unit on a DOF the model holds: x0 nodes are clamped.
    let e = err("[[interface]]\nname = \"C\"\nnodes = \"x0y0\"\n[[static_mode]]\nkind = \"constraint\"\nC = [\"unit\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"fixed\"]\n");
    assert!(
        e.contains("\"unit\" on DOF 1") && e.contains("[[fix]]"),
        "{e}"
    );
    let e = err("[[interface]]\nname = \"S\"\nnodes = \"tip_strip\"\n[normal_modes]\ncount = 2\n");
    assert!(e.contains("spider = \"rigid\""), "{e}");
    let e = err("[normal_modes]\ncount = 2\nbogus = 1\n");
    assert!(e.contains("bogus"), "{e}");
}

#[test]
fn averaging_spider_adds_no_stiffness_and_moves_as_the_mean() {
    // Reference: the fem modes of the same clamped plate. An RBE3-like spider is a change
    // of variables, so the free-interface modes of the body are the plate's own (1e-9),
    // and the interface node's translation is the mean of its members' (1e-12).
    let dir = temp_dir("rbe3");
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        "[[interface]]\nname = \"S\"\nnodes = \"tip_strip\"\nspider = \"average\"\n[normal_modes]\ncount = 6\ninterfaces = \"free\"\n",
    );
    let r = reduce(&spec).unwrap();
    let model = fem::Model::from_file(dir.join("plate.toml")).unwrap();
    let full = fem::analysis::modal_analysis(
        &model,
        &fem::eigen::EigenOptions {
            modes: 6,
            ..Default::default()
        },
    )
    .unwrap();
    for (a, b) in r.body.modes.iter().zip(full.solution.frequencies_hz()) {
        assert!(
            (a.frequency_hz - b).abs() / b < 1e-9,
            "{} vs {b}",
            a.frequency_hz
        );
    }
    let itf = &r.body.interfaces[0];
    assert_eq!(itf.spider.as_deref(), Some("average"));
    let nn = r.body.mesh.nodes.len();
    for (a, row) in itf.rows.iter().enumerate() {
        for q in 0..3 {
            let mean: f64 = itf
                .members
                .iter()
                .map(|&n| r.body.mesh.shapes[(a * nn + n as usize) * 6 + q])
                .sum::<f64>()
                / itf.members.len() as f64;
            assert!(
                (row[q] - mean).abs()
                    <= 1e-12 * row.iter().fold(1e-30f64, |m, v| m.max(v.abs())) + 1e-15,
                "mode {a} dof {q}: {} vs {mean}",
                row[q]
            );
        }
    }
    // And it carries Craig-Bampton constraint modes like any interface.
    let spec = body(&dir, &plate_model(CLAMPED), "craig_bampton = true\n[[interface]]\nname = \"S\"\nnodes = \"tip_strip\"\nspider = \"average\"\n[normal_modes]\ncount = 4\n");
    let r = reduce(&spec).unwrap();
    assert_eq!(r.static_count, 6);
    assert!(r.orthonormality_error < 1e-12);
}

#[test]
fn interface_rows_are_the_mode_shapes_at_the_interface_node_beside_a_spider() {
    // A single-node interface next to a rigid spider (whose members leave the DOF
    // space): the file's interface rows must be the mode shapes at that node, and its
    // constraint modes must move that node. Reference: the expanded shapes on the mesh.
    let dir = temp_dir("rows");
    let spec = body(
        &dir,
        &plate_model(""),
        "[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[normal_modes]\ncount = 6\n[[static_mode]]\nkind = \"constraint\"\nR3 = [\"fixed\", \"fixed\", \"unit\", \"fixed\", \"fixed\", \"fixed\"]\n",
    );
    let r = reduce(&spec).unwrap();
    let b = &r.body;
    let nn = b.mesh.nodes.len();
    let itf = b.interface("R3").unwrap();
    let node = itf.node.unwrap() as usize;
    // The root is held in every vector: nothing rigid to remove.
    assert_eq!(b.rigid_removed, 0);
    assert_eq!(b.modes.len(), 7);
    let mut moved = 0.0f64;
    for a in 0..b.modes.len() {
        for q in 0..6 {
            let shape = b.mesh.shapes[(a * nn + node) * 6 + q];
            assert!(
                (itf.rows[a][q] - shape).abs() <= 1e-14 * shape.abs().max(1.0),
                "mode {a} dof {q}: row {} vs shape {shape}",
                itf.rows[a][q]
            );
        }
        moved = moved.max(itf.rows[a][2].abs());
    }
    assert!(moved > 0.1, "no mode moves the interface node ({moved})");
}

#[test]
fn an_unorthonormalised_basis_is_written_only_if_it_is_what_mbd_assumes() {
    // `[orthonormalize] enabled = false`: mbd takes unit modal mass and diagonal modal
    // stiffness from the file. Fixed-interface normal modes alone are exactly that (the
    // eigen solver's M-orthonormal vectors) and are written; normal + static modes are
    // not, and must be refused with the field named, never written silently wrong.
    let dir = temp_dir("raw");
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("{INTERFACES}[normal_modes]\ncount = 4\n[orthonormalize]\nenabled = false\n"),
    );
    let r = reduce(&spec).unwrap();
    assert!(r.orthonormality_error < 1e-8 && r.k_offdiagonal < 1e-8);
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("craig_bampton = true\n{INTERFACES}[normal_modes]\ncount = 4\n[orthonormalize]\nenabled = false\n"),
    );
    let e = reduce(&spec)
        .err()
        .expect("a raw CB basis is refused")
        .to_string();
    assert!(
        e.contains("orthonormalize.enabled") && e.contains("unit modal mass"),
        "{e}"
    );
}

#[test]
fn free_interface_modes_of_a_free_body_need_no_shift() {
    // A free plate, free-interface normal modes and no `shift`: the automatic shift gives
    // its six rigid modes, which the orthonormalisation removes (they lie in the span of
    // the rigid fields, and their stiffness is roundoff); the elastic ones are the free
    // plate's, against the full FE eigen solve of the same model (1e-8).
    let dir = temp_dir("freeshift");
    let spec = body(
        &dir,
        &plate_model(""),
        &format!("{INTERFACES}[normal_modes]\ncount = 10\ninterfaces = \"free\"\n"),
    );
    let r = reduce(&spec).unwrap();
    assert_eq!((r.body.rigid_removed, r.body.modes.len()), (6, 4));
    let model = fem::Model::from_toml(&plate_model(""), &dir.join("plate.toml")).unwrap();
    let full = fem::analysis::modal_analysis(
        &model,
        &fem::eigen::EigenOptions {
            modes: 10,
            ..Default::default()
        },
    )
    .unwrap();
    for (m, want) in r.body.modes.iter().zip(&full.solution.eigenvalues[6..]) {
        assert!(
            (m.eigenvalue - want).abs() / want < 1e-8,
            "{} vs {want}",
            m.eigenvalue
        );
    }
}

#[test]
fn stress_modes_recover_fem_static_stresses_of_a_load_the_modes_span() {
    // Reference: fem's own stresses (fem::stress::centroid_stress) of the full static
    // solve under a unit force at R3. The attachment mode spans that response exactly
    // (previous test), and stresses are linear in the displacement, so the stress modes
    // summed with the reduced static coordinates eta_a = phi_a(R3) / lambda_a reproduce
    // every element's centroid stresses (1e-8 of the peak). The file round-trips them,
    // and [stress] elements = SET stores only that set.
    let dir = temp_dir("stress-modes");
    let attachment = "[normal_modes]\ncount = 4\n[[static_mode]]\nkind = \"attachment\"\nR3 = [\"free\", \"free\", \"unit\", \"free\", \"free\", \"free\"]\nR4 = [\"free\", \"free\", \"free\", \"free\", \"free\", \"free\"]\n";
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("{INTERFACES}{attachment}[stress]\nelements = \"all\"\n"),
    );
    let r = reduce(&spec).unwrap();
    let sm = r.body.stress_modes.as_ref().expect("stress modes");
    let mut model = fem::Model::from_toml(&plate_model(CLAMPED), &dir.join("plate.toml")).unwrap();
    let node = model.mesh.node_sets["hinge3"][0];
    model
        .nodal_loads
        .push((node, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]));
    let full = fem::static_solve::solve_static(&model)
        .unwrap()
        .displacements;
    let b = &r.body;
    let nn = b.mesh.nodes.len();
    let eta: Vec<f64> = (0..b.modes.len())
        .map(|a| b.mesh.shapes[(a * nn + node) * 6 + 2] / b.modes[a].eigenvalue)
        .collect();
    let row = sm.row_len();
    let recovered: Vec<f64> = (0..row)
        .map(|j| {
            eta.iter()
                .enumerate()
                .map(|(a, e)| e * sm.values[a * row + j])
                .sum()
        })
        .collect();
    let mut expected = Vec::with_capacity(row);
    for &e in &sm.elements {
        let p = fem::stress::centroid_stress(&model, e as usize, &full);
        for s in &p.surfaces {
            expected.extend([s.s11, s.s22, s.t12]);
        }
        expected.extend(p.transverse_shear);
    }
    assert_eq!(expected.len(), row);
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = recovered
        .iter()
        .zip(&expected)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale;
    assert!(err < 1e-8, "modal stress recovery error {err:e}");
    // The layout: one homogeneous layer, 3 surfaces x 3 + 2 shear values per element.
    assert_eq!(sm.elements.len(), model.mesh.elements.len());
    assert_eq!(row, sm.elements.len() * 11);
    assert_eq!(sm.surface_range(1), 3..6);
    let file = dir.join("s.modal");
    codec::write(&file, &r.body).unwrap();
    assert_eq!(codec::read(&file).unwrap().stress_modes.as_ref(), Some(sm));
    // A set: only its elements (the mesher's element sets: "all" only here, so a
    // missing set is an error naming the key).
    let spec = body(
        &dir,
        &plate_model(CLAMPED),
        &format!("{INTERFACES}{attachment}[stress]\nelements = \"skins\"\n"),
    );
    let Err(e) = reduce(&spec) else {
        panic!("a missing element set is an error")
    };
    let e = e.to_string();
    assert!(e.contains("stress.elements") && e.contains("skins"), "{e}");
}

#[test]
fn stress_modes_converge_for_a_load_the_modes_do_not_span() {
    // Reference: fem's stresses of the full static solve under a uniform pressure on the
    // clamped plate, which no finite set of fixed-interface normal modes spans. The
    // reduced static response eta_a = phi_a^T f / lambda_a with n normal modes recovers
    // the centroid stresses with an error that falls as modes are added (the table is
    // printed; docs/stress-output.md quotes it).
    let dir = temp_dir("stress-converge");
    let pressure = format!("{CLAMPED}[[pressure]]\nelements = \"all\"\nvalue = 1000.0\n");
    let model = fem::Model::from_toml(&plate_model(&pressure), &dir.join("plate.toml")).unwrap();
    let full = fem::static_solve::solve_static(&model)
        .unwrap()
        .displacements;
    let sys = fem::assembly::assemble(&model);
    let f = sys
        .dofs
        .expand(&fem::assembly::load_vector(&model, &sys.dofs));
    let expected: Vec<f64> = (0..model.mesh.elements.len())
        .flat_map(|e| {
            let p = fem::stress::centroid_stress(&model, e, &full);
            let mut v: Vec<f64> = p
                .surfaces
                .iter()
                .flat_map(|s| [s.s11, s.s22, s.t12])
                .collect();
            v.extend(p.transverse_shear);
            v
        })
        .collect();
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut errors = Vec::new();
    for n in [1, 2, 4, 8, 16] {
        let spec = body(
            &dir,
            &plate_model(&pressure),
            &format!("[normal_modes]\ncount = {n}\n[stress]\nelements = \"all\"\n"),
        );
        let r = reduce(&spec).unwrap();
        let (b, sm) = (&r.body, r.body.stress_modes.as_ref().unwrap());
        let nn6 = b.mesh.nodes.len() * 6;
        let row = sm.row_len();
        let eta: Vec<f64> = (0..b.modes.len())
            .map(|a| {
                (0..nn6)
                    .map(|g| b.mesh.shapes[a * nn6 + g] * f[g])
                    .sum::<f64>()
                    / b.modes[a].eigenvalue
            })
            .collect();
        let err = (0..row)
            .map(|j| {
                let rec: f64 = eta
                    .iter()
                    .enumerate()
                    .map(|(a, e)| e * sm.values[a * row + j])
                    .sum();
                (rec - expected[j]).abs()
            })
            .fold(0.0f64, f64::max)
            / scale;
        errors.push((n, err));
    }
    eprintln!("| normal modes | max stress error / peak |\n|---:|---:|");
    for (n, e) in &errors {
        eprintln!("| {n} | {e:.3e} |");
    }
    assert!(errors.last().unwrap().1 < 0.5 * errors[0].1, "{errors:?}");
    assert!(
        errors.windows(2).filter(|w| w[1].1 > w[0].1 * 1.05).count() <= 1,
        "{errors:?}"
    );
}
