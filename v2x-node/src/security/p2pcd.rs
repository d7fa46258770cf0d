//! IEEE 1609.2 peer-to-peer certificate distribution (P2PCD) on a node,
//! `security.p2pcd = true`: a receiver that cannot verify a digest-signed
//! SPDU because it has never seen the signer's certificate asks for it in
//! its next own SPDU (the certificate's HashedId3 in headerInfo's
//! `p2pcdLearningRequest`, one per SPDU: the field of the root of
//! HeaderInfo, which this stack parses without extensions), and a signer that hears its own certificate asked
//! for signs its next SPDU with the whole certificate, as J2945/1 has a
//! signer do once a second. The receiver learns it from that SPDU as from
//! any certificate-signed one.
//!
//! Bounds: a certificate is asked for at most once per [`ASK_INTERVAL_US`],
//! at most [`MAX_WANTED`] wait to be asked for, one goes in each SPDU; a
//! request is honoured from any SPDU that parses, verified or
//! not (the signer may not know the requester yet), so what a forged
//! request can do is make the node sign its next SPDU with its certificate:
//! at most every SPDU it sends, a hundred-odd octets more each.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex};

use v2x_security::{hashed_id3, Id8};

use crate::types::Instant;

/// Certificates waiting to be asked for at most.
pub const MAX_WANTED: usize = 32;
/// The least time between two requests for one certificate (µs).
pub const ASK_INTERVAL_US: u64 = 1_000_000;

/// A node's P2PCD state, shared by its receive path and its signer (the
/// node holds both; see the module docs).
#[derive(Debug, Clone)]
pub struct P2pcd(Arc<Mutex<State>>);

#[derive(Debug)]
struct State {
    own: [u8; 3],
    wanted: VecDeque<[u8; 3]>,
    /// When each certificate was last asked for (bounded: cleared of those
    /// asked for long ago when full).
    asked: HashMap<[u8; 3], Instant>,
    answer: bool,
    stats: P2pcdStats,
}

/// What a node's P2PCD did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct P2pcdStats {
    /// Certificates asked for (each HashedId3 in an own SPDU).
    pub requested: u64,
    /// Own SPDUs signed with the certificate because a peer asked for it.
    pub answered: u64,
    /// SPDUs heard asking for this node's certificate.
    pub asked_for: u64,
}

impl P2pcd {
    /// The state of a node whose certificate's HashedId8 is `own`.
    pub fn new(own: Id8) -> Self {
        P2pcd(Arc::new(Mutex::new(State {
            own: hashed_id3(&own),
            wanted: VecDeque::new(),
            asked: HashMap::new(),
            answer: false,
            stats: P2pcdStats::default(),
        })))
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// A digest-signed SPDU of the unknown certificate `id` was refused at
    /// `now`: ask for it (module docs for the bounds).
    pub fn want(&self, id: &Id8, now: Instant) {
        let id3 = hashed_id3(id);
        let mut s = self.state();
        let recent = s
            .asked
            .get(&id3)
            .is_some_and(|t| now.micros().saturating_sub(t.micros()) < ASK_INTERVAL_US);
        if recent || s.wanted.contains(&id3) || s.wanted.len() >= MAX_WANTED {
            return;
        }
        s.wanted.push_back(id3);
    }

    /// The HashedId3 to ask for in the SPDU signed at `now`, if any.
    pub fn take_request(&self, now: Instant) -> Option<[u8; 3]> {
        let mut s = self.state();
        let id3 = s.wanted.pop_front()?;
        if s.asked.len() >= 4 * MAX_WANTED {
            s.asked
                .retain(|_, t| now.micros().saturating_sub(t.micros()) < ASK_INTERVAL_US);
        }
        s.asked.insert(id3, now);
        s.stats.requested += 1;
        Some(id3)
    }

    /// An SPDU asked for the certificate `request`: when it is this node's,
    /// its next SPDU carries it.
    pub fn heard(&self, request: [u8; 3]) {
        let mut s = self.state();
        if request == s.own {
            s.answer = true;
            s.stats.asked_for += 1;
        }
    }

    /// Whether the next SPDU must carry the certificate (then counted as an
    /// answer).
    pub fn take_answer(&self) -> bool {
        let mut s = self.state();
        let answer = std::mem::take(&mut s.answer);
        s.stats.answered += u64::from(answer);
        answer
    }

    /// Its counters.
    pub fn stats(&self) -> P2pcdStats {
        self.state().stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asks_once_a_second_within_bounds_and_answers_its_own() {
        let p = P2pcd::new([0, 0, 0, 0, 0, 1, 2, 3]);
        let t = |ms: u64| Instant::from_millis(ms);
        let other = [9, 9, 9, 9, 9, 4, 5, 6];
        p.want(&other, t(0));
        p.want(&other, t(1));
        assert_eq!(p.take_request(t(2)), Some([4, 5, 6]));
        assert_eq!(p.take_request(t(3)), None);
        // Asked for: not again within the second.
        p.want(&other, t(500));
        assert_eq!(p.take_request(t(501)), None);
        p.want(&other, t(1002));
        assert_eq!(p.take_request(t(1003)), Some([4, 5, 6]));
        // Bounded.
        for k in 0..100u8 {
            p.want(&[k, 0, 0, 0, 0, k, 0, 1], t(2000));
        }
        let mut asked = 0;
        while p.take_request(t(2001)).is_some() {
            asked += 1;
        }
        assert_eq!(asked, MAX_WANTED);
        // Its own certificate asked for: the next SPDU carries it, once.
        p.heard([7, 7, 7]);
        assert!(!p.take_answer());
        p.heard([1, 2, 3]);
        assert!(p.take_answer());
        assert!(!p.take_answer());
        let s = p.stats();
        assert_eq!((s.answered, s.asked_for), (1, 1));
        assert_eq!(s.requested, 2 + MAX_WANTED as u64);
    }
}
