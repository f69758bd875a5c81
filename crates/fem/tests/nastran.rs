//! NASTRAN bulk data reader: the same structures as TOML models and as decks give the
//! same K and M; a Femap-written deck reads without loss and its results do not depend
//! on the card format; bad decks get errors naming file, line and field.

use fem::assembly::{assemble, assemble_with_unconstrained, SystemMatrices};
use fem::io::nastran::{self, fields, Deck, ReadOptions};
use fem::mesh::rect::Rect;
use fem::model::{FixSpec, Model};
use fem::section::{CoreSpec, PlySpec, SectionSpec, SkinSpec};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/nastran")
}

fn parse(text: &str) -> Deck {
    match nastran::parse(text, Path::new("test.bdf"), &ReadOptions::default()) {
        Ok(d) => d,
        Err(e) => panic!("{e}\n{text}"),
    }
}

fn parse_err(text: &str, opts: &ReadOptions, want: &str) -> String {
    match nastran::parse(text, Path::new("test.bdf"), opts) {
        Ok(_) => panic!("a deck that should fail with \"{want}\" was read"),
        Err(e) => e.to_string(),
    }
}

const LX: f64 = 0.4;
const LY: f64 = 0.3;
const NX: usize = 8;
const NY: usize = 6;

/// The TOML side: the built-in mesher's plate with one section, x0 edge held.
fn toml_plate(section: SectionSpec, dofs: &[u8]) -> Model {
    let mesh = Rect {
        lx: LX,
        ly: LY,
        nx: NX,
        ny: NY,
    }
    .mesh()
    .unwrap();
    let fix = FixSpec {
        nodes: "x0".into(),
        dofs: dofs.to_vec(),
    };
    Model::new(mesh, &[section], &[fix], "toml".into()).unwrap()
}

/// The deck side: the same grids (IDs = node + 1, free field at full precision) and
/// CQUAD4s with property 1 and `theta`, x0 edge held by SPC1 set 1 in `components`;
/// `cards` adds the property and material cards.
fn deck_plate(cards: &str, theta: &str, components: &str) -> String {
    let mut s = String::from("SOL 103\nCEND\nSPC = 1\nBEGIN BULK\n");
    for j in 0..=NY {
        for i in 0..=NX {
            let (x, y) = (LX * i as f64 / NX as f64, LY * j as f64 / NY as f64);
            writeln!(s, "GRID,{},,{x:?},{y:?},0.0", i + j * (NX + 1) + 1).unwrap();
        }
    }
    let id = |i: usize, j: usize| i + j * (NX + 1) + 1;
    for j in 0..NY {
        for i in 0..NX {
            let n = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            writeln!(
                s,
                "CQUAD4,{},1,{},{},{},{},{theta}",
                i + j * NX + 1,
                n[0],
                n[1],
                n[2],
                n[3]
            )
            .unwrap();
        }
    }
    for j in 0..=NY {
        writeln!(s, "SPC1,1,{components},{}", id(0, j)).unwrap();
    }
    s.push_str(cards);
    s.push_str("ENDDATA\n");
    s
}

/// K and M on the same pattern and equal to `tol` relative to their largest entry.
fn assert_same(a: &SystemMatrices, b: &SystemMatrices, tol: f64, what: &str) {
    for (x, y, name) in [(&a.k, &b.k, "K"), (&a.m, &b.m, "M")] {
        assert_eq!(
            x.symbolic().col_ptr(),
            y.symbolic().col_ptr(),
            "{what}: {name} pattern"
        );
        assert_eq!(
            x.symbolic().row_idx(),
            y.symbolic().row_idx(),
            "{what}: {name} pattern"
        );
        let scale = x.val().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = x
            .val()
            .iter()
            .zip(y.val())
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        eprintln!(
            "{what}: {name} max |difference| / max |entry| = {:.2e}",
            diff / scale
        );
        assert!(
            diff <= tol * scale,
            "{what}: {name} differs by {diff:e} (scale {scale:e})"
        );
    }
}

#[test]
fn isotropic_pshell_matches_the_toml_isotropic_section() {
    let (e, nu, rho, t) = (7.0e10, 0.33, 2700.0, 0.002);
    let toml = toml_plate(
        SectionSpec::Isotropic {
            elements: "all".into(),
            e,
            nu,
            density: rho,
            thickness: t,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    // Small field with the exponent shorthand; 12I/T**3 and TS/T blank (1 and 5/6).
    let cards = "MAT1     1      7.+10           .33     2700.\nPSHELL   1       1      .002     1               1\n";
    let deck = parse(&deck_plate(cards, "", "123456"));
    assert_same(
        &assemble(&toml),
        &assemble(&deck.model),
        1e-12,
        "isotropic PSHELL",
    );
}

#[test]
fn grids_in_cylindrical_systems_and_spcs_in_displacement_systems() {
    // The isotropic plate with every grid given in a cylindrical system (origin (-1, -2,
    // 0), axes of basic: R, THETA, Z) and the x0 edge's grids displaced in a system turned
    // by 90 deg about z (its x axis is basic y): SPC components 1345 there hold basic
    // 2, 3, 5, 4.
    let (e, nu, rho, t) = (7.0e10, 0.33, 2700.0, 0.002);
    let toml = toml_plate(
        SectionSpec::Isotropic {
            elements: "all".into(),
            e,
            nu,
            density: rho,
            thickness: t,
        },
        &[2, 3, 4, 5],
    );
    let plain = deck_plate("", "", "1345");
    let mut text = String::new();
    for line in plain.lines() {
        if let Some(rest) = line.strip_prefix("GRID,") {
            let f: Vec<&str> = rest.split(',').collect();
            let (x, y): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
            let (dx, dy) = (x + 1.0, y + 2.0);
            let r = dx.hypot(dy);
            let th = dy.atan2(dx).to_degrees();
            let cd = if x == 0.0 { "5" } else { "" };
            writeln!(text, "GRID*,{},7,{r:?},{th:?},*\n*,0.0,{cd}", f[0]).unwrap();
        } else if line == "ENDDATA" {
            text.push_str("CORD2C,7,0,-1.,-2.,0.,-1.,-2.,1.\n,0.,-2.,0.\n");
            text.push_str("CORD2R   5       0       0.      0.      0.      0.      0.      1.\n+       0.      1.      0.\n");
            text.push_str("MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1\nENDDATA\n");
        } else {
            text.push_str(line);
            text.push('\n');
        }
    }
    let deck = parse(&text);
    assert_same(
        &assemble(&toml),
        &assemble(&deck.model),
        1e-12,
        "cylindrical CP, rotated CD",
    );
}

fn ply(e1: f64, e2: f64, thickness: f64, angle: f64) -> PlySpec {
    PlySpec {
        e1,
        e2,
        nu12: 0.28,
        g12: 5.0e9,
        g13: 4.0e9,
        g23: 3.0e9,
        density: 1600.0,
        thickness,
        angle,
    }
}

#[test]
fn mat8_pcomp_laminate_matches_the_toml_laminate() {
    // An unsymmetric 4-ply laminate (B != 0), element THETA 30 deg = section angle 30.
    let plies = laminate_plies();
    let toml = toml_plate(
        SectionSpec::Laminate {
            elements: "all".into(),
            plies,
            z0: None,
            angle: 30.0,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    let cards = "\
MAT8           2  1.4+11   9.+9      .28    5.+9    4.+9    3.+9   1600.
MAT8,3,7.+10,7.+10,.28,5.+9,4.+9,3.+9,1600.
PCOMP          1
               2  .25-3       0.     YES       2  .15-3     45.     YES
                  .15-3     -45.               3    .4-3     90.
";
    let text = deck_plate(cards, "30.", "123456");
    let deck = parse(&text);
    assert_same(
        &assemble(&toml),
        &assemble(&deck.model),
        1e-12,
        "MAT8 PCOMP laminate",
    );
    let s = &deck.model.sections[0];
    assert!(
        s.b[0][0].abs() > 1e-3 * s.a[0][0] * s.thickness,
        "unsymmetric: B11 {}",
        s.b[0][0]
    );
    // NASTRAN measures THETA from the G1-G2 edge: with every CQUAD4's grids listed from
    // its second corner (G1-G2 along +y), THETA 30 is the TOML angle 120 (from x).
    let turned = toml_plate(
        SectionSpec::Laminate {
            elements: "all".into(),
            plies: laminate_plies(),
            z0: None,
            angle: 120.0,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    let mut rotated = String::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("CQUAD4,") {
            let f: Vec<&str> = rest.split(',').collect();
            writeln!(
                rotated,
                "CQUAD4,{},{},{},{},{},{},{}",
                f[0], f[1], f[3], f[4], f[5], f[2], f[6]
            )
            .unwrap();
        } else {
            writeln!(rotated, "{line}").unwrap();
        }
    }
    let deck = parse(&rotated);
    assert_same(
        &assemble(&turned),
        &assemble(&deck.model),
        1e-12,
        "PCOMP, G1-G2 along y",
    );
}

/// An unsymmetric 4-ply laminate: three MAT8 plies and a quasi-isotropic one.
fn laminate_plies() -> Vec<PlySpec> {
    vec![
        ply(1.4e11, 9.0e9, 0.25e-3, 0.0),
        ply(1.4e11, 9.0e9, 0.15e-3, 45.0),
        ply(1.4e11, 9.0e9, 0.15e-3, -45.0),
        ply(7.0e10, 7.0e10, 0.4e-3, 90.0),
    ]
}

#[test]
fn one_ply_pcomp_matches_the_toml_orthotropic_section() {
    // A different code path on the TOML side (the homogeneous section): ply at 15 deg on
    // elements at THETA 30 deg is the orthotropic section at 45 deg; and LAM = SYM lists
    // the lower half of the plies.
    let o = ply(1.4e11, 9.0e9, 1.2e-3, 0.0);
    let toml = toml_plate(
        SectionSpec::Orthotropic {
            elements: "all".into(),
            e1: o.e1,
            e2: o.e2,
            nu12: o.nu12,
            g12: o.g12,
            g13: o.g13,
            g23: o.g23,
            density: o.density,
            thickness: 2.4e-3,
            angle: 45.0,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    let cards = "MAT8,2,1.4+11,9.+9,.28,5.+9,4.+9,3.+9,1600.\nPCOMP,1,,,,,,,SYM\n,2,1.2-3,15.\n";
    let deck = parse(&deck_plate(cards, "30.", "123456"));
    assert_same(
        &assemble(&toml),
        &assemble(&deck.model),
        1e-12,
        "one-ply PCOMP",
    );
}

#[test]
fn sandwich_pcomp_matches_the_toml_sandwich_section() {
    let skin = SkinSpec {
        e1: 7.0e10,
        e2: 6.0e10,
        nu12: 0.3,
        g12: 2.6e10,
        density: 2700.0,
        thickness: 0.5e-3,
    };
    let core = CoreSpec {
        g13: 1.4e8,
        g23: 6.0e7,
        density: 50.0,
        thickness: 12.0e-3,
        e1: Some(1.0e6),
        e2: Some(1.0e6),
        nu12: Some(0.3),
        g12: Some(3.0e5),
    };
    let toml = toml_plate(
        SectionSpec::Sandwich {
            elements: "all".into(),
            skin,
            core,
            angle: 20.0,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    let cards = "\
MAT8,1,7.+10,6.+10,.3,2.6+10,,,2700.
MAT8,2,1.+6,1.+6,.3,3.+5,1.4+8,6.+7,50.
PCOMP,1
,1,.5-3,0.,,2,12.-3,0.
,1,.5-3,0.
";
    let deck = parse(&deck_plate(cards, "20.", "123456"));
    assert_same(
        &assemble(&toml),
        &assemble(&deck.model),
        1e-12,
        "sandwich PCOMP",
    );
}

/// Rewrites every bulk card of a deck in large field (`large`) or free field, keeping the
/// executive and case control sections.
fn rewrite(text: &str, large: bool) -> String {
    let head = text.lines().take_while(|l| !l.starts_with("BEGIN BULK"));
    let mut out: String = head.map(|l| format!("{l}\n")).collect();
    out.push_str("BEGIN BULK\n");
    let lexed = fields::lex(text, Path::new("x.bdf"), false).unwrap();
    for c in &lexed.cards {
        let f: Vec<&str> = c.fields.iter().map(|f| f.text.as_str()).collect();
        let per = if large { 4 } else { 8 };
        for (k, chunk) in f.chunks(per).enumerate() {
            if large {
                let first = if k == 0 {
                    format!("{}*", c.name)
                } else {
                    "*".into()
                };
                write!(out, "{first:<8}").unwrap();
                for v in chunk {
                    write!(out, "{v:>16}").unwrap();
                }
            } else {
                // Continuations: "+" on the first, blank on the others.
                let first = match k {
                    0 => c.name.as_str(),
                    1 => "+",
                    _ => "",
                };
                write!(out, "{first},{}", chunk.join(",")).unwrap();
            }
            out.push('\n');
        }
    }
    out.push_str("ENDDATA\n");
    out
}

#[test]
fn plate_mixed_reads_without_loss() {
    let d = nastran::read(fixtures().join("plate_mixed.bdf"), &ReadOptions::default()).unwrap();
    let m = &d.model;
    assert_eq!((m.mesh.nodes.len(), m.mesh.elements.len()), (36, 26));
    assert_eq!(
        m.mesh.elements.iter().filter(|e| e.is_triangle()).count(),
        2
    );
    assert_eq!(
        (
            m.mesh.element_sets["pid_1"].len(),
            m.mesh.element_sets["pid_2"].len()
        ),
        (6, 20)
    );
    // SPC = 2 -> SPCADD 2 = SPC1 set 1: 123456 on the six x = 0 grids.
    assert_eq!(m.fixed.iter().filter(|f| **f).count(), 36);
    assert!((0..36)
        .filter(|&n| m.mesh.nodes[n][0] == 0.0)
        .all(|n| (0..6).all(|k| m.fixed[6 * n + k])));
    // LOAD = 2 -> LOAD 2 = 1.0 x 1.0 x FORCE set 1: 100 along z at the six x = 10 grids.
    assert_eq!(m.nodal_loads.len(), 6);
    assert!(m
        .nodal_loads
        .iter()
        .all(|(n, f)| m.mesh.nodes[*n][0] == 10.0 && *f == [0.0, 0.0, 100.0, 0.0, 0.0, 0.0]));
    assert!(
        m.pressures.is_empty(),
        "PLOAD4 sets 10 and 11 are not selected"
    );
    // PSHELL 1: MAT1 E = 7.+7, NU = .3, RHO = 0.01 (after a tab), T = .3.
    let iso = &m.sections[m.element_section[m.mesh.element_sets["pid_1"][0]]];
    let (e, nu, t) = (7.0e7, 0.3, 0.3);
    assert_eq!(iso.a[0][0], e * t / (1.0 - nu * nu));
    assert!((iso.d[0][0] / (e * t.powi(3) / 12.0 / (1.0 - nu * nu)) - 1.0).abs() < 1e-15);
    assert!((iso.h[0][0] / (5.0 / 6.0 * t * e / 2.0 / (1.0 + nu)) - 1.0).abs() < 1e-15);
    assert_eq!((iso.m0, iso.thickness), (0.01 * t, t));
    // PCOMP 2: six MAT8 plies (.1999993 three times, .1999994, .037, .037),
    // RHO = .024; unsymmetric (B != 0).
    let pc = &m.sections[m.element_section[m.mesh.element_sets["pid_2"][0]]];
    let tt = 3.0 * 0.1999993 + 0.1999994 + 2.0 * 0.037;
    assert!((pc.thickness - tt).abs() < 1e-15 && (pc.m0 - 0.024 * tt).abs() < 1e-15);
    assert!(pc.b[0][0].abs() > 1e-3 * pc.a[0][0] * tt);
    // A11 = sum Qbar11(theta_k) t_k with MAT8 E1 = 1.25+7, E2 = 9750000., NU12 = .28,
    // G12 = 1.11+7 and Qbar11 = Q11 c^4 + 2 (Q12 + 2 Q66) s^2 c^2 + Q22 s^4 (Jones 2.85).
    let (e1, e2, nu12, g12) = (1.25e7, 9.75e6, 0.28, 1.11e7);
    let den = 1.0 - nu12 * nu12 * e2 / e1;
    let (q11, q12, q22) = (e1 / den, nu12 * e2 / den, e2 / den);
    let plies = [
        (0.1999993, 0.0),
        (0.1999993, 45.0),
        (0.1999993, -45.0),
        (0.1999994, 90.0),
        (0.037, 45.0),
        (0.037, 0.0),
    ];
    let a11: f64 = plies
        .iter()
        .map(|&(t, th): &(f64, f64)| {
            let (s, c) = th.to_radians().sin_cos();
            t * (q11 * c.powi(4) + 2.0 * (q12 + 2.0 * g12) * s * s * c * c + q22 * s.powi(4))
        })
        .sum();
    assert!(
        (pc.a[0][0] / a11 - 1.0).abs() < 1e-14,
        "A11 {} vs {a11}",
        pc.a[0][0]
    );
    // LOAD 3 (chosen instead of the case control's 2) = 1.0 x 1.0 x PLOAD4 set 10: the
    // free-field "PLOAD4,10,1,3.,,,,THRU,24" and "...26,...,THRU,27": 3.0 on all but
    // the commented-out element 25.
    let opts = ReadOptions {
        load: Some(3),
        ..Default::default()
    };
    let p = nastran::read(fixtures().join("plate_mixed.bdf"), &opts)
        .unwrap()
        .model;
    assert!(
        p.nodal_loads.is_empty()
            && p.pressures.len() == 26
            && p.pressures.iter().all(|x| x.1 == 3.0)
    );
    let names: Vec<&str> = d
        .warnings
        .iter()
        .map(|w| w.split(':').next().unwrap())
        .collect();
    assert!(
        names.contains(&"PARAM POST") && names.contains(&"PARAM PRTMAXIM"),
        "{:?}",
        d.warnings
    );
}

#[test]
fn plate_mixed_results_do_not_depend_on_the_card_format() {
    let path = fixtures().join("plate_mixed.bdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let small = parse(&text).model;
    let large_text = rewrite(&text, true);
    let free_text = rewrite(&text, false);
    assert!(large_text.contains("PCOMP*") && free_text.contains("MAT8,2,1.25+7"));
    let opts = fem::eigen::EigenOptions {
        modes: 6,
        ..Default::default()
    };
    let reference = fem::analysis::modal_analysis(&small, &opts).unwrap();
    let f_ref = reference.solution.frequencies_hz();
    let u_ref = fem::static_solve::solve_static(&small)
        .unwrap()
        .displacements;
    let tip = (0..36)
        .filter(|&n| small.mesh.nodes[n][0] == 10.0)
        .map(|n| u_ref[6 * n + 2])
        .fold(0.0, f64::max);
    eprintln!("plate_mixed: frequencies {f_ref:?}, largest tip deflection {tip:e}");
    assert!(tip > 0.0 && f_ref[0] > 0.0);
    for (what, t) in [("large field", &large_text), ("free field", &free_text)] {
        let m = parse(t).model;
        assert_same(&assemble(&small), &assemble(&m), 0.0, what);
        let r = fem::analysis::modal_analysis(&m, &opts).unwrap();
        assert_eq!(r.solution.frequencies_hz(), f_ref, "{what}");
        let u = fem::static_solve::solve_static(&m).unwrap().displacements;
        assert_eq!(u, u_ref, "{what}");
    }
}

#[test]
fn include_files_read_like_one_deck() {
    let dir = std::env::temp_dir().join(format!("flexmb-nastran-include-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let text = std::fs::read_to_string(fixtures().join("plate_mixed.bdf")).unwrap();
    let (head, rest) = text.split_once("$ Nodes of the Entire Model").unwrap();
    let (grids, tail) = rest.split_once("$ Loads for Load Case").unwrap();
    std::fs::write(dir.join("sub/grids.bdf"), grids).unwrap();
    let main = format!("{head}INCLUDE 'sub/\n  grids.bdf'\n$ Loads{tail}");
    std::fs::write(dir.join("main.bdf"), main).unwrap();
    let a = nastran::read(dir.join("main.bdf"), &ReadOptions::default())
        .unwrap()
        .model;
    let b = parse(&text).model;
    assert_same(&assemble(&a), &assemble(&b), 0.0, "INCLUDE");
    std::fs::write(dir.join("loop.bdf"), "BEGIN BULK\nINCLUDE 'loop.bdf'\n").unwrap();
    let e = nastran::read(dir.join("loop.bdf"), &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("loop.bdf:2: INCLUDE") && e.contains("nested deeper"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn conm2_and_wtmass_add_to_the_mass_as_nastran_applies_them() {
    // PARAM WTMASS 0.5 halves every mass; a CONM2 of 2 at grid 1 (a corner), offset
    // (0.1, 0, 0.05), I33 = 0.3, adds WTMASS x its rigid-body mass about the grid.
    let base = "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1\nPARAM,WTMASS,.5\n";
    let plain = parse(&deck_plate(base, "", "123456")).model;
    let cards = format!("{base}CONM2,9,1,,2.,.1,0.,.05\n,,,,,,.3\n");
    let heavy = parse(&deck_plate(&cards, "", "123456")).model;
    let (_, all0) = assemble_with_unconstrained(&plain);
    let (_, all1) = assemble_with_unconstrained(&heavy);
    let n = all0.m.nrows();
    let dense = |s: &SystemMatrices| {
        let mut d = vec![vec![0.0; n]; n];
        let m = s.m.as_ref();
        for j in 0..n {
            for (i, v) in m.row_idx_of_col(j).zip(m.val_of_col(j)) {
                d[i][j] = *v;
            }
        }
        d
    };
    let (m0, m1) = (dense(&all0), dense(&all1));
    // Rigid translation along x: the total mass, plate (rho t A) and CONM2, both halved.
    let total = |m: &Vec<Vec<f64>>| {
        (0..n)
            .step_by(6)
            .flat_map(|i| (0..n).step_by(6).map(move |j| (i, j)))
            .map(|(i, j)| m[i][j])
            .sum::<f64>()
    };
    let plate = 2700.0 * 0.002 * LX * LY;
    assert!(
        (total(&m0) / (0.5 * plate) - 1.0).abs() < 1e-12,
        "{}",
        total(&m0)
    );
    assert!(
        (total(&m1) / (0.5 * (plate + 2.0)) - 1.0).abs() < 1e-12,
        "{}",
        total(&m1)
    );
    // At node 0: translation-rotation coupling m (0.05 about y for x, ...) and Izz.
    let d = |i: usize, j: usize| m1[i][j] - m0[i][j];
    let m = 0.5 * 2.0;
    assert!((d(0, 0) - m).abs() < 1e-12);
    assert!(
        (d(0, 4) - m * 0.05).abs() < 1e-12,
        "x-ry coupling {}",
        d(0, 4)
    );
    assert!(
        (d(1, 5) - m * 0.1).abs() < 1e-12,
        "y-rz coupling {}",
        d(1, 5)
    );
    assert!(
        (d(5, 5) - (0.5 * 0.3 + m * 0.01)).abs() < 1e-12,
        "Izz {}",
        d(5, 5)
    );
    assert!(
        (d(4, 4) - m * (0.01 + 0.0025)).abs() < 1e-12,
        "Iyy {}",
        d(4, 4)
    );
}

#[test]
fn bad_decks_get_errors_naming_file_line_and_field() {
    let base = "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1\n";
    let opts = ReadOptions::default();
    let cases: Vec<(String, &str)> = vec![
        (
            deck_plate(
                "MAT1     1      7.+10           .33     2700\nPSHELL,1,1,.002,1,,1\n",
                "",
                "123456",
            ),
            "MAT1 field 6 (RHO): expected a real number (with a decimal point), got \"2700\"",
        ),
        (deck_plate(base, "", "1234567"), "SPC1 field 3 (C)"),
        (
            deck_plate(&format!("{base}CQUAD4,999,1,1,2,3,4000\n"), "", "123456"),
            "CQUAD4 field 7 (G4): GRID 4000 is not defined",
        ),
        (
            deck_plate(&format!("{base}CBAR,999,1,1,2\n"), "", "123456"),
            "CBAR is not supported",
        ),
        (
            deck_plate(&format!("{base}MPC,3,1,1,1.,2,1,-1.\n"), "", "123456"),
            "MPC is not supported",
        ),
        (
            deck_plate(
                &format!("{base}CQUAD4,999,1,1,2,11,10,,.001\n"),
                "",
                "123456",
            ),
            "CQUAD4 field 9 (ZOFFS): element offsets are not supported",
        ),
        (
            deck_plate(&format!("{base}GRID,1,,0.,0.,0.\n"), "", "123456"),
            "duplicate GRID 1",
        ),
        (
            deck_plate(
                "MAT1,1,7.+10,,.33,2700.\nPCOMP,1,,,,,,,MEM\n,1,.1,0.\n",
                "",
                "123456",
            ),
            "PCOMP field 9 (LAM): LAM = MEM is not supported",
        ),
        (
            deck_plate(
                "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1,,,\n,,,5\n",
                "",
                "123456",
            ),
            "PSHELL field 4 (MID4)",
        ),
        (
            deck_plate(
                "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,4,.002,4,,4\n",
                "",
                "123456",
            ),
            "PSHELL field 3 (MID1): material 4 is not a MAT1 or MAT8",
        ),
        (
            deck_plate(base, "", "123456").replace("GRID,5,,", "GRID,5,3,"),
            "GRID field 3 (CP): coordinate system 3 is not",
        ),
        (
            deck_plate(base, "", "123456").replace("SPC = 1", "SPC = 4"),
            "SPC set 4 is selected but not defined",
        ),
        (
            "BEGIN BULK\n+CONT 1 2\n".into(),
            "test.bdf:2: a continuation line with no card before it",
        ),
        (
            deck_plate(
                &format!("{base}GRID,1000,,1.,1.,1.\nCONM2,9,1000,,2.\n"),
                "",
                "123456",
            ),
            "CONM2 field 3 (G): GRID 1000 is on no CQUAD4/CTRIA3",
        ),
        (
            deck_plate(
                &format!("{base}GRID,1000,,1.,1.,1.\nRBE2,8,1,123456,2,1000\n"),
                "",
                "123456",
            ),
            "RBE2: GRID 1000 is on no CQUAD4/CTRIA3",
        ),
    ];
    for (text, want) in &cases {
        let e = parse_err(text, &opts, want);
        assert!(e.starts_with("test.bdf:"), "{e}");
        assert!(e.contains(want), "expected \"{want}\" in: {e}");
    }
    // A named card may be dropped: it is then listed, not silent.
    let text = deck_plate(&format!("{base}CBAR,999,1,1,2\n"), "", "123456");
    let d = nastran::parse(
        &text,
        Path::new("test.bdf"),
        &ReadOptions {
            ignore: vec!["CBAR".into()],
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        d.warnings
            .iter()
            .any(|w| w.starts_with("CBAR: 1 card(s) ignored on request")),
        "{:?}",
        d.warnings
    );
}

#[test]
fn set1_rbe2_and_rbe3_become_node_sets() {
    let base = "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1\nGRID,1000,,0.5,0.15,0.\n";
    let cards = format!("{base}SET1,4,1,THRU,3,10\nRBE2,20,1000,123456,9,18,27\nRBE3,21,,1000,123456,1.,123,9,18\n,27\n");
    let d = parse(&deck_plate(&cards, "", "123456"));
    let sets = &d.model.mesh.node_sets;
    assert_eq!(sets["set1_4"], vec![0, 1, 2, 9]);
    assert_eq!(sets["rbe2_20"], vec![8, 17, 26]);
    assert_eq!(sets["rbe3_21"], vec![8, 17, 26]);
    assert_eq!(d.spiders.len(), 2);
    assert_eq!(
        (d.spiders[0].centre_grid, d.spiders[0].centre),
        (1000, [0.5, 0.15, 0.0])
    );
    assert!(
        d.warnings
            .iter()
            .any(|w| w.contains("RBE2 20 read as node set \"rbe2_20\"")),
        "{:?}",
        d.warnings
    );
    // The model carries them as connectors: the RBE2 ties all six DOFs, the RBE3's
    // REFC 123456 too; their centre is GRID 1000's position.
    use fem::model::ConnectorKind;
    let c = &d.model.connectors;
    assert_eq!(c.len(), 2);
    assert_eq!(
        (c[0].set.as_str(), c[0].kind, c[0].all_six),
        ("rbe2_20", ConnectorKind::Rigid, true)
    );
    assert_eq!(
        (c[1].set.as_str(), c[1].kind, c[1].all_six),
        ("rbe3_21", ConnectorKind::Average, true)
    );
    assert_eq!(c[1].centre, [0.5, 0.15, 0.0]);
}

#[test]
fn model_file_with_a_deck_mesh_and_the_deck_directly() {
    let dir = std::env::temp_dir().join(format!("flexmb-nastran-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = "MAT1,1,7.+10,,.33,2700.\nPSHELL,1,1,.002,1,,1\nCBAR,999,1,1,2\n";
    std::fs::write(dir.join("panel.bdf"), deck_plate(base, "", "123456")).unwrap();
    std::fs::write(dir.join("model.toml"), "units = \"SI\"\n[mesh]\nfile = \"panel.bdf\"\nignore = [\"CBAR\"]\n[[load]]\nnodes = \"all\"\nforce = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]\n").unwrap();
    let m = Model::from_file(dir.join("model.toml")).unwrap();
    assert_eq!(
        (m.units.as_str(), m.nodal_loads.len()),
        ("SI", (NX + 1) * (NY + 1))
    );
    let (e, nu, rho, t) = (7.0e10, 0.33, 2700.0, 0.002);
    let toml = toml_plate(
        SectionSpec::Isotropic {
            elements: "all".into(),
            e,
            nu,
            density: rho,
            thickness: t,
        },
        &[1, 2, 3, 4, 5, 6],
    );
    assert_same(
        &assemble(&toml),
        &assemble(&m),
        1e-12,
        "model file with a deck",
    );
    // The deck itself, as `flexmb eigen panel.bdf` reads it: CBAR is refused there.
    let e = Model::from_file(dir.join("panel.bdf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("panel.bdf:") && e.contains("CBAR is not supported"),
        "{e}"
    );
    std::fs::write(dir.join("bad.toml"), "[mesh]\nfile = \"panel.bdf\"\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 1.0\nnu = 0.3\ndensity = 1.0\nthickness = 1.0\n").unwrap();
    let e = Model::from_file(dir.join("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("remove the [[section]] tables"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn damaged_decks_never_panic() {
    // The mutation suite's idea on the reader alone: random byte damage, swapped and
    // duplicated lines, truncation; every input must read or be refused.
    let text = std::fs::read_to_string(fixtures().join("plate_mixed.bdf")).unwrap();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let tokens = [
        "0",
        "-1",
        "1.+308",
        "THRU",
        ",",
        "\t",
        "*",
        "+",
        "$",
        "9999999999",
        "-0.",
        "E",
        "SYM",
        "\n",
    ];
    let opts = ReadOptions {
        includes: false,
        ..Default::default()
    };
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..1500 {
        let mut bytes = text.clone().into_bytes();
        for _ in 0..1 + rnd(4) {
            match rnd(4) {
                0 => {
                    let i = rnd(bytes.len());
                    bytes[i] = b"0123456789.+-E, \n\t*"[rnd(19)];
                }
                1 => {
                    let i = rnd(bytes.len());
                    let t = tokens[rnd(tokens.len())].as_bytes();
                    bytes.splice(i..(i + rnd(6)).min(bytes.len()), t.iter().copied());
                }
                2 => bytes.truncate(rnd(bytes.len())),
                _ => {
                    let s = String::from_utf8_lossy(&bytes).into_owned();
                    let mut lines: Vec<&str> = s.lines().collect();
                    let (a, b) = (rnd(lines.len()), rnd(lines.len()));
                    lines.swap(a, b);
                    let dup = lines[rnd(lines.len())];
                    lines.insert(rnd(lines.len()), dup);
                    bytes = lines.join("\n").into_bytes();
                }
            }
        }
        match nastran::parse(&String::from_utf8_lossy(&bytes), Path::new("f.bdf"), &opts) {
            Ok(d) => {
                ok += 1;
                if d.model.mesh.elements.len() <= 64 {
                    let _ = fem::static_solve::solve_static(&d.model);
                }
            }
            Err(_) => refused += 1,
        }
    }
    eprintln!("damaged decks: {ok} read, {refused} refused");
    assert!(ok > 0 && refused > 0);
}

/// NAFEMS FV12, free thin square plate: 10 m x 10 m x 0.05 m, E = 200 GPa, nu = 0.3,
/// rho = 8000 kg/m^3; elastic modes 1.622, 2.360, 2.922, 4.233, 4.233, 7.416 Hz
/// (NAFEMS, *Selected Benchmarks for Natural Frequency Analysis*, test FV12).
const FV12_HZ: [f64; 6] = [1.622, 2.360, 2.922, 4.233, 4.233, 7.416];

#[test]
fn nafems_free_plate_written_as_a_deck_round_trips() {
    let mesh = Rect {
        lx: 10.0,
        ly: 10.0,
        nx: 32,
        ny: 32,
    }
    .mesh()
    .unwrap();
    let steel = SectionSpec::Isotropic {
        elements: "all".into(),
        e: 2.0e11,
        nu: 0.3,
        density: 8000.0,
        thickness: 0.05,
    };
    let model = Model::new(mesh, &[steel], &[], "fv12".into()).unwrap();
    let text = nastran::write::to_bulk(&model).unwrap();
    assert!(text.contains("PSHELL*") && text.contains("MAT2*"));
    let back = parse(&text).model;
    // The deck's values carry at least 12 significant digits (half a unit: 5e-13).
    assert_same(
        &assemble(&model),
        &assemble(&back),
        1e-12,
        "FV12 round trip",
    );
    let opts = fem::eigen::EigenOptions {
        modes: 12,
        ..Default::default()
    };
    let f0 = fem::analysis::modal_analysis(&model, &opts)
        .unwrap()
        .solution
        .frequencies_hz();
    let f1 = fem::analysis::modal_analysis(&back, &opts)
        .unwrap()
        .solution
        .frequencies_hz();
    eprintln!(
        "FV12: written model {:?} Hz, read back {:?} Hz",
        &f0[6..],
        &f1[6..]
    );
    for k in 0..6 {
        assert!(
            f0[k].abs() < 1e-3 && f1[k].abs() < 1e-3,
            "rigid mode {k}: {} / {} Hz",
            f0[k],
            f1[k]
        );
    }
    for (k, want) in FV12_HZ.iter().enumerate() {
        assert!(
            (f1[6 + k] / f0[6 + k] - 1.0).abs() < 1e-10,
            "mode {}: {} vs {}",
            k + 7,
            f1[6 + k],
            f0[6 + k]
        );
        // 32 x 32 MITC4 on the 10 m plate: within 1% of the NAFEMS values.
        assert!(
            (f1[6 + k] / want - 1.0).abs() < 0.01,
            "mode {}: {} Hz vs NAFEMS {want} Hz",
            k + 7,
            f1[6 + k]
        );
    }
}

#[test]
fn orthotropic_model_with_fixes_and_loads_round_trips() {
    // Material angle 30 deg, mixed element orientation (every other row listed from its
    // second corner), held DOFs, nodal forces and moments, pressures, lumped mass.
    let o = ply(1.4e11, 9.0e9, 2.0e-3, 0.0);
    let sec = SectionSpec::Orthotropic {
        elements: "all".into(),
        e1: o.e1,
        e2: o.e2,
        nu12: o.nu12,
        g12: o.g12,
        g13: o.g13,
        g23: o.g23,
        density: o.density,
        thickness: o.thickness,
        angle: 30.0,
    };
    let mut mesh = Rect {
        lx: LX,
        ly: LY,
        nx: NX,
        ny: NY,
    }
    .mesh()
    .unwrap();
    for (e, el) in mesh.elements.iter_mut().enumerate() {
        if (e / NX) % 2 == 1 {
            el.nodes.rotate_left(1);
        }
    }
    let fixes = [
        FixSpec {
            nodes: "x0".into(),
            dofs: vec![1, 2, 3, 4, 5, 6],
        },
        FixSpec {
            nodes: "y1".into(),
            dofs: vec![3],
        },
    ];
    let mut model = Model::new(mesh, &[sec], &fixes, "ortho".into()).unwrap();
    model.mass = fem::model::MassKind::Lumped;
    model
        .nodal_loads
        .push((NX, [1.0, -2.0, 3.5, 0.25, 0.0, -0.5]));
    model.pressures.push((5, 1.0e3));
    let back = parse(&nastran::write::to_bulk(&model).unwrap()).model;
    assert_eq!(back.fixed, model.fixed);
    assert_eq!((back.mass, &back.pressures), (model.mass, &model.pressures));
    let (s0, s1) = (assemble(&model), assemble(&back));
    // Grid coordinates such as 0.15000000000000002 keep 12 digits in 16 columns.
    let (f0, f1) = (
        fem::assembly::load_vector(&model, &s0.dofs),
        fem::assembly::load_vector(&back, &s1.dofs),
    );
    let scale = f0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        f0.iter()
            .zip(&f1)
            .all(|(a, b)| (a - b).abs() <= 1e-12 * scale),
        "load vectors differ"
    );
    // Every written value (MAT2 terms, THETA, coordinates) is rounded to 12 significant
    // digits (5e-13); an entry of K is a sum of products of up to four of them (material
    // term, two direction cosines of THETA, geometry): 4 x 5e-13.
    assert_same(&s0, &s1, 2e-12, "orthotropic round trip");
    // And refusals: what a PSHELL cannot carry.
    let sandwich = toml_plate(
        SectionSpec::Sandwich {
            elements: "all".into(),
            skin: SkinSpec {
                e1: 7.0e10,
                e2: 7.0e10,
                nu12: 0.3,
                g12: 2.6e10,
                density: 2700.0,
                thickness: 0.5e-3,
            },
            core: CoreSpec {
                g13: 1.4e8,
                g23: 6.0e7,
                density: 50.0,
                thickness: 12.0e-3,
                e1: None,
                e2: None,
                nu12: None,
                g12: None,
            },
            angle: 0.0,
        },
        &[1],
    );
    let e = nastran::write::to_bulk(&sandwich).unwrap_err().to_string();
    assert!(e.contains("rotary inertia"), "{e}");
}

#[test]
fn laminate_section_reads_from_toml() {
    let text = "[mesh]\nrect = { lx = 0.4, ly = 0.3, nx = 8, ny = 6 }\n[[section]]\nelements = \"all\"\nkind = \"laminate\"\nangle = 30.0\n[[section.plies]]\nE1 = 1.4e11\nE2 = 9.0e9\nnu12 = 0.28\nG12 = 5.0e9\nG13 = 4.0e9\nG23 = 3.0e9\ndensity = 1600.0\nthickness = 0.25e-3\n[[section.plies]]\nE1 = 1.4e11\nE2 = 9.0e9\nnu12 = 0.28\nG12 = 5.0e9\nG13 = 4.0e9\nG23 = 3.0e9\ndensity = 1600.0\nthickness = 0.15e-3\nangle = 45.0\n";
    let m = Model::from_toml(text, Path::new("lam.toml")).unwrap();
    let plies = laminate_plies()[..2].to_vec();
    let want = SectionSpec::Laminate {
        elements: "all".into(),
        plies,
        z0: None,
        angle: 30.0,
    }
    .build("x")
    .unwrap();
    assert_eq!(m.sections[0], want);
    let bad = text.replace("thickness = 0.15e-3", "thickness = -0.15e-3");
    let e = Model::from_toml(&bad, Path::new("lam.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("lam.toml: section[0].plies[1]: thickness must be positive"),
        "{e}"
    );
}
