//! Shell properties to fem sections: PSHELL (MID1/MID2/MID3 with 12I/T**3 and TS/T, NSM)
//! and PCOMP (a general laminate, or the sandwich section for a skin-core-skin layup).
//! Sections are returned in their material axes; the element orientation turns them.

use super::cards::{Material, Pcomp, Pshell};
use crate::section::{laminate, Orthotropic, Ply, ShellSection};
use crate::{FemError, Result};
use std::collections::BTreeMap;

/// Materials by ID with the location of their card.
pub type Materials = BTreeMap<i64, (Material, String)>;

/// "Blank implies infinite" transverse shear (QRG MAT8 G1Z/G2Z; PSHELL without MID3) is
/// approximated by this multiple of the in-plane shear modulus G12: the MITC4 element
/// needs a finite shear stiffness, and 1000 G12 is already Kirchhoff-like.
pub const RIGID_SHEAR_FACTOR: f64 = 1000.0;

/// A built section and whether it is rotation-invariant (only MAT1 materials).
pub struct Built {
    pub section: ShellSection,
    pub isotropic: bool,
}

fn material<'a>(mats: &'a Materials, mid: i64, ctx: &str) -> Result<(&'a Material, &'a str)> {
    mats.get(&mid)
        .map(|(m, at)| (m, at.as_str()))
        .ok_or_else(|| {
            FemError::input(
                ctx,
                format!("material {mid} is not a MAT1 or MAT8 card of the deck"),
            )
        })
}

/// The material in the fem's orthotropic form; blank MAT8 G1Z/G2Z become rigid-like.
/// `ctx` names the reference in errors.
fn orthotropic(
    (m, at): (&Material, &str),
    ctx: &str,
    notes: &mut Vec<String>,
) -> Result<Orthotropic> {
    let o = match *m {
        Material::Isotropic { e, g, nu, .. } => Orthotropic {
            e1: e,
            e2: e,
            nu12: nu,
            g12: g,
            g13: g,
            g23: g,
        },
        Material::Orthotropic {
            e1,
            e2,
            nu12,
            g12,
            g1z,
            g2z,
            ..
        } => {
            if g1z.is_none() || g2z.is_none() {
                notes.push(format!("{at}: G1Z/G2Z blank (infinite transverse shear modulus in NASTRAN): {RIGID_SHEAR_FACTOR} x G12 used"));
            }
            Orthotropic {
                e1,
                e2,
                nu12,
                g12,
                g13: g1z.unwrap_or(RIGID_SHEAR_FACTOR * g12),
                g23: g2z.unwrap_or(RIGID_SHEAR_FACTOR * g12),
            }
        }
        Material::Anisotropic { .. } => {
            return Err(FemError::input(
                ctx,
                format!("{at}: a MAT2 material is supported only as a PSHELL MID1, MID2 or MID3"),
            ))
        }
    };
    o.validate(ctx)?;
    Ok(o)
}

fn density(m: &Material) -> f64 {
    match *m {
        Material::Isotropic { rho, .. }
        | Material::Orthotropic { rho, .. }
        | Material::Anisotropic { rho, .. } => rho,
    }
}

/// A plane-stress stiffness (3 x 3) and a transverse shear matrix (2 x 2).
type PlaneAndShear = ([[f64; 3]; 3], [[f64; 2]; 2]);

/// The plane-stress stiffness of a PSHELL material (MAT2: as given) and its transverse
/// shear matrix (MAT1: G; MAT8: G1Z, G2Z; MAT2: G11, G12, G22). A MAT2 must be positive
/// definite in the role it has (`shear`: MID3, its 2 x 2 part).
fn plane_and_shear(
    m: (&Material, &str),
    ctx: &str,
    notes: &mut Vec<String>,
    shear: bool,
) -> Result<PlaneAndShear> {
    if let Material::Anisotropic { g, .. } = *m.0 {
        let d2 = g[0][0] * g[1][1] - g[0][1] * g[0][1];
        let d3 = g[0][0] * (g[1][1] * g[2][2] - g[1][2] * g[1][2])
            - g[0][1] * (g[0][1] * g[2][2] - g[1][2] * g[0][2])
            + g[0][2] * (g[0][1] * g[1][2] - g[1][1] * g[0][2]);
        if !(g[0][0] > 0.0 && d2 > 0.0 && (shear || d3 > 0.0) && d3.is_finite()) {
            return Err(FemError::input(
                ctx,
                format!("{}: MAT2 matrix is not positive definite", m.1),
            ));
        }
        return Ok((g, [[g[0][0], g[0][1]], [g[0][1], g[1][1]]]));
    }
    let o = orthotropic(m, ctx, notes)?;
    Ok((o.reduced_stiffness(), [[o.g13, 0.0], [0.0, o.g23]]))
}

fn scaled3(q: [[f64; 3]; 3], s: f64) -> [[f64; 3]; 3] {
    q.map(|r| r.map(|v| v * s))
}

/// PSHELL (QRG): membrane `A = T G(MID1)`, bending `D = 12I/T**3 T^3/12 G(MID2)`,
/// transverse shear `H = TS/T T G(MID3)` (MAT1: G; MAT8: G1Z, G2Z; MAT2: G11, G12,
/// G22), mass
/// `RHO(MID1) T + NSM` per area; rotary inertia `RHO(MID1) T^3/12` (the fem's consistent
/// mass includes it, as the TOML sections do). MID1 and MID2 are required (the MITC4
/// element has no membrane-only or bending-only form); MID3 blank (NASTRAN: no
/// transverse shear flexibility) is approximated by `RIGID_SHEAR_FACTOR` x G12 of MID2.
pub fn pshell(p: &Pshell, mats: &Materials, notes: &mut Vec<String>) -> Result<Built> {
    let ctx = |f: &str| format!("{} field {f}", p.at);
    let (Some(mid1), Some(mid2)) = (p.mid1, p.mid2) else {
        return Err(FemError::input(&p.at, "PSHELL needs MID1 (membrane) and MID2 (bending): membrane-only or bending-only shells are not supported"));
    };
    if !(p.t.is_finite() && p.t > 0.0) {
        return Err(FemError::input(
            ctx("4 (T)"),
            format!("must be positive, got {}", p.t),
        ));
    }
    for (v, f) in [(p.bending, "6 (12I/T**3)"), (p.ts_t, "8 (TS/T)")] {
        if !(v.is_finite() && v > 0.0) {
            return Err(FemError::input(
                ctx(f),
                format!("must be positive, got {v}"),
            ));
        }
    }
    let (c1, c2) = (ctx("3 (MID1)"), ctx("5 (MID2)"));
    let (m1, m2) = (material(mats, mid1, &c1)?, material(mats, mid2, &c2)?);
    let (q1, _) = plane_and_shear(m1, &c1, notes, false)?;
    let (q2, _) = plane_and_shear(m2, &c2, notes, false)?;
    let (m1, m2) = (m1.0, m2.0);
    let t = p.t;
    let (g3, iso3) = match p.mid3 {
        Some(mid3) => {
            let m3 = material(mats, mid3, &ctx("7 (MID3)"))?;
            let (_, g3) = plane_and_shear(m3, &ctx("7 (MID3)"), notes, true)?;
            (g3, matches!(m3.0, Material::Isotropic { .. }))
        }
        None => {
            notes.push(format!("{}: MID3 blank (no transverse shear flexibility in NASTRAN): {RIGID_SHEAR_FACTOR} x G12 of MID2 used", p.at));
            let g = RIGID_SHEAR_FACTOR * q2[2][2];
            ([[g, 0.0], [0.0, g]], true)
        }
    };
    let ts = p.ts_t * t;
    let rho = density(m1);
    let nsm = p.nsm;
    if !(nsm.is_finite() && nsm >= 0.0 && rho.is_finite() && rho >= 0.0) {
        return Err(FemError::input(
            &p.at,
            format!("RHO of MID1 and NSM must be zero or positive, got {rho} and {nsm}"),
        ));
    }
    let section = ShellSection {
        a: scaled3(q1, t),
        b: [[0.0; 3]; 3],
        d: scaled3(q2, p.bending * t.powi(3) / 12.0),
        h: g3.map(|r| r.map(|v| ts * v)),
        m0: rho * t + nsm,
        m1: 0.0,
        m2: rho * t.powi(3) / 12.0,
        thickness: t,
        angle: 0.0,
        // Stress recovery's layer: one homogeneous layer when membrane and bending share
        // one MAT1/MAT8 with 12I/T**3 = 1 (else the section is known by its matrices).
        layers: match (mid1 == mid2 && p.bending == 1.0, m1) {
            (true, Material::Isotropic { .. } | Material::Orthotropic { .. }) => {
                vec![crate::section::Layer {
                    material: orthotropic((m1, &p.at), &p.at, &mut Vec::new()).ok(),
                    z0: -t / 2.0,
                    z1: t / 2.0,
                    angle: 0.0,
                }]
            }
            _ => Vec::new(),
        },
        core_lever: None,
    };
    let isotropic = iso3
        && matches!(m1, Material::Isotropic { .. })
        && matches!(m2, Material::Isotropic { .. });
    Ok(Built { section, isotropic })
}

/// PCOMP (QRG): plies from the bottom face at Z0 (default -T/2), each ply's material
/// turned by THETAi. A layup of three plies whose outer two are equal (MID, T, THETA),
/// with a thicker middle ply at the same THETA whose E1 and E2 are below 1/100 of the
/// skins', centred (Z0 blank or -T/2), is the sandwich section (the core carries the
/// transverse shear, `G_core d^2 / t_core`); every other layup is the general laminate
/// ([`crate::section::laminate`], shear `5/6 sum G t`). NSM adds to the mass per area.
pub fn pcomp(p: &Pcomp, mats: &Materials, notes: &mut Vec<String>) -> Result<Built> {
    let mut plies = Vec::with_capacity(p.plies.len());
    let mut isotropic = true;
    for (k, ply) in p.plies.iter().enumerate() {
        let ctx = format!("{} ply {}", p.at, k + 1);
        let m = material(mats, ply.mid, &ctx)?;
        isotropic &= matches!(m.0, Material::Isotropic { .. });
        let rho = density(m.0);
        if !(rho.is_finite() && rho >= 0.0 && ply.theta.is_finite()) {
            return Err(FemError::input(
                ctx,
                "RHO must be zero or positive and THETA finite",
            ));
        }
        plies.push(Ply {
            material: orthotropic(m, &ctx, notes)?,
            density: rho,
            thickness: ply.t,
            angle: ply.theta.to_radians(),
        });
    }
    let t: f64 = plies.iter().map(|q| q.thickness).sum();
    let z0 = p.z0.unwrap_or(-t / 2.0);
    if !(z0.is_finite() && p.nsm.is_finite() && p.nsm >= 0.0) {
        return Err(FemError::input(
            &p.at,
            "Z0 must be finite and NSM zero or positive",
        ));
    }
    let mut section = match sandwich_of(&plies, z0, t) {
        Some(s) => s,
        None => laminate(&plies, z0, 0.0),
    };
    section.m0 += p.nsm;
    Ok(Built { section, isotropic })
}

/// The sandwich section of a skin-core-skin layup (see [`pcomp`]), if it is one.
fn sandwich_of(plies: &[Ply], z0: f64, t: f64) -> Option<ShellSection> {
    let [s1, core, s2] = plies else { return None };
    let soft =
        core.material.e1 <= 1e-2 * s1.material.e1 && core.material.e2 <= 1e-2 * s1.material.e2;
    let symmetric = s1 == s2 && core.angle == s1.angle && core.thickness > s1.thickness;
    if !(soft && symmetric && z0 == -t / 2.0) {
        return None;
    }
    Some(ShellSection::sandwich(
        s1.material,
        s1.density,
        s1.thickness,
        (core.material.g13, core.material.g23),
        Some(core.material),
        core.density,
        core.thickness,
        s1.angle,
    ))
}
