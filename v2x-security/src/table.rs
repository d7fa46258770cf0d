//! Fixed-base scalar multiplication for P-256 points that are used again
//! and again: the generator, and the keys of cached signer certificates.
//!
//! A table holds `j * 2^(w i) * P` (affine) for every window i of a
//! scalar and j in 1..=2^(w-1); the scalar is recoded into signed digits
//! of w bits, so `k * P` is at most one mixed addition per window and no
//! doubling (a variable-base multiplication needs 256 doublings besides).
//! A key's table has width 6 (43 windows, 1376 points, about 86 KiB),
//! the generator's width 7 (37 windows, 2368 points, about 148 KiB, once
//! per process). A key's table costs about 1400 additions and a batch
//! normalization to build (0.7 ms in the ignored timing test of
//! `ecc`, about what 8 verifications without a table cost, each of which
//! it makes about 60 µs cheaper), so the verifier builds one only for a
//! certificate that signs a second SPDU. Verification is of public data: its digit branches are not
//! constant-time, and need not be; signing reads the generator's table in
//! constant time.

use std::sync::OnceLock;

use p256::{ProjectivePoint, Scalar};

use crate::ecc::mul::{scalar_limbs, Comb};
use crate::ecc::point::Affine;

/// A key's table width (bits per signed digit).
const KEY_WIDTH: usize = 6;
/// The generator's table width.
const GENERATOR_WIDTH: usize = 7;

/// The signed-digit table of a point (see the module's documentation).
#[derive(Clone)]
pub struct KeyTable {
    comb: Comb,
}

impl std::fmt::Debug for KeyTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("KeyTable")
    }
}

impl KeyTable {
    /// Octets a key's table occupies (1376 affine points of 64 octets:
    /// 88,064, about 86 KiB).
    pub const SIZE: usize = Comb::size(KEY_WIDTH);

    /// The table of `point`.
    ///
    /// # Panics
    ///
    /// If `point` is the identity (no verification key is).
    pub fn new(point: &ProjectivePoint) -> Self {
        let affine = Affine::from_p256(&point.to_affine()).expect("not the identity");
        KeyTable {
            comb: Comb::new(&affine, KEY_WIDTH),
        }
    }

    /// The generator's table, built once per process.
    pub fn generator() -> &'static KeyTable {
        static G: OnceLock<KeyTable> = OnceLock::new();
        G.get_or_init(|| KeyTable {
            comb: Comb::new(
                &Affine::from_p256(&p256::AffinePoint::GENERATOR).expect("not the identity"),
                GENERATOR_WIDTH,
            ),
        })
    }

    /// `k * P` (variable-time: for public scalars).
    pub fn mul(&self, k: &Scalar) -> ProjectivePoint {
        match self.comb.mul_vartime(&scalar_limbs(k)).to_affine() {
            Some(a) => a.to_p256().into(),
            None => ProjectivePoint::IDENTITY,
        }
    }

    pub(crate) fn comb(&self) -> &Comb {
        &self.comb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_multiplication_matches_the_generic_one() {
        let table = KeyTable::generator();
        let q = ProjectivePoint::GENERATOR * Scalar::from(977u64);
        let q_table = KeyTable::new(&q);
        let mut k = Scalar::from(0x1234_5678u64);
        for _ in 0..20 {
            k = k.square() + Scalar::ONE;
            assert_eq!(
                table.mul(&k).to_affine(),
                (ProjectivePoint::GENERATOR * k).to_affine()
            );
            assert_eq!(q_table.mul(&k).to_affine(), (q * k).to_affine());
        }
        assert_eq!(table.mul(&Scalar::ZERO), ProjectivePoint::IDENTITY);
        assert_eq!(
            table.mul(&-Scalar::ONE).to_affine(),
            (-ProjectivePoint::GENERATOR).to_affine()
        );
        assert_eq!(KeyTable::SIZE, 88_064);
    }
}
