//! Access layers: how the medium ([`crate::Medium`]) puts a frame on air.
//! A layer takes each transmission its sender hands over and decides, for
//! every receiver in reach, whether and when it gets it; the medium's state
//! ([`MediumState`]) then schedules and hands out those deliveries the same
//! way whichever layer decided them.
//!
//! - [`Immediate`]: the models without a shared channel (`unit-disk`,
//!   `pdr-table`, `nakagami`): a frame is decided at each receiver when it
//!   is sent, by the receiver's radio model alone.
//! - [`crate::dot11p::Dot11p`] (`model = "channel"`): IEEE 802.11p, whose
//!   frames wait for their sender's EDCA channel access, occupy the air for
//!   their airtime and are decided when it ends, against every frame that
//!   overlapped them.
//!
//! A second radio (the LTE-V2X sidelink) is another implementation of
//! [`AccessLayer`] beside these.

use std::fmt;

use v2x_node::node::Transmit;
use v2x_node::types::{Instant, NodeId};

use crate::frame::{at_wire_resolution, HEADER_LEN};
use crate::loss::{Delivery, LinkDrop};
use crate::state::{Cell, MediumState, MediumStats};

/// An access layer of the medium (module docs). Every method gets the
/// medium's state; a layer keeps only its own.
pub(crate) trait AccessLayer: fmt::Debug + Send {
    /// Node `slot` (its id `id`) joined the medium; `listens` as in
    /// [`crate::Medium::add_transmit_only`].
    fn add_node(&mut self, slot: usize, id: NodeId, listens: bool);

    /// Node `slot` moved into grid cell `cell`.
    fn moved(&mut self, slot: usize, cell: Cell);

    /// Its sender hands `tx` over at `now` (already counted as
    /// transmitted). Returns the deliveries scheduled at once.
    fn submit(&mut self, state: &mut MediumState, now: Instant, tx: &Transmit) -> usize;

    /// When the layer next has something to do, if ever.
    fn next_event(&mut self) -> Option<Instant>;

    /// Runs what is due at or before `now`.
    fn advance(&mut self, state: &mut MediumState, now: Instant);

    /// Node `id`'s channel busy ratio at `now` over the windows closed so
    /// far: how many, and the sum of their ratios. `None` where the layer
    /// measures none.
    fn busy_windows(&self, state: &MediumState, id: NodeId, now: Instant) -> Option<(u64, f64)>;

    /// Adds the layer's own report to the medium's counters.
    fn report(&self, state: &MediumState, stats: &mut MediumStats);
}

/// Receivers at least this many share a frame's decisions out among the
/// threads of the current rayon pool ([`decide_all`]), in runs of this
/// many.
pub const PARALLEL_RECEIVERS: usize = 64;

/// Each receiver's radio model's decision of `meta` (`receivers`: distinct
/// slots, ascending), in that order. A receiver's decision reads and moves
/// only its own model, so they run in parallel on the current rayon pool's
/// threads when there are enough of them, and the decisions, merged in
/// slot order, are the same whatever the threads.
pub(crate) fn decide_all(
    state: &mut MediumState,
    now: Instant,
    meta: &v2x_node::types::TxMeta,
    receivers: &[usize],
) -> Vec<Delivery> {
    let placed = &state.placed;
    let decide = |node: &mut crate::state::Node, rx: usize| {
        node.model.deliver(now, meta, &placed[rx].position)
    };
    let mut out = vec![Delivery::Drop(crate::loss::LossReason::OutOfRange); receivers.len()];
    if receivers.len() < PARALLEL_RECEIVERS || rayon::current_num_threads() < 2 {
        for (o, &rx) in out.iter_mut().zip(receivers) {
            *o = decide(&mut state.nodes[rx], rx);
        }
    } else {
        split_decide(&mut state.nodes, 0, receivers, &mut out, &decide);
    }
    out
}

/// [`decide_all`] on `nodes` (the slots from `base` on), halving the
/// receivers between two rayon tasks down to runs of
/// [`PARALLEL_RECEIVERS`].
fn split_decide<F>(
    nodes: &mut [crate::state::Node],
    base: usize,
    receivers: &[usize],
    out: &mut [Delivery],
    decide: &F,
) where
    F: Fn(&mut crate::state::Node, usize) -> Delivery + Sync,
{
    if receivers.len() <= PARALLEL_RECEIVERS {
        for (o, &rx) in out.iter_mut().zip(receivers) {
            *o = decide(&mut nodes[rx - base], rx);
        }
        return;
    }
    let mid = receivers.len() / 2;
    let split = receivers[mid] - base;
    let (left, right) = nodes.split_at_mut(split);
    let (out_left, out_right) = out.split_at_mut(mid);
    let (r_left, r_right) = receivers.split_at(mid);
    rayon::join(
        || split_decide(left, base, r_left, out_left, decide),
        || split_decide(right, base + split, r_right, out_right, decide),
    );
}

/// The layer of the models without a shared channel (module docs).
#[derive(Debug, Default)]
pub(crate) struct Immediate;

impl AccessLayer for Immediate {
    fn add_node(&mut self, _slot: usize, _id: NodeId, _listens: bool) {}

    fn moved(&mut self, _slot: usize, _cell: Cell) {}

    /// Every other listening node within the cut-off is offered the frame
    /// through its own radio model, the header taken at the resolution the
    /// UDP transport carries it ([`at_wire_resolution`]).
    fn submit(&mut self, state: &mut MediumState, now: Instant, tx: &Transmit) -> usize {
        let meta = &at_wire_resolution(&tx.meta);
        let sender_slot = state.index.get(&meta.sender).copied();
        let candidates = state.candidates(&meta.position, true);
        let others =
            state.listeners - usize::from(sender_slot.is_some_and(|s| state.placed[s].listens));
        let offered = candidates
            .iter()
            .filter(|s| Some(**s) != sender_slot)
            .count();
        state
            .stats
            .dropped
            .add_n(LinkDrop::BeyondCutoff, (others - offered) as u64);
        // The octets a receiver holds: the same measure as the UDP
        // receiver's, the link frame's length.
        let size = HEADER_LEN + tx.wsm.len();
        let slot = state.alloc_frame();
        let mut scheduled = 0;
        let mut evicted = Vec::new();
        let receivers: Vec<usize> = candidates
            .into_iter()
            .filter(|rx| Some(*rx) != sender_slot)
            .collect();
        let decisions = decide_all(state, now, meta, &receivers);
        for (rx, decision) in receivers.into_iter().zip(decisions) {
            state.stats.considered += 1;
            match decision {
                Delivery::Deliver { at, rx_power_dbm } => {
                    state.push_due(rx, slot, at, rx_power_dbm, size, &mut evicted);
                    scheduled += 1;
                }
                Delivery::Drop(reason) => state.stats.dropped.add(LinkDrop::Model(reason)),
            }
        }
        state.finish_frame(slot, *meta, tx.wsm.clone(), scheduled, evicted);
        scheduled
    }

    fn next_event(&mut self) -> Option<Instant> {
        None
    }

    fn advance(&mut self, _state: &mut MediumState, _now: Instant) {}

    fn busy_windows(&self, _: &MediumState, _: NodeId, _: Instant) -> Option<(u64, f64)> {
        None
    }

    fn report(&self, _state: &MediumState, _stats: &mut MediumStats) {}
}
