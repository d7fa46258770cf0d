//! The whole system in one process on virtual time, and what a run reports.
//!
//! - [`world`]: [`World`], the scenario's RSUs, UAV-borne OBU, ego OBU agent
//!   and background cars as sans-IO nodes on the in-memory medium
//!   ([`v2x_radio::Medium`]) and a virtual clock, with a pcap tap per node;
//!   `step`, `run_until`, `run`.
//! - [`run`]: one profile on one scenario: the emulated world, or, for
//!   `link.model = "ideal"`, DSH on ideal information (the link bypassed).
//!   The one place that decides between the two.
//! - [`attacker`]: `[[attacker]]` nodes (forge, alter, replay, wrong_psid).
//! - [`keys`]: the nodes' 1609.2 credentials and trust, from the
//!   scenario's `[security]` table.
//! - [`report`]: `metrics.json`, the one serde type `v2x run`, `v2x sweep`
//!   and `obu-agent` all write.
//! - [`pki_files`]: the emulated PKI as a folder of COER certificates and
//!   PEM keys, written and read back with typed errors (`v2x pki init`,
//!   `v2x decode --trust`).
//!
//! Deterministic: nodes are stepped in a fixed order and every random draw
//! is seeded from the scenario, so the same scenario and seed give the same
//! bytes.

pub mod attacker;
#[doc(hidden)]
pub mod flood;
pub mod fuzzing;
pub mod keys;
pub mod pki_files;
pub mod report;
pub mod run;
pub mod traffic;
pub mod world;

pub use keys::{KeyOrigin, KeyReport, Keys, KeysError, SeededKeys};
pub use report::{LinkReport, RunReport, RuntimeReport, SenderReport};
pub use run::{error_text, run_profile, run_profile_partial, ProfileRun, Stopped};
pub use world::{Emulation, World, WorldError};
