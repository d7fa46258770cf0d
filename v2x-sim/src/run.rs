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
    if scenario.link.model == LinkModel::Ideal {
        return Ok(ProfileRun {
            profile,
            result: dsh::simulate(&scenario.sim_config(profile)),
            emulation: None,
        });
    }
    let mut world = World::new(scenario, profile, pcap)?;
    world.run()?;
    let mut e = world.finish();
    let result = SimResult {
        samples: std::mem::take(&mut e.samples),
        metrics: e.metrics.clone(),
        activation: e.activation,
    };
    Ok(ProfileRun {
        profile,
        result,
        emulation: Some(e),
    })
}
