//! The state of the 802.11p access layer ([`super::medium`]): every node's
//! EDCA channel access and carrier sense ([`Mac`]), the frames on air with
//! what each node within the cut-off makes of them, and the events that
//! move them, on the medium's virtual clock.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use bytes::Bytes;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use v2x_node::node::Transmit;
use v2x_node::types::{GeoPos, Instant, NodeId, TxMeta};

use super::arith::{BusyWindows, Edca, PREAMBLE_DETECT_SNR_DB};
use crate::config::LinkConfig;
use crate::loss::{Delivery, LossReason};
use crate::model::channel_cutoff_m;
use crate::ofdm::SLOT_US;
use crate::propagation::mw;
use crate::state::{Cell, CellMap};

/// The channel's parameters, from `[link]`.
#[derive(Debug)]
pub(super) struct Params {
    pub(super) rate_mbps: f64,
    pub(super) capture: f64,
    /// `frame_capture = false`: lock onto the first detected preamble.
    pub(super) lock_on: bool,
    /// Preamble detection (lock-on only): `sensitivity_dbm` and
    /// [`PREAMBLE_DETECT_SNR_DB`], linear.
    pub(super) detect_mw: f64,
    pub(super) detect_snr: f64,
    pub(super) noise_mw: f64,
    pub(super) cca_dbm: f64,
    pub(super) energy_mw: f64,
    pub(super) cutoff_m: f64,
    pub(super) edca: Edca,
    pub(super) aifs_us: u64,
}

/// One node's channel access and carrier sense.
#[derive(Debug)]
pub(super) struct Mac {
    pub(super) id: NodeId,
    /// Frames waiting for the medium, with when they were handed over.
    pub(super) queue: VecDeque<(Instant, Transmit)>,
    pub(super) transmitting: bool,
    /// Backoff slots left, counted from `count_from` while idle.
    pub(super) backoff: Option<u32>,
    /// While idle: from when backoff slots count (idle start + AIFS).
    pub(super) count_from: Option<Instant>,
    /// The start this node's next event is for.
    pub(super) scheduled: Option<Instant>,
    /// Invalidates superseded start events.
    pub(super) generation: u64,
    /// Others' frames on air within the cut-off, their summed power, and
    /// how many of them carry a decodable preamble here.
    pub(super) on_air: u32,
    pub(super) sensed_mw: f64,
    pub(super) preambles: u32,
    pub(super) busy: bool,
    pub(super) busy_since: Instant,
    pub(super) idle_since: Instant,
    /// `frame_capture = false`: receiving the frame it locked onto until
    /// then.
    pub(super) locked_until: Instant,
    pub(super) windows: BusyWindows,
    pub(super) delays_us: Vec<u64>,
    pub(super) sent: u64,
    pub(super) rng: ChaCha8Rng,
    /// Offered frames and sensing all the time (not transmit-only).
    pub(super) listens: bool,
    /// Transmit-only: sensing now (module docs).
    pub(super) active: bool,
    /// Transmit-only, while active: its place in
    /// [`Dot11p::active`], and when it woke (the order in which
    /// a frame's start visits the active nodes).
    pub(super) cell: Cell,
    pub(super) woke: u64,
    /// Transmit-only, while active: the frames on air it senses, with
    /// their power and whether their preamble is decodable here.
    pub(super) sensing: Vec<(u64, f64, bool)>,
}

impl Mac {
    /// A transmit-only node with nothing left to do on the channel: nothing
    /// queued or on air, no start pending, its backoff counted out (it is
    /// busy, so the count is up to date).
    pub(super) fn can_rest(&self) -> bool {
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
pub(super) struct AirRx {
    pub(super) slot: usize,
    pub(super) mw: f64,
    pub(super) preamble: bool,
    pub(super) prelim: Delivery,
    /// Lock-on: the receiver was locked onto another frame, or missed this
    /// one's preamble, so it cannot receive it.
    pub(super) blocked: bool,
}

/// A transmission on air (or ended less than a longest airtime ago).
#[derive(Debug)]
pub(super) struct Air {
    pub(super) sender: usize,
    pub(super) meta: TxMeta,
    pub(super) wsm: Bytes,
    pub(super) start: Instant,
    pub(super) end: Instant,
    /// Nodes within the cut-off, by slot.
    pub(super) rx: Vec<AirRx>,
    /// The active transmit-only nodes sensing it, in the order of
    /// [`Dot11p::active`], so its end visits only them.
    pub(super) sensed_by: Vec<usize>,
}

/// A channel event: `(time, END | START, order, air id | node slot,
/// generation)`.
pub(super) type Event = Reverse<(Instant, u8, u64, u64, u64)>;

/// A receiver's verdict on a frame: delivery time and power, or the loss.
pub(super) type Verdict = (usize, Result<(Instant, f64), LossReason>);

pub(super) const END: u8 = 0;
pub(super) const START: u8 = 1;

/// The shared channel of the medium.
#[derive(Debug)]
pub struct Dot11p {
    pub(super) params: Params,
    pub(super) macs: Vec<Mac>,
    pub(super) air: VecDeque<Air>,
    /// Id of `air[0]`.
    pub(super) air_base: u64,
    pub(super) events: BinaryHeap<Event>,
    pub(super) order: u64,
    pub(super) max_airtime_us: u64,
    pub(super) seed: u64,
    pub(super) epoch: Instant,
    /// Transmit-only nodes that are active (module docs), by the medium's
    /// grid cell (as large as the cut-off), so a frame's start looks at the
    /// 3 x 3 cells around its sender, not at every active node on the road.
    pub(super) active: CellMap<Vec<usize>>,
    /// Wake-ups so far (`Mac::woke`).
    pub(super) wakes: u64,
    /// Buffers reused from frame to frame (the allocator was 14 % of the
    /// 10,000-car profile).
    pub(super) scratch: Scratch,
}

/// Buffers of [`Dot11p`] reused from frame to frame.
#[derive(Debug, Default)]
pub(super) struct Scratch {
    /// `channel_wake`'s replay: (time, END | START, air id, power,
    /// preamble, own).
    pub(super) wake: Vec<(Instant, u8, u64, f64, bool, bool)>,
    pub(super) overlapping: Vec<usize>,
    /// `channel_on_air`: the active nodes within the cut-off, (woke, slot,
    /// distance).
    pub(super) near: Vec<(u64, usize, f64)>,
    pub(super) interferers: Vec<(u64, u64, f64)>,
    /// Emptied `Air::rx` and `Air::sensed_by` lists of forgotten frames.
    pub(super) rx: Vec<Vec<AirRx>>,
    pub(super) sensed_by: Vec<Vec<usize>>,
}

impl Dot11p {
    /// The layer for a `[link]` table with `model = "channel"`.
    pub fn new(config: &LinkConfig, seed: u64, epoch: Instant) -> Self {
        let edca = Edca::ocb(config.access_category);
        Dot11p {
            params: Params {
                rate_mbps: config.data_rate_mbps,
                capture: 10f64.powf(config.capture_db() / 10.0),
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

    pub(super) fn add_mac(&mut self, id: NodeId, listens: bool) {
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

    pub(super) fn schedule(&mut self, slot: usize, at: Instant) {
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

    pub(super) fn draw_backoff(&mut self, slot: usize) -> u32 {
        let cw = self.params.edca.cw_min;
        self.macs[slot].rng.gen_range(0..=cw)
    }

    /// Re-evaluates node `slot`'s carrier sense at `t` after a change.
    pub(super) fn update_busy(&mut self, slot: usize, t: Instant) {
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
    pub(super) fn retention_us(&self) -> u64 {
        self.max_airtime_us.max(self.params.aifs_us + SLOT_US)
    }

    /// Node `slot` moved to grid cell `cell`: an active transmit-only
    /// node moves in [`Dot11p::active`] too.
    pub(super) fn moved_to(&mut self, slot: usize, cell: Cell) {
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
    pub(super) fn rest(&mut self, slot: usize) {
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
    pub(super) fn next_event_at(&mut self) -> Option<Instant> {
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
pub(super) fn recycled<T>(mut v: Vec<T>) -> Vec<T> {
    v.clear();
    if v.capacity() > 4096 {
        Vec::new()
    } else {
        v
    }
}

pub(super) fn us(v: u64) -> std::time::Duration {
    std::time::Duration::from_micros(v)
}

/// A cheap test that `b` may lie within `r` metres of `a`, given
/// `cos_a = cos(a's latitude)`: false only when it surely does not (the
/// flat-earth distance at `a`'s latitude, with 1 % and 1 m to spare against
/// [`GeoPos::distance_m`]'s mean-latitude one). Saves a cosine per node for
/// the far ones, which along a long road are most of them.
pub(super) fn maybe_within(a: &GeoPos, cos_a: f64, b: &GeoPos, r: f64) -> bool {
    use v2x_node::types::EARTH_RADIUS_M;
    let north = (b.lat_deg - a.lat_deg).to_radians() * EARTH_RADIUS_M;
    let east = (b.lon_deg - a.lon_deg).to_radians() * EARTH_RADIUS_M * cos_a;
    let bound = r * 1.01 + 1.0;
    north * north + east * east <= bound * bound
}
