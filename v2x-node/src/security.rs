//! IEEE 1609.2 on a node: how it secures what it sends ([`Outbound`]) and
//! checks what it receives ([`Inbound`]), around [`v2x_security`]'s
//! sans-IO signer and verifier. The node's clock (an [`Instant`], Unix µs)
//! becomes 1609.2 time here, once.
//!
//! A signing node signs every frame (`signedData`, signer `digest` normally
//! and the whole certificate once a second and on start, J2945/1's rule). A
//! verifying node refuses anything that is not a signed SPDU verifying
//! against its trust anchor, before the frame is decoded: a forged or
//! altered frame never reaches a check that would believe its content.

use v2x_codec::ieee1609dot2::Unwrapped;
use v2x_security::time::time64_from_unix_us;
use v2x_security::{
    Certificate, Credential, Signer, Verified, Verifier, VerifierConfig, VerifierStats, VerifyError,
};

use crate::types::Instant;

pub mod p2pcd;
pub mod queue;

pub use p2pcd::{P2pcd, P2pcdStats};
pub use queue::{Cost, QueueStats, ReceiverConfig, Scheduling};

/// 1609.2 `Time64` (TAI µs since 2004) of a node's clock reading.
pub fn time64(now: Instant) -> u64 {
    time64_from_unix_us(now.micros())
}

/// What a verifying node trusts (a root CA and its intermediates) and its
/// limits: a verifier that has seen nothing yet, cloned into every node
/// that verifies.
#[derive(Debug, Clone)]
pub struct Trust {
    template: Verifier,
}

impl Trust {
    /// Trusts `anchor` (a self-signed root whose signature must verify) and
    /// `intermediates` (COER CA certificates, each chaining to a CA before
    /// it or to the anchor).
    pub fn new(
        anchor: &Certificate,
        intermediates: &[Vec<u8>],
        config: VerifierConfig,
    ) -> Result<Self, VerifyError> {
        let mut template = Verifier::new(anchor, config)?;
        for ca in intermediates {
            template.add_ca(ca)?;
        }
        Ok(Trust { template })
    }

    /// The limits.
    pub fn config(&self) -> VerifierConfig {
        self.template.config()
    }

    /// The same trust with the clock-skew tolerance multiplied by
    /// `time_scale`: between processes a node's clock runs `time_scale`
    /// scenario seconds per wall second, and skew is wall time.
    pub fn at_time_scale(self, time_scale: f64) -> Self {
        let mut config = self.config();
        let ahead = config.max_ahead_us as f64 * time_scale;
        config.max_ahead_us = if ahead.is_finite() && ahead < u64::MAX as f64 {
            ahead.max(0.0) as u64
        } else {
            u64::MAX
        };
        Trust {
            template: self.template.with_config(config),
        }
    }

    /// A fresh verifier with this trust.
    pub fn verifier(&self) -> Verifier {
        self.template.clone()
    }
}

/// A node's 1609.2 configuration: its credential, if it signs, and its
/// trust, if it verifies.
#[derive(Debug, Clone, Default)]
pub struct NodeSecurity {
    /// Signs every frame with this credential.
    pub credential: Option<Credential>,
    /// Verifies every frame against this trust.
    pub trust: Option<Trust>,
    /// Verifies behind a receive queue with a CPU budget
    /// ([`queue::ReceiveQueue`]), when it verifies: what a node does on
    /// time never waits for a verification. `None`: inline, as each frame
    /// is received.
    pub receiver: Option<ReceiverConfig>,
    /// J2945/1's verify-on-demand, when it verifies: signed BSMs are taken
    /// unverified (for what a node uses them for without acting on their
    /// content: counting the cars around it), everything else verified.
    pub verify_on_demand: bool,
    /// IEEE 1609.2 peer-to-peer certificate distribution ([`p2pcd`]),
    /// shared by the node's receive path and its signer.
    pub p2pcd: Option<P2pcd>,
}

impl NodeSecurity {
    /// Neither signs nor verifies: round 1's unsecured data.
    pub fn unsecured() -> Self {
        Self::default()
    }

    /// Whether frames are signed.
    pub fn signs(&self) -> bool {
        self.credential.is_some()
    }
}

/// How a node secures what it sends.
#[derive(Debug, Clone)]
pub struct Outbound {
    signer: Option<Signer>,
    p2pcd: Option<P2pcd>,
}

impl Outbound {
    /// Unsecured 1609.2 data.
    pub fn unsecured() -> Self {
        Outbound {
            signer: None,
            p2pcd: None,
        }
    }

    /// From a node's configuration.
    pub fn new(security: &NodeSecurity) -> Self {
        Outbound {
            signer: security.credential.clone().map(Signer::new),
            p2pcd: security.p2pcd.clone(),
        }
    }

    /// The signer, when frames are signed.
    pub fn signer(&self) -> Option<&Signer> {
        self.signer.as_ref()
    }

    /// The `Ieee1609Dot2Data` for `frame` sent with `psid` at `now`: a
    /// signed SPDU, or `None` for unsecured data.
    pub fn sign(&mut self, frame: &[u8], psid: u32, now: Instant) -> Option<Vec<u8>> {
        let signer = self.signer.as_mut()?;
        let Some(p2pcd) = &self.p2pcd else {
            return Some(signer.sign(frame, u64::from(psid), time64(now)).0);
        };
        let t = time64(now);
        // The policy's clock goes on whatever a request makes of this SPDU.
        let mut form = signer.policy_form(t);
        if p2pcd.take_answer() {
            form = v2x_security::SignerForm::Certificate;
        }
        let request = p2pcd.take_request(now);
        Some(signer.sign_requesting(frame, u64::from(psid), t, form, request))
    }
}

/// How a node checks what it receives.
#[derive(Debug, Clone)]
pub struct Inbound {
    verifier: Option<Verifier>,
}

impl Inbound {
    /// Takes every frame that decodes (no verification).
    pub fn unverified() -> Self {
        Inbound { verifier: None }
    }

    /// From a node's configuration.
    pub fn new(security: &NodeSecurity) -> Self {
        Inbound {
            verifier: security.trust.as_ref().map(Trust::verifier),
        }
    }

    /// Whether frames are verified.
    pub fn verifies(&self) -> bool {
        self.verifier.is_some()
    }

    /// The verifier, when frames are verified.
    pub fn verifier(&self) -> Option<&Verifier> {
        self.verifier.as_ref()
    }

    /// The verifier's counters, when frames are verified.
    pub fn stats(&self) -> Option<VerifierStats> {
        self.verifier.as_ref().map(Verifier::stats)
    }

    /// Verifies the 1609.2 data of `wsm` received at `now`: `Ok(None)` when
    /// this node does not verify, `Ok(Some(_))` with the verified SPDU, or
    /// the refusal.
    pub fn verify<'a>(
        &mut self,
        wsm: &Unwrapped<'a>,
        now: Instant,
    ) -> Result<Option<Verified<'a>>, VerifyError> {
        match &mut self.verifier {
            None => Ok(None),
            Some(v) => v.verify(wsm.dot2, time64(now)).map(Some),
        }
    }
}

/// What a node's verifier did, for `metrics.json` (absent for a node that
/// does not verify): the verifier's own counters. Refusals are counted by
/// reason with the node's drops.
pub type VerifyCounts = VerifierStats;

impl Inbound {
    /// [`Inbound::stats`] for `metrics.json`.
    pub fn counts(&self) -> Option<VerifyCounts> {
        self.stats()
    }
}
