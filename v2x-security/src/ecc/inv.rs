//! Variable-time modular inversion of 256-bit integers modulo an odd
//! modulus (p or n): Pornin's optimized binary GCD, with Stein's binary
//! extended Euclidean algorithm as its fallback. For public values only (a
//! signature's s), or blinded secrets: the running time depends on the
//! value.

use super::field::lt;

/// `m^-1 mod 2^64` for odd `m0`.
const fn inv64(m0: u64) -> u64 {
    // Newton's iteration doubles the correct low bits: 3, 6, 12, ... 96.
    let mut x = m0;
    let mut i = 0;
    while i < 5 {
        x = x.wrapping_mul(2u64.wrapping_sub(m0.wrapping_mul(x)));
        i += 1;
    }
    x
}

/// `a - b`, and whether it borrowed.
#[inline(always)]
fn sub4(a: &[u64; 4], b: &[u64; 4]) -> ([u64; 4], bool) {
    let mut r = [0u64; 4];
    let mut borrow = false;
    for i in 0..4 {
        let (d, b1) = a[i].overflowing_sub(b[i]);
        let (d, b2) = d.overflowing_sub(u64::from(borrow));
        r[i] = d;
        borrow = b1 | b2;
    }
    (r, borrow)
}

#[inline(always)]
fn add4(a: &[u64; 4], b: &[u64; 4]) -> [u64; 4] {
    let mut r = [0u64; 4];
    let mut carry = 0u64;
    for i in 0..4 {
        let t = u128::from(a[i]) + u128::from(b[i]) + u128::from(carry);
        r[i] = t as u64;
        carry = (t >> 64) as u64;
    }
    r
}

/// `a - b mod m` for `a, b < m`.
#[inline(always)]
fn sub_mod(a: &[u64; 4], b: &[u64; 4], m: &[u64; 4]) -> [u64; 4] {
    let (d, borrow) = sub4(a, b);
    if borrow {
        // The carry out of this addition cancels the borrow.
        add4(&d, m)
    } else {
        d
    }
}

/// `a >> t` for t in 1..64.
#[inline(always)]
fn shr4(a: &mut [u64; 4], t: u32) {
    a[0] = (a[0] >> t) | (a[1] << (64 - t));
    a[1] = (a[1] >> t) | (a[2] << (64 - t));
    a[2] = (a[2] >> t) | (a[3] << (64 - t));
    a[3] >>= t;
}

/// `x / 2^t mod m` for `x < m`, t in 1..64: add the multiple q*m
/// (q < 2^t) that clears x's low t bits, then shift.
#[inline(always)]
fn halve_mod(x: &mut [u64; 4], t: u32, m: &[u64; 4], m_inv: u64) {
    let mask = (1u64 << t) - 1;
    let q = x[0].wrapping_mul(m_inv).wrapping_neg() & mask;
    let mut carry = 0u128;
    let mut w = [0u64; 5];
    for i in 0..4 {
        let s = u128::from(x[i]) + u128::from(q) * u128::from(m[i]) + carry;
        w[i] = s as u64;
        carry = s >> 64;
    }
    w[4] = carry as u64;
    x[0] = (w[0] >> t) | (w[1] << (64 - t));
    x[1] = (w[1] >> t) | (w[2] << (64 - t));
    x[2] = (w[2] >> t) | (w[3] << (64 - t));
    x[3] = (w[3] >> t) | (w[4] << (64 - t));
}

/// Shifts out `a`'s trailing zero bits (a odd after), dividing `x` by the
/// same power of two modulo m.
#[inline(always)]
fn strip(a: &mut [u64; 4], x: &mut [u64; 4], m: &[u64; 4], m_inv: u64) {
    while a[0] == 0 {
        // 64 zero bits: two halvings of 32.
        a[0] = a[1];
        a[1] = a[2];
        a[2] = a[3];
        a[3] = 0;
        halve_mod(x, 32, m, m_inv);
        halve_mod(x, 32, m, m_inv);
    }
    let t = a[0].trailing_zeros();
    if t > 0 {
        shr4(a, t);
        halve_mod(x, t, m, m_inv);
    }
}

/// [`invert_vartime`] by Stein's algorithm, one subtraction at a time
/// (the fallback should the approximations not converge in time).
pub(crate) fn invert_stein(a: &[u64; 4], m: &[u64; 4]) -> Option<[u64; 4]> {
    if *a == [0; 4] || !lt(a, m) || m[0] & 1 == 0 {
        return None;
    }
    let m_inv = inv64(m[0]);
    // Invariants: x1 * a == u and x2 * a == v (mod m).
    let (mut u, mut v) = (*a, *m);
    let (mut x1, mut x2) = ([1u64, 0, 0, 0], [0u64; 4]);
    loop {
        strip(&mut u, &mut x1, m, m_inv);
        if u == v {
            break;
        }
        if lt(&v, &u) {
            u = sub4(&u, &v).0;
            x1 = sub_mod(&x1, &x2, m);
        } else {
            v = sub4(&v, &u).0;
            x2 = sub_mod(&x2, &x1, m);
            strip(&mut v, &mut x2, m, m_inv);
            if u == v {
                break;
            }
        }
    }
    // u == v == gcd(a, m).
    (u == [1, 0, 0, 0]).then_some(x1)
}

/// Bit length of the larger of a and b.
#[inline(always)]
fn bit_len(a: &[u64; 4], b: &[u64; 4]) -> usize {
    for i in (0..4).rev() {
        let t = a[i] | b[i];
        if t != 0 {
            return 64 * i + 64 - t.leading_zeros() as usize;
        }
    }
    0
}

/// The 33 bits of x from bit `at` (at + 33 <= 256).
#[inline(always)]
fn bits33(x: &[u64; 4], at: usize) -> u64 {
    let limb = at / 64;
    let shift = at % 64;
    let mut v = x[limb] >> shift;
    if shift > 31 && limb + 1 < 4 {
        v |= x[limb + 1] << (64 - shift);
    }
    v & ((1u64 << 33) - 1)
}

/// `(x f + y g) / 2^31` (exact) as a 256-bit magnitude and whether it was
/// negative.
#[inline(always)]
fn lin_comb_shift(x: &[u64; 4], y: &[u64; 4], f: i64, g: i64) -> ([u64; 4], bool) {
    let mut w = [0u64; 5];
    let mut carry: i128 = 0;
    for i in 0..4 {
        let t = i128::from(x[i]) * i128::from(f) + i128::from(y[i]) * i128::from(g) + carry;
        w[i] = t as u64;
        carry = t >> 64;
    }
    w[4] = carry as u64;
    let negative = (w[4] as i64) < 0;
    if negative {
        // Two's complement over five limbs.
        let mut c = 1u64;
        for limb in w.iter_mut() {
            let (v, o) = (!*limb).overflowing_add(c);
            *limb = v;
            c = u64::from(o);
        }
    }
    let r = [
        (w[0] >> 31) | (w[1] << 33),
        (w[1] >> 31) | (w[2] << 33),
        (w[2] >> 31) | (w[3] << 33),
        (w[3] >> 31) | (w[4] << 33),
    ];
    (r, negative)
}

/// `(u f + v g) / 2^31 mod m` for u, v < m, |f| + |g| <= 2^31 (the
/// division by Montgomery's trick: add the multiple of m that clears the
/// low 31 bits).
#[inline(always)]
fn lin_comb_mod(u: &[u64; 4], v: &[u64; 4], f: i64, g: i64, m: &[u64; 4], m_inv: u64) -> [u64; 4] {
    let mut w = [0u64; 5];
    let mut carry: i128 = 0;
    for i in 0..4 {
        let t = i128::from(u[i]) * i128::from(f) + i128::from(v[i]) * i128::from(g) + carry;
        w[i] = t as u64;
        carry = t >> 64;
    }
    w[4] = carry as u64;
    let q = w[0].wrapping_mul(m_inv).wrapping_neg() & 0x7FFF_FFFF;
    let mut c: i128 = 0;
    for i in 0..4 {
        let t = i128::from(w[i]) + i128::from(q) * i128::from(m[i]) + c;
        w[i] = t as u64;
        c = t >> 64;
    }
    w[4] = (w[4] as i64 as i128 + c) as u64;
    // Now divisible by 2^31; shift (arithmetic), result in (-2m, 3m).
    let top = w[4] as i64;
    let mut r = [
        (w[0] >> 31) | (w[1] << 33),
        (w[1] >> 31) | (w[2] << 33),
        (w[2] >> 31) | (w[3] << 33),
        (w[3] >> 31) | (w[4] << 33),
    ];
    let mut hi = top >> 31;
    while hi < 0 {
        let (s, carry) = adc4(&r, m);
        hi += i64::from(carry);
        r = s;
    }
    while hi > 0 || !lt(&r, m) {
        let (d, borrow) = sub4(&r, m);
        hi -= i64::from(borrow);
        r = d;
    }
    r
}

/// `a + b` and its carry.
#[inline(always)]
fn adc4(a: &[u64; 4], b: &[u64; 4]) -> ([u64; 4], bool) {
    let mut r = [0u64; 4];
    let mut carry = 0u64;
    for i in 0..4 {
        let t = u128::from(a[i]) + u128::from(b[i]) + u128::from(carry);
        r[i] = t as u64;
        carry = (t >> 64) as u64;
    }
    (r, carry == 1)
}

/// `a^-1 mod m` (little-endian limbs), `m` odd and above 2, `a` in
/// 1..m; `None` when a is 0 or shares a factor with m.
///
/// Pornin's optimized binary GCD (IACR ePrint 2020/972, algorithm 2):
/// 31 steps of the binary GCD at a time on 64-bit approximations of the
/// two values (their low 31 and top 33 bits), branch-free, then one update
/// of the full values and of their cofactors modulo m. Variable-time only
/// in its number of rounds (it stops when done).
pub(crate) fn invert_vartime(y: &[u64; 4], m: &[u64; 4]) -> Option<[u64; 4]> {
    if *y == [0; 4] || !lt(y, m) || m[0] & 1 == 0 || *m == [1, 0, 0, 0] {
        return None;
    }
    let m_inv = inv64(m[0]);
    // a = u y, b = v y (mod m).
    let (mut a, mut b) = (*y, *m);
    let (mut u, mut v) = ([1u64, 0, 0, 0], [0u64; 4]);
    // 2 * 256 - 1 steps suffice (the paper's bound); a few more rounds
    // than that are allowed before falling back.
    for _ in 0..20 {
        if a == [0; 4] {
            return (b == [1, 0, 0, 0]).then_some(v);
        }
        let n = bit_len(&a, &b).max(64);
        let (mut xa, mut xb) = if n <= 64 {
            (a[0], b[0])
        } else {
            (
                (a[0] & 0x7FFF_FFFF) | (bits33(&a, n - 33) << 31),
                (b[0] & 0x7FFF_FFFF) | (bits33(&b, n - 33) << 31),
            )
        };
        // The update factors, two to a register: f + 2^32 g, each half
        // biased by 2^31 - 1 (they stay in [-(2^31 - 1), 2^31] over 31
        // steps, the paper's packing).
        const BIAS: u64 = 0x7FFF_FFFF_7FFF_FFFF;
        let mut pa: u64 = 1 + BIAS;
        let mut pb: u64 = (1u64 << 32) + BIAS;
        for _ in 0..31 {
            let odd = 0u64.wrapping_sub(xa & 1);
            let (_, borrow) = xa.overflowing_sub(xb);
            let swap = odd & 0u64.wrapping_sub(u64::from(borrow));
            let t = (xa ^ xb) & swap;
            xa ^= t;
            xb ^= t;
            let t = (pa ^ pb) & swap;
            pa ^= t;
            pb ^= t;
            xa = xa.wrapping_sub(xb & odd);
            pa = pa.wrapping_sub(pb.wrapping_sub(BIAS) & odd);
            xa >>= 1;
            pb = pb.wrapping_add(pb).wrapping_sub(BIAS);
        }
        let unpack = |p: u64| {
            (
                (p & 0xFFFF_FFFF) as i64 - 0x7FFF_FFFF,
                (p >> 32) as i64 - 0x7FFF_FFFF,
            )
        };
        let (mut f0, mut g0) = unpack(pa);
        let (mut f1, mut g1) = unpack(pb);
        let (na, neg_a) = lin_comb_shift(&a, &b, f0, g0);
        let (nb, neg_b) = lin_comb_shift(&a, &b, f1, g1);
        if neg_a {
            f0 = -f0;
            g0 = -g0;
        }
        if neg_b {
            f1 = -f1;
            g1 = -g1;
        }
        let nu = lin_comb_mod(&u, &v, f0, g0, m, m_inv);
        let nv = lin_comb_mod(&u, &v, f1, g1, m, m_inv);
        (a, b, u, v) = (na, nb, nu, nv);
    }
    invert_stein(y, m)
}

#[cfg(test)]
mod tests {
    use super::super::field::{be_from_limbs, limbs_from_be, P};
    use super::*;
    use p256::elliptic_curve::PrimeField;
    use p256::{FieldElement, Scalar};
    use rand_chacha::rand_core::{RngCore, SeedableRng};

    const N: [u64; 4] = [
        0xF3B9_CAC2_FC63_2551,
        0xBCE6_FAAD_A717_9E84,
        0xFFFF_FFFF_FFFF_FFFF,
        0xFFFF_FFFF_0000_0000,
    ];

    #[test]
    fn inversion_matches_p256() {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(11);
        let mut cases: Vec<[u64; 4]> = vec![
            [1, 0, 0, 0],
            [2, 0, 0, 0],
            [3, 0, 0, 0],
            [0, 0, 0, 1 << 63],
            [0, 0, 0, 1],
            [u64::MAX, u64::MAX, u64::MAX, 0],
        ];
        for _ in 0..3000 {
            let mut b = [0u8; 32];
            rng.fill_bytes(&mut b);
            let mut l = limbs_from_be(&b);
            // Some with long zero runs.
            if cases.len() % 5 == 0 {
                l[0] = 0;
                l[1] &= 0xFFFF_0000_0000_0000;
            }
            cases.push(l);
        }
        for (i, c) in cases.iter().enumerate() {
            let mut n_case = *c;
            let mut p_case = *c;
            // Bring each below both moduli.
            n_case[3] &= 0x7FFF_FFFF_FFFF_FFFF;
            p_case[3] &= 0x7FFF_FFFF_FFFF_FFFF;
            if i == 1 {
                n_case = sub4(&N, &[1, 0, 0, 0]).0;
                p_case = sub4(&P, &[1, 0, 0, 0]).0;
            }
            if n_case == [0; 4] {
                continue;
            }
            let s = Scalar::from_repr(be_from_limbs(&n_case).into()).unwrap();
            let want = s.invert().unwrap().to_repr();
            let got = invert_vartime(&n_case, &N).unwrap();
            assert_eq!(be_from_limbs(&got)[..], want[..], "mod n, case {i}");
            let f = FieldElement::from_repr(be_from_limbs(&p_case).into()).unwrap();
            let want = f.invert().unwrap().to_repr();
            let got = invert_vartime(&p_case, &P).unwrap();
            assert_eq!(be_from_limbs(&got)[..], want[..], "mod p, case {i}");
        }
        assert_eq!(invert_vartime(&[0; 4], &N), None);
        assert_eq!(invert_vartime(&N, &N), None);
        assert_eq!(invert_vartime(&[3, 0, 0, 0], &[9, 0, 0, 0]), None);
        assert_eq!(invert_stein(&[3, 0, 0, 0], &[9, 0, 0, 0]), None);
        assert_eq!(
            invert_vartime(&[2, 0, 0, 0], &[9, 0, 0, 0]),
            Some([5, 0, 0, 0])
        );
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(12);
        for _ in 0..20_000 {
            let mut b = [0u8; 32];
            rng.fill_bytes(&mut b);
            let mut c = limbs_from_be(&b);
            c[3] &= 0x7FFF_FFFF_FFFF_FFFF;
            if c != [0; 4] {
                assert_eq!(invert_vartime(&c, &P), invert_stein(&c, &P));
            }
        }
        for c in cases.iter().take(50) {
            let mut c = *c;
            c[3] &= 0x7FFF_FFFF_FFFF_FFFF;
            if c != [0; 4] {
                assert_eq!(invert_stein(&c, &N), invert_vartime(&c, &N));
            }
        }
    }
}
