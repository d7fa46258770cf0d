//! Queue detection from what a roadside unit hears (issue 18), sans-IO and
//! deterministic: [`QueueDetector`] is fed one [`Observation`] per accepted
//! BSM (the sender's along-road position, speed, the time it was heard and
//! its sender id) and asked for the queue at a time.
//!
//! The rule follows the connected-vehicle queue warning of INFLO Q-WARN
//! and its successors: a vehicle is *queued* when its speed is below
//! `speed_threshold_mps`, and the end (back) of the queue is found by
//! walking upstream from the most downstream queued stretch until the
//! traffic is no longer queued. We use a default of 10 m/s (22 mph): the
//! Caltrans/CTERH queue warning simulation marks a section congested when the
//! BSM-derived speed is below 25 mph and takes the end of queue as the
//! boundary found walking upstream from the most downstream congested
//! section (cterh.org/v2x-simulation/queue-warning); 10 m/s is also the
//! threshold of this project's SUMO queue tests (README, "Traffic from
//! SUMO").
//!
//! - Table: the latest state per sender id, at most `max_vehicles` of them;
//!   entries older than `max_age_s` are dropped, and a new id beyond the cap
//!   evicts the stalest entry (both counted in [`DetectorStats`]).
//! - Queue: queued vehicles sorted along the road, split into clusters
//!   wherever two consecutive queued vehicles are more than `max_gap_m`
//!   apart; the most downstream cluster with at least `min_vehicles` is the
//!   queue (so one slow car far away is not a queue). Back = its most
//!   upstream member, front = its most downstream one (where speeds
//!   recover), speed = mean speed of every tracked vehicle between them,
//!   growth = least-squares rate at which the back moved upstream over the
//!   last `growth_window_s` of detections (m/s, positive when the queue
//!   grows).

use std::collections::{BTreeMap, VecDeque};

/// The detector's settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectorParams {
    /// Below this speed a vehicle is queued (m/s).
    pub speed_threshold_mps: f64,
    /// Largest gap between consecutive queued vehicles of one queue (m).
    pub max_gap_m: f64,
    /// Fewest queued vehicles that make a queue.
    pub min_vehicles: usize,
    /// A vehicle not heard for this long is dropped (s).
    pub max_age_s: f64,
    /// Most vehicles tracked at once.
    pub max_vehicles: usize,
    /// Window of the growth estimate (s).
    pub growth_window_s: f64,
    /// The growth is reported (not 0) once the queue's history spans this
    /// much (s): over the first detections of a queue its back jumps by a
    /// vehicle's length and gap from one 100 ms detection to the next, a
    /// "growth" of tens or hundreds of m/s that receivers refuse as
    /// implausible.
    pub growth_min_span_s: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            speed_threshold_mps: 10.0,
            max_gap_m: 150.0,
            min_vehicles: 2,
            max_age_s: 1.0,
            max_vehicles: crate::stats::MAX_TRACKED_VEHICLES,
            growth_window_s: 10.0,
            growth_min_span_s: 2.0,
        }
    }
}

/// One heard BSM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Sender id.
    pub id: u32,
    /// Along-road position (m).
    pub along_m: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// When it was heard (scenario s).
    pub t_s: f64,
}

/// A detected queue.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectedQueue {
    /// Back of queue, along the road (m).
    pub back_m: f64,
    /// Front of queue (m).
    pub front_m: f64,
    /// Mean speed inside (m/s).
    pub speed_mps: f64,
    /// Rate the back moves upstream (m/s).
    pub growth_mps: f64,
    /// Queued vehicles in it.
    pub vehicles: usize,
}

/// What the detector did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct DetectorStats {
    /// Observations taken.
    pub observations: u64,
    /// BSMs without a position or speed (ignored).
    pub incomplete: u64,
    /// Entries dropped for age.
    pub aged_out: u64,
    /// Entries evicted by the cap.
    pub evicted: u64,
    /// Detections that found a queue.
    pub queues: u64,
    /// Detections that found none.
    pub no_queue: u64,
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct QueueDetector {
    params: DetectorParams,
    table: BTreeMap<u32, Observation>,
    history: VecDeque<(f64, f64)>,
    last: Option<(f64, DetectedQueue)>,
    stats: DetectorStats,
}

/// A run of queued vehicles: each within `max_gap_m` of the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cluster {
    /// Its most upstream vehicle (m).
    pub back_m: f64,
    /// Its most downstream vehicle (m).
    pub front_m: f64,
    /// Vehicles in it.
    pub vehicles: usize,
}

/// The clusters, upstream first, of the queued ones among `vehicles`
/// (position and speed, in any order): those below the speed threshold,
/// in runs whose gaps are at most `max_gap_m`, with at least
/// `min_vehicles`. The rule of the module docs; [`find_queue`] takes the
/// last, and a vehicle's own truth the next ahead of it.
pub fn clusters(
    params: &DetectorParams,
    vehicles: impl IntoIterator<Item = (f64, f64)>,
) -> Vec<Cluster> {
    let mut slow: Vec<f64> = vehicles
        .into_iter()
        .filter(|&(_, speed_mps)| speed_mps < params.speed_threshold_mps)
        .map(|(along_m, _)| along_m)
        .collect();
    slow.sort_by(f64::total_cmp);
    let mut out: Vec<Cluster> = Vec::new();
    for x in slow {
        match out.last_mut() {
            Some(c) if x - c.front_m <= params.max_gap_m => {
                c.front_m = x;
                c.vehicles += 1;
            }
            _ => out.push(Cluster {
                back_m: x,
                front_m: x,
                vehicles: 1,
            }),
        }
    }
    out.retain(|c| c.vehicles >= params.min_vehicles.max(1));
    out
}

/// The mean speed of those of `vehicles` (position and speed) from
/// `back_m` to `front_m`, both included (0 when none is): a queue's speed,
/// of every vehicle in it, queued or not.
pub fn mean_speed(
    vehicles: impl IntoIterator<Item = (f64, f64)>,
    back_m: f64,
    front_m: f64,
) -> f64 {
    let inside: Vec<f64> = vehicles
        .into_iter()
        .filter(|&(along_m, _)| along_m >= back_m && along_m <= front_m)
        .map(|(_, speed_mps)| speed_mps)
        .collect();
    inside.iter().sum::<f64>() / inside.len().max(1) as f64
}

/// The queue in `vehicles` by the rule of the module docs, without growth
/// (0): the most downstream of the [`clusters`]. Also how a run's ground
/// truth is found from all of SUMO's vehicles.
pub fn find_queue(params: &DetectorParams, vehicles: &[Observation]) -> Option<DetectedQueue> {
    let points = || vehicles.iter().map(|o| (o.along_m, o.speed_mps));
    let c = *clusters(params, points()).last()?;
    Some(DetectedQueue {
        back_m: c.back_m,
        front_m: c.front_m,
        speed_mps: mean_speed(points(), c.back_m, c.front_m),
        growth_mps: 0.0,
        vehicles: c.vehicles,
    })
}

impl QueueDetector {
    /// A detector with `params`.
    pub fn new(params: DetectorParams) -> Self {
        QueueDetector {
            params,
            table: BTreeMap::new(),
            history: VecDeque::new(),
            last: None,
            stats: DetectorStats::default(),
        }
    }

    /// Its settings.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// What it did so far.
    pub fn stats(&self) -> &DetectorStats {
        &self.stats
    }

    /// Vehicles tracked now.
    pub fn tracked(&self) -> usize {
        self.table.len()
    }

    /// The last detection and its time, if it found a queue.
    pub fn last(&self) -> Option<(f64, DetectedQueue)> {
        self.last
    }

    /// Counts a BSM that lacked a position or speed.
    pub fn incomplete(&mut self) {
        self.stats.incomplete += 1;
    }

    /// Takes one heard BSM.
    pub fn observe(&mut self, o: Observation) {
        if !(o.along_m.is_finite() && o.speed_mps.is_finite() && o.t_s.is_finite()) {
            self.stats.incomplete += 1;
            return;
        }
        self.stats.observations += 1;
        if !self.table.contains_key(&o.id) && self.table.len() >= self.params.max_vehicles.max(1) {
            // Evict the stalest (lowest time, then lowest id).
            if let Some(id) = self
                .table
                .values()
                .min_by(|a, b| a.t_s.total_cmp(&b.t_s).then(a.id.cmp(&b.id)))
                .map(|s| s.id)
            {
                self.table.remove(&id);
                self.stats.evicted += 1;
            }
        }
        self.table.insert(o.id, o);
    }

    /// The queue at `t_s` from the vehicles heard within `max_age_s`.
    pub fn detect(&mut self, t_s: f64) -> Option<DetectedQueue> {
        let before = self.table.len();
        let max_age = self.params.max_age_s;
        self.table.retain(|_, o| t_s - o.t_s <= max_age);
        self.stats.aged_out += (before - self.table.len()) as u64;
        let vehicles: Vec<Observation> = self.table.values().copied().collect();
        let found = find_queue(&self.params, &vehicles);
        let window = self.params.growth_window_s;
        while self.history.front().is_some_and(|(t, _)| t_s - t > window) {
            self.history.pop_front();
        }
        let Some(mut q) = found else {
            self.stats.no_queue += 1;
            self.history.clear();
            self.last = None;
            return None;
        };
        self.stats.queues += 1;
        self.history.push_back((t_s, q.back_m));
        let span = self.history.front().map_or(0.0, |(first, _)| t_s - first);
        q.growth_mps = if span >= self.params.growth_min_span_s {
            -slope(&self.history)
        } else {
            0.0
        };
        self.last = Some((t_s, q));
        Some(q)
    }
}

/// Least-squares slope of `(t, x)` (0 with fewer than two distinct times).
fn slope(points: &VecDeque<(f64, f64)>) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let mt = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mx = points.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for (t, x) in points {
        num += (t - mt) * (x - mx);
        den += (t - mt) * (t - mt);
    }
    if den <= 1e-12 {
        0.0
    } else {
        num / den
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(id: u32, along_m: f64, speed_mps: f64, t_s: f64) -> Observation {
        Observation {
            id,
            along_m,
            speed_mps,
            t_s,
        }
    }

    fn detector() -> QueueDetector {
        QueueDetector::new(DetectorParams::default())
    }

    #[test]
    fn empty_and_free_flow_have_no_queue() {
        let mut d = detector();
        assert_eq!(d.detect(0.0), None);
        for i in 0..20 {
            d.observe(obs(i, 100.0 + 20.0 * f64::from(i), 24.0, 0.0));
        }
        assert_eq!(d.detect(0.1), None);
        assert_eq!(d.stats().no_queue, 2);
    }

    #[test]
    fn one_slow_car_is_not_a_queue() {
        let mut d = detector();
        for i in 0..10 {
            d.observe(obs(i, 20.0 * f64::from(i), 24.0, 0.0));
        }
        d.observe(obs(99, 1000.0, 2.0, 0.0));
        assert_eq!(d.detect(0.0), None);
        // A second slow car beyond the gap is still not a queue.
        d.observe(obs(98, 1000.0 + 200.0, 2.0, 0.0));
        assert_eq!(d.detect(0.0), None);
        // Within the gap it is.
        d.observe(obs(97, 1100.0, 2.0, 0.0));
        let q = d.detect(0.0).expect("a queue");
        assert_eq!((q.back_m, q.front_m, q.vehicles), (1000.0, 1200.0, 3));
    }

    #[test]
    fn platoon_queue_back_front_speed() {
        let mut d = detector();
        // Free flow upstream of 1000 m, queue 1000..=1400 m at 3 m/s, recovering after.
        for i in 0..20 {
            d.observe(obs(i, 500.0 + 25.0 * f64::from(i), 25.0, 0.0));
        }
        for i in 0..41 {
            d.observe(obs(100 + i, 1000.0 + 10.0 * f64::from(i), 3.0, 0.0));
        }
        for i in 0..5 {
            d.observe(obs(200 + i, 1450.0 + 30.0 * f64::from(i), 20.0, 0.0));
        }
        let q = d.detect(0.0).expect("a queue");
        assert_eq!(q.back_m, 1000.0);
        assert_eq!(q.front_m, 1400.0);
        assert!((q.speed_mps - 3.0).abs() < 1e-9, "{q:?}");
        assert_eq!(q.vehicles, 41);
        assert_eq!(q.growth_mps, 0.0);
    }

    #[test]
    fn most_downstream_queue_wins_and_ids_move() {
        let mut d = detector();
        // Two slow clusters; the downstream one (at the bottleneck) is the queue.
        for i in 0..5 {
            d.observe(obs(i, 200.0 + 10.0 * f64::from(i), 1.0, 0.0));
            d.observe(obs(10 + i, 1500.0 + 10.0 * f64::from(i), 1.0, 0.0));
        }
        assert_eq!(d.detect(0.0).map(|q| q.back_m), Some(1500.0));
        // A vehicle's newer BSM replaces its older state.
        d.observe(obs(10, 1545.0, 20.0, 0.1));
        assert_eq!(d.detect(0.1).map(|q| q.back_m), Some(1510.0));
        assert_eq!(d.tracked(), 10);
    }

    #[test]
    fn growing_queue_has_positive_growth() {
        let mut d = detector();
        // The back moves upstream at 4 m/s: a vehicle joins every 0.5 s, 2 m upstream.
        let mut last = None;
        let mut first_growth = [f64::NAN; 4];
        for k in 0..40u32 {
            let t = 0.5 * f64::from(k);
            for i in 0..=k + 2 {
                d.observe(obs(i, 2000.0 - 2.0 * f64::from(i), 1.0, t));
            }
            last = d.detect(t);
            if k < 4 {
                first_growth[k as usize] = last.unwrap().growth_mps;
            }
        }
        let q = last.expect("a queue");
        assert!((q.growth_mps - 4.0).abs() < 1e-6, "{q:?}");
        assert_eq!(first_growth, [0.0; 4], "before 2 s of history");
        assert_eq!(q.back_m, 2000.0 - 2.0 * 41.0);
    }

    #[test]
    fn noisy_speeds_around_the_threshold() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut d = detector();
        // Queue 1000..1500 at 4 +- 2 m/s (never above 10), free flow upstream at
        // 22 +- 2 m/s (never below 10): the back stays at the first queued car.
        for i in 0..50u32 {
            let s = 4.0 + rng.gen_range(-2.0..2.0);
            d.observe(obs(i, 1000.0 + 10.0 * f64::from(i), s, 0.0));
        }
        for i in 0..30u32 {
            let s = 22.0 + rng.gen_range(-2.0..2.0);
            d.observe(obs(100 + i, 400.0 + 20.0 * f64::from(i), s, 0.0));
        }
        let q = d.detect(0.0).expect("a queue");
        assert_eq!(q.back_m, 1000.0);
        assert_eq!(q.front_m, 1490.0);
        assert!((q.speed_mps - 4.0).abs() < 0.6, "{q:?}");
        // Same inputs, same output.
        let mut again = d.clone();
        assert_eq!(again.detect(0.0), Some(q));
    }

    #[test]
    fn table_is_bounded_and_ages_out() {
        let mut d = QueueDetector::new(DetectorParams {
            max_vehicles: 8,
            ..DetectorParams::default()
        });
        for i in 0..20u32 {
            d.observe(obs(i, f64::from(i), 1.0, 0.01 * f64::from(i)));
        }
        assert_eq!(d.tracked(), 8);
        assert_eq!(d.stats().evicted, 12);
        // The newest eight (ids 12..20) are kept.
        let q = d.detect(0.2).expect("a queue");
        assert_eq!(q.back_m, 12.0);
        // Nothing heard for more than max_age_s: all aged out, no queue.
        assert_eq!(d.detect(5.0), None);
        assert_eq!(d.tracked(), 0);
        assert_eq!(d.stats().aged_out, 8);
        d.observe(obs(1, f64::NAN, 1.0, 5.0));
        assert_eq!(d.stats().incomplete, 1);
    }
}
