//! The world's traffic coupling: SUMO's vehicles in the world (`[traffic]
//! engine = "sumo"`, see the [module docs](super)), one SUMO step an event
//! of the world.

use std::collections::{HashMap, HashSet};

use dsh::Profile;
use obu_agent::background::{BackgroundVehicle, SpeedCommand};
use v2x_node::{Instant, Node, NodeId};
use v2x_radio::Medium;
use v2x_scenario::{Scenario, TrafficReceive};
use v2x_traci::network::EGO_VEHICLE_ID;

use super::cars::Fleet;
use super::error::WorldError;
use super::node::AnyNode;
use crate::keys::Keys;
use crate::traffic::{LoopMeter, TrafficMeter, TrafficReport};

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
pub(super) struct SumoCars {
    // Dropped before `_dir`: SUMO is killed before its folder goes.
    sumo: v2x_traci::SumoTraffic,
    _dir: tempfile::TempDir,
    scenario: Scenario,
    keys: Keys,
    /// Scenario time zero.
    epoch: Instant,
    /// When the next SUMO step is due.
    pub(super) next: Instant,
    dt: std::time::Duration,
    penetration: f64,
    /// SUMO id -> index into the world's [`Fleet`], or `None` for a vehicle
    /// that is not connected.
    by_id: HashMap<String, Option<usize>>,
    /// `traffic.dsh_share`.
    dsh_share: f64,
    /// `ego.engine = "sumo"`: SUMO drives the ego
    /// ([`v2x_traci::network::EGO_VEHICLE_ID`]).
    drives_ego: bool,
    /// The profile DSH-equipped vehicles follow (the ego's).
    profile: Profile,
    /// The DSH-equipped vehicles on the road: SUMO id and index into the
    /// world's [`Fleet`], in order of appearance.
    dsh_cars: Vec<(String, usize)>,
    summary: SumoSummary,
    meter: TrafficMeter,
    /// Per induction loop, its last [`LoopMeter::WINDOW_S`]; empty unless an
    /// RSU detects from loops (set once the nodes exist,
    /// [`SumoCars::meter_loops`]).
    loops: Vec<LoopMeter>,
    /// The senders that take part, as indices into the world's nodes (set
    /// once the nodes exist, [`SumoCars::find_detectors`]).
    detectors: Detectors,
}

/// Which of the world's nodes detect SUMO's queue, by index into the
/// world's nodes.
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

/// The parts of the world a SUMO step moves: its nodes (the ego's agent
/// at `ego`), the medium and the background cars.
pub(super) struct Moved<'a> {
    pub(super) nodes: &'a mut [AnyNode],
    pub(super) ego: usize,
    pub(super) medium: &'a mut Medium,
    pub(super) fleet: &'a mut Fleet,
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

impl SumoCars {
    /// SUMO started for `scenario`, scenario time zero at `epoch`; `None`
    /// unless `[traffic] engine = "sumo"`.
    pub(super) fn start(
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
            epoch,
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
    pub(super) fn find_detectors(&mut self, nodes: &[AnyNode]) {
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
    /// last [`LoopMeter::WINDOW_S`] of SUMO steps.
    fn meter_loops(&mut self) {
        let window = (LoopMeter::WINDOW_S / self.dt.as_secs_f64())
            .round()
            .max(1.0) as usize;
        let n = self.sumo.loop_sites().len();
        self.loops = (0..n).map(|_| LoopMeter::new(window)).collect();
    }

    /// What the co-simulation did so far.
    pub(super) fn summary(&self) -> &SumoSummary {
        &self.summary
    }

    /// The connected cars so far as the nodes signing with the run's keys:
    /// car k signs as `vehicle-<k+1>` ([`Keys::car`]).
    pub(super) fn signers(&self) -> impl Iterator<Item = (crate::keys::Role, u32)> {
        (0..self.summary.connected)
            .map(|k| (crate::keys::Role::Vehicle, (k as u32).saturating_add(1)))
    }

    /// The summary and `metrics.json`'s `traffic` section (without the
    /// ego's part), when the run ends.
    pub(super) fn report(&self) -> (SumoSummary, TrafficReport) {
        (self.summary.clone(), self.meter.report())
    }

    /// One SUMO step (`sumo_step_divisor` of SUMO's) at `now`, then SUMO's
    /// vehicles into the world: new connected ones join the medium and the
    /// fleet, the others move, those gone are parked; the detectors among
    /// the nodes observe, and the DSH cars' and the ego's advisories go to
    /// SUMO.
    pub(super) fn step(&mut self, now: Instant, w: Moved<'_>) -> Result<(), WorldError> {
        let nodes = w.nodes;
        // The detecting RSU's last report, and the UAV camera's, before SUMO
        // moves on.
        let last_back = |i: Option<usize>| match i.map(|i| &nodes[i]) {
            Some(AnyNode::Sender(x)) => x
                .detector()
                .and_then(|d| d.last().map(|(t, q)| (t, q.back_m))),
            _ => None,
        };
        let detected = last_back(self.detectors.scored);
        let camera_detected = last_back(self.detectors.camera);
        self.sumo.step()?;
        let t_s = now.saturating_since(self.epoch).as_secs_f64();
        self.observe(t_s, nodes)?;
        self.meter
            .step(t_s, self.sumo.vehicles(), detected, camera_detected);
        self.next = self.next + self.dt;
        self.summary.steps += 1;
        self.summary.max_on_road = self.summary.max_on_road.max(self.sumo.vehicle_count());
        self.follow_vehicles(now, w.medium, w.fleet)?;
        self.steer(
            now,
            Moved {
                nodes,
                ego: w.ego,
                medium: w.medium,
                fleet: w.fleet,
            },
        )
    }

    /// The detectors among `nodes` observe SUMO's step (scenario time
    /// `t_s`): the induction loops' readers, and the cameras.
    fn observe(&mut self, t_s: f64, nodes: &mut [AnyNode]) -> Result<(), WorldError> {
        if !self.loops.is_empty() {
            // Each loop that had vehicles over it in the step, at their
            // mean speed, as a point of the road (ids from u32::MAX down:
            // no vehicle's).
            let readings = self.sumo.loops()?;
            // One point per loop site, at its slowest lane's speed, so that
            // one site (vehicles merging before a drop) is not a queue by
            // itself: the detector's rule wants two points within its gap.
            let mut sites: Vec<(f64, f64)> = Vec::new();
            for (r, meter) in readings.iter().zip(&mut self.loops) {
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
                for &i in &self.detectors.loops {
                    if let AnyNode::Sender(x) = &mut nodes[i] {
                        x.observe_loop(o);
                    }
                }
            }
        }
        // A UAV's camera sees every vehicle within its footprint, connected
        // or not.
        for &i in &self.detectors.cameras {
            if let AnyNode::Sender(x) = &mut nodes[i] {
                x.observe_camera(
                    t_s,
                    self.sumo
                        .vehicles()
                        .map(|v| (sumo_number(&v.id), v.along_m, v.speed_mps)),
                );
            }
        }
        Ok(())
    }

    /// SUMO's vehicles (but the ego) into the world at `now`: the new
    /// connected ones join the medium and the `fleet`, the others move,
    /// those gone are parked.
    fn follow_vehicles(
        &mut self,
        now: Instant,
        medium: &mut Medium,
        fleet: &mut Fleet,
    ) -> Result<(), WorldError> {
        let s = self;
        let traffic_table = s.scenario.traffic.clone().unwrap_or_default();
        let mut present = HashSet::new();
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
                    let car = connected.then(|| {
                        let k = s.summary.connected as u32;
                        s.summary.connected += 1;
                        // The same exact share among the connected ones.
                        let q = s.dsh_share;
                        let dsh = ((f64::from(k) + 1.0) * q).floor() > (f64::from(k) * q).floor();
                        let id = NodeId(traffic_table.id_base.saturating_add(k));
                        let car = BackgroundVehicle::driven(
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
                            car.with_dsh(s.profile, s.scenario.dsh.params())
                        } else {
                            car
                        }
                    });
                    let slot = match car {
                        Some(car) => {
                            let k = fleet.cars.len();
                            if car.has_dsh() {
                                s.dsh_cars.push((v.id.clone(), k));
                                s.summary.dsh += 1;
                            }
                            // A DSH-equipped car needs the queue messages.
                            let listens =
                                traffic_table.receive == TrafficReceive::Decode || car.has_dsh();
                            fleet.add(medium, car, listens)?;
                            Some(k)
                        }
                        None => None,
                    };
                    s.by_id.insert(v.id.clone(), slot);
                    continue;
                }
            };
            if let Some(k) = slot {
                let car = &mut fleet.cars[k];
                car.set_state(now, v.along_m, v.speed_mps, v.accel_mps2);
                medium.set_position(car.id(), car.position())?;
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
                let car = &mut fleet.cars[k];
                car.park(now);
                medium.set_position(car.id(), car.position())?;
            }
        }
        Ok(())
    }

    /// DSH-equipped vehicles plan from SUMO's state of this step, and so
    /// does the ego when SUMO drives it; their speed commands go to SUMO in
    /// one message before its next step.
    fn steer(&mut self, now: Instant, w: Moved<'_>) -> Result<(), WorldError> {
        let s = self;
        let traffic = &mut w.fleet.cars;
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
            if let AnyNode::Obu(o) = &mut w.nodes[w.ego] {
                match o.drive(now, state, truth.as_ref()) {
                    Some(SpeedCommand::Set(v)) => commands.push((EGO_VEHICLE_ID, v)),
                    Some(SpeedCommand::Release) => commands.push((EGO_VEHICLE_ID, -1.0)),
                    None => {}
                }
                w.medium.set_position(o.id(), o.position())?;
            }
        }
        s.sumo.set_speeds(commands)?;
        Ok(())
    }
}
