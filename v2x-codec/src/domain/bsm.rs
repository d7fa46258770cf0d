//! BasicSafetyMessage in SI units.

use rasn::types::{FixedBitString, OctetString};
use serde::{Deserialize, Serialize};

use super::common::*;
use crate::error::ConversionError;
use crate::wire;

/// A J2735 BasicSafetyMessage: Part I fully typed, Part II and regional
/// extensions carried as (id, octets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bsm {
    /// Message count, 0..=127, incremented per message.
    pub msg_cnt: u8,
    /// Temporary id of the sender.
    pub id: TemporaryId,
    /// Time within the minute, seconds (0.001 s); `None` if unavailable.
    /// Values of 60 s and more are J2735's reserved range, kept as they came.
    pub sec_mark_s: Option<f64>,
    /// WGS84 latitude, degrees; `None` if unavailable.
    pub lat_deg: Option<f64>,
    /// WGS84 longitude, degrees; `None` if unavailable.
    pub lon_deg: Option<f64>,
    /// Elevation, metres; `None` if unavailable.
    pub elevation_m: Option<f64>,
    /// Position accuracy ellipse.
    pub accuracy: PositionalAccuracy,
    /// Transmission state.
    pub transmission: TransmissionState,
    /// Speed, m/s (0.02 m/s); `None` if unavailable.
    pub speed_mps: Option<f64>,
    /// Heading from north, clockwise, degrees (0.0125); `None` if unavailable.
    pub heading_deg: Option<f64>,
    /// Steering wheel angle, degrees (1.5 degree); `None` if unavailable.
    pub steering_wheel_angle_deg: Option<f64>,
    /// Accelerations and yaw rate.
    pub accel: AccelerationSet,
    /// Brake system status.
    pub brakes: BrakeStatus,
    /// Vehicle width and length, metres (0.01 m).
    pub size: VehicleSize,
    /// Part II content, untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub part_ii: Vec<PartIIContent>,
    /// Regional extensions, untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regional: Vec<RegionalExtension>,
}

/// Semi-axes and orientation of the 1-sigma position error ellipse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PositionalAccuracy {
    /// Semi-major axis, metres (0.05 m; 12.7 means 12.7 m or more); `None`
    /// if unavailable.
    pub semi_major_m: Option<f64>,
    /// Semi-minor axis, metres; `None` if unavailable.
    pub semi_minor_m: Option<f64>,
    /// Orientation of the semi-major axis from north, degrees (360/65535);
    /// `None` if unavailable.
    pub orientation_deg: Option<f64>,
}

/// Longitudinal, lateral and vertical acceleration and yaw rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccelerationSet {
    /// Longitudinal, m/s^2 (0.01); `None` if unavailable.
    pub long_mps2: Option<f64>,
    /// Lateral, m/s^2 (0.01); `None` if unavailable.
    pub lat_mps2: Option<f64>,
    /// Vertical, in g (0.02 g); `None` if unavailable.
    pub vert_g: Option<f64>,
    /// Yaw rate, degrees per second (0.01).
    pub yaw_rate_dps: f64,
}

/// Brake system status.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BrakeStatus {
    /// Which wheel brakes are applied.
    pub wheel_brakes: WheelBrakes,
    /// Traction control.
    pub traction: SystemStatus,
    /// Anti-lock brakes.
    pub abs: SystemStatus,
    /// Stability control.
    pub scs: SystemStatus,
    /// Brake boost (emergency brake assist).
    pub brake_boost: BrakeBoost,
    /// Auxiliary brakes.
    pub aux_brakes: AuxBrakes,
}

/// J2735 BrakeAppliedStatus bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WheelBrakes {
    /// Status unavailable.
    pub unavailable: bool,
    /// Left front applied.
    pub left_front: bool,
    /// Left rear applied.
    pub left_rear: bool,
    /// Right front applied.
    pub right_front: bool,
    /// Right rear applied.
    pub right_rear: bool,
}

/// TractionControlStatus, AntiLockBrakeStatus and StabilityControlStatus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SystemStatus {
    /// Not equipped or unavailable.
    Unavailable,
    /// Off.
    Off,
    /// On, not engaged.
    On,
    /// Engaged.
    Engaged,
}

/// BrakeBoostApplied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BrakeBoost {
    /// Not equipped or unavailable.
    Unavailable,
    /// Off.
    Off,
    /// On.
    On,
}

/// AuxiliaryBrakeStatus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuxBrakes {
    /// Not equipped or unavailable.
    Unavailable,
    /// Off.
    Off,
    /// On.
    On,
    /// Reserved.
    Reserved,
}

/// J2735 TransmissionState.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransmissionState {
    /// Neutral.
    Neutral,
    /// Park.
    Park,
    /// Forward gears.
    ForwardGears,
    /// Reverse gears.
    ReverseGears,
    /// Reserved value 4.
    Reserved1,
    /// Reserved value 5.
    Reserved2,
    /// Reserved value 6.
    Reserved3,
    /// Unavailable.
    Unavailable,
}

/// Vehicle size, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleSize {
    /// Width, metres (0.01 m, up to 10.23 m).
    pub width_m: f64,
    /// Length, metres (0.01 m, up to 40.95 m).
    pub length_m: f64,
}

/// One Part II content: its PartII-Id and the open-type octets.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PartIIContent {
    /// PartII-Id (0 vehicleSafetyExt, 1 specialVehicleExt,
    /// 2 supplementalVehicleExt).
    pub id: u8,
    /// The content's UPER octets.
    pub value: HexBytes,
}

impl Bsm {
    /// Converts to the wire type, checking every range.
    pub fn to_wire(&self) -> Result<wire::BasicSafetyMessage, ConversionError> {
        in_message("BasicSafetyMessage", || self.to_wire_inner())
    }

    fn to_wire_inner(&self) -> Result<wire::BasicSafetyMessage, ConversionError> {
        let a = &self.accuracy;
        let accuracy = wire::PositionalAccuracy::new(
            wire::SemiMajorAxisAccuracy(opt_to_units(
                "accuracy.semi_major_m",
                a.semi_major_m,
                ACCURACY,
                0,
                254,
                255,
            )? as u8),
            wire::SemiMinorAxisAccuracy(opt_to_units(
                "accuracy.semi_minor_m",
                a.semi_minor_m,
                ACCURACY,
                0,
                254,
                255,
            )? as u8),
            wire::SemiMajorAxisOrientation(opt_to_units(
                "accuracy.orientation_deg",
                a.orientation_deg,
                ORIENTATION,
                0,
                65534,
                65535,
            )? as u16),
        );
        let accel = &self.accel;
        let accel_set = wire::AccelerationSet4Way::new(
            wire::Acceleration(opt_to_units(
                "accel.long_mps2",
                accel.long_mps2,
                CENTI,
                -2000,
                2000,
                2001,
            )? as i16),
            wire::Acceleration(opt_to_units(
                "accel.lat_mps2",
                accel.lat_mps2,
                CENTI,
                -2000,
                2000,
                2001,
            )? as i16),
            wire::VerticalAcceleration(opt_to_units(
                "accel.vert_g",
                accel.vert_g,
                VERT_G,
                -126,
                127,
                -127,
            )? as i8),
            wire::YawRate(to_units(
                "accel.yaw_rate_dps",
                accel.yaw_rate_dps,
                CENTI,
                -32767,
                32767,
            )? as i16),
        );
        let core = wire::BSMcoreData::new(
            wire::MsgCount(int_in("msg_cnt", self.msg_cnt.into(), 0, 127)?),
            self.id.to_wire(),
            wire::DSecond(
                opt_to_units("sec_mark_s", self.sec_mark_s, MILLI, 0, 65534, 65535)? as u16,
            ),
            wire::Latitude(opt_to_units(
                "lat_deg",
                self.lat_deg,
                LATLON,
                -900_000_000,
                900_000_000,
                900_000_001,
            )? as i32),
            wire::Longitude(opt_to_units(
                "lon_deg",
                self.lon_deg,
                LATLON,
                -1_799_999_999,
                1_800_000_000,
                1_800_000_001,
            )? as i32),
            wire::Elevation(opt_to_units(
                "elevation_m",
                self.elevation_m,
                ELEVATION,
                -4095,
                61439,
                -4096,
            )? as i32),
            accuracy,
            transmission_to_wire(self.transmission),
            wire::Speed(opt_to_units("speed_mps", self.speed_mps, SPEED, 0, 8190, 8191)? as u16),
            wire::Heading(
                opt_to_units("heading_deg", self.heading_deg, HEADING, 0, 28799, 28800)? as u16,
            ),
            wire::SteeringWheelAngle(opt_to_units(
                "steering_wheel_angle_deg",
                self.steering_wheel_angle_deg,
                STEERING,
                -126,
                126,
                127,
            )? as i8),
            accel_set,
            brakes_to_wire(&self.brakes),
            wire::VehicleSize::new(
                wire::VehicleWidth(
                    to_units("size.width_m", self.size.width_m, CENTI, 0, 1023)? as u16
                ),
                wire::VehicleLength(
                    to_units("size.length_m", self.size.length_m, CENTI, 0, 4095)? as u16,
                ),
            ),
        );
        let part_ii = if self.part_ii.is_empty() {
            None
        } else {
            if self.part_ii.len() > 8 {
                return Err(ConversionError::new(
                    "part_ii",
                    format!("{} entries, at most 8 are encodable", self.part_ii.len()),
                ));
            }
            let mut items = Vec::with_capacity(self.part_ii.len());
            for (i, p) in self.part_ii.iter().enumerate() {
                let id = int_in(&format!("part_ii[{i}].id"), p.id.into(), 0, 63)?;
                items.push(wire::PartIIcontent::new(
                    wire::PartIIId(id),
                    OctetString::from(p.value.0.clone()),
                ));
            }
            Some(items)
        };
        Ok(wire::BasicSafetyMessage::new(
            core,
            part_ii,
            regional_to_wire("regional", &self.regional)?,
        ))
    }

    /// Converts from the wire type. Every wire value has a domain value, so
    /// this only fails on values outside the ASN.1 constraints.
    pub fn from_wire(m: &wire::BasicSafetyMessage) -> Result<Self, ConversionError> {
        let c = &m.core_data;
        Ok(Bsm {
            msg_cnt: c.msg_cnt.0,
            id: TemporaryId::from_wire(&c.id),
            sec_mark_s: from_units(c.sec_mark.0.into(), MILLI, 65535),
            lat_deg: from_units(c.lat.0.into(), LATLON, 900_000_001),
            lon_deg: from_units(c.long.0.into(), LATLON, 1_800_000_001),
            elevation_m: from_units(c.elev.0.into(), ELEVATION, -4096),
            accuracy: PositionalAccuracy {
                semi_major_m: from_units(c.accuracy.semi_major.0.into(), ACCURACY, 255),
                semi_minor_m: from_units(c.accuracy.semi_minor.0.into(), ACCURACY, 255),
                orientation_deg: from_units(c.accuracy.orientation.0.into(), ORIENTATION, 65535),
            },
            transmission: transmission_from_wire(c.transmission),
            speed_mps: from_units(c.speed.0.into(), SPEED, 8191),
            heading_deg: from_units(c.heading.0.into(), HEADING, 28800),
            steering_wheel_angle_deg: from_units(c.angle.0.into(), STEERING, 127),
            accel: AccelerationSet {
                long_mps2: from_units(c.accel_set.long.0.into(), CENTI, 2001),
                lat_mps2: from_units(c.accel_set.lat.0.into(), CENTI, 2001),
                vert_g: from_units(c.accel_set.vert.0.into(), VERT_G, -127),
                yaw_rate_dps: CENTI.to_si(c.accel_set.yaw.0.into()),
            },
            brakes: brakes_from_wire(&c.brakes),
            size: VehicleSize {
                width_m: CENTI.to_si(c.size.width.0.into()),
                length_m: CENTI.to_si(c.size.length.0.into()),
            },
            part_ii: m
                .part_ii
                .iter()
                .flatten()
                .map(|p| PartIIContent {
                    id: p.part_ii_id.0,
                    value: HexBytes(p.part_ii_value.to_vec()),
                })
                .collect(),
            regional: regional_from_wire(&m.regional),
        })
    }
}

fn transmission_to_wire(t: TransmissionState) -> wire::TransmissionState {
    use wire::TransmissionState as W;
    match t {
        TransmissionState::Neutral => W::neutral,
        TransmissionState::Park => W::park,
        TransmissionState::ForwardGears => W::forwardGears,
        TransmissionState::ReverseGears => W::reverseGears,
        TransmissionState::Reserved1 => W::reserved1,
        TransmissionState::Reserved2 => W::reserved2,
        TransmissionState::Reserved3 => W::reserved3,
        TransmissionState::Unavailable => W::unavailable,
    }
}

fn transmission_from_wire(t: wire::TransmissionState) -> TransmissionState {
    use wire::TransmissionState as W;
    match t {
        W::neutral => TransmissionState::Neutral,
        W::park => TransmissionState::Park,
        W::forwardGears => TransmissionState::ForwardGears,
        W::reverseGears => TransmissionState::ReverseGears,
        W::reserved1 => TransmissionState::Reserved1,
        W::reserved2 => TransmissionState::Reserved2,
        W::reserved3 => TransmissionState::Reserved3,
        W::unavailable => TransmissionState::Unavailable,
    }
}

macro_rules! system_status {
    ($to:ident, $from:ident, $wire:ty) => {
        fn $to(s: SystemStatus) -> $wire {
            match s {
                SystemStatus::Unavailable => <$wire>::unavailable,
                SystemStatus::Off => <$wire>::off,
                SystemStatus::On => <$wire>::on,
                SystemStatus::Engaged => <$wire>::engaged,
            }
        }
        fn $from(s: $wire) -> SystemStatus {
            match s {
                <$wire>::unavailable => SystemStatus::Unavailable,
                <$wire>::off => SystemStatus::Off,
                <$wire>::on => SystemStatus::On,
                <$wire>::engaged => SystemStatus::Engaged,
            }
        }
    };
}

system_status!(
    traction_to_wire,
    traction_from_wire,
    wire::TractionControlStatus
);
system_status!(abs_to_wire, abs_from_wire, wire::AntiLockBrakeStatus);
system_status!(scs_to_wire, scs_from_wire, wire::StabilityControlStatus);

fn brakes_to_wire(b: &BrakeStatus) -> wire::BrakeSystemStatus {
    let w = b.wheel_brakes;
    let mut bits = FixedBitString::<5>::ZERO;
    for (i, on) in [
        w.unavailable,
        w.left_front,
        w.left_rear,
        w.right_front,
        w.right_rear,
    ]
    .into_iter()
    .enumerate()
    {
        bits.set(i, on);
    }
    wire::BrakeSystemStatus::new(
        wire::BrakeAppliedStatus(bits),
        traction_to_wire(b.traction),
        abs_to_wire(b.abs),
        scs_to_wire(b.scs),
        match b.brake_boost {
            BrakeBoost::Unavailable => wire::BrakeBoostApplied::unavailable,
            BrakeBoost::Off => wire::BrakeBoostApplied::off,
            BrakeBoost::On => wire::BrakeBoostApplied::on,
        },
        match b.aux_brakes {
            AuxBrakes::Unavailable => wire::AuxiliaryBrakeStatus::unavailable,
            AuxBrakes::Off => wire::AuxiliaryBrakeStatus::off,
            AuxBrakes::On => wire::AuxiliaryBrakeStatus::on,
            AuxBrakes::Reserved => wire::AuxiliaryBrakeStatus::reserved,
        },
    )
}

fn brakes_from_wire(b: &wire::BrakeSystemStatus) -> BrakeStatus {
    let bits = &b.wheel_brakes.0;
    BrakeStatus {
        wheel_brakes: WheelBrakes {
            unavailable: bits[0],
            left_front: bits[1],
            left_rear: bits[2],
            right_front: bits[3],
            right_rear: bits[4],
        },
        traction: traction_from_wire(b.traction),
        abs: abs_from_wire(b.abs),
        scs: scs_from_wire(b.scs),
        brake_boost: match b.brake_boost {
            wire::BrakeBoostApplied::unavailable => BrakeBoost::Unavailable,
            wire::BrakeBoostApplied::off => BrakeBoost::Off,
            wire::BrakeBoostApplied::on => BrakeBoost::On,
        },
        aux_brakes: match b.aux_brakes {
            wire::AuxiliaryBrakeStatus::unavailable => AuxBrakes::Unavailable,
            wire::AuxiliaryBrakeStatus::off => AuxBrakes::Off,
            wire::AuxiliaryBrakeStatus::on => AuxBrakes::On,
            wire::AuxiliaryBrakeStatus::reserved => AuxBrakes::Reserved,
        },
    }
}
