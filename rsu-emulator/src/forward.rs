//! The RSU's side of Immediate Forward ([`crate::ifm`]): an accepted
//! request becomes one transmission of the node, through the same outbox,
//! transport, capture and counters as its own frames.

use v2x_codec::ieee1609dot2;
use v2x_codec::wsmp::{WsmRepr, WsmpOptions};
use v2x_node::node::dbm_i8;
use v2x_node::{Instant, Transmit};
use v2x_security::CertInfo;

use std::net::IpAddr;

use crate::ifm::{self, IfmError, IfmPolicy, IfmRefusal, IfmRequest, Payload};
use crate::node::SenderNode;

impl SenderNode {
    /// Who may send it Immediate Forward datagrams, and how fast
    /// (`--ifm-allow`, `--ifm-rate-per-source`, `--ifm-rate-total`; by
    /// default loopback only, at [`ifm::DEFAULT_RATE_PER_SOURCE`] and
    /// [`ifm::DEFAULT_RATE_TOTAL`]).
    pub fn with_ifm_policy(mut self, policy: IfmPolicy) -> Self {
        self.ifm_guard = ifm::IfmGuard::new(policy);
        self
    }

    /// Handles one Immediate Forward datagram from `from`: admits its
    /// source ([`ifm::IfmGuard::admit`]: allowed, within its rate; else it
    /// is not parsed at all), parses it ([`ifm::parse_ifm`]) and queues its
    /// transmission ([`Self::immediate_forward`]); a refusal is counted
    /// under its reason and logged on one line naming the field (source
    /// and rate refusals only at the 1st, 2nd, 4th, 8th ... of each, so a
    /// flood does not flood the log).
    pub fn handle_ifm(
        &mut self,
        now: Instant,
        from: IpAddr,
        datagram: &[u8],
    ) -> Result<(), IfmError> {
        let admitted = self.ifm_guard.admit(now, from);
        self.stats.ifm.sources_evicted = self.ifm_guard.evicted();
        if let Err(refusal) = admitted {
            self.stats.ifm.received += 1;
            let e = match refusal {
                IfmRefusal::SourceNotAllowed => IfmError::SourceNotAllowed(from),
                IfmRefusal::RateLimitedSource => IfmError::RateLimitedSource(from),
                _ => IfmError::RateLimitedTotal,
            };
            self.stats.ifm.refused.add(refusal);
            if self.stats.ifm.refused.get(refusal).is_power_of_two() {
                self.log_refusal(&e);
            }
            return Err(e);
        }
        match ifm::parse_ifm(datagram) {
            Ok(request) => self.immediate_forward(now, &request),
            Err(e) => {
                self.stats.ifm.received += 1;
                self.refuse_ifm(&e);
                Err(e)
            }
        }
    }

    /// Queues `request`'s payload for transmission now, as one WSM with its
    /// PSID and channel: in unsecured 1609.2 data, signed with this node's
    /// credential (`Signature=True`, generationTime `now`), or, when it
    /// already is a signed SPDU, as it is. Counted as received, and as
    /// forwarded or refused.
    pub fn immediate_forward(
        &mut self,
        now: Instant,
        request: &IfmRequest,
    ) -> Result<(), IfmError> {
        self.stats.ifm.received += 1;
        match self.forward_wsm(now, request) {
            Ok(transmit) => {
                self.stats.ifm.forwarded += 1;
                tracing::debug!(
                    node = self.id.0,
                    msg_type = %request.msg_type,
                    psid = request.psid,
                    channel = request.channel,
                    len = transmit.wsm.len(),
                    "immediate forward"
                );
                self.outbox.push_back(transmit);
                Ok(())
            }
            Err(e) => {
                self.refuse_ifm(&e);
                Err(e)
            }
        }
    }

    fn refuse_ifm(&mut self, e: &IfmError) {
        self.stats.ifm.refused.add(e.refusal());
        self.log_refusal(e);
    }

    fn log_refusal(&self, e: &IfmError) {
        tracing::warn!(
            node = self.id.0,
            reason = %e.name(),
            count = self.stats.ifm.refused.get(e.refusal()),
            field = e.field().map_or("-", |f| f.key()),
            error = %e,
            "immediate forward datagram refused"
        );
    }

    fn forward_wsm(&mut self, now: Instant, request: &IfmRequest) -> Result<Transmit, IfmError> {
        let meta = self.tx_meta(now, self.seq.wrapping_add(1), request.channel);
        let header = WsmRepr {
            options: WsmpOptions {
                channel: Some(request.channel),
                data_rate: Some(12),
                tx_power_dbm: Some(dbm_i8(meta.tx_power_dbm)),
            },
            ..WsmRepr::new(request.psid, 0)
        };
        let mut wsm = Vec::with_capacity(request.payload.bytes().len() + 200);
        let framed = match &request.payload {
            Payload::Spdu(spdu) => ieee1609dot2::wrap_wsm_dot2(spdu, &header, &mut wsm),
            Payload::Frame(frame) if request.sign => {
                let Some(signer) = self.outbound.signer() else {
                    return Err(IfmError::CannotSign);
                };
                // Its certificate must permit the PSID, or every receiver
                // would refuse the SPDU.
                let credential = signer.credential();
                let permitted =
                    CertInfo::new(&credential.certificate, &credential.certificate_coer)
                        .is_ok_and(|cert| cert.permits(u64::from(request.psid)));
                if !permitted {
                    return Err(IfmError::PsidNotPermitted(request.psid));
                }
                let spdu = self
                    .outbound
                    .sign(frame, request.psid, now)
                    .ok_or(IfmError::CannotSign)?;
                ieee1609dot2::wrap_wsm_dot2(&spdu, &header, &mut wsm)
            }
            Payload::Frame(frame) => ieee1609dot2::wrap_wsm(frame, &header, &mut wsm),
        };
        // The only framing failure left is a length beyond 1609.3's.
        if framed.is_err() || wsm.len() > ifm::MAX_WSM {
            return Err(IfmError::PayloadTooLong(
                wsm.len().max(request.payload.bytes().len()),
            ));
        }
        self.seq = meta.seq;
        Ok(Transmit {
            meta,
            wsm: wsm.into(),
        })
    }
}
