//! The vocabulary of the Immediate Forward input: its keys ([`Field`]), why
//! a datagram is refused ([`IfmError`], counted by [`IfmRefusal`]) and the
//! input's counters ([`IfmStats`]).

use std::borrow::Cow;
use std::net::IpAddr;

use v2x_node::CounterKey;

/// The largest datagram read, octets: a sanity bound on the text, above
/// any datagram whose payload fits a WSM (hex doubles it: 1,400 octets are
/// 2,800 characters). What goes on the air is bounded by [`MAX_WSM`].
pub const MAX_DATAGRAM: usize = 4096;

/// The largest WSM the RSU forwards, octets (IEEE 1609.3's default
/// WsmMaxLength).
pub const MAX_WSM: usize = 1400;

/// The message format version accepted.
pub const VERSION: &str = "0.7";

/// The keys of a datagram, in the order they must come.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Field {
    /// `Version`.
    Version,
    /// `Type`.
    Type,
    /// `PSID`.
    Psid,
    /// `Priority`.
    Priority,
    /// `TxMode`.
    TxMode,
    /// `TxChannel`.
    TxChannel,
    /// `TxInterval`.
    TxInterval,
    /// `DeliveryStart`.
    DeliveryStart,
    /// `DeliveryStop`.
    DeliveryStop,
    /// `Signature`.
    Signature,
    /// `Encryption`.
    Encryption,
    /// `Payload`.
    Payload,
}

impl Field {
    /// Every key, in datagram order.
    pub const ORDER: [Field; 12] = [
        Field::Version,
        Field::Type,
        Field::Psid,
        Field::Priority,
        Field::TxMode,
        Field::TxChannel,
        Field::TxInterval,
        Field::DeliveryStart,
        Field::DeliveryStop,
        Field::Signature,
        Field::Encryption,
        Field::Payload,
    ];

    /// The key as the datagram spells it.
    pub const fn key(self) -> &'static str {
        match self {
            Field::Version => "Version",
            Field::Type => "Type",
            Field::Psid => "PSID",
            Field::Priority => "Priority",
            Field::TxMode => "TxMode",
            Field::TxChannel => "TxChannel",
            Field::TxInterval => "TxInterval",
            Field::DeliveryStart => "DeliveryStart",
            Field::DeliveryStop => "DeliveryStop",
            Field::Signature => "Signature",
            Field::Encryption => "Encryption",
            Field::Payload => "Payload",
        }
    }

    /// The key in snake_case (counter names).
    pub const fn snake(self) -> &'static str {
        match self {
            Field::Version => "version",
            Field::Type => "type",
            Field::Psid => "psid",
            Field::Priority => "priority",
            Field::TxMode => "tx_mode",
            Field::TxChannel => "tx_channel",
            Field::TxInterval => "tx_interval",
            Field::DeliveryStart => "delivery_start",
            Field::DeliveryStop => "delivery_stop",
            Field::Signature => "signature",
            Field::Encryption => "encryption",
            Field::Payload => "payload",
        }
    }

    pub(super) fn from_key(key: &str) -> Option<Field> {
        Field::ORDER.into_iter().find(|f| f.key() == key)
    }
}

/// What the Immediate Forward input did: `received == forwarded +
/// refused`, every refusal under its reason.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct IfmStats {
    /// Datagrams (or requests) received.
    pub received: u64,
    /// Forwarded: one transmission each.
    pub forwarded: u64,
    /// Refused, by reason.
    pub refused: v2x_node::Counts<IfmRefusal>,
    /// Sources dropped from the rate limiter's bounded table to make room
    /// for new ones (absent when none were).
    #[serde(skip_serializing_if = "is_zero")]
    pub sources_evicted: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl IfmStats {
    /// Whether the input saw nothing.
    pub fn is_empty(&self) -> bool {
        self.received == 0
    }
}

/// Why a datagram was refused; [`IfmError::refusal`] is its counter key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum IfmError {
    /// From a source outside `--ifm-allow`; not parsed.
    #[error("source {0} is not in --ifm-allow")]
    SourceNotAllowed(IpAddr),
    /// Over `--ifm-rate-per-source`; not parsed.
    #[error("source {0} is over --ifm-rate-per-source")]
    RateLimitedSource(IpAddr),
    /// Over `--ifm-rate-total`; not parsed.
    #[error("over --ifm-rate-total")]
    RateLimitedTotal,
    /// Longer than [`MAX_DATAGRAM`].
    #[error("datagram of {0} octets is over the {MAX_DATAGRAM}-octet limit")]
    Oversize(usize),
    /// A non-ASCII octet.
    #[error("non-ASCII octet {octet:#04x} at offset {offset}")]
    NotAscii {
        /// Where.
        offset: usize,
        /// The octet.
        octet: u8,
    },
    /// A line without `=`.
    #[error("line {line} is not Key=Value")]
    MalformedLine {
        /// 1-based line number.
        line: usize,
    },
    /// A key that is not one of [`Field::ORDER`].
    #[error("unknown key {0:?}")]
    UnknownKey(String),
    /// A key given twice.
    #[error("key {} repeated", .0.key())]
    RepeatedKey(Field),
    /// A key before one that must precede it.
    #[error("key {} out of order (expected {})", found.key(), expected.key())]
    OutOfOrderKey {
        /// The key found.
        found: Field,
        /// The key expected there.
        expected: Field,
    },
    /// A key missing.
    #[error("key {} missing", .0.key())]
    MissingKey(Field),
    /// A value that the key cannot have.
    #[error("{}: {value:?} is not valid ({why})", field.key())]
    BadValue {
        /// The key.
        field: Field,
        /// The value (at most 40 characters of it).
        value: String,
        /// What it must be.
        why: &'static str,
    },
    /// `Version` other than [`VERSION`].
    #[error("Version: {0:?} is not supported (expected {VERSION})")]
    UnsupportedVersion(String),
    /// `Encryption=True`.
    #[error("Encryption: True is not supported")]
    EncryptionUnsupported,
    /// A `Type` this RSU does not forward ([`super::MSG_TYPES`]).
    #[error("Type: {0:?} is not a message type this RSU forwards")]
    UnknownType(String),
    /// A PSID that is not one of the `Type`'s.
    #[error("PSID: {psid:#x} is not a PSID of Type {msg_type}")]
    PsidNotForType {
        /// The type.
        msg_type: &'static str,
        /// The PSID.
        psid: u32,
    },
    /// The MessageFrame's messageId is not the `Type`'s.
    #[error("Payload: messageId {found} is not Type {msg_type}'s ({expected})")]
    TypeMismatch {
        /// The type.
        msg_type: &'static str,
        /// Its messageId.
        expected: u16,
        /// The frame's.
        found: u16,
    },
    /// The MessageFrame, or the message in it, does not decode (v2x-codec).
    #[error("Payload: the MessageFrame does not decode: {0}")]
    UndecodableFrame(String),
    /// A PSID value that is not a valid P-encoding.
    #[error("PSID: {0:#x} is not a valid P-encoding")]
    PsidNotPEncoded(u32),
    /// A PSID beyond what P-encoding represents.
    #[error("PSID: {0} is beyond the 4-octet P-encoding")]
    PsidOutOfRange(String),
    /// A non-hex character in the payload.
    #[error("Payload: non-hex character at offset {0}")]
    BadHex(usize),
    /// An odd number of hex digits.
    #[error("Payload: odd hex length {0}")]
    OddHexLength(usize),
    /// The payload is not a MessageFrame.
    #[error("Payload: not a MessageFrame: {0}")]
    NotAMessageFrame(&'static str),
    /// The payload starts as a signed SPDU (`03 81`) but does not parse.
    #[error("Payload: not a valid 1609.2 SPDU: {0}")]
    BadSpdu(String),
    /// The WSM would be longer than [`MAX_WSM`].
    #[error("Payload: a WSM of {0} octets is over the {MAX_WSM}-octet limit")]
    PayloadTooLong(usize),
    /// `Signature=True` on a node without a credential.
    #[error("Signature: True, but this RSU has no 1609.2 credential")]
    CannotSign,
    /// `Signature=True` for a PSID the RSU's certificate does not permit.
    #[error("PSID: {0:#x} is not in this RSU's certificate permissions (Signature=True)")]
    PsidNotPermitted(u32),
}

/// The counter key of an [`IfmError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum IfmRefusal {
    /// `source_not_allowed`.
    SourceNotAllowed,
    /// `rate_limited_source`.
    RateLimitedSource,
    /// `rate_limited_total`.
    RateLimitedTotal,
    /// `unknown_type`.
    UnknownType,
    /// `psid_not_for_type`.
    PsidNotForType,
    /// `type_mismatch`.
    TypeMismatch,
    /// `undecodable_frame`.
    UndecodableFrame,
    /// `oversize`.
    Oversize,
    /// `not_ascii`.
    NotAscii,
    /// `malformed_line`.
    MalformedLine,
    /// `unknown_key`.
    UnknownKey,
    /// `repeated_key`.
    RepeatedKey,
    /// `out_of_order_key`.
    OutOfOrderKey,
    /// `missing_key`.
    MissingKey,
    /// `bad_<field>`, e.g. `bad_priority`, `bad_tx_channel`.
    BadValue(Field),
    /// `unsupported_version`.
    UnsupportedVersion,
    /// `encryption_unsupported`.
    EncryptionUnsupported,
    /// `psid_not_p_encoded`.
    PsidNotPEncoded,
    /// `psid_out_of_range`.
    PsidOutOfRange,
    /// `bad_hex`.
    BadHex,
    /// `odd_hex_length`.
    OddHexLength,
    /// `not_a_message_frame`.
    NotAMessageFrame,
    /// `bad_spdu`.
    BadSpdu,
    /// `payload_too_long`.
    PayloadTooLong,
    /// `cannot_sign`.
    CannotSign,
    /// `psid_not_permitted`.
    PsidNotPermitted,
}

impl CounterKey for IfmRefusal {
    fn name(&self) -> Cow<'static, str> {
        match self {
            IfmRefusal::SourceNotAllowed => "source_not_allowed".into(),
            IfmRefusal::RateLimitedSource => "rate_limited_source".into(),
            IfmRefusal::RateLimitedTotal => "rate_limited_total".into(),
            IfmRefusal::UnknownType => "unknown_type".into(),
            IfmRefusal::PsidNotForType => "psid_not_for_type".into(),
            IfmRefusal::TypeMismatch => "type_mismatch".into(),
            IfmRefusal::UndecodableFrame => "undecodable_frame".into(),
            IfmRefusal::Oversize => "oversize".into(),
            IfmRefusal::NotAscii => "not_ascii".into(),
            IfmRefusal::MalformedLine => "malformed_line".into(),
            IfmRefusal::UnknownKey => "unknown_key".into(),
            IfmRefusal::RepeatedKey => "repeated_key".into(),
            IfmRefusal::OutOfOrderKey => "out_of_order_key".into(),
            IfmRefusal::MissingKey => "missing_key".into(),
            IfmRefusal::BadValue(f) => format!("bad_{}", f.snake()).into(),
            IfmRefusal::UnsupportedVersion => "unsupported_version".into(),
            IfmRefusal::EncryptionUnsupported => "encryption_unsupported".into(),
            IfmRefusal::PsidNotPEncoded => "psid_not_p_encoded".into(),
            IfmRefusal::PsidOutOfRange => "psid_out_of_range".into(),
            IfmRefusal::BadHex => "bad_hex".into(),
            IfmRefusal::OddHexLength => "odd_hex_length".into(),
            IfmRefusal::NotAMessageFrame => "not_a_message_frame".into(),
            IfmRefusal::BadSpdu => "bad_spdu".into(),
            IfmRefusal::PayloadTooLong => "payload_too_long".into(),
            IfmRefusal::CannotSign => "cannot_sign".into(),
            IfmRefusal::PsidNotPermitted => "psid_not_permitted".into(),
        }
    }
}

impl IfmError {
    /// Its counter key.
    pub fn refusal(&self) -> IfmRefusal {
        match self {
            IfmError::SourceNotAllowed(_) => IfmRefusal::SourceNotAllowed,
            IfmError::RateLimitedSource(_) => IfmRefusal::RateLimitedSource,
            IfmError::RateLimitedTotal => IfmRefusal::RateLimitedTotal,
            IfmError::UnknownType(_) => IfmRefusal::UnknownType,
            IfmError::PsidNotForType { .. } => IfmRefusal::PsidNotForType,
            IfmError::TypeMismatch { .. } => IfmRefusal::TypeMismatch,
            IfmError::UndecodableFrame(_) => IfmRefusal::UndecodableFrame,
            IfmError::Oversize(_) => IfmRefusal::Oversize,
            IfmError::NotAscii { .. } => IfmRefusal::NotAscii,
            IfmError::MalformedLine { .. } => IfmRefusal::MalformedLine,
            IfmError::UnknownKey(_) => IfmRefusal::UnknownKey,
            IfmError::RepeatedKey(_) => IfmRefusal::RepeatedKey,
            IfmError::OutOfOrderKey { .. } => IfmRefusal::OutOfOrderKey,
            IfmError::MissingKey(_) => IfmRefusal::MissingKey,
            IfmError::BadValue { field, .. } => IfmRefusal::BadValue(*field),
            IfmError::UnsupportedVersion(_) => IfmRefusal::UnsupportedVersion,
            IfmError::EncryptionUnsupported => IfmRefusal::EncryptionUnsupported,
            IfmError::PsidNotPEncoded(_) => IfmRefusal::PsidNotPEncoded,
            IfmError::PsidOutOfRange(_) => IfmRefusal::PsidOutOfRange,
            IfmError::BadHex(_) => IfmRefusal::BadHex,
            IfmError::OddHexLength(_) => IfmRefusal::OddHexLength,
            IfmError::NotAMessageFrame(_) => IfmRefusal::NotAMessageFrame,
            IfmError::BadSpdu(_) => IfmRefusal::BadSpdu,
            IfmError::PayloadTooLong(_) => IfmRefusal::PayloadTooLong,
            IfmError::CannotSign => IfmRefusal::CannotSign,
            IfmError::PsidNotPermitted(_) => IfmRefusal::PsidNotPermitted,
        }
    }

    /// The stable name counters print.
    pub fn name(&self) -> Cow<'static, str> {
        self.refusal().name()
    }

    /// The key the refusal is about, when it is about one.
    pub fn field(&self) -> Option<Field> {
        match self {
            IfmError::RepeatedKey(f) | IfmError::MissingKey(f) => Some(*f),
            IfmError::OutOfOrderKey { found, .. } => Some(*found),
            IfmError::BadValue { field, .. } => Some(*field),
            IfmError::UnsupportedVersion(_) => Some(Field::Version),
            IfmError::EncryptionUnsupported => Some(Field::Encryption),
            IfmError::UnknownType(_) => Some(Field::Type),
            IfmError::PsidNotPEncoded(_)
            | IfmError::PsidNotForType { .. }
            | IfmError::PsidOutOfRange(_)
            | IfmError::PsidNotPermitted(_) => Some(Field::Psid),
            IfmError::BadHex(_)
            | IfmError::OddHexLength(_)
            | IfmError::NotAMessageFrame(_)
            | IfmError::BadSpdu(_)
            | IfmError::TypeMismatch { .. }
            | IfmError::UndecodableFrame(_)
            | IfmError::PayloadTooLong(_) => Some(Field::Payload),
            IfmError::CannotSign => Some(Field::Signature),
            IfmError::SourceNotAllowed(_)
            | IfmError::RateLimitedSource(_)
            | IfmError::RateLimitedTotal
            | IfmError::Oversize(_)
            | IfmError::NotAscii { .. }
            | IfmError::MalformedLine { .. }
            | IfmError::UnknownKey(_) => None,
        }
    }
}
