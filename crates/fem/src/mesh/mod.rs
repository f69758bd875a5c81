//! Shell meshes: nodes, 4-node (and degenerate 3-node) elements, named node and element
//! sets. Built by the structured [`rect`] mesher or read from gmsh files by [`gmsh`].

pub mod gmsh;
pub mod rect;

use std::collections::BTreeMap;

/// A shell element's connectivity. Triangles are stored as degenerate quadrilaterals
/// with the third node repeated (`[a, b, c, c]`), which the MITC4 element handles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShellElement {
    pub nodes: [usize; 4],
}

impl ShellElement {
    /// True for a triangle stored as a collapsed quadrilateral.
    pub fn is_triangle(&self) -> bool {
        self.nodes[2] == self.nodes[3]
    }
}

/// A shell mesh with named sets. Node coordinates are global, in the model's units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub nodes: Vec<[f64; 3]>,
    pub elements: Vec<ShellElement>,
    /// Named node sets (sorted, unique node indices).
    pub node_sets: BTreeMap<String, Vec<usize>>,
    /// Named element sets (sorted, unique element indices).
    pub element_sets: BTreeMap<String, Vec<usize>>,
}

impl Mesh {
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Nodes of a named set, or a clear error listing the known names.
    pub fn node_set(&self, name: &str, context: &str) -> crate::Result<&[usize]> {
        self.node_sets
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| crate::FemError::UnknownSet {
                context: context.to_string(),
                kind: "node",
                name: name.to_string(),
                known: join_keys(&self.node_sets),
            })
    }

    /// Elements of a named set, or a clear error listing the known names.
    pub fn element_set(&self, name: &str, context: &str) -> crate::Result<&[usize]> {
        self.element_sets
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| crate::FemError::UnknownSet {
                context: context.to_string(),
                kind: "element",
                name: name.to_string(),
                known: join_keys(&self.element_sets),
            })
    }

    /// Removes nodes no element references (gmsh writes geometry points as nodes) and
    /// renumbers, keeping the order of the remaining nodes. Sets are mapped; set members
    /// that disappear are dropped. Adds the `all` node and element sets if missing.
    pub fn compact(&mut self) {
        let mut used = vec![false; self.nodes.len()];
        for e in &self.elements {
            for &n in &e.nodes {
                used[n] = true;
            }
        }
        let mut new_index = vec![usize::MAX; self.nodes.len()];
        let mut nodes = Vec::with_capacity(self.nodes.len());
        for (i, x) in self.nodes.iter().enumerate() {
            if used[i] {
                new_index[i] = nodes.len();
                nodes.push(*x);
            }
        }
        self.nodes = nodes;
        for e in &mut self.elements {
            for n in &mut e.nodes {
                *n = new_index[*n];
            }
        }
        for set in self.node_sets.values_mut() {
            let mut mapped: Vec<usize> = set
                .iter()
                .map(|&n| new_index[n])
                .filter(|&n| n != usize::MAX)
                .collect();
            mapped.sort_unstable();
            mapped.dedup();
            *set = mapped;
        }
        self.node_sets
            .entry("all".into())
            .or_insert_with(|| (0..self.nodes.len()).collect());
        let ne = self.elements.len();
        self.element_sets
            .entry("all".into())
            .or_insert_with(|| (0..ne).collect());
    }
}

fn join_keys<V>(map: &BTreeMap<String, V>) -> String {
    let names: Vec<&str> = map.keys().map(String::as_str).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}
