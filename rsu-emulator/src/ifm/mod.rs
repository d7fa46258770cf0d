//! RSU 4.1 Immediate Forward input, sans-IO: the datagrams USDOT V2X Hub's
//! ImmediateForwardPlugin sends to an RSU (UDP, port 1516 by default), one
//! transmission each.
//!
//! A datagram is ASCII `Key=Value` lines separated by `\n` (a trailing `\r`
//! on a line and a final newline are accepted), every key once and in this
//! order: `Version=0.7`, `Type=` (SPAT, MAP, TIM, BSM, ...), `PSID=` (hex of
//! the PSID's P-encoding, IEEE 1609.3 4.1.2: `0x8002` is PSID 0x82, `0x20` is
//! 0x20; the `0x` is optional), `Priority=` (0-7), `TxMode=` (`CONT` or
//! `ALT`), `TxChannel=` (172-184), `TxInterval=` (an integer),
//! `DeliveryStart=`, `DeliveryStop=` (free text, may be empty),
//! `Signature=` (`True`/`False`), `Encryption=False` and `Payload=` (hex of
//! a UPER MessageFrame, or of an `Ieee1609Dot2Data` signed SPDU).
//!
//! [`parse_ifm`] refuses anything else with an [`IfmError`], whose
//! [`IfmError::refusal`] is the counter key ([`IfmRefusal`], stable
//! snake_case names). `Type` must be one of [`MSG_TYPES`] and `PSID` one of
//! that type's; the payload (a bare frame, or the one inside an SPDU) must
//! decode as a J2735 MessageFrame with v2x-codec ([`check_frame`]: the
//! envelope, then the message inside it for the types the codec knows)
//! whose messageId is the type's. A payload longer than a WSM can carry is
//! refused before it is decoded; the datagram's text is bounded only by
//! [`MAX_DATAGRAM`] (hex doubles the payload).
//!
//! Before any of that, [`IfmGuard`] decides whether the datagram's source
//! may send at all (`--ifm-allow`) and whether it is within its rate.

use v2x_codec::ieee1609dot2::{self, Dot2Content};
use v2x_codec::wsmp;

mod error;
mod guard;

pub use error::{Field, IfmError, IfmRefusal, IfmStats, MAX_DATAGRAM, MAX_WSM, VERSION};
pub use guard::{
    Cidr, IfmGuard, IfmPolicy, DEFAULT_RATE_PER_SOURCE, DEFAULT_RATE_TOTAL, MAX_RATE, MAX_SOURCES,
};

/// A message type the RSU forwards: V2X Hub's `Type=` name, its J2735
/// messageId and the PSIDs it may go out under (IEEE 1609.12; MAP also
/// under the PSID V2X Hub's plugin configures for it, P-encoded
/// `0xE0000017`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MsgType {
    /// `Type=`.
    pub name: &'static str,
    /// The MessageFrame's messageId.
    pub message_id: u16,
    /// The PSIDs (decoded, not P-encoded).
    pub psids: &'static [u32],
}

/// The types [`parse_ifm`] accepts; anything else is `unknown_type`.
pub const MSG_TYPES: [MsgType; 6] = [
    MsgType {
        name: "MAP",
        message_id: 18,
        psids: &[0x82, 0x0020_4097],
    },
    MsgType {
        name: "SPAT",
        message_id: 19,
        psids: &[0x82],
    },
    MsgType {
        name: "BSM",
        message_id: v2x_codec::frame::ID_BSM,
        psids: &[0x20],
    },
    MsgType {
        name: "RTCM",
        message_id: 28,
        psids: &[0x80],
    },
    MsgType {
        name: "TIM",
        message_id: v2x_codec::frame::ID_TIM,
        psids: &[0x83],
    },
    MsgType {
        name: "PSM",
        message_id: 32,
        psids: &[0x27],
    },
];

/// The [`MsgType`] named `name`.
pub fn msg_type(name: &str) -> Option<&'static MsgType> {
    MSG_TYPES.iter().find(|t| t.name == name)
}

/// The RSU 4.1 Immediate Forward port.
pub const DEFAULT_PORT: u16 = 1516;

/// `TxMode`: continuous, or alternating between the CCH and the SCH.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum TxMode {
    /// `CONT`.
    Cont,
    /// `ALT`.
    Alt,
}

/// What the payload is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Payload {
    /// A bare UPER MessageFrame, wrapped (and signed when asked) by the RSU.
    Frame(Vec<u8>),
    /// An `Ieee1609Dot2Data` signed SPDU, forwarded as it is.
    Spdu(Vec<u8>),
}

impl Payload {
    /// The payload octets.
    pub fn bytes(&self) -> &[u8] {
        match self {
            Payload::Frame(b) | Payload::Spdu(b) => b,
        }
    }
}

/// One accepted Immediate Forward datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IfmRequest {
    /// `Type` (SPAT, MAP, TIM, BSM, ...), as given; informational.
    pub msg_type: String,
    /// The PSID (decoded from its P-encoding).
    pub psid: u32,
    /// `Priority`, 0-7.
    pub priority: u8,
    /// `TxMode`.
    pub tx_mode: TxMode,
    /// `TxChannel`.
    pub channel: u8,
    /// `TxInterval` (0: send once; the RSU sends each datagram once).
    pub tx_interval: u32,
    /// `DeliveryStart`, as given (may be empty).
    pub delivery_start: String,
    /// `DeliveryStop`, as given (may be empty).
    pub delivery_stop: String,
    /// `Signature=True`: sign a bare frame with the RSU's credential.
    pub sign: bool,
    /// The payload.
    pub payload: Payload,
}

fn bad(field: Field, value: &str, why: &'static str) -> IfmError {
    IfmError::BadValue {
        field,
        value: value.chars().take(40).collect(),
        why,
    }
}

/// Parses one Immediate Forward datagram.
pub fn parse_ifm(datagram: &[u8]) -> Result<IfmRequest, IfmError> {
    if datagram.len() > MAX_DATAGRAM {
        return Err(IfmError::Oversize(datagram.len()));
    }
    if let Some(offset) = datagram.iter().position(|b| !b.is_ascii()) {
        return Err(IfmError::NotAscii {
            offset,
            octet: datagram[offset],
        });
    }
    let text = std::str::from_utf8(datagram).expect("ASCII is UTF-8");
    let text = text.strip_suffix('\n').unwrap_or(text);
    let mut values: [Option<&str>; 12] = [None; 12];
    let mut order = Vec::with_capacity(Field::ORDER.len());
    for (i, line) in text.split('\n').enumerate() {
        let line = line.strip_suffix('\r').unwrap_or(line);
        let (key, value) = line
            .split_once('=')
            .ok_or(IfmError::MalformedLine { line: i + 1 })?;
        let field = Field::from_key(key)
            .ok_or_else(|| IfmError::UnknownKey(key.chars().take(40).collect()))?;
        if values[field as usize].replace(value).is_some() {
            return Err(IfmError::RepeatedKey(field));
        }
        order.push(field);
    }
    if let Some(i) = values.iter().position(Option::is_none) {
        return Err(IfmError::MissingKey(Field::ORDER[i]));
    }
    // Every key once: `order` is a permutation of Field::ORDER.
    if let Some((found, expected)) = order
        .iter()
        .zip(Field::ORDER)
        .find(|(found, expected)| **found != *expected)
    {
        return Err(IfmError::OutOfOrderKey {
            found: *found,
            expected,
        });
    }
    let get = |f: Field| values[f as usize].expect("every key is present");

    let version = get(Field::Version);
    if version != VERSION {
        return Err(IfmError::UnsupportedVersion(
            version.chars().take(40).collect(),
        ));
    }
    let msg_type = get(Field::Type);
    if msg_type.is_empty()
        || msg_type.len() > 16
        || !msg_type
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_')
    {
        return Err(bad(Field::Type, msg_type, "1-16 letters, digits or _"));
    }
    let ty = self::msg_type(msg_type).ok_or_else(|| IfmError::UnknownType(msg_type.to_owned()))?;
    let psid = parse_psid(get(Field::Psid))?;
    if !ty.psids.contains(&psid) {
        return Err(IfmError::PsidNotForType {
            msg_type: ty.name,
            psid,
        });
    }
    let priority_text = get(Field::Priority);
    let priority = priority_text
        .parse::<u8>()
        .ok()
        .filter(|p| *p <= 7)
        .ok_or_else(|| bad(Field::Priority, priority_text, "0-7"))?;
    let tx_mode = match get(Field::TxMode) {
        "CONT" => TxMode::Cont,
        "ALT" => TxMode::Alt,
        other => return Err(bad(Field::TxMode, other, "CONT or ALT")),
    };
    let channel_text = get(Field::TxChannel);
    let channel = channel_text
        .parse::<u8>()
        .ok()
        .filter(|c| (172..=184).contains(c))
        .ok_or_else(|| bad(Field::TxChannel, channel_text, "a 5.9 GHz channel, 172-184"))?;
    let interval_text = get(Field::TxInterval);
    let tx_interval = interval_text
        .parse::<u32>()
        .map_err(|_| bad(Field::TxInterval, interval_text, "an integer"))?;
    let sign = match get(Field::Signature) {
        "True" => true,
        "False" => false,
        other => return Err(bad(Field::Signature, other, "True or False")),
    };
    match get(Field::Encryption) {
        "False" => {}
        "True" => return Err(IfmError::EncryptionUnsupported),
        other => return Err(bad(Field::Encryption, other, "False")),
    }
    let payload = parse_payload(get(Field::Payload), ty)?;
    Ok(IfmRequest {
        msg_type: msg_type.to_owned(),
        psid,
        priority,
        tx_mode,
        channel,
        tx_interval,
        delivery_start: get(Field::DeliveryStart).to_owned(),
        delivery_stop: get(Field::DeliveryStop).to_owned(),
        sign,
        payload,
    })
}

/// `PSID=`: hex (with or without `0x`) of a P-encoded PSID, decoded with
/// the WSMP header's own P-encoding ([`wsmp::parse_psid`]).
fn parse_psid(text: &str) -> Result<u32, IfmError> {
    let digits = text
        .strip_prefix("0x")
        .or_else(|| text.strip_prefix("0X"))
        .unwrap_or(text);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad(Field::Psid, text, "hex of a P-encoded PSID"));
    }
    let significant = digits.trim_start_matches('0');
    if significant.len() > 8 {
        return Err(IfmError::PsidOutOfRange(text.chars().take(40).collect()));
    }
    let value = u32::from_str_radix(significant, 16).unwrap_or(0);
    let octets = (4 - value.leading_zeros() as usize / 8).max(1);
    let bytes = &value.to_be_bytes()[4 - octets..];
    match wsmp::parse_psid(bytes) {
        Ok((psid, used)) if used == octets => Ok(psid),
        Err(wsmp::WsmpError::InvalidPsidEncoding(_)) => {
            Err(IfmError::PsidOutOfRange(text.chars().take(40).collect()))
        }
        _ => Err(IfmError::PsidNotPEncoded(value)),
    }
}

/// `Payload=`: hex of a MessageFrame of type `ty`, or of a signed SPDU
/// carrying one.
fn parse_payload(text: &str, ty: &MsgType) -> Result<Payload, IfmError> {
    // Whatever it is, it goes into a WSM: refused before decoding when it
    // could not fit one.
    if text.len() / 2 > MAX_WSM {
        return Err(IfmError::PayloadTooLong(text.len() / 2));
    }
    if let Some(at) = text.bytes().position(|b| !b.is_ascii_hexdigit()) {
        return Err(IfmError::BadHex(at));
    }
    if text.len() % 2 != 0 {
        return Err(IfmError::OddHexLength(text.len()));
    }
    let bytes: Vec<u8> = text
        .as_bytes()
        .chunks_exact(2)
        .map(|p| (hex_digit(p[0]) << 4) | hex_digit(p[1]))
        .collect();
    if bytes.starts_with(&[ieee1609dot2::PROTOCOL_VERSION, 0x81]) {
        return match ieee1609dot2::parse(&bytes) {
            Ok(content @ Dot2Content::SignedUnverified { .. }) => {
                check_type(content.payload(), ty)?;
                Ok(Payload::Spdu(bytes))
            }
            Ok(Dot2Content::Unsecured(_)) => Err(IfmError::BadSpdu("not signedData".into())),
            Err(e) => Err(IfmError::BadSpdu(e.to_string())),
        };
    }
    check_type(&bytes, ty)?;
    Ok(Payload::Frame(bytes))
}

/// [`check_frame`], and its messageId is `ty`'s.
fn check_type(frame: &[u8], ty: &MsgType) -> Result<(), IfmError> {
    let found = check_frame(frame)?;
    if found != ty.message_id {
        return Err(IfmError::TypeMismatch {
            msg_type: ty.name,
            expected: ty.message_id,
            found,
        });
    }
    Ok(())
}

fn hex_digit(c: u8) -> u8 {
    match c {
        b'0'..=b'9' => c - b'0',
        b'a'..=b'f' => c - b'a' + 10,
        _ => c - b'A' + 10,
    }
}

/// Checks that `frame` is a UPER MessageFrame: the envelope first (the
/// extension bit clear, a 15-bit messageId, a length determinant, not
/// fragmented, and that many octets of value, at least one, filling `frame`
/// exactly), then that v2x-codec decodes it, and the message inside it
/// when the codec knows its messageId (BSM, TIM, QueueWarning,
/// SpeedHarmonization). Returns the messageId.
pub fn check_frame(frame: &[u8]) -> Result<u16, IfmError> {
    let id = check_envelope(frame)?;
    let decoded = v2x_codec::frame::decode_message_frame(frame)
        .map_err(|e| IfmError::UndecodableFrame(e.to_string()))?;
    if v2x_codec::frame::type_name(id).is_some() {
        v2x_codec::frame::decode_value(id, &decoded.value)
            .map_err(|e| IfmError::UndecodableFrame(e.to_string()))?;
    }
    Ok(id)
}

fn check_envelope(frame: &[u8]) -> Result<u16, IfmError> {
    let [hi, lo, rest @ ..] = frame else {
        return Err(IfmError::NotAMessageFrame("shorter than a messageId"));
    };
    if hi & 0x80 != 0 {
        return Err(IfmError::NotAMessageFrame("extension bit set"));
    }
    let id = u16::from_be_bytes([*hi, *lo]);
    let (len, det) = match rest {
        [] => return Err(IfmError::NotAMessageFrame("no value length")),
        [l, ..] if *l < 0x80 => (usize::from(*l), 1),
        [l, m, ..] if *l < 0xC0 => (usize::from(l & 0x3F) << 8 | usize::from(*m), 2),
        [l, ..] if *l < 0xC0 => return Err(IfmError::NotAMessageFrame("truncated length")),
        _ => return Err(IfmError::NotAMessageFrame("fragmented length")),
    };
    if len == 0 {
        return Err(IfmError::NotAMessageFrame("empty value"));
    }
    match (rest.len() - det).cmp(&len) {
        std::cmp::Ordering::Less => {
            Err(IfmError::NotAMessageFrame("value shorter than its length"))
        }
        std::cmp::Ordering::Greater => Err(IfmError::NotAMessageFrame("octets after the value")),
        std::cmp::Ordering::Equal => Ok(id),
    }
}

#[cfg(test)]
mod tests;
