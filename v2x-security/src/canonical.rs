//! One certificate, many encodings: the canonical form IEEE 1609.2 hashes,
//! and the identity the verifier caches a certificate by.
//!
//! 1609.2 canonicalizes a certificate before hashing it for its HashedId8
//! and for the signer input of a signature (6.1.2; 6.4.3 `Certificate`,
//! 6.3.29 `Signature`, 6.3.23 `EccP256CurvePoint`): the rSig of its
//! signature in x-only form, the points of its public keys compressed.
//! [`certificate_hash`] is that hash, [`canonical_tbs_coer`] the
//! ToBeSignedCertificate its issuer signed. A certificate sent with
//! another rSig form (compressed-y-0/1, uncompressed) is the same
//! certificate, with the same HashedId8.
//!
//! 1609.2 does not canonicalize the ECDSA `s`: from one certificate
//! (r, s) anyone can make (r, n - s), as valid as the original, with
//! another 1609.2 hash and HashedId8. [`identity`] hashes the canonical
//! form with `s` replaced by min(s, n - s): what no re-encoding of the
//! signature changes. The verifier caches a certificate once under its
//! identity and keeps the HashedId8 of each encoding heard as an alias of
//! that entry (`verify` module).

use p256::elliptic_curve::bigint::U256;
use p256::elliptic_curve::ops::Reduce;
use p256::elliptic_curve::sec1::{FromEncodedPoint, ToEncodedPoint};
use p256::elliptic_curve::PrimeField;
use p256::{AffinePoint, EncodedPoint, FieldBytes, Scalar};
use rasn::types::FixedOctetString;
use rasn_its::ieee1609dot2::base_types::{
    BasePublicEncryptionKey, EccP256CurvePoint, EccP256CurvePointUncompressedP256,
    EcdsaP256Signature, PublicVerificationKey, Signature,
};
use rasn_its::ieee1609dot2::{
    Certificate, ExplicitCertificate, ToBeSignedCertificate, VerificationKeyIndicator,
};

use crate::digest::sha256;

/// The compressed form of an uncompressed point (the parity of y from its
/// last octet: no curve arithmetic), or `None` when it is not uncompressed.
fn compressed(point: &EccP256CurvePoint) -> Option<EccP256CurvePoint> {
    match point {
        EccP256CurvePoint::Uncompressed(p) if p.y[31] & 1 == 0 => {
            Some(EccP256CurvePoint::CompressedY0(p.x))
        }
        EccP256CurvePoint::Uncompressed(p) => Some(EccP256CurvePoint::CompressedY1(p.x)),
        _ => None,
    }
}

/// The x-coordinate of a signature's R as the x-only r: a coordinate is
/// taken modulo n (6.3.30: for x in [n, p), the x-only value is x - n).
fn x_only(point: &EccP256CurvePoint) -> Option<[u8; 32]> {
    let x: &[u8; 32] = match point {
        EccP256CurvePoint::XOnly(_) => return None,
        EccP256CurvePoint::CompressedY0(x) | EccP256CurvePoint::CompressedY1(x) => x,
        EccP256CurvePoint::Uncompressed(p) => &p.x,
        _ => return None,
    };
    let reduced = <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(*x));
    Some(reduced.to_repr().into())
}

/// The ToBeSignedCertificate with its key points compressed (6.4.8), or
/// `None` when they already are.
fn canonical_tbs(tbs: &ToBeSignedCertificate) -> Option<ToBeSignedCertificate> {
    let mut out: Option<ToBeSignedCertificate> = None;
    if let VerificationKeyIndicator::VerificationKey(key) = &tbs.verify_key_indicator {
        let point = match key {
            PublicVerificationKey::EcdsaNistP256(p)
            | PublicVerificationKey::EcdsaBrainpoolP256r1(p)
            | PublicVerificationKey::EcsigSm2(p) => compressed(p),
            _ => None,
        };
        if let Some(point) = point {
            let key = match key {
                PublicVerificationKey::EcdsaNistP256(_) => {
                    PublicVerificationKey::EcdsaNistP256(point)
                }
                PublicVerificationKey::EcdsaBrainpoolP256r1(_) => {
                    PublicVerificationKey::EcdsaBrainpoolP256r1(point)
                }
                _ => PublicVerificationKey::EcsigSm2(point),
            };
            out.get_or_insert_with(|| tbs.clone()).verify_key_indicator =
                VerificationKeyIndicator::VerificationKey(key);
        }
    }
    if let Some(encryption) = &tbs.encryption_key {
        let point = match &encryption.public_key {
            BasePublicEncryptionKey::EciesNistP256(p)
            | BasePublicEncryptionKey::EciesBrainpoolP256r1(p)
            | BasePublicEncryptionKey::EcencSm2(p) => compressed(p),
            _ => None,
        };
        if let Some(point) = point {
            let key = match &encryption.public_key {
                BasePublicEncryptionKey::EciesNistP256(_) => {
                    BasePublicEncryptionKey::EciesNistP256(point)
                }
                BasePublicEncryptionKey::EciesBrainpoolP256r1(_) => {
                    BasePublicEncryptionKey::EciesBrainpoolP256r1(point)
                }
                _ => BasePublicEncryptionKey::EcencSm2(point),
            };
            let tbs = out.get_or_insert_with(|| tbs.clone());
            if let Some(encryption) = tbs.encryption_key.as_mut() {
                encryption.public_key = key;
            }
        }
    }
    out
}

/// The COER of the ToBeSignedCertificate its issuer signed: the one in
/// `certificate`, key points compressed (1609.2 6.4.3 canonicalization).
/// `None` when it does not encode.
pub fn canonical_tbs_coer(certificate: &Certificate) -> Option<Vec<u8>> {
    let tbs = &certificate.to_be_signed;
    match canonical_tbs(tbs) {
        Some(tbs) => rasn::coer::encode(&tbs).ok(),
        None => rasn::coer::encode(tbs).ok(),
    }
}

/// `certificate` rebuilt with another signature and to-be-signed part.
fn rebuilt(
    certificate: &Certificate,
    tbs: Option<ToBeSignedCertificate>,
    signature: Option<EcdsaP256Signature>,
) -> Option<Certificate> {
    let mut base = (**certificate).clone();
    if let Some(tbs) = tbs {
        base.to_be_signed = tbs;
    }
    if let Some(signature) = signature {
        base.signature = Some(Signature::EcdsaNistP256(signature));
    }
    ExplicitCertificate::new(base).ok().map(Certificate::from)
}

/// `certificate` in 1609.2's canonical form, or `None` when it is in it
/// already (or is not an explicit certificate, which has no other form
/// here).
pub fn canonical_certificate(certificate: &Certificate) -> Option<Certificate> {
    canonical_with(certificate, false)
}

fn canonical_with(certificate: &Certificate, low_s: bool) -> Option<Certificate> {
    if !certificate.is_explicit() {
        return None;
    }
    let tbs = canonical_tbs(&certificate.to_be_signed);
    let signature = match &certificate.signature {
        Some(Signature::EcdsaNistP256(s)) => {
            let r = x_only(&s.r_sig);
            let s_sig = if low_s { low(&s.s_sig) } else { None };
            (r.is_some() || s_sig.is_some()).then(|| EcdsaP256Signature {
                r_sig: match r {
                    Some(r) => EccP256CurvePoint::XOnly(FixedOctetString::new(r)),
                    None => s.r_sig.clone(),
                },
                s_sig: s_sig.map_or_else(|| s.s_sig, FixedOctetString::new),
            })
        }
        _ => None,
    };
    if tbs.is_none() && signature.is_none() {
        return None;
    }
    rebuilt(certificate, tbs, signature)
}

/// n - s when that is smaller than s (s a scalar), else `None`.
fn low(s: &[u8; 32]) -> Option<[u8; 32]> {
    let scalar: Scalar = Option::from(Scalar::from_repr(FieldBytes::from(*s)))?;
    let negated: [u8; 32] = (-scalar).to_repr().into();
    (negated < *s).then_some(negated)
}

/// SHA-256 of `form`'s COER, or of `bytes` (the certificate as sent) when
/// it is already in that form.
fn hash_of(form: Option<Certificate>, bytes: &[u8]) -> [u8; 32] {
    match form.and_then(|c| rasn::coer::encode(&c).ok()) {
        Some(canonical) => sha256(&canonical),
        None => sha256(bytes),
    }
}

/// The 1609.2 whole-certificate hash (SHA-256 of the canonical COER; its
/// low 8 octets are the HashedId8) of `certificate`, whose COER octets are
/// `bytes`.
pub fn certificate_hash(certificate: &Certificate, bytes: &[u8]) -> [u8; 32] {
    hash_of(canonical_certificate(certificate), bytes)
}

/// What no re-encoding of `certificate`'s signature changes: SHA-256 of its
/// canonical COER with `s` as min(s, n - s) (module docs).
pub fn identity(certificate: &Certificate, bytes: &[u8]) -> [u8; 32] {
    hash_of(canonical_with(certificate, true), bytes)
}

/// The signature of an explicit certificate, when ECDSA P-256.
fn signature_of(certificate: &Certificate) -> Option<&EcdsaP256Signature> {
    match &certificate.signature {
        Some(Signature::EcdsaNistP256(s)) => Some(s),
        _ => None,
    }
}

/// Every re-encoding of `certificate`'s signature that anyone who heard it
/// can make without a key: rSig as x-only, compressed-y-0/1 and
/// uncompressed (both y) for the x of R, with s and with n - s. Those
/// naming the point R that verifies (three with s, three with n - s, when
/// rSig's x is R's) are as valid as the original; the others are not. For
/// tests and fuzz seeds. Empty for a signature that is not P-256 or whose
/// x is on no point.
pub fn signature_encodings(certificate: &Certificate) -> Vec<Certificate> {
    let Some(signature) = signature_of(certificate) else {
        return Vec::new();
    };
    let x: [u8; 32] = match &signature.r_sig {
        EccP256CurvePoint::XOnly(x)
        | EccP256CurvePoint::CompressedY0(x)
        | EccP256CurvePoint::CompressedY1(x) => **x,
        EccP256CurvePoint::Uncompressed(p) => *p.x,
        _ => return Vec::new(),
    };
    let s: Option<Scalar> = Scalar::from_repr(FieldBytes::from(*signature.s_sig)).into();
    let Some(s) = s else { return Vec::new() };
    let mut points = Vec::new();
    for tag in [0x02u8, 0x03] {
        let mut sec1 = [0u8; 33];
        sec1[0] = tag;
        sec1[1..].copy_from_slice(&x);
        let point = EncodedPoint::from_bytes(sec1)
            .ok()
            .and_then(|e| Option::<AffinePoint>::from(AffinePoint::from_encoded_point(&e)));
        if let Some(point) = point {
            let y: [u8; 32] = point
                .to_encoded_point(false)
                .y()
                .map_or([0; 32], |y| y[..].try_into().expect("32 octets"));
            points.push(y);
        }
    }
    if points.is_empty() {
        return Vec::new();
    }
    let mut forms = vec![EccP256CurvePoint::XOnly(FixedOctetString::new(x))];
    forms.push(EccP256CurvePoint::CompressedY0(FixedOctetString::new(x)));
    forms.push(EccP256CurvePoint::CompressedY1(FixedOctetString::new(x)));
    for y in points {
        forms.push(EccP256CurvePoint::Uncompressed(
            EccP256CurvePointUncompressedP256 {
                x: FixedOctetString::new(x),
                y: FixedOctetString::new(y),
            },
        ));
    }
    let mut out = Vec::new();
    for s in [s, -s] {
        let s: [u8; 32] = s.to_repr().into();
        for r_sig in &forms {
            let signature = EcdsaP256Signature {
                r_sig: r_sig.clone(),
                s_sig: FixedOctetString::new(s),
            };
            out.extend(rebuilt(certificate, None, Some(signature)));
        }
    }
    out
}
