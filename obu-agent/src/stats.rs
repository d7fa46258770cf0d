//! What the agent counts about the messages it receives: per sender and in
//! all, bounded however many senders a flood names.

use std::collections::BTreeMap;

use v2x_link::counts::percentile;
use v2x_link::security::VerifyCounts;
use v2x_link::wsm::DropCounts;

/// Senders tracked individually; beyond, they are pooled under id 0.
pub const MAX_TRACKED_SENDERS: usize = 64;
/// Of those, at most this many may be senders none of whose messages was
/// accepted yet, so that a flood of corrupted sender ids cannot take the
/// slots of the real senders that come into range later.
pub const MAX_UNVERIFIED_SENDERS: usize = MAX_TRACKED_SENDERS / 2;
/// Message ages kept per sender for the percentiles.
pub const MAX_AGE_SAMPLES: usize = 100_000;

/// Counts for one sender.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SenderMessages {
    /// Sender kind, from its messages (`rsu`, `uav_obu`, `vehicle_obu`).
    pub kind: Option<String>,
    /// Datagrams received from it (after the link model).
    pub received: u64,
    /// Messages accepted.
    pub accepted: u64,
    /// Drops by reason.
    pub dropped: DropCounts,
    /// Age of accepted queue reports at delivery, ms: p50.
    pub age_ms_p50: Option<f64>,
    /// Age of accepted queue reports at delivery, ms: p99.
    pub age_ms_p99: Option<f64>,
    #[serde(skip)]
    pub(crate) ages_ms: Vec<f64>,
}

/// Everything the agent counted about messages.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct MessageStats {
    /// BSMs sent.
    pub bsm_sent: u64,
    /// Datagrams received.
    pub received: u64,
    /// Messages accepted.
    pub accepted: u64,
    /// Drops by reason, all senders.
    pub dropped: DropCounts,
    /// When the first queue report was accepted (s, scenario time).
    pub first_accepted_s: Option<f64>,
    /// Per sender node id (0 pools unknown and untracked senders).
    pub senders: BTreeMap<u32, SenderMessages>,
    /// Its 1609.2 verifier (absent when it does not verify).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verify: Option<VerifyCounts>,
}

impl MessageStats {
    /// The counters of sender `id`; `verified` when the message at hand was
    /// accepted. A new sender gets its own slot while there is room (and,
    /// when not verified, while fewer than [`MAX_UNVERIFIED_SENDERS`] hold
    /// one); otherwise it is pooled under id 0.
    pub(crate) fn sender(&mut self, id: u32, verified: bool) -> &mut SenderMessages {
        let known = self.senders.contains_key(&id);
        let room = self.senders.len() < MAX_TRACKED_SENDERS;
        let unverified = || {
            self.senders
                .iter()
                .filter(|(k, s)| **k != 0 && s.accepted == 0)
                .count()
        };
        let id = if known || (room && (verified || unverified() < MAX_UNVERIFIED_SENDERS)) {
            id
        } else {
            0
        };
        self.senders.entry(id).or_default()
    }

    /// Computes the age percentiles.
    pub fn finish(&mut self) {
        for s in self.senders.values_mut() {
            s.ages_ms.sort_by(f64::total_cmp);
            s.age_ms_p50 = percentile(&s.ages_ms, 50.0);
            s.age_ms_p99 = percentile(&s.ages_ms, 99.0);
        }
    }

    /// One line: received, accepted, dropped by reason.
    pub fn summary(&self) -> String {
        format!(
            "sent {} BSMs, received {}, accepted {}, dropped {} ({})",
            self.bsm_sent,
            self.received,
            self.accepted,
            self.dropped.total(),
            self.dropped
        )
    }
}
