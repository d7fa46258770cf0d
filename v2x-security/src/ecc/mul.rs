//! Scalar multiplication: fixed-base signed-digit tables ([`Comb`]) and a
//! width-5 wNAF for a point without a table.
//!
//! A [`Comb`] of width w holds `j * 2^(w i) * P` (affine) for every window
//! i of a scalar and j in 1..=2^(w-1); the scalar is recoded into signed
//! digits in [-(2^(w-1) - 1), 2^(w-1)], so `k * P` is one mixed addition
//! per window (the negation of a table point is free) and no doubling.

use super::field::{limbs_from_be, Fe};
use super::point::{normalize_batch, normalize_batch_vartime, Affine, Jacobian};
use p256::elliptic_curve::PrimeField;
use p256::Scalar;

/// Most windows of any width used here (width 5: 52).
const MAX_WINDOWS: usize = 52;

/// `k`'s little-endian limbs.
pub(crate) fn scalar_limbs(k: &Scalar) -> [u64; 4] {
    limbs_from_be(&k.to_repr().into())
}

/// `w` bits of `k` from bit `at` (zeros above bit 255).
#[inline(always)]
fn bits(k: &[u64; 4], at: usize, w: usize) -> u32 {
    let limb = at / 64;
    let shift = at % 64;
    if limb >= 4 {
        return 0;
    }
    let mut v = k[limb] >> shift;
    if shift + w > 64 && limb + 1 < 4 {
        v |= k[limb + 1] << (64 - shift);
    }
    (v & ((1u64 << w) - 1)) as u32
}

/// Windows of width w covering a 256-bit scalar plus the last carry.
pub(crate) const fn windows(w: usize) -> usize {
    257_usize.div_ceil(w)
}

/// The signed digits of `k` in base 2^w, d_i in [-(2^(w-1) - 1), 2^(w-1)],
/// sum d_i 2^(w i) = k. No branch on the scalar.
pub(crate) fn recode(k: &[u64; 4], w: usize) -> [i32; MAX_WINDOWS] {
    let mut digits = [0i32; MAX_WINDOWS];
    let half = 1u32 << (w - 1);
    let mut carry = 0u32;
    for (i, d) in digits.iter_mut().enumerate().take(windows(w)) {
        let v = bits(k, i * w, w) + carry;
        carry = (v + half - 1) >> w;
        *d = v as i32 - (carry << w) as i32;
    }
    digits
}

/// A fixed-base table of width `w` (see the module's documentation).
#[derive(Clone)]
pub(crate) struct Comb {
    w: usize,
    points: Vec<Affine>,
}

impl std::fmt::Debug for Comb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Comb(width {})", self.w)
    }
}

impl Comb {
    /// Points a table of width `w` holds.
    pub(crate) const fn len(w: usize) -> usize {
        windows(w) << (w - 1)
    }

    /// The table of `p`, width `w` in 5..=8 (batch-normalized: one
    /// inversion).
    pub(crate) fn new(p: &Affine, w: usize) -> Comb {
        assert!((5..=8).contains(&w));
        let half = 1usize << (w - 1);
        let mut all = Vec::with_capacity(Comb::len(w));
        let mut base = Jacobian::from_affine(p);
        for _ in 0..windows(w) {
            let mut acc = base;
            all.push(acc);
            for _ in 1..half {
                acc = acc.add_vartime(&base);
                all.push(acc);
            }
            // 2^w * base = 2 * (2^(w-1) * base).
            base = acc.double();
        }
        Comb {
            w,
            points: normalize_batch(&all),
        }
    }

    /// `k * P` (public k: branches and table indices depend on it).
    pub(crate) fn mul_vartime(&self, k: &[u64; 4]) -> Jacobian {
        let half = 1usize << (self.w - 1);
        let digits = recode(k, self.w);
        let mut acc = Jacobian::IDENTITY;
        for (i, &d) in digits.iter().enumerate().take(windows(self.w)) {
            if d != 0 {
                let t = &self.points[i * half + d.unsigned_abs() as usize - 1];
                acc = if d > 0 {
                    acc.add_mixed_vartime(t)
                } else {
                    acc.add_mixed_vartime(&t.neg())
                };
            }
        }
        acc
    }

    /// `k * P` for a secret k: every table entry of each window is read,
    /// the digit selected by masks; no branch or index depends on k.
    /// `None` in the doubling case of an addition (probability about
    /// 2^-250 for a random k): the caller then uses another method.
    pub(crate) fn mul_ct(&self, k: &[u64; 4]) -> Option<Jacobian> {
        let half = 1usize << (self.w - 1);
        let digits = recode(k, self.w);
        let mut acc = Jacobian::IDENTITY;
        let mut bad = 0u64;
        for (i, &d) in digits.iter().enumerate().take(windows(self.w)) {
            // Sign mask (all ones when negative) and |d|.
            // Masks kept opaque to the optimizer (no branch on the digit).
            let neg = std::hint::black_box((((d as u32) >> 31) as u64).wrapping_neg());
            let abs = ((d ^ (d >> 31)) - (d >> 31)) as u64;
            let t = select_ct(&self.points[i * half..(i + 1) * half], abs);
            let x = Fe([t[0], t[1], t[2], t[3]]);
            let y = Fe([t[4], t[5], t[6], t[7]]);
            let q = Affine {
                x,
                y: Fe::select(neg, &y.neg(), &y),
            };
            let zero = std::hint::black_box((abs.wrapping_sub(1) >> 63).wrapping_neg());
            let (sum, doubling) = acc.add_mixed_ct(&q, zero);
            acc = sum;
            bad |= doubling;
        }
        (bad == 0).then_some(acc)
    }

    /// Octets of the table's points.
    pub(crate) const fn size(w: usize) -> usize {
        Comb::len(w) * std::mem::size_of::<Affine>()
    }
}

/// The limbs (x then y) of `window[abs - 1]`, zeros for `abs` = 0, reading
/// every entry: no branch or index depends on `abs`.
#[inline(never)]
fn select_ct(window: &[Affine], abs: u64) -> [u64; 8] {
    let mut t = [0u64; 8];
    for (j, p) in window.iter().enumerate() {
        // Hidden from the optimizer, which would otherwise turn the masks
        // back into a branch that loads only the selected entry.
        let eq =
            std::hint::black_box(((abs ^ (j as u64 + 1)).wrapping_sub(1) >> 63).wrapping_neg());
        let (x, y) = (&p.x.0, &p.y.0);
        let e = [x[0], x[1], x[2], x[3], y[0], y[1], y[2], y[3]];
        for (acc, limb) in t.iter_mut().zip(e) {
            *acc |= limb & eq;
        }
    }
    t
}

/// wNAF width for a point without a table.
const WNAF_WIDTH: u32 = 5;

/// `k * q` for public k and a point without a table: width-5 wNAF, with
/// the odd multiples q, 3q, ..., 15q made affine by one (variable-time)
/// inversion, so that each digit costs a mixed addition.
pub(crate) fn mul_wnaf_vartime(q: &Affine, k: &[u64; 4]) -> Jacobian {
    let naf = wnaf(k, WNAF_WIDTH);
    let Some(top) = naf.iter().rposition(|&d| d != 0) else {
        return Jacobian::IDENTITY;
    };
    let count = 1usize << (WNAF_WIDTH - 2);
    let q1 = Jacobian::from_affine(q);
    let q2 = q1.double();
    let mut odd_j = Vec::with_capacity(count);
    odd_j.push(q1);
    for i in 1..count {
        odd_j.push(odd_j[i - 1].add_vartime(&q2));
    }
    let odd = normalize_batch_vartime(&odd_j);
    let mut acc = Jacobian::IDENTITY;
    for i in (0..=top).rev() {
        acc = acc.double();
        let d = naf[i];
        if d > 0 {
            acc = acc.add_mixed_vartime(&odd[(d >> 1) as usize]);
        } else if d < 0 {
            acc = acc.add_mixed_vartime(&odd[((-d) >> 1) as usize].neg());
        }
    }
    acc
}

/// Width-w NAF digits of k (odd digits in -(2^(w-1) - 1)..=2^(w-1) - 1,
/// any two nonzero at least w apart), least significant first; w in 2..=7.
fn wnaf(k: &[u64; 4], w: u32) -> [i8; 257] {
    let mut naf = [0i8; 257];
    // k as 5 limbs, so that adding back a negative digit cannot overflow.
    let mut v = [k[0], k[1], k[2], k[3], 0u64];
    let mut i = 0;
    while v != [0; 5] {
        if v[0] & 1 == 1 {
            let mut d = (v[0] & ((1 << w) - 1)) as i32;
            if d > 1 << (w - 1) {
                d -= 1 << w;
            }
            naf[i] = d as i8;
            // v -= d
            if d > 0 {
                let (r, mut borrow) = v[0].overflowing_sub(d as u64);
                v[0] = r;
                for limb in v.iter_mut().skip(1) {
                    if !borrow {
                        break;
                    }
                    let (r, b) = limb.overflowing_sub(1);
                    *limb = r;
                    borrow = b;
                }
            } else {
                let (r, mut carry) = v[0].overflowing_add((-d) as u64);
                v[0] = r;
                for limb in v.iter_mut().skip(1) {
                    if !carry {
                        break;
                    }
                    let (r, c) = limb.overflowing_add(1);
                    *limb = r;
                    carry = c;
                }
            }
        }
        // v >>= 1
        for l in 0..4 {
            v[l] = (v[l] >> 1) | (v[l + 1] << 63);
        }
        v[4] >>= 1;
        i += 1;
    }
    naf
}

#[cfg(test)]
mod tests {
    use super::*;
    use p256::{AffinePoint, ProjectivePoint};
    use rand_chacha::rand_core::{RngCore, SeedableRng};

    fn scalars() -> Vec<Scalar> {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(3);
        let mut v = vec![
            Scalar::ZERO,
            Scalar::ONE,
            -Scalar::ONE,
            -Scalar::from(2u64),
            Scalar::from(64u64),
            Scalar::from(0x8000_0000u64),
            // Digits of exactly 2^(w-1) and zero windows.
            Scalar::from_repr([0x80; 32].into()).unwrap(),
            Scalar::from_repr([0x20; 32].into()).unwrap(),
            Scalar::from_repr([0x10; 32].into()).unwrap(),
            Scalar::from_repr([0x7F; 32].into()).unwrap(),
        ];
        for _ in 0..60 {
            let mut b = [0u8; 32];
            rng.fill_bytes(&mut b);
            let s: Option<Scalar> = Scalar::from_repr(b.into()).into();
            v.extend(s);
        }
        v
    }

    fn want(p: &ProjectivePoint, k: &Scalar) -> Option<AffinePoint> {
        let r = (*p * k).to_affine();
        (r != AffinePoint::IDENTITY).then_some(r)
    }

    #[test]
    fn recoding_sums_to_the_scalar() {
        for w in 5..=8 {
            for k in scalars() {
                let digits = recode(&scalar_limbs(&k), w);
                let half = 1i32 << (w - 1);
                let mut sum = Scalar::ZERO;
                let base = Scalar::from(1u64 << w);
                for &d in digits[..windows(w)].iter().rev() {
                    assert!(d > -half && d <= half);
                    sum *= base;
                    sum += if d >= 0 {
                        Scalar::from(d as u64)
                    } else {
                        -Scalar::from((-d) as u64)
                    };
                }
                assert_eq!(sum, k, "w {w}");
            }
        }
    }

    #[test]
    fn table_and_wnaf_multiplication_match_p256() {
        let p = ProjectivePoint::GENERATOR * Scalar::from(0x1234_5678_9ABCu64);
        let pa = Affine::from_p256(&p.to_affine()).unwrap();
        let combs: Vec<Comb> = (5..=7).map(|w| Comb::new(&pa, w)).collect();
        for k in scalars() {
            let l = scalar_limbs(&k);
            let w = want(&p, &k);
            for comb in &combs {
                assert_eq!(comb.mul_vartime(&l).to_affine().map(Affine::to_p256), w);
                let ct = comb.mul_ct(&l).expect("no doubling case");
                assert_eq!(ct.to_affine().map(Affine::to_p256), w);
            }
            assert_eq!(
                mul_wnaf_vartime(&pa, &l).to_affine().map(Affine::to_p256),
                w
            );
        }
    }

    #[test]
    fn constant_time_table_multiplication_edges() {
        let b = ProjectivePoint::GENERATOR;
        let comb = Comb::new(&Affine::from_p256(&b.to_affine()).unwrap(), 6);
        let r = comb.mul_ct(&scalar_limbs(&-Scalar::ONE)).unwrap();
        assert_eq!(r.to_affine().unwrap().to_p256(), (-b).to_affine());
        assert!(comb.mul_ct(&[0; 4]).unwrap().is_identity());
        assert!(comb.mul_vartime(&[0; 4]).is_identity());
        assert_eq!(Comb::size(6), 43 * 32 * 64);
    }
}
