//! The ego OBU agent as a sans-IO node: receive, validate, fuse, DSH,
//! vehicle, BSMs.

use std::collections::VecDeque;
use std::time::Duration;

use bytes::Bytes;
use dsh::{EgoLoop, Profile, QueueTruth, Sample, SimConfig};
use v2x_codec::Message;
use v2x_node::receive::{Offered, SecureReceive};
use v2x_node::security::queue::QueueDrop;
use v2x_node::security::{NodeSecurity, Outbound};
use v2x_node::wsm::{self, DropReason, Implausible, Received};
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, Transmit, TxMeta};
use v2x_scenario::{CongestionAlgorithm, Road, Scenario};

use crate::bsm::{car_bsm, BSM_INTERVAL};
use crate::congestion::{J2945Params, J2945};
use crate::consistency::Consistency;
use crate::recent::Recent;
use crate::stats::{MessageStats, MAX_AGE_SAMPLES};
use crate::validate::{check_header, queue_reports};

/// Node id of the ego vehicle unless told otherwise (`obu-agent --id`); also
/// its BSM TemporaryID.
pub const EGO_ID: NodeId = NodeId(100);

/// Control steps one `handle_timeout` runs at most: a process that fell
/// behind (a suspended host, `--start-at` in the past) catches up in slices
/// and its driver sees a shutdown request between them.
pub const MAX_CATCH_UP_STEPS: u32 = 1_000;

/// Accepted WSMs held for [`Node::poll_accepted`] at most (the oldest go).
const ACCEPTED_HELD: usize = 64;

/// Everything the agent needs, built once from a scenario.
#[derive(Debug, Clone)]
pub struct ObuParams {
    /// Node id (and BSM TemporaryID).
    pub id: NodeId,
    /// PSID of its BSMs.
    pub psid: u32,
    /// The scenario's time zero on the node's clock.
    pub epoch: Instant,
    /// The road (geometry and speed limit).
    pub road: Road,
    /// Transmit power (dBm) and channel of its BSMs.
    pub tx_power_dbm: f64,
    /// DSRC channel.
    pub channel: u8,
    /// DSH, the vehicle, the driver, the control step, the end of the run,
    /// and the true queue (for the driver's own sight and the scoring only).
    pub sim: SimConfig,
    /// Clock skew tolerated (scenario s) before a report counts as from the
    /// future: [`crate::validate::MAX_FUTURE_S`] wall seconds times the time
    /// scale.
    pub max_future_s: f64,
    /// 1609.2: its credential (signs its BSMs) and trust (verifies every
    /// frame before decoding it); unsecured unless set.
    pub security: NodeSecurity,
    /// Period of its BSMs ([`BSM_INTERVAL`], 10 Hz, unless set), when it
    /// runs no congestion control.
    pub bsm_interval: std::time::Duration,
    /// `[congestion] algorithm = "j2945_1"`: its BSMs' inter-transmit time
    /// and power follow SAE J2945/1, as the `[traffic]` cars' do.
    pub congestion: Option<J2945Params>,
    /// Driven by a traffic simulation (`ego.engine = "sumo"`): no vehicle
    /// model or driver of its own, [`ObuNode::drive`] each step.
    pub driven: bool,
}

impl ObuParams {
    /// The scenario's ego vehicle following `profile` as node `id`, with the
    /// scenario's time zero at `epoch`, sending BSMs with PSID 0x20.
    pub fn from_scenario(
        scenario: &Scenario,
        profile: Profile,
        id: NodeId,
        epoch: Instant,
    ) -> Self {
        ObuParams {
            id,
            psid: v2x_codec::PSID_BSM,
            epoch,
            road: scenario.road.clone(),
            tx_power_dbm: scenario.link.tx_power_dbm,
            channel: scenario.link.channel,
            sim: scenario.sim_config(profile),
            max_future_s: crate::validate::MAX_FUTURE_S,
            security: NodeSecurity::unsecured(),
            bsm_interval: BSM_INTERVAL,
            congestion: (scenario.congestion.algorithm == CongestionAlgorithm::J2945_1)
                .then(J2945Params::default),
            driven: scenario.ego.engine == v2x_scenario::EgoEngine::Sumo,
        }
    }

    /// For a process running `time_scale` scenario seconds per wall second:
    /// tolerances are wall time.
    pub fn at_time_scale(mut self, time_scale: f64) -> Self {
        self.max_future_s = crate::validate::MAX_FUTURE_S * time_scale;
        self.security.trust = self.security.trust.map(|t| t.at_time_scale(time_scale));
        self.security.receiver = self.security.receiver.map(|r| r.on_wall_clock(time_scale));
        self
    }
}

/// The ego OBU agent.
#[derive(Debug, Clone)]
pub struct ObuNode {
    p: ObuParams,
    truth: QueueTruth,
    dt: Duration,
    ego: EgoLoop,
    step: u64,
    next_control: Instant,
    next_bsm: Instant,
    done: bool,
    travel_time_s: Option<f64>,
    seq: u32,
    msg_cnt: u8,
    outbox: VecDeque<Transmit>,
    /// WSMs accepted and not yet taken by [`Node::poll_accepted`] (what
    /// `--forward` gets).
    accepted: VecDeque<Bytes>,
    samples: Vec<Sample>,
    recent: Recent,
    consistency: Consistency,
    stats: MessageStats,
    outbound: Outbound,
    receive: SecureReceive,
    /// SAE J2945/1 congestion control of its BSMs, if it runs one.
    cc: Option<J2945>,
    /// Driven ([`ObuParams::driven`]): the speed commands, and the
    /// scenario time (s) it departed (the step before its first state).
    follow: dsh::Follower,
    departed_s: Option<f64>,
}

impl ObuNode {
    /// The agent `params` describe.
    ///
    /// # Panics
    /// When `params.bsm_interval` is zero.
    pub fn new(params: ObuParams) -> Self {
        assert!(!params.bsm_interval.is_zero(), "a BSM period of zero");
        let epoch = params.epoch;
        ObuNode {
            truth: params.sim.queue,
            dt: Duration::from_secs_f64(params.sim.dt_s),
            ego: EgoLoop::new(&params.sim),
            step: 0,
            next_control: epoch,
            next_bsm: epoch,
            done: false,
            travel_time_s: None,
            seq: 0,
            msg_cnt: 0,
            outbox: VecDeque::new(),
            accepted: VecDeque::new(),
            samples: Vec::new(),
            recent: Recent::default(),
            consistency: Consistency::default(),
            stats: MessageStats::default(),
            outbound: Outbound::new(&params.security),
            receive: SecureReceive::new(&params.security),
            cc: params.congestion.map(|c| J2945::new(c, epoch)),
            follow: dsh::Follower::default(),
            departed_s: None,
            p: params,
        }
    }

    /// Whether the scenario has ended for this car (section passed or
    /// duration reached).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The trajectory so far.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The message counters so far (without the verifier's: those are
    /// in [`ObuNode::finish`]'s, and [`ObuNode::verify_counts`]).
    pub fn message_stats(&self) -> &MessageStats {
        &self.stats
    }

    /// The 1609.2 verifier's counters, when it verifies.
    pub fn verify_counts(&self) -> Option<v2x_node::security::VerifyCounts> {
        self.receive.inbound().counts()
    }

    /// The receive queue's counters, when it verifies behind one.
    pub fn queue_stats(&self) -> Option<v2x_node::security::QueueStats> {
        self.receive.queue_stats()
    }

    /// The DSH metrics and activation of the run so far, and the message
    /// counters with their percentiles.
    pub fn finish(&self) -> (dsh::Metrics, Option<dsh::Activation>, MessageStats) {
        let (metrics, activation) = self.ego.finish(self.travel_time_s);
        let mut stats = self.stats.clone();
        stats.verify = self.receive.inbound().counts();
        stats.verify_queue = self.receive.queue_stats();
        stats.congestion = self.cc.as_ref().map(|cc| cc.stats().clone());
        stats.finish();
        (metrics, activation, stats)
    }

    fn scenario_s(&self, now: Instant) -> f64 {
        now.saturating_since(self.p.epoch).as_secs_f64()
    }

    fn geo(&self, along_m: f64) -> GeoPos {
        let p = self.p.road.position_at(along_m);
        GeoPos::new(p.lat, p.lon)
    }

    /// Checks and uses `message` from `sender`, vouched for by `principal`
    /// (the signer certificate's HashedId8 as a number, else the sender id).
    ///
    /// `generated` is the verified SPDU's generationTime, if any: the
    /// message's age is taken from it when it agrees with the message's own
    /// millisecond timestamp, so ages resolve microseconds.
    fn accept(
        &mut self,
        now: Instant,
        sender: u32,
        principal: u64,
        generated: Option<Instant>,
        message: &Message,
    ) -> Result<(), DropReason> {
        let (header, queues) = match message {
            Message::QueueWarning(q) => (&q.header, Some(&q.queues)),
            Message::SpeedHarmonization(s) => (&s.header, None),
            // Not a queue report: BSMs are heard.
            Message::BasicSafetyMessage(_) => return Ok(()),
            // Queue advisories were read as QueueWarnings in handle_receive.
            Message::TravelerInformation(_) => return Err(DropReason::NotAQueueAdvisory),
        };
        let timed = check_header(now, header, &self.position(), self.p.max_future_s)?;
        let key = (header.id.as_u32(), header.msg_cnt, timed.generated_ms);
        if self.recent.contains(&key) {
            return Err(DropReason::Duplicate);
        }
        let reports = match queues {
            Some(queues) => queue_reports(
                &self.p.road,
                principal,
                sender,
                timed.generated_s(self.p.epoch, now),
                f64::from(header.validity_s),
                queues,
            )?,
            None => Vec::new(),
        };
        if !reports.is_empty() && !self.consistency.check(self.scenario_s(now), &reports) {
            return Err(DropReason::Implausible(Implausible::Unconfirmed));
        }
        self.recent.insert(key);
        if !reports.is_empty() {
            let t = self.scenario_s(now);
            self.stats.first_accepted_s.get_or_insert(t);
            let s = self.stats.sender(sender, true, true);
            let age_ms = generated
                .filter(|g| (g.micros() / 1000) as i64 == timed.generated_ms)
                .map_or(timed.age_s * 1000.0, |g| {
                    (now.micros() as f64 - g.micros() as f64) / 1000.0
                });
            if s.ages_ms.len() < MAX_AGE_SAMPLES {
                s.ages_ms.push(age_ms);
            }
        }
        for r in reports {
            self.ego.handle_report(r);
        }
        Ok(())
    }

    /// A driven agent's step ([`ObuParams::driven`], the ego as one of
    /// SUMO's vehicles): `state` is the simulation's after its step at
    /// `now` (`None`: the vehicle is not on its road, not yet inserted or
    /// gone), `truth` the simulation's queue then. Plans, records the
    /// sample, and returns the speed command for the simulation, if one
    /// must change ([`dsh::Follower`]). The run ends for it when it passes
    /// the section's end (its travel time counted from its departure),
    /// leaves the road, or the duration is reached. Not driven, or done:
    /// nothing.
    pub fn drive(
        &mut self,
        now: Instant,
        state: Option<dsh::VehicleState>,
        truth: Option<&QueueTruth>,
    ) -> Option<dsh::SpeedCommand> {
        if self.done || !self.p.driven {
            return None;
        }
        let t = self.scenario_s(now);
        let Some(st) = state else {
            self.done = self.departed_s.is_some() || t >= self.p.sim.duration_s;
            return None;
        };
        let departed = *self
            .departed_s
            .get_or_insert((t - self.p.sim.dt_s).max(0.0));
        let (sample, guidance) = self.ego.step_driven(t, st, truth);
        self.samples.push(sample);
        let command = self
            .follow
            .command(self.ego.planner().phase(), guidance, st.v_mps);
        if st.d_m >= self.p.sim.end_m {
            self.travel_time_s = Some(t - departed);
            self.done = true;
        } else if t >= self.p.sim.duration_s {
            self.done = true;
        }
        command
    }

    /// A driven agent's speed commands so far, and when it departed;
    /// `None` when not driven.
    pub fn driven_stats(&self) -> Option<(dsh::FollowStats, Option<f64>)> {
        self.p
            .driven
            .then(|| (*self.follow.stats(), self.departed_s))
    }

    /// Whether it runs congestion control (and so wants the busy ratio).
    pub fn has_congestion_control(&self) -> bool {
        self.cc.is_some()
    }

    /// Builds the BSM of `now`; returns the congestion control's
    /// inter-transmit time, if it runs one.
    fn send_bsm(&mut self, now: Instant) -> Option<Duration> {
        let st = self.ego.state();
        self.msg_cnt = (self.msg_cnt + 1) % 128;
        let message = car_bsm(
            &self.p.road,
            self.p.id,
            self.msg_cnt,
            now,
            st.d_m,
            st.v_mps,
            st.a_mps2,
        );
        self.seq = self.seq.wrapping_add(1);
        let position = self.position();
        let (itt, tx_power_dbm) = match &mut self.cc {
            Some(cc) => {
                let (itt, dbm) = cc.next_bsm(now, &position);
                (Some(itt), dbm)
            }
            None => (None, self.p.tx_power_dbm),
        };
        let meta = TxMeta {
            sender: self.p.id,
            seq: self.seq,
            tx_time: now,
            position,
            tx_power_dbm,
            channel: self.p.channel,
        };
        match wsm::build_wsm_secured(&meta, self.p.psid, &message, &mut self.outbound) {
            Ok(wsm) => {
                self.outbox.push_back(Transmit { meta, wsm });
                self.stats.bsm_sent += 1;
            }
            Err(e) => tracing::error!(node = self.p.id.0, error = %e, "cannot encode BSM"),
        }
        itt
    }

    /// The rest of a reception once its verification (if any) is done:
    /// decode, checks, fusion, counters.
    fn received(
        &mut self,
        now: Instant,
        rx: &RxInfo,
        wsm: &[u8],
        result: Result<Received, DropReason>,
    ) {
        let sender = rx.sender.0;
        let mut kind = None;
        let outcome = result.and_then(|r| {
            let principal = r.signer.map_or(u64::from(sender), u64::from_be_bytes);
            // A TIM that is a queue advisory is its queue report, and goes
            // through the same checks and fusion as a QueueWarning.
            let message = match r.message {
                Message::TravelerInformation(t) => {
                    Message::QueueWarning(t.queue_warning().ok_or(DropReason::NotAQueueAdvisory)?)
                }
                m => m,
            };
            kind = match &message {
                Message::QueueWarning(q) => Some(q.header.sender_kind.name()),
                Message::SpeedHarmonization(s) => Some(s.header.sender_kind.name()),
                Message::BasicSafetyMessage(_) => Some("vehicle_obu"),
                Message::TravelerInformation(_) => None,
            };
            self.accept(now, sender, principal, r.generated, &message)
        });
        if outcome.is_ok() {
            if self.accepted.len() == ACCEPTED_HELD {
                self.accepted.pop_front();
            }
            self.accepted.push_back(Bytes::copy_from_slice(wsm));
        }
        if let (Some(cc), Ok(()), Some("vehicle_obu")) = (&mut self.cc, &outcome, kind) {
            // A car heard, where its frame said it was.
            cc.heard(now, rx.sender, rx.position);
        }
        let reports_queue = outcome.is_ok() && kind.is_some_and(|k| k != "vehicle_obu");
        let s = match &outcome {
            Ok(()) => self.stats.accept(sender, reports_queue),
            Err(_) => self.stats.sender(sender, false, false),
        };
        if let Some(k) = kind {
            s.kind.get_or_insert_with(|| k.to_owned());
        }
        s.received += 1;
        if let Err(reason) = outcome {
            s.dropped.count(&reason);
            self.stats.dropped.count(&reason);
            tracing::debug!(node = self.p.id.0, from = sender, reason = %reason, "dropped");
        }
    }

    fn control(&mut self) {
        let t = self.step as f64 * self.dt.as_secs_f64();
        let sample = self.ego.step(t, &self.truth);
        self.samples.push(sample);
        self.step += 1;
        self.next_control = self.p.epoch + self.dt * self.step as u32;
        if sample.d_m >= self.p.sim.end_m {
            self.travel_time_s = Some(t);
            self.done = true;
        } else if t >= self.p.sim.duration_s {
            self.done = true;
        }
    }
}

impl Node for ObuNode {
    /// The channel busy ratio its radio measured (`windows` 100 ms windows
    /// closed so far, their ratios summing to `busy_sum`), for its
    /// congestion control; ignored without one.
    fn channel_busy(&mut self, windows: u64, busy_sum: f64) {
        if let Some(cc) = &mut self.cc {
            cc.channel_busy(windows, busy_sum);
        }
    }

    fn id(&self) -> NodeId {
        self.p.id
    }

    fn position(&self) -> GeoPos {
        self.geo(self.ego.state().d_m)
    }

    fn handle_receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]) {
        self.stats.received += 1;
        // The transport filters our own frames coming back through multicast
        // loop, and the medium never delivers a frame to its sender: a frame
        // that names us as its sender is a spoof.
        let result = if rx.sender == self.p.id {
            Err(DropReason::Implausible(Implausible::OwnId))
        } else {
            let offered = self.receive.offer(now, rx, wsm);
            while let Some(pushed_out) = self.receive.poll_evicted() {
                let full = Err(DropReason::Queue(QueueDrop::Full));
                self.received(now, &pushed_out, &[], full);
            }
            match offered {
                Offered::Queued => return,
                Offered::Done(result) => result,
            }
        };
        self.received(now, rx, wsm, result);
    }

    fn accepted_last(&self) -> bool {
        false
    }

    fn poll_accepted(&mut self) -> Option<Bytes> {
        self.accepted.pop_front()
    }

    fn poll_transmit(&mut self, _now: Instant) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    fn poll_deadline(&self) -> Option<Instant> {
        if self.done {
            return None;
        }
        Some(if self.p.driven {
            self.next_bsm
        } else {
            self.next_control.min(self.next_bsm)
        })
    }

    fn poll_timeout(&self) -> Option<Instant> {
        if self.done {
            return None;
        }
        let verify = self.receive.next_work();
        if self.receive.holds_control() {
            // The old receiver's batch: the control loop waits for it.
            return verify;
        }
        let own = if self.p.driven {
            self.next_bsm
        } else {
            self.next_control.min(self.next_bsm)
        };
        Some(verify.map_or(own, |v| v.min(own)))
    }

    fn handle_timeout(&mut self, now: Instant) {
        let first = self.receive.verifies_first();
        if first {
            self.drain_verified(now);
        }
        if !self.receive.holds_control() {
            self.timers(now);
        }
        if !first {
            self.drain_verified(now);
        }
    }
}

impl ObuNode {
    /// What the verifier's budget allows at `now` of the frames waiting.
    /// Each is then checked and used as of when it was taken off the link,
    /// as an inline verifier would have: its age is the link's, the wait
    /// for verification is the queue's (`verify_queue.max_wait_us`).
    fn drain_verified(&mut self, now: Instant) {
        while let Some((frame, result)) = self.receive.poll_verified(now) {
            self.received(frame.taken, &frame.rx, &frame.wsm, result);
        }
    }

    /// The control loop and the BSMs due at `now`.
    fn timers(&mut self, now: Instant) {
        let mut steps = 0;
        while !self.done && !self.p.driven && self.next_control <= now {
            self.control();
            steps += 1;
            if steps == MAX_CATCH_UP_STEPS && self.next_control <= now {
                // The rest on the next call (poll_timeout is still due).
                return;
            }
        }
        if self.p.driven && self.departed_s.is_none() {
            // Not on the road yet: no BSMs.
            while self.next_bsm <= now {
                self.next_bsm = self.next_bsm + self.p.bsm_interval;
            }
            return;
        }
        if !self.done && self.next_bsm <= now {
            match self.send_bsm(now) {
                Some(itt) => self.next_bsm = now + itt.max(Duration::from_millis(1)),
                None => {
                    while self.next_bsm <= now {
                        self.next_bsm = self.next_bsm + self.p.bsm_interval;
                    }
                }
            }
        }
    }
}
