//! One profile on one scenario: the emulated world, or DSH on ideal
//! information when `link.model = "ideal"`. `v2x run`, `v2x sweep` and the
//! tests all come through here, so "ideal" means one thing everywhere: the
//! link bypassed, the OBU handed the true queue (aged by `info.age_s`) every
//! `info.interval_s` once it is within the activation range.

use dsh::{Profile, SimResult};
use v2x_scenario::{LinkModel, Scenario};

use crate::report::{LinkReport, RunReport};
use crate::world::{Emulation, World, WorldError};

/// One finished run.
#[derive(Debug)]
pub struct ProfileRun {
    /// Profile.
    pub profile: Profile,
    /// Samples and metrics.
    pub result: SimResult,
    /// Messages, senders, link counters and pcaps, when the link was emulated.
    pub emulation: Option<Emulation>,
}

impl ProfileRun {
    /// Its `metrics.json`.
    pub fn report(&self) -> RunReport {
        let mut report = RunReport::metrics_only(self.result.metrics.clone());
        if let Some(e) = &self.emulation {
            report.messages = Some(e.messages.clone());
            report.senders = Some(e.senders.clone());
            report.attackers = (!e.attackers.is_empty()).then(|| e.attackers.clone());
            report.link = Some(LinkReport::Medium(e.medium.clone()));
            report.traffic = e.traffic_report.clone();
            report.background = e
                .traffic
                .clone()
                .filter(|t| t.bsm_sent > 0 || t.received > 0);
            report = report.with_keys(e.keys.as_ref());
        }
        report
    }
}

/// Runs `profile` on `scenario` (pure: no files); `pcap` keeps every node's
/// capture in memory.
pub fn run_profile(
    scenario: &Scenario,
    profile: Profile,
    pcap: bool,
) -> Result<ProfileRun, WorldError> {
    match run_profile_partial(scenario, profile, pcap)? {
        (run, None) => Ok(run),
        (_, Some(stopped)) => Err(stopped.error),
    }
}

/// Why a run stopped before its end, and when (the why is its source:
/// [`error_text`] gives both).
#[derive(Debug, thiserror::Error)]
#[error("stopped at t = {t_s:.1} s")]
pub struct Stopped {
    /// The scenario time of the last step (s).
    pub t_s: f64,
    /// What failed (SUMO exited, a TraCI exchange).
    #[source]
    pub error: WorldError,
}

/// As [`run_profile`], keeping what ran when the world fails mid-run (SUMO
/// killed, a broken TraCI exchange): the run up to its last step, and why
/// and when it stopped. A world that cannot be built is still an error.
pub fn run_profile_partial(
    scenario: &Scenario,
    profile: Profile,
    pcap: bool,
) -> Result<(ProfileRun, Option<Stopped>), WorldError> {
    if scenario.link.model == LinkModel::Ideal {
        let run = ProfileRun {
            profile,
            result: dsh::simulate(&scenario.sim_config(profile)),
            emulation: None,
        };
        return Ok((run, None));
    }
    let mut world = World::new(scenario, profile, pcap)?;
    let stopped = world.run().err().map(|error| Stopped {
        t_s: world
            .now()
            .saturating_since(crate::world::virtual_epoch(scenario))
            .as_secs_f64(),
        error,
    });
    let mut e = world.finish();
    let result = SimResult {
        samples: std::mem::take(&mut e.samples),
        metrics: e.metrics.clone(),
        activation: e.activation,
    };
    let run = ProfileRun {
        profile,
        result,
        emulation: Some(e),
    };
    Ok((run, stopped))
}

/// `error` and its sources, joined by ": ", each source left out when the
/// message before it already ends with it (an error that prints its
/// source's text as well as returning it).
pub fn error_text(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(e) = source {
        let m = e.to_string();
        if !text.ends_with(&m) {
            text.push_str(": ");
            text.push_str(&m);
        }
        source = e.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_text_names_each_cause_once() {
        let stopped = Stopped {
            t_s: 36.14,
            error: WorldError::TempDir(std::io::Error::other("disk full")),
        };
        assert_eq!(
            error_text(&stopped),
            "stopped at t = 36.1 s: SUMO traffic: cannot create a temporary folder: disk full"
        );
        let sumo = WorldError::Sumo(v2x_traci::SumoError::NotSumo);
        assert_eq!(
            error_text(&sumo),
            "SUMO traffic: the scenario has no [traffic] table with engine = \"sumo\""
        );
    }
}
