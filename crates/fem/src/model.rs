//! The model file (`MODEL.toml`): mesh, sections, fixed DOFs, loads. See
//! `docs/model-file.md` for every key, its units and default.

use crate::element::{ElementFrame, FrameError, DEFAULT_DRILLING};
use crate::mesh::{gmsh, rect::Rect, Mesh};
use crate::section::{SectionSpec, ShellSection};
use crate::{FemError, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Mass matrix formulation.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MassKind {
    /// Consistent mass with rotary inertia.
    #[default]
    Consistent,
    /// Diagonal (HRZ-lumped) mass.
    Lumped,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    units: Option<String>,
    mesh: MeshSpec,
    #[serde(default)]
    section: Vec<SectionSpec>,
    #[serde(default)]
    node_set: Vec<NodeSetSpec>,
    #[serde(default)]
    fix: Vec<FixSpec>,
    #[serde(default)]
    load: Vec<LoadSpec>,
    #[serde(default)]
    pressure: Vec<PressureSpec>,
    #[serde(default)]
    mass: MassKind,
    drilling: Option<f64>,
}

/// `[mesh]`: either the built-in rectangle or a gmsh file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub rect: Option<Rect>,
    pub file: Option<PathBuf>,
}

/// `[[node_set]]`: a named node set defined by geometry: the node nearest a point, or
/// every node inside an axis-aligned box (bounds inclusive, with a relative tolerance of
/// 1e-9 of the model size).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NodeSetSpec {
    pub name: String,
    pub near: Option<[f64; 3]>,
    #[serde(rename = "box")]
    pub bounds: Option<[[f64; 3]; 2]>,
}

impl NodeSetSpec {
    /// Adds the set to the mesh.
    pub fn apply(&self, mesh: &mut Mesh, context: &str) -> Result<()> {
        let nodes: Vec<usize> = match (self.near, self.bounds) {
            (Some(p), None) => {
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(FemError::input(context, "near must be a finite point [x, y, z]"));
                }
                let d2 = |x: &[f64; 3]| (0..3).map(|k| (x[k] - p[k]).powi(2)).sum::<f64>();
                let best = (0..mesh.nodes.len()).min_by(|&a, &b| d2(&mesh.nodes[a]).total_cmp(&d2(&mesh.nodes[b])));
                best.into_iter().collect()
            }
            (None, Some([lo, hi])) => {
                let size = mesh.nodes.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())).max(1.0);
                let tol = 1e-9 * size;
                (0..mesh.nodes.len())
                    .filter(|&n| (0..3).all(|k| mesh.nodes[n][k] >= lo[k] - tol && mesh.nodes[n][k] <= hi[k] + tol))
                    .collect()
            }
            _ => return Err(FemError::input(context, "give exactly one of near = [x, y, z] or box = [[xmin, ymin, zmin], [xmax, ymax, zmax]]")),
        };
        if nodes.is_empty() {
            return Err(FemError::input(
                context,
                format!("node set \"{}\" selects no node", self.name),
            ));
        }
        mesh.node_sets.insert(self.name.clone(), nodes);
        Ok(())
    }
}

/// `[[fix]]`: the listed DOFs (1-3 translations, 4-6 rotations) of a node set are held.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FixSpec {
    pub nodes: String,
    pub dofs: Vec<u8>,
}

/// `[[load]]`: a force/moment `[Fx, Fy, Fz, Mx, My, Mz]` (global axes) at every node of a set.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    pub nodes: String,
    pub force: [f64; 6],
}

/// `[[pressure]]`: uniform pressure on an element set, positive along each element's
/// normal (right-hand rule on its node order).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureSpec {
    pub elements: String,
    pub value: f64,
}

/// A validated shell model: mesh, one section and frame per element, held DOFs, loads.
#[derive(Clone, Debug)]
pub struct Model {
    pub units: String,
    pub mesh: Mesh,
    /// Distinct sections; `element_section[e]` indexes this list.
    pub sections: Vec<ShellSection>,
    pub element_section: Vec<usize>,
    pub frames: Vec<ElementFrame>,
    /// `fixed[6 * node + k]` is true if DOF k of the node is held.
    pub fixed: Vec<bool>,
    pub mass: MassKind,
    pub drilling: f64,
    /// Nodal loads: (node, [Fx, Fy, Fz, Mx, My, Mz]).
    pub nodal_loads: Vec<(usize, [f64; 6])>,
    /// Pressures: (element, value).
    pub pressures: Vec<(usize, f64)>,
    /// Where the model came from (file path or "built-in").
    pub source: String,
}

impl Model {
    /// Reads and validates a model file; relative mesh paths are relative to it.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| FemError::io(path, e))?;
        Self::from_toml(&text, path)
    }

    /// Parses a model from TOML text; `path` labels errors and anchors relative paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let file: ModelFile = toml::from_str(text).map_err(|e| FemError::Input {
            context: path.display().to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let ctx = |k: &str| format!("{}: {k}", path.display());
        let mut mesh = match (&file.mesh.rect, &file.mesh.file) {
            (Some(r), None) => r
                .mesh()
                .map_err(|e| FemError::input(ctx("mesh.rect"), e.to_string()))?,
            (None, Some(f)) => {
                let p = path.parent().unwrap_or(Path::new(".")).join(f);
                gmsh::read(&p)?
            }
            _ => {
                return Err(FemError::input(
                    ctx("mesh"),
                    "give exactly one of rect = { lx, ly, nx, ny } or file = \"mesh.msh\"",
                ))
            }
        };
        for (i, ns) in file.node_set.iter().enumerate() {
            ns.apply(&mut mesh, &ctx(&format!("node_set[{i}]")))?;
        }
        let mut model = Self::new(mesh, &file.section, &file.fix, path.display().to_string())?;
        if let Some(u) = file.units {
            model.units = u;
        }
        model.mass = file.mass;
        if let Some(d) = file.drilling {
            if !(d.is_finite() && d > 0.0) {
                return Err(FemError::input(
                    ctx("drilling"),
                    format!("must be positive, got {d}"),
                ));
            }
            model.drilling = d;
        }
        for (i, l) in file.load.iter().enumerate() {
            let c = ctx(&format!("load[{i}]"));
            if l.force.iter().any(|v| !v.is_finite()) {
                return Err(FemError::input(c, "force components must be finite"));
            }
            for &n in model.mesh.node_set(&l.nodes, &c)? {
                model.nodal_loads.push((n, l.force));
            }
        }
        for (i, p) in file.pressure.iter().enumerate() {
            let c = ctx(&format!("pressure[{i}]"));
            if !p.value.is_finite() {
                return Err(FemError::input(c, "value must be finite"));
            }
            for &e in model.mesh.element_set(&p.elements, &c)? {
                model.pressures.push((e, p.value));
            }
        }
        Ok(model)
    }

    /// Builds a model from a mesh, sections and fixes (the programmatic path).
    pub fn new(
        mesh: Mesh,
        sections: &[SectionSpec],
        fixes: &[FixSpec],
        source: String,
    ) -> Result<Self> {
        let ctx = |k: &str| format!("{source}: {k}");
        if sections.is_empty() {
            return Err(FemError::input(
                ctx("section"),
                "the model needs at least one [[section]]",
            ));
        }
        let mut built = Vec::with_capacity(sections.len());
        let mut element_section = vec![usize::MAX; mesh.elements.len()];
        for (i, s) in sections.iter().enumerate() {
            let c = ctx(&format!("section[{i}]"));
            built.push(s.build(&c)?);
            let set: Vec<usize> = if s.elements() == "all" {
                (0..mesh.elements.len()).collect()
            } else {
                mesh.element_set(s.elements(), &c)?.to_vec()
            };
            for e in set {
                element_section[e] = i; // later sections override earlier ones
            }
        }
        if let Some(e) = element_section.iter().position(|&s| s == usize::MAX) {
            return Err(FemError::input(ctx("section"), format!("element {e} (0-based) has no section; add a [[section]] whose elements set covers it")));
        }
        let mut frames = Vec::with_capacity(mesh.elements.len());
        for (e, el) in mesh.elements.iter().enumerate() {
            let x = el.nodes.map(|n| mesh.nodes[n]);
            match ElementFrame::new(&x) {
                Ok(f) => frames.push(f),
                Err(FrameError::Degenerate) => {
                    return Err(FemError::input(ctx("mesh"), format!("element {e} (nodes {:?}, 0-based) has no area", el.nodes)))
                }
                Err(FrameError::Inverted) => {
                    return Err(FemError::input(ctx("mesh"), format!("element {e} (nodes {:?}, 0-based) is not convex or its nodes are out of order", el.nodes)))
                }
            }
        }
        let mut fixed = vec![false; 6 * mesh.nodes.len()];
        for (i, f) in fixes.iter().enumerate() {
            let c = ctx(&format!("fix[{i}]"));
            if f.dofs.is_empty() || f.dofs.iter().any(|&d| !(1..=6).contains(&d)) {
                return Err(FemError::input(
                    c,
                    format!(
                        "dofs must list numbers 1 to 6 (1-3 translations, 4-6 rotations), got {:?}",
                        f.dofs
                    ),
                ));
            }
            for &n in mesh.node_set(&f.nodes, &c)? {
                for &d in &f.dofs {
                    fixed[6 * n + d as usize - 1] = true;
                }
            }
        }
        Ok(Self {
            units: "unspecified".into(),
            mesh,
            sections: built,
            element_section,
            frames,
            fixed,
            mass: MassKind::Consistent,
            drilling: DEFAULT_DRILLING,
            nodal_loads: Vec::new(),
            pressures: Vec::new(),
            source,
        })
    }

    /// The section of element `e` in its element axes: A, B, D, H. The material 1-axis
    /// is the projection of the global X axis on the element plane (global Y if X is
    /// nearly normal to it), turned by the section angle about the normal.
    pub fn element_section(&self, e: usize) -> crate::section::SectionMatrices {
        let s = &self.sections[self.element_section[e]];
        let r = &self.frames[e].r_ew;
        let reference = if r[2][0].abs() < 0.99 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let rx = reference[0] * r[0][0] + reference[1] * r[0][1] + reference[2] * r[0][2];
        let ry = reference[0] * r[1][0] + reference[1] * r[1][1] + reference[2] * r[1][2];
        let phi = ry.atan2(rx);
        s.in_axes(phi + s.angle)
    }
}
