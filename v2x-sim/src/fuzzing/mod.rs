//! The body of the `obu_datagram` fuzz target, shared with the test that
//! replays its findings on the stable toolchain (`v2x-sim/tests/
//! fuzz_regressions.rs`), so the two cannot drift apart.
//!
//! The agent and an RSU on quick.toml, 20 s in, take any input the way a
//! UDP receiver hands input to them: the first byte picks the form; even,
//! the rest is a raw datagram, checked as a link frame as the transport
//! does (one that is not a link frame never reaches a node); odd, the rest
//! is a WSM from one of a few senders, sent "now", so that the fuzzer
//! reaches the codec and the agent's validation without first guessing the
//! header. Every input that reaches a node is accepted or counted as a drop
//! by reason, exactly once; the counters stay bounded.

use std::time::Duration;

pub mod receive_path;

use obu_agent::{ObuNode, ObuParams, EGO_ID};
use rsu_emulator::SenderNode;
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, TxMeta};
use v2x_radio::LinkFrame;
use v2x_scenario::Scenario;

/// The nodes under test.
#[derive(Debug)]
pub struct DatagramHarness {
    obu: ObuNode,
    rsu: SenderNode,
    now: Instant,
    rsu_pos: GeoPos,
}

/// The scenario's ego agent (Single-Sigmoid) run 20 s in, its outbox
/// drained: on quick.toml the car is then 400 m along, in range of the RSU.
/// Returns the agent, the scenario's time zero and "now".
pub fn agent_in_range(scenario: &Scenario) -> (ObuNode, Instant, Instant) {
    agent_in_range_with(scenario, obu_agent::BSM_INTERVAL)
}

/// [`agent_in_range`] with the agent's own BSMs every `bsm_interval`.
pub fn agent_in_range_with(
    scenario: &Scenario,
    bsm_interval: Duration,
) -> (ObuNode, Instant, Instant) {
    let epoch = Instant::from_millis(scenario.run.start_unix_ms);
    let mut obu = ObuNode::new(ObuParams {
        bsm_interval,
        ..ObuParams::from_scenario(scenario, dsh::Profile::SingleSigmoid, EGO_ID, epoch)
    });
    let now = epoch + Duration::from_secs(20);
    obu.handle_timeout(now);
    while obu.poll_transmit(now).is_some() {}
    (obu, epoch, now)
}

impl DatagramHarness {
    /// The harness on `scenario` (quick.toml in the target and the test).
    pub fn new(scenario: &Scenario) -> Self {
        let (obu, epoch, now) = agent_in_range(scenario);
        let rsu = SenderNode::rsu(scenario, 0, epoch, scenario.run.psid)
            .expect("the scenario has an RSU");
        let rsu_pos = rsu.position();
        DatagramHarness {
            obu,
            rsu,
            now,
            rsu_pos,
        }
    }

    /// Feeds one input; panics when an invariant breaks.
    pub fn run(&mut self, data: &[u8]) {
        let Some((&mode, rest)) = data.split_first() else {
            return;
        };
        let (info, wsm) = if mode & 1 == 0 {
            let Ok(frame) = LinkFrame::new_checked(rest) else {
                return;
            };
            let info = RxInfo::new(&frame.meta(), self.now, None);
            (info, &rest[frame.header_len()..])
        } else {
            let meta = TxMeta {
                sender: NodeId(u32::from(mode >> 1) % 4),
                seq: 1,
                tx_time: self.now,
                position: self.rsu_pos,
                tx_power_dbm: 20.0,
                channel: 172,
            };
            (RxInfo::new(&meta, self.now, None), rest)
        };
        let before = self.obu.message_stats().clone();
        self.obu.handle_receive(self.now, &info, wsm);
        let after = self.obu.message_stats();
        assert_eq!(after.received, before.received + 1);
        assert_eq!(
            after.accepted + after.dropped.total(),
            before.accepted + before.dropped.total() + 1,
            "every input is accepted or dropped by reason: {}",
            after.summary()
        );
        assert!(after.senders.len() <= obu_agent::stats::MAX_TRACKED_SENDERS + 1);
        let rx = self.rsu.stats().received;
        self.rsu.handle_receive(self.now, &info, wsm);
        assert_eq!(self.rsu.stats().received, rx + 1);
    }
}
