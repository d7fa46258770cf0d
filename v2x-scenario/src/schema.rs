//! The scenario schema (DESIGN.md section 5): the serde structs of a scenario file,
//! their defaults, and the parameter sets the runners derive from them. Every key is
//! documented in `scenarios/mil.toml`, except the rarer `[link]` keys (pair overrides,
//! path loss, reordering), documented on [`v2x_radio::config::LinkConfig`]. Checks that
//! serde cannot make are in [`crate::validate`].

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;

use crate::geometry::{LatLon, RoadGeometry};
use crate::security::{Attacker, SecurityTable};
use crate::sends::Sends;

/// The `[link]` table and its parts are the link crate's, so that every tool reads it
/// the same way.
pub use v2x_radio::config::{Gilbert, Jitter, LinkConfig, LinkModel, Outage, PairOverride};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name; `v2x run` writes to `out/<name>/` by default.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The road.
    pub road: Road,
    /// The ego vehicle at t = 0.
    pub ego: Ego,
    /// The real queue (ground truth).
    pub queue: Queue,
    /// Roadside units.
    #[serde(default)]
    pub rsu: Vec<Rsu>,
    /// The UAV-borne OBU, if any.
    #[serde(default)]
    pub uav: Option<Uav>,
    /// Background traffic: vehicles that drive the road at constant speed
    /// and broadcast BSMs; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traffic: Option<Traffic>,
    /// The emulated DSRC link (DESIGN.md section 4); `model = "ideal"` bypasses it for
    /// the `[info]` source.
    #[serde(default)]
    pub link: LinkConfig,
    /// The ideal information source, used only with `link.model = "ideal"`.
    #[serde(default)]
    pub info: dsh::IdealInfo,
    /// DSH.
    #[serde(default)]
    pub dsh: DshTable,
    /// Vehicle model.
    #[serde(default)]
    pub vehicle: dsh::VehicleParams,
    /// Driver model.
    #[serde(default)]
    pub driver: dsh::DriverParams,
    /// Run control.
    #[serde(default)]
    pub run: Run,
    /// IEEE 1609.2: signed (default) or unsecured, the PKI, the receivers'
    /// generationTime window.
    #[serde(default)]
    pub security: SecurityTable,
    /// Attackers on the road (default none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attacker: Vec<Attacker>,
    /// Congestion control of the `[traffic]` cars' BSMs (default off).
    #[serde(default, skip_serializing_if = "Congestion::is_off")]
    pub congestion: Congestion,
}

/// `[congestion]`: how the `[traffic]` cars adapt their BSMs to the
/// channel load.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Congestion {
    /// The algorithm.
    pub algorithm: CongestionAlgorithm,
}

impl Congestion {
    fn is_off(&self) -> bool {
        self.algorithm == CongestionAlgorithm::Off
    }
}

/// A congestion-control algorithm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CongestionAlgorithm {
    /// Every car sends at `traffic.tx_interval_ms` with `link.tx_power_dbm`.
    #[default]
    #[serde(rename = "off")]
    Off,
    /// SAE J2945/1 (2016) section 6.3.8: inter-transmit time from the
    /// vehicle density, radiated power from the channel busy percentage
    /// (`obu_agent::congestion`).
    #[serde(rename = "j2945_1")]
    J2945_1,
}

/// The road: a straight line from `origin` along `heading_deg`, or a polyline `points`.
///
/// Its geometry ([`RoadGeometry`]) is built from these fields once, on first use (loading
/// a scenario does it), and kept: change `origin`, `heading_deg` or `points` only on a
/// road not used yet, or build a new one ([`Road::straight`], [`Road::polyline`]).
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Road {
    /// Where `d = 0` is, for a straight road.
    #[serde(default = "default_origin")]
    pub origin: LatLon,
    /// Direction of travel (degrees clockwise from north), for a straight road.
    #[serde(default = "default_heading")]
    pub heading_deg: f64,
    /// A polyline `[[lat, lon], ...]` (degrees) in the direction of travel; when given it
    /// replaces origin and heading, and `d = 0` is its first point.
    #[serde(default)]
    pub points: Option<Vec<[f64; 2]>>,
    /// Speed limit (m/s).
    pub speed_limit_mps: f64,
    /// Built from the fields above on first use.
    #[serde(skip)]
    geometry: OnceLock<RoadGeometry>,
}

fn default_origin() -> LatLon {
    LatLon {
        lat: 40.0,
        lon: -83.0,
    }
}

fn default_heading() -> f64 {
    90.0
}

impl Road {
    /// A straight road from `origin` along `heading_deg` (degrees clockwise from north).
    pub fn straight(origin: LatLon, heading_deg: f64, speed_limit_mps: f64) -> Self {
        Road {
            origin,
            heading_deg,
            points: None,
            speed_limit_mps,
            geometry: OnceLock::new(),
        }
    }

    /// A polyline road `[[lat, lon], ...]` (degrees), `d = 0` at its first point.
    pub fn polyline(points: Vec<[f64; 2]>, speed_limit_mps: f64) -> Self {
        Road {
            points: Some(points),
            ..Road::straight(default_origin(), default_heading(), speed_limit_mps)
        }
    }

    /// The road's geometry, built on the first call.
    pub fn geometry(&self) -> &RoadGeometry {
        self.geometry.get_or_init(|| match &self.points {
            Some(points) => RoadGeometry::polyline(points, self.origin, self.heading_deg),
            None => RoadGeometry::straight(self.origin, self.heading_deg),
        })
    }

    /// The WGS84 position at along-road distance `d_m`. Beyond the ends the road is
    /// extended along its first or last segment.
    pub fn position_at(&self, d_m: f64) -> LatLon {
        self.geometry().position_at(d_m)
    }

    /// The along-road distance of the point of the road nearest to `p`.
    pub fn along(&self, p: LatLon) -> f64 {
        self.geometry().along(p)
    }
}

/// Equal when the fields are: the geometry follows from them.
impl PartialEq for Road {
    fn eq(&self, other: &Self) -> bool {
        self.origin == other.origin
            && self.heading_deg == other.heading_deg
            && self.points == other.points
            && self.speed_limit_mps == other.speed_limit_mps
    }
}

impl fmt::Debug for Road {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Road")
            .field("origin", &self.origin)
            .field("heading_deg", &self.heading_deg)
            .field("points", &self.points)
            .field("speed_limit_mps", &self.speed_limit_mps)
            .finish_non_exhaustive()
    }
}

/// The ego vehicle at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ego {
    /// Along-road position (m).
    #[serde(default)]
    pub start_m: f64,
    /// Speed (m/s); also the driver's set speed, capped at the limit.
    pub speed_mps: f64,
    /// What drives it: the project's vehicle and driver models
    /// (`"model"`, the default), or SUMO (`"sumo"`, issue 18: one of the
    /// co-simulation's vehicles, departing at `start_m` and `speed_mps`
    /// at t = 0, driven by SUMO's car-following and the DSH advisory
    /// through `setSpeed`, scored against SUMO's queue; needs `[traffic]
    /// engine = "sumo"`).
    #[serde(default, skip_serializing_if = "EgoEngine::is_model")]
    pub engine: EgoEngine,
}

/// What drives the ego vehicle (`ego.engine`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EgoEngine {
    /// [`dsh::Vehicle`] and [`dsh::Driver`].
    #[default]
    Model,
    /// One of SUMO's vehicles.
    Sumo,
}

impl EgoEngine {
    fn is_model(&self) -> bool {
        *self == EgoEngine::Model
    }
}

/// The real queue; positions along the road at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Queue {
    /// Back of queue, BOQ (m).
    pub back_m: f64,
    /// Front of queue, FOQ (m).
    pub front_m: f64,
    /// Speed in the queue (m/s).
    pub speed_mps: f64,
    /// Rate at which the BOQ moves upstream (m/s).
    #[serde(default)]
    pub growth_mps: f64,
}

/// A roadside unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rsu {
    /// Node id (also the TemporaryID).
    pub id: u32,
    /// Along-road position (m).
    pub position_m: f64,
    /// Interval between QueueWarning broadcasts (ms).
    #[serde(default = "default_tx_interval")]
    pub tx_interval_ms: u64,
    /// Validity the RSU puts in its messages (s).
    #[serde(default = "default_validity")]
    pub validity_s: f64,
    /// Standard deviation of its BOQ/FOQ measurement noise (m).
    #[serde(default)]
    pub noise_m: f64,
    /// What it broadcasts (default QueueWarning and SpeedHarmonization).
    #[serde(
        default = "Sends::rsu_default",
        skip_serializing_if = "Sends::is_rsu_default"
    )]
    pub messages: Sends,
    /// Where its queue reports come from (issue 18): empty (the default) for
    /// the scenario's scripted `[queue]`, `["bsm"]` for its own detection
    /// from the BSMs it hears (`rsu_emulator::detect`).
    #[serde(default, skip_serializing_if = "Detection::is_scripted")]
    pub detection: Detection,
    /// With `detection`: below this speed a heard vehicle is queued (m/s).
    #[serde(
        default = "default_queue_speed_threshold",
        skip_serializing_if = "is_default_queue_speed_threshold"
    )]
    pub queue_speed_threshold_mps: f64,
}

fn default_queue_speed_threshold() -> f64 {
    10.0
}

fn is_default_queue_speed_threshold(v: &f64) -> bool {
    *v == default_queue_speed_threshold()
}

/// One source of an RSU's queue detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionSource {
    /// The BSMs it hears.
    Bsm,
    /// SUMO's induction loops read through TraCI (not implemented yet:
    /// rejected by validation).
    Loops,
}

/// An RSU's detection sources; written as a list (`[]`, `["bsm"]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "Vec<DetectionSource>", into = "Vec<DetectionSource>")]
pub struct Detection {
    /// From BSMs.
    pub bsm: bool,
    /// From induction loops.
    pub loops: bool,
}

impl Detection {
    /// Whether the RSU reports the scripted `[queue]` (no source).
    pub fn is_scripted(&self) -> bool {
        !self.bsm && !self.loops
    }
}

impl From<Vec<DetectionSource>> for Detection {
    fn from(v: Vec<DetectionSource>) -> Self {
        Detection {
            bsm: v.contains(&DetectionSource::Bsm),
            loops: v.contains(&DetectionSource::Loops),
        }
    }
}

impl From<Detection> for Vec<DetectionSource> {
    fn from(d: Detection) -> Self {
        let mut v = Vec::new();
        if d.bsm {
            v.push(DetectionSource::Bsm);
        }
        if d.loops {
            v.push(DetectionSource::Loops);
        }
        v
    }
}

fn default_tx_interval() -> u64 {
    100
}

fn default_validity() -> f64 {
    2.0
}

/// The UAV-borne OBU, which flies to and hovers over the BOQ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uav {
    /// Node id.
    pub id: u32,
    /// Hover altitude (m).
    #[serde(default = "default_altitude")]
    pub altitude_m: f64,
    /// Cruise speed (m/s).
    #[serde(default = "default_uav_speed")]
    pub speed_mps: f64,
    /// Hover offset from the BOQ along the road (m, positive downstream).
    #[serde(default)]
    pub offset_m: f64,
    /// Where it starts along the road (m); default: already over the BOQ.
    #[serde(default)]
    pub start_m: Option<f64>,
    /// Interval between QueueWarning broadcasts (ms).
    #[serde(default = "default_tx_interval")]
    pub tx_interval_ms: u64,
    /// Validity it puts in its messages (s).
    #[serde(default = "default_validity")]
    pub validity_s: f64,
    /// Standard deviation of its BOQ/FOQ measurement noise (m).
    #[serde(default)]
    pub noise_m: f64,
    /// What it broadcasts (default QueueWarning).
    #[serde(
        default = "Sends::uav_default",
        skip_serializing_if = "Sends::is_uav_default"
    )]
    pub messages: Sends,
    /// How it knows the queue: `"scripted"` (the `[queue]`, default) or
    /// `"camera"`: the vehicles SUMO has within its camera's footprint
    /// (needs `[traffic] engine = "sumo"`), each with a position and speed
    /// error, into a queue detector; it then flies to hover over the back
    /// of queue it detects.
    #[serde(default, skip_serializing_if = "UavDetection::is_scripted")]
    pub detection: UavDetection,
    /// The camera's field of view along the road (degrees, looking
    /// straight down): the footprint is `2 altitude tan(fov / 2)` long.
    #[serde(
        default = "default_camera_fov",
        skip_serializing_if = "is_default_camera_fov"
    )]
    pub camera_fov_deg: f64,
    /// Standard deviation of the camera's along-road position of a vehicle (m).
    #[serde(
        default = "default_camera_position_error",
        skip_serializing_if = "is_default_camera_position_error"
    )]
    pub camera_position_error_m: f64,
    /// Standard deviation of the camera's speed of a vehicle (m/s).
    #[serde(
        default = "default_camera_speed_error",
        skip_serializing_if = "is_default_camera_speed_error"
    )]
    pub camera_speed_error_mps: f64,
    /// Speed below which the camera's detector counts a vehicle queued (m/s).
    #[serde(
        default = "default_queue_speed_threshold",
        skip_serializing_if = "is_default_queue_speed_threshold"
    )]
    pub queue_speed_threshold_mps: f64,
}

/// How the UAV-borne OBU knows the queue.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UavDetection {
    /// The scenario's `[queue]`.
    #[default]
    Scripted,
    /// SUMO's vehicles within its camera footprint.
    Camera,
}

impl UavDetection {
    /// Whether it reports the scripted `[queue]`.
    pub fn is_scripted(&self) -> bool {
        *self == UavDetection::Scripted
    }
}

/// A camera of 84 degrees (a common UAV camera's horizontal field of
/// view): 180 m of road at 100 m altitude.
fn default_camera_fov() -> f64 {
    84.0
}

fn is_default_camera_fov(v: &f64) -> bool {
    *v == default_camera_fov()
}

fn default_camera_position_error() -> f64 {
    1.0
}

fn is_default_camera_position_error(v: &f64) -> bool {
    *v == default_camera_position_error()
}

fn default_camera_speed_error() -> f64 {
    0.5
}

fn is_default_camera_speed_error(v: &f64) -> bool {
    *v == default_camera_speed_error()
}

impl Uav {
    /// Half the camera footprint's length along the road (m).
    pub fn camera_half_footprint_m(&self) -> f64 {
        self.altitude_m * (self.camera_fov_deg.to_radians() / 2.0).tan()
    }
}

fn default_altitude() -> f64 {
    100.0
}

fn default_uav_speed() -> f64 {
    15.0
}

/// The `[traffic]` table: background vehicles.
///
/// With `engine = "platoon"` (the default) each is a constant-speed car
/// broadcasting BSMs (SAE J2945/1: 10 Hz), for load and scale runs. Car `k`
/// (0-based) has node id `id_base + k` and starts at
/// `start_m - k * spacing_m` along the road, so they form a platoon led by
/// car 0. They take part in the link like any node; they run no DSH.
///
/// With `engine = "sumo"` the traffic comes from SUMO (issue 18,
/// `v2x-traci`): a straight freeway of `lanes` lanes from `from_m` to
/// `to_m` along the road, fed with `demand_veh_per_h`, with an optional
/// `bottleneck` where a queue forms by itself; SUMO steps in lockstep with
/// the run's clock (`sumo_step_divisor` SUMO steps per `run.dt_s`) with
/// `run.seed` as its seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Traffic {
    /// Where the vehicles come from.
    #[serde(skip_serializing_if = "TrafficEngine::is_platoon")]
    pub engine: TrafficEngine,
    /// How many cars (platoon).
    pub vehicles: u32,
    /// Gap between consecutive cars along the road (m) (platoon).
    pub spacing_m: f64,
    /// Their constant speed (m/s) (platoon).
    pub speed_mps: f64,
    /// Along-road position of the leading car at t = 0 (m) (platoon).
    pub start_m: f64,
    /// Node id (and TemporaryID) of the leading car; the others count up.
    pub id_base: u32,
    /// BSM period (ms).
    pub tx_interval_ms: u64,
    /// What the cars do with what they hear.
    #[serde(skip_serializing_if = "TrafficReceive::is_decode")]
    pub receive: TrafficReceive,
    /// Each BSM goes out this much (ms) before or after its period's end,
    /// uniformly at random (seeded per car), so the cars' phases drift as
    /// real OBUs' do; 0 (default) keeps them on a fixed grid.
    #[serde(skip_serializing_if = "is_zero")]
    pub tx_jitter_ms: f64,
    /// SUMO: lanes of the freeway upstream of the bottleneck.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lanes: Option<u32>,
    /// SUMO: vehicles per hour entering at `from_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demand_veh_per_h: Option<f64>,
    /// SUMO: where the freeway starts along the road (m); default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from_m: Option<f64>,
    /// SUMO: where it ends (m); default the end of the scored section
    /// (`run.end_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub to_m: Option<f64>,
    /// SUMO: the bottleneck, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bottleneck: Option<Bottleneck>,
    /// SUMO: SUMO steps per scenario step (SUMO's step length is
    /// `run.dt_s / sumo_step_divisor`, a whole number of milliseconds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sumo_step_divisor: Option<u32>,
    /// SUMO: induction loops (one per lane) at these along-road positions (m).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub loops_m: Vec<f64>,
    /// SUMO: the share of SUMO's vehicles that are connected (broadcast
    /// BSMs through the emulated link), [0, 1]; default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub penetration: Option<f64>,
    /// SUMO: the share of the connected vehicles that run DSH, [0, 1];
    /// default 0. Each hears the RSU's and the UAV's queue messages, plans
    /// with the ego's profile and parameters, and follows the advisory
    /// through TraCI's `setSpeed` (back to SUMO's car-following when no
    /// plan holds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dsh_share: Option<f64>,
    /// SUMO: the fixed upstream point of `metrics.json`'s `traffic` section
    /// (when SUMO's back of queue first reaches it); default 500 m upstream
    /// of the bottleneck (or of `to_m` without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boq_reference_m: Option<f64>,
    /// SUMO: seconds SUMO runs before the scenario's t = 0 (rounded to
    /// whole steps), so that the queue has formed when the run starts;
    /// default 0. Scenario times (`bottleneck.start_s`, the ego's departure)
    /// stay on the scenario's clock.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warmup_s: Option<f64>,
}

/// What `[traffic]`'s cars do with the frames around them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrafficReceive {
    /// Every frame the link delivers is decoded and counted, as a real OBU
    /// would (the cost grows with the square of the cars in range).
    #[default]
    Decode,
    /// The cars need nothing from others (no DSH, no display): the link
    /// delivers them nothing and they decode nothing. They still transmit
    /// and, on `link.model = "channel"`, still sense the channel (their
    /// carrier sense, collisions and channel busy ratio are unchanged).
    /// SUMO vehicles that run DSH (`dsh_share`) still receive and decode.
    None,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl TrafficReceive {
    fn is_decode(&self) -> bool {
        *self == TrafficReceive::Decode
    }
}

/// Where `[traffic]`'s vehicles come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrafficEngine {
    /// The constant-speed platoon.
    #[default]
    Platoon,
    /// SUMO, over TraCI.
    Sumo,
}

impl TrafficEngine {
    fn is_platoon(&self) -> bool {
        *self == TrafficEngine::Platoon
    }
}

/// A SUMO freeway's bottleneck, where the queue forms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bottleneck {
    /// Lane drop (fewer lanes from `position_m` on) or incident (lanes
    /// closed over `length_m` from `position_m`, from `start_s` on).
    pub kind: BottleneckKind,
    /// Along-road position (m).
    pub position_m: f64,
    /// Lane drop: lanes downstream of `position_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanes_after: Option<u32>,
    /// Incident: lanes closed (the rightmost ones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanes_closed: Option<u32>,
    /// Incident: length of the closed stretch (m); default 100.
    #[serde(default = "default_incident_length")]
    pub length_m: f64,
    /// Incident: scenario time the lanes close (s); default 0.
    #[serde(default)]
    pub start_s: f64,
}

fn default_incident_length() -> f64 {
    100.0
}

/// The kind of a [`Bottleneck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BottleneckKind {
    /// An edge with fewer lanes after the position.
    LaneDrop,
    /// Lanes closed through TraCI at a time.
    Incident,
}

impl Traffic {
    /// The SUMO freeway's lanes (default 3).
    pub fn lanes(&self) -> u32 {
        self.lanes.unwrap_or(3)
    }

    /// The SUMO demand (veh/h, default 3600).
    pub fn demand_veh_per_h(&self) -> f64 {
        self.demand_veh_per_h.unwrap_or(3600.0)
    }

    /// The share of SUMO vehicles that broadcast BSMs (default 1).
    pub fn penetration(&self) -> f64 {
        self.penetration.unwrap_or(1.0)
    }

    /// The share of connected SUMO vehicles that run DSH (default 0).
    pub fn dsh_share(&self) -> f64 {
        self.dsh_share.unwrap_or(0.0)
    }

    /// SUMO's warm-up before t = 0 (s, default 0).
    pub fn warmup_s(&self) -> f64 {
        self.warmup_s.unwrap_or(0.0)
    }

    /// SUMO steps per scenario step (default 1).
    pub fn sumo_step_divisor(&self) -> u32 {
        self.sumo_step_divisor.unwrap_or(1)
    }
}

impl Default for Traffic {
    fn default() -> Self {
        Traffic {
            engine: TrafficEngine::Platoon,
            vehicles: 0,
            spacing_m: 10.0,
            speed_mps: 20.0,
            start_m: 0.0,
            id_base: 1000,
            tx_interval_ms: 100,
            receive: TrafficReceive::Decode,
            tx_jitter_ms: 0.0,
            lanes: None,
            demand_veh_per_h: None,
            from_m: None,
            to_m: None,
            bottleneck: None,
            sumo_step_divisor: None,
            loops_m: Vec::new(),
            penetration: None,
            dsh_share: None,
            boq_reference_m: None,
            warmup_s: None,
        }
    }
}

impl Scenario {
    /// The SUMO freeway's extent along the road `(from_m, to_m)`.
    pub fn sumo_extent(&self) -> Option<(f64, f64)> {
        let t = self.traffic.as_ref()?;
        (t.engine == TrafficEngine::Sumo).then(|| {
            (
                t.from_m.unwrap_or(0.0),
                t.to_m.unwrap_or_else(|| self.end_m()),
            )
        })
    }
}

/// The `[dsh]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DshTable {
    /// Profile when `--profile` is not given.
    pub profile: dsh::Profile,
    /// Activation range `R` (m), eq. 1.
    pub activation_range_m: f64,
    /// Step size `delta` (m/s per segment), eq. 3-9.
    pub step_dv_mps: f64,
    /// Step-Sigmoid steepness `k_s` (1/m), eq. 10-13.
    pub step_sigmoid_k_per_m: f64,
    /// Single-Sigmoid steepness `k` (1/m) at `single_sigmoid_ref_length_m`, eq. 14-17.
    pub single_sigmoid_k_per_m: f64,
    /// Approach length (m) at which `single_sigmoid_k_per_m` applies.
    pub single_sigmoid_ref_length_m: f64,
    /// Re-plan threshold on BOQ/FOQ moves (m).
    pub replan_position_m: f64,
    /// Re-plan threshold on queue-speed changes (m/s).
    pub replan_speed_mps: f64,
    /// Delay compensation on or off.
    pub delay_compensation: bool,
    /// Fusion window (s).
    pub fusion_window_s: f64,
    /// Longest validity a report is believed for (s).
    pub max_validity_s: f64,
    /// Reports (per sender and queue) the planner holds at most.
    pub max_reports: usize,
}

impl Default for DshTable {
    fn default() -> Self {
        let p = dsh::DshParams::default();
        Self {
            profile: dsh::Profile::SingleSigmoid,
            activation_range_m: p.activation_range_m,
            step_dv_mps: p.profile.step_dv_mps,
            step_sigmoid_k_per_m: p.profile.step_sigmoid_k_per_m,
            single_sigmoid_k_per_m: p.profile.single_sigmoid_k_per_m,
            single_sigmoid_ref_length_m: p.profile.single_sigmoid_ref_length_m,
            replan_position_m: p.replan_position_m,
            replan_speed_mps: p.replan_speed_mps,
            delay_compensation: p.delay_compensation,
            fusion_window_s: p.fusion_window_s,
            max_validity_s: p.max_validity_s,
            max_reports: p.max_reports,
        }
    }
}

impl DshTable {
    /// The planner parameters.
    pub fn params(&self) -> dsh::DshParams {
        dsh::DshParams {
            activation_range_m: self.activation_range_m,
            profile: dsh::ProfileParams {
                step_dv_mps: self.step_dv_mps,
                step_sigmoid_k_per_m: self.step_sigmoid_k_per_m,
                single_sigmoid_k_per_m: self.single_sigmoid_k_per_m,
                single_sigmoid_ref_length_m: self.single_sigmoid_ref_length_m,
            },
            replan_position_m: self.replan_position_m,
            replan_speed_mps: self.replan_speed_mps,
            delay_compensation: self.delay_compensation,
            fusion_window_s: self.fusion_window_s,
            max_validity_s: self.max_validity_s,
            max_reports: self.max_reports,
        }
    }
}

/// The `[run]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Run {
    /// Longest run (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Seed of every random draw (link, noise).
    pub seed: u64,
    /// End of the scored section (m); the run stops when the car passes it. Default:
    /// 1000 m past the FOQ.
    pub end_m: Option<f64>,
    /// Scenario time zero on the virtual clock of `v2x run`, Unix ms (message
    /// timestamps are derived from it). Default 2026-01-01T00:00:00Z.
    pub start_unix_ms: u64,
    /// PSID of the QueueWarning and SpeedHarmonization WSMs. Default 0x20, the
    /// BSM's: Wireshark hands only PSIDs 0x20 and 0x82 to its 1609.2
    /// dissector, as INFLO's relay relied on.
    pub psid: u32,
}

impl Default for Run {
    fn default() -> Self {
        Self {
            duration_s: 400.0,
            dt_s: 0.01,
            seed: 1,
            end_m: None,
            start_unix_ms: 1_767_225_600_000,
            psid: 0x20,
        }
    }
}

impl Scenario {
    /// End of the scored section (m).
    pub fn end_m(&self) -> f64 {
        self.run.end_m.unwrap_or(self.queue.front_m + 1000.0)
    }

    /// The real queue as a function of time.
    pub fn queue_truth(&self) -> dsh::QueueTruth {
        dsh::QueueTruth {
            back_m: self.queue.back_m,
            front_m: self.queue.front_m,
            speed_mps: self.queue.speed_mps,
            growth_mps: self.queue.growth_mps,
        }
    }

    /// The closed-loop configuration for `profile`: planner, vehicle, driver, start, the
    /// real queue and run length (its `info` matters only with ideal information).
    pub fn sim_config(&self, profile: dsh::Profile) -> dsh::SimConfig {
        dsh::SimConfig {
            profile,
            dsh: self.dsh.params(),
            vehicle: self.vehicle,
            driver: self.driver,
            speed_limit_mps: self.road.speed_limit_mps,
            start_m: self.ego.start_m,
            start_speed_mps: self.ego.speed_mps,
            queue: self.queue_truth(),
            info: self.info,
            duration_s: self.run.duration_s,
            dt_s: self.run.dt_s,
            end_m: self.end_m(),
        }
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_geometry_is_built_once_and_not_compared() {
        let text = include_str!("../../scenarios/quick.toml");
        let loaded = Scenario::from_toml_str(text, &[]).unwrap();
        // Loading built it.
        assert!(loaded.road.geometry.get().is_some());
        let fresh = Road::straight(loaded.road.origin, loaded.road.heading_deg, 20.0);
        assert!(fresh.geometry.get().is_none());
        assert_eq!(fresh, loaded.road);
        let first: *const RoadGeometry = fresh.geometry();
        assert!(std::ptr::eq(first, fresh.geometry()));
        assert_eq!(fresh.position_at(1234.5), loaded.road.position_at(1234.5));
        // A clone keeps it.
        assert!(loaded.clone().road.geometry.get().is_some());
    }

    #[test]
    fn a_polyline_road_uses_its_points() {
        let road = Road::polyline(vec![[40.0, -83.0], [40.01, -83.0]], 20.0);
        assert_eq!(
            road.position_at(0.0),
            LatLon {
                lat: 40.0,
                lon: -83.0
            }
        );
        let north = road.position_at(500.0);
        assert!(north.lat > 40.0 && north.lon == -83.0, "{north:?}");
        assert!((road.along(north) - 500.0).abs() < 1e-6);
    }
}
