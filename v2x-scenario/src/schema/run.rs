//! `[run]`: run control.

use serde::{Deserialize, Serialize};

/// The `[run]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Run {
    /// Longest run (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Seed of every random draw (link, noise).
    pub seed: u64,
    /// End of the scored section (m); the run stops when the car passes it. Default:
    /// 1000 m past the FOQ.
    pub end_m: Option<f64>,
    /// Scenario time zero on the virtual clock of `v2x run`, Unix ms (message
    /// timestamps are derived from it). Default 2026-01-01T00:00:00Z.
    pub start_unix_ms: u64,
    /// PSID of the QueueWarning and SpeedHarmonization WSMs. Default 0x20, the
    /// BSM's: Wireshark hands only PSIDs 0x20 and 0x82 to its 1609.2
    /// dissector, as INFLO's relay relied on.
    pub psid: u32,
}

impl Default for Run {
    fn default() -> Self {
        Self {
            duration_s: 400.0,
            dt_s: 0.01,
            seed: 1,
            end_m: None,
            start_unix_ms: 1_767_225_600_000,
            psid: 0x20,
        }
    }
}
