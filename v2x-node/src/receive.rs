//! A node's secure receive path: [`Inbound`]'s verification behind the
//! [`ReceiveQueue`] when the node has one ([`NodeSecurity::receiver`]), so
//! that verifying never holds up what the node must do on time.
//!
//! A node offers each frame it takes off the link ([`SecureReceive::offer`]):
//! the outcome is known at once when nothing about the frame needs a
//! signature verification (it is unsecured, malformed, names an unknown
//! signer, failed before) or the node verifies inline; otherwise the frame
//! waits, and the node's `handle_timeout` takes the verified frames
//! ([`SecureReceive::poll_verified`]) when [`SecureReceive::next_work`] says.

use std::time::Duration;

use bytes::Bytes;
use v2x_codec::ieee1609dot2;
use v2x_security::{parse_signed, VerifyError};

use crate::node::RxInfo;
use crate::security::queue::{Admit, Outcome, Pending, QueueStats, ReceiveQueue};
use crate::security::{Inbound, NodeSecurity};
use crate::types::Instant;
use crate::wsm::{parse_wsm_secured, DropReason, Received};

/// How an offered frame went.
// Returned and matched at once, never stored: boxing the outcome would cost
// an allocation a frame for nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Offered {
    /// It waits for its verification.
    Queued,
    /// Its outcome, now.
    Done(Result<Received, DropReason>),
}

/// A node's receive path (module docs).
#[derive(Debug, Clone)]
pub struct SecureReceive {
    inbound: Inbound,
    queue: Option<ReceiveQueue>,
    /// [`NodeSecurity::verify_on_demand`], and the BSMs it took unverified.
    on_demand: bool,
    not_verified: u64,
    p2pcd: Option<crate::security::P2pcd>,
}

impl SecureReceive {
    /// From a node's configuration: queued when it verifies and has a
    /// [`NodeSecurity::receiver`].
    pub fn new(security: &NodeSecurity) -> Self {
        let inbound = Inbound::new(security);
        let queue = security
            .receiver
            .filter(|_| inbound.verifies())
            .map(ReceiveQueue::new);
        SecureReceive {
            on_demand: security.verify_on_demand && inbound.verifies(),
            inbound,
            queue,
            not_verified: 0,
            p2pcd: security.p2pcd.clone(),
        }
    }

    /// The verification.
    pub fn inbound(&self) -> &Inbound {
        &self.inbound
    }

    /// The queue's counters, when it has one.
    pub fn queue_stats(&self) -> Option<QueueStats> {
        let p2pcd = self.p2pcd.as_ref().map(|p| p.stats()).unwrap_or_default();
        self.queue.as_ref().map(|q| QueueStats {
            not_verified: self.not_verified,
            p2pcd_requested: p2pcd.requested,
            p2pcd_answered: p2pcd.answered,
            ..q.stats()
        })
    }

    /// Frames waiting for verification.
    pub fn waiting(&self) -> usize {
        self.queue.as_ref().map_or(0, ReceiveQueue::depth)
    }

    /// Takes `wsm`, received at `now` with `rx`.
    pub fn offer(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) -> Offered {
        let offered = self.offer_inner(now, rx, wsm);
        if let (Some(p2pcd), Offered::Done(result)) = (&self.p2pcd, &offered) {
            note_unknown(p2pcd, result, now);
        }
        offered
    }

    fn offer_inner(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) -> Offered {
        if let Some(p2pcd) = &self.p2pcd {
            if let Ok(spdu) = ieee1609dot2::unwrap_wsm(wsm)
                .map_err(|_| ())
                .and_then(|u| parse_signed(u.dot2).map_err(|_| ()))
            {
                if let Some(request) = v2x_security::p2pcd_request(&spdu.header) {
                    p2pcd.heard(request);
                }
            }
        }
        if self.on_demand && signed_bsm(wsm) {
            self.not_verified += 1;
            return Offered::Done(parse_wsm_secured(wsm, &mut Inbound::unverified(), now));
        }
        let Some(queue) = &mut self.queue else {
            return Offered::Done(parse_wsm_secured(wsm, &mut self.inbound, now));
        };
        let Ok(unwrapped) = ieee1609dot2::unwrap_wsm(wsm) else {
            // Refused by its framing, at no cost.
            return Offered::Done(parse_wsm_secured(wsm, &mut self.inbound, now));
        };
        let parsed = parse_signed(unwrapped.dot2).ok();
        let frame = Pending {
            taken: now,
            rx: *rx,
            wsm: Bytes::copy_from_slice(wsm),
        };
        let Some(verifier) = self.inbound.verifier() else {
            return Offered::Done(parse_wsm_secured(wsm, &mut self.inbound, now));
        };
        let signer = parsed.as_ref().map(|p| &p.signer);
        match queue.admit(frame, unwrapped.dot2, signer, |id| verifier.knows(id)) {
            Admit::Queued => Offered::Queued,
            Admit::Now => Offered::Done(parse_wsm_secured(wsm, &mut self.inbound, now)),
            Admit::Refused(why) => Offered::Done(Err(DropReason::Queue(why))),
        }
    }

    /// A frame the queue pushed out since the last call, unverified: call
    /// until `None` after every [`Self::offer`] and count it
    /// ([`crate::security::queue::QueueDrop::Full`]).
    pub fn poll_evicted(&mut self) -> Option<RxInfo> {
        self.queue.as_mut().and_then(ReceiveQueue::poll_evicted)
    }

    /// When the node should call [`Self::poll_verified`] next.
    pub fn next_work(&self) -> Option<Instant> {
        self.queue.as_ref().and_then(ReceiveQueue::next_work)
    }

    /// Whether the frames verified at an instant go before the node's
    /// timers of that instant: on the fixed cost model (virtual time) a
    /// verification takes none of the clock the timers run on, so they do,
    /// as an inline verifier's would; on a wall clock the timers go first.
    pub fn verifies_first(&self) -> bool {
        self.queue
            .as_ref()
            .is_some_and(|q| matches!(q.config().cost, crate::security::Cost::Fixed { .. }))
    }

    /// Whether the node's control loop must wait for the verifier (the
    /// old receiver's batches, [`crate::security::Scheduling::Fifo`]).
    pub fn holds_control(&self) -> bool {
        self.queue.as_ref().is_some_and(ReceiveQueue::holds_control)
    }

    /// The next frame verified at `now` with its outcome, while the
    /// verifier's budget allows.
    pub fn poll_verified(
        &mut self,
        now: Instant,
    ) -> Option<(Pending, Result<Received, DropReason>)> {
        let queue = self.queue.as_mut()?;
        let taken = queue.take(now)?;
        let before = self.inbound.stats().unwrap_or_default();
        let started = std::time::Instant::now();
        let result = parse_wsm_secured(&taken.frame.wsm, &mut self.inbound, now);
        let wall = started.elapsed();
        let after = self.inbound.stats().unwrap_or_default();
        // Chains verified, and one whose issuer signature failed (the
        // ECDSA verification was done; the verifier counts successes).
        let chain_failed = matches!(
            result,
            Err(DropReason::Security(VerifyError::CertificateChainInvalid {
                reason: v2x_security::CHAIN_SIGNATURE_INVALID,
                ..
            }))
        );
        let chains = after.chains_verified - before.chains_verified + u64::from(chain_failed);
        let crypto_failed = matches!(
            result,
            Err(DropReason::Security(VerifyError::CryptoVerificationFailure))
        );
        let signatures = (after.verified - before.verified) + u64::from(crypto_failed);
        let (outcome, bad_certificate) = match &result {
            Err(DropReason::Security(VerifyError::CryptoVerificationFailure)) => {
                (Outcome::Failed, None)
            }
            Err(DropReason::Security(VerifyError::CertificateChainInvalid { id, .. })) => {
                (Outcome::Failed, Some(*id))
            }
            _ if after.verified > before.verified => (Outcome::Verified, None),
            _ => (Outcome::Other, None),
        };
        let cpu_us = queue
            .modelled_cost(signatures, chains)
            .unwrap_or_else(|| duration_us(wall));
        queue.done(now, &taken, cpu_us, outcome, bad_certificate);
        if let Some(p2pcd) = &self.p2pcd {
            note_unknown(p2pcd, &result, now);
        }
        Some((taken.frame, result))
    }
}

/// A frame refused for want of its signer's certificate: ask for it.
fn note_unknown(
    p2pcd: &crate::security::P2pcd,
    result: &Result<Received, DropReason>,
    now: Instant,
) {
    if let Err(DropReason::Security(VerifyError::SignerCertificateNotFound(id))) = result {
        p2pcd.want(id, now);
    }
}

/// Whether `wsm` is a signed SPDU whose (unverified) MessageFrame is a BSM.
fn signed_bsm(wsm: &[u8]) -> bool {
    let Ok(unwrapped) = ieee1609dot2::unwrap_wsm(wsm) else {
        return false;
    };
    let Ok(spdu) = parse_signed(unwrapped.dot2) else {
        return false;
    };
    v2x_codec::frame::decode_message_frame(spdu.payload)
        .is_ok_and(|f| f.message_id.0 == v2x_codec::frame::ID_BSM)
}

fn duration_us(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}
