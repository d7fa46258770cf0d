//! Explicit IEEE 1609.2 certificates: COER, HashedId8, issuing and checking
//! their signatures, and the facts the verifier needs from one.

use p256::ecdsa::signature::hazmat::PrehashSigner;
use p256::ecdsa::{Signature as EcdsaSignature, SigningKey, VerifyingKey};
use p256::elliptic_curve::bigint::U256;
use p256::elliptic_curve::ops::Reduce;
use p256::elliptic_curve::point::AffineCoordinates;
use p256::elliptic_curve::sec1::ToEncodedPoint;
use p256::elliptic_curve::{Field, PrimeField};
use p256::{AffinePoint, FieldBytes, Scalar};
use rasn::types::{FixedOctetString, Integer};
use rasn_its::ieee1609dot2::base_types::{
    CrlSeries, Duration, EccP256CurvePoint, EcdsaP256Signature, HashAlgorithm, HashedId3,
    HashedId8, Hostname, Psid, PsidSsp, PublicVerificationKey, SequenceOfPsidSsp, Signature,
    Time32, ValidityPeriod,
};
use rasn_its::ieee1609dot2::{
    Certificate, CertificateBase, CertificateId, CertificateType, ExplicitCertificate,
    IssuerIdentifier, PsidGroupPermissions, SequenceOfPsidGroupPermissions, SubjectPermissions,
    ToBeSignedCertificate, VerificationKeyIndicator,
};
use sha2::{Digest, Sha256};

use crate::ecc::ecdsa;
use crate::ecc::point::{Affine, Jacobian};
use crate::guard::{check_certificate, sec1_point, ParseError};
use crate::table::KeyTable;
use crate::time::duration_us;

/// A HashedId8: the low-order (last) 8 octets of a SHA-256 hash.
pub type Id8 = [u8; 8];

pub use crate::digest::sha256;

/// The HashedId8 of a certificate whose COER octets hash to `hash`.
pub fn id8_of_hash(hash: &[u8; 32]) -> Id8 {
    hash[24..].try_into().expect("8 octets")
}

/// HashedId8 of a certificate's COER encoding (IEEE 1609.2 6.4.3, 5.3.9.2).
pub fn hashed_id8(certificate_coer: &[u8]) -> Id8 {
    id8_of_hash(&sha256(certificate_coer))
}

/// Decodes a COER certificate that fills `bytes` exactly, after the
/// allocation guard. Only the canonical encoding is accepted: rasn reads an
/// extension's open type without checking that its value fills it, so
/// octets hidden there would give a certificate whose HashedId8 differs
/// from that of the same certificate re-encoded (the form its issuer's
/// signature is checked on).
pub fn decode_certificate(bytes: &[u8]) -> Result<Certificate, ParseError> {
    let rest = check_certificate(bytes)?;
    if !rest.is_empty() {
        return Err(ParseError::malformed(
            "Certificate",
            format!("{} trailing octet(s)", rest.len()),
        ));
    }
    let certificate = rasn::coer::decode::<Certificate>(bytes)
        .map_err(|e| ParseError::malformed("Certificate", e.kind.to_string()))?;
    match rasn::coer::encode(&certificate) {
        Ok(again) if again == bytes => Ok(certificate),
        _ => Err(ParseError::malformed(
            "Certificate",
            "not the canonical COER encoding",
        )),
    }
}

/// Encodes a certificate as COER.
pub fn encode_certificate(certificate: &Certificate) -> Vec<u8> {
    rasn::coer::encode(certificate).expect("a decoded or issued certificate encodes")
}

/// Who issued a certificate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Issuer {
    /// `self` (sha256): a root.
    SelfSigned,
    /// `sha256AndDigest`: the issuer certificate's HashedId8.
    Digest(Id8),
}

/// Why a certificate cannot be used by this crate.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CertError {
    /// Implicit certificates need ECQV key reconstruction: not emulated.
    #[error("implicit certificate")]
    Implicit,
    /// A key, issuer or signature form other than NIST P-256 / SHA-256.
    #[error("unsupported {0}")]
    Unsupported(&'static str),
    /// The public key is not a point on P-256.
    #[error("invalid public key")]
    InvalidKey,
}

/// What a CA certificate's certIssuePermissions let it issue (PSIDs only:
/// SSP ranges, chain lengths and eeType are not checked).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IssuePermissions {
    /// No certIssuePermissions: an end entity, issuing nothing.
    None,
    /// A group with subjectPermissions `all`.
    All,
    /// The PSIDs of its explicit subjectPermissions.
    Psids(Vec<u64>),
}

impl IssuePermissions {
    fn of(tbs: &ToBeSignedCertificate) -> Self {
        let Some(groups) = &tbs.cert_issue_permissions else {
            return IssuePermissions::None;
        };
        let mut psids = Vec::new();
        for group in &groups.0 {
            match &group.subject_permissions {
                SubjectPermissions::Explicit(ranges) => psids.extend(
                    ranges
                        .0
                        .iter()
                        .filter_map(|range| u64::try_from(&range.psid.0).ok()),
                ),
                _ => return IssuePermissions::All,
            }
        }
        IssuePermissions::Psids(psids)
    }

    /// Whether they cover `psid`.
    pub fn covers(&self, psid: u64) -> bool {
        match self {
            IssuePermissions::None => false,
            IssuePermissions::All => true,
            IssuePermissions::Psids(psids) => psids.contains(&psid),
        }
    }

    /// Whether they cover every permission of `subject`, a certificate
    /// they would issue: its appPermissions and its own
    /// certIssuePermissions (`all` only under `all`).
    pub fn cover(&self, subject: &CertInfo) -> bool {
        let issuing = match &subject.issue {
            IssuePermissions::None => true,
            IssuePermissions::All => *self == IssuePermissions::All,
            IssuePermissions::Psids(psids) => psids.iter().all(|&p| self.covers(p)),
        };
        issuing && subject.app_psids.iter().all(|&p| self.covers(p))
    }
}

/// What the verifier needs to know about an explicit P-256 certificate.
#[derive(Debug, Clone)]
pub struct CertInfo {
    /// HashedId8 of its canonical COER encoding ([`crate::canonical`]).
    pub id: Id8,
    /// SHA-256 of its canonical COER encoding (the signer input of
    /// 5.3.1.2.2).
    pub hash: [u8; 32],
    /// Its issuer.
    pub issuer: Issuer,
    /// Start of validity, Time64 microseconds.
    pub valid_from_us: u64,
    /// End of validity (exclusive), Time64 microseconds.
    pub valid_until_us: u64,
    /// The PSIDs of its appPermissions.
    pub app_psids: Vec<u64>,
    /// Whether it has certIssuePermissions (is a CA).
    pub is_ca: bool,
    /// What its certIssuePermissions let it issue.
    pub issue: IssuePermissions,
    /// Its `id` when that is a name.
    pub name: Option<String>,
    /// Its verification key.
    pub key: VerifyingKey,
}

impl CertInfo {
    /// Reads `certificate`, whose COER octets are `bytes` (hashed as they
    /// are when canonical, else in canonical form).
    pub fn new(certificate: &Certificate, bytes: &[u8]) -> Result<Self, CertError> {
        if certificate.is_implicit() {
            return Err(CertError::Implicit);
        }
        if !certificate.is_explicit() {
            return Err(CertError::Unsupported("certificate form"));
        }
        let tbs = &certificate.to_be_signed;
        let issuer = match &certificate.issuer {
            IssuerIdentifier::VSelf(HashAlgorithm::Sha256) => Issuer::SelfSigned,
            IssuerIdentifier::Sha256AndDigest(id) => Issuer::Digest(*id.0),
            _ => return Err(CertError::Unsupported("issuer hash algorithm")),
        };
        let key = match &tbs.verify_key_indicator {
            VerificationKeyIndicator::VerificationKey(PublicVerificationKey::EcdsaNistP256(p)) => {
                let sec1 = sec1_point(p).ok_or(CertError::InvalidKey)?;
                VerifyingKey::from_sec1_bytes(&sec1).map_err(|_| CertError::InvalidKey)?
            }
            _ => return Err(CertError::Unsupported("verification key type")),
        };
        let start_us = u64::from(tbs.validity_period.start.0) * 1_000_000;
        let app_psids = tbs
            .app_permissions
            .iter()
            .flat_map(|seq| seq.0.iter())
            .filter_map(|p| u64::try_from(&p.psid.0).ok())
            .collect();
        let hash = crate::canonical::certificate_hash(certificate, bytes);
        Ok(CertInfo {
            id: id8_of_hash(&hash),
            hash,
            issuer,
            valid_from_us: start_us,
            valid_until_us: start_us.saturating_add(duration_us(&tbs.validity_period.duration)),
            app_psids,
            is_ca: tbs.cert_issue_permissions.is_some(),
            issue: IssuePermissions::of(tbs),
            name: match &tbs.id {
                CertificateId::Name(Hostname(name)) => Some(name.clone()),
                _ => None,
            },
            key,
        })
    }

    /// Whether the certificate is valid at `t_us` (Time64).
    pub fn valid_at(&self, t_us: u64) -> bool {
        self.valid_from_us <= t_us && t_us < self.valid_until_us
    }

    /// The verification key, SEC 1 compressed (33 octets).
    pub fn public_key_sec1(&self) -> Vec<u8> {
        self.key.to_encoded_point(true).as_bytes().to_vec()
    }

    /// Whether its appPermissions include `psid`.
    pub fn permits(&self, psid: u64) -> bool {
        self.app_psids.contains(&psid)
    }
}

/// The 1609.2 5.3.1.2.2 digest that is signed: SHA-256(SHA-256(data) ||
/// SHA-256(signer input)), where the signer input's hash is given.
pub fn signing_digest(data: &[u8], signer_hash: &[u8; 32]) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(sha256(data));
    h.update(signer_hash);
    h.finalize().into()
}

/// The order n of P-256, big-endian.
pub(crate) const ORDER: [u8; 32] = [
    0xFF, 0xFF, 0xFF, 0xFF, 0x00, 0x00, 0x00, 0x00, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
    0xBC, 0xE6, 0xFA, 0xAD, 0xA7, 0x17, 0x9E, 0x84, 0xF3, 0xB9, 0xCA, 0xC2, 0xFC, 0x63, 0x25, 0x51,
];

/// Signs a 5.3.1.2.2 digest in 1609.2 form (x-only r): ECDSA with the
/// RFC 6979 nonce (HMAC-SHA-256), as p256's `sign_prehash` computes it
/// (the same octets), but with k*G from the generator's table, read in
/// constant time, and k^-1 by a blinded variable-time inversion.
pub fn sign_digest(key: &SigningKey, digest: &[u8; 32]) -> EcdsaP256Signature {
    let d = key.as_nonzero_scalar();
    let z = FieldBytes::from(*digest);
    let k = crate::ecc::nonce::generate_k(&d.to_repr().into(), &ORDER, digest);
    let k: Option<Scalar> = Scalar::from_repr(k.into()).into();
    let e = <Scalar as Reduce<U256>>::reduce_bytes(&z);
    let signed = k
        .and_then(|k| ecdsa::sign(d, &k, &e, &inversion_blind(d, digest)))
        .and_then(|(r, s)| EcdsaSignature::from_scalars(r, s).ok());
    // r or s zero, or the table's doubling case (probability ~2^-250):
    // p256's own signer, to the same signature.
    let signature = signed.unwrap_or_else(|| {
        key.sign_prehash(digest)
            .expect("a 32-octet prehash always signs")
    });
    let (r, s) = signature.split_bytes();
    EcdsaP256Signature {
        r_sig: EccP256CurvePoint::XOnly(FixedOctetString::new(r.into())),
        s_sig: FixedOctetString::new(s.into()),
    }
}

/// The secret factor that blinds the nonce's inversion: SHA-256 of a label,
/// the key and the digest, modulo n (never zero). It changes no output.
fn inversion_blind(d: &Scalar, digest: &[u8; 32]) -> Scalar {
    let mut h = Sha256::new();
    h.update(b"v2x-security ECDSA nonce inversion blind");
    h.update(d.to_repr());
    h.update(digest);
    let b = <Scalar as Reduce<U256>>::reduce_bytes(&h.finalize());
    if bool::from(b.is_zero()) {
        Scalar::ONE
    } else {
        b
    }
}

/// Checks a 1609.2 ECDSA P-256 signature over a 5.3.1.2.2 digest.
///
/// `rSig` may carry the x-coordinate only (then this is plain ECDSA), or
/// the whole point R, compressed or not (1609.2 6.3.29): then R itself must
/// match, y included, so that flipping the compressed-y choice is refused
/// too.
pub fn verify_digest(
    key: &VerifyingKey,
    digest: &[u8; 32],
    signature: &EcdsaP256Signature,
) -> bool {
    Affine::from_p256(key.as_affine())
        .and_then(|q| check_signature(ecdsa::Key::Point(&q), digest, signature))
        .is_some()
}

/// [`verify_digest`], giving the point R of a signature that verifies.
pub fn signature_point(
    key: &VerifyingKey,
    digest: &[u8; 32],
    signature: &EcdsaP256Signature,
) -> Option<AffinePoint> {
    let q = Affine::from_p256(key.as_affine())?;
    check_signature(ecdsa::Key::Point(&q), digest, signature)?
        .to_affine_vartime()
        .map(Affine::to_p256)
}

/// [`verify_digest`] with the key's [`KeyTable`] (a cached signer).
pub fn verify_digest_table(
    table: &KeyTable,
    digest: &[u8; 32],
    signature: &EcdsaP256Signature,
) -> bool {
    check_signature(ecdsa::Key::Table(table.comb()), digest, signature).is_some()
}

/// [`signature_point`] with the key's [`KeyTable`].
pub fn signature_point_table(
    table: &KeyTable,
    digest: &[u8; 32],
    signature: &EcdsaP256Signature,
) -> Option<AffinePoint> {
    check_signature(ecdsa::Key::Table(table.comb()), digest, signature)?
        .to_affine_vartime()
        .map(Affine::to_p256)
}

/// ECDSA verification: the point R (Jacobian, not the identity) when the
/// signature verifies. An x-only r is compared without an inversion; R is
/// made affine only for an rSig that names the whole point.
fn check_signature(
    key: ecdsa::Key<'_>,
    digest: &[u8; 32],
    signature: &EcdsaP256Signature,
) -> Option<Jacobian> {
    let x: &[u8; 32] = match &signature.r_sig {
        EccP256CurvePoint::XOnly(x)
        | EccP256CurvePoint::CompressedY0(x)
        | EccP256CurvePoint::CompressedY1(x) => x,
        EccP256CurvePoint::Uncompressed(p) => &p.x,
        _ => return None,
    };
    // x-only: r is the signature's r and must lie in [1, n-1] (SEC 1
    // 4.1.4), or r + n would verify as r. With R given, x is a coordinate
    // and is compared whole by `r_names`.
    let x_only = matches!(signature.r_sig, EccP256CurvePoint::XOnly(_));
    let r = if x_only {
        canonical_scalar(x)?
    } else {
        <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(*x))
    };
    let s: Scalar = Option::from(Scalar::from_repr(FieldBytes::from(*signature.s_sig)))?;
    if bool::from(r.is_zero()) || bool::from(s.is_zero()) {
        return None;
    }
    let e = <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(*digest));
    let point = ecdsa::verify_point(key, &e, &r, &s)?;
    let named = if x_only {
        ecdsa::x_matches(&point, &r)
    } else {
        point
            .to_affine_vartime()
            .is_some_and(|a| r_names(&signature.r_sig, &a.to_p256()))
    };
    named.then_some(point)
}

/// Whether the rSig `r_sig` names the point `point` (not the identity): an
/// x-only r is its x modulo n (and below n); a compressed or uncompressed
/// R is the point itself, y included, so that flipping the compressed-y
/// choice is refused.
pub fn r_names(r_sig: &EccP256CurvePoint, point: &AffinePoint) -> bool {
    let rx = point.x();
    match r_sig {
        EccP256CurvePoint::XOnly(x) => {
            canonical_scalar(x).is_some_and(|r| <Scalar as Reduce<U256>>::reduce_bytes(&rx) == r)
        }
        EccP256CurvePoint::CompressedY0(x) => rx[..] == x[..] && !bool::from(point.y_is_odd()),
        EccP256CurvePoint::CompressedY1(x) => rx[..] == x[..] && bool::from(point.y_is_odd()),
        EccP256CurvePoint::Uncompressed(p) => {
            let encoded = point.to_encoded_point(false);
            rx[..] == p.x[..] && encoded.y().is_some_and(|ey| ey[..] == p.y[..])
        }
        _ => false,
    }
}

/// `bytes` as a scalar when it is below the group order `n`.
fn canonical_scalar(bytes: &[u8; 32]) -> Option<Scalar> {
    Scalar::from_repr(FieldBytes::from(*bytes)).into()
}

/// Verifies `certificate`'s own signature with `issuer_key`, given the
/// SHA-256 of the issuer certificate (`None` for self-signed).
pub fn verify_certificate_signature(
    certificate: &Certificate,
    issuer_key: &VerifyingKey,
    issuer_hash: Option<&[u8; 32]>,
) -> bool {
    certificate_signature_point(certificate, issuer_key, issuer_hash).is_some()
}

/// [`verify_certificate_signature`], giving the point R of the
/// certificate's signature when it verifies.
pub fn certificate_signature_point(
    certificate: &Certificate,
    issuer_key: &VerifyingKey,
    issuer_hash: Option<&[u8; 32]>,
) -> Option<AffinePoint> {
    let (digest, signature) = certificate_digest(certificate, issuer_hash)?;
    signature_point(issuer_key, &digest, signature)
}

/// [`verify_certificate_signature`] with the issuer key's [`KeyTable`] (a
/// trusted CA's, built once when the CA is trusted).
pub fn verify_certificate_signature_table(
    certificate: &Certificate,
    issuer_table: &KeyTable,
    issuer_hash: &[u8; 32],
) -> bool {
    certificate_signature_point_table(certificate, issuer_table, issuer_hash).is_some()
}

/// [`certificate_signature_point`] with the issuer key's [`KeyTable`].
pub fn certificate_signature_point_table(
    certificate: &Certificate,
    issuer_table: &KeyTable,
    issuer_hash: &[u8; 32],
) -> Option<AffinePoint> {
    let (digest, signature) = certificate_digest(certificate, Some(issuer_hash))?;
    signature_point_table(issuer_table, &digest, signature)
}

/// The 5.3.1.2.2 digest a certificate's issuer signed (over its canonical
/// ToBeSignedCertificate), and the signature.
fn certificate_digest<'a>(
    certificate: &'a Certificate,
    issuer_hash: Option<&[u8; 32]>,
) -> Option<([u8; 32], &'a EcdsaP256Signature)> {
    let Some(Signature::EcdsaNistP256(signature)) = &certificate.signature else {
        return None;
    };
    let tbs = crate::canonical::canonical_tbs_coer(certificate)?;
    let signer_hash = issuer_hash.copied().unwrap_or_else(|| sha256(&[]));
    Some((signing_digest(&tbs, &signer_hash), signature))
}

/// What an issued certificate says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertificateSpec {
    /// Its `id` (a hostname-like name).
    pub name: String,
    /// The PSIDs it may sign (appPermissions).
    pub psids: Vec<u64>,
    /// Start of validity, Time32 (TAI seconds since 2004-01-01).
    pub valid_from_s: u32,
    /// Length of validity, hours.
    pub validity_hours: u16,
    /// A CA certificate: certIssuePermissions `all`.
    pub ca: bool,
}

/// The compressed 1609.2 form of a P-256 public key.
pub fn curve_point(key: &VerifyingKey) -> EccP256CurvePoint {
    let point = key.to_encoded_point(true);
    let x: [u8; 32] = point.x().expect("not the identity")[..]
        .try_into()
        .expect("32 octets");
    if point.as_bytes()[0] == 0x02 {
        EccP256CurvePoint::CompressedY0(FixedOctetString::new(x))
    } else {
        EccP256CurvePoint::CompressedY1(FixedOctetString::new(x))
    }
}

/// Who signs a certificate being issued.
#[derive(Debug, Clone, Copy)]
pub enum IssuerKey<'a> {
    /// A root signs itself with the key it certifies.
    SelfSigned(&'a SigningKey),
    /// A CA: its certificate's COER octets and its key.
    Ca {
        /// The CA certificate, COER.
        certificate: &'a [u8],
        /// The CA's private key.
        key: &'a SigningKey,
    },
}

/// Issues an explicit certificate for `subject`, signed per 1609.2
/// (SHA-256(tbs) || SHA-256(issuer certificate, or the empty string)).
pub fn issue_certificate(
    spec: &CertificateSpec,
    subject: &VerifyingKey,
    issuer: IssuerKey<'_>,
) -> Certificate {
    let app_permissions = (!spec.psids.is_empty()).then(|| {
        SequenceOfPsidSsp(
            spec.psids
                .iter()
                .map(|&p| PsidSsp {
                    psid: Psid(Integer::from(p)),
                    ssp: None,
                })
                .collect(),
        )
    });
    let cert_issue_permissions = spec.ca.then(|| {
        SequenceOfPsidGroupPermissions(vec![PsidGroupPermissions::builder()
            .subject_permissions(SubjectPermissions::All(()))
            .build()])
    });
    let tbs = ToBeSignedCertificate::builder()
        .id(CertificateId::Name(Hostname(spec.name.clone())))
        .craca_id(HashedId3(FixedOctetString::new([0; 3])))
        .crl_series(CrlSeries(0))
        .validity_period(ValidityPeriod {
            start: Time32(spec.valid_from_s),
            duration: Duration::Hours(spec.validity_hours),
        })
        .maybe_app_permissions(app_permissions)
        .maybe_cert_issue_permissions(cert_issue_permissions)
        .verify_key_indicator(VerificationKeyIndicator::VerificationKey(
            PublicVerificationKey::EcdsaNistP256(curve_point(subject)),
        ))
        .build()
        .expect("app or issue permissions are present");
    let tbs_coer = rasn::coer::encode(&tbs).expect("a ToBeSignedCertificate encodes");
    let (issuer_id, signer_hash, key) = match issuer {
        IssuerKey::Ca { certificate, key } => (
            IssuerIdentifier::Sha256AndDigest(HashedId8(FixedOctetString::new(hashed_id8(
                certificate,
            )))),
            sha256(certificate),
            key,
        ),
        IssuerKey::SelfSigned(key) => (
            IssuerIdentifier::VSelf(HashAlgorithm::Sha256),
            sha256(&[]),
            key,
        ),
    };
    let signature = sign_digest(key, &signing_digest(&tbs_coer, &signer_hash));
    let base = CertificateBase {
        version: CertificateBase::VERSION,
        r#type: CertificateType::Explicit,
        issuer: issuer_id,
        to_be_signed: tbs,
        signature: Some(Signature::EcdsaNistP256(signature)),
    };
    ExplicitCertificate::new(base)
        .expect("explicit by construction")
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_signing_is_p256s_rfc6979_signing() {
        for seed in 0..8u8 {
            let key = SigningKey::from_bytes(&sha256(&[seed]).into()).unwrap();
            let digest = sha256(&[seed, 1]);
            let expected: EcdsaSignature = key.sign_prehash(&digest).unwrap();
            let ours = sign_digest(&key, &digest);
            let EccP256CurvePoint::XOnly(r) = &ours.r_sig else {
                panic!("x-only r")
            };
            let (er, es) = expected.split_bytes();
            assert_eq!(r[..], er[..]);
            assert_eq!(ours.s_sig[..], es[..]);
            assert!(verify_digest(key.verifying_key(), &digest, &ours));
        }
    }

    #[test]
    fn issue_permissions_cover_app_and_issue_permissions() {
        let key = SigningKey::from_bytes(&sha256(&[9]).into()).unwrap();
        let cert = |psids: Vec<u64>, ca: bool| {
            let spec = CertificateSpec {
                name: "x".into(),
                psids,
                valid_from_s: 0,
                validity_hours: 1,
                ca,
            };
            let c = issue_certificate(&spec, key.verifying_key(), IssuerKey::SelfSigned(&key));
            CertInfo::new(&c, &encode_certificate(&c)).unwrap()
        };
        let ee = cert(vec![0x20, 0x83], false);
        let ca = cert(vec![], true);
        assert_eq!(ca.issue, IssuePermissions::All);
        assert!(ca.issue.cover(&ee) && ca.issue.cover(&ca));
        assert!(!ee.issue.cover(&ee), "an end entity issues nothing");
        let bsm_only = IssuePermissions::Psids(vec![0x20]);
        assert!(!bsm_only.cover(&ee), "0x83 is not covered");
        assert!(bsm_only.cover(&cert(vec![0x20], false)));
        assert!(!bsm_only.cover(&ca), "all is not inside explicit PSIDs");
    }

    #[test]
    fn an_x_only_r_at_or_above_the_order_is_refused() {
        let key = SigningKey::from_bytes(&sha256(&[7]).into()).unwrap();
        let digest = sha256(b"r >= n");
        let good = sign_digest(&key, &digest);
        assert!(verify_digest(key.verifying_key(), &digest, &good));
        // n itself, n + 1 and all ones: none is an r of a signature, and
        // none may be read modulo n (n + r would verify as r).
        let mut n_plus_1 = ORDER;
        n_plus_1[31] += 1;
        for x in [ORDER, n_plus_1, [0xFF; 32]] {
            assert!(canonical_scalar(&x).is_none());
            let forged = EcdsaP256Signature {
                r_sig: EccP256CurvePoint::XOnly(FixedOctetString::new(x)),
                s_sig: good.s_sig,
            };
            assert!(!verify_digest(key.verifying_key(), &digest, &forged));
        }
        let mut below = ORDER;
        below[31] -= 1;
        assert!(canonical_scalar(&below).is_some(), "n - 1 is a scalar");
    }

    #[test]
    fn signatures_stay_p256s_for_many_keys_and_digests() {
        for seed in 0..200u16 {
            let key = SigningKey::from_bytes(&sha256(&seed.to_be_bytes()).into()).unwrap();
            let digest = sha256(&[seed.to_le_bytes()[0], seed.to_le_bytes()[1], 2]);
            let expected: EcdsaSignature = key.sign_prehash(&digest).unwrap();
            let ours = sign_digest(&key, &digest);
            let EccP256CurvePoint::XOnly(r) = &ours.r_sig else {
                panic!("x-only r")
            };
            let (er, es) = expected.split_bytes();
            assert_eq!(r[..], er[..], "seed {seed}");
            assert_eq!(ours.s_sig[..], es[..], "seed {seed}");
        }
    }

    #[test]
    fn verification_refuses_what_it_must_with_and_without_a_table() {
        use p256::elliptic_curve::point::AffineCoordinates;
        use rasn_its::ieee1609dot2::base_types::EccP256CurvePointUncompressedP256;
        let key = SigningKey::from_bytes(&sha256(&[42]).into()).unwrap();
        let vk = key.verifying_key();
        let table = KeyTable::new(&(*vk.as_affine()).into());
        let digest = sha256(b"refusals");
        let good = sign_digest(&key, &digest);
        let checks = |sig: &EcdsaP256Signature, digest: &[u8; 32]| {
            let plain = verify_digest(vk, digest, sig);
            assert_eq!(plain, verify_digest_table(&table, digest, sig));
            assert_eq!(plain, signature_point(vk, digest, sig).is_some());
            assert_eq!(plain, signature_point_table(&table, digest, sig).is_some());
            plain
        };
        assert!(checks(&good, &digest));
        assert!(!checks(&good, &sha256(b"another digest")));
        let EccP256CurvePoint::XOnly(r) = &good.r_sig else {
            panic!("x-only r")
        };
        let with = |r_sig: EccP256CurvePoint, s: [u8; 32]| EcdsaP256Signature {
            r_sig,
            s_sig: FixedOctetString::new(s),
        };
        let x_only = |x: [u8; 32]| EccP256CurvePoint::XOnly(FixedOctetString::new(x));
        let mut n_plus_1 = ORDER;
        n_plus_1[31] += 1;
        // s out of range: 0, n, n + 1, all ones; r zero.
        for s in [[0u8; 32], ORDER, n_plus_1, [0xFF; 32]] {
            assert!(!checks(&with(x_only(**r), s), &digest));
        }
        assert!(!checks(&with(x_only([0; 32]), *good.s_sig), &digest));
        // r + n when x(R) >= n: with the key Q = R (a point whose x lies in
        // n..p), the digest 0 and s = r = x - n, u1 = 0 and u2 = 1, so
        // R' = Q: (x - n, x - n) verifies, and the forgery r = x must not.
        let (q, x) = (0u8..64)
            .find_map(|delta| {
                let mut x = ORDER;
                x[31] += 1 + delta;
                let mut sec1 = vec![0x02];
                sec1.extend_from_slice(&x);
                VerifyingKey::from_sec1_bytes(&sec1).ok().map(|q| (q, x))
            })
            .expect("a point with n < x < p");
        let q_table = KeyTable::new(&(*q.as_affine()).into());
        let mut r_small = [0u8; 32];
        r_small[31] = x[31] - ORDER[31];
        let zero = [0u8; 32];
        let honest = with(x_only(r_small), r_small);
        assert!(verify_digest(&q, &zero, &honest));
        assert!(verify_digest_table(&q_table, &zero, &honest));
        let forged = with(x_only(x), r_small);
        assert!(!verify_digest(&q, &zero, &forged));
        assert!(!verify_digest_table(&q_table, &zero, &forged));
        // The whole point R: the right compressed y verifies, the other
        // one does not; an uncompressed R with a wrong y does not.
        let point = signature_point(vk, &digest, &good).unwrap();
        let x: [u8; 32] = point.x().into();
        let (right, wrong) = if bool::from(point.y_is_odd()) {
            (
                EccP256CurvePoint::CompressedY1(FixedOctetString::new(x)),
                EccP256CurvePoint::CompressedY0(FixedOctetString::new(x)),
            )
        } else {
            (
                EccP256CurvePoint::CompressedY0(FixedOctetString::new(x)),
                EccP256CurvePoint::CompressedY1(FixedOctetString::new(x)),
            )
        };
        assert!(checks(&with(right, *good.s_sig), &digest));
        assert!(!checks(&with(wrong, *good.s_sig), &digest));
        let encoded = point.to_encoded_point(false);
        let y: [u8; 32] = encoded.y().unwrap()[..].try_into().unwrap();
        let uncompressed = |y: [u8; 32]| {
            EccP256CurvePoint::Uncompressed(EccP256CurvePointUncompressedP256 {
                x: FixedOctetString::new(x),
                y: FixedOctetString::new(y),
            })
        };
        assert!(checks(&with(uncompressed(y), *good.s_sig), &digest));
        let mut y_flipped = y;
        y_flipped[31] ^= 1;
        assert!(!checks(
            &with(uncompressed(y_flipped), *good.s_sig),
            &digest
        ));
        // The signature of another key.
        let other = SigningKey::from_bytes(&sha256(&[43]).into()).unwrap();
        assert!(!checks(&sign_digest(&other, &digest), &digest));
    }
}
