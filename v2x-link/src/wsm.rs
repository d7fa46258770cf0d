//! From a domain message to the bytes on the medium and back: MessageFrame
//! (UPER) in unsecured IEEE 1609.2 data in a WSM (WSMP v3) in a link frame.
//! Every way a received datagram can be refused is a [`DropReason`], which
//! nodes count by [`DropReason::kind`].

use std::collections::BTreeMap;

use v2x_codec::ieee1609dot2::{self, Dot2Content};
use v2x_codec::wsmp::{WsmRepr, WsmpOptions};
use v2x_codec::{ConversionError, DecodeError, EncodeError, FramingError, Message};

use crate::frame::{FrameError, LinkFrame, LinkFrameRepr};
use crate::types::TxMeta;

/// Why a received datagram was not used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DropReason {
    /// Not a link frame.
    #[error(transparent)]
    Link(#[from] FrameError),
    /// The WSMP or 1609.2 wrapper did not parse.
    #[error(transparent)]
    Framing(#[from] FramingError),
    /// The MessageFrame did not decode.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// Decoded, but with values that have no domain meaning.
    #[error(transparent)]
    Conversion(#[from] ConversionError),
    /// Older than its validity when it arrived.
    #[error("stale: {age_s:.3} s old, valid for {validity_s} s")]
    Stale {
        /// Age at arrival (s).
        age_s: f64,
        /// The message's validity (s).
        validity_s: f64,
    },
    /// Content that cannot be true (`what` names the check).
    #[error("implausible: {0}")]
    Implausible(&'static str),
    /// A copy of a message already accepted.
    #[error("duplicate")]
    Duplicate,
    /// A message type this node does not use.
    #[error("unexpected message type {0}")]
    Unexpected(&'static str),
}

impl DropReason {
    /// A short, stable name for counters: `link_bad_magic`, `wsmp_version`,
    /// `decode_truncated`, `stale`, `implausible_boq_behind_foq`, ...
    pub fn kind(&self) -> String {
        match self {
            DropReason::Link(e) => e.kind().to_string(),
            DropReason::Framing(e) => format!("framing_{}", e.kind()),
            DropReason::Decode(e) => format!("decode_{}", e.kind()),
            DropReason::Conversion(_) => "conversion".into(),
            DropReason::Stale { .. } => "stale".into(),
            DropReason::Implausible(what) => format!("implausible_{what}"),
            DropReason::Duplicate => "duplicate".into(),
            DropReason::Unexpected(_) => "unexpected_type".into(),
        }
    }
}

/// Counts by reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct DropCounts(pub BTreeMap<String, u64>);

impl DropCounts {
    /// Counts one drop.
    pub fn count(&mut self, reason: &DropReason) {
        *self.0.entry(reason.kind()).or_default() += 1;
    }

    /// Total drops.
    pub fn total(&self) -> u64 {
        self.0.values().sum()
    }

    /// `reason=n reason=n ...`, for summary lines.
    pub fn summary(&self) -> String {
        self.0
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Encodes `message` and wraps it down to a link frame, appended to `out`.
pub fn build_frame(
    meta: &TxMeta,
    psid: u32,
    message: &Message,
    out: &mut Vec<u8>,
) -> Result<(), EncodeError> {
    let frame = v2x_codec::encode(message)?;
    let header = WsmRepr {
        options: WsmpOptions {
            channel: Some(meta.channel),
            data_rate: Some(12),
            tx_power_dbm: Some(meta.tx_power_dbm.round().clamp(-128.0, 127.0) as i8),
        },
        ..WsmRepr::new(psid, 0)
    };
    let mut wsm = Vec::with_capacity(frame.len() + 24);
    ieee1609dot2::wrap_wsm(&frame, &header, &mut wsm).map_err(|e| EncodeError::Uper {
        what: "WSM",
        detail: e.to_string(),
    })?;
    LinkFrameRepr { meta: *meta }.emit(&wsm, out);
    Ok(())
}

/// A datagram that made it through every layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The link frame header.
    pub meta: TxMeta,
    /// The WSM's PSID.
    pub psid: u32,
    /// `unsecured` or `signed-unverified`.
    pub security: &'static str,
    /// The message.
    pub message: Message,
}

/// The WSM octets of a link frame (for pcaps).
pub fn wsm_of(frame: &[u8]) -> Result<&[u8], FrameError> {
    let header_len = LinkFrame::new_checked(frame)?.header_len();
    Ok(&frame[header_len..])
}

/// Parses a link frame down to the domain message.
pub fn parse_frame(bytes: &[u8]) -> Result<Received, DropReason> {
    let link = LinkFrame::new_checked(bytes)?;
    let meta = link.meta();
    let unwrapped = ieee1609dot2::unwrap_wsm(link.payload())?;
    let security = match unwrapped.content {
        Dot2Content::Unsecured(_) => "unsecured",
        Dot2Content::SignedUnverified { .. } => "signed-unverified",
    };
    let wire = v2x_codec::decode_frame(unwrapped.content.payload())?;
    let message = Message::from_wire(&wire)?;
    Ok(Received {
        meta,
        psid: unwrapped.wsmp.psid,
        security,
        message,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{GeoPos, Instant, NodeId};

    #[test]
    fn build_then_parse() {
        let hex =
            "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0";
        let message = v2x_codec::decode(&hex::decode(hex).unwrap()).unwrap();
        let meta = TxMeta {
            sender: NodeId(3),
            seq: 9,
            tx_time: Instant::from_millis(1_000),
            position: GeoPos::new(40.0, -83.0),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        let mut out = Vec::new();
        build_frame(&meta, 0x20, &message, &mut out).unwrap();
        let r = parse_frame(&out).unwrap();
        assert_eq!(r.message, message);
        assert_eq!(r.psid, 0x20);
        assert_eq!(r.security, "unsecured");
        assert_eq!(r.meta.sender, NodeId(3));
        assert!(
            wsm_of(&out).unwrap().starts_with(&[0x0B]),
            "WSMP with N-header options"
        );
        // Cut inside the MessageFrame: a typed decode drop.
        let err = parse_frame(&out[..out.len() - 3]).unwrap_err();
        assert!(
            err.kind().starts_with("framing_") || err.kind().starts_with("decode_"),
            "{err}"
        );
        assert_eq!(
            parse_frame(b"garbage").unwrap_err().kind(),
            "link_bad_magic"
        );
    }
}
