//! `simulate --vtk DIR`: the deformed meshes of every flexible body over time, one `.vtu`
//! per output step and a `.pvd` index, so ParaView can animate the run.
//!
//! A node at `X` (B axes) of a flexible body is drawn at `r + A (X + sum_a Phi_a(X) eta_a)`
//! with the point field `deformation` (`A sum_a Phi_a eta_a`, W axes, and its rotation).
//! The state comes from the output row itself (columns `NAME.x`, `NAME.e0`, `NAME.qN`), so
//! the series shows exactly what results.csv holds.

use crate::util::AnyResult;
use fem::io::vtk;
use fem::mesh::{Mesh, ShellElement};
use mbd::model::Model;
use std::path::{Path, PathBuf};

/// Column indices of one flexible body's frame and modal coordinates.
struct BodyColumns {
    r: usize,
    p: usize,
    q: Vec<usize>,
    flex: usize,
}

pub struct VtkSeries {
    dir: PathBuf,
    bodies: Vec<BodyColumns>,
    entries: Vec<(f64, String)>,
    mesh: Mesh,
    field: Vec<f64>,
    /// With `[outputs] stress`: per element of the combined mesh, the largest surface von
    /// Mises stress and the transverse shear (0 on bodies without stress recovery).
    stress: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

impl VtkSeries {
    pub fn new(model: &Model, columns: &[String], dir: &Path) -> AnyResult<Self> {
        std::fs::create_dir_all(dir)?;
        let find = |name: &str| {
            columns
                .iter()
                .position(|c| c == name)
                .ok_or_else(|| format!("no column {name}"))
        };
        let mut bodies = Vec::new();
        let mut mesh = Mesh::default();
        for (f, fb) in model.flexible.iter().enumerate() {
            bodies.push(BodyColumns {
                r: find(&format!("{}.x", fb.name))?,
                p: find(&format!("{}.e0", fb.name))?,
                q: fb
                    .mode_numbers
                    .iter()
                    .map(|k| find(&format!("{}.q{k}", fb.name)))
                    .collect::<Result<_, _>>()?,
                flex: f,
            });
            let base = mesh.nodes.len();
            mesh.nodes.extend_from_slice(&fb.mesh.nodes);
            mesh.elements
                .extend(fb.mesh.elements.iter().map(|e| ShellElement {
                    nodes: e.map(|n| base + n as usize),
                }));
        }
        let field = vec![0.0; 6 * mesh.nodes.len()];
        let row = model
            .flexible
            .iter()
            .filter_map(|f| f.stress.as_ref().map(|s| s.row))
            .max();
        let ne = mesh.elements.len();
        Ok(Self {
            dir: dir.to_path_buf(),
            bodies,
            entries: Vec::new(),
            mesh,
            field,
            stress: row.map(|r| (vec![0.0; r], vec![0.0; ne], vec![0.0; ne])),
        })
    }

    /// Writes the meshes at one output row.
    pub fn write_row(&mut self, model: &Model, row: &[f64]) -> AnyResult<()> {
        let (mut base, mut base_e) = (0, 0);
        for bc in &self.bodies {
            let fb = &model.flexible[bc.flex];
            let ne = fb.mesh.elements.len();
            if let (Some(t), Some((scratch, vm, sh))) = (&fb.stress, &mut self.stress) {
                let eta: Vec<f64> = bc.q.iter().map(|&c| row[c]).collect();
                t.fields(
                    &eta,
                    scratch,
                    &mut vm[base_e..base_e + ne],
                    &mut sh[base_e..base_e + ne],
                );
            }
            base_e += ne;
            let r = nalgebra::Vector3::new(row[bc.r], row[bc.r + 1], row[bc.r + 2]);
            let p = nalgebra::Vector4::new(row[bc.p], row[bc.p + 1], row[bc.p + 2], row[bc.p + 3]);
            let a = mbd::kinematics::rotation(&p.normalize());
            let nn = fb.mesh.nodes.len();
            for (i, x) in fb.mesh.nodes.iter().enumerate() {
                let (mut u, mut th) = (nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
                for (k, &c) in bc.q.iter().enumerate() {
                    let s = &fb.mesh.shapes[(k * nn + i) * 6..(k * nn + i) * 6 + 6];
                    u += nalgebra::Vector3::new(s[0], s[1], s[2]) * row[c];
                    th += nalgebra::Vector3::new(s[3], s[4], s[5]) * row[c];
                }
                let x_w = r + a * (nalgebra::Vector3::from(*x) + u);
                self.mesh.nodes[base + i] = [x_w[0], x_w[1], x_w[2]];
                let (u_w, th_w) = (a * u, a * th);
                for q in 0..3 {
                    self.field[6 * (base + i) + q] = u_w[q];
                    self.field[6 * (base + i) + 3 + q] = th_w[q];
                }
            }
            base += nn;
        }
        let name = format!("step_{:05}.vtu", self.entries.len());
        let cells: Vec<vtk::CellField> = match &self.stress {
            Some((_, vm, sh)) => vec![
                vtk::CellField {
                    name: "von_mises".into(),
                    values: vm,
                },
                vtk::CellField {
                    name: "transverse_shear".into(),
                    values: sh,
                },
            ],
            None => Vec::new(),
        };
        vtk::write_vtu_with_cells(
            &self.dir.join(&name),
            &self.mesh,
            &[vtk::NodalField {
                name: "deformation".into(),
                values: &self.field,
            }],
            &cells,
        )?;
        self.entries.push((row[0], name));
        Ok(())
    }

    /// Number of meshes written.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// No mesh written yet.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Writes the `.pvd` index of the steps so far.
    pub fn finish(&self) -> AnyResult<PathBuf> {
        let path = self.dir.join("deployment.pvd");
        vtk::write_pvd(&path, &self.entries)?;
        Ok(path)
    }
}

/// The VTK series of the deformed flexible bodies, written from a run's rows into
/// `DIR/deployment.pvd` and its `.vtu` files.
pub struct VtkWriter;

struct VtkSink(VtkSeries);

impl procedure::RowWriter for VtkWriter {
    fn outputs(&self, dir: &Path) -> Vec<PathBuf> {
        vec![dir.join("deployment.pvd")]
    }
    fn open(
        &self,
        model: &mbd::model::Model,
        cols: &[String],
        dir: &Path,
    ) -> procedure::Result<Option<Box<dyn procedure::RowSink>>> {
        if model.flexible.is_empty() {
            return Ok(None);
        }
        let s = VtkSeries::new(model, cols, dir).map_err(|e| e.to_string())?;
        Ok(Some(Box::new(VtkSink(s))))
    }
}

impl procedure::RowSink for VtkSink {
    fn row(&mut self, model: &mbd::model::Model, row: &[f64]) -> procedure::Result<()> {
        Ok(self.0.write_row(model, row).map_err(|e| e.to_string())?)
    }
    fn finish(&mut self) -> procedure::Result<()> {
        self.0.finish().map_err(|e| e.to_string())?;
        Ok(())
    }
}
