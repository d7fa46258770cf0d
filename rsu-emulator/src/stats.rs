//! What a sender did ([`SenderStats`]) and the bound on its per-vehicle
//! counts.

use std::collections::BTreeMap;

use v2x_node::security::VerifyCounts;
use v2x_node::wsm::DropCounts;

use crate::ifm;

/// What a sender node did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SenderStats {
    /// QueueWarnings sent.
    pub queue_warnings_sent: u64,
    /// SpeedHarmonizations sent.
    pub speed_harmonizations_sent: u64,
    /// TravelerInformations sent (absent from the JSON when none were).
    #[serde(skip_serializing_if = "is_zero")]
    pub tims_sent: u64,
    /// Messages that could not be encoded (not sent, not counted as sent).
    pub encode_errors: u64,
    /// Datagrams received.
    pub received: u64,
    /// BSMs heard, by sender id.
    pub bsms_heard: BTreeMap<u32, u64>,
    /// Other valid messages heard (from the other senders).
    pub other_heard: u64,
    /// Drops by reason.
    pub dropped: DropCounts,
    /// Immediate Forward input (`rsu-emulator --ifm-listen`; absent when
    /// nothing came in).
    #[serde(skip_serializing_if = "ifm::IfmStats::is_empty")]
    pub ifm: ifm::IfmStats,
    /// Its 1609.2 verifier (absent when it does not verify).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verify: Option<VerifyCounts>,
    /// Its receive queue (absent when it verifies inline or not at all).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verify_queue: Option<v2x_node::security::QueueStats>,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Vehicles whose BSMs are counted one by one; those heard after are pooled
/// under id 0, so a flood of made-up ids cannot grow the table.
pub const MAX_TRACKED_VEHICLES: usize = 1024;
