//! The floating-frame inertia of flexible bodies whose modes move them in their own
//! planes, where the mode-mode gyroscopic coupling `integral rho Phi_b x Phi_a` (the skew
//! part of the second-order invariants S_ab) is not zero: the folded shell of
//! `fixtures/folded` (three flaps at 0, 60 and -45 degrees, fixed-interface normal modes
//! plus static and inertia-relief modes) and the satellite panel of `fixtures/satellite`
//! with the pipeline's in-plane static modes (Table-1 cases on X, Z, RX, RZ at its four
//! hinge fittings, rigid spiders).
//!
//! Reference, computed here from the assembled FE mass `M` (every nodal DOF) and the
//! file's mode shapes, with no invariant: in a general state (frame velocity v_B, angular
//! velocity w, modal coordinates eta and rates eta_dot, all non-zero), every node i moves
//! with the 6-vector
//!
//! ```text
//!   V_i = ( v_B + w x (X_i + u_i) + Phi_t,i eta_dot ,  w + Phi_r,i eta_dot ),   u_i = Phi_t,i eta
//! ```
//!
//! (B axes). The rotational DOFs take the frame's angular velocity plus the modal
//! rotation rates, with the section's rotary inertia fixed in B, as the library's model
//! states (crates/mbd/src/flexible/inertia.rs); in that model the deformation enters only
//! through the translations, so no lumping or neglect separates the two computations and
//! they must agree to roundoff. (Both leave out what docs/modal-file.md names: the rotary
//! inertia turning with the nodal rotations, the director n becoming n + theta x n, a
//! term of J(eta) of relative size t^2 / (12 L^2) |theta|, below 1e-5 |theta| for the
//! 4 mm folded shell and 5e-5 |theta| for the 0.6 in sandwich panel.) With `F = M V`
//! (nodal momenta f_i, g_i):
//! - kinetic energy `T = 1/2 V^T M V`;
//! - linear momentum `p = sum f_i`, angular momentum about the B origin
//!   `h = sum (X_i + u_i) x f_i + g_i`;
//! - the quadratic-velocity forces from the same T by Lagrange's equations in the
//!   quasi-velocities (v_B, w) and the coordinates eta (Boltzmann-Hamel), at zero
//!   accelerations (`A^T r_ddot = 0`, `w_dot = 0`, `eta_ddot = 0`), where the nodal velocity
//!   changes at `Vdot_i = (-w x v_B + w x u_dot_i, 0)` (B components):
//!   `Q_r = -(Pdot + w x p)`, `Q_w = -(hdot + w x h + v_B x p)`,
//!   `Q_eta_a = -(Phi_a^T M Vdot - sum_i (w x Phi_t,a,i) . f_i)`, with
//!   `Pdot = sum (M Vdot)_t,i` and `hdot = sum u_dot_i x f_i + (X_i + u_i) x (M Vdot)_t,i + (M Vdot)_r,i`.

use faer::sparse::SparseColMat;
use mbd::flexible::inertia::{
    add_quadratic_velocity_forces, first_moment, inertia, kinetic_energy, mass_matrix, momentum_b,
    FlexWork,
};
use mbd::flexible::{FlexibleBody, ModeCross, ModeSelection};
use modes::modal_file::ModalBody;
use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexmb-gyro-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn reduce(dir: &Path, body: &str) -> ModalBody {
    let path = dir.join("body.toml");
    std::fs::write(&path, body).unwrap();
    modes::reduce(&modes::BodySpec::from_file(&path).unwrap())
        .unwrap()
        .body
}

fn row(unit: usize) -> String {
    let mut r = ["\"fixed\""; 6];
    r[unit] = "\"unit\"";
    format!("[{}]", r.join(", "))
}

const HELD: &str = "[\"fixed\", \"fixed\", \"fixed\", \"fixed\", \"fixed\", \"fixed\"]";
const FREE: &str = "[\"free\", \"free\", \"free\", \"free\", \"free\", \"free\"]";

/// The folded shell: 8 fixed-interface normal modes (H1, H2 held), constraint modes X, Y,
/// Z, RZ at each hinge (the other held), an inertia-relief attachment mode at the tip.
fn folded_body(dir: &Path) -> (ModalBody, PathBuf) {
    let model = fixtures().join("folded/folded.toml");
    let mut body = format!(
        "model = \"{}\"\n[[interface]]\nname = \"H1\"\nnodes = \"h1\"\n[[interface]]\nname = \"H2\"\nnodes = \"h2\"\n[[interface]]\nname = \"TIP\"\nnodes = \"tip\"\n[normal_modes]\ncount = 8\n",
        model.display()
    );
    for (unit, held) in [("H1", "H2"), ("H2", "H1")] {
        for q in [0usize, 1, 2, 5] {
            body += &format!(
                "[[static_mode]]\nkind = \"constraint\"\n{unit} = {}\n{held} = {HELD}\n",
                row(q)
            );
        }
    }
    body += &format!("[[static_mode]]\nkind = \"attachment\"\nTIP = [\"unit\", \"free\", \"free\", \"free\", \"free\", \"free\"]\nH1 = {FREE}\nH2 = {FREE}\n");
    (reduce(dir, &body), model)
}

/// The satellite panel as the pipeline reduces it (`satellite::body_file` with
/// `table1_cases` on X, Z, RX, RZ), with 6 normal modes: four rigid-spider fittings,
/// per component a unit at each fitting with the other fitting of its edge held.
fn panel_body(dir: &Path) -> (ModalBody, PathBuf) {
    let model = fixtures().join("satellite/panel.toml");
    let mut body = format!("model = \"{}\"\n", model.display());
    for k in 1..=4 {
        body += &format!("[[interface]]\nname = \"R{k}\"\nnodes = \"r{k}\"\nspider = \"rigid\"\n");
    }
    body += "[normal_modes]\ncount = 6\n";
    for pair in [["R1", "R2"], ["R3", "R4"]] {
        for c in [0usize, 2, 3, 5] {
            for h in 0..2 {
                body += &format!(
                    "[[static_mode]]\nkind = \"constraint\"\n{} = {}\n{} = {HELD}\n",
                    pair[h],
                    row(c),
                    pair[1 - h]
                );
            }
        }
    }
    (reduce(dir, &body), model)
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

/// A general state: every component non-zero, no symmetry; `eta` scaled so that the
/// largest modal displacement is `amp` (in the body's length unit).
struct State {
    v: Vector3<f64>,
    w: Vector3<f64>,
    eta: Vec<f64>,
    etad: Vec<f64>,
}

fn state(file: &ModalBody, amp: f64, rate: f64) -> State {
    let n = file.modes.len();
    let nn = file.mesh.nodes.len();
    let raw: Vec<f64> = (0..n).map(|a| (1.7 * a as f64 + 0.3).sin()).collect();
    let rawd: Vec<f64> = (0..n).map(|a| (0.9 * a as f64 + 1.1).cos()).collect();
    let umax = |c: &[f64]| -> f64 {
        (0..nn)
            .map(|i| {
                (0..3)
                    .map(|q| {
                        (0..n)
                            .map(|a| file.mesh.shapes[(a * nn + i) * 6 + q] * c[a])
                            .sum::<f64>()
                            .powi(2)
                    })
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    let (s, sd) = (amp / umax(&raw), rate / umax(&rawd));
    State {
        v: Vector3::new(0.31, -0.72, 0.18),
        w: Vector3::new(1.13, 0.41, -2.27),
        eta: raw.iter().map(|x| x * s).collect(),
        etad: rawd.iter().map(|x| x * sd).collect(),
    }
}

/// The FE reference (module docs): T, p, h, Q_r, Q_w, Q_eta.
struct Reference {
    t: f64,
    p: Vector3<f64>,
    h: Vector3<f64>,
    q_r: Vector3<f64>,
    q_w: Vector3<f64>,
    q_eta: Vec<f64>,
}

fn fe_reference(file: &ModalBody, m: &SparseColMat<usize, f64>, s: &State) -> Reference {
    let n = file.modes.len();
    let nn = file.mesh.nodes.len();
    let sh = |a: usize, i: usize, q: usize| file.mesh.shapes[(a * nn + i) * 6 + q];
    let phi_t = |a: usize, i: usize| Vector3::new(sh(a, i, 0), sh(a, i, 1), sh(a, i, 2));
    let phi_r = |a: usize, i: usize| Vector3::new(sh(a, i, 3), sh(a, i, 4), sh(a, i, 5));
    let mut pos = Vec::with_capacity(nn); // X_i + u_i
    let mut ud = Vec::with_capacity(nn); // u_dot_i
    let mut vel = vec![0.0; 6 * nn];
    let mut vdot = vec![0.0; 6 * nn];
    for i in 0..nn {
        let mut x = Vector3::from(file.mesh.nodes[i]);
        let mut u_dot = Vector3::zeros();
        let mut th_dot = Vector3::zeros();
        for a in 0..n {
            x += phi_t(a, i) * s.eta[a];
            u_dot += phi_t(a, i) * s.etad[a];
            th_dot += phi_r(a, i) * s.etad[a];
        }
        let vt = s.v + s.w.cross(&x) + u_dot;
        let vr = s.w + th_dot;
        vel[6 * i..6 * i + 3].copy_from_slice(vt.as_slice());
        vel[6 * i + 3..6 * i + 6].copy_from_slice(vr.as_slice());
        let at = -s.w.cross(&s.v) + s.w.cross(&u_dot);
        vdot[6 * i..6 * i + 3].copy_from_slice(at.as_slice());
        pos.push(x);
        ud.push(u_dot);
    }
    let f = mul(m, &vel);
    let fd = mul(m, &vdot);
    let t3 = |v: &[f64], i: usize| Vector3::new(v[6 * i], v[6 * i + 1], v[6 * i + 2]);
    let r3 = |v: &[f64], i: usize| Vector3::new(v[6 * i + 3], v[6 * i + 4], v[6 * i + 5]);
    let t = 0.5 * vel.iter().zip(&f).map(|(a, b)| a * b).sum::<f64>();
    let (mut p, mut h, mut pd, mut hd) = (
        Vector3::zeros(),
        Vector3::zeros(),
        Vector3::zeros(),
        Vector3::zeros(),
    );
    for i in 0..nn {
        p += t3(&f, i);
        h += pos[i].cross(&t3(&f, i)) + r3(&f, i);
        pd += t3(&fd, i);
        hd += ud[i].cross(&t3(&f, i)) + pos[i].cross(&t3(&fd, i)) + r3(&fd, i);
    }
    let q_r = -(pd + s.w.cross(&p));
    let q_w = -(hd + s.w.cross(&h) + s.v.cross(&p));
    let q_eta = (0..n)
        .map(|a| {
            let mut d = 0.0;
            let mut g = 0.0;
            for i in 0..nn {
                d += phi_t(a, i).dot(&t3(&fd, i)) + phi_r(a, i).dot(&r3(&fd, i));
                g += s.w.cross(&phi_t(a, i)).dot(&t3(&f, i));
            }
            -(d - g)
        })
        .collect();
    Reference {
        t,
        p,
        h,
        q_r,
        q_w,
        q_eta,
    }
}

/// The reference without second-order coupling: the full one less the terms of
/// `D = 1/2 (w x u)^T M (w x u) = 1/2 w^T J2(eta) w` (u_i = Phi_t,i eta; the part of T
/// quadratic in the deformation that the library then leaves out), from the same FE
/// mass: with the nodal vector `z = M (w x u, 0)`, `dD/dw = J2 w = sum u_i x z_i`,
/// `dD/deta_a = sum (w x Phi_t,a,i) . z_i`, and at zero accelerations
/// `d/dt (J2 w) = sum u_dot_i x z_i + u_i x (M (w x u_dot, 0))_i`. By Lagrange's
/// equations in (v_B, w, eta): `Q_w^D = -(d/dt (J2 w) + w x J2 w)`, `Q_eta^D = dD/deta`,
/// `Q_r^D = 0`, and D adds `J2 w` to h and nothing to p.
fn fe_reference_first_order(
    file: &ModalBody,
    m: &SparseColMat<usize, f64>,
    s: &State,
    full: &Reference,
) -> Reference {
    let n = file.modes.len();
    let nn = file.mesh.nodes.len();
    let phi_t = |a: usize, i: usize| {
        let k = (a * nn + i) * 6;
        Vector3::new(
            file.mesh.shapes[k],
            file.mesh.shapes[k + 1],
            file.mesh.shapes[k + 2],
        )
    };
    let field = |x: &[f64]| -> Vec<Vector3<f64>> {
        (0..nn)
            .map(|i| (0..n).map(|a| phi_t(a, i) * x[a]).sum())
            .collect()
    };
    let (u, ud) = (field(&s.eta), field(&s.etad));
    let nodal = |f: &dyn Fn(usize) -> Vector3<f64>| {
        let mut x = vec![0.0; 6 * nn];
        for i in 0..nn {
            x[6 * i..6 * i + 3].copy_from_slice(f(i).as_slice());
        }
        mul(m, &x)
    };
    let z = nodal(&|i| s.w.cross(&u[i]));
    let zd = nodal(&|i| s.w.cross(&ud[i]));
    let t3 = |v: &[f64], i: usize| Vector3::new(v[6 * i], v[6 * i + 1], v[6 * i + 2]);
    let (mut d, mut j2w, mut j2w_dot) = (0.0, Vector3::zeros(), Vector3::zeros());
    for i in 0..nn {
        d += 0.5 * s.w.cross(&u[i]).dot(&t3(&z, i));
        j2w += u[i].cross(&t3(&z, i));
        j2w_dot += ud[i].cross(&t3(&z, i)) + u[i].cross(&t3(&zd, i));
    }
    let q_w_d = -(j2w_dot + s.w.cross(&j2w));
    Reference {
        t: full.t - d,
        p: full.p,
        h: full.h - j2w,
        q_r: full.q_r,
        q_w: full.q_w - q_w_d,
        q_eta: (0..n)
            .map(|a| {
                let dd: f64 = (0..nn)
                    .map(|i| s.w.cross(&phi_t(a, i)).dot(&t3(&z, i)))
                    .sum();
                full.q_eta[a] - dd
            })
            .collect(),
    }
}

/// The library's T, p, h and quadratic-velocity forces at the state: T from
/// `kinetic_energy` and from `1/2 vbar^T M(eta) vbar` with `mass_matrix`, p and h from
/// `momentum_b` and from the rows of `M(eta) vbar`, Q from both evaluation paths (term by
/// term, and with the per-evaluation contractions of `FlexWork`).
struct Library {
    t: [f64; 2],
    p: [Vector3<f64>; 2],
    h: [Vector3<f64>; 2],
    q_r: [Vector3<f64>; 2],
    q_w: [Vector3<f64>; 2],
    q_eta: [Vec<f64>; 2],
}

fn library(fb: &FlexibleBody, s: &State) -> Library {
    let n = fb.modes();
    let dim = 6 + n;
    let sm = first_moment(fb, &s.eta);
    let jm = inertia(fb, &s.eta);
    let mut mm = vec![0.0; dim * dim];
    mass_matrix(fb, &s.eta, &sm, &jm, &mut mm);
    let mut vbar = vec![0.0; dim];
    vbar[..3].copy_from_slice(s.v.as_slice());
    vbar[3..6].copy_from_slice(s.w.as_slice());
    vbar[6..].copy_from_slice(&s.etad);
    let mv: Vec<f64> = (0..dim)
        .map(|r| (0..dim).map(|c| mm[c * dim + r] * vbar[c]).sum())
        .collect();
    let t_m = 0.5 * vbar.iter().zip(&mv).map(|(a, b)| a * b).sum::<f64>();
    let t_k = kinetic_energy(fb, &s.eta, &s.etad, &s.v, &s.w);
    let (p_k, h_k) = momentum_b(fb, &s.eta, &s.etad, &s.v, &s.w);
    let p_m = Vector3::new(mv[0], mv[1], mv[2]);
    let h_m = Vector3::new(mv[3], mv[4], mv[5]);
    let qvf = |sm: &Vector3<f64>, jm: &Matrix3<f64>, work: Option<&FlexWork>| {
        let (mut q_r, mut q_w, mut q_e) = (Vector3::zeros(), Vector3::zeros(), vec![0.0; n]);
        add_quadratic_velocity_forces(
            fb,
            &s.eta,
            &s.etad,
            &s.w,
            sm,
            jm,
            work.map(|w| &w.terms),
            &mut q_r,
            &mut q_w,
            &mut q_e,
        );
        (q_r, q_w, q_e)
    };
    let direct = qvf(&sm, &jm, None);
    let mut work = FlexWork::new(fb);
    work.prepare(fb, &s.eta, Some(&s.etad));
    let prepared = qvf(&work.s, &work.j, Some(&work));
    Library {
        t: [t_k, t_m],
        p: [p_k, p_m],
        h: [h_k, h_m],
        q_r: [direct.0, prepared.0],
        q_w: [direct.1, prepared.1],
        q_eta: [direct.2, prepared.2],
    }
}

/// The body with its gyroscopic coupling removed: `integral rho Phi_b x Phi_a` (the skew
/// parts of S_ab) zeroed, which keeps J(eta) (it sums S_ab + S_ba).
fn without_gyroscopic_coupling(fb: &FlexibleBody) -> FlexibleBody {
    let mut g = fb.clone();
    let n = fb.modes();
    g.mode_cross = ModeCross::new(&vec![Matrix3::zeros(); n * n], n);
    g
}

/// Largest relative deviation of the library's quantities from the reference, each
/// relative to its natural scale (module docs of the test for the reference).
fn deviations(lib: &Library, r: &Reference, scale: &Scales) -> [f64; 5] {
    let mut d = [0.0f64; 5];
    for k in 0..2 {
        d[0] = d[0].max((lib.t[k] - r.t).abs() / r.t);
        d[1] = d[1].max((lib.p[k] - r.p).norm() / scale.p);
        d[2] = d[2].max((lib.h[k] - r.h).norm() / scale.h);
        d[3] = d[3].max(
            ((lib.q_r[k] - r.q_r).norm() / scale.q_r).max((lib.q_w[k] - r.q_w).norm() / scale.q_w),
        );
        let qe = lib.q_eta[k]
            .iter()
            .zip(&r.q_eta)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        d[4] = d[4].max(qe / scale.q_eta);
    }
    d
}

/// Scales: the size of the largest term of each quantity (so a relative error of 1e-12
/// is roundoff whatever cancels).
struct Scales {
    p: f64,
    h: f64,
    q_r: f64,
    q_w: f64,
    q_eta: f64,
}

fn scales(fb: &FlexibleBody, s: &State) -> Scales {
    let xmax = fb
        .mesh
        .nodes
        .iter()
        .map(|x| Vector3::from(*x).norm())
        .fold(0.0, f64::max);
    let sqm = fb.mass.sqrt();
    let ed: f64 = s.etad.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (v, w) = (s.v.norm(), s.w.norm());
    let jn = fb.j0.norm();
    Scales {
        p: fb.mass * (v + w * xmax) + sqm * ed,
        h: jn * w + fb.mass * xmax * v + sqm * xmax * ed,
        q_r: fb.mass * w * w * xmax + sqm * w * ed,
        q_w: jn * w * w + sqm * xmax * w * ed,
        q_eta: sqm * xmax * w * w + w * ed,
    }
}

fn check(name: &str, file: &ModalBody, model: &Path) {
    let n = file.modes.len();
    let fem_model = fem::Model::from_file(model).unwrap();
    let (_, all) = fem::assembly::assemble_with_unconstrained(&fem_model);
    let sel = ModeSelection {
        modes: None,
        damping_ratio: None,
        second_order: true,
        geometric_stiffening: false,
    };
    let fb = FlexibleBody::from_modal(name, 0, 0, file, &sel, name).unwrap();
    let no_gyro = without_gyroscopic_coupling(&fb);
    let first_order = FlexibleBody::from_modal(
        name,
        0,
        0,
        file,
        &ModeSelection {
            second_order: false,
            ..sel.clone()
        },
        name,
    )
    .unwrap();
    // Adams' "partial coupling": the first-order model without the gyroscopic coupling.
    let partial = without_gyroscopic_coupling(&first_order);
    let gyro_max = fb
        .mode_cross
        .cross
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max);
    let size = fb
        .mesh
        .nodes
        .iter()
        .map(|x| Vector3::from(*x).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "{name}: {n} modes, mass {:.4e}, largest |integral rho Phi_b x Phi_a| {gyro_max:.3e} (modal mass 1)",
        fb.mass
    );
    eprintln!(
        "  deformation | T | p | h | Q_r, Q_w | Q_eta   (relative deviation from the FE reference)"
    );
    let mut worst = [0.0f64; 5];
    for amp in [1e-3 * size, 3e-2 * size] {
        let s = state(file, amp, 1.0);
        let r = fe_reference(file, &all.m, &s);
        let sc = scales(&fb, &s);
        let d = deviations(&library(&fb, &s), &r, &sc);
        let d0 = deviations(&library(&no_gyro, &s), &r, &sc);
        eprintln!(
            "  {:.0e} of the size: {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e}   without the gyroscopic coupling: {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e}",
            amp / size, d[0], d[1], d[2], d[3], d[4], d0[0], d0[1], d0[2], d0[3], d0[4]
        );
        let r1 = fe_reference_first_order(file, &all.m, &s, &r);
        let d1 = deviations(&library(&first_order, &s), &r1, &sc);
        let d1p = deviations(&library(&partial, &s), &r1, &sc);
        eprintln!(
            "  without second-order coupling: {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e}   and without the gyroscopic coupling: {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e}",
            d1[0], d1[1], d1[2], d1[3], d1[4], d1p[0], d1p[1], d1p[2], d1p[3], d1p[4]
        );
        for k in 0..5 {
            worst[k] = worst[k].max(d1[k]);
        }
        for k in [0usize, 2, 3, 4] {
            assert!(
                d1p[k] > 1e3 * TOL,
                "{name}: the first-order model does not resolve the gyroscopic coupling in quantity {k}: {:e}",
                d1p[k]
            );
        }
        for k in 0..5 {
            worst[k] = worst[k].max(d[k]);
        }
        // Teeth: without the coupling the library misses the reference in T, h and the
        // forces by far more than the tolerance (p does not involve it).
        for k in [0usize, 2, 3, 4] {
            assert!(
                d0[k] > 1e3 * TOL,
                "{name}: the gyroscopic coupling is not resolved in quantity {k}: {:e}",
                d0[k]
            );
        }
    }
    assert!(
        worst.iter().all(|&e| e < TOL),
        "{name}: deviations from the FE reference {worst:?}"
    );
}

/// Roundoff: the library and the reference are the same sums in different orders
/// (measured <= 3e-15).
const TOL: f64 = 1e-12;

#[test]
fn folded_shell_inertia_is_the_fe_kinetic_energy_and_momentum() {
    let dir = temp_dir("folded");
    let (file, model) = folded_body(&dir);
    std::fs::remove_dir_all(&dir).ok();
    check("folded shell", &file, &model);
}

#[test]
fn satellite_panel_with_in_plane_static_modes_is_the_fe_kinetic_energy_and_momentum() {
    let dir = temp_dir("panel");
    let (file, model) = panel_body(&dir);
    std::fs::remove_dir_all(&dir).ok();
    check("satellite panel", &file, &model);
}
