//! RFC 6979 nonces with HMAC-SHA-256, exactly as `rfc6979::generate_k`
//! computes them (same octets; the tests compare), but with each HMAC
//! key's padded blocks compressed once (not once per HMAC), the all-zero
//! first key's once per process, and no DRBG update after the output
//! that is used: 16 SHA-256 compressions instead of about 30.

use std::sync::OnceLock;

use sha2::compress256;

const IV: [u32; 8] = [
    0x6a09_e667,
    0xbb67_ae85,
    0x3c6e_f372,
    0xa54f_f53a,
    0x510e_527f,
    0x9b05_688c,
    0x1f83_d9ab,
    0x5be0_cd19,
];

/// An HMAC-SHA-256 key of 32 octets: the SHA-256 states after its inner
/// and outer padded blocks.
#[derive(Clone, Copy)]
struct HmacKey {
    inner: [u32; 8],
    outer: [u32; 8],
}

impl HmacKey {
    fn new(key: &[u8; 32]) -> HmacKey {
        let state = |pad: u8| {
            let mut block = [pad; 64];
            for (b, k) in block.iter_mut().zip(key) {
                *b ^= k;
            }
            let mut s = IV;
            compress256(&mut s, &[block.into()]);
            s
        };
        HmacKey {
            inner: state(0x36),
            outer: state(0x5c),
        }
    }

    /// HMAC of the concatenation of `parts` (at most 119 octets).
    fn mac(&self, parts: &[&[u8]]) -> [u8; 32] {
        let inner = finish(self.inner, parts);
        finish(self.outer, &[&inner])
    }
}

/// SHA-256 of one 64-octet block already compressed into `state`,
/// followed by `parts`.
fn finish(mut state: [u32; 8], parts: &[&[u8]]) -> [u8; 32] {
    let mut buf = [0u8; 128];
    let mut len = 0;
    for p in parts {
        buf[len..len + p.len()].copy_from_slice(p);
        len += p.len();
    }
    let blocks = (len + 9).div_ceil(64);
    assert!(blocks <= 2, "short HMAC messages only");
    buf[len] = 0x80;
    let bits = ((64 + len) as u64) * 8;
    buf[blocks * 64 - 8..blocks * 64].copy_from_slice(&bits.to_be_bytes());
    for block in buf[..blocks * 64].chunks_exact(64) {
        let block: [u8; 64] = block.try_into().expect("64 octets");
        compress256(&mut state, &[block.into()]);
    }
    let mut out = [0u8; 32];
    for (o, w) in out.chunks_exact_mut(4).zip(state) {
        o.copy_from_slice(&w.to_be_bytes());
    }
    out
}

/// The RFC 6979 3.2 nonce for the private key octets `x`, the hash octets
/// `h` and the order `n` (all big-endian, 32 octets), no extra data.
pub(crate) fn generate_k(x: &[u8; 32], n: &[u8; 32], h: &[u8; 32]) -> [u8; 32] {
    static ZERO_KEY: OnceLock<HmacKey> = OnceLock::new();
    let k0 = ZERO_KEY.get_or_init(|| HmacKey::new(&[0; 32]));
    let v = [0x01u8; 32];
    let k = HmacKey::new(&k0.mac(&[&v, &[0x00], x, h]));
    let v = k.mac(&[&v]);
    let k = HmacKey::new(&k.mac(&[&v, &[0x01], x, h]));
    let mut v = k.mac(&[&v]);
    let mut k = k;
    loop {
        v = k.mac(&[&v]);
        if v != [0; 32] && v < *n {
            return v;
        }
        k = HmacKey::new(&k.mac(&[&v, &[0x00]]));
        v = k.mac(&[&v]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::{RngCore, SeedableRng};
    use sha2::Sha256;

    #[test]
    fn nonces_match_the_rfc6979_crate() {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(6979);
        let order = crate::cert::ORDER;
        // A small n, so that candidates are rejected and the DRBG goes on.
        let mut small_n = [0u8; 32];
        small_n[0] = 0x01;
        for i in 0..500 {
            let (mut x, mut h) = ([0u8; 32], [0u8; 32]);
            rng.fill_bytes(&mut x);
            rng.fill_bytes(&mut h);
            if i == 0 {
                h = [0xFF; 32];
            }
            let n = if i % 10 == 0 { small_n } else { order };
            let want = rfc6979::generate_k::<Sha256, _>(&x.into(), &n.into(), &h.into(), &[]);
            assert_eq!(generate_k(&x, &n, &h)[..], want[..], "case {i}");
        }
    }
}
