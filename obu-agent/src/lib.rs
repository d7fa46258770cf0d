//! The ego vehicle's OBU agent as a sans-IO node ([`v2x_node::Node`]), and
//! the background cars of load scenarios.
//!
//! The agent receives WSMs, refuses with a typed
//! [`v2x_node::wsm::DropReason`] what is malformed, stale (older than its
//! validity), implausible (back of queue downstream of the front, a queue
//! faster than the speed limit, positions off the road, a sender tens of km
//! away, a timestamp in the future, a report that contradicts what its
//! sender said before) or duplicated; hands the queue reports it accepts to
//! DSH (which fuses RSU and UAV reports); runs the vehicle at the scenario's
//! control rate (100 Hz); and broadcasts its BSM at 10 Hz. DSH uses only what
//! it received: the scenario's ground truth serves the driver's own sight of
//! the queue and the scoring, nothing else.
//!
//! - [`node`]: [`ObuNode`] and its [`ObuParams`].
//! - [`validate`]: timestamp, distance and road checks of a report.
//! - [`consistency`]: reports held until their sender confirms them.
//! - [`stats`]: what was received, accepted and dropped, per sender.
//! - [`bsm`]: the BSM every car of the project sends.
//! - [`output`]: the trajectory file, `trajectory.csv`.
//! - [`background`]: constant-speed cars that broadcast BSMs.

pub mod background;
pub mod bsm;
pub mod congestion;
pub mod consistency;
pub mod node;
pub mod output;
mod recent;
pub mod stats;
pub mod validate;

pub use bsm::{car_bsm, BSM_INTERVAL};
pub use node::{ObuNode, ObuParams, EGO_ID};
pub use output::{trajectory_csv, write_trajectory};
pub use stats::{MessageStats, SenderMessages};
