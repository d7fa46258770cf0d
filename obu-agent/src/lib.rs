//! The ego vehicle's OBU agent as a sans-IO node ([`v2x_link::Node`]).
//!
//! It receives link frames, refuses with a typed [`DropReason`] what is
//! malformed, stale (older than its validity), implausible (back of queue
//! downstream of the front, a queue faster than the speed limit, positions
//! off the road, a sender tens of km away, a timestamp in the future) or
//! duplicated; hands the queue reports it accepts to DSH (which fuses RSU
//! and UAV reports); runs the vehicle at the scenario's control rate
//! (100 Hz); and broadcasts its BSM at 10 Hz. DSH uses only what it
//! received: the scenario's ground truth serves the driver's own sight of
//! the queue and the scoring, nothing else.

pub mod background;

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::time::Duration;

use dsh::{EgoLoop, Profile, QueueReport, QueueTruth, Sample};
use v2x_codec::domain::{
    time, AccelerationSet, AuxBrakes, BrakeBoost, BrakeStatus, Bsm, PositionalAccuracy,
    SystemStatus, TransmissionState, VehicleSize, WheelBrakes,
};
use v2x_codec::Message;
use v2x_link::wsm::{self, DropCounts, DropReason};
use v2x_link::{GeoPos, Instant, Node, NodeId, TxMeta};
use v2x_scenario::{LatLon, Scenario};

/// BSM rate: 10 Hz (SAE J2945/1).
pub const BSM_INTERVAL: Duration = Duration::from_millis(100);
/// Reports whose positions lie farther than this from the road are refused.
pub const MAX_OFF_ROAD_M: f64 = 100.0;
/// Senders farther than this are refused, whatever the link said: no DSRC
/// radio reaches that far.
pub const MAX_SENDER_DISTANCE_M: f64 = 5_000.0;
/// Clock skew tolerated before a timestamp counts as "in the future".
pub const MAX_FUTURE_S: f64 = 1.0;
/// Senders tracked individually; beyond, they are pooled under id 0.
pub const MAX_TRACKED_SENDERS: usize = 64;
/// Of those, at most this many may be senders none of whose messages was
/// accepted yet, so that a flood of corrupted sender ids cannot take the
/// slots of the real senders that come into range later.
pub const MAX_UNVERIFIED_SENDERS: usize = MAX_TRACKED_SENDERS / 2;
/// Message ages kept per sender for the percentiles.
pub const MAX_AGE_SAMPLES: usize = 100_000;
/// A report that moves the back or front of a queue by more than this from
/// what its sender said before (after the sender's own growth rate) is held
/// until a second report confirms it: 1609.2 signatures are not verified yet,
/// so one corrupted or forged frame must not re-plan the car. The same as
/// DSH's re-plan threshold, so every change that matters is confirmed.
pub const CONSISTENT_POSITION_M: f64 = 25.0;
/// The same for the queue speed.
pub const CONSISTENT_SPEED_MPS: f64 = 1.0;
/// Queue tracks (sender, queue id) remembered; the stalest go first.
const MAX_TRACKS: usize = 256;
/// Unconfirmed reports held at most; the oldest go first.
const MAX_PENDING: usize = 64;
/// Recently accepted message keys remembered for duplicate detection.
const DUPLICATE_WINDOW: usize = 512;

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
    ages_ms: Vec<f64>,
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
}

fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (p / 100.0 * (sorted.len() - 1) as f64).round() as usize;
    Some(sorted[rank.min(sorted.len() - 1)])
}

impl MessageStats {
    /// The counters of sender `id`; `verified` when the message at hand was
    /// accepted. A new sender gets its own slot while there is room (and,
    /// when not verified, while fewer than [`MAX_UNVERIFIED_SENDERS`] hold
    /// one); otherwise it is pooled under id 0.
    fn sender(&mut self, id: u32, verified: bool) -> &mut SenderMessages {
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
            self.dropped.summary()
        )
    }
}

/// The trajectory as CSV: `t_s,d_m,v_mps,a_mps2,v_ref_mps,jerk_mps3,phase,true_boq_m`.
pub fn trajectory_csv(samples: &[Sample]) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(samples.len() * 64);
    s.push_str("t_s,d_m,v_mps,a_mps2,v_ref_mps,jerk_mps3,phase,true_boq_m\n");
    for p in samples {
        let phase = match p.phase {
            dsh::Phase::Cruise => "cruise",
            dsh::Phase::Approach => "approach",
            dsh::Phase::InQueue => "in-queue",
            dsh::Phase::Recovery => "recovery",
            dsh::Phase::Fallback => "fallback",
        };
        let _ = writeln!(
            s,
            "{:.2},{:.3},{:.4},{:.4},{:.4},{:.4},{},{:.3}",
            p.t_s, p.d_m, p.v_mps, p.a_mps2, p.v_ref_mps, p.jerk_mps3, phase, p.true_back_m
        );
    }
    s
}

/// `metrics.json`: the DSH metrics, with the agent's `messages` section when
/// the information came over the link.
pub fn metrics_json(
    metrics: &dsh::Metrics,
    messages: Option<&MessageStats>,
) -> Result<serde_json::Value, serde_json::Error> {
    let mut value = serde_json::to_value(metrics)?;
    if let (Some(m), Some(obj)) = (messages, value.as_object_mut()) {
        obj.insert("messages".into(), serde_json::to_value(m)?);
    }
    Ok(value)
}

/// The BSM of one of the project's cars at along-road `d_m` on `road`:
/// position and heading from the road, `speed_mps`, longitudinal
/// acceleration `accel_mps2` (wheel brakes shown applied below -0.5 m/s^2),
/// a 1.85 m x 4.8 m passenger car, secMark from `now` (Unix time). Shared by
/// the ego agent and the background traffic.
pub fn car_bsm(
    road: &v2x_scenario::Road,
    id: NodeId,
    msg_cnt: u8,
    now: Instant,
    d_m: f64,
    speed_mps: f64,
    accel_mps2: f64,
) -> Message {
    let here = road.position_at(d_m);
    let ahead = road.position_at(d_m + 1.0);
    let (e, n, _) = GeoPos::new(ahead.lat, ahead.lon).enu_from(&GeoPos::new(here.lat, here.lon));
    let heading = e.atan2(n).to_degrees().rem_euclid(360.0);
    let unix_ms = (now.micros() / 1000) as i64;
    let braking = accel_mps2 < -0.5;
    Message::BasicSafetyMessage(Bsm {
        msg_cnt,
        id: id.0.into(),
        sec_mark_s: Some((unix_ms % 60_000) as f64 / 1000.0),
        lat_deg: Some((here.lat * 1e7).round() / 1e7),
        lon_deg: Some((here.lon * 1e7).round() / 1e7),
        elevation_m: None,
        accuracy: PositionalAccuracy {
            semi_major_m: Some(1.5),
            semi_minor_m: Some(1.5),
            orientation_deg: None,
        },
        transmission: TransmissionState::ForwardGears,
        speed_mps: Some(speed_mps.clamp(0.0, 163.8)),
        heading_deg: Some(if heading >= 359.9875 { 0.0 } else { heading }),
        steering_wheel_angle_deg: Some(0.0),
        accel: AccelerationSet {
            long_mps2: Some(accel_mps2.clamp(-20.0, 20.0)),
            lat_mps2: Some(0.0),
            vert_g: None,
            yaw_rate_dps: 0.0,
        },
        brakes: BrakeStatus {
            wheel_brakes: WheelBrakes {
                left_front: braking,
                left_rear: braking,
                right_front: braking,
                right_rear: braking,
                unavailable: false,
            },
            traction: SystemStatus::On,
            abs: SystemStatus::On,
            scs: SystemStatus::On,
            brake_boost: BrakeBoost::Unavailable,
            aux_brakes: AuxBrakes::Unavailable,
        },
        size: VehicleSize {
            width_m: 1.85,
            length_m: 4.8,
        },
        part_ii: Vec::new(),
        regional: Vec::new(),
    })
}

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

/// Temporal consistency of queue reports: a report is used when it agrees
/// with what its sender said last, or, for a sender not heard from, with
/// what some other sender says (or nothing is known yet); otherwise it is
/// held, and used only when the sender's next report confirms it.
#[derive(Debug, Default)]
struct Consistency {
    tracks: HashMap<(u32, u32), Snapshot>,
    pending: HashMap<(u32, u32), Snapshot>,
}

fn evict_stalest(map: &mut HashMap<(u32, u32), Snapshot>, max: usize) {
    while map.len() >= max {
        let Some(k) = map
            .iter()
            .min_by(|a, b| a.1.generated_s.total_cmp(&b.1.generated_s))
            .map(|(k, _)| *k)
        else {
            break;
        };
        map.remove(&k);
    }
}

impl Consistency {
    /// Whether every report may be used now; records them either way.
    fn check(&mut self, now_s: f64, reports: &[QueueReport]) -> bool {
        self.tracks.retain(|_, t| t.valid_at(now_s));
        self.pending.retain(|_, t| t.valid_at(now_s));
        let mut ok = true;
        let mut confirmed = Vec::new();
        for r in reports {
            let key = (r.source, r.queue_id);
            let agrees = match self.tracks.get(&key) {
                Some(last) => last.agrees(r),
                None => self.tracks.is_empty() || self.tracks.values().any(|t| t.agrees(r)),
            } || self.pending.get(&key).is_some_and(|p| p.agrees(r));
            if agrees {
                confirmed.push(key);
            } else {
                ok = false;
                if !self.pending.contains_key(&key) {
                    evict_stalest(&mut self.pending, MAX_PENDING);
                }
                self.pending.insert(key, Snapshot::of(r));
            }
        }
        if ok {
            for (r, key) in reports.iter().zip(confirmed) {
                self.pending.remove(&key);
                if !self.tracks.contains_key(&key) {
                    evict_stalest(&mut self.tracks, MAX_TRACKS);
                }
                self.tracks.insert(key, Snapshot::of(r));
            }
        }
        ok
    }
}

/// The ego OBU agent.
#[derive(Debug)]
pub struct ObuNode {
    id: NodeId,
    scenario: Scenario,
    truth: QueueTruth,
    epoch: Instant,
    psid: u32,
    dt: Duration,
    end_m: f64,
    duration_s: f64,
    ego: EgoLoop,
    step: u64,
    next_control: Instant,
    next_bsm: Instant,
    done: bool,
    travel_time_s: Option<f64>,
    seq: u32,
    msg_cnt: u8,
    outbox: VecDeque<Vec<u8>>,
    samples: Vec<Sample>,
    recent: VecDeque<(u32, u8, i64)>,
    recent_set: HashSet<(u32, u8, i64)>,
    consistency: Consistency,
    stats: MessageStats,
}

impl ObuNode {
    /// The scenario's ego vehicle following `profile`, node `id`, with the
    /// scenario's time zero at `epoch`.
    pub fn new(
        scenario: &Scenario,
        profile: Profile,
        id: NodeId,
        epoch: Instant,
        psid: u32,
    ) -> Self {
        let cfg = scenario.sim_config(profile);
        ObuNode {
            id,
            scenario: scenario.clone(),
            truth: cfg.queue,
            epoch,
            psid,
            dt: Duration::from_secs_f64(cfg.dt_s),
            end_m: cfg.end_m,
            duration_s: cfg.duration_s,
            ego: EgoLoop::new(&cfg),
            step: 0,
            next_control: epoch,
            next_bsm: epoch,
            done: false,
            travel_time_s: None,
            seq: 0,
            msg_cnt: 0,
            outbox: VecDeque::new(),
            samples: Vec::new(),
            recent: VecDeque::new(),
            recent_set: HashSet::new(),
            consistency: Consistency::default(),
            stats: MessageStats::default(),
        }
    }

    /// Whether the scenario has ended for this car (section passed or
    /// duration reached).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The trajectory so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The message counters so far.
    pub fn message_stats(&self) -> &MessageStats {
        &self.stats
    }

    /// The DSH metrics and activation of the run so far, and the message
    /// counters with their percentiles.
    pub fn finish(&self) -> (dsh::Metrics, Option<dsh::Activation>, MessageStats) {
        let (metrics, activation) = self.ego.finish(self.travel_time_s);
        let mut stats = self.stats.clone();
        stats.finish();
        (metrics, activation, stats)
    }

    fn scenario_s(&self, now: Instant) -> f64 {
        now.saturating_since(self.epoch).as_secs_f64()
    }

    fn geo(&self, along_m: f64) -> GeoPos {
        let p = self.scenario.road.position_at(along_m);
        GeoPos::new(p.lat, p.lon)
    }

    fn off_road_m(&self, p: &v2x_codec::domain::Position) -> f64 {
        let ll = LatLon {
            lat: p.lat_deg,
            lon: p.lon_deg,
        };
        let on_road = self.geo(self.scenario.road.along(ll));
        on_road.distance_m(&GeoPos::new(p.lat_deg, p.lon_deg))
    }

    fn accept(&mut self, now: Instant, sender: u32, message: &Message) -> Result<(), DropReason> {
        let (header, queues) = match message {
            Message::QueueWarning(q) => (&q.header, Some(&q.queues)),
            Message::SpeedHarmonization(s) => (&s.header, None),
            Message::BasicSafetyMessage(_) => return Ok(()),
        };
        let now_ms = (now.micros() / 1000) as i64;
        let generated_ms = time::unix_ms_of(header.time_of_year_s, now_ms);
        let age_s = (now_ms - generated_ms) as f64 / 1000.0;
        if age_s < -MAX_FUTURE_S {
            return Err(DropReason::Implausible("future"));
        }
        if age_s > f64::from(header.validity_s) {
            return Err(DropReason::Stale {
                age_s,
                validity_s: f64::from(header.validity_s),
            });
        }
        let here = self.position();
        let sender_pos = GeoPos::new(
            header.sender_position.lat_deg,
            header.sender_position.lon_deg,
        );
        if here.distance_m(&sender_pos) > MAX_SENDER_DISTANCE_M {
            return Err(DropReason::Implausible("sender_far"));
        }
        let key = (header.id.as_u32(), header.msg_cnt, generated_ms);
        if self.recent_set.contains(&key) {
            return Err(DropReason::Duplicate);
        }
        let mut reports = Vec::new();
        if let Some(queues) = queues {
            let v_lim = self.scenario.road.speed_limit_mps;
            for q in queues.iter() {
                if self.off_road_m(&q.back) > MAX_OFF_ROAD_M
                    || self.off_road_m(&q.front) > MAX_OFF_ROAD_M
                {
                    return Err(DropReason::Implausible("off_road"));
                }
                let road = &self.scenario.road;
                let back_m = road.along(LatLon {
                    lat: q.back.lat_deg,
                    lon: q.back.lon_deg,
                });
                let front_m = road.along(LatLon {
                    lat: q.front.lat_deg,
                    lon: q.front.lon_deg,
                });
                if back_m > front_m + 1.0 {
                    return Err(DropReason::Implausible("boq_behind_foq"));
                }
                if q.speed_mps > v_lim + 1.0 {
                    return Err(DropReason::Implausible("queue_speed"));
                }
                if q.growth_mps.is_some_and(|g| g.abs() > v_lim) {
                    return Err(DropReason::Implausible("growth"));
                }
                let generated_s =
                    (generated_ms - (self.epoch.micros() / 1000) as i64) as f64 / 1000.0;
                reports.push(QueueReport {
                    source: sender,
                    queue_id: u32::from(q.queue_id),
                    generated_s,
                    validity_s: f64::from(header.validity_s),
                    back_m,
                    front_m,
                    speed_mps: q.speed_mps,
                    growth_mps: q.growth_mps,
                });
            }
        }
        if !reports.is_empty() && !self.consistency.check(self.scenario_s(now), &reports) {
            return Err(DropReason::Implausible("unconfirmed"));
        }
        self.recent.push_back(key);
        self.recent_set.insert(key);
        if self.recent.len() > DUPLICATE_WINDOW {
            if let Some(old) = self.recent.pop_front() {
                self.recent_set.remove(&old);
            }
        }
        if !reports.is_empty() {
            let t = self.scenario_s(now);
            self.stats.first_accepted_s.get_or_insert(t);
            let s = self.stats.sender(sender, true);
            if s.ages_ms.len() < MAX_AGE_SAMPLES {
                s.ages_ms.push(age_s * 1000.0);
            }
        }
        for r in reports {
            self.ego.handle_report(r);
        }
        Ok(())
    }

    fn bsm(&mut self, now: Instant) -> Message {
        let st = self.ego.state();
        self.msg_cnt = (self.msg_cnt + 1) % 128;
        car_bsm(
            &self.scenario.road,
            self.id,
            self.msg_cnt,
            now,
            st.d_m,
            st.v_mps,
            st.a_mps2,
        )
    }

    fn send_bsm(&mut self, now: Instant) {
        let message = self.bsm(now);
        self.seq = self.seq.wrapping_add(1);
        let meta = TxMeta {
            sender: self.id,
            seq: self.seq,
            tx_time: now,
            position: self.position(),
            tx_power_dbm: self.scenario.link.tx_power_dbm,
            channel: self.scenario.link.channel,
        };
        let mut out = Vec::with_capacity(80);
        match wsm::build_frame(&meta, self.psid, &message, &mut out) {
            Ok(()) => {
                self.outbox.push_back(out);
                self.stats.bsm_sent += 1;
            }
            Err(e) => tracing::error!(node = self.id.0, error = %e, "cannot encode BSM"),
        }
    }

    fn control(&mut self, now: Instant) {
        let t = self.step as f64 * self.dt.as_secs_f64();
        let sample = self.ego.step(t, &self.truth);
        self.samples.push(sample);
        self.step += 1;
        self.next_control = self.epoch + self.dt * self.step as u32;
        if sample.d_m >= self.end_m {
            self.travel_time_s = Some(t);
            self.done = true;
        } else if t >= self.duration_s {
            self.done = true;
        }
        let _ = now;
    }
}

impl Node for ObuNode {
    fn id(&self) -> NodeId {
        self.id
    }

    fn position(&self) -> GeoPos {
        self.geo(self.ego.state().d_m)
    }

    fn handle_datagram(&mut self, now: Instant, frame: &[u8], _rx_power_dbm: Option<f64>) {
        self.stats.received += 1;
        let result = wsm::parse_frame(frame);
        let sender = match &result {
            Ok(r) => r.meta.sender.0,
            // A link frame that parses names its sender even when its
            // content does not decode.
            Err(_) => v2x_link::LinkFrame::new_checked(frame).map_or(0, |f| f.sender().0),
        };
        // The transport already filters our own frames coming back through
        // multicast loop, and the medium never delivers a frame to its
        // sender: a frame that names us as its sender is a spoof.
        let result = result.and_then(|r| {
            if sender == self.id.0 {
                Err(DropReason::Implausible("own_id"))
            } else {
                Ok(r)
            }
        });
        let mut kind = None;
        let outcome = result.and_then(|r| {
            kind = match &r.message {
                Message::QueueWarning(q) => serde_json::to_value(q.header.sender_kind).ok(),
                Message::SpeedHarmonization(s) => serde_json::to_value(s.header.sender_kind).ok(),
                Message::BasicSafetyMessage(_) => Some(serde_json::Value::from("vehicle_obu")),
            };
            self.accept(now, sender, &r.message)
        });
        let s = self.stats.sender(sender, outcome.is_ok());
        if let Some(k) = kind.as_ref().and_then(|k| k.as_str()) {
            s.kind.get_or_insert_with(|| k.to_owned());
        }
        s.received += 1;
        match outcome {
            Ok(()) => {
                s.accepted += 1;
                self.stats.accepted += 1;
            }
            Err(reason) => {
                s.dropped.count(&reason);
                self.stats.dropped.count(&reason);
                tracing::debug!(node = self.id.0, from = sender, reason = %reason, "dropped");
            }
        }
    }

    fn poll_transmit(&mut self, _now: Instant) -> Option<Vec<u8>> {
        self.outbox.pop_front()
    }

    fn poll_timeout(&self) -> Option<Instant> {
        (!self.done).then(|| self.next_control.min(self.next_bsm))
    }

    fn handle_timeout(&mut self, now: Instant) {
        while !self.done && self.next_control <= now {
            self.control(now);
        }
        if !self.done && self.next_bsm <= now {
            self.send_bsm(now);
            while self.next_bsm <= now {
                self.next_bsm = self.next_bsm + BSM_INTERVAL;
            }
        }
    }
}
