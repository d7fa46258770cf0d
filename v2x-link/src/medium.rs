//! The in-memory medium: N nodes on a virtual clock, every transmission
//! passed through each receiver's [`RadioModel`] and delivered in timestamp
//! order. It is the in-process twin of the UDP transport: nodes hand it the
//! same link-frame bytes they would send on the wire, and get the same bytes
//! back at delivery time.
//!
//! Cost: a spatial grid with cells as large as the model's maximum range
//! means a transmission is only offered to nodes in the 3 x 3 cells around
//! the transmitter, so the work per frame grows with the neighbours in range,
//! not with N.
//!
//! Sans-IO, as the rest of the link: `transmit(now, frame)`, then
//! `poll_timeout()` for the next delivery time and `poll_delivery(now)` until
//! it returns `None`.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::sync::Arc;

use crate::config::{ConfigError, LinkConfig};
use crate::frame::{FrameError, LinkFrame};
use crate::model::{Delivery, RadioModel};
use crate::types::{GeoPos, Instant, NodeId, TxMeta};

/// A frame delivered to one node.
#[derive(Debug, Clone)]
pub struct Delivered {
    /// The receiving node.
    pub rx: NodeId,
    /// Delivery time.
    pub at: Instant,
    /// The transmission's header.
    pub meta: TxMeta,
    /// The whole link frame as sent (header + WSM), shared among receivers.
    pub frame: Arc<[u8]>,
    /// Modelled received power, dBm, where the model has one.
    pub rx_power_dbm: Option<f64>,
}

/// Counters of the medium.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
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
    /// Losses by [`crate::LossReason::kind`], plus `beyond_cutoff` for
    /// receivers the grid never offered the frame to.
    pub dropped: BTreeMap<&'static str, u64>,
}

/// Why the medium refused a call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MediumError {
    /// The frame is not a valid link frame.
    #[error(transparent)]
    Frame(#[from] FrameError),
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

#[derive(Debug)]
struct Node {
    id: NodeId,
    position: GeoPos,
    cell: Cell,
    model: RadioModel,
}

type Cell = (i64, i64);

/// A transmission with deliveries pending: its header, its bytes and how
/// many receivers still await it.
type InFlight = (TxMeta, Arc<[u8]>, usize);

#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Pending {
    at: Instant,
    /// Tie-break: scheduling order, so equal times deliver first-come first.
    order: u64,
    rx: usize,
    tx: usize,
}

/// The in-memory medium.
#[derive(Debug)]
pub struct Medium {
    config: LinkConfig,
    seed: u64,
    epoch: Instant,
    origin: GeoPos,
    /// Grid cell size (m); `None` when the range is unbounded (every node is
    /// a neighbour).
    cell_m: Option<f64>,
    nodes: Vec<Node>,
    index: HashMap<NodeId, usize>,
    grid: HashMap<Cell, Vec<usize>>,
    /// Transmissions with deliveries still pending, by slot.
    frames: Vec<Option<InFlight>>,
    free_frames: Vec<usize>,
    powers: HashMap<(usize, usize), f64>,
    queue: BinaryHeap<Reverse<Pending>>,
    order: u64,
    stats: MediumStats,
}

impl Medium {
    /// A medium whose nodes all use `config`, seeded with `seed`, with the
    /// scenario's time zero at `epoch`. `origin` anchors the spatial grid
    /// (any point near the nodes).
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
            cell_m: (range.is_finite() && range > 0.0).then_some(range),
            nodes: Vec::new(),
            index: HashMap::new(),
            grid: HashMap::new(),
            frames: Vec::new(),
            free_frames: Vec::new(),
            powers: HashMap::new(),
            queue: BinaryHeap::new(),
            order: 0,
            stats: MediumStats::default(),
        })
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
        if self.index.contains_key(&id) {
            return Err(MediumError::DuplicateNode(id));
        }
        let model = RadioModel::new(&self.config, self.seed, id, self.epoch)?;
        let cell = self.cell_of(&position);
        let slot = self.nodes.len();
        self.nodes.push(Node {
            id,
            position,
            cell,
            model,
        });
        self.index.insert(id, slot);
        self.grid.entry(cell).or_default().push(slot);
        Ok(())
    }

    /// Moves a node.
    pub fn set_position(&mut self, id: NodeId, position: GeoPos) -> Result<(), MediumError> {
        let slot = *self.index.get(&id).ok_or(MediumError::UnknownNode(id))?;
        let cell = self.cell_of(&position);
        let old = self.nodes[slot].cell;
        if old != cell {
            if let Some(members) = self.grid.get_mut(&old) {
                members.retain(|s| *s != slot);
            }
            self.grid.entry(cell).or_default().push(slot);
            self.nodes[slot].cell = cell;
        }
        self.nodes[slot].position = position;
        Ok(())
    }

    /// A node's current position.
    pub fn position(&self, id: NodeId) -> Option<GeoPos> {
        self.index.get(&id).map(|s| self.nodes[*s].position)
    }

    /// Broadcasts a link frame (header + WSM). Every other node within the
    /// cut-off is offered it through its own radio model. Returns how many
    /// deliveries were scheduled.
    pub fn transmit(
        &mut self,
        now: Instant,
        frame: impl Into<Arc<[u8]>>,
    ) -> Result<usize, MediumError> {
        let frame: Arc<[u8]> = frame.into();
        let meta = LinkFrame::new_checked(&frame[..])?.meta();
        let sender_slot = self.index.get(&meta.sender).copied();
        self.stats.transmitted += 1;
        let (cx, cy) = self.cell_of(&meta.position);
        let mut candidates: Vec<usize> = Vec::new();
        if self.cell_m.is_some() {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    if let Some(members) = self.grid.get(&(cx + dx, cy + dy)) {
                        candidates.extend_from_slice(members);
                    }
                }
            }
        } else {
            candidates.extend(0..self.nodes.len());
        }
        candidates.sort_unstable();
        let others = self.nodes.len() - usize::from(sender_slot.is_some());
        let offered = candidates
            .iter()
            .filter(|s| Some(**s) != sender_slot)
            .count();
        if others > offered {
            *self.stats.dropped.entry("beyond_cutoff").or_default() += (others - offered) as u64;
        }
        let slot = self.free_frames.pop().unwrap_or_else(|| {
            self.frames.push(None);
            self.frames.len() - 1
        });
        let mut scheduled = 0;
        for rx in candidates {
            if Some(rx) == sender_slot {
                continue;
            }
            self.stats.considered += 1;
            let node = &mut self.nodes[rx];
            match node.model.deliver(now, &meta, &node.position) {
                Delivery::Deliver { at, rx_power_dbm } => {
                    self.order += 1;
                    self.queue.push(Reverse(Pending {
                        at,
                        order: self.order,
                        rx,
                        tx: slot,
                    }));
                    if let Some(p) = rx_power_dbm {
                        self.powers.insert((slot, rx), p);
                    }
                    scheduled += 1;
                }
                Delivery::Drop(reason) => {
                    *self.stats.dropped.entry(reason.kind()).or_default() += 1;
                }
            }
        }
        self.stats.scheduled += scheduled as u64;
        if scheduled == 0 {
            self.free_frames.push(slot);
        } else {
            self.frames[slot] = Some((meta, frame, scheduled));
        }
        Ok(scheduled)
    }

    /// When the next delivery is due, if any.
    #[must_use]
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.queue.peek().map(|Reverse(p)| p.at)
    }

    /// The next delivery due at or before `now`, in timestamp order.
    #[must_use]
    pub fn poll_delivery(&mut self, now: Instant) -> Option<Delivered> {
        if self.queue.peek().is_none_or(|Reverse(p)| p.at > now) {
            return None;
        }
        let Reverse(p) = self.queue.pop()?;
        let entry = self.frames[p.tx]
            .as_mut()
            .expect("pending delivery has its frame");
        let meta = entry.0;
        let frame = Arc::clone(&entry.1);
        entry.2 -= 1;
        if entry.2 == 0 {
            self.frames[p.tx] = None;
            self.free_frames.push(p.tx);
        }
        self.stats.delivered += 1;
        Some(Delivered {
            rx: self.nodes[p.rx].id,
            at: p.at,
            meta,
            frame,
            rx_power_dbm: self.powers.remove(&(p.tx, p.rx)),
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> &MediumStats {
        &self.stats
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
    use crate::config::LinkModel;
    use crate::frame::LinkFrameRepr;

    fn frame(sender: u32, seq: u32, t: Instant, pos: GeoPos) -> Vec<u8> {
        let mut out = Vec::new();
        LinkFrameRepr {
            meta: TxMeta {
                sender: NodeId(sender),
                seq,
                tx_time: t,
                position: pos,
                tx_power_dbm: 20.0,
                channel: 172,
            },
        }
        .emit(&[seq as u8], &mut out);
        out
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
            assert_eq!(m.transmit(t, frame(1, i, t, o)).unwrap(), 2);
        }
        let mut last = Instant::ZERO;
        let mut per_rx: BTreeMap<NodeId, Vec<u32>> = BTreeMap::new();
        while let Some(t) = m.poll_timeout() {
            let d = m.poll_delivery(t).unwrap();
            assert!(d.at >= last, "timestamp order");
            assert!(d.at >= d.meta.tx_time + std::time::Duration::from_millis(5));
            last = d.at;
            assert_eq!(d.frame[d.frame.len() - 1], d.meta.seq as u8);
            per_rx.entry(d.rx).or_default().push(d.meta.seq);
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
            s.dropped["out_of_range"], 20,
            "node 4, in a neighbouring cell"
        );
        assert_eq!(s.dropped["beyond_cutoff"], 20, "node 5, never considered");
        assert_eq!(s.considered, 60);
    }

    #[test]
    fn poll_delivery_waits_for_the_time() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        m.add_node(NodeId(1), o).unwrap();
        m.add_node(NodeId(2), o).unwrap();
        m.transmit(Instant::ZERO, frame(1, 0, Instant::ZERO, o))
            .unwrap();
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
        assert_eq!(
            m.transmit(Instant::ZERO, frame(1, 0, Instant::ZERO, o))
                .unwrap(),
            0
        );
        m.set_position(NodeId(2), o.offset(300.0, 0.0, 0.0))
            .unwrap();
        assert_eq!(
            m.transmit(Instant::ZERO, frame(1, 1, Instant::ZERO, o))
                .unwrap(),
            1
        );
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
                m.transmit(t, frame(sender, i, t, m.position(NodeId(sender)).unwrap()))
                    .unwrap();
                while let Some(d) = m.poll_delivery(t) {
                    out.push((d.rx, d.meta.seq, d.at));
                }
            }
            while let Some(t) = m.poll_timeout() {
                let d = m.poll_delivery(t).unwrap();
                out.push((d.rx, d.meta.seq, d.at));
            }
            out
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn malformed_frames_are_rejected() {
        let o = GeoPos::new(40.0, -83.0);
        let mut m = Medium::new(&config(), 1, Instant::ZERO, o).unwrap();
        assert!(matches!(
            m.transmit(Instant::ZERO, vec![1u8, 2, 3]),
            Err(MediumError::Frame(FrameError::Truncated { len: 3 }))
        ));
    }
}
