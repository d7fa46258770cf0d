//! The `[security]` table (IEEE 1609.2: how nodes secure what they send and
//! check what they receive) and the `[[attacker]]` nodes that try to get
//! past it.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// How every node secures its frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SecurityMode {
    /// Every frame a signed SPDU; receivers verify before they believe.
    #[default]
    Signed,
    /// Unsecured 1609.2 data, as round 1 sent it; receivers take what
    /// decodes (signed SPDUs too, unverified).
    Unsecured,
}

impl SecurityMode {
    /// `signed` or `unsecured`.
    pub const fn name(self) -> &'static str {
        match self {
            SecurityMode::Signed => "signed",
            SecurityMode::Unsecured => "unsecured",
        }
    }
}

/// The `[security]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SecurityTable {
    /// `signed` (default) or `unsecured`.
    pub mode: SecurityMode,
    /// A PKI folder (`v2x pki init`); relative paths are from the current
    /// directory. Default: a PKI derived from `run.seed`, in memory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pki: Option<PathBuf>,
    /// Oldest generationTime a receiver accepts, ms before its clock.
    pub max_age_ms: u64,
    /// Furthest generationTime a receiver accepts, ms after its clock
    /// (clock skew; wall time between processes).
    pub max_ahead_ms: u64,
    /// How a verifying node schedules its verifications: `fair` (default:
    /// a receive queue with a CPU budget, flows by signer and sender) or
    /// `fifo` (the receiver before it: arrival order, the control loop
    /// waiting for each batch; for experiments).
    pub receiver: ReceiverKind,
    /// Share of one CPU a verifying node's verifier may use (`fair`).
    pub verify_cpu_share: f64,
    /// Modelled CPU of one signature verification, µs (in-process runs;
    /// processes measure theirs).
    pub verify_cost_us: u32,
    /// Modelled CPU of one certificate-chain verification, µs.
    pub chain_cost_us: u32,
    /// Frames waiting for verification at most, all senders together.
    pub verify_queue_frames: u32,
    /// What the ego's agent verifies: `all` (default) or `on_demand`
    /// (J2945/1's verify-on-demand: BSMs, which it uses only to count the
    /// cars around it for congestion control, are taken unverified; every
    /// message it acts on is verified).
    pub verify: VerifyPolicy,
    /// IEEE 1609.2 peer-to-peer certificate distribution: the verifying
    /// nodes (RSUs, UAV, the ego) ask for the certificate of a digest
    /// signer they never saw in their next own SPDU, and answer requests
    /// for theirs by signing their next SPDU with it. Background cars,
    /// which verify nothing, neither ask nor answer.
    pub p2pcd: bool,
    /// Memory for the signer certificates a verifier learns from SPDUs,
    /// MiB (least recently used evicted first; about 1 KiB each).
    pub certificate_cache_mib: u32,
    /// Memory for signers' precomputed key tables, MiB (a signer gets one
    /// from its second SPDU while there is room; without one it still
    /// verifies, more slowly).
    pub key_table_mib: u32,
}

/// `[security] verify`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerifyPolicy {
    /// Every signed frame verified before it is used.
    #[default]
    All,
    /// The ego's agent takes BSMs unverified (module docs of the field).
    OnDemand,
}

/// `[security] receiver`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReceiverKind {
    /// A receive queue with a CPU budget, scheduled fairly.
    #[default]
    Fair,
    /// Arrival order; the control loop waits for verification.
    Fifo,
}

impl ReceiverKind {
    /// `fair` or `fifo`.
    pub const fn name(self) -> &'static str {
        match self {
            ReceiverKind::Fair => "fair",
            ReceiverKind::Fifo => "fifo",
        }
    }
}

impl Default for SecurityTable {
    fn default() -> Self {
        SecurityTable {
            mode: SecurityMode::Signed,
            pki: None,
            max_age_ms: 2_000,
            max_ahead_ms: 500,
            receiver: ReceiverKind::Fair,
            verify_cpu_share: 0.5,
            verify_cost_us: 100,
            chain_cost_us: 300,
            verify_queue_frames: 1024,
            verify: VerifyPolicy::All,
            p2pcd: false,
            certificate_cache_mib: 16,
            key_table_mib: 128,
        }
    }
}

/// What an attacker does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttackKind {
    /// QueueWarnings with a made-up queue, signed by a certificate from a
    /// PKI that does not chain to the receivers' trust anchor.
    Forge,
    /// Genuine frames it overhears, with bits of their MessageFrame flipped,
    /// sent again at once.
    Alter,
    /// Genuine frames it overhears, sent again unchanged after `delay_ms`.
    Replay,
    /// QueueWarnings with a made-up queue, signed by a valid certificate of
    /// the receivers' own PKI that lacks permission for their PSID.
    WrongPsid,
    /// QueueWarnings with a made-up queue, signed by a valid certificate of
    /// the receivers' own PKI with every permission an RSU has: a
    /// compromised RSU, which only the plausibility and consistency checks
    /// and fusion's count of independent sources can stop.
    Insider,
    /// Signed SPDUs that each cost a verification before they can be
    /// refused, at `rate_hz`, in turn: a made-up certificate naming the
    /// receivers' authorization CA (a chain verification each), and the
    /// genuine RSU certificate's digest with a random signature (a
    /// signature verification each).
    VerifyFlood,
}

impl AttackKind {
    /// `forge`, `alter`, `replay`, `wrong_psid`, `insider` or
    /// `verify_flood`.
    pub const fn name(self) -> &'static str {
        match self {
            AttackKind::Forge => "forge",
            AttackKind::Alter => "alter",
            AttackKind::Replay => "replay",
            AttackKind::WrongPsid => "wrong_psid",
            AttackKind::Insider => "insider",
            AttackKind::VerifyFlood => "verify_flood",
        }
    }
}

/// An `[[attacker]]`: a node at a fixed roadside position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attacker {
    /// What it does.
    pub kind: AttackKind,
    /// Node id (and, for `forge`, `wrong_psid` and `insider`, the reports'
    /// sender id).
    pub id: u32,
    /// Along-road position (m).
    pub position_m: f64,
    /// Frames per second it sends at most (made-up reports for `forge`,
    /// `wrong_psid` and `insider`; copies of overheard frames for `alter`
    /// and `replay`).
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// `replay`: how long after hearing a frame it sends it again (ms).
    #[serde(default = "default_delay_ms")]
    pub delay_ms: u64,
    /// `forge`, `wrong_psid`, `insider`: back of the made-up queue, m
    /// upstream of the real back of queue at the same time.
    #[serde(default = "default_lead_m")]
    pub lead_m: f64,
}

fn default_rate_hz() -> f64 {
    10.0
}

fn default_delay_ms() -> u64 {
    3_000
}

fn default_lead_m() -> f64 {
    500.0
}
