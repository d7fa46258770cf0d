//! pcap captures of WSMs, framed as a DSRC radio would hand them to Wireshark:
//! radiotap (channel frequency, signal level) + 802.11 QoS data outside the
//! context of a BSS (OCB: wildcard BSSID, broadcast) + LLC/SNAP with
//! EtherType 0x88DC (WSMP) + the WSM.

use std::io::Write;
use std::time::Duration;

use pcap_file::pcap::{PcapHeader, PcapPacket, PcapWriter};
use pcap_file::DataLink;

use crate::node::{dbm_i8, RxInfo, Transmit};
use crate::types::{Instant, NodeId};

/// EtherType of WSMP (IEEE 1609.3).
pub const ETHERTYPE_WSMP: u16 = 0x88DC;
/// Broadcast / wildcard MAC address.
pub const BROADCAST: [u8; 6] = [0xFF; 6];

/// Per-packet radio metadata written into the radiotap header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadioMeta {
    /// DSRC channel number (172..184); the frequency is 5000 + 5 * channel MHz.
    pub channel: u8,
    /// Modelled received (or transmitted) signal level, dBm.
    pub signal_dbm: i8,
    /// Transmitter MAC address.
    pub source: [u8; 6],
}

/// Centre frequency of a 5.9 GHz DSRC channel, MHz.
pub fn channel_mhz(channel: u8) -> u16 {
    5000 + 5 * u16::from(channel)
}

/// Errors of the capture writer.
#[derive(Debug, thiserror::Error)]
pub enum PcapError {
    /// The underlying writer failed.
    #[error("pcap: {0}")]
    Pcap(#[from] pcap_file::PcapError),
}

/// Appends the link-layer framing of one WSM to `out`: radiotap, 802.11 QoS
/// data (OCB), LLC/SNAP 0x88DC, then `wsm`.
pub fn frame_wsm(meta: &RadioMeta, sequence: u16, wsm: &[u8], out: &mut Vec<u8>) {
    // Radiotap: version 0, pad, length 15, present = Flags | Channel | dBm
    // antenna signal. Channel is 2-aligned, so one pad octet after Flags.
    const RADIOTAP_LEN: u16 = 15;
    let present: u32 = (1 << 1) | (1 << 3) | (1 << 5);
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&RADIOTAP_LEN.to_le_bytes());
    out.extend_from_slice(&present.to_le_bytes());
    out.push(0x00); // flags: no FCS at the end
    out.push(0x00); // alignment pad
    out.extend_from_slice(&channel_mhz(meta.channel).to_le_bytes());
    out.extend_from_slice(&0x0140u16.to_le_bytes()); // OFDM, 5 GHz
    out.push(meta.signal_dbm as u8);
    // 802.11 QoS data, ToDS = FromDS = 0, broadcast, wildcard BSSID (OCB).
    out.extend_from_slice(&[0x88, 0x00]); // frame control
    out.extend_from_slice(&[0x00, 0x00]); // duration
    out.extend_from_slice(&BROADCAST); // addr1: receiver
    out.extend_from_slice(&meta.source); // addr2: transmitter
    out.extend_from_slice(&BROADCAST); // addr3: wildcard BSSID
    out.extend_from_slice(&((sequence & 0x0FFF) << 4).to_le_bytes()); // sequence control
    out.extend_from_slice(&[0x00, 0x00]); // QoS control: TID 0 (best effort)
                                          // LLC/SNAP
    out.extend_from_slice(&[0xAA, 0xAA, 0x03, 0x00, 0x00, 0x00]);
    out.extend_from_slice(&ETHERTYPE_WSMP.to_be_bytes());
    out.extend_from_slice(wsm);
}

/// Why a captured frame holds no WSM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CaptureError {
    /// Shorter than the headers it announces.
    #[error("captured frame truncated in the {0}")]
    Truncated(&'static str),
    /// An 802.11 frame that is not a data frame.
    #[error("not an 802.11 data frame (frame control {0:#06x})")]
    NotData(u16),
    /// A data frame with another EtherType.
    #[error("LLC/SNAP EtherType {0:#06x} is not WSMP")]
    NotWsmp(u16),
}

/// The WSM inside a captured radiotap + 802.11 + LLC/SNAP frame (the inverse
/// of [`frame_wsm`]; also reads plain, non-QoS data frames).
pub fn wsm_from_radiotap(frame: &[u8]) -> Result<&[u8], CaptureError> {
    let rt_len = frame
        .get(2..4)
        .map(|b| usize::from(u16::from_le_bytes([b[0], b[1]])))
        .ok_or(CaptureError::Truncated("radiotap header"))?;
    let wlan = frame
        .get(rt_len..)
        .ok_or(CaptureError::Truncated("radiotap header"))?;
    let fc = wlan
        .get(..2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .ok_or(CaptureError::Truncated("802.11 header"))?;
    // Type (bits 2-3 of the first octet) must be data (2); subtype bit 3 is QoS.
    if (wlan[0] >> 2) & 0x3 != 2 {
        return Err(CaptureError::NotData(fc));
    }
    let header_len = if wlan[0] & 0x80 != 0 { 26 } else { 24 };
    let llc = wlan
        .get(header_len..)
        .ok_or(CaptureError::Truncated("802.11 header"))?;
    let ethertype = llc
        .get(6..8)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .ok_or(CaptureError::Truncated("LLC/SNAP header"))?;
    if llc[..3] != [0xAA, 0xAA, 0x03] || ethertype != ETHERTYPE_WSMP {
        return Err(CaptureError::NotWsmp(ethertype));
    }
    Ok(&llc[8..])
}

/// Writes WSMs to a pcap stream with link type IEEE802_11_RADIOTAP.
#[derive(Debug)]
pub struct WsmPcapWriter<W: Write> {
    writer: PcapWriter<W>,
    sequence: u16,
    scratch: Vec<u8>,
}

impl<W: Write> WsmPcapWriter<W> {
    /// Starts a capture (writes the global header).
    pub fn new(writer: W) -> Result<Self, PcapError> {
        let header = PcapHeader {
            datalink: DataLink::IEEE802_11_RADIOTAP,
            ..PcapHeader::default()
        };
        Ok(WsmPcapWriter {
            writer: PcapWriter::with_header(writer, header)?,
            sequence: 0,
            scratch: Vec::with_capacity(512),
        })
    }

    /// Writes one WSM with timestamp `time` (since the Unix epoch).
    pub fn write_wsm(
        &mut self,
        time: Duration,
        meta: &RadioMeta,
        wsm: &[u8],
    ) -> Result<(), PcapError> {
        self.scratch.clear();
        frame_wsm(meta, self.sequence, wsm, &mut self.scratch);
        self.sequence = (self.sequence + 1) & 0x0FFF;
        let len = self.scratch.len() as u32;
        self.writer
            .write_packet(&PcapPacket::new(time, len, &self.scratch))?;
        Ok(())
    }

    /// Finishes the capture and returns the underlying writer.
    ///
    /// ```
    /// # use v2x_io::pcap::*;
    /// let meta = RadioMeta { channel: 172, signal_dbm: -70, source: [2, 0, 0, 0, 0, 1] };
    /// let mut frame = Vec::new();
    /// frame_wsm(&meta, 7, &[0x03, 0x00, 0x20, 0x00], &mut frame);
    /// assert_eq!(wsm_from_radiotap(&frame), Ok(&[0x03, 0x00, 0x20, 0x00][..]));
    /// ```
    pub fn into_inner(self) -> W {
        self.writer.into_writer()
    }
}

/// The MAC address a capture shows for an emulated node:
/// `02:00:<id, big-endian>` (locally administered).
pub fn node_mac(id: NodeId) -> [u8; 6] {
    let b = id.0.to_be_bytes();
    [0x02, 0x00, b[0], b[1], b[2], b[3]]
}

/// A node's capture, as every runner writes it: each transmission at its
/// transmit time with the transmit power, each reception at its delivery
/// time with the received power (the transmit power where the model has
/// none). A write error stops the capture (logged once), never the node.
#[derive(Debug)]
pub struct PcapTap<W: Write> {
    writer: WsmPcapWriter<W>,
    frames: u64,
    failed: bool,
}

impl<W: Write> PcapTap<W> {
    /// A tap writing to `writer`.
    pub fn new(writer: WsmPcapWriter<W>) -> Self {
        PcapTap {
            writer,
            frames: 0,
            failed: false,
        }
    }

    /// Records a transmission.
    pub fn sent(&mut self, tx: &Transmit) {
        let radio = RadioMeta {
            channel: tx.meta.channel,
            signal_dbm: dbm_i8(tx.meta.tx_power_dbm),
            source: node_mac(tx.meta.sender),
        };
        self.write(tx.meta.tx_time, &radio, &tx.wsm);
    }

    /// Records a reception.
    pub fn received(&mut self, rx: &RxInfo, wsm: &[u8]) {
        let radio = RadioMeta {
            channel: rx.channel,
            signal_dbm: rx.signal_dbm(),
            source: node_mac(rx.sender),
        };
        self.write(rx.at, &radio, wsm);
    }

    fn write(&mut self, at: Instant, radio: &RadioMeta, wsm: &[u8]) {
        if self.failed {
            return;
        }
        match self
            .writer
            .write_wsm(Duration::from_micros(at.micros()), radio, wsm)
        {
            Ok(()) => self.frames += 1,
            Err(e) => {
                self.failed = true;
                tracing::error!(error = %e, "pcap write failed; capture stopped");
            }
        }
    }

    /// Frames written.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Whether a write failed (and the capture stopped).
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.writer.into_inner()
    }
}
