//! What a run reports: the [`Emulation`], gathered from the world's nodes
//! when it ends, and the frames each sender sent while the ego was within
//! range ([`InRange`]).

use std::collections::BTreeMap;

use dsh::{Metrics, Sample};
use obu_agent::background::BackgroundStats;
use obu_agent::{MessageStats, EGO_ID};
use v2x_io::pcap::PcapTap;
use v2x_node::{GeoPos, Instant, Node, Transmit};
use v2x_radio::medium::MediumError;
use v2x_radio::{MediumStats, RadioModel};
use v2x_scenario::Scenario;

use super::error::WorldError;
use super::node::AnyNode;
use super::sumo::SumoSummary;
use crate::attacker::AttackerReport;
use crate::keys::KeyReport;
use crate::report::SenderReport;
use crate::traffic::{TrafficEgo, TrafficReport};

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
    /// Where the signing keys came from (`None`: unsecured).
    pub keys: Option<KeyReport>,
}

/// Per sender, the frames it transmitted while the ego stood within the
/// radio model's maximum range ([`Emulation::first_in_range_s`],
/// [`Emulation::in_range_frames`]).
#[derive(Debug)]
pub(super) struct InRange {
    epoch: Instant,
    reach_m: f64,
    first_in_range_s: BTreeMap<u32, f64>,
    in_range_frames: BTreeMap<u32, u64>,
}

impl InRange {
    /// For `scenario`'s radio model, scenario time zero at `epoch`.
    pub(super) fn new(scenario: &Scenario, epoch: Instant) -> Result<Self, WorldError> {
        let reach_m = RadioModel::new(&scenario.link, scenario.run.seed, EGO_ID, epoch)
            .map_err(MediumError::from)?
            .max_range_m()
            + v2x_radio::model::DISTANCE_EPSILON_M;
        Ok(InRange {
            epoch,
            reach_m,
            first_in_range_s: BTreeMap::new(),
            in_range_frames: BTreeMap::new(),
        })
    }

    /// Counts `tx`, sent at `now`, if the ego (at `ego`) was within range.
    pub(super) fn note(&mut self, now: Instant, ego: Option<GeoPos>, tx: &Transmit) {
        let in_range = ego.is_some_and(|p| tx.meta.position.distance_m(&p) <= self.reach_m);
        if in_range {
            let sender = tx.meta.sender.0;
            *self.in_range_frames.entry(sender).or_default() += 1;
            let epoch = self.epoch;
            self.first_in_range_s
                .entry(sender)
                .or_insert_with(|| now.saturating_since(epoch).as_secs_f64());
        }
    }
}

/// What the world hands over when the run ends, besides its nodes.
#[derive(Debug)]
pub(super) struct Ending {
    pub(super) medium: MediumStats,
    pub(super) in_range: InRange,
    pub(super) traffic: Option<BackgroundStats>,
    /// The SUMO co-simulation's summary and traffic report (its `ego`
    /// filled in here, from the agent).
    pub(super) sumo: Option<(SumoSummary, TrafficReport)>,
    pub(super) keys: Option<KeyReport>,
}

impl Emulation {
    /// The outcome of the run of `nodes`, with their `taps` (one a node).
    pub(super) fn gather(
        nodes: Vec<AnyNode>,
        taps: Vec<Option<PcapTap<Vec<u8>>>>,
        end: Ending,
    ) -> Self {
        let mut senders = Vec::new();
        let mut attackers = Vec::new();
        let mut result = None;
        let mut pcaps = BTreeMap::new();
        let mut ego_sumo = None;
        for (n, tap) in nodes.into_iter().zip(taps) {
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
        let (sumo, traffic_report) = end
            .sumo
            .map(|(summary, report)| {
                let report = TrafficReport {
                    ego: ego_sumo,
                    ..report
                };
                (summary, report)
            })
            .unzip();
        Emulation {
            samples,
            metrics,
            activation,
            messages,
            senders,
            attackers,
            medium: end.medium,
            pcaps,
            first_in_range_s: end.in_range.first_in_range_s,
            in_range_frames: end.in_range.in_range_frames,
            traffic: end.traffic,
            sumo,
            traffic_report,
            keys: end.keys,
        }
    }
}
