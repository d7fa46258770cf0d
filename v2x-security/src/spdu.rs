//! A signed `Ieee1609Dot2Data` as the verifier reads it: the decoded parts,
//! and the exact received octets that the signature covers.
//!
//! ```text
//! 03 81 <hashId> <tbsData = 40 03 80 LL <frame> <headerInfo>> <signer> <signature>
//! ```
//!
//! This profile is what J2945/1 equipment sends: the payload is embedded
//! unsecured data, the headerInfo has no extensions (no inline P2PCD, no
//! contributed extensions), the signer is a digest or exactly one
//! certificate. Everything else is refused with a typed error before rasn
//! sees it (see [`crate::guard`]).

use rasn_its::ieee1609dot2::base_types::{EcdsaP256Signature, HashAlgorithm, Signature};
use rasn_its::ieee1609dot2::{
    Certificate, HeaderInfo, Ieee1609Dot2Content, Ieee1609Dot2Data, SignedDataPayload,
};

use crate::guard::{check_certificate, split, take, ParseError};

/// What a received signed SPDU names as its signer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SignerRef<'a> {
    /// `digest`: the HashedId8 of a certificate the receiver must know.
    Digest([u8; 8]),
    /// `certificate`: the signer's certificate, decoded, with its received
    /// octets (what its HashedId8 and the signature's hash cover).
    Certificate {
        /// Decoded.
        certificate: Box<Certificate>,
        /// As received.
        bytes: &'a [u8],
    },
}

/// A signed SPDU, parsed but not verified.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignedSpdu<'a> {
    /// The unsecured MessageFrame octets inside.
    pub payload: &'a [u8],
    /// The received COER octets of `tbsData`.
    pub tbs_data: &'a [u8],
    /// headerInfo, decoded.
    pub header: HeaderInfo,
    /// The signer.
    pub signer: SignerRef<'a>,
    /// The ecdsaNistP256 signature.
    pub signature: EcdsaP256Signature,
}

/// Why an SPDU is not a signed SPDU this crate can verify.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FormError {
    /// A protocol version other than 3.
    #[error("IEEE 1609.2 protocol version {0}")]
    Version(u8),
    /// Unsecured, encrypted or other content: not signedData.
    #[error("content {0:#04x} is not signedData")]
    NotSigned(u8),
    /// Malformed or unsupported structure.
    #[error(transparent)]
    Parse(#[from] ParseError),
}

const SHA256: u8 = 0x00;
const PAYLOAD_UNSECURED: [u8; 3] = [0x40, 0x03, 0x80];

/// Parses a signed SPDU that fills `buf` exactly.
pub fn parse_signed(buf: &[u8]) -> Result<SignedSpdu<'_>, FormError> {
    let (&version, rest) = buf
        .split_first()
        .ok_or_else(|| ParseError::malformed("Ieee1609Dot2Data", "empty"))?;
    if version != 3 {
        return Err(FormError::Version(version));
    }
    let (&content, rest) = rest
        .split_first()
        .ok_or_else(|| ParseError::malformed("Ieee1609Dot2Data", "truncated"))?;
    if content != 0x81 {
        return Err(FormError::NotSigned(content));
    }
    let (&hash_id, tbs_start) = rest
        .split_first()
        .ok_or_else(|| ParseError::malformed("SignedData", "truncated"))?;
    if hash_id != SHA256 {
        return Err(ParseError::Unsupported("hash algorithm other than sha256").into());
    }
    if !tbs_start.starts_with(&PAYLOAD_UNSECURED) {
        return Err(ParseError::Unsupported("payload other than embedded unsecured data").into());
    }
    let (payload, rest) = take::<SignedDataPayload>(tbs_start, "SignedDataPayload")?;
    let payload_len = match payload.data.map(|d| d.content) {
        Some(Ieee1609Dot2Content::UnsecuredData(octets)) => octets.0.len(),
        _ => return Err(ParseError::Unsupported("payload other than unsecured data").into()),
    };
    let payload_end = buf.len() - rest.len();
    let payload = &buf[payload_end - payload_len..payload_end];
    if rest.first().is_some_and(|p| p & 0x80 != 0) {
        return Err(ParseError::Unsupported("headerInfo extensions").into());
    }
    let (header, rest) = take::<HeaderInfo>(rest, "headerInfo")?;
    let tbs_data = &tbs_start[..tbs_start.len() - rest.len()];
    let (&signer_tag, rest) = rest
        .split_first()
        .ok_or_else(|| ParseError::malformed("signer", "truncated"))?;
    let (signer, rest) = match signer_tag {
        0x80 => {
            let (digest, rest) = split(rest, 8, "signer digest")?;
            (
                SignerRef::Digest(digest.try_into().expect("8 octets")),
                rest,
            )
        }
        0x81 => {
            let Some(rest) = rest.strip_prefix(&[0x01, 0x01]) else {
                return Err(ParseError::Unsupported("signer other than one certificate").into());
            };
            let after = check_certificate(rest)?;
            let bytes = &rest[..rest.len() - after.len()];
            let certificate = Box::new(crate::cert::decode_certificate(bytes)?);
            (SignerRef::Certificate { certificate, bytes }, after)
        }
        _ => return Err(ParseError::Unsupported("signer kind").into()),
    };
    let (signature, rest) = take::<Signature>(rest, "signature")?;
    if !rest.is_empty() {
        return Err(ParseError::malformed(
            "Ieee1609Dot2Data",
            format!("{} trailing octet(s)", rest.len()),
        )
        .into());
    }
    let Signature::EcdsaNistP256(signature) = signature else {
        return Err(ParseError::Unsupported("signature other than ecdsaNistP256").into());
    };
    Ok(SignedSpdu {
        payload,
        tbs_data,
        header,
        signer,
        signature,
    })
}

/// Decodes any `Ieee1609Dot2Data` that this crate's guard accepts, and that
/// fills `buf` exactly, into the full rasn structure (e.g. to re-encode it,
/// or to show it). Unsecured data and signed data in the profile of
/// [`parse_signed`] are accepted; anything else is refused before rasn
/// decodes it. Trailing octets, and octets hidden in an extension's open
/// type, are refused: what decodes re-encodes to `buf`.
pub fn decode_spdu(buf: &[u8]) -> Result<Ieee1609Dot2Data, FormError> {
    match buf.get(..2) {
        Some([3, 0x80]) => {}
        Some([3, 0x81]) => {
            check_signed_skeleton(buf)?;
        }
        Some([3, other]) => return Err(FormError::NotSigned(*other)),
        Some([v, _]) => return Err(FormError::Version(*v)),
        _ => return Err(ParseError::malformed("Ieee1609Dot2Data", "truncated").into()),
    }
    let (data, rest) = take::<Ieee1609Dot2Data>(buf, "Ieee1609Dot2Data")?;
    if !rest.is_empty() {
        return Err(ParseError::malformed(
            "Ieee1609Dot2Data",
            format!("{} trailing octet(s)", rest.len()),
        )
        .into());
    }
    // rasn reads an extension's open type without checking that its value
    // fills it (see `decode_certificate`): only the canonical octets pass.
    match rasn::coer::encode(&data) {
        Ok(again) if again == buf => Ok(data),
        _ => {
            Err(ParseError::malformed("Ieee1609Dot2Data", "not the canonical COER encoding").into())
        }
    }
}

/// Like [`parse_signed`], but lets other hash algorithms and signature
/// forms through: the skeleton is what the guard is for.
fn check_signed_skeleton(buf: &[u8]) -> Result<(), FormError> {
    let rest = &buf[2..];
    let (_, rest) = take::<HashAlgorithm>(rest, "hashId")?;
    if !rest.starts_with(&PAYLOAD_UNSECURED) {
        return Err(ParseError::Unsupported("payload other than embedded unsecured data").into());
    }
    let (_, rest) = take::<SignedDataPayload>(rest, "SignedDataPayload")?;
    if rest.first().is_some_and(|p| p & 0x80 != 0) {
        return Err(ParseError::Unsupported("headerInfo extensions").into());
    }
    let (_, rest) = take::<HeaderInfo>(rest, "headerInfo")?;
    let rest = match rest.first() {
        Some(0x80) => split(&rest[1..], 8, "signer digest")?.1,
        Some(0x81) => match rest[1..].strip_prefix(&[0x01, 0x01]) {
            Some(cert) => check_certificate(cert)?,
            None => return Err(ParseError::Unsupported("signer other than one certificate").into()),
        },
        _ => return Err(ParseError::Unsupported("signer kind").into()),
    };
    take::<Signature>(rest, "signature")?;
    Ok(())
}

/// Encodes an `Ieee1609Dot2Data` as COER.
pub fn encode_spdu(data: &Ieee1609Dot2Data) -> Result<Vec<u8>, ParseError> {
    rasn::coer::encode(data).map_err(|e| ParseError::malformed("Ieee1609Dot2Data", e.to_string()))
}
