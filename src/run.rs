//! `v2x run`: placeholder until the dsh crate lands.
use anyhow::bail;

/// Arguments of `v2x run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    pub scenario: std::path::PathBuf,
}

/// Runs a scenario.
pub fn execute(_args: RunArgs) -> anyhow::Result<()> {
    bail!("v2x run is not implemented yet")
}
