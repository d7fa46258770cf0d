//! `rsu-emulator --role rsu|uav --scenario FILE`: a roadside unit, or an OBU
//! on a UAV hovering over the back of queue, broadcasting QueueWarning (and,
//! for the RSU, SpeedHarmonization) over the emulated DSRC link on UDP
//! multicast, and logging the BSMs it hears. Exits at the end of the
//! scenario or on SIGINT/SIGTERM, flushing its capture and printing what it
//! sent, received and dropped.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use rsu_emulator::{Role, SenderNode, SenderParams};
use v2x_emulators::CommonArgs;
use v2x_emulators::{RoleArg, SenderFile};
use v2x_node::Node;

#[derive(Debug, Parser)]
#[command(
    name = "rsu-emulator",
    version,
    about = "RSU / UAV-borne OBU emulator on the emulated DSRC link"
)]
struct Args {
    /// rsu: a fixed roadside unit; uav: the scenario's UAV-borne OBU.
    #[arg(long, value_enum, default_value_t = RoleArg::Rsu)]
    role: RoleArg,
    /// Which `[[rsu]]` of the scenario (0-based) for `--role rsu`.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// Write `sender.json` (what this node sent, heard and dropped) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Fault injection: step this sender's message clock by this many ms
    /// (positive: ahead) at `--clock-step-at-s`. Only the messages'
    /// timestamps move, not the link header's transmit time.
    #[arg(long, value_name = "MS", allow_hyphen_values = true)]
    clock_step_ms: Option<i64>,
    /// Scenario time (s) of the clock step.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    clock_step_at_s: f64,
    /// Accept RSU 4.1 Immediate Forward datagrams (V2X Hub's
    /// ImmediateForwardPlugin; the RSU's port is 1516) on this UDP address,
    /// and broadcast each payload once on the emulated link. Only from
    /// `--ifm-allow` sources, within the rate limits, and only J2735
    /// MessageFrames of the `Type=` and a PSID of that type.
    #[arg(long, value_name = "ADDR:PORT")]
    ifm_listen: Option<std::net::SocketAddr>,
    /// Immediate Forward: accept datagrams only from this source prefix
    /// (ADDR/LEN or ADDR; repeatable). Default: loopback only (127.0.0.0/8
    /// and ::1); others are counted as `source_not_allowed` and dropped
    /// unparsed.
    #[arg(long, value_name = "CIDR", requires = "ifm_listen")]
    ifm_allow: Vec<rsu_emulator::ifm::Cidr>,
    /// Immediate Forward: datagrams/s from one source, with a burst of as
    /// many (1-100000; excess counted as `rate_limited_source`). The
    /// default, 100, is ten times the fastest rate V2X Hub's
    /// ImmediateForwardPlugin sends (SPaT at 10 Hz; MAP and TIM about 1 Hz).
    #[arg(
        long,
        value_name = "N",
        requires = "ifm_listen",
        default_value_t = rsu_emulator::ifm::DEFAULT_RATE_PER_SOURCE,
        value_parser = clap::value_parser!(u32).range(1..=i64::from(rsu_emulator::ifm::MAX_RATE))
    )]
    ifm_rate_per_source: u32,
    /// Immediate Forward: datagrams/s from all sources together, with a
    /// burst of as many (1-100000; excess counted as `rate_limited_total`).
    /// The default, 400, is a few V2X Hubs at full rate.
    #[arg(
        long,
        value_name = "N",
        requires = "ifm_listen",
        default_value_t = rsu_emulator::ifm::DEFAULT_RATE_TOTAL,
        value_parser = clap::value_parser!(u32).range(1..=i64::from(rsu_emulator::ifm::MAX_RATE))
    )]
    ifm_rate_total: u32,
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> std::process::ExitCode {
    v2x_emulators::init_logging();
    v2x_emulators::exit_on_error("rsu-emulator", run())
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = args.common.load()?;
    let clock = args.common.clock()?;
    let psid = scenario.run.psid;
    // The scenario's node first (a missing [[rsu]] or [uav] is the
    // clearer error), then its keys.
    let base = match Role::from(args.role) {
        Role::Rsu => SenderParams::rsu(&scenario, args.index, clock.start, psid)
            .with_context(|| format!("the scenario has no [[rsu]] number {}", args.index))?,
        Role::Uav => {
            SenderParams::uav(&scenario, clock.start, psid).context("the scenario has no [uav]")?
        }
    };
    let security = match Role::from(args.role) {
        Role::Rsu => args
            .common
            .keys(&scenario, v2x_sim::keys::Role::Rsu, args.index as u32)?
            .rsu(args.index),
        Role::Uav => args
            .common
            .keys(&scenario, v2x_sim::keys::Role::Uav, 0)?
            .uav(),
    };
    let mut params = SenderParams { security, ..base };
    // Clock skew is wall time: the window's tolerance scales with time.
    params.security.trust = params.security.trust.map(|t| t.at_time_scale(clock.scale));
    params.security.receiver = params
        .security
        .receiver
        .map(|r| r.on_wall_clock(clock.scale));
    let mut node = SenderNode::new(params);
    if let Some(offset_ms) = args.clock_step_ms {
        anyhow::ensure!(
            args.clock_step_at_s.is_finite() && args.clock_step_at_s >= 0.0,
            "--clock-step-at-s must be a time in the scenario"
        );
        node = node.with_clock_step(rsu_emulator::ClockStep {
            at: clock.start + std::time::Duration::from_secs_f64(args.clock_step_at_s),
            offset_ms,
        });
    }
    let end = clock.start + std::time::Duration::from_secs_f64(scenario.run.duration_s);
    tracing::info!(node = node.id().0, role = ?args.role, group = %args.common.group, port = args.common.port, "starting");
    let extra = match args.ifm_listen {
        Some(addr) => {
            let mut policy = rsu_emulator::ifm::IfmPolicy {
                rate_per_source: args.ifm_rate_per_source,
                rate_total: args.ifm_rate_total,
                ..Default::default()
            };
            if !args.ifm_allow.is_empty() {
                policy.allow = args.ifm_allow.clone();
            }
            let allow: Vec<String> = policy.allow.iter().map(ToString::to_string).collect();
            tracing::info!(
                allow = %allow.join(","),
                rate_per_source = policy.rate_per_source,
                rate_total = policy.rate_total,
                "immediate forward: policy"
            );
            node = node.with_ifm_policy(policy);
            let socket = std::net::UdpSocket::bind(addr)
                .with_context(|| format!("--ifm-listen {addr}: cannot bind"))?;
            tracing::info!(addr = %socket.local_addr()?, "immediate forward: listening");
            Some(v2x_io::driver::ExtraInput {
                socket,
                handle: Box::new(|node: &mut SenderNode, now, datagram: &[u8], from| {
                    // Refusals are counted and logged by the node.
                    let _ = node.handle_ifm(now, from.ip(), datagram);
                }),
            })
        }
        None => None,
    };
    let report = args
        .common
        .run_node_with_input(&mut node, &scenario, clock, extra, |_| clock.now() >= end)?;
    let stats = node.stats();
    let heard: u64 = stats.bsms_heard.values().sum();
    let tims = if stats.tims_sent > 0 {
        format!(", {} TravelerInformation", stats.tims_sent)
    } else {
        String::new()
    };
    let ifm = if stats.ifm.is_empty() {
        String::new()
    } else {
        format!(
            ", immediate forward: received {}, forwarded {}, refused {} ({})",
            stats.ifm.received,
            stats.ifm.forwarded,
            stats.ifm.refused.total(),
            stats.ifm.refused
        )
    };
    println!(
        "rsu-emulator {:?} node {}: sent {} QueueWarning, {} SpeedHarmonization{tims}{ifm}; heard {} BSMs from {} vehicle(s); received {}, dropped {} ({}); link {}{}",
        args.role,
        node.id().0,
        stats.queue_warnings_sent,
        stats.speed_harmonizations_sent,
        heard,
        stats.bsms_heard.len(),
        stats.received,
        stats.dropped.total(),
        stats.dropped,
        report.transport,
        v2x_emulators::forward_summary(&report)
    );
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        let file = SenderFile::new(&node, &report);
        std::fs::write(dir.join("sender.json"), file.to_json_pretty()?)?;
    }
    Ok(())
}
