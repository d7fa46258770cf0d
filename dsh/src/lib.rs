//! Dynamic Speed Harmonization (DSH), after Kavas-Torris and Guvenc, "Dynamic Speed
//! Harmonization" (the paper in the project's seed folder), as made precise in DESIGN.md
//! section 5.
//!
//! Contract: this crate is pure. It has no I/O, reads no clock and opens no file. Time and
//! positions go in as arguments (seconds of scenario time, metres along the road); speed
//! advisories, acceleration commands and metrics come out as values. The same code runs
//! in the in-process runner (`v2x run`), in the OBU agent and in tests.
//!
//! - [`profile`]: the three deceleration profiles (Step, Step-Sigmoid, Single-Sigmoid) and
//!   their shared recovery, evaluated on a [`profile::Plan`] (eq. 1-17).
//! - [`planner`]: the state machine that activates DSH on queue information, fuses reports,
//!   compensates their delay, re-plans and falls back to the driver when information
//!   expires.
//! - [`vehicle`] and [`driver`]: the longitudinal point-mass model with its speed
//!   controller and actuator lag, and the human driver used for the no-DSH baseline and
//!   the fallback.
//! - [`metrics`] and [`fuel`]: comfort, safety and fuel figures of a run (VT-Micro).
//! - [`follow`]: the speed commands of a vehicle a traffic simulation drives (SUMO's).
//! - [`sim`]: a deterministic closed loop on virtual time with ideal information.

pub mod driver;
pub mod follow;
pub mod fuel;
pub mod metrics;
pub mod planner;
pub mod profile;
pub mod sim;
pub mod vehicle;

pub use driver::{Driver, DriverParams};
pub use follow::{FollowStats, Follower, SpeedCommand};
pub use metrics::Metrics;
pub use planner::{Activation, DshParams, Guidance, Phase, Planner, QueueReport};
pub use profile::{Plan, Profile, ProfileParams, QueueGeometry};
pub use sim::{simulate, EgoLoop, IdealInfo, QueueTruth, Sample, SimConfig, SimResult};
pub use vehicle::{Vehicle, VehicleParams, VehicleState};

/// Standard gravity (m/s^2), for the 0.4 g hard-braking threshold.
pub const G: f64 = 9.806_65;
