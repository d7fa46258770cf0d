//! `v2x replay PCAP... --to SINK|multicast`: sends the WSMs of captures
//! (radiotap + 802.11 + LLC/SNAP + WSMP, as our nodes and DSRC radios
//! write them) with their original spacing, scaled by `--speed`.
//!
//! - `--to SINK` (the `--forward` syntax of the emulators,
//!   [`v2x_io::forward::SinkSpec`]): each frame in the sink's form, if its
//!   filter takes it, to the ODE, V2X Hub or any UDP receiver;
//! - `--to multicast`: each frame as one of our link frames on the
//!   emulation's multicast group (`--group`, `--port`, `--iface`), sender
//!   id from the capture's transmitter MAC (`02:00:` + id), sent now from
//!   `--position`, so that our own `obu-agent` and `rsu-emulator` receive
//!   them through their link model.
//!
//! Frames from several captures are merged by capture time (ties in the
//! order given), read a frame at a time. Each is sent its captured gap
//! after the one before, over `speed` and at most `--max-gap`, on the
//! monotonic clock: a sleep to just before, then a spin, so the spacing is
//! kept to well under a millisecond. Frames that hold no WSM are counted
//! and skipped.

use std::io::Write;
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use pcap_file::pcap::PcapReader;
use pcap_file::DataLink;
use v2x_io::forward::{wsm_parts, Sink, SinkSpec, SinkStats};
use v2x_io::transport::{TransportConfig, DEFAULT_GROUP, DEFAULT_PORT};
use v2x_node::{GeoPos, NodeId, TxMeta};
use v2x_radio::LinkFrameRepr;

/// Where replayed frames go.
#[derive(Debug, Clone)]
pub enum Target {
    /// A UDP receiver, in a form.
    Sink(SinkSpec),
    /// Our link frames on the emulation's multicast group.
    Multicast,
}

impl std::str::FromStr for Target {
    type Err = v2x_io::forward::SinkSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "multicast" {
            Ok(Target::Multicast)
        } else {
            s.parse().map(Target::Sink)
        }
    }
}

/// `v2x replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Captures (pcap, radiotap link type) to replay, merged by time.
    #[arg(required = true)]
    pub pcaps: Vec<PathBuf>,
    /// Where to (repeatable): `FORM:HOST:PORT` (FORM bare, dot2, wsmp), a
    /// preset `ode-bsm`, `ode-tim`, `ode-generic`, `v2xhub` [`:HOST[:PORT]`],
    /// or `multicast` (our link frames on `--group`/`--port`).
    #[arg(long = "to", required = true, value_name = "SINK|multicast")]
    pub to: Vec<Target>,
    /// Replay this many times faster than captured (2: half the spacing;
    /// 0.001 to 1,000,000).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Longest wait between two frames, wall seconds after `--speed` (0.001
    /// to 3600): a longer gap in the capture (a pause, captures of
    /// different days merged) is shortened to this and counted
    /// (`gaps_shortened`), so a replay never sits idle for hours.
    #[arg(long, value_name = "SECONDS", default_value_t = 5.0)]
    pub max_gap: f64,
    /// Only the first N frames (after merging).
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// Multicast group for `--to multicast`.
    #[arg(long, default_value_t = DEFAULT_GROUP)]
    pub group: Ipv4Addr,
    /// UDP port for `--to multicast`.
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// Interface address to send multicast on.
    #[arg(long, default_value_t = Ipv4Addr::LOCALHOST)]
    pub iface: Ipv4Addr,
    /// Transmitter position the link frames carry, `LAT,LON[,ALT_M]`
    /// (needed for `--to multicast`: receivers apply their radio model
    /// from it).
    #[arg(long, value_name = "LAT,LON[,ALT_M]")]
    pub position: Option<String>,
    /// Transmit power the link frames carry, dBm.
    #[arg(long, default_value_t = 20.0)]
    pub tx_power_dbm: f64,
}

/// One captured WSM.
#[derive(Debug, Clone)]
struct Frame {
    time: Duration,
    source: [u8; 6],
    wsm: Vec<u8>,
}

/// One capture read a frame at a time (a capture is never loaded whole).
struct Capture {
    path: PathBuf,
    reader: PcapReader<std::fs::File>,
    /// Its next WSM, if any.
    next: Option<Frame>,
    /// Time of the last frame taken (to count frames out of time order).
    last: Duration,
}

/// What the captures held besides their WSMs.
#[derive(Debug, Default)]
struct ReadStats {
    skipped_not_wsm: u64,
    /// Frames earlier than the one before them in their capture: sent at
    /// once, in file order.
    out_of_order: u64,
    /// Captures that ended in a record cut short (a capture whose writer was
    /// killed): read up to it.
    truncated: u64,
}

impl Capture {
    fn open(path: &std::path::Path) -> anyhow::Result<Self> {
        let file =
            std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
        let reader =
            PcapReader::new(file).with_context(|| format!("{}: not a pcap", path.display()))?;
        let link = reader.header().datalink;
        if link != DataLink::IEEE802_11_RADIOTAP {
            bail!(
                "{}: link type {link:?}; replay reads radiotap + 802.11 captures (DLT 127)",
                path.display()
            );
        }
        Ok(Capture {
            path: path.to_owned(),
            reader,
            next: None,
            last: Duration::ZERO,
        })
    }

    /// Reads up to the next WSM (`self.next`), counting what is skipped.
    fn advance(&mut self, stats: &mut ReadStats) {
        self.next = None;
        while let Some(packet) = self.reader.next_packet() {
            let packet = match packet {
                Ok(packet) => packet,
                Err(e) => {
                    if v2x_io::pcap::cut_short(&e) {
                        tracing::warn!(capture = %self.path.display(), "record cut short: the capture ends there");
                    } else {
                        tracing::warn!(capture = %self.path.display(), error = %e, "unreadable record: the capture ends there");
                    }
                    stats.truncated += 1;
                    return;
                }
            };
            let data = &packet.data;
            let Ok(wsm) = v2x_io::pcap::wsm_from_radiotap(data) else {
                stats.skipped_not_wsm += 1;
                continue;
            };
            // 802.11 addr2 (the transmitter) after the radiotap header.
            let rt = data
                .get(2..4)
                .map_or(0, |b| usize::from(u16::from_le_bytes([b[0], b[1]])));
            let mut source = [0u8; 6];
            if let Some(mac) = data.get(rt + 10..rt + 16) {
                source.copy_from_slice(mac);
            }
            self.next = Some(Frame {
                time: packet.timestamp,
                source,
                wsm: wsm.to_vec(),
            });
            return;
        }
    }
}

/// The captures merged by time, one frame at a time: the earliest next frame
/// of any capture, ties in the order the captures were given (so a merge of
/// time-ordered captures is their stable sort by time).
struct Merged {
    captures: Vec<Capture>,
    stats: ReadStats,
}

impl Merged {
    fn open(paths: &[PathBuf]) -> anyhow::Result<Self> {
        let mut stats = ReadStats::default();
        let mut captures = Vec::with_capacity(paths.len());
        for path in paths {
            let mut c = Capture::open(path)?;
            c.advance(&mut stats);
            captures.push(c);
        }
        Ok(Merged { captures, stats })
    }
}

impl Iterator for Merged {
    type Item = Frame;

    fn next(&mut self) -> Option<Frame> {
        let k = self
            .captures
            .iter()
            .enumerate()
            .filter_map(|(k, c)| c.next.as_ref().map(|f| (f.time, k)))
            .min()?
            .1;
        let c = &mut self.captures[k];
        let frame = c.next.take()?;
        if frame.time < c.last {
            self.stats.out_of_order += 1;
        }
        c.last = c.last.max(frame.time);
        c.advance(&mut self.stats);
        Some(frame)
    }
}

/// How late frames went out, µs: exact to 1 µs below 100 ms, to 1 ms above
/// (fixed memory however long the replay).
struct Lateness {
    fine: Vec<u64>,
    coarse: std::collections::BTreeMap<u64, u64>,
    n: u64,
    max: u64,
}

impl Lateness {
    const FINE_US: u64 = 100_000;

    fn new() -> Self {
        Lateness {
            fine: vec![0; Self::FINE_US as usize],
            coarse: Default::default(),
            n: 0,
            max: 0,
        }
    }

    fn add(&mut self, us: u64) {
        self.n += 1;
        self.max = self.max.max(us);
        match self.fine.get_mut(us as usize) {
            Some(c) => *c += 1,
            None => *self.coarse.entry(us / 1000 * 1000).or_default() += 1,
        }
    }

    /// The `p` percentile ([`v2x_node::counts::percentile_rank`]'s rank).
    fn percentile(&self, p: f64) -> u64 {
        let Some(rank) = v2x_node::counts::percentile_rank(self.n, p) else {
            return 0;
        };
        let mut seen = 0;
        let fine = self.fine.iter().enumerate().map(|(us, c)| (us as u64, *c));
        for (us, count) in fine.chain(self.coarse.iter().map(|(us, c)| (*us, *c))) {
            seen += count;
            if seen > rank {
                return us;
            }
        }
        self.max
    }
}

fn parse_position(s: &str) -> anyhow::Result<GeoPos> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--position {s:?}: LAT,LON[,ALT_M]"))?;
    let (lat, lon, alt) = match v[..] {
        [lat, lon] => (lat, lon, 0.0),
        [lat, lon, alt] => (lat, lon, alt),
        _ => bail!("--position {s:?}: LAT,LON[,ALT_M]"),
    };
    if !(lat.abs() <= 90.0 && lon.abs() <= 180.0 && alt.is_finite()) {
        bail!("--position {s:?}: out of range");
    }
    let mut pos = GeoPos::new(lat, lon);
    pos.alt_m = alt;
    Ok(pos)
}

/// The emulated node a transmitter MAC names: `02:00:` + id, else the
/// MAC's last four octets.
fn node_of(mac: &[u8; 6]) -> NodeId {
    NodeId(u32::from_be_bytes([mac[2], mac[3], mac[4], mac[5]]))
}

/// What a multicast target did.
#[derive(Debug, Default, serde::Serialize)]
struct MulticastStats {
    group: String,
    sent: u64,
    failed: u64,
}

/// `v2x replay`'s report (stdout, one JSON object).
#[derive(Debug, serde::Serialize)]
struct Report {
    frames: usize,
    skipped_not_wsm: u64,
    unparsed: u64,
    speed: f64,
    /// Gaps longer than `--max-gap`, shortened to it.
    gaps_shortened: u64,
    /// Frames earlier than the one before them in their own capture.
    out_of_order: u64,
    /// Captures that ended in a record cut short.
    truncated_captures: u64,
    duration_s: f64,
    /// How late each frame went out against its schedule, µs.
    late_us_p50: u64,
    late_us_p99: u64,
    late_us_max: u64,
    sinks: Vec<SinkStats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    multicast: Option<MulticastStats>,
}

/// Waits until `at`: sleeps (timer slack 1 ns) to 200 µs before, then
/// spins. (A longer spin does not help on a loaded machine: a spinning
/// thread uses up its slice and is preempted, while a thread waking from
/// sleep preempts; 1 ms of spin made the p99 lateness 2.4-3.9 ms where
/// 200 µs gave 0.3-2.4 ms with both cores busy.)
fn wait_until(at: Instant) {
    v2x_io::transport::clock::sleep_until(at, Duration::from_micros(200));
}

/// Runs `v2x replay`.
pub fn replay_cmd(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    if !(args.speed.is_finite() && (1.0e-3..=1.0e6).contains(&args.speed)) {
        bail!(
            "--speed must be a number in [0.001, 1000000], got {}",
            args.speed
        );
    }
    if !(args.max_gap.is_finite() && (1.0e-3..=3600.0).contains(&args.max_gap)) {
        bail!(
            "--max-gap must be a number of seconds in [0.001, 3600], got {}",
            args.max_gap
        );
    }
    let max_gap = Duration::from_secs_f64(args.max_gap);
    let mut merged = Merged::open(&args.pcaps)?;
    let mut sinks = Vec::new();
    let mut multicast = None;
    for target in &args.to {
        match target {
            Target::Sink(spec) => {
                sinks.push(Sink::open(spec.clone()).with_context(|| format!("--to {}", spec.name))?)
            }
            Target::Multicast if multicast.is_none() => {
                let Some(position) = &args.position else {
                    bail!("--to multicast needs --position LAT,LON[,ALT_M] (the transmitter's, for the receivers' radio model)");
                };
                let position = parse_position(position)?;
                let config = TransportConfig {
                    group: args.group,
                    port: args.port,
                    iface: args.iface,
                    ..TransportConfig::default()
                };
                let (socket, dest) = v2x_io::transport::group_sender(&config)
                    .with_context(|| format!("--to multicast ({}:{})", args.group, args.port))?;
                multicast = Some((socket, dest, position));
            }
            Target::Multicast => {}
        }
    }
    let mut mstats = multicast.as_ref().map(|(_, dest, _)| MulticastStats {
        group: dest.to_string(),
        ..MulticastStats::default()
    });
    let mut seqs: std::collections::HashMap<NodeId, u32> = Default::default();
    let mut buf = Vec::with_capacity(2048);
    let mut late = Lateness::new();
    let (mut unparsed, mut frames, mut gaps_shortened) = (0, 0usize, 0u64);
    let start = Instant::now() + Duration::from_millis(20);
    // The schedule: each frame its captured gap after the one before, over
    // `--speed`, at most `--max-gap`.
    let (mut due, mut previous) = (start, None);
    for frame in merged.by_ref() {
        if args.limit.is_some_and(|n| frames >= n) {
            break;
        }
        frames += 1;
        if let Some(prev) = previous {
            let gap = frame.time.saturating_sub(prev).div_f64(args.speed);
            if gap > max_gap {
                gaps_shortened += 1;
            }
            due += gap.min(max_gap);
        }
        previous = Some(frame.time);
        wait_until(due);
        late.add(Instant::now().saturating_duration_since(due).as_micros() as u64);
        match wsm_parts(&frame.wsm) {
            Ok(parts) => {
                for sink in &mut sinks {
                    sink.offer(&parts);
                }
            }
            Err(e) => {
                unparsed += u64::from(!sinks.is_empty());
                tracing::debug!(error = %e, "frame not forwarded to the sinks");
            }
        }
        if let (Some((socket, dest, position)), Some(stats)) = (&multicast, &mut mstats) {
            let sender = node_of(&frame.source);
            let seq = seqs.entry(sender).or_default();
            *seq = seq.wrapping_add(1);
            let channel = v2x_codec::ieee1609dot2::unwrap_wsm(&frame.wsm)
                .ok()
                .and_then(|u| u.wsmp.options.channel)
                .unwrap_or(172);
            let meta = TxMeta {
                sender,
                seq: *seq,
                tx_time: v2x_io::transport::unix_now(),
                position: *position,
                tx_power_dbm: args.tx_power_dbm,
                channel,
            };
            buf.clear();
            LinkFrameRepr { meta }.emit(&frame.wsm, &mut buf);
            match socket.send_to(&buf, dest) {
                Ok(_) => stats.sent += 1,
                Err(e) => {
                    stats.failed += 1;
                    tracing::warn!(error = %e, "multicast send failed");
                }
            }
        }
    }
    let duration_s = start.elapsed().as_secs_f64();
    let report = Report {
        frames,
        skipped_not_wsm: merged.stats.skipped_not_wsm,
        unparsed,
        speed: args.speed,
        gaps_shortened,
        out_of_order: merged.stats.out_of_order,
        truncated_captures: merged.stats.truncated,
        duration_s,
        late_us_p50: late.percentile(50.0),
        late_us_p99: late.percentile(99.0),
        late_us_max: late.max,
        sinks: sinks.iter_mut().map(Sink::stats).collect(),
        multicast: mstats,
    };
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, &report)?;
    writeln!(out)?;
    Ok(ExitCode::SUCCESS)
}
