//! `v2x run SCENARIO`: the whole system in one process on virtual time.
//!
//! The scenario's RSUs, UAV-borne OBU and the ego OBU agent run as nodes on the in-memory
//! medium and a virtual clock, through the real codec, framing and radio model
//! ([`v2x_sim::World`]). With `link.model = "ideal"` the link is bypassed instead
//! ([`v2x_sim::run_profile`] decides).
//!
//! Writes, under the output folder (default `out/<scenario name>/`):
//! `<profile>/trajectory.csv`, `<profile>/metrics.json` (with a `messages` section when
//! the link is emulated), `<profile>/pcap/<node>.pcap`, the resolved scenario, the
//! certificates of a signed run in `pki/` (`root.oer`, `aa.oer`, one per node), and for
//! `--profile all` the figures `figure-distance.{png,svg}` and `figure-time.{png,svg}`.
//! Prints a table of the metrics and what each run's OBU received and dropped.
//!
//! Each profile's outputs are written when it ends; a run that stops (SUMO
//! killed) writes its own up to its last step, with `stopped` in its
//! metrics.json, and ends the command with an error.

use crate::figures::{figure_distance, figure_time, FigureContext, FigureRun};
use crate::scenario::Scenario;
use anyhow::Context;
use dsh::{Metrics, Profile, SimResult};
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
    /// Threads for the run (a frame's receivers decided in parallel; every
    /// output is the same for any number) [1, 256]. Default: the available
    /// cores.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Most threads `--threads` and `--jobs` take.
pub const MAX_THREADS: usize = 256;

/// `n` for the flag `flag` when it is in [1, [`MAX_THREADS`]].
pub fn check_threads(flag: &str, n: usize) -> anyhow::Result<usize> {
    if (1..=MAX_THREADS).contains(&n) {
        Ok(n)
    } else {
        anyhow::bail!("{flag} {n} is outside the allowed range [1, {MAX_THREADS}]")
    }
}

pub use v2x_sim::ProfileRun;

/// Writes the certificates a signed emulated run used to `dir` (`root.oer`
/// first, no private keys), so captures can be verified afterwards with
/// `v2x decode --trust DIR`.
fn write_pki(scenario: &Scenario, dir: &Path) -> anyhow::Result<()> {
    if scenario.link.model == v2x_scenario::LinkModel::Ideal
        || scenario.security.mode == v2x_scenario::SecurityMode::Unsecured
    {
        return Ok(());
    }
    let keys = v2x_sim::Keys::from_scenario(scenario)?;
    v2x_sim::pki_files::write_certificates(dir, keys.pki(), &keys.used(scenario))?;
    Ok(())
}

/// Runs a scenario and writes its outputs.
pub fn execute(args: RunArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario, &args.set)?;
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let threads = check_threads("--threads", args.threads.unwrap_or(cores))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("thread pool")?
        .install(|| execute_in_pool(args, scenario))
}

fn execute_in_pool(args: RunArgs, scenario: Scenario) -> anyhow::Result<()> {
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
    // Each run's outputs as soon as it ends, so that a run that stops
    // (SUMO killed) leaves those before it, and its own up to then.
    let mut runs = Vec::new();
    for &profile in &profiles {
        let (run, stopped) = v2x_sim::run_profile_partial(&scenario, profile, true)?;
        write_run(&out, &run, stopped.as_ref())?;
        if let Some(stopped) = stopped {
            write_pki(&scenario, &out.join("pki"))?;
            return Err(anyhow::Error::new(stopped).context(format!(
                "the {} run; its outputs up to then, and the runs' before it, are in {}",
                profile.name(),
                out.display()
            )));
        }
        runs.push(run);
    }
    write_pki(&scenario, &out.join("pki"))?;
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

/// One run's folder: trajectory, metrics.json (with `stopped` for a run
/// that stopped), captures.
fn write_run(
    out: &Path,
    run: &ProfileRun,
    stopped: Option<&v2x_sim::Stopped>,
) -> anyhow::Result<()> {
    let dir = out.join(run.profile.name());
    std::fs::create_dir_all(&dir)?;
    write_trajectory(&dir.join("trajectory.csv"), &run.result)?;
    let mut report = run.report();
    report.stopped = stopped.map(|s| v2x_sim::error_text(s));
    std::fs::write(dir.join("metrics.json"), report.to_json_pretty()?)?;
    if let Some(e) = &run.emulation {
        let pcap_dir = dir.join("pcap");
        std::fs::create_dir_all(&pcap_dir)?;
        for (name, bytes) in &e.pcaps {
            std::fs::write(pcap_dir.join(format!("{name}.pcap")), bytes)?;
        }
    }
    Ok(())
}

fn write_trajectory(path: &Path, r: &SimResult) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    obu_agent::write_trajectory(&r.samples, std::io::BufWriter::new(file))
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
