//! P-256 points (y^2 = x^3 - 3x + b) in affine and Jacobian coordinates
//! (x = X/Z^2, y = Y/Z^3; Z = 0 is the identity), with the a = -3 doubling
//! (dbl-2001-b, with Z3 = 2YZ: 4M + 4S), the mixed addition (madd-2007-bl, 7M + 4S) and
//! the general addition (add-2007-bl, 11M + 5S) of the Explicit-Formulas
//! Database. These formulas are not complete: the callers handle the
//! identity and the doubling case, by branches for public values
//! (`*_vartime`) and by masks for the signer's nonce.

use super::field::Fe;
use p256::elliptic_curve::sec1::{FromEncodedPoint, ToEncodedPoint};

/// A point other than the identity, affine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct Affine {
    pub(crate) x: Fe,
    pub(crate) y: Fe,
}

/// A point in Jacobian coordinates; Z = 0 for the identity.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Jacobian {
    pub(crate) x: Fe,
    pub(crate) y: Fe,
    pub(crate) z: Fe,
}

impl Affine {
    /// From p256's affine point; `None` for the identity.
    pub(crate) fn from_p256(p: &p256::AffinePoint) -> Option<Affine> {
        let encoded = p.to_encoded_point(false);
        let x = Fe::from_bytes(encoded.x()?[..].try_into().ok()?)?;
        let y = Fe::from_bytes(encoded.y()?[..].try_into().ok()?)?;
        Some(Affine { x, y })
    }

    /// As p256's affine point.
    pub(crate) fn to_p256(self) -> p256::AffinePoint {
        let encoded = p256::EncodedPoint::from_affine_coordinates(
            &self.x.to_bytes().into(),
            &self.y.to_bytes().into(),
            false,
        );
        Option::from(p256::AffinePoint::from_encoded_point(&encoded)).expect("a point of the curve")
    }

    #[inline(always)]
    pub(crate) fn neg(&self) -> Affine {
        Affine {
            x: self.x,
            y: self.y.neg(),
        }
    }
}

impl Jacobian {
    pub(crate) const IDENTITY: Jacobian = Jacobian {
        x: Fe::ONE,
        y: Fe::ONE,
        z: Fe::ZERO,
    };

    #[inline(always)]
    pub(crate) fn from_affine(p: &Affine) -> Jacobian {
        Jacobian {
            x: p.x,
            y: p.y,
            z: Fe::ONE,
        }
    }

    #[inline(always)]
    pub(crate) fn is_identity(&self) -> bool {
        self.z.is_zero()
    }

    /// `2 * self` (the identity stays the identity: Z3 = 0).
    #[inline(always)]
    pub(crate) fn double(&self) -> Jacobian {
        let delta = self.z.square();
        let gamma = self.y.square();
        let beta = self.x.mul(&gamma);
        let t = self.x.sub(&delta).mul(&self.x.add(&delta));
        let alpha = t.double().add(&t);
        let beta4 = beta.double().double();
        let x3 = alpha.square().sub(&beta4.double());
        // Z3 = 2 Y Z (one multiplication instead of (Y + Z)^2 - gamma - delta).
        let z3 = self.y.mul(&self.z).double();
        let gamma2_8 = gamma.square().double().double().double();
        let y3 = alpha.mul(&beta4.sub(&x3)).sub(&gamma2_8);
        Jacobian {
            x: x3,
            y: y3,
            z: z3,
        }
    }

    /// madd-2007-bl: `self + q` for `self` not the identity and not ±q;
    /// also returns H and r (H = 0 exactly when x(self) = x(q): then
    /// self = q when r = 0, else self = -q).
    #[inline(always)]
    fn add_mixed_raw(&self, q: &Affine) -> (Jacobian, Fe, Fe) {
        let z1z1 = self.z.square();
        let u2 = q.x.mul(&z1z1);
        let s2 = q.y.mul(&self.z).mul(&z1z1);
        let h = u2.sub(&self.x);
        let hh = h.square();
        let i = hh.double().double();
        let j = h.mul(&i);
        let r = s2.sub(&self.y).double();
        let v = self.x.mul(&i);
        let x3 = r.square().sub(&j).sub(&v.double());
        let y3 = r.mul(&v.sub(&x3)).sub(&self.y.mul(&j).double());
        let z3 = self.z.add(&h).square().sub(&z1z1).sub(&hh);
        (
            Jacobian {
                x: x3,
                y: y3,
                z: z3,
            },
            h,
            r,
        )
    }

    /// `self + q`, any `self` (public values: branches).
    #[inline(always)]
    pub(crate) fn add_mixed_vartime(&self, q: &Affine) -> Jacobian {
        if self.is_identity() {
            return Jacobian::from_affine(q);
        }
        let (sum, h, r) = self.add_mixed_raw(q);
        if h.is_zero() {
            return if r.is_zero() {
                self.double()
            } else {
                Jacobian::IDENTITY
            };
        }
        sum
    }

    /// `self + q` where `q_identity` (all ones or 0) says whether q stands
    /// for the identity, without branches on either. Also returns all ones
    /// in the doubling case (self = q, neither the identity), whose result
    /// is wrong: the caller must not use it then. self = -q gives the
    /// identity (Z3 = 0) by the formula itself.
    #[inline(always)]
    pub(crate) fn add_mixed_ct(&self, q: &Affine, q_identity: u64) -> (Jacobian, u64) {
        let self_identity = std::hint::black_box(self.z.zero_mask());
        let (sum, h, r) = self.add_mixed_raw(q);
        let doubling = h.zero_mask() & r.zero_mask() & !self_identity & !q_identity;
        let lifted = Jacobian::from_affine(q);
        let sum = Jacobian::select(self_identity, &lifted, &sum);
        (Jacobian::select(q_identity, self, &sum), doubling)
    }

    /// `self + q` (public values: branches).
    pub(crate) fn add_vartime(&self, q: &Jacobian) -> Jacobian {
        if self.is_identity() {
            return *q;
        }
        if q.is_identity() {
            return *self;
        }
        let z1z1 = self.z.square();
        let z2z2 = q.z.square();
        let u1 = self.x.mul(&z2z2);
        let u2 = q.x.mul(&z1z1);
        let s1 = self.y.mul(&q.z).mul(&z2z2);
        let s2 = q.y.mul(&self.z).mul(&z1z1);
        let h = u2.sub(&u1);
        let r = s2.sub(&s1).double();
        if h.is_zero() {
            return if r.is_zero() {
                self.double()
            } else {
                Jacobian::IDENTITY
            };
        }
        let i = h.double().square();
        let j = h.mul(&i);
        let v = u1.mul(&i);
        let x3 = r.square().sub(&j).sub(&v.double());
        let y3 = r.mul(&v.sub(&x3)).sub(&s1.mul(&j).double());
        let z3 = self.z.add(&q.z).square().sub(&z1z1).sub(&z2z2).mul(&h);
        Jacobian {
            x: x3,
            y: y3,
            z: z3,
        }
    }

    #[cfg(test)]
    pub(crate) fn neg(&self) -> Jacobian {
        Jacobian {
            x: self.x,
            y: self.y.neg(),
            z: self.z,
        }
    }

    /// `a` where `mask` is all ones, `b` where it is 0.
    #[inline(always)]
    pub(crate) fn select(mask: u64, a: &Jacobian, b: &Jacobian) -> Jacobian {
        Jacobian {
            x: Fe::select(mask, &a.x, &b.x),
            y: Fe::select(mask, &a.y, &b.y),
            z: Fe::select(mask, &a.z, &b.z),
        }
    }

    /// The affine point, `None` for the identity (a constant-time
    /// inversion).
    pub(crate) fn to_affine(self) -> Option<Affine> {
        if self.is_identity() {
            return None;
        }
        Some(self.to_affine_with(&self.z.invert()))
    }

    /// The affine point of a public point, `None` for the identity (a
    /// variable-time inversion).
    pub(crate) fn to_affine_vartime(self) -> Option<Affine> {
        let z_inv = super::inv::invert_vartime(&self.z.to_limbs(), &super::field::P)?;
        Some(self.to_affine_with(&Fe::from_limbs(z_inv)))
    }

    /// The affine point given `z_inv = 1/Z`.
    pub(crate) fn to_affine_with(self, z_inv: &Fe) -> Affine {
        let z2 = z_inv.square();
        Affine {
            x: self.x.mul(&z2),
            y: self.y.mul(&z2).mul(z_inv),
        }
    }
}

/// The affine forms of `points` (none the identity), with one inversion
/// (Montgomery's trick).
pub(crate) fn normalize_batch(points: &[Jacobian]) -> Vec<Affine> {
    normalize_batch_with(points, |z| z.invert())
}

/// [`normalize_batch`] of public points, by the variable-time inversion.
pub(crate) fn normalize_batch_vartime(points: &[Jacobian]) -> Vec<Affine> {
    normalize_batch_with(points, |z| {
        let inv = super::inv::invert_vartime(&z.to_limbs(), &super::field::P);
        Fe::from_limbs(inv.expect("no point is the identity"))
    })
}

fn normalize_batch_with(points: &[Jacobian], invert: impl Fn(&Fe) -> Fe) -> Vec<Affine> {
    let mut prefix = Vec::with_capacity(points.len());
    let mut acc = Fe::ONE;
    for p in points {
        debug_assert!(!p.is_identity());
        prefix.push(acc);
        acc = acc.mul(&p.z);
    }
    let mut inv = invert(&acc);
    let mut out = vec![Affine::default(); points.len()];
    for (i, p) in points.iter().enumerate().rev() {
        // inv = 1 / (z_0 ... z_i); prefix[i] = z_0 ... z_{i-1}.
        let z_inv = inv.mul(&prefix[i]);
        inv = inv.mul(&p.z);
        out[i] = p.to_affine_with(&z_inv);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use p256::elliptic_curve::Group;
    use p256::{ProjectivePoint, Scalar};

    fn p(k: u64) -> ProjectivePoint {
        ProjectivePoint::GENERATOR * Scalar::from(k)
    }

    fn ours(k: u64) -> Affine {
        Affine::from_p256(&p(k).to_affine()).unwrap()
    }

    fn affine(j: &Jacobian) -> Option<p256::AffinePoint> {
        j.to_affine().map(Affine::to_p256)
    }

    #[test]
    fn point_formulas_match_p256() {
        let g = ours(1);
        assert_eq!(g.to_p256(), p256::AffinePoint::GENERATOR);
        for k in [1u64, 2, 3, 1000, 0xDEAD_BEEF] {
            let a = Jacobian::from_affine(&ours(k));
            // A Jacobian point with Z != 1.
            let a3 = a.double().add_mixed_vartime(&ours(k));
            assert_eq!(affine(&a.double()), Some(p(2 * k).to_affine()));
            assert_eq!(affine(&a3), Some(p(3 * k).to_affine()));
            assert_eq!(affine(&a3.double()), Some(p(6 * k).to_affine()));
            assert_eq!(
                a3.to_affine_vartime().map(Affine::to_p256),
                Some(p(3 * k).to_affine())
            );
            for m in [1u64, 5, 3 * k] {
                let want = Some(p(3 * k + m).to_affine());
                let q = ours(m);
                assert_eq!(affine(&a3.add_mixed_vartime(&q)), want);
                if m != 3 * k {
                    assert_eq!(affine(&a3.add_mixed_ct(&q, 0).0), want);
                }
                let qj = Jacobian::from_affine(&q)
                    .double()
                    .add_mixed_vartime(&q.neg());
                assert_eq!(affine(&a3.add_vartime(&qj)), want);
            }
            // Identity and doubling cases.
            assert_eq!(affine(&a3.add_mixed_vartime(&ours(3 * k).neg())), None);
            let (r, bad) = a3.add_mixed_ct(&ours(3 * k).neg(), 0);
            assert_eq!((affine(&r), bad), (None, 0));
            let (_, bad) = a3.add_mixed_ct(&ours(3 * k), 0);
            assert_eq!(bad, u64::MAX);
            let (r, bad) = a3.add_mixed_ct(&ours(9), u64::MAX);
            assert_eq!((affine(&r), bad), (Some(p(3 * k).to_affine()), 0));
            let (r, bad) = Jacobian::IDENTITY.add_mixed_ct(&ours(9), 0);
            assert_eq!((affine(&r), bad), (Some(p(9).to_affine()), 0));
            let (r, _) = Jacobian::IDENTITY.add_mixed_ct(&ours(9), u64::MAX);
            assert!(r.is_identity());
            assert_eq!(affine(&a3.add_vartime(&a3)), Some(p(6 * k).to_affine()));
            assert_eq!(affine(&a3.add_vartime(&a3.neg())), None);
            assert_eq!(affine(&Jacobian::IDENTITY.double()), None);
            assert!(Jacobian::IDENTITY.to_affine_vartime().is_none());
        }
        let js: Vec<Jacobian> = (1..20u64)
            .map(|k| Jacobian::from_affine(&ours(k)).double())
            .collect();
        for (i, a) in normalize_batch(&js).iter().enumerate() {
            assert_eq!(a.to_p256(), p(2 * (i as u64 + 1)).to_affine());
        }
        assert_eq!(normalize_batch_vartime(&js), normalize_batch(&js));
        assert!(bool::from(ProjectivePoint::IDENTITY.is_identity()));
        assert!(Affine::from_p256(&p256::AffinePoint::IDENTITY).is_none());
    }
}
