//! `v2x run SCENARIO`: the whole system in one process on virtual time.
//!
//! The scenario's RSUs, UAV-borne OBU and the ego OBU agent run as nodes on the in-memory
//! medium and a virtual clock, through the real codec, framing and radio model
//! ([`crate::emulate`]). With `link.model = "ideal"` the link is bypassed instead: the OBU
//! learns the true queue (aged by `info.age_s`) every `info.interval_s` once it is within
//! the activation range, as before the link existed.
//!
//! Writes, under the output folder (default `out/<scenario name>/`):
//! `<profile>/trajectory.csv`, `<profile>/metrics.json` (with a `messages` section when
//! the link is emulated), `<profile>/pcap/<node>.pcap`, the resolved scenario, and for
//! `--profile all` the figures `figure-distance.{png,svg}` and `figure-time.{png,svg}`.
//! Prints a table of the metrics and what each run's OBU received and dropped.

use crate::emulate::{emulate, Emulation};
use crate::figures::{figure_distance, figure_time, FigureContext, FigureRun};
use crate::scenario::{LinkModel, Scenario};
use anyhow::Context;
use dsh::{Metrics, Profile, SimResult};
use rsu_emulator::Role;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Which profile(s) to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProfileChoice {
    /// No DSH (the driver baseline).
    None,
    /// Step.
    Step,
    /// Step-Sigmoid.
    StepSigmoid,
    /// Single-Sigmoid.
    SingleSigmoid,
    /// All four, with the figures.
    All,
}

/// Arguments of `v2x run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Profile to run; `all` runs the four and draws the figures. Default: the
    /// scenario's `dsh.profile`.
    #[arg(long, value_enum)]
    pub profile: Option<ProfileChoice>,
    /// Output folder. Default: `out/<scenario name>/`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario field by dotted path, e.g. `--set queue.growth_mps=2`
    /// (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// One finished run.
#[derive(Debug)]
pub struct ProfileRun {
    /// Profile.
    pub profile: Profile,
    /// Samples and metrics.
    pub result: SimResult,
    /// Messages, senders, link counters and pcaps, when the link was emulated.
    pub emulation: Option<Emulation>,
}

/// Runs `profiles` on `scenario` (pure: no files): emulated nodes on the in-memory
/// medium, or ideal information when `link.model = "ideal"`.
pub fn run_profiles(scenario: &Scenario, profiles: &[Profile]) -> anyhow::Result<Vec<ProfileRun>> {
    profiles
        .iter()
        .map(|&profile| {
            if scenario.link.model == LinkModel::Ideal {
                return Ok(ProfileRun {
                    profile,
                    result: dsh::simulate(&scenario.sim_config(profile)),
                    emulation: None,
                });
            }
            let mut e = emulate(scenario, profile, true)?;
            let result = SimResult {
                samples: std::mem::take(&mut e.samples),
                metrics: e.metrics.clone(),
                activation: e.activation,
            };
            Ok(ProfileRun {
                profile,
                result,
                emulation: Some(e),
            })
        })
        .collect()
}

/// `metrics.json`: the DSH metrics, plus for an emulated run what the OBU received
/// (`messages`), what each sender did (`senders`) and the medium's counters (`link`).
pub fn metrics_json(run: &ProfileRun) -> anyhow::Result<serde_json::Value> {
    let mut value = obu_agent::metrics_json(
        &run.result.metrics,
        run.emulation.as_ref().map(|e| &e.messages),
    )?;
    if let (Some(e), Some(obj)) = (&run.emulation, value.as_object_mut()) {
        let senders: Vec<serde_json::Value> = e
            .senders
            .iter()
            .map(|s| {
                serde_json::json!({
                    "id": s.id.0,
                    "role": match s.role { Role::Rsu => "rsu", Role::Uav => "uav" },
                    "stats": s.stats,
                })
            })
            .collect();
        obj.insert("senders".into(), serde_json::Value::Array(senders));
        obj.insert(
            "link".into(),
            serde_json::json!({
                "transmitted": e.medium.transmitted,
                "considered": e.medium.considered,
                "scheduled": e.medium.scheduled,
                "delivered": e.medium.delivered,
                "dropped": e.medium.dropped,
            }),
        );
    }
    Ok(value)
}

/// Runs a scenario and writes its outputs.
pub fn execute(args: RunArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario, &args.set)?;
    let choice = args.profile;
    let profiles: Vec<Profile> = match choice {
        Some(ProfileChoice::All) => Profile::ALL.to_vec(),
        Some(ProfileChoice::None) => vec![Profile::None],
        Some(ProfileChoice::Step) => vec![Profile::Step],
        Some(ProfileChoice::StepSigmoid) => vec![Profile::StepSigmoid],
        Some(ProfileChoice::SingleSigmoid) => vec![Profile::SingleSigmoid],
        None => vec![scenario.dsh.profile],
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(&scenario.name));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    std::fs::write(
        out.join("scenario.resolved.toml"),
        toml::to_string(&scenario).context("cannot serialise the scenario")?,
    )?;
    let runs = run_profiles(&scenario, &profiles)?;
    for run in &runs {
        let dir = out.join(run.profile.name());
        std::fs::create_dir_all(&dir)?;
        write_trajectory(&dir.join("trajectory.csv"), &run.result)?;
        let json = serde_json::to_string_pretty(&metrics_json(run)?)?;
        std::fs::write(dir.join("metrics.json"), json + "\n")?;
        if let Some(e) = &run.emulation {
            let pcap_dir = dir.join("pcap");
            std::fs::create_dir_all(&pcap_dir)?;
            for (name, bytes) in &e.pcaps {
                std::fs::write(pcap_dir.join(format!("{name}.pcap")), bytes)?;
            }
        }
    }
    if choice == Some(ProfileChoice::All) {
        let figure_runs: Vec<FigureRun<'_>> = runs
            .iter()
            .map(|r| FigureRun {
                profile: r.profile,
                result: &r.result,
            })
            .collect();
        let ctx = FigureContext {
            name: &scenario.name,
            speed_limit_mps: scenario.road.speed_limit_mps,
            queue_zone_m: (scenario.queue.back_m, scenario.queue.front_m),
        };
        figure_distance(&out, &figure_runs, &ctx)?;
        figure_time(&out, &figure_runs, &ctx)?;
    }
    let metrics: Vec<&Metrics> = runs.iter().map(|r| &r.result.metrics).collect();
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{}", metrics_table(&metrics))?;
    for run in &runs {
        if let Some(e) = &run.emulation {
            writeln!(
                stdout,
                "{}: obu {}",
                run.profile.name(),
                e.messages.summary()
            )?;
        }
    }
    writeln!(stdout, "outputs in {}", out.display())?;
    Ok(())
}

fn write_trajectory(path: &Path, r: &SimResult) -> anyhow::Result<()> {
    std::fs::write(path, obu_agent::trajectory_csv(&r.samples))
        .with_context(|| format!("cannot write {}", path.display()))
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.decimals$}"))
}

/// The metrics as a Markdown table (also what `v2x run` prints).
pub fn metrics_table(metrics: &[&Metrics]) -> String {
    let mut s = String::new();
    s.push_str(
        "| profile | activation t (s) | v_0 (m/s) | to BOQ (m) | v at BOQ (m/s) | queue exit t (s) \
         | max decel (m/s²) | max accel (m/s²) | max jerk (m/s³) | RMS accel (m/s²) \
         | RMS jerk (m/s³) | hard brakes | min TTC (s) | travel time (s) | fuel (L) |\n",
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for m in metrics {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {} | {} | {} | {:.3} |",
            m.profile,
            opt(m.activation_time_s, 1),
            opt(m.activation_speed_mps, 1),
            opt(m.activation_distance_m, 0),
            opt(m.speed_at_boq_mps, 2),
            opt(m.queue_exit_time_s, 1),
            m.max_decel_mps2,
            m.max_accel_mps2,
            m.max_jerk_mps3,
            m.rms_accel_mps2,
            m.rms_jerk_mps3,
            m.hard_brake_events,
            opt(m.min_ttc_s, 1),
            opt(m.travel_time_s, 1),
            m.fuel_l,
        );
    }
    s
}
