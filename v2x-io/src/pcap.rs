//! pcap captures of WSMs, framed as a DSRC radio would hand them to Wireshark:
//! radiotap (channel frequency, signal level) + 802.11 QoS data outside the
//! context of a BSS (OCB: wildcard BSSID, broadcast) + LLC/SNAP with
//! EtherType 0x88DC (WSMP) + the WSM.

use std::io::{self, Write};
use std::time::Duration;

use pcap_file::pcap::PcapHeader;
use pcap_file::{DataLink, Endianness, TsResolution};

use v2x_node::node::{dbm_i8, RxInfo, Transmit};
use v2x_node::types::{Instant, NodeId};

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
    /// The global header could not be made.
    #[error("pcap: {0}")]
    Pcap(#[from] pcap_file::PcapError),
    /// The underlying writer failed before taking any octet of the record:
    /// the capture still ends in a whole record.
    #[error("pcap: writing a record failed: {0}")]
    Io(#[source] io::Error),
    /// The underlying writer failed part-way through a record (a short
    /// write, then an error: a full disk): the capture ends in a record cut
    /// short, which readers skip; the writer writes nothing more.
    #[error("pcap: record cut short after {written} of {len} octets: {source}")]
    Torn {
        /// Octets of the record the writer took.
        written: usize,
        /// Octets of the record.
        len: usize,
        /// The error that stopped it.
        #[source]
        source: io::Error,
    },
    /// A record was cut short before: nothing is written after it.
    #[error("pcap: the capture stopped at a record cut short")]
    Stopped,
    /// A timestamp past the format's 32-bit seconds (year 2106).
    #[error("pcap: timestamp {0:?} past the format's 32-bit seconds")]
    Timestamp(Duration),
    /// A frame longer than a record holds.
    #[error("pcap: frame of {0} octets is longer than the snapshot length {SNAPLEN}")]
    TooLong(usize),
}

/// Snapshot length of our captures (the longest record they hold).
pub const SNAPLEN: u32 = 65535;

/// Octets of the pcap global header.
pub const GLOBAL_HEADER_LEN: usize = 24;
/// Octets of a pcap record header (before the record's packet).
pub const RECORD_HEADER_LEN: usize = 16;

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

/// Whether a capture reader's error is a record cut short at the end of
/// the capture (a writer stopped part-way through it: killed, or out of
/// disk), which readers report and skip, keeping the records before it.
pub fn cut_short(e: &pcap_file::PcapError) -> bool {
    matches!(e, pcap_file::PcapError::IoError(e) if e.kind() == io::ErrorKind::UnexpectedEof)
}

/// Writes WSMs to a pcap stream with link type IEEE802_11_RADIOTAP.
///
/// Each record (its 16-octet header and the frame) is made in one buffer
/// and handed to the writer in one write, and so is the global header: on
/// an unbuffered [`std::fs::File`] that is one write(2) per record, so a
/// process killed at any moment (SIGKILL) leaves a capture of whole
/// records. (pcap-file's own writer hands a record on in five writes, which
/// a `BufWriter` splits at its buffer's end; a `BufWriter` under this one
/// passes whole records on, but holds back the last of them.) A write that
/// fails part-way through a record ([`PcapError::Torn`]) stops the writer:
/// nothing follows the record cut short, which readers skip
/// ([`cut_short`]).
#[derive(Debug)]
pub struct WsmPcapWriter<W: Write> {
    writer: W,
    sequence: u16,
    record: Vec<u8>,
    /// Octets of the stream up to the end of the last whole record.
    whole: u64,
    torn: bool,
    /// The global header could not be written: nothing is.
    stopped: bool,
}

impl<W: Write> WsmPcapWriter<W> {
    /// Starts a capture (writes the global header, big-endian, microsecond
    /// timestamps).
    pub fn new(writer: W) -> Result<Self, PcapError> {
        let (this, header) = Self::start(writer);
        header.map(|()| this)
    }

    /// As [`Self::new`], but a failure to write the global header (a full
    /// disk) gives a writer that writes nothing (every record
    /// [`PcapError::Stopped`]) beside the error, so that a run can go on
    /// without its capture and say so.
    pub fn start(writer: W) -> (Self, Result<(), PcapError>) {
        let header = PcapHeader {
            datalink: DataLink::IEEE802_11_RADIOTAP,
            snaplen: SNAPLEN,
            ts_resolution: TsResolution::MicroSecond,
            endianness: Endianness::Big,
            ..PcapHeader::default()
        };
        let mut record = Vec::with_capacity(512);
        let encoded = header.write_to(&mut record).map(|_| ());
        let mut this = WsmPcapWriter {
            writer,
            sequence: 0,
            record,
            whole: 0,
            torn: false,
            stopped: false,
        };
        let written = encoded
            .map_err(PcapError::from)
            .and_then(|()| this.write_record());
        this.stopped = written.is_err();
        (this, written)
    }

    /// Whether it writes nothing more (its header failed, or a record was
    /// cut short).
    pub fn is_stopped(&self) -> bool {
        self.stopped || self.torn
    }

    /// Writes one WSM with timestamp `time` (since the Unix epoch).
    pub fn write_wsm(
        &mut self,
        time: Duration,
        meta: &RadioMeta,
        wsm: &[u8],
    ) -> Result<(), PcapError> {
        if self.is_stopped() {
            return Err(PcapError::Stopped);
        }
        self.record.clear();
        self.record.resize(RECORD_HEADER_LEN, 0);
        frame_wsm(meta, self.sequence, wsm, &mut self.record);
        let len = self.record.len() - RECORD_HEADER_LEN;
        let incl = u32::try_from(len)
            .ok()
            .filter(|l| *l <= SNAPLEN)
            .ok_or(PcapError::TooLong(len))?;
        self.sequence = (self.sequence + 1) & 0x0FFF;
        let secs = u32::try_from(time.as_secs()).map_err(|_| PcapError::Timestamp(time))?;
        let header = &mut self.record[..RECORD_HEADER_LEN];
        header[0..4].copy_from_slice(&secs.to_be_bytes());
        header[4..8].copy_from_slice(&time.subsec_micros().to_be_bytes());
        header[8..12].copy_from_slice(&incl.to_be_bytes());
        header[12..16].copy_from_slice(&incl.to_be_bytes());
        self.write_record()
    }

    /// Hands `self.record` to the writer whole: writes until all of it is
    /// taken (a short write is followed by the rest), telling a failure
    /// before its first octet from one part-way through.
    fn write_record(&mut self) -> Result<(), PcapError> {
        let mut written = 0;
        while written < self.record.len() {
            let failure = match self.writer.write(&self.record[written..]) {
                Ok(0) => io::Error::from(io::ErrorKind::WriteZero),
                Ok(n) => {
                    written += n;
                    continue;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => e,
            };
            if written == 0 {
                return Err(PcapError::Io(failure));
            }
            self.torn = true;
            return Err(PcapError::Torn {
                written,
                len: self.record.len(),
                source: failure,
            });
        }
        self.whole += written as u64;
        Ok(())
    }

    /// Octets of the capture up to the end of its last whole record (the
    /// global header included): the length to cut a torn capture back to.
    pub fn whole_len(&self) -> u64 {
        self.whole
    }

    /// Whether a record was cut short (and the writer stopped there).
    pub fn torn(&self) -> bool {
        self.torn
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
        self.writer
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
            failed: writer.is_stopped(),
            writer,
            frames: 0,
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

#[cfg(test)]
mod tests {
    use super::*;

    const META: RadioMeta = RadioMeta {
        channel: 172,
        signal_dbm: -70,
        source: [2, 0, 0, 0, 0, 1],
    };

    /// A writer that takes at most `chunk` octets a call and `room` in all,
    /// then fails as a full disk does.
    struct Cramped {
        out: Vec<u8>,
        chunk: usize,
        room: usize,
    }

    impl Write for Cramped {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let n = buf.len().min(self.chunk).min(self.room - self.out.len());
            if n == 0 && !buf.is_empty() {
                return Err(io::Error::from_raw_os_error(28)); // ENOSPC
            }
            self.out.extend_from_slice(&buf[..n]);
            Ok(n)
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// The records of a capture we wrote (big-endian), as
    /// (seconds, microseconds, packet); panics unless the capture is whole.
    fn records(capture: &[u8]) -> Vec<(u32, u32, Vec<u8>)> {
        assert_eq!(capture[..4], [0xA1, 0xB2, 0xC3, 0xD4], "big-endian, µs");
        let word = |at: usize| u32::from_be_bytes(capture[at..at + 4].try_into().unwrap());
        let mut at = GLOBAL_HEADER_LEN;
        let mut out = Vec::new();
        while at < capture.len() {
            let incl = word(at + 8) as usize;
            let end = at + RECORD_HEADER_LEN + incl;
            assert!(end <= capture.len(), "record at {at} cut short");
            assert_eq!(word(at + 12) as usize, incl);
            out.push((word(at), word(at + 4), capture[end - incl..end].to_vec()));
            at = end;
        }
        out
    }

    fn wsm(i: usize) -> Vec<u8> {
        vec![i as u8; 40 + i]
    }

    #[test]
    fn records_read_back_with_pcap_file() {
        let mut w = WsmPcapWriter::new(Vec::new()).unwrap();
        for i in 0..3 {
            w.write_wsm(
                Duration::new(1_700_000_000 + i as u64, 250_000),
                &META,
                &wsm(i),
            )
            .unwrap();
        }
        let bytes = w.into_inner();
        // Octet for octet what pcap-file's writer makes of the same frames.
        let header = PcapHeader {
            datalink: DataLink::IEEE802_11_RADIOTAP,
            ..PcapHeader::default()
        };
        let mut theirs = pcap_file::pcap::PcapWriter::with_header(Vec::new(), header).unwrap();
        for i in 0..3 {
            let mut frame = Vec::new();
            frame_wsm(&META, i as u16, &wsm(i), &mut frame);
            let at = Duration::new(1_700_000_000 + i as u64, 250_000);
            theirs
                .write_packet(&pcap_file::pcap::PcapPacket::new(
                    at,
                    frame.len() as u32,
                    &frame,
                ))
                .unwrap();
        }
        assert_eq!(bytes, theirs.into_writer());
        let mut reader = pcap_file::pcap::PcapReader::new(&bytes[..]).unwrap();
        assert_eq!(reader.header().datalink, DataLink::IEEE802_11_RADIOTAP);
        for i in 0..3 {
            let p = reader.next_packet().unwrap().unwrap();
            assert_eq!(
                p.timestamp,
                Duration::new(1_700_000_000 + i as u64, 250_000)
            );
            assert_eq!(wsm_from_radiotap(&p.data).unwrap(), wsm(i));
        }
        assert!(reader.next_packet().is_none());
    }

    /// A writer taking a few octets a call gets every record whole; one that
    /// runs out of room part-way through a record reports it, and nothing
    /// is written after it: the capture is its whole records and the one
    /// record cut short, which `whole_len` cuts off.
    #[test]
    fn short_writes_leave_whole_records_and_a_full_disk_stops_at_the_torn_one() {
        let mut w = WsmPcapWriter::new(Cramped {
            out: Vec::new(),
            chunk: 7,
            room: usize::MAX,
        })
        .unwrap();
        for i in 0..5 {
            w.write_wsm(Duration::from_secs(1), &META, &wsm(i)).unwrap();
        }
        assert_eq!(w.whole_len() as usize, w.writer.out.len());
        let got = records(&w.into_inner().out);
        assert_eq!(got.len(), 5);

        // Room for the header, two records and part of the third.
        let mut full = Vec::new();
        {
            let mut whole = WsmPcapWriter::new(&mut full).unwrap();
            for i in 0..3 {
                whole
                    .write_wsm(Duration::from_secs(1), &META, &wsm(i))
                    .unwrap();
            }
        }
        let two = records(&full)[..2]
            .iter()
            .map(|(.., p)| RECORD_HEADER_LEN + p.len())
            .sum::<usize>()
            + GLOBAL_HEADER_LEN;
        let mut w = WsmPcapWriter::new(Cramped {
            out: Vec::new(),
            chunk: 7,
            room: two + 30,
        })
        .unwrap();
        for i in 0..2 {
            w.write_wsm(Duration::from_secs(1), &META, &wsm(i)).unwrap();
        }
        let e = w
            .write_wsm(Duration::from_secs(1), &META, &wsm(2))
            .unwrap_err();
        assert!(matches!(e, PcapError::Torn { written: 30, .. }), "{e}");
        assert!(e.to_string().contains("cut short after 30 of"), "{e}");
        assert!(w.torn());
        assert!(matches!(
            w.write_wsm(Duration::from_secs(1), &META, &wsm(3)),
            Err(PcapError::Stopped)
        ));
        assert_eq!(w.whole_len() as usize, two);
        let mut out = w.into_inner().out;
        assert_eq!(out.len(), two + 30, "nothing written after the torn record");
        out.truncate(two);
        assert_eq!(records(&out).len(), 2);
    }

    /// A failure before the record's first octet leaves the capture whole.
    #[test]
    fn a_failure_before_the_record_leaves_it_whole() {
        let mut w = WsmPcapWriter::new(Cramped {
            out: Vec::new(),
            chunk: 1000,
            room: GLOBAL_HEADER_LEN,
        })
        .unwrap();
        let e = w
            .write_wsm(Duration::from_secs(1), &META, &wsm(0))
            .unwrap_err();
        assert!(matches!(e, PcapError::Io(_)), "{e}");
        assert!(!w.torn());
        assert_eq!(w.whole_len() as usize, GLOBAL_HEADER_LEN);
        assert!(records(&w.into_inner().out).is_empty());
    }

    /// The tap stops at the first failure and says so.
    #[test]
    fn the_tap_stops_at_a_torn_record() {
        let writer = WsmPcapWriter::new(Cramped {
            out: Vec::new(),
            chunk: 1000,
            room: GLOBAL_HEADER_LEN + 10,
        })
        .unwrap();
        let mut tap = PcapTap::new(writer);
        let rx = RxInfo {
            sender: NodeId(3),
            seq: 0,
            tx_time: Instant::from_micros(2),
            position: v2x_node::types::GeoPos::default(),
            tx_power_dbm: 20.0,
            channel: 172,
            rx_power_dbm: Some(-70.0),
            at: Instant::from_micros(5),
        };
        tap.received(&rx, &wsm(0));
        tap.received(&rx, &wsm(1));
        assert!(tap.failed());
        assert_eq!(tap.frames(), 0);
        assert_eq!(tap.into_inner().out.len(), GLOBAL_HEADER_LEN + 10);
    }
}
