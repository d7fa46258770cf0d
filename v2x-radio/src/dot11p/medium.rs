//! `model = "channel"` in the medium: every node's EDCA channel access and
//! carrier sense, and the interference each receiver sees, on the medium's
//! virtual clock (the arithmetic is [`crate::dot11p`]'s).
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

use v2x_node::node::Transmit;
use v2x_node::types::{Instant, NodeId};

use super::arith::min_sinr;
use super::mac::{maybe_within, recycled, us, Air, AirRx, Dot11p, Verdict, END, START};
use crate::access::AccessLayer;
use crate::frame::{at_wire_resolution, HEADER_LEN};
use crate::loss::{Delivery, LinkDrop, LossReason};
use crate::model::mean_rx_power_dbm;
use crate::ofdm::{airtime_us, SLOT_US};
use crate::propagation::{mw, DISTANCE_EPSILON_M};
use crate::state::{Cell, MediumState, MediumStats, Placed};

impl Dot11p {
    /// A frame handed to its sender's MAC at `now`.
    fn submit_frame(&mut self, state: &mut MediumState, now: Instant, tx: &Transmit) {
        self.run_until(state, now);
        let Some(slot) = state.index.get(&tx.meta.sender).copied() else {
            // A sender the medium does not know has no MAC: it goes on air
            // at once, as the other models treat it.
            let tx = Transmit {
                meta: at_wire_resolution(&tx.meta),
                wsm: tx.wsm.clone(),
            };
            self.on_air(state, None, now, now, tx);
            return;
        };
        if !state.placed[slot].listens && !self.macs[slot].active {
            self.wake(state, slot, now);
        }
        let ch = &mut *self;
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
                self.start(state, slot, now);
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
            self.start(state, slot, now);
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
    fn wake(&mut self, state: &MediumState, slot: usize, now: Instant) {
        let Placed {
            position: pos,
            cell,
            ..
        } = state.placed[slot];
        let config = &state.config;
        let ch = &mut *self;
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

    /// Runs the channel's events due at or before `now`.
    fn run_until(&mut self, state: &mut MediumState, now: Instant) {
        loop {
            let ch = &mut *self;
            let Some(t) = ch.next_event_at() else {
                return;
            };
            if t > now {
                return;
            }
            let Some(Reverse((t, kind, _, idx, _))) = ch.events.pop() else {
                return;
            };
            if kind == END {
                self.end(state, idx, t);
            } else {
                self.start(state, idx as usize, t);
            }
        }
    }

    /// Node `slot` puts the head of its queue on air at `t`.
    fn start(&mut self, state: &mut MediumState, slot: usize, t: Instant) {
        let ch = &mut *self;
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
        self.on_air(state, Some(slot), submitted, t, tx);
    }

    /// `tx` on air from `t` for its airtime: every node within the cut-off
    /// draws its power and senses it.
    fn on_air(
        &mut self,
        state: &mut MediumState,
        sender: Option<usize>,
        _submitted: Instant,
        t: Instant,
        tx: Transmit,
    ) {
        let (rate, cutoff, cca) = {
            let p = &self.params;
            (p.rate_mbps, p.cutoff_m, p.cca_dbm)
        };
        let airtime = airtime_us(tx.wsm.len(), rate).expect("validated data rate");
        let end = t + us(airtime);
        let meta = tx.meta;
        let candidates = state.candidates(&meta.position, true);
        let ch = &mut *self;
        let mut rx = ch.scratch.rx.pop().unwrap_or_default();
        let mut sensed_by = ch.scratch.sensed_by.pop().unwrap_or_default();
        for slot in candidates {
            if Some(slot) == sender {
                continue;
            }
            let position = &state.placed[slot].position;
            if meta.position.distance_m(position) > cutoff + DISTANCE_EPSILON_M {
                continue;
            }
            let (prelim, dbm) = state.nodes[slot]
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
        let others = state.listeners - usize::from(sender.is_some_and(|s| state.placed[s].listens));
        state
            .stats
            .dropped
            .add_n(LinkDrop::BeyondCutoff, (others - rx.len()) as u64);
        state.stats.considered += rx.len() as u64;
        let id = {
            let ch = &mut *self;
            ch.air_base + ch.air.len() as u64
        };
        // The active transmit-only nodes within the cut-off sense it too,
        // in the order they woke.
        let (cx, cy) = state.cell_of(&meta.position);
        let (placed, config) = (&state.placed, &state.config);
        let ch = &mut *self;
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
    fn end(&mut self, state: &mut MediumState, id: u64, t: Instant) {
        let ch = &mut *self;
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
        if let Some((wtx, wrx)) = state.watch {
            if meta.sender == wtx {
                if let Some(&wslot) = state.index.get(&wrx) {
                    match decided.iter().find(|(rx, _)| *rx == wslot) {
                        Some((_, Err(reason))) => state.watched.add(LinkDrop::Model(*reason)),
                        Some((_, Ok(_))) => {}
                        None => state.watched.add(LinkDrop::BeyondCutoff),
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
        let slot = state.alloc_frame();
        let (mut scheduled, mut evicted) = (0, Vec::new());
        for (rx, outcome) in decided {
            match outcome {
                Ok((at, dbm)) => {
                    state.push_due(rx, slot, at, Some(dbm), size, &mut evicted);
                    scheduled += 1;
                }
                Err(reason) => state.stats.dropped.add(LinkDrop::Model(reason)),
            }
        }
        state.finish_frame(slot, meta, wsm, scheduled, evicted);
    }
}

impl AccessLayer for Dot11p {
    fn add_node(&mut self, _slot: usize, id: NodeId, listens: bool) {
        self.add_mac(id, listens);
    }

    fn moved(&mut self, slot: usize, cell: Cell) {
        self.moved_to(slot, cell);
    }

    fn submit(&mut self, state: &mut MediumState, now: Instant, tx: &Transmit) -> usize {
        self.submit_frame(state, now, tx);
        0
    }

    fn next_event(&mut self) -> Option<Instant> {
        self.next_event_at()
    }

    fn advance(&mut self, state: &mut MediumState, now: Instant) {
        self.run_until(state, now);
    }

    fn busy_windows(&self, state: &MediumState, id: NodeId, now: Instant) -> Option<(u64, f64)> {
        self.node_busy_windows(state, id, now)
    }

    fn report(&self, state: &MediumState, stats: &mut MediumStats) {
        stats.channel = Some(self.channel_report(state));
    }
}
