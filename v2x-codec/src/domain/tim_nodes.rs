//! Node lists of a TIM region's OffsetSystem (J2735 NodeListXY and
//! NodeListLL) in SI units: XY offsets in metres (1 cm on the wire), LL
//! offsets in degrees (1e-7 degree). Each node keeps which J2735 offset size
//! it used (`size`), so a decode and re-encode gives the same bytes. Computed
//! lanes and node attributes other than dWidth/dElevation are carried as the
//! UPER octets of their wire type, checked when converted back.

use serde::{Deserialize, Serialize};

use super::common::*;
use crate::error::ConversionError;
use crate::wire;

/// 1 cm (lane width, XY node offsets, dWidth, dElevation).
pub(crate) const CM: Unit = Unit::Per(100.0);

/// Node list of an OffsetSystem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeList {
    /// 2..=63 nodes as east/north offsets, each from the previous node.
    Xy(Vec<Node>),
    /// A ComputedLane, as its UPER octets.
    XyComputed(HexBytes),
    /// 2..=63 nodes as longitude/latitude offsets.
    Ll(Vec<Node>),
}

/// One node: its offset and optional attributes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Where the node is.
    pub delta: NodeDelta,
    /// Attributes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attributes: Option<NodeAttributes>,
}

/// A node offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeDelta {
    /// An offset from the previous node: in an XY list east and north in
    /// metres (0.01 m), in an LL list longitude and latitude in degrees
    /// (1e-7). `size` is J2735's alternative 1..=6 (node-XY1..6 of 10 to 16
    /// bits per axis, node-LL1..6 of 12 to 24 bits).
    Offset {
        /// J2735 offset size, 1..=6.
        size: u8,
        /// East offset, metres (XY) or longitude offset, degrees (LL).
        x: f64,
        /// North offset, metres (XY) or latitude offset, degrees (LL).
        y: f64,
    },
    /// An absolute position (node-LatLon), degrees.
    LatLon {
        /// Latitude, degrees.
        lat_deg: f64,
        /// Longitude, degrees.
        lon_deg: f64,
    },
    /// A regional alternative, untouched.
    Regional(RegionalExtension),
}

/// Node attributes: the width and elevation changes typed, anything else in
/// J2735's NodeAttributeSet (localNode, disabled, enabled, data, regional) as
/// the UPER octets of a NodeAttributeSetXY holding only those.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeAttributes {
    /// Change of lane width from the previous node, metres (0.01 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_width_m: Option<f64>,
    /// Change of elevation from the previous node, metres (0.01 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_elevation_m: Option<f64>,
    /// The other attributes, as UPER of a NodeAttributeSetXY.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub other: Option<HexBytes>,
}

/// Offset ranges per J2735 size 1..=6: XY in cm, LL in 1e-7 degree.
const XY_BITS: [u32; 6] = [10, 11, 12, 13, 14, 16];
const LL_BITS: [u32; 6] = [12, 14, 16, 18, 22, 24];

fn offset_units(field: &str, v: f64, unit: Unit, bits: u32) -> Result<i64, ConversionError> {
    let half = 1i64 << (bits - 1);
    to_units(field, v, unit, -half, half - 1)
}

fn size_index(size: u8) -> Result<usize, ConversionError> {
    match size {
        1..=6 => Ok(usize::from(size) - 1),
        other => Err(ConversionError::new(
            "size",
            format!("{other} is not a J2735 offset size 1..=6"),
        )),
    }
}

/// UPER of a wire value that was just decoded, so encodable; were it not,
/// the empty octets would surface as a conversion error on the way back.
pub(crate) fn uper<T: rasn::Encode>(v: &T) -> HexBytes {
    HexBytes(rasn::uper::encode(v).unwrap_or_default())
}

pub(crate) fn from_uper<T: rasn::Decode>(
    field: &str,
    bytes: &HexBytes,
) -> Result<T, ConversionError> {
    rasn::uper::decode(&bytes.0)
        .map_err(|e| ConversionError::new(field, format!("not a valid UPER value: {e}")))
}

fn lat_lon_to_wire(lat_deg: f64, lon_deg: f64) -> Result<wire::NodeLLmD64b, ConversionError> {
    let lat = to_units("lat_deg", lat_deg, LATLON, -900_000_000, 900_000_001)?;
    let lon = to_units("lon_deg", lon_deg, LATLON, -1_799_999_999, 1_800_000_001)?;
    Ok(wire::NodeLLmD64b::new(
        wire::Longitude(lon as i32),
        wire::Latitude(lat as i32),
    ))
}

fn lat_lon_from_wire(p: &wire::NodeLLmD64b) -> NodeDelta {
    NodeDelta::LatLon {
        lat_deg: LATLON.to_si(p.lat.0.into()),
        lon_deg: LATLON.to_si(p.lon.0.into()),
    }
}

fn regional_one_to_wire(r: &RegionalExtension) -> wire::RegionalExtension {
    wire::RegionalExtension::new(
        wire::RegionId(r.region_id),
        rasn::types::OctetString::from(r.value.0.clone()),
    )
}

fn regional_one_from_wire(r: &wire::RegionalExtension) -> RegionalExtension {
    RegionalExtension {
        region_id: r.region_id.0,
        value: HexBytes(r.reg_ext_value.to_vec()),
    }
}

macro_rules! xy_pair {
    ($ty:ident, $off:ident, $x:expr, $y:expr) => {
        wire::$ty::new(wire::$off($x as _), wire::$off($y as _))
    };
}

fn xy_delta_to_wire(d: &NodeDelta) -> Result<wire::NodeOffsetPointXY, ConversionError> {
    use wire::NodeOffsetPointXY as P;
    Ok(match d {
        NodeDelta::Offset { size, x, y } => {
            let i = size_index(*size)?;
            let x = offset_units("x", *x, CM, XY_BITS[i])?;
            let y = offset_units("y", *y, CM, XY_BITS[i])?;
            match size {
                1 => P::node_XY1(xy_pair!(NodeXY20b, OffsetB10, x, y)),
                2 => P::node_XY2(xy_pair!(NodeXY22b, OffsetB11, x, y)),
                3 => P::node_XY3(xy_pair!(NodeXY24b, OffsetB12, x, y)),
                4 => P::node_XY4(xy_pair!(NodeXY26b, OffsetB13, x, y)),
                5 => P::node_XY5(xy_pair!(NodeXY28b, OffsetB14, x, y)),
                _ => P::node_XY6(xy_pair!(NodeXY32b, OffsetB16, x, y)),
            }
        }
        NodeDelta::LatLon { lat_deg, lon_deg } => {
            P::node_LatLon(lat_lon_to_wire(*lat_deg, *lon_deg)?)
        }
        NodeDelta::Regional(r) => P::regional(regional_one_to_wire(r)),
    })
}

fn xy_delta_from_wire(d: &wire::NodeOffsetPointXY) -> NodeDelta {
    use wire::NodeOffsetPointXY as P;
    let off = |size: u8, x: i32, y: i32| NodeDelta::Offset {
        size,
        x: CM.to_si(x.into()),
        y: CM.to_si(y.into()),
    };
    match d {
        P::node_XY1(p) => off(1, p.x.0.into(), p.y.0.into()),
        P::node_XY2(p) => off(2, p.x.0.into(), p.y.0.into()),
        P::node_XY3(p) => off(3, p.x.0.into(), p.y.0.into()),
        P::node_XY4(p) => off(4, p.x.0.into(), p.y.0.into()),
        P::node_XY5(p) => off(5, p.x.0.into(), p.y.0.into()),
        P::node_XY6(p) => off(6, p.x.0.into(), p.y.0.into()),
        P::node_LatLon(p) => lat_lon_from_wire(p),
        P::regional(r) => NodeDelta::Regional(regional_one_from_wire(r)),
    }
}

fn ll_delta_to_wire(d: &NodeDelta) -> Result<wire::NodeOffsetPointLL, ConversionError> {
    use wire::NodeOffsetPointLL as P;
    Ok(match d {
        NodeDelta::Offset { size, x, y } => {
            let i = size_index(*size)?;
            let lon = offset_units("x", *x, LATLON, LL_BITS[i])?;
            let lat = offset_units("y", *y, LATLON, LL_BITS[i])?;
            match size {
                1 => P::node_LL1(xy_pair!(NodeLL24B, OffsetLLB12, lon, lat)),
                2 => P::node_LL2(xy_pair!(NodeLL28B, OffsetLLB14, lon, lat)),
                3 => P::node_LL3(xy_pair!(NodeLL32B, OffsetLLB16, lon, lat)),
                4 => P::node_LL4(xy_pair!(NodeLL36B, OffsetLLB18, lon, lat)),
                5 => P::node_LL5(xy_pair!(NodeLL44B, OffsetLLB22, lon, lat)),
                _ => P::node_LL6(xy_pair!(NodeLL48B, OffsetLLB24, lon, lat)),
            }
        }
        NodeDelta::LatLon { lat_deg, lon_deg } => {
            P::node_LatLon(lat_lon_to_wire(*lat_deg, *lon_deg)?)
        }
        NodeDelta::Regional(r) => P::regional(regional_one_to_wire(r)),
    })
}

fn ll_delta_from_wire(d: &wire::NodeOffsetPointLL) -> NodeDelta {
    use wire::NodeOffsetPointLL as P;
    let off = |size: u8, lon: i32, lat: i32| NodeDelta::Offset {
        size,
        x: LATLON.to_si(lon.into()),
        y: LATLON.to_si(lat.into()),
    };
    match d {
        P::node_LL1(p) => off(1, p.lon.0.into(), p.lat.0.into()),
        P::node_LL2(p) => off(2, p.lon.0.into(), p.lat.0.into()),
        P::node_LL3(p) => off(3, p.lon.0.into(), p.lat.0.into()),
        P::node_LL4(p) => off(4, p.lon.0, p.lat.0),
        P::node_LL5(p) => off(5, p.lon.0, p.lat.0),
        P::node_LL6(p) => off(6, p.lon.0, p.lat.0),
        P::node_LatLon(p) => lat_lon_from_wire(p),
        P::regional(r) => NodeDelta::Regional(regional_one_from_wire(r)),
    }
}

fn d_cm(field: &str, v: Option<f64>) -> Result<Option<wire::OffsetB10>, ConversionError> {
    v.map(|v| to_units(field, v, CM, -512, 511).map(|u| wire::OffsetB10(u as i16)))
        .transpose()
}

fn attributes_to_wire(a: &NodeAttributes) -> Result<wire::NodeAttributeSetXY, ConversionError> {
    let mut set = match &a.other {
        Some(bytes) => from_uper::<wire::NodeAttributeSetXY>("attributes.other", bytes)?,
        None => wire::NodeAttributeSetXY::new(None, None, None, None, None, None, None),
    };
    set.d_width = d_cm("d_width_m", a.d_width_m)?;
    set.d_elevation = d_cm("d_elevation_m", a.d_elevation_m)?;
    Ok(set)
}

fn attributes_from_wire(a: &wire::NodeAttributeSetXY) -> NodeAttributes {
    let mut rest = a.clone();
    rest.d_width = None;
    rest.d_elevation = None;
    let empty = wire::NodeAttributeSetXY::new(None, None, None, None, None, None, None);
    NodeAttributes {
        d_width_m: a.d_width.as_ref().map(|d| CM.to_si(d.0.into())),
        d_elevation_m: a.d_elevation.as_ref().map(|d| CM.to_si(d.0.into())),
        other: (rest != empty).then(|| uper(&rest)),
    }
}

// NodeAttributeSetLL has the same layout as NodeAttributeSetXY; its
// attributes travel through the XY type's octets.
fn ll_attributes_to_wire(a: &NodeAttributes) -> Result<wire::NodeAttributeSetLL, ConversionError> {
    let xy = attributes_to_wire(a)?;
    Ok(wire::NodeAttributeSetLL::new(
        xy.local_node,
        xy.disabled,
        xy.enabled,
        xy.data,
        xy.d_width,
        xy.d_elevation,
        xy.regional,
    ))
}

fn ll_attributes_from_wire(a: &wire::NodeAttributeSetLL) -> NodeAttributes {
    attributes_from_wire(&wire::NodeAttributeSetXY::new(
        a.local_node.clone(),
        a.disabled.clone(),
        a.enabled.clone(),
        a.data.clone(),
        a.d_width.clone(),
        a.d_elevation.clone(),
        a.regional.clone(),
    ))
}

fn check_nodes(nodes: &[Node]) -> Result<(), ConversionError> {
    count_in("nodes", "nodes", nodes.len(), 2, 63)
}

impl NodeList {
    pub(crate) fn to_wire(&self) -> Result<wire::OffsetNodes, ConversionError> {
        Ok(match self {
            NodeList::Xy(nodes) => {
                check_nodes(nodes)?;
                let nodes = nodes
                    .iter()
                    .map(|n| {
                        Ok(wire::NodeXY::new(
                            xy_delta_to_wire(&n.delta)?,
                            n.attributes.as_ref().map(attributes_to_wire).transpose()?,
                        ))
                    })
                    .collect::<Result<Vec<_>, ConversionError>>()?;
                wire::OffsetNodes::xy(wire::NodeListXY::nodes(wire::NodeSetXY(nodes)))
            }
            NodeList::XyComputed(bytes) => {
                wire::OffsetNodes::xy(wire::NodeListXY::computed(from_uper("xy_computed", bytes)?))
            }
            NodeList::Ll(nodes) => {
                check_nodes(nodes)?;
                let nodes = nodes
                    .iter()
                    .map(|n| {
                        Ok(wire::NodeLL::new(
                            ll_delta_to_wire(&n.delta)?,
                            n.attributes
                                .as_ref()
                                .map(ll_attributes_to_wire)
                                .transpose()?,
                        ))
                    })
                    .collect::<Result<Vec<_>, ConversionError>>()?;
                wire::OffsetNodes::ll(wire::NodeListLL::nodes(wire::NodeSetLL(nodes)))
            }
        })
    }

    pub(crate) fn from_wire(o: &wire::OffsetNodes) -> Self {
        match o {
            wire::OffsetNodes::xy(wire::NodeListXY::nodes(set)) => NodeList::Xy(
                set.0
                    .iter()
                    .map(|n| Node {
                        delta: xy_delta_from_wire(&n.delta),
                        attributes: n.attributes.as_ref().map(attributes_from_wire),
                    })
                    .collect(),
            ),
            wire::OffsetNodes::xy(wire::NodeListXY::computed(c)) => NodeList::XyComputed(uper(c)),
            wire::OffsetNodes::ll(wire::NodeListLL::nodes(set)) => NodeList::Ll(
                set.0
                    .iter()
                    .map(|n| Node {
                        delta: ll_delta_from_wire(&n.delta),
                        attributes: n.attributes.as_ref().map(ll_attributes_from_wire),
                    })
                    .collect(),
            ),
        }
    }
}
