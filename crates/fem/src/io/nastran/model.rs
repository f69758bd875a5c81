//! Building the fem [`Model`] from the sorted cards: nodes in basic coordinates, shells
//! with their sections in NASTRAN's material orientation, SPC sets through the grids'
//! displacement systems, CONM2 masses, SET1/RBE2/RBE3 node sets, FORCE/MOMENT/PLOAD4.

use super::bulk::Bulk;
use super::cards::Orientation;
use super::coords::{self, dot, sub, Frame};
use super::fields::CaseControl;
use super::property::{self, Built};
use super::{Deck, ReadOptions, Spider, SpiderKind};
use crate::element::{ElementFrame, FrameError, DEFAULT_DRILLING};
use crate::mesh::{Mesh, ShellElement};
use crate::model::{MassKind, Model};
use crate::section::ShellSection;
use crate::{FemError, Result};
use std::collections::btree_map::Entry;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// Everything resolved while building: frames, basic grid positions, grid -> node.
struct Ctx<'a> {
    bulk: &'a Bulk,
    frames: BTreeMap<i64, Frame>,
    basic: BTreeMap<i64, [f64; 3]>,
    node: BTreeMap<i64, usize>,
    notes: Vec<String>,
}

impl Ctx<'_> {
    fn frame(&self, cid: i64, at: &str) -> Result<&Frame> {
        self.frames.get(&cid).ok_or_else(|| {
            FemError::input(
                at,
                format!("coordinate system {cid} is not a CORD2R/C/S of the deck"),
            )
        })
    }
    fn grid_node(&self, id: i64, at: &str) -> Result<Option<usize>> {
        if !self.bulk.grids.contains_key(&id) {
            return Err(FemError::input(at, format!("GRID {id} is not defined")));
        }
        Ok(self.node.get(&id).copied())
    }
}

/// Builds the model; `source` labels it.
pub fn build(bulk: &Bulk, case: &CaseControl, source: &str, opts: &ReadOptions) -> Result<Deck> {
    let mut cx = Ctx {
        bulk,
        frames: coords::resolve(&bulk.cords)?,
        basic: BTreeMap::new(),
        node: BTreeMap::new(),
        notes: Vec::new(),
    };
    for (id, g) in &bulk.grids {
        let f = cx.frame(g.cp, &format!("{} field 3 (CP)", g.at))?;
        cx.basic.insert(*id, f.point(g.x));
        cx.frame(g.cd, &format!("{} field 7 (CD)", g.at))?;
    }
    let mesh = mesh(&mut cx)?;
    let frames = element_frames(bulk, &mesh)?;
    let (sections, element_section) = sections(&mut cx, &mesh, &frames)?;
    let n = mesh.nodes.len();
    let params = bulk.params.clone().expect("collect sets the parameters");
    let mut model = Model {
        units: "as in the deck".into(),
        mesh,
        sections,
        element_section,
        frames,
        fixed: vec![false; 6 * n],
        mass: match params.coupmass {
            Some(c) if c <= 0 => MassKind::Lumped,
            _ => MassKind::Consistent,
        },
        drilling: DEFAULT_DRILLING,
        nodal_loads: Vec::new(),
        pressures: Vec::new(),
        point_masses: Vec::new(),
        connectors: Vec::new(),
        source: source.to_string(),
    };
    constraints(&mut cx, &mut model, case, opts)?;
    let spiders = node_sets(&mut cx, &mut model)?;
    point_masses(&mut cx, &mut model, params.wtmass)?;
    loads(&mut cx, &mut model, case, opts)?;
    for s in &mut model.sections {
        s.m0 *= params.wtmass;
        s.m1 *= params.wtmass;
        s.m2 *= params.wtmass;
    }
    let mut warnings = summary(bulk);
    let mut seen = BTreeSet::new();
    warnings.extend(cx.notes.into_iter().filter(|n| seen.insert(n.clone())));
    Ok(Deck {
        model,
        warnings,
        spiders,
        wtmass: params.wtmass,
    })
}

/// One line per skipped or ignored card name: count and first location.
fn summary(bulk: &Bulk) -> Vec<String> {
    let mut out = Vec::new();
    for (what, map) in [
        ("not read", &bulk.skipped),
        ("ignored on request", &bulk.ignored),
    ] {
        for (name, (count, first)) in map {
            out.push(format!("{name}: {count} card(s) {what}, first at {first}"));
        }
    }
    out
}

/// Nodes (grids used by shells, by ID), shells (by EID), element sets `all` and
/// `pid_N`, node set `all`. Grids no shell uses are dropped (and counted in a note).
fn mesh(cx: &mut Ctx) -> Result<Mesh> {
    let bulk = cx.bulk;
    let mut used = BTreeSet::new();
    for s in bulk.shells.values() {
        for (k, g) in s.nodes.iter().enumerate() {
            if !bulk.grids.contains_key(g) {
                return Err(FemError::input(
                    format!("{} field {} (G{})", s.at, 4 + k, k + 1),
                    format!("GRID {g} is not defined"),
                ));
            }
            used.insert(*g);
        }
    }
    if used.is_empty() {
        return Err(FemError::input(
            bulk_name(bulk),
            "the deck has no CQUAD4 or CTRIA3 element",
        ));
    }
    let mut m = Mesh::default();
    for g in &used {
        cx.node.insert(*g, m.nodes.len());
        m.nodes.push(cx.basic[g]);
    }
    let unused = bulk.grids.len() - used.len();
    if unused > 0 {
        cx.notes.push(format!(
            "{unused} GRID(s) used by no CQUAD4/CTRIA3 are not model nodes"
        ));
    }
    for (e, s) in bulk.shells.values().enumerate() {
        let ids: Vec<usize> = s.nodes.iter().map(|g| cx.node[g]).collect();
        let nodes = match ids[..] {
            [a, b, c, d] => [a, b, c, d],
            [a, b, c] => [a, b, c, c],
            _ => unreachable!("shells have 3 or 4 nodes"),
        };
        if (1..ids.len()).any(|i| ids[..i].contains(&ids[i])) {
            return Err(FemError::input(&s.at, "an element lists a grid twice"));
        }
        m.elements.push(ShellElement { nodes });
        m.element_sets
            .entry(format!("pid_{}", s.pid))
            .or_default()
            .push(e);
    }
    m.element_sets
        .insert("all".into(), (0..m.elements.len()).collect());
    m.node_sets
        .insert("all".into(), (0..m.nodes.len()).collect());
    Ok(m)
}

fn bulk_name(bulk: &Bulk) -> String {
    bulk.grids.values().next().map_or("deck".into(), |g| {
        g.at.split(':').next().unwrap_or("deck").to_string()
    })
}

fn element_frames(bulk: &Bulk, mesh: &Mesh) -> Result<Vec<ElementFrame>> {
    let mut out = Vec::with_capacity(mesh.elements.len());
    for (s, el) in bulk.shells.values().zip(&mesh.elements) {
        let x = el.nodes.map(|n| mesh.nodes[n]);
        match ElementFrame::new(&x) {
            Ok(f) => out.push(f),
            Err(FrameError::Degenerate) => {
                return Err(FemError::input(
                    &s.at,
                    format!("element {} has no area", s.id),
                ))
            }
            Err(FrameError::Inverted) => {
                return Err(FemError::input(
                    &s.at,
                    format!(
                        "element {} is not convex or its grids are out of order",
                        s.id
                    ),
                ))
            }
        }
    }
    Ok(out)
}

/// Sections per element: each property built once in material axes, then one copy per
/// distinct material orientation (none for MAT1-only properties, which are isotropic).
fn sections(
    cx: &mut Ctx,
    mesh: &Mesh,
    frames: &[ElementFrame],
) -> Result<(Vec<ShellSection>, Vec<usize>)> {
    let bulk = cx.bulk;
    let mut built: BTreeMap<i64, Built> = BTreeMap::new();
    let mut index: HashMap<(i64, u64), usize> = HashMap::new();
    let mut sections = Vec::new();
    let mut element_section = Vec::with_capacity(mesh.elements.len());
    for (e, s) in bulk.shells.values().enumerate() {
        if let Entry::Vacant(v) = built.entry(s.pid) {
            v.insert(property_of(bulk, s, &mut cx.notes)?);
        }
        let b = &built[&s.pid];
        let angle = if b.isotropic {
            0.0
        } else {
            material_angle(cx, s, mesh, e, &frames[e])?
        };
        let key = (s.pid, angle.to_bits());
        let i = *index.entry(key).or_insert_with(|| {
            let mut sec = b.section.clone();
            sec.angle += angle;
            sections.push(sec);
            sections.len() - 1
        });
        element_section.push(i);
    }
    Ok((sections, element_section))
}

/// The PSHELL or PCOMP of a shell, built.
fn property_of(bulk: &Bulk, s: &super::cards::Shell, notes: &mut Vec<String>) -> Result<Built> {
    match (bulk.pshells.get(&s.pid), bulk.pcomps.get(&s.pid)) {
        (Some(p), _) => property::pshell(p, &bulk.mats, notes),
        (None, Some(p)) => property::pcomp(p, &bulk.mats, notes),
        (None, None) => Err(FemError::input(
            format!("{} field 3 (PID)", s.at),
            format!("property {} is not a PSHELL or PCOMP of the deck", s.pid),
        )),
    }
}

/// The section angle that makes `Model::element_section` (which measures from the
/// projected global X axis) use NASTRAN's material axis: the G1-G2 edge turned by THETA,
/// or the projected x axis of MCID (QRG CQUAD4, CTRIA3).
fn material_angle(
    cx: &Ctx,
    s: &super::cards::Shell,
    mesh: &Mesh,
    e: usize,
    f: &ElementFrame,
) -> Result<f64> {
    let x = mesh.elements[e].nodes.map(|n| mesh.nodes[n]);
    let (dir, theta) = match s.orientation {
        Orientation::Theta(t) => (sub(x[1], x[0]), t.to_radians()),
        Orientation::Mcid(m) => {
            let c = [0, 1, 2].map(|k| x.iter().map(|p| p[k]).sum::<f64>() / 4.0);
            let fr = cx.frame(m, &format!("{} field 8 (MCID)", s.at))?;
            (fr.axes_at(c)[0], 0.0)
        }
    };
    let (px, py) = (dot(dir, f.r_ew[0]), dot(dir, f.r_ew[1]));
    if px.hypot(py) <= 1e-9 * coords::norm(dir) {
        return Err(FemError::input(
            &s.at,
            "the material x axis (MCID) is normal to the element",
        ));
    }
    let r = &f.r_ew;
    let reference = if r[2][0].abs() < 0.99 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let phi_model = dot(reference, r[1]).atan2(dot(reference, r[0]));
    Ok(py.atan2(px) + theta - phi_model)
}

/// Picks the case control's selection, the option, or the only top-level set.
fn select(
    case: &[(usize, String)],
    option: Option<i64>,
    top: &BTreeSet<i64>,
    what: &str,
    source: &str,
) -> Result<Option<i64>> {
    if let Some(v) = option {
        return Ok(Some(v));
    }
    let distinct: BTreeSet<&str> = case.iter().map(|(_, v)| v.as_str()).collect();
    match distinct.len() {
        0 => {}
        1 => {
            let (line, v) = &case[0];
            let id = super::values::parse_int(v)
                .filter(|&i| i > 0)
                .ok_or_else(|| {
                    FemError::input(
                        format!("{source}:{line}: {what} ="),
                        format!("expected a set ID, got \"{v}\""),
                    )
                })?;
            return Ok(Some(id));
        }
        _ => {
            return Err(FemError::input(
                format!("{source}: case control"),
                format!(
                "several {what} sets are selected ({distinct:?}); choose one with {} = N in [mesh]",
                what.to_ascii_lowercase()
            ),
            ))
        }
    }
    match top.len() {
        0 => Ok(None),
        1 => Ok(top.first().copied()),
        _ => Err(FemError::input(
            format!("{source}: {what}"),
            format!("the deck defines {what} sets {top:?} and selects none; choose one with {} = N in [mesh]", what.to_ascii_lowercase()),
        )),
    }
}

/// Basic DOF indices (0-5) for components of a grid whose displacement system has axes
/// `ax`: a complete triple maps to all three; a partial one needs the axes aligned with
/// basic ones (the fem model holds DOFs in global axes).
fn basic_dofs(ax: &[[f64; 3]; 3], comps: &[u8], at: &str) -> Result<Vec<usize>> {
    let mut out = Vec::new();
    for base in [0usize, 3] {
        let part: Vec<usize> = comps
            .iter()
            .map(|&c| c as usize - 1)
            .filter(|&c| c >= base && c < base + 3)
            .collect();
        if part.len() == 3 {
            out.extend(base..base + 3);
            continue;
        }
        for c in part {
            let axis = ax[c - base];
            let j = (0..3).find(|&j| axis[j].abs() > 1.0 - 1e-9).ok_or_else(|| {
                FemError::input(at, "a constraint on single components of a grid whose CD system is not aligned with the basic axes is not supported")
            })?;
            out.push(base + j);
        }
    }
    Ok(out)
}

fn constraints(
    cx: &mut Ctx,
    model: &mut Model,
    case: &CaseControl,
    opts: &ReadOptions,
) -> Result<()> {
    let bulk = cx.bulk;
    let referenced: BTreeSet<i64> = bulk.spcadd.values().flatten().copied().collect();
    let mut top: BTreeSet<i64> = bulk
        .spc
        .iter()
        .map(|s| s.sid)
        .filter(|s| !referenced.contains(s))
        .collect();
    top.extend(bulk.spcadd.keys());
    let chosen = select(&case.spc, opts.spc, &top, "SPC", &model.source)?;
    let members: BTreeSet<i64> = match chosen {
        Some(s) if bulk.spcadd.contains_key(&s) => bulk.spcadd[&s].iter().copied().collect(),
        Some(s) => [s].into(),
        None => BTreeSet::new(),
    };
    if let Some(s) = chosen {
        if !bulk.spcadd.contains_key(&s) && !bulk.spc.iter().any(|c| c.sid == s) {
            return Err(FemError::input(
                format!("{}: SPC", model.source),
                format!("SPC set {s} is selected but not defined"),
            ));
        }
    }
    let mut list: Vec<(i64, &[u8], &str)> = bulk
        .spc
        .iter()
        .filter(|c| members.contains(&c.sid))
        .flat_map(|c| {
            c.grids
                .iter()
                .map(|&g| (g, c.components.as_slice(), c.at.as_str()))
        })
        .collect();
    list.extend(
        bulk.grids
            .values()
            .filter(|g| !g.ps.is_empty())
            .map(|g| (g.id, g.ps.as_slice(), g.at.as_str())),
    );
    let mut off_mesh = 0;
    for (g, comps, at) in list {
        let Some(n) = cx.grid_node(g, at)? else {
            off_mesh += 1;
            continue;
        };
        let grid = &bulk.grids[&g];
        let ax = cx.frame(grid.cd, at)?.axes_at(cx.basic[&g]);
        for d in basic_dofs(&ax, comps, at)? {
            model.fixed[6 * n + d] = true;
        }
    }
    if off_mesh > 0 {
        cx.notes.push(format!(
            "{off_mesh} constraint(s) on grids that are not model nodes dropped"
        ));
    }
    Ok(())
}

/// SET1 -> `set1_N`; RBE2 -> `rbe2_EID` (dependent grids), RBE3 -> `rbe3_EID` (weighted
/// grids), listed as spiders with their centre grid.
fn node_sets(cx: &mut Ctx, model: &mut Model) -> Result<Vec<Spider>> {
    let bulk = cx.bulk;
    for (sid, ids) in &bulk.set1 {
        let nodes: BTreeSet<usize> = ids.iter().filter_map(|g| cx.node.get(g).copied()).collect();
        if nodes.len() < ids.len() {
            cx.notes.push(format!(
                "SET1 {sid}: {} of its IDs are not model nodes",
                ids.len() - nodes.len()
            ));
        }
        if !nodes.is_empty() {
            model
                .mesh
                .node_sets
                .insert(format!("set1_{sid}"), nodes.into_iter().collect());
        }
    }
    let mut spiders = Vec::new();
    let rbe2 = bulk.rbe2.iter().map(|r| {
        (
            r.id,
            r.independent,
            r.dependent.clone(),
            SpiderKind::Rigid,
            &r.at,
            r.components.clone(),
            true,
        )
    });
    let rbe3 = bulk.rbe3.iter().map(|r| {
        (
            r.id,
            r.reference,
            r.groups.iter().flat_map(|g| g.2.clone()).collect(),
            SpiderKind::Averaging,
            &r.at,
            r.components.clone(),
            r.groups.iter().all(|g| g.0 == r.groups[0].0),
        )
    });
    for (eid, centre, grids, kind, at, components, equal) in rbe2.chain(rbe3) {
        let mut nodes = BTreeSet::new();
        for g in &grids {
            match cx.grid_node(*g, at)? {
                Some(n) => nodes.insert(n),
                None => return Err(FemError::input(at, format!("GRID {g} is on no CQUAD4/CTRIA3: only spiders onto shell nodes are supported"))),
            };
        }
        cx.grid_node(centre, at)?;
        let prefix = if kind == SpiderKind::Rigid {
            "rbe2"
        } else {
            "rbe3"
        };
        let name = format!("{prefix}_{eid}");
        let six = (1..=6).all(|c| components.contains(&c));
        let all_six = six && equal;
        let card = prefix.to_ascii_uppercase();
        if !equal {
            cx.notes.push(format!("{at}: {card} {eid} weights its grids unequally: read as node set \"{name}\", not made an interface (flexmb's averaging spider weights its members equally)"));
        } else if all_six {
            cx.notes.push(format!("{at}: {card} {eid} read as node set \"{name}\" with centre GRID {centre}: a body file on this model gets it as interface \"{name}\" (spider \"{}\" at the centre grid) unless it says model_interfaces = false", if kind == SpiderKind::Rigid { "rigid" } else { "average" }));
        } else {
            cx.notes.push(format!("{at}: {card} {eid} ties components {:?} only: read as node set \"{name}\", not made an interface (flexmb's spiders tie all six); declare it in the body file if a six-DOF spider will do", components));
        }
        model.connectors.push(crate::model::Connector {
            set: name.clone(),
            kind: if kind == SpiderKind::Rigid {
                crate::model::ConnectorKind::Rigid
            } else {
                crate::model::ConnectorKind::Average
            },
            centre: cx.basic[&centre],
            all_six,
            origin: format!("{card} {eid} ({at})"),
        });
        model
            .mesh
            .node_sets
            .insert(name.clone(), nodes.into_iter().collect());
        spiders.push(Spider {
            element: eid,
            kind,
            nodes: name,
            centre_grid: centre,
            centre: cx.basic[&centre],
            components,
        });
    }
    Ok(spiders)
}

/// CONM2 (QRG): mass M at offset X from its grid (X in CID at the grid; CID = -1: X is
/// the mass centre in basic), inertia about the mass centre
/// `[[I11, -I21, -I31], [-I21, I22, -I32], [-I31, -I32, I33]]` in CID; scaled by WTMASS.
fn point_masses(cx: &mut Ctx, model: &mut Model, wtmass: f64) -> Result<()> {
    for c in &cx.bulk.conm2 {
        let Some(n) = cx.grid_node(c.grid, &c.at)? else {
            return Err(FemError::input(format!("{} field 3 (G)", c.at), format!("GRID {} is on no CQUAD4/CTRIA3: a mass there needs an RBE2, which the fem model does not have (add ignore = [\"CONM2\"] to drop it)", c.grid)));
        };
        let p = cx.basic[&c.grid];
        let (r, ax) = if c.cid == -1 {
            (sub(c.x, p), Frame::BASIC.axes)
        } else {
            let ax = cx
                .frame(c.cid, &format!("{} field 4 (CID)", c.at))?
                .axes_at(p);
            let r = [0, 1, 2].map(|j| (0..3).map(|k| c.x[k] * ax[k][j]).sum());
            (r, ax)
        };
        if !(c.m.is_finite() && c.m >= 0.0) || c.i.iter().any(|v| !v.is_finite()) {
            return Err(FemError::input(
                &c.at,
                "M must be zero or positive and the inertias finite",
            ));
        }
        let [i11, i21, i22, i31, i32, i33] = c.i;
        let local = [[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]];
        model
            .point_masses
            .push((n, mass6(c.m * wtmass, r, local, &ax, wtmass)));
    }
    Ok(())
}

/// The 6x6 rigid-body mass about a node of a mass `m` at offset `r` (basic) with inertia
/// `i` (about its centre, in axes `ax`): `[[m I, -m S(r)], [m S(r), I_basic - m S(r)^2]]`.
fn mass6(m: f64, r: [f64; 3], i: [[f64; 3]; 3], ax: &[[f64; 3]; 3], scale: f64) -> [[f64; 6]; 6] {
    let s = [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]];
    let mut out = [[0.0; 6]; 6];
    for a in 0..3 {
        out[a][a] = m;
        for b in 0..3 {
            out[a][3 + b] = -m * s[a][b];
            out[3 + a][b] = m * s[a][b];
            let ss: f64 = (0..3).map(|k| s[a][k] * s[k][b]).sum();
            let ib: f64 = (0..3)
                .flat_map(|k| (0..3).map(move |l| (k, l)))
                .map(|(k, l)| ax[k][a] * i[k][l] * ax[l][b])
                .sum();
            out[3 + a][3 + b] = scale * ib - m * ss;
        }
    }
    out
}

/// FORCE/MOMENT (direction in CID at the grid) and PLOAD4 of the selected load set,
/// with LOAD combinations `S sum Si Li`.
fn loads(cx: &mut Ctx, model: &mut Model, case: &CaseControl, opts: &ReadOptions) -> Result<()> {
    let bulk = cx.bulk;
    let referenced: BTreeSet<i64> = bulk
        .loads
        .values()
        .flat_map(|(_, p)| p.iter().map(|x| x.1))
        .collect();
    let mut top: BTreeSet<i64> = bulk
        .forces
        .iter()
        .map(|f| f.sid)
        .chain(bulk.pload4.iter().map(|p| p.0))
        .filter(|s| !referenced.contains(s))
        .collect();
    top.extend(bulk.loads.keys());
    let chosen = match select(&case.load, opts.load, &top, "LOAD", &model.source) {
        Ok(c) => c,
        Err(e) => {
            cx.notes.push(format!("{e}; no load read"));
            None
        }
    };
    let Some(sid) = chosen else { return Ok(()) };
    let factors: Vec<(i64, f64)> = match bulk.loads.get(&sid) {
        Some((s, parts)) => parts.iter().map(|(si, li)| (*li, s * si)).collect(),
        None => vec![(sid, 1.0)],
    };
    let eindex: BTreeMap<i64, usize> = bulk
        .shells
        .keys()
        .enumerate()
        .map(|(i, k)| (*k, i))
        .collect();
    for (set, scale) in factors {
        for f in bulk.forces.iter().filter(|f| f.sid == set) {
            let Some(n) = cx.grid_node(f.grid, &f.at)? else {
                return Err(FemError::input(
                    &f.at,
                    format!("GRID {} is not a model node", f.grid),
                ));
            };
            let ax = cx
                .frame(f.cid, &format!("{} field 4 (CID)", f.at))?
                .axes_at(cx.basic[&f.grid]);
            let mut v = [0.0; 6];
            let off = if f.moment { 3 } else { 0 };
            for j in 0..3 {
                v[off + j] = scale * (0..3).map(|k| f.value[k] * ax[k][j]).sum::<f64>();
            }
            model.nodal_loads.push((n, v));
        }
        for (_, e1, e2, p, at) in bulk.pload4.iter().filter(|p| p.0 == set) {
            if !eindex.contains_key(e1) {
                return Err(FemError::input(
                    format!("{at} field 3 (EID)"),
                    format!("element {e1} is not a CQUAD4 or CTRIA3 of the deck"),
                ));
            }
            for (_, &e) in eindex.range(*e1..=*e2) {
                model.pressures.push((e, scale * p));
            }
        }
    }
    Ok(())
}
