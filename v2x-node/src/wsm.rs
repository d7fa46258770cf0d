//! From a domain message to the WSM a node transmits, and back: MessageFrame
//! (UPER) in unsecured IEEE 1609.2 data in a WSM (WSMP v3). Every way a
//! received WSM can be refused is a [`DropReason`], which nodes count by its
//! [`DropKind`].

use std::borrow::Cow;

use bytes::Bytes;
use v2x_codec::ieee1609dot2::{self, Security};
use v2x_codec::wsmp::{WsmRepr, WsmpOptions};
use v2x_codec::{ConversionError, DecodeError, EncodeError, FramingError, Message};
use v2x_security::VerifyError;

use crate::counts::{CounterKey, Counts};
use crate::node::dbm_i8;
use crate::security::queue::QueueDrop;
use crate::security::{Inbound, Outbound};
use crate::types::Instant;
use crate::types::TxMeta;

/// Content that cannot be true; each names the check that refused it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Implausible {
    /// A timestamp further in the future than clock skew explains.
    Future,
    /// A sender farther away than any DSRC radio reaches.
    SenderFar,
    /// A reported position far from the road.
    OffRoad,
    /// The back of queue downstream of its front.
    BoqBehindFoq,
    /// A queue faster than the speed limit.
    QueueSpeed,
    /// A queue growing faster than traffic can arrive.
    Growth,
    /// A report that agrees with nothing known, held until confirmed.
    Unconfirmed,
    /// A frame naming the receiver itself as its sender (a spoof: the link
    /// never delivers a node's own frames).
    OwnId,
}

impl Implausible {
    /// The check's snake_case name.
    pub fn name(&self) -> &'static str {
        match self {
            Implausible::Future => "future",
            Implausible::SenderFar => "sender_far",
            Implausible::OffRoad => "off_road",
            Implausible::BoqBehindFoq => "boq_behind_foq",
            Implausible::QueueSpeed => "queue_speed",
            Implausible::Growth => "growth",
            Implausible::Unconfirmed => "unconfirmed",
            Implausible::OwnId => "own_id",
        }
    }
}

/// Why a received WSM was not used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DropReason {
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
    /// Content that cannot be true.
    #[error("implausible: {}", .0.name())]
    Implausible(Implausible),
    /// A copy of a message already accepted.
    #[error("duplicate")]
    Duplicate,
    /// A message type this node does not use.
    #[error("unexpected message type {0}")]
    Unexpected(&'static str),
    /// A TravelerInformation that is not a queue advisory (docs/messages.md):
    /// a valid message, just not one for the planner.
    #[error("TravelerInformation that is not a queue advisory")]
    NotAQueueAdvisory,
    /// The IEEE 1609.2 verifier refused the SPDU (before its frame was
    /// decoded).
    #[error("1609.2: {0}")]
    Security(VerifyError),
    /// A verified SPDU whose headerInfo PSID is not the WSM's.
    #[error("1609.2 headerInfo PSID {spdu:#x} differs from the WSM's {wsm:#x}")]
    PsidMismatch {
        /// The WSMP header's PSID.
        wsm: u32,
        /// The signed headerInfo's PSID.
        spdu: u64,
    },
    /// Let go by the receive queue before its verification.
    #[error("receive queue: {}", .0.name())]
    Queue(QueueDrop),
}

/// The counter key of a [`DropReason`]: its kind without the details.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropKind {
    /// [`DropReason::Framing`], by the framing error's kind.
    Framing(&'static str),
    /// [`DropReason::Decode`], by the decode error's kind.
    Decode(&'static str),
    /// [`DropReason::Conversion`].
    Conversion,
    /// [`DropReason::Stale`].
    Stale,
    /// [`DropReason::Implausible`].
    Implausible(Implausible),
    /// [`DropReason::Duplicate`].
    Duplicate,
    /// [`DropReason::Unexpected`].
    UnexpectedType,
    /// [`DropReason::NotAQueueAdvisory`].
    NotAQueueAdvisory,
    /// [`DropReason::Security`], by the 1609.2 result name
    /// ([`VerifyError::name`]).
    Security(&'static str),
    /// [`DropReason::PsidMismatch`].
    PsidMismatch,
    /// [`DropReason::Queue`].
    Queue(QueueDrop),
}

impl CounterKey for DropKind {
    /// `framing_<kind>`, `decode_<kind>`, `conversion`, `stale`,
    /// `implausible_<check>`, `duplicate`, `unexpected_type`,
    /// `not_a_queue_advisory`, the 1609.2 result names
    /// (`spdu_crypto_verification_failure`, `signer_certificate_not_found`,
    /// ...: [`VerifyError::NAMES`]), `spdu_consistency_psid_mismatch`,
    /// `verify_queue_full` and `spdu_failed_before`.
    fn name(&self) -> Cow<'static, str> {
        match self {
            DropKind::Framing(k) => format!("framing_{k}").into(),
            DropKind::Decode(k) => format!("decode_{k}").into(),
            DropKind::Conversion => "conversion".into(),
            DropKind::Stale => "stale".into(),
            DropKind::Implausible(what) => format!("implausible_{}", what.name()).into(),
            DropKind::Duplicate => "duplicate".into(),
            DropKind::UnexpectedType => "unexpected_type".into(),
            DropKind::NotAQueueAdvisory => "not_a_queue_advisory".into(),
            DropKind::Security(name) => (*name).into(),
            DropKind::PsidMismatch => "spdu_consistency_psid_mismatch".into(),
            DropKind::Queue(why) => why.name().into(),
        }
    }
}

impl DropReason {
    /// Its counter key.
    pub fn kind(&self) -> DropKind {
        match self {
            DropReason::Framing(e) => DropKind::Framing(e.kind()),
            DropReason::Decode(e) => DropKind::Decode(e.kind()),
            DropReason::Conversion(_) => DropKind::Conversion,
            DropReason::Stale { .. } => DropKind::Stale,
            DropReason::Implausible(what) => DropKind::Implausible(*what),
            DropReason::Duplicate => DropKind::Duplicate,
            DropReason::Unexpected(_) => DropKind::UnexpectedType,
            DropReason::NotAQueueAdvisory => DropKind::NotAQueueAdvisory,
            DropReason::Security(e) => DropKind::Security(e.name()),
            DropReason::PsidMismatch { .. } => DropKind::PsidMismatch,
            DropReason::Queue(why) => DropKind::Queue(*why),
        }
    }

    /// The stable name counters print ([`CounterKey::name`] of its kind).
    pub fn name(&self) -> Cow<'static, str> {
        self.kind().name()
    }
}

/// A node's drops by kind.
pub type DropCounts = Counts<DropKind>;

impl DropCounts {
    /// Counts one drop.
    pub fn count(&mut self, reason: &DropReason) {
        self.add(reason.kind());
    }
}

/// Encodes `message` and wraps it in unsecured 1609.2 data in a WSM with
/// `psid` and the channel and power of `meta`.
pub fn build_wsm(meta: &TxMeta, psid: u32, message: &Message) -> Result<Bytes, EncodeError> {
    build_wsm_secured(meta, psid, message, &mut Outbound::unsecured())
}

/// Encodes `message` and wraps it in 1609.2 data as `security` says
/// (signed with generationTime = `meta.tx_time`, or unsecured) in a WSM with
/// `psid` and the channel and power of `meta`.
pub fn build_wsm_secured(
    meta: &TxMeta,
    psid: u32,
    message: &Message,
    security: &mut Outbound,
) -> Result<Bytes, EncodeError> {
    let frame = v2x_codec::encode(message)?;
    let header = WsmRepr {
        options: WsmpOptions {
            channel: Some(meta.channel),
            data_rate: Some(12),
            tx_power_dbm: Some(dbm_i8(meta.tx_power_dbm)),
        },
        ..WsmRepr::new(psid, 0)
    };
    let mut wsm = Vec::with_capacity(frame.len() + 24);
    let framed = match security.sign(&frame, psid, meta.tx_time) {
        Some(spdu) => ieee1609dot2::wrap_wsm_dot2(&spdu, &header, &mut wsm),
        None => ieee1609dot2::wrap_wsm(&frame, &header, &mut wsm),
    };
    framed.map_err(|e| EncodeError::Uper {
        what: "WSM",
        detail: e.to_string(),
    })?;
    Ok(wsm.into())
}

/// A WSM that made it through every layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// The WSM's PSID.
    pub psid: u32,
    /// How it was secured.
    pub security: Security,
    /// The HashedId8 of the certificate that signed it, when verified.
    pub signer: Option<[u8; 8]>,
    /// The verified SPDU's generationTime on the nodes' clock (Unix µs):
    /// finer than the J2735 timestamps' millisecond, for message ages.
    pub generated: Option<Instant>,
    /// The message.
    pub message: Message,
}

/// Parses a WSM down to the domain message, without verification.
pub fn parse_wsm(wsm: &[u8]) -> Result<Received, DropReason> {
    parse_wsm_secured(wsm, &mut Inbound::unverified(), Instant::from_micros(0))
}

/// Parses a WSM down to the domain message; when `security` verifies, the
/// 1609.2 SPDU must verify at `now` (and name the WSM's PSID) before the
/// frame is decoded.
pub fn parse_wsm_secured(
    wsm: &[u8],
    security: &mut Inbound,
    now: Instant,
) -> Result<Received, DropReason> {
    let unwrapped = ieee1609dot2::unwrap_wsm(wsm)?;
    let (frame, security, signer, generated) = match security.verify(&unwrapped, now) {
        Err(e) => return Err(DropReason::Security(e)),
        Ok(Some(verified)) => {
            if verified.psid != u64::from(unwrapped.wsmp.psid) {
                return Err(DropReason::PsidMismatch {
                    wsm: unwrapped.wsmp.psid,
                    spdu: verified.psid,
                });
            }
            let generated = v2x_security::time::unix_us_from_time64(verified.generation_time_us);
            (
                verified.payload,
                Security::Signed,
                Some(verified.signer),
                Some(Instant::from_micros(generated)),
            )
        }
        Ok(None) => (
            unwrapped.content.payload(),
            unwrapped.content.security(),
            None,
            None,
        ),
    };
    let message = decode_memoized(frame)?;
    Ok(Received {
        psid: unwrapped.wsmp.psid,
        security,
        signer,
        generated,
        message,
    })
}

/// Frames of at most this many octets are memoized by [`decode_memoized`].
const MEMO_MAX_LEN: usize = 2048;
/// How many frames [`decode_memoized`] remembers per thread.
const MEMO_ENTRIES: usize = 64;

/// The frames decoded lately on this thread, and what each decoded to.
#[derive(Default)]
struct DecodeMemo {
    /// A hash of each entry's octets, scanned first.
    hashes: Vec<u64>,
    entries: Vec<(Vec<u8>, Result<Message, DropReason>)>,
    next: usize,
}

thread_local! {
    static DECODED: std::cell::RefCell<DecodeMemo> = std::cell::RefCell::default();
}

/// A multiply-rotate hash of `octets`, eight at a time (FxHash's step).
fn octets_hash(octets: &[u8]) -> u64 {
    let mut h = octets.len() as u64;
    for chunk in octets.chunks(8) {
        let mut word = [0u8; 8];
        word[..chunk.len()].copy_from_slice(chunk);
        h = (h.rotate_left(5) ^ u64::from_le_bytes(word)).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    h
}

/// A MessageFrame's octets decoded to the domain message, remembering the
/// last [`MEMO_ENTRIES`] frames decoded on this thread (issue 17: decode each
/// transmission once, not once per receiver). In process the medium hands a
/// transmission to all its receivers within the link's latency and jitter,
/// so the RSU, the ego and the UAV decode it once between them (the
/// background cars share theirs in `v2x-sim`'s world). Decoding is a pure
/// function of the octets, so a remembered result is what decoding again
/// would give (a hash match is confirmed on the octets); memory is bounded
/// by the entries and [`MEMO_MAX_LEN`].
fn decode_memoized(frame: &[u8]) -> Result<Message, DropReason> {
    fn decode(frame: &[u8]) -> Result<Message, DropReason> {
        let wire = v2x_codec::decode_frame(frame)?;
        Ok(Message::from_wire(&wire)?)
    }
    if frame.len() > MEMO_MAX_LEN {
        return decode(frame);
    }
    let hash = octets_hash(frame);
    DECODED.with(|memo| {
        let mut memo = memo.borrow_mut();
        let memo = &mut *memo;
        let known = memo
            .hashes
            .iter()
            .zip(&memo.entries)
            .find(|(h, (b, _))| **h == hash && b.as_slice() == frame);
        if let Some((_, (_, known))) = known {
            return known.clone();
        }
        let result = decode(frame);
        if memo.entries.len() < MEMO_ENTRIES {
            memo.hashes.push(hash);
            memo.entries.push((frame.to_vec(), result.clone()));
        } else {
            let k = memo.next;
            memo.next = (k + 1) % MEMO_ENTRIES;
            memo.hashes[k] = hash;
            let entry = &mut memo.entries[k];
            entry.0.clear();
            entry.0.extend_from_slice(frame);
            entry.1 = result.clone();
        }
        result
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
        let wsm = build_wsm(&meta, 0x20, &message).unwrap();
        let r = parse_wsm(&wsm).unwrap();
        assert_eq!(r.message, message);
        assert_eq!(r.psid, 0x20);
        assert_eq!(r.security, Security::Unsecured);
        assert!(wsm.starts_with(&[0x0B]), "WSMP with N-header options");
        // Cut inside the MessageFrame: a typed decode drop.
        let err = parse_wsm(&wsm[..wsm.len() - 3]).unwrap_err();
        let name = err.name();
        assert!(
            name.starts_with("framing_") || name.starts_with("decode_"),
            "{err}"
        );
        assert!(parse_wsm(b"garbage")
            .unwrap_err()
            .name()
            .starts_with("framing_"));
    }

    #[test]
    fn memoized_decoding_gives_what_decoding_gives() {
        // A real BSM and 300 one-bit variants of it (some decode, some are
        // refused), each decoded again within and beyond the memo's reach:
        // the result is always the uncached decoding's.
        let bsm = hex::decode(
            "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0",
        )
        .unwrap();
        let direct = |f: &[u8]| -> Result<Message, DropReason> {
            let wire = v2x_codec::decode_frame(f)?;
            Ok(Message::from_wire(&wire)?)
        };
        let frames: Vec<Vec<u8>> = (0..300)
            .map(|k| {
                let mut f = bsm.clone();
                let bit = k * 7 % (f.len() * 8);
                f[bit / 8] ^= 0x80 >> (bit % 8);
                f
            })
            .collect();
        let order = (0..300)
            .chain((0..300).rev())
            .chain((0..300).map(|k| k / 4));
        let (mut ok, mut refused) = (0, 0);
        for k in order {
            let f = &frames[k];
            let got = decode_memoized(f);
            assert_eq!(got, direct(f), "variant {k}");
            if got.is_ok() {
                ok += 1;
            } else {
                refused += 1;
            }
        }
        assert!(ok > 0 && refused > 0, "{ok} decoded, {refused} refused");
        DECODED.with(|m| {
            let m = m.borrow();
            assert_eq!(m.entries.len(), MEMO_ENTRIES);
            assert_eq!(m.hashes.len(), MEMO_ENTRIES);
        });
    }

    #[test]
    fn drop_names_are_the_published_ones() {
        let mut c = DropCounts::default();
        c.count(&DropReason::Implausible(Implausible::BoqBehindFoq));
        c.count(&DropReason::Stale {
            age_s: 3.0,
            validity_s: 2.0,
        });
        c.count(&DropReason::Duplicate);
        c.count(&DropReason::NotAQueueAdvisory);
        assert_eq!(
            c.to_string(),
            "duplicate=1 implausible_boq_behind_foq=1 not_a_queue_advisory=1 stale=1"
        );
    }
}
