//! A keyed hash for maps keyed by node ids: a multiply-xorshift of the id
//! with two keys drawn per process from std's random hasher keys. SipHash
//! was a third of a 1,000-receiver run's time in the per-receiver pair
//! maps; these keys are senders' ids, which a peer on the UDP link may
//! choose, so the hash is keyed (no fixed multiplier an attacker could
//! pick colliding ids for) and the maps stay bounded besides.

use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};
use std::sync::OnceLock;

/// Builds [`IdHasher`]s with the process's keys.
#[derive(Debug, Clone, Copy)]
pub struct IdHashBuilder {
    keys: (u64, u64),
}

impl Default for IdHashBuilder {
    fn default() -> Self {
        static KEYS: OnceLock<(u64, u64)> = OnceLock::new();
        let keys = *KEYS.get_or_init(|| {
            let random = RandomState::new();
            (random.hash_one(1u64), random.hash_one(2u64) | 1)
        });
        IdHashBuilder { keys }
    }
}

impl BuildHasher for IdHashBuilder {
    type Hasher = IdHasher;

    fn build_hasher(&self) -> IdHasher {
        IdHasher {
            state: self.keys.0,
            mul: self.keys.1,
        }
    }
}

/// See the module docs.
#[derive(Debug, Clone, Copy)]
pub struct IdHasher {
    state: u64,
    mul: u64,
}

impl IdHasher {
    fn add(&mut self, v: u64) {
        self.state = (self.state ^ v).wrapping_mul(self.mul);
        self.state ^= self.state >> 29;
    }
}

impl Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
    }

    fn write_u32(&mut self, v: u32) {
        self.add(u64::from(v));
    }

    fn write_u64(&mut self, v: u64) {
        self.add(v);
    }

    fn finish(&self) -> u64 {
        let x = self.state.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^ x >> 32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn ids_spread_over_the_buckets_and_the_tag_bits() {
        let b = IdHashBuilder::default();
        let hashes: Vec<u64> = (0u32..4096).map(|id| b.hash_one(id)).collect();
        // hashbrown takes the bucket from the low bits, the tag from the top 7.
        let low: HashSet<u64> = hashes.iter().map(|h| h & 4095).collect();
        let top: HashSet<u64> = hashes.iter().map(|h| h >> 57).collect();
        assert!(low.len() > 2400, "{} of 4096 low-bit buckets", low.len());
        assert_eq!(top.len(), 128);
    }
}
