//! The in-process world: the scenario's nodes on the in-memory medium and a
//! virtual clock, through the real codec, framing and radio model.
//!
//! One step serves one instant, the earliest any node, the medium or a
//! background car is due: first the deliveries due then (in timestamp
//! order, each also written to the receiver's pcap tap), then each node's
//! timers and transmissions in a fixed order (each transmission tapped and
//! handed to the medium as a typed [`Transmit`], never serialized), then
//! the background cars due, from a timer heap.
//!
//! With `[traffic] engine = "sumo"` the background cars are SUMO's (issue
//! 18): SUMO runs as a child process in lockstep with the virtual clock, one
//! SUMO step (or `sumo_step_divisor` of them) every `run.dt_s`, as one more
//! event of the world, served before the cars' timers. After each step every
//! connected vehicle (the `traffic.penetration` share, in order of
//! appearance) is a driven [`BackgroundVehicle`] at SUMO's position and
//! speed, broadcasting BSMs through the link like the platoon's cars; a
//! vehicle that leaves SUMO's road is parked out of range. The
//! `traffic.dsh_share` of the connected ones run DSH on the queue messages
//! they hear, with the ego's profile: after each SUMO step each plans from
//! SUMO's state, and the advisory speeds that changed go to SUMO as
//! `setSpeed` commands (-1, back to SUMO's car-following, when no plan
//! holds), all in one TraCI message.
//!
//! With `ego.engine = "sumo"` the ego is one of SUMO's vehicles too
//! ([`EGO_VEHICLE_ID`], departing at the scenario's t = 0, after
//! `traffic.warmup_s` of SUMO's traffic): after each SUMO step the agent
//! takes SUMO's state ([`ObuNode::drive`]), is scored against the queue
//! ahead of it in SUMO's traffic ([`TrafficMeter::queue_ahead`]), and its
//! advisory goes to SUMO with the DSH cars' commands, by the same rule
//! ([`dsh::Follower`]).

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};

use dsh::{Metrics, Profile, Sample};
use obu_agent::background::{BackgroundStats, BackgroundVehicle, Heard, SpeedCommand};
use obu_agent::{MessageStats, ObuNode, ObuParams, EGO_ID};
use rsu_emulator::{SenderNode, SenderParams};
use v2x_radio::medium::MediumError;
use v2x_io::pcap::{PcapError, PcapTap, WsmPcapWriter};
use v2x_node::{GeoPos, Instant, Node, NodeId, Transmit};
use v2x_radio::{Medium, MediumStats, RadioModel};
use v2x_scenario::{Scenario, TrafficReceive};
use v2x_traci::network::EGO_VEHICLE_ID;

use crate::attacker::{AttackerNode, AttackerReport};
use crate::keys::{Keys, KeysError};
use crate::report::SenderReport;
use crate::traffic::{TrafficEgo, TrafficMeter, TrafficReport};

/// Why a world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The `[link]` table or the node set is not one the medium accepts.
    #[error("link: {0}")]
    Medium(#[from] MediumError),
    /// A capture could not be started.
    #[error(transparent)]
    Pcap(#[from] PcapError),
    /// The `[security]` table's PKI.
    #[error(transparent)]
    Keys(#[from] KeysError),
    /// The SUMO co-simulation.
    #[error("SUMO traffic: {0}")]
    Sumo(#[from] v2x_traci::SumoError),
    /// The SUMO run's temporary folder.
    #[error("SUMO traffic: cannot create a temporary folder")]
    TempDir(#[source] std::io::Error),
}

/// What the SUMO co-simulation did in a run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SumoSummary {
    /// SUMO's version string.
    pub version: String,
    /// SUMO steps run.
    pub steps: u64,
    /// Vehicles that appeared.
    pub vehicles: u64,
    /// Of those, connected (BSM-sending) ones.
    pub connected: u64,
    /// Of the connected, DSH-equipped ones (`traffic.dsh_share`).
    pub dsh: u64,
    /// Most vehicles on the road at once.
    pub max_on_road: usize,
}

/// SUMO's vehicles in the world.
#[derive(Debug)]
struct SumoCars {
    // Dropped before `_dir`: SUMO is killed before its folder goes.
    sumo: v2x_traci::SumoTraffic,
    _dir: tempfile::TempDir,
    scenario: Scenario,
    keys: Keys,
    next: Instant,
    dt: std::time::Duration,
    penetration: f64,
    /// SUMO id -> index into `World::traffic`, or `None` for a vehicle that
    /// is not connected.
    by_id: HashMap<String, Option<usize>>,
    /// `traffic.dsh_share`.
    dsh_share: f64,
    /// `ego.engine = "sumo"`: SUMO drives the ego
    /// ([`v2x_traci::network::EGO_VEHICLE_ID`]).
    drives_ego: bool,
    /// The profile DSH-equipped vehicles follow (the ego's).
    profile: Profile,
    /// The DSH-equipped vehicles on the road: SUMO id and index into
    /// `World::traffic`, in order of appearance.
    dsh_cars: Vec<(String, usize)>,
    summary: SumoSummary,
    meter: TrafficMeter,
    /// Per induction loop, its last [`crate::traffic::LoopMeter::WINDOW_S`];
    /// empty unless an RSU detects from loops (set once the nodes exist,
    /// [`SumoCars::meter_loops`]).
    loops: Vec<crate::traffic::LoopMeter>,
    /// The senders that take part, as indices into `World::nodes` (set once
    /// the nodes exist, [`SumoCars::find_detectors`]).
    detectors: Detectors,
}

/// Which of the world's nodes detect SUMO's queue, by index into
/// `World::nodes`.
#[derive(Debug, Default)]
struct Detectors {
    /// The first sender that detects without a camera (the RSU scored in
    /// `metrics.json`'s `traffic` section).
    scored: Option<usize>,
    /// The first with a camera (`traffic.uav_detection`).
    camera: Option<usize>,
    /// Every sender with a camera: each sees the vehicles in its footprint.
    cameras: Vec<usize>,
    /// Every sender that detects from induction loops.
    loops: Vec<usize>,
}

/// Frames decoded for background cars, by (sender, seq), each with its
/// octets: every receiver of one transmission gets the decoding of the
/// first (issue 17: decode each frame once per transmission, not once per
/// receiver), and a frame whose octets differ (the same sender and seq
/// reused, or a replay) is decoded again. Bounded: cleared at
/// [`DecodeOnce::MAX`] entries (a frame's receivers all take it within its
/// latency and jitter, far fewer frames than that).
#[derive(Debug, Default)]
struct DecodeOnce {
    frames: HashMap<(NodeId, u32), (bytes::Bytes, Heard)>,
    decoded: u64,
}

impl DecodeOnce {
    const MAX: usize = 8192;

    fn get(&mut self, info: &v2x_node::RxInfo, wsm: &bytes::Bytes) -> &Heard {
        let key = (info.sender, info.seq);
        let fresh = self.frames.get(&key).is_none_or(|(b, _)| b != wsm);
        if fresh {
            if self.frames.len() >= Self::MAX {
                self.frames.clear();
            }
            self.decoded += 1;
            self.frames.insert(key, (wsm.clone(), Heard::of(wsm)));
        }
        &self.frames[&key].1
    }
}

/// A number for SUMO's vehicle `id` (`f.<n>`: n), for a detector's table;
/// another id's FNV-1a hash, below the induction loops' ids.
fn sumo_number(id: &str) -> u32 {
    match id.rsplit_once('.').and_then(|(_, n)| n.parse::<u32>().ok()) {
        Some(n) => n,
        None => {
            let h = id.bytes().fold(0x811c_9dc5u32, |h, b| {
                (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
            });
            h % (u32::MAX / 2)
        }
    }
}

/// Puts a background car on the medium: as a receiver, or as a node that
/// only transmits (`traffic.receive = "none"`).
fn add_car(medium: &mut Medium, car: &BackgroundVehicle, listens: bool) -> Result<(), MediumError> {
    if listens {
        medium.add_node(car.id(), car.position())
    } else {
        medium.add_transmit_only(car.id(), car.position())
    }
}

impl SumoCars {
    fn start(
        scenario: &Scenario,
        keys: &Keys,
        profile: Profile,
        epoch: Instant,
    ) -> Result<Option<Self>, WorldError> {
        let Some(t) = scenario.traffic.as_ref() else {
            return Ok(None);
        };
        if t.engine != v2x_scenario::TrafficEngine::Sumo {
            return Ok(None);
        }
        let dir = tempfile::Builder::new()
            .prefix("v2x-sumo-")
            .tempdir()
            .map_err(WorldError::TempDir)?;
        let sumo = v2x_traci::SumoTraffic::start(scenario, dir.path())?;
        let dt = std::time::Duration::from_secs_f64(scenario.run.dt_s);
        let summary = SumoSummary {
            version: sumo.version().1.clone(),
            ..SumoSummary::default()
        };
        let detecting = scenario
            .rsu
            .iter()
            .find(|r| !r.detection.is_scripted())
            .map(|r| (r.id, r.queue_speed_threshold_mps));
        let meter = TrafficMeter::new(scenario, detecting);
        Ok(Some(SumoCars {
            sumo,
            _dir: dir,
            scenario: scenario.clone(),
            keys: keys.clone(),
            next: epoch + dt,
            dt,
            penetration: t.penetration(),
            by_id: HashMap::new(),
            dsh_share: t.dsh_share(),
            drives_ego: scenario.ego.engine == v2x_scenario::EgoEngine::Sumo,
            profile,
            dsh_cars: Vec::new(),
            summary,
            meter,
            loops: Vec::new(),
            detectors: Detectors::default(),
        }))
    }

    /// Finds the senders among `nodes` that detect the queue; meters the
    /// induction loops when one reads them.
    fn find_detectors(&mut self, nodes: &[AnyNode]) {
        let mut d = Detectors::default();
        for (i, n) in nodes.iter().enumerate() {
            let AnyNode::Sender(x) = n else { continue };
            if x.camera().is_some() {
                d.camera.get_or_insert(i);
                d.cameras.push(i);
            } else if x.detector().is_some() {
                d.scored.get_or_insert(i);
            }
            if x.detects_from_loops() {
                d.loops.push(i);
            }
        }
        if !d.loops.is_empty() {
            self.meter_loops();
        }
        self.detectors = d;
    }

    /// Reads the induction loops from now on, one meter per loop over the
    /// last [`crate::traffic::LoopMeter::WINDOW_S`] of SUMO steps.
    fn meter_loops(&mut self) {
        let window = (crate::traffic::LoopMeter::WINDOW_S / self.dt.as_secs_f64())
            .round()
            .max(1.0) as usize;
        let n = self.sumo.loop_sites().len();
        self.loops = (0..n)
            .map(|_| crate::traffic::LoopMeter::new(window))
            .collect();
    }
}

/// The outcome of an emulated run.
#[derive(Debug)]
pub struct Emulation {
    /// The ego trajectory.
    pub samples: Vec<Sample>,
    /// DSH metrics.
    pub metrics: Metrics,
    /// The DSH activation, if any.
    pub activation: Option<dsh::Activation>,
    /// What the OBU agent received, accepted and dropped.
    pub messages: MessageStats,
    /// The senders.
    pub senders: Vec<SenderReport>,
    /// The `[[attacker]]`s.
    pub attackers: Vec<AttackerReport>,
    /// The medium's counters.
    pub medium: MediumStats,
    /// pcap bytes per node name (`obu-100`, `rsu-1`, `uav-2`): what it sent
    /// and what it received after the link model.
    pub pcaps: BTreeMap<String, Vec<u8>>,
    /// Per sender id: scenario time (s) of the first frame it transmitted
    /// while the ego stood within the radio model's maximum range
    /// ([`RadioModel::max_range_m`]: `link.range_m` for unit-disk) of the
    /// transmitter, with the positions the medium used. For unit-disk that
    /// is the first frame that would have reached the OBU had no loss
    /// process or outage dropped it ("first possible reception", by
    /// transmit time); absent if the ego was never in range.
    pub first_in_range_s: BTreeMap<u32, f64>,
    /// Per sender id: frames it transmitted while the ego was within that
    /// range (the denominator of an in-range delivery ratio).
    pub in_range_frames: BTreeMap<u32, u64>,
    /// The `[traffic]` background cars' counts summed over all of them;
    /// `None` without a `[traffic]` table. The cars have no pcaps and are not
    /// in `first_in_range_s` / `in_range_frames`.
    pub traffic: Option<BackgroundStats>,
    /// The SUMO co-simulation's summary, with `[traffic] engine = "sumo"`.
    pub sumo: Option<SumoSummary>,
    /// `metrics.json`'s `traffic` section, with `[traffic] engine = "sumo"`.
    pub traffic_report: Option<TrafficReport>,
}

#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // a handful of nodes per run
enum AnyNode {
    Sender(SenderNode),
    Obu(ObuNode),
    Attacker(AttackerNode),
}

impl AnyNode {
    fn node(&mut self) -> &mut dyn Node {
        match self {
            AnyNode::Sender(s) => s,
            AnyNode::Obu(o) => o,
            AnyNode::Attacker(a) => a,
        }
    }

    fn name(&self) -> String {
        match self {
            AnyNode::Sender(s) => format!("{}-{}", s.role().name(), s.id().0),
            AnyNode::Obu(o) => format!("obu-{}", o.id().0),
            AnyNode::Attacker(a) => format!("attacker-{}", a.id().0),
        }
    }
}

/// Scenario time zero on the virtual clock (Unix µs): the scenario's
/// `run.start_unix_ms`.
pub fn virtual_epoch(scenario: &Scenario) -> Instant {
    Instant::from_millis(scenario.run.start_unix_ms)
}

/// The in-process world; see the module docs.
#[derive(Debug)]
pub struct World {
    epoch: Instant,
    medium: Medium,
    /// Background cars' receptions decoded once per transmission.
    decoded: DecodeOnce,
    nodes: Vec<AnyNode>,
    taps: Vec<Option<PcapTap<Vec<u8>>>>,
    index: HashMap<NodeId, usize>,
    ego: usize,
    traffic: Vec<BackgroundVehicle>,
    traffic_index: HashMap<NodeId, usize>,
    traffic_timers: BinaryHeap<Reverse<(Instant, usize)>>,
    has_traffic: bool,
    sumo: Option<SumoCars>,
    reach_m: f64,
    first_in_range_s: BTreeMap<u32, f64>,
    in_range_frames: BTreeMap<u32, u64>,
    now: Instant,
}

impl World {
    /// The world of `scenario` with the ego following `profile`; `pcap`
    /// taps every node's traffic (not the background cars').
    pub fn new(scenario: &Scenario, profile: Profile, pcap: bool) -> Result<Self, WorldError> {
        Self::with_senders(scenario, profile, pcap, |s| s)
    }

    /// As [`World::new`], with the keys given (a PKI loaded from a folder).
    pub fn with_keys(
        scenario: &Scenario,
        keys: &Keys,
        profile: Profile,
        pcap: bool,
    ) -> Result<Self, WorldError> {
        Self::build(scenario, keys, profile, pcap, |s| s)
    }

    /// As [`World::new`], with `wrap` applied to each sender (fault
    /// injection: [`SenderNode::with_clock_step`]).
    pub fn with_senders(
        scenario: &Scenario,
        profile: Profile,
        pcap: bool,
        wrap: impl Fn(SenderNode) -> SenderNode,
    ) -> Result<Self, WorldError> {
        let keys = Keys::from_scenario(scenario)?;
        Self::build(scenario, &keys, profile, pcap, wrap)
    }

    fn build(
        scenario: &Scenario,
        keys: &Keys,
        profile: Profile,
        pcap: bool,
        wrap: impl Fn(SenderNode) -> SenderNode,
    ) -> Result<Self, WorldError> {
        let epoch = virtual_epoch(scenario);
        let origin = scenario.road.position_at(0.0);
        let mut medium = Medium::new(
            &scenario.link,
            scenario.run.seed,
            epoch,
            GeoPos::new(origin.lat, origin.lon),
        )?;
        let psid = scenario.run.psid;
        let mut nodes = Vec::new();
        let sender = |mut p: SenderParams, security| {
            p.security = security;
            AnyNode::Sender(wrap(SenderNode::new(p)))
        };
        for i in 0..scenario.rsu.len() {
            nodes.extend(
                SenderParams::rsu(scenario, i, epoch, psid).map(|p| sender(p, keys.rsu(i))),
            );
        }
        nodes.extend(SenderParams::uav(scenario, epoch, psid).map(|p| sender(p, keys.uav())));
        nodes.push(AnyNode::Obu(ObuNode::new(ObuParams {
            security: keys.ego(),
            ..ObuParams::from_scenario(scenario, profile, EGO_ID, epoch)
        })));
        let ego = nodes.len() - 1;
        for a in &scenario.attacker {
            nodes.push(AnyNode::Attacker(AttackerNode::new(
                scenario, a, keys, epoch,
            )));
        }
        // Background cars ([traffic]) sit beside `nodes` with a timer heap, so
        // a step costs O(log n) in their number rather than a scan of all.
        let traffic = BackgroundVehicle::platoon_with(scenario, epoch, |k| keys.car(k));
        let mut traffic_index = HashMap::new();
        let mut traffic_timers = BinaryHeap::new();
        let listens = scenario
            .traffic
            .as_ref()
            .is_none_or(|t| t.receive == TrafficReceive::Decode);
        for (k, car) in traffic.iter().enumerate() {
            add_car(&mut medium, car, listens)?;
            traffic_index.insert(car.id(), k);
            traffic_timers.extend(car.poll_timeout().map(|t| Reverse((t, k))));
        }
        let mut index = HashMap::new();
        let mut taps = Vec::new();
        for (i, n) in nodes.iter_mut().enumerate() {
            let (id, pos) = (n.node().id(), n.node().position());
            medium.add_node(id, pos)?;
            index.insert(id, i);
            taps.push(if pcap {
                Some(PcapTap::new(WsmPcapWriter::new(Vec::new())?))
            } else {
                None
            });
        }
        let mut sumo = SumoCars::start(scenario, keys, profile, epoch)?;
        if let Some(s) = sumo.as_mut() {
            s.find_detectors(&nodes);
        }
        let reach_m = RadioModel::new(&scenario.link, scenario.run.seed, EGO_ID, epoch)
            .map_err(MediumError::from)?
            .max_range_m()
            + v2x_radio::model::DISTANCE_EPSILON_M;
        Ok(World {
            epoch,
            medium,
            decoded: DecodeOnce::default(),
            nodes,
            taps,
            index,
            ego,
            traffic,
            traffic_index,
            traffic_timers,
            has_traffic: scenario.traffic.is_some(),
            sumo,
            reach_m,
            first_in_range_s: BTreeMap::new(),
            in_range_frames: BTreeMap::new(),
            now: epoch,
        })
    }

    /// The ego agent.
    pub fn ego(&self) -> &ObuNode {
        match &self.nodes[self.ego] {
            AnyNode::Obu(o) => o,
            _ => unreachable!("the ego slot holds the agent"),
        }
    }

    /// The medium (its counters, node positions).
    pub fn medium(&self) -> &Medium {
        &self.medium
    }

    /// The virtual time of the last step.
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Whether the run is over: the ego has finished the scenario.
    pub fn is_done(&self) -> bool {
        self.ego().is_done()
    }

    /// When the next step would run, if anything is still to happen.
    pub fn next_event(&mut self) -> Option<Instant> {
        if self.is_done() {
            return None;
        }
        let nodes = self
            .nodes
            .iter_mut()
            .filter_map(|n| n.node().poll_timeout())
            .min();
        let cars = self.traffic_timers.peek().map(|Reverse((t, _))| *t);
        let sumo = self.sumo.as_ref().map(|s| s.next);
        [nodes, self.medium.poll_timeout(), cars, sumo]
            .into_iter()
            .flatten()
            .min()
    }

    /// Runs the next instant (see the module docs); returns it, or `None`
    /// when the run is over.
    pub fn step(&mut self) -> Result<Option<Instant>, WorldError> {
        let Some(now) = self.next_event() else {
            return Ok(None);
        };
        self.now = now;
        while let Some(d) = self.medium.poll_delivery(now) {
            if let Some(&k) = self.traffic_index.get(&d.rx) {
                let heard = self.decoded.get(&d.info, &d.wsm);
                self.traffic[k].handle_heard(now, &d.info, heard);
                continue;
            }
            let i = self.index[&d.rx];
            self.nodes[i].node().handle_receive(now, &d.info, &d.wsm);
            if let Some(tap) = &mut self.taps[i] {
                tap.received(&d.info, &d.wsm);
            }
        }
        for i in 0..self.nodes.len() {
            if let AnyNode::Obu(o) = &mut self.nodes[i] {
                if o.has_congestion_control() && o.poll_timeout().is_some_and(|t| t <= now) {
                    if let Some((windows, busy)) = self.medium.channel_busy_windows(o.id(), now) {
                        o.channel_busy(windows, busy);
                    }
                }
            }
            let node = self.nodes[i].node();
            if node.poll_timeout().is_some_and(|t| t <= now) {
                node.handle_timeout(now);
                self.medium.set_position(node.id(), node.position())?;
            }
            while let Some(tx) = self.nodes[i].node().poll_transmit(now) {
                if let Some(tap) = &mut self.taps[i] {
                    tap.sent(&tx);
                }
                if i != self.ego {
                    self.note_in_range(now, &tx);
                }
                self.medium.transmit(now, &tx);
            }
        }
        if self.sumo.as_ref().is_some_and(|s| s.next <= now) {
            self.step_sumo(now)?;
        }
        while let Some(&Reverse((t, k))) = self.traffic_timers.peek() {
            if t > now {
                break;
            }
            self.traffic_timers.pop();
            let car = &mut self.traffic[k];
            if car.has_congestion_control() {
                if let Some((windows, busy)) = self.medium.channel_busy_windows(car.id(), now) {
                    car.channel_busy(windows, busy);
                }
            }
            car.handle_timeout(now);
            self.medium.set_position(car.id(), car.position())?;
            while let Some(tx) = car.poll_transmit(now) {
                self.medium.transmit(now, &tx);
            }
            self.traffic_timers
                .extend(car.poll_timeout().map(|t| Reverse((t, k))));
        }
        Ok(Some(now))
    }

    /// One SUMO step (`sumo_step_divisor` of SUMO's), then SUMO's vehicles
    /// into the world: new connected ones join the medium, the others move,
    /// those gone are parked.
    fn step_sumo(&mut self, now: Instant) -> Result<(), WorldError> {
        let Some(s) = self.sumo.as_mut() else {
            return Ok(());
        };
        // The detecting RSU's last report, and the UAV camera's, before SUMO
        // moves on.
        let nodes = &self.nodes;
        let last_back = |i: Option<usize>| match i.map(|i| &nodes[i]) {
            Some(AnyNode::Sender(x)) => x
                .detector()
                .and_then(|d| d.last().map(|(t, q)| (t, q.back_m))),
            _ => None,
        };
        let detected = last_back(s.detectors.scored);
        let camera_detected = last_back(s.detectors.camera);
        s.sumo.step()?;
        let t_s = now.saturating_since(self.epoch).as_secs_f64();
        if !s.loops.is_empty() {
            // Each loop that had vehicles over it in the step, at their
            // mean speed, as a point of the road (ids from u32::MAX down:
            // no vehicle's).
            let readings = s.sumo.loops()?;
            // One point per loop site, at its slowest lane's speed, so that
            // one site (vehicles merging before a drop) is not a queue by
            // itself: the detector's rule wants two points within its gap.
            let mut sites: Vec<(f64, f64)> = Vec::new();
            for (r, meter) in readings.iter().zip(&mut s.loops) {
                meter.step(r.vehicles, r.mean_speed_mps);
                let Some(speed) = meter.speed_mps() else {
                    continue;
                };
                match sites.iter_mut().find(|x| x.0 == r.site.position_m) {
                    Some(x) => x.1 = x.1.min(speed),
                    None => sites.push((r.site.position_m, speed)),
                }
            }
            for (k, &(along_m, speed_mps)) in sites.iter().enumerate() {
                let o = rsu_emulator::detect::Observation {
                    id: u32::MAX - k as u32,
                    along_m,
                    speed_mps,
                    t_s,
                };
                for &i in &s.detectors.loops {
                    if let AnyNode::Sender(x) = &mut self.nodes[i] {
                        x.observe_loop(o);
                    }
                }
            }
        }
        // A UAV's camera sees every vehicle within its footprint, connected
        // or not.
        for &i in &s.detectors.cameras {
            if let AnyNode::Sender(x) = &mut self.nodes[i] {
                x.observe_camera(
                    t_s,
                    s.sumo
                        .vehicles()
                        .map(|v| (sumo_number(&v.id), v.along_m, v.speed_mps)),
                );
            }
        }
        s.meter
            .step(t_s, s.sumo.vehicles(), detected, camera_detected);
        s.next = s.next + s.dt;
        s.summary.steps += 1;
        s.summary.max_on_road = s.summary.max_on_road.max(s.sumo.vehicle_count());
        let traffic_table = s.scenario.traffic.clone().unwrap_or_default();
        let mut present = std::collections::HashSet::new();
        for v in s.sumo.vehicles() {
            if s.drives_ego && v.id == EGO_VEHICLE_ID {
                continue;
            }
            present.insert(v.id.clone());
            let slot = match s.by_id.get(&v.id) {
                Some(slot) => *slot,
                None => {
                    let n = s.summary.vehicles;
                    s.summary.vehicles += 1;
                    let p = s.penetration;
                    let connected = ((n + 1) as f64 * p).floor() > (n as f64 * p).floor();
                    let slot = connected.then(|| {
                        let k = s.summary.connected as u32;
                        s.summary.connected += 1;
                        // The same exact share among the connected ones.
                        let q = s.dsh_share;
                        let dsh = ((f64::from(k) + 1.0) * q).floor() > (f64::from(k) * q).floor();
                        let id = NodeId(traffic_table.id_base.saturating_add(k));
                        let mut car = BackgroundVehicle::driven(
                            &s.scenario,
                            &traffic_table,
                            id,
                            u64::from(k),
                            now,
                            v.along_m,
                            v.speed_mps,
                            v.accel_mps2,
                        )
                        .with_security(&s.keys.car(k));
                        if dsh {
                            car = car.with_dsh(s.profile, s.scenario.dsh.params());
                        }
                        (car, self.traffic.len())
                    });
                    let slot = match slot {
                        Some((car, k)) => {
                            if car.has_dsh() {
                                s.dsh_cars.push((v.id.clone(), k));
                                s.summary.dsh += 1;
                            }
                            // A DSH-equipped car needs the queue messages.
                            let listens =
                                traffic_table.receive == TrafficReceive::Decode || car.has_dsh();
                            add_car(&mut self.medium, &car, listens)?;
                            self.traffic_index.insert(car.id(), k);
                            self.traffic_timers
                                .extend(car.poll_timeout().map(|t| Reverse((t, k))));
                            self.traffic.push(car);
                            Some(k)
                        }
                        None => None,
                    };
                    s.by_id.insert(v.id.clone(), slot);
                    continue;
                }
            };
            if let Some(k) = slot {
                let car = &mut self.traffic[k];
                car.set_state(now, v.along_m, v.speed_mps, v.accel_mps2);
                self.medium.set_position(car.id(), car.position())?;
            }
        }
        let gone: Vec<String> = s
            .by_id
            .keys()
            .filter(|id| !present.contains(*id))
            .cloned()
            .collect();
        for id in gone {
            if let Some(Some(k)) = s.by_id.remove(&id) {
                let car = &mut self.traffic[k];
                car.park(now);
                self.medium.set_position(car.id(), car.position())?;
            }
        }
        // DSH-equipped vehicles plan from SUMO's state of this step; their
        // speed commands go to SUMO in one message before its next step.
        let traffic = &mut self.traffic;
        s.dsh_cars.retain(|(_, k)| !traffic[*k].is_parked());
        let mut commands: Vec<(&str, f64)> = s
            .dsh_cars
            .iter()
            .filter_map(|(id, k)| {
                traffic[*k].dsh_command(now).map(|c| match c {
                    SpeedCommand::Set(v) => (id.as_str(), v),
                    SpeedCommand::Release => (id.as_str(), -1.0),
                })
            })
            .collect();
        // The ego, when SUMO drives it: from SUMO's state of this step,
        // against the queue ahead of it in SUMO's traffic.
        if s.drives_ego {
            let state = s.sumo.vehicle(EGO_VEHICLE_ID).map(|v| dsh::VehicleState {
                d_m: v.along_m,
                v_mps: v.speed_mps,
                a_mps2: v.accel_mps2,
            });
            let vehicles: Vec<&v2x_traci::VehicleState> = s.sumo.vehicles().collect();
            let truth = state.and_then(|st| s.meter.queue_ahead(&vehicles, EGO_VEHICLE_ID, st.d_m));
            if let AnyNode::Obu(o) = &mut self.nodes[self.ego] {
                match o.drive(now, state, truth.as_ref()) {
                    Some(SpeedCommand::Set(v)) => commands.push((EGO_VEHICLE_ID, v)),
                    Some(SpeedCommand::Release) => commands.push((EGO_VEHICLE_ID, -1.0)),
                    None => {}
                }
                self.medium.set_position(o.id(), o.position())?;
            }
        }
        s.sumo.set_speeds(commands)?;
        Ok(())
    }

    /// What the SUMO co-simulation did so far; `None` without one.
    pub fn sumo_summary(&self) -> Option<&SumoSummary> {
        self.sumo.as_ref().map(|s| &s.summary)
    }

    /// Steps while the next instant is at or before `until`; returns
    /// whether anything is left to run.
    pub fn run_until(&mut self, until: Instant) -> Result<bool, WorldError> {
        while let Some(next) = self.next_event() {
            if next > until {
                return Ok(true);
            }
            self.step()?;
        }
        Ok(false)
    }

    /// Steps until the run is over.
    pub fn run(&mut self) -> Result<(), WorldError> {
        while self.step()?.is_some() {}
        Ok(())
    }

    fn note_in_range(&mut self, now: Instant, tx: &Transmit) {
        let in_range = self
            .medium
            .position(EGO_ID)
            .is_some_and(|p| tx.meta.position.distance_m(&p) <= self.reach_m);
        if in_range {
            let sender = tx.meta.sender.0;
            *self.in_range_frames.entry(sender).or_default() += 1;
            let epoch = self.epoch;
            self.first_in_range_s
                .entry(sender)
                .or_insert_with(|| now.saturating_since(epoch).as_secs_f64());
        }
    }

    /// The outcome (call after [`World::run`]).
    pub fn finish(self) -> Emulation {
        let mut senders = Vec::new();
        let mut attackers = Vec::new();
        let mut result = None;
        let mut pcaps = BTreeMap::new();
        let mut ego_sumo = None;
        for (n, tap) in self.nodes.into_iter().zip(self.taps) {
            if let Some(tap) = tap {
                pcaps.insert(n.name(), tap.into_inner());
            }
            match n {
                AnyNode::Sender(s) => senders.push(SenderReport {
                    id: s.id().0,
                    role: s.role(),
                    stats: s.stats(),
                }),
                AnyNode::Obu(o) => {
                    ego_sumo = o
                        .driven_stats()
                        .map(|(follow, departed_s)| TrafficEgo { departed_s, follow });
                    let (metrics, activation, messages) = o.finish();
                    result = Some((o.samples().to_vec(), metrics, activation, messages));
                }
                AnyNode::Attacker(a) => attackers.push(a.report()),
            }
        }
        let (samples, metrics, activation, messages) = result.expect("the ego node exists");
        let sumo = self.sumo.as_ref().map(|s| s.summary.clone());
        let traffic_report = self.sumo.as_ref().map(|s| TrafficReport {
            ego: ego_sumo,
            ..s.meter.report()
        });
        let traffic = self.has_traffic.then(|| {
            let mut total = BackgroundStats::default();
            for car in &self.traffic {
                total.add(&car.stats());
            }
            total.decoded_once = Some(self.decoded.decoded);
            total
        });
        Emulation {
            samples,
            metrics,
            activation,
            messages,
            senders,
            attackers,
            medium: self.medium.stats_with_channel(),
            pcaps,
            first_in_range_s: self.first_in_range_s,
            in_range_frames: self.in_range_frames,
            traffic,
            sumo,
            traffic_report,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(sender: u32, seq: u32) -> v2x_node::RxInfo {
        let meta = v2x_node::TxMeta {
            sender: NodeId(sender),
            seq,
            tx_time: Instant::from_micros(0),
            position: GeoPos::new(40.0, -83.0),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        v2x_node::RxInfo::new(&meta, Instant::from_micros(3_000), None)
    }

    #[test]
    fn decode_once_shares_a_transmission_and_decodes_other_octets_again() {
        let mut d = DecodeOnce::default();
        let junk = bytes::Bytes::from_static(&[0xff, 0x00, 0x01]);
        let heard = d.get(&info(1, 7), &junk).clone();
        assert!(matches!(heard, Heard::Dropped(_)), "{heard:?}");
        // The same frame at another receiver: no second decoding.
        assert_eq!(d.get(&info(1, 7), &junk.clone()), &heard);
        assert_eq!(d.decoded, 1);
        // The same sender and seq with other octets (a replay, a reused
        // seq): decoded again, and the entry replaced.
        let other = bytes::Bytes::from_static(&[0x03, 0x80]);
        d.get(&info(1, 7), &other);
        assert_eq!(d.decoded, 2);
        // Bounded.
        for seq in 0..(DecodeOnce::MAX as u32 + 10) {
            d.get(&info(2, seq), &junk);
        }
        assert!(d.frames.len() <= DecodeOnce::MAX);
    }
}
