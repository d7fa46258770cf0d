//! The process plumbing of the emulator binaries (`rsu-emulator`,
//! `obu-agent`): the flags every emulator process shares (DESIGN.md section
//! 6: scenario, overrides, multicast group, interface, port, capture, time
//! scale and the common epoch), logging, the tokio runtime and signal
//! handling around [`v2x_io::driver::drive`], peak RSS, and the runtime
//! section of their reports.

use std::net::Ipv4Addr;
use std::path::PathBuf;

use v2x_io::transport::{Clock, TransportConfig, DEFAULT_GROUP, DEFAULT_PORT};
use v2x_node::Instant;

use v2x_scenario::Scenario;

/// Flags shared by `rsu-emulator` and `obu-agent`.
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Override a scenario field by dotted path, e.g. `--set link.loss=0.2`
    /// (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Multicast group (239.255.0.0/16 is organisation-local).
    #[arg(long, default_value_t = DEFAULT_GROUP)]
    pub group: Ipv4Addr,
    /// Interface address to join and send on; 127.0.0.1 keeps everything on
    /// this host.
    #[arg(long, default_value_t = Ipv4Addr::LOCALHOST)]
    pub iface: Ipv4Addr,
    /// UDP port.
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// Write what this node sends and receives (after the link model) here.
    #[arg(long)]
    pub pcap: Option<PathBuf>,
    /// Scenario seconds per wall second (run faster than real time).
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Scenario time zero as Unix milliseconds, shared by all processes of a
    /// run so that they agree on scenario time. Default: now.
    #[arg(long, value_name = "UNIX_MS")]
    pub start_at: Option<u64>,
    /// A PKI folder (`v2x pki init`) to sign and verify with; overrides the
    /// scenario's `security.pki`. Default: the scenario's. A signed run
    /// needs one (holding this node's certificate and key) unless
    /// `--insecure-seeded-keys` is given.
    #[arg(long, value_name = "DIR")]
    pub pki: Option<PathBuf>,
    /// Sign with keys derived from `run.seed` (no PKI folder, or one
    /// without this node's certificate): anyone with the scenario holds
    /// those private keys and can sign as this node or issue certificates
    /// its peers trust. For closed test setups only; without this flag a
    /// signed process on seed-derived keys is refused.
    #[arg(long)]
    pub insecure_seeded_keys: bool,
    /// Forward every message this node accepts to a UDP receiver
    /// (repeatable): `FORM:HOST:PORT` with FORM `bare` (the UPER
    /// MessageFrame), `dot2` (the 1609.2 data as received) or `wsmp` (the
    /// WSM); or a preset `ode-bsm`, `ode-tim`, `ode-generic`, `v2xhub`,
    /// optionally `:HOST` or `:HOST:PORT` (default 127.0.0.1 and the
    /// receiver's port: 46800, 47900, 44990, 26789).
    #[arg(long = "forward", value_name = "SINK")]
    pub forward: Vec<v2x_io::forward::SinkSpec>,
}

impl CommonArgs {
    /// Loads the scenario with the overrides. A scenario on ideal
    /// information (`link.model = "ideal"`) is refused: an emulator process
    /// is on the emulated link by definition; so is one with SUMO traffic
    /// (`[traffic] engine = "sumo"`), which runs in process only.
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let scenario = Scenario::load(&self.scenario, &self.set)?;
        if scenario.link.model == v2x_scenario::LinkModel::Ideal {
            anyhow::bail!("link.model: {}", v2x_radio::model::IDEAL_HAS_NO_RADIO);
        }
        if scenario.sumo_extent().is_some() {
            anyhow::bail!(
                "[traffic] engine = \"sumo\": SUMO's traffic (and an ego, loops or a camera \
                 that need it) runs in the in-process run only (v2x run); the emulator \
                 processes carry no background traffic"
            );
        }
        Ok(scenario)
    }

    /// The scenario's 1609.2 credentials and trust, from `--pki` when
    /// given, for the node that signs as `role`/`index`. A signed run whose
    /// credential would be derived from `run.seed` is refused without
    /// `--insecure-seeded-keys`, and warned about with it.
    pub fn keys(
        &self,
        scenario: &Scenario,
        role: v2x_sim::keys::Role,
        index: u32,
    ) -> anyhow::Result<v2x_sim::Keys> {
        let keys = match &self.pki {
            Some(dir) => v2x_sim::Keys::from_folder(scenario, dir)?,
            None => v2x_sim::Keys::from_scenario(scenario)?,
        };
        let signed = keys.mode() == v2x_scenario::SecurityMode::Signed;
        if signed && keys.is_seeded(role, index) {
            let name = format!("{}-{index}", role.name());
            let why = match keys.origin() {
                v2x_sim::KeyOrigin::Folder => {
                    format!("the PKI folder has no {name}.oer / {name}.key.pem, so {name}'s key would be derived from run.seed")
                }
                _ => "no PKI folder (--pki or security.pki): every key would be derived from run.seed".to_owned(),
            };
            if !self.insecure_seeded_keys {
                anyhow::bail!(
                    "refusing to sign on seed-derived keys: {why}, and anyone with the scenario \
                     holds them. Make a folder with `v2x pki init --out DIR --rsus N --vehicles N` \
                     and pass --pki DIR (or set security.pki), or pass --insecure-seeded-keys \
                     for a closed test setup"
                );
            }
            tracing::warn!(
                "--insecure-seeded-keys: signing as {name} on seed-derived keys ({why}); \
                 anyone with the scenario can sign as this node: for closed test setups only"
            );
        }
        Ok(keys)
    }

    /// The transport configuration, its socket receive buffer sized for
    /// what `scenario` offers at `--time-scale` ([`offered_rate_hz`]).
    pub fn transport(&self, scenario: &Scenario) -> TransportConfig {
        TransportConfig {
            group: self.group,
            port: self.port,
            iface: self.iface,
            ..TransportConfig::default()
        }
        .for_rate(
            offered_rate_hz(scenario) * self.time_scale,
            MAX_FRAME_OCTETS,
        )
    }

    /// The emulation clock: `--start-at` (or now) and `--time-scale`.
    /// The time scale must lie in [`TIME_SCALE_RANGE`] and `--start-at`
    /// within [`MAX_START_OFFSET`] of now: beyond, timer arithmetic
    /// saturates and a process would spin catching up (issue 13).
    pub fn clock(&self) -> anyhow::Result<Clock> {
        let (lo, hi) = TIME_SCALE_RANGE;
        if !(self.time_scale.is_finite() && self.time_scale >= lo && self.time_scale <= hi) {
            anyhow::bail!(
                "--time-scale must be a number in [{lo}, {hi}], got {}",
                self.time_scale
            );
        }
        let now = v2x_io::transport::unix_now();
        let start = match self.start_at {
            Some(ms) => {
                let start = Instant::from_millis(ms.min(u64::MAX / 1000));
                let off = start.saturating_since(now).max(now.saturating_since(start));
                if off > MAX_START_OFFSET {
                    anyhow::bail!(
                        "--start-at {ms} is more than {} h from now (Unix ms {})",
                        MAX_START_OFFSET.as_secs() / 3600,
                        now.micros() / 1000
                    );
                }
                start
            }
            None => now,
        };
        Ok(Clock::new(start, self.time_scale))
    }
}

/// The `--time-scale` values accepted.
pub const TIME_SCALE_RANGE: (f64, f64) = (1.0e-3, 1.0e3);

/// How far `--start-at` may lie from now.
pub const MAX_START_OFFSET: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

/// Runs an emulator's `main`: an error is printed on one line as
/// `NAME: error: cause: ...` and the process exits with code 2.
pub fn exit_on_error(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// Logs to stderr, filtered by `RUST_LOG` (default `info`); `V2X_LOG_JSON=1`
/// prints one JSON object per event.
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if std::env::var_os("V2X_LOG_JSON").is_some() {
        builder.json().init();
    } else {
        builder.init();
    }
}

/// Completes on SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for SIGTERM");
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        tracing::info!("shutting down");
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// The process's peak resident set (`VmHWM` of /proc/self/status), KiB;
/// `None` where there is no procfs.
pub fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// A capture file for `--pcap`, if one was asked for: unbuffered, so that
/// each record reaches the file in one write(2) as it is made, and a
/// process killed at any moment (SIGKILL) leaves every record it captured
/// up to then, whole (a `BufWriter` would lose the records it held).
pub type PcapFile = v2x_io::pcap::WsmPcapWriter<std::fs::File>;

impl CommonArgs {
    /// Opens the `--pcap` capture, if given.
    pub fn pcap_writer(&self) -> anyhow::Result<Option<PcapFile>> {
        use anyhow::Context;
        let Some(path) = &self.pcap else {
            return Ok(None);
        };
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        // A capture that cannot be written (a full disk) is logged and
        // reported, never takes the run with it.
        let (writer, header) = v2x_io::pcap::WsmPcapWriter::start(file);
        if let Err(e) = header {
            tracing::error!(path = %path.display(), error = %e, "--pcap: the capture cannot be written; the run goes on without it");
        }
        Ok(Some(writer))
    }

    /// Runs `node` on UDP multicast with these flags until `done(node)` or
    /// SIGINT/SIGTERM, on a single-threaded tokio runtime: the whole of an
    /// emulator process but its outputs.
    pub fn run_node<N: v2x_node::Node>(
        &self,
        node: &mut N,
        scenario: &Scenario,
        clock: Clock,
        done: impl FnMut(&N) -> bool,
    ) -> anyhow::Result<v2x_io::driver::DriveReport> {
        self.run_node_with_input(node, scenario, clock, None, done)
    }

    /// As [`Self::run_node`], with a second input of datagrams for the node
    /// ([`v2x_io::driver::ExtraInput`]: `rsu-emulator --ifm-listen`).
    pub fn run_node_with_input<N: v2x_node::Node>(
        &self,
        node: &mut N,
        scenario: &Scenario,
        clock: Clock,
        extra: Option<v2x_io::driver::ExtraInput<'_, N>>,
        done: impl FnMut(&N) -> bool,
    ) -> anyhow::Result<v2x_io::driver::DriveReport> {
        let config = v2x_io::driver::DriveConfig {
            transport: self.transport(scenario),
            link: scenario.link.clone(),
            seed: scenario.run.seed,
            clock,
            pcap: self.pcap_writer()?,
            forward: v2x_io::forward::Forwarder::open(&self.forward)?,
        };
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        Ok(runtime.block_on(v2x_io::driver::drive_with_input(
            node,
            config,
            extra,
            done,
            shutdown_signal(),
        ))?)
    }
}

/// `metrics.json`'s `runtime` section of a process run.
pub fn runtime_report(
    report: &v2x_io::driver::DriveReport,
    time_scale: f64,
) -> v2x_sim::RuntimeReport {
    let ms = |p: f64| report.ticks.percentile_us(p).map(|us| us as f64 / 1000.0);
    v2x_sim::RuntimeReport {
        time_scale,
        ticks: report.ticks.ticks,
        tick_lateness_ms_p50: ms(50.0),
        tick_lateness_ms_p99: ms(99.0),
        tick_lateness_ms_max: report.ticks.max_us as f64 / 1000.0,
        peak_rss_kib: peak_rss_kib(),
        clock_steps: report.clock_steps,
        pcap_frames: report.pcap_frames,
        pcap_failed: report.pcap_failed,
    }
}

/// `--role` of `rsu-emulator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RoleArg {
    /// A fixed roadside unit.
    Rsu,
    /// The scenario's UAV-borne OBU.
    Uav,
}

impl From<RoleArg> for rsu_emulator::Role {
    fn from(r: RoleArg) -> Self {
        match r {
            RoleArg::Rsu => rsu_emulator::Role::Rsu,
            RoleArg::Uav => rsu_emulator::Role::Uav,
        }
    }
}

/// `--profile` of `obu-agent`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProfileArg {
    /// No DSH (the driver baseline).
    None,
    /// Step.
    Step,
    /// Step-Sigmoid.
    StepSigmoid,
    /// Single-Sigmoid.
    SingleSigmoid,
}

impl From<ProfileArg> for dsh::Profile {
    fn from(p: ProfileArg) -> Self {
        match p {
            ProfileArg::None => dsh::Profile::None,
            ProfileArg::Step => dsh::Profile::Step,
            ProfileArg::StepSigmoid => dsh::Profile::StepSigmoid,
            ProfileArg::SingleSigmoid => dsh::Profile::SingleSigmoid,
        }
    }
}

/// `sender.json`, what `rsu-emulator --out` writes.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SenderFile<'a> {
    /// Node id.
    pub id: u32,
    /// `rsu` or `uav`.
    pub role: rsu_emulator::Role,
    /// What the node sent, heard and dropped.
    pub stats: rsu_emulator::SenderStats,
    /// The transport's counters as one line.
    pub link: String,
    /// Datagrams the transport read.
    pub link_received: u64,
    /// Frames it delivered to the node.
    pub link_delivered: u64,
    /// Own frames ignored.
    pub link_own: u64,
    /// Drops by reason.
    pub link_dropped: &'a v2x_radio::LinkDrops,
    /// Frames captured.
    pub pcap_frames: u64,
    /// Timer lateness p99 (wall ms).
    pub tick_lateness_ms_p99: Option<f64>,
    /// Largest timer lateness (wall ms).
    pub tick_lateness_ms_max: f64,
    /// Peak RSS (KiB).
    pub peak_rss_kib: Option<u64>,
    /// Each `--forward` sink's counters.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub forward: &'a [v2x_io::forward::SinkStats],
}

impl<'a> SenderFile<'a> {
    /// The file of `node` after a run that `report` describes.
    pub fn new(
        node: &'a rsu_emulator::SenderNode,
        report: &'a v2x_io::driver::DriveReport,
    ) -> Self {
        use v2x_node::Node;
        let t = &report.transport;
        SenderFile {
            id: node.id().0,
            role: node.role(),
            stats: node.stats(),
            link: t.to_string(),
            link_received: t.rx.received,
            link_delivered: t.rx.delivered,
            link_own: t.rx.own,
            link_dropped: &t.rx.dropped,
            pcap_frames: report.pcap_frames,
            tick_lateness_ms_p99: report
                .ticks
                .percentile_us(99.0)
                .map(|us| us as f64 / 1000.0),
            tick_lateness_ms_max: report.ticks.max_us as f64 / 1000.0,
            peak_rss_kib: peak_rss_kib(),
            forward: &report.forward,
        }
    }

    /// The file's text: pretty JSON, keys in alphabetical order.
    pub fn to_json_pretty(&self) -> serde_json::Result<String> {
        Ok(serde_json::to_string_pretty(&serde_json::to_value(self)?)? + "\n")
    }
}

/// Writes `bytes` to `path` atomically: to `path.tmp`, then renamed, so a
/// reader (or a run killed mid-write) never sees half a file.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// How often a running emulator rewrites its outputs, so that a process
/// killed with SIGKILL leaves what it had (wall time), at least.
pub const CHECKPOINT_EVERY: std::time::Duration = std::time::Duration::from_secs(1);

/// The share of its time a process may spend rewriting its outputs.
pub const CHECKPOINT_SHARE: u32 = 20;

/// When to rewrite the outputs next, given what the last rewrite cost:
/// every [`CHECKPOINT_EVERY`], or less often once the outputs are so large
/// (a long run's whole trajectory) that rewriting them would take more
/// than 1/[`CHECKPOINT_SHARE`] of the time.
pub fn checkpoint_interval(last_cost: std::time::Duration) -> std::time::Duration {
    CHECKPOINT_EVERY.max(last_cost * CHECKPOINT_SHARE)
}

/// The `--forward` sinks' counters as one line for a summary: empty
/// without sinks, else `; forward <sink> sent=.. failed=.. ...`.
pub fn forward_summary(report: &v2x_io::driver::DriveReport) -> String {
    if report.forward.is_empty() {
        return String::new();
    }
    let sinks: Vec<String> = report.forward.iter().map(|s| s.to_string()).collect();
    format!("; forward {}", sinks.join(", "))
}

/// The largest frame the nodes send, for sizing socket buffers: a signed
/// TIM with its certificate, rounded up.
pub const MAX_FRAME_OCTETS: usize = 1_500;

/// Frames per scenario second that `scenario`'s nodes put on the link: each
/// RSU and the UAV once per message form per interval, each background car
/// and the ego car a BSM per interval.
pub fn offered_rate_hz(scenario: &Scenario) -> f64 {
    let per_s = |interval_ms: u64| 1000.0 / interval_ms.max(1) as f64;
    let forms = |m: &v2x_scenario::Sends| {
        f64::from(u8::from(m.queue_warning) + u8::from(m.speed_harmonization) + u8::from(m.tim))
            .max(1.0)
    };
    let rsus: f64 = scenario
        .rsu
        .iter()
        .map(|r| per_s(r.tx_interval_ms) * forms(&r.messages))
        .sum();
    let uav = scenario
        .uav
        .as_ref()
        .map_or(0.0, |u| per_s(u.tx_interval_ms) * forms(&u.messages));
    let cars = scenario
        .traffic
        .as_ref()
        .map_or(0.0, |t| per_s(t.tx_interval_ms) * f64::from(t.vehicles));
    rsus + uav + cars + per_s(obu_agent::BSM_INTERVAL.as_millis() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_offered_rate_counts_every_sender_and_form() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
        let quick = Scenario::load(&path, &[]).unwrap();
        // RSU: QueueWarning + SpeedHarmonization at 10 Hz; UAV: QueueWarning
        // at 10 Hz; the ego's BSMs at 10 Hz.
        assert_eq!(offered_rate_hz(&quick), 40.0);
        let crowded = Scenario::load(
            &path,
            &[
                "traffic.vehicles=100".into(),
                "rsu.0.messages=[\"tim\"]".into(),
            ],
        )
        .unwrap();
        assert_eq!(offered_rate_hz(&crowded), 10.0 + 10.0 + 1000.0 + 10.0);
        // 1,030 frames/s at time scale 10 for 0.2 s: more than the floor.
        let t = TransportConfig::default().for_rate(offered_rate_hz(&crowded) * 10.0, 1_500);
        assert_eq!(
            t.socket_recv_buffer,
            (10_300.0 * 0.2 * 2.0 * 1_756.0) as usize
        );
    }

    #[test]
    fn checkpoints_back_off_as_the_outputs_grow() {
        use std::time::Duration;
        assert_eq!(checkpoint_interval(Duration::ZERO), CHECKPOINT_EVERY);
        assert_eq!(
            checkpoint_interval(Duration::from_millis(10)),
            CHECKPOINT_EVERY
        );
        // A 3 s rewrite (a day's trajectory): once a minute, 5 % of the time.
        assert_eq!(
            checkpoint_interval(Duration::from_secs(3)),
            Duration::from_secs(60)
        );
    }
}
