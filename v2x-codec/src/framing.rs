//! A whole WSM as DSRC sends it: a MessageFrame in IEEE 1609.2 data
//! ([`crate::dot2`]) in a WSMP v3 WSM ([`crate::wsmp`]). The one module
//! that knows both layers; neither knows it, nor the other.

use crate::dot2::{self, Dot2Content, Dot2Error};
use crate::wsmp::{Wsm, WsmRepr, WsmpError};

/// Why a WSM with 1609.2 inside did not parse (or could not be emitted):
/// the layer that refused it, and that layer's reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FramingError {
    /// The WSMP header or the WSM's length.
    #[error(transparent)]
    Wsmp(#[from] WsmpError),
    /// The `Ieee1609Dot2Data` inside.
    #[error(transparent)]
    Dot2(#[from] Dot2Error),
}

impl FramingError {
    /// A short, stable name for counters: the layer error's kind
    /// (`truncated`, `wsmp_version`, `dot2_signed_opaque`, ...), which
    /// receivers count as `framing_<kind>`.
    pub fn kind(&self) -> &'static str {
        match self {
            FramingError::Wsmp(e) => e.kind(),
            FramingError::Dot2(e) => e.kind(),
        }
    }
}

/// Wraps a MessageFrame in unsecured 1609.2 data and a WSM with `header`'s
/// PSID and options (its `payload_len` is ignored).
pub fn wrap_wsm(frame: &[u8], header: &WsmRepr, out: &mut Vec<u8>) -> Result<(), FramingError> {
    let header = WsmRepr {
        payload_len: dot2::unsecured_len(frame.len()),
        ..*header
    };
    let start = out.len();
    if let Err(e) = header.emit_header(out) {
        out.truncate(start);
        return Err(e.into());
    }
    dot2::emit_unsecured(frame, out);
    Ok(())
}

/// Wraps an already encoded `Ieee1609Dot2Data` (a signed SPDU, say) in a
/// WSM with `header`'s PSID and options (its `payload_len` is ignored). The
/// octets are not checked: the signer produced them.
pub fn wrap_wsm_dot2(dot2: &[u8], header: &WsmRepr, out: &mut Vec<u8>) -> Result<(), FramingError> {
    let header = WsmRepr {
        payload_len: dot2.len(),
        ..*header
    };
    let start = out.len();
    if let Err(e) = header.emit_header(out) {
        out.truncate(start);
        return Err(e.into());
    }
    out.extend_from_slice(dot2);
    Ok(())
}

/// A WSM unwrapped down to the MessageFrame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unwrapped<'a> {
    /// The WSMP header.
    pub wsmp: WsmRepr,
    /// The whole `Ieee1609Dot2Data` (the WSM data), for a verifier.
    pub dot2: &'a [u8],
    /// The 1609.2 content, with the frame.
    pub content: Dot2Content<'a>,
}

/// Parses WSMP and 1609.2 down to the MessageFrame octets.
pub fn unwrap_wsm(buf: &[u8]) -> Result<Unwrapped<'_>, FramingError> {
    let wsm = Wsm::new_checked(buf)?;
    let wsmp = *wsm.repr();
    let start = wsm.header_len();
    let data = &buf[start..start + wsmp.payload_len];
    let content = dot2::parse(data)?;
    Ok(Unwrapped {
        wsmp,
        dot2: data,
        content,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dot2::Security;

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
        assert_eq!(u.wsmp.payload_len, 7);
        assert_eq!(u.content, Dot2Content::Unsecured(&frame));
        assert_eq!(u.content.security(), Security::Unsecured);
    }

    #[test]
    fn wrap_appends_and_leaves_the_buffer_alone_on_error() {
        let mut out = vec![0xEE];
        wrap_wsm(&[1, 2], &WsmRepr::new(0x20, 0), &mut out).unwrap();
        assert_eq!(out, [0xEE, 0x03, 0x00, 0x20, 0x05, 0x03, 0x80, 0x02, 1, 2]);
        let mut out = vec![0xEE];
        let err = wrap_wsm(&[1, 2], &WsmRepr::new(u32::MAX, 0), &mut out).unwrap_err();
        assert_eq!(err, FramingError::Wsmp(WsmpError::PsidOutOfRange(u32::MAX)));
        assert_eq!(out, [0xEE]);
        // WSM data beyond 1609.3's two-octet length.
        let err = wrap_wsm(&[0; 0x4000], &WsmRepr::new(0x20, 0), &mut out).unwrap_err();
        assert_eq!(err.kind(), "length");
        assert_eq!(out, [0xEE]);
    }

    /// The names receivers count as `framing_<kind>` (metrics.json keys):
    /// one case per variant of both layers, each name as it was when both
    /// layers shared one error type.
    #[test]
    fn kinds_keep_their_names() {
        let cases: [(FramingError, &str); 20] = [
            (WsmpError::Truncated("WSM data").into(), "truncated"),
            (
                WsmpError::TrailingBytes {
                    what: "WSM",
                    count: 1,
                }
                .into(),
                "trailing_bytes",
            ),
            (WsmpError::UnsupportedVersion(2).into(), "wsmp_version"),
            (WsmpError::UnsupportedSubtype(1).into(), "wsmp_subtype"),
            (WsmpError::UnsupportedTpid(1).into(), "wsmp_tpid"),
            (WsmpError::InvalidPsidEncoding(0xF0).into(), "psid"),
            (WsmpError::PsidOutOfRange(u32::MAX).into(), "psid"),
            (WsmpError::InvalidLengthEncoding(0xC0).into(), "length"),
            (WsmpError::LengthOutOfRange(0x4000).into(), "length"),
            (
                WsmpError::BadWaveElement { id: 15, len: 2 }.into(),
                "wave_element",
            ),
            (Dot2Error::Truncated("unsecuredData").into(), "truncated"),
            (
                Dot2Error::TrailingBytes {
                    what: "Ieee1609Dot2Data",
                    count: 1,
                }
                .into(),
                "trailing_bytes",
            ),
            (Dot2Error::UnsupportedVersion(2).into(), "dot2_version"),
            (Dot2Error::UnknownContent(0x85).into(), "dot2_content"),
            (Dot2Error::InvalidOerLength.into(), "length"),
            (Dot2Error::SignedWithoutPayload.into(), "dot2_signed_opaque"),
            (Dot2Error::Encrypted.into(), "dot2_encrypted"),
            (
                Dot2Error::Malformed {
                    what: "SignedData",
                    detail: String::new(),
                }
                .into(),
                "dot2_malformed",
            ),
            (WsmpError::Truncated("WSMP PSID").into(), "truncated"),
            (Dot2Error::Truncated("OER length").into(), "truncated"),
        ];
        for (err, kind) in cases {
            assert_eq!(err.kind(), kind, "{err:?}");
            assert!(!err.to_string().is_empty());
        }
    }

    #[test]
    fn each_layer_reports_its_own_errors() {
        // WSMP refuses the header: version 2.
        assert_eq!(
            unwrap_wsm(&[0x02, 0x00, 0x20, 0x00]),
            Err(FramingError::Wsmp(WsmpError::UnsupportedVersion(2)))
        );
        // A good WSM whose data is 1609.2 version 2.
        assert_eq!(
            unwrap_wsm(&[0x03, 0x00, 0x20, 0x03, 0x02, 0x80, 0x00]),
            Err(FramingError::Dot2(Dot2Error::UnsupportedVersion(2)))
        );
        // A WSM whose data is a strict prefix of unsecured data.
        let err = unwrap_wsm(&[0x03, 0x00, 0x20, 0x03, 0x03, 0x80, 0x05]).unwrap_err();
        assert_eq!(
            err,
            FramingError::Dot2(Dot2Error::Truncated("unsecuredData"))
        );
        assert_eq!(err.kind(), "truncated");
    }
}
