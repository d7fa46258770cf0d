//! `v2x link ...`: look at the link a scenario describes.
//!
//! `v2x link characterize` sends frames from one transmitter to one receiver
//! at each of a set of distances through the scenario's radio model (the
//! same `v2x_radio::RadioModel` the emulators use) and reports, per distance,
//! the delivery ratio, the longest run of consecutive losses and latency
//! percentiles.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use serde::Serialize;
use v2x_radio::config::LinkModel;
use v2x_node::counts::percentile;
use v2x_node::{GeoPos, Instant, NodeId, TxMeta};
use v2x_radio::{LinkConfig, RadioModel};
use v2x_radio::{LinkDrop, LinkDrops};

use crate::scenario::{apply_set, Scenario};

/// `v2x link`.
#[derive(Debug, Args)]
pub struct LinkArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: LinkCommand,
}

/// The `v2x link` subcommands.
#[derive(Debug, Subcommand)]
pub enum LinkCommand {
    /// Send N frames at each distance through the configured radio model and print the
    /// delivery ratio, the longest loss burst and latency percentiles per distance.
    Characterize(CharacterizeArgs),
}

/// `v2x link characterize`.
#[derive(Debug, Args)]
pub struct CharacterizeArgs {
    /// Scenario file whose `[link]` table to use; default: the `[link]` defaults.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Transmitter-receiver distances (m), comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,100,200,300,400,500,600,700,800,900,1000,1100,1200,1300,1400,1500"
    )]
    pub distances: Vec<f64>,
    /// Frames sent at each distance.
    #[arg(long, default_value_t = 10_000)]
    pub packets: u32,
    /// Seed; default: the scenario's `run.seed`, or 1 without a scenario.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override a scenario key, e.g. `--set link.loss=0.3` (repeatable). Without
    /// `--scenario` only `link.*` keys apply.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Interval between frames (ms): 100 ms is the 10 Hz of BSMs and queue warnings, so
    /// outages in scenario time cover the frames they would in a run.
    #[arg(long, default_value_t = 100)]
    pub interval_ms: u64,
    /// Transmitting node id (selects `[[link.pairs]]` overrides).
    #[arg(long, default_value_t = 1)]
    pub tx: u32,
    /// Receiving node id (selects `[[link.pairs]]` overrides).
    #[arg(long, default_value_t = 2)]
    pub rx: u32,
    /// Print a JSON array instead of a table.
    #[arg(long)]
    pub json: bool,
    /// `link.model = "channel"`: this many more nodes broadcast `--octets` WSMs at
    /// 10 Hz (random phases), placed uniformly within `--contender-radius-m` of the
    /// transmitter; the table then shows collisions, the transmitter's mean channel
    /// access delay and the receiver's channel busy ratio.
    #[arg(long, default_value_t = 0)]
    pub contenders: u32,
    /// Radius (m) of the contenders' disc; default: where a lone frame stops being
    /// decodable on average (`v2x_radio::dot11p::decode_range_m`, 823 m by default).
    #[arg(long)]
    pub contender_radius_m: Option<f64>,
    /// `link.model = "channel"`: WSM length (octets) of every frame, which sets its
    /// airtime (100 octets: 232 µs at 6 Mb/s).
    #[arg(long, default_value_t = 100)]
    pub octets: usize,
}

/// Latency percentiles (ms) over the delivered frames; `None` when none was.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
}

/// What `characterize` measured at one distance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DistanceStats {
    /// Transmitter-receiver distance (m).
    pub distance_m: f64,
    /// Frames sent.
    pub sent: u64,
    /// Frames delivered.
    pub delivered: u64,
    /// `delivered / sent`.
    pub pdr: f64,
    /// Longest run of consecutive lost frames.
    pub longest_burst: u64,
    /// Latency percentiles (ms, nearest rank).
    pub latency_ms: Percentiles,
    /// `channel` only: frames of the pair lost to collisions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collisions: Option<u64>,
    /// `channel` only: the transmitter's mean channel access delay (ms).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub access_delay_ms: Option<f64>,
    /// `channel` only: the receiver's mean channel busy ratio (100 ms windows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub busy_ratio: Option<f64>,
    /// `channel` only: contending nodes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contenders: Option<u32>,
    /// Lost frames by `LossReason::kind()` (table only).
    #[serde(skip)]
    pub drops: LinkDrops,
}

impl DistanceStats {
    /// The row at `distance_m` for `sent` frames, of which those in
    /// `latencies_ms` (sorted) arrived; no channel figures.
    fn new(
        distance_m: f64,
        sent: u64,
        latencies_ms: &[f64],
        longest_burst: u64,
        drops: LinkDrops,
    ) -> Self {
        let delivered = latencies_ms.len() as u64;
        DistanceStats {
            distance_m,
            sent,
            delivered,
            pdr: if sent == 0 {
                0.0
            } else {
                delivered as f64 / sent as f64
            },
            longest_burst,
            latency_ms: Percentiles {
                p50: percentile(latencies_ms, 50.0),
                p95: percentile(latencies_ms, 95.0),
                p99: percentile(latencies_ms, 99.0),
            },
            collisions: None,
            access_delay_ms: None,
            busy_ratio: None,
            contenders: None,
            drops,
        }
    }
}

/// The `channel` runs of `characterize`: the contenders and frame size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contention {
    /// Nodes broadcasting at 10 Hz besides the pair.
    pub contenders: u32,
    /// Their disc's radius around the transmitter (m).
    pub radius_m: f64,
    /// WSM octets of every frame.
    pub octets: usize,
}

/// `characterize` for `link.model = "channel"`: at each distance, a fresh
/// in-memory medium holds the pair and `c.contenders` nodes at the same seeded
/// positions (uniform in the disc around the transmitter), every one sending
/// `c.octets` WSMs (contenders at 10 Hz from a seeded phase, the transmitter
/// every `interval_ms`, each frame up to 5 ms late at random) for `packets` of
/// the transmitter's frames.
pub fn characterize_channel(
    link: &LinkConfig,
    seed: u64,
    distances: &[f64],
    packets: u32,
    interval_ms: u64,
    (tx, rx): (u32, u32),
    c: Contention,
) -> anyhow::Result<Vec<DistanceStats>> {
    use rand::{Rng, SeedableRng};
    use v2x_node::Transmit;
    use v2x_radio::Medium;
    if link.model != LinkModel::Channel {
        bail!(
            "--contenders needs link.model = \"channel\" (the other models have no shared channel)"
        );
    }
    if !(c.radius_m.is_finite() && c.radius_m >= 0.0) {
        bail!(
            "--contender-radius-m: {} is not a distance in metres",
            c.radius_m
        );
    }
    if tx == rx {
        bail!("--tx and --rx must differ");
    }
    let origin = GeoPos::new(40.0, -83.0);
    // Contender positions and phases, the same at every distance.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x636f_6e74);
    let first_id = tx.max(rx) + 1;
    let contenders: Vec<(u32, GeoPos, u64)> = (0..c.contenders)
        .map(|k| {
            let r = c.radius_m * rng.gen::<f64>().sqrt();
            let a = std::f64::consts::TAU * rng.gen::<f64>();
            let phase_us = rng.gen_range(0..100_000u64);
            (
                first_id + k,
                origin.offset(r * a.cos(), r * a.sin(), 0.0),
                phase_us,
            )
        })
        .collect();
    let duration_us = u64::from(packets) * interval_ms * 1000;
    // Every frame is handed over up to JITTER_US after its nominal time, so
    // that the phases of the periodic senders drift against each other (with
    // fixed phases the same frames would meet every period, and the
    // transmitter would sample one instant of the contenders' cycle).
    const JITTER_US: u64 = 5_000;
    let jitter_us = JITTER_US.min(interval_ms * 1000);
    let jitter = |rng: &mut rand_chacha::ChaCha8Rng| {
        if jitter_us == 0 {
            0
        } else {
            rng.gen_range(0..jitter_us)
        }
    };
    // Every send, in time order (ties: the transmitter first, then by id).
    let mut sends: Vec<(u64, u32, u32)> = (0..packets)
        .map(|seq| {
            (
                u64::from(seq) * interval_ms * 1000 + jitter(&mut rng),
                tx,
                seq,
            )
        })
        .collect();
    for &(id, _, phase) in &contenders {
        let mut seq = 0;
        let mut t = phase;
        while t < duration_us.max(1) {
            sends.push((t + jitter(&mut rng), id, seq));
            seq += 1;
            t += 100_000;
        }
    }
    sends.sort_unstable_by_key(|&(t, id, _)| (t, id != tx, id));
    let wsm = bytes::Bytes::from(vec![0u8; c.octets]);
    let mut out = Vec::with_capacity(distances.len());
    for &d in distances {
        if !(d.is_finite() && d >= 0.0) {
            bail!("--distances: {d} is not a distance in metres");
        }
        let mut m = Medium::new(link, seed, Instant::ZERO, origin)?;
        let mut positions = vec![(tx, origin), (rx, origin.offset(0.0, d, 0.0))];
        positions.extend(contenders.iter().map(|&(id, p, _)| (id, p)));
        for &(id, p) in &positions {
            m.add_node(NodeId(id), p)?;
        }
        m.watch_pair(NodeId(tx), NodeId(rx));
        let mut got: Vec<(u32, f64)> = Vec::new();
        let mut collect = |m: &mut Medium, until: Option<Instant>| {
            while let Some(next) = m.poll_timeout() {
                if until.is_some_and(|u| next > u) {
                    break;
                }
                while let Some(dl) = m.poll_delivery(next) {
                    if dl.rx == NodeId(rx) && dl.info.sender == NodeId(tx) {
                        let lat = dl.info.at.micros().saturating_sub(dl.info.tx_time.micros());
                        got.push((dl.info.seq, lat as f64 / 1e3));
                    }
                }
            }
        };
        for &(t, id, seq) in &sends {
            let t = Instant::from_micros(t);
            collect(&mut m, Some(t));
            let position = positions
                .iter()
                .find(|(i, _)| *i == id)
                .map(|(_, p)| *p)
                .unwrap_or(origin);
            m.transmit(
                t,
                &Transmit {
                    meta: TxMeta {
                        sender: NodeId(id),
                        seq,
                        tx_time: t,
                        position,
                        tx_power_dbm: link.tx_power_dbm,
                        channel: link.channel,
                    },
                    wsm: wsm.clone(),
                },
            );
        }
        collect(&mut m, None);
        let report = m.stats_with_channel().channel.context("channel report")?;
        let node = |id: u32| report.nodes.iter().find(|n| n.id == id);
        got.sort_by_key(|g| g.0);
        let (mut longest, mut run, mut next) = (0u64, 0u64, 0u32);
        for &(seq, _) in &got {
            run = u64::from(seq - next);
            longest = longest.max(run);
            next = seq + 1;
        }
        longest = longest.max(run.max(u64::from(packets - next.min(packets))));
        let mut latencies: Vec<f64> = got.iter().map(|g| g.1).collect();
        latencies.sort_by(f64::total_cmp);
        let drops = m.watched_drops().clone();
        out.push(DistanceStats {
            collisions: Some(drops.by_name("collision")),
            access_delay_ms: node(tx).and_then(|n| n.access_delay_ms_mean),
            busy_ratio: node(rx).map(|n| n.cbr_mean),
            contenders: Some(c.contenders),
            ..DistanceStats::new(d, u64::from(packets), &latencies, longest, drops)
        });
    }
    Ok(out)
}

/// Sends `packets` frames every `interval_ms` from node `tx` to node `rx`
/// at each distance (receiver placed north of the transmitter), each distance
/// with a fresh model and the same seed, so distances share their random
/// draws and differ only by distance.
pub fn characterize(
    link: &LinkConfig,
    seed: u64,
    distances: &[f64],
    packets: u32,
    interval_ms: u64,
    (tx, rx): (u32, u32),
) -> anyhow::Result<Vec<DistanceStats>> {
    let origin = GeoPos::new(40.0, -83.0);
    let mut out = Vec::with_capacity(distances.len());
    for &d in distances {
        if !(d.is_finite() && d >= 0.0) {
            bail!("--distances: {d} is not a distance in metres");
        }
        let mut model = RadioModel::new(link, seed, NodeId(rx), Instant::ZERO)?;
        // Due north: `offset` and `distance_m` are then exact inverses (to ~1e-9 m),
        // so a row at 80 m is at 80 m, not a hair short of the Nakagami switch.
        let rx_pos = origin.offset(0.0, d, 0.0);
        let (mut latencies, mut drops) = (Vec::new(), LinkDrops::default());
        let (mut run, mut longest) = (0u64, 0u64);
        for seq in 0..packets {
            let meta = TxMeta {
                sender: NodeId(tx),
                seq,
                tx_time: Instant::from_millis(u64::from(seq) * interval_ms),
                position: origin,
                tx_power_dbm: link.tx_power_dbm,
                channel: link.channel,
            };
            match model.deliver(meta.tx_time, &meta, &rx_pos) {
                v2x_radio::Delivery::Deliver { at, .. } => {
                    latencies.push(at.micros().saturating_sub(meta.tx_time.micros()) as f64 / 1e3);
                    run = 0;
                }
                v2x_radio::Delivery::Drop(reason) => {
                    drops.add(LinkDrop::Model(reason));
                    run += 1;
                    longest = longest.max(run);
                }
            }
        }
        latencies.sort_by(f64::total_cmp);
        out.push(DistanceStats::new(
            d,
            u64::from(packets),
            &latencies,
            longest,
            drops,
        ));
    }
    Ok(out)
}

/// The `[link]` table and seed to characterize: the scenario's, or the
/// defaults with the `link.*` overrides.
fn load_link(args: &CharacterizeArgs) -> anyhow::Result<(LinkConfig, u64)> {
    if let Some(path) = &args.scenario {
        let sc = Scenario::load(path, &args.sets)?;
        return Ok((sc.link, args.seed.unwrap_or(sc.run.seed)));
    }
    let mut doc = toml::Table::new();
    doc.insert(
        "link".into(),
        toml::Value::try_from(LinkConfig::default()).context("default [link]")?,
    );
    let mut doc = toml::Value::Table(doc);
    for s in &args.sets {
        if !s.trim_start().starts_with("link.") {
            bail!("--set {s}: without --scenario only link.* keys apply");
        }
        apply_set(&mut doc, s)?;
    }
    let link: LinkConfig = doc
        .get("link")
        .cloned()
        .context("[link]")?
        .try_into()
        .context("invalid [link]")?;
    link.validate()?;
    Ok((link, args.seed.unwrap_or(1)))
}

/// The TOML spelling of an enum value (`unit-disk`).
fn name(v: &impl Serialize) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".into(),
    }
}

fn fmt_ms(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.3}"))
}

fn print_table(
    w: &mut impl Write,
    link: &LinkConfig,
    seed: u64,
    args: &CharacterizeArgs,
    rows: &[DistanceStats],
) -> std::io::Result<()> {
    let reach = RadioModel::new(link, seed, NodeId(args.rx), Instant::ZERO)
        .map(|m| m.max_range_m())
        .unwrap_or(f64::NAN);
    let reach = if reach.is_finite() {
        format!("nothing beyond {reach:.0} m")
    } else {
        "no range limit".into()
    };
    writeln!(
        w,
        "# link {}: {}, latency {} ms + {} jitter {} ms, loss {}{}; seed {}, {} frames every {} ms, node {} -> node {}",
        name(&link.model),
        reach,
        link.latency_ms,
        name(&link.jitter),
        link.jitter_ms,
        link.loss,
        if link.gilbert.is_some() { ", gilbert" } else { "" },
        seed,
        args.packets,
        args.interval_ms,
        args.tx,
        args.rx,
    )?;
    let channel = rows.iter().any(|r| r.collisions.is_some());
    if channel {
        writeln!(
            w,
            "# channel: {} Mb/s, {} contenders within {:.0} m at 10 Hz, {}-octet WSMs ({} µs on air)",
            link.data_rate_mbps,
            args.contenders,
            contention(link, args).radius_m,
            args.octets,
            v2x_radio::dot11p::airtime_us(args.octets, link.data_rate_mbps).unwrap_or(0),
        )?;
    }
    write!(
        w,
        "{:>10} {:>7} {:>9} {:>7} {:>7} {:>9} {:>9} {:>9}",
        "distance_m", "sent", "delivered", "pdr", "burst", "p50_ms", "p95_ms", "p99_ms"
    )?;
    if channel {
        write!(w, " {:>10} {:>9} {:>7}", "collisions", "access_ms", "cbr")?;
    }
    writeln!(w, "  dropped")?;
    for r in rows {
        let drops: Vec<String> = r
            .drops
            .named()
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        write!(
            w,
            "{:>10} {:>7} {:>9} {:>7.4} {:>7} {:>9} {:>9} {:>9}",
            r.distance_m,
            r.sent,
            r.delivered,
            r.pdr,
            r.longest_burst,
            fmt_ms(r.latency_ms.p50),
            fmt_ms(r.latency_ms.p95),
            fmt_ms(r.latency_ms.p99),
        )?;
        if channel {
            write!(
                w,
                " {:>10} {:>9} {:>7.4}",
                r.collisions.unwrap_or(0),
                fmt_ms(r.access_delay_ms),
                r.busy_ratio.unwrap_or(0.0)
            )?;
        }
        writeln!(w, "  {}", drops.join(", "))?;
    }
    Ok(())
}

/// The contention `args` ask for.
fn contention(link: &LinkConfig, args: &CharacterizeArgs) -> Contention {
    Contention {
        contenders: args.contenders,
        radius_m: args
            .contender_radius_m
            .unwrap_or_else(|| v2x_radio::dot11p::decode_range_m(link)),
        octets: args.octets,
    }
}

/// Runs `v2x link ...`.
pub fn link_cmd(args: LinkArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        LinkCommand::Characterize(args) => {
            let (link, seed) = load_link(&args)?;
            let rows = if link.model == LinkModel::Channel || args.contenders > 0 {
                characterize_channel(
                    &link,
                    seed,
                    &args.distances,
                    args.packets,
                    args.interval_ms,
                    (args.tx, args.rx),
                    contention(&link, &args),
                )?
            } else {
                characterize(
                    &link,
                    seed,
                    &args.distances,
                    args.packets,
                    args.interval_ms,
                    (args.tx, args.rx),
                )?
            };
            let stdout = std::io::stdout();
            let mut w = stdout.lock();
            if args.json {
                // Through a string, so that a closed pipe stays an io::Error.
                let text = serde_json::to_string_pretty(&rows)?;
                writeln!(w, "{text}")?;
            } else {
                print_table(&mut w, &link, seed, &args, &rows)?;
            }
            w.flush()?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longest_burst_counts_consecutive_losses() {
        let link = LinkConfig {
            outages: vec![v2x_radio::config::Outage {
                start_s: 1.0,
                end_s: 1.5,
            }],
            ..LinkConfig::default()
        };
        let rows = characterize(&link, 1, &[10.0, 2000.0], 100, 100, (1, 2)).unwrap();
        assert_eq!((rows[0].delivered, rows[0].longest_burst), (95, 5));
        assert_eq!(rows[0].drops.by_name("outage"), 5);
        assert_eq!((rows[1].delivered, rows[1].longest_burst), (0, 100));
        assert_eq!(rows[1].latency_ms.p50, None);
    }
}
