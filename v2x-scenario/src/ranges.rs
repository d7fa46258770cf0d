//! The physical range of every numeric scenario field: finite, of the right
//! sign, and within bounds that keep a run within memory and time (issue 13:
//! values a user can type used to panic, hang, run silent nonsense or abort
//! on memory). Each bound is stated where the key is documented
//! (`scenarios/mil.toml`) and in the error, which names the key.

use std::fmt;

use crate::schema::Scenario;

/// An allowed interval of a numeric field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// Upper bound.
    pub max: f64,
}

impl Range {
    /// Any finite number > 0 (`(0, f64::MAX]`).
    pub const POSITIVE: Range = Range::above(0.0, f64::MAX);
    /// Any finite number >= 0 (`[0, f64::MAX]`).
    pub const NON_NEGATIVE: Range = Range::closed(0.0, f64::MAX);

    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        Range {
            min,
            min_inclusive: true,
            max,
        }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64) -> Self {
        Range {
            min,
            min_inclusive: false,
            max,
        }
    }

    /// Whether `v` is a finite number inside.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && v <= self.max
            && if self.min_inclusive {
                v >= self.min
            } else {
                v > self.min
            }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_inclusive { '[' } else { '(' };
        write!(f, "{open}{}, {}]", self.min, self.max)
    }
}

/// A field outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value} is outside its allowed range {range}")]
pub struct OutOfRange {
    /// The dotted key (`rsu.0.noise_m`).
    pub key: String,
    /// Its value.
    pub value: f64,
    /// What is allowed.
    pub range: Range,
}

/// Longest run (s): a day of scenario time.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Most control steps a run may take (`run.duration_s / run.dt_s`): each is
/// one trajectory sample kept in memory.
pub const MAX_STEPS: f64 = 10_000_000.0;
/// Latest scenario start (Unix ms): the year 3000, so that no timestamp
/// arithmetic saturates.
pub const MAX_START_UNIX_MS: u64 = 32_503_680_000_000;

/// At most this many background cars (a sanity bound on `traffic.vehicles`).
pub const MAX_TRAFFIC_VEHICLES: u32 = 100_000;

const SPEED: Range = Range::closed(0.0, 100.0);
const ACCEL: Range = Range::above(0.0, 20.0);
const ALONG: Range = Range::closed(-1.0e7, 1.0e7);
const VALIDITY: Range = Range::above(0.0, 3600.0);
const NOISE: Range = Range::closed(0.0, 1000.0);
const INTERVAL_MS: Range = Range::closed(1.0, 60_000.0);
/// A road's latitudes: the local east/north projection has no east at a
/// pole, so a road keeps clear of them.
const ROAD_LAT: Range = Range::closed(-85.0, 85.0);
/// A speed limit: at least walking pace (the DSH profiles divide by it).
const SPEED_LIMIT: Range = Range::closed(1.0, 100.0);
const LON: Range = Range::closed(-180.0, 180.0);
/// Speeds that must be > 0 (m/s), and gains (1/s).
const POSITIVE_100: Range = Range::above(0.0, 100.0);
/// Offsets along the road from a moving point (m).
const OFFSET: Range = Range::closed(-1.0e4, 1.0e4);
/// Scenario times (s).
const TIME_S: Range = Range::closed(0.0, MAX_DURATION_S);
/// Shares of the vehicles.
const SHARE: Range = Range::closed(0.0, 1.0);
/// Sigmoid steepness (1/m).
const STEEPNESS: Range = Range::closed(1.0e-4, 100.0);
/// An hour or less, in s.
const HOUR_S: Range = Range::closed(0.0, 3600.0);
/// An hour or less, in ms.
const HOUR_MS: Range = Range::closed(0.0, 3_600_000.0);

/// Checks every numeric field of `s` against its range.
pub fn check(s: &Scenario) -> Result<(), OutOfRange> {
    let mut c = Checker::default();
    c.field("road.origin.lat", s.road.origin.lat, ROAD_LAT);
    c.field("road.origin.lon", s.road.origin.lon, LON);
    c.field(
        "road.heading_deg",
        s.road.heading_deg,
        Range::closed(-360.0, 360.0),
    );
    c.field("road.speed_limit_mps", s.road.speed_limit_mps, SPEED_LIMIT);
    for (i, [lat, lon]) in s.road.points.iter().flatten().enumerate() {
        c.field(format!("road.points.{i}.0"), *lat, ROAD_LAT);
        c.field(format!("road.points.{i}.1"), *lon, LON);
    }
    c.field("ego.start_m", s.ego.start_m, ALONG);
    c.field("ego.speed_mps", s.ego.speed_mps, SPEED);
    c.field("queue.back_m", s.queue.back_m, ALONG);
    c.field("queue.front_m", s.queue.front_m, ALONG);
    c.field("queue.speed_mps", s.queue.speed_mps, SPEED);
    c.field(
        "queue.growth_mps",
        s.queue.growth_mps,
        Range::closed(-100.0, 100.0),
    );
    for (i, r) in s.rsu.iter().enumerate() {
        c.field(format!("rsu.{i}.position_m"), r.position_m, ALONG);
        c.sender(
            &format!("rsu.{i}"),
            r.tx_interval_ms,
            r.validity_s,
            r.noise_m,
        );
    }
    if let Some(u) = &s.uav {
        c.field("uav.altitude_m", u.altitude_m, Range::closed(0.0, 10_000.0));
        c.field("uav.speed_mps", u.speed_mps, SPEED);
        c.field("uav.offset_m", u.offset_m, OFFSET);
        if let Some(start) = u.start_m {
            c.field("uav.start_m", start, ALONG);
        }
        c.sender("uav", u.tx_interval_ms, u.validity_s, u.noise_m);
        c.field(
            "uav.camera_fov_deg",
            u.camera_fov_deg,
            Range::above(0.0, 170.0),
        );
        c.field(
            "uav.camera_position_error_m",
            u.camera_position_error_m,
            NOISE,
        );
        c.field(
            "uav.camera_speed_error_mps",
            u.camera_speed_error_mps,
            Range::closed(0.0, 50.0),
        );
        c.field(
            "uav.queue_speed_threshold_mps",
            u.queue_speed_threshold_mps,
            POSITIVE_100,
        );
    }
    if let Some(t) = &s.traffic {
        if let Some(lanes) = t.lanes {
            c.field("traffic.lanes", f64::from(lanes), Range::closed(1.0, 8.0));
        }
        if let Some(q) = t.demand_veh_per_h {
            c.field("traffic.demand_veh_per_h", q, Range::closed(0.0, 30_000.0));
        }
        if let Some(x) = t.from_m {
            c.field("traffic.from_m", x, ALONG);
        }
        if let Some(x) = t.to_m {
            c.field("traffic.to_m", x, ALONG);
        }
        if let Some(n) = t.sumo_step_divisor {
            c.field(
                "traffic.sumo_step_divisor",
                f64::from(n),
                Range::closed(1.0, 1000.0),
            );
        }
        for (i, x) in t.loops_m.iter().enumerate() {
            c.field(format!("traffic.loops_m.{i}"), *x, ALONG);
        }
        if let Some(p) = t.penetration {
            c.field("traffic.penetration", p, SHARE);
        }
        if let Some(w) = t.warmup_s {
            c.field("traffic.warmup_s", w, TIME_S);
        }
        if let Some(p) = t.dsh_share {
            c.field("traffic.dsh_share", p, SHARE);
        }
        c.field(
            "traffic.tx_jitter_ms",
            t.tx_jitter_ms,
            Range::closed(0.0, t.tx_interval_ms as f64 / 2.0),
        );
        if let Some(b) = &t.bottleneck {
            c.field("traffic.bottleneck.position_m", b.position_m, ALONG);
            c.field(
                "traffic.bottleneck.length_m",
                b.length_m,
                Range::above(0.0, 10_000.0),
            );
            c.field("traffic.bottleneck.start_s", b.start_s, TIME_S);
        }
    }
    c.field("info.age_s", s.info.age_s, HOUR_S);
    c.field(
        "info.interval_s",
        s.info.interval_s,
        Range::above(0.0, 3600.0),
    );
    c.field("info.validity_s", s.info.validity_s, VALIDITY);
    let d = &s.dsh;
    c.field(
        "dsh.activation_range_m",
        d.activation_range_m,
        Range::above(0.0, 1.0e5),
    );
    // Below 0.01 m/s a Step profile has more segments than a run has steps.
    c.field("dsh.step_dv_mps", d.step_dv_mps, Range::closed(0.01, 100.0));
    c.field(
        "dsh.step_sigmoid_k_per_m",
        d.step_sigmoid_k_per_m,
        STEEPNESS,
    );
    // k = 0 is a flat line: the car would meet the queue at full speed.
    c.field(
        "dsh.single_sigmoid_k_per_m",
        d.single_sigmoid_k_per_m,
        STEEPNESS,
    );
    c.field(
        "dsh.single_sigmoid_ref_length_m",
        d.single_sigmoid_ref_length_m,
        Range::above(0.0, 1.0e6),
    );
    c.field(
        "dsh.replan_position_m",
        d.replan_position_m,
        Range::above(0.0, 1.0e4),
    );
    c.field("dsh.replan_speed_mps", d.replan_speed_mps, POSITIVE_100);
    c.field("dsh.fusion_window_s", d.fusion_window_s, HOUR_S);
    c.field("dsh.max_validity_s", d.max_validity_s, VALIDITY);
    c.field(
        "dsh.max_reports",
        d.max_reports as f64,
        Range::closed(1.0, 1.0e6),
    );
    let v = &s.vehicle;
    c.field("vehicle.kp_per_s", v.kp_per_s, POSITIVE_100);
    c.field("vehicle.a_dec_max_mps2", v.a_dec_max_mps2, ACCEL);
    c.field("vehicle.a_acc_max_mps2", v.a_acc_max_mps2, ACCEL);
    c.field("vehicle.tau_s", v.tau_s, Range::closed(0.0, 10.0));
    c.field("vehicle.a_brake_limit_mps2", v.a_brake_limit_mps2, ACCEL);
    let dr = &s.driver;
    c.field(
        "driver.sight_distance_m",
        dr.sight_distance_m,
        Range::above(0.0, 1.0e4),
    );
    c.field(
        "driver.reaction_time_s",
        dr.reaction_time_s,
        Range::closed(0.0, 60.0),
    );
    c.field("driver.max_decel_mps2", dr.max_decel_mps2, ACCEL);
    c.field("driver.recovery_accel_mps2", dr.recovery_accel_mps2, ACCEL);
    c.field("driver.kp_per_s", dr.kp_per_s, POSITIVE_100);
    c.field(
        "driver.hold_decel_mps2",
        dr.hold_decel_mps2,
        Range::closed(0.0, 20.0),
    );
    let r = &s.run;
    c.field(
        "run.duration_s",
        r.duration_s,
        Range::above(0.0, MAX_DURATION_S),
    );
    c.field("run.dt_s", r.dt_s, Range::closed(1.0e-4, 1.0));
    if r.duration_s.is_finite() && r.dt_s.is_finite() && r.dt_s > 0.0 {
        c.field(
            "run.duration_s / run.dt_s",
            r.duration_s / r.dt_s,
            Range::closed(1.0, MAX_STEPS),
        );
    }
    if let Some(end) = r.end_m {
        c.field("run.end_m", end, ALONG);
    }
    c.field(
        "run.start_unix_ms",
        r.start_unix_ms as f64,
        Range::closed(0.0, MAX_START_UNIX_MS as f64),
    );
    c.field(
        "run.psid",
        f64::from(r.psid),
        Range::closed(0.0, f64::from(v2x_codec::wsmp::PSID_MAX)),
    );
    let sec = &s.security;
    c.field(
        "security.max_age_ms",
        sec.max_age_ms as f64,
        Range::closed(1.0, 3_600_000.0),
    );
    c.field("security.max_ahead_ms", sec.max_ahead_ms as f64, HOUR_MS);
    c.field(
        "security.verify_cpu_share",
        sec.verify_cpu_share,
        Range::above(0.0, 1.0),
    );
    c.field(
        "security.verify_cost_us",
        f64::from(sec.verify_cost_us),
        Range::closed(1.0, 1.0e6),
    );
    c.field(
        "security.chain_cost_us",
        f64::from(sec.chain_cost_us),
        Range::closed(0.0, 1.0e6),
    );
    c.field(
        "security.verify_queue_frames",
        f64::from(sec.verify_queue_frames),
        Range::closed(1.0, 65_536.0),
    );
    c.field(
        "security.certificate_cache_mib",
        f64::from(sec.certificate_cache_mib),
        Range::closed(1.0, 4096.0),
    );
    c.field(
        "security.key_table_mib",
        f64::from(sec.key_table_mib),
        Range::closed(0.0, 4096.0),
    );
    for (i, a) in s.attacker.iter().enumerate() {
        c.field(format!("attacker.{i}.position_m"), a.position_m, ALONG);
        c.field(
            format!("attacker.{i}.rate_hz"),
            a.rate_hz,
            Range::above(0.0, 100_000.0),
        );
        c.field(format!("attacker.{i}.delay_ms"), a.delay_ms as f64, HOUR_MS);
        c.field(format!("attacker.{i}.lead_m"), a.lead_m, OFFSET);
    }
    c.finish()
}

/// Collects the first field out of range.
#[derive(Debug, Default)]
struct Checker {
    first: Option<OutOfRange>,
}

impl Checker {
    fn field(&mut self, key: impl Into<String>, value: f64, range: Range) {
        if self.first.is_none() && !range.contains(value) {
            self.first = Some(OutOfRange {
                key: key.into(),
                value,
                range,
            });
        }
    }

    /// The keys an RSU and the UAV share, below `prefix` (`rsu.0`, `uav`).
    fn sender(&mut self, prefix: &str, tx_interval_ms: u64, validity_s: f64, noise_m: f64) {
        let key = |name: &str| format!("{prefix}.{name}");
        self.field(key("tx_interval_ms"), tx_interval_ms as f64, INTERVAL_MS);
        self.field(key("validity_s"), validity_s, VALIDITY);
        self.field(key("noise_m"), noise_m, NOISE);
    }

    fn finish(self) -> Result<(), OutOfRange> {
        self.first.map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_print_their_bounds_and_refuse_non_finite_values() {
        let r = Range::above(0.0, 20.0);
        assert_eq!(r.to_string(), "(0, 20]");
        assert!(r.contains(20.0) && !r.contains(0.0) && !r.contains(f64::NAN));
        assert!(!Range::closed(0.0, 1.0).contains(f64::INFINITY));
    }
}
