//! ECDSA P-256 signing and verification on this module's arithmetic.

use p256::elliptic_curve::bigint::U256;
use p256::elliptic_curve::ops::Reduce;
use p256::elliptic_curve::{Field, PrimeField};
use p256::{FieldBytes, Scalar};

use super::field::{be_from_limbs, lt, Fe, P};
use super::inv::invert_vartime;
use super::mul::{mul_wnaf_vartime, scalar_limbs, Comb};
use super::point::{Affine, Jacobian};
use crate::table::KeyTable;

/// The group order n, little-endian limbs.
pub(crate) const N: [u64; 4] = [
    0xF3B9_CAC2_FC63_2551,
    0xBCE6_FAAD_A717_9E84,
    0xFFFF_FFFF_FFFF_FFFF,
    0xFFFF_FFFF_0000_0000,
];

/// `s^-1 mod n`, variable-time (a public s, or a blinded secret).
pub(crate) fn invert_scalar_vartime(s: &Scalar) -> Option<Scalar> {
    let inv = invert_vartime(&scalar_limbs(s), &N)?;
    Scalar::from_repr(be_from_limbs(&inv).into()).into()
}

/// The ECDSA signature (r, s) of the reduced digest `e` by the key `d`
/// with the nonce `k`: R = k G from the generator's table, read in
/// constant time; the two inversions (1/Z for x(R), and k^-1) variable-time
/// but blinded: `1/Z = blind / (Z blind)` mod p and
/// `k^-1 = blind * (k * blind)^-1` mod n, the inversion seeing only a
/// product that is uniform whatever Z or k is, for a secret uniform
/// `blind` (in 1..n). `None`
/// when r or s is zero, or in the table's doubling case (probability about
/// 2^-250): the caller then signs another way, to the same result.
pub(crate) fn sign(d: &Scalar, k: &Scalar, e: &Scalar, blind: &Scalar) -> Option<(Scalar, Scalar)> {
    let point = KeyTable::generator().comb().mul_ct(&scalar_limbs(k))?;
    if point.is_identity() {
        return None;
    }
    // 1/Z = b / (Z b): the variable-time inversion sees only Z b.
    let b = Fe::from_limbs(scalar_limbs(blind));
    let zb_inv = invert_vartime(&point.z.mul(&b).to_limbs(), &P)?;
    let x = point
        .to_affine_with(&Fe::from_limbs(zb_inv).mul(&b))
        .x
        .to_bytes();
    let r = <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(x));
    let k_inv = invert_scalar_vartime(&(*k * blind))? * blind;
    let s = k_inv * (*e + r * d);
    if bool::from(r.is_zero() | s.is_zero()) {
        return None;
    }
    Some((r, s))
}

/// A verification key: its table, or the point alone.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Key<'a> {
    Table(&'a Comb),
    Point(&'a Affine),
}

/// ECDSA's R' = (e s^-1) G + (r s^-1) Q, Jacobian (`None`: the identity,
/// or s zero). Everything here is public: variable-time.
pub(crate) fn verify_point(key: Key<'_>, e: &Scalar, r: &Scalar, s: &Scalar) -> Option<Jacobian> {
    let s_inv = invert_scalar_vartime(s)?;
    let u1 = scalar_limbs(&(*e * s_inv));
    let u2 = scalar_limbs(&(*r * s_inv));
    let a = KeyTable::generator().comb().mul_vartime(&u1);
    let b = match key {
        Key::Table(table) => table.mul_vartime(&u2),
        Key::Point(q) => mul_wnaf_vartime(q, &u2),
    };
    let sum = a.add_vartime(&b);
    (!sum.is_identity()).then_some(sum)
}

/// Whether x(point) mod n is `r` (in 1..n), `point` not the identity,
/// without an inversion: x = X / Z^2, and x mod n = r exactly when x = r
/// or x = r + n (the latter only when r + n < p).
pub(crate) fn x_matches(point: &Jacobian, r: &Scalar) -> bool {
    let z2 = point.z.square();
    let r = scalar_limbs(r);
    if point.x == Fe::from_limbs(r).mul(&z2) {
        return true;
    }
    let mut sum = [0u64; 4];
    let mut carry = 0u64;
    for i in 0..4 {
        let t = u128::from(r[i]) + u128::from(N[i]) + u128::from(carry);
        sum[i] = t as u64;
        carry = (t >> 64) as u64;
    }
    carry == 0 && lt(&sum, &P) && point.x == Fe::from_limbs(sum).mul(&z2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use p256::elliptic_curve::point::AffineCoordinates;
    use p256::{AffinePoint, ProjectivePoint};

    #[test]
    fn projective_x_comparison() {
        for k in [1u64, 2, 77, 123_456_789] {
            let p = ProjectivePoint::GENERATOR * Scalar::from(k);
            let a = p.to_affine();
            let r = <Scalar as Reduce<U256>>::reduce_bytes(&a.x());
            // A Jacobian form with Z != 1.
            let j = Jacobian::from_affine(&Affine::from_p256(&a).unwrap());
            let j = j.double().add_vartime(&j.neg());
            assert!(x_matches(&j, &r));
            assert!(!x_matches(&j, &(r + Scalar::ONE)));
        }
        // A point with x >= n: x mod n = x - n, matched through r + n.
        let x = be_from_limbs(&[N[0] + 1, N[1], N[2], N[3]]);
        let mut found = None;
        for delta in 0u64..64 {
            let mut b = x;
            b[31] = b[31].wrapping_add(delta as u8);
            let mut sec1 = vec![0x02];
            sec1.extend_from_slice(&b);
            if let Ok(q) = p256::PublicKey::from_sec1_bytes(&sec1) {
                found = Some((*q.as_affine(), b));
                break;
            }
        }
        let (q, xb): (AffinePoint, [u8; 32]) = found.expect("a point with n < x < p");
        let j = Jacobian::from_affine(&Affine::from_p256(&q).unwrap());
        let j = j.double().add_vartime(&j.neg());
        let r = <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(xb));
        assert!(lt(&N, &super::super::field::limbs_from_be(&xb)));
        assert!(x_matches(&j, &r));
        assert!(!x_matches(&j, &(r + Scalar::ONE)));
    }

    #[test]
    fn scalar_inversion_matches_p256() {
        for k in [1u64, 2, 3, 0xFFFF_FFFF, u64::MAX] {
            for s in [Scalar::from(k), -Scalar::from(k)] {
                assert_eq!(invert_scalar_vartime(&s).unwrap(), s.invert().unwrap());
            }
        }
        assert!(invert_scalar_vartime(&Scalar::ZERO).is_none());
    }
}
