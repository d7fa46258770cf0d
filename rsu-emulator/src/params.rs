//! What a sender is made of: its [`Role`] and the [`SenderParams`] built
//! once from a scenario (an `[[rsu]]` or the `[uav]`), with a UAV's
//! [`Camera`].

use v2x_node::security::NodeSecurity;
use v2x_node::Instant;
use v2x_scenario::{Road, Scenario, Sends};

use crate::detect;

/// Which node this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A roadside unit at a fixed position.
    Rsu,
    /// An OBU carried by a UAV over the queue.
    Uav,
}

impl Role {
    /// `rsu` or `uav`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Rsu => "rsu",
            Role::Uav => "uav",
        }
    }
}

/// Everything a sender needs, built once from a scenario.
#[derive(Debug, Clone)]
pub struct SenderParams {
    /// RSU or UAV.
    pub role: Role,
    /// Node id (and the messages' sender id).
    pub id: u32,
    /// The scenario's time zero on the node's clock.
    pub epoch: Instant,
    /// PSID of its QueueWarnings and SpeedHarmonizations.
    pub psid: u32,
    /// PSID of its TravelerInformations (V2X Hub's, 0x83).
    pub tim_psid: u32,
    /// What it broadcasts.
    pub messages: Sends,
    /// Seed of its measurement noise.
    pub seed: u64,
    /// The road (geometry and speed limit).
    pub road: Road,
    /// The queue it observes (ground truth).
    pub truth: dsh::QueueTruth,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// DSRC channel.
    pub channel: u8,
    /// Along-road position at the start (m).
    pub along_m: f64,
    /// Antenna altitude (m).
    pub altitude_m: f64,
    /// UAV ground speed (m/s; 0 for an RSU).
    pub uav_speed_mps: f64,
    /// UAV hover point relative to the back of queue (m).
    pub hover_offset_m: f64,
    /// QueueWarning interval (ms).
    pub tx_interval_ms: u64,
    /// Validity of its reports (s).
    pub validity_s: f64,
    /// Standard deviation of its position measurement (m; 0 for none).
    pub noise_m: f64,
    /// 1609.2: its credential (signs every frame) and trust (verifies the
    /// BSMs it hears); unsecured unless set.
    pub security: NodeSecurity,
    /// Queue detection (`[[rsu]] detection = ["bsm"]`, `["loops"]` or
    /// both); `None`: it reports `truth`.
    pub detection: Option<detect::DetectorParams>,
    /// The detector takes the BSMs it hears (`"bsm"`).
    pub detect_from_bsm: bool,
    /// The detector takes induction loop readings, fed by the runner
    /// (`SenderNode::observe_loop`, `"loops"`).
    pub detect_from_loops: bool,
    /// A UAV's camera, fed by the runner (`SenderNode::observe_camera`).
    pub camera: Option<Camera>,
}

/// A UAV camera looking straight down (`[uav] detection = "camera"`): the
/// vehicles within its footprint, each seen with a Gaussian error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Half the footprint's length along the road (m), either side of the UAV.
    pub half_footprint_m: f64,
    /// Standard deviation of a vehicle's along-road position (m).
    pub position_error_m: f64,
    /// Standard deviation of a vehicle's speed (m/s).
    pub speed_error_mps: f64,
}

impl SenderParams {
    fn common(scenario: &Scenario, role: Role, id: u32, epoch: Instant, psid: u32) -> Self {
        SenderParams {
            role,
            id,
            epoch,
            psid,
            tim_psid: v2x_codec::PSID_TIM,
            messages: Sends::RSU_DEFAULT,
            seed: scenario.run.seed,
            road: scenario.road.clone(),
            truth: scenario.queue_truth(),
            tx_power_dbm: scenario.link.tx_power_dbm,
            channel: scenario.link.channel,
            along_m: 0.0,
            altitude_m: 0.0,
            uav_speed_mps: 0.0,
            hover_offset_m: 0.0,
            tx_interval_ms: 100,
            validity_s: 2.0,
            noise_m: 0.0,
            security: NodeSecurity::unsecured(),
            detection: None,
            detect_from_bsm: false,
            detect_from_loops: false,
            camera: None,
        }
    }

    /// A fixed RSU `id` with the scenario's road, queue and link and
    /// default intervals, at along-road 0: the base that [`Self::rsu`] and
    /// other roadside nodes (an attacker's) fill in.
    pub fn rsu_like(scenario: &Scenario, id: u32, epoch: Instant, psid: u32) -> Self {
        Self::common(scenario, Role::Rsu, id, epoch, psid)
    }

    /// The `index`-th `[[rsu]]` of the scenario.
    pub fn rsu(scenario: &Scenario, index: usize, epoch: Instant, psid: u32) -> Option<Self> {
        let rsu = scenario.rsu.get(index)?;
        Some(SenderParams {
            along_m: rsu.position_m,
            altitude_m: 5.0,
            tx_interval_ms: rsu.tx_interval_ms,
            validity_s: rsu.validity_s,
            noise_m: rsu.noise_m,
            messages: rsu.messages,
            detection: (!rsu.detection.is_scripted()).then(|| detect::DetectorParams {
                speed_threshold_mps: rsu.queue_speed_threshold_mps,
                ..detect::DetectorParams::default()
            }),
            detect_from_bsm: rsu.detection.bsm,
            detect_from_loops: rsu.detection.loops,
            ..Self::common(scenario, Role::Rsu, rsu.id, epoch, psid)
        })
    }

    /// The scenario's `[uav]`, if it has one.
    pub fn uav(scenario: &Scenario, epoch: Instant, psid: u32) -> Option<Self> {
        let uav = scenario.uav?;
        let truth = scenario.queue_truth();
        Some(SenderParams {
            along_m: uav.start_m.unwrap_or(truth.back_at(0.0) + uav.offset_m),
            altitude_m: uav.altitude_m,
            uav_speed_mps: uav.speed_mps,
            hover_offset_m: uav.offset_m,
            tx_interval_ms: uav.tx_interval_ms,
            validity_s: uav.validity_s,
            noise_m: uav.noise_m,
            messages: uav.messages,
            detection: (uav.detection == v2x_scenario::UavDetection::Camera).then(|| {
                detect::DetectorParams {
                    speed_threshold_mps: uav.queue_speed_threshold_mps,
                    ..detect::DetectorParams::default()
                }
            }),
            camera: (uav.detection == v2x_scenario::UavDetection::Camera).then(|| Camera {
                half_footprint_m: uav.camera_half_footprint_m(),
                position_error_m: uav.camera_position_error_m,
                speed_error_mps: uav.camera_speed_error_mps,
            }),
            ..Self::common(scenario, Role::Uav, uav.id, epoch, psid)
        })
    }
}
