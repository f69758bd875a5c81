//! Classical laminate theory: A, B, D from layers, and their rotation into element axes.

use super::Orthotropic;

/// One layer between heights `z0 < z1` (measured from the reference surface).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lamina {
    /// `None` for a layer that adds mass but no in-plane stiffness (a honeycomb core).
    pub material: Option<Orthotropic>,
    pub density: f64,
    pub z0: f64,
    pub z1: f64,
}

/// One layer of a section as stress recovery needs it: its material (none for a core
/// without in-plane stiffness), its heights and its angle (radians) from the section's
/// material 1-axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    pub material: Option<Orthotropic>,
    pub z0: f64,
    pub z1: f64,
    pub angle: f64,
}

/// A shell section in its material axes: membrane `a`, coupling `b`, bending `d`
/// (Voigt [xx, yy, xy], engineering shear), transverse shear `h` ([xz, yz]) and the
/// through-thickness inertia `m0 = int rho dz`, `m1 = int rho z dz`, `m2 = int rho z^2 dz`.
/// `angle` (radians) turns the material 1-axis from the model's reference direction.
/// `layers` and `core_lever` are what stress recovery reads (the stress module).
#[derive(Clone, Debug, PartialEq)]
pub struct ShellSection {
    pub a: [[f64; 3]; 3],
    pub b: [[f64; 3]; 3],
    pub d: [[f64; 3]; 3],
    pub h: [[f64; 2]; 2],
    pub m0: f64,
    pub m1: f64,
    pub m2: f64,
    pub thickness: f64,
    pub angle: f64,
    /// The layers, bottom to top (empty for a section given by its matrices).
    pub layers: Vec<Layer>,
    /// A sandwich's lever arm `d = tc + ts` between the skins' mid-planes: the core
    /// carries the transverse shear force `Q = H gamma` as `tau = Q / d`.
    pub core_lever: Option<f64>,
}

/// Section matrices A, B, D (3x3) and H (2x2) in some axes.
pub type SectionMatrices = ([[f64; 3]; 3], [[f64; 3]; 3], [[f64; 3]; 3], [[f64; 2]; 2]);

/// Shear correction factor for homogeneous sections (Reissner/Mindlin, 5/6).
pub const SHEAR_CORRECTION: f64 = 5.0 / 6.0;

impl ShellSection {
    /// A, B, D and inertia of a stack of layers; `h` is given separately because the
    /// transverse shear model differs between homogeneous and sandwich sections.
    pub fn from_layers(layers: &[Lamina], h: [[f64; 2]; 2], angle: f64) -> Self {
        let mut s = Self {
            a: [[0.0; 3]; 3],
            b: [[0.0; 3]; 3],
            d: [[0.0; 3]; 3],
            h,
            m0: 0.0,
            m1: 0.0,
            m2: 0.0,
            thickness: 0.0,
            angle,
            layers: Vec::with_capacity(layers.len()),
            core_lever: None,
        };
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for l in layers {
            let q = l.material.map_or([[0.0; 3]; 3], |m| m.reduced_stiffness());
            let (z0, z1) = (l.z0, l.z1);
            let (d1, d2, d3) = (
                z1 - z0,
                (z1 * z1 - z0 * z0) / 2.0,
                (z1.powi(3) - z0.powi(3)) / 3.0,
            );
            for i in 0..3 {
                for j in 0..3 {
                    s.a[i][j] += q[i][j] * d1;
                    s.b[i][j] += q[i][j] * d2;
                    s.d[i][j] += q[i][j] * d3;
                }
            }
            s.layers.push(Layer {
                material: l.material,
                z0,
                z1,
                angle: 0.0,
            });
            s.m0 += l.density * d1;
            s.m1 += l.density * d2;
            s.m2 += l.density * d3;
            zmin = zmin.min(z0);
            zmax = zmax.max(z1);
        }
        s.thickness = zmax - zmin;
        s
    }

    /// A single homogeneous orthotropic layer of thickness `t`, shear `k G t`, k = 5/6.
    pub fn homogeneous(mat: Orthotropic, density: f64, t: f64, angle: f64) -> Self {
        let layer = Lamina {
            material: Some(mat),
            density,
            z0: -t / 2.0,
            z1: t / 2.0,
        };
        let k = SHEAR_CORRECTION * t;
        Self::from_layers(&[layer], [[k * mat.g13, 0.0], [0.0, k * mat.g23]], angle)
    }

    /// Two equal skins of thickness `ts` on a core of thickness `tc`. The core carries the
    /// transverse shear `G d^2 / tc`, `d = tc + ts`, and adds its mass (and in-plane
    /// stiffness if given).
    #[allow(clippy::too_many_arguments)]
    pub fn sandwich(
        skin: Orthotropic,
        skin_density: f64,
        ts: f64,
        core_shear: (f64, f64),
        core_in_plane: Option<Orthotropic>,
        core_density: f64,
        tc: f64,
        angle: f64,
    ) -> Self {
        let half = tc / 2.0;
        let layers = [
            Lamina {
                material: Some(skin),
                density: skin_density,
                z0: -half - ts,
                z1: -half,
            },
            Lamina {
                material: core_in_plane,
                density: core_density,
                z0: -half,
                z1: half,
            },
            Lamina {
                material: Some(skin),
                density: skin_density,
                z0: half,
                z1: half + ts,
            },
        ];
        let d = tc + ts;
        let h = [
            [core_shear.0 * d * d / tc, 0.0],
            [0.0, core_shear.1 * d * d / tc],
        ];
        Self {
            core_lever: Some(d),
            ..Self::from_layers(&layers, h, angle)
        }
    }

    /// The section matrices in axes whose x-axis lies at angle `-psi` from the material
    /// 1-axis, i.e. `psi` is the angle from the element x-axis to the material 1-axis.
    /// `Abar = T^T A T` with the engineering-strain transformation T(psi) (Jones eq. 2.83).
    pub fn in_axes(&self, psi: f64) -> SectionMatrices {
        let (s, c) = psi.sin_cos();
        let t = [
            [c * c, s * s, c * s],
            [s * s, c * c, -c * s],
            [-2.0 * c * s, 2.0 * c * s, c * c - s * s],
        ];
        let r = [[c, s], [-s, c]];
        (
            congruence3(&self.a, &t),
            congruence3(&self.b, &t),
            congruence3(&self.d, &t),
            congruence2(&self.h, &r),
        )
    }
}

/// `T^T X T` for 3x3 matrices.
fn congruence3(x: &[[f64; 3]; 3], t: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let mut v = 0.0;
            for k in 0..3 {
                for l in 0..3 {
                    v += t[k][i] * x[k][l] * t[l][j];
                }
            }
            out[i][j] = v;
        }
    }
    out
}

fn congruence2(x: &[[f64; 2]; 2], t: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let mut out = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            let mut v = 0.0;
            for k in 0..2 {
                for l in 0..2 {
                    v += t[k][i] * x[k][l] * t[l][j];
                }
            }
            out[i][j] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn isotropic_plate_constants() {
        // D = E h^3 / (12 (1 - nu^2)), A = E h / (1 - nu^2): Timoshenko & Woinowsky-Krieger.
        let (e, nu, h) = (70e9, 0.3, 0.01);
        let s = ShellSection::homogeneous(Orthotropic::isotropic(e, nu), 2700.0, h, 0.0);
        let d = e * h.powi(3) / (12.0 * (1.0 - nu * nu));
        assert_relative_eq!(s.d[0][0], d, max_relative = 1e-14);
        assert_relative_eq!(s.d[0][1], nu * d, max_relative = 1e-14);
        assert_relative_eq!(s.d[2][2], (1.0 - nu) / 2.0 * d, max_relative = 1e-14);
        assert_relative_eq!(s.a[0][0], e * h / (1.0 - nu * nu), max_relative = 1e-14);
        assert!(s.b.iter().flatten().all(|v| v.abs() < 1e-6));
        assert_relative_eq!(s.m2, 2700.0 * h.powi(3) / 12.0, max_relative = 1e-14);
    }

    #[test]
    fn isotropic_is_invariant_under_rotation() {
        let s = ShellSection::homogeneous(Orthotropic::isotropic(1e7, 0.25), 1.0, 0.1, 0.0);
        let (a, _, d, h) = s.in_axes(0.7);
        for i in 0..3 {
            for j in 0..3 {
                assert_relative_eq!(a[i][j], s.a[i][j], epsilon = 1e-9 * s.a[0][0]);
                assert_relative_eq!(d[i][j], s.d[i][j], epsilon = 1e-9 * s.d[0][0]);
            }
        }
        assert_relative_eq!(h[0][1], 0.0, epsilon = 1e-9 * s.h[0][0]);
    }

    #[test]
    fn rotation_by_90_degrees_swaps_axes() {
        let m = Orthotropic {
            e1: 10.0,
            e2: 2.0,
            nu12: 0.3,
            g12: 1.0,
            g13: 0.8,
            g23: 0.5,
        };
        let s = ShellSection::homogeneous(m, 1.0, 1.0, 0.0);
        let (a, _, _, h) = s.in_axes(std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(a[0][0], s.a[1][1], max_relative = 1e-12);
        assert_relative_eq!(a[1][1], s.a[0][0], max_relative = 1e-12);
        assert_relative_eq!(h[0][0], s.h[1][1], max_relative = 1e-12);
    }

    #[test]
    fn sandwich_parallel_axis_bending() {
        // Thin-skin sandwich: D11 ~ E' ts d^2 / 2 plus the skins' own bending (Allen 1969).
        let skin = Orthotropic {
            e1: 7e10,
            e2: 7e10,
            nu12: 0.3,
            g12: 2.7e10,
            g13: 2.7e10,
            g23: 2.7e10,
        };
        let (ts, tc) = (0.5e-3, 20e-3);
        let s = ShellSection::sandwich(skin, 2700.0, ts, (1e8, 5e7), None, 50.0, tc, 0.0);
        let q11 = 7e10 / (1.0 - 0.09);
        let d = tc + ts;
        let exact = q11 * (ts * d * d / 2.0 + ts.powi(3) / 6.0);
        assert_relative_eq!(s.d[0][0], exact, max_relative = 1e-12);
        assert_relative_eq!(s.h[0][0], 1e8 * d * d / tc, max_relative = 1e-14);
        assert_relative_eq!(s.m0, 2.0 * 2700.0 * ts + 50.0 * tc, max_relative = 1e-14);
        assert_relative_eq!(s.thickness, tc + 2.0 * ts, max_relative = 1e-14);
    }
}
