//! `model = "channel"` over UDP (issue 17): the shared 802.11p channel as
//! one process hears it. Sans-IO.
//!
//! Every process on the group receives every datagram, so each one knows
//! what was on air near it: each frame's airtime (from its transmit time and
//! length, [`airtime_us`]) and its power here (the `nakagami` link budget,
//! faded, from the radio model). [`Air`] keeps that list, bounded, and
//! answers the two questions the in-memory medium answers with its global
//! view ([`crate::medium`]):
//!
//! - **Reception** ([`Air::decide`]), at a frame's delivery time (its end
//!   plus the link latency, so every frame that overlapped it has arrived
//!   when the latency is at least the loopback's fraction of a millisecond):
//!   lost as `half_duplex` when this node transmitted meanwhile, as
//!   `collision` when its SINR against the noise floor and every overlapping
//!   frame drops below the capture threshold ([`capture_db`]) anywhere on
//!   its airtime, or, with `frame_capture = false`, when it started while
//!   the node was locked onto an earlier frame whose preamble it detected.
//! - **Channel access** ([`Air::access`]), when the node hands a frame to
//!   its transport: EDCA with the OCB parameters. Idle for at least AIFS,
//!   it goes at once; otherwise it waits for the medium to be idle, then
//!   AIFS and a backoff of `0..=CWmin` slots drawn from a seeded stream. The
//!   medium is busy while a frame heard is at least `cca_threshold_dbm`
//!   here, or all frames on air together reach `cca_energy_dbm`.
//!
//! What differs from the medium: a node senses only frames that reached it
//! before it decides (a contender that starts within the loopback's
//! transit, tens of µs, is not sensed and may collide), a backoff is drawn
//! per frame and does not freeze and resume across busy periods, and the
//! node's busy ratio is not measured.

use std::collections::{BTreeMap, VecDeque};
use std::ops::Bound;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use v2x_node::types::NodeId;

use super::arith::{min_sinr, BusyWindows, Edca, CBR_WINDOW_US, PREAMBLE_DETECT_SNR_DB};
use crate::config::LinkConfig;
use crate::loss::LossReason;
use crate::ofdm::{airtime_us, SLOT_US};
use crate::propagation::mw;

/// Frames remembered at most; the oldest go first (a flood of forged frames
/// costs no more memory, and is jamming while it lasts).
pub const MAX_HEARD: usize = 16_384;

/// Frames whose end lies longer ago than this (µs) are forgotten: longer
/// than any latency a delivery can be held for in practice.
pub const HEARD_FOR_US: u64 = 2_000_000;

/// The busy ratio is measured up to this long (µs) before the time it is
/// asked for: the frames that started by then have arrived (a datagram is
/// sent when its frame goes on air and crosses the loopback in tens of µs).
pub const BUSY_SETTLE_US: u64 = 5_000;

/// How many busy periods [`Air::access`] looks past, one after the other,
/// before it settles on a start: the first plus 64 chained ones (frames
/// heard that start before the start found so far). A bound, so that a
/// channel saturated by a flood of heard frames cannot keep it looping;
/// what it misses, [`Air::defer`] re-checks when the start comes.
pub const ACCESS_ROUNDS: usize = 65;

#[derive(Debug, Clone, Copy)]
struct Heard {
    end: u64,
    mw: f64,
    /// `frame_capture = false`: this node could not lock onto it (it was
    /// locked onto another, transmitting, or missed the preamble).
    blocked: bool,
}

/// A frame's place on the air, for [`Air::decide`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnAir {
    id: u64,
    /// Start (µs, the frame's transmit time) and end of its airtime.
    pub start: u64,
    /// End of its airtime (µs).
    pub end: u64,
    mw: f64,
}

/// The channel as one node hears it (module docs).
#[derive(Debug, Clone)]
pub struct Air {
    rate_mbps: f64,
    capture: f64,
    noise_mw: f64,
    cca_mw: f64,
    energy_mw: f64,
    lock_on: bool,
    detect_mw: f64,
    detect_snr: f64,
    edca: Edca,
    /// By (start µs, id): every query is a range of starts, so a flood
    /// costs each decision only the frames that overlap it.
    heard: BTreeMap<(u64, u64), Heard>,
    /// The longest airtime held (µs): a frame ending after `t` started
    /// after `t` minus this.
    max_air_us: u64,
    /// This node's own transmissions (start, end).
    own: VecDeque<(u64, u64)>,
    /// Lock-on: receiving the frame it locked onto until then (µs).
    locked_until: u64,
    next_id: u64,
    rng: ChaCha8Rng,
    evicted: u64,
    /// Access delays (µs) of the frames sent: count, sum, max.
    accesses: (u64, u64, u64),
    /// Its channel busy ratio in 100 ms windows, from the first time asked,
    /// and how far (µs) it has been measured.
    busy: Option<(BusyWindows, u64)>,
}

impl Air {
    /// The channel of `config` as node `node` hears it; its backoff stream
    /// is keyed by `seed` and the node.
    pub fn new(config: &LinkConfig, seed: u64, node: NodeId) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7564_702d_6564_6361);
        rng.set_stream(u64::from(node.0));
        Air {
            rate_mbps: config.data_rate_mbps,
            capture: 10f64.powf(config.capture_db() / 10.0),
            noise_mw: mw(config.noise_floor_dbm),
            cca_mw: mw(config.cca_threshold_dbm),
            energy_mw: mw(config.cca_energy_dbm),
            lock_on: !config.frame_capture,
            detect_mw: mw(config.sensitivity_dbm),
            detect_snr: 10f64.powf(PREAMBLE_DETECT_SNR_DB / 10.0),
            edca: Edca::ocb(config.access_category),
            heard: BTreeMap::new(),
            max_air_us: 0,
            own: VecDeque::new(),
            locked_until: 0,
            next_id: 0,
            rng,
            evicted: 0,
            accesses: (0, 0, 0),
            busy: None,
        }
    }

    /// Airtime (µs) of a frame carrying `wsm_len` octets of WSM.
    pub fn airtime_us(&self, wsm_len: usize) -> u64 {
        airtime_us(wsm_len, self.rate_mbps).expect("validated data rate")
    }

    /// A frame that started at `start_us` with `wsm_len` octets
    /// reached this node at `dbm` (faded); `detectable` when the radio model
    /// would deliver it alone. Returns its place on the air.
    pub fn heard(&mut self, start_us: u64, wsm_len: usize, dbm: f64, detectable: bool) -> OnAir {
        let end = start_us + self.airtime_us(wsm_len);
        self.forget(start_us);
        let p = if dbm.is_finite() { mw(dbm) } else { 0.0 };
        let blocked = self.lock_on && {
            // What was on air at its start, against its preamble.
            let on_air: f64 = self.around(start_us, start_us + 1).map(|(_, h)| h.mw).sum();
            let transmitting = self.own.iter().any(|&(s, e)| s <= start_us && e > start_us);
            let detected = detectable
                && p >= self.detect_mw
                && p >= self.detect_snr * (self.noise_mw + on_air);
            if self.locked_until <= start_us && !transmitting && detected {
                self.locked_until = end;
                false
            } else {
                true
            }
        };
        let id = self.next_id;
        self.next_id += 1;
        if self.heard.len() >= MAX_HEARD {
            self.heard.pop_first();
            self.evicted += 1;
        }
        self.max_air_us = self.max_air_us.max(end - start_us);
        self.heard.insert(
            (start_us, id),
            Heard {
                end,
                mw: p,
                blocked,
            },
        );
        OnAir {
            id,
            start: start_us,
            end,
            mw: p,
        }
    }

    /// This node transmitted from `start_us` to `end_us` a frame handed
    /// over at `handed_over_us` (the difference is its access delay).
    pub fn transmitted(&mut self, handed_over_us: u64, start_us: u64, end_us: u64) {
        if self.own.len() >= MAX_HEARD {
            self.own.pop_front();
        }
        self.own.push_back((start_us, end_us));
        let delay = start_us.saturating_sub(handed_over_us);
        let (n, sum, max) = self.accesses;
        self.accesses = (n + 1, sum + delay, max.max(delay));
    }

    /// Whether the frame at `frame` is received here (module docs).
    pub fn decide(&self, frame: &OnAir) -> Result<(), LossReason> {
        let (t0, t1) = (frame.start, frame.end);
        if self.own.iter().any(|&(s, e)| s < t1 && e > t0) {
            return Err(LossReason::HalfDuplex);
        }
        if self
            .heard
            .get(&(frame.start, frame.id))
            .is_some_and(|h| h.blocked)
        {
            return Err(LossReason::Collision);
        }
        let interferers: Vec<(u64, u64, f64)> = self
            .around(t0, t1)
            .filter(|((_, id), _)| *id != frame.id)
            .map(|(&(start, _), h)| (start, h.end, h.mw))
            .collect();
        if min_sinr(frame.mw, self.noise_mw, t0, t1, &interferers) < self.capture {
            return Err(LossReason::Collision);
        }
        Ok(())
    }

    /// When (µs) a frame handed over at `now_us` goes on air (module docs).
    pub fn access(&mut self, now_us: u64) -> u64 {
        // Frames heard that start before then keep the medium busy.
        self.wait_for_idle(now_us, ACCESS_ROUNDS)
    }

    /// Called when the time `start_us` that [`Air::access`] gave has come:
    /// a frame heard meanwhile that keeps the medium busy then pushes the
    /// start past its end, AIFS and a fresh backoff; otherwise `start_us`.
    pub fn defer(&mut self, start_us: u64) -> u64 {
        // One round: a later frame heard meanwhile is the next defer's.
        self.wait_for_idle(start_us, 1)
    }

    /// From `t`: at once when the medium is idle (and was for AIFS), else
    /// past the busy period's end, AIFS and a backoff of 0..=CWmin slots
    /// (drawn once), re-checked up to `rounds` times against the frames
    /// heard that start before then.
    fn wait_for_idle(&mut self, t: u64, rounds: usize) -> u64 {
        let aifs = self.edca.aifs_us();
        let mut slots = None;
        let mut at = t;
        for _ in 0..rounds {
            match self.busy_until(at) {
                Some(busy) if busy + aifs > at => {
                    let cw = self.edca.cw_min;
                    let n = *slots.get_or_insert_with(|| u64::from(self.rng.gen_range(0..=cw)));
                    at = busy + aifs + n * SLOT_US;
                }
                _ => break,
            }
        }
        at
    }

    /// The end of the medium's busy period covering `t` (or ending within
    /// AIFS before it), if any: frames heard, and this node's own.
    fn busy_until(&self, t: u64) -> Option<u64> {
        let aifs = self.edca.aifs_us();
        let mut busy: Option<u64> = None;
        let mut energy = 0.0;
        let mut energy_end = 0;
        for (_, h) in self.around(t.saturating_sub(aifs), t + 1) {
            if h.mw >= self.cca_mw {
                busy = Some(busy.map_or(h.end, |b| b.max(h.end)));
            }
            if h.end > t {
                energy += h.mw;
                energy_end = energy_end.max(h.end);
            }
        }
        if energy >= self.energy_mw {
            busy = Some(busy.map_or(energy_end, |b| b.max(energy_end)));
        }
        // Its own last frame (they never overlap): the next waits for its
        // end, AIFS and a backoff like any other.
        if let Some(&(start, end)) = self.own.back() {
            if start <= t && end + aifs > t {
                busy = Some(busy.map_or(end, |b| b.max(end)));
            }
        }
        busy
    }

    /// The frames on air at some time in `[t0, t1)`: started before `t1`,
    /// ending after `t0`.
    fn around(&self, t0: u64, t1: u64) -> impl Iterator<Item = (&(u64, u64), &Heard)> {
        let from = t0.saturating_sub(self.max_air_us);
        self.heard
            .range((Bound::Included((from, 0)), Bound::Excluded((t1, 0))))
            .filter(move |(_, h)| h.end > t0)
    }

    fn forget(&mut self, now_us: u64) {
        let horizon = now_us.saturating_sub(HEARD_FOR_US);
        while self
            .heard
            .first_key_value()
            .is_some_and(|((start, _), _)| start + self.max_air_us < horizon)
        {
            self.heard.pop_first();
        }
        while self.own.front().is_some_and(|&(_, e)| e < horizon) {
            self.own.pop_front();
        }
    }

    /// This node's channel busy ratio at `now_us` over the 100 ms windows
    /// closed so far (measured up to [`BUSY_SETTLE_US`] before): how many,
    /// and the sum of their ratios, as the medium's
    /// `channel_busy_windows` gives them (windows from the first call).
    /// Busy: while it transmits, while a frame it hears is at or above the
    /// CCA threshold, or while their summed power is at or above the energy
    /// threshold. Time it was not asked about for longer than frames are
    /// held ([`HEARD_FOR_US`]) counts idle.
    pub fn busy_windows(&mut self, now_us: u64) -> (u64, f64) {
        let upto = now_us.saturating_sub(BUSY_SETTLE_US);
        let (mut windows, from) = self.busy.take().unwrap_or_else(|| {
            let start = upto - upto % CBR_WINDOW_US;
            (BusyWindows::new(start), start)
        });
        let from = from.max(upto.saturating_sub(HEARD_FOR_US));
        if upto > from {
            // Edges of the frames on air in [from, upto): (t, +1/-1, mW,
            // at or above CCA, own).
            let mut edges: Vec<(u64, i8, f64, bool)> = Vec::new();
            for ((start, _), h) in self.around(from, upto) {
                let sensed = h.mw >= self.cca_mw;
                edges.push(((*start).max(from), 1, h.mw, sensed));
                edges.push((h.end.min(upto), -1, h.mw, sensed));
            }
            for &(s0, e0) in &self.own {
                if s0 < upto && e0 > from {
                    edges.push((s0.max(from), 1, 0.0, true));
                    edges.push((e0.min(upto), -1, 0.0, true));
                }
            }
            edges.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
            let (mut sensed, mut energy) = (0i64, 0.0f64);
            let mut busy_since: Option<u64> = None;
            for (t, d, p, cca) in edges {
                if cca {
                    sensed += i64::from(d);
                }
                energy += f64::from(d) * p;
                let busy = sensed > 0 || energy >= self.energy_mw * (1.0 - 1e-9);
                match (busy, busy_since) {
                    (true, None) => busy_since = Some(t),
                    (false, Some(b)) => {
                        windows.add_busy(b, t);
                        busy_since = None;
                    }
                    _ => {}
                }
            }
            if let Some(b) = busy_since {
                windows.add_busy(b, upto);
            }
            windows.close_until(upto);
        }
        let (closed, mean, _) = windows.summary();
        self.busy = Some((windows, upto.max(from)));
        (closed, mean * closed as f64)
    }

    /// What [`Air::busy_windows`] last measured: windows closed and their
    /// busy time (µs).
    pub fn busy_measured(&self) -> (u64, u64) {
        self.busy.as_ref().map_or((0, 0), |(w, _)| w.closed_busy())
    }

    /// Frames forgotten early because [`MAX_HEARD`] were held.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }

    /// Frames held now.
    pub fn held(&self) -> usize {
        self.heard.len()
    }

    /// Access delays of the frames sent: count, sum and max (µs).
    pub fn access_totals(&self) -> (u64, u64, u64) {
        self.accesses
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LinkModel;

    fn cfg() -> LinkConfig {
        LinkConfig {
            model: LinkModel::Channel,
            fading: false,
            ..LinkConfig::default()
        }
    }

    #[test]
    fn overlapping_equal_frames_collide_and_apart_they_do_not() {
        let mut air = Air::new(&cfg(), 1, NodeId(9));
        let a = air.heard(1_000, 100, -70.0, true);
        let b = air.heard(1_100, 100, -70.0, true);
        assert_eq!(air.decide(&a), Err(LossReason::Collision));
        assert_eq!(air.decide(&b), Err(LossReason::Collision));
        let c = air.heard(10_000, 100, -70.0, true);
        assert_eq!(air.decide(&c), Ok(()));
        // 10 dB stronger than what overlaps it: captured.
        let d = air.heard(20_000, 100, -60.0, true);
        let e = air.heard(20_050, 100, -70.0, true);
        assert_eq!(air.decide(&d), Ok(()));
        assert_eq!(air.decide(&e), Err(LossReason::Collision));
        // Own transmission overlapping: half duplex.
        air.transmitted(30_000, 30_000, 30_232);
        let f = air.heard(30_100, 100, -60.0, true);
        assert_eq!(air.decide(&f), Err(LossReason::HalfDuplex));
    }

    #[test]
    fn lock_on_loses_the_stronger_later_frame() {
        let c = LinkConfig {
            frame_capture: false,
            ..cfg()
        };
        let mut air = Air::new(&c, 1, NodeId(9));
        let weak = air.heard(1_000, 100, -85.0, true);
        let strong = air.heard(1_050, 100, -60.0, true);
        assert_eq!(air.decide(&strong), Err(LossReason::Collision));
        assert_eq!(air.decide(&weak), Err(LossReason::Collision));
        // Undetectable first frame: no lock.
        let _faint = air.heard(10_000, 100, -96.0, false);
        let strong = air.heard(10_050, 100, -60.0, true);
        assert_eq!(air.decide(&strong), Ok(()));
    }

    #[test]
    fn access_waits_for_the_medium_then_aifs_and_backoff() {
        let mut air = Air::new(&cfg(), 1, NodeId(9));
        // Idle: at once.
        assert_eq!(air.access(500), 500);
        // A sensed frame (-70 dBm >= -85) on air from 1000 to 1232.
        let f = air.heard(1_000, 100, -70.0, true);
        assert_eq!(f.end, 1_232);
        let aifs = Edca::ocb(crate::config::AccessCategory::Vo).aifs_us();
        for _ in 0..50 {
            let at = air.access(1_100);
            let slots = (at - f.end - aifs) / SLOT_US;
            assert!(at >= f.end + aifs && (at - f.end - aifs) % SLOT_US == 0 && slots <= 3);
        }
        // Within AIFS after its end: still waits; long after: at once.
        assert!(air.access(1_240) >= f.end + aifs);
        assert_eq!(air.access(5_000), 5_000);
        // Too weak to sense (-90 dBm < -85 dBm, far below the energy
        // threshold): no deferral.
        air.heard(6_000, 100, -90.0, true);
        assert_eq!(air.access(6_100), 6_100);
        // A frame heard after access gave its start, on air then: deferred.
        let start = air.access(8_000);
        assert_eq!(start, 8_000);
        let g = air.heard(7_990, 100, -70.0, true);
        let later = air.defer(start);
        assert!(later >= g.end + aifs, "{later}");
        assert_eq!(air.defer(later), later);
        air.transmitted(8_000, later, later + 232);
        air.transmitted(9_000, 9_000, 9_232);
        assert_eq!(air.access_totals(), (2, later - 8_000, later - 8_000));
        // Its own frame keeps it from sending the next until its end,
        // AIFS and a backoff.
        let next = air.access(9_100);
        assert!(
            next >= 9_232 + aifs && next <= 9_232 + aifs + 3 * SLOT_US,
            "{next}"
        );
        assert_eq!(air.access(9_232 + aifs), 9_232 + aifs);
    }

    #[test]
    fn busy_ratio_counts_sensed_frames_and_its_own_once() {
        let mut air = Air::new(&cfg(), 1, NodeId(9));
        // Windows from the first call: [0, 100 ms), ...
        assert_eq!(air.busy_windows(BUSY_SETTLE_US), (0, 0.0));
        // Sensed (-70 dBm >= CCA): 232 µs.
        air.heard(10_000, 100, -70.0, true);
        // Below CCA and far below the energy threshold: idle.
        air.heard(20_000, 100, -95.0, true);
        // Its own: 500 µs.
        air.transmitted(30_000, 30_000, 30_500);
        // Two overlapping: their union, 332 µs.
        air.heard(40_000, 100, -70.0, true);
        air.heard(40_100, 100, -72.0, true);
        // In the next window, beyond what is measured yet.
        air.heard(150_000, 100, -70.0, true);
        let (n, sum) = air.busy_windows(100_000 + BUSY_SETTLE_US);
        assert_eq!(n, 1);
        assert!((sum - (232.0 + 500.0 + 332.0) / 1e5).abs() < 1e-12, "{sum}");
        assert_eq!(air.busy_measured(), (1, 1_064));
        // Asked again later: the second window has the last frame.
        let (n, sum) = air.busy_windows(200_000 + BUSY_SETTLE_US);
        assert_eq!(n, 2);
        assert!((sum - (1_064.0 + 232.0) / 1e5).abs() < 1e-12, "{sum}");
        // Idle windows count 0.
        let (n, sum2) = air.busy_windows(600_000 + BUSY_SETTLE_US);
        assert_eq!(n, 6);
        assert_eq!(sum2, sum);
    }

    #[test]
    fn a_flood_is_bounded() {
        let mut air = Air::new(&cfg(), 1, NodeId(9));
        for k in 0..(MAX_HEARD as u64 + 1_000) {
            air.heard(1_000 + k, 10, -80.0, true);
        }
        assert_eq!(air.held(), MAX_HEARD);
        assert_eq!(air.evicted(), 1_000);
        // And forgotten once old.
        air.heard(10_000_000, 10, -80.0, true);
        assert_eq!(air.held(), 1);
    }
}
