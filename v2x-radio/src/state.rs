//! The state the in-memory medium ([`crate::Medium`]) shares with its
//! access layers ([`crate::access`]): the nodes, where they are (a spatial
//! grid with cells as large as the model's maximum range), their radio
//! models and delivery queues, the transmissions with deliveries pending,
//! and the counters. An access layer decides when a frame goes on air and
//! what each receiver makes of it; this schedules and hands out the
//! deliveries, the same way whichever layer decided them.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::{BuildHasherDefault, Hasher};

use bytes::Bytes;
use v2x_node::node::RxInfo;
use v2x_node::types::{GeoPos, Instant, NodeId, TxMeta};

use crate::config::ConfigError;
use crate::config::LinkConfig;
use crate::loss::{LinkDrop, LinkDrops};
use crate::model::RadioModel;
use crate::queue::{DeliveryQueue, QueueLimits};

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
    /// filled by [`crate::Medium::stats_with_channel`] (absent for other models).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channel: Option<crate::report::ChannelReport>,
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
/// [`MediumState::frames`]) and the power it arrives with; kept small, since the
/// queues move it around.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Due {
    pub(crate) tx: usize,
    pub(crate) rx_power_dbm: Option<f64>,
}

#[derive(Debug)]
pub(crate) struct Node {
    pub(crate) id: NodeId,
    pub(crate) model: RadioModel,
    pub(crate) pending: DeliveryQueue<Due>,
}

/// An entry of [`MediumState::due`]: the delivery time and the scheduling
/// order in one integer (`at << 64 | order`; orders are unique, so it alone
/// orders the entries, in one comparison), the receiver's slot and the
/// entry's order in that receiver's queue.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DueAt {
    key: u128,
    rx: u32,
    order: u64,
}

impl DueAt {
    fn at(&self) -> Instant {
        Instant((self.key >> 64) as u64)
    }
}

impl PartialEq for DueAt {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for DueAt {}
impl PartialOrd for DueAt {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for DueAt {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

/// Where a node is, and whether it listens: apart from [`Node`], so that
/// what every frame and every move reads of many nodes is a few octets each
/// (a 10,000-car road's nodes do not fit a cache; these do).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placed {
    pub(crate) position: GeoPos,
    pub(crate) cell: Cell,
    /// Frames are offered to it ([`crate::Medium::add_transmit_only`] if not).
    pub(crate) listens: bool,
}

pub(crate) type Cell = (i64, i64);

/// A map keyed by grid cells (or node ids), hashed cheaply: the medium looks
/// up nine cells per frame, and SipHash was 3 % of the 10,000-car profile.
/// Its keys are the medium's own cells and ids, not attacker input.
pub(crate) type CellMap<V> = HashMap<Cell, V, BuildHasherDefault<CellHasher>>;

/// A multiply-rotate hash of a few integers (FxHash's step).
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct CellHasher(u64);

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
pub(crate) struct InFlight {
    pub(crate) meta: TxMeta,
    pub(crate) wsm: Bytes,
    pub(crate) holders: usize,
}

/// What the medium and its access layers share: the `[link]` table, the
/// nodes with their places and radio models, the spatial grid, the
/// deliveries pending and the counters.
#[derive(Debug)]
pub(crate) struct MediumState {
    pub(crate) config: LinkConfig,
    pub(crate) seed: u64,
    pub(crate) epoch: Instant,
    pub(crate) origin: GeoPos,
    pub(crate) limits: QueueLimits,
    /// Grid cell size (m); `None` when the range is unbounded (every node is
    /// a neighbour).
    pub(crate) cell_m: Option<f64>,
    pub(crate) nodes: Vec<Node>,
    /// Each node's place, by slot.
    pub(crate) placed: Vec<Placed>,
    pub(crate) index: HashMap<NodeId, usize, BuildHasherDefault<CellHasher>>,
    pub(crate) grid: CellMap<Vec<usize>>,
    /// The same for the nodes that listen.
    pub(crate) listening: CellMap<Vec<usize>>,
    pub(crate) listeners: usize,
    /// `(due, scheduling order, receiver slot, order in the receiver's
    /// queue)` of every delivery scheduled, across receivers. An entry whose
    /// frame its receiver's queue dropped is skipped when it comes up (its
    /// order no longer heads that queue).
    pub(crate) due: BinaryHeap<Reverse<DueAt>>,
    pub(crate) order: u64,
    /// Transmissions with deliveries still pending, by slot.
    pub(crate) frames: Vec<Option<InFlight>>,
    pub(crate) free_frames: Vec<usize>,
    pub(crate) stats: MediumStats,
    /// The latest time the medium was called with.
    pub(crate) now: Instant,
    /// `(sender, receiver)` whose losses [`crate::Medium::watch_pair`] counts.
    pub(crate) watch: Option<(NodeId, NodeId)>,
    pub(crate) watched: LinkDrops,
}

impl MediumState {
    /// The state of an empty medium (its arguments: [`crate::Medium::new`]).
    pub(crate) fn new(
        config: &LinkConfig,
        seed: u64,
        epoch: Instant,
        origin: GeoPos,
        range_m: f64,
    ) -> Self {
        MediumState {
            config: config.clone(),
            seed,
            epoch,
            origin,
            limits: QueueLimits::default(),
            cell_m: (range_m.is_finite() && range_m > 0.0).then_some(range_m),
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
            now: epoch,
            watch: None,
            watched: LinkDrops::default(),
        }
    }

    /// The slot of node `id`.
    pub(crate) fn slot(&self, id: NodeId) -> Option<usize> {
        self.index.get(&id).copied()
    }

    pub(crate) fn cell_of(&self, p: &GeoPos) -> Cell {
        match self.cell_m {
            None => (0, 0),
            Some(size) => {
                let (e, n, _) = p.enu_from(&self.origin);
                ((e / size).floor() as i64, (n / size).floor() as i64)
            }
        }
    }

    /// Adds a node; its slot.
    pub(crate) fn insert_node(
        &mut self,
        id: NodeId,
        position: GeoPos,
        listens: bool,
    ) -> Result<usize, MediumError> {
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
        Ok(slot)
    }

    /// Moves a node: its slot, and its new grid cell if it changed.
    pub(crate) fn set_position(
        &mut self,
        id: NodeId,
        position: GeoPos,
    ) -> Result<(usize, Option<Cell>), MediumError> {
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
        }
        self.placed[slot].position = position;
        Ok((slot, (old != cell).then_some(cell)))
    }

    /// The slots of the nodes (of the listening nodes only, if
    /// `listening`) in the 3 x 3 grid cells around `pos` (every such node
    /// when the range is unbounded), in slot order.
    pub(crate) fn candidates(&self, pos: &GeoPos, listening: bool) -> Vec<usize> {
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

    /// A free slot of [`MediumState::frames`].
    pub(crate) fn alloc_frame(&mut self) -> usize {
        self.free_frames.pop().unwrap_or_else(|| {
            self.frames.push(None);
            self.frames.len() - 1
        })
    }

    /// Queues the delivery of frame `slot` to receiver `rx` at `at`.
    pub(crate) fn push_due(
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
        self.due.push(Reverse(DueAt {
            key: u128::from(at.micros()) << 64 | u128::from(self.order),
            rx: rx as u32,
            order: pushed.order,
        }));
    }

    /// Stores frame `slot` for its `scheduled` deliveries (or frees the
    /// slot), then releases the frames the receivers' full queues dropped.
    pub(crate) fn finish_frame(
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

    /// One receiver is done with transmission `slot`.
    pub(crate) fn release(&mut self, slot: usize) -> Option<InFlight> {
        let entry = self.frames[slot].as_mut()?;
        entry.holders -= 1;
        if entry.holders == 0 {
            self.free_frames.push(slot);
            return self.frames[slot].take();
        }
        None
    }

    /// Drops index entries whose frames their receivers' queues dropped.
    pub(crate) fn skip_dropped(&mut self) {
        while let Some(&Reverse(DueAt { rx, order, .. })) = self.due.peek() {
            let rx = rx as usize;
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
    pub(crate) fn next_due(&mut self) -> Option<Instant> {
        self.skip_dropped();
        self.due.peek().map(|Reverse(d)| d.at())
    }

    /// The next delivery due at or before `now`, in timestamp order (ties in
    /// scheduling order).
    pub(crate) fn pop_delivery(&mut self, now: Instant) -> Option<Delivered> {
        self.skip_dropped();
        let &Reverse(next) = self.due.peek()?;
        let rx = next.rx as usize;
        if next.at() > now {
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
}
