//! When a sender acts: the [`Node`] its runner drives, with the timers of
//! its QueueWarnings and SpeedHarmonizations and a UAV's flight between
//! them.

use std::time::Duration;

use bytes::Bytes;

use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, Transmit};

use crate::node::SenderNode;
use crate::params::Role;

/// Interval between SpeedHarmonization broadcasts (INFLO SPD-HARM updates
/// its advisories far less often than Q-WARN).
pub const SPEED_HARMONIZATION_INTERVAL: Duration = Duration::from_secs(1);

impl SenderNode {
    /// Moves the UAV toward its hover point over the (moving) BOQ.
    fn fly(&mut self, now: Instant) {
        if self.role != Role::Uav {
            return;
        }
        let dt = now.saturating_since(self.last_move).as_secs_f64();
        self.last_move = now;
        // Over the back of queue: the scripted one, or the one its camera
        // detects; back to its station (where it started) while it
        // detects none.
        let target = match (&self.camera, &self.detector) {
            (Some(_), Some(d)) => d
                .last()
                .map_or(self.station_m, |(_, q)| q.back_m + self.hover_offset_m),
            _ => self.truth.back_at(self.scenario_s(now)) + self.hover_offset_m,
        };
        let step = self.uav_speed_mps * dt;
        let gap = target - self.along_m;
        self.along_m += gap.clamp(-step, step);
    }
}

impl Node for SenderNode {
    fn id(&self) -> NodeId {
        self.id
    }

    fn position(&self) -> GeoPos {
        self.antenna()
    }

    fn handle_receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) {
        self.receive(now, rx, wsm);
    }

    fn accepted_last(&self) -> bool {
        self.accepted_last
    }

    fn poll_transmit(&mut self, _now: Instant) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    fn poll_accepted(&mut self) -> Option<Bytes> {
        self.accepted.pop_front()
    }

    fn poll_deadline(&self) -> Option<Instant> {
        Some(self.next_sh.map_or(self.next_qw, |sh| sh.min(self.next_qw)))
    }

    fn poll_timeout(&self) -> Option<Instant> {
        let own = self.next_sh.map_or(self.next_qw, |sh| sh.min(self.next_qw));
        Some(self.receive.next_work().map_or(own, |v| v.min(own)))
    }

    fn handle_timeout(&mut self, now: Instant) {
        let first = self.receive.verifies_first();
        if first {
            self.drain_verified(now);
        }
        self.timers(now);
        if !first {
            self.drain_verified(now);
        }
    }
}

impl SenderNode {
    /// Its broadcasts due at `now`.
    fn timers(&mut self, now: Instant) {
        self.fly(now);
        let sh_due = self.next_sh.is_some_and(|sh| now >= sh);
        self.zones_due |= sh_due && self.sends.tim;
        if now >= self.next_qw {
            self.send_report(now);
            self.next_qw = next_after(self.next_qw, now, self.tx_interval);
        }
        if let Some(sh) = self.next_sh {
            if now >= sh {
                if self.sends.speed_harmonization {
                    self.send_speed_harmonization(now);
                }
                self.next_sh = Some(next_after(sh, now, SPEED_HARMONIZATION_INTERVAL));
            }
        }
    }
}

/// The first of `due`, `due + interval`, `due + 2 interval`… later than
/// `now`: when a timer that fired at `now` fires next.
fn next_after(due: Instant, now: Instant, interval: Duration) -> Instant {
    let mut next = due;
    while next <= now {
        next = next + interval;
    }
    next
}
