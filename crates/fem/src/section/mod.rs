//! Shell sections: the through-thickness stiffness and inertia of a shell, built from
//! layers by classical laminate theory.
//!
//! Membrane forces N, moments M and transverse shear forces Q relate to the mid-surface
//! strains eps = [u,x, v,y, u,y + v,x], curvatures kappa and shear strains gamma by
//! `[N; M] = [[A, B], [B, D]] [eps; kappa]` and `Q = H gamma`, with
//! `A = sum Qbar_k (z_k - z_k-1)`, `B = 1/2 sum Qbar_k (z_k^2 - z_k-1^2)`,
//! `D = 1/3 sum Qbar_k (z_k^3 - z_k-1^3)` (Jones, *Mechanics of Composite Materials*, 4.2).
//! Transverse shear: `k G t` with k = 5/6 for homogeneous sections; for a sandwich the
//! core carries it, `G_core d^2 / t_core` with `d = t_core + t_skin` (Allen, *Analysis and
//! Design of Structural Sandwich Panels*, 1969, eq. 2.3; no correction factor).

mod laminate;

pub use laminate::{Lamina, Layer, SectionMatrices, ShellSection};

use crate::{FemError, Result};
use serde::Deserialize;

/// An orthotropic layer material in its principal axes (plane stress plus transverse
/// shear). `g13`, `g23` are the transverse shear moduli.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orthotropic {
    pub e1: f64,
    pub e2: f64,
    pub nu12: f64,
    pub g12: f64,
    pub g13: f64,
    pub g23: f64,
}

impl Orthotropic {
    pub fn isotropic(e: f64, nu: f64) -> Self {
        let g = e / (2.0 * (1.0 + nu));
        Self {
            e1: e,
            e2: e,
            nu12: nu,
            g12: g,
            g13: g,
            g23: g,
        }
    }

    /// Checks that the plane-stress stiffness is positive definite:
    /// E1, E2, G12 > 0 and nu12^2 < E1/E2 (so that 1 - nu12 nu21 > 0).
    pub fn validate(&self, context: &str) -> Result<()> {
        for (name, v) in [
            ("E1", self.e1),
            ("E2", self.e2),
            ("G12", self.g12),
            ("G13", self.g13),
            ("G23", self.g23),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(FemError::input(
                    context,
                    format!("{name} must be positive and finite, got {v}"),
                ));
            }
        }
        if !self.nu12.is_finite() || self.nu12 * self.nu12 >= self.e1 / self.e2 {
            return Err(FemError::input(
                context,
                format!(
                    "material is not positive definite: needs nu12^2 < E1/E2, got nu12 = {}, E1/E2 = {:.6}",
                    self.nu12,
                    self.e1 / self.e2
                ),
            ));
        }
        Ok(())
    }

    /// Plane-stress reduced stiffness Q in material axes, Voigt order [11, 22, 12] with
    /// engineering shear strain.
    pub fn reduced_stiffness(&self) -> [[f64; 3]; 3] {
        let nu21 = self.nu12 * self.e2 / self.e1;
        let den = 1.0 - self.nu12 * nu21;
        let q11 = self.e1 / den;
        let q22 = self.e2 / den;
        let q12 = self.nu12 * self.e2 / den;
        [[q11, q12, 0.0], [q12, q22, 0.0], [0.0, 0.0, self.g12]]
    }
}

/// A section as written in the model file (`[[section]]`), before validation.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum SectionSpec {
    Isotropic {
        elements: String,
        #[serde(rename = "E")]
        e: f64,
        nu: f64,
        density: f64,
        thickness: f64,
    },
    Orthotropic {
        elements: String,
        #[serde(rename = "E1")]
        e1: f64,
        #[serde(rename = "E2")]
        e2: f64,
        nu12: f64,
        #[serde(rename = "G12")]
        g12: f64,
        #[serde(rename = "G13")]
        g13: f64,
        #[serde(rename = "G23")]
        g23: f64,
        density: f64,
        thickness: f64,
        #[serde(default)]
        angle: f64,
    },
    Sandwich {
        elements: String,
        skin: SkinSpec,
        core: CoreSpec,
        #[serde(default)]
        angle: f64,
    },
    /// A general laminate, plies listed from the bottom (as NASTRAN's PCOMP).
    Laminate {
        elements: String,
        plies: Vec<PlySpec>,
        /// Height of the laminate's bottom face above the reference surface (NASTRAN
        /// PCOMP Z0); default `-t/2` (centred).
        z0: Option<f64>,
        #[serde(default)]
        angle: f64,
    },
}

/// One ply of a `laminate` section: orthotropic material, thickness, and its angle (deg)
/// from the laminate's 1-axis.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlySpec {
    #[serde(rename = "E1")]
    pub e1: f64,
    #[serde(rename = "E2")]
    pub e2: f64,
    pub nu12: f64,
    #[serde(rename = "G12")]
    pub g12: f64,
    #[serde(rename = "G13")]
    pub g13: f64,
    #[serde(rename = "G23")]
    pub g23: f64,
    pub density: f64,
    pub thickness: f64,
    #[serde(default)]
    pub angle: f64,
}

/// A validated ply: material, density, thickness, angle (radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ply {
    pub material: Orthotropic,
    pub density: f64,
    pub thickness: f64,
    pub angle: f64,
}

/// A laminate from plies stacked upwards from `z0`: A, B, D by laminate theory with each
/// ply's reduced stiffness turned by its angle (Jones 2.83), transverse shear
/// `H = 5/6 sum R^T diag(G13, G23) R t_k` (the homogeneous shear factor applied to the
/// thickness-weighted ply shear moduli), inertia from the densities.
pub fn laminate(plies: &[Ply], z0: f64, angle: f64) -> ShellSection {
    let mut layers = Vec::with_capacity(plies.len());
    let mut z = z0;
    let mut sum = ShellSection::from_layers(&[], [[0.0; 2]; 2], angle);
    for p in plies {
        let layer = Lamina {
            material: Some(p.material),
            density: p.density,
            z0: z,
            z1: z + p.thickness,
        };
        let t = p.thickness;
        let h = [[p.material.g13 * t, 0.0], [0.0, p.material.g23 * t]];
        let (a, b, d, hr) = ShellSection::from_layers(&[layer], h, 0.0).in_axes(p.angle);
        for i in 0..3 {
            for j in 0..3 {
                sum.a[i][j] += a[i][j];
                sum.b[i][j] += b[i][j];
                sum.d[i][j] += d[i][j];
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                sum.h[i][j] += laminate::SHEAR_CORRECTION * hr[i][j];
            }
        }
        layers.push(layer);
        z += t;
    }
    let mut mass = ShellSection::from_layers(&layers, sum.h, angle);
    for (l, p) in mass.layers.iter_mut().zip(plies) {
        l.angle = p.angle;
    }
    ShellSection {
        a: sum.a,
        b: sum.b,
        d: sum.d,
        ..mass
    }
}

/// One face sheet of a sandwich (both are equal).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SkinSpec {
    #[serde(rename = "E1")]
    pub e1: f64,
    #[serde(rename = "E2")]
    pub e2: f64,
    pub nu12: f64,
    #[serde(rename = "G12")]
    pub g12: f64,
    pub density: f64,
    pub thickness: f64,
}

/// The core of a sandwich: transverse shear moduli, density, thickness, and optional
/// in-plane stiffness (zero if absent, as for a honeycomb).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CoreSpec {
    #[serde(rename = "G13")]
    pub g13: f64,
    #[serde(rename = "G23")]
    pub g23: f64,
    pub density: f64,
    pub thickness: f64,
    #[serde(rename = "E1")]
    pub e1: Option<f64>,
    #[serde(rename = "E2")]
    pub e2: Option<f64>,
    pub nu12: Option<f64>,
    #[serde(rename = "G12")]
    pub g12: Option<f64>,
}

impl SectionSpec {
    /// The element set the section applies to.
    pub fn elements(&self) -> &str {
        match self {
            Self::Isotropic { elements, .. }
            | Self::Orthotropic { elements, .. }
            | Self::Sandwich { elements, .. }
            | Self::Laminate { elements, .. } => elements,
        }
    }

    /// Validates the values and builds the section. `context` names the table in errors.
    pub fn build(&self, context: &str) -> Result<ShellSection> {
        match *self {
            Self::Isotropic {
                e,
                nu,
                density,
                thickness,
                ..
            } => {
                if !(e.is_finite() && e > 0.0) {
                    return Err(FemError::input(
                        context,
                        format!("E must be positive, got {e}"),
                    ));
                }
                if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                    return Err(FemError::input(
                        context,
                        format!("nu must lie in (-1, 0.5), got {nu}"),
                    ));
                }
                positive(context, "thickness", thickness)?;
                non_negative(context, "density", density)?;
                let mat = Orthotropic::isotropic(e, nu);
                Ok(ShellSection::homogeneous(mat, density, thickness, 0.0))
            }
            Self::Orthotropic {
                e1,
                e2,
                nu12,
                g12,
                g13,
                g23,
                density,
                thickness,
                angle,
                ..
            } => {
                let mat = Orthotropic {
                    e1,
                    e2,
                    nu12,
                    g12,
                    g13,
                    g23,
                };
                mat.validate(context)?;
                positive(context, "thickness", thickness)?;
                non_negative(context, "density", density)?;
                finite(context, "angle", angle)?;
                Ok(ShellSection::homogeneous(
                    mat,
                    density,
                    thickness,
                    angle.to_radians(),
                ))
            }
            Self::Sandwich {
                ref skin,
                ref core,
                angle,
                ..
            } => {
                let skin_ctx = format!("{context}.skin");
                let core_ctx = format!("{context}.core");
                // Skin transverse shear does not enter (the core carries it); any positive
                // value passes validation.
                let skin_mat = Orthotropic {
                    e1: skin.e1,
                    e2: skin.e2,
                    nu12: skin.nu12,
                    g12: skin.g12,
                    g13: skin.g12,
                    g23: skin.g12,
                };
                skin_mat.validate(&skin_ctx)?;
                positive(&skin_ctx, "thickness", skin.thickness)?;
                non_negative(&skin_ctx, "density", skin.density)?;
                positive(&core_ctx, "thickness", core.thickness)?;
                positive(&core_ctx, "G13", core.g13)?;
                positive(&core_ctx, "G23", core.g23)?;
                non_negative(&core_ctx, "density", core.density)?;
                finite(context, "angle", angle)?;
                let core_in_plane = match (core.e1, core.e2, core.nu12, core.g12) {
                    (None, None, None, None) => None,
                    (Some(e1), Some(e2), Some(nu12), Some(g12)) => {
                        let m = Orthotropic {
                            e1,
                            e2,
                            nu12,
                            g12,
                            g13: core.g13,
                            g23: core.g23,
                        };
                        m.validate(&core_ctx)?;
                        Some(m)
                    }
                    _ => {
                        return Err(FemError::input(
                            core_ctx,
                            "in-plane core stiffness needs all of E1, E2, nu12, G12, or none",
                        ))
                    }
                };
                Ok(ShellSection::sandwich(
                    skin_mat,
                    skin.density,
                    skin.thickness,
                    (core.g13, core.g23),
                    core_in_plane,
                    core.density,
                    core.thickness,
                    angle.to_radians(),
                ))
            }
            Self::Laminate {
                ref plies,
                z0,
                angle,
                ..
            } => build_laminate(context, plies, z0, angle),
        }
    }
}

fn build_laminate(
    context: &str,
    plies: &[PlySpec],
    z0: Option<f64>,
    angle: f64,
) -> Result<ShellSection> {
    if plies.is_empty() {
        return Err(FemError::input(
            context,
            "a laminate needs at least one ply",
        ));
    }
    let mut built = Vec::with_capacity(plies.len());
    for (i, p) in plies.iter().enumerate() {
        let c = format!("{context}.plies[{i}]");
        let material = Orthotropic {
            e1: p.e1,
            e2: p.e2,
            nu12: p.nu12,
            g12: p.g12,
            g13: p.g13,
            g23: p.g23,
        };
        material.validate(&c)?;
        positive(&c, "thickness", p.thickness)?;
        non_negative(&c, "density", p.density)?;
        finite(&c, "angle", p.angle)?;
        built.push(Ply {
            material,
            density: p.density,
            thickness: p.thickness,
            angle: p.angle.to_radians(),
        });
    }
    finite(context, "angle", angle)?;
    let t: f64 = built.iter().map(|p| p.thickness).sum();
    let z0 = match z0 {
        Some(z) => {
            finite(context, "z0", z)?;
            z
        }
        None => -t / 2.0,
    };
    Ok(laminate(&built, z0, angle.to_radians()))
}

fn finite(ctx: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FemError::input(
            ctx,
            format!("{key} must be finite, got {v}"),
        ))
    }
}
fn positive(ctx: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(FemError::input(
            ctx,
            format!("{key} must be positive, got {v}"),
        ))
    }
}
fn non_negative(ctx: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(FemError::input(
            ctx,
            format!("{key} must be zero or positive, got {v}"),
        ))
    }
}
