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

/// Current format version. Version 2 gave `stress_modes` its layout ([`StressModes`]);
/// version 1 files, whose `stress_modes` was always `None` (and encodes the same), stay
/// readable ([`READABLE_VERSIONS`]).
pub const FORMAT_VERSION: u32 = 2;
/// The versions this build reads.
pub const READABLE_VERSIONS: [u32; 2] = [1, 2];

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
