//! The typed node API: what every V2X node (RSU, UAV-borne OBU, ego OBU
//! agent, background car) and every runner (the in-process world, the tokio
//! driver on UDP) share, without the radio and without sockets.
//!
//! - [`node`]: the sans-IO node interface the runners drive, with its typed
//!   [`Transmit`] and [`RxInfo`].
//! - [`types`]: time, node ids, positions, the transmission header.
//! - [`wsm`]: domain message <-> WSM, and the nodes' typed drop reasons.
//! - [`security`]: IEEE 1609.2 signing and verification on a node, and
//!   the receive queue that keeps a verification flood off its clock.
//! - [`receive`]: a node's secure receive path, queued or inline.
//! - [`counts`]: counters keyed by typed reasons, the one percentile
//!   definition.

pub mod counts;
pub mod node;
pub mod receive;
pub mod security;
pub mod types;
pub mod wsm;

pub use counts::{CounterKey, Counts};
pub use node::{Node, RxInfo, Transmit};
pub use types::{GeoPos, Instant, NodeId, TxMeta};
