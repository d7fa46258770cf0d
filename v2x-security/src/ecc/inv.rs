//! Variable-time modular inversion of 256-bit integers modulo an odd
//! modulus (p or n), by the binary extended Euclidean algorithm (Stein's),
//! shifting out runs of zero bits at once. For public values only (a
//! signature's s), or blinded secrets: its running time depends on the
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

/// `a^-1 mod m` (little-endian limbs), `m` odd and above 2, `a` in
/// 1..m; `None` when a is 0 or shares a factor with m.
pub(crate) fn invert_vartime(a: &[u64; 4], m: &[u64; 4]) -> Option<[u64; 4]> {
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
        for _ in 0..300 {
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
    }
}
