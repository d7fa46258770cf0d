//! Replays the `obu_datagram` fuzz target's inputs kept in
//! `tests/data/fuzz/obu_datagram-*.bin` (crashes found by cargo-fuzz, fixed)
//! through the same harness on the stable toolchain: every datagram is
//! accepted or dropped by reason, exactly once, and the counters stay bounded.

use std::path::PathBuf;
use std::time::Duration;

use obu_agent::ObuNode;
use rsu_emulator::SenderNode;
use v2x_link::frame::LinkFrameRepr;
use v2x_link::{Instant, Node, NodeId, TxMeta};
use v2x_scenario::Scenario;

/// The fuzz target's body (fuzz/fuzz_targets/obu_datagram.rs).
fn run_one(obu: &mut ObuNode, rsu: &mut SenderNode, now: Instant, data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let frame;
    let datagram: &[u8] = if mode & 1 == 0 {
        rest
    } else {
        let meta = TxMeta {
            sender: NodeId(u32::from(mode >> 1) % 4),
            seq: 1,
            tx_time: now,
            position: rsu.position(),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        let mut out = Vec::with_capacity(40 + rest.len());
        LinkFrameRepr { meta }.emit(rest, &mut out);
        frame = out;
        &frame
    };
    let before = obu.message_stats().clone();
    obu.handle_datagram(now, datagram, None);
    let after = obu.message_stats();
    assert_eq!(after.received, before.received + 1);
    assert_eq!(
        after.accepted + after.dropped.total(),
        before.accepted + before.dropped.total() + 1,
        "every datagram is accepted or dropped by reason: {}",
        after.summary()
    );
    assert!(after.senders.len() <= obu_agent::MAX_TRACKED_SENDERS + 1);
    let rx = rsu.stats().received;
    rsu.handle_datagram(now, datagram, None);
    assert_eq!(rsu.stats().received, rx + 1);
}

#[test]
fn fuzz_inputs_replay() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(&root.join("scenarios/quick.toml"), &[]).unwrap();
    let epoch = Instant::from_millis(scenario.run.start_unix_ms);
    let mut obu = ObuNode::new(
        &scenario,
        dsh::Profile::SingleSigmoid,
        NodeId(100),
        epoch,
        0x20,
    );
    let now = epoch + Duration::from_secs(20);
    obu.handle_timeout(now);
    while obu.poll_transmit(now).is_some() {}
    let mut rsu = SenderNode::rsu(&scenario, 0, epoch, 0x20).unwrap();
    let mut replayed = 0;
    for entry in std::fs::read_dir(root.join("tests/data/fuzz")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("obu_datagram-") && name.ends_with(".bin") {
            run_one(&mut obu, &mut rsu, now, &std::fs::read(&path).unwrap());
            replayed += 1;
        }
    }
    assert!(replayed >= 1, "no obu_datagram inputs in tests/data/fuzz");
}
