//! The in-process world: the scenario's nodes on the in-memory medium and a
//! virtual clock, through the real codec, framing and radio model. Here
//! its building and stepping; the background cars in `cars`, the SUMO
//! coupling in `sumo`, what a run reports in `outcome`.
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
//! appearance) is a driven
//! [`BackgroundVehicle`](obu_agent::background::BackgroundVehicle) at SUMO's position and
//! speed, broadcasting BSMs through the link like the platoon's cars; a
//! vehicle that leaves SUMO's road is parked out of range. The
//! `traffic.dsh_share` of the connected ones run DSH on the queue messages
//! they hear, with the ego's profile: after each SUMO step each plans from
//! SUMO's state, and the advisory speeds that changed go to SUMO as
//! `setSpeed` commands (-1, back to SUMO's car-following, when no plan
//! holds), all in one TraCI message.
//!
//! With `ego.engine = "sumo"` the ego is one of SUMO's vehicles too
//! ([`v2x_traci::network::EGO_VEHICLE_ID`], departing at the scenario's t = 0, after
//! `traffic.warmup_s` of SUMO's traffic): after each SUMO step the agent
//! takes SUMO's state ([`ObuNode::drive`]), is scored against the queue
//! ahead of it in SUMO's traffic ([`crate::traffic::TrafficMeter::queue_ahead`]), and its
//! advisory goes to SUMO with the DSH cars' commands, by the same rule
//! ([`dsh::Follower`]).

mod cars;
mod error;
mod node;
mod outcome;
mod sumo;

use dsh::Profile;
use obu_agent::{ObuNode, ObuParams, EGO_ID};
use rsu_emulator::{SenderNode, SenderParams};
use v2x_io::pcap::{PcapTap, WsmPcapWriter};
use v2x_node::{GeoPos, Instant, Node, Transmit};
use v2x_radio::Medium;
use v2x_scenario::{Scenario, SecurityMode, TrafficReceive};

use crate::attacker::AttackerNode;
use crate::keys::{Keys, Role};
use cars::Fleet;
use node::AnyNode;
use outcome::{Ending, InRange};
use sumo::SumoCars;

pub use error::WorldError;
pub use outcome::Emulation;
pub use sumo::SumoSummary;

/// Scenario time zero on the virtual clock (Unix µs): the scenario's
/// `run.start_unix_ms`.
pub fn virtual_epoch(scenario: &Scenario) -> Instant {
    Instant::from_millis(scenario.run.start_unix_ms)
}

/// The in-process world; see the module docs.
#[derive(Debug)]
pub struct World {
    medium: Medium,
    nodes: Vec<AnyNode>,
    taps: Vec<Option<PcapTap<Vec<u8>>>>,
    index: std::collections::HashMap<v2x_node::NodeId, usize, v2x_radio::idhash::IdHashBuilder>,
    ego: usize,
    /// The background cars ([traffic]).
    fleet: Fleet,
    has_traffic: bool,
    sumo: Option<SumoCars>,
    in_range: InRange,
    now: Instant,
    /// The signing keys and the nodes signing with them, but SUMO's cars
    /// (`None`: unsecured).
    keys: Option<(Keys, Vec<(Role, u32)>)>,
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
        // The nodes signing with the scenario's keys, as (role, index):
        // every node but the attackers (keys of their own).
        let mut signers = Vec::new();
        for i in 0..scenario.rsu.len() {
            if let Some(p) = SenderParams::rsu(scenario, i, epoch, psid) {
                signers.push((Role::Rsu, i as u32));
                nodes.push(sender(p, keys.rsu(i)));
            }
        }
        if let Some(p) = SenderParams::uav(scenario, epoch, psid) {
            signers.push((Role::Uav, 0));
            nodes.push(sender(p, keys.uav()));
        }
        signers.push((Role::Vehicle, 0));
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
        let mut fleet = Fleet::default();
        let listens = scenario
            .traffic
            .as_ref()
            .is_none_or(|t| t.receive == TrafficReceive::Decode);
        let platoon =
            obu_agent::background::BackgroundVehicle::platoon_with(scenario, epoch, |k| {
                signers.push((Role::Vehicle, k.saturating_add(1)));
                keys.car(k)
            });
        for car in platoon {
            fleet.add(&mut medium, car, listens)?;
        }
        let mut index = std::collections::HashMap::default();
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
        let in_range = InRange::new(scenario, epoch)?;
        Ok(World {
            medium,
            nodes,
            taps,
            index,
            ego,
            fleet,
            has_traffic: scenario.traffic.is_some(),
            sumo,
            in_range,
            now: epoch,
            keys: (keys.mode() == SecurityMode::Signed).then(|| (keys.clone(), signers)),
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
        let cars = self.fleet.next_timeout();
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
            if self.fleet.receive(now, &d) {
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
        if let Some(s) = self.sumo.as_mut().filter(|s| s.next <= now) {
            let moved = sumo::Moved {
                nodes: &mut self.nodes,
                ego: self.ego,
                medium: &mut self.medium,
                fleet: &mut self.fleet,
            };
            s.step(now, moved)?;
        }
        self.fleet.run_due(now, &mut self.medium)?;
        Ok(Some(now))
    }

    /// What the SUMO co-simulation did so far; `None` without one.
    pub fn sumo_summary(&self) -> Option<&SumoSummary> {
        self.sumo.as_ref().map(SumoCars::summary)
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
        self.in_range.note(now, self.medium.position(EGO_ID), tx);
    }

    /// The outcome (call after [`World::run`]).
    pub fn finish(self) -> Emulation {
        let end = Ending {
            medium: self.medium.stats_with_channel(),
            in_range: self.in_range,
            traffic: self.has_traffic.then(|| self.fleet.stats()),
            sumo: self.sumo.as_ref().map(SumoCars::report),
            keys: self.keys.map(|(keys, mut signers)| {
                if let Some(sumo) = &self.sumo {
                    signers.extend(sumo.signers());
                }
                keys.report(signers)
            }),
        };
        Emulation::gather(self.nodes, self.taps, end)
    }
}
