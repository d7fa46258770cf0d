//! Scenario files, read the same way by the in-process runner (`v2x run`, `v2x sweep`),
//! the emulator binaries (`rsu-emulator`, `obu-agent`), the tests and the fuzz targets.
//!
//! - [`schema`]: the TOML schema of DESIGN.md section 5 (serde structs and their
//!   defaults). Every key is documented in `scenarios/mil.toml`, except the rarer
//!   `[link]` keys, documented on [`v2x_radio::config::LinkConfig`].
//! - [`validate`]: loading (TOML, `--set` overrides, schema, the checks serde cannot
//!   make), failing with a typed [`ScenarioError`] that names the key.
//! - [`sends`]: what a sender broadcasts (`messages = [...]`).
//! - [`overrides`]: `--set KEY=VALUE` by dotted path.
//! - [`geometry`]: the road, mapping the along-road distance `d` to WGS84 positions and
//!   back in the link's projection ([`v2x_node::GeoPos`]), precomputed once per road.
//!
//! The crate is pure (no I/O but reading the scenario file, no clock): it depends on serde, toml, thiserror, the `dsh` parameter types and
//! `v2x-radio`'s `[link]` table and `v2x-node`'s positions.

pub mod geometry;
pub mod overrides;
pub mod ranges;
pub mod schema;
pub mod security;
pub mod sends;
pub mod validate;

pub use geometry::{LatLon, RoadGeometry};
pub use overrides::{apply_set, SetError};
pub use ranges::MAX_TRAFFIC_VEHICLES;
pub use schema::{
    Bottleneck, BottleneckKind, Congestion, CongestionAlgorithm, Detection, DetectionSource,
    DshTable, Ego, EgoEngine, Gilbert, Jitter, LinkConfig, LinkModel, Outage, PairOverride, Queue,
    Road, Rsu, Run, Scenario, Traffic, TrafficEngine, TrafficReceive, Uav, UavDetection,
};
pub use security::{AttackKind, Attacker, ReceiverKind, SecurityMode, SecurityTable, VerifyPolicy};
pub use sends::{MessageKind, Sends};
pub use validate::ScenarioError;
