//! `[[rsu]]` and `[uav]`: the senders of queue messages, their defaults and how they
//! know the queue.

use serde::{Deserialize, Serialize};

use crate::sends::Sends;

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
