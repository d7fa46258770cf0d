//! The whole system in one process on virtual time: the scenario's RSUs, its
//! UAV-borne OBU and the ego OBU agent as sans-IO nodes on the in-memory
//! medium, through the real codec, framing and radio model. Deterministic:
//! nodes are stepped in a fixed order and every random draw is seeded from
//! the scenario, so the same scenario and seed give the same bytes.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::time::Duration;

use anyhow::Context;
use dsh::{Metrics, Profile, Sample};
use obu_agent::background::{BackgroundStats, BackgroundVehicle};
use obu_agent::{MessageStats, ObuNode};
use rsu_emulator::{Role, SenderNode, SenderStats};
use v2x_link::pcap::{RadioMeta, WsmPcapWriter};
use v2x_link::wsm::wsm_of;
use v2x_link::{GeoPos, Instant, Medium, MediumStats, Node, NodeId};
use v2x_scenario::Scenario;

/// Node id of the ego vehicle.
pub const EGO_ID: NodeId = NodeId(100);

/// A sender's outcome.
#[derive(Debug, Clone)]
pub struct SenderReport {
    /// Its id.
    pub id: NodeId,
    /// RSU or UAV.
    pub role: Role,
    /// What it did.
    pub stats: SenderStats,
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
    /// The medium's counters.
    pub medium: MediumStats,
    /// pcap bytes per node name (`obu-100`, `rsu-1`, `uav-2`): what it sent
    /// and what it received after the link model.
    pub pcaps: BTreeMap<String, Vec<u8>>,
    /// Per sender id: scenario time (s) of the first frame it transmitted
    /// while the ego stood within the radio model's maximum range
    /// ([`v2x_link::RadioModel::max_range_m`]: `link.range_m` for unit-disk)
    /// of the transmitter, with the positions the medium used. For unit-disk
    /// that is the first frame that would have reached the OBU had no loss
    /// process or outage dropped it ("first possible reception", by transmit
    /// time); absent if the ego was never in range.
    pub first_in_range_s: BTreeMap<u32, f64>,
    /// Per sender id: frames it transmitted while the ego was within that
    /// range (the denominator of an in-range delivery ratio).
    pub in_range_frames: BTreeMap<u32, u64>,
    /// The `[traffic]` background cars' counts summed over all of them;
    /// `None` without a `[traffic]` table. The cars have no pcaps and are not
    /// in `first_in_range_s` / `in_range_frames`.
    pub traffic: Option<BackgroundStats>,
}

#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // a handful of nodes per run
enum AnyNode {
    Sender(SenderNode),
    Obu(ObuNode),
}

impl AnyNode {
    fn node(&mut self) -> &mut dyn Node {
        match self {
            AnyNode::Sender(s) => s,
            AnyNode::Obu(o) => o,
        }
    }

    fn name(&self) -> String {
        match self {
            AnyNode::Sender(s) => match s.role() {
                Role::Rsu => format!("rsu-{}", s.id().0),
                Role::Uav => format!("uav-{}", s.id().0),
            },
            AnyNode::Obu(o) => format!("obu-{}", o.id().0),
        }
    }
}

fn mac(id: NodeId) -> [u8; 6] {
    let b = id.0.to_be_bytes();
    [0x02, 0x00, b[0], b[1], b[2], b[3]]
}

/// Scenario time zero on the virtual clock (Unix µs): the scenario's
/// `run.start_unix_ms`.
pub fn virtual_epoch(scenario: &Scenario) -> Instant {
    Instant::from_millis(scenario.run.start_unix_ms)
}

/// Runs `scenario` with the ego following `profile`; `pcap` also records
/// every node's traffic.
pub fn emulate(scenario: &Scenario, profile: Profile, pcap: bool) -> anyhow::Result<Emulation> {
    let epoch = virtual_epoch(scenario);
    let origin = scenario.road.position_at(0.0);
    let mut medium = Medium::new(
        &scenario.link,
        scenario.run.seed,
        epoch,
        GeoPos::new(origin.lat, origin.lon),
    )
    .context("link")?;
    let psid = scenario.run.psid;
    let mut nodes = Vec::new();
    for i in 0..scenario.rsu.len() {
        nodes.push(AnyNode::Sender(
            SenderNode::rsu(scenario, i, epoch, psid).expect("index in range"),
        ));
    }
    if let Some(uav) = SenderNode::uav(scenario, epoch, psid) {
        nodes.push(AnyNode::Sender(uav));
    }
    nodes.push(AnyNode::Obu(ObuNode::new(
        scenario,
        profile,
        EGO_ID,
        epoch,
        v2x_codec::PSID_BSM,
    )));
    let ego = nodes.len() - 1;
    // Background cars ([traffic]) sit beside `nodes` with a timer heap, so a
    // step costs O(log n) in their number rather than a scan of all of them.
    let mut traffic = BackgroundVehicle::platoon(scenario, epoch);
    let mut traffic_index = HashMap::new();
    let mut traffic_timers = BinaryHeap::new();
    for (k, car) in traffic.iter().enumerate() {
        medium.add_node(car.id(), car.position())?;
        traffic_index.insert(car.id(), k);
        traffic_timers.extend(car.poll_timeout().map(|t| Reverse((t, k))));
    }
    let mut index = HashMap::new();
    let mut pcaps = Vec::new();
    for (i, n) in nodes.iter_mut().enumerate() {
        let (id, pos) = (n.node().id(), n.node().position());
        medium.add_node(id, pos)?;
        index.insert(id, i);
        pcaps.push(if pcap {
            Some(WsmPcapWriter::new(Vec::new())?)
        } else {
            None
        });
    }
    let reach_m = v2x_link::RadioModel::new(&scenario.link, scenario.run.seed, EGO_ID, epoch)
        .context("link")?
        .max_range_m()
        + v2x_link::model::DISTANCE_EPSILON_M;
    let mut first_in_range_s = BTreeMap::new();
    let mut in_range_frames: BTreeMap<u32, u64> = BTreeMap::new();
    let channel = scenario.link.channel;
    let tx_power = scenario.link.tx_power_dbm.round().clamp(-128.0, 127.0) as i8;
    loop {
        let AnyNode::Obu(obu) = &nodes[ego] else {
            unreachable!()
        };
        if obu.is_done() {
            break;
        }
        let next = nodes
            .iter_mut()
            .filter_map(|n| n.node().poll_timeout())
            .chain(medium.poll_timeout())
            .chain(traffic_timers.peek().map(|Reverse((t, _))| *t))
            .min();
        let Some(now) = next else { break };
        while let Some(d) = medium.poll_delivery(now) {
            if let Some(&k) = traffic_index.get(&d.rx) {
                traffic[k].handle_datagram(now, &d.frame, d.rx_power_dbm);
                continue;
            }
            let i = index[&d.rx];
            nodes[i]
                .node()
                .handle_datagram(now, &d.frame, d.rx_power_dbm);
            if let (Some(w), Ok(wsm)) = (&mut pcaps[i], wsm_of(&d.frame)) {
                let meta = RadioMeta {
                    channel,
                    signal_dbm: d
                        .rx_power_dbm
                        .map_or(tx_power, |p| p.round().clamp(-128.0, 127.0) as i8),
                    source: mac(d.meta.sender),
                };
                w.write_wsm(Duration::from_micros(d.at.micros()), &meta, wsm)?;
            }
        }
        for (i, n) in nodes.iter_mut().enumerate() {
            let node = n.node();
            if node.poll_timeout().is_some_and(|t| t <= now) {
                node.handle_timeout(now);
                medium.set_position(node.id(), node.position())?;
            }
            while let Some(frame) = node.poll_transmit(now) {
                if let (Some(w), Ok(wsm)) = (&mut pcaps[i], wsm_of(&frame)) {
                    let meta = RadioMeta {
                        channel,
                        signal_dbm: tx_power,
                        source: mac(node.id()),
                    };
                    w.write_wsm(Duration::from_micros(now.micros()), &meta, wsm)?;
                }
                if i != ego {
                    let tx = v2x_link::LinkFrame::new_checked(&frame[..])?.meta();
                    let in_range = medium
                        .position(EGO_ID)
                        .is_some_and(|p| tx.position.distance_m(&p) <= reach_m);
                    if in_range {
                        *in_range_frames.entry(tx.sender.0).or_default() += 1;
                        first_in_range_s
                            .entry(tx.sender.0)
                            .or_insert_with(|| now.saturating_since(epoch).as_secs_f64());
                    }
                }
                medium.transmit(now, frame)?;
            }
        }
        while let Some(&Reverse((t, k))) = traffic_timers.peek() {
            if t > now {
                break;
            }
            traffic_timers.pop();
            let car = &mut traffic[k];
            car.handle_timeout(now);
            medium.set_position(car.id(), car.position())?;
            while let Some(frame) = car.poll_transmit(now) {
                medium.transmit(now, frame)?;
            }
            traffic_timers.extend(car.poll_timeout().map(|t| Reverse((t, k))));
        }
    }
    let mut senders = Vec::new();
    let mut result = None;
    let mut pcap_out = BTreeMap::new();
    for (n, w) in nodes.into_iter().zip(pcaps) {
        if let Some(w) = w {
            pcap_out.insert(n.name(), w.into_inner());
        }
        match n {
            AnyNode::Sender(s) => senders.push(SenderReport {
                id: s.id(),
                role: s.role(),
                stats: s.stats().clone(),
            }),
            AnyNode::Obu(o) => {
                let (metrics, activation, messages) = o.finish();
                result = Some((o.samples().to_vec(), metrics, activation, messages));
            }
        }
    }
    let (samples, metrics, activation, messages) = result.expect("the ego node exists");
    Ok(Emulation {
        samples,
        metrics,
        activation,
        messages,
        senders,
        medium: medium.stats().clone(),
        pcaps: pcap_out,
        first_in_range_s,
        in_range_frames,
        traffic: scenario.traffic.map(|_| {
            let mut total = BackgroundStats::default();
            for car in &traffic {
                total.add(car.stats());
            }
            total
        }),
    })
}
