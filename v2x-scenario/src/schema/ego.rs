//! `[ego]`: the ego vehicle at t = 0 and what drives it.

use serde::{Deserialize, Serialize};

/// The ego vehicle at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ego {
    /// Along-road position (m).
    #[serde(default)]
    pub start_m: f64,
    /// Speed (m/s); also the driver's set speed, capped at the limit.
    pub speed_mps: f64,
    /// What drives it: the project's vehicle and driver models
    /// (`"model"`, the default), or SUMO (`"sumo"`, issue 18: one of the
    /// co-simulation's vehicles, departing at `start_m` and `speed_mps`
    /// at t = 0, driven by SUMO's car-following and the DSH advisory
    /// through `setSpeed`, scored against SUMO's queue; needs `[traffic]
    /// engine = "sumo"`).
    #[serde(default, skip_serializing_if = "EgoEngine::is_model")]
    pub engine: EgoEngine,
}

/// What drives the ego vehicle (`ego.engine`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EgoEngine {
    /// [`dsh::Vehicle`] and [`dsh::Driver`].
    #[default]
    Model,
    /// One of SUMO's vehicles.
    Sumo,
}

impl EgoEngine {
    fn is_model(&self) -> bool {
        *self == EgoEngine::Model
    }
}
