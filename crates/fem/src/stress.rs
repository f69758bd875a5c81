//! Stress recovery from a displacement field: per element, at its four 2x2 Gauss points
//! and its centroid, the generalised strains of the shell (element axes), and from them
//! the in-plane stresses of every layer at its bottom and top (and a single layer's
//! middle) in the layer's material axes, with von Mises, and the transverse shear.
//!
//! - Strains: `eps(z) = eps0 + z kappa` (Mindlin; the element's own strain rows,
//!   `element::strain_rows`, MITC4 transverse shear), from the element DOFs
//!   `u_E = R_EW u_W` per node, with the warp links of `element::warp_correction`.
//! - In-plane stress of a layer in its material axes (angle psi from the element x
//!   axis): `eps_12 = T(psi) eps_xy` (engineering strains, Jones eq. 2.83's T),
//!   `sigma_12 = Q eps_12` with the layer's reduced stiffness Q (Jones eq. 2.61).
//! - Von Mises of plane stress: `sqrt(s11^2 - s11 s22 + s22^2 + 3 t12^2)`.
//! - Transverse shear: the shear force `Q = H gamma` per unit length; a sandwich's core
//!   carries it as `tau = Q / d`, d the distance between the skins' mid-planes (Allen,
//!   *Analysis and Design of Structural Sandwich Panels*, 1969, ch. 2); other sections
//!   report the mean `Q / t`. Material axes: `(tau_13, tau_23) = R(psi) (tau_xz, tau_yz)`.

use crate::element::{strain_rows, tying_rows, ELEMENT_DOFS, GAUSS2};
use crate::section::ShellSection;
use crate::Model;

/// The points of an element where stresses are recovered: the 2x2 Gauss points (in
/// `element::GAUSS2`'s order), then the centroid.
pub const POINTS: [(f64, f64); 5] = [GAUSS2[0], GAUSS2[1], GAUSS2[2], GAUSS2[3], (0.0, 0.0)];

/// The generalised strains at a point, element axes: membrane `[eps_x, eps_y,
/// gamma_xy]`, curvature `[kappa_x, kappa_y, kappa_xy]`, transverse shear `[gamma_xz,
/// gamma_yz]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShellStrain {
    pub membrane: [f64; 3],
    pub curvature: [f64; 3],
    pub shear: [f64; 2],
}

/// In-plane stress of a layer at one height, its material axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlyStress {
    /// The layer (index into the section's layers) and the height.
    pub layer: usize,
    pub z: f64,
    pub s11: f64,
    pub s22: f64,
    pub t12: f64,
    pub von_mises: f64,
}

/// The stresses at one point of an element.
#[derive(Clone, Debug, PartialEq)]
pub struct PointStress {
    /// Every layer with a material: bottom then top (a single layer: bottom, middle, top).
    pub surfaces: Vec<PlyStress>,
    /// Transverse shear `[tau_13, tau_23]` in the section's material axes: a sandwich's
    /// core shear, else the section's mean.
    pub transverse_shear: [f64; 2],
    /// Whether `transverse_shear` is a sandwich core's.
    pub core: bool,
}

impl PointStress {
    /// The largest von Mises stress over the surfaces (the face sheets of a sandwich).
    pub fn peak_von_mises(&self) -> f64 {
        self.surfaces.iter().fold(0.0, |m, s| m.max(s.von_mises))
    }

    /// `|tau|` of the transverse shear.
    pub fn shear_magnitude(&self) -> f64 {
        self.transverse_shear[0].hypot(self.transverse_shear[1])
    }
}

/// The element DOFs (element axes, warp links applied) of element `e` in the nodal
/// displacement field `u` (six per model node, world axes).
fn element_dofs(model: &Model, e: usize, u: &[f64]) -> [f64; ELEMENT_DOFS] {
    let f = &model.frames[e];
    let r = &f.r_ew;
    let mut ue = [0.0; ELEMENT_DOFS];
    for (i, &n) in model.mesh.elements[e].nodes.iter().enumerate() {
        for (block, off) in [(0usize, 0usize), (3, 3)] {
            for a in 0..3 {
                ue[6 * i + block + a] = (0..3).map(|b| r[a][b] * u[6 * n + off + b]).sum();
            }
        }
        // The warp links carry the node's motion to the mean plane.
        let h = f.warp[i];
        ue[6 * i] -= h * ue[6 * i + 4];
        ue[6 * i + 1] += h * ue[6 * i + 3];
    }
    ue
}

/// The generalised strains of element `e` at [`POINTS`] in the nodal field `u`.
pub fn element_strains(model: &Model, e: usize, u: &[f64]) -> [ShellStrain; 5] {
    strains_at(model, e, u, POINTS)
}

/// The generalised strains of element `e` at the natural coordinates `points`.
fn strains_at<const N: usize>(
    model: &Model,
    e: usize,
    u: &[f64],
    points: [(f64, f64); N],
) -> [ShellStrain; N] {
    let xy = &model.frames[e].xy;
    let ties = tying_rows(xy);
    let ue = element_dofs(model, e, u);
    points.map(|(xi, eta)| {
        let (rows, _) = strain_rows(xy, &ties, xi, eta);
        let g: [f64; 8] = rows.map(|row| row.iter().zip(&ue).map(|(b, u)| b * u).sum());
        ShellStrain {
            membrane: [g[0], g[1], g[2]],
            curvature: [g[3], g[4], g[5]],
            shear: [g[6], g[7]],
        }
    })
}

/// The stresses of element `e`'s section at strains `eps`.
fn element_stress(model: &Model, e: usize, eps: &ShellStrain) -> PointStress {
    let section = &model.sections[model.element_section[e]];
    let (_, _, _, h) = model.element_section(e);
    section_stress(section, model.material_angle(e), &h, eps)
}

/// The stresses of element `e` at its centroid in the nodal field `u`.
pub fn centroid_stress(model: &Model, e: usize, u: &[f64]) -> PointStress {
    let [eps] = strains_at(model, e, u, [(0.0, 0.0)]);
    element_stress(model, e, &eps)
}

/// The membrane stress resultants `N = A eps0 + B kappa` (force per length, element axes,
/// `[Nxx, Nyy, Nxy]`) of every element at its centroid in the nodal field `u` (six per
/// model node, world axes): what [`crate::assembly::assemble_geometric`] takes.
pub fn membrane_resultants(model: &Model, u: &[f64]) -> Vec<[f64; 3]> {
    (0..model.mesh.elements.len())
        .map(|e| {
            let [eps] = strains_at(model, e, u, [(0.0, 0.0)]);
            let (a, b, _, _) = model.element_section(e);
            std::array::from_fn(|i| {
                (0..3)
                    .map(|j| a[i][j] * eps.membrane[j] + b[i][j] * eps.curvature[j])
                    .sum()
            })
        })
        .collect()
}

/// Engineering strains `[eps_x, eps_y, gamma_xy]` in axes turned by `psi` (Jones 2.83).
fn rotate_strain(e: [f64; 3], psi: f64) -> [f64; 3] {
    let (s, c) = psi.sin_cos();
    [
        c * c * e[0] + s * s * e[1] + c * s * e[2],
        s * s * e[0] + c * c * e[1] - c * s * e[2],
        -2.0 * c * s * e[0] + 2.0 * c * s * e[1] + (c * c - s * s) * e[2],
    ]
}

/// The stresses of `section` at one point with strains `eps` (element axes); `psi` is
/// the angle from the element x axis to the section's material 1-axis, `h` the section's
/// transverse shear matrix in element axes.
pub fn section_stress(
    section: &ShellSection,
    psi: f64,
    h: &[[f64; 2]; 2],
    eps: &ShellStrain,
) -> PointStress {
    let at = |layer: usize, z: f64| -> Option<PlyStress> {
        let l = &section.layers[layer];
        let q = l.material?.reduced_stiffness();
        let exy = [0, 1, 2].map(|k| eps.membrane[k] + z * eps.curvature[k]);
        let e12 = rotate_strain(exy, psi + l.angle);
        let s = [0, 1, 2].map(|i| (0..3).map(|j| q[i][j] * e12[j]).sum::<f64>());
        let von_mises = (s[0] * s[0] - s[0] * s[1] + s[1] * s[1] + 3.0 * s[2] * s[2]).sqrt();
        Some(PlyStress {
            layer,
            z,
            s11: s[0],
            s22: s[1],
            t12: s[2],
            von_mises,
        })
    };
    let single = section.layers.len() == 1;
    let mut surfaces = Vec::new();
    for (k, l) in section.layers.iter().enumerate() {
        let mut zs = vec![l.z0, l.z1];
        if single {
            zs.insert(1, 0.5 * (l.z0 + l.z1));
        }
        surfaces.extend(zs.into_iter().filter_map(|z| at(k, z)));
    }
    let q = [0, 1].map(|i| h[i][0] * eps.shear[0] + h[i][1] * eps.shear[1]);
    let lever = section.core_lever.unwrap_or(section.thickness).max(1e-300);
    let (s, c) = psi.sin_cos();
    let (txz, tyz) = (q[0] / lever, q[1] / lever);
    PointStress {
        surfaces,
        transverse_shear: [c * txz + s * tyz, -s * txz + c * tyz],
        core: section.core_lever.is_some(),
    }
}

/// The stresses of every element at its [`POINTS`] in the nodal field `u` (six per
/// model node, world axes): `out[e][p]`.
pub fn stresses(model: &Model, u: &[f64]) -> Vec<[PointStress; 5]> {
    (0..model.mesh.elements.len())
        .map(|e| element_strains(model, e, u).map(|eps| element_stress(model, e, &eps)))
        .collect()
}

/// Where a peak occurs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Peak {
    pub value: f64,
    pub element: usize,
    /// Index into [`POINTS`] (4: the centroid).
    pub point: usize,
    /// The layer (von Mises only).
    pub layer: usize,
}

/// The field's peaks: the largest von Mises over every layer surface, and the largest
/// transverse shear magnitude (a sandwich core's where the section is one).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Peaks {
    pub von_mises: Peak,
    pub transverse_shear: Peak,
}

/// The peaks of `st` (as [`stresses`] returns it).
pub fn peaks(st: &[[PointStress; 5]]) -> Peaks {
    let zero = Peak {
        value: 0.0,
        element: 0,
        point: 0,
        layer: 0,
    };
    let (mut vm, mut sh) = (zero, zero);
    for (e, points) in st.iter().enumerate() {
        for (p, ps) in points.iter().enumerate() {
            for s in &ps.surfaces {
                if s.von_mises > vm.value {
                    vm = Peak {
                        value: s.von_mises,
                        element: e,
                        point: p,
                        layer: s.layer,
                    };
                }
            }
            if ps.shear_magnitude() > sh.value {
                sh = Peak {
                    value: ps.shear_magnitude(),
                    element: e,
                    point: p,
                    layer: 0,
                };
            }
        }
    }
    Peaks {
        von_mises: vm,
        transverse_shear: sh,
    }
}

/// The CSV header of [`write_csv`].
pub const CSV_HEADER: &str = "element,point,layer,z,s11,s22,t12,von_mises,tau13,tau23,core";

/// One row per element, point (`g1`..`g4`, `centroid`) and layer surface
/// (docs/stress-output.md); the transverse shear repeats on each row of a point.
pub fn write_csv(st: &[[PointStress; 5]], w: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    const NAMES: [&str; 5] = ["g1", "g2", "g3", "g4", "centroid"];
    for (e, points) in st.iter().enumerate() {
        for (p, ps) in points.iter().enumerate() {
            for s in &ps.surfaces {
                writeln!(
                    w,
                    "{e},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
                    NAMES[p],
                    s.layer,
                    s.z,
                    s.s11,
                    s.s22,
                    s.t12,
                    s.von_mises,
                    ps.transverse_shear[0],
                    ps.transverse_shear[1],
                    ps.core
                )?;
            }
        }
    }
    Ok(())
}
