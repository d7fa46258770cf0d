//! `metrics.json`'s `traffic` section for SUMO runs (issue 18): what the
//! whole traffic did, from every SUMO vehicle's state after each step, and
//! how well the detecting RSU found the back of queue.
//!
//! - SUMO's own queue: [`rsu_emulator::detect::find_queue`] on every
//!   vehicle (connected or not) with the detecting RSU's threshold (10 m/s
//!   without one), the same gap rule; the BOQ error is |detected − SUMO's|
//!   at each step where both exist and the RSU's last detection is at most
//!   0.5 s old; steps where only one exists are counted apart.
//! - Throughput at the bottleneck: vehicles whose front crossed its
//!   position, (n − 1) per the time between the first and last crossing.
//! - Travel time: from a vehicle's first step on the road to its last
//!   (vehicles that left the road during the run; with a warm-up, not
//!   those already on the road at the run's first step).
//! - Speed standard deviation upstream of the queue: every vehicle in the
//!   500 m upstream of SUMO's back of queue, pooled over the steps with one.
//! - Hard braking: episodes of a vehicle's deceleration beyond
//!   [`dsh::metrics::HARD_BRAKE_MPS2`] (0.4 g, as for the ego).
//! - Fuel: VT-Micro ([`dsh::fuel::vt_micro_l_per_s`]) on every vehicle's
//!   speed and acceleration each step.

use std::collections::{BTreeMap, BTreeSet};

use rsu_emulator::detect::{clusters, find_queue, mean_speed, DetectorParams, Observation};
use serde::Serialize;
use v2x_traci::network::VEHICLE_SPACING_M;
use v2x_traci::VehicleState;

/// Length upstream of the BOQ whose speeds make `upstream_speed_std_mps` (m).
pub const UPSTREAM_WINDOW_M: f64 = 500.0;

/// `metrics.json` `traffic`; see the module docs. Positions along the road (m), times in
/// scenario seconds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrafficReport {
    /// The speed below which a vehicle is queued (m/s).
    pub queue_speed_threshold_mps: f64,
    /// The RSU whose detection is scored (the first with `detection`).
    pub detecting_rsu: Option<u32>,
    /// Median |detected BOQ − SUMO's BOQ| (m).
    pub boq_error_m_p50: Option<f64>,
    /// Its 95th percentile (m).
    pub boq_error_m_p95: Option<f64>,
    /// Steps scored.
    pub boq_error_samples: u64,
    /// Steps where SUMO had a queue and the RSU reported none.
    pub boq_missed_steps: u64,
    /// Steps where the RSU reported a queue and SUMO had none.
    pub boq_false_steps: u64,
    /// SUMO's BOQ at the end of the run (m; `None` without a queue then).
    pub boq_final_m: Option<f64>,
    /// The fixed upstream point (m).
    pub boq_reference_m: f64,
    /// When SUMO's BOQ first reached it (s).
    pub boq_reached_reference_s: Option<f64>,
    /// The bottleneck's position (m).
    pub bottleneck_m: Option<f64>,
    /// Vehicles that passed it.
    pub bottleneck_passed: u64,
    /// Throughput there (veh/h).
    pub throughput_veh_per_h: Option<f64>,
    /// Vehicles that completed the road.
    pub completed: u64,
    /// Their mean travel time (s).
    pub travel_time_s_mean: Option<f64>,
    /// Its standard deviation (s).
    pub travel_time_s_std: Option<f64>,
    /// The road at the speed limit (s).
    pub free_flow_travel_time_s: f64,
    /// Speed standard deviation upstream of the queue (m/s).
    pub upstream_speed_std_mps: Option<f64>,
    /// Hard-braking episodes over all vehicles.
    pub hard_brake_events: u64,
    /// Fuel over all vehicles (l).
    pub fuel_l: f64,
    /// The UAV's camera detection (`[uav] detection = "camera"`), scored
    /// like the RSU's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav_detection: Option<UavDetectionReport>,
    /// The ego as one of SUMO's vehicles (`ego.engine = "sumo"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego: Option<TrafficEgo>,
}

/// `metrics.json` `traffic.ego`: the ego as one of SUMO's vehicles (its
/// trajectory and DSH metrics are the run's own, at the top level, scored
/// against SUMO's queue).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrafficEgo {
    /// When it departed (scenario s; the step before SUMO first had it on
    /// the road), if it did.
    pub departed_s: Option<f64>,
    /// The speed commands its DSH sent SUMO.
    #[serde(flatten)]
    pub follow: dsh::FollowStats,
}

/// `metrics.json` `traffic.uav_detection`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UavDetectionReport {
    /// The UAV's id.
    pub uav: u32,
    /// Its camera footprint along the road (m).
    pub footprint_m: f64,
    /// Median |detected BOQ − SUMO's BOQ| (m).
    pub boq_error_m_p50: Option<f64>,
    /// Its 95th percentile (m).
    pub boq_error_m_p95: Option<f64>,
    /// Steps scored.
    pub boq_error_samples: u64,
    /// Steps where SUMO had a queue and the UAV reported none.
    pub boq_missed_steps: u64,
    /// Steps where the UAV reported a queue and SUMO had none.
    pub boq_false_steps: u64,
}

/// A detector's back of queue against SUMO's, step by step.
#[derive(Debug, Clone, Default)]
struct Score {
    errors: Vec<f64>,
    missed: u64,
    false_steps: u64,
}

impl Score {
    /// One step: `detected` is the last report (time, BOQ), counted when at
    /// most 0.5 s old; `truth` SUMO's BOQ.
    fn step(&mut self, t_s: f64, detected: Option<(f64, f64)>, truth: Option<f64>) {
        let detected = detected.filter(|(td, _)| t_s - td <= 0.5).map(|d| d.1);
        match (detected, truth) {
            (Some(d), Some(s)) => self.errors.push((d - s).abs()),
            (None, Some(_)) => self.missed += 1,
            (Some(_), None) => self.false_steps += 1,
            (None, None) => {}
        }
    }

    /// The p50 and p95 of the errors.
    fn quantiles(&self) -> (Option<f64>, Option<f64>) {
        let mut e = self.errors.clone();
        e.sort_by(f64::total_cmp);
        let q = |p: f64| -> Option<f64> {
            (!e.is_empty()).then(|| e[((e.len() - 1) as f64 * p).round() as usize])
        };
        (q(0.5), q(0.95))
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then_some(self.mean)
    }
    fn std(&self) -> Option<f64> {
        (self.n > 0).then(|| (self.m2 / self.n as f64).sqrt())
    }
}

#[derive(Debug, Clone)]
struct Seen {
    /// On the road at the first step after a warm-up: its travel time is
    /// not known.
    partial: bool,
    first_s: f64,
    last_s: f64,
    along_m: f64,
    braking: bool,
}

/// Accumulates a [`TrafficReport`] step by step.
#[derive(Debug, Clone)]
pub struct TrafficMeter {
    params: DetectorParams,
    detecting_rsu: Option<u32>,
    bottleneck_m: Option<f64>,
    reference_m: f64,
    free_flow_s: f64,
    dt_s: f64,
    /// `traffic.warmup_s` > 0: SUMO's road is not empty at the first step.
    warmed_up: bool,
    /// The first step's time, once there was one.
    first_step_s: Option<f64>,
    seen: BTreeMap<String, Seen>,
    rsu: Score,
    /// The UAV's id, camera footprint (m) and score.
    uav: Option<(u32, f64, Score)>,
    final_boq: Option<f64>,
    reached_s: Option<f64>,
    crossings: Vec<f64>,
    travel: Moments,
    upstream: Moments,
    hard: u64,
    fuel_l: f64,
}

impl TrafficMeter {
    /// A meter for `scenario` (a SUMO one); `detecting` is the scored RSU's id
    /// and threshold.
    pub fn new(scenario: &v2x_scenario::Scenario, detecting: Option<(u32, f64)>) -> Self {
        let t = scenario.traffic.clone().unwrap_or_default();
        let (from_m, to_m) = scenario
            .sumo_extent()
            .unwrap_or((0.0, scenario.run.end_m.unwrap_or(1000.0)));
        let bottleneck_m = t.bottleneck.map(|b| b.position_m);
        let reference_m = t
            .boq_reference_m
            .unwrap_or(bottleneck_m.unwrap_or(to_m) - UPSTREAM_WINDOW_M);
        let params = DetectorParams {
            speed_threshold_mps: detecting.map_or(10.0, |d| d.1),
            ..DetectorParams::default()
        };
        TrafficMeter {
            params,
            detecting_rsu: detecting.map(|d| d.0),
            bottleneck_m,
            reference_m,
            free_flow_s: (to_m - from_m) / scenario.road.speed_limit_mps.max(0.1),
            dt_s: scenario.run.dt_s,
            warmed_up: t.warmup_s() > 0.0,
            first_step_s: None,
            seen: BTreeMap::new(),
            rsu: Score::default(),
            uav: scenario
                .uav
                .filter(|u| u.detection == v2x_scenario::UavDetection::Camera)
                .map(|u| (u.id, 2.0 * u.camera_half_footprint_m(), Score::default())),
            final_boq: None,
            reached_s: None,
            crossings: Vec::new(),
            travel: Moments::default(),
            upstream: Moments::default(),
            hard: 0,
            fuel_l: 0.0,
        }
    }

    /// One SUMO step at `t_s`: every vehicle on the road, and the last
    /// back of queue (with its time) the detecting RSU and the UAV's camera
    /// reported.
    pub fn step<'a>(
        &mut self,
        t_s: f64,
        vehicles: impl Iterator<Item = &'a VehicleState>,
        detected: Option<(f64, f64)>,
        camera_detected: Option<(f64, f64)>,
    ) {
        let vehicles: Vec<&VehicleState> = vehicles.collect();
        let first_step = *self.first_step_s.get_or_insert(t_s) == t_s;
        let mut present = BTreeSet::new();
        let hard = dsh::metrics::HARD_BRAKE_MPS2;
        for v in &vehicles {
            present.insert(v.id.as_str());
            self.fuel_l += dsh::fuel::vt_micro_l_per_s(v.speed_mps, v.accel_mps2) * self.dt_s;
            let braking = -v.accel_mps2 > hard;
            match self.seen.get_mut(&v.id) {
                Some(s) => {
                    if let Some(b) = self.bottleneck_m {
                        if s.along_m < b && v.along_m >= b {
                            self.crossings.push(t_s);
                        }
                    }
                    if braking && !s.braking {
                        self.hard += 1;
                    }
                    s.braking = braking;
                    s.along_m = v.along_m;
                    s.last_s = t_s;
                }
                None => {
                    self.hard += u64::from(braking);
                    self.seen.insert(
                        v.id.clone(),
                        Seen {
                            partial: first_step && self.warmed_up,
                            first_s: t_s,
                            last_s: t_s,
                            along_m: v.along_m,
                            braking,
                        },
                    );
                }
            }
        }
        let gone: Vec<String> = self
            .seen
            .keys()
            .filter(|id| !present.contains(id.as_str()))
            .cloned()
            .collect();
        for id in gone {
            if let Some(s) = self.seen.remove(&id).filter(|s| !s.partial) {
                self.travel.add(s.last_s - s.first_s + self.dt_s);
            }
        }
        let all: Vec<Observation> = vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| Observation {
                id: i as u32,
                along_m: v.along_m,
                speed_mps: v.speed_mps,
                t_s,
            })
            .collect();
        let truth = find_queue(&self.params, &all).map(|q| q.back_m);
        self.final_boq = truth;
        if let Some(back) = truth {
            if self.reached_s.is_none() && back <= self.reference_m {
                self.reached_s = Some(t_s);
            }
            for v in &vehicles {
                if v.along_m < back && v.along_m >= back - UPSTREAM_WINDOW_M {
                    self.upstream.add(v.speed_mps);
                }
            }
        }
        if self.detecting_rsu.is_some() {
            self.rsu.step(t_s, detected, truth);
        }
        if let Some((_, _, score)) = &mut self.uav {
            score.step(t_s, camera_detected, truth);
        }
    }

    /// The queue vehicle `id` (the ego) meets, among `vehicles` without
    /// it: of the [`clusters`] of queued vehicles (below the meter's speed,
    /// gaps of at most its `max_gap_m`, at least `min_vehicles`), the back
    /// of the most upstream one whose front is at or past `d_m` (the last
    /// one's, when all are behind) less [`VEHICLE_SPACING_M`] (where a
    /// follower's front stops behind the last queued vehicle's), the
    /// front of the last one, and the mean speed of the vehicles between.
    /// The ego's own truth: SUMO's queue at a lane drop comes in waves,
    /// and the one to meet is the next ahead, not the one the detector's
    /// rule finds walking up from the bottleneck.
    pub fn queue_ahead(
        &self,
        vehicles: &[&VehicleState],
        id: &str,
        d_m: f64,
    ) -> Option<dsh::QueueTruth> {
        let others = || {
            vehicles
                .iter()
                .filter(|v| v.id != id)
                .map(|v| (v.along_m, v.speed_mps))
        };
        let clusters = clusters(&self.params, others());
        let last = *clusters.last()?;
        let back = clusters
            .iter()
            .find(|c| c.front_m >= d_m)
            .map_or(last.back_m, |c| c.back_m);
        Some(dsh::QueueTruth {
            back_m: back - VEHICLE_SPACING_M,
            front_m: last.front_m,
            speed_mps: mean_speed(others(), back, last.front_m),
            growth_mps: 0.0,
        })
    }

    /// The report.
    pub fn report(&self) -> TrafficReport {
        let (p50, p95) = self.rsu.quantiles();
        let throughput = match (self.crossings.first(), self.crossings.last()) {
            (Some(a), Some(b)) if b > a => {
                Some((self.crossings.len() - 1) as f64 * 3600.0 / (b - a))
            }
            _ => None,
        };
        TrafficReport {
            queue_speed_threshold_mps: self.params.speed_threshold_mps,
            detecting_rsu: self.detecting_rsu,
            boq_error_m_p50: p50,
            boq_error_m_p95: p95,
            boq_error_samples: self.rsu.errors.len() as u64,
            boq_missed_steps: self.rsu.missed,
            boq_false_steps: self.rsu.false_steps,
            boq_final_m: self.final_boq,
            boq_reference_m: self.reference_m,
            boq_reached_reference_s: self.reached_s,
            bottleneck_m: self.bottleneck_m,
            bottleneck_passed: self.crossings.len() as u64,
            throughput_veh_per_h: throughput,
            completed: self.travel.n,
            travel_time_s_mean: self.travel.mean(),
            travel_time_s_std: self.travel.std(),
            free_flow_travel_time_s: self.free_flow_s,
            upstream_speed_std_mps: self.upstream.std(),
            hard_brake_events: self.hard,
            fuel_l: self.fuel_l,
            uav_detection: self.uav.as_ref().map(|(uav, footprint_m, score)| {
                let (p50, p95) = score.quantiles();
                UavDetectionReport {
                    uav: *uav,
                    footprint_m: *footprint_m,
                    boq_error_m_p50: p50,
                    boq_error_m_p95: p95,
                    boq_error_samples: score.errors.len() as u64,
                    boq_missed_steps: score.missed,
                    boq_false_steps: score.false_steps,
                }
            }),
            ego: None,
        }
    }
}

/// One induction loop's state over the last [`LoopMeter::WINDOW_S`], for queue detection
/// from loops (`[[rsu]] detection = ["loops"]`).
///
/// SUMO's last-step values do not say "queued" by themselves: a vehicle on
/// the loop that has not left it within the step reads as one vehicle at
/// speed -1, whether it is stopped or entered at 30 m/s. Over a window of
/// steps the occupancy does: a standing or crawling queue keeps a loop
/// covered (a 5 m car every 7.5 m is 67 %), free flow even at capacity
/// does not by far (30 m/s, one car every 2.4 s per lane: 7 %; 4500 veh/h
/// over three lanes at 25 m/s: 30 %). A loop covered for at least
/// [`LoopMeter::QUEUED_OCCUPANCY`] of the window reads 0 m/s (vehicles
/// standing or crawling on it); otherwise the mean of the speeds SUMO
/// reported in it (vehicles that left it), if any.
#[derive(Debug, Clone, Default)]
pub struct LoopMeter {
    /// (occupied, reported mean speed) per step, the newest last.
    steps: std::collections::VecDeque<(bool, Option<f64>)>,
    window: usize,
}

impl LoopMeter {
    /// The window (s): short against a queue's growth (loop stations on
    /// real freeways aggregate over 20-30 s); 5 s missed every step on
    /// sumo.toml, its mean speeds mixing the flow before the queue.
    pub const WINDOW_S: f64 = 2.0;

    /// Occupancy at which a loop counts as queued: tuned on sumo.toml
    /// (README, "Queue detection"): 30 % took its dense free flow for a
    /// queue, 50 % caught almost none.
    pub const QUEUED_OCCUPANCY: f64 = 0.4;

    /// A meter over the last `window` steps (at least 1).
    pub fn new(window: usize) -> Self {
        LoopMeter {
            steps: std::collections::VecDeque::with_capacity(window.max(1)),
            window: window.max(1),
        }
    }

    /// One step's reading: vehicles over the loop and their mean speed
    /// (negative: none reported).
    pub fn step(&mut self, vehicles: i32, mean_speed_mps: f64) {
        if self.steps.len() == self.window {
            self.steps.pop_front();
        }
        let speed = (vehicles > 0 && mean_speed_mps >= 0.0 && mean_speed_mps.is_finite())
            .then_some(mean_speed_mps);
        self.steps.push_back((vehicles > 0, speed));
    }

    /// The speed the loop reads now (module docs), `None` when nothing
    /// was over it in the window.
    pub fn speed_mps(&self) -> Option<f64> {
        let occupied = self.steps.iter().filter(|s| s.0).count();
        if occupied == 0 {
            return None;
        }
        if occupied as f64 >= Self::QUEUED_OCCUPANCY * self.window as f64 {
            return Some(0.0);
        }
        let speeds: Vec<f64> = self.steps.iter().filter_map(|s| s.1).collect();
        (!speeds.is_empty()).then(|| speeds.iter().sum::<f64>() / speeds.len() as f64)
    }
}

#[cfg(test)]
mod loop_tests {
    use super::LoopMeter;

    #[test]
    fn a_covered_loop_is_queued_a_passing_car_is_not() {
        let mut m = LoopMeter::new(10);
        assert_eq!(m.speed_mps(), None);
        // Free flow: one car over it for 2 of 10 steps, leaving at 28 m/s.
        m.step(1, -1.0);
        m.step(1, 28.0);
        for _ in 0..8 {
            m.step(0, -1.0);
        }
        assert_eq!(m.speed_mps(), Some(28.0));
        // A car standing on it (never leaves: always -1): once the passing
        // car's steps are out of the window, covered 3 steps of 10 reads
        // nothing, 4 (40 %) reads queued, whatever left meanwhile.
        for _ in 0..3 {
            m.step(1, -1.0);
        }
        assert_eq!(m.speed_mps(), None);
        m.step(1, -1.0);
        assert_eq!(m.speed_mps(), Some(0.0));
        m.step(1, 3.0);
        assert_eq!(m.speed_mps(), Some(0.0));
        // A slow car leaving a loop that is mostly free: its speed.
        let mut m = LoopMeter::new(10);
        m.step(1, 3.0);
        assert_eq!(m.speed_mps(), Some(3.0));
        // Entered, not left, nothing else in the window: no speed known.
        let mut m = LoopMeter::new(10);
        m.step(1, -1.0);
        assert_eq!(m.speed_mps(), None);
    }
}

#[cfg(test)]
mod queue_ahead_tests {
    use super::*;

    fn car(id: &str, along_m: f64, speed_mps: f64) -> VehicleState {
        VehicleState {
            id: id.into(),
            along_m,
            lane: "e0_0".into(),
            lane_index: 0,
            speed_mps,
            accel_mps2: 0.0,
        }
    }

    #[test]
    fn the_ego_meets_the_next_wave_ahead_and_leaves_past_the_last() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/sumo.toml");
        let sc = v2x_scenario::Scenario::load(std::path::Path::new(path), &[]).unwrap();
        let meter = TrafficMeter::new(&sc, Some((1, 10.0)));
        // Two waves of queued cars (below 10 m/s, gaps within the
        // detector's), free flow between them, one slow car alone, and the
        // ego itself slow at 990 m (not counted).
        let mut cars = vec![car("free", 500.0, 25.0), car("alone", 700.0, 3.0)];
        cars.extend((0..4).map(|k| car(&format!("a{k}"), 1000.0 + 8.0 * f64::from(k), 2.0)));
        cars.extend((0..5).map(|k| car(&format!("b{k}"), 1400.0 + 8.0 * f64::from(k), 4.0)));
        cars.push(car("between", 1200.0, 20.0));
        cars.push(car(EGO_VEHICLE, 990.0, 1.0));
        let all: Vec<&VehicleState> = cars.iter().collect();
        let q = |d_m: f64| meter.queue_ahead(&all, EGO_VEHICLE, d_m).unwrap();
        // Upstream of both: the first wave's back, a spacing short of it;
        // the front is the last wave's; the speed is of every car between.
        let first = q(600.0);
        assert_eq!(first.back_m, 1000.0 - VEHICLE_SPACING_M);
        assert_eq!(first.front_m, 1432.0);
        let mean = (4.0 * 2.0 + 5.0 * 4.0 + 20.0) / 10.0;
        assert!(
            (first.speed_mps - mean).abs() < 1e-12,
            "{}",
            first.speed_mps
        );
        // Inside the first wave: still its back (reached).
        assert_eq!(q(1010.0).back_m, 1000.0 - VEHICLE_SPACING_M);
        // Past it: the second wave's back.
        assert_eq!(q(1100.0).back_m, 1400.0 - VEHICLE_SPACING_M);
        // Past the last: the last wave, behind the ego (exited).
        let past = q(1500.0);
        assert!(past.back_m < 1500.0 && past.front_m < 1500.0);
        // No queue without queued cars.
        let free = [car("x", 100.0, 25.0)];
        let free: Vec<&VehicleState> = free.iter().collect();
        assert_eq!(meter.queue_ahead(&free, EGO_VEHICLE, 0.0), None);
    }

    const EGO_VEHICLE: &str = v2x_traci::network::EGO_VEHICLE_ID;
}
