//! The roadside unit and the UAV-borne OBU as sans-IO nodes ([`v2x_node::Node`]).
//!
//! Both observe the scenario's queue (its ground truth, with optional
//! measurement noise) and broadcast what they see, the messages their
//! `messages = [...]` names: by default a fixed RSU sends QueueWarning and
//! SpeedHarmonization (INFLO-style advisory zones upstream of the back of
//! queue); the UAV-borne OBU flies from its start point to hover over the back
//! of queue, follows it as it moves, and sends QueueWarning as sender kind
//! `uavObu` from its own position, so its coverage moves with it. Either may
//! send the same report as a J2735 TravelerInformation instead or as well
//! (`"tim"`, PSID 0x83, with the advisory zones once a second; see
//! docs/messages.md). Both log and count the BSMs they hear, and relay what
//! V2X Hub's ImmediateForwardPlugin sends them ([`ifm`]).
//!
//! Time is Unix microseconds ([`v2x_node::Instant`]); `epoch` is the scenario's time
//! zero on that clock, so the same node runs on virtual time in process and on
//! the system clock between processes.

pub mod detect;
mod forward;
pub mod ifm;
mod messages;
mod node;
mod params;
mod schedule;
mod stats;

pub use node::{ClockStep, SenderNode};
pub use params::{Camera, Role, SenderParams};
pub use schedule::SPEED_HARMONIZATION_INTERVAL;
pub use stats::{SenderStats, MAX_TRACKED_VEHICLES};
