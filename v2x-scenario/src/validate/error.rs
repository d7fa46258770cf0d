//! [`ScenarioError`]: every way loading a scenario can fail, each naming the key.

use std::path::PathBuf;

use crate::overrides::SetError;
use crate::ranges::MAX_TRAFFIC_VEHICLES;

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Something is wrong inside a scenario file.
    #[error("in {}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What.
        #[source]
        source: Box<ScenarioError>,
    },
    /// The text is not TOML.
    #[error("invalid TOML")]
    Toml(#[source] toml::de::Error),
    /// A `--set` override could not be applied.
    #[error(transparent)]
    Set(#[from] SetError),
    /// The document does not fit the schema (unknown key, wrong type, missing key).
    #[error("invalid scenario")]
    Schema(#[source] toml::de::Error),
    /// A value that must be a finite number > 0.
    #[error("{key} must be a positive number, got {value}")]
    NotPositive {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// `detection = ["loops"]` without SUMO's loops to read.
    #[error(
        "rsu {0}: detection = [\"loops\"] reads SUMO's induction loops: it needs [traffic] \
         engine = \"sumo\" and traffic.loops_m"
    )]
    LoopsDetection(u32),
    /// `[uav] detection = "camera"` without SUMO's vehicles to see.
    #[error(
        "uav {0}: detection = \"camera\" sees SUMO's vehicles: it needs [traffic] engine = \"sumo\""
    )]
    CameraDetection(u32),
    /// A value that must be a finite number >= 0.
    #[error("{key} must be a non-negative number, got {value}")]
    NotNonNegative {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A speed below zero.
    #[error("{key} must not be negative, got {value}")]
    NegativeSpeed {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value that must be finite.
    #[error("{key} must be a finite number, got {value}")]
    NotFinite {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// An interval of zero.
    #[error("{key} must be positive, got 0")]
    ZeroInterval {
        /// The dotted key.
        key: &'static str,
    },
    /// The front of the queue upstream of its back.
    #[error("queue.front_m ({front_m}) must not be upstream of queue.back_m ({back_m})")]
    QueueReversed {
        /// `queue.back_m`.
        back_m: f64,
        /// `queue.front_m`.
        front_m: f64,
    },
    /// A polyline road with fewer than two points.
    #[error("road.points needs at least two points, got {0}")]
    TooFewRoadPoints(usize),
    /// Too many background cars.
    #[error("traffic.vehicles must be at most {MAX_TRAFFIC_VEHICLES}, got {0}")]
    TooManyVehicles(u32),
    /// Background-car ids past `u32::MAX`.
    #[error("traffic.id_base ({id_base}) + traffic.vehicles ({vehicles}) overflows a node id")]
    IdOverflow {
        /// `traffic.id_base`.
        id_base: u32,
        /// `traffic.vehicles`.
        vehicles: u32,
    },
    /// Two nodes (RSUs, the UAV, the ego, attackers) with the same id.
    #[error("node id {0} is used twice (rsu, uav, attacker ids and the ego's 100 must differ)")]
    DuplicateNodeId(u32),
    /// Background-car ids that include another node's.
    #[error("traffic ids {first}..{end} include node id {id}, which is taken")]
    IdTaken {
        /// First background-car id.
        first: u64,
        /// One past the last.
        end: u64,
        /// The other node's id (an RSU, the UAV or the ego vehicle).
        id: u32,
    },
    /// `[congestion]` with what it cannot work with.
    #[error("congestion.algorithm = \"j2945_1\" {0}")]
    Congestion(&'static str),
    /// A `[traffic]` key that the table's engine does not use.
    #[error("traffic.{key} applies only to traffic.engine = \"{engine}\"")]
    WrongEngine {
        /// The key, within `[traffic]`.
        key: &'static str,
        /// The engine that uses it.
        engine: &'static str,
    },
    /// A key that the bottleneck's kind needs.
    #[error("traffic.bottleneck.{key} is required for kind = \"{kind}\"")]
    MissingKey {
        /// The key, within `traffic.bottleneck`.
        key: &'static str,
        /// The kind.
        kind: &'static str,
    },
    /// A key that the bottleneck's kind does not use.
    #[error("traffic.bottleneck.{key} does not apply to kind = \"{kind}\"")]
    ExtraKey {
        /// The key, within `traffic.bottleneck`.
        key: &'static str,
        /// The kind.
        kind: &'static str,
    },
    /// A lane count that leaves no lane open, or removes none.
    #[error("traffic.bottleneck.{key} must be in [1, {max}] (fewer than traffic.lanes = {lanes}), got {value}")]
    BottleneckLanes {
        /// `lanes_after` or `lanes_closed`.
        key: &'static str,
        /// Its value.
        value: u32,
        /// traffic.lanes - 1.
        max: u32,
        /// traffic.lanes.
        lanes: u32,
    },
    /// A SUMO freeway position outside the freeway.
    #[error("{key} = {value} must lie inside the SUMO freeway [traffic.from_m, traffic.to_m] = [{from_m}, {to_m}], {margin_m} m from either end")]
    OutsideFreeway {
        /// The dotted key.
        key: String,
        /// Its value.
        value: f64,
        /// Start of the freeway.
        from_m: f64,
        /// End of the freeway.
        to_m: f64,
        /// Distance kept from its ends.
        margin_m: f64,
    },
    /// A SUMO freeway shorter than 100 m.
    #[error("traffic.to_m ({to_m}) must be at least 100 m past traffic.from_m ({from_m})")]
    FreewayTooShort {
        /// Start.
        from_m: f64,
        /// End.
        to_m: f64,
    },
    /// A SUMO step that is not a whole number of milliseconds.
    #[error("run.dt_s / traffic.sumo_step_divisor = {step_s} s must be a whole number of milliseconds (SUMO's step length)")]
    SumoStep {
        /// The SUMO step (s).
        step_s: f64,
    },
    /// `ego.engine = "sumo"` without what it needs.
    #[error("ego.engine = \"sumo\" {0}")]
    EgoSumo(String),
    /// A bad `[link]` value.
    #[error(transparent)]
    Link(#[from] v2x_radio::config::ConfigError),
    /// Values each in range that together make a run that cannot work.
    #[error("{key} = {value}: {problem}")]
    Unusable {
        /// The key to change.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why the run cannot work with it.
        problem: String,
    },
    /// A numeric field outside its physical range.
    #[error(transparent)]
    OutOfRange(#[from] crate::ranges::OutOfRange),
}
