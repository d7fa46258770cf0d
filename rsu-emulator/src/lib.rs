//! The roadside unit and the UAV-borne OBU as sans-IO nodes ([`v2x_node::Node`]).
//!
//! Both observe the scenario's queue (its ground truth, with optional
//! measurement noise) and broadcast what they see, the messages their
//! `messages = [...]` names: by default a fixed RSU sends QueueWarning and
//! SpeedHarmonization (INFLO-style advisory zones upstream of the back of
//! queue); the UAV-borne OBU flies from its start point to hover over the back
//! of queue, follows it as it moves, and sends QueueWarning as sender kind
//! `uavObu` from its own position, so its coverage moves with it. Either may
//! send the same report as a J2735 TravelerInformation instead or as well
//! (`"tim"`, PSID 0x83, with the advisory zones once a second; see
//! docs/messages.md). Both log and count the BSMs they hear, and relay what
//! V2X Hub's ImmediateForwardPlugin sends them ([`ifm`]).
//!
//! Time is Unix microseconds ([`Instant`]); `epoch` is the scenario's time
//! zero on that clock, so the same node runs on virtual time in process and on
//! the system clock between processes.

pub mod detect;
mod forward;
pub mod ifm;

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use v2x_codec::domain::{
    time, AdvisoryReason, AdvisoryZone, Position, Queue, QueueWarning, ReportHeader, SenderKind,
    SpeedHarmonization,
};
use v2x_codec::Message;
use v2x_node::security::{Inbound, NodeSecurity, Outbound, VerifyCounts};
use v2x_node::wsm::{self, DropCounts, DropReason, Implausible};
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, Transmit, TxMeta};
use v2x_scenario::{Road, Scenario, Sends};

/// Which node this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A roadside unit at a fixed position.
    Rsu,
    /// An OBU carried by a UAV over the queue.
    Uav,
}

impl Role {
    /// `rsu` or `uav`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Rsu => "rsu",
            Role::Uav => "uav",
        }
    }
}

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
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Vehicles whose BSMs are counted one by one; those heard after are pooled
/// under id 0, so a flood of made-up ids cannot grow the table.
pub const MAX_TRACKED_VEHICLES: usize = 1024;

/// Interval between SpeedHarmonization broadcasts (INFLO SPD-HARM updates
/// its advisories far less often than Q-WARN).
pub const SPEED_HARMONIZATION_INTERVAL: Duration = Duration::from_secs(1);

/// Number and length of the advisory zones upstream of the BOQ.
const ZONES: usize = 3;
const ZONE_LENGTH_M: f64 = 300.0;

/// Everything a sender needs, built once from a scenario.
#[derive(Debug, Clone)]
pub struct SenderParams {
    /// RSU or UAV.
    pub role: Role,
    /// Node id (and the messages' sender id).
    pub id: u32,
    /// The scenario's time zero on the node's clock.
    pub epoch: Instant,
    /// PSID of its QueueWarnings and SpeedHarmonizations.
    pub psid: u32,
    /// PSID of its TravelerInformations (V2X Hub's, 0x83).
    pub tim_psid: u32,
    /// What it broadcasts.
    pub messages: Sends,
    /// Seed of its measurement noise.
    pub seed: u64,
    /// The road (geometry and speed limit).
    pub road: Road,
    /// The queue it observes (ground truth).
    pub truth: dsh::QueueTruth,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// DSRC channel.
    pub channel: u8,
    /// Along-road position at the start (m).
    pub along_m: f64,
    /// Antenna altitude (m).
    pub altitude_m: f64,
    /// UAV ground speed (m/s; 0 for an RSU).
    pub uav_speed_mps: f64,
    /// UAV hover point relative to the back of queue (m).
    pub hover_offset_m: f64,
    /// QueueWarning interval (ms).
    pub tx_interval_ms: u64,
    /// Validity of its reports (s).
    pub validity_s: f64,
    /// Standard deviation of its position measurement (m; 0 for none).
    pub noise_m: f64,
    /// 1609.2: its credential (signs every frame) and trust (verifies the
    /// BSMs it hears); unsecured unless set.
    pub security: NodeSecurity,
    /// Queue detection (`[[rsu]] detection = ["bsm"]`, `["loops"]` or
    /// both); `None`: it reports `truth`.
    pub detection: Option<detect::DetectorParams>,
    /// The detector takes the BSMs it hears (`"bsm"`).
    pub detect_from_bsm: bool,
    /// The detector takes induction loop readings, fed by the runner
    /// ([`SenderNode::observe_loop`], `"loops"`).
    pub detect_from_loops: bool,
    /// A UAV's camera, fed by the runner ([`SenderNode::observe_camera`]).
    pub camera: Option<Camera>,
}

/// A UAV camera looking straight down (`[uav] detection = "camera"`): the
/// vehicles within its footprint, each seen with a Gaussian error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Half the footprint's length along the road (m), either side of the UAV.
    pub half_footprint_m: f64,
    /// Standard deviation of a vehicle's along-road position (m).
    pub position_error_m: f64,
    /// Standard deviation of a vehicle's speed (m/s).
    pub speed_error_mps: f64,
}

impl SenderParams {
    fn common(scenario: &Scenario, role: Role, id: u32, epoch: Instant, psid: u32) -> Self {
        SenderParams {
            role,
            id,
            epoch,
            psid,
            tim_psid: v2x_codec::PSID_TIM,
            messages: Sends::RSU_DEFAULT,
            seed: scenario.run.seed,
            road: scenario.road.clone(),
            truth: scenario.queue_truth(),
            tx_power_dbm: scenario.link.tx_power_dbm,
            channel: scenario.link.channel,
            along_m: 0.0,
            altitude_m: 0.0,
            uav_speed_mps: 0.0,
            hover_offset_m: 0.0,
            tx_interval_ms: 100,
            validity_s: 2.0,
            noise_m: 0.0,
            security: NodeSecurity::unsecured(),
            detection: None,
            detect_from_bsm: false,
            detect_from_loops: false,
            camera: None,
        }
    }

    /// A fixed RSU `id` with the scenario's road, queue and link and
    /// default intervals, at along-road 0: the base that [`Self::rsu`] and
    /// other roadside nodes (an attacker's) fill in.
    pub fn rsu_like(scenario: &Scenario, id: u32, epoch: Instant, psid: u32) -> Self {
        Self::common(scenario, Role::Rsu, id, epoch, psid)
    }

    /// The `index`-th `[[rsu]]` of the scenario.
    pub fn rsu(scenario: &Scenario, index: usize, epoch: Instant, psid: u32) -> Option<Self> {
        let rsu = scenario.rsu.get(index)?;
        Some(SenderParams {
            along_m: rsu.position_m,
            altitude_m: 5.0,
            tx_interval_ms: rsu.tx_interval_ms,
            validity_s: rsu.validity_s,
            noise_m: rsu.noise_m,
            messages: rsu.messages,
            detection: (!rsu.detection.is_scripted()).then(|| detect::DetectorParams {
                speed_threshold_mps: rsu.queue_speed_threshold_mps,
                ..detect::DetectorParams::default()
            }),
            detect_from_bsm: rsu.detection.bsm,
            detect_from_loops: rsu.detection.loops,
            ..Self::common(scenario, Role::Rsu, rsu.id, epoch, psid)
        })
    }

    /// The scenario's `[uav]`, if it has one.
    pub fn uav(scenario: &Scenario, epoch: Instant, psid: u32) -> Option<Self> {
        let uav = scenario.uav?;
        let truth = scenario.queue_truth();
        Some(SenderParams {
            along_m: uav.start_m.unwrap_or(truth.back_at(0.0) + uav.offset_m),
            altitude_m: uav.altitude_m,
            uav_speed_mps: uav.speed_mps,
            hover_offset_m: uav.offset_m,
            tx_interval_ms: uav.tx_interval_ms,
            validity_s: uav.validity_s,
            noise_m: uav.noise_m,
            messages: uav.messages,
            detection: (uav.detection == v2x_scenario::UavDetection::Camera).then(|| {
                detect::DetectorParams {
                    speed_threshold_mps: uav.queue_speed_threshold_mps,
                    ..detect::DetectorParams::default()
                }
            }),
            camera: (uav.detection == v2x_scenario::UavDetection::Camera).then(|| Camera {
                half_footprint_m: uav.camera_half_footprint_m(),
                position_error_m: uav.camera_position_error_m,
                speed_error_mps: uav.camera_speed_error_mps,
            }),
            ..Self::common(scenario, Role::Uav, uav.id, epoch, psid)
        })
    }
}

/// The queue one report carries.
#[derive(Debug, Clone, Copy)]
struct ReportedQueue {
    back_m: f64,
    front_m: f64,
    speed_mps: f64,
    growth_mps: f64,
    /// Measured (noisy or detected) rather than exact.
    measured: bool,
}

/// An RSU or UAV-borne OBU.
#[derive(Debug, Clone)]
pub struct SenderNode {
    role: Role,
    id: NodeId,
    epoch: Instant,
    road: Road,
    truth: dsh::QueueTruth,
    tx_power_dbm: f64,
    channel: u8,
    /// Along-road position (m) and altitude (m).
    along_m: f64,
    altitude_m: f64,
    /// Where it started (m): a camera UAV's station.
    station_m: f64,
    uav_speed_mps: f64,
    hover_offset_m: f64,
    tx_interval: Duration,
    validity_s: u16,
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
    psid: u32,
    tim_psid: u32,
    sends: Sends,
    /// The next TIM carries the advisory zones.
    zones_due: bool,
    next_qw: Instant,
    next_sh: Option<Instant>,
    last_move: Instant,
    seq: u32,
    msg_cnt: u8,
    outbox: VecDeque<Transmit>,
    /// Whether the last reception was accepted (what `--forward` gets).
    accepted_last: bool,
    stats: SenderStats,
    clock_step: Option<ClockStep>,
    outbound: Outbound,
    inbound: Inbound,
    detector: Option<detect::QueueDetector>,
    detect_from_bsm: bool,
    detect_from_loops: bool,
    /// With its (position, speed) error distributions.
    camera: Option<(Camera, Normal<f64>, Normal<f64>)>,
}

/// A step of the sender's own clock (the one that stamps its messages'
/// `timeStamp`): from `at` on (emulation time), every timestamp is off by
/// `offset_ms` (positive: ahead, the receiver sees reports from the future;
/// negative: behind, they look old). The emulation header's transmit time is
/// not affected: it stands for physics (when the frame really left), which a
/// broken clock does not change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockStep {
    /// When the clock steps (emulation time).
    pub at: Instant,
    /// How far, ms.
    pub offset_ms: i64,
}

impl SenderNode {
    /// Makes this sender's clock step as `step` says (fault injection,
    /// `rsu-emulator --clock-step-ms`).
    pub fn with_clock_step(mut self, step: ClockStep) -> Self {
        self.clock_step = Some(step);
        self
    }

    /// The `index`-th `[[rsu]]` of the scenario.
    pub fn rsu(scenario: &Scenario, index: usize, epoch: Instant, psid: u32) -> Option<Self> {
        SenderParams::rsu(scenario, index, epoch, psid).map(Self::new)
    }

    /// The scenario's `[uav]`, if it has one.
    pub fn uav(scenario: &Scenario, epoch: Instant, psid: u32) -> Option<Self> {
        SenderParams::uav(scenario, epoch, psid).map(Self::new)
    }

    /// The sender `p` describes.
    pub fn new(p: SenderParams) -> Self {
        let interval = Duration::from_millis(p.tx_interval_ms.max(1));
        // Stagger senders by id so they do not all transmit in the same
        // microsecond (they would not on a real channel either).
        let phase = Duration::from_micros(
            u64::from(p.id % 97) * 1_000 % interval.as_micros().max(1) as u64,
        );
        let epoch = p.epoch;
        SenderNode {
            role: p.role,
            id: NodeId(p.id),
            epoch,
            along_m: p.along_m,
            station_m: p.along_m,
            altitude_m: p.altitude_m,
            uav_speed_mps: p.uav_speed_mps,
            hover_offset_m: p.hover_offset_m,
            tx_interval: interval,
            validity_s: p.validity_s.ceil().clamp(1.0, 3600.0) as u16,
            noise: (p.noise_m > 0.0)
                .then(|| Normal::new(0.0, p.noise_m).expect("noise_m is finite")),
            rng: ChaCha8Rng::seed_from_u64(p.seed ^ u64::from(p.id).rotate_left(32)),
            psid: p.psid,
            tim_psid: p.tim_psid,
            sends: p.messages,
            zones_due: false,
            next_qw: epoch + phase,
            next_sh: (p.messages.speed_harmonization || p.messages.tim).then_some(epoch + phase),
            last_move: epoch,
            seq: 0,
            msg_cnt: 0,
            outbox: VecDeque::new(),
            accepted_last: false,
            stats: SenderStats::default(),
            clock_step: None,
            outbound: Outbound::new(&p.security),
            inbound: Inbound::new(&p.security),
            detector: p.detection.map(detect::QueueDetector::new),
            detect_from_bsm: p.detect_from_bsm,
            detect_from_loops: p.detect_from_loops,
            camera: p.camera.map(|c| {
                let n = |sd: f64| Normal::new(0.0, sd.max(0.0)).expect("a finite error");
                (c, n(c.position_error_m), n(c.speed_error_mps))
            }),
            road: p.road,
            truth: p.truth,
            tx_power_dbm: p.tx_power_dbm,
            channel: p.channel,
        }
    }

    /// The role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// What it did so far.
    pub fn stats(&self) -> SenderStats {
        SenderStats {
            verify: self.inbound.counts(),
            ..self.stats.clone()
        }
    }

    /// Its queue detector, with `[[rsu]] detection = ["bsm"]` / `["loops"]`.
    pub fn detector(&self) -> Option<&detect::QueueDetector> {
        self.detector.as_ref()
    }

    /// Whether it detects from induction loops (the runner then feeds
    /// [`SenderNode::observe_loop`]).
    pub fn detects_from_loops(&self) -> bool {
        self.detect_from_loops && self.detector.is_some()
    }

    /// One induction loop's reading: the vehicles over it in the last step
    /// at their mean speed, as a point of the road at the loop's position
    /// (`o.id` names the loop, from a range no vehicle uses). Ignored
    /// unless it detects from loops.
    pub fn observe_loop(&mut self, o: detect::Observation) {
        if self.detect_from_loops {
            if let Some(d) = &mut self.detector {
                d.observe(o);
            }
        }
    }

    /// Its camera, with `[uav] detection = "camera"`.
    pub fn camera(&self) -> Option<Camera> {
        self.camera.map(|c| c.0)
    }

    /// What its camera sees at `t_s` (scenario s) of `vehicles` (id,
    /// along-road m, speed m/s: every vehicle on the road): those within
    /// its footprint now go to its detector, each position and speed with
    /// the camera's error (a speed never below 0). Returns how many it saw.
    /// Nothing without a camera.
    pub fn observe_camera(
        &mut self,
        t_s: f64,
        vehicles: impl IntoIterator<Item = (u32, f64, f64)>,
    ) -> usize {
        let (Some((camera, pos_err, speed_err)), Some(d)) = (self.camera, self.detector.as_mut())
        else {
            return 0;
        };
        let mut seen = 0;
        for (id, along_m, speed_mps) in vehicles {
            if (along_m - self.along_m).abs() > camera.half_footprint_m {
                continue;
            }
            seen += 1;
            d.observe(detect::Observation {
                id,
                along_m: along_m + pos_err.sample(&mut self.rng),
                speed_mps: (speed_mps + speed_err.sample(&mut self.rng)).max(0.0),
                t_s,
            });
        }
        seen
    }

    /// The queue it reports at `t` (scenario s): its detector's, or the
    /// scripted truth's; `None` when its detector sees no queue.
    fn report_queue(&mut self, t: f64) -> Option<ReportedQueue> {
        match &mut self.detector {
            // A detected queue is never faster than the threshold; its back
            // moves no faster than the road's traffic (what receivers accept).
            Some(d) => {
                let v_lim = self.road.speed_limit_mps;
                d.detect(t).map(|q| ReportedQueue {
                    back_m: q.back_m,
                    front_m: q.front_m,
                    speed_mps: q.speed_mps.clamp(0.0, 100.0),
                    growth_mps: q.growth_mps.clamp(-v_lim, v_lim),
                    measured: true,
                })
            }
            None => {
                let truth = self.truth;
                let back = self.noisy(truth.back_at(t));
                let front = self.noisy(truth.front_at(t)).max(back);
                Some(ReportedQueue {
                    back_m: back,
                    front_m: front,
                    speed_mps: truth.speed_mps,
                    growth_mps: truth.growth_mps,
                    measured: self.noise.is_some(),
                })
            }
        }
    }

    /// Along-road position now (m).
    pub fn along_m(&self) -> f64 {
        self.along_m
    }

    fn scenario_s(&self, now: Instant) -> f64 {
        now.saturating_since(self.epoch).as_secs_f64()
    }

    fn geo(&self, along_m: f64) -> GeoPos {
        let p = self.road.position_at(along_m);
        GeoPos {
            lat_deg: p.lat,
            lon_deg: p.lon,
            alt_m: 0.0,
        }
    }

    fn position_of(&self, along_m: f64) -> Position {
        let p = self.road.position_at(along_m);
        Position::new(p.lat, p.lon)
    }

    fn noisy(&mut self, v: f64) -> f64 {
        match &self.noise {
            Some(n) => v + n.sample(&mut self.rng),
            None => v,
        }
    }

    /// Moves the UAV toward its hover point over the (moving) BOQ.
    fn fly(&mut self, now: Instant) {
        if self.role != Role::Uav {
            return;
        }
        let dt = now.saturating_since(self.last_move).as_secs_f64();
        self.last_move = now;
        // Over the back of queue: the scripted one, or the one its camera
        // detects; back to its station (where it started) while it
        // detects none.
        let target = match (&self.camera, &self.detector) {
            (Some(_), Some(d)) => d
                .last()
                .map_or(self.station_m, |(_, q)| q.back_m + self.hover_offset_m),
            _ => self.truth.back_at(self.scenario_s(now)) + self.hover_offset_m,
        };
        let step = self.uav_speed_mps * dt;
        let gap = target - self.along_m;
        self.along_m += gap.clamp(-step, step);
    }

    fn header(&mut self, now: Instant) -> ReportHeader {
        let offset_ms = self
            .clock_step
            .filter(|c| now >= c.at)
            .map_or(0, |c| c.offset_ms);
        let unix_ms = (now.micros() / 1000) as i64 + offset_ms;
        let position = self.position_of(self.along_m);
        self.msg_cnt = (self.msg_cnt + 1) % 128;
        ReportHeader {
            msg_cnt: self.msg_cnt,
            id: self.id.0.into(),
            time_of_year_s: time::time_of_year_s(unix_ms),
            sender_kind: match self.role {
                Role::Rsu => SenderKind::Rsu,
                Role::Uav => SenderKind::UavObu,
            },
            sender_position: Position {
                elevation_m: Some(self.altitude_m),
                ..position
            },
            validity_s: self.validity_s,
        }
    }

    fn queue_warning(&mut self, now: Instant, q: &ReportedQueue) -> QueueWarning {
        let header = self.header(now);
        QueueWarning {
            header,
            queues: vec![Queue {
                queue_id: 1,
                back: self.position_of(q.back_m),
                front: self.position_of(q.front_m.max(q.back_m)),
                speed_mps: q.speed_mps,
                growth_mps: Some(q.growth_mps),
                confidence_pct: Some(if q.measured { 80 } else { 95 }),
            }],
        }
    }

    /// INFLO-style advisories: the queue itself at queue speed, and zones
    /// upstream of the BOQ stepping up toward the speed limit.
    fn speed_harmonization(&mut self, now: Instant) -> Option<Message> {
        let zones = self.zones(now)?;
        let header = self.header(now);
        Some(Message::SpeedHarmonization(SpeedHarmonization {
            header,
            zones,
        }))
    }

    /// The advisory zones: of the scripted truth, or of the detector's last
    /// queue (none when it sees none).
    fn zones(&self, now: Instant) -> Option<Vec<AdvisoryZone>> {
        let t = self.scenario_s(now);
        let (back, front, speed) = match &self.detector {
            Some(d) => {
                let (_, q) = d.last()?;
                (q.back_m, q.front_m, (q.speed_mps / 0.02).round() * 0.02)
            }
            None => {
                let truth = self.truth;
                (truth.back_at(t), truth.front_at(t), truth.speed_mps)
            }
        };
        let v_lim = self.road.speed_limit_mps;
        let mut zones = vec![AdvisoryZone {
            zone_id: 0,
            start: self.position_of(back),
            end: self.position_of(front),
            speed_mps: speed,
            reason: AdvisoryReason::QueueAhead,
        }];
        for i in 0..ZONES {
            let end = back - ZONE_LENGTH_M * i as f64;
            let speed = speed + (v_lim - speed) * (i + 1) as f64 / (ZONES + 1) as f64;
            zones.push(AdvisoryZone {
                zone_id: (i + 1) as u8,
                start: self.position_of(end - ZONE_LENGTH_M),
                end: self.position_of(end),
                speed_mps: (speed / 0.02).round() * 0.02,
                reason: AdvisoryReason::QueueAhead,
            });
        }
        Some(zones)
    }

    /// Queues `message` for transmission; false (counted in
    /// `encode_errors`) when it cannot be encoded.
    fn send(&mut self, now: Instant, psid: u32, message: &Message) -> bool {
        self.seq = self.seq.wrapping_add(1);
        let mut position = self.geo(self.along_m);
        position.alt_m = self.altitude_m;
        let meta = TxMeta {
            sender: self.id,
            seq: self.seq,
            tx_time: now,
            position,
            tx_power_dbm: self.tx_power_dbm,
            channel: self.channel,
        };
        match wsm::build_wsm_secured(&meta, psid, message, &mut self.outbound) {
            Ok(wsm) => {
                self.outbox.push_back(Transmit { meta, wsm });
                true
            }
            // Every value is derived from a validated scenario; an encode
            // failure is a bug worth seeing, not a reason to stop.
            Err(e) => {
                self.stats.encode_errors += 1;
                tracing::error!(node = self.id.0, error = %e, "cannot encode");
                false
            }
        }
    }
}

impl Node for SenderNode {
    fn id(&self) -> NodeId {
        self.id
    }

    fn position(&self) -> GeoPos {
        let mut p = self.geo(self.along_m);
        p.alt_m = self.altitude_m;
        p
    }

    fn handle_receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) {
        self.stats.received += 1;
        // Our own frames never reach us (the transport filters them, the
        // medium does not deliver them): one that names us is a spoof.
        let parsed = if rx.sender == self.id {
            Err(DropReason::Implausible(Implausible::OwnId))
        } else {
            wsm::parse_wsm_secured(wsm, &mut self.inbound, now)
        };
        self.accepted_last = parsed.is_ok();
        match parsed {
            Ok(r) => match r.message {
                Message::BasicSafetyMessage(b) => {
                    if let Some(d) = self.detector.as_mut().filter(|_| self.detect_from_bsm) {
                        match (b.lat_deg, b.lon_deg, b.speed_mps) {
                            (Some(lat), Some(lon), Some(speed_mps)) => {
                                let along_m = self.road.along(v2x_scenario::LatLon { lat, lon });
                                d.observe(detect::Observation {
                                    id: rx.sender.0,
                                    along_m,
                                    speed_mps,
                                    t_s: now.saturating_since(self.epoch).as_secs_f64(),
                                });
                            }
                            _ => d.incomplete(),
                        }
                    }
                    // Bounded: beyond MAX_TRACKED_VEHICLES ids, pooled under 0.
                    let id = rx.sender.0;
                    let id = if self.stats.bsms_heard.contains_key(&id)
                        || self.stats.bsms_heard.len() < MAX_TRACKED_VEHICLES
                    {
                        id
                    } else {
                        0
                    };
                    *self.stats.bsms_heard.entry(id).or_default() += 1;
                    tracing::debug!(
                        node = self.id.0,
                        from = rx.sender.0,
                        msg_cnt = b.msg_cnt,
                        speed_mps = b.speed_mps,
                        "BSM heard"
                    );
                }
                _ => self.stats.other_heard += 1,
            },
            Err(reason) => {
                tracing::debug!(node = self.id.0, reason = %reason, "dropped");
                self.stats.dropped.count(&reason);
            }
        }
    }

    fn accepted_last(&self) -> bool {
        self.accepted_last
    }

    fn poll_transmit(&mut self, _now: Instant) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    fn poll_timeout(&self) -> Option<Instant> {
        Some(self.next_sh.map_or(self.next_qw, |sh| sh.min(self.next_qw)))
    }

    fn handle_timeout(&mut self, now: Instant) {
        self.fly(now);
        let sh_due = self.next_sh.is_some_and(|sh| now >= sh);
        self.zones_due |= sh_due && self.sends.tim;
        if now >= self.next_qw {
            // One report, sent in each form asked for (the same msgCnt and
            // time: a receiver of both takes the TIM as a duplicate).
            let t = self.scenario_s(now);
            // With detection and no queue seen: nothing queue-related is sent.
            if let Some(q) = self.report_queue(t) {
                self.send_queue(now, &q);
            }
            while self.next_qw <= now {
                self.next_qw = self.next_qw + self.tx_interval;
            }
        }
        if let Some(sh) = self.next_sh {
            if now >= sh {
                if self.sends.speed_harmonization {
                    if let Some(m) = self.speed_harmonization(now) {
                        if self.send(now, self.psid, &m) {
                            self.stats.speed_harmonizations_sent += 1;
                        }
                    }
                }
                let mut next = sh;
                while next <= now {
                    next = next + SPEED_HARMONIZATION_INTERVAL;
                }
                self.next_sh = Some(next);
            }
        }
    }
}

impl SenderNode {
    fn send_queue(&mut self, now: Instant, q: &ReportedQueue) {
        {
            let qw = self.queue_warning(now, q);
            if self.sends.queue_warning
                && self.send(now, self.psid, &Message::QueueWarning(qw.clone()))
            {
                self.stats.queue_warnings_sent += 1;
            }
            if self.sends.tim {
                let zones = if self.zones_due {
                    self.zones(now).unwrap_or_default()
                } else {
                    Vec::new()
                };
                self.zones_due = false;
                match qw.to_tim(&zones) {
                    Ok(tim) => {
                        if self.send(now, self.tim_psid, &Message::TravelerInformation(tim)) {
                            self.stats.tims_sent += 1;
                        }
                    }
                    Err(e) => {
                        self.stats.encode_errors += 1;
                        tracing::error!(node = self.id.0, error = %e, "cannot make the TIM");
                    }
                }
            }
        }
    }
}
