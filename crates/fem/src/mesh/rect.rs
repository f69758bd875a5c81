//! The built-in structured mesher: a rectangle `lx` x `ly` in the global x-y plane with
//! its corner at the origin, `nx` x `ny` quadrilaterals.

use super::{Mesh, ShellElement};
use crate::{FemError, Result};

/// Parameters of the built-in rectangle mesher (`rect = { lx, ly, nx, ny }`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    pub lx: f64,
    pub ly: f64,
    pub nx: usize,
    pub ny: usize,
}

impl Rect {
    /// Builds the mesh with node sets `x0`, `x1`, `y0`, `y1` (edges), `x0y0`, `x1y0`,
    /// `x0y1`, `x1y1` (corners), `all`, and element set `all`. Node `(i, j)` has index
    /// `i + j (nx + 1)`; elements are numbered row by row, counter-clockwise.
    pub fn mesh(&self) -> Result<Mesh> {
        let ctx = "mesh.rect";
        if !(self.lx.is_finite() && self.lx > 0.0 && self.ly.is_finite() && self.ly > 0.0) {
            return Err(FemError::input(
                ctx,
                format!(
                    "lx and ly must be positive, got lx = {}, ly = {}",
                    self.lx, self.ly
                ),
            ));
        }
        // 4M cells = 24M DOFs: far beyond what one machine factors; a typo in nx or ny
        // gets an error instead of a multi-gigabyte allocation.
        const MAX_CELLS: usize = 4_000_000;
        if self.nx == 0 || self.ny == 0 || self.nx.saturating_mul(self.ny) > MAX_CELLS {
            return Err(FemError::input(
                ctx,
                format!(
                    "nx and ny must be at least 1 with nx*ny <= {MAX_CELLS}, got nx = {}, ny = {}",
                    self.nx, self.ny
                ),
            ));
        }
        let (nx, ny) = (self.nx, self.ny);
        let id = |i: usize, j: usize| i + j * (nx + 1);
        let mut mesh = Mesh::default();
        mesh.nodes.reserve((nx + 1) * (ny + 1));
        for j in 0..=ny {
            for i in 0..=nx {
                mesh.nodes.push([
                    self.lx * i as f64 / nx as f64,
                    self.ly * j as f64 / ny as f64,
                    0.0,
                ]);
            }
        }
        mesh.elements.reserve(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                mesh.elements.push(ShellElement {
                    nodes: [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)],
                });
            }
        }
        let sets = &mut mesh.node_sets;
        sets.insert("x0".into(), (0..=ny).map(|j| id(0, j)).collect());
        sets.insert("x1".into(), (0..=ny).map(|j| id(nx, j)).collect());
        sets.insert("y0".into(), (0..=nx).map(|i| id(i, 0)).collect());
        sets.insert("y1".into(), (0..=nx).map(|i| id(i, ny)).collect());
        sets.insert("x0y0".into(), vec![id(0, 0)]);
        sets.insert("x1y0".into(), vec![id(nx, 0)]);
        sets.insert("x0y1".into(), vec![id(0, ny)]);
        sets.insert("x1y1".into(), vec![id(nx, ny)]);
        sets.insert("all".into(), (0..mesh.nodes.len()).collect());
        mesh.element_sets
            .insert("all".into(), (0..mesh.elements.len()).collect());
        Ok(mesh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_and_counts() {
        let m = Rect {
            lx: 2.0,
            ly: 1.0,
            nx: 4,
            ny: 3,
        }
        .mesh()
        .unwrap();
        assert_eq!(m.nodes.len(), 20);
        assert_eq!(m.elements.len(), 12);
        assert_eq!(m.node_sets["x1"], vec![4, 9, 14, 19]);
        assert_eq!(m.node_sets["y1"], vec![15, 16, 17, 18, 19]);
        assert_eq!(m.nodes[m.node_sets["x1y1"][0]], [2.0, 1.0, 0.0]);
        // Counter-clockwise seen from +z: positive signed area.
        let e = m.elements[5].nodes;
        let (a, b, c) = (m.nodes[e[0]], m.nodes[e[1]], m.nodes[e[2]]);
        let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(area2 > 0.0);
    }

    #[test]
    fn rejects_bad_sizes() {
        let e = Rect {
            lx: -1.0,
            ly: 1.0,
            nx: 2,
            ny: 2,
        }
        .mesh()
        .unwrap_err();
        assert!(e.to_string().contains("lx and ly must be positive"), "{e}");
        let e = Rect {
            lx: 1.0,
            ly: 1.0,
            nx: 0,
            ny: 2,
        }
        .mesh()
        .unwrap_err();
        assert!(e.to_string().contains("nx and ny"), "{e}");
    }
}
