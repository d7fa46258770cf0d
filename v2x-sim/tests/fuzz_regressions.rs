//! Replays the `obu_datagram` fuzz target's inputs kept in
//! `tests/data/fuzz/obu_datagram-*.bin` (crashes found by cargo-fuzz, fixed)
//! through the target's own body ([`v2x_sim::fuzzing::DatagramHarness`]) on
//! the stable toolchain.

use std::path::PathBuf;

use v2x_scenario::Scenario;
use v2x_sim::fuzzing::DatagramHarness;

#[test]
fn fuzz_inputs_replay() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(&root.join("scenarios/quick.toml"), &[]).unwrap();
    let mut harness = DatagramHarness::new(&scenario);
    let mut replayed = 0;
    for entry in std::fs::read_dir(root.join("tests/data/fuzz")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("obu_datagram-") && name.ends_with(".bin") {
            harness.run(&std::fs::read(&path).unwrap());
            replayed += 1;
        }
    }
    assert!(replayed >= 1, "no obu_datagram inputs in tests/data/fuzz");
}

#[test]
fn own_id_and_garbage_are_counted_not_lost() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(&root.join("scenarios/quick.toml"), &[]).unwrap();
    let mut harness = DatagramHarness::new(&scenario);
    // Odd first bytes: WSMs from senders 0..3 (garbage WSMs, all dropped by
    // reason); even: raw datagrams that are no link frames (never reach a
    // node).
    for mode in 0u8..16 {
        harness.run(&[mode, 0x03, 0x80, 0x05, 1, 2]);
    }
}

/// The `receive_path` target's body on random operation sequences (seeded),
/// and on the inputs kept in `tests/data/fuzz/receive_path-*.bin`.
#[test]
fn receive_path_sequences_keep_the_bounds() {
    use rand::{Rng, SeedableRng};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = v2x_sim::fuzzing::receive_path::ReceivePath::scenario(
        &std::fs::read_to_string(root.join("scenarios/quick.toml")).unwrap(),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    // As the fuzz target runs them: each on a clone of one path.
    let prototype = v2x_sim::fuzzing::receive_path::ReceivePath::new(&scenario);
    for _ in 0..40 {
        let len = rng.gen_range(0..2048);
        let data: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
        prototype.clone().run(&data);
    }
    // A long flood of made-up ids, then time: the pair state stays bounded.
    let mut flood = vec![4u8; 200];
    flood.extend_from_slice(&[2, 0x27, 0x10]);
    v2x_sim::fuzzing::receive_path::ReceivePath::new(&scenario).run(&flood);
    for entry in std::fs::read_dir(root.join("tests/data/fuzz")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("receive_path-") && name.ends_with(".bin") {
            v2x_sim::fuzzing::receive_path::ReceivePath::new(&scenario)
                .run(&std::fs::read(&path).unwrap());
        }
    }
}
