//! TravelerInformation regions (J2735 GeographicalPath) in SI units: the
//! anchor in degrees and metres, lane width in metres, the node list in
//! [`super::tim_nodes`]. The geometry and oldRegion descriptions, which
//! deployed TIMs hardly use, are carried as the UPER octets of their wire
//! type (GeometricProjection, ValidRegion), checked when converted back.

use rasn::types::FixedBitString;
use serde::{Deserialize, Serialize};

use super::common::*;
use super::tim_nodes::{from_uper, uper, NodeList, CM};
use crate::error::ConversionError;
use crate::wire;

/// A J2735 Position3D whose latitude and longitude may be "unavailable"
/// (`None`), as a TIM may carry them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimPosition {
    /// WGS84 latitude, degrees; `None` if unavailable.
    pub lat_deg: Option<f64>,
    /// WGS84 longitude, degrees; `None` if unavailable.
    pub lon_deg: Option<f64>,
    /// Elevation, metres (0.1 m); `None` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevation_m: Option<f64>,
    /// Regional extensions, untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regional: Vec<RegionalExtension>,
}

impl TimPosition {
    /// A position without elevation or extensions.
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        TimPosition {
            lat_deg: Some(lat_deg),
            lon_deg: Some(lon_deg),
            elevation_m: None,
            regional: Vec::new(),
        }
    }

    pub(crate) fn to_wire(&self) -> Result<wire::Position3D, ConversionError> {
        let lat = opt_to_units(
            "lat_deg",
            self.lat_deg,
            LATLON,
            -900_000_000,
            900_000_000,
            900_000_001,
        )?;
        let long = opt_to_units(
            "lon_deg",
            self.lon_deg,
            LATLON,
            -1_799_999_999,
            1_800_000_000,
            1_800_000_001,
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

    pub(crate) fn from_wire(p: &wire::Position3D) -> Self {
        TimPosition {
            lat_deg: from_units(p.lat.0.into(), LATLON, 900_000_001),
            lon_deg: from_units(p.long.0.into(), LATLON, 1_800_000_001),
            elevation_m: p.elevation.as_ref().map(|e| ELEVATION.to_si(e.0.into())),
            regional: regional_from_wire(&p.regional),
        }
    }
}

/// J2735 HeadingSlice: bit `i` (from the most significant bit of the
/// 16) set means headings from `22.5 * i` to `22.5 * (i + 1)` degrees apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeadingSlice(pub u16);

impl HeadingSlice {
    /// All sixteen slices.
    pub const ALL: HeadingSlice = HeadingSlice(0xFFFF);

    /// Whether the slice containing `heading_deg` is set.
    pub fn contains(self, heading_deg: f64) -> bool {
        let i = (heading_deg.rem_euclid(360.0) / 22.5) as u32 % 16;
        self.0 & (0x8000 >> i) != 0
    }

    pub(crate) fn to_wire(self) -> wire::HeadingSlice {
        let mut bits = FixedBitString::<16>::ZERO;
        for i in 0..16 {
            bits.set(i, self.0 & (0x8000 >> i) != 0);
        }
        wire::HeadingSlice(bits)
    }

    pub(crate) fn from_wire(h: &wire::HeadingSlice) -> Self {
        HeadingSlice(
            (0..16)
                .filter(|&i| h.0[i])
                .fold(0u16, |acc, i| acc | (0x8000 >> i)),
        )
    }
}

/// J2735 DirectionOfUse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DirectionOfUse {
    /// Unavailable.
    Unavailable,
    /// In the direction of the path.
    Forward,
    /// Against it.
    Reverse,
    /// Both.
    Both,
}

/// A region of a TIM: J2735 GeographicalPath.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeographicalPath {
    /// Name, 1..=63 IA5 characters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Road segment reference: (road regulator, segment id).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<RoadSegmentRef>,
    /// Anchor point the node offsets start from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor: Option<TimPosition>,
    /// Lane width, metres (0.01 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_width_m: Option<f64>,
    /// Direction of use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub directionality: Option<DirectionOfUse>,
    /// Whether the path is a closed polygon.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed_path: Option<bool>,
    /// Headings of travel the region applies to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<HeadingSlice>,
    /// Path, geometry or old-style region.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<PathDescription>,
    /// Regional extensions, untouched.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regional: Vec<RegionalExtension>,
}

/// J2735 RoadSegmentReferenceID.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoadSegmentRef {
    /// Road regulator id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<u16>,
    /// Segment id.
    pub id: u16,
}

/// The description CHOICE of a GeographicalPath.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathDescription {
    /// An OffsetSystem: optional zoom and a node list.
    Path {
        /// J2735 Zoom (0..=15), a scale hint.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        scale: Option<u8>,
        /// The nodes.
        nodes: NodeList,
    },
    /// GeometricProjection, as its UPER octets.
    Geometry(HexBytes),
    /// ValidRegion, as its UPER octets.
    OldRegion(HexBytes),
}

fn ia5(field: &str, s: &str, max: usize) -> Result<rasn::types::Ia5String, ConversionError> {
    count_in(field, "characters", s.len(), 1, max)?;
    rasn::types::Ia5String::from_iso646_bytes(s.as_bytes())
        .map_err(|e| ConversionError::new(field, format!("not IA5 (ASCII) text: {e}")))
}

pub(crate) fn ia5_to_wire(
    field: &str,
    s: &str,
    max: usize,
) -> Result<rasn::types::Ia5String, ConversionError> {
    ia5(field, s, max)
}

pub(crate) fn ia5_from_wire(s: &rasn::types::Ia5String) -> String {
    s.as_iso646_bytes().iter().map(|&b| char::from(b)).collect()
}

impl GeographicalPath {
    pub(crate) fn to_wire(&self) -> Result<wire::GeographicalPath, ConversionError> {
        let description = (|| match &self.description {
            None => Ok(None),
            Some(PathDescription::Path { scale, nodes }) => {
                let scale = scale
                    .map(|s| int_in("scale", s.into(), 0, 15).map(wire::Zoom))
                    .transpose()?;
                Ok(Some(wire::PathDescription::path(wire::OffsetSystem::new(
                    scale,
                    nodes.to_wire().map_err(|e| e.within("nodes"))?,
                ))))
            }
            Some(PathDescription::Geometry(b)) => Ok(Some(wire::PathDescription::geometry(
                from_uper("geometry", b)?,
            ))),
            Some(PathDescription::OldRegion(b)) => Ok(Some(wire::PathDescription::oldRegion(
                from_uper("old_region", b)?,
            ))),
        })()
        .map_err(|e: ConversionError| e.within("description"))?;
        Ok(wire::GeographicalPath::new(
            self.name
                .as_deref()
                .map(|n| ia5("name", n, 63).map(wire::DescriptiveName))
                .transpose()?,
            self.id.map(|r| {
                wire::RoadSegmentReferenceID::new(
                    r.region.map(wire::RoadRegulatorID),
                    wire::RoadSegmentID(r.id),
                )
            }),
            self.anchor
                .as_ref()
                .map(|a| a.to_wire().map_err(|e| e.within("anchor")))
                .transpose()?,
            self.lane_width_m
                .map(|w| {
                    to_units("lane_width_m", w, CM, 0, 32767).map(|u| wire::LaneWidth(u as u16))
                })
                .transpose()?,
            self.directionality.map(|d| match d {
                DirectionOfUse::Unavailable => wire::DirectionOfUse::unavailable,
                DirectionOfUse::Forward => wire::DirectionOfUse::forward,
                DirectionOfUse::Reverse => wire::DirectionOfUse::reverse,
                DirectionOfUse::Both => wire::DirectionOfUse::both,
            }),
            self.closed_path,
            self.direction.map(HeadingSlice::to_wire),
            description,
            regional_to_wire("regional", &self.regional)?,
        ))
    }

    pub(crate) fn from_wire(g: &wire::GeographicalPath) -> Self {
        let description = g.description.as_ref().map(|d| match d {
            wire::PathDescription::path(o) => PathDescription::Path {
                scale: o.scale.as_ref().map(|z| z.0),
                nodes: NodeList::from_wire(&o.offset),
            },
            wire::PathDescription::geometry(x) => PathDescription::Geometry(uper(x)),
            wire::PathDescription::oldRegion(x) => PathDescription::OldRegion(uper(x)),
        });
        GeographicalPath {
            name: g.name.as_ref().map(|n| ia5_from_wire(&n.0)),
            id: g.id.as_ref().map(|r| RoadSegmentRef {
                region: r.region.as_ref().map(|x| x.0),
                id: r.id.0,
            }),
            anchor: g.anchor.as_ref().map(TimPosition::from_wire),
            lane_width_m: g.lane_width.as_ref().map(|w| CM.to_si(w.0.into())),
            directionality: g.directionality.map(|d| match d {
                wire::DirectionOfUse::unavailable => DirectionOfUse::Unavailable,
                wire::DirectionOfUse::forward => DirectionOfUse::Forward,
                wire::DirectionOfUse::reverse => DirectionOfUse::Reverse,
                wire::DirectionOfUse::both => DirectionOfUse::Both,
            }),
            closed_path: g.closed_path,
            direction: g.direction.as_ref().map(HeadingSlice::from_wire),
            description,
            regional: regional_from_wire(&g.regional),
        }
    }
}
