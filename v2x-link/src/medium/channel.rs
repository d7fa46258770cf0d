//! `model = "channel"` in the medium: every node's EDCA channel access and
//! carrier sense, and the interference each receiver sees, on the medium's
//! virtual clock (the arithmetic is [`crate::channel`]'s).
//!
//! The medium knows every transmission, so each decision is made from the
//! set of transmissions overlapping in time, with their powers at the node:
//!
//! - `transmit` queues the frame at its sender's MAC. A sender whose medium
//!   has been idle for AIFS with no backoff pending starts at once; else it
//!   draws a backoff of `0..=CWmin` slots (if none is pending), waits until
//!   its medium has been idle for AIFS, and counts the slots down while it
//!   stays idle, freezing them while it is busy. After each of its own
//!   frames it draws a new backoff (post-backoff). Broadcasts are not
//!   acknowledged, so the window never grows and nothing is retried.
//! - A node senses busy while it transmits, while any one frame on air
//!   reaches it at `cca_threshold_dbm` or more (a decodable preamble), or
//!   while all of them together reach `cca_energy_dbm`. A frame is sensed
//!   from its first symbol, but a node whose backoff ends less than a slot
//!   after that cannot have noticed it (aSlotTime covers CCA and turnaround)
//!   and transmits anyway; so does a frame arriving to an idle MAC within a
//!   slot of another's start.
//! - When a frame starts, every node within the interference cut-off draws
//!   its power through its own [`RadioModel`] (the `nakagami` link budget:
//!   path loss, fading, sensitivity and the SNR against the noise, then the
//!   loss processes); when it ends, each receiver the model let it reach
//!   keeps it only if it was not transmitting meanwhile (else
//!   `half_duplex`) and if its lowest SINR over the airtime, against the
//!   noise and the overlapping frames' powers at that receiver, reaches the
//!   capture threshold (else `collision`). The delivery is at the end of
//!   the airtime plus the model's latency and jitter.
//! - Events (a frame's end before any start at the same instant, then in
//!   scheduling order) run in time order as the medium is polled, so the
//!   outcome depends on the seed alone.
//!
//! A transmit-only node ([`Medium::add_transmit_only`]) is offered no frame
//! and senses lazily: only while it is *active* (a frame queued or on air,
//! or its post-backoff still counting) does it take part in the frames'
//! starts and ends, with each frame's mean power (no fading draw). When it
//! becomes active its carrier-sense state (busy or idle, since when) is
//! rebuilt from the on-air list, which keeps frames for at least AIFS + a
//! slot after their end, so an idle node's state is what sensing every
//! frame would have given. (Frames that ended more than AIFS + a slot ago
//! are skipped: the state from then on is the same without them, and the
//! only use of an earlier busy or idle start is whether it lies within the
//! last slot or the last AIFS.) Its busy ratio is not measured: the report
//! sums the transmit-only nodes' access (`transmit_only`). The active ones
//! are kept by the medium's grid cell, and each frame remembers which of
//! them sense it, so a car that only sends costs the channel a few
//! operations per frame of its own and per frame within its cut-off, not
//! one per frame on air or per active car on the road.
//!
//! The on-air list keeps only frames that can still overlap one on air (by
//! start time, dropped once they ended a longest airtime ago); each frame
//! holds only the nodes within the cut-off, sorted, so a receiver's view of
//! an interferer is a binary search.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use bytes::Bytes;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Medium;
use crate::channel::{
    airtime_us, capture_db, min_sinr, mw, BusyWindows, ChannelReport, Edca, NodeChannel,
    TransmitOnlyChannel, PREAMBLE_DETECT_SNR_DB, SLOT_US,
};
use crate::config::LinkConfig;
use crate::counts::percentile;
use crate::frame::{at_wire_resolution, HEADER_LEN};
use crate::loss::LinkDrop;
use crate::model::{channel_cutoff_m, mean_rx_power_dbm, Delivery, LossReason, DISTANCE_EPSILON_M};
use crate::node::Transmit;
use crate::types::{GeoPos, Instant, NodeId, TxMeta};

use super::{Cell, CellMap, Placed};

/// The channel's parameters, from `[link]`.
#[derive(Debug)]
struct Params {
    rate_mbps: f64,
    capture: f64,
    /// `frame_capture = false`: lock onto the first detected preamble.
    lock_on: bool,
    /// Preamble detection (lock-on only): `sensitivity_dbm` and
    /// [`PREAMBLE_DETECT_SNR_DB`], linear.
    detect_mw: f64,
    detect_snr: f64,
    noise_mw: f64,
    cca_dbm: f64,
    energy_mw: f64,
    cutoff_m: f64,
    edca: Edca,
    aifs_us: u64,
}

/// One node's channel access and carrier sense.
#[derive(Debug)]
struct Mac {
    id: NodeId,
    /// Frames waiting for the medium, with when they were handed over.
    queue: VecDeque<(Instant, Transmit)>,
    transmitting: bool,
    /// Backoff slots left, counted from `count_from` while idle.
    backoff: Option<u32>,
    /// While idle: from when backoff slots count (idle start + AIFS).
    count_from: Option<Instant>,
    /// The start this node's next event is for.
    scheduled: Option<Instant>,
    /// Invalidates superseded start events.
    generation: u64,
    /// Others' frames on air within the cut-off, their summed power, and
    /// how many of them carry a decodable preamble here.
    on_air: u32,
    sensed_mw: f64,
    preambles: u32,
    busy: bool,
    busy_since: Instant,
    idle_since: Instant,
    /// `frame_capture = false`: receiving the frame it locked onto until
    /// then.
    locked_until: Instant,
    windows: BusyWindows,
    delays_us: Vec<u64>,
    sent: u64,
    rng: ChaCha8Rng,
    /// Offered frames and sensing all the time (not transmit-only).
    listens: bool,
    /// Transmit-only: sensing now (module docs).
    active: bool,
    /// Transmit-only, while active: its place in
    /// [`ChannelState::active`], and when it woke (the order in which
    /// a frame's start visits the active nodes).
    cell: Cell,
    woke: u64,
    /// Transmit-only, while active: the frames on air it senses, with
    /// their power and whether their preamble is decodable here.
    sensing: Vec<(u64, f64, bool)>,
}

impl Mac {
    /// A transmit-only node with nothing left to do on the channel: nothing
    /// queued or on air, no start pending, its backoff counted out (it is
    /// busy, so the count is up to date).
    fn can_rest(&self) -> bool {
        !self.listens
            && self.active
            && self.queue.is_empty()
            && !self.transmitting
            && self.scheduled.is_none()
            && self.count_from.is_none()
            && self.backoff.unwrap_or(0) == 0
    }
}

#[derive(Debug)]
struct AirRx {
    slot: usize,
    mw: f64,
    preamble: bool,
    prelim: Delivery,
    /// Lock-on: the receiver was locked onto another frame, or missed this
    /// one's preamble, so it cannot receive it.
    blocked: bool,
}

/// A transmission on air (or ended less than a longest airtime ago).
#[derive(Debug)]
struct Air {
    sender: usize,
    meta: TxMeta,
    wsm: Bytes,
    start: Instant,
    end: Instant,
    /// Nodes within the cut-off, by slot.
    rx: Vec<AirRx>,
    /// The active transmit-only nodes sensing it, in the order of
    /// [`ChannelState::active`], so its end visits only them.
    sensed_by: Vec<usize>,
}

/// A channel event: `(time, END | START, order, air id | node slot,
/// generation)`.
type Event = Reverse<(Instant, u8, u64, u64, u64)>;

/// A receiver's verdict on a frame: delivery time and power, or the loss.
type Verdict = (usize, Result<(Instant, f64), LossReason>);

const END: u8 = 0;
const START: u8 = 1;

/// The shared channel of the medium.
#[derive(Debug)]
pub(super) struct ChannelState {
    params: Params,
    macs: Vec<Mac>,
    air: VecDeque<Air>,
    /// Id of `air[0]`.
    air_base: u64,
    events: BinaryHeap<Event>,
    order: u64,
    max_airtime_us: u64,
    seed: u64,
    epoch: Instant,
    /// Transmit-only nodes that are active (module docs), by the medium's
    /// grid cell (as large as the cut-off), so a frame's start looks at the
    /// 3 x 3 cells around its sender, not at every active node on the road.
    active: CellMap<Vec<usize>>,
    /// Wake-ups so far (`Mac::woke`).
    wakes: u64,
    /// Buffers reused from frame to frame (the allocator was 14 % of the
    /// 10,000-car profile).
    scratch: Scratch,
}

/// Buffers of [`ChannelState`] reused from frame to frame.
#[derive(Debug, Default)]
struct Scratch {
    /// `channel_wake`'s replay: (time, END | START, air id, power,
    /// preamble, own).
    wake: Vec<(Instant, u8, u64, f64, bool, bool)>,
    overlapping: Vec<usize>,
    /// `channel_on_air`: the active nodes within the cut-off, (woke, slot,
    /// distance).
    near: Vec<(u64, usize, f64)>,
    interferers: Vec<(u64, u64, f64)>,
    /// Emptied `Air::rx` and `Air::sensed_by` lists of forgotten frames.
    rx: Vec<Vec<AirRx>>,
    sensed_by: Vec<Vec<usize>>,
}

impl ChannelState {
    pub(super) fn new(config: &LinkConfig, seed: u64, epoch: Instant) -> Self {
        let edca = Edca::ocb(config.access_category);
        ChannelState {
            params: Params {
                rate_mbps: config.data_rate_mbps,
                capture: 10f64.powf(capture_db(config) / 10.0),
                lock_on: !config.frame_capture,
                detect_mw: mw(config.sensitivity_dbm),
                detect_snr: 10f64.powf(PREAMBLE_DETECT_SNR_DB / 10.0),
                noise_mw: mw(config.noise_floor_dbm),
                cca_dbm: config.cca_threshold_dbm,
                energy_mw: mw(config.cca_energy_dbm),
                cutoff_m: channel_cutoff_m(config, config.tx_power_dbm),
                edca,
                aifs_us: edca.aifs_us(),
            },
            macs: Vec::new(),
            air: VecDeque::new(),
            air_base: 0,
            events: BinaryHeap::new(),
            order: 0,
            max_airtime_us: 0,
            seed,
            epoch,
            active: CellMap::default(),
            wakes: 0,
            scratch: Scratch::default(),
        }
    }

    pub(super) fn add_node(&mut self, id: NodeId, listens: bool) {
        // Its own stream: the key differs from the radio model's pairs'.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x6564_6361_2d6d_6163);
        rng.set_stream(u64::from(id.0));
        self.macs.push(Mac {
            id,
            queue: VecDeque::new(),
            transmitting: false,
            backoff: None,
            count_from: Some(self.epoch + us(self.params.aifs_us)),
            scheduled: None,
            generation: 0,
            on_air: 0,
            sensed_mw: 0.0,
            preambles: 0,
            busy: false,
            busy_since: self.epoch,
            idle_since: self.epoch,
            locked_until: self.epoch,
            windows: BusyWindows::new(self.epoch.micros()),
            delays_us: Vec::new(),
            sent: 0,
            rng,
            listens,
            active: false,
            cell: (0, 0),
            woke: 0,
            sensing: Vec::new(),
        });
    }

    fn schedule(&mut self, slot: usize, at: Instant) {
        let mac = &mut self.macs[slot];
        mac.generation += 1;
        mac.scheduled = Some(at);
        self.order += 1;
        self.events.push(Reverse((
            at,
            START,
            self.order,
            slot as u64,
            mac.generation,
        )));
    }

    fn draw_backoff(&mut self, slot: usize) -> u32 {
        let cw = self.params.edca.cw_min;
        self.macs[slot].rng.gen_range(0..=cw)
    }

    /// Re-evaluates node `slot`'s carrier sense at `t` after a change.
    fn update_busy(&mut self, slot: usize, t: Instant) {
        let (energy_mw, aifs) = (self.params.energy_mw, self.params.aifs_us);
        let mac = &mut self.macs[slot];
        if mac.on_air == 0 {
            // No drift from adding and subtracting powers.
            mac.sensed_mw = 0.0;
        }
        let busy = mac.transmitting || mac.preambles > 0 || mac.sensed_mw >= energy_mw;
        if busy == mac.busy {
            return;
        }
        mac.busy = busy;
        if busy {
            mac.busy_since = t;
            if let Some(from) = mac.count_from.take() {
                if mac.scheduled.is_some_and(|at| at < t + us(SLOT_US)) {
                    // Committed to this slot: too late to notice.
                    mac.count_from = Some(from);
                    return;
                }
                let left = mac.backoff.unwrap_or(0);
                let counted = if t > from {
                    (t.micros() - from.micros()) / SLOT_US
                } else {
                    0
                };
                mac.backoff = Some(left - left.min(counted.min(u64::from(u32::MAX)) as u32));
                mac.scheduled = None;
                mac.generation += 1;
            }
        } else {
            if mac.listens {
                mac.windows.add_busy(mac.busy_since.micros(), t.micros());
            }
            mac.idle_since = t;
            let from = t + us(aifs);
            mac.count_from = Some(from);
            if !mac.queue.is_empty() && !mac.transmitting {
                let at = from + us(u64::from(mac.backoff.unwrap_or(0)) * SLOT_US);
                self.schedule(slot, at);
            }
        }
    }

    /// How long a frame stays on the on-air list after its end (µs): as
    /// long as it can overlap one on air, and at least AIFS + a slot, so a
    /// transmit-only node that wakes up sees the end of every busy period
    /// that could still defer it.
    fn retention_us(&self) -> u64 {
        self.max_airtime_us.max(self.params.aifs_us + SLOT_US)
    }

    /// Node `slot` moved to grid cell `cell`: an active transmit-only
    /// node moves in [`ChannelState::active`] too.
    pub(super) fn moved(&mut self, slot: usize, cell: Cell) {
        let mac = &mut self.macs[slot];
        if !mac.active || mac.cell == cell {
            return;
        }
        if let Some(members) = self.active.get_mut(&mac.cell) {
            if let Some(k) = members.iter().position(|s| *s == slot) {
                members.swap_remove(k);
            }
        }
        mac.cell = cell;
        self.active.entry(cell).or_default().push(slot);
    }

    /// Transmit-only node `slot` stops sensing.
    fn rest(&mut self, slot: usize) {
        let mac = &mut self.macs[slot];
        for &(id, ..) in &mac.sensing {
            if let Some(a) = id
                .checked_sub(self.air_base)
                .and_then(|i| self.air.get_mut(i as usize))
            {
                a.sensed_by.retain(|s| *s != slot);
            }
        }
        mac.active = false;
        mac.sensing.clear();
        mac.on_air = 0;
        mac.sensed_mw = 0.0;
        mac.preambles = 0;
        mac.backoff = None;
        if let Some(members) = self.active.get_mut(&mac.cell) {
            if let Some(k) = members.iter().position(|s| *s == slot) {
                members.swap_remove(k);
            }
        }
    }

    /// The earliest event, dropping superseded starts.
    fn next_event(&mut self) -> Option<Instant> {
        while let Some(&Reverse((t, kind, _, idx, generation))) = self.events.peek() {
            if kind == START && self.macs[idx as usize].generation != generation {
                self.events.pop();
                continue;
            }
            return Some(t);
        }
        None
    }
}

/// `v` emptied, for [`Scratch`]; a list grown unusually long is dropped
/// instead, so a burst does not pin its memory.
fn recycled<T>(mut v: Vec<T>) -> Vec<T> {
    v.clear();
    if v.capacity() > 4096 {
        Vec::new()
    } else {
        v
    }
}

fn us(v: u64) -> std::time::Duration {
    std::time::Duration::from_micros(v)
}

/// A cheap test that `b` may lie within `r` metres of `a`, given
/// `cos_a = cos(a's latitude)`: false only when it surely does not (the
/// flat-earth distance at `a`'s latitude, with 1 % and 1 m to spare against
/// [`GeoPos::distance_m`]'s mean-latitude one). Saves a cosine per node for
/// the far ones, which along a long road are most of them.
fn maybe_within(a: &GeoPos, cos_a: f64, b: &GeoPos, r: f64) -> bool {
    use crate::types::EARTH_RADIUS_M;
    let north = (b.lat_deg - a.lat_deg).to_radians() * EARTH_RADIUS_M;
    let east = (b.lon_deg - a.lon_deg).to_radians() * EARTH_RADIUS_M * cos_a;
    let bound = r * 1.01 + 1.0;
    north * north + east * east <= bound * bound
}

impl Medium {
    /// A frame handed to its sender's MAC at `now`.
    pub(super) fn channel_submit(&mut self, now: Instant, tx: &Transmit) {
        self.channel_advance(now);
        let Some(slot) = self.index.get(&tx.meta.sender).copied() else {
            // A sender the medium does not know has no MAC: it goes on air
            // at once, as the other models treat it.
            let tx = Transmit {
                meta: at_wire_resolution(&tx.meta),
                wsm: tx.wsm.clone(),
            };
            self.channel_on_air(None, now, now, tx);
            return;
        };
        if !self.placed[slot].listens
            && !self.channel.as_ref().expect("channel model").macs[slot].active
        {
            self.channel_wake(slot, now);
        }
        let ch = self.channel.as_mut().expect("channel model");
        let aifs = ch.params.aifs_us;
        let tx = Transmit {
            meta: at_wire_resolution(&tx.meta),
            wsm: tx.wsm.clone(),
        };
        let mac = &mut ch.macs[slot];
        mac.queue.push_back((now, tx));
        if mac.queue.len() > 1 || mac.transmitting {
            return;
        }
        if !mac.busy {
            let from = mac.count_from.unwrap_or(mac.idle_since + us(aifs));
            let at = from + us(u64::from(mac.backoff.unwrap_or(0)) * SLOT_US);
            if at <= now {
                self.channel_start(slot, now);
            } else {
                ch.schedule(slot, at);
            }
            return;
        }
        let no_backoff = mac.backoff.unwrap_or(0) == 0;
        if no_backoff
            && now < mac.busy_since + us(SLOT_US)
            && mac.busy_since >= mac.idle_since + us(aifs)
        {
            // Another frame began less than a slot ago: not yet sensed.
            self.channel_start(slot, now);
            return;
        }
        if no_backoff {
            let b = ch.draw_backoff(slot);
            ch.macs[slot].backoff = Some(b);
        }
    }

    /// Transmit-only node `slot` becomes active at `now`: its carrier
    /// sense is rebuilt from the frames on the on-air list within the
    /// cut-off, in event order (ends before starts at the same instant),
    /// as if it had sensed them all.
    fn channel_wake(&mut self, slot: usize, now: Instant) {
        let Placed {
            position: pos,
            cell,
            ..
        } = self.placed[slot];
        let config = &self.config;
        let ch = self.channel.as_mut().expect("channel model");
        let (cutoff, cca, energy) = (ch.params.cutoff_m, ch.params.cca_dbm, ch.params.energy_mw);
        let mut events = std::mem::take(&mut ch.scratch.wake);
        events.clear();
        // The others' frames still on air: what it senses from now on.
        let mut sensing = std::mem::take(&mut ch.macs[slot].sensing);
        sensing.clear();
        let cos_here = pos.lat_deg.to_radians().cos();
        // A frame that ended more than AIFS + a slot ago cannot change what
        // the node does next (module docs): skipped before its distance and
        // power are worked out.
        let forgotten = now.micros().saturating_sub(ch.params.aifs_us + SLOT_US);
        for (k, a) in ch.air.iter().enumerate() {
            if a.end.micros() < forgotten {
                continue;
            }
            let id = ch.air_base + k as u64;
            let own = a.sender == slot;
            let (p, pre) = if own {
                (0.0, false)
            } else {
                if !maybe_within(
                    &pos,
                    cos_here,
                    &a.meta.position,
                    cutoff + DISTANCE_EPSILON_M,
                ) {
                    continue;
                }
                let d = a.meta.position.distance_m(&pos);
                if d > cutoff + DISTANCE_EPSILON_M {
                    continue;
                }
                let dbm = mean_rx_power_dbm(config, a.meta.tx_power_dbm, d);
                (mw(dbm), dbm >= cca)
            };
            if a.start <= now {
                events.push((a.start, START, id, p, pre, own));
            }
            if a.end <= now {
                events.push((a.end, END, id, p, pre, own));
            } else if a.start <= now && !own {
                sensing.push((id, p, pre));
            }
        }
        events.sort_by_key(|e| (e.0, e.1, e.2));
        let retention = ch.retention_us();
        let aifs = ch.params.aifs_us;
        let epoch = ch.epoch;
        let (mut on_air, mut sensed, mut preambles, mut own) = (0u32, 0.0f64, 0u32, 0u32);
        let mut busy = false;
        let mut busy_since = now;
        let mut idle_since = Instant(now.micros().saturating_sub(retention)).max(epoch);
        for &(t, kind, _, p, pre, is_own) in &events {
            match (is_own, kind == START) {
                (true, true) => own += 1,
                (true, false) => own -= 1,
                (false, true) => {
                    on_air += 1;
                    sensed += p;
                    preambles += u32::from(pre);
                }
                (false, false) => {
                    on_air -= 1;
                    sensed -= p;
                    preambles -= u32::from(pre);
                }
            }
            if on_air == 0 {
                sensed = 0.0;
            }
            let now_busy = own > 0 || preambles > 0 || sensed >= energy;
            if now_busy != busy {
                busy = now_busy;
                if busy {
                    busy_since = t;
                } else {
                    idle_since = t;
                }
            }
        }
        for &(id, ..) in &sensing {
            ch.air[(id - ch.air_base) as usize].sensed_by.push(slot);
        }
        let mac = &mut ch.macs[slot];
        mac.sensing = sensing;
        mac.on_air = on_air;
        mac.sensed_mw = sensed;
        mac.preambles = preambles;
        mac.busy = busy;
        mac.busy_since = busy_since;
        mac.idle_since = idle_since;
        mac.count_from = (!busy).then(|| idle_since + us(aifs));
        mac.backoff = None;
        mac.scheduled = None;
        mac.active = true;
        mac.cell = cell;
        mac.woke = ch.wakes;
        ch.wakes += 1;
        ch.active.entry(cell).or_default().push(slot);
        ch.scratch.wake = events;
    }

    /// The earliest channel event, if any.
    pub(super) fn channel_next_event(&mut self) -> Option<Instant> {
        self.channel.as_mut()?.next_event()
    }

    /// Runs the channel's events due at or before `now`.
    pub(super) fn channel_advance(&mut self, now: Instant) {
        loop {
            let Some(ch) = self.channel.as_mut() else {
                return;
            };
            let Some(t) = ch.next_event() else {
                return;
            };
            if t > now {
                return;
            }
            let Some(Reverse((t, kind, _, idx, _))) = ch.events.pop() else {
                return;
            };
            if kind == END {
                self.channel_end(idx, t);
            } else {
                self.channel_start(idx as usize, t);
            }
        }
    }

    /// Node `slot` puts the head of its queue on air at `t`.
    fn channel_start(&mut self, slot: usize, t: Instant) {
        let ch = self.channel.as_mut().expect("channel model");
        let mac = &mut ch.macs[slot];
        let Some((submitted, tx)) = mac.queue.pop_front() else {
            return;
        };
        mac.delays_us
            .push(t.micros().saturating_sub(submitted.micros()));
        mac.sent += 1;
        mac.scheduled = None;
        mac.count_from = None;
        mac.backoff = None;
        mac.generation += 1;
        mac.transmitting = true;
        ch.update_busy(slot, t);
        self.channel_on_air(Some(slot), submitted, t, tx);
    }

    /// `tx` on air from `t` for its airtime: every node within the cut-off
    /// draws its power and senses it.
    fn channel_on_air(
        &mut self,
        sender: Option<usize>,
        _submitted: Instant,
        t: Instant,
        tx: Transmit,
    ) {
        let (rate, cutoff, cca) = {
            let p = &self.channel.as_ref().expect("channel model").params;
            (p.rate_mbps, p.cutoff_m, p.cca_dbm)
        };
        let airtime = airtime_us(tx.wsm.len(), rate).expect("validated data rate");
        let end = t + us(airtime);
        let meta = tx.meta;
        let candidates = self.candidates(&meta.position, true);
        let ch = self.channel.as_mut().expect("channel model");
        let mut rx = ch.scratch.rx.pop().unwrap_or_default();
        let mut sensed_by = ch.scratch.sensed_by.pop().unwrap_or_default();
        for slot in candidates {
            if Some(slot) == sender {
                continue;
            }
            let position = &self.placed[slot].position;
            if meta.position.distance_m(position) > cutoff + DISTANCE_EPSILON_M {
                continue;
            }
            let (prelim, dbm) = self.nodes[slot]
                .model
                .deliver_with_power(t, &meta, position);
            rx.push(AirRx {
                slot,
                mw: mw(dbm),
                preamble: dbm >= cca,
                prelim,
                blocked: false,
            });
        }
        let others = self.listeners - usize::from(sender.is_some_and(|s| self.placed[s].listens));
        self.stats
            .dropped
            .add_n(LinkDrop::BeyondCutoff, (others - rx.len()) as u64);
        self.stats.considered += rx.len() as u64;
        let id = {
            let ch = self.channel.as_ref().expect("channel model");
            ch.air_base + ch.air.len() as u64
        };
        // The active transmit-only nodes within the cut-off sense it too,
        // in the order they woke.
        let (cx, cy) = self.cell_of(&meta.position);
        let (placed, config) = (&self.placed, &self.config);
        let ch = self.channel.as_mut().expect("channel model");
        let mut resting = Vec::new();
        let cos_tx = meta.position.lat_deg.to_radians().cos();
        let mut near = std::mem::take(&mut ch.scratch.near);
        near.clear();
        for cell in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy))) {
            let Some(members) = ch.active.get(&cell) else {
                continue;
            };
            for &slot in members {
                if Some(slot) == sender {
                    continue;
                }
                let position = &placed[slot].position;
                if !maybe_within(
                    &meta.position,
                    cos_tx,
                    position,
                    cutoff + DISTANCE_EPSILON_M,
                ) {
                    continue;
                }
                let d = meta.position.distance_m(position);
                if d <= cutoff + DISTANCE_EPSILON_M {
                    near.push((ch.macs[slot].woke, slot, d));
                }
            }
        }
        near.sort_unstable_by_key(|e| e.0);
        for &(_, slot, d) in &near {
            let dbm = mean_rx_power_dbm(config, meta.tx_power_dbm, d);
            let mac = &mut ch.macs[slot];
            let (p, pre) = (mw(dbm), dbm >= cca);
            mac.sensing.push((id, p, pre));
            sensed_by.push(slot);
            mac.on_air += 1;
            mac.sensed_mw += p;
            mac.preambles += u32::from(pre);
            ch.update_busy(slot, t);
            if ch.macs[slot].can_rest() {
                resting.push(slot);
            }
        }
        ch.scratch.near = near;
        let p = &ch.params;
        let (lock_on, detect_mw, detect_snr, noise) =
            (p.lock_on, p.detect_mw, p.detect_snr, p.noise_mw);
        for r in &mut rx {
            let mac = &mut ch.macs[r.slot];
            if lock_on {
                // Against what was on air before this frame.
                let detected = matches!(r.prelim, Delivery::Deliver { .. })
                    && r.mw >= detect_mw
                    && r.mw >= detect_snr * (noise + mac.sensed_mw);
                if mac.locked_until <= t && !mac.transmitting && detected {
                    mac.locked_until = end;
                } else {
                    r.blocked = true;
                }
            }
            mac.on_air += 1;
            mac.sensed_mw += r.mw;
            mac.preambles += u32::from(r.preamble);
            ch.update_busy(r.slot, t);
        }
        ch.max_airtime_us = ch.max_airtime_us.max(airtime);
        ch.air.push_back(Air {
            sender: sender.unwrap_or(usize::MAX),
            meta,
            wsm: tx.wsm,
            start: t,
            end,
            rx,
            sensed_by,
        });
        for slot in resting {
            ch.rest(slot);
        }
        ch.order += 1;
        ch.events.push(Reverse((end, END, ch.order, id, 0)));
    }

    /// Frame `id`'s airtime ends at `t`: the nodes stop sensing it, its
    /// sender may go on, and each receiver decides.
    fn channel_end(&mut self, id: u64, t: Instant) {
        let ch = self.channel.as_mut().expect("channel model");
        let i = (id - ch.air_base) as usize;
        let (sender, t0) = (ch.air[i].sender, ch.air[i].start);
        for k in 0..ch.air[i].rx.len() {
            let (slot, p, preamble) = {
                let r = &ch.air[i].rx[k];
                (r.slot, r.mw, r.preamble)
            };
            let mac = &mut ch.macs[slot];
            mac.on_air -= 1;
            mac.sensed_mw -= p;
            mac.preambles -= u32::from(preamble);
            ch.update_busy(slot, t);
        }
        let sensed_by = std::mem::take(&mut ch.air[i].sensed_by);
        for &slot in &sensed_by {
            let mac = &mut ch.macs[slot];
            let Some(j) = mac.sensing.iter().position(|e| e.0 == id) else {
                continue;
            };
            let (_, p, preamble) = mac.sensing.swap_remove(j);
            mac.on_air -= 1;
            mac.sensed_mw -= p;
            mac.preambles -= u32::from(preamble);
            ch.update_busy(slot, t);
        }
        ch.scratch.sensed_by.push(recycled(sensed_by));
        if sender != usize::MAX {
            let b = ch.draw_backoff(sender);
            let mac = &mut ch.macs[sender];
            mac.transmitting = false;
            mac.backoff = Some(b);
            ch.update_busy(sender, t);
        }
        // The frames that overlapped this one in time, if a receiver needs
        // them (most frames along a long road reach no listening node).
        let mut overlapping = std::mem::take(&mut ch.scratch.overlapping);
        overlapping.clear();
        if ch.air[i]
            .rx
            .iter()
            .any(|r| matches!(r.prelim, Delivery::Deliver { .. }))
        {
            overlapping.extend(
                (0..ch.air.len()).filter(|&j| j != i && ch.air[j].start < t && ch.air[j].end > t0),
            );
        }
        let noise = ch.params.noise_mw;
        let capture = ch.params.capture;
        let air = &ch.air[i];
        let mut decided: Vec<Verdict> = Vec::with_capacity(air.rx.len());
        let mut interferers = std::mem::take(&mut ch.scratch.interferers);
        for r in &air.rx {
            let Delivery::Deliver { at, rx_power_dbm } = r.prelim else {
                if let Delivery::Drop(reason) = r.prelim {
                    decided.push((r.slot, Err(reason)));
                }
                continue;
            };
            if overlapping.iter().any(|&j| ch.air[j].sender == r.slot) {
                decided.push((r.slot, Err(LossReason::HalfDuplex)));
                continue;
            }
            if r.blocked {
                decided.push((r.slot, Err(LossReason::Collision)));
                continue;
            }
            interferers.clear();
            interferers.extend(overlapping.iter().filter_map(|&j| {
                let o = &ch.air[j];
                let k = o.rx.binary_search_by_key(&r.slot, |x| x.slot).ok()?;
                Some((o.start.micros(), o.end.micros(), o.rx[k].mw))
            }));
            let sinr = min_sinr(r.mw, noise, t0.micros(), t.micros(), &interferers);
            if sinr < capture {
                decided.push((r.slot, Err(LossReason::Collision)));
                continue;
            }
            // The model's latency counts from the transmit time; the frame
            // left the sender's queue at `t0` and is received at `t`.
            let at = at + t.saturating_since(air.meta.tx_time);
            decided.push((r.slot, Ok((at, rx_power_dbm.unwrap_or(f64::NAN)))));
        }
        let (meta, wsm) = (air.meta, air.wsm.clone());
        ch.scratch.overlapping = overlapping;
        ch.scratch.interferers = interferers;
        if let Some((wtx, wrx)) = self.watch {
            if meta.sender == wtx {
                if let Some(&wslot) = self.index.get(&wrx) {
                    match decided.iter().find(|(rx, _)| *rx == wslot) {
                        Some((_, Err(reason))) => self.watched.add(LinkDrop::Model(*reason)),
                        Some((_, Ok(_))) => {}
                        None => self.watched.add(LinkDrop::BeyondCutoff),
                    }
                }
            }
        }
        // Forget frames that can no longer overlap one still on air.
        let horizon = t.micros().saturating_sub(ch.retention_us());
        while ch
            .air
            .front()
            .is_some_and(|a| a.end.micros() <= horizon && a.end <= t)
        {
            if let Some(old) = ch.air.pop_front() {
                // (Its `sensed_by` went back at its end.)
                ch.scratch.rx.push(recycled(old.rx));
            }
            ch.air_base += 1;
        }
        let size = HEADER_LEN + wsm.len();
        let slot = self.alloc_frame();
        let (mut scheduled, mut evicted) = (0, Vec::new());
        for (rx, outcome) in decided {
            match outcome {
                Ok((at, dbm)) => {
                    self.push_due(rx, slot, at, Some(dbm), size, &mut evicted);
                    scheduled += 1;
                }
                Err(reason) => self.stats.dropped.add(LinkDrop::Model(reason)),
            }
        }
        self.finish_frame(slot, meta, wsm, scheduled, evicted);
    }

    /// Node `id`'s channel busy ratio at `now` over the 100 ms windows
    /// closed so far: how many, and the sum of their ratios (so a caller
    /// that last asked after `n0` windows with sum `s0` gets the mean of
    /// those since as `(s - s0) / (n - n0)`). `None` without the channel
    /// model, or for an unknown or transmit-only node.
    pub fn channel_busy_windows(&self, id: NodeId, now: Instant) -> Option<(u64, f64)> {
        let ch = self.channel.as_ref()?;
        let slot = *self.index.get(&id)?;
        let mac = &ch.macs[slot];
        if !mac.listens {
            return None;
        }
        let mut w = mac.windows.clone();
        if mac.busy {
            w.add_busy(mac.busy_since.micros(), now.micros());
        }
        w.close_until(now.micros());
        let (closed, mean, _) = w.summary();
        Some((closed, mean * closed as f64))
    }

    /// The channel's per-node report up to the latest time seen: each
    /// listening node, and the transmit-only ones summed.
    pub(super) fn channel_report(&self) -> Option<ChannelReport> {
        let ch = self.channel.as_ref()?;
        let now = self.now;
        let delay_stats = |delays: &mut Vec<u64>| {
            delays.sort_unstable();
            let mean = (!delays.is_empty())
                .then(|| delays.iter().sum::<u64>() as f64 / delays.len() as f64 / 1e3);
            (mean, percentile(delays, 99.0).map(|d| d as f64 / 1e3))
        };
        let mut nodes: Vec<NodeChannel> = ch
            .macs
            .iter()
            .filter(|mac| mac.listens)
            .map(|mac| {
                let mut w = mac.windows.clone();
                if mac.busy {
                    w.add_busy(mac.busy_since.micros(), now.micros());
                }
                w.close_until(now.micros());
                let (cbr_windows, cbr_mean, cbr_max) = w.summary();
                let (mean, p99) = delay_stats(&mut mac.delays_us.clone());
                NodeChannel {
                    id: mac.id.0,
                    sent: mac.sent,
                    queued: mac.queue.len() as u64,
                    cbr_windows,
                    cbr_mean,
                    cbr_max,
                    access_delay_ms_mean: mean,
                    access_delay_ms_p99: p99,
                }
            })
            .collect();
        nodes.sort_by_key(|n| n.id);
        let quiet: Vec<&Mac> = ch.macs.iter().filter(|mac| !mac.listens).collect();
        let transmit_only = (!quiet.is_empty()).then(|| {
            let mut delays: Vec<u64> = quiet
                .iter()
                .flat_map(|m| m.delays_us.iter().copied())
                .collect();
            let (mean, p99) = delay_stats(&mut delays);
            TransmitOnlyChannel {
                nodes: quiet.len() as u64,
                sent: quiet.iter().map(|m| m.sent).sum(),
                queued: quiet.iter().map(|m| m.queue.len() as u64).sum(),
                access_delay_ms_mean: mean,
                access_delay_ms_p99: p99,
            }
        });
        Some(ChannelReport {
            data_rate_mbps: ch.params.rate_mbps,
            aifs_us: ch.params.aifs_us,
            cw_min: ch.params.edca.cw_min,
            nodes,
            transmit_only,
        })
    }
}
