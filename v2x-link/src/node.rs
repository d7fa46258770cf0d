//! What every emulated node (RSU, UAV-borne OBU, ego OBU) looks like to the
//! runners: a sans-IO state machine in the manner of quinn-proto. The
//! in-process runner drives nodes on the in-memory medium and a virtual
//! clock; the tokio driver drives the same nodes on UDP multicast and the
//! system clock.

use crate::types::{GeoPos, Instant, NodeId};

/// A sans-IO node.
pub trait Node {
    /// The node's id (the sender id in its link frames).
    fn id(&self) -> NodeId;

    /// Where the node is now (the receiver position for the link model).
    fn position(&self) -> GeoPos;

    /// A link frame delivered to this node by the link (after the radio
    /// model), at `now`. Malformed input is counted, never fatal.
    fn handle_datagram(&mut self, now: Instant, frame: &[u8], rx_power_dbm: Option<f64>);

    /// The next link frame to broadcast, if any. Call until `None` after every
    /// `handle_*` call.
    #[must_use]
    fn poll_transmit(&mut self, now: Instant) -> Option<Vec<u8>>;

    /// When `handle_timeout` wants to be called next; `None` when the node
    /// has nothing more to do.
    #[must_use]
    fn poll_timeout(&self) -> Option<Instant>;

    /// Advances the node's timers to `now`.
    fn handle_timeout(&mut self, now: Instant);
}
