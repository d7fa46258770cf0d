//! The sender node itself: its state, how it is built from
//! [`SenderParams`], what it tells its runner, and what it takes in (the
//! BSMs it hears, loop readings, what its camera sees).

use std::collections::VecDeque;
use std::time::Duration;

use bytes::Bytes;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use v2x_codec::domain::Position;
use v2x_codec::Message;
use v2x_node::receive::{Offered, SecureReceive};
use v2x_node::security::queue::QueueDrop;
use v2x_node::security::Outbound;
use v2x_node::wsm::{DropReason, Implausible, Received};
use v2x_node::{GeoPos, Instant, NodeId, RxInfo, Transmit, TxMeta};
use v2x_scenario::{Road, Scenario, Sends};

use crate::detect;
use crate::params::{Camera, Role, SenderParams};
use crate::stats::{SenderStats, MAX_TRACKED_VEHICLES};

/// Accepted WSMs held for [`v2x_node::Node::poll_accepted`] at most.
const ACCEPTED_HELD: usize = 64;

/// An RSU or UAV-borne OBU.
#[derive(Debug, Clone)]
pub struct SenderNode {
    pub(crate) role: Role,
    pub(crate) id: NodeId,
    pub(crate) epoch: Instant,
    pub(crate) road: Road,
    pub(crate) truth: dsh::QueueTruth,
    pub(crate) tx_power_dbm: f64,
    pub(crate) channel: u8,
    /// Along-road position (m) and altitude (m).
    pub(crate) along_m: f64,
    pub(crate) altitude_m: f64,
    /// Where it started (m): a camera UAV's station.
    pub(crate) station_m: f64,
    pub(crate) uav_speed_mps: f64,
    pub(crate) hover_offset_m: f64,
    pub(crate) tx_interval: Duration,
    pub(crate) validity_s: u16,
    pub(crate) noise: Option<Normal<f64>>,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) psid: u32,
    pub(crate) tim_psid: u32,
    pub(crate) sends: Sends,
    /// The next TIM carries the advisory zones.
    pub(crate) zones_due: bool,
    pub(crate) next_qw: Instant,
    pub(crate) next_sh: Option<Instant>,
    pub(crate) last_move: Instant,
    pub(crate) seq: u32,
    pub(crate) msg_cnt: u8,
    pub(crate) outbox: VecDeque<Transmit>,
    /// Whether the last reception was accepted (what `--forward` gets).
    pub(crate) accepted_last: bool,
    /// WSMs accepted off the receive queue, for [`v2x_node::Node::poll_accepted`].
    pub(crate) accepted: VecDeque<Bytes>,
    pub(crate) stats: SenderStats,
    pub(crate) clock_step: Option<ClockStep>,
    pub(crate) outbound: Outbound,
    pub(crate) receive: SecureReceive,
    pub(crate) detector: Option<detect::QueueDetector>,
    pub(crate) detect_from_bsm: bool,
    pub(crate) detect_from_loops: bool,
    /// With its (position, speed) error distributions.
    pub(crate) camera: Option<(Camera, Normal<f64>, Normal<f64>)>,
    /// Who may use its Immediate Forward input, and how fast.
    pub(crate) ifm_guard: crate::ifm::IfmGuard,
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
            accepted: VecDeque::new(),
            stats: SenderStats::default(),
            clock_step: None,
            outbound: Outbound::new(&p.security),
            receive: SecureReceive::new(&p.security),
            detector: p.detection.map(detect::QueueDetector::new),
            detect_from_bsm: p.detect_from_bsm,
            detect_from_loops: p.detect_from_loops,
            camera: p.camera.map(|c| {
                let n = |sd: f64| Normal::new(0.0, sd.max(0.0)).expect("a finite error");
                (c, n(c.position_error_m), n(c.speed_error_mps))
            }),
            ifm_guard: crate::ifm::IfmGuard::default(),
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
            verify: self.receive.inbound().counts(),
            verify_queue: self.receive.queue_stats(),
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

    /// Along-road position now (m).
    pub fn along_m(&self) -> f64 {
        self.along_m
    }

    pub(crate) fn scenario_s(&self, now: Instant) -> f64 {
        now.saturating_since(self.epoch).as_secs_f64()
    }

    pub(crate) fn geo(&self, along_m: f64) -> GeoPos {
        let p = self.road.position_at(along_m);
        GeoPos {
            lat_deg: p.lat,
            lon_deg: p.lon,
            alt_m: 0.0,
        }
    }

    pub(crate) fn position_of(&self, along_m: f64) -> Position {
        let p = self.road.position_at(along_m);
        Position::new(p.lat, p.lon)
    }

    /// Where its antenna is now: its along-road position at its altitude.
    pub(crate) fn antenna(&self) -> GeoPos {
        let mut p = self.geo(self.along_m);
        p.alt_m = self.altitude_m;
        p
    }

    /// The metadata of a frame it transmits now as number `seq` on
    /// `channel`.
    pub(crate) fn tx_meta(&self, now: Instant, seq: u32, channel: u8) -> TxMeta {
        TxMeta {
            sender: self.id,
            seq,
            tx_time: now,
            position: self.antenna(),
            tx_power_dbm: self.tx_power_dbm,
            channel,
        }
    }

    /// Takes one received frame (the [`v2x_node::Node`]'s
    /// `handle_receive`): counts it, and feeds an accepted BSM to the
    /// detector when it detects from BSMs.
    pub(crate) fn receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) {
        self.stats.received += 1;
        // Our own frames never reach us (the transport filters them, the
        // medium does not deliver them): one that names us is a spoof.
        let parsed = if rx.sender == self.id {
            Err(DropReason::Implausible(Implausible::OwnId))
        } else {
            let offered = self.receive.offer(now, rx, wsm);
            while let Some(pushed_out) = self.receive.poll_evicted() {
                let full = Err(DropReason::Queue(QueueDrop::Full));
                self.received(now, &pushed_out, full);
            }
            match offered {
                Offered::Queued => {
                    self.accepted_last = false;
                    return;
                }
                Offered::Done(parsed) => parsed,
            }
        };
        self.accepted_last = parsed.is_ok();
        self.received(now, rx, parsed);
    }

    /// Takes what the verifier's budget allows of the frames waiting.
    pub(crate) fn drain_verified(&mut self, now: Instant) {
        while let Some((frame, parsed)) = self.receive.poll_verified(now) {
            if parsed.is_ok() {
                self.accepted.push_back(frame.wsm.clone());
                if self.accepted.len() > ACCEPTED_HELD {
                    self.accepted.pop_front();
                }
            }
            // As of when it was taken off the link (its verification waited).
            self.received(frame.taken, &frame.rx, parsed);
        }
    }

    /// A frame's outcome, once verified (or refused before).
    fn received(&mut self, now: Instant, rx: &RxInfo, parsed: Result<Received, DropReason>) {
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
}
