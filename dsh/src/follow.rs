//! DSH on a vehicle that a traffic simulation drives (issue 18: SUMO's
//! DSH-equipped vehicles and the ego as one of SUMO's vehicles): which
//! speed commands the simulation gets from the planner's guidance.
//!
//! The advisory holds on the approach to the queue ([`Phase::Approach`]);
//! in the queue, after it, and without a plan the simulation's own driver
//! model drives. There the advisory is the queue's reported speed and then
//! the recovery profile, and a simulation's speed command (SUMO's
//! `setSpeed`) caps the vehicle at it even when the queue ahead discharges
//! faster: with every vehicle capped through queue and recovery, one
//! `sumo.toml` run passed 1293 veh/h through the bottleneck instead of
//! 2508.

use serde::Serialize;

use crate::planner::{Guidance, Phase};

/// A follower faster than the advisory in force by more than this (m/s)
/// did not follow it ([`FollowStats::over_advisory_steps`]).
pub const OVER_ADVISORY_MPS: f64 = 1.0;

/// Advisories closer than this (m/s) to the one in force are not sent
/// again: a TraCI round trip costs more than a centimetre per second.
pub const COMMAND_RESOLUTION_MPS: f64 = 0.05;

/// What a DSH-equipped vehicle asks of the traffic simulation that drives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedCommand {
    /// Hold this speed (m/s): the advisory.
    Set(f64),
    /// No plan holds: back to the simulation's own driver model.
    Release,
}

/// What a [`Follower`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FollowStats {
    /// Speed commands sent (advisories and releases).
    pub commands: u64,
    /// Steps with an advisory on the approach.
    pub advised_steps: u64,
    /// Of the steps with an advisory in force, those where the vehicle was
    /// more than [`OVER_ADVISORY_MPS`] faster than it.
    pub over_advisory_steps: u64,
}

impl FollowStats {
    /// Adds `o`'s counts.
    pub fn add(&mut self, o: &FollowStats) {
        self.commands += o.commands;
        self.advised_steps += o.advised_steps;
        self.over_advisory_steps += o.over_advisory_steps;
    }
}

/// The speed commands of one driven vehicle; see the module docs.
#[derive(Debug, Clone, Default)]
pub struct Follower {
    /// The speed in force (`None`: the simulation's driver model drives).
    in_force: Option<f64>,
    stats: FollowStats,
}

impl Follower {
    /// The command for this step, if anything must change: the planner's
    /// `guidance` in `phase` (both from this step's update) for a vehicle
    /// at `v_mps`.
    pub fn command(
        &mut self,
        phase: Phase,
        guidance: Guidance,
        v_mps: f64,
    ) -> Option<SpeedCommand> {
        if self
            .in_force
            .is_some_and(|v_cmd| v_mps > v_cmd + OVER_ADVISORY_MPS)
        {
            self.stats.over_advisory_steps += 1;
        }
        let guidance = match phase {
            Phase::Approach => guidance,
            _ => Guidance::Driver,
        };
        match (guidance, self.in_force) {
            (Guidance::Advisory { v_ref }, in_force) => {
                self.stats.advised_steps += 1;
                let v_ref = v_ref.max(0.0);
                if in_force.is_some_and(|v| (v - v_ref).abs() < COMMAND_RESOLUTION_MPS) {
                    return None;
                }
                self.in_force = Some(v_ref);
                self.stats.commands += 1;
                Some(SpeedCommand::Set(v_ref))
            }
            (Guidance::Driver, Some(_)) => {
                self.in_force = None;
                self.stats.commands += 1;
                Some(SpeedCommand::Release)
            }
            (Guidance::Driver, None) => None,
        }
    }

    /// The advisory in force, if any.
    pub fn in_force(&self) -> Option<f64> {
        self.in_force
    }

    /// Its counters.
    pub fn stats(&self) -> &FollowStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_on_the_approach_only_and_only_when_they_change() {
        let mut f = Follower::default();
        let adv = |v_ref| Guidance::Advisory { v_ref };
        // Cruise: nothing to say.
        assert_eq!(f.command(Phase::Cruise, Guidance::Driver, 25.0), None);
        assert_eq!(
            f.command(Phase::Approach, adv(24.0), 25.0),
            Some(SpeedCommand::Set(24.0))
        );
        // Within the resolution of the one in force: not sent again.
        assert_eq!(f.command(Phase::Approach, adv(23.97), 24.5), None);
        assert_eq!(f.in_force(), Some(24.0));
        // 26 m/s against 24 in force: not followed.
        assert_eq!(
            f.command(Phase::Approach, adv(20.0), 26.0),
            Some(SpeedCommand::Set(20.0))
        );
        // In the queue the simulation drives again, even with an advisory.
        assert_eq!(
            f.command(Phase::InQueue, adv(5.0), 6.0),
            Some(SpeedCommand::Release)
        );
        assert_eq!(f.command(Phase::Recovery, adv(10.0), 8.0), None);
        // A negative advisory is a stop.
        assert_eq!(
            f.command(Phase::Approach, adv(-0.3), 1.0),
            Some(SpeedCommand::Set(0.0))
        );
        assert_eq!(
            *f.stats(),
            FollowStats {
                commands: 4,
                advised_steps: 4,
                over_advisory_steps: 1,
            }
        );
    }
}
