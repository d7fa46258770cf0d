//! The body of the `receive_path` fuzz target (issue 13: fuzzing that
//! explores the stateful receive path), shared with the test that runs it on
//! the stable toolchain (`v2x-sim/tests/fuzz_regressions.rs`).
//!
//! One input is a sequence of operations on a fresh UDP receiver
//! (`v2x_io::transport::Receiver`: link-frame check, radio model, bounded
//! delivery queue) in front of the ego agent on quick.toml, with a genuine
//! RSU on the air:
//!
//! | first byte % 5 | operation |
//! |---|---|
//! | 0 | a raw datagram (next byte: length, then that many bytes) |
//! | 1 | a bare header + WSM under a sender id (2 bytes), stamped up to 2.55 s ahead or behind (1 byte), WSM of the next byte's length |
//! | 2 | time advances by 0-65,535 ms (2 bytes): due frames go to the agent, its timers run |
//! | 3 | the RSU's next genuine frame, with one bit flipped at the position the next 2 bytes give (none when beyond its length) |
//! | 4 | a flood of 64 headers under consecutive made-up sender ids |
//!
//! After every operation the state bounds and the accounting hold: every
//! datagram in exactly one bucket of the receiver, every frame the agent got
//! accepted or dropped by reason, the pending queue and the radio model's
//! pair state within their bounds, the agent's per-sender table bounded.

use std::time::Duration;

use bytes::Bytes;
use obu_agent::ObuNode;
use rsu_emulator::SenderNode;
use v2x_radio::frame::LinkFrameRepr;
use v2x_radio::model::MAX_PAIRS;
use v2x_io::transport::Receiver;
use v2x_node::{GeoPos, Instant, Node, NodeId, TxMeta};
use v2x_radio::RadioModel;
use v2x_scenario::Scenario;

use super::agent_in_range_with;

/// The agent's own BSMs once every 10 s here, not at 10 Hz: encoding them
/// was 69 % of the target's time in a profile (1,200 BSMs for an input that
/// covers its 120 s), and what the agent sends is not the receive path.
pub const EGO_BSM_INTERVAL: Duration = Duration::from_secs(10);

/// Simulated time one input may cover at most: just past the planner's
/// 60 s validity clamp (`dsh::PlannerParams::max_validity_s`), so that
/// reports expire within an input. It was 120 s, and an input's cost is
/// mostly the control ticks of the time it covers.
const MAX_SPAN: Duration = Duration::from_secs(65);

/// The receive path under test. Clone one made once to skip the set-up
/// (the agent's first 20 s) for each input: the fuzz target does.
#[derive(Debug, Clone)]
pub struct ReceivePath {
    receiver: Receiver,
    obu: ObuNode,
    rsu: SenderNode,
    rsu_pos: GeoPos,
    start: Instant,
    now: Instant,
    made_up: u32,
}

impl ReceivePath {
    /// The scenario the target and its regression test run: quick.toml with
    /// the agent's control step at 100 ms (`run.dt_s = 0.1`, ten times
    /// quick.toml's). The bounds under test are the receiver's and the
    /// agent's tables, not the vehicle's dynamics; most of an input's cost
    /// is the simulated time it covers (see [`EGO_BSM_INTERVAL`]).
    pub fn scenario(quick_toml: &str) -> Scenario {
        Scenario::from_toml_str(quick_toml, &["run.dt_s=0.1".to_string()])
            .expect("quick.toml with a 100 ms step is valid")
    }

    /// A fresh receive path on `scenario` (see [`ReceivePath::scenario`]), 20 s in.
    pub fn new(scenario: &Scenario) -> Self {
        let (obu, epoch, now) = agent_in_range_with(scenario, EGO_BSM_INTERVAL);
        let model = RadioModel::new(&scenario.link, scenario.run.seed, obu.id(), epoch)
            .expect("the scenario's link is valid");
        let mut rsu = SenderNode::rsu(scenario, 0, epoch, scenario.run.psid)
            .expect("the scenario has an RSU");
        rsu.handle_timeout(now);
        while rsu.poll_transmit(now).is_some() {}
        let rsu_pos = rsu.position();
        ReceivePath {
            receiver: Receiver::new(model, 1024),
            obu,
            rsu,
            rsu_pos,
            start: now,
            now,
            made_up: 50_000,
        }
    }

    /// Runs every operation of `data`; panics when a bound or the
    /// accounting breaks.
    pub fn run(&mut self, data: &[u8]) {
        let mut input = data.iter().copied();
        let mut next = move || input.next();
        while let Some(op) = next() {
            match op % 5 {
                0 => {
                    let len = usize::from(next().unwrap_or(0));
                    let bytes: Vec<u8> = (0..len).map_while(|_| next()).collect();
                    self.datagram(bytes);
                }
                1 => {
                    let id = u32::from(u16::from_be_bytes([
                        next().unwrap_or(0),
                        next().unwrap_or(0),
                    ]));
                    let skew = i64::from(next().unwrap_or(0) as i8) * 20;
                    let len = usize::from(next().unwrap_or(0));
                    let wsm: Vec<u8> = (0..len).map_while(|_| next()).collect();
                    let tx_time = if skew >= 0 {
                        self.now + Duration::from_millis(skew as u64)
                    } else {
                        self.now - Duration::from_millis(skew.unsigned_abs())
                    };
                    self.header(NodeId(id), tx_time, &wsm);
                }
                2 => {
                    let ms = u16::from_be_bytes([next().unwrap_or(0), next().unwrap_or(0)]);
                    self.advance(Duration::from_millis(u64::from(ms)));
                }
                3 => {
                    let bit = usize::from(u16::from_be_bytes([
                        next().unwrap_or(0),
                        next().unwrap_or(0),
                    ]));
                    self.genuine(bit);
                }
                _ => {
                    for _ in 0..64 {
                        self.made_up = self.made_up.wrapping_add(1);
                        self.header(NodeId(self.made_up), self.now, &[]);
                    }
                }
            }
            self.check();
        }
    }

    fn datagram(&mut self, bytes: Vec<u8>) {
        let pos = self.obu.position();
        let _ = self
            .receiver
            .handle_datagram(self.now, &pos, Bytes::from(bytes));
    }

    fn header(&mut self, sender: NodeId, tx_time: Instant, wsm: &[u8]) {
        let meta = TxMeta {
            sender,
            seq: 1,
            tx_time,
            position: self.rsu_pos,
            tx_power_dbm: 20.0,
            channel: 172,
        };
        let mut frame = Vec::with_capacity(40 + wsm.len());
        LinkFrameRepr { meta }.emit(wsm, &mut frame);
        self.datagram(frame);
    }

    fn genuine(&mut self, bit: usize) {
        // The RSU's broadcasts as they come due, up to now.
        if let Some(due) = self.rsu.poll_timeout().filter(|t| *t <= self.now) {
            self.rsu.handle_timeout(due.max(self.now));
        }
        while let Some(tx) = self.rsu.poll_transmit(self.now) {
            let mut frame = Vec::new();
            LinkFrameRepr { meta: tx.meta }.emit(&tx.wsm, &mut frame);
            if bit < frame.len() * 8 {
                frame[bit / 8] ^= 0x80 >> (bit % 8);
            }
            self.datagram(frame);
        }
    }

    fn advance(&mut self, by: Duration) {
        let until = (self.now + by).min(self.start + MAX_SPAN);
        while self.now < until {
            let next = [
                self.receiver.poll_timeout(),
                self.obu.poll_timeout(),
                Some(until),
            ]
            .into_iter()
            .flatten()
            .filter(|t| *t > self.now)
            .min()
            .unwrap_or(until)
            .min(until);
            self.now = next;
            while let Some(d) = self.receiver.poll_delivery(self.now) {
                self.obu.handle_receive(self.now, &d.info, &d.wsm);
            }
            if self.obu.poll_timeout().is_some_and(|t| t <= self.now) {
                self.obu.handle_timeout(self.now);
                while self.obu.poll_transmit(self.now).is_some() {}
            }
        }
        // Anything due exactly now.
        while let Some(d) = self.receiver.poll_delivery(self.now) {
            self.obu.handle_receive(self.now, &d.info, &d.wsm);
        }
    }

    fn check(&self) {
        let c = self.receiver.counters();
        assert_eq!(
            c.received,
            c.own + c.delivered + c.dropped_total() + self.receiver.pending() as u64,
            "receiver accounting: {c}"
        );
        let limits = self.receiver.limits();
        assert!(self.receiver.pending() <= limits.max_frames);
        assert!(self.receiver.pending_bytes() <= limits.max_bytes.max(65_536));
        assert!(self.receiver.model().pairs() <= MAX_PAIRS);
        let m = self.obu.message_stats();
        assert_eq!(
            m.received,
            m.accepted + m.dropped.total(),
            "agent accounting: {}",
            m.summary()
        );
        assert_eq!(
            m.received, c.delivered,
            "every delivered frame reached the agent"
        );
        assert!(m.senders.len() <= obu_agent::stats::MAX_TRACKED_SENDERS + 1);
    }
}
