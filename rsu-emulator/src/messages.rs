//! The messages a sender builds from the queue it reports: QueueWarning,
//! SpeedHarmonization (with its advisory zones) and TravelerInformation,
//! each framed and queued for transmission.

use rand_distr::Distribution;
use v2x_codec::domain::{
    time, AdvisoryReason, AdvisoryZone, Position, Queue, QueueWarning, ReportHeader, SenderKind,
    SpeedHarmonization,
};
use v2x_codec::Message;
use v2x_node::wsm;
use v2x_node::{Instant, Transmit};

use crate::node::SenderNode;
use crate::params::Role;

/// Number and length of the advisory zones upstream of the BOQ.
const ZONES: usize = 3;
const ZONE_LENGTH_M: f64 = 300.0;

/// The queue one report carries.
#[derive(Debug, Clone, Copy)]
struct ReportedQueue {
    back_m: f64,
    front_m: f64,
    speed_mps: f64,
    growth_mps: f64,
    /// Measured (noisy or detected) rather than exact.
    measured: bool,
}

impl SenderNode {
    /// Sends the queue it reports now, in each form asked for (the same
    /// msgCnt and time: a receiver of both takes the TIM as a duplicate);
    /// with detection and no queue seen, nothing queue-related is sent.
    pub(crate) fn send_report(&mut self, now: Instant) {
        let t = self.scenario_s(now);
        if let Some(q) = self.report_queue(t) {
            self.send_queue(now, &q);
        }
    }

    /// Sends its SpeedHarmonization now, if it has advisories to give.
    pub(crate) fn send_speed_harmonization(&mut self, now: Instant) {
        if let Some(m) = self.speed_harmonization(now) {
            if self.send(now, self.psid, &m) {
                self.stats.speed_harmonizations_sent += 1;
            }
        }
    }

    /// The queue it reports at `t` (scenario s): its detector's, or the
    /// scripted truth's; `None` when its detector sees no queue.
    fn report_queue(&mut self, t: f64) -> Option<ReportedQueue> {
        match &mut self.detector {
            // A detected queue is never faster than the threshold; its back
            // moves no faster than the road's traffic (what receivers accept).
            Some(d) => {
                let v_lim = self.road.speed_limit_mps;
                d.detect(t).map(|q| ReportedQueue {
                    back_m: q.back_m,
                    front_m: q.front_m,
                    speed_mps: q.speed_mps.clamp(0.0, 100.0),
                    growth_mps: q.growth_mps.clamp(-v_lim, v_lim),
                    measured: true,
                })
            }
            None => {
                let truth = self.truth;
                let back = self.noisy(truth.back_at(t));
                let front = self.noisy(truth.front_at(t)).max(back);
                Some(ReportedQueue {
                    back_m: back,
                    front_m: front,
                    speed_mps: truth.speed_mps,
                    growth_mps: truth.growth_mps,
                    measured: self.noise.is_some(),
                })
            }
        }
    }

    fn noisy(&mut self, v: f64) -> f64 {
        match &self.noise {
            Some(n) => v + n.sample(&mut self.rng),
            None => v,
        }
    }

    fn header(&mut self, now: Instant) -> ReportHeader {
        let offset_ms = self
            .clock_step
            .filter(|c| now >= c.at)
            .map_or(0, |c| c.offset_ms);
        let unix_ms = (now.micros() / 1000) as i64 + offset_ms;
        let position = self.position_of(self.along_m);
        self.msg_cnt = (self.msg_cnt + 1) % 128;
        ReportHeader {
            msg_cnt: self.msg_cnt,
            id: self.id.0.into(),
            time_of_year_s: time::time_of_year_s(unix_ms),
            sender_kind: match self.role {
                Role::Rsu => SenderKind::Rsu,
                Role::Uav => SenderKind::UavObu,
            },
            sender_position: Position {
                elevation_m: Some(self.altitude_m),
                ..position
            },
            validity_s: self.validity_s,
        }
    }

    fn queue_warning(&mut self, now: Instant, q: &ReportedQueue) -> QueueWarning {
        let header = self.header(now);
        QueueWarning {
            header,
            queues: vec![Queue {
                queue_id: 1,
                back: self.position_of(q.back_m),
                front: self.position_of(q.front_m.max(q.back_m)),
                speed_mps: q.speed_mps,
                growth_mps: Some(q.growth_mps),
                confidence_pct: Some(if q.measured { 80 } else { 95 }),
            }],
        }
    }

    /// INFLO-style advisories: the queue itself at queue speed, and zones
    /// upstream of the BOQ stepping up toward the speed limit.
    fn speed_harmonization(&mut self, now: Instant) -> Option<Message> {
        let zones = self.zones(now)?;
        let header = self.header(now);
        Some(Message::SpeedHarmonization(SpeedHarmonization {
            header,
            zones,
        }))
    }

    /// The advisory zones: of the scripted truth, or of the detector's last
    /// queue (none when it sees none).
    fn zones(&self, now: Instant) -> Option<Vec<AdvisoryZone>> {
        let t = self.scenario_s(now);
        let (back, front, speed) = match &self.detector {
            Some(d) => {
                let (_, q) = d.last()?;
                (q.back_m, q.front_m, (q.speed_mps / 0.02).round() * 0.02)
            }
            None => {
                let truth = self.truth;
                (truth.back_at(t), truth.front_at(t), truth.speed_mps)
            }
        };
        let v_lim = self.road.speed_limit_mps;
        let mut zones = vec![AdvisoryZone {
            zone_id: 0,
            start: self.position_of(back),
            end: self.position_of(front),
            speed_mps: speed,
            reason: AdvisoryReason::QueueAhead,
        }];
        for i in 0..ZONES {
            let end = back - ZONE_LENGTH_M * i as f64;
            let speed = speed + (v_lim - speed) * (i + 1) as f64 / (ZONES + 1) as f64;
            zones.push(AdvisoryZone {
                zone_id: (i + 1) as u8,
                start: self.position_of(end - ZONE_LENGTH_M),
                end: self.position_of(end),
                speed_mps: (speed / 0.02).round() * 0.02,
                reason: AdvisoryReason::QueueAhead,
            });
        }
        Some(zones)
    }

    /// Queues `message` for transmission; false (counted in
    /// `encode_errors`) when it cannot be encoded.
    fn send(&mut self, now: Instant, psid: u32, message: &Message) -> bool {
        self.seq = self.seq.wrapping_add(1);
        let meta = self.tx_meta(now, self.seq, self.channel);
        match wsm::build_wsm_secured(&meta, psid, message, &mut self.outbound) {
            Ok(wsm) => {
                self.outbox.push_back(Transmit { meta, wsm });
                true
            }
            // Every value is derived from a validated scenario; an encode
            // failure is a bug worth seeing, not a reason to stop.
            Err(e) => {
                self.stats.encode_errors += 1;
                tracing::error!(node = self.id.0, error = %e, "cannot encode");
                false
            }
        }
    }

    /// Sends the QueueWarning and TIM of `q`, those it is asked to send.
    fn send_queue(&mut self, now: Instant, q: &ReportedQueue) {
        let qw = self.queue_warning(now, q);
        if self.sends.queue_warning && self.send(now, self.psid, &Message::QueueWarning(qw.clone()))
        {
            self.stats.queue_warnings_sent += 1;
        }
        if self.sends.tim {
            let zones = if self.zones_due {
                self.zones(now).unwrap_or_default()
            } else {
                Vec::new()
            };
            self.zones_due = false;
            match qw.to_tim(&zones) {
                Ok(tim) => {
                    if self.send(now, self.tim_psid, &Message::TravelerInformation(tim)) {
                        self.stats.tims_sent += 1;
                    }
                }
                Err(e) => {
                    self.stats.encode_errors += 1;
                    tracing::error!(node = self.id.0, error = %e, "cannot make the TIM");
                }
            }
        }
    }
}
