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
//! Frames from several captures are merged by capture time (stable: ties in
//! the order given). Each is sent at `start + (t - t0) / speed` on the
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
    /// Replay this many times faster than captured (2: half the spacing).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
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

/// The WSMs of `path`, and how many frames held none.
fn read_capture(path: &std::path::Path) -> anyhow::Result<(Vec<Frame>, u64)> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut reader =
        PcapReader::new(file).with_context(|| format!("{}: not a pcap", path.display()))?;
    let link = reader.header().datalink;
    if link != DataLink::IEEE802_11_RADIOTAP {
        bail!(
            "{}: link type {link:?}; replay reads radiotap + 802.11 captures (DLT 127)",
            path.display()
        );
    }
    let (mut frames, mut skipped) = (Vec::new(), 0);
    while let Some(packet) = reader.next_packet() {
        let packet = packet.with_context(|| format!("{}: truncated", path.display()))?;
        let data = &packet.data;
        let Ok(wsm) = v2x_io::pcap::wsm_from_radiotap(data) else {
            skipped += 1;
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
        frames.push(Frame {
            time: packet.timestamp,
            source,
            wsm: wsm.to_vec(),
        });
    }
    Ok((frames, skipped))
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
    v2x_io::transport::delivery::sleep_until(at, Duration::from_micros(200));
}

/// Runs `v2x replay`.
pub fn replay_cmd(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 1.0e6) {
        bail!("--speed must be a positive number, got {}", args.speed);
    }
    let mut frames = Vec::new();
    let mut skipped = 0;
    for path in &args.pcaps {
        let (f, s) = read_capture(path)?;
        frames.extend(f);
        skipped += s;
    }
    // Stable: ties keep the order given.
    frames.sort_by_key(|f| f.time);
    if let Some(n) = args.limit {
        frames.truncate(n);
    }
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
    let mut late = Vec::with_capacity(frames.len());
    let mut unparsed = 0;
    let t0 = frames.first().map_or(Duration::ZERO, |f| f.time);
    let start = Instant::now() + Duration::from_millis(20);
    for frame in &frames {
        let due = start + frame.time.saturating_sub(t0).div_f64(args.speed);
        wait_until(due);
        late.push(Instant::now().saturating_duration_since(due).as_micros() as u64);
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
    let mut sorted = late.clone();
    sorted.sort_unstable();
    let pct = |p: f64| {
        v2x_node::counts::percentile_rank(sorted.len() as u64, p)
            .and_then(|r| sorted.get(r as usize).copied())
            .unwrap_or(0)
    };
    let report = Report {
        frames: frames.len(),
        skipped_not_wsm: skipped,
        unparsed,
        speed: args.speed,
        duration_s,
        late_us_p50: pct(50.0),
        late_us_p99: pct(99.0),
        late_us_max: sorted.last().copied().unwrap_or(0),
        sinks: sinks.iter_mut().map(Sink::stats).collect(),
        multicast: mstats,
    };
    let mut out = std::io::stdout().lock();
    serde_json::to_writer(&mut out, &report)?;
    writeln!(out)?;
    Ok(ExitCode::SUCCESS)
}
