//! The OBU agent's (and the RSU's) datagram handler on quick.toml: any
//! datagram is accepted or counted as a drop by reason; the counters stay
//! consistent and bounded. The first input byte picks the form: even, the
//! rest is a raw datagram; odd, the rest is a WSM behind a valid link header
//! sent "now" by one of a few senders, so that the fuzzer reaches the
//! codec and the agent's validation without first guessing the header.
#![no_main]

use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use libfuzzer_sys::fuzz_target;
use obu_agent::ObuNode;
use rsu_emulator::SenderNode;
use v2x_link::frame::LinkFrameRepr;
use v2x_link::{GeoPos, Instant, Node, NodeId, TxMeta};
use v2x_scenario::Scenario;

struct Nodes {
    obu: ObuNode,
    rsu: SenderNode,
    now: Instant,
    rsu_pos: GeoPos,
}

fn nodes() -> &'static Mutex<Nodes> {
    static NODES: OnceLock<Mutex<Nodes>> = OnceLock::new();
    NODES.get_or_init(|| {
        let scenario =
            Scenario::from_toml_str(include_str!("../../scenarios/quick.toml"), &[]).unwrap();
        let epoch = Instant::from_millis(scenario.run.start_unix_ms);
        let mut obu = ObuNode::new(
            &scenario,
            dsh::Profile::SingleSigmoid,
            NodeId(100),
            epoch,
            v2x_codec::PSID_BSM,
        );
        // 20 s in: the car is 400 m along, within range of the RSU.
        let now = epoch + Duration::from_secs(20);
        obu.handle_timeout(now);
        while obu.poll_transmit(now).is_some() {}
        let rsu = SenderNode::rsu(&scenario, 0, epoch, 0x20).unwrap();
        let rsu_pos = rsu.position();
        Mutex::new(Nodes {
            obu,
            rsu,
            now,
            rsu_pos,
        })
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut guard = nodes().lock().unwrap_or_else(|e| e.into_inner());
    let n = &mut *guard;
    let frame;
    let datagram: &[u8] = if mode & 1 == 0 {
        rest
    } else {
        let meta = TxMeta {
            sender: NodeId(u32::from(mode >> 1) % 4),
            seq: 1,
            tx_time: n.now,
            position: n.rsu_pos,
            tx_power_dbm: 20.0,
            channel: 172,
        };
        let mut out = Vec::with_capacity(40 + rest.len());
        LinkFrameRepr { meta }.emit(rest, &mut out);
        frame = out;
        &frame
    };
    let before = n.obu.message_stats().clone();
    n.obu.handle_datagram(n.now, datagram, None);
    let after = n.obu.message_stats();
    assert_eq!(after.received, before.received + 1);
    assert_eq!(
        after.accepted + after.dropped.total(),
        before.accepted + before.dropped.total() + 1,
        "every datagram is accepted or dropped by reason"
    );
    assert!(after.senders.len() <= obu_agent::MAX_TRACKED_SENDERS + 1);
    let rx = n.rsu.stats().received;
    n.rsu.handle_datagram(n.now, datagram, None);
    assert_eq!(n.rsu.stats().received, rx + 1);
});
