//! Byte layout of `.modal` files (all integers little-endian):
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic `FLEXMBMD` |
//! | 8 | 4 | format version (u32) |
//! | 12 | 8 | payload length L (u64) |
//! | 20 | L | payload: `ModalBody` in bincode 2 `standard()` encoding (serde) |
//! | 20 + L | 8 | FNV-1a 64 checksum of the payload (u64) |
//!
//! The checksum is verified before decoding, so corrupted bytes never reach the decoder.

use crate::{fnv1a64, ModalBody, ModalError, Result, FORMAT_VERSION, READABLE_VERSIONS};
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"FLEXMBMD";
const HEADER: usize = 20;

/// Encodes a body to the file bytes.
pub fn encode(body: &ModalBody) -> Result<Vec<u8>> {
    let payload = bincode::serde::encode_to_vec(body, bincode::config::standard())
        .map_err(|e| ModalError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(HEADER + payload.len() + 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    out.extend_from_slice(&fnv1a64(&[&payload]).to_le_bytes());
    Ok(out)
}

/// Decodes file bytes; `path` labels errors.
pub fn decode(bytes: &[u8], path: &Path) -> Result<ModalBody> {
    let err = |m: String| ModalError::File {
        path: path.into(),
        message: m,
    };
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(err("not a flexmb modal body file (bad magic bytes)".into()));
    }
    if bytes.len() < HEADER {
        return Err(err(format!(
            "truncated: {} bytes, the header alone needs {HEADER}",
            bytes.len()
        )));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if !READABLE_VERSIONS.contains(&version) {
        return Err(err(format!("format version {version}; this build reads versions {READABLE_VERSIONS:?} and writes {FORMAT_VERSION} (rebuild the file with `cargo xtask modes`)")));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let need = (HEADER as u64).saturating_add(len).saturating_add(8);
    if (bytes.len() as u64) < need {
        return Err(err(format!(
            "truncated: {} bytes, the header announces {need}",
            bytes.len()
        )));
    }
    if (bytes.len() as u64) > need {
        return Err(err(format!(
            "{} trailing bytes after the checksum",
            bytes.len() as u64 - need
        )));
    }
    let len = len as usize;
    let payload = &bytes[HEADER..HEADER + len];
    let stored = u64::from_le_bytes(bytes[HEADER + len..].try_into().unwrap());
    if fnv1a64(&[payload]) != stored {
        return Err(err("corrupted: checksum mismatch".into()));
    }
    let decoded = if version < 3 {
        decode_payload::<crate::ModalBodyV2>(payload).map(|(b, used)| (b.into(), used))
    } else {
        decode_payload::<ModalBody>(payload)
    };
    let (body, used) = decoded.map_err(|e| err(format!("undecodable payload: {e}")))?;
    if used != len {
        return Err(err(format!("payload has {} undecoded bytes", len - used)));
    }
    Ok(body)
}

/// The payload through bincode with a limit on what it may allocate: bincode checks
/// every length it reads against the limit before allocating, and without one a damaged
/// length allocates whatever it says (a string "of" 7e16 bytes; found by the AFL target
/// `fuzz/afl` modal). The decoded body needs at most about 8x its encoding (varint
/// integers widen to 8 bytes), so the limit is the smallest of 1, 16, 256 MiB, 4 and
/// 64 GiB at or above 16x the payload, else 1 TiB: allocation stays within 256x the file
/// (above 64 KiB). The limit is a type parameter, and each tier instantiates the whole
/// serde decoder of `ModalBody`: six instantiations instead of the eleven of a tier per
/// power of four keep this crate's code 11% smaller. The limit does not change the
/// encoding.
fn decode_payload<T: serde::de::DeserializeOwned>(
    payload: &[u8],
) -> std::result::Result<(T, usize), bincode::error::DecodeError> {
    let need = payload.len().saturating_mul(16);
    macro_rules! limited {
        ($($bits:literal),*) => {
            $(
                if need <= 1usize << $bits {
                    return bincode::serde::decode_from_slice(
                        payload,
                        bincode::config::standard().with_limit::<{ 1usize << $bits }>(),
                    );
                }
            )*
        };
    }
    limited!(20, 24, 28, 32, 36);
    bincode::serde::decode_from_slice(
        payload,
        bincode::config::standard().with_limit::<{ 1usize << 40 }>(),
    )
}

/// Reads and verifies a `.modal` file.
pub fn read(path: &Path) -> Result<ModalBody> {
    let bytes = std::fs::read(path).map_err(|e| ModalError::Io {
        path: path.into(),
        source: e,
    })?;
    decode(&bytes, path)
}
