//! IEEE 1609.2 `Ieee1609Dot2Data`, canonical OER, through the `rasn-its`
//! types and rasn's COER codec.
//!
//! ```text
//! Ieee1609Dot2Data ::= SEQUENCE { protocolVersion Uint8 (3), content Ieee1609Dot2Content }
//! Ieee1609Dot2Content ::= CHOICE { unsecuredData [0] Opaque, signedData [1] SignedData,
//!                                  encryptedData [2] ..., signedCertificateRequest [3] ..., ... }
//! ```
//!
//! In COER the version is one octet (`03`), the CHOICE tag one octet
//! (`80` + index), and `Opaque` an OCTET STRING with a length determinant
//! (short form below 128, else `8n` and n big-endian octets). So unsecured
//! data is `03 80 <len> <frame>`.
//!
//! Signed data (`03 81 ...`) is recognised; when its payload is the usual
//! embedded unsecured data (`03 81 <hashId> 40 03 80 <len> <frame>
//! <headerInfo, signer, signature>`) the inner frame is made available,
//! marked as not verified. rasn decodes the SPDU up to and including that
//! frame; the rest (headerInfo, signer, signature) is handed on undecoded,
//! for the verifier.
//!
//! Hostile input: rasn's COER decoder checks an OCTET STRING's declared
//! length against the input before it copies, but it reserves a SEQUENCE
//! OF's declared quantity up front (`Vec::with_capacity`), so a few octets
//! can ask for any amount of memory. [`parse`] therefore looks at the
//! version and the CHOICE tag first, and, for signed data, at the payload's
//! presence bits and inner tag, and hands rasn only structures that contain
//! no SEQUENCE OF: unsecured data, the hash algorithm, and a
//! `SignedDataPayload` that holds unsecured data. The headerInfo, signer
//! (certificates are SEQUENCE OFs) and signature are not decoded here.
//!
//! This layer knows nothing of WSMP: [`crate::framing`] puts it inside a WSM.

use rasn::error::{CodecDecodeError, CoerDecodeErrorKind, DecodeErrorKind};
use rasn::types::OctetString;
use rasn_its::ieee1609dot2::base_types::{HashAlgorithm, Opaque};
use rasn_its::ieee1609dot2::{Ieee1609Dot2Content, Ieee1609Dot2Data, SignedDataPayload};

/// 1609.2 protocol version.
pub const PROTOCOL_VERSION: u8 = 3;
const TAG_UNSECURED: u8 = 0x80;
const TAG_SIGNED: u8 = 0x81;
const TAG_ENCRYPTED: u8 = 0x82;
/// What follows the hash algorithm in the signed data this layer reads: the
/// `SignedDataPayload` preamble (data present, no extDataHash, no
/// extensions), then an unsecured `Ieee1609Dot2Data`'s version and tag.
const SIGNED_PAYLOAD_UNSECURED: [u8; 3] = [0x40, PROTOCOL_VERSION, TAG_UNSECURED];

/// Why an `Ieee1609Dot2Data` did not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Dot2Error {
    /// The buffer ended inside the named part.
    #[error("truncated {0}")]
    Truncated(&'static str),
    /// Octets after the end of the named structure.
    #[error("{count} trailing byte(s) after the {what}")]
    TrailingBytes {
        /// The structure.
        what: &'static str,
        /// How many.
        count: usize,
    },
    /// A 1609.2 protocol version other than 3.
    #[error("unsupported IEEE 1609.2 protocol version {0}")]
    UnsupportedVersion(u8),
    /// A content CHOICE this codec does not know.
    #[error("unknown IEEE 1609.2 content tag {0:#04x}")]
    UnknownContent(u8),
    /// An OER length determinant that is malformed, not canonical, or beyond
    /// what a `usize` holds.
    #[error("invalid OER length determinant")]
    InvalidOerLength,
    /// Signed data: recognised, but the frame inside is not available.
    #[error("IEEE 1609.2 signed data whose payload is not embedded unsecured data")]
    SignedWithoutPayload,
    /// Encrypted data: recognised, cannot be read without keys.
    #[error("IEEE 1609.2 encrypted data")]
    Encrypted,
    /// Anything else rasn's COER decoder refused (e.g. a hash algorithm
    /// this version of 1609.2 does not define).
    #[error("malformed {what}: {detail}")]
    Malformed {
        /// The structure being decoded.
        what: &'static str,
        /// The decoder's description.
        detail: String,
    },
}

impl Dot2Error {
    /// A short, stable name for counters (receivers prefix it, e.g.
    /// `framing_dot2_version`).
    pub fn kind(&self) -> &'static str {
        match self {
            Dot2Error::Truncated(_) => "truncated",
            Dot2Error::TrailingBytes { .. } => "trailing_bytes",
            Dot2Error::UnsupportedVersion(_) => "dot2_version",
            Dot2Error::UnknownContent(_) => "dot2_content",
            Dot2Error::InvalidOerLength => "length",
            Dot2Error::SignedWithoutPayload => "dot2_signed_opaque",
            Dot2Error::Encrypted => "dot2_encrypted",
            Dot2Error::Malformed { .. } => "dot2_malformed",
        }
    }

    /// Maps a rasn COER error met while decoding `what`: running out of
    /// input inside a length determinant is a truncated `OER length`,
    /// elsewhere a truncated `what`.
    fn from_rasn(what: &'static str, error: &rasn::error::DecodeError) -> Self {
        let mut kind: &DecodeErrorKind = &error.kind;
        while let DecodeErrorKind::FieldError { nested, .. } = kind {
            kind = &nested.kind;
        }
        match kind {
            DecodeErrorKind::Incomplete { .. } | DecodeErrorKind::Eof => Dot2Error::Truncated(what),
            // The OER decoder's "Unexpected end of data when parsing ...":
            // an octet missing from a length determinant (in unsecured data,
            // whose version and tag `parse` has seen, nothing else is read
            // octet by octet), or from the field `what` names.
            DecodeErrorKind::Parser { msg } if msg.starts_with("Unexpected end of data") => {
                Dot2Error::Truncated(if msg.contains("length") || what == "unsecuredData" {
                    "OER length"
                } else {
                    what
                })
            }
            DecodeErrorKind::ZeroLengthOfLength
            | DecodeErrorKind::IntegerOverflow { .. }
            | DecodeErrorKind::IntegerTypeConversionFailed { .. }
            | DecodeErrorKind::CodecSpecific {
                inner: CodecDecodeError::Coer(CoerDecodeErrorKind::NotValidCanonicalEncoding { .. }),
            } => Dot2Error::InvalidOerLength,
            other => Dot2Error::Malformed {
                what,
                detail: other.to_string(),
            },
        }
    }
}

/// How an `Ieee1609Dot2Data` was secured, as far as this layer can tell.
/// Serialized (and printed) under the names receivers report:
/// `"unsecured"`, `"signed-unverified"`, `"signed"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Security {
    /// `unsecuredData`.
    Unsecured,
    /// `signedData` whose signature has not been verified.
    SignedUnverified,
    /// `signedData` that a verifier above this layer accepted (this layer
    /// never says so by itself).
    Signed,
}

impl Security {
    /// The stable name: `"unsecured"`, `"signed-unverified"` or `"signed"`.
    pub const fn name(self) -> &'static str {
        match self {
            Security::Unsecured => "unsecured",
            Security::SignedUnverified => "signed-unverified",
            Security::Signed => "signed",
        }
    }
}

impl std::fmt::Display for Security {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What an `Ieee1609Dot2Data` holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dot2Content<'a> {
    /// `unsecuredData`: the MessageFrame octets.
    Unsecured(&'a [u8]),
    /// `signedData` with embedded unsecured data. The signature is not
    /// verified: `payload` must be treated as unauthenticated.
    SignedUnverified {
        /// HashAlgorithm octet (0 sha256, 1 sha384, 2 sm3).
        hash_algorithm: u8,
        /// The embedded MessageFrame octets.
        payload: &'a [u8],
        /// headerInfo, signer and signature, undecoded.
        trailer: &'a [u8],
    },
}

impl<'a> Dot2Content<'a> {
    /// The MessageFrame octets, whatever the security.
    pub fn payload(&self) -> &'a [u8] {
        match self {
            Dot2Content::Unsecured(p) => p,
            Dot2Content::SignedUnverified { payload, .. } => payload,
        }
    }

    /// How the frame was secured.
    pub fn security(&self) -> Security {
        match self {
            Dot2Content::Unsecured(_) => Security::Unsecured,
            Dot2Content::SignedUnverified { .. } => Security::SignedUnverified,
        }
    }
}

/// The `unsecuredData` octets of a decoded `Ieee1609Dot2Data`, if that is
/// what it holds.
fn unsecured(data: &Ieee1609Dot2Data) -> Option<&OctetString> {
    match &data.content {
        Ieee1609Dot2Content::UnsecuredData(Opaque(octets)) => Some(octets),
        _ => None,
    }
}

/// The `len` octets of `buf` that end where `rest` (a suffix of `buf`)
/// begins: where rasn found the OCTET STRING it decoded last.
fn last_octets<'a>(buf: &'a [u8], rest: &[u8], len: usize) -> Result<&'a [u8], Dot2Error> {
    let end = buf.len() - rest.len();
    end.checked_sub(len)
        .and_then(|start| buf.get(start..end))
        .ok_or(Dot2Error::Malformed {
            what: "Ieee1609Dot2Data",
            detail: "decoded octets outside the input".into(),
        })
}

/// Parses an `Ieee1609Dot2Data` that must fill `buf` exactly.
pub fn parse(buf: &[u8]) -> Result<Dot2Content<'_>, Dot2Error> {
    let version = *buf
        .first()
        .ok_or(Dot2Error::Truncated("Ieee1609Dot2Data"))?;
    if version != PROTOCOL_VERSION {
        return Err(Dot2Error::UnsupportedVersion(version));
    }
    let tag = *buf
        .get(1)
        .ok_or(Dot2Error::Truncated("Ieee1609Dot2Content"))?;
    match tag {
        TAG_UNSECURED => {
            let (data, rest) = rasn::coer::decode_with_remainder::<Ieee1609Dot2Data>(buf)
                .map_err(|e| Dot2Error::from_rasn("unsecuredData", &e))?;
            if !rest.is_empty() {
                return Err(Dot2Error::TrailingBytes {
                    what: "Ieee1609Dot2Data",
                    count: rest.len(),
                });
            }
            let len = unsecured(&data).map_or(0, |octets| octets.len());
            Ok(Dot2Content::Unsecured(last_octets(buf, rest, len)?))
        }
        TAG_SIGNED => parse_signed(buf),
        TAG_ENCRYPTED => Err(Dot2Error::Encrypted),
        other => Err(Dot2Error::UnknownContent(other)),
    }
}

/// `buf` is `03 81 ...`: SignedData is hashId, then ToBeSignedData (no
/// preamble) whose first component is the SignedDataPayload.
fn parse_signed(buf: &[u8]) -> Result<Dot2Content<'_>, Dot2Error> {
    let (hash_id, rest) = rasn::coer::decode_with_remainder::<HashAlgorithm>(&buf[2..])
        .map_err(|e| Dot2Error::from_rasn("SignedData", &e))?;
    let hash_algorithm = match hash_id {
        HashAlgorithm::Sha256 => 0,
        HashAlgorithm::Sha384 => 1,
        HashAlgorithm::Sm3 => 2,
        other => {
            return Err(Dot2Error::Malformed {
                what: "SignedData",
                detail: format!("hash algorithm {other:?}"),
            })
        }
    };
    // The guard (module doc): rasn gets the payload only if it is unsecured
    // data, so that nothing it decodes holds a SEQUENCE OF.
    if !rest.starts_with(&SIGNED_PAYLOAD_UNSECURED) {
        return Err(if SIGNED_PAYLOAD_UNSECURED.starts_with(rest) {
            Dot2Error::Truncated("SignedData")
        } else {
            Dot2Error::SignedWithoutPayload
        });
    }
    let (payload, trailer) = rasn::coer::decode_with_remainder::<SignedDataPayload>(rest)
        .map_err(|e| Dot2Error::from_rasn("unsecuredData", &e))?;
    let len = payload
        .data
        .as_ref()
        .and_then(unsecured)
        .ok_or(Dot2Error::SignedWithoutPayload)?
        .len();
    Ok(Dot2Content::SignedUnverified {
        hash_algorithm,
        payload: last_octets(buf, trailer, len)?,
        trailer,
    })
}

/// Appends `03 80 <len> <frame>`, encoded by rasn.
pub fn emit_unsecured(frame: &[u8], out: &mut Vec<u8>) {
    let data = Ieee1609Dot2Data {
        protocol_version: PROTOCOL_VERSION,
        content: Ieee1609Dot2Content::UnsecuredData(Opaque(OctetString::from(frame))),
    };
    // The version is the constant its constraint allows and Opaque has no
    // size constraint: COER has an encoding for every frame.
    rasn::coer::encode_buf(&data, out).expect("unsecured Ieee1609Dot2Data always encodes");
}

/// Length of `03 80 <len> <frame>` for a frame of `frame_len` octets.
pub fn unsecured_len(frame_len: usize) -> usize {
    let len_len = if frame_len < 0x80 {
        1
    } else {
        1 + (usize::BITS - frame_len.leading_zeros()).div_ceil(8) as usize
    };
    2 + len_len + frame_len
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `03 81 00 40 03 80 02 AB CD`, then a headerInfo (psid 0x20 and a
    /// generationTime), a digest signer and an ecdsaNistP256 signature: the
    /// wire layout deployed equipment sends.
    fn signed_example() -> Vec<u8> {
        let mut buf = vec![0x03, 0x81, 0x00, 0x40, 0x03, 0x80, 0x02, 0xAB, 0xCD];
        buf.extend_from_slice(&[0x40, 0x01, 0x20, 0, 0, 0, 0, 0, 0, 0, 1]);
        buf.push(0x80);
        buf.extend_from_slice(&[0x11; 8]);
        buf.extend_from_slice(&[0x80, 0x80]);
        buf.extend_from_slice(&[0x22; 64]);
        buf
    }

    #[test]
    fn unsecured_exact_bytes() {
        let mut out = vec![0xEE];
        emit_unsecured(&[0x00, 0x14, 0x00], &mut out);
        assert_eq!(out, [0xEE, 0x03, 0x80, 0x03, 0x00, 0x14, 0x00], "appends");
        assert_eq!(
            parse(&out[1..]).unwrap(),
            Dot2Content::Unsecured(&[0x00, 0x14, 0x00])
        );
        assert_eq!(unsecured_len(3), out.len() - 1);
        let mut empty = Vec::new();
        emit_unsecured(&[], &mut empty);
        assert_eq!(empty, [0x03, 0x80, 0x00]);
        assert_eq!(parse(&empty).unwrap(), Dot2Content::Unsecured(&[]));
    }

    #[test]
    fn long_form_lengths() {
        for (len, determinant) in [
            (200, &[0x81, 200][..]),
            (0x100, &[0x82, 0x01, 0x00][..]),
            (0x1_0000, &[0x83, 0x01, 0x00, 0x00][..]),
        ] {
            let frame = vec![0x5A; len];
            let mut out = Vec::new();
            emit_unsecured(&frame, &mut out);
            assert_eq!(out[..2], [0x03, 0x80]);
            assert_eq!(&out[2..2 + determinant.len()], determinant, "{len}");
            assert_eq!(unsecured_len(len), out.len());
            assert_eq!(parse(&out).unwrap().payload(), &frame[..]);
        }
    }

    #[test]
    fn signed_is_recognised_and_the_frame_extracted() {
        let buf = signed_example();
        // rasn-its decodes the whole SPDU: the example is well formed.
        let full: Ieee1609Dot2Data = rasn::coer::decode(&buf).unwrap();
        assert!(matches!(full.content, Ieee1609Dot2Content::SignedData(_)));
        let content = parse(&buf).unwrap();
        assert_eq!(content.security(), Security::SignedUnverified);
        assert_eq!(content.payload(), [0xAB, 0xCD]);
        match content {
            Dot2Content::SignedUnverified {
                hash_algorithm,
                trailer,
                ..
            } => {
                assert_eq!(hash_algorithm, 0);
                assert_eq!(trailer, &buf[9..]);
            }
            other => panic!("{other:?}"),
        }
        // sha384 is an extension value of HashAlgorithm.
        let mut sha384 = buf.clone();
        sha384[2] = 0x01;
        assert!(matches!(
            parse(&sha384),
            Ok(Dot2Content::SignedUnverified {
                hash_algorithm: 1,
                ..
            })
        ));
    }

    #[test]
    fn signed_without_embedded_unsecured_data_is_opaque() {
        let buf = signed_example();
        // extDataHash instead of data; data plus extDataHash; an extension.
        for preamble in [0x20, 0x60, 0xC0] {
            let mut other = buf.clone();
            other[3] = preamble;
            assert_eq!(parse(&other), Err(Dot2Error::SignedWithoutPayload));
        }
        // Data that is itself signed (or encrypted) is not decoded.
        for tag in [TAG_SIGNED, TAG_ENCRYPTED] {
            let mut nested = buf.clone();
            nested[5] = tag;
            assert_eq!(parse(&nested), Err(Dot2Error::SignedWithoutPayload));
        }
        let mut unknown_hash = buf.clone();
        unknown_hash[2] = 0x05;
        assert_eq!(parse(&unknown_hash).unwrap_err().kind(), "dot2_malformed");
    }

    #[test]
    fn every_truncation_up_to_the_frame_is_a_truncation() {
        let buf = signed_example();
        let frame_end = 9;
        for len in 0..frame_end {
            let err = parse(&buf[..len]).unwrap_err();
            assert_eq!(err.kind(), "truncated", "prefix {len}: {err:?}");
        }
        // The trailer is the verifier's: a cut inside it still yields the
        // (unverified) frame.
        let content = parse(&buf[..frame_end + 3]).unwrap();
        assert_eq!(content.payload(), [0xAB, 0xCD]);
        let mut unsecured = Vec::new();
        emit_unsecured(&[0x5A; 300], &mut unsecured);
        for len in 0..unsecured.len() {
            let err = parse(&unsecured[..len]).unwrap_err();
            assert_eq!(err.kind(), "truncated", "prefix {len}: {err:?}");
        }
    }

    #[test]
    fn bad_dot2_is_typed() {
        assert_eq!(
            parse(&[0x02, 0x80, 0x00]),
            Err(Dot2Error::UnsupportedVersion(2))
        );
        assert_eq!(
            parse(&[0x03, 0x85, 0x00]),
            Err(Dot2Error::UnknownContent(0x85))
        );
        assert_eq!(
            parse(&[0x03, 0x83, 0x00]),
            Err(Dot2Error::UnknownContent(0x83))
        );
        assert_eq!(parse(&[0x03, 0x82, 0x00]), Err(Dot2Error::Encrypted));
        assert_eq!(
            parse(&[0x03, 0x80]),
            Err(Dot2Error::Truncated("OER length"))
        );
        assert_eq!(
            parse(&[0x03, 0x80, 0x82, 0x01]),
            Err(Dot2Error::Truncated("OER length"))
        );
        assert_eq!(
            parse(&[0x03, 0x80, 0x05, 0x00]),
            Err(Dot2Error::Truncated("unsecuredData"))
        );
        // Declared lengths far beyond the input: 4 GiB, 2^64 - 1.
        assert_eq!(
            parse(&[0x03, 0x80, 0x84, 0xFF, 0xFF, 0xFF, 0xFF]),
            Err(Dot2Error::Truncated("unsecuredData"))
        );
        let mut huge = vec![0x03, 0x80, 0x88];
        huge.extend_from_slice(&[0xFF; 8]);
        assert_eq!(parse(&huge), Err(Dot2Error::Truncated("unsecuredData")));
        // COER: a length of length of zero, a long form for a short length,
        // a leading zero octet, more octets than a usize.
        for bad in [
            &[0x03, 0x80, 0x80][..],
            &[0x03, 0x80, 0x81, 0x05, 0, 0, 0, 0, 0][..],
            &[0x03, 0x80, 0x82, 0x00, 0x80][..],
            &[0x03, 0x80, 0x89, 1, 0, 0, 0, 0, 0, 0, 0, 0][..],
        ] {
            assert_eq!(parse(bad), Err(Dot2Error::InvalidOerLength), "{bad:02x?}");
        }
        assert!(matches!(
            parse(&[0x03, 0x80, 0x00, 0x00]),
            Err(Dot2Error::TrailingBytes { count: 1, .. })
        ));
    }

    #[test]
    fn security_names_are_stable() {
        for (security, name) in [
            (Security::Unsecured, "unsecured"),
            (Security::SignedUnverified, "signed-unverified"),
        ] {
            assert_eq!(security.name(), name);
            assert_eq!(security.to_string(), name);
            let json = serde_json::to_string(&security).unwrap();
            assert_eq!(json, format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<Security>(&json).unwrap(), security);
        }
    }
}
