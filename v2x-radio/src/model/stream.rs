//! The pairs' random streams, a block at a time: ChaCha with 8 rounds,
//! keyed as `rand_chacha`'s `ChaCha8Rng::seed_from_u64(seed)`, on the
//! pair's stream id, read from a word position. The numbers are
//! `ChaCha8Rng`'s at the same position (a test holds them to it), but a
//! pair keeps only its position (8 octets) instead of a generator with a
//! 64-word buffer, and a frame computes only the one or two 16-word blocks
//! it reads. A million pairs (1,000 cars that all receive) then fit in
//! memory and cost no stream rebuilt per frame.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The key of a model's streams: its seed expanded as
/// `ChaCha8Rng::seed_from_u64` does.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct StreamKey([u32; 8]);

impl StreamKey {
    pub(crate) fn new(seed: u64) -> Self {
        let bytes = ChaCha8Rng::seed_from_u64(seed).get_seed();
        let mut key = [0u32; 8];
        for (k, chunk) in key.iter_mut().zip(bytes.chunks_exact(4)) {
            *k = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        }
        StreamKey(key)
    }
}

/// One stream read from word `pos` on ([`Stream::pos`] after reading).
#[derive(Debug)]
pub(crate) struct Stream<'a> {
    key: &'a StreamKey,
    stream: u64,
    pos: u64,
    /// The block in `buf` (`u64::MAX`: none yet).
    block: u64,
    buf: [u32; 16],
}

impl<'a> Stream<'a> {
    pub(crate) fn at(key: &'a StreamKey, stream: u64, pos: u64) -> Self {
        Stream {
            key,
            stream,
            pos,
            block: u64::MAX,
            buf: [0; 16],
        }
    }

    /// The next word to read.
    pub(crate) fn pos(&self) -> u64 {
        self.pos
    }

    fn word(&mut self) -> u32 {
        let block = self.pos >> 4;
        if block != self.block {
            self.buf = chacha8_block(&self.key.0, block, self.stream);
            self.block = block;
        }
        let w = self.buf[(self.pos & 15) as usize];
        self.pos = self.pos.wrapping_add(1);
        w
    }
}

impl RngCore for Stream<'_> {
    fn next_u32(&mut self) -> u32 {
        self.word()
    }

    /// Two consecutive words, the first low (as `rand_core`'s `BlockRng`).
    fn next_u64(&mut self) -> u64 {
        let lo = u64::from(self.word());
        let hi = u64::from(self.word());
        hi << 32 | lo
    }

    /// A word per 4 octets, a partial last one consuming a whole word (as
    /// `BlockRng`).
    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(4) {
            let w = self.word().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
    }

    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), rand::Error> {
        self.fill_bytes(dest);
        Ok(())
    }
}

#[inline(always)]
fn quarter(x: &mut [u32; 16], a: usize, b: usize, c: usize, d: usize) {
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(16);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(12);
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(8);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(7);
}

/// Block `block` of ChaCha8 with `key` and the 64-bit `stream` (the
/// original ChaCha layout: 64-bit block counter, 64-bit nonce).
fn chacha8_block(key: &[u32; 8], block: u64, stream: u64) -> [u32; 16] {
    let mut input = [0u32; 16];
    input[..4].copy_from_slice(&[0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574]);
    input[4..12].copy_from_slice(key);
    input[12] = block as u32;
    input[13] = (block >> 32) as u32;
    input[14] = stream as u32;
    input[15] = (stream >> 32) as u32;
    let mut x = input;
    for _ in 0..4 {
        quarter(&mut x, 0, 4, 8, 12);
        quarter(&mut x, 1, 5, 9, 13);
        quarter(&mut x, 2, 6, 10, 14);
        quarter(&mut x, 3, 7, 11, 15);
        quarter(&mut x, 0, 5, 10, 15);
        quarter(&mut x, 1, 6, 11, 12);
        quarter(&mut x, 2, 7, 8, 13);
        quarter(&mut x, 3, 4, 9, 14);
    }
    for (o, i) in x.iter_mut().zip(input) {
        *o = o.wrapping_add(i);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn the_numbers_are_chacha8rngs_at_every_position() {
        for (seed, stream) in [(1u64, 0u64), (7, 9 << 32 | 2), (u64::MAX, u64::MAX)] {
            let key = StreamKey::new(seed);
            let mut reference = ChaCha8Rng::seed_from_u64(seed);
            reference.set_stream(stream);
            // Odd starts, reads across block and buffer boundaries, all
            // the ways the draws read.
            for start in [0u64, 1, 15, 16, 63, 64, 65, 1000, 4093] {
                reference.set_word_pos(u128::from(start));
                let mut ours = Stream::at(&key, stream, start);
                for i in 0..200 {
                    match i % 4 {
                        0 => assert_eq!(ours.next_u64(), reference.next_u64()),
                        1 => assert_eq!(ours.next_u32(), reference.next_u32()),
                        2 => assert_eq!(ours.gen::<f64>(), reference.gen::<f64>()),
                        _ => {
                            let (mut a, mut b) = ([0u8; 7], [0u8; 7]);
                            ours.fill_bytes(&mut a);
                            reference.fill_bytes(&mut b);
                            assert_eq!(a, b);
                        }
                    }
                    assert_eq!(u128::from(ours.pos()), reference.get_word_pos());
                }
            }
        }
    }
}
