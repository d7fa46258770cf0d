//! `[road]` and `[queue]`: the road and the real queue on it.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;

use crate::geometry::{LatLon, RoadGeometry};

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
#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    #[test]
    fn the_geometry_is_built_once_and_not_compared() {
        let text = include_str!("../../../scenarios/quick.toml");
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
