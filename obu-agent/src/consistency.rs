//! Temporal consistency of queue reports: one corrupted or forged frame, or
//! one lying sender, must not re-plan the car.

use std::collections::HashMap;

use dsh::QueueReport;

/// A report that moves the back or front of a queue by more than this from
/// what its principal said before (after its own growth rate) is held until
/// confirmed ([`Consistency`]): an insider with a valid certificate, or a
/// corrupted frame when unsecured, must not re-plan the car alone. The same
/// as DSH's re-plan threshold, so every change that matters is confirmed.
pub const CONSISTENT_POSITION_M: f64 = 25.0;
/// The same for the queue speed.
pub const CONSISTENT_SPEED_MPS: f64 = 1.0;
/// Queue tracks (sender, queue id) remembered; the stalest go first.
const MAX_TRACKS: usize = 256;
/// Unconfirmed reports held at most; the oldest go first.
const MAX_PENDING: usize = 64;

/// What a sender last said about one of its queues.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Snapshot {
    generated_s: f64,
    validity_s: f64,
    back_m: f64,
    front_m: f64,
    speed_mps: f64,
    growth_mps: f64,
}

impl Snapshot {
    fn of(r: &QueueReport) -> Self {
        Snapshot {
            generated_s: r.generated_s,
            validity_s: r.validity_s,
            back_m: r.back_m,
            front_m: r.front_m,
            speed_mps: r.speed_mps,
            growth_mps: r.growth_mps.unwrap_or(0.0),
        }
    }

    /// Whether `r` says the same as this, allowing for the queue's growth.
    fn agrees(&self, r: &QueueReport) -> bool {
        let expected_back = self.back_m - self.growth_mps * (r.generated_s - self.generated_s);
        (r.back_m - expected_back).abs() <= CONSISTENT_POSITION_M
            && (r.front_m - self.front_m).abs() <= CONSISTENT_POSITION_M
            && (r.speed_mps - self.speed_mps).abs() <= CONSISTENT_SPEED_MPS
    }

    fn valid_at(&self, now_s: f64) -> bool {
        now_s <= self.generated_s + self.validity_s
    }
}

/// How long a principal's reports must keep saying the same thing before
/// what nobody else confirms is believed (s): ten reports at 10 Hz, not one
/// repeated.
pub const CONFIRM_S: f64 = 1.0;

/// A held report and since when its principal has been saying it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    last: Snapshot,
    since_s: f64,
}

/// Temporal consistency of queue reports, by principal (the signer's
/// certificate, or the sender id when unsigned): a report is used when it
/// agrees with what its principal said last, with what another principal
/// says or holds, or when nothing is known yet.
/// Otherwise it is held, and used once another principal's report agrees
/// with it (an independent source) or its principal has kept saying it for
/// [`CONFIRM_S`] (a consistent history): the same sender twice is not
/// enough.
#[derive(Debug, Default, Clone)]
pub(crate) struct Consistency {
    tracks: HashMap<(u64, u32), Snapshot>,
    pending: HashMap<(u64, u32), Held>,
}

fn evict_stalest<V>(map: &mut HashMap<(u64, u32), V>, max: usize, time: impl Fn(&V) -> f64) {
    while map.len() >= max {
        let Some(k) = map
            .iter()
            .min_by(|a, b| time(a.1).total_cmp(&time(b.1)))
            .map(|(k, _)| *k)
        else {
            break;
        };
        map.remove(&k);
    }
}

impl Consistency {
    /// Whether every report may be used now; records them either way.
    pub(crate) fn check(&mut self, now_s: f64, reports: &[QueueReport]) -> bool {
        self.tracks.retain(|_, t| t.valid_at(now_s));
        self.pending.retain(|_, h| h.last.valid_at(now_s));
        let mut ok = true;
        let mut confirmed = Vec::new();
        for r in reports {
            let key = (r.principal, r.queue_id);
            let independent = |(k, t): (&(u64, u32), &Snapshot)| k.0 != r.principal && t.agrees(r);
            let agrees = match self.tracks.get(&key) {
                Some(last) => last.agrees(r),
                None => self.tracks.is_empty(),
            } || self.tracks.iter().any(independent)
                || self
                    .pending
                    .iter()
                    .any(|(k, h)| k.0 != r.principal && h.last.agrees(r))
                || self
                    .pending
                    .get(&key)
                    .is_some_and(|h| h.last.agrees(r) && r.generated_s - h.since_s >= CONFIRM_S);
            if agrees {
                confirmed.push(key);
                continue;
            }
            ok = false;
            let since_s = match self.pending.get(&key) {
                Some(h) if h.last.agrees(r) => h.since_s,
                _ => r.generated_s,
            };
            if !self.pending.contains_key(&key) {
                evict_stalest(&mut self.pending, MAX_PENDING, |h| h.last.generated_s);
            }
            self.pending.insert(
                key,
                Held {
                    last: Snapshot::of(r),
                    since_s,
                },
            );
        }
        if ok {
            for (r, key) in reports.iter().zip(confirmed) {
                self.pending.remove(&key);
                if !self.tracks.contains_key(&key) {
                    evict_stalest(&mut self.tracks, MAX_TRACKS, |t| t.generated_s);
                }
                self.tracks.insert(key, Snapshot::of(r));
            }
        }
        ok
    }
}
