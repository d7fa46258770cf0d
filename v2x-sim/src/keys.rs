//! The credentials and trust of a scenario's nodes (its `[security]`
//! table): who signs with which certificate, and what the verifying nodes
//! trust.
//!
//! Without `security.pki`, the PKI is derived from `run.seed`
//! ([`Pki::from_seed`]), so every run stays reproducible byte for byte.
//! With it, the folder's root and authorization CA are the PKI
//! ([`crate::pki_files::load_pki`]), its end-entity certificates are used
//! where the folder has them, and the others are issued by its
//! authorization CA on the fly (deterministic in `run.seed`).
//! Certificates are named after the node's place in the scenario: `rsu-<i>`
//! (the i-th `[[rsu]]`), `uav-0`, `vehicle-0` (the ego), `vehicle-<k+1>`
//! (background car k). RSU and UAV certificates permit their role's PSIDs
//! and `run.psid`; vehicle certificates only the BSM's.

use std::path::Path;

use v2x_node::security::{Cost, NodeSecurity, P2pcd, ReceiverConfig, Scheduling, Trust};
use v2x_scenario::{ReceiverKind, Scenario, SecurityMode, SecurityTable, VerifyPolicy};
pub use v2x_security::pki::Role;
use v2x_security::{Credential, Pki, VerifierConfig, VerifyError};

use crate::pki_files::LoadedPki;

/// Why a scenario's keys could not be made.
#[derive(Debug, thiserror::Error)]
pub enum KeysError {
    /// The PKI's root or authorization CA does not verify.
    #[error("security: the PKI's CA certificates do not verify: {0}")]
    Trust(#[from] VerifyError),
    /// The PKI folder could not be read.
    #[error("security.pki: {0}")]
    Folder(#[from] crate::pki_files::PkiFileError),
}

/// Where a run's keys come from, as `metrics.json` says it (`"keys"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KeyOrigin {
    /// Derived from `run.seed`: reproducible, and known to anyone with the
    /// scenario (in-process runs and sweeps: a closed world).
    Seeded,
    /// A PKI folder (`security.pki`): its root and authorization CA, and
    /// every signing node's end entity.
    Folder,
    /// A PKI folder's root and authorization CA, but some signing nodes'
    /// end entities are not in it: those were issued by its authorization
    /// CA on keys derived from `run.seed` ([`SeededKeys`] names them).
    #[serde(rename = "folder+seeded")]
    FolderAndSeeded,
    /// Drawn from the OS's random source in this process.
    Random,
}

/// The signing nodes of a run on a PKI folder whose keys were derived from
/// `run.seed` (the folder lacks their end entity): `metrics.json`'s
/// `"seeded_keys"`, with `"keys": "folder+seeded"`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct SeededKeys {
    /// How many.
    pub count: u64,
    /// Their names (`rsu-0`, `uav-0`, `vehicle-3`), in the scenario's
    /// order (RSUs, UAV, ego, cars); a run of consecutive indices of a role
    /// as one range, both ends included: `vehicle-1..vehicle-40`.
    pub names: Vec<String>,
}

/// Where a run's signing keys came from (`metrics.json`'s `"keys"` and
/// `"seeded_keys"`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyReport {
    /// The origin.
    pub origin: KeyOrigin,
    /// With [`KeyOrigin::FolderAndSeeded`], the nodes on seed-derived keys.
    pub seeded: Option<SeededKeys>,
}

impl KeyReport {
    /// The report of a run on keys whose CAs came from `origin`, `seeded`
    /// being the signing nodes whose credentials have seed-derived keys
    /// ([`Keys::is_seeded`]), in the scenario's order. Only a folder's run
    /// lists them: without one, every key is seeded (or random).
    pub fn new(origin: KeyOrigin, seeded: &[(Role, u32)]) -> Self {
        if origin != KeyOrigin::Folder || seeded.is_empty() {
            return KeyReport {
                origin,
                seeded: None,
            };
        }
        let mut ranges: Vec<(Role, u32, u32)> = Vec::new();
        for &(role, index) in seeded {
            match ranges.last_mut() {
                Some((r, _, end)) if *r == role && end.checked_add(1) == Some(index) => {
                    *end = index;
                }
                _ => ranges.push((role, index, index)),
            }
        }
        let names = ranges
            .into_iter()
            .map(|(role, a, b)| {
                if a == b {
                    format!("{}-{a}", role.name())
                } else {
                    format!("{0}-{a}..{0}-{b}", role.name())
                }
            })
            .collect();
        KeyReport {
            origin: KeyOrigin::FolderAndSeeded,
            seeded: Some(SeededKeys {
                count: seeded.len() as u64,
                names,
            }),
        }
    }
}

/// The scenario's credentials and trust.
#[derive(Debug, Clone)]
pub struct Keys {
    mode: SecurityMode,
    /// The PKI, with the folder's end entities when loaded from one.
    pki: LoadedPki,
    trust: Trust,
    receiver: ReceiverConfig,
    /// What the ego verifies (`security.verify`).
    verify: VerifyPolicy,
    /// `security.p2pcd`: the verifying nodes ask for unknown certificates.
    p2pcd: bool,
    extra_psid: u64,
}

/// The receive queue of a verifying node, as `[security]` sets it: on the
/// fixed cost model (processes switch to measured costs,
/// [`ReceiverConfig::on_wall_clock`]).
pub fn receiver_config(sec: &SecurityTable) -> ReceiverConfig {
    let cost = Cost::Fixed {
        signature_us: sec.verify_cost_us,
        chain_us: sec.chain_cost_us,
    };
    let frames = sec.verify_queue_frames as usize;
    match sec.receiver {
        ReceiverKind::Fair => ReceiverConfig {
            scheduling: Scheduling::Fair,
            share: sec.verify_cpu_share,
            cost,
            max_queued: frames,
            ..ReceiverConfig::default()
        },
        ReceiverKind::Fifo => ReceiverConfig {
            cost,
            max_queued: frames,
            max_per_source: frames,
            ..ReceiverConfig::fifo()
        },
    }
}

impl Keys {
    /// The keys of `scenario`: its `security.pki` folder, or a PKI derived
    /// from `run.seed`.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, KeysError> {
        match &scenario.security.pki {
            Some(dir) => Self::from_folder(scenario, dir),
            None => Self::with_pki(scenario, Pki::from_seed(scenario.run.seed)),
        }
    }

    /// The keys of `scenario` from the PKI folder `dir` (`v2x pki init`).
    pub fn from_folder(scenario: &Scenario, dir: &Path) -> Result<Self, KeysError> {
        Self::with_loaded(
            scenario,
            crate::pki_files::load_pki(dir, scenario.run.seed)?,
        )
    }

    /// The keys of `scenario` from `pki`.
    pub fn with_pki(scenario: &Scenario, pki: Pki) -> Result<Self, KeysError> {
        Self::with_loaded(scenario, LoadedPki::issuing(pki))
    }

    fn with_loaded(scenario: &Scenario, pki: LoadedPki) -> Result<Self, KeysError> {
        let sec = &scenario.security;
        let config = VerifierConfig {
            max_age_us: sec.max_age_ms.saturating_mul(1000),
            max_ahead_us: sec.max_ahead_ms.saturating_mul(1000),
            certificate_bytes: (sec.certificate_cache_mib as usize) << 20,
            table_bytes: (sec.key_table_mib as usize) << 20,
            ..VerifierConfig::default()
        };
        let trust = Trust::new(
            &pki.pki().root.certificate,
            std::slice::from_ref(&pki.pki().authority.certificate_coer),
            config,
        )?;
        Ok(Keys {
            mode: sec.mode,
            pki,
            trust,
            receiver: receiver_config(sec),
            verify: sec.verify,
            p2pcd: sec.p2pcd,
            extra_psid: u64::from(scenario.run.psid),
        })
    }

    /// Signed or unsecured.
    pub fn mode(&self) -> SecurityMode {
        self.mode
    }

    /// Where the CAs come from (the end entities may not all: see
    /// [`Keys::report`]).
    pub fn origin(&self) -> KeyOrigin {
        if self.pki.is_from_folder() {
            KeyOrigin::Folder
        } else if self.pki.pki().is_seeded() {
            KeyOrigin::Seeded
        } else {
            KeyOrigin::Random
        }
    }

    /// Where the keys of the nodes signing as `signers` come from: a
    /// folder's run on a seed-derived key for any of them is
    /// `folder+seeded`, naming those.
    pub fn report(&self, signers: impl IntoIterator<Item = (Role, u32)>) -> KeyReport {
        let seeded: Vec<(Role, u32)> = signers
            .into_iter()
            .filter(|&(role, index)| self.is_seeded(role, index))
            .collect();
        KeyReport::new(self.origin(), &seeded)
    }

    /// Whether the credential of the `index`-th node of `role` has a key
    /// derived from `run.seed` (no folder, or one without that end entity):
    /// anyone with the scenario can sign as it.
    pub fn is_seeded(&self, role: Role, index: u32) -> bool {
        self.pki.is_seeded(role, index)
    }

    /// The PKI.
    pub fn pki(&self) -> &Pki {
        self.pki.pki()
    }

    /// What verifying nodes trust.
    pub fn trust(&self) -> &Trust {
        &self.trust
    }

    /// The credential of the `index`-th node of `role` (see the module
    /// docs for the names and permissions): the folder's, or issued with
    /// the role's PSIDs (and `run.psid`, but for vehicles).
    pub fn credential(&self, role: Role, index: u32) -> Credential {
        let mut psids = role.psids().to_vec();
        if role != Role::Vehicle && !psids.contains(&self.extra_psid) {
            psids.push(self.extra_psid);
        }
        self.pki.credential_with(role, index, &psids)
    }

    /// A node that signs with `role`/`index`'s credential and, when
    /// `verifies`, verifies against the trust; unsecured in `unsecured`
    /// mode.
    pub fn node(&self, role: Role, index: u32, verifies: bool) -> NodeSecurity {
        match self.mode {
            SecurityMode::Unsecured => NodeSecurity::unsecured(),
            SecurityMode::Signed => {
                let credential = self.credential(role, index);
                NodeSecurity {
                    p2pcd: (verifies && self.p2pcd).then(|| P2pcd::new(credential.id())),
                    credential: Some(credential),
                    trust: verifies.then(|| self.trust.clone()),
                    // RSUs and the UAV do nothing else: all of a CPU.
                    receiver: verifies.then_some(match role {
                        Role::Rsu | Role::Uav => ReceiverConfig {
                            share: 1.0,
                            ..self.receiver
                        },
                        _ => self.receiver,
                    }),
                    verify_on_demand: false,
                }
            }
        }
    }

    /// The `index`-th `[[rsu]]`: signs, verifies the BSMs it hears.
    pub fn rsu(&self, index: usize) -> NodeSecurity {
        self.node(Role::Rsu, index as u32, true)
    }

    /// The `[uav]`: signs, verifies.
    pub fn uav(&self) -> NodeSecurity {
        self.node(Role::Uav, 0, true)
    }

    /// The ego's agent: signs its BSMs, verifies everything it hears.
    pub fn ego(&self) -> NodeSecurity {
        NodeSecurity {
            verify_on_demand: self.verify == VerifyPolicy::OnDemand,
            ..self.node(Role::Vehicle, 0, true)
        }
    }

    /// Background car `k`: signs, verifies nothing.
    pub fn car(&self, k: u32) -> NodeSecurity {
        self.node(Role::Vehicle, k.saturating_add(1), false)
    }

    /// The end-entity certificates a run of `scenario` uses, by name (as
    /// `OUT/pki/` holds them): RSUs, UAV, ego, background cars.
    pub fn used(&self, scenario: &Scenario) -> Vec<(String, Credential)> {
        if self.mode == SecurityMode::Unsecured {
            return Vec::new();
        }
        let mut out = Vec::new();
        for i in 0..scenario.rsu.len() {
            out.push((format!("rsu-{i}"), self.credential(Role::Rsu, i as u32)));
        }
        if scenario.uav.is_some() {
            out.push(("uav-0".into(), self.credential(Role::Uav, 0)));
        }
        let cars = scenario.traffic.as_ref().map_or(0, |t| t.vehicles);
        for k in 0..=cars {
            out.push((format!("vehicle-{k}"), self.credential(Role::Vehicle, k)));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_with_seeded_end_entities_names_them_in_ranges() {
        let seeded = [
            (Role::Rsu, 0),
            (Role::Uav, 0),
            (Role::Vehicle, 4),
            (Role::Vehicle, 5),
            (Role::Vehicle, 6),
            (Role::Vehicle, 9),
        ];
        let report = KeyReport::new(KeyOrigin::Folder, &seeded);
        assert_eq!(report.origin, KeyOrigin::FolderAndSeeded);
        let s = report.seeded.unwrap();
        assert_eq!(s.count, 6);
        assert_eq!(
            s.names,
            ["rsu-0", "uav-0", "vehicle-4..vehicle-6", "vehicle-9"]
        );
        assert_eq!(
            serde_json::to_value(KeyOrigin::FolderAndSeeded).unwrap(),
            "folder+seeded"
        );
        // Every end entity from the folder; no folder: nothing listed.
        assert_eq!(
            KeyReport::new(KeyOrigin::Folder, &[]),
            KeyReport {
                origin: KeyOrigin::Folder,
                seeded: None
            }
        );
        assert_eq!(KeyReport::new(KeyOrigin::Seeded, &seeded).seeded, None);
    }
}
