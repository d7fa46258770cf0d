//! The BSM the project's cars broadcast.

use v2x_codec::domain::{
    AccelerationSet, AuxBrakes, BrakeBoost, BrakeStatus, Bsm, PositionalAccuracy, SystemStatus,
    TransmissionState, VehicleSize, WheelBrakes,
};
use v2x_codec::Message;
use v2x_node::{GeoPos, Instant, NodeId};
use v2x_scenario::Road;

/// BSM rate: 10 Hz (SAE J2945/1).
pub const BSM_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// The BSM of one of the project's cars at along-road `d_m` on `road`:
/// position and heading from the road, `speed_mps`, longitudinal
/// acceleration `accel_mps2` (wheel brakes shown applied below -0.5 m/s^2),
/// a 1.85 m x 4.8 m passenger car, secMark from `now` (Unix time). Shared by
/// the ego agent and the background traffic.
pub fn car_bsm(
    road: &Road,
    id: NodeId,
    msg_cnt: u8,
    now: Instant,
    d_m: f64,
    speed_mps: f64,
    accel_mps2: f64,
) -> Message {
    let here = road.position_at(d_m);
    let ahead = road.position_at(d_m + 1.0);
    let (e, n, _) = GeoPos::new(ahead.lat, ahead.lon).enu_from(&GeoPos::new(here.lat, here.lon));
    let heading = e.atan2(n).to_degrees().rem_euclid(360.0);
    let unix_ms = (now.micros() / 1000) as i64;
    let braking = accel_mps2 < -0.5;
    Message::BasicSafetyMessage(Bsm {
        msg_cnt,
        id: id.0.into(),
        sec_mark_s: Some((unix_ms % 60_000) as f64 / 1000.0),
        lat_deg: Some((here.lat * 1e7).round() / 1e7),
        lon_deg: Some((here.lon * 1e7).round() / 1e7),
        elevation_m: None,
        accuracy: PositionalAccuracy {
            semi_major_m: Some(1.5),
            semi_minor_m: Some(1.5),
            orientation_deg: None,
        },
        transmission: TransmissionState::ForwardGears,
        speed_mps: Some(speed_mps.clamp(0.0, 163.8)),
        heading_deg: Some(if heading >= 359.9875 { 0.0 } else { heading }),
        steering_wheel_angle_deg: Some(0.0),
        accel: AccelerationSet {
            long_mps2: Some(accel_mps2.clamp(-20.0, 20.0)),
            lat_mps2: Some(0.0),
            vert_g: None,
            yaw_rate_dps: 0.0,
        },
        brakes: BrakeStatus {
            wheel_brakes: WheelBrakes {
                left_front: braking,
                left_rear: braking,
                right_front: braking,
                right_rear: braking,
                unavailable: false,
            },
            traction: SystemStatus::On,
            abs: SystemStatus::On,
            scs: SystemStatus::On,
            brake_boost: BrakeBoost::Unavailable,
            aux_brakes: AuxBrakes::Unavailable,
        },
        size: VehicleSize {
            width_m: 1.85,
            length_m: 4.8,
        },
        part_ii: Vec::new(),
        regional: Vec::new(),
    })
}
