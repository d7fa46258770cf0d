//! The receive queue of a verifying node: what stands between the link and
//! the ECDSA verifier, so that a flood of frames that each cost a
//! verification cannot take the node's time.
//!
//! A frame is taken off the link cheaply: its 1609.2 wrapper parsed, its
//! signer looked up, the octets of its SPDU hashed. What needs no signature
//! to refuse is refused at once (a malformed SPDU, a digest signer nobody
//! knows, an SPDU or certificate that failed verification before). The rest
//! waits in a queue, and the verifier takes from it only as fast as its CPU
//! budget allows ([`ReceiverConfig::share`] of the node's time, measured or
//! modelled by [`Cost`]); nothing the node must do on time waits for it.
//!
//! With [`Scheduling::Fair`] the queue is two classes of flows, served
//! round-robin one frame at a time within each:
//! - **known**: frames whose signer certificate the verifier holds, one
//!   flow per (signer, link-layer sender) pair that has not failed a
//!   verification: the senders already verified keep being verified;
//! - **other**: everything else (new certificates, and pairs that failed
//!   once, until one of their frames verifies again), one flow per
//!   link-layer sender: unknown and failing sources share what the known
//!   ones leave, and one sender cannot crowd out another.
//!
//! The known class is served first, but every [`OTHER_EVERY`]th turn goes to
//! the other class when it waits, so that a busy channel of known senders
//! cannot keep a new genuine certificate out for ever. Each flow holds at
//! most [`ReceiverConfig::max_per_source`] frames (its oldest go first) and
//! all flows together [`ReceiverConfig::max_queued`]; the SPDUs and
//! certificates that failed are remembered, [`ReceiverConfig::failed_capacity`]
//! of each, oldest forgotten first. Memory is bounded by those counts.
//!
//! [`Scheduling::Fifo`] is the receiver as it was before this queue, kept
//! for experiments: one queue in arrival order, taken in batches (all that
//! waits when a batch starts) during which the node's control loop waits,
//! as a single-threaded agent that verifies every frame as it reads it.

use std::collections::{HashMap, VecDeque};

use bytes::Bytes;
use v2x_security::{Id8, SignerRef};

use crate::node::RxInfo;
use crate::types::{Instant, NodeId};

mod config;
mod memory;

pub use config::{Cost, ReceiverConfig, Scheduling};
use memory::Memory;

/// Evicted frames held for [`ReceiveQueue::poll_evicted`] at most.
const EVICTED_HELD: usize = 64;

/// Of this many turns when both classes wait, one goes to the other class.
pub const OTHER_EVERY: u32 = 8;

/// A frame taken off the link, waiting for its verification.
#[derive(Debug, Clone, PartialEq)]
pub struct Pending {
    /// When the node took it.
    pub taken: Instant,
    /// What the link said of it.
    pub rx: RxInfo,
    /// The WSM.
    pub wsm: Bytes,
}

/// Why the queue let a frame go without verifying it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum QueueDrop {
    /// Pushed out of a full flow or a full queue.
    Full,
    /// The same SPDU, or an SPDU carrying the same certificate, failed
    /// verification before.
    FailedBefore,
}

impl QueueDrop {
    /// `verify_queue_full` or `spdu_failed_before`.
    pub const fn name(self) -> &'static str {
        match self {
            QueueDrop::Full => "verify_queue_full",
            QueueDrop::FailedBefore => "spdu_failed_before",
        }
    }
}

/// What the queue did, for `metrics.json` (`verify_queue`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct QueueStats {
    /// `fair` or `fifo`.
    pub scheduling: &'static str,
    /// Frames queued for verification.
    pub queued: u64,
    /// Frames taken from the queue and verified (or refused by it).
    pub verified: u64,
    /// Frames pushed out of a full flow or queue.
    pub dropped_full: u64,
    /// Frames refused because their SPDU or certificate failed before.
    pub failed_before: u64,
    /// Of the frames taken from the queue, those of the known class.
    pub from_known: u64,
    /// Times a (signer, sender) pair was moved to the other class.
    pub suspects: u64,
    /// Most frames waiting at once.
    pub max_depth: u64,
    /// CPU charged to verification, µs (measured or modelled).
    pub cpu_us: u64,
    /// Longest a frame waited from its taking to its verification, µs.
    pub max_wait_us: u64,
    /// Batches ([`Scheduling::Fifo`]).
    pub batches: u64,
    /// Signed BSMs taken unverified (`security.verify = "on_demand"`).
    pub not_verified: u64,
    /// Certificates asked for by P2PCD (`security.p2pcd`).
    pub p2pcd_requested: u64,
    /// Own SPDUs signed with the certificate on a peer's P2PCD request.
    pub p2pcd_answered: u64,
}

/// A flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Flow {
    /// Known class: a signer heard from a link-layer sender.
    Known(Id8, NodeId),
    /// Other class: a link-layer sender.
    Other(NodeId),
}

/// A frame in a flow.
#[derive(Debug, Clone)]
struct Queued {
    frame: Pending,
    spdu: [u8; 16],
    signer: Option<Id8>,
    /// It carries a certificate the verifier did not know when it came.
    carries: bool,
}

/// A frame taken from the queue for verification.
#[derive(Debug, Clone)]
pub struct Taken {
    /// The frame.
    pub frame: Pending,
    spdu: [u8; 16],
    signer: Option<Id8>,
    carries: bool,
}

/// The receive queue (module docs). It holds no verifier: [`Inbound`]
/// takes a frame, verifies it and reports the outcome.
///
/// [`Inbound`]: crate::security::Inbound
#[derive(Debug, Clone)]
pub struct ReceiveQueue {
    config: ReceiverConfig,
    flows: HashMap<Flow, VecDeque<Queued>>,
    known_ring: VecDeque<Flow>,
    other_ring: VecDeque<Flow>,
    depth: usize,
    turn: u32,
    suspects: Memory<(Id8, NodeId)>,
    failed_spdus: Memory<[u8; 16]>,
    failed_certificates: Memory<Id8>,
    /// New certificates carried by frames waiting, with how many carry
    /// each: a digest naming one waits behind them.
    pending_certificates: HashMap<Id8, u32>,
    /// When the oldest frame waiting came (the queue was empty before it).
    ready_at: Instant,
    /// Frames pushed out, not yet taken by [`Self::poll_evicted`].
    evicted: VecDeque<RxInfo>,
    /// When the verifier may start its next verification.
    free_at: Option<Instant>,
    /// The `now` of the current slice, and the CPU spent in it (µs).
    slice: (Instant, u64),
    /// Frames left of the current batch ([`Scheduling::Fifo`]).
    batch_left: usize,
    stats: QueueStats,
}

/// How a frame offered to the queue went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admit {
    /// Queued.
    Queued,
    /// Verify it now: nothing about it costs a signature verification
    /// (a malformed SPDU, an unknown digest signer).
    Now,
    /// Refused without verification.
    Refused(QueueDrop),
}

impl ReceiveQueue {
    /// An empty queue.
    pub fn new(config: ReceiverConfig) -> Self {
        ReceiveQueue {
            config,
            flows: HashMap::new(),
            known_ring: VecDeque::new(),
            other_ring: VecDeque::new(),
            depth: 0,
            turn: 0,
            suspects: Memory::new(config.max_queued.max(1)),
            failed_spdus: Memory::new(config.failed_capacity),
            failed_certificates: Memory::new(config.failed_capacity),
            pending_certificates: HashMap::new(),
            evicted: VecDeque::new(),
            ready_at: Instant::from_micros(0),
            free_at: None,
            slice: (Instant::from_micros(0), 0),
            batch_left: 0,
            stats: QueueStats {
                scheduling: config.scheduling.name(),
                ..QueueStats::default()
            },
        }
    }

    /// Its limits.
    pub fn config(&self) -> &ReceiverConfig {
        &self.config
    }

    /// What it did.
    pub fn stats(&self) -> QueueStats {
        self.stats
    }

    /// Frames waiting.
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Offers `frame`, whose 1609.2 data is `dot2`, signed by `signer`
    /// (`None` when it did not parse), to the queue; `knows` says whether
    /// the verifier holds a certificate.
    pub fn admit(
        &mut self,
        frame: Pending,
        dot2: &[u8],
        signer: Option<&SignerRef<'_>>,
        knows: impl Fn(&Id8) -> bool,
    ) -> Admit {
        let Some(signer) = signer else {
            return Admit::Now;
        };
        let (id, known) = match signer {
            // Unknown, and no frame carrying it waits: refused at no cost.
            SignerRef::Digest(id) if !knows(id) && !self.pending_certificates.contains_key(id) => {
                return Admit::Now
            }
            // Its certificate waits in a frame before it (from the same
            // sender, normally: the same flow, so it goes after it).
            SignerRef::Digest(id) => (*id, knows(id)),
            SignerRef::Certificate { bytes, .. } => {
                let id = v2x_security::hashed_id8(bytes);
                if self.failed_certificates.contains(&id) {
                    self.stats.failed_before += 1;
                    return Admit::Refused(QueueDrop::FailedBefore);
                }
                (id, knows(&id))
            }
        };
        let hash = v2x_security::cert::sha256(dot2);
        let mut spdu = [0u8; 16];
        spdu.copy_from_slice(&hash[..16]);
        if self.failed_spdus.contains(&spdu) {
            self.stats.failed_before += 1;
            return Admit::Refused(QueueDrop::FailedBefore);
        }
        let sender = frame.rx.sender;
        let flow = match self.config.scheduling {
            Scheduling::Fifo => Flow::Other(NodeId(0)),
            Scheduling::Fair if known && !self.suspects.contains(&(id, sender)) => {
                Flow::Known(id, sender)
            }
            Scheduling::Fair => Flow::Other(sender),
        };
        let carries = !known && matches!(signer, SignerRef::Certificate { .. });
        let queued = Queued {
            frame,
            spdu,
            signer: Some(id),
            carries,
        };
        let admitted = self.push(flow, queued);
        if carries && admitted == Admit::Queued {
            *self.pending_certificates.entry(id).or_default() += 1;
        }
        admitted
    }

    /// `old` was pushed out: held for [`Self::poll_evicted`].
    fn evict(&mut self, old: Queued) {
        if self.evicted.len() >= EVICTED_HELD {
            self.evicted.pop_front();
        }
        self.evicted.push_back(old.frame.rx);
    }

    /// A frame pushed out of the queue since the last call (what the link
    /// said of it), for the node's counters: call until `None` after
    /// every [`Self::admit`].
    pub fn poll_evicted(&mut self) -> Option<RxInfo> {
        self.evicted.pop_front()
    }

    /// A frame carrying a new certificate left the queue.
    fn certificate_left(&mut self, queued: &Queued) {
        let Some(id) = queued.signer.filter(|_| queued.carries) else {
            return;
        };
        if let Some(n) = self.pending_certificates.get_mut(&id) {
            *n -= 1;
            if *n == 0 {
                self.pending_certificates.remove(&id);
            }
        }
    }

    fn push(&mut self, flow: Flow, queued: Queued) -> Admit {
        let per_flow = self.config.max_per_source.max(1);
        let own = self.flows.get(&flow).map_or(0, VecDeque::len);
        if own >= per_flow || (self.depth >= self.config.max_queued && own > 0) {
            // The flow's own oldest goes.
            if let Some(old) = self.pop_from(flow) {
                self.certificate_left(&old);
                self.evict(old);
            }
            self.stats.dropped_full += 1;
        } else if self.depth >= self.config.max_queued.max(1) {
            // A new flow in a full queue: the other class's next flow
            // gives up its oldest, or the newcomer is refused.
            match self.other_ring.front().copied() {
                Some(victim) if victim != flow => {
                    if let Some(old) = self.pop_from(victim) {
                        self.certificate_left(&old);
                        self.evict(old);
                    }
                    self.stats.dropped_full += 1;
                }
                _ => {
                    self.stats.dropped_full += 1;
                    return Admit::Refused(QueueDrop::Full);
                }
            }
        }
        if self.depth == 0 {
            self.ready_at = queued.frame.taken;
        }
        let queue = self.flows.entry(flow).or_default();
        if queue.is_empty() {
            match flow {
                Flow::Known(..) => self.known_ring.push_back(flow),
                Flow::Other(_) => self.other_ring.push_back(flow),
            }
        }
        queue.push_back(queued);
        self.depth += 1;
        self.stats.queued += 1;
        self.stats.max_depth = self.stats.max_depth.max(self.depth as u64);
        Admit::Queued
    }

    /// Removes the oldest frame of `flow` (which must hold one).
    fn pop_from(&mut self, flow: Flow) -> Option<Queued> {
        let queue = self.flows.get_mut(&flow)?;
        let queued = queue.pop_front();
        if queued.is_some() {
            self.depth -= 1;
        }
        if queue.is_empty() {
            self.flows.remove(&flow);
            let ring = match flow {
                Flow::Known(..) => &mut self.known_ring,
                Flow::Other(_) => &mut self.other_ring,
            };
            if let Some(i) = ring.iter().position(|f| *f == flow) {
                ring.remove(i);
            }
        }
        queued
    }

    /// When it wants to verify next: `None` with nothing waiting.
    pub fn next_work(&self) -> Option<Instant> {
        if self.depth == 0 {
            return None;
        }
        let (at, spent) = self.slice;
        // Nothing is due before the first frame waiting came.
        let at = at.max(self.ready_at);
        if self.config.scheduling == Scheduling::Fifo && matches!(self.config.cost, Cost::Measured)
        {
            // Due at once (the old receiver has no budget).
            return Some(at);
        }
        let free = self.free_at.map_or(at, |f| f.max(self.ready_at));
        if spent >= self.config.slice_us && free <= at {
            // The slice is used up: after the driver's next turn.
            return Some(at + std::time::Duration::from_micros(1));
        }
        Some(free)
    }

    /// Whether the control loop must wait ([`Scheduling::Fifo`], a batch
    /// in progress).
    pub fn holds_control(&self) -> bool {
        self.batch_left > 0
    }

    /// The next frame to verify at `now`, if the budget allows one.
    pub fn take(&mut self, now: Instant) -> Option<Taken> {
        if self.depth == 0 {
            return None;
        }
        if self.slice.0 != now {
            self.slice = (now, 0);
        }
        let measured = matches!(self.config.cost, Cost::Measured);
        let fifo = self.config.scheduling == Scheduling::Fifo;
        if measured && fifo {
            // The old receiver verifies all that waits, on its own time.
        } else if self.free_at.is_some_and(|f| f > now)
            || (measured && self.slice.1 >= self.config.slice_us)
        {
            return None;
        }
        if fifo && self.batch_left == 0 {
            self.batch_left = self.depth;
            self.stats.batches += 1;
        }
        let from_other = self.known_ring.is_empty()
            || (!self.other_ring.is_empty() && self.turn % OTHER_EVERY == OTHER_EVERY - 1);
        self.turn = self.turn.wrapping_add(1);
        let flow = if from_other {
            self.other_ring.pop_front()?
        } else {
            self.known_ring.pop_front()?
        };
        let queue = self.flows.get_mut(&flow)?;
        let queued = queue.pop_front()?;
        self.depth -= 1;
        if queue.is_empty() {
            self.flows.remove(&flow);
        } else if from_other {
            self.other_ring.push_back(flow);
        } else {
            self.known_ring.push_back(flow);
        }
        if !from_other {
            self.stats.from_known += 1;
        }
        self.certificate_left(&queued);
        self.batch_left = self.batch_left.saturating_sub(1);
        let waited = now.saturating_since(queued.frame.taken).as_micros();
        self.stats.max_wait_us = self.stats.max_wait_us.max(waited as u64);
        Some(Taken {
            frame: queued.frame,
            spdu: queued.spdu,
            signer: queued.signer,
            carries: queued.carries,
        })
    }

    /// Reports what verifying `taken` at `now` cost (`cpu_us`, measured or
    /// modelled) and how it ended: `failed` for a signature or chain that
    /// did not verify, with the certificate that did not chain, if that
    /// was it.
    pub fn done(
        &mut self,
        now: Instant,
        taken: &Taken,
        cpu_us: u64,
        outcome: Outcome,
        bad_certificate: Option<Id8>,
    ) {
        self.stats.verified += 1;
        self.stats.cpu_us += cpu_us;
        self.slice.1 += cpu_us;
        let share = self.config.share.clamp(f64::MIN_POSITIVE, 1.0);
        let scale = self.config.time_scale.max(f64::MIN_POSITIVE);
        let credit = (self.config.burst_us as f64 / share * scale) as u64;
        let start = match self.free_at {
            Some(f) => f.max(Instant::from_micros(now.micros().saturating_sub(credit))),
            None => now,
        };
        let busy = (cpu_us as f64 / share * scale).round() as u64;
        self.free_at = Some(start + std::time::Duration::from_micros(busy));
        // A pair is a signer the verifier knew, heard from a sender.
        let pair = taken
            .signer
            .filter(|_| !taken.carries)
            .map(|id| (id, taken.frame.rx.sender));
        match outcome {
            Outcome::Failed => {
                self.failed_spdus.insert(taken.spdu);
                if let Some(id) = bad_certificate {
                    self.failed_certificates.insert(id);
                }
                if let Some(pair) = pair {
                    if self.config.scheduling == Scheduling::Fair && self.suspects.insert(pair) {
                        self.stats.suspects += 1;
                    }
                }
            }
            Outcome::Verified => {
                if let Some(pair) = pair {
                    self.suspects.remove(&pair);
                }
            }
            Outcome::Other => {}
        }
    }

    /// The cost of a verification that ran `signatures` signature and
    /// `chains` chain verifications, in the fixed model; `None` when
    /// costs are measured.
    pub fn modelled_cost(&self, signatures: u64, chains: u64) -> Option<u64> {
        match self.config.cost {
            Cost::Fixed {
                signature_us,
                chain_us,
            } => Some(signatures * u64::from(signature_us) + chains * u64::from(chain_us)),
            Cost::Measured => None,
        }
    }
}

/// How a verification ended, for the queue's memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The signature verified.
    Verified,
    /// A signature (the SPDU's or its certificate's) did not verify: the
    /// SPDU is remembered, the pair is a suspect.
    Failed,
    /// Refused for a reason that does not say it is forged (its time, a
    /// replay, a permission).
    Other,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{GeoPos, TxMeta};

    fn frame(sender: u32, t_us: u64) -> Pending {
        let meta = TxMeta {
            sender: NodeId(sender),
            seq: 0,
            tx_time: Instant::from_micros(t_us),
            position: GeoPos::new(0.0, 0.0),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        Pending {
            taken: Instant::from_micros(t_us),
            rx: RxInfo::new(&meta, Instant::from_micros(t_us), None),
            wsm: Bytes::from_static(b"wsm"),
        }
    }

    /// Offers a digest-signed frame of `signer` (known or not) from
    /// `sender`, with distinct SPDU octets `n`.
    fn offer(q: &mut ReceiveQueue, sender: u32, signer: u8, known: bool, n: u64) -> Admit {
        let id = [signer; 8];
        let spdu = n.to_be_bytes();
        let digest = SignerRef::Digest(id);
        q.admit(frame(sender, 0), &spdu, Some(&digest), |_| known)
    }

    #[test]
    fn known_signers_go_first_and_the_other_class_still_gets_its_turn() {
        let mut q = ReceiveQueue::new(ReceiverConfig::default());
        let now = Instant::from_micros(0);
        // A flooder naming a known signer: its first frame fails, and its
        // (signer, sender) pair becomes a suspect.
        assert_eq!(offer(&mut q, 66, 9, true, 1000), Admit::Queued);
        let t = q.take(now).unwrap();
        q.done(now, &t, 0, Outcome::Failed, None);
        assert_eq!(q.stats().suspects, 1);
        // From now on its frames share the other class.
        for n in 0..40 {
            offer(&mut q, 66, 9, true, 2000 + n);
        }
        for n in 0..4 {
            assert_eq!(offer(&mut q, 1, 1, true, n), Admit::Queued);
        }
        let mut order = Vec::new();
        while let Some(t) = q.take(now) {
            order.push(t.frame.rx.sender.0);
            q.done(now, &t, 0, Outcome::Other, None);
        }
        // The genuine sender's four first, but for the other class's turn.
        assert_eq!(order.len(), 44);
        let genuine: Vec<_> = (0..order.len()).filter(|i| order[*i] == 1).collect();
        assert_eq!(genuine.len(), 4, "{order:?}");
        assert!(genuine.iter().all(|i| *i < 5), "{order:?}");
        // A frame of the suspect pair that verifies clears it.
        offer(&mut q, 66, 9, true, 3000);
        let t = q.take(now).unwrap();
        q.done(now, &t, 0, Outcome::Verified, None);
        offer(&mut q, 66, 9, true, 3001);
        offer(&mut q, 2, 2, true, 3002);
        q.take(now).unwrap();
        // The flooder's first, the genuine four, the cleared pair's.
        assert_eq!(q.stats().from_known, 1 + 4 + 1);
    }

    #[test]
    fn a_flow_holds_at_most_its_share_and_the_queue_its_total() {
        let config = ReceiverConfig {
            max_queued: 100,
            max_per_source: 10,
            ..ReceiverConfig::default()
        };
        let mut q = ReceiveQueue::new(config);
        for n in 0..1000 {
            offer(&mut q, 66, 9, true, n);
        }
        assert_eq!(q.depth(), 10);
        for s in 0..1000 {
            offer(&mut q, 1000 + s, 9, true, 5000 + u64::from(s));
        }
        assert_eq!(q.depth(), 100);
        assert!(q.stats().dropped_full >= 990 + 900);
    }

    #[test]
    fn failed_spdus_and_certificates_are_refused_without_verification() {
        let mut q = ReceiveQueue::new(ReceiverConfig::default());
        let now = Instant::from_micros(0);
        offer(&mut q, 66, 9, true, 7);
        let t = q.take(now).unwrap();
        q.done(now, &t, 100, Outcome::Failed, Some([5; 8]));
        assert_eq!(
            offer(&mut q, 67, 9, true, 7),
            Admit::Refused(QueueDrop::FailedBefore)
        );
        assert_eq!(q.stats().failed_before, 1);
    }

    #[test]
    fn the_budget_spaces_verifications_by_cost_over_share() {
        let config = ReceiverConfig {
            burst_us: 0,
            ..ReceiverConfig::default()
        };
        let mut q = ReceiveQueue::new(config);
        for n in 0..3 {
            offer(&mut q, 1, 1, true, n);
        }
        let t0 = Instant::from_micros(1_000_000);
        let t = q.take(t0).unwrap();
        q.done(t0, &t, 100, Outcome::Verified, None);
        // Share 0.5: 100 µs of CPU, then 200 µs before the next.
        assert!(q.take(t0).is_none());
        assert_eq!(
            q.next_work(),
            Some(t0 + std::time::Duration::from_micros(200))
        );
        assert!(q.take(t0 + std::time::Duration::from_micros(200)).is_some());
    }

    #[test]
    fn fifo_holds_control_for_a_batch() {
        let mut q = ReceiveQueue::new(ReceiverConfig::fifo());
        for n in 0..3 {
            offer(&mut q, 66, 9, true, n);
        }
        let now = Instant::from_micros(0);
        let t = q.take(now).unwrap();
        assert!(q.holds_control());
        q.done(now, &t, 100, Outcome::Failed, None);
        // No memory of failures in the old receiver.
        assert_eq!(offer(&mut q, 66, 9, true, 0), Admit::Queued);
        // The batch was the three waiting when it began.
        for i in 1..=2 {
            let later = Instant::from_micros(10_000 * i);
            let t = q.take(later).unwrap();
            q.done(later, &t, 100, Outcome::Other, None);
        }
        assert!(!q.holds_control());
        assert_eq!(q.stats().batches, 1);
    }
}
