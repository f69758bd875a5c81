//! Reader for gmsh `.msh` files, ASCII formats 2.2 and 4.1.
//!
//! Physical groups become named sets: a 2-D group gives an element set and the node set
//! of its elements; 1-D and 0-D groups give node sets. Unnamed groups are called by their
//! number. Quadrilaterals (type 3) and triangles (type 2) are kept; lines and points only
//! feed node sets. Nodes no shell element uses are dropped. Counts read from the file are
//! never trusted for allocation, so a corrupted count cannot exhaust memory.

use super::{Mesh, ShellElement};
use crate::{FemError, Result};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Reads a gmsh mesh file (format 2.2 or 4.1, ASCII).
pub fn read(path: impl AsRef<Path>) -> Result<Mesh> {
    let path = path.as_ref();
    let text = std::fs::read(path).map_err(|e| FemError::io(path, e))?;
    let text = String::from_utf8_lossy(&text);
    parse(&text, path)
}

/// Parses the text of a gmsh mesh file; `path` only labels error messages.
pub fn parse(text: &str, path: &Path) -> Result<Mesh> {
    let mut c = Cursor::new(text, path);
    let mut version = None;
    let mut names: HashMap<(i64, i64), String> = HashMap::new();
    let mut entity_groups: HashMap<(i64, i64), Vec<i64>> = HashMap::new();
    let mut raw = Raw::default();
    while let Some((line_no, line)) = c.next_line() {
        let header = line.trim();
        if header.is_empty() {
            continue;
        }
        match header {
            "$MeshFormat" => {
                let t = c.tokens("the format line \"VERSION FILE-TYPE DATA-SIZE\"")?;
                let v = t.first().copied().unwrap_or("");
                let ft = t.get(1).copied().unwrap_or("");
                version = Some(match v {
                    "2.2" => 2,
                    "4.1" => 4,
                    _ => {
                        return Err(c.err_at(
                            c.line,
                            format!("unsupported mesh format version \"{v}\"; expected 2.2 or 4.1"),
                        ))
                    }
                });
                if ft != "0" {
                    return Err(c.err_at(c.line, "binary .msh files are not supported; save as ASCII (gmsh -format msh41 or msh22)"));
                }
                c.expect_end("$EndMeshFormat")?;
            }
            "$PhysicalNames" => {
                let n = c.count("the number of physical names")?;
                for _ in 0..n {
                    let (ln, l) = c.need_line("a physical name \"DIM TAG \\\"NAME\\\"\"")?;
                    let mut it = l.split_whitespace();
                    let dim = parse_num::<i64>(it.next(), &c, ln, "physical group dimension")?;
                    let tag = parse_num::<i64>(it.next(), &c, ln, "physical group tag")?;
                    let name = l
                        .split_once('"')
                        .and_then(|(_, rest)| rest.rsplit_once('"').map(|(n, _)| n.to_string()))
                        .ok_or_else(|| c.err_at(ln, "physical name must be in double quotes"))?;
                    names.insert((dim, tag), name);
                }
                c.expect_end("$EndPhysicalNames")?;
            }
            "$Entities" => {
                let t = c.tokens("entity counts \"POINTS CURVES SURFACES VOLUMES\"")?;
                let counts: Vec<usize> = t
                    .iter()
                    .map(|s| s.parse::<usize>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| c.err_at(c.line, "entity counts must be non-negative integers"))?;
                if counts.len() != 4 {
                    return Err(c.err_at(c.line, "expected 4 entity counts"));
                }
                for (dim, &count) in counts.iter().enumerate() {
                    for _ in 0..count {
                        let (ln, l) = c.need_line("an entity line")?;
                        let v: Vec<&str> = l.split_whitespace().collect();
                        // point: tag x y z nphys phys...; others: tag 6 bbox values nphys phys...
                        let skip = if dim == 0 { 4 } else { 7 };
                        let tag = parse_num::<i64>(v.first().copied(), &c, ln, "entity tag")?;
                        let nphys = parse_num::<usize>(
                            v.get(skip).copied(),
                            &c,
                            ln,
                            "number of physical tags",
                        )?;
                        if v.len() < skip + 1 + nphys {
                            return Err(c.err_at(ln, format!("entity line lists {nphys} physical tags but has only {} fields", v.len())));
                        }
                        let mut phys = Vec::with_capacity(nphys);
                        for k in 0..nphys {
                            phys.push(parse_num::<i64>(
                                v.get(skip + 1 + k).copied(),
                                &c,
                                ln,
                                "physical tag",
                            )?);
                        }
                        entity_groups.insert((dim as i64, tag), phys);
                    }
                }
                c.expect_end("$EndEntities")?;
            }
            "$Nodes" => match version {
                Some(2) => read_nodes_v2(&mut c, &mut raw)?,
                Some(_) => read_nodes_v4(&mut c, &mut raw)?,
                None => return Err(c.err_at(line_no, "$Nodes before $MeshFormat")),
            },
            "$Elements" => match version {
                Some(2) => read_elements_v2(&mut c, &mut raw)?,
                Some(_) => read_elements_v4(&mut c, &mut raw, &entity_groups)?,
                None => return Err(c.err_at(line_no, "$Elements before $MeshFormat")),
            },
            s if s.starts_with("$End") => {
                return Err(c.err_at(line_no, format!("unexpected \"{s}\"")));
            }
            s if s.starts_with('$') => {
                // An unknown section (e.g. $NodeData): skip to its end marker.
                let end = format!("$End{}", &s[1..]);
                loop {
                    match c.next_line() {
                        Some((_, l)) if l.trim() == end => break,
                        Some(_) => {}
                        None => {
                            return Err(c.err_at(
                                c.line,
                                format!("file ends inside section {s}; expected {end}"),
                            ))
                        }
                    }
                }
            }
            s => {
                return Err(c.err_at(
                    line_no,
                    format!(
                        "expected a section header such as $Nodes, found \"{}\"",
                        truncate(s)
                    ),
                ))
            }
        }
    }
    if version.is_none() {
        return Err(c.err_at(
            c.line.max(1),
            "no $MeshFormat section: not a gmsh .msh file",
        ));
    }
    raw.finish(&names, path)
}

#[derive(Default)]
struct Raw {
    /// gmsh node tag -> coordinates
    node_tag: Vec<i64>,
    coords: Vec<[f64; 3]>,
    /// (element type, node tags, physical tags)
    elements: Vec<(u32, Vec<i64>, Vec<i64>, usize)>,
}

impl Raw {
    fn finish(self, names: &HashMap<(i64, i64), String>, path: &Path) -> Result<Mesh> {
        // Nodes in ascending tag order, so both formats read to the same model.
        let mut order: Vec<usize> = (0..self.node_tag.len()).collect();
        order.sort_by_key(|&i| self.node_tag[i]);
        let mut index: HashMap<i64, usize> = HashMap::with_capacity(order.len());
        let mut mesh = Mesh::default();
        for &i in &order {
            if index.insert(self.node_tag[i], mesh.nodes.len()).is_some() {
                return Err(FemError::Parse {
                    path: path.into(),
                    line: 0,
                    message: format!("node tag {} is defined twice", self.node_tag[i]),
                });
            }
            mesh.nodes.push(self.coords[i]);
        }
        let group_name = |dim: i64, tag: i64| {
            names
                .get(&(dim, tag))
                .cloned()
                .unwrap_or_else(|| tag.to_string())
        };
        let mut node_sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        let mut elem_sets: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (etype, tags, phys, line) in &self.elements {
            let mut nodes = Vec::with_capacity(tags.len());
            for t in tags {
                nodes.push(*index.get(t).ok_or_else(|| FemError::Parse {
                    path: path.into(),
                    line: *line,
                    message: format!("element refers to node {t}, which $Nodes does not define"),
                })?);
            }
            let dim = match etype {
                2 | 3 => 2,
                1 => 1,
                15 => 0,
                _ => unreachable!("filtered when read"),
            };
            if dim == 2 {
                let conn = if *etype == 3 {
                    [nodes[0], nodes[1], nodes[2], nodes[3]]
                } else {
                    [nodes[0], nodes[1], nodes[2], nodes[2]]
                };
                let mut distinct = conn.to_vec();
                distinct.sort_unstable();
                distinct.dedup();
                if distinct.len() < 3 || (*etype == 3 && distinct.len() != 4) {
                    return Err(FemError::Parse {
                        path: path.into(),
                        line: *line,
                        message: "element repeats a node".into(),
                    });
                }
                let e = mesh.elements.len();
                mesh.elements.push(ShellElement { nodes: conn });
                for &p in phys {
                    elem_sets.entry(group_name(2, p)).or_default().push(e);
                }
            }
            for &p in phys {
                node_sets
                    .entry(group_name(dim, p))
                    .or_default()
                    .extend(nodes.iter().copied());
            }
        }
        if mesh.elements.is_empty() {
            return Err(FemError::Parse {
                path: path.into(),
                line: 0,
                message: "the mesh has no quadrilateral or triangle elements".into(),
            });
        }
        for v in node_sets.values_mut().chain(elem_sets.values_mut()) {
            v.sort_unstable();
            v.dedup();
        }
        mesh.node_sets = node_sets;
        mesh.element_sets = elem_sets;
        mesh.compact();
        Ok(mesh)
    }
}

fn nodes_per_element(etype: u32) -> Option<usize> {
    match etype {
        1 => Some(2),
        2 => Some(3),
        3 => Some(4),
        15 => Some(1),
        _ => None,
    }
}

fn read_nodes_v2(c: &mut Cursor, raw: &mut Raw) -> Result<()> {
    let n = c.count("the number of nodes")?;
    for _ in 0..n {
        let (ln, l) = c.need_line("a node line \"TAG X Y Z\"")?;
        let mut it = l.split_whitespace();
        let tag = parse_num::<i64>(it.next(), c, ln, "node tag")?;
        let x = parse_coord(it.next(), c, ln)?;
        let y = parse_coord(it.next(), c, ln)?;
        let z = parse_coord(it.next(), c, ln)?;
        raw.node_tag.push(tag);
        raw.coords.push([x, y, z]);
    }
    c.expect_end("$EndNodes")
}

fn read_nodes_v4(c: &mut Cursor, raw: &mut Raw) -> Result<()> {
    let t = c.tokens("node counts \"BLOCKS NODES MIN-TAG MAX-TAG\"")?;
    let blocks: usize = parse_num(t.first().copied(), c, c.line, "number of node blocks")?;
    for _ in 0..blocks {
        let (ln, l) = c.need_line("a node block header \"DIM TAG PARAMETRIC COUNT\"")?;
        let v: Vec<&str> = l.split_whitespace().collect();
        let parametric: u8 = parse_num(v.get(2).copied(), c, ln, "parametric flag")?;
        let count: usize = parse_num(v.get(3).copied(), c, ln, "number of nodes in block")?;
        if parametric != 0 {
            return Err(c.err_at(
                ln,
                "parametric node coordinates are not supported; save without them",
            ));
        }
        let first = raw.node_tag.len();
        for _ in 0..count {
            let (ln, l) = c.need_line("a node tag")?;
            raw.node_tag
                .push(parse_num::<i64>(Some(l.trim()), c, ln, "node tag")?);
        }
        for k in 0..count {
            let (ln, l) = c.need_line("node coordinates \"X Y Z\"")?;
            let mut it = l.split_whitespace();
            let x = parse_coord(it.next(), c, ln)?;
            let y = parse_coord(it.next(), c, ln)?;
            let z = parse_coord(it.next(), c, ln)?;
            debug_assert!(first + k < raw.node_tag.len());
            raw.coords.push([x, y, z]);
        }
    }
    c.expect_end("$EndNodes")
}

fn read_elements_v2(c: &mut Cursor, raw: &mut Raw) -> Result<()> {
    let n = c.count("the number of elements")?;
    for _ in 0..n {
        let (ln, l) = c.need_line("an element line \"TAG TYPE NTAGS TAGS... NODES...\"")?;
        let v: Vec<&str> = l.split_whitespace().collect();
        let etype: u32 = parse_num(v.get(1).copied(), c, ln, "element type")?;
        let ntags: usize = parse_num(v.get(2).copied(), c, ln, "number of element tags")?;
        let Some(nn) = nodes_per_element(etype) else {
            continue; // other element kinds carry nothing a shell model uses
        };
        if v.len() != 3 + ntags + nn {
            return Err(c.err_at(
                ln,
                format!(
                    "element of type {etype} needs {} fields, found {}",
                    3 + ntags + nn,
                    v.len()
                ),
            ));
        }
        let phys = if ntags > 0 {
            let p: i64 = parse_num(v.get(3).copied(), c, ln, "physical tag")?;
            if p != 0 {
                vec![p]
            } else {
                vec![]
            }
        } else {
            vec![]
        };
        let mut nodes = Vec::with_capacity(nn);
        for k in 0..nn {
            nodes.push(parse_num::<i64>(
                v.get(3 + ntags + k).copied(),
                c,
                ln,
                "element node tag",
            )?);
        }
        raw.elements.push((etype, nodes, phys, ln));
    }
    c.expect_end("$EndElements")
}

fn read_elements_v4(
    c: &mut Cursor,
    raw: &mut Raw,
    groups: &HashMap<(i64, i64), Vec<i64>>,
) -> Result<()> {
    let t = c.tokens("element counts \"BLOCKS ELEMENTS MIN-TAG MAX-TAG\"")?;
    let blocks: usize = parse_num(t.first().copied(), c, c.line, "number of element blocks")?;
    for _ in 0..blocks {
        let (ln, l) = c.need_line("an element block header \"DIM TAG TYPE COUNT\"")?;
        let v: Vec<&str> = l.split_whitespace().collect();
        let dim: i64 = parse_num(v.first().copied(), c, ln, "entity dimension")?;
        let tag: i64 = parse_num(v.get(1).copied(), c, ln, "entity tag")?;
        let etype: u32 = parse_num(v.get(2).copied(), c, ln, "element type")?;
        let count: usize = parse_num(v.get(3).copied(), c, ln, "number of elements in block")?;
        let phys = groups.get(&(dim, tag)).cloned().unwrap_or_default();
        let nn = nodes_per_element(etype);
        for _ in 0..count {
            let (ln, l) = c.need_line("an element line \"TAG NODES...\"")?;
            let Some(nn) = nn else { continue };
            let v: Vec<&str> = l.split_whitespace().collect();
            if v.len() != 1 + nn {
                return Err(c.err_at(
                    ln,
                    format!(
                        "element of type {etype} needs {} fields, found {}",
                        1 + nn,
                        v.len()
                    ),
                ));
            }
            let mut nodes = Vec::with_capacity(nn);
            for k in 0..nn {
                nodes.push(parse_num::<i64>(
                    v.get(1 + k).copied(),
                    c,
                    ln,
                    "element node tag",
                )?);
            }
            raw.elements.push((etype, nodes, phys.clone(), ln));
        }
    }
    c.expect_end("$EndElements")
}

fn parse_num<T: std::str::FromStr>(
    s: Option<&str>,
    c: &Cursor,
    line: usize,
    what: &str,
) -> Result<T> {
    match s {
        None => Err(c.err_at(line, format!("missing {what}"))),
        Some(s) => s
            .parse::<T>()
            .map_err(|_| c.err_at(line, format!("invalid {what} \"{}\"", truncate(s)))),
    }
}

fn parse_coord(s: Option<&str>, c: &Cursor, line: usize) -> Result<f64> {
    let x: f64 = parse_num(s, c, line, "node coordinate")?;
    if !x.is_finite() {
        return Err(c.err_at(line, format!("node coordinate must be finite, got {x}")));
    }
    Ok(x)
}

fn truncate(s: &str) -> String {
    s.chars().take(40).collect()
}

struct Cursor<'a> {
    lines: std::str::Lines<'a>,
    line: usize,
    path: PathBuf,
}

impl<'a> Cursor<'a> {
    fn new(text: &'a str, path: &Path) -> Self {
        Self {
            lines: text.lines(),
            line: 0,
            path: path.to_path_buf(),
        }
    }
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        let l = self.lines.next()?;
        self.line += 1;
        Some((self.line, l))
    }
    fn need_line(&mut self, what: &str) -> Result<(usize, &'a str)> {
        let (ln, l) = self.next_line().ok_or_else(|| {
            self.err_at(self.line + 1, format!("file ends early: expected {what}"))
        })?;
        Ok((ln, l))
    }
    fn tokens(&mut self, what: &str) -> Result<Vec<&'a str>> {
        let (_, l) = self.need_line(what)?;
        Ok(l.split_whitespace().collect())
    }
    fn count(&mut self, what: &str) -> Result<usize> {
        let (ln, l) = self.need_line(what)?;
        l.trim().parse::<usize>().map_err(|_| {
            self.err_at(
                ln,
                format!("expected {what}, found \"{}\"", truncate(l.trim())),
            )
        })
    }
    fn expect_end(&mut self, end: &str) -> Result<()> {
        let (ln, l) = self.need_line(end)?;
        if l.trim() != end {
            return Err(self.err_at(
                ln,
                format!(
                    "expected \"{end}\", found \"{}\" (is the count above it right?)",
                    truncate(l.trim())
                ),
            ));
        }
        Ok(())
    }
    fn err_at(&self, line: usize, message: impl Into<String>) -> FemError {
        FemError::Parse {
            path: self.path.clone(),
            line,
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V22: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n2\n1 1 \"edge\"\n2 2 \"plate\"\n$EndPhysicalNames\n$Nodes\n6\n1 0 0 0\n2 1 0 0\n3 2 0 0\n4 0 1 0\n5 1 1 0\n6 2 1 0\n$EndNodes\n$Elements\n4\n1 1 2 1 1 1 4\n2 3 2 2 1 1 2 5 4\n3 2 2 2 1 2 3 6\n4 2 2 2 1 2 6 5\n$EndElements\n";

    #[test]
    fn reads_v22_with_groups_and_triangles() {
        let m = parse(V22, Path::new("t.msh")).unwrap();
        assert_eq!(m.nodes.len(), 6);
        assert_eq!(m.elements.len(), 3);
        assert!(m.elements[1].is_triangle());
        assert_eq!(m.node_sets["edge"], vec![0, 3]);
        assert_eq!(m.element_sets["plate"], vec![0, 1, 2]);
    }

    #[test]
    fn truncated_file_names_the_line() {
        let cut = &V22[..V22.find("5 1 1 0").unwrap()];
        let e = parse(cut, Path::new("cut.msh")).unwrap_err().to_string();
        assert!(e.starts_with("cut.msh:15:"), "{e}");
        assert!(e.contains("file ends early"), "{e}");
    }

    #[test]
    fn malformed_number_names_the_line() {
        let bad = V22.replace("2 1 0 0", "2 1 zero 0");
        let e = parse(&bad, Path::new("bad.msh")).unwrap_err().to_string();
        assert!(
            e.starts_with("bad.msh:12:") && e.contains("invalid node coordinate"),
            "{e}"
        );
    }

    #[test]
    fn huge_count_does_not_allocate() {
        let bad = V22.replace("$Nodes\n6\n", "$Nodes\n999999999999\n");
        let e = parse(&bad, Path::new("h.msh")).unwrap_err().to_string();
        assert!(e.contains("h.msh:"), "{e}");
    }
}
