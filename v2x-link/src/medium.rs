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
//! `medium/channel.rs`): a transmission waits for its sender's channel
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

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

use bytes::Bytes;

mod channel;

use self::channel::ChannelState;
use crate::config::{ConfigError, LinkConfig, LinkModel};
use crate::frame::{at_wire_resolution, HEADER_LEN};
use crate::loss::{LinkDrop, LinkDrops};
use crate::model::{Delivery, RadioModel};
use crate::node::{RxInfo, Transmit};
use crate::queue::{DeliveryQueue, QueueLimits};
use crate::types::{GeoPos, Instant, NodeId, TxMeta};

/// A frame delivered to one node.
#[derive(Debug, Clone)]
pub struct Delivered {
    /// The receiving node.
    pub rx: NodeId,
    /// What the link tells the receiver (`info.at` is the delivery time).
    pub info: RxInfo,
    /// The WSM, shared among receivers.
    pub wsm: Bytes,
}

/// Counters of the medium.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct MediumStats {
    /// Frames transmitted.
    pub transmitted: u64,
    /// (transmission, receiver) pairs the model was asked about: the
    /// medium's cost, kept low by the spatial cut-off.
    pub considered: u64,
    /// Deliveries scheduled.
    pub scheduled: u64,
    /// Deliveries handed out by `poll_delivery`.
    pub delivered: u64,
    /// Losses by reason: the model's, `beyond_cutoff` for receivers the grid
    /// never offered the frame to, `queue_full` for scheduled deliveries a
    /// receiver's full queue dropped.
    pub dropped: LinkDrops,
    /// `model = "channel"`: each node's channel busy ratio and access delay,
    /// filled by [`Medium::stats_with_channel`] (absent for other models).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channel: Option<crate::channel::ChannelReport>,
}

/// Why the medium refused a call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MediumError {
    /// A node id used twice.
    #[error("{0} already exists")]
    DuplicateNode(NodeId),
    /// A node id never added.
    #[error("{0} is unknown")]
    UnknownNode(NodeId),
    /// A bad `[link]` table.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// A delivery waiting in a receiver's queue: which transmission (a slot of
/// [`Medium::frames`]) and the power it arrives with; kept small, since the
/// queues move it around.
#[derive(Debug, Clone, Copy)]
struct Due {
    tx: usize,
    rx_power_dbm: Option<f64>,
}

#[derive(Debug)]
struct Node {
    id: NodeId,
    model: RadioModel,
    pending: DeliveryQueue<Due>,
}

/// Where a node is, and whether it listens: apart from [`Node`], so that
/// what every frame and every move reads of many nodes is a few octets each
/// (a 10,000-car road's nodes do not fit a cache; these do).
#[derive(Debug, Clone, Copy)]
struct Placed {
    position: GeoPos,
    cell: Cell,
    /// Frames are offered to it ([`Medium::add_transmit_only`] if not).
    listens: bool,
}

type Cell = (i64, i64);

/// A map keyed by grid cells (or node ids), hashed cheaply: the medium looks
/// up nine cells per frame, and SipHash was 3 % of the 10,000-car profile.
/// Its keys are the medium's own cells and ids, not attacker input.
type CellMap<V> = HashMap<Cell, V, BuildHasherDefault<CellHasher>>;

/// A multiply-rotate hash of a few integers (FxHash's step).
#[derive(Debug, Default, Clone, Copy)]
struct CellHasher(u64);

impl CellHasher {
    fn add(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
    }

    fn write_u32(&mut self, v: u32) {
        self.add(u64::from(v));
    }

    fn write_u64(&mut self, v: u64) {
        self.add(v);
    }

    fn write_i64(&mut self, v: i64) {
        self.add(v as u64);
    }

    fn write_usize(&mut self, v: usize) {
        self.add(v as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// A transmission with deliveries pending: its header (at wire resolution),
/// its WSM, and how many receivers still hold it.
#[derive(Debug)]
struct InFlight {
    meta: TxMeta,
    wsm: Bytes,
    holders: usize,
}

/// The in-memory medium.
#[derive(Debug)]
pub struct Medium {
    config: LinkConfig,
    seed: u64,
    epoch: Instant,
    origin: GeoPos,
    limits: QueueLimits,
    /// Grid cell size (m); `None` when the range is unbounded (every node is
    /// a neighbour).
    cell_m: Option<f64>,
    nodes: Vec<Node>,
    /// Each node's place, by slot.
    placed: Vec<Placed>,
    index: HashMap<NodeId, usize, BuildHasherDefault<CellHasher>>,
    grid: CellMap<Vec<usize>>,
    /// The same for the nodes that listen.
    listening: CellMap<Vec<usize>>,
    listeners: usize,
    /// `(due, scheduling order, receiver slot, order in the receiver's
    /// queue)` of every delivery scheduled, across receivers. An entry whose
    /// frame its receiver's queue dropped is skipped when it comes up (its
    /// order no longer heads that queue).
    due: BinaryHeap<Reverse<(Instant, u64, usize, u64)>>,
    order: u64,
    /// Transmissions with deliveries still pending, by slot.
    frames: Vec<Option<InFlight>>,
    free_frames: Vec<usize>,
    stats: MediumStats,
    /// The shared channel of `model = "channel"`.
    channel: Option<ChannelState>,
    /// The latest time the medium was called with.
    now: Instant,
    /// `(sender, receiver)` whose losses [`Medium::watch_pair`] counts.
    watch: Option<(NodeId, NodeId)>,
    watched: LinkDrops,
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
        let range = probe.max_range_m();
        Ok(Medium {
            config: config.clone(),
            seed,
            epoch,
            origin,
            limits: QueueLimits::default(),
            cell_m: (range.is_finite() && range > 0.0).then_some(range),
            nodes: Vec::new(),
            placed: Vec::new(),
            index: HashMap::default(),
            grid: CellMap::default(),
            listening: CellMap::default(),
            listeners: 0,
            due: BinaryHeap::new(),
            order: 0,
            frames: Vec::new(),
            free_frames: Vec::new(),
            stats: MediumStats::default(),
            channel: (config.model == LinkModel::Channel)
                .then(|| ChannelState::new(config, seed, epoch)),
            now: epoch,
            watch: None,
            watched: LinkDrops::default(),
        })
    }

    /// Sets the bounds of the receivers' delivery queues (for nodes added
    /// from now on).
    pub fn with_queue_limits(mut self, limits: QueueLimits) -> Self {
        self.limits = limits;
        self
    }

    fn cell_of(&self, p: &GeoPos) -> Cell {
        match self.cell_m {
            None => (0, 0),
            Some(size) => {
                let (e, n, _) = p.enu_from(&self.origin);
                ((e / size).floor() as i64, (n / size).floor() as i64)
            }
        }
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
        if self.index.contains_key(&id) {
            return Err(MediumError::DuplicateNode(id));
        }
        let model = RadioModel::new(&self.config, self.seed, id, self.epoch)?;
        let cell = self.cell_of(&position);
        let slot = self.nodes.len();
        self.placed.push(Placed {
            position,
            cell,
            listens,
        });
        self.nodes.push(Node {
            id,
            model,
            pending: DeliveryQueue::new(self.limits),
        });
        self.index.insert(id, slot);
        self.grid.entry(cell).or_default().push(slot);
        if listens {
            self.listening.entry(cell).or_default().push(slot);
            self.listeners += 1;
        }
        if let Some(ch) = &mut self.channel {
            ch.add_node(id, listens);
        }
        Ok(())
    }

    /// Moves a node.
    pub fn set_position(&mut self, id: NodeId, position: GeoPos) -> Result<(), MediumError> {
        let slot = *self.index.get(&id).ok_or(MediumError::UnknownNode(id))?;
        let cell = self.cell_of(&position);
        let old = self.placed[slot].cell;
        if old != cell {
            let grids = if self.placed[slot].listens {
                [Some(&mut self.grid), Some(&mut self.listening)]
            } else {
                [Some(&mut self.grid), None]
            };
            for grid in grids.into_iter().flatten() {
                if let Some(members) = grid.get_mut(&old) {
                    members.retain(|s| *s != slot);
                }
                grid.entry(cell).or_default().push(slot);
            }
            self.placed[slot].cell = cell;
            if let Some(ch) = &mut self.channel {
                ch.moved(slot, cell);
            }
        }
        self.placed[slot].position = position;
        Ok(())
    }

    /// A node's current position.
    pub fn position(&self, id: NodeId) -> Option<GeoPos> {
        self.index.get(&id).map(|s| self.placed[*s].position)
    }

    /// The slots of the nodes (of the listening nodes only, if
    /// `listening`) in the 3 x 3 grid cells around `pos` (every such node
    /// when the range is unbounded), in slot order.
    fn candidates(&self, pos: &GeoPos, listening: bool) -> Vec<usize> {
        let (cx, cy) = self.cell_of(pos);
        let mut candidates: Vec<usize> = Vec::new();
        let grid = if listening {
            &self.listening
        } else {
            &self.grid
        };
        if self.cell_m.is_some() {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    if let Some(members) = grid.get(&(cx + dx, cy + dy)) {
                        candidates.extend_from_slice(members);
                    }
                }
            }
        } else {
            candidates
                .extend((0..self.nodes.len()).filter(|&s| !listening || self.placed[s].listens));
        }
        candidates.sort_unstable();
        candidates
    }

    /// A free slot of [`Medium::frames`].
    fn alloc_frame(&mut self) -> usize {
        self.free_frames.pop().unwrap_or_else(|| {
            self.frames.push(None);
            self.frames.len() - 1
        })
    }

    /// Queues the delivery of frame `slot` to receiver `rx` at `at`.
    fn push_due(
        &mut self,
        rx: usize,
        slot: usize,
        at: Instant,
        rx_power_dbm: Option<f64>,
        size: usize,
        evicted: &mut Vec<usize>,
    ) {
        let due = Due {
            tx: slot,
            rx_power_dbm,
        };
        let pushed = self.nodes[rx]
            .pending
            .push_evicting(at, size, due, |old| evicted.push(old.tx));
        self.order += 1;
        self.due.push(Reverse((at, self.order, rx, pushed.order)));
    }

    /// Stores frame `slot` for its `scheduled` deliveries (or frees the
    /// slot), then releases the frames the receivers' full queues dropped.
    fn finish_frame(
        &mut self,
        slot: usize,
        meta: TxMeta,
        wsm: Bytes,
        scheduled: usize,
        evicted: Vec<usize>,
    ) {
        self.stats.scheduled += scheduled as u64;
        if scheduled == 0 {
            self.free_frames.push(slot);
        } else {
            self.frames[slot] = Some(InFlight {
                meta,
                wsm,
                holders: scheduled,
            });
        }
        self.stats
            .dropped
            .add_n(LinkDrop::QueueFull, evicted.len() as u64);
        for tx in evicted {
            self.release(tx);
        }
    }

    /// Broadcasts a transmission. Every other node within the cut-off is
    /// offered it through its own radio model. Returns how many deliveries
    /// were scheduled.
    /// The header is taken at the resolution the UDP transport carries it
    /// ([`at_wire_resolution`]).
    ///
    /// With `model = "channel"` the frame goes to the sender's channel
    /// access instead (see [`crate::channel`] and the module docs): its
    /// fate at each receiver is decided when its airtime ends, and this
    /// returns 0.
    pub fn transmit(&mut self, now: Instant, tx: &Transmit) -> usize {
        self.now = self.now.max(now);
        if self.channel.is_some() {
            self.stats.transmitted += 1;
            self.channel_submit(now, tx);
            return 0;
        }
        let meta = &at_wire_resolution(&tx.meta);
        let sender_slot = self.index.get(&meta.sender).copied();
        self.stats.transmitted += 1;
        let candidates = self.candidates(&meta.position, true);
        let others =
            self.listeners - usize::from(sender_slot.is_some_and(|s| self.placed[s].listens));
        let offered = candidates
            .iter()
            .filter(|s| Some(**s) != sender_slot)
            .count();
        self.stats
            .dropped
            .add_n(LinkDrop::BeyondCutoff, (others - offered) as u64);
        // The octets a receiver holds: the same measure as the UDP
        // receiver's, the link frame's length.
        let size = HEADER_LEN + tx.wsm.len();
        let slot = self.alloc_frame();
        let mut scheduled = 0;
        let mut evicted = Vec::new();
        for rx in candidates {
            if Some(rx) == sender_slot {
                continue;
            }
            self.stats.considered += 1;
            let node = &mut self.nodes[rx];
            match node.model.deliver(now, meta, &self.placed[rx].position) {
                Delivery::Deliver { at, rx_power_dbm } => {
                    self.push_due(rx, slot, at, rx_power_dbm, size, &mut evicted);
                    scheduled += 1;
                }
                Delivery::Drop(reason) => self.stats.dropped.add(LinkDrop::Model(reason)),
            }
        }
        self.finish_frame(slot, *meta, tx.wsm.clone(), scheduled, evicted);
        scheduled
    }

    /// One receiver is done with transmission `slot`.
    fn release(&mut self, slot: usize) -> Option<InFlight> {
        let entry = self.frames[slot].as_mut()?;
        entry.holders -= 1;
        if entry.holders == 0 {
            self.free_frames.push(slot);
            return self.frames[slot].take();
        }
        None
    }

    /// Drops index entries whose frames their receivers' queues dropped.
    fn skip_dropped(&mut self) {
        while let Some(&Reverse((_, _, rx, order))) = self.due.peek() {
            if self.nodes[rx]
                .pending
                .peek()
                .is_some_and(|(_, o)| o == order)
            {
                return;
            }
            self.due.pop();
        }
    }

    /// When the next delivery is due, if any.
    #[must_use]
    pub fn poll_timeout(&mut self) -> Option<Instant> {
        self.skip_dropped();
        let due = self.due.peek().map(|Reverse((at, ..))| *at);
        let channel = self.channel_next_event();
        [due, channel].into_iter().flatten().min()
    }

    /// The next delivery due at or before `now`, in timestamp order (ties in
    /// scheduling order).
    #[must_use]
    pub fn poll_delivery(&mut self, now: Instant) -> Option<Delivered> {
        self.now = self.now.max(now);
        self.channel_advance(now);
        self.skip_dropped();
        let &Reverse((at, _, rx, _)) = self.due.peek()?;
        if at > now {
            return None;
        }
        self.due.pop();
        let node = &mut self.nodes[rx];
        let id = node.id;
        let (at, due) = node.pending.pop_due(now)?;
        self.stats.delivered += 1;
        let (info, wsm) = {
            let f = self.frames[due.tx]
                .as_ref()
                .expect("a pending delivery has its transmission");
            (RxInfo::new(&f.meta, at, due.rx_power_dbm), f.wsm.clone())
        };
        self.release(due.tx);
        Some(Delivered { rx: id, info, wsm })
    }

    /// Counts, from now on, why frames of `tx` did not reach `rx`
    /// ([`Medium::watched_drops`]; `model = "channel"` only): what
    /// `v2x link characterize --contenders` reports for its measured pair.
    pub fn watch_pair(&mut self, tx: NodeId, rx: NodeId) {
        self.watch = Some((tx, rx));
    }

    /// The losses of the pair [`Medium::watch_pair`] watches.
    pub fn watched_drops(&self) -> &LinkDrops {
        &self.watched
    }

    /// The counters so far.
    pub fn stats(&self) -> &MediumStats {
        &self.stats
    }

    /// The counters so far, with the channel's per-node report (busy ratio
    /// and access delay up to the latest time the medium was called with)
    /// for `model = "channel"`.
    pub fn stats_with_channel(&self) -> MediumStats {
        MediumStats {
            channel: self.channel_report(),
            ..self.stats.clone()
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::TxMeta;
    use std::collections::BTreeMap;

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
