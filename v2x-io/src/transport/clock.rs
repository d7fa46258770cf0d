//! The clocks of the transport: the wire clock ([`unix_now`], microseconds
//! since the Unix epoch, so processes agree on `tx_time`), the scenario's
//! clock on it ([`Clock`], scaled for `--time-scale`, run from the monotonic
//! clock), and waiting for a time to the microsecond ([`hold_until`]).

use std::time::{SystemTime, UNIX_EPOCH};

use v2x_node::types::Instant;

/// The current time on the wire clock: microseconds since the Unix epoch.
pub fn unix_now() -> Instant {
    let since = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Instant(since.as_micros().min(u128::from(u64::MAX)) as u64)
}

/// The emulation clock: scenario time runs `scale` times as fast as the wall
/// clock from `start` (Unix µs), so processes given the same `--start-at`
/// and `--time-scale` agree on it. At scale 1 it is the wall clock.
///
/// The wall clock is read once, when the clock is made; from then on time
/// advances on the monotonic clock, so a step of the system clock (an
/// operator, a misconfigured NTP) cannot make every later frame look "from
/// the future" or stall the timers (issue 13). [`Clock::wall_drift_us`]
/// shows how far the system clock has moved since, for detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The common epoch, Unix µs.
    pub start: Instant,
    /// Scenario seconds per wall second.
    pub scale: f64,
    /// The wall time (Unix µs) when the clock was made...
    anchor_wall: Instant,
    /// ...and the monotonic time then.
    anchor_mono: std::time::Instant,
}

impl Clock {
    /// Scenario time zero at `start` (Unix µs), running `scale` times the
    /// wall clock.
    pub fn new(start: Instant, scale: f64) -> Self {
        Clock {
            start,
            scale,
            anchor_wall: unix_now(),
            anchor_mono: std::time::Instant::now(),
        }
    }

    /// The system clock itself.
    pub fn system() -> Self {
        Self::new(Instant::ZERO, 1.0)
    }

    /// The clock time at wall time `wall`.
    pub fn at_wall(&self, wall: Instant) -> Instant {
        let offset = (wall.0 as f64 - self.start.0 as f64) * self.scale;
        Instant((self.start.0 as f64 + offset).max(0.0) as u64)
    }

    /// The wall time (Unix µs) `elapsed` after the clock was made, on the
    /// monotonic clock.
    pub fn wall_after(&self, elapsed: std::time::Duration) -> Instant {
        self.anchor_wall + elapsed
    }

    /// The clock time now.
    pub fn now(&self) -> Instant {
        self.at_wall(self.wall_after(self.anchor_mono.elapsed()))
    }

    /// How far the system clock has moved from the monotonic one since the
    /// clock was made (µs, positive: ahead).
    pub fn wall_drift_us(&self) -> i64 {
        let mono = self.wall_after(self.anchor_mono.elapsed());
        unix_now().0 as i64 - mono.0 as i64
    }

    /// The monotonic instant at which the clock shows `at` (computed, not
    /// read: the clock is a pure function of the monotonic clock).
    pub fn mono_at(&self, at: Instant) -> std::time::Instant {
        let scale = self.scale.max(f64::MIN_POSITIVE);
        let wall = self.start.0 as f64 + (at.0 as f64 - self.start.0 as f64) / scale;
        let from_anchor = wall - self.anchor_wall.0 as f64;
        let offset = std::time::Duration::from_micros(from_anchor.abs().min(1e15) as u64);
        if from_anchor >= 0.0 {
            self.anchor_mono
                .checked_add(offset)
                .unwrap_or(self.anchor_mono + std::time::Duration::from_secs(1 << 30))
        } else {
            self.anchor_mono
                .checked_sub(offset)
                .unwrap_or(self.anchor_mono)
        }
    }

    /// Wall time until the clock shows `at` (zero if it already has).
    pub fn wall_until(&self, at: Instant) -> std::time::Duration {
        at.saturating_since(self.now())
            .div_f64(self.scale.max(f64::MIN_POSITIVE))
    }

    /// A wall-time tolerance expressed in clock time.
    pub fn scaled(&self, wall: std::time::Duration) -> std::time::Duration {
        wall.mul_f64(self.scale.max(0.0))
    }
}

/// Returns at `due`, not before. Far (a time scale below 1): tokio's timer,
/// late by up to a millisecond. Near: the thread sleeps (timer slack 1 ns)
/// to `spin` before the time and spins the rest. The sleep blocks this
/// task's worker, at most `handover_lead`.
pub(super) async fn hold_until(due: std::time::Instant, spin: std::time::Duration) {
    let far = std::time::Duration::from_millis(2);
    while let Some(left) = due.checked_duration_since(std::time::Instant::now()) {
        if left > far {
            tokio::time::sleep(left - far).await;
        } else {
            #[cfg(target_os = "linux")]
            sleep_until(due, spin);
            #[cfg(not(target_os = "linux"))]
            {
                if left > spin {
                    std::thread::sleep(left - spin);
                }
                while std::time::Instant::now() < due {
                    std::hint::spin_loop();
                }
            }
        }
    }
}

/// Blocks the calling thread until `deadline`: sleeps (timer slack 1 ns)
/// to `spin` before it, then spins. The larger `spin`, the more a late
/// wake-up (a loaded machine) is absorbed, at the cost of that much CPU.
#[cfg(target_os = "linux")]
pub fn sleep_until(deadline: std::time::Instant, spin: std::time::Duration) {
    let now = std::time::Instant::now();
    if deadline > now + spin {
        let _ = nix::sys::prctl::set_timerslack(1);
        std::thread::sleep(deadline - now - spin);
    }
    spin_until(deadline);
}

/// Busy-waits on the monotonic clock until `deadline`.
pub(super) fn spin_until(deadline: std::time::Instant) {
    while std::time::Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Converts a clock time to a tokio deadline.
pub(super) fn deadline(clock: &Clock, at: Instant) -> tokio::time::Instant {
    tokio::time::Instant::now() + clock.wall_until(at)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_clock_runs_on_the_monotonic_clock_from_its_anchor() {
        let c = Clock::new(Instant::from_millis(1_000), 10.0);
        // Scenario time is a pure function of monotonic elapsed time.
        let w = c.wall_after(Duration::from_millis(250));
        assert_eq!(w, c.anchor_wall + Duration::from_millis(250));
        let a = c.now();
        let b = c.now();
        assert!(b >= a, "monotonic");
        assert_eq!(
            c.scaled(Duration::from_millis(150)),
            Duration::from_millis(1_500)
        );
        // Nothing stepped the system clock during this test.
        assert!(c.wall_drift_us().abs() < 50_000, "{}", c.wall_drift_us());
    }
}
