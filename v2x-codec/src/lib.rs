//! UPER codec for the project's SAE J2735-style messages, their domain types
//! in SI units, and the WSMP (IEEE 1609.3) and IEEE 1609.2 framing around them.
//!
//! Layers, outermost first:
//!
//! * [`framing`]: a whole WSM with 1609.2 inside, wrapped and unwrapped; the
//!   only module that knows both of the next two, which know nothing of each
//!   other;
//! * [`wsmp`]: the WAVE Short Message (1609.3 v3) header, a zero-copy checked
//!   view and a `Repr` that emits it, with its own [`wsmp::WsmpError`];
//! * [`dot2`]: IEEE 1609.2 `Ieee1609Dot2Data` (COER, through the `rasn-its`
//!   types), unsecured emitted and parsed, signed recognised and reported as
//!   such ([`dot2::Security`]), with its own [`dot2::Dot2Error`];
//! * [`frame`]: the J2735 `MessageFrame` and the messages it dispatches to by
//!   messageId, decoded and encoded with rasn's UPER from types generated from
//!   `asn/*.asn` ([`wire`]);
//! * [`domain`]: the same messages in SI units with serde, and checked
//!   conversions both ways that name the failing field;
//! * [`jer`]: X.697 JER of the wire types, for interchange with other ASN.1
//!   tools.
//!
//! Contract: no input, however hostile, panics, hangs or allocates without
//! bound; every failure is a typed error ([`DecodeError`], [`FramingError`],
//! [`ConversionError`]).

pub mod domain;
pub mod dot2;
pub mod error;
pub mod frame;
pub mod framing;
pub mod jer;
pub mod wire;
pub mod wsmp;

/// The path the 1609.2 layer and the WSM functions had when they were one
/// module: the [`dot2`] layer and [`framing`]'s `wrap_wsm` / `unwrap_wsm`,
/// re-exported so that existing callers compile unchanged.
pub mod ieee1609dot2 {
    pub use crate::dot2::*;
    pub use crate::framing::{unwrap_wsm, wrap_wsm, wrap_wsm_dot2, Unwrapped};
}

#[rustfmt::skip]
#[allow(clippy::all, clippy::pedantic, missing_docs, rustdoc::all)]
mod generated;

pub use domain::Message;
pub use dot2::Security;
pub use error::{ConversionError, DecodeError, EncodeError};
pub use frame::{decode_frame, encode_frame, encode_frame_into, WireMessage};
pub use framing::FramingError;

/// PSID of the BasicSafetyMessage (IEEE 1609.12: vehicle-to-vehicle safety and
/// awareness, 0x20).
pub const PSID_BSM: u32 = 0x20;

/// Default PSID for the project's QueueWarning and SpeedHarmonization: also
/// 0x20, because Wireshark's WSMP dissector hands only PSIDs 0x20 and 0x82 to
/// its IEEE 1609.2 dissector (INFLO's relay did the same). Configurable per
/// node.
pub const PSID_QUEUE_DEFAULT: u32 = 0x20;

/// PSID of TravelerInformation as V2X Hub sends it: 0x83, written `0x8003`
/// in its P-encoded form. Wireshark 4.0 does not hand it on to its 1609.2
/// dissector.
pub const PSID_TIM: u32 = 0x83;

/// Decodes a UPER MessageFrame into the domain view.
pub fn decode(bytes: &[u8]) -> Result<Message, Error> {
    let wire = decode_frame(bytes)?;
    Ok(Message::from_wire(&wire)?)
}

/// Encodes a domain message as a UPER MessageFrame.
pub fn encode(message: &Message) -> Result<Vec<u8>, EncodeError> {
    let wire = message.to_wire()?;
    encode_frame(&wire)
}

/// Any error of the decode path: wire decode or wire -> domain conversion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The UPER bytes did not decode.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The wire value has no domain representation (e.g. an unavailable
    /// position in a queue report).
    #[error(transparent)]
    Conversion(#[from] ConversionError),
}
