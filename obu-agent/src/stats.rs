//! What the agent counts about the messages it receives: per sender and in
//! all, bounded however many senders a flood names.

use std::collections::BTreeMap;

use v2x_node::counts::percentile;
use v2x_node::security::VerifyCounts;
use v2x_node::wsm::DropCounts;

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
    /// Its receive queue (absent when it verifies inline or not at all).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verify_queue: Option<v2x_node::security::QueueStats>,
    /// Its BSMs' congestion control (`[congestion] algorithm = "j2945_1"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub congestion: Option<crate::congestion::CongestionStats>,
    /// Tracked senders (not the pool) none of whose messages was accepted
    /// (`accepted == 0`): kept as a count, since a flood of new sender ids
    /// asks for it on every datagram; it falls as a sender's first message
    /// is counted ([`MessageStats::accept`]).
    #[serde(skip)]
    unverified: usize,
}

impl MessageStats {
    /// The counters of sender `id`; `verified` when the message at hand is
    /// accepted (and [`MessageStats::accept`] counts it), `reports_queue`
    /// when it is an accepted queue report (a
    /// QueueWarning, SpeedHarmonization or queue TIM). A new sender gets its
    /// own slot while there is room (and, when not verified, while fewer
    /// than [`MAX_UNVERIFIED_SENDERS`] hold one); otherwise it is pooled
    /// under id 0, except that a sender of accepted queue reports takes the
    /// slot of a vehicle that only sent BSMs (whose counts go to the pool):
    /// a road full of cars heard first must not hide the RSU from the
    /// per-sender figures.
    pub(crate) fn sender(
        &mut self,
        id: u32,
        verified: bool,
        reports_queue: bool,
    ) -> &mut SenderMessages {
        let id = self.slot(id, verified, reports_queue);
        self.senders.get_mut(&id).expect("slot() made it")
    }

    /// Counts an accepted message of sender `id` (`reports_queue` as for
    /// [`MessageStats::sender`]), in all and in its counters, which it
    /// returns.
    pub(crate) fn accept(&mut self, id: u32, reports_queue: bool) -> &mut SenderMessages {
        let id = self.slot(id, true, reports_queue);
        self.accepted += 1;
        let s = self.senders.get_mut(&id).expect("slot() made it");
        if id != 0 && s.accepted == 0 {
            self.unverified -= 1;
        }
        s.accepted += 1;
        s
    }

    /// The slot sender `id` counts in (see [`MessageStats::sender`]), made
    /// if new.
    fn slot(&mut self, id: u32, verified: bool, reports_queue: bool) -> u32 {
        let known = self.senders.contains_key(&id);
        let room = self.senders.len() < MAX_TRACKED_SENDERS;
        let requested = id;
        let mut id = if known || (room && (verified || self.unverified < MAX_UNVERIFIED_SENDERS)) {
            id
        } else {
            0
        };
        if id == 0 && requested != 0 && !known && verified && reports_queue {
            let vehicle = self
                .senders
                .iter()
                .find(|(k, s)| **k != 0 && s.kind.as_deref() == Some("vehicle_obu"))
                .map(|(k, _)| *k);
            if let Some(v) = vehicle {
                let old = self.senders.remove(&v).unwrap_or_default();
                if old.accepted == 0 {
                    self.unverified -= 1;
                }
                let pool = self.senders.entry(0).or_default();
                pool.received += old.received;
                pool.accepted += old.accepted;
                pool.dropped.merge(&old.dropped);
                pool.kind.get_or_insert_with(|| "vehicle_obu".to_owned());
                id = requested;
            }
        }
        let unverified = &mut self.unverified;
        self.senders.entry(id).or_insert_with(|| {
            if id != 0 {
                *unverified += 1;
            }
            SenderMessages::default()
        });
        id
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_queue_reporter_takes_a_bsm_only_slot_when_cars_filled_the_table() {
        let mut m = MessageStats::default();
        for car in 1000..1000 + MAX_TRACKED_SENDERS as u32 {
            let s = m.accept(car, false);
            s.kind = Some("vehicle_obu".into());
            s.received += 1;
        }
        assert_eq!(m.senders.len(), MAX_TRACKED_SENDERS);
        // Another car is pooled; the RSU's first accepted report evicts one
        // car into the pool, whose counts are kept there.
        m.sender(5000, true, false).received += 1;
        assert!(!m.senders.contains_key(&5000));
        m.accept(1, true);
        assert!(m.senders.contains_key(&1));
        assert!(m.senders.len() <= MAX_TRACKED_SENDERS + 1);
        let pool = &m.senders[&0];
        assert_eq!((pool.received, pool.accepted), (2, 1));
        // An unaccepted report evicts nobody.
        m.sender(2, false, true).received += 1;
        assert!(!m.senders.contains_key(&2));
        // Nor does a queue reporter when no BSM-only sender is left to go.
        let mut full = MessageStats::default();
        for rsu in 10..10 + MAX_TRACKED_SENDERS as u32 {
            full.accept(rsu, true).kind = Some("rsu".into());
        }
        full.accept(3, true);
        assert!(!full.senders.contains_key(&3));
        assert_eq!(full.senders.len(), MAX_TRACKED_SENDERS + 1);
    }

    fn unverified_by_walk(m: &MessageStats) -> usize {
        m.senders
            .iter()
            .filter(|(k, s)| **k != 0 && s.accepted == 0)
            .count()
    }

    #[test]
    fn unverified_senders_hold_at_most_half_the_slots_and_the_count_follows_the_table() {
        let mut m = MessageStats::default();
        // A flood of corrupted sender ids: only half the table.
        for id in 1..=1000u32 {
            m.sender(id, false, false).received += 1;
            assert_eq!(m.unverified, unverified_by_walk(&m));
        }
        assert_eq!(m.unverified, MAX_UNVERIFIED_SENDERS);
        assert!(!m.senders.contains_key(&(MAX_UNVERIFIED_SENDERS as u32 + 1)));
        // A real sender still gets its own slot.
        m.accept(9000, false);
        assert!(m.senders.contains_key(&9000));
        // One of the flood's senders is accepted at last: one more
        // unverified sender fits, not two.
        m.accept(1, false);
        m.accept(1, false);
        assert_eq!(m.unverified, MAX_UNVERIFIED_SENDERS - 1);
        m.sender(2001, false, false).received += 1;
        m.sender(2002, false, false).received += 1;
        assert!(m.senders.contains_key(&2001));
        assert!(!m.senders.contains_key(&2002));
        assert_eq!(m.unverified, unverified_by_walk(&m));
        // A queue reporter evicts the first BSM-only car (100), never
        // accepted.
        let mut c = MessageStats::default();
        for car in 100..100 + MAX_TRACKED_SENDERS as u32 {
            let verified = car % 2 == 1;
            let s = if verified {
                c.accept(car, false)
            } else {
                c.sender(car, false, false)
            };
            s.kind = Some("vehicle_obu".into());
        }
        let before = c.unverified;
        c.accept(7, true);
        assert!(c.senders.contains_key(&7));
        assert_eq!(c.unverified, unverified_by_walk(&c));
        assert_eq!(c.unverified, before - 1);
    }
}
