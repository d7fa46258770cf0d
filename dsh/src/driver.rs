//! The human driver: the no-DSH baseline, and who drives whenever DSH has no valid
//! information (DESIGN.md section 5, "No DSH").
//!
//! The driver keeps the set speed until the BOQ is within sight distance, reacts after a
//! perception-reaction time, then brakes at the constant deceleration that reaches `v_q`
//! at the BOQ from where the car then is (recomputed every step, capped), follows the
//! queue, and after the FOQ accelerates back to the set speed. The driver sees the real
//! queue (ground truth), not the messages.

use serde::{Deserialize, Serialize};

/// Driver parameters; defaults are DESIGN.md section 5's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriverParams {
    /// Distance (m) at which the driver sees the BOQ: 100.
    pub sight_distance_m: f64,
    /// Perception-reaction time (s): 1.5, a common design value.
    pub reaction_time_s: f64,
    /// Cap on the braking deceleration (m/s^2, positive): 8.0.
    pub max_decel_mps2: f64,
    /// Acceleration (m/s^2) back to the set speed after the FOQ (and any speed-up): 1.5.
    pub recovery_accel_mps2: f64,
    /// Gain (1/s) with which the driver holds a speed (cruise, in queue): 1.0.
    pub kp_per_s: f64,
    /// Gentle deceleration limit (m/s^2) while holding a speed: 3.0.
    pub hold_decel_mps2: f64,
}

impl Default for DriverParams {
    fn default() -> Self {
        Self {
            sight_distance_m: 100.0,
            reaction_time_s: 1.5,
            max_decel_mps2: 8.0,
            recovery_accel_mps2: 1.5,
            kp_per_s: 1.0,
            hold_decel_mps2: 3.0,
        }
    }
}

/// What the driver is doing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "state")]
pub enum DriverState {
    /// Holding the set speed.
    Cruise,
    /// Has seen the BOQ at `since_s` and not yet reacted.
    Reacting {
        /// When the BOQ came into sight.
        since_s: f64,
    },
    /// Braking toward `v_q` at the BOQ.
    Braking,
    /// Following the queue at its speed.
    InQueue,
}

/// The real queue as the driver sees it, at the current time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenQueue {
    /// BOQ (m).
    pub back_m: f64,
    /// FOQ (m).
    pub front_m: f64,
    /// Speed in the queue (m/s).
    pub speed_mps: f64,
}

/// A driver command: the acceleration the driver asks for and the speed they aim at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverCommand {
    /// Acceleration command (m/s^2), into the actuator lag.
    pub a_cmd: f64,
    /// The speed the driver is aiming at (for plots: the no-DSH "reference").
    pub v_des: f64,
}

/// The driver model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driver {
    /// Parameters.
    pub params: DriverParams,
    /// Speed held when nothing is in the way (m/s).
    pub set_speed_mps: f64,
    /// Current state.
    pub state: DriverState,
}

impl Driver {
    /// A cruising driver.
    pub fn new(params: DriverParams, set_speed_mps: f64) -> Self {
        Self {
            params,
            set_speed_mps,
            state: DriverState::Cruise,
        }
    }

    fn hold(&self, v: f64, target: f64) -> f64 {
        let p = &self.params;
        (p.kp_per_s * (target - v)).clamp(-p.hold_decel_mps2, p.recovery_accel_mps2)
    }

    /// One control step at time `now_s`, position `d`, speed `v`, with the queue ahead (if
    /// any) as it really is now.
    pub fn command(
        &mut self,
        now_s: f64,
        d: f64,
        v: f64,
        queue: Option<SeenQueue>,
    ) -> DriverCommand {
        let p = self.params;
        // Leave the queue states when the queue is gone or behind.
        let q = match queue {
            Some(q) if d <= q.front_m => q,
            _ => {
                self.state = DriverState::Cruise;
                return DriverCommand {
                    a_cmd: self.hold(v, self.set_speed_mps),
                    v_des: self.set_speed_mps,
                };
            }
        };
        let gap = q.back_m - d;
        loop {
            match self.state {
                DriverState::Cruise => {
                    if gap <= 0.0 {
                        self.state = DriverState::InQueue;
                        continue;
                    }
                    if gap <= p.sight_distance_m && v > q.speed_mps {
                        self.state = DriverState::Reacting { since_s: now_s };
                        continue;
                    }
                    return DriverCommand {
                        a_cmd: self.hold(v, self.set_speed_mps),
                        v_des: self.set_speed_mps,
                    };
                }
                DriverState::Reacting { since_s } => {
                    if now_s - since_s >= p.reaction_time_s - 1e-9 {
                        self.state = DriverState::Braking;
                        continue;
                    }
                    if gap <= 0.0 {
                        self.state = DriverState::InQueue;
                        continue;
                    }
                    return DriverCommand {
                        a_cmd: self.hold(v, self.set_speed_mps),
                        v_des: self.set_speed_mps,
                    };
                }
                DriverState::Braking => {
                    if gap <= 0.0 || v <= q.speed_mps {
                        self.state = DriverState::InQueue;
                        continue;
                    }
                    let need = (v * v - q.speed_mps * q.speed_mps) / (2.0 * gap);
                    return DriverCommand {
                        a_cmd: -need.min(p.max_decel_mps2),
                        v_des: q.speed_mps,
                    };
                }
                DriverState::InQueue => {
                    return DriverCommand {
                        a_cmd: self.hold(v, q.speed_mps.min(self.set_speed_mps)),
                        v_des: q.speed_mps,
                    };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reacts_after_the_reaction_time_then_brakes_kinematically() {
        let mut drv = Driver::new(DriverParams::default(), 25.0);
        let q = SeenQueue {
            back_m: 1000.0,
            front_m: 1500.0,
            speed_mps: 5.0,
        };
        // Out of sight: cruise.
        let c = drv.command(0.0, 800.0, 25.0, Some(q));
        assert_eq!(c.a_cmd, 0.0);
        assert_eq!(drv.state, DriverState::Cruise);
        // In sight: reacting, still no braking.
        let c = drv.command(1.0, 900.0, 25.0, Some(q));
        assert_eq!(c.a_cmd, 0.0);
        assert!(matches!(drv.state, DriverState::Reacting { .. }));
        // 1.5 s later: braking at (v^2 - vq^2) / (2 gap).
        let c = drv.command(2.5, 937.5, 25.0, Some(q));
        assert_eq!(drv.state, DriverState::Braking);
        assert!((c.a_cmd + 600.0 / 125.0).abs() < 1e-9);
        // Past the FOQ: cruise again.
        drv.command(100.0, 1600.0, 5.0, Some(q));
        assert_eq!(drv.state, DriverState::Cruise);
    }

    #[test]
    fn braking_is_capped() {
        let mut drv = Driver::new(DriverParams::default(), 25.0);
        drv.state = DriverState::Braking;
        let q = SeenQueue {
            back_m: 10.0,
            front_m: 500.0,
            speed_mps: 0.0,
        };
        assert_eq!(drv.command(0.0, 0.0, 30.0, Some(q)).a_cmd, -8.0);
    }
}
