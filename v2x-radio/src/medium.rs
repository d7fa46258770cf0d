//! The in-memory medium: N nodes on a virtual clock, every transmission
//! passed through each receiver's [`RadioModel`] and delivered in timestamp
//! order. It is the in-process twin of the UDP transport: nodes hand it the
//! same typed [`Transmit`]s they hand the transport, and each receiver gets
//! the same `(RxInfo, WSM)` back at delivery time, held in the same bounded
//! [`DeliveryQueue`] as the UDP receiver's (so `queue_full` means the same in
//! both). Nothing is serialized: the WSM octets are shared among receivers.
//!
//! Cost: a spatial grid with cells as large as the model's maximum range
//! means a transmission is only offered to nodes in the 3 x 3 cells around
//! the transmitter, so the work per frame grows with the neighbours in range,
//! not with N.
//!
//! `model = "channel"` makes the medium a shared 802.11p channel (issue 17,
//! [`crate::dot11p`], an [`crate::access`] layer): a transmission waits for its sender's channel
//! access, occupies the air for its airtime, and is decided at each receiver
//! when it ends, against every transmission that overlapped it there.
//!
//! A node added with [`Medium::add_transmit_only`] needs nothing from the
//! others (issue 17: background cars with no DSH and no display): no frame
//! is offered to it, so it costs nothing as a receiver; with
//! `model = "channel"` it still senses the channel (carrier sense, channel
//! busy ratio) from each frame's mean power (no fading draw, no radio model
//! state).
//!
//! Sans-IO, as the rest of the link: `transmit(now, frame)`, then
//! `poll_timeout()` for the next delivery time and `poll_delivery(now)` until
//! it returns `None`.

use v2x_node::node::Transmit;
use v2x_node::types::{GeoPos, Instant, NodeId};

use crate::access::{AccessLayer, Immediate};
use crate::config::{LinkConfig, LinkModel};
use crate::dot11p::Dot11p;
use crate::loss::LinkDrops;
use crate::model::RadioModel;
use crate::queue::QueueLimits;
use crate::state::MediumState;
pub use crate::state::{Delivered, MediumError, MediumStats};

/// The in-memory medium.
#[derive(Debug)]
pub struct Medium {
    state: MediumState,
    /// How frames go on air: [`Immediate`], or the 802.11p channel of
    /// `model = "channel"`.
    access: Box<dyn AccessLayer>,
}

impl Medium {
    /// A medium whose nodes all use `config`, seeded with `seed`, with the
    /// scenario's time zero at `epoch`. `origin` anchors the spatial grid
    /// (any point near the nodes). Each receiver holds the default
    /// [`QueueLimits`].
    pub fn new(
        config: &LinkConfig,
        seed: u64,
        epoch: Instant,
        origin: GeoPos,
    ) -> Result<Self, MediumError> {
        config.validate()?;
        let probe = RadioModel::new(config, seed, NodeId(0), epoch)?;
        let access: Box<dyn AccessLayer> = match config.model {
            LinkModel::Channel => Box::new(Dot11p::new(config, seed, epoch)),
            _ => Box::new(Immediate),
        };
        Ok(Medium {
            state: MediumState::new(config, seed, epoch, origin, probe.max_range_m()),
            access,
        })
    }

    /// Sets the bounds of the receivers' delivery queues (for nodes added
    /// from now on).
    pub fn with_queue_limits(mut self, limits: QueueLimits) -> Self {
        self.state.limits = limits;
        self
    }

    /// Adds a node at `position`.
    pub fn add_node(&mut self, id: NodeId, position: GeoPos) -> Result<(), MediumError> {
        self.insert_node(id, position, true)
    }

    /// Adds a node at `position` that transmits but is offered no frame
    /// (module docs): it is neither a receiver in [`MediumStats`] nor a
    /// `beyond_cutoff` loss.
    pub fn add_transmit_only(&mut self, id: NodeId, position: GeoPos) -> Result<(), MediumError> {
        self.insert_node(id, position, false)
    }

    fn insert_node(
        &mut self,
        id: NodeId,
        position: GeoPos,
        listens: bool,
    ) -> Result<(), MediumError> {
        let slot = self.state.insert_node(id, position, listens)?;
        self.access.add_node(slot, id, listens);
        Ok(())
    }

    /// Moves a node.
    pub fn set_position(&mut self, id: NodeId, position: GeoPos) -> Result<(), MediumError> {
        let (slot, moved) = self.state.set_position(id, position)?;
        if let Some(cell) = moved {
            self.access.moved(slot, cell);
        }
        Ok(())
    }

    /// A node's current position.
    pub fn position(&self, id: NodeId) -> Option<GeoPos> {
        self.state.slot(id).map(|s| self.state.placed[s].position)
    }

    /// Broadcasts a transmission: its sender's access layer takes it (module
    /// docs). Returns how many deliveries were scheduled at once: every
    /// delivery with the models without a shared channel, none with
    /// `model = "channel"`, whose frames are decided when their airtime
    /// ends.
    pub fn transmit(&mut self, now: Instant, tx: &Transmit) -> usize {
        self.state.now = self.state.now.max(now);
        self.state.stats.transmitted += 1;
        self.access.submit(&mut self.state, now, tx)
    }

    /// When the next delivery is due, if any.
    #[must_use]
    pub fn poll_timeout(&mut self) -> Option<Instant> {
        let due = self.state.next_due();
        let access = self.access.next_event();
        [due, access].into_iter().flatten().min()
    }

    /// The next delivery due at or before `now`, in timestamp order (ties in
    /// scheduling order).
    #[must_use]
    pub fn poll_delivery(&mut self, now: Instant) -> Option<Delivered> {
        self.state.now = self.state.now.max(now);
        self.access.advance(&mut self.state, now);
        self.state.pop_delivery(now)
    }

    /// Counts, from now on, why frames of `tx` did not reach `rx`
    /// ([`Medium::watched_drops`]; `model = "channel"` only): what
    /// `v2x link characterize --contenders` reports for its measured pair.
    pub fn watch_pair(&mut self, tx: NodeId, rx: NodeId) {
        self.state.watch = Some((tx, rx));
    }

    /// The losses of the pair [`Medium::watch_pair`] watches.
    pub fn watched_drops(&self) -> &LinkDrops {
        &self.state.watched
    }

    /// The counters so far.
    pub fn stats(&self) -> &MediumStats {
        &self.state.stats
    }

    /// The counters so far, with the access layer's report (for
    /// `model = "channel"`, each node's busy ratio and access delay up to
    /// the latest time the medium was called with).
    pub fn stats_with_channel(&self) -> MediumStats {
        let mut stats = self.state.stats.clone();
        self.access.report(&self.state, &mut stats);
        stats
    }

    /// Node `id`'s channel busy ratio at `now` over the 100 ms windows
    /// closed so far: how many, and the sum of their ratios (so a caller
    /// that last asked after `n0` windows with sum `s0` gets the mean of
    /// those since as `(s - s0) / (n - n0)`). `None` without the channel
    /// model, or for an unknown or transmit-only node.
    pub fn channel_busy_windows(&self, id: NodeId, now: Instant) -> Option<(u64, f64)> {
        self.access.busy_windows(&self.state, id, now)
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.state.nodes.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.state.nodes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::LinkDrop;
    use bytes::Bytes;
    use std::collections::BTreeMap;
    use v2x_node::types::TxMeta;

    fn frame(sender: u32, seq: u32, t: Instant, pos: GeoPos) -> Transmit {
        Transmit {
            meta: TxMeta {
                sender: NodeId(sender),
                seq,
                tx_time: t,
                position: pos,
                tx_power_dbm: 20.0,
                channel: 172,
            },
            wsm: Bytes::from(vec![seq as u8]),
        }
    }

    fn config() -> LinkConfig {
        LinkConfig {
            model: LinkModel::UnitDisk,
            range_m: 1000.0,
            latency_ms: 5.0,
            jitter_ms: 2.0,
            ..LinkConfig::default()
        }
    }

    #[test]
    fn delivers_in_range_in_timestamp_order_not_to_the_sender() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        m.add_node(NodeId(1), o).unwrap();
        m.add_node(NodeId(2), o.offset(500.0, 0.0, 0.0)).unwrap();
        m.add_node(NodeId(3), o.offset(999.0, 0.0, 0.0)).unwrap();
        m.add_node(NodeId(4), o.offset(1001.0, 0.0, 0.0)).unwrap();
        m.add_node(NodeId(5), o.offset(5000.0, 0.0, 0.0)).unwrap();
        for i in 0..20u32 {
            let t = Instant::from_millis(u64::from(i));
            assert_eq!(m.transmit(t, &frame(1, i, t, o)), 2);
        }
        let mut last = Instant::ZERO;
        let mut per_rx: BTreeMap<NodeId, Vec<u32>> = BTreeMap::new();
        while let Some(t) = m.poll_timeout() {
            let d = m.poll_delivery(t).unwrap();
            assert!(d.info.at >= last, "timestamp order");
            assert!(d.info.at >= d.info.tx_time + std::time::Duration::from_millis(5));
            last = d.info.at;
            assert_eq!(d.wsm[..], [d.info.seq as u8]);
            per_rx.entry(d.rx).or_default().push(d.info.seq);
        }
        assert_eq!(
            per_rx.keys().copied().collect::<Vec<_>>(),
            [NodeId(2), NodeId(3)]
        );
        for seqs in per_rx.values() {
            assert_eq!(
                *seqs,
                (0..20).collect::<Vec<_>>(),
                "no reordering by default"
            );
        }
        let s = m.stats();
        assert_eq!((s.transmitted, s.scheduled, s.delivered), (20, 40, 40));
        assert_eq!(
            s.dropped.by_name("out_of_range"),
            20,
            "node 4, in a neighbouring cell"
        );
        assert_eq!(
            s.dropped.get(LinkDrop::BeyondCutoff),
            20,
            "node 5, never considered"
        );
        assert_eq!(s.considered, 60);
    }

    #[test]
    fn a_transmit_only_node_gets_nothing_and_is_no_receiver_in_the_counts() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        m.add_node(NodeId(1), o).unwrap();
        m.add_transmit_only(NodeId(2), o.offset(100.0, 0.0, 0.0))
            .unwrap();
        m.add_node(NodeId(3), o.offset(200.0, 0.0, 0.0)).unwrap();
        m.add_node(NodeId(4), o.offset(5000.0, 0.0, 0.0)).unwrap();
        let t = Instant::from_millis(1);
        assert_eq!(m.transmit(t, &frame(1, 0, t, o)), 1, "to 3 only");
        let p2 = o.offset(100.0, 0.0, 0.0);
        assert_eq!(m.transmit(t, &frame(2, 0, t, p2)), 2, "to 1 and 3");
        // It moves cells and still hears nothing.
        m.set_position(NodeId(2), o.offset(4900.0, 0.0, 0.0))
            .unwrap();
        assert_eq!(
            m.transmit(t, &frame(4, 0, t, o.offset(5000.0, 0.0, 0.0))),
            0
        );
        let mut got = Vec::new();
        while let Some(t) = m.poll_timeout() {
            while let Some(d) = m.poll_delivery(t) {
                got.push((d.info.sender.0, d.rx.0));
            }
        }
        got.sort_unstable();
        assert_eq!(got, [(1, 3), (2, 1), (2, 3)]);
        let s = m.stats();
        assert_eq!(s.considered, 3);
        // Node 4 beyond the cut-off for frames 1 and 2; 1 and 3 for 4's.
        assert_eq!(s.dropped.get(LinkDrop::BeyondCutoff), 4, "{}", s.dropped);
    }

    #[test]
    fn poll_delivery_waits_for_the_time() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        m.add_node(NodeId(1), o).unwrap();
        m.add_node(NodeId(2), o).unwrap();
        m.transmit(Instant::ZERO, &frame(1, 0, Instant::ZERO, o));
        let due = m.poll_timeout().unwrap();
        assert!(due >= Instant::from_millis(5) && due <= Instant::from_millis(7));
        assert!(m.poll_delivery(Instant::from_millis(4)).is_none());
        assert!(m.poll_delivery(due).is_some());
        assert!(m.poll_timeout().is_none());
    }

    #[test]
    fn moving_nodes_change_cells() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        m.add_node(NodeId(1), o).unwrap();
        m.add_node(NodeId(2), o.offset(10_000.0, 0.0, 0.0)).unwrap();
        assert_eq!(m.transmit(Instant::ZERO, &frame(1, 0, Instant::ZERO, o)), 0);
        m.set_position(NodeId(2), o.offset(300.0, 0.0, 0.0))
            .unwrap();
        assert_eq!(m.transmit(Instant::ZERO, &frame(1, 1, Instant::ZERO, o)), 1);
        assert_eq!(
            m.set_position(NodeId(9), o),
            Err(MediumError::UnknownNode(NodeId(9)))
        );
        assert_eq!(
            m.add_node(NodeId(1), o),
            Err(MediumError::DuplicateNode(NodeId(1)))
        );
    }

    #[test]
    fn same_seed_same_outcome() {
        let run = |seed| {
            let o = GeoPos::new(40.0, -83.0);
            let cfg = LinkConfig {
                loss: 0.3,
                ..config()
            };
            let mut m = Medium::new(&cfg, seed, Instant::ZERO, o).unwrap();
            for id in 1..=5 {
                m.add_node(NodeId(id), o.offset(f64::from(id) * 100.0, 0.0, 0.0))
                    .unwrap();
            }
            let mut out = Vec::new();
            for i in 0..200u32 {
                let t = Instant::from_millis(u64::from(i) * 10);
                let sender = 1 + i % 5;
                let pos = m.position(NodeId(sender)).unwrap();
                m.transmit(t, &frame(sender, i, t, pos));
                while let Some(d) = m.poll_delivery(t) {
                    out.push((d.rx, d.info.seq, d.info.at));
                }
            }
            while let Some(t) = m.poll_timeout() {
                let d = m.poll_delivery(t).unwrap();
                out.push((d.rx, d.info.seq, d.info.at));
            }
            out
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn a_full_receiver_queue_drops_its_oldest_as_queue_full() {
        let o = GeoPos::new(40.0, -83.0);
        let slow = LinkConfig {
            latency_ms: 1000.0,
            jitter_ms: 0.0,
            ..config()
        };
        let mut m = Medium::new(&slow, 1, Instant::ZERO, o)
            .unwrap()
            .with_queue_limits(QueueLimits {
                max_frames: 4,
                max_bytes: usize::MAX,
            });
        m.add_node(NodeId(1), o).unwrap();
        m.add_node(NodeId(2), o).unwrap();
        m.add_node(NodeId(3), o).unwrap();
        for i in 0..10u32 {
            let t = Instant::from_millis(u64::from(i));
            m.transmit(t, &frame(1, i, t, o));
        }
        let mut got: BTreeMap<NodeId, Vec<u32>> = BTreeMap::new();
        while let Some(t) = m.poll_timeout() {
            let d = m.poll_delivery(t).unwrap();
            got.entry(d.rx).or_default().push(d.info.seq);
        }
        for rx in [NodeId(2), NodeId(3)] {
            assert_eq!(got[&rx], [6, 7, 8, 9], "the newest four, in order");
        }
        let s = m.stats();
        assert_eq!(s.dropped.get(LinkDrop::QueueFull), 12);
        assert_eq!(s.scheduled, 20);
        assert_eq!(
            s.delivered + s.dropped.get(LinkDrop::QueueFull),
            s.scheduled
        );
    }
}
