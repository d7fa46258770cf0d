//! The link frame: every datagram on the emulated medium is a small versioned
//! emulation header followed by the WSM bytes.
//!
//! ```text
//!  0      4  magic "V2XL"
//!  4      1  version (1)
//!  5      1  header length in octets (>= 40; later versions may append fields)
//!  6      2  flags (reserved, 0)
//!  8      4  sender node id
//! 12      4  sequence number
//! 16      8  transmit time, microseconds since the epoch
//! 24      4  transmitter latitude, 1e-7 degree
//! 28      4  transmitter longitude, 1e-7 degree
//! 32      4  transmitter altitude, centimetres
//! 36      2  transmit power, 0.01 dBm, signed
//! 38      1  channel
//! 39      1  reserved (0)
//! 40..       WSM
//! ```
//!
//! All fields big-endian. [`LinkFrame::new_checked`] validates a received
//! buffer, after which no accessor can panic; [`LinkFrameRepr`] parses and
//! emits. A bad buffer is a [`FrameError`], which receivers count as a drop
//! reason.

use v2x_node::types::{GeoPos, Instant, NodeId, TxMeta};

/// The magic at the start of every link frame.
pub const MAGIC: [u8; 4] = *b"V2XL";
/// The version this code emits and understands.
pub const VERSION: u8 = 1;
/// Length of the version-1 header.
pub const HEADER_LEN: usize = 40;
/// Largest datagram the transport accepts (the UDP payload limit).
pub const MAX_DATAGRAM: usize = 65_507;

mod field {
    use std::ops::Range;
    pub const MAGIC: Range<usize> = 0..4;
    pub const VERSION: usize = 4;
    pub const HEADER_LEN: usize = 5;
    pub const SENDER: Range<usize> = 8..12;
    pub const SEQ: Range<usize> = 12..16;
    pub const TX_TIME: Range<usize> = 16..24;
    pub const LAT: Range<usize> = 24..28;
    pub const LON: Range<usize> = 28..32;
    pub const ALT: Range<usize> = 32..36;
    pub const TX_POWER: Range<usize> = 36..38;
    pub const CHANNEL: usize = 38;
}

/// Why a datagram is not a link frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Shorter than the header it announces (or than the fixed part).
    #[error("datagram of {len} octets is shorter than the link header")]
    Truncated {
        /// Datagram length.
        len: usize,
    },
    /// Not our magic.
    #[error("bad link-frame magic")]
    BadMagic,
    /// A version this code does not speak.
    #[error("unsupported link-frame version {0}")]
    UnsupportedVersion(u8),
    /// A header length below the version-1 minimum.
    #[error("link-frame header length {0} is below {HEADER_LEN}")]
    BadHeaderLength(u8),
    /// Larger than any UDP datagram.
    #[error("datagram of {0} octets exceeds {MAX_DATAGRAM}")]
    Oversize(usize),
}

impl FrameError {
    /// A short, stable name for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            FrameError::Truncated { .. } => "link_truncated",
            FrameError::BadMagic => "link_bad_magic",
            FrameError::UnsupportedVersion(_) => "link_version",
            FrameError::BadHeaderLength(_) => "link_header_length",
            FrameError::Oversize(_) => "link_oversize",
        }
    }
}

/// A checked view of a link frame.
#[derive(Debug, Clone)]
pub struct LinkFrame<T: AsRef<[u8]>> {
    buffer: T,
}

fn be<const N: usize>(b: &[u8], r: std::ops::Range<usize>) -> [u8; N] {
    let mut out = [0u8; N];
    out.copy_from_slice(&b[r]);
    out
}

impl<T: AsRef<[u8]>> LinkFrame<T> {
    /// Wraps a buffer without checks (for buffers this code built).
    pub fn new_unchecked(buffer: T) -> Self {
        LinkFrame { buffer }
    }

    /// Validates magic, version, header length and buffer length.
    pub fn new_checked(buffer: T) -> Result<Self, FrameError> {
        let b = buffer.as_ref();
        if b.len() > MAX_DATAGRAM {
            return Err(FrameError::Oversize(b.len()));
        }
        if b.len() < field::CHANNEL + 2 {
            // Too short for even the fixed fields; still tell a foreign
            // datagram (bad magic) from a cut-off one.
            if b.len() >= 4 && b[field::MAGIC] != MAGIC {
                return Err(FrameError::BadMagic);
            }
            return Err(FrameError::Truncated { len: b.len() });
        }
        if b[field::MAGIC] != MAGIC {
            return Err(FrameError::BadMagic);
        }
        if b[field::VERSION] != VERSION {
            return Err(FrameError::UnsupportedVersion(b[field::VERSION]));
        }
        let header_len = b[field::HEADER_LEN];
        if usize::from(header_len) < HEADER_LEN {
            return Err(FrameError::BadHeaderLength(header_len));
        }
        if b.len() < usize::from(header_len) {
            return Err(FrameError::Truncated { len: b.len() });
        }
        Ok(LinkFrame { buffer })
    }

    fn b(&self) -> &[u8] {
        self.buffer.as_ref()
    }

    /// Header length in octets.
    pub fn header_len(&self) -> usize {
        usize::from(self.b()[field::HEADER_LEN])
    }

    /// Sender node id.
    pub fn sender(&self) -> NodeId {
        NodeId(u32::from_be_bytes(be(self.b(), field::SENDER)))
    }

    /// Sequence number.
    pub fn seq(&self) -> u32 {
        u32::from_be_bytes(be(self.b(), field::SEQ))
    }

    /// Transmit time.
    pub fn tx_time(&self) -> Instant {
        Instant(u64::from_be_bytes(be(self.b(), field::TX_TIME)))
    }

    /// Transmitter position.
    pub fn position(&self) -> GeoPos {
        let b = self.b();
        GeoPos {
            lat_deg: f64::from(i32::from_be_bytes(be(b, field::LAT))) / 1e7,
            lon_deg: f64::from(i32::from_be_bytes(be(b, field::LON))) / 1e7,
            alt_m: f64::from(i32::from_be_bytes(be(b, field::ALT))) / 100.0,
        }
    }

    /// Transmit power, dBm.
    pub fn tx_power_dbm(&self) -> f64 {
        f64::from(i16::from_be_bytes(be(self.b(), field::TX_POWER))) / 100.0
    }

    /// Channel.
    pub fn channel(&self) -> u8 {
        self.b()[field::CHANNEL]
    }

    /// The WSM after the header.
    pub fn payload(&self) -> &[u8] {
        &self.b()[self.header_len()..]
    }

    /// The header as a [`TxMeta`].
    pub fn meta(&self) -> TxMeta {
        LinkFrameRepr::parse(self).meta
    }
}

/// `meta` at the resolution a link frame carries it (position 1e-7 degree
/// and 1 cm, power 0.01 dB, saturating): what a receiver of the UDP
/// transport reads. The in-memory medium applies it too, so that in process
/// and between processes the radio model gets the same inputs.
pub fn at_wire_resolution(meta: &TxMeta) -> TxMeta {
    let mut header = Vec::with_capacity(HEADER_LEN);
    LinkFrameRepr { meta: *meta }.emit(&[], &mut header);
    LinkFrame::new_checked(&header[..]).map_or(*meta, |f| f.meta())
}

/// The parsed header of a link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrameRepr {
    /// Everything the header says about the transmission.
    pub meta: TxMeta,
}

impl LinkFrameRepr {
    /// Reads the header of a checked frame.
    pub fn parse<T: AsRef<[u8]>>(frame: &LinkFrame<T>) -> Self {
        LinkFrameRepr {
            meta: TxMeta {
                sender: frame.sender(),
                seq: frame.seq(),
                tx_time: frame.tx_time(),
                position: frame.position(),
                tx_power_dbm: frame.tx_power_dbm(),
                channel: frame.channel(),
            },
        }
    }

    /// Octets `emit` writes for a payload of `payload_len`.
    pub fn buffer_len(&self, payload_len: usize) -> usize {
        HEADER_LEN + payload_len
    }

    /// Appends header and payload to `out`. Positions are rounded to the
    /// field units (1e-7 degree, 1 cm, 0.01 dB) and saturate at the field
    /// limits.
    pub fn emit(&self, payload: &[u8], out: &mut Vec<u8>) {
        let m = &self.meta;
        out.reserve(self.buffer_len(payload.len()));
        out.extend_from_slice(&MAGIC);
        out.push(VERSION);
        out.push(HEADER_LEN as u8);
        out.extend_from_slice(&[0, 0]);
        out.extend_from_slice(&m.sender.0.to_be_bytes());
        out.extend_from_slice(&m.seq.to_be_bytes());
        out.extend_from_slice(&m.tx_time.0.to_be_bytes());
        let sat_i32 = |v: f64| v.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        out.extend_from_slice(&sat_i32(m.position.lat_deg * 1e7).to_be_bytes());
        out.extend_from_slice(&sat_i32(m.position.lon_deg * 1e7).to_be_bytes());
        out.extend_from_slice(&sat_i32(m.position.alt_m * 100.0).to_be_bytes());
        let power = (m.tx_power_dbm * 100.0)
            .round()
            .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16;
        out.extend_from_slice(&power.to_be_bytes());
        out.push(m.channel);
        out.push(0);
        out.extend_from_slice(payload);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> TxMeta {
        TxMeta {
            sender: NodeId(7),
            seq: 0x0102_0304,
            tx_time: Instant(1_700_000_000_123_456),
            position: GeoPos {
                lat_deg: 40.0012345,
                lon_deg: -83.0054321,
                alt_m: 100.25,
            },
            tx_power_dbm: 20.5,
            channel: 172,
        }
    }

    #[test]
    fn round_trip_and_exact_header() {
        let mut out = Vec::new();
        LinkFrameRepr { meta: meta() }.emit(&[0xAA, 0xBB], &mut out);
        assert_eq!(out.len(), HEADER_LEN + 2);
        assert_eq!(
            out[..16],
            [b'V', b'2', b'X', b'L', 1, 40, 0, 0, 0, 0, 0, 7, 1, 2, 3, 4]
        );
        assert_eq!(
            out[36..40],
            [0x08, 0x02, 172, 0],
            "2050 centi-dBm, channel 172"
        );
        let frame = LinkFrame::new_checked(&out[..]).unwrap();
        let back = frame.meta();
        assert_eq!(back.sender, NodeId(7));
        assert_eq!(back.seq, 0x0102_0304);
        assert_eq!(back.tx_time, meta().tx_time);
        assert_eq!(back.position, meta().position);
        assert_eq!(back.tx_power_dbm, 20.5);
        assert_eq!(back.channel, 172);
        assert_eq!(frame.payload(), [0xAA, 0xBB]);
    }

    #[test]
    fn a_longer_header_is_skipped() {
        let mut out = Vec::new();
        LinkFrameRepr { meta: meta() }.emit(&[], &mut out);
        out[field::HEADER_LEN] = 44;
        out.extend_from_slice(&[9, 9, 9, 9, 0xCC]);
        let frame = LinkFrame::new_checked(&out[..]).unwrap();
        assert_eq!(frame.payload(), [0xCC]);
    }

    #[test]
    fn bad_frames_are_typed() {
        let mut good = Vec::new();
        LinkFrameRepr { meta: meta() }.emit(&[1], &mut good);
        assert_eq!(
            LinkFrame::new_checked(&[][..]).unwrap_err(),
            FrameError::Truncated { len: 0 }
        );
        assert_eq!(
            LinkFrame::new_checked(&good[..20]).unwrap_err(),
            FrameError::Truncated { len: 20 }
        );
        assert_eq!(
            LinkFrame::new_checked(&b"GET / HTTP/1.1"[..]).unwrap_err(),
            FrameError::BadMagic
        );
        let mut v = good.clone();
        v[field::VERSION] = 2;
        assert_eq!(
            LinkFrame::new_checked(&v[..]).unwrap_err(),
            FrameError::UnsupportedVersion(2)
        );
        let mut v = good.clone();
        v[field::HEADER_LEN] = 12;
        assert_eq!(
            LinkFrame::new_checked(&v[..]).unwrap_err(),
            FrameError::BadHeaderLength(12)
        );
        let mut v = good.clone();
        v[field::HEADER_LEN] = 200;
        assert_eq!(
            LinkFrame::new_checked(&v[..]).unwrap_err(),
            FrameError::Truncated { len: 41 }
        );
        assert_eq!(
            LinkFrame::new_checked(&vec![0u8; MAX_DATAGRAM + 1][..]).unwrap_err(),
            FrameError::Oversize(MAX_DATAGRAM + 1)
        );
        // Every prefix shorter than the header is rejected; the header alone
        // is a frame with an empty WSM.
        assert!(LinkFrame::new_checked(&good[..HEADER_LEN])
            .unwrap()
            .payload()
            .is_empty());
        for len in 0..HEADER_LEN {
            assert!(LinkFrame::new_checked(&good[..len]).is_err());
        }
    }
}
