//! Plausibility of what a sender says: timestamps against the receiver's
//! clock and the message's validity, the sender's distance, and each queue's
//! positions, order and speeds against the road. Pure functions of the
//! message, the road and the receiver's time and place.

use dsh::QueueReport;
use v2x_codec::domain::{time, Queue, ReportHeader};
use v2x_node::wsm::{DropReason, Implausible};
use v2x_node::{GeoPos, Instant};
use v2x_scenario::{LatLon, Road};

/// Reports whose positions lie farther than this from the road are refused.
pub const MAX_OFF_ROAD_M: f64 = 100.0;
/// Senders farther than this are refused, whatever the link said: no DSRC
/// radio reaches that far.
pub const MAX_SENDER_DISTANCE_M: f64 = 5_000.0;
/// Clock skew tolerated before a timestamp counts as "in the future", in
/// wall seconds (the agent's [`crate::ObuParams::max_future_s`] is this in
/// scenario seconds: times the time scale).
pub const MAX_FUTURE_S: f64 = 1.0;

/// A header that passed [`check_header`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Timed {
    /// When the sender generated it (Unix ms).
    pub generated_ms: i64,
    /// Its age at `now` (s).
    pub age_s: f64,
}

impl Timed {
    /// The generation time in scenario seconds (from `epoch`), never later
    /// than `now`: a report is never fresher than its arrival, so a forged
    /// or skewed future timestamp (within the skew tolerated) cannot win
    /// fusion's freshness window over the genuine reports.
    pub fn generated_s(&self, epoch: Instant, now: Instant) -> f64 {
        let epoch_ms = (epoch.micros() / 1000) as i64;
        ((self.generated_ms - epoch_ms) as f64 / 1000.0)
            .min(now.saturating_since(epoch).as_secs_f64())
    }
}

/// Timestamp (not in the future, not older than its validity) and sender
/// distance from `here`.
pub(crate) fn check_header(
    now: Instant,
    header: &ReportHeader,
    here: &GeoPos,
    max_future_s: f64,
) -> Result<Timed, DropReason> {
    let now_ms = (now.micros() / 1000) as i64;
    let generated_ms = time::unix_ms_of(header.time_of_year_s, now_ms);
    let age_s = (now_ms - generated_ms) as f64 / 1000.0;
    if age_s < -max_future_s {
        return Err(DropReason::Implausible(Implausible::Future));
    }
    if age_s > f64::from(header.validity_s) {
        return Err(DropReason::Stale {
            age_s,
            validity_s: f64::from(header.validity_s),
        });
    }
    let sender_pos = GeoPos::new(
        header.sender_position.lat_deg,
        header.sender_position.lon_deg,
    );
    if here.distance_m(&sender_pos) > MAX_SENDER_DISTANCE_M {
        return Err(DropReason::Implausible(Implausible::SenderFar));
    }
    Ok(Timed {
        generated_ms,
        age_s,
    })
}

fn latlon(p: &v2x_codec::domain::Position) -> LatLon {
    LatLon {
        lat: p.lat_deg,
        lon: p.lon_deg,
    }
}

fn off_road_m(road: &Road, p: &v2x_codec::domain::Position) -> f64 {
    let on_road = road.position_at(road.along(latlon(p)));
    GeoPos::new(on_road.lat, on_road.lon).distance_m(&GeoPos::new(p.lat_deg, p.lon_deg))
}

/// The queues of a message from `source`, vouched for by `principal`
/// ([`QueueReport::principal`]), as DSH reports on the along-road axis,
/// each checked against `road`; `generated_s` is the generation time in
/// scenario seconds.
pub(crate) fn queue_reports(
    road: &Road,
    principal: u64,
    source: u32,
    generated_s: f64,
    validity_s: f64,
    queues: &[Queue],
) -> Result<Vec<QueueReport>, DropReason> {
    let v_lim = road.speed_limit_mps;
    let mut reports = Vec::with_capacity(queues.len());
    for q in queues {
        if off_road_m(road, &q.back) > MAX_OFF_ROAD_M || off_road_m(road, &q.front) > MAX_OFF_ROAD_M
        {
            return Err(DropReason::Implausible(Implausible::OffRoad));
        }
        let back_m = road.along(latlon(&q.back));
        let front_m = road.along(latlon(&q.front));
        if back_m > front_m + 1.0 {
            return Err(DropReason::Implausible(Implausible::BoqBehindFoq));
        }
        if q.speed_mps > v_lim + 1.0 {
            return Err(DropReason::Implausible(Implausible::QueueSpeed));
        }
        if q.growth_mps.is_some_and(|g| g.abs() > v_lim) {
            return Err(DropReason::Implausible(Implausible::Growth));
        }
        reports.push(QueueReport {
            source,
            principal,
            queue_id: u32::from(q.queue_id),
            generated_s,
            validity_s,
            back_m,
            front_m,
            speed_mps: q.speed_mps,
            growth_mps: q.growth_mps,
        });
    }
    Ok(reports)
}
