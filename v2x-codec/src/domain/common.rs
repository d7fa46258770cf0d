//! Unit conversions and the types shared by several messages.

use std::fmt;
use std::str::FromStr;

use rasn::types::{FixedOctetString, OctetString};
use serde::{Deserialize, Serialize};

use crate::error::ConversionError;
use crate::wire;

/// A wire unit: how many wire units make one SI unit (`Per`), or how many
/// SI units one wire unit is (`Times`). `Per` divides by an integer, so
/// `408 / 10` is the double nearest 40.8 and prints as `40.8`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unit {
    /// `si = units / n`.
    Per(f64),
    /// `si = units * m`.
    Times(f64),
}

impl Unit {
    /// Wire units to SI.
    pub fn to_si(self, units: i64) -> f64 {
        match self {
            Unit::Per(n) => units as f64 / n,
            Unit::Times(m) => units as f64 * m,
        }
    }

    /// SI to (unrounded) wire units.
    pub fn from_si(self, value: f64) -> f64 {
        match self {
            Unit::Per(n) => value * n,
            Unit::Times(m) => value / m,
        }
    }
}

/// Latitude and longitude: 1e-7 degree.
pub const LATLON: Unit = Unit::Per(1e7);
/// Elevation: 0.1 m.
pub const ELEVATION: Unit = Unit::Per(10.0);
/// Speed: 0.02 m/s.
pub const SPEED: Unit = Unit::Per(50.0);
/// Heading: 0.0125 degree.
pub const HEADING: Unit = Unit::Per(80.0);
/// DSecond and other millisecond counts.
pub const MILLI: Unit = Unit::Per(1000.0);
/// Hundredths (0.01 m/s^2, 0.01 m, 0.01 degree/s).
pub const CENTI: Unit = Unit::Per(100.0);
/// Position accuracy semi-axes: 0.05 m.
pub const ACCURACY: Unit = Unit::Per(20.0);
/// Vertical acceleration: 0.02 g.
pub const VERT_G: Unit = Unit::Per(50.0);
/// Steering wheel angle: 1.5 degree.
pub const STEERING: Unit = Unit::Times(1.5);
/// Accuracy ellipse orientation: 360/65535 degree.
pub const ORIENTATION: Unit = Unit::Times(360.0 / 65535.0);

/// Converts a physical value to wire units, rounding to the nearest unit,
/// which must lie in `min..=max`.
pub(crate) fn to_units(
    field: &str,
    value: f64,
    unit: Unit,
    min: i64,
    max: i64,
) -> Result<i64, ConversionError> {
    if !value.is_finite() {
        return Err(ConversionError::new(
            field,
            format!("{value} is not a finite number"),
        ));
    }
    let units = unit.from_si(value).round();
    if units < min as f64 || units > max as f64 {
        return Err(ConversionError::new(
            field,
            format!(
                "{value} is outside the encodable range {}..={}",
                unit.to_si(min),
                unit.to_si(max)
            ),
        ));
    }
    Ok(units as i64)
}

/// Like [`to_units`] for an optional value whose absence is the wire's
/// "unavailable" sentinel.
pub(crate) fn opt_to_units(
    field: &str,
    value: Option<f64>,
    unit: Unit,
    min: i64,
    max: i64,
    unavailable: i64,
) -> Result<i64, ConversionError> {
    match value {
        None => Ok(unavailable),
        Some(v) => to_units(field, v, unit, min, max),
    }
}

/// Wire units to a physical value, `None` for the sentinel.
pub(crate) fn from_units(units: i64, unit: Unit, unavailable: i64) -> Option<f64> {
    (units != unavailable).then(|| unit.to_si(units))
}

/// Checked narrowing of an integer to the wire range.
pub(crate) fn int_in<T: TryFrom<i64>>(
    field: &str,
    value: i64,
    min: i64,
    max: i64,
) -> Result<T, ConversionError> {
    if value < min || value > max {
        return Err(ConversionError::new(
            field,
            format!("{value} is outside the encodable range {min}..={max}"),
        ));
    }
    T::try_from(value).map_err(|_| ConversionError::new(field, format!("{value} does not fit")))
}

/// A J2735 TemporaryID: four octets, shown as eight hex digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TemporaryId(pub [u8; 4]);

impl TemporaryId {
    /// The id as a big-endian number.
    pub fn as_u32(self) -> u32 {
        u32::from_be_bytes(self.0)
    }

    pub(crate) fn to_wire(self) -> wire::TemporaryID {
        wire::TemporaryID(FixedOctetString::new(self.0))
    }

    pub(crate) fn from_wire(id: &wire::TemporaryID) -> Self {
        TemporaryId(*id.0)
    }
}

impl From<u32> for TemporaryId {
    fn from(value: u32) -> Self {
        TemporaryId(value.to_be_bytes())
    }
}

impl fmt::Display for TemporaryId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:08X}", self.as_u32())
    }
}

impl FromStr for TemporaryId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bytes = hex::decode(s).map_err(|e| format!("temporary id {s:?}: {e}"))?;
        let array: [u8; 4] = bytes
            .try_into()
            .map_err(|_| format!("temporary id {s:?}: expected 4 octets (8 hex digits)"))?;
        Ok(TemporaryId(array))
    }
}

impl Serialize for TemporaryId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for TemporaryId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Opaque octets carried through untouched (Part II and regional extension
/// values), shown as upper-case hex.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct HexBytes(pub Vec<u8>);

impl Serialize for HexBytes {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&hex::encode_upper(&self.0))
    }
}

impl<'de> Deserialize<'de> for HexBytes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        hex::decode(&s)
            .map(HexBytes)
            .map_err(|e| serde::de::Error::custom(format!("hex octets {s:?}: {e}")))
    }
}

/// A regional extension: region id and its value's octets, untouched.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RegionalExtension {
    /// J2735 RegionId.
    pub region_id: u8,
    /// The open-type octets.
    pub value: HexBytes,
}

pub(crate) fn regional_to_wire(
    field: &str,
    regional: &[RegionalExtension],
) -> Result<Option<Vec<wire::RegionalExtension>>, ConversionError> {
    if regional.is_empty() {
        return Ok(None);
    }
    if regional.len() > 4 {
        return Err(ConversionError::new(
            field,
            format!("{} entries, at most 4 are encodable", regional.len()),
        ));
    }
    Ok(Some(
        regional
            .iter()
            .map(|r| {
                wire::RegionalExtension::new(
                    wire::RegionId(r.region_id),
                    OctetString::from(r.value.0.clone()),
                )
            })
            .collect(),
    ))
}

pub(crate) fn regional_from_wire(
    regional: &Option<Vec<wire::RegionalExtension>>,
) -> Vec<RegionalExtension> {
    regional
        .iter()
        .flatten()
        .map(|r| RegionalExtension {
            region_id: r.region_id.0,
            value: HexBytes(r.reg_ext_value.to_vec()),
        })
        .collect()
}

/// A J2735 Position3D in degrees and metres. Latitude and longitude are
/// required: a report whose position is "unavailable" has no domain meaning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Position {
    /// WGS84 latitude, degrees (1e-7 degree resolution on the wire).
    pub lat_deg: f64,
    /// WGS84 longitude, degrees.
    pub lon_deg: f64,
    /// Elevation above the WGS84 ellipsoid, metres (0.1 m); `None` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevation_m: Option<f64>,
    /// Regional extensions, carried untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regional: Vec<RegionalExtension>,
}

impl Position {
    /// A position without elevation or extensions.
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        Position {
            lat_deg,
            lon_deg,
            elevation_m: None,
            regional: Vec::new(),
        }
    }

    pub(crate) fn to_wire(&self) -> Result<wire::Position3D, ConversionError> {
        let lat = to_units("lat_deg", self.lat_deg, LATLON, -900_000_000, 900_000_000)?;
        let long = to_units(
            "lon_deg",
            self.lon_deg,
            LATLON,
            -1_799_999_999,
            1_800_000_000,
        )?;
        let elevation = match self.elevation_m {
            None => None,
            Some(e) => Some(wire::Elevation(
                to_units("elevation_m", e, ELEVATION, -4096, 61439)? as i32,
            )),
        };
        Ok(wire::Position3D::new(
            wire::Latitude(lat as i32),
            wire::Longitude(long as i32),
            elevation,
            regional_to_wire("regional", &self.regional)?,
        ))
    }

    pub(crate) fn from_wire(p: &wire::Position3D) -> Result<Self, ConversionError> {
        let lat_deg = from_units(p.lat.0.into(), LATLON, 900_000_001)
            .ok_or_else(|| ConversionError::new("lat", "latitude unavailable"))?;
        let lon_deg = from_units(p.long.0.into(), LATLON, 1_800_000_001)
            .ok_or_else(|| ConversionError::new("long", "longitude unavailable"))?;
        Ok(Position {
            lat_deg,
            lon_deg,
            // Absent is None; a present -4096 ("unavailable") stays -409.6 m
            // so that the wire value survives a round trip.
            elevation_m: p.elevation.as_ref().map(|e| ELEVATION.to_si(e.0.into())),
            regional: regional_from_wire(&p.regional),
        })
    }
}

/// Time of a report: seconds since the start of the UTC year, with the
/// millisecond resolution of J2735's MinuteOfTheYear + DSecond pair.
pub(crate) fn year_time_to_wire(
    field: &str,
    time_of_year_s: f64,
) -> Result<(wire::MinuteOfTheYear, wire::DSecond), ConversionError> {
    // 527040 minutes (366 days) is the "unavailable" sentinel.
    let ms = to_units(field, time_of_year_s, MILLI, 0, 527_040 * 60_000 - 1)?;
    let minute = ms / 60_000;
    let within = ms % 60_000;
    Ok((
        wire::MinuteOfTheYear(minute as u32),
        wire::DSecond(within as u16),
    ))
}

pub(crate) fn year_time_from_wire(
    minute: &wire::MinuteOfTheYear,
    sec_mark: &wire::DSecond,
) -> Result<f64, ConversionError> {
    if minute.0 >= 527_040 {
        return Err(ConversionError::new(
            "timeStamp",
            "minute of the year unavailable",
        ));
    }
    if sec_mark.0 >= 60_000 {
        return Err(ConversionError::new(
            "secMark",
            format!("{} ms is reserved or unavailable", sec_mark.0),
        ));
    }
    let ms = minute.0 as u64 * 60_000 + sec_mark.0 as u64;
    Ok(ms as f64 / 1000.0)
}

/// `convert`'s result, an error's field path put under `message` (its
/// ASN.1 type name): every message's public conversion.
pub(crate) fn in_message<T>(
    message: &str,
    convert: impl FnOnce() -> Result<T, ConversionError>,
) -> Result<T, ConversionError> {
    convert().map_err(|e| e.within(message))
}

/// Each of `items` by `convert`, in order, an error's field path put under
/// `field[i]` (`i` the item's index).
pub(crate) fn each<T, U>(
    field: &str,
    items: &[T],
    convert: impl Fn(&T) -> Result<U, ConversionError>,
) -> Result<Vec<U>, ConversionError> {
    items
        .iter()
        .enumerate()
        .map(|(i, item)| convert(item).map_err(|e| e.within(&format!("{field}[{i}]"))))
        .collect()
}

/// Checks that `field`'s `len` `what` (entries, characters…) are
/// `min..=max`, as many as its wire type can hold.
pub(crate) fn count_in(
    field: &str,
    what: &str,
    len: usize,
    min: usize,
    max: usize,
) -> Result<(), ConversionError> {
    if !(min..=max).contains(&len) {
        return Err(ConversionError::new(
            field,
            format!("{len} {what}, {min}..={max} are encodable"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_units_rounds_and_checks_range() {
        assert_eq!(to_units("x", 1.0, SPEED, 0, 8190).unwrap(), 50);
        assert_eq!(to_units("x", 0.0299, SPEED, 0, 8190).unwrap(), 1);
        let err = to_units("speed_mps", 163.82, SPEED, 0, 8190).unwrap_err();
        assert_eq!(err.field, "speed_mps");
        assert!(err.problem.contains("0..=163.8"), "{}", err.problem);
        assert!(to_units("x", f64::NAN, SPEED, 0, 1).is_err());
        assert!(to_units("x", -0.011, SPEED, 0, 1).is_err());
        // Division by the integer count prints the decimal value.
        assert_eq!(ELEVATION.to_si(408).to_string(), "40.8");
        assert_eq!(LATLON.to_si(389_566_368).to_string(), "38.9566368");
    }

    #[test]
    fn year_time_splits_into_minute_and_millisecond() {
        let (minute, ms) = year_time_to_wire("t", 3_600.5).unwrap();
        assert_eq!((minute.0, ms.0), (60, 500));
        assert_eq!(year_time_from_wire(&minute, &ms).unwrap(), 3_600.5);
        assert!(year_time_to_wire("t", 527_040.0 * 60.0).is_err());
        assert!(year_time_from_wire(&wire::MinuteOfTheYear(1), &wire::DSecond(60_000)).is_err());
    }

    #[test]
    fn temporary_id_hex_round_trip() {
        let id: TemporaryId = "F03AD610".parse().unwrap();
        assert_eq!(id.as_u32(), 0xF03A_D610);
        assert_eq!(id.to_string(), "F03AD610");
        assert!("F03AD6".parse::<TemporaryId>().is_err());
    }
}
