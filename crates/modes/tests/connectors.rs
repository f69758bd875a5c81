//! NASTRAN RBE2 and RBE3 elements of a deck become the body's interfaces, their interface
//! node at the element's centre grid (GN, REFGRID), checked against the elements'
//! definitions in the MSC Nastran Quick Reference Guide: an RBE2's dependent grids move
//! rigidly with GN, `u_j = u_GN + theta_GN x (x_j - x_GN)`, `theta_j = theta_GN`; an
//! RBE3's reference grid takes the mean translation of its (equally weighted) grids,
//! carried rigidly from their centroid c, `u_ref = mean(u_j) + theta_ref x (x_ref - c)`.

use modes::body_file::BodySpec;
use modes::reduce;
use std::fmt::Write;
use std::path::PathBuf;

const NX: usize = 8;
const NY: usize = 4;

/// A 0.8 x 0.4 aluminium plate, clamped at x = 0, with `cards` (small-field free format).
fn deck(cards: &str) -> String {
    let mut s = String::from(
        "SOL 103\nCEND\nSPC = 1\nBEGIN BULK\nMAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.004,1,,1\n",
    );
    let id = |i: usize, j: usize| i + j * (NX + 1) + 1;
    for j in 0..=NY {
        for i in 0..=NX {
            let (x, y) = (0.1 * i as f64, 0.1 * j as f64);
            writeln!(s, "GRID,{},,{x:?},{y:?},0.0", id(i, j)).unwrap();
        }
        writeln!(s, "SPC1,1,123456,{}", id(0, j)).unwrap();
    }
    for j in 0..NY {
        for i in 0..NX {
            let n = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            writeln!(
                s,
                "CQUAD4,{},1,{},{},{},{}",
                i + j * NX + 1,
                n[0],
                n[1],
                n[2],
                n[3]
            )
            .unwrap();
        }
    }
    s.push_str(cards);
    s.push_str("ENDDATA\n");
    s
}

/// The tip edge's grids (x = 0.8): 9, 18, 27, 36, 45.
const TIP: &str = "9,18,27,36,45";

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-connectors-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn reduce_deck(name: &str, cards: &str, body: &str) -> modes::Reduction {
    let d = dir(name);
    std::fs::write(d.join("plate.bdf"), deck(cards)).unwrap();
    std::fs::write(
        d.join("body.toml"),
        format!("model = \"plate.bdf\"\n{body}"),
    )
    .unwrap();
    let spec = BodySpec::from_file(d.join("body.toml")).unwrap();
    reduce(&spec).unwrap()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn an_rbe2_is_a_rigid_interface_at_its_gn() {
    // GN 1000 sits 0.05 beyond the tip and 0.02 above the plate: not the centroid of the
    // dependent grids, so a spider about the centroid breaks the relation by theta x d.
    let cards = format!("GRID,1000,,0.85,0.2,0.02\nRBE2,7,1000,123456,{TIP}\n");
    let r = reduce_deck(
        "rbe2",
        &cards,
        "craig_bampton = true\n[normal_modes]\ncount = 4\n",
    );
    let b = &r.body;
    assert_eq!(b.interfaces.len(), 1);
    let itf = &b.interfaces[0];
    assert_eq!(
        (itf.name.as_str(), itf.spider.as_deref()),
        ("rbe2_7", Some("rigid"))
    );
    assert_eq!(r.static_count, 6, "six constraint modes of one interface");
    let nn = b.mesh.nodes.len();
    let centre = itf.position;
    for (a, row) in itf.rows.iter().enumerate() {
        let scale = norm(row);
        for &m in &itf.members {
            let x = b.mesh.nodes[m as usize];
            let d = [0, 1, 2].map(|q| x[q] - centre[q]);
            let th = [row[3], row[4], row[5]];
            let rigid = [
                row[0] + th[1] * d[2] - th[2] * d[1],
                row[1] + th[2] * d[0] - th[0] * d[2],
                row[2] + th[0] * d[1] - th[1] * d[0],
                th[0],
                th[1],
                th[2],
            ];
            for q in 0..6 {
                let u = b.mesh.shapes[(a * nn + m as usize) * 6 + q];
                assert!(
                    (u - rigid[q]).abs() <= 1e-10 * scale,
                    "mode {a} node {m} dof {q}: {u} vs {}",
                    rigid[q]
                );
            }
        }
    }
    // GN's position, in the body frame of the mesh: the members' offsets from it.
    let x9 = b.mesh.nodes[itf.members[0] as usize];
    let off = [0, 1, 2].map(|q| x9[q] - centre[q]);
    for (o, want) in off.iter().zip([0.8 - 0.85, 0.0 - 0.2, -0.02]) {
        assert!((o - want).abs() < 1e-12, "{off:?}");
    }
}

#[test]
fn an_rbe3_averages_about_its_refgrid_and_body_files_can_opt_out() {
    let cards = format!("GRID,1000,,0.85,0.25,0.0\nRBE3,8,,1000,123456,1.,123,{TIP}\n");
    let r = reduce_deck(
        "rbe3",
        &cards,
        "[normal_modes]\ncount = 5\ninterfaces = \"free\"\n",
    );
    let b = &r.body;
    let itf = &b.interfaces[0];
    assert_eq!(
        (itf.name.as_str(), itf.spider.as_deref()),
        ("rbe3_8", Some("average"))
    );
    let nn = b.mesh.nodes.len();
    let nm = itf.members.len() as f64;
    let mut c = [0.0; 3];
    for &m in &itf.members {
        for q in 0..3 {
            c[q] += b.mesh.nodes[m as usize][q] / nm;
        }
    }
    let d = [0, 1, 2].map(|q| itf.position[q] - c[q]);
    assert!(
        (d[0] - 0.05).abs() < 1e-12 && (d[1] - 0.05).abs() < 1e-12,
        "{d:?}"
    );
    for (a, row) in itf.rows.iter().enumerate() {
        let th = [row[3], row[4], row[5]];
        let carry = [
            th[1] * d[2] - th[2] * d[1],
            th[2] * d[0] - th[0] * d[2],
            th[0] * d[1] - th[1] * d[0],
        ];
        for q in 0..3 {
            let mean: f64 = itf
                .members
                .iter()
                .map(|&m| b.mesh.shapes[(a * nn + m as usize) * 6 + q])
                .sum::<f64>()
                / nm;
            let want = mean + carry[q];
            assert!(
                (row[q] - want).abs() <= 1e-10 * norm(row),
                "mode {a} dof {q}: {} vs {want}",
                row[q]
            );
        }
    }
    // Opting out leaves the node set, not an interface; listing it with no spider takes
    // the connector's kind and centre.
    let r = reduce_deck(
        "rbe3-off",
        &cards,
        "model_interfaces = false\n[normal_modes]\ncount = 3\n",
    );
    assert!(r.body.interfaces.is_empty());
    let r = reduce_deck("rbe3-named", &cards, "[[interface]]\nname = \"tip\"\nnodes = \"rbe3_8\"\n[normal_modes]\ncount = 3\ninterfaces = \"free\"\n");
    let named = &r.body.interfaces[0];
    assert_eq!(
        (named.name.as_str(), named.spider.as_deref()),
        ("tip", Some("average"))
    );
    assert_eq!(named.position, itf.position);
}

#[test]
fn a_partial_rbe2_stays_a_node_set() {
    // CM = 123: flexmb's spiders tie all six DOFs, so it is not made an interface.
    let cards = format!("GRID,1000,,0.85,0.2,0.0\nRBE2,7,1000,123,{TIP}\n");
    let r = reduce_deck("rbe2-123", &cards, "[normal_modes]\ncount = 3\n");
    assert!(r.body.interfaces.is_empty());
    // Nor an RBE3 whose grids weigh unequally (the averaging spider weighs them alike).
    let cards = "GRID,1000,,0.85,0.2,0.0\nRBE3,8,,1000,123456,1.,123,9,18,27\n,2.,123,36,45\n";
    let r = reduce_deck("rbe3-weights", cards, "[normal_modes]\ncount = 3\n");
    assert!(r.body.interfaces.is_empty());
}
