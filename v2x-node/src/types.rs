//! Time, node ids and positions as the link sees them.

use std::fmt;
use std::ops::{Add, Sub};
use std::time::Duration;

/// A point in time: microseconds since an epoch the caller chooses (the
/// scenario's time zero in process, the Unix epoch on the wire between
/// processes). The link never reads a clock; time always comes in as an
/// argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Instant(pub u64);

impl Instant {
    /// Time zero.
    pub const ZERO: Instant = Instant(0);

    /// From microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Instant(us)
    }

    /// From milliseconds.
    pub const fn from_millis(ms: u64) -> Self {
        Instant(ms * 1000)
    }

    /// From seconds (rounded to the microsecond; negative saturates at 0).
    pub fn from_secs_f64(s: f64) -> Self {
        Instant((s * 1e6).round().max(0.0) as u64)
    }

    /// Microseconds since the epoch.
    pub const fn micros(self) -> u64 {
        self.0
    }

    /// Seconds since the epoch.
    pub fn secs_f64(self) -> f64 {
        self.0 as f64 / 1e6
    }

    /// `self - earlier`, or zero if `earlier` is later.
    pub fn saturating_since(self, earlier: Instant) -> Duration {
        Duration::from_micros(self.0.saturating_sub(earlier.0))
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, d: Duration) -> Instant {
        Instant(
            self.0
                .saturating_add(d.as_micros().min(u128::from(u64::MAX)) as u64),
        )
    }
}

impl Sub<Duration> for Instant {
    type Output = Instant;
    fn sub(self, d: Duration) -> Instant {
        Instant(
            self.0
                .saturating_sub(d.as_micros().min(u128::from(u64::MAX)) as u64),
        )
    }
}

impl fmt::Display for Instant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.6}s", self.secs_f64())
    }
}

/// An emulated node (RSU, UAV-borne OBU, vehicle OBU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(pub u32);

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "node {}", self.0)
    }
}

/// A WGS84 position with altitude.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GeoPos {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude, metres.
    pub alt_m: f64,
}

/// Mean Earth radius (m), IUGG: the workspace's one radius, used by the
/// projection of [`GeoPos::enu_from`] and [`GeoPos::offset`].
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

impl GeoPos {
    /// A position at altitude 0.
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        GeoPos {
            lat_deg,
            lon_deg,
            alt_m: 0.0,
        }
    }

    /// Local east/north/up offsets (m) of `self` from `origin`, in the
    /// workspace's one local projection (equirectangular at the mean latitude of
    /// the two: well under 0.1 % error over the few km a radio reaches, and the
    /// one the scenario's road geometry uses, so that road positions and link
    /// distances agree). [`GeoPos::offset`] is its inverse.
    pub fn enu_from(&self, origin: &GeoPos) -> (f64, f64, f64) {
        let lat0 = ((self.lat_deg + origin.lat_deg) / 2.0).to_radians();
        let east = (self.lon_deg - origin.lon_deg).to_radians() * EARTH_RADIUS_M * lat0.cos();
        let north = (self.lat_deg - origin.lat_deg).to_radians() * EARTH_RADIUS_M;
        (east, north, self.alt_m - origin.alt_m)
    }

    /// Straight-line distance (m), altitude included (a UAV 100 m up is
    /// 100 m away from the car beneath it).
    pub fn distance_m(&self, other: &GeoPos) -> f64 {
        let (e, n, u) = self.enu_from(other);
        (e * e + n * n + u * u).sqrt()
    }

    /// The position `east`, `north` metres from `self` (and `up` higher): the
    /// inverse of [`GeoPos::enu_from`].
    pub fn offset(&self, east: f64, north: f64, up: f64) -> GeoPos {
        let lat_deg = self.lat_deg + (north / EARTH_RADIUS_M).to_degrees();
        let lat0 = ((self.lat_deg + lat_deg) / 2.0).to_radians();
        GeoPos {
            lat_deg,
            lon_deg: self.lon_deg + (east / (EARTH_RADIUS_M * lat0.cos())).to_degrees(),
            alt_m: self.alt_m + up,
        }
    }
}

/// What the receiving side knows of a transmission: the link frame header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TxMeta {
    /// Transmitting node.
    pub sender: NodeId,
    /// Per-sender sequence number.
    pub seq: u32,
    /// When it was sent.
    pub tx_time: Instant,
    /// Where the transmitter was.
    pub position: GeoPos,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// DSRC channel.
    pub channel: u8,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_metres() {
        let a = GeoPos::new(40.0, -83.0);
        let b = a.offset(1000.0, 0.0, 0.0);
        assert!(
            (a.distance_m(&b) - 1000.0).abs() < 0.01,
            "{}",
            a.distance_m(&b)
        );
        let c = a.offset(0.0, 0.0, 100.0);
        assert!((a.distance_m(&c) - 100.0).abs() < 1e-9);
        let d = a.offset(300.0, 400.0, 0.0);
        assert!((a.distance_m(&d) - 500.0).abs() < 0.01);
    }

    #[test]
    fn instant_arithmetic_saturates() {
        let t = Instant::from_millis(5);
        assert_eq!(t + Duration::from_micros(10), Instant(5010));
        assert_eq!(t - Duration::from_secs(1), Instant::ZERO);
        assert_eq!(Instant::ZERO.saturating_since(t), Duration::ZERO);
        assert_eq!(Instant::from_secs_f64(1.5).micros(), 1_500_000);
    }
}
