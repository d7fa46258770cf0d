//! IEEE 1609.2 `Ieee1609Dot2Data` (canonical OER) around a MessageFrame.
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
//! Signed data (`03 81 ...`) is recognised and reported as such; when its
//! payload is the usual embedded unsecured data (`03 81 <hashId> 40 03 80
//! <len> <frame> <headerInfo, signer, signature>`) the inner frame is made
//! available, marked as not verified. Verification comes later.

/// 1609.2 protocol version.
pub const PROTOCOL_VERSION: u8 = 3;
const TAG_UNSECURED: u8 = 0x80;
const TAG_SIGNED: u8 = 0x81;
const TAG_ENCRYPTED: u8 = 0x82;

/// Why a WSMP or 1609.2 wrapper did not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FramingError {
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
    /// A WSMP version other than 3.
    #[error("unsupported WSMP version {0} (expected 3)")]
    UnsupportedWsmpVersion(u8),
    /// A WSMP subtype other than null networking.
    #[error("unsupported WSMP subtype {0} (expected 0, null networking)")]
    UnsupportedSubtype(u8),
    /// A TPID other than 0.
    #[error("unsupported WSMP TPID {0} (expected 0)")]
    UnsupportedTpid(u8),
    /// A first PSID octet `1111xxxx`.
    #[error("invalid p-encoded PSID first octet {0:#04x}")]
    InvalidPsidEncoding(u8),
    /// A PSID too large for p-encoding.
    #[error("PSID {0:#x} is beyond p-encoding's range")]
    PsidOutOfRange(u32),
    /// A length or count whose first octet is `11xxxxxx`.
    #[error("invalid 1609.3 length encoding, first octet {0:#04x}")]
    InvalidLengthEncoding(u8),
    /// A length beyond 1609.3's two-octet encoding.
    #[error("length {0} is beyond the 1609.3 length encoding")]
    LengthOutOfRange(usize),
    /// A known WAVE element with a length it cannot have.
    #[error("WAVE element {id} with length {len}")]
    BadWaveElement {
        /// Element id.
        id: u8,
        /// Its length.
        len: usize,
    },
    /// A 1609.2 protocol version other than 3.
    #[error("unsupported IEEE 1609.2 protocol version {0}")]
    UnsupportedDot2Version(u8),
    /// A content CHOICE this codec does not know.
    #[error("unknown IEEE 1609.2 content tag {0:#04x}")]
    UnknownContent(u8),
    /// An OER length determinant that is malformed or absurdly long.
    #[error("invalid OER length determinant")]
    InvalidOerLength,
    /// Signed data: recognised, but the frame inside is not available.
    #[error("IEEE 1609.2 signed data whose payload is not embedded unsecured data")]
    SignedWithoutPayload,
    /// Encrypted data: recognised, cannot be read without keys.
    #[error("IEEE 1609.2 encrypted data")]
    Encrypted,
}

impl FramingError {
    /// A short, stable name for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            FramingError::Truncated(_) => "truncated",
            FramingError::TrailingBytes { .. } => "trailing_bytes",
            FramingError::UnsupportedWsmpVersion(_) => "wsmp_version",
            FramingError::UnsupportedSubtype(_) => "wsmp_subtype",
            FramingError::UnsupportedTpid(_) => "wsmp_tpid",
            FramingError::InvalidPsidEncoding(_) | FramingError::PsidOutOfRange(_) => "psid",
            FramingError::InvalidLengthEncoding(_)
            | FramingError::LengthOutOfRange(_)
            | FramingError::InvalidOerLength => "length",
            FramingError::BadWaveElement { .. } => "wave_element",
            FramingError::UnsupportedDot2Version(_) => "dot2_version",
            FramingError::UnknownContent(_) => "dot2_content",
            FramingError::SignedWithoutPayload => "dot2_signed_opaque",
            FramingError::Encrypted => "dot2_encrypted",
        }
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
        /// headerInfo, signer and signature, unparsed.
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

    /// `"unsecured"` or `"signed-unverified"`.
    pub fn security(&self) -> &'static str {
        match self {
            Dot2Content::Unsecured(_) => "unsecured",
            Dot2Content::SignedUnverified { .. } => "signed-unverified",
        }
    }
}

/// Parses an OER length determinant: returns the length and the octets it
/// took. Lengths are capped at 2^32 - 1 (no datagram is longer).
fn parse_oer_length(buf: &[u8]) -> Result<(usize, usize), FramingError> {
    let first = *buf.first().ok_or(FramingError::Truncated("OER length"))?;
    if first & 0x80 == 0 {
        return Ok((usize::from(first), 1));
    }
    let n = usize::from(first & 0x7F);
    if n == 0 || n > 4 {
        return Err(FramingError::InvalidOerLength);
    }
    let bytes = buf
        .get(1..1 + n)
        .ok_or(FramingError::Truncated("OER length"))?;
    let len = bytes
        .iter()
        .fold(0usize, |acc, b| acc << 8 | usize::from(*b));
    Ok((len, 1 + n))
}

fn emit_oer_length(len: usize, out: &mut Vec<u8>) {
    if len < 0x80 {
        out.push(len as u8);
    } else {
        let bytes = (len as u64).to_be_bytes();
        let skip = bytes.iter().take_while(|b| **b == 0).count();
        out.push(0x80 | (8 - skip) as u8);
        out.extend_from_slice(&bytes[skip..]);
    }
}

/// Parses `03 80 <len> <payload>` from the start of `buf`, returning the
/// payload and the octets consumed.
fn parse_unsecured_prefix(buf: &[u8]) -> Result<Option<(&[u8], usize)>, FramingError> {
    if buf.len() < 2 || buf[0] != PROTOCOL_VERSION || buf[1] != TAG_UNSECURED {
        return Ok(None);
    }
    let (len, n) = parse_oer_length(&buf[2..])?;
    let start = 2 + n;
    let payload = buf
        .get(start..start.saturating_add(len))
        .ok_or(FramingError::Truncated("unsecuredData"))?;
    Ok(Some((payload, start + len)))
}

/// Parses an `Ieee1609Dot2Data` that must fill `buf` exactly.
pub fn parse(buf: &[u8]) -> Result<Dot2Content<'_>, FramingError> {
    let version = *buf
        .first()
        .ok_or(FramingError::Truncated("Ieee1609Dot2Data"))?;
    if version != PROTOCOL_VERSION {
        return Err(FramingError::UnsupportedDot2Version(version));
    }
    let tag = *buf
        .get(1)
        .ok_or(FramingError::Truncated("Ieee1609Dot2Content"))?;
    match tag {
        TAG_UNSECURED => {
            let (payload, used) =
                parse_unsecured_prefix(buf)?.ok_or(FramingError::Truncated("unsecuredData"))?;
            if used != buf.len() {
                return Err(FramingError::TrailingBytes {
                    what: "Ieee1609Dot2Data",
                    count: buf.len() - used,
                });
            }
            Ok(Dot2Content::Unsecured(payload))
        }
        TAG_SIGNED => {
            // SignedData: hashId, then ToBeSignedData whose SignedDataPayload
            // preamble 0x40 says "data present, no extDataHash, no extensions".
            let hash_algorithm = *buf.get(2).ok_or(FramingError::Truncated("SignedData"))?;
            let preamble = *buf.get(3).ok_or(FramingError::Truncated("SignedData"))?;
            if preamble != 0x40 {
                return Err(FramingError::SignedWithoutPayload);
            }
            let (payload, used) =
                parse_unsecured_prefix(&buf[4..])?.ok_or(FramingError::SignedWithoutPayload)?;
            Ok(Dot2Content::SignedUnverified {
                hash_algorithm,
                payload,
                trailer: &buf[4 + used..],
            })
        }
        TAG_ENCRYPTED => Err(FramingError::Encrypted),
        other => Err(FramingError::UnknownContent(other)),
    }
}

/// Appends `03 80 <len> <frame>`.
pub fn emit_unsecured(frame: &[u8], out: &mut Vec<u8>) {
    out.push(PROTOCOL_VERSION);
    out.push(TAG_UNSECURED);
    emit_oer_length(frame.len(), out);
    out.extend_from_slice(frame);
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

/// Wraps a MessageFrame in unsecured 1609.2 data and a WSM under `psid`.
pub fn wrap_wsm(
    frame: &[u8],
    header: &crate::wsmp::WsmRepr,
    out: &mut Vec<u8>,
) -> Result<(), FramingError> {
    let mut dot2 = Vec::with_capacity(unsecured_len(frame.len()));
    emit_unsecured(frame, &mut dot2);
    header.emit(&dot2, out)
}

/// A WSM unwrapped down to the MessageFrame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unwrapped<'a> {
    /// The WSMP header.
    pub wsmp: crate::wsmp::WsmRepr,
    /// The 1609.2 content, with the frame.
    pub content: Dot2Content<'a>,
}

/// Parses WSMP and 1609.2 down to the MessageFrame octets.
pub fn unwrap_wsm(buf: &[u8]) -> Result<Unwrapped<'_>, FramingError> {
    let wsm = crate::wsmp::Wsm::new_checked(buf)?;
    let wsmp = *wsm.repr();
    let start = wsm.header_len();
    let content = parse(&buf[start..start + wsmp.payload_len])?;
    Ok(Unwrapped { wsmp, content })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wsmp::WsmRepr;

    #[test]
    fn unsecured_exact_bytes() {
        let mut out = Vec::new();
        emit_unsecured(&[0x00, 0x14, 0x00], &mut out);
        assert_eq!(out, [0x03, 0x80, 0x03, 0x00, 0x14, 0x00]);
        assert_eq!(
            parse(&out).unwrap(),
            Dot2Content::Unsecured(&[0x00, 0x14, 0x00])
        );
        assert_eq!(unsecured_len(3), out.len());
    }

    #[test]
    fn long_form_length() {
        let frame = vec![0x5A; 200];
        let mut out = Vec::new();
        emit_unsecured(&frame, &mut out);
        assert_eq!(out[..4], [0x03, 0x80, 0x81, 200]);
        assert_eq!(unsecured_len(200), out.len());
        assert_eq!(parse(&out).unwrap().payload(), &frame[..]);
    }

    #[test]
    fn signed_is_recognised_not_garbage() {
        // 03 81 <sha256> 40 03 80 <len> <frame> <trailer...>
        let buf = [
            0x03, 0x81, 0x00, 0x40, 0x03, 0x80, 0x02, 0xAB, 0xCD, 0x40, 0x01, 0x20,
        ];
        let content = parse(&buf).unwrap();
        assert_eq!(content.security(), "signed-unverified");
        assert_eq!(content.payload(), [0xAB, 0xCD]);
        match content {
            Dot2Content::SignedUnverified {
                hash_algorithm,
                trailer,
                ..
            } => {
                assert_eq!(hash_algorithm, 0);
                assert_eq!(trailer, [0x40, 0x01, 0x20]);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            parse(&[0x03, 0x81, 0x00, 0x20]),
            Err(FramingError::SignedWithoutPayload)
        );
    }

    #[test]
    fn bad_dot2_is_typed() {
        assert_eq!(
            parse(&[0x02, 0x80, 0x00]),
            Err(FramingError::UnsupportedDot2Version(2))
        );
        assert_eq!(
            parse(&[0x03, 0x85, 0x00]),
            Err(FramingError::UnknownContent(0x85))
        );
        assert_eq!(parse(&[0x03, 0x82, 0x00]), Err(FramingError::Encrypted));
        assert_eq!(
            parse(&[0x03, 0x80, 0x05, 0x00]),
            Err(FramingError::Truncated("unsecuredData"))
        );
        assert_eq!(
            parse(&[0x03, 0x80, 0x85, 1, 1, 1, 1, 1]),
            Err(FramingError::InvalidOerLength)
        );
        assert_eq!(
            parse(&[0x03, 0x80, 0x84, 0xFF, 0xFF, 0xFF, 0xFF]),
            Err(FramingError::Truncated("unsecuredData"))
        );
        assert!(matches!(
            parse(&[0x03, 0x80, 0x00, 0x00]),
            Err(FramingError::TrailingBytes { count: 1, .. })
        ));
    }

    #[test]
    fn wsm_round_trip() {
        let frame = [0x00, 0x14, 0x01, 0x00];
        let mut out = Vec::new();
        wrap_wsm(&frame, &WsmRepr::new(0x20, 0), &mut out).unwrap();
        assert_eq!(
            out,
            [0x03, 0x00, 0x20, 0x07, 0x03, 0x80, 0x04, 0x00, 0x14, 0x01, 0x00]
        );
        let u = unwrap_wsm(&out).unwrap();
        assert_eq!(u.wsmp.psid, 0x20);
        assert_eq!(u.content, Dot2Content::Unsecured(&frame));
    }
}
