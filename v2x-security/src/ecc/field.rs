//! Arithmetic modulo the P-256 prime p = 2^256 - 2^224 + 2^192 + 2^96 - 1,
//! in Montgomery form (R = 2^256) on four 64-bit limbs, little-endian.
//!
//! The same representation and reduction as p256's `FieldElement` (whose
//! Montgomery reduction uses p's special limbs: p' = 1, a zero limb), but
//! with a dedicated squaring and everything inlined into the point
//! formulas. Constant-time: no branch or index depends on a value.

/// p, little-endian limbs.
pub(crate) const P: [u64; 4] = [
    0xFFFF_FFFF_FFFF_FFFF,
    0x0000_0000_FFFF_FFFF,
    0x0000_0000_0000_0000,
    0xFFFF_FFFF_0000_0001,
];

/// 2^512 mod p (into the Montgomery domain by one multiplication).
const R2: [u64; 4] = [
    0x0000_0000_0000_0003,
    0xFFFF_FFFB_FFFF_FFFF,
    0xFFFF_FFFF_FFFF_FFFE,
    0x0000_0004_FFFF_FFFD,
];

/// An element of GF(p), Montgomery form, always fully reduced (below p), so
/// equal elements have equal limbs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct Fe(pub(crate) [u64; 4]);

#[inline(always)]
const fn adc(a: u64, b: u64, carry: u64) -> (u64, u64) {
    let t = (a as u128) + (b as u128) + (carry as u128);
    (t as u64, (t >> 64) as u64)
}

/// `a - b - borrow`, borrow in 0..=1.
#[inline(always)]
const fn sbb(a: u64, b: u64, borrow: u64) -> (u64, u64) {
    let t = (a as u128).wrapping_sub((b as u128) + (borrow as u128));
    (t as u64, ((t >> 64) as u64) & 1)
}

#[inline(always)]
const fn mac(a: u64, b: u64, c: u64, carry: u64) -> (u64, u64) {
    let t = (a as u128) + (b as u128) * (c as u128) + (carry as u128);
    (t as u64, (t >> 64) as u64)
}

/// `w - p` if that does not borrow (w has a fifth limb `w4`), else `w`.
#[inline(always)]
fn sub_p(w: [u64; 4], w4: u64) -> [u64; 4] {
    let (r0, b) = sbb(w[0], P[0], 0);
    let (r1, b) = sbb(w[1], P[1], b);
    let (r2, b) = sbb(w[2], P[2], b);
    let (r3, b) = sbb(w[3], P[3], b);
    let (_, b) = sbb(w4, 0, b);
    // b = 1: w < p, keep w.
    let keep = 0u64.wrapping_sub(b);
    [
        (w[0] & keep) | (r0 & !keep),
        (w[1] & keep) | (r1 & !keep),
        (w[2] & keep) | (r2 & !keep),
        (w[3] & keep) | (r3 & !keep),
    ]
}

/// `a + b * (2^32 - 1) + b = a + b * 2^32` (the limb p[1] = 2^32 - 1 and
/// the carry b of the limb p[0] = 2^64 - 1 together), as (low, high).
#[inline(always)]
const fn shl32_add(a: u64, b: u64) -> (u64, u64) {
    let t = (a as u128) + ((b as u128) << 32);
    (t as u64, (t >> 64) as u64)
}

/// Montgomery reduction of a 512-bit product: `t / 2^256 mod p`.
#[inline(always)]
fn reduce(t: [u64; 8]) -> [u64; 4] {
    let [r0, r1, r2, r3, r4, r5, r6, r7] = t;
    let (r1, c) = shl32_add(r1, r0);
    let (r2, c) = adc(r2, 0, c);
    let (r3, c) = mac(r3, r0, P[3], c);
    let (r4, c2) = adc(r4, 0, c);

    let (r2, c) = shl32_add(r2, r1);
    let (r3, c) = adc(r3, 0, c);
    let (r4, c) = mac(r4, r1, P[3], c);
    let (r5, c2) = adc(r5, c2, c);

    let (r3, c) = shl32_add(r3, r2);
    let (r4, c) = adc(r4, 0, c);
    let (r5, c) = mac(r5, r2, P[3], c);
    let (r6, c2) = adc(r6, c2, c);

    let (r4, c) = shl32_add(r4, r3);
    let (r5, c) = adc(r5, 0, c);
    let (r6, c) = mac(r6, r3, P[3], c);
    let (r7, r8) = adc(r7, c2, c);
    sub_p([r4, r5, r6, r7], r8)
}

impl Fe {
    pub(crate) const ZERO: Fe = Fe([0; 4]);
    /// 1 in Montgomery form: 2^256 mod p.
    pub(crate) const ONE: Fe = Fe([
        0x0000_0000_0000_0001,
        0xFFFF_FFFF_0000_0000,
        0xFFFF_FFFF_FFFF_FFFF,
        0x0000_0000_FFFF_FFFE,
    ]);

    #[inline(always)]
    pub(crate) fn add(&self, b: &Fe) -> Fe {
        let a = &self.0;
        let b = &b.0;
        let (w0, c) = adc(a[0], b[0], 0);
        let (w1, c) = adc(a[1], b[1], c);
        let (w2, c) = adc(a[2], b[2], c);
        let (w3, c) = adc(a[3], b[3], c);
        Fe(sub_p([w0, w1, w2, w3], c))
    }

    #[inline(always)]
    pub(crate) fn sub(&self, b: &Fe) -> Fe {
        let a = &self.0;
        let b = &b.0;
        let (w0, br) = sbb(a[0], b[0], 0);
        let (w1, br) = sbb(a[1], b[1], br);
        let (w2, br) = sbb(a[2], b[2], br);
        let (w3, br) = sbb(a[3], b[3], br);
        let m = 0u64.wrapping_sub(br);
        let (w0, c) = adc(w0, P[0] & m, 0);
        let (w1, c) = adc(w1, P[1] & m, c);
        let (w2, c) = adc(w2, P[2] & m, c);
        let (w3, _) = adc(w3, P[3] & m, c);
        Fe([w0, w1, w2, w3])
    }

    #[inline(always)]
    pub(crate) fn double(&self) -> Fe {
        self.add(self)
    }

    #[inline(always)]
    pub(crate) fn neg(&self) -> Fe {
        Fe::ZERO.sub(self)
    }

    /// Interleaved (CIOS) Montgomery multiplication: one row of products,
    /// then one reduction step (p' = 1: the multiplier is the low limb).
    /// A few per cent faster here than the product followed by
    /// [`reduce`] (which squaring keeps).
    #[inline(always)]
    pub(crate) fn mul(&self, b: &Fe) -> Fe {
        let a = &self.0;
        let b = &b.0;
        let mut t = [0u64; 6];
        for &ai in a {
            // t += a_i * b
            let (t0, c) = mac(t[0], ai, b[0], 0);
            let (t1, c) = mac(t[1], ai, b[1], c);
            let (t2, c) = mac(t[2], ai, b[2], c);
            let (t3, c) = mac(t[3], ai, b[3], c);
            let (t4, t5) = adc(t[4], c, 0);
            // t = (t + t0 * p) / 2^64
            let m = t0;
            let (r0, c) = shl32_add(t1, m);
            let (r1, c) = adc(t2, 0, c);
            let (r2, c) = mac(t3, m, P[3], c);
            let (r3, c) = adc(t4, 0, c);
            let (r4, _) = adc(t5, 0, c);
            t = [r0, r1, r2, r3, r4, 0];
        }
        Fe(sub_p([t[0], t[1], t[2], t[3]], t[4]))
    }

    #[inline(always)]
    pub(crate) fn square(&self) -> Fe {
        let a = &self.0;
        // Cross products a_i a_j, i < j.
        let (w1, c) = mac(0, a[0], a[1], 0);
        let (w2, c) = mac(0, a[0], a[2], c);
        let (w3, w4) = mac(0, a[0], a[3], c);
        let (w3, c) = mac(w3, a[1], a[2], 0);
        let (w4, w5) = mac(w4, a[1], a[3], c);
        let (w5, w6) = mac(w5, a[2], a[3], 0);
        // Doubled.
        let w7 = w6 >> 63;
        let w6 = (w6 << 1) | (w5 >> 63);
        let w5 = (w5 << 1) | (w4 >> 63);
        let w4 = (w4 << 1) | (w3 >> 63);
        let w3 = (w3 << 1) | (w2 >> 63);
        let w2 = (w2 << 1) | (w1 >> 63);
        let w1 = w1 << 1;
        // Plus the squares a_i^2.
        let (w0, c) = mac(0, a[0], a[0], 0);
        let (w1, c) = adc(w1, 0, c);
        let (w2, c) = mac(w2, a[1], a[1], c);
        let (w3, c) = adc(w3, 0, c);
        let (w4, c) = mac(w4, a[2], a[2], c);
        let (w5, c) = adc(w5, 0, c);
        let (w6, c) = mac(w6, a[3], a[3], c);
        let (w7, _) = adc(w7, 0, c);
        Fe(reduce([w0, w1, w2, w3, w4, w5, w6, w7]))
    }

    /// `self^(2^n)`.
    #[inline]
    pub(crate) fn sqn(&self, n: usize) -> Fe {
        let mut x = *self;
        for _ in 0..n {
            x = x.square();
        }
        x
    }

    /// `self^-1` (0 for 0), by Fermat: `self^(p-2)`, constant-time (the
    /// addition chain p256 uses).
    pub(crate) fn invert(&self) -> Fe {
        let t111 = self.mul(&self.mul(&self.square()).square());
        let t111111 = t111.mul(&t111.sqn(3));
        let x15 = t111111.sqn(6).mul(&t111111).sqn(3).mul(&t111);
        let x16 = x15.square().mul(self);
        let i53 = x16.sqn(16).mul(&x16).sqn(15);
        let x47 = x15.mul(&i53);
        x47.mul(&i53.sqn(17).mul(self).sqn(143).mul(&x47).sqn(47))
            .sqn(2)
            .mul(self)
    }

    #[inline(always)]
    pub(crate) fn is_zero(&self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) == 0
    }

    /// All ones when zero, else 0, without a branch.
    #[inline(always)]
    pub(crate) fn zero_mask(&self) -> u64 {
        let t = self.0[0] | self.0[1] | self.0[2] | self.0[3];
        // t == 0 exactly when neither t nor -t has its top bit set.
        ((t | t.wrapping_neg()) >> 63).wrapping_sub(1)
    }

    /// `a` where `mask` is all ones, `b` where it is 0.
    #[inline(always)]
    pub(crate) fn select(mask: u64, a: &Fe, b: &Fe) -> Fe {
        Fe([
            (a.0[0] & mask) | (b.0[0] & !mask),
            (a.0[1] & mask) | (b.0[1] & !mask),
            (a.0[2] & mask) | (b.0[2] & !mask),
            (a.0[3] & mask) | (b.0[3] & !mask),
        ])
    }

    /// The integer (below p, little-endian limbs) into Montgomery form.
    #[inline]
    pub(crate) fn from_limbs(limbs: [u64; 4]) -> Fe {
        Fe(limbs).mul(&Fe(R2))
    }

    /// The integer this is (below p, little-endian limbs).
    #[inline]
    pub(crate) fn to_limbs(self) -> [u64; 4] {
        let a = self.0;
        reduce([a[0], a[1], a[2], a[3], 0, 0, 0, 0])
    }

    /// From 32 octets big-endian, when below p.
    pub(crate) fn from_bytes(bytes: &[u8; 32]) -> Option<Fe> {
        let limbs = limbs_from_be(bytes);
        lt(&limbs, &P).then(|| Fe::from_limbs(limbs))
    }

    /// 32 octets big-endian.
    pub(crate) fn to_bytes(self) -> [u8; 32] {
        be_from_limbs(&self.to_limbs())
    }
}

/// Little-endian limbs of 32 big-endian octets.
pub(crate) fn limbs_from_be(bytes: &[u8; 32]) -> [u64; 4] {
    let mut limbs = [0u64; 4];
    for (i, limb) in limbs.iter_mut().enumerate() {
        let at = 32 - 8 * (i + 1);
        *limb = u64::from_be_bytes(bytes[at..at + 8].try_into().expect("8 octets"));
    }
    limbs
}

/// 32 big-endian octets of little-endian limbs.
pub(crate) fn be_from_limbs(limbs: &[u64; 4]) -> [u8; 32] {
    let mut bytes = [0u8; 32];
    for (i, limb) in limbs.iter().enumerate() {
        let at = 32 - 8 * (i + 1);
        bytes[at..at + 8].copy_from_slice(&limb.to_be_bytes());
    }
    bytes
}

/// `a < b` (variable-time).
pub(crate) fn lt(a: &[u64; 4], b: &[u64; 4]) -> bool {
    for i in (0..4).rev() {
        if a[i] != b[i] {
            return a[i] < b[i];
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use p256::elliptic_curve::PrimeField;
    use p256::FieldElement;
    use rand_chacha::rand_core::{RngCore, SeedableRng};

    fn random(rng: &mut rand_chacha::ChaCha20Rng) -> [u8; 32] {
        loop {
            let mut b = [0u8; 32];
            rng.fill_bytes(&mut b);
            if lt(&limbs_from_be(&b), &P) {
                return b;
            }
        }
    }

    fn theirs(b: &[u8; 32]) -> FieldElement {
        FieldElement::from_repr((*b).into()).unwrap()
    }

    fn ours(b: &[u8; 32]) -> Fe {
        Fe::from_bytes(b).unwrap()
    }

    fn edge() -> Vec<[u8; 32]> {
        let p_minus = |k: u64| be_from_limbs(&[P[0] - k, P[1], P[2], P[3]]);
        let mut v = vec![
            [0u8; 32],
            p_minus(1),
            p_minus(2),
            be_from_limbs(&[1, 0, 0, 0]),
        ];
        v.push(be_from_limbs(&[0, 0, 0, 1 << 63]));
        v.push(be_from_limbs(&[u64::MAX, u64::MAX, u64::MAX, 0]));
        v
    }

    #[test]
    fn field_operations_match_p256() {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(7);
        let mut values = edge();
        values.extend((0..200).map(|_| random(&mut rng)));
        for a in &values {
            let (fa, ta) = (ours(a), theirs(a));
            assert_eq!(fa.to_bytes(), *a);
            assert_eq!(fa.square().to_bytes(), ta.square().to_repr()[..]);
            assert_eq!(fa.neg().to_bytes(), (-ta).to_repr()[..]);
            assert_eq!(fa.double().to_bytes(), ta.double().to_repr()[..]);
            let inv = ta.invert().unwrap_or(FieldElement::ZERO);
            assert_eq!(fa.invert().to_bytes(), inv.to_repr()[..]);
            assert_eq!(fa.is_zero(), fa.zero_mask() == u64::MAX);
            for b in values.iter().take(12) {
                let (fb, tb) = (ours(b), theirs(b));
                assert_eq!(fa.mul(&fb).to_bytes(), (ta * tb).to_repr()[..]);
                assert_eq!(fa.add(&fb).to_bytes(), (ta + tb).to_repr()[..]);
                assert_eq!(fa.sub(&fb).to_bytes(), (ta - tb).to_repr()[..]);
            }
        }
        assert_eq!(Fe::ONE, ours(&be_from_limbs(&[1, 0, 0, 0])));
        assert!(Fe::from_bytes(&be_from_limbs(&P)).is_none());
    }
}
