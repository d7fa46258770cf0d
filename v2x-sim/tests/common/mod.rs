//! Shared by the tests that run the real sumo (Debian's 1.15; .ci/run
//! installs it) on scenarios/sumo.toml.
#![allow(dead_code)] // each test file uses its own subset

use v2x_scenario::Scenario;

/// Panics, never skips, when sumo is not there.
pub fn require_sumo() {
    let found = std::process::Command::new("sumo")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(found, "sumo not found: this test runs Debian's sumo 1.15 (.ci/run installs it: apt-get install sumo)");
}

/// scenarios/sumo.toml with `sets` (`--set` overrides) applied.
pub fn sumo_scenario(sets: &[impl AsRef<str>]) -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/sumo.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.as_ref().to_owned()).collect();
    Scenario::load(std::path::Path::new(path), &sets).unwrap()
}
