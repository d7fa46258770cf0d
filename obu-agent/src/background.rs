//! Background traffic: a constant-speed car that broadcasts BSMs and counts
//! what it hears, as a sans-IO node ([`v2x_node::Node`]). The scenario's
//! `[traffic]` table places a platoon of them on the road for load and scale
//! runs (`scenarios/scale.toml`). They decode every datagram they receive, as
//! a real OBU would, but validate nothing beyond decoding, and run no DSH
//! unless equipped with it ([`BackgroundVehicle::with_dsh`]).
//!
//! A car can also be *driven* from outside (SUMO co-simulation, issue 18):
//! the runner hands it its state after each traffic step
//! ([`BackgroundVehicle::set_state`]) and it dead-reckons between steps;
//! when it leaves the road it is [parked](BackgroundVehicle::park) and sends
//! nothing more.

use std::sync::Arc;
use std::time::Duration;

use v2x_codec::domain::QueueWarning;
use v2x_codec::Message;
use v2x_node::security::{NodeSecurity, Outbound};
use v2x_node::wsm::{self, DropCounts};
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, Transmit, TxMeta};
use v2x_scenario::{CongestionAlgorithm, Road, Scenario, Traffic};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::congestion::{CongestionStats, J2945Params, J2945};
use crate::validate::{check_header, queue_reports, MAX_FUTURE_S};

/// What one background car, or all of them together, counted.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct BackgroundStats {
    /// BSMs it sent.
    pub bsm_sent: u64,
    /// Datagrams delivered to it.
    pub received: u64,
    /// Of those, BSMs that decoded.
    pub bsm: u64,
    /// Of those, QueueWarning and SpeedHarmonization messages that decoded.
    pub queue_messages: u64,
    /// Datagrams that did not decode, by reason.
    pub dropped: DropCounts,
    /// `[congestion] algorithm = "j2945_1"`: what it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub congestion: Option<CongestionStats>,
    /// DSH-equipped cars (`traffic.dsh_share`): what their DSH did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dsh: Option<DshStats>,
    /// Summed over the cars in process (`v2x-sim`'s world): the frames
    /// decoded for them, once per transmission; the rest of `received`
    /// took a decoding already made (absent elsewhere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decoded_once: Option<u64>,
}

impl BackgroundStats {
    /// Adds `other`'s counts to these.
    pub fn add(&mut self, other: &BackgroundStats) {
        self.bsm_sent += other.bsm_sent;
        self.received += other.received;
        self.bsm += other.bsm;
        self.queue_messages += other.queue_messages;
        self.dropped.merge(&other.dropped);
        if let Some(o) = &other.congestion {
            self.congestion.get_or_insert_with(Default::default).add(o);
        }
        if let Some(n) = other.decoded_once {
            *self.decoded_once.get_or_insert(0) += n;
        }
        if let Some(o) = &other.dsh {
            self.dsh.get_or_insert_with(Default::default).add(o);
        }
    }
}

/// What the DSH of DSH-equipped background cars did (summed over cars).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DshStats {
    /// DSH-equipped cars.
    pub cars: u64,
    /// Of those, cars whose DSH activated (eq. 1).
    pub activated: u64,
    /// Queue reports taken into their planners.
    pub reports: u64,
    /// Queue messages their checks refused, by reason (stale, from the
    /// future, sender far away, off the road, implausible queue).
    pub refused: DropCounts,
    /// Their speed commands to the traffic simulation (a new advisory, or
    /// control handed back), steps under an advisory, and steps that found
    /// a car more than [`OVER_ADVISORY_MPS`] above the advisory in force
    /// since the step before (the simulation did not apply it, or not yet:
    /// it brakes at most at the vehicle's deceleration).
    #[serde(flatten)]
    pub follow: dsh::FollowStats,
}

impl DshStats {
    fn add(&mut self, o: &DshStats) {
        self.cars += o.cars;
        self.activated += o.activated;
        self.reports += o.reports;
        self.refused.merge(&o.refused);
        self.follow.add(&o.follow);
    }
}

pub use dsh::follow::{SpeedCommand, OVER_ADVISORY_MPS};

/// A background car's DSH (issue 18, `traffic.dsh_share`): the ego's
/// planner, fed with the queue reports the car hears after the ego's
/// header and road checks (not its signature verification: background
/// cars verify nothing, nor its multi-source confirmation), whose advisory
/// on the approach to the queue the runner applies
/// ([`BackgroundVehicle::dsh_command`], [`dsh::Follower`]).
#[derive(Debug)]
struct DshFollower {
    planner: dsh::Planner,
    follow: dsh::Follower,
    /// Reports taken and refused (the rest of [`DshStats`] comes from the
    /// planner and `follow`).
    stats: DshStats,
}
/// A background car.
#[derive(Debug)]
pub struct BackgroundVehicle {
    id: NodeId,
    road: Road,
    start_m: f64,
    speed_mps: f64,
    epoch: Instant,
    interval: Duration,
    next_bsm: Instant,
    last_bsm: Instant,
    psid: u32,
    tx_power_dbm: f64,
    channel: u8,
    msg_cnt: u8,
    seq: u32,
    outbox: Option<Transmit>,
    stats: BackgroundStats,
    outbound: Outbound,
    /// Driven from outside: the last state handed in (time, along-road
    /// position, speed, acceleration).
    driven: Option<(Instant, f64, f64)>,
    accel_mps2: f64,
    parked: bool,
    /// SAE J2945/1 congestion control, if the scenario asks for it.
    cc: Option<J2945>,
    /// `traffic.tx_jitter_ms` (µs) and its draws, if not 0.
    jitter: Option<(u64, ChaCha8Rng)>,
    /// DSH, for a DSH-equipped car.
    dsh: Option<DshFollower>,
}

/// Where a parked car is put: this far past its last position, out of every
/// radio's range.
pub const PARK_DISTANCE_M: f64 = 1.0e6;

impl BackgroundVehicle {
    /// Car `k` (0-based) of the scenario's `[traffic]` platoon, with the
    /// scenario's time zero at `epoch`. Its first BSM goes out at
    /// `epoch + k ms` (modulo the period), so the platoon does not transmit
    /// in lockstep.
    pub fn new(scenario: &Scenario, traffic: &Traffic, k: u32, epoch: Instant) -> Self {
        let interval = Duration::from_millis(traffic.tx_interval_ms);
        let phase_ms = u64::from(k) % traffic.tx_interval_ms.max(1);
        BackgroundVehicle {
            id: NodeId(traffic.id_base + k),
            road: scenario.road.clone(),
            start_m: traffic.start_m - f64::from(k) * traffic.spacing_m,
            speed_mps: traffic.speed_mps,
            epoch,
            interval,
            next_bsm: epoch + Duration::from_millis(phase_ms),
            last_bsm: epoch,
            psid: v2x_codec::PSID_BSM,
            tx_power_dbm: scenario.link.tx_power_dbm,
            channel: scenario.link.channel,
            msg_cnt: 0,
            seq: 0,
            outbox: None,
            stats: BackgroundStats::default(),
            outbound: Outbound::unsecured(),
            driven: None,
            accel_mps2: 0.0,
            parked: false,
            cc: (scenario.congestion.algorithm == CongestionAlgorithm::J2945_1)
                .then(|| J2945::new(J2945Params::default(), epoch)),
            jitter: (traffic.tx_jitter_ms > 0.0).then(|| {
                let mut rng = ChaCha8Rng::seed_from_u64(scenario.run.seed ^ 0x6273_6d2d_6a69_7474);
                rng.set_stream(u64::from(traffic.id_base + k));
                ((traffic.tx_jitter_ms * 1e3).round() as u64, rng)
            }),
            dsh: None,
        }
    }

    /// Equips the car with DSH following `profile` with `params` under the
    /// road's speed limit ([`Profile::None`](dsh::Profile::None) never
    /// activates).
    pub fn with_dsh(mut self, profile: dsh::Profile, params: dsh::DshParams) -> Self {
        self.dsh = Some(DshFollower {
            planner: dsh::Planner::new(profile, params, self.road.speed_limit_mps),
            follow: dsh::Follower::default(),
            stats: DshStats::default(),
        });
        self
    }

    /// Whether it runs DSH.
    pub fn has_dsh(&self) -> bool {
        self.dsh.is_some()
    }

    /// A DSH-equipped car's planner step at `now` from the state last set
    /// ([`BackgroundVehicle::set_state`]): what the simulation that drives
    /// it must change, if anything (`None` also without DSH, and once
    /// parked). The advisory holds on the approach to the queue
    /// ([`dsh::Phase::Approach`]); in the queue, after it, and without a
    /// plan the simulation's driver model drives.
    pub fn dsh_command(&mut self, now: Instant) -> Option<SpeedCommand> {
        let (d, v) = (self.along_m(now), self.speed_mps);
        let now_s = now.saturating_since(self.epoch).as_secs_f64();
        let parked = self.parked;
        let f = self.dsh.as_mut().filter(|_| !parked)?;
        let guidance = f.planner.update(now_s, d, v);
        f.follow.command(f.planner.phase(), guidance, v)
    }

    /// A queue message heard at `now` from `sender`, into the planner after
    /// the ego's header and road checks.
    fn take_queue(&mut self, now: Instant, sender: u32, q: &QueueWarning) {
        let here = self.position();
        let (epoch, road) = (self.epoch, &self.road);
        let Some(f) = self.dsh.as_mut() else {
            return;
        };
        let reports = check_header(now, &q.header, &here, MAX_FUTURE_S).and_then(|timed| {
            queue_reports(
                road,
                u64::from(sender),
                sender,
                timed.generated_s(epoch, now),
                f64::from(q.header.validity_s),
                &q.queues,
            )
        });
        match reports {
            Ok(reports) => {
                for r in reports {
                    f.stats.reports += 1;
                    f.planner.handle_report(r);
                }
            }
            Err(reason) => f.stats.refused.count(&reason),
        }
    }

    /// The car's stream is keyed by its node id: a driven car's by the id
    /// it is given.
    fn rekey_jitter(&mut self, seed: u64) {
        if let Some((_, rng)) = &mut self.jitter {
            *rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6273_6d2d_6a69_7474);
            rng.set_stream(u64::from(self.id.0));
        }
    }

    /// A car driven from outside, node id `id`, at `along_m` with
    /// `speed_mps` and `accel_mps2` at `now`; its first BSM goes out at
    /// `now + phase_ms` (modulo the period), so that cars appearing together
    /// do not transmit in lockstep.
    #[allow(clippy::too_many_arguments)]
    pub fn driven(
        scenario: &Scenario,
        traffic: &Traffic,
        id: NodeId,
        phase_ms: u64,
        now: Instant,
        along_m: f64,
        speed_mps: f64,
        accel_mps2: f64,
    ) -> Self {
        let mut car = BackgroundVehicle::new(scenario, traffic, 0, now);
        car.id = id;
        car.rekey_jitter(scenario.run.seed);
        car.next_bsm = now + Duration::from_millis(phase_ms % traffic.tx_interval_ms.max(1));
        car.last_bsm = now;
        car.set_state(now, along_m, speed_mps, accel_mps2);
        car
    }

    /// A driven car's state at `now` (from the traffic simulation's step).
    pub fn set_state(&mut self, now: Instant, along_m: f64, speed_mps: f64, accel_mps2: f64) {
        self.driven = Some((now, along_m, speed_mps));
        self.speed_mps = speed_mps;
        self.accel_mps2 = accel_mps2;
        self.last_bsm = now;
    }

    /// The car left the road: it sends nothing more, and sits
    /// [`PARK_DISTANCE_M`] downstream, out of range.
    pub fn park(&mut self, now: Instant) {
        let here = self.along_m(now);
        self.driven = Some((now, here + PARK_DISTANCE_M, 0.0));
        self.speed_mps = 0.0;
        self.last_bsm = now;
        self.parked = true;
        self.outbox = None;
    }

    /// Whether it was parked.
    pub fn is_parked(&self) -> bool {
        self.parked
    }

    /// Signs its BSMs as `security` says. Background cars verify nothing:
    /// they run no application that would act on what they hear (1609.2's
    /// verify-on-demand), they only count it.
    pub fn with_security(mut self, security: &NodeSecurity) -> Self {
        self.outbound = Outbound::new(security);
        self
    }

    /// All cars of the scenario's `[traffic]` table (none without one),
    /// unsecured.
    pub fn platoon(scenario: &Scenario, epoch: Instant) -> Vec<BackgroundVehicle> {
        Self::platoon_with(scenario, epoch, |_| NodeSecurity::unsecured())
    }

    /// All cars of the scenario's `[traffic]` table, car `k` secured as
    /// `security(k)` says.
    pub fn platoon_with(
        scenario: &Scenario,
        epoch: Instant,
        mut security: impl FnMut(u32) -> NodeSecurity,
    ) -> Vec<BackgroundVehicle> {
        scenario.traffic.as_ref().map_or_else(Vec::new, |t| {
            (0..t.vehicles)
                .map(|k| BackgroundVehicle::new(scenario, t, k, epoch).with_security(&security(k)))
                .collect()
        })
    }

    /// What it counted so far (with its congestion control's sums).
    pub fn stats(&self) -> BackgroundStats {
        let mut s = self.stats.clone();
        s.congestion = self.cc.as_ref().map(|cc| cc.stats().clone());
        s.dsh = self.dsh.as_ref().map(|f| DshStats {
            cars: 1,
            activated: u64::from(f.planner.activation().is_some()),
            follow: *f.follow.stats(),
            ..f.stats.clone()
        });
        s
    }

    /// The busy ratio its radio measured over channel window `window` (an
    /// index of 100 ms windows), for its congestion control; ignored
    /// without one.
    pub fn channel_busy(&mut self, window: u64, ratio: f64) {
        if let Some(cc) = &mut self.cc {
            cc.channel_busy(window, ratio);
        }
    }

    /// Whether it runs congestion control (and so wants the busy ratio).
    pub fn has_congestion_control(&self) -> bool {
        self.cc.is_some()
    }

    fn along_m(&self, now: Instant) -> f64 {
        match self.driven {
            Some((at, along_m, speed_mps)) => {
                along_m + speed_mps * now.saturating_since(at).as_secs_f64()
            }
            None => self.start_m + self.speed_mps * now.saturating_since(self.epoch).as_secs_f64(),
        }
    }

    fn geo(&self, along_m: f64) -> GeoPos {
        let p = self.road.position_at(along_m);
        GeoPos::new(p.lat, p.lon)
    }

    fn bsm(&mut self, now: Instant) -> Message {
        self.msg_cnt = (self.msg_cnt + 1) % 128;
        let d = self.along_m(now);
        crate::car_bsm(
            &self.road,
            self.id,
            self.msg_cnt,
            now,
            d,
            self.speed_mps,
            self.accel_mps2,
        )
    }

    /// Builds the BSM of `now`; returns the congestion control's
    /// inter-transmit time, if it runs one.
    fn send_bsm(&mut self, now: Instant) -> Option<Duration> {
        let message = self.bsm(now);
        self.seq = self.seq.wrapping_add(1);
        let position = self.geo(self.along_m(now));
        let (itt, tx_power_dbm) = match &mut self.cc {
            Some(cc) => {
                let (itt, dbm) = cc.next_bsm(now, &position);
                (Some(itt), dbm)
            }
            None => (None, self.tx_power_dbm),
        };
        let meta = TxMeta {
            sender: self.id,
            seq: self.seq,
            tx_time: now,
            position,
            tx_power_dbm,
            channel: self.channel,
        };
        match wsm::build_wsm_secured(&meta, self.psid, &message, &mut self.outbound) {
            Ok(wsm) => {
                self.outbox = Some(Transmit { meta, wsm });
                self.stats.bsm_sent += 1;
            }
            Err(e) => tracing::error!(node = self.id.0, error = %e, "cannot encode BSM"),
        }
        itt
    }
}

/// What a background car takes from a frame it receives: the kind of
/// message, or why it was dropped. Every receiver of one transmission gets
/// the same from the same octets, so a runner can decode it once and hand
/// it to each ([`BackgroundVehicle::handle_heard`]; `v2x-sim`'s world does).
#[derive(Debug, Clone, PartialEq)]
pub enum Heard {
    /// A BasicSafetyMessage.
    Bsm,
    /// A queue report: a QueueWarning, or a TIM that is a queue advisory.
    Queue(Arc<QueueWarning>),
    /// Any other message (the RSU's and the UAV's SpeedHarmonization, a
    /// TIM that is no queue advisory).
    Other,
    /// Not decoded, and why.
    Dropped(wsm::DropReason),
}

impl Heard {
    /// Decodes `wsm` (WSMP, 1609.2 framing, UPER).
    pub fn of(wsm: &[u8]) -> Self {
        match wsm::parse_wsm(wsm) {
            Ok(r) => match r.message {
                Message::BasicSafetyMessage(_) => Heard::Bsm,
                Message::QueueWarning(q) => Heard::Queue(Arc::new(q)),
                Message::TravelerInformation(t) => t
                    .queue_warning()
                    .map_or(Heard::Other, |q| Heard::Queue(Arc::new(q))),
                Message::SpeedHarmonization(_) => Heard::Other,
            },
            Err(reason) => Heard::Dropped(reason),
        }
    }
}

impl BackgroundVehicle {
    /// A frame received at `now`, already decoded ([`Heard::of`]): what
    /// [`Node::handle_receive`] does after decoding.
    pub fn handle_heard(&mut self, now: Instant, rx: &RxInfo, heard: &Heard) {
        self.stats.received += 1;
        match heard {
            Heard::Bsm => {
                self.stats.bsm += 1;
                if let Some(cc) = &mut self.cc {
                    // The sender's position as its frame carried it.
                    cc.heard(now, rx.sender, rx.position);
                }
            }
            Heard::Queue(q) => {
                self.stats.queue_messages += 1;
                self.take_queue(now, rx.sender.0, q);
            }
            Heard::Other => self.stats.queue_messages += 1,
            Heard::Dropped(reason) => self.stats.dropped.count(reason),
        }
    }
}

impl Node for BackgroundVehicle {
    fn id(&self) -> NodeId {
        self.id
    }

    /// Where it was at its last BSM (the runners move it on each timeout).
    fn position(&self) -> GeoPos {
        self.geo(self.along_m(self.last_bsm))
    }

    fn handle_receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) {
        self.handle_heard(now, rx, &Heard::of(wsm));
    }

    fn poll_transmit(&mut self, _now: Instant) -> Option<Transmit> {
        self.outbox.take()
    }

    fn poll_timeout(&self) -> Option<Instant> {
        (!self.parked).then_some(self.next_bsm)
    }

    fn handle_timeout(&mut self, now: Instant) {
        if !self.parked && self.next_bsm <= now {
            self.last_bsm = now;
            let period = self.send_bsm(now);
            match (period, &mut self.jitter) {
                (period, Some((j, rng))) => {
                    // Period +- jitter from this BSM: the phase drifts.
                    let p = period.unwrap_or(self.interval).as_micros() as u64;
                    let off = rng.gen_range(0..=2 * *j);
                    self.next_bsm = Instant(now.micros() + (p + off).saturating_sub(*j).max(1));
                }
                (Some(itt), None) => self.next_bsm = now + itt,
                (None, None) => {
                    while self.next_bsm <= now {
                        self.next_bsm = self.next_bsm + self.interval;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(vehicles: u32) -> Scenario {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/quick.toml"
        ))
        .unwrap();
        let sets = [
            format!("traffic.vehicles={vehicles}"),
            "traffic.start_m=500".into(),
            "traffic.spacing_m=10".into(),
        ];
        Scenario::from_toml_str(&text, &sets).unwrap()
    }

    /// Each car's BSM times over `secs` seconds.
    fn bsm_times(sc: &Scenario, secs: u64) -> Vec<Vec<u64>> {
        let epoch = Instant::from_millis(sc.run.start_unix_ms);
        let mut cars = BackgroundVehicle::platoon(sc, epoch);
        cars.iter_mut()
            .map(|car| {
                let mut times = Vec::new();
                while car.poll_timeout().unwrap() < epoch + Duration::from_secs(secs) {
                    let now = car.poll_timeout().unwrap();
                    car.handle_timeout(now);
                    if car.poll_transmit(now).is_some() {
                        times.push(now.micros() - epoch.micros());
                    }
                }
                times
            })
            .collect()
    }

    #[test]
    fn tx_jitter_spreads_each_period_within_its_bound() {
        let fixed = bsm_times(&scenario(2), 10);
        for t in &fixed {
            assert!(t.windows(2).all(|w| w[1] - w[0] == 100_000));
        }
        let mut sc = scenario(2);
        sc.traffic.as_mut().unwrap().tx_jitter_ms = 5.0;
        let jittered = bsm_times(&sc, 10);
        for t in &jittered {
            let gaps: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            assert!(
                gaps.iter().all(|g| (95_000..=105_000).contains(g)),
                "{gaps:?}"
            );
            assert!(gaps.iter().any(|g| *g != 100_000));
            assert!((95..=105).contains(&t.len()), "{}", t.len());
        }
        assert_ne!(
            jittered[0][1..10],
            jittered[1][1..10],
            "each car draws its own"
        );
        assert_eq!(jittered, bsm_times(&sc, 10), "seeded");
    }

    #[test]
    fn platoon_ids_positions_and_bsm_rate() {
        let sc = scenario(3);
        let epoch = Instant::from_millis(sc.run.start_unix_ms);
        let mut cars = BackgroundVehicle::platoon(&sc, epoch);
        assert_eq!(cars.len(), 3);
        assert_eq!(cars[2].id(), NodeId(1002));
        let d = |c: &BackgroundVehicle| {
            sc.road.along(v2x_scenario::LatLon {
                lat: c.position().lat_deg,
                lon: c.position().lon_deg,
            })
        };
        assert!((d(&cars[0]) - 500.0).abs() < 0.01);
        assert!((d(&cars[2]) - 480.0).abs() < 0.01);
        // One second of virtual time: 10 BSMs, each a frame the ego decodes.
        let car = &mut cars[1];
        let mut frames = Vec::new();
        let mut now = epoch;
        while car.poll_timeout().unwrap() < epoch + Duration::from_secs(1) {
            now = car.poll_timeout().unwrap();
            car.handle_timeout(now);
            frames.extend(car.poll_transmit(now));
        }
        assert_eq!(frames.len(), 10);
        assert_eq!(car.stats().bsm_sent, 10);
        let first: &Transmit = &frames[0];
        assert_eq!(first.meta.sender, NodeId(1001));
        let rx = wsm::parse_wsm(&first.wsm).unwrap();
        assert!(matches!(rx.message, Message::BasicSafetyMessage(_)));
        // It moved 20 m/s for the last interval.
        assert!((d(car) - (490.0 + 20.0 * 0.901)).abs() < 0.05, "{}", d(car));
        // What it hears is counted, malformed input included.
        let info = RxInfo::new(&first.meta, now, None);
        car.handle_receive(now, &info, &first.wsm);
        car.handle_receive(now, &info, &[1, 2, 3]);
        assert_eq!(car.stats().received, 2);
        assert_eq!(car.stats().bsm, 1);
        assert_eq!(car.stats().dropped.total(), 1);
    }

    #[test]
    fn a_driven_car_dead_reckons_between_states_and_parks() {
        let sc = scenario(0);
        let t = sc.traffic.clone().unwrap();
        let epoch = Instant::from_millis(sc.run.start_unix_ms);
        let now = epoch + Duration::from_secs(10);
        let mut car = BackgroundVehicle::driven(&sc, &t, NodeId(5000), 7, now, 300.0, 10.0, -1.0);
        assert_eq!(car.id(), NodeId(5000));
        assert_eq!(car.poll_timeout(), Some(now + Duration::from_millis(7)));
        let at = |c: &BackgroundVehicle, when| c.along_m(when);
        assert!((at(&car, now + Duration::from_millis(500)) - 305.0).abs() < 1e-9);
        let later = now + Duration::from_millis(100);
        car.set_state(later, 301.0, 9.9, -1.0);
        car.handle_timeout(later);
        let tx = car.poll_transmit(later).expect("a BSM");
        let r = wsm::parse_wsm(&tx.wsm).unwrap();
        assert!(matches!(r.message, Message::BasicSafetyMessage(_)));
        assert!((at(&car, later) - 301.0).abs() < 1e-9);
        car.park(later);
        assert!(car.is_parked() && car.poll_timeout().is_none());
        assert!(at(&car, later) > PARK_DISTANCE_M);
    }

    #[test]
    fn no_traffic_table_means_no_cars() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/quick.toml"
        ))
        .unwrap();
        let sc = Scenario::from_toml_str(&text, &[]).unwrap();
        assert!(sc.traffic.is_none());
        assert!(BackgroundVehicle::platoon(&sc, Instant::from_millis(0)).is_empty());
    }
}
