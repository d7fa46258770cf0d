//! The emulated radio, sans-IO: everything that decides what a receiver
//! gets and when, with time as an argument and nothing touching the OS.
//! The in-process world drives it on a virtual clock; the UDP transport
//! (`v2x-io`) applies the same models at each receiving process.
//!
//! - [`config`]: the scenario's `[link]` table: data and its validation.
//! - [`propagation`]: the link budget's closed forms (log-distance power,
//!   Nakagami shape, ranges, PDR tables, Gilbert-Elliott stationary loss).
//! - [`ofdm`]: the 802.11p OFDM PHY's numbers (rates, sensitivities, airtime).
//! - [`model`]: the seeded radio model applied at each receiver.
//! - [`loss`]: why a frame was not delivered.
//! - [`queue`]: the bounded delivery queue of the medium and the UDP
//!   receiver.
//! - [`access`]: the access-layer trait through which the medium runs a
//!   shared channel, and the immediate layer of the models without one.
//! - [`dot11p`]: the 802.11p channel (`model = "channel"`): airtime, SINR,
//!   EDCA, busy ratio; as an access layer of the medium and per receiving
//!   process.
//! - [`medium`]: the in-memory medium on a virtual clock.
//! - [`report`]: what the access layers report in `metrics.json`.
//! - [`frame`]: the link frame (emulation header + WSM), the UDP transport's
//!   wire encoding: a zero-copy view with a checked constructor.

pub mod access;
pub mod config;
pub mod dot11p;
pub mod frame;
pub mod idhash;
pub mod loss;
pub mod medium;
pub mod model;
pub mod ofdm;
pub mod propagation;
pub mod queue;
pub mod report;
mod state;

pub use config::LinkConfig;
pub use frame::{FrameError, LinkFrame, LinkFrameRepr};
pub use loss::{Delivery, LinkDrop, LinkDrops, LossReason};
pub use medium::{Delivered, Medium, MediumStats};
pub use model::RadioModel;
pub use queue::{DeliveryQueue, QueueLimits};
