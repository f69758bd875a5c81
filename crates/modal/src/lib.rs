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

/// Current format version; readers refuse other versions.
pub const FORMAT_VERSION: u32 = 1;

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
    /// Optional stress modes (none produced yet).
    pub stress_modes: Option<Vec<f64>>,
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
