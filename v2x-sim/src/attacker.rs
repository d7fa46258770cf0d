//! `[[attacker]]` nodes, so that experiments can measure what the 1609.2
//! checks stop (docs/experiments.md):
//!
//! - `forge`: an RSU of its own, reporting a queue whose back is `lead_m`
//!   upstream of the real one, signed by a certificate from a PKI that does
//!   not chain to the receivers' trust anchor;
//! - `wrong_psid`: the same reports, signed by a valid certificate of the
//!   receivers' own PKI whose appPermissions lack the reports' PSID;
//! - `insider`: the same reports, signed by a valid RSU certificate of the
//!   receivers' own PKI (a compromised RSU);
//! - `alter`: every queue report it overhears (not BSMs), one random bit of
//!   its MessageFrame flipped, sent again at once;
//! - `replay`: every queue report it overhears, sent again unchanged
//!   `delay_ms` later;
//! - `verify_flood`: `rate_hz` signed SPDUs a second that each cost a
//!   verification before refusal ([`crate::flood`]).
//!
//! At most `rate_hz` frames per second go out; what it cannot send is
//! counted as skipped. In `unsecured` mode the forged reports go out
//! unsecured, and copies are copies of whatever was on air.

use std::collections::VecDeque;
use std::time::Duration;

use bytes::Bytes;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rsu_emulator::{SenderNode, SenderParams};
use v2x_codec::Message;
use v2x_node::security::NodeSecurity;
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, Transmit, TxMeta};
use v2x_scenario::{AttackKind, Attacker, Scenario, SecurityMode, Sends};
use v2x_security::pki::{Role, PSID_SPAT};
use v2x_security::Pki;

use crate::flood::VerifyFlood;
use crate::keys::Keys;

/// Overheard frames held for `replay` at most (older ones are let go).
pub const MAX_HELD: usize = 1024;

/// What an attacker did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct AttackerStats {
    /// Frames it transmitted.
    pub sent: u64,
    /// Queue reports it overheard (the ones `alter` and `replay` copy).
    pub heard: u64,
    /// Overheard reports it let go (rate limit, or `MAX_HELD` full).
    pub skipped: u64,
}

/// What one attacker did, in `metrics.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AttackerReport {
    /// Its node id.
    pub id: u32,
    /// `forge`, `alter`, `replay`, `wrong_psid`.
    pub kind: &'static str,
    /// Its counts.
    pub stats: AttackerStats,
}

/// An attacker (module docs).
#[derive(Debug)]
pub struct AttackerNode {
    kind: AttackKind,
    id: NodeId,
    position: GeoPos,
    tx_power_dbm: f64,
    channel: u8,
    /// `forge`, `wrong_psid`: the lying sender.
    liar: Option<SenderNode>,
    /// `verify_flood`: its frames, and when the next goes.
    flood: Option<(VerifyFlood, Instant)>,
    /// `alter`, `replay`: frames to send and when.
    pending: VecDeque<(Instant, Bytes)>,
    delay: Duration,
    min_gap: Duration,
    last_sent: Option<Instant>,
    rng: ChaCha8Rng,
    seq: u32,
    stats: AttackerStats,
}

impl AttackerNode {
    /// The `a` of `scenario`, signing (when the scenario signs) as its kind
    /// says with `keys`.
    pub fn new(scenario: &Scenario, a: &Attacker, keys: &Keys, epoch: Instant) -> Self {
        let p = scenario.road.position_at(a.position_m);
        let min_gap = Duration::from_secs_f64(1.0 / a.rate_hz);
        let liar = matches!(
            a.kind,
            AttackKind::Forge | AttackKind::WrongPsid | AttackKind::Insider
        )
        .then(|| {
            let mut truth = scenario.queue_truth();
            truth.back_m -= a.lead_m;
            let signs = scenario.security.mode == SecurityMode::Signed;
            let credential = match a.kind {
                // A PKI of its own: the same structure, another root.
                AttackKind::Forge => signs.then(|| {
                    Pki::from_seed(scenario.run.seed ^ 0xA77A_C4E5_F0E6_ED00).issue(Role::Rsu, a.id)
                }),
                // The genuine PKI and an RSU's permissions.
                AttackKind::Insider => signs.then(|| {
                    keys.pki().issue_with(
                        &format!("insider-{}", a.id),
                        &[Role::Rsu.psids(), &[u64::from(scenario.run.psid)]].concat(),
                    )
                }),
                // The genuine PKI, but only SPaT's permission.
                _ => signs.then(|| {
                    keys.pki()
                        .issue_with(&format!("attacker-{}", a.id), &[PSID_SPAT])
                }),
            };
            let params = SenderParams {
                id: a.id,
                along_m: a.position_m,
                altitude_m: 1.5,
                truth,
                tx_interval_ms: (1000.0 / a.rate_hz).round().max(1.0) as u64,
                messages: Sends {
                    queue_warning: true,
                    speed_harmonization: false,
                    tim: false,
                },
                security: NodeSecurity {
                    credential,
                    ..NodeSecurity::default()
                },
                ..SenderParams::rsu_like(scenario, a.id, epoch, scenario.run.psid)
            };
            SenderNode::new(params)
        });
        let flood = (a.kind == AttackKind::VerifyFlood).then(|| {
            let key = v2x_security::pki::derive_key(
                scenario.run.seed ^ u64::from(a.id),
                "verify-flood attacker",
            );
            let flood = VerifyFlood::new(
                &keys.credential(Role::Rsu, 0),
                key,
                scenario.run.psid,
                scenario.link.channel,
                scenario.link.tx_power_dbm,
            );
            (flood, epoch)
        });
        AttackerNode {
            kind: a.kind,
            flood,
            id: NodeId(a.id),
            position: GeoPos::new(p.lat, p.lon),
            tx_power_dbm: scenario.link.tx_power_dbm,
            channel: scenario.link.channel,
            liar,
            pending: VecDeque::new(),
            delay: match a.kind {
                AttackKind::Replay => Duration::from_millis(a.delay_ms),
                _ => Duration::ZERO,
            },
            min_gap,
            last_sent: None,
            rng: ChaCha8Rng::seed_from_u64(scenario.run.seed ^ u64::from(a.id) << 17),
            seq: 0,
            stats: AttackerStats::default(),
        }
    }

    /// `forge`, `alter`, `replay` or `wrong_psid`.
    pub fn kind(&self) -> AttackKind {
        self.kind
    }

    /// What it did.
    pub fn report(&self) -> AttackerReport {
        let mut stats = self.stats.clone();
        if let Some(l) = &self.liar {
            stats.sent = l.stats().queue_warnings_sent;
        }
        AttackerReport {
            id: self.id.0,
            kind: self.kind.name(),
            stats,
        }
    }

    /// `wsm`, sent now as its next frame.
    fn transmit(&mut self, now: Instant, wsm: Bytes) -> Transmit {
        self.seq = self.seq.wrapping_add(1);
        self.stats.sent += 1;
        Transmit {
            meta: TxMeta {
                sender: self.id,
                seq: self.seq,
                tx_time: now,
                position: self.position,
                tx_power_dbm: self.tx_power_dbm,
                channel: self.channel,
            },
            wsm,
        }
    }

    /// Flips one random bit of the MessageFrame inside `wsm`.
    fn altered(&mut self, wsm: &[u8]) -> Option<Bytes> {
        let unwrapped = v2x_codec::ieee1609dot2::unwrap_wsm(wsm).ok()?;
        let payload = unwrapped.content.payload();
        let start = payload.as_ptr() as usize - wsm.as_ptr() as usize;
        let bit = self.rng.gen_range(0..payload.len() * 8);
        let mut out = wsm.to_vec();
        out[start + bit / 8] ^= 0x80 >> (bit % 8);
        Some(out.into())
    }
}

/// Whether `wsm` carries a queue report (anything but a BSM), read without
/// verification: the attacker believes what it hears.
fn is_report(wsm: &[u8]) -> bool {
    v2x_node::wsm::parse_wsm(wsm)
        .is_ok_and(|r| !matches!(r.message, Message::BasicSafetyMessage(_)))
}

impl Node for AttackerNode {
    fn id(&self) -> NodeId {
        self.id
    }

    fn position(&self) -> GeoPos {
        self.position
    }

    fn handle_receive(&mut self, now: Instant, _rx: &RxInfo, wsm: &[u8]) {
        if self.liar.is_some() || self.flood.is_some() || !is_report(wsm) {
            return;
        }
        self.stats.heard += 1;
        let copy = match self.kind {
            AttackKind::Alter => self.altered(wsm),
            _ => Some(Bytes::copy_from_slice(wsm)),
        };
        match copy {
            Some(c) if self.pending.len() < MAX_HELD => {
                self.pending.push_back((now + self.delay, c))
            }
            _ => self.stats.skipped += 1,
        }
    }

    fn poll_transmit(&mut self, now: Instant) -> Option<Transmit> {
        if let Some(l) = &mut self.liar {
            return l.poll_transmit(now);
        }
        if let Some((flood, next)) = &mut self.flood {
            if *next > now {
                return None;
            }
            // One frame per turn; the rest of those due on later turns.
            *next = (*next + self.min_gap).max(now);
            let wsm = flood.frame(now, &mut self.rng);
            return Some(self.transmit(now, wsm));
        }
        while let Some((due, _)) = self.pending.front() {
            if *due > now {
                return None;
            }
            let (_, wsm) = self.pending.pop_front()?;
            if self.last_sent.is_some_and(|t| now < t + self.min_gap) {
                self.stats.skipped += 1;
                continue;
            }
            self.last_sent = Some(now);
            return Some(self.transmit(now, wsm));
        }
        None
    }

    fn poll_timeout(&self) -> Option<Instant> {
        if let Some((_, next)) = &self.flood {
            return Some(*next);
        }
        match &self.liar {
            Some(l) => l.poll_timeout(),
            None => self.pending.front().map(|(due, _)| *due),
        }
    }

    fn handle_timeout(&mut self, now: Instant) {
        if let Some(l) = &mut self.liar {
            l.handle_timeout(now);
        }
    }
}
