//! The static modes of the paper's Table-1 load cases with "free" DOFs, and the
//! inertia-relief modes of cases that leave the body free to move, against full `fem`
//! static solves of the same load on the same mesh. The references set up their
//! supports and loads here, by hand, from the case's meaning:
//! - a case's "fixed" DOFs are `[[fix]]`ed, its "free" DOFs are left free and unloaded,
//!   its "unit" DOF gets a unit force (attachment) or, for a constraint case, the same
//!   solve is scaled to a unit displacement there (one loaded DOF: the two coincide);
//! - an inertia-relief case: the rigid motions the case leaves free, `R` (written here
//!   from the geometry: translations and rotations about a point or a line), relieve the
//!   load, `F_r = F - M R (R^T M R)^-1 R^T F`; the body is then supported statically
//!   determinately (as many single-DOF supports as rigid motions, chosen by hand so they
//!   stop them, and carrying nothing since `F_r` is self-equilibrated in those motions),
//!   and the response is made M-orthogonal to `R`: `u - R (R^T M R)^-1 R^T M u`.
//!
//! The library (orthonormalisation off, so each file vector is one case's raw static
//! mode) solves instead in the condensed interface space with the constraint modes and
//! a pseudo-inverse of the singular condensed stiffness.

use faer::sparse::SparseColMat;
use modes::body_file::BodySpec;
use modes::reduce;
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-smfe-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The 2 x 1.2 m aluminium plate of `reduction.rs` (16 x 10 quads, 10 mm) with hinge
/// nodes R3 = (2.0, 0.24) and R4 = (2.0, 0.96) on its tip edge; `extra` is appended.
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

/// One Table-1 case: kind and the six conditions of R3 and R4 ("u" unit, "x" fixed,
/// "f" free), in the order X, Y, Z, RX, RY, RZ.
struct Case {
    kind: &'static str,
    r3: &'static str,
    r4: &'static str,
}

fn row(code: &str) -> String {
    let cells: Vec<&str> = code
        .chars()
        .map(|c| match c {
            'u' => "\"unit\"",
            'x' => "\"fixed\"",
            'f' => "\"free\"",
            _ => panic!("bad code {c}"),
        })
        .collect();
    format!("[{}]", cells.join(", "))
}

/// The library's static mode of each case: one reduction per case, its only vector
/// (no normal modes), mass-normalised by the orthonormalisation, on every nodal DOF, and
/// its modal stiffness (the Rayleigh quotient).
fn library_modes(dir: &Path, model: &str, cases: &[Case]) -> (fem::Model, Vec<(Vec<f64>, f64)>) {
    std::fs::write(dir.join("plate.toml"), model).unwrap();
    let vectors = cases
        .iter()
        .map(|c| {
            let body = format!(
                "model = \"plate.toml\"\n[[interface]]\nname = \"R3\"\nnodes = \"hinge3\"\n[[interface]]\nname = \"R4\"\nnodes = \"hinge4\"\n[[static_mode]]\nkind = \"{}\"\nR3 = {}\nR4 = {}\n",
                c.kind,
                row(c.r3),
                row(c.r4)
            );
            std::fs::write(dir.join("body.toml"), body).unwrap();
            let b = reduce(&BodySpec::from_file(dir.join("body.toml")).unwrap())
                .unwrap()
                .body;
            assert_eq!(b.modes.len(), 1, "R3 {} R4 {}: one static mode", c.r3, c.r4);
            (b.mesh.shapes.clone(), b.modes[0].eigenvalue)
        })
        .collect();
    let m = fem::Model::from_file(dir.join("plate.toml")).unwrap();
    (m, vectors)
}

/// The library's mass-normalised mode `v` scaled onto the reference field `u`:
/// `(u^T M v) v` (v^T M v = 1), so the two compare in shape and the scaled one satisfies
/// the reference's equations if the shape is right.
fn scaled_onto(m: &SparseColMat<usize, f64>, v: &[f64], u: &[f64]) -> Vec<f64> {
    let s = dot(u, &mul(m, v));
    v.iter().map(|x| x * s).collect()
}

/// The smallest normwise backward error of any multiple of the mode `v` as a solution of
/// `K x = f` off the held DOFs (the least-squares scale): the residual test of its shape.
fn shape_backward_error(k: &AllDofs, v: &[f64], f: &[f64], held: &[bool]) -> f64 {
    let kv = mul(&k.k, v);
    let free = |g: &usize| !held[*g];
    let num: f64 = (0..kv.len()).filter(free).map(|g| kv[g] * f[g]).sum();
    let den: f64 = (0..kv.len()).filter(free).map(|g| kv[g] * kv[g]).sum();
    let x: Vec<f64> = v.iter().map(|a| a * num / den).collect();
    backward_error(k, &x, f, held)
}

/// The Rayleigh quotient `u^T K u / u^T M u` on every nodal DOF.
fn rayleigh(k: &SparseColMat<usize, f64>, m: &SparseColMat<usize, f64>, u: &[f64]) -> f64 {
    dot(u, &mul(k, u)) / dot(u, &mul(m, u))
}

/// A full static solve of `model` with the extra held DOFs `hold` ((node, dof 0..6)) and
/// the nodal loads `f` (every nodal DOF), on every nodal DOF.
fn fe_static(model: &fem::Model, hold: &[(usize, usize)], f: &[f64]) -> Vec<f64> {
    let mut m = model.clone();
    for &(n, q) in hold {
        m.fixed[6 * n + q] = true;
    }
    m.nodal_loads = (0..m.mesh.nodes.len())
        .map(|n| {
            let mut l = [0.0; 6];
            l.copy_from_slice(&f[6 * n..6 * n + 6]);
            (n, l)
        })
        .filter(|(_, l)| l.iter().any(|v| *v != 0.0))
        .collect();
    let s = fem::static_solve::solve_static(&m).unwrap();
    assert!(
        s.backward_error < 1e-14,
        "backward error {:e}",
        s.backward_error
    );
    s.displacements
}

fn node(model: &fem::Model, set: &str) -> usize {
    model.mesh.node_sets[set][0]
}

fn rel_error(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

fn dof(c: char) -> bool {
    c == 'x'
}

/// K and M on every nodal DOF (the model with no DOF held) and the 1-norm of K.
struct AllDofs {
    k: SparseColMat<usize, f64>,
    m: SparseColMat<usize, f64>,
    k_norm: f64,
}

fn all_dofs(model: &fem::Model) -> AllDofs {
    let (_, all) = fem::assembly::assemble_with_unconstrained(model);
    let kr = all.k.as_ref();
    let k_norm = (0..all.k.ncols())
        .map(|j| kr.val_of_col(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    AllDofs {
        k: all.k,
        m: all.m,
        k_norm,
    }
}

/// Normwise backward error of `x` as a solution of `K x = f` on the DOFs not in `held`
/// (which carry reactions): `||K x - f|| / (||K||_1 ||x|| + ||f||)`, as
/// fem::static_solve reports it; a backward-stable solve gives about 1e-16.
fn backward_error(k: &AllDofs, x: &[f64], f: &[f64], held: &[bool]) -> f64 {
    let kx = mul(&k.k, x);
    let r2: f64 = (0..kx.len())
        .filter(|&g| !held[g])
        .map(|g| (kx[g] - f[g]).powi(2))
        .sum();
    r2.sqrt() / (k.k_norm * dot(x, x).sqrt() + dot(f, f).sqrt())
}

#[test]
fn table1_cases_with_free_dofs_are_the_full_static_solve_of_the_same_supports() {
    // Clamped plate (x0 held), interfaces at R3 and R4 on the tip edge, whose hinge line
    // runs along y: the hinge-axis rotation RY is free at both, as in the paper's
    // Table 1, with in-plane units (X, Y, RZ) and an out-of-plane one (Z, with R3 free
    // otherwise). Each case as an attachment (unit force) and as a constraint (unit
    // displacement). Reference: fem::static_solve with the case's fixed DOFs held and a
    // unit force on the unit DOF; for the constraint case that solution divided by its
    // value at the unit DOF. The library's mode (one case per reduction, so the file's
    // only, mass-normalised vector is that case's static mode) is compared after scaling
    // it onto the reference: it must be zero on the held DOFs, solve the reference's
    // equations on every other DOF to roundoff (normwise backward error < 1e-14), equal
    // the reference field to 1e-9 (relative 2-norm; both backward stable, so they
    // differ by the forward error of the thin plate's ill-conditioned K; measured
    // <= 3e-11), and its modal stiffness must be the reference's Rayleigh quotient
    // (1e-9).
    let dir = temp_dir("table1");
    let cases = [
        ("uxxxfx", "xxxxfx"),
        ("xuxxfx", "xxxxfx"),
        ("ffufff", "xxxxfx"),
        ("xfxxfu", "fxxxff"),
    ];
    let mut all = Vec::new();
    for kind in ["attachment", "constraint"] {
        for (r3, r4) in cases {
            all.push(Case { kind, r3, r4 });
        }
    }
    let (model, lib) = library_modes(&dir, &plate_model(CLAMPED), &all);
    std::fs::remove_dir_all(&dir).ok();
    let (n3, n4) = (node(&model, "hinge3"), node(&model, "hinge4"));
    let n6 = 6 * model.mesh.nodes.len();
    let fe = all_dofs(&model);
    let mut table = Vec::new();
    let mut results = Vec::new();
    for (c, (vn, lambda)) in all.iter().zip(&lib) {
        let mut hold = Vec::new();
        for (n, code) in [(n3, c.r3), (n4, c.r4)] {
            for (q, ch) in code.chars().enumerate() {
                if dof(ch) {
                    hold.push((n, q));
                }
            }
        }
        let q = c.r3.find('u').unwrap();
        let mut f = vec![0.0; n6];
        f[6 * n3 + q] = 1.0;
        let mut u = fe_static(&model, &hold, &f);
        if c.kind == "constraint" {
            // The unit displacement needs the force 1 / u_unit: the same field, scaled.
            let s = u[6 * n3 + q];
            u.iter_mut().for_each(|x| *x /= s);
            f[6 * n3 + q] /= s;
        }
        let mut held = model.fixed.clone();
        for &(n, q) in &hold {
            held[6 * n + q] = true;
        }
        // The library's mode: zero where the case holds, and (scaled) a solution of the
        // reference's equations on every other DOF.
        let on_held = (0..n6)
            .filter(|&g| held[g])
            .fold(0.0f64, |m, g| m.max(vn[g].abs()));
        let v = scaled_onto(&fe.m, vn, &u);
        let be = shape_backward_error(&fe, vn, &f, &held);
        let e = rel_error(&v, &u);
        let el = (lambda - rayleigh(&fe.k, &fe.m, &u)).abs() / lambda;
        table.push(format!(
            "{} R3 {} R4 {}: error {e:.1e}, library backward error {be:.1e}, modal stiffness {el:.1e}",
            c.kind, c.r3, c.r4
        ));
        results.push((
            format!("{} R3 {} R4 {}", c.kind, c.r3, c.r4),
            e,
            be,
            on_held,
            el,
        ));
    }
    eprintln!(
        "static mode vs fem static solve (relative 2-norm error):\n  {}",
        table.join("\n  ")
    );
    for (name, e, be, on_held, el) in results {
        assert!(on_held == 0.0, "{name}: moves a held DOF by {on_held:e}");
        assert!(be < 1e-14, "{name}: backward error {be:e}");
        assert!(
            e < 1e-9 && el < 1e-9,
            "{name}: error {e:e}, modal stiffness {el:e}"
        );
    }
}

/// Rigid fields on every nodal DOF: `kinds` of `t0`..`t2` (translations) and `r0`..`r2`
/// (rotations about axis k through `about`: translations e_k x (x - about), rotations
/// e_k).
fn rigid_fields(nodes: &[[f64; 3]], about: [f64; 3], kinds: &[&str]) -> Vec<Vec<f64>> {
    kinds
        .iter()
        .map(|k| {
            let (t, axis) = (k.starts_with('t'), k[1..].parse::<usize>().unwrap());
            let mut v = vec![0.0; 6 * nodes.len()];
            for (i, x) in nodes.iter().enumerate() {
                if t {
                    v[6 * i + axis] = 1.0;
                } else {
                    let r = [x[0] - about[0], x[1] - about[1], x[2] - about[2]];
                    let e = [0, 1, 2].map(|q| if q == axis { 1.0 } else { 0.0 });
                    let c = [
                        e[1] * r[2] - e[2] * r[1],
                        e[2] * r[0] - e[0] * r[2],
                        e[0] * r[1] - e[1] * r[0],
                    ];
                    v[6 * i..6 * i + 3].copy_from_slice(&c);
                    v[6 * i + 3 + axis] = 1.0;
                }
            }
            v
        })
        .collect()
}

fn mul(m: &SparseColMat<usize, f64>, x: &[f64]) -> Vec<f64> {
    let mr = m.as_ref();
    let mut y = vec![0.0; x.len()];
    for c in 0..x.len() {
        for (r, v) in mr.row_idx_of_col(c).zip(mr.val_of_col(c)) {
            y[r] += v * x[c];
        }
    }
    y
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves the small dense system `a x = b` (Gaussian elimination, partial pivoting).
fn solve_small(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap();
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        x[k] = (b[k] - (k + 1..n).map(|j| a[k][j] * x[j]).sum::<f64>()) / a[k][k];
    }
    x
}

/// `x - B G^-1 A^T x` for column sets A (`y_cols`), B (`sub_cols`) and the Gram matrix
/// `G = R^T M R`: a load's rigid inertia part with A = R, B = M R; a response's rigid
/// part with A = M R, B = R.
fn remove(x: &[f64], y_cols: &[Vec<f64>], sub_cols: &[Vec<f64>], gram: &[Vec<f64>]) -> Vec<f64> {
    let rhs: Vec<f64> = y_cols.iter().map(|c| dot(c, x)).collect();
    let coef = solve_small(gram.to_vec(), rhs);
    let mut out = x.to_vec();
    for (c, k) in sub_cols.iter().zip(&coef) {
        for i in 0..out.len() {
            out[i] -= k * c[i];
        }
    }
    out
}

#[test]
fn inertia_relief_modes_are_the_full_static_solve_of_the_relieved_load() {
    // A free plate (no [[fix]]), interfaces R3 and R4; cases that leave rigid freedom:
    //  1. every interface DOF free, a unit Z force at R3: 6 rigid motions; 3-2-1 support
    //     at the corners x0y0 (X Y Z), x1y0 (Y Z), x0y1 (Z);
    //  2. the same with an in-plane unit X force at R3 (the satellite's in-plane case);
    //  3. R4's translations fixed (a ball joint), R3 free, unit X at R3: the three
    //     rotations about R4; supports x0y0 (Y Z) and x0y1 (Z), which stop them (their
    //     3 x 3 matrix of displacements under the rotations about R4 is non-singular);
    //  4. the Table-1 form with the hinge-axis rotation free at R3 and R4 and everything
    //     else held, unit X at R3: the one rigid motion is the rotation about the hinge
    //     line (through R3 and R4, along y); support x0y0 (Z).
    // Reference: the relieved load, the full static solve on those supports and the
    // projection (module docs), with R written from the geometry and M the assembled FE
    // mass. Checks, with their tolerances:
    //  - the reference is right: its extra supports carry nothing, K u = F_r on every DOF
    //    but the case's fixed ones, to roundoff (normwise backward error < 1e-14);
    //  - the library's mode (at its best scale: the file's mode is mass-normalised)
    //    solves the same equations under the exact relieved load, so its load relief is
    //    right: backward error < 1e-13, a few hundred eps (it solves through the eigen
    //    decomposition of the scaled 12 x 12 condensed stiffness and the interior
    //    factor, not one backward-stable factorisation of K; measured <= 1.1e-14, for
    //    the in-plane case 2, <= 3e-16 for the others);
    //  - it is M-orthogonal to the exact rigid motions (M-cosine < 1e-9: the library
    //    takes R as the numerical null space of the condensed interface stiffness,
    //    accurate to about eps times its eigenvalue spread; measured 7.5e-11);
    //  - the two fields agree to 1e-8 (relative 2-norm over every nodal DOF) and so do
    //    the modal stiffness and the reference's Rayleigh quotient: both fields are
    //    nearly backward stable, so they differ by the forward error of an
    //    ill-conditioned thin-plate K (least well determined: the drilling rotation,
    //    penalty stiffness alpha = 1e-3); measured <= 2.3e-10 (field), 6.8e-10
    //    (stiffness, case 4: with RZ held at two single nodes only the drilling penalty
    //    resists the plate's in-plane turn about R4, a 1 Hz mode whose u^T K u cancels
    //    to eps lambda_max / lambda ~ 1e-9 relative in any evaluation).
    let dir = temp_dir("relief");
    let cases = [
        Case {
            kind: "attachment",
            r3: "ffufff",
            r4: "ffffff",
        },
        Case {
            kind: "attachment",
            r3: "ufffff",
            r4: "ffffff",
        },
        Case {
            kind: "attachment",
            r3: "ufffff",
            r4: "xxxfff",
        },
        Case {
            kind: "attachment",
            r3: "uxxxfx",
            r4: "xxxxfx",
        },
    ];
    let (model, lib) = library_modes(&dir, &plate_model(""), &cases);
    std::fs::remove_dir_all(&dir).ok();
    let nn = model.mesh.nodes.len();
    assert!(model.fixed.iter().all(|f| !f), "a free model");
    let fe = all_dofs(&model);
    let nodes = &model.mesh.nodes;
    let (n3, n4) = (node(&model, "hinge3"), node(&model, "hinge4"));
    let (c00, c10, c01) = (
        node(&model, "x0y0"),
        node(&model, "x1y0"),
        node(&model, "x0y1"),
    );
    let all6 = ["t0", "t1", "t2", "r0", "r1", "r2"];
    // Per case: its rigid fields R and the extra supports (node, DOF).
    type Setup = (Vec<Vec<f64>>, Vec<(usize, usize)>);
    let setups: [Setup; 4] = [
        (
            rigid_fields(nodes, [0.0; 3], &all6),
            vec![(c00, 0), (c00, 1), (c00, 2), (c10, 1), (c10, 2), (c01, 2)],
        ),
        (
            rigid_fields(nodes, [0.0; 3], &all6),
            vec![(c00, 0), (c00, 1), (c00, 2), (c10, 1), (c10, 2), (c01, 2)],
        ),
        (
            rigid_fields(nodes, nodes[n4], &["r0", "r1", "r2"]),
            vec![(c00, 1), (c00, 2), (c01, 2)],
        ),
        (rigid_fields(nodes, nodes[n3], &["r1"]), vec![(c00, 2)]),
    ];
    let mut table = Vec::new();
    let mut results = Vec::new();
    for (k, (c, (vn, lambda))) in cases.iter().zip(&lib).enumerate() {
        let (r, extra) = &setups[k];
        // The case's own fixed DOFs, then the extra supports.
        let mut hold = Vec::new();
        for (n, code) in [(n3, c.r3), (n4, c.r4)] {
            for (q, ch) in code.chars().enumerate() {
                if dof(ch) {
                    hold.push((n, q));
                }
            }
        }
        // The rigid fields respect the case's fixed DOFs (they are its free motions).
        for f in r {
            for &(n, q) in &hold {
                assert!(
                    f[6 * n + q].abs() < 1e-15,
                    "case {k}: rigid field moves a held DOF"
                );
            }
        }
        hold.extend_from_slice(extra);
        let mr: Vec<Vec<f64>> = r.iter().map(|f| mul(&fe.m, f)).collect();
        let gram: Vec<Vec<f64>> = r
            .iter()
            .map(|a| mr.iter().map(|b| dot(a, b)).collect())
            .collect();
        let q = c.r3.find('u').unwrap();
        let mut f = vec![0.0; 6 * nn];
        f[6 * n3 + q] = 1.0;
        let f_r = remove(&f, r, &mr, &gram);
        let u = fe_static(&model, &hold, &f_r);
        let u_ref = remove(&u, &mr, r, &gram);
        // The extra supports carry nothing: K u = F_r on every DOF but the case's own
        // fixed ones (the relieved load is self-equilibrated in the free motions and the
        // extra supports are determinate), so they constrain nothing the case leaves free.
        let case_held: Vec<usize> = hold[..hold.len() - extra.len()]
            .iter()
            .map(|&(n, q)| 6 * n + q)
            .collect();
        let mut held = vec![false; 6 * nn];
        for &g in &case_held {
            held[g] = true;
        }
        let residual = |x: &[f64]| backward_error(&fe, x, &f_r, &held);
        let reactions = residual(&u);
        // The library's mode (mass-normalised, scaled onto the reference) against the
        // reference, its residual under the exact relieved load (at the best scale), its
        // modal stiffness.
        let v = scaled_onto(&fe.m, vn, &u_ref);
        let e = rel_error(&v, &u_ref);
        let lib_residual = shape_backward_error(&fe, vn, &f_r, &held);
        let el = (lambda - rayleigh(&fe.k, &fe.m, &u_ref)).abs() / lambda;
        // The response carries no rigid motion: its M-cosine with each exact rigid field
        // (vn is mass-normalised).
        let cos = mr
            .iter()
            .enumerate()
            .map(|(j, col)| dot(col, vn).abs() / gram[j][j].sqrt())
            .fold(0.0f64, f64::max);
        table.push(format!(
            "case {} (R3 {} R4 {}, {} rigid motions): error {e:.1e}, modal stiffness {el:.1e}, rigid cosine {cos:.1e}, library backward error {lib_residual:.1e}, reference reactions {reactions:.1e}",
            k + 1,
            c.r3,
            c.r4,
            r.len(),
        ));
        results.push((k + 1, e, cos, reactions, lib_residual, el));
    }
    eprintln!(
        "inertia-relief mode vs fem static solve:\n  {}",
        table.join("\n  ")
    );
    for (k, e, cos, reactions, lib_residual, el) in results {
        assert!(
            reactions < 1e-14,
            "case {k}: the reference's extra supports carry a load (backward error {reactions:e})"
        );
        assert!(
            lib_residual < 1e-13,
            "case {k}: backward error {lib_residual:e}"
        );
        assert!(cos < 1e-9, "case {k}: rigid cosine {cos:e}");
        assert!(
            e < 1e-8 && el < 1e-8,
            "case {k}: error {e:e}, modal stiffness {el:e}"
        );
    }
}
