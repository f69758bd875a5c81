//! VTK XML unstructured grids (`.vtu`) of the shell mesh with mode shapes or static
//! displacements as point data, and a `.pvd` collection to step through them in ParaView.

use super::write_atomic;
use crate::mesh::Mesh;
use crate::Result;
use std::fmt::Write as _;
use std::path::Path;

/// One nodal field: a name and 6 values per node (u, v, w, theta_x, theta_y, theta_z).
pub struct NodalField<'a> {
    pub name: String,
    pub values: &'a [f64],
}

/// A scalar per element.
pub struct CellField<'a> {
    pub name: String,
    pub values: &'a [f64],
}

/// Writes the mesh with nodal fields; each field gives a displacement vector
/// `NAME` and a rotation vector `NAME_rotation`.
pub fn write_vtu(path: &Path, mesh: &Mesh, fields: &[NodalField<'_>]) -> Result<()> {
    write_vtu_with_cells(path, mesh, fields, &[])
}

/// [`write_vtu`] with scalar cell fields (`CellData`) beside the nodal ones.
pub fn write_vtu_with_cells(
    path: &Path,
    mesh: &Mesh,
    fields: &[NodalField<'_>],
    cells: &[CellField<'_>],
) -> Result<()> {
    let np = mesh.nodes.len();
    let nc = mesh.elements.len();
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">");
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for x in &mesh.nodes {
        let _ = writeln!(s, "{:e} {:e} {:e}", x[0], x[1], x[2]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for e in &mesh.elements {
        if e.is_triangle() {
            let _ = writeln!(s, "{} {} {}", e.nodes[0], e.nodes[1], e.nodes[2]);
        } else {
            let _ = writeln!(
                s,
                "{} {} {} {}",
                e.nodes[0], e.nodes[1], e.nodes[2], e.nodes[3]
            );
        }
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    let mut off = 0;
    for e in &mesh.elements {
        off += if e.is_triangle() { 3 } else { 4 };
        let _ = writeln!(s, "{off}");
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for e in &mesh.elements {
        let _ = writeln!(s, "{}", if e.is_triangle() { 5 } else { 9 });
    }
    s.push_str("</DataArray>\n</Cells>\n<PointData>\n");
    for f in fields {
        for (suffix, k0) in [("", 0), ("_rotation", 3)] {
            let _ = writeln!(s, "<DataArray type=\"Float64\" Name=\"{}{}\" NumberOfComponents=\"3\" format=\"ascii\">", f.name, suffix);
            for n in 0..np {
                let v = &f.values[6 * n + k0..6 * n + k0 + 3];
                let _ = writeln!(s, "{:e} {:e} {:e}", v[0], v[1], v[2]);
            }
            s.push_str("</DataArray>\n");
        }
    }
    s.push_str("</PointData>\n");
    if !cells.is_empty() {
        s.push_str("<CellData>\n");
        for c in cells {
            let _ = writeln!(
                s,
                "<DataArray type=\"Float64\" Name=\"{}\" format=\"ascii\">",
                c.name
            );
            for v in c.values {
                let _ = writeln!(s, "{v:e}");
            }
            s.push_str("</DataArray>\n");
        }
        s.push_str("</CellData>\n");
    }
    s.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
}

/// Writes a ParaView collection listing `(time, file name)` entries.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
}
