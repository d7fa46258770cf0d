//! `model = "channel"` (issue 17): a shared IEEE 802.11p channel of 10 MHz
//! that congests, as an access layer of the in-memory medium and, between
//! processes, at each receiving node.
//!
//! - Airtime ([`crate::ofdm::airtime_us`]): the OFDM PPDU of IEEE
//!   802.11-2016 clause 17 at half clock (10 MHz): preamble and SIGNAL
//!   40 µs, 8 µs symbols, 16 SERVICE + 6 tail bits, the data bits per symbol
//!   of the rate; the PSDU is the WSM plus
//!   [`crate::ofdm::MAC_OVERHEAD_OCTETS`].
//! - Reception ([`min_sinr`]): a frame is received when its SINR, against
//!   the noise floor and the sum of every overlapping frame's power at the
//!   receiver, stays at or above the capture threshold
//!   ([`crate::LinkConfig::capture_db`]) over its whole airtime. With
//!   `frame_capture = false` a receiver also locks onto the first frame
//!   whose preamble it detects (at least `sensitivity_dbm`, and
//!   [`PREAMBLE_DETECT_SNR_DB`] over the noise and what is on air) and loses
//!   every frame that starts while it is locked, however strong: ns-3's PHY
//!   without a frame capture model.
//! - Channel access ([`Edca`]): EDCA with the `dot11OCBActivated` default
//!   parameter set, slot 13 µs, SIFS 32 µs.
//! - Channel busy ratio ([`BusyWindows`]): busy time per 100 ms window.
//!
//! [`Dot11p`] is the medium's access layer (`medium.rs`: EDCA access,
//! carrier sense, interference on the virtual clock; `mac.rs` its state,
//! `measure.rs` what it reports); [`air`] is the same channel as one
//! receiving process hears it over UDP.

pub mod air;
mod arith;
mod mac;
mod measure;
mod medium;

pub use crate::report::{ChannelReport, NodeChannel, TransmitOnlyChannel};
pub use arith::{
    decode_range_m, min_sinr, BusyWindows, Edca, CBR_WINDOW_US, PREAMBLE_DETECT_SNR_DB,
};
pub use mac::Dot11p;
