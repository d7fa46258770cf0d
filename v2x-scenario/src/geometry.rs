//! Road geometry: along-road distance `d` <-> WGS84 position.
//!
//! A road is a polyline in the local east/north plane around its first point, in the
//! workspace's one projection ([`GeoPos::enu_from`] and [`GeoPos::offset`] of
//! `v2x-node`, mean Earth radius [`v2x_node::types::EARTH_RADIUS_M`]), so that
//! positions on the road and the link's distances agree. [`RoadGeometry`] holds that
//! polyline precomputed; [`crate::Road`] builds it once and keeps it.

use serde::{Deserialize, Serialize};
use v2x_node::GeoPos;

/// A WGS84 position in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatLon {
    /// Latitude (degrees, north positive).
    pub lat: f64,
    /// Longitude (degrees, east positive).
    pub lon: f64,
}

impl From<LatLon> for GeoPos {
    /// At altitude 0.
    fn from(p: LatLon) -> GeoPos {
        GeoPos::new(p.lat, p.lon)
    }
}

impl From<GeoPos> for LatLon {
    /// Drops the altitude.
    fn from(p: GeoPos) -> LatLon {
        LatLon {
            lat: p.lat_deg,
            lon: p.lon_deg,
        }
    }
}

/// One straight piece of the road, in local metres.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    /// Start (east, north).
    x0: f64,
    y0: f64,
    /// Start to end (east, north).
    dx: f64,
    dy: f64,
    /// Length (> 0) and its square.
    len: f64,
    len2: f64,
}

/// A road's geometry, computed once: a reference point and the road's segments in
/// local east/north metres around it. `d = 0` is the start of the first segment; beyond
/// either end the road extends along its first or last segment.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGeometry {
    reference: GeoPos,
    /// Segments of non-zero length, in the direction of travel. Empty only for a
    /// polyline whose points all coincide.
    segments: Vec<Segment>,
}

impl RoadGeometry {
    /// A straight road from `origin` along `heading_deg` (clockwise from north).
    pub fn straight(origin: LatLon, heading_deg: f64) -> Self {
        let h = heading_deg.to_radians();
        // One 1 m segment; positions beyond it extrapolate along it, both ways.
        Self::from_local(origin.into(), [(0.0, 0.0), (h.sin(), h.cos())])
    }

    /// A polyline `[[lat, lon], ...]` (degrees) in the direction of travel, with its
    /// first point as reference; zero-length pieces are skipped. Fewer than two points
    /// fall back to [`RoadGeometry::straight`] from `origin` along `heading_deg`, as
    /// [`crate::Road`] does (validation rejects them).
    pub fn polyline(points: &[[f64; 2]], origin: LatLon, heading_deg: f64) -> Self {
        let [first, _, ..] = points else {
            return Self::straight(origin, heading_deg);
        };
        let reference = GeoPos::new(first[0], first[1]);
        Self::from_local(
            reference,
            points.iter().map(|p| {
                let (east, north, _) = GeoPos::new(p[0], p[1]).enu_from(&reference);
                (east, north)
            }),
        )
    }

    fn from_local(reference: GeoPos, xy: impl IntoIterator<Item = (f64, f64)>) -> Self {
        let mut xy = xy.into_iter();
        let mut segments = Vec::new();
        if let Some(mut prev) = xy.next() {
            for p in xy {
                let (dx, dy) = (p.0 - prev.0, p.1 - prev.1);
                let len = dx.hypot(dy);
                if len > 0.0 {
                    segments.push(Segment {
                        x0: prev.0,
                        y0: prev.1,
                        dx,
                        dy,
                        len,
                        len2: dx * dx + dy * dy,
                    });
                }
                prev = p;
            }
        }
        RoadGeometry {
            reference,
            segments,
        }
    }

    /// The length of a polyline's segments (m); 1 for a straight road, which
    /// extends without end.
    pub fn segments_length_m(&self) -> f64 {
        self.segments.iter().map(|s| s.len).sum()
    }

    /// Where `d = 0` is (for a polyline, its first point).
    pub fn reference(&self) -> LatLon {
        self.reference.into()
    }

    /// The WGS84 position at along-road distance `d_m`. Beyond the ends the road is
    /// extended along its first or last segment.
    pub fn position_at(&self, d_m: f64) -> LatLon {
        let n = self.segments.len();
        let mut remaining = d_m;
        for (i, s) in self.segments.iter().enumerate() {
            if remaining <= s.len || i + 1 == n {
                let f = remaining / s.len;
                return self
                    .reference
                    .offset(s.x0 + f * s.dx, s.y0 + f * s.dy, 0.0)
                    .into();
            }
            remaining -= s.len;
        }
        self.reference.into()
    }

    /// The along-road distance of the point of the road nearest to `p` (on the
    /// extensions too, before the first and after the last segment).
    pub fn along(&self, p: LatLon) -> f64 {
        let (px, py, _) = GeoPos::from(p).enu_from(&self.reference);
        let n = self.segments.len();
        let mut best = (f64::INFINITY, 0.0);
        let mut start = 0.0;
        for (i, s) in self.segments.iter().enumerate() {
            let mut f = ((px - s.x0) * s.dx + (py - s.y0) * s.dy) / s.len2;
            if i > 0 {
                f = f.max(0.0);
            }
            if i + 1 < n {
                f = f.min(1.0);
            }
            let (qx, qy) = (s.x0 + f * s.dx, s.y0 + f * s.dy);
            let dist = (px - qx).hypot(py - qy);
            if dist < best.0 {
                best = (dist, start + f * s.len);
            }
            start += s.len;
        }
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use v2x_node::types::EARTH_RADIUS_M;

    const A: LatLon = LatLon {
        lat: 40.0,
        lon: -83.0,
    };

    fn local(p: LatLon) -> (f64, f64) {
        let (e, n, _) = GeoPos::from(p).enu_from(&A.into());
        (e, n)
    }

    fn at(east: f64, north: f64) -> [f64; 2] {
        let p = GeoPos::from(A).offset(east, north, 0.0);
        [p.lat_deg, p.lon_deg]
    }

    #[test]
    fn straight_road_round_trips() {
        let road = RoadGeometry::straight(A, 90.0);
        let p = road.position_at(5200.0);
        assert!((p.lat - 40.0).abs() < 1e-9);
        assert!(p.lon > -83.0);
        assert!((road.along(p) - 5200.0).abs() < 1e-6);
        // Heading east at 40 N: 5200 m is 5200 / (R cos 40) rad of longitude.
        let dlon = (5200.0 / (EARTH_RADIUS_M * 40f64.to_radians().cos())).to_degrees();
        assert!((p.lon + 83.0 - dlon).abs() < 1e-9);
        // Upstream of the origin the road goes on.
        let (e, n) = local(road.position_at(-300.0));
        assert!((e + 300.0).abs() < 1e-6 && n.abs() < 1e-6, "{e} {n}");
        assert!((road.along(road.position_at(-300.0)) + 300.0).abs() < 1e-6);
    }

    #[test]
    fn along_projects_off_road_points() {
        let road = RoadGeometry::straight(A, 0.0);
        let off = GeoPos::from(road.position_at(800.0)).offset(25.0, 0.0, 0.0);
        assert!((road.along(off.into()) - 800.0).abs() < 1e-6);
    }

    #[test]
    fn polyline_road_round_trips() {
        let points = [at(0.0, 0.0), at(1000.0, 0.0), at(1000.0, 1000.0)];
        let road = RoadGeometry::polyline(&points, A, 0.0);
        assert_eq!(road.reference(), A);
        for d in [-200.0, 0.0, 400.0, 1000.0, 1500.0, 2000.0, 2300.0] {
            let p = road.position_at(d);
            assert!((road.along(p) - d).abs() < 1e-6, "{d}");
        }
        let corner = local(road.position_at(1500.0));
        assert!((corner.0 - 1000.0).abs() < 1e-6 && (corner.1 - 500.0).abs() < 1e-6);
        let beyond = local(road.position_at(2300.0));
        assert!((beyond.0 - 1000.0).abs() < 1e-6 && (beyond.1 - 1300.0).abs() < 1e-6);
    }

    #[test]
    fn repeated_points_are_skipped() {
        // A last point repeated: beyond the end the road still extends north, rather
        // than ending at a zero-length piece.
        let points = [at(0.0, 0.0), at(0.0, 0.0), at(1000.0, 0.0), at(1000.0, 0.0)];
        let road = RoadGeometry::polyline(&points, A, 0.0);
        let (e, n) = local(road.position_at(1500.0));
        assert!((e - 1500.0).abs() < 1e-6 && n.abs() < 1e-6, "{e} {n}");
        let (e, n) = local(road.position_at(-100.0));
        assert!((e + 100.0).abs() < 1e-6 && n.abs() < 1e-6, "{e} {n}");
    }

    #[test]
    fn short_polylines_fall_back_to_the_straight_road() {
        let origin = LatLon {
            lat: 41.0,
            lon: -82.0,
        };
        let one = RoadGeometry::polyline(&[[40.0, -83.0]], origin, 45.0);
        assert_eq!(one, RoadGeometry::straight(origin, 45.0));
        assert_eq!(one.reference(), origin);
    }
}
