//! The inertia invariants of a body whose modes move it in and out of its planes (the
//! folded shell of `fixtures/folded`: three flat flaps at 0, 60 and -45 degrees) against
//! references computed here without the library's invariants code:
//! - the rigid-body invariants (mass, first moment, inertia about the origin) against
//!   the closed form of thin rectangular plates (with the rotary inertia rho t^3 / 12 of
//!   the section, which the shell's nodal rotations carry);
//! - the deformation invariants (participation, rotation coupling, P_a and the mode-mode
//!   moments S_ab, whose skew part is the gyroscopic coupling integral rho Phi_a x Phi_b)
//!   against the integrals of the file's mode shapes, interpolated bilinearly on every
//!   quad and integrated by 2 x 2 Gauss points on the quad's own 3-D geometry (exact for
//!   the bilinear products on these planar rectangles). That is the consistent mass's
//!   definition, evaluated independently of the assembled matrix and of the library's
//!   scalar nodal mass extraction.

use faer::sparse::SparseColMat;
use modes::body_file::BodySpec;
use modes::{reduce, ModalBody};
use std::path::{Path, PathBuf};

const RHO: f64 = 2700.0;
const T: f64 = 0.004;

fn folded_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/folded/folded.toml")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-invfe-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The folded shell as a floating body: fixed-interface normal modes (h1, h2 held), the
/// Table-1 constraint cases X, Y, Z, RZ at each hinge (the other hinge held), and an
/// attachment case at the tip with every interface DOF free (an inertia-relief mode).
/// Orthonormalised, with the rigid motions the static modes span removed.
fn folded_body(dir: &Path) -> ModalBody {
    let mut body = format!(
        "model = \"{}\"\n[[interface]]\nname = \"H1\"\nnodes = \"h1\"\n[[interface]]\nname = \"H2\"\nnodes = \"h2\"\n[[interface]]\nname = \"TIP\"\nnodes = \"tip\"\n[normal_modes]\ncount = 8\n",
        folded_model().display()
    );
    for (unit, held) in [("H1", "H2"), ("H2", "H1")] {
        for q in [0usize, 1, 2, 5] {
            let mut row = ["\"fixed\""; 6];
            row[q] = "\"unit\"";
            body += &format!(
                "[[static_mode]]\nkind = \"constraint\"\n{unit} = [{}]\n{held} = [\"fixed\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"fixed\"]\n",
                row.join(", ")
            );
        }
    }
    let free = "[\"free\", \"free\", \"free\", \"free\", \"free\", \"free\"]";
    body += &format!("[[static_mode]]\nkind = \"attachment\"\nTIP = [\"unit\", \"free\", \"free\", \"free\", \"free\", \"free\"]\nH1 = {free}\nH2 = {free}\n");
    let path = dir.join("folded.body.toml");
    std::fs::write(&path, body).unwrap();
    reduce(&BodySpec::from_file(&path).unwrap()).unwrap().body
}

type V3 = [f64; 3];

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// One Gauss point of a quad: weight x area element, shape functions, unit normal.
struct Point {
    w: f64,
    n: [f64; 4],
    normal: V3,
}

/// 2 x 2 Gauss points of every quad of the mesh on its own 3-D bilinear geometry.
fn gauss_points(nodes: &[V3], elements: &[[u32; 4]]) -> Vec<([usize; 4], Vec<Point>)> {
    let g = 1.0 / 3f64.sqrt();
    elements
        .iter()
        .map(|e| {
            let idx = e.map(|v| v as usize);
            let x = idx.map(|i| nodes[i]);
            let mut pts = Vec::new();
            for (xi, et) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
                let n = [
                    0.25 * (1.0 - xi) * (1.0 - et),
                    0.25 * (1.0 + xi) * (1.0 - et),
                    0.25 * (1.0 + xi) * (1.0 + et),
                    0.25 * (1.0 - xi) * (1.0 + et),
                ];
                let dxi = [
                    -0.25 * (1.0 - et),
                    0.25 * (1.0 - et),
                    0.25 * (1.0 + et),
                    -0.25 * (1.0 + et),
                ];
                let det = [
                    -0.25 * (1.0 - xi),
                    -0.25 * (1.0 + xi),
                    0.25 * (1.0 + xi),
                    0.25 * (1.0 - xi),
                ];
                let mut a = [0.0; 3];
                let mut b = [0.0; 3];
                for i in 0..4 {
                    for k in 0..3 {
                        a[k] += dxi[i] * x[i][k];
                        b[k] += det[i] * x[i][k];
                    }
                }
                let c = cross(a, b);
                let da = norm(c);
                pts.push(Point {
                    w: da,
                    n,
                    normal: c.map(|v| v / da),
                });
            }
            (idx, pts)
        })
        .collect()
}

/// A nodal field interpolated at a Gauss point: `f(i)` gives node i's 3 components.
fn interp(p: &Point, idx: &[usize; 4], f: impl Fn(usize) -> V3) -> V3 {
    let mut v = [0.0; 3];
    for (k, &i) in idx.iter().enumerate() {
        let fi = f(i);
        for q in 0..3 {
            v[q] += p.n[k] * fi[q];
        }
    }
    v
}

#[test]
fn rigid_invariants_of_the_folded_shell_are_the_closed_form_of_its_flaps() {
    // Reference: each flap is a thin rectangle of sides a (along e1), b (along e2),
    // normal n, centre c: m = rho t a b, inertia about its centre
    // m (a^2/12 (I - e1 e1^T) + b^2/12 (I - e2 e2^T) + t^2/12 (I - n n^T)) (the last term
    // is the section's rotary inertia, which the shell carries on its nodal rotations),
    // moved to the origin by the parallel-axis theorem. The bilinear consistent mass
    // integrates x^2 exactly on rectangles, so the invariants agree to roundoff (1e-12).
    let dir = temp_dir("rigid");
    let b = folded_body(&dir);
    std::fs::remove_dir_all(&dir).ok();
    let inv = &b.invariants;
    let (c60, s60) = (0.5, 3f64.sqrt() / 2.0);
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    // (a, b, e1, e2, centre)
    let flaps: [(f64, f64, V3, V3, V3); 3] = [
        (0.6, 0.5, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, 0.25, 0.0]),
        (
            0.4,
            0.5,
            [c60, 0.0, s60],
            [0.0, 1.0, 0.0],
            [0.6 + 0.2 * c60, 0.25, 0.2 * s60],
        ),
        (
            0.6,
            0.3,
            [1.0, 0.0, 0.0],
            [0.0, -r2, -r2],
            [0.3, -0.15 * r2, -0.15 * r2],
        ),
    ];
    let mut m = 0.0;
    let mut s = [0.0; 3];
    let mut j = [[0.0; 3]; 3];
    for (a, bb, e1, e2, c) in flaps {
        let mf = RHO * T * a * bb;
        let n = cross(e1, e2);
        m += mf;
        for k in 0..3 {
            s[k] += mf * c[k];
        }
        let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        for k in 0..3 {
            for l in 0..3 {
                let d = if k == l { 1.0 } else { 0.0 };
                j[k][l] += mf
                    * (a * a / 12.0 * (d - e1[k] * e1[l])
                        + bb * bb / 12.0 * (d - e2[k] * e2[l])
                        + T * T / 12.0 * (d - n[k] * n[l])
                        + d * cc
                        - c[k] * c[l]);
            }
        }
    }
    let rel = |x: f64, y: f64, scale: f64| (x - y).abs() / scale;
    assert!(rel(inv.mass, m, m) < 1e-12, "mass {} vs {m}", inv.mass);
    let smax = s.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for k in 0..3 {
        assert!(
            rel(inv.first_moment[k], s[k], smax) < 1e-12,
            "S[{k}] {} vs {}",
            inv.first_moment[k],
            s[k]
        );
    }
    let jmax = (0..3).map(|k| j[k][k]).fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for k in 0..3 {
        for l in 0..3 {
            worst = worst.max(rel(inv.inertia_origin[k][l], j[k][l], jmax));
        }
    }
    eprintln!(
        "folded shell: m = {m:.6} kg, S = {s:?}, J_o diag = [{:.6e}, {:.6e}, {:.6e}], max rel. error of J {worst:.1e}",
        j[0][0], j[1][1], j[2][2]
    );
    assert!(worst < 1e-12, "inertia: {:?} vs {j:?}", inv.inertia_origin);
}

#[test]
fn deformation_invariants_are_the_integrals_of_the_interpolated_mode_shapes() {
    // Reference: with the modes interpolated bilinearly on each quad (translations Phi_t,
    // rotations theta) and x the interpolated position, the consistent mass defines
    //   L_t[a]  = int rho t Phi_t,a dA
    //   L_r[a]  = int rho t x cross Phi_t,a dA + int rho t^3/12 (I - n n^T) theta_a dA
    //   P_a[k][l] = int rho t x_k Phi_a,l dA
    //   S_ab[k][l] = int rho t Phi_a,k Phi_b,l dA
    // (the drilling rotation, along n, carries no mass). 2 x 2 Gauss points on the quad's
    // 3-D geometry integrate these exactly on the planar rectangles of this mesh, so the
    // file's invariants must agree to roundoff: 1e-12 of each invariant's scale (sqrt(m)
    // for L_t, sqrt(m) max|x| for L_r and P, 1 for S_ab of mass-normalised modes).
    let dir = temp_dir("deform");
    let b = folded_body(&dir);
    std::fs::remove_dir_all(&dir).ok();
    let inv = &b.invariants;
    let p = b.modes.len();
    let nn = b.mesh.nodes.len();
    let shape = |a: usize, i: usize, q: usize| b.mesh.shapes[(a * nn + i) * 6 + q];
    let phi_t = |a: usize| move |i: usize| [shape(a, i, 0), shape(a, i, 1), shape(a, i, 2)];
    let phi_r = |a: usize| move |i: usize| [shape(a, i, 3), shape(a, i, 4), shape(a, i, 5)];
    let (m0, m2) = (RHO * T, RHO * T.powi(3) / 12.0);
    let elems = gauss_points(&b.mesh.nodes, &b.mesh.elements);
    let mut lt = vec![[0.0; 3]; p];
    let mut lr = vec![[0.0; 3]; p];
    let mut pm = vec![[[0.0; 3]; 3]; p];
    let mut sab = vec![0.0; 9 * p * p];
    for (idx, pts) in &elems {
        for pt in pts {
            let x = interp(pt, idx, |i| b.mesh.nodes[i]);
            let u: Vec<V3> = (0..p).map(|a| interp(pt, idx, phi_t(a))).collect();
            for a in 0..p {
                let th = interp(pt, idx, phi_r(a));
                let nth: f64 = (0..3).map(|k| pt.normal[k] * th[k]).sum();
                let xu = cross(x, u[a]);
                for k in 0..3 {
                    lt[a][k] += pt.w * m0 * u[a][k];
                    lr[a][k] += pt.w * (m0 * xu[k] + m2 * (th[k] - pt.normal[k] * nth));
                    for l in 0..3 {
                        pm[a][k][l] += pt.w * m0 * x[k] * u[a][l];
                    }
                }
                for bb in 0..p {
                    for k in 0..3 {
                        for l in 0..3 {
                            sab[((k * 3 + l) * p + a) * p + bb] += pt.w * m0 * u[a][k] * u[bb][l];
                        }
                    }
                }
            }
        }
    }
    let sqm = inv.mass.sqrt();
    let xmax = b.mesh.nodes.iter().map(|x| norm(*x)).fold(0.0, f64::max);
    let mut worst = [0.0f64; 4];
    for a in 0..p {
        for k in 0..3 {
            worst[0] = worst[0].max((inv.participation[a][k] - lt[a][k]).abs() / sqm);
            worst[1] = worst[1].max((inv.rotation_coupling[a][k] - lr[a][k]).abs() / (sqm * xmax));
            for l in 0..3 {
                worst[2] = worst[2]
                    .max((inv.position_mode_moments[a][k][l] - pm[a][k][l]).abs() / (sqm * xmax));
            }
        }
    }
    // The skew part of S_ab (the gyroscopic coupling) on its own, and its size.
    let mut gyro_max = 0.0f64;
    for a in 0..p {
        for bb in 0..p {
            for k in 0..3 {
                for l in 0..3 {
                    let i = ((k * 3 + l) * p + a) * p + bb;
                    worst[3] = worst[3].max((inv.mode_mode_moments[i] - sab[i]).abs());
                }
            }
            let s = |k: usize, l: usize| sab[((k * 3 + l) * p + a) * p + bb];
            let g = [s(1, 2) - s(2, 1), s(2, 0) - s(0, 2), s(0, 1) - s(1, 0)];
            gyro_max = gyro_max.max(norm(g));
        }
    }
    eprintln!(
        "folded shell, {p} modes: max error L_t {:.1e}, L_r {:.1e}, P {:.1e}, S_ab {:.1e}; largest |int rho Phi_a x Phi_b| = {gyro_max:.3e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    assert!(
        worst.iter().all(|&e| e < 1e-12),
        "invariants vs the quadrature of the mode shapes: {worst:?}"
    );
    // The check has teeth: on this body the gyroscopic coupling is of the order of the
    // modal mass, not roundoff (it is exactly zero for a flat plate's bending modes).
    assert!(gyro_max > 0.1, "gyroscopic coupling {gyro_max}");
}

#[test]
fn every_translational_mass_block_is_a_scalar_times_the_identity() {
    // The library takes the scalar nodal mass coupling m_ij from the x-x entry of each
    // node pair's translational block (docs/modal-file.md); that is exact only if every
    // 3 x 3 translational block of the assembled consistent mass is m_ij I, also on
    // flaps whose element axes are turned out of the global axes. Checked on the folded
    // shell's assembled mass (roundoff: 1e-14 of the largest entry), and the rotation-
    // translation blocks vanish for a symmetric section (m1 = 0).
    let model = fem::Model::from_file(folded_model()).unwrap();
    let sys = fem::assembly::assemble(&model);
    assert_eq!(sys.dofs.free, 6 * model.mesh.nodes.len(), "a free model");
    let m: &SparseColMat<usize, f64> = &sys.m;
    let mr = m.as_ref();
    let nn = model.mesh.nodes.len();
    let mut blocks = std::collections::HashMap::<(usize, usize), [[f64; 6]; 6]>::new();
    let mut vmax = 0.0f64;
    for c in 0..6 * nn {
        for (r, v) in mr.row_idx_of_col(c).zip(mr.val_of_col(c)) {
            blocks.entry((r / 6, c / 6)).or_insert([[0.0; 6]; 6])[r % 6][c % 6] = *v;
            vmax = vmax.max(v.abs());
        }
    }
    let mut worst = 0.0f64;
    for blk in blocks.values() {
        let mij = blk[0][0];
        for k in 0..3 {
            for l in 0..3 {
                let want = if k == l { mij } else { 0.0 };
                worst = worst.max((blk[k][l] - want).abs());
                // Translation-rotation coupling.
                worst = worst.max(blk[k][3 + l].abs()).max(blk[3 + k][l].abs());
            }
        }
    }
    eprintln!(
        "translational blocks: max deviation from m_ij I {:.1e} of {vmax:.3e}",
        worst / vmax
    );
    assert!(worst <= 1e-14 * vmax, "deviation {worst:e} of {vmax:e}");
}
