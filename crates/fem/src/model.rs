//! The shell model (`Model`: mesh, sections, fixed DOFs, loads, point masses) and the
//! specs its builder takes. The model file's reader (`MODEL.toml`, docs/model-file.md) is
//! the adapter in `model_file.rs`; a NASTRAN deck's is `io::nastran`.

use crate::element::{ElementFrame, FrameError, DEFAULT_DRILLING};
use crate::mesh::{rect::Rect, Mesh};
use crate::section::{SectionSpec, ShellSection};
use crate::{FemError, Result};
use serde::Deserialize;
use std::path::PathBuf;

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

/// `[mesh]`: either the built-in rectangle or a file: gmsh (`.msh`) or NASTRAN bulk data
/// (`.bdf`, `.dat`, `.nas`; `ignore`, `spc`, `load` apply to those).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub rect: Option<Rect>,
    pub file: Option<PathBuf>,
    /// NASTRAN card names to drop (e.g. `["CBAR"]`).
    #[serde(default)]
    pub ignore: Vec<String>,
    /// NASTRAN SPC set ID (default: the case control's, or the only one).
    pub spc: Option<i64>,
    /// NASTRAN load set ID (default: the case control's, or the only one).
    pub load: Option<i64>,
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

/// How a [`Connector`]'s members follow its centre node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConnectorKind {
    /// Rigidly (NASTRAN RBE2).
    Rigid,
    /// As their weighted average (NASTRAN RBE3).
    Average,
}

/// A connection point the model's source defines on a node set (a NASTRAN RBE2 or RBE3):
/// the fem model has no rigid elements, so a body file makes it an interface with a
/// spider of `kind` whose interface node is at `centre` (the RBE2's GN, the RBE3's
/// REFGRID).
#[derive(Clone, Debug, PartialEq)]
pub struct Connector {
    /// The member node set (`rbe2_EID`, `rbe3_EID`).
    pub set: String,
    pub kind: ConnectorKind,
    pub centre: [f64; 3],
    /// Whether it ties all six DOFs of its members (RBE2 CM) or of its centre (RBE3
    /// REFC), an RBE3 with equal weights: only such connectors become interfaces by
    /// themselves (flexmb's spiders tie six DOFs, its average weights members equally).
    pub all_six: bool,
    /// The card, for messages (`"RBE2 7 (panel.bdf line 40)"`).
    pub origin: String,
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
    /// Point masses: (node, 6x6 mass about the node in global axes); the node must
    /// belong to an element. NASTRAN CONM2 cards give them.
    pub point_masses: Vec<(usize, [[f64; 6]; 6])>,
    /// Connection points of the source (NASTRAN RBE2, RBE3), none for other models.
    pub connectors: Vec<Connector>,
    /// Where the model came from (file path or "built-in").
    pub source: String,
}

impl Model {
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
        apply_fixes(&mesh, fixes, &mut fixed, &ctx)?;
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
            point_masses: Vec::new(),
            connectors: Vec::new(),
            source,
        })
    }

    /// The section of element `e` in its element axes: A, B, D, H. The material 1-axis
    /// is the projection of the global X axis on the element plane (global Y if X is
    /// nearly normal to it), turned by the section angle about the normal.
    pub fn element_section(&self, e: usize) -> crate::section::SectionMatrices {
        let s = &self.sections[self.element_section[e]];
        s.in_axes(self.material_angle(e))
    }

    /// The angle (radians) from element `e`'s x axis to its section's material 1-axis:
    /// the projection of the global X axis on the element plane (global Y if X is nearly
    /// normal to it), turned by the section angle.
    pub fn material_angle(&self, e: usize) -> f64 {
        let s = &self.sections[self.element_section[e]];
        let r = &self.frames[e].r_ew;
        let reference = if r[2][0].abs() < 0.99 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let rx = reference[0] * r[0][0] + reference[1] * r[0][1] + reference[2] * r[0][2];
        let ry = reference[0] * r[1][0] + reference[1] * r[1][1] + reference[2] * r[1][2];
        ry.atan2(rx) + s.angle
    }
}

/// Holds the `[[fix]]` DOFs in `fixed`.
pub(crate) fn apply_fixes(
    mesh: &Mesh,
    fixes: &[FixSpec],
    fixed: &mut [bool],
    ctx: &dyn Fn(&str) -> String,
) -> Result<()> {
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
    Ok(())
}
