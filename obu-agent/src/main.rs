//! `obu-agent --scenario FILE [--profile ...]`: the ego vehicle's OBU on the
//! emulated DSRC link over UDP multicast. Receives and validates queue
//! warnings, runs DSH and the vehicle at 100 Hz, broadcasts BSMs at 10 Hz,
//! and at the end of the scenario (or on SIGINT/SIGTERM) writes
//! `trajectory.csv` and `metrics.json` (with its `messages` section), flushes
//! its capture and prints a summary of what it received and dropped.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use obu_agent::ObuNode;
use v2x_link::{Node, NodeId};
use v2x_scenario::cli::CommonArgs;

#[derive(Debug, Parser)]
#[command(
    name = "obu-agent",
    version,
    about = "Ego-vehicle OBU agent: DSH over the emulated DSRC link"
)]
struct Args {
    /// DSH profile: none, step, step-sigmoid or single-sigmoid. Default: the
    /// scenario's `dsh.profile`.
    #[arg(long)]
    profile: Option<dsh::Profile>,
    /// Node id of the ego vehicle (also its BSM TemporaryID).
    #[arg(long, default_value_t = 100)]
    id: u32,
    /// Output folder for trajectory.csv and metrics.json. Default:
    /// `out/<scenario>/obu-agent/`.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> anyhow::Result<()> {
    v2x_scenario::cli::init_logging();
    let args = Args::parse();
    let scenario = args.common.load()?;
    let clock = args.common.clock()?;
    let profile = args.profile.unwrap_or(scenario.dsh.profile);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.name).join("obu-agent"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut node = ObuNode::new(
        &scenario,
        profile,
        NodeId(args.id),
        clock.start,
        v2x_codec::PSID_BSM,
    );
    tracing::info!(node = node.id().0, profile = profile.name(), "starting");
    let report = args
        .common
        .run_node(&mut node, &scenario, clock, ObuNode::is_done)?;
    let (metrics, _, messages) = node.finish();
    std::fs::write(
        out.join("trajectory.csv"),
        obu_agent::trajectory_csv(node.samples()),
    )?;
    let mut json = obu_agent::metrics_json(&metrics, Some(&messages))?;
    let runtime_json = runtime_section(&report, clock.scale);
    if let Some(obj) = json.as_object_mut() {
        obj.insert("runtime".into(), runtime_json.clone());
        obj.insert("link".into(), link_section(&report.transport));
    }
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    println!(
        "obu-agent node {} ({}): {}; activation {}; speed at BOQ {}; link {}; control tick lateness p99 {} ms, max {} ms; peak RSS {} KiB; outputs in {}",
        node.id().0,
        profile.name(),
        messages.summary(),
        metrics
            .activation_distance_m
            .map_or("none".to_string(), |d| format!("{d:.0} m before the BOQ")),
        metrics
            .speed_at_boq_mps
            .map_or("not reached".to_string(), |v| format!("{v:.2} m/s")),
        report.transport,
        runtime_json["tick_lateness_ms_p99"],
        runtime_json["tick_lateness_ms_max"],
        runtime_json["peak_rss_kib"],
        out.display()
    );
    Ok(())
}

/// `metrics.json`'s `runtime`: how late the control tick ran (wall ms:
/// at `--time-scale` X one 10 ms tick of scenario time is 10/X ms of wall
/// time) and the peak RSS.
fn runtime_section(report: &v2x_link::driver::DriveReport, time_scale: f64) -> serde_json::Value {
    let ms = |p: f64| report.ticks.percentile_us(p).map(|us| us as f64 / 1000.0);
    serde_json::json!({
        "time_scale": time_scale,
        "ticks": report.ticks.ticks,
        "tick_lateness_ms_p50": ms(50.0),
        "tick_lateness_ms_p99": ms(99.0),
        "tick_lateness_ms_max": report.ticks.max_us as f64 / 1000.0,
        "peak_rss_kib": v2x_scenario::cli::peak_rss_kib(),
    })
}

/// `metrics.json`'s `link`: the transport's counters, every datagram read
/// from the socket in exactly one bucket (own, delivered, dropped by reason).
fn link_section(c: &v2x_link::transport::Counters) -> serde_json::Value {
    serde_json::json!({
        "sent": c.sent,
        "send_errors": c.send_errors,
        "received": c.rx.received,
        "own": c.rx.own,
        "delivered": c.rx.delivered,
        "late": c.rx.late,
        "max_late_us": c.rx.max_late_us,
        "recv_errors": c.rx.recv_errors,
        "dropped": c.rx.dropped,
    })
}
