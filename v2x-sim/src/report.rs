//! `metrics.json`: one type for every writer. `v2x run` and `v2x sweep`
//! fill it from an in-process [`crate::World`], `obu-agent` from its UDP
//! transport; a run on ideal information has the DSH metrics alone.

use obu_agent::MessageStats;
use rsu_emulator::{Role, SenderStats};
use serde::Serialize;
use v2x_io::transport::{Counters, RxCounters};
use v2x_radio::MediumStats;

/// What one sender did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SenderReport {
    /// Its node id.
    pub id: u32,
    /// `rsu` or `uav`.
    pub role: Role,
    /// Sent, heard, dropped.
    pub stats: SenderStats,
}

/// The UDP transport's counters: every datagram read from the socket in
/// exactly one bucket (own, delivered, dropped by reason).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransportReport {
    /// Frames sent.
    pub sent: u64,
    /// Frames that could not be sent.
    pub send_errors: u64,
    /// The receiving side.
    #[serde(flatten)]
    pub rx: RxCounters,
    /// `link.model = "channel"`: the sending side's channel access.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub access: Option<v2x_io::transport::AccessCounters>,
}

impl From<&Counters> for TransportReport {
    fn from(c: &Counters) -> Self {
        TransportReport {
            sent: c.sent,
            send_errors: c.send_errors,
            access: c.access,
            rx: c.rx.clone(),
        }
    }
}

/// The link's counters: the in-memory medium's or the UDP transport's.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum LinkReport {
    /// In process.
    Medium(MediumStats),
    /// Between processes.
    Transport(TransportReport),
}

/// How an emulator process ran: how late its timers were served (wall ms:
/// at `--time-scale` X one 10 ms tick of scenario time is 10/X ms of wall
/// time) and its peak RSS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuntimeReport {
    /// Scenario seconds per wall second.
    pub time_scale: f64,
    /// Timer wake-ups measured.
    pub ticks: u64,
    /// Lateness p50 (ms).
    pub tick_lateness_ms_p50: Option<f64>,
    /// Lateness p99 (ms).
    pub tick_lateness_ms_p99: Option<f64>,
    /// Largest lateness (ms).
    pub tick_lateness_ms_max: f64,
    /// Peak resident set (KiB), where the OS tells it.
    pub peak_rss_kib: Option<u64>,
    /// System clock steps seen (and ignored: the process runs on the
    /// monotonic clock).
    pub clock_steps: u64,
    /// Frames captured with `--pcap`.
    pub pcap_frames: u64,
    /// Whether writing the capture failed (the run went on without it).
    pub pcap_failed: bool,
}

/// `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// The DSH metrics, at the top level.
    #[serde(flatten)]
    pub metrics: dsh::Metrics,
    /// What the OBU agent received, accepted and dropped (absent on ideal
    /// information).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages: Option<MessageStats>,
    /// What each sender did (in process only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub senders: Option<Vec<SenderReport>>,
    /// What each `[[attacker]]` did (in process, when there are any).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attackers: Option<Vec<crate::attacker::AttackerReport>>,
    /// The link's counters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkReport>,
    /// How the process ran (emulator processes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runtime: Option<RuntimeReport>,
    /// Each `--forward` sink's counters (emulator processes with sinks).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forward: Option<Vec<v2x_io::forward::SinkStats>>,
    /// The traffic's figures (SUMO runs only: `[traffic] engine = "sumo"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub traffic: Option<crate::traffic::TrafficReport>,
    /// The `[traffic]` cars' own counts, summed over all of them: BSMs
    /// sent, frames received and decoded, and, with `[congestion]`, the
    /// congestion control's sums (in process, when there are cars).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub background: Option<obu_agent::background::BackgroundStats>,
    /// Why and when the run stopped before its end (SUMO killed mid-run):
    /// everything else is the run up to then.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
    /// `true` in a report written while the run goes on (an emulator
    /// process's checkpoint): the run is not over, and everything in the
    /// report covers it up to `partial_until_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partial: Option<bool>,
    /// The scenario time (s) a partial report covers up to.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partial_until_s: Option<f64>,
    /// Where the signing keys came from: `"seeded"` (derived from
    /// `run.seed`, reproducible and known to anyone with the scenario: the
    /// in-process world is closed), `"folder"` (a PKI folder,
    /// `security.pki`, holding every signing node's end entity),
    /// `"folder+seeded"` (a PKI folder's CAs, but some nodes' end entities
    /// issued on keys derived from `run.seed`: `seeded_keys` names them) or
    /// `"random"`; absent when unsecured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keys: Option<crate::keys::KeyOrigin>,
    /// With `"keys": "folder+seeded"`, the signing nodes on seed-derived
    /// keys: `count` and `names` (`rsu-0`, `vehicle-1..vehicle-40`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seeded_keys: Option<crate::keys::SeededKeys>,
}

impl RunReport {
    /// This report with `keys`' `"keys"` and `"seeded_keys"`.
    pub fn with_keys(self, keys: Option<&crate::keys::KeyReport>) -> Self {
        RunReport {
            keys: keys.map(|k| k.origin),
            seeded_keys: keys.and_then(|k| k.seeded.clone()),
            ..self
        }
    }
}

impl RunReport {
    /// The DSH metrics alone.
    pub fn metrics_only(metrics: dsh::Metrics) -> Self {
        RunReport {
            metrics,
            messages: None,
            senders: None,
            attackers: None,
            link: None,
            runtime: None,
            forward: None,
            traffic: None,
            background: None,
            stopped: None,
            partial: None,
            partial_until_s: None,
            keys: None,
            seeded_keys: None,
        }
    }

    /// As a JSON value, with every object's keys in alphabetical order.
    pub fn to_value(&self) -> serde_json::Result<serde_json::Value> {
        serde_json::to_value(self)
    }

    /// The file's text: pretty JSON, keys in alphabetical order at every
    /// level, a final newline.
    pub fn to_json_pretty(&self) -> serde_json::Result<String> {
        Ok(serde_json::to_string_pretty(&self.to_value()?)? + "\n")
    }
}
