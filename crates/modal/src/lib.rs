//! The modal body file (`.modal`): everything the multibody code needs of a flexible
//! body and nothing it doesn't (modes, invariants, interfaces, the mesh for
//! visualisation), and its byte encoding ([`codec`], serde + bincode 2.0.x, the one place
//! that names bincode). A crate of its own so that the multibody runtime depends on the
//! file format, not on the FE preprocessing (`fem`, `modes`, faer's sparse code). Layout
//! and fields: `docs/modal-file.md`.
//!
//! ```
//! // Damaged bytes never reach the decoder, and the error names the file.
//! let e = modal::codec::decode(b"FLEXMBMD\x01\x00", std::path::Path::new("panel.modal"));
//! assert!(e.unwrap_err().to_string().starts_with("panel.modal: truncated"));
//! ```

pub mod codec;

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Errors of reading or writing a `.modal` file; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ModalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a valid modal body file.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// The body could not be encoded.
    #[error("encoding the modal body: {0}")]
    Encode(String),
}

pub type Result<T, E = ModalError> = std::result::Result<T, E>;

/// Where a final vector of the reduction comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    Normal,
    Static,
    Mixed,
}

/// The invariants of a body for `p` modes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Invariants {
    pub mass: f64,
    pub first_moment: [f64; 3],
    pub center_of_mass: [f64; 3],
    /// About the body origin.
    pub inertia_origin: [[f64; 3]; 3],
    /// About the centre of mass.
    pub inertia_cm: [[f64; 3]; 3],
    /// `L_t[a] = integral rho Phi_a` (3 per mode).
    pub participation: Vec<[f64; 3]>,
    /// `L_r[a] = integral rho s x Phi_a` (+ rotary inertia), 3 per mode.
    pub rotation_coupling: Vec<[f64; 3]>,
    /// `P^{kl}_a`, layout `[a][k][l]`.
    pub position_mode_moments: Vec<[[f64; 3]; 3]>,
    /// `S^{kl}_ab`, layout `((k * 3 + l) * p + a) * p + b`.
    pub mode_mode_moments: Vec<f64>,
    pub modes: usize,
}

impl Invariants {
    pub fn mode_mode(&self, k: usize, l: usize, a: usize, b: usize) -> f64 {
        self.mode_mode_moments[((k * 3 + l) * self.modes + a) * self.modes + b]
    }
}

/// Current format version. Version 3 added `geometric_stiffness`
/// ([`GeometricStiffness`]); version 2 gave `stress_modes` its layout ([`StressModes`]).
/// Files of versions 1 and 2 (whose `stress_modes` of version 1 was always `None` and
/// encodes the same) stay readable ([`READABLE_VERSIONS`]) and read with
/// `geometric_stiffness = None`.
pub const FORMAT_VERSION: u32 = 3;
/// The versions this build reads.
pub const READABLE_VERSIONS: [u32; 3] = [1, 2, 3];

/// The reference load states of the floating frame whose membrane stress stiffens the
/// body, in the order of [`GeometricStiffness::matrices`]: with `a_O` the acceleration of
/// the body origin, `g` gravity, `alpha` and `w` the frame's angular acceleration and
/// velocity (all in body axes), a material point at `s` accelerates by
/// `a_O + alpha x s + w x (w x s)`, and the amplitudes of the states are
/// `[a_O - g; alpha; wx^2, wy^2, wz^2, wx wy, wy wz, wz wx]`. State j is the body under
/// the inertia load `-M a_j` of its acceleration field at unit amplitude
/// (`w x (w x s) = sum_ij w_i w_j (e_i s_j - delta_ij s)`: the square `wi^2` has the field
/// `e_i s_i - s`, the product `wi wj` the field `e_i s_j + e_j s_i`).
pub const INERTIA_LOAD_STATES: [&str; 12] = [
    "ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z", "wx_wx", "wy_wy", "wz_wz", "wx_wy", "wy_wz",
    "wz_wx",
];

/// The components of an interface load state, after the twelve inertia states: state
/// `"NAME.fx"` is a unit force along the body's x axis at interface NAME's node, `"NAME.mx"`
/// a unit moment about it (body axes, about the interface node), so that the amplitudes
/// are the interface's load in N and N m. Only the interfaces a body file lists in
/// `[geometric_stiffness] interface_forces` have them; the body is then held at the
/// others (at its first interface when every one is listed, whose states are zero: its
/// load follows from the body's equilibrium).
pub const INTERFACE_LOAD_COMPONENTS: [&str; 6] = ["fx", "fy", "fz", "mx", "my", "mz"];

/// The modal geometric stiffness of a body's reference load states (Wallrapp's SID
/// first-order terms; Shabana, *Dynamics of Multibody Systems*, 3rd ed., sec. 6.10):
/// `K_G,j = Phi^T K_G(sigma_j) Phi` with `sigma_j` the membrane stress of load state j
/// (the body held at its interfaces, as its constraint modes are) and `K_G(sigma)` the
/// shell's geometric stiffness. A run with `geometric_stiffening` adds
/// `-sum_j c_j K_G,j eta` to the modal forces, `c_j` the state's current amplitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeometricStiffness {
    /// The load states, by name: [`INERTIA_LOAD_STATES`], then six per loaded interface
    /// ([`INTERFACE_LOAD_COMPONENTS`], `"NAME.fx"` ...).
    pub states: Vec<String>,
    /// How the body was held for the static solves: `"interfaces held"` (every
    /// interface), or `"held: A, B; loaded: C"` with interface load states.
    pub support: String,
    /// Number of modes p.
    pub modes: usize,
    /// `matrices[(j * p + a) * p + b]`: state j's entry (a, b), symmetric.
    pub matrices: Vec<f64>,
}

impl GeometricStiffness {
    /// The interfaces with load states, in order, each with its first state's index.
    pub fn loaded_interfaces(&self) -> Vec<(&str, usize)> {
        let mut out = Vec::new();
        let mut j = INERTIA_LOAD_STATES.len();
        while j + 6 <= self.states.len() {
            let name = self.states[j]
                .strip_suffix(".fx")
                .unwrap_or(&self.states[j]);
            out.push((name, j));
            j += 6;
        }
        out
    }

    /// State j's p x p matrix, row-major.
    pub fn matrix(&self, j: usize) -> &[f64] {
        let p2 = self.modes * self.modes;
        &self.matrices[j * p2..(j + 1) * p2]
    }
}

/// The stress modes of a body: per mode and stored element, the stresses of the mode
/// shape at the element's centroid (`fem::stress`): for each of its surfaces (layer
/// bottom and top, a single layer's middle too) `[s11, s22, t12]` in the layer's
/// material axes, then the transverse shear `[tau13, tau23]`. Stresses are linear in the
/// displacement: a deformation `sum_a eta_a phi_a` has the stresses `sum_a eta_a
/// sigma_a` (von Mises is formed after the sum).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressModes {
    /// The stored elements (mesh indices), ascending.
    pub elements: Vec<u32>,
    /// Element k's block is `row[offsets[k]..offsets[k + 1]]` of a mode's row (length
    /// `elements + 1`); its last two entries are the transverse shear.
    pub offsets: Vec<u32>,
    /// Per surface, in block order: its layer and height.
    pub surfaces: Vec<(u32, f64)>,
    /// Whether element k's transverse shear is a sandwich core's.
    pub core: Vec<bool>,
    /// `values[a * row + j]`, `row = offsets[elements]`: mode a's entry j.
    pub values: Vec<f64>,
}

impl StressModes {
    /// The length of one mode's row.
    pub fn row_len(&self) -> usize {
        self.offsets.last().map_or(0, |&o| o as usize)
    }

    /// The surfaces of stored element k (their range into `surfaces`).
    pub fn surface_range(&self, k: usize) -> std::ops::Range<usize> {
        let count = |i: usize| ((self.offsets[i + 1] - self.offsets[i]) as usize - 2) / 3;
        let first: usize = (0..k).map(count).sum();
        first..first + count(k)
    }
}

/// One mode of the body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeRecord {
    pub frequency_hz: f64,
    /// omega^2 = modal stiffness (modes are mass-normalised).
    pub eigenvalue: f64,
    pub origin: Origin,
    /// Mass fraction from the normal modes.
    pub normal_fraction: f64,
    /// Default modal damping ratio (the body file's [damping]).
    pub damping_ratio: f64,
}

/// An interface: its node and the six mode rows (translations, rotations) per mode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InterfaceRecord {
    pub name: String,
    /// Interface node position in the body frame.
    pub position: [f64; 3],
    /// The mesh node if a single node, else `None` (a spider's own node).
    pub node: Option<u32>,
    /// `"rigid"` for a spider.
    pub spider: Option<String>,
    pub members: Vec<u32>,
    /// `rows[a]` = the interface node's [u, v, w, theta_x, theta_y, theta_z] in mode a.
    pub rows: Vec<[f64; 6]>,
}

/// The mesh and mode shapes for visualisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeshRecord {
    pub nodes: Vec<[f64; 3]>,
    /// Quadrilaterals; a triangle repeats its third node.
    pub elements: Vec<[u32; 4]>,
    /// `shapes[(a * nodes + i) * 6 + q]`: DOF q of node i in mode a.
    pub shapes: Vec<f64>,
}

/// The whole modal body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModalBody {
    /// Unit system label of the FE model.
    pub units: String,
    /// What was reduced: body and model file names.
    pub source: String,
    /// FNV-1a 64 hash of the input files' contents (body, model, mesh).
    pub input_hash: u64,
    /// Producer and its version.
    pub producer: String,
    pub modes: Vec<ModeRecord>,
    pub invariants: Invariants,
    pub interfaces: Vec<InterfaceRecord>,
    pub mesh: MeshRecord,
    /// Input vectors dropped as nearly dependent, by label.
    pub dropped: Vec<String>,
    /// Rigid-body combinations removed by the orthonormalisation.
    pub rigid_removed: usize,
    /// The stress modes, when the body file asked for them (`[stress]`).
    pub stress_modes: Option<StressModes>,
    /// The modal geometric stiffness of the reference load states (format version 3;
    /// `None` in older files and when the body file's `[geometric_stiffness]` is off).
    pub geometric_stiffness: Option<GeometricStiffness>,
}

/// The payload of format versions 1 and 2: [`ModalBody`] without `geometric_stiffness`
/// (bincode is positional, so an older file decodes only into its own layout).
#[derive(Deserialize)]
pub(crate) struct ModalBodyV2 {
    units: String,
    source: String,
    input_hash: u64,
    producer: String,
    modes: Vec<ModeRecord>,
    invariants: Invariants,
    interfaces: Vec<InterfaceRecord>,
    mesh: MeshRecord,
    dropped: Vec<String>,
    rigid_removed: usize,
    stress_modes: Option<StressModes>,
}

impl From<ModalBodyV2> for ModalBody {
    fn from(v: ModalBodyV2) -> Self {
        Self {
            units: v.units,
            source: v.source,
            input_hash: v.input_hash,
            producer: v.producer,
            modes: v.modes,
            invariants: v.invariants,
            interfaces: v.interfaces,
            mesh: v.mesh,
            dropped: v.dropped,
            rigid_removed: v.rigid_removed,
            stress_modes: v.stress_modes,
            geometric_stiffness: None,
        }
    }
}

impl ModalBody {
    pub fn interface(&self, name: &str) -> Option<&InterfaceRecord> {
        self.interfaces.iter().find(|i| i.name == name)
    }
}

/// FNV-1a 64-bit hash (Fowler, Noll, Vo), for content hashes and the file checksum.
pub fn fnv1a64(chunks: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for c in chunks {
        for &b in *c {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}
