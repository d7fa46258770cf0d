//! The scenario schema (DESIGN.md section 5): the serde structs of a scenario file,
//! their defaults, and the parameter sets the runners derive from them. Every key is
//! documented in `scenarios/mil.toml`, except the rarer `[link]` keys (pair overrides,
//! path loss, reordering), documented on [`v2x_radio::config::LinkConfig`]. Checks that
//! serde cannot make are in [`crate::validate`].

mod dsh_table;
mod ego;
mod road;
mod run;
mod senders;
mod traffic;

use serde::{Deserialize, Serialize};

use crate::security::{Attacker, SecurityTable};

pub use dsh_table::DshTable;
pub use ego::{Ego, EgoEngine};
pub use road::{Queue, Road};
pub use run::Run;
pub use senders::{Detection, DetectionSource, Rsu, Uav, UavDetection};
pub use traffic::{
    Bottleneck, BottleneckKind, Congestion, CongestionAlgorithm, Traffic, TrafficEngine,
    TrafficReceive,
};

/// The `[link]` table and its parts are the link crate's, so that every tool reads it
/// the same way.
pub use v2x_radio::config::{Gilbert, Jitter, LinkConfig, LinkModel, Outage, PairOverride};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name; `v2x run` writes to `out/<name>/` by default.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The road.
    pub road: Road,
    /// The ego vehicle at t = 0.
    pub ego: Ego,
    /// The real queue (ground truth).
    pub queue: Queue,
    /// Roadside units.
    #[serde(default)]
    pub rsu: Vec<Rsu>,
    /// The UAV-borne OBU, if any.
    #[serde(default)]
    pub uav: Option<Uav>,
    /// Background traffic: vehicles that drive the road at constant speed
    /// and broadcast BSMs; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traffic: Option<Traffic>,
    /// The emulated DSRC link (DESIGN.md section 4); `model = "ideal"` bypasses it for
    /// the `[info]` source.
    #[serde(default)]
    pub link: LinkConfig,
    /// The ideal information source, used only with `link.model = "ideal"`.
    #[serde(default)]
    pub info: dsh::IdealInfo,
    /// DSH.
    #[serde(default)]
    pub dsh: DshTable,
    /// Vehicle model.
    #[serde(default)]
    pub vehicle: dsh::VehicleParams,
    /// Driver model.
    #[serde(default)]
    pub driver: dsh::DriverParams,
    /// Run control.
    #[serde(default)]
    pub run: Run,
    /// IEEE 1609.2: signed (default) or unsecured, the PKI, the receivers'
    /// generationTime window.
    #[serde(default)]
    pub security: SecurityTable,
    /// Attackers on the road (default none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attacker: Vec<Attacker>,
    /// Congestion control of the `[traffic]` cars' BSMs (default off).
    #[serde(default, skip_serializing_if = "Congestion::is_off")]
    pub congestion: Congestion,
}

impl Scenario {
    /// The `[traffic]` table when SUMO drives it.
    pub(crate) fn sumo_traffic(&self) -> Option<&Traffic> {
        self.traffic
            .as_ref()
            .filter(|t| t.engine == TrafficEngine::Sumo)
    }

    /// The SUMO freeway's extent along the road `(from_m, to_m)`.
    pub fn sumo_extent(&self) -> Option<(f64, f64)> {
        let t = self.sumo_traffic()?;
        Some((
            t.from_m.unwrap_or(0.0),
            t.to_m.unwrap_or_else(|| self.end_m()),
        ))
    }
}

impl Scenario {
    /// End of the scored section (m).
    pub fn end_m(&self) -> f64 {
        self.run.end_m.unwrap_or(self.queue.front_m + 1000.0)
    }

    /// The real queue as a function of time.
    pub fn queue_truth(&self) -> dsh::QueueTruth {
        dsh::QueueTruth {
            back_m: self.queue.back_m,
            front_m: self.queue.front_m,
            speed_mps: self.queue.speed_mps,
            growth_mps: self.queue.growth_mps,
        }
    }

    /// The closed-loop configuration for `profile`: planner, vehicle, driver, start, the
    /// real queue and run length (its `info` matters only with ideal information).
    pub fn sim_config(&self, profile: dsh::Profile) -> dsh::SimConfig {
        dsh::SimConfig {
            profile,
            dsh: self.dsh.params(),
            vehicle: self.vehicle,
            driver: self.driver,
            speed_limit_mps: self.road.speed_limit_mps,
            start_m: self.ego.start_m,
            start_speed_mps: self.ego.speed_mps,
            queue: self.queue_truth(),
            info: self.info,
            duration_s: self.run.duration_s,
            dt_s: self.run.dt_s,
            end_m: self.end_m(),
        }
    }
}
