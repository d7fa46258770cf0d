//! The emulated DSRC link, shared by the emulators, the in-process runner,
//! tests and fuzzing.
//!
//! - [`frame`]: the link frame (emulation header + WSM), a zero-copy view
//!   with a checked constructor.
//! - [`config`]: the scenario's `[link]` table.
//! - [`medium`]: the in-memory medium on a virtual clock.
//! - [`model`]: the sans-IO, seeded radio model applied at each receiver.
//! - [`pcap`]: captures of WSMs as Wireshark expects them from a DSRC radio.
//! - [`transport`]: UDP multicast between processes, the radio model applied
//!   at each receiver (tokio + socket2, around a sans-IO core).
//! - [`types`]: time, node ids, positions.
//! - [`node`]: the sans-IO node interface the runners drive.
//! - [`wsm`]: domain message <-> link frame, and the typed drop reasons.

pub mod config;
pub mod driver;
pub mod frame;
pub mod medium;
pub mod model;
pub mod node;
pub mod pcap;
pub mod transport;
pub mod types;
pub mod wsm;

pub use config::LinkConfig;
pub use frame::{FrameError, LinkFrame, LinkFrameRepr};
pub use medium::{Delivered, Medium, MediumStats};
pub use model::{Delivery, LossReason, RadioModel};
pub use node::Node;
pub use transport::{TransportConfig, UdpTransport};
pub use types::{GeoPos, Instant, NodeId, TxMeta};
