//! The body file (`BODY.toml`): which FE model, which interfaces, which modes. Every key
//! is documented in `docs/body-file.md`.

use crate::{ModesError, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct RawBody {
    model: PathBuf,
    #[serde(default)]
    craig_bampton: bool,
    #[serde(default)]
    interface: Vec<InterfaceSpec>,
    /// The model's connectors (NASTRAN RBE2/RBE3 tying all six DOFs) become interfaces
    /// too, unless listed or this is false.
    #[serde(default = "yes")]
    model_interfaces: bool,
    normal_modes: Option<NormalModesSpec>,
    #[serde(default)]
    static_mode: Vec<BTreeMap<String, toml::Value>>,
    #[serde(default)]
    orthonormalize: OrthonormalizeSpec,
    #[serde(default)]
    damping: DampingSpec,
    stress: Option<StressSpec>,
    #[serde(default)]
    geometric_stiffness: GeometricStiffnessSpec,
}

/// `[geometric_stiffness]`: store the modal geometric stiffness of the inertia load
/// states (`crate::geometric`), which a scene's `[effects] geometric_stiffening` needs.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GeometricStiffnessSpec {
    /// Off by default: the static solves and projections cost time at every reduction.
    #[serde(default)]
    pub enabled: bool,
    /// Interfaces whose loads (joint reactions, force elements) are load states too: six
    /// unit loads each, the body held at the interfaces not listed (`crate::geometric`).
    #[serde(default)]
    pub interface_forces: Vec<String>,
}

/// `[stress]`: store the stress modes of these elements in the `.modal` file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StressSpec {
    /// An element set of the model (`"all"` for every element).
    pub elements: String,
}

/// `[[interface]]`: a named attachment point of the body.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InterfaceSpec {
    pub name: String,
    /// A node set of the model (mesher set, physical group or `[[node_set]]`).
    pub nodes: String,
    /// For a set of several nodes: `"rigid"` (RBE2-like spider to a new node at the
    /// set's centroid) or `"average"` (RBE3-like). A single-node set needs none; a
    /// model connector's set (`rbe2_EID`, `rbe3_EID`) takes its kind.
    pub spider: Option<Spider>,
    /// The spider's interface node (model coordinates; default the members' centroid, a
    /// model connector's centre grid for its set).
    #[serde(default)]
    pub centre: Option<[f64; 3]>,
}

impl BodySpec {
    /// The interfaces on `model`: the body file's, those on a model connector's set
    /// taking its spider kind and centre where the file gives none, then (with
    /// `model_interfaces`) every six-DOF connector not listed, named after its set.
    pub fn interfaces_on(&self, model: &fem::Model) -> Vec<InterfaceSpec> {
        use fem::model::ConnectorKind;
        let kind = |k: ConnectorKind| match k {
            ConnectorKind::Rigid => Spider::Rigid,
            ConnectorKind::Average => Spider::Average,
        };
        let mut out: Vec<InterfaceSpec> = self
            .interfaces
            .iter()
            .map(
                |i| match model.connectors.iter().find(|c| c.set == i.nodes) {
                    Some(c) => InterfaceSpec {
                        spider: i.spider.or(Some(kind(c.kind))),
                        centre: i.centre.or(Some(c.centre)),
                        ..i.clone()
                    },
                    None => i.clone(),
                },
            )
            .collect();
        if self.model_interfaces {
            for c in &model.connectors {
                let listed = out.iter().any(|i| i.nodes == c.set || i.name == c.set);
                if c.all_six && !listed {
                    out.push(InterfaceSpec {
                        name: c.set.clone(),
                        nodes: c.set.clone(),
                        spider: Some(kind(c.kind)),
                        centre: Some(c.centre),
                    });
                }
            }
        }
        out
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Spider {
    Rigid,
    Average,
}

/// `[normal_modes]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NormalModesSpec {
    pub count: usize,
    #[serde(default)]
    pub interfaces: InterfaceCondition,
    /// Eigen shift; absent: automatic (0 when the stiffness is positive definite, else a
    /// negative shift from the matrices' scale, as free-interface modes of a free body need).
    #[serde(default)]
    pub shift: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum InterfaceCondition {
    #[default]
    Fixed,
    Free,
}

/// `[orthonormalize]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OrthonormalizeSpec {
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Directions whose (scaled) mass Gram eigenvalue is below this are dropped.
    #[serde(default = "default_dependence_tol")]
    pub dependence_tol: f64,
}

impl Default for OrthonormalizeSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            dependence_tol: default_dependence_tol(),
        }
    }
}

fn yes() -> bool {
    true
}
fn default_dependence_tol() -> f64 {
    1e-8
}

/// `[damping]`: modal damping ratio per mode, by frequency band (Adams' default bands:
/// 1% below 100 Hz, 10% below 1 kHz, 100% above), or one ratio for all.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DampingSpec {
    pub ratio: Option<f64>,
    /// `[[f_upper_hz, ratio], ...]`, ascending; above the last band the last ratio applies.
    #[serde(default = "default_bands")]
    pub bands: Vec<[f64; 2]>,
}

impl Default for DampingSpec {
    fn default() -> Self {
        Self {
            ratio: None,
            bands: default_bands(),
        }
    }
}

fn default_bands() -> Vec<[f64; 2]> {
    vec![[100.0, 0.01], [1000.0, 0.1], [f64::INFINITY, 1.0]]
}

impl DampingSpec {
    /// The damping ratio of a mode of frequency `f_hz`.
    pub fn ratio_at(&self, f_hz: f64) -> f64 {
        if let Some(r) = self.ratio {
            return r;
        }
        for b in &self.bands {
            if f_hz < b[0] {
                return b[1];
            }
        }
        self.bands.last().map_or(0.0, |b| b[1])
    }
}

/// Per DOF of an interface in a load case (the paper's Table 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DofCondition {
    Unit,
    Fixed,
    Free,
}

/// A static-mode load case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CaseKind {
    /// Unit force (or moment) on the unit DOFs.
    Attachment,
    /// Unit displacement (or rotation) of the unit DOFs.
    Constraint,
}

/// One `[[static_mode]]` table: its kind and, per listed interface, six conditions
/// (X, Y, Z, RX, RY, RZ). Interfaces not listed are fixed.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadCase {
    pub kind: CaseKind,
    pub rows: BTreeMap<String, [DofCondition; 6]>,
    /// Where it came from, for messages: `static_mode[i]`.
    pub label: String,
}

/// A validated body file.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    /// The FE model file, resolved against the body file's folder.
    pub model: PathBuf,
    pub craig_bampton: bool,
    pub interfaces: Vec<InterfaceSpec>,
    /// Whether the model's connectors become interfaces ([`BodySpec::interfaces_on`]).
    pub model_interfaces: bool,
    pub normal_modes: NormalModesSpec,
    pub cases: Vec<LoadCase>,
    pub orthonormalize: OrthonormalizeSpec,
    pub damping: DampingSpec,
    /// `[stress]`: the elements whose stress modes the file stores (none without it).
    pub stress: Option<StressSpec>,
    /// `[geometric_stiffness]`.
    pub geometric_stiffness: GeometricStiffnessSpec,
    /// The body file's path (for messages and the content hash).
    pub source: PathBuf,
}

impl BodySpec {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModesError::Io {
            path: path.into(),
            source: e,
        })?;
        Self::from_toml(&text, path)
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let ctx = |k: &str| format!("{}: {k}", path.display());
        let raw: RawBody = toml::from_str(text).map_err(|e| {
            ModesError::input(
                path.display().to_string(),
                e.to_string().trim_end().to_string(),
            )
        })?;
        let mut names = std::collections::BTreeSet::new();
        for (i, itf) in raw.interface.iter().enumerate() {
            if !names.insert(itf.name.clone()) {
                return Err(ModesError::input(
                    ctx(&format!("interface[{i}]")),
                    format!("interface name \"{}\" is used twice", itf.name),
                ));
            }
        }
        let mut cases = Vec::new();
        for (i, table) in raw.static_mode.iter().enumerate() {
            cases.push(load_case(table, format!("static_mode[{i}]"), &names, &ctx)?);
        }
        let normal_modes = raw.normal_modes.unwrap_or(NormalModesSpec {
            count: 0,
            interfaces: InterfaceCondition::Fixed,
            shift: None,
        });
        if normal_modes.shift.is_some_and(|s| !s.is_finite()) {
            return Err(ModesError::input(
                ctx("normal_modes.shift"),
                "must be finite",
            ));
        }
        let tol = raw.orthonormalize.dependence_tol;
        if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
            return Err(ModesError::input(
                ctx("orthonormalize.dependence_tol"),
                format!("must lie in (0, 1), got {tol}"),
            ));
        }
        if let Some(r) = raw.damping.ratio {
            if !(r.is_finite() && r >= 0.0) {
                return Err(ModesError::input(
                    ctx("damping.ratio"),
                    format!("must be zero or positive, got {r}"),
                ));
            }
        }
        let gs = &raw.geometric_stiffness;
        if !gs.enabled && !gs.interface_forces.is_empty() {
            return Err(ModesError::input(
                ctx("geometric_stiffness.interface_forces"),
                "interface load states are part of the geometric stiffness: set enabled = true too",
            ));
        }
        if raw.interface.is_empty() && !cases.is_empty() {
            return Err(ModesError::input(
                ctx("interface"),
                "static modes need at least one [[interface]]",
            ));
        }
        Ok(Self {
            model: path.parent().unwrap_or(Path::new(".")).join(&raw.model),
            craig_bampton: raw.craig_bampton,
            interfaces: raw.interface,
            model_interfaces: raw.model_interfaces,
            normal_modes,
            cases,
            orthonormalize: raw.orthonormalize,
            damping: raw.damping,
            stress: raw.stress,
            geometric_stiffness: raw.geometric_stiffness,
            source: path.to_path_buf(),
        })
    }
}

/// One `[[static_mode]]` table: its kind and one condition row per named interface, at
/// least one of them "unit".
fn load_case(
    table: &BTreeMap<String, toml::Value>,
    label: String,
    names: &std::collections::BTreeSet<String>,
    ctx: &dyn Fn(&str) -> String,
) -> Result<LoadCase> {
    let c = ctx(&label);
    let kind = match table.get("kind").and_then(|v| v.as_str()) {
        Some("attachment") => CaseKind::Attachment,
        Some("constraint") => CaseKind::Constraint,
        Some(other) => {
            return Err(ModesError::input(
                c,
                format!("kind must be \"attachment\" or \"constraint\", got \"{other}\""),
            ))
        }
        None => {
            return Err(ModesError::input(
                c,
                "missing kind = \"attachment\" | \"constraint\"",
            ))
        }
    };
    let mut rows = BTreeMap::new();
    for (key, value) in table.iter().filter(|(k, _)| k.as_str() != "kind") {
        if !names.contains(key) {
            return Err(ModesError::input(
                format!("{c}.{key}"),
                format!(
                    "unknown interface \"{key}\" (interfaces: {})",
                    names.iter().cloned().collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        rows.insert(key.clone(), condition_row(value, &format!("{c}.{key}"))?);
    }
    if !rows.values().flatten().any(|d| *d == DofCondition::Unit) {
        return Err(ModesError::input(
            c,
            "a load case needs at least one \"unit\" entry",
        ));
    }
    Ok(LoadCase { kind, rows, label })
}

/// An interface's six conditions (X, Y, Z, RX, RY, RZ): "unit", "fixed" or "free".
fn condition_row(value: &toml::Value, key: &str) -> Result<[DofCondition; 6]> {
    let arr = value.as_array().ok_or_else(|| {
        ModesError::input(
            key,
            "expected a list of six of \"unit\", \"fixed\", \"free\"",
        )
    })?;
    if arr.len() != 6 {
        return Err(ModesError::input(
            key,
            format!(
                "expected six entries (X, Y, Z, RX, RY, RZ), got {}",
                arr.len()
            ),
        ));
    }
    let mut row = [DofCondition::Fixed; 6];
    for (k, v) in arr.iter().enumerate() {
        row[k] = match v.as_str() {
            Some("unit") => DofCondition::Unit,
            Some("fixed") => DofCondition::Fixed,
            Some("free") => DofCondition::Free,
            _ => {
                return Err(ModesError::input(
                    format!("{key}[{k}]"),
                    format!("expected \"unit\", \"fixed\" or \"free\", got {v}"),
                ))
            }
        };
    }
    Ok(row)
}
