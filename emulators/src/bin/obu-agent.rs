//! `obu-agent --scenario FILE [--profile ...]`: the ego vehicle's OBU on the
//! emulated DSRC link over UDP multicast. Receives and validates queue
//! warnings, runs DSH and the vehicle at 100 Hz, broadcasts BSMs at 10 Hz,
//! and at the end of the scenario (or on SIGINT/SIGTERM) writes
//! `trajectory.csv` and `metrics.json` (with its `messages` section), flushes
//! its capture and prints a summary of what it received and dropped.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use obu_agent::{ObuNode, ObuParams, EGO_ID};
use v2x_emulators::CommonArgs;
use v2x_node::{Node, NodeId};
use v2x_sim::{LinkReport, RunReport};

#[derive(Debug, Parser)]
#[command(
    name = "obu-agent",
    version,
    about = "Ego-vehicle OBU agent: DSH over the emulated DSRC link"
)]
struct Args {
    /// DSH profile: none, step, step-sigmoid or single-sigmoid. Default: the
    /// scenario's `dsh.profile`.
    #[arg(long, value_enum)]
    profile: Option<v2x_emulators::ProfileArg>,
    /// Node id of the ego vehicle (also its BSM TemporaryID).
    #[arg(long, default_value_t = EGO_ID.0)]
    id: u32,
    /// Output folder for trajectory.csv and metrics.json. Default:
    /// `out/<scenario>/obu-agent/`.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> std::process::ExitCode {
    v2x_emulators::init_logging();
    v2x_emulators::exit_on_error("obu-agent", run())
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = args.common.load()?;
    let clock = args.common.clock()?;
    let profile = args
        .profile
        .map_or(scenario.dsh.profile, dsh::Profile::from);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.name).join("obu-agent"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let keys = args
        .common
        .keys(&scenario, v2x_sim::keys::Role::Vehicle, 0)?;
    // This process signs as vehicle-0 alone.
    let key_report = (keys.mode() == v2x_scenario::SecurityMode::Signed)
        .then(|| keys.report([(v2x_sim::keys::Role::Vehicle, 0)]));
    let mut node = ObuNode::new(
        ObuParams {
            security: keys.ego(),
            ..ObuParams::from_scenario(&scenario, profile, NodeId(args.id), clock.start)
        }
        .at_time_scale(clock.scale),
    );
    tracing::info!(node = node.id().0, profile = profile.name(), "starting");
    // Outputs so far, rewritten every second (atomically), so a run killed
    // mid-way leaves its trajectory and metrics up to then; less often once
    // rewriting them costs more than 5 % of the time (a long run).
    let mut last = std::time::Instant::now();
    let mut every = v2x_emulators::CHECKPOINT_EVERY;
    let checkpoint = |node: &ObuNode| {
        if node.is_done() || last.elapsed() < every {
            return node.is_done();
        }
        last = std::time::Instant::now();
        let (metrics, _, messages) = node.finish();
        let partial = RunReport {
            messages: Some(messages),
            partial: Some(true),
            partial_until_s: Some(node.samples().last().map_or(0.0, |s| s.t_s)),
            ..RunReport::metrics_only(metrics).with_keys(key_report.as_ref())
        };
        if let Err(e) = write_outputs(&out, node, &partial) {
            tracing::warn!(error = %e, "cannot write the outputs so far");
        }
        every = v2x_emulators::checkpoint_interval(last.elapsed());
        false
    };
    let report = args
        .common
        .run_node(&mut node, &scenario, clock, checkpoint)?;
    let (metrics, _, messages) = node.finish();
    let runtime = v2x_emulators::runtime_report(&report, clock.scale);
    let fmt_ms = |v: Option<f64>| v.map_or("null".to_string(), |v| v.to_string());
    let summary = RunReport {
        messages: Some(messages.clone()),
        link: Some(LinkReport::Transport((&report.transport).into())),
        runtime: Some(runtime.clone()),
        forward: (!report.forward.is_empty()).then(|| report.forward.clone()),
        ..RunReport::metrics_only(metrics.clone()).with_keys(key_report.as_ref())
    };
    write_outputs(&out, &node, &summary)
        .with_context(|| format!("cannot write the outputs in {}", out.display()))?;
    println!(
        "obu-agent node {} ({}): {}; activation {}; speed at BOQ {}; link {}; control tick lateness p99 {} ms, max {} ms; peak RSS {} KiB{}; outputs in {}",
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
        fmt_ms(runtime.tick_lateness_ms_p99),
        runtime.tick_lateness_ms_max,
        runtime.peak_rss_kib.map_or("null".to_string(), |k| k.to_string()),
        v2x_emulators::forward_summary(&report),
        out.display()
    );
    Ok(())
}

/// `trajectory.csv` and `metrics.json` in `out`, each written atomically.
fn write_outputs(out: &std::path::Path, node: &ObuNode, report: &RunReport) -> anyhow::Result<()> {
    let mut csv = Vec::new();
    obu_agent::write_trajectory(node.samples(), &mut csv)?;
    v2x_emulators::write_atomic(&out.join("trajectory.csv"), &csv)?;
    v2x_emulators::write_atomic(
        &out.join("metrics.json"),
        report.to_json_pretty()?.as_bytes(),
    )?;
    Ok(())
}
