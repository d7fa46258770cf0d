//! `obu-agent --scenario FILE [--profile ...]`: the ego vehicle's OBU on the
//! emulated DSRC link over UDP multicast. Receives and validates queue
//! warnings, runs DSH and the vehicle at 100 Hz, broadcasts BSMs at 10 Hz,
//! and at the end of the scenario (or on SIGINT/SIGTERM) writes
//! `trajectory.csv` and `metrics.json` (with its `messages` section), flushes
//! its capture and prints a summary of what it received and dropped.

use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use obu_agent::ObuNode;
use v2x_link::driver::{drive, DriveConfig};
use v2x_link::pcap::WsmPcapWriter;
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
    let pcap = match &args.common.pcap {
        Some(path) => Some(WsmPcapWriter::new(BufWriter::new(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        ))?),
        None => None,
    };
    tracing::info!(node = node.id().0, profile = profile.name(), "starting");
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let report = runtime.block_on(drive(
        &mut node,
        DriveConfig {
            transport: args.common.transport(),
            link: scenario.link.clone(),
            seed: scenario.run.seed,
            clock,
            pcap,
        },
        ObuNode::is_done,
        v2x_scenario::cli::shutdown_signal(),
    ))?;
    let (metrics, _, messages) = node.finish();
    std::fs::write(
        out.join("trajectory.csv"),
        obu_agent::trajectory_csv(node.samples()),
    )?;
    let json = obu_agent::metrics_json(&metrics, Some(&messages))?;
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    println!(
        "obu-agent node {} ({}): {}; activation {}; speed at BOQ {}; link {}; outputs in {}",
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
        out.display()
    );
    Ok(())
}
