//! The hash every other module uses (a leaf: it imports nothing of the
//! crate).

use sha2::{Digest, Sha256};

/// SHA-256.
pub fn sha256(data: &[u8]) -> [u8; 32] {
    Sha256::digest(data).into()
}
