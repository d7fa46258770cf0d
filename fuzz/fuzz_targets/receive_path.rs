//! The stateful receive path: sequences of datagrams, made-up sender ids,
//! skewed headers, bit-flipped genuine frames and time steps into the UDP
//! receiver (link check, radio model, delivery queue) and the ego agent; the
//! state bounds and the accounting hold after every step. The body is
//! [`v2x_sim::fuzzing::receive_path::ReceivePath`], shared with
//! `v2x-sim/tests/fuzz_regressions.rs`.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use v2x_scenario::Scenario;
use v2x_sim::fuzzing::receive_path::ReceivePath;

fn scenario() -> &'static Scenario {
    static SCENARIO: OnceLock<Scenario> = OnceLock::new();
    SCENARIO.get_or_init(|| ReceivePath::scenario(include_str!("../../scenarios/quick.toml")))
}

/// The path 20 s in, built once; each input runs on a fresh clone of it
/// (the same state `ReceivePath::new` gives, without replaying the set-up).
fn prototype() -> &'static ReceivePath {
    static PATH: OnceLock<ReceivePath> = OnceLock::new();
    PATH.get_or_init(|| ReceivePath::new(scenario()))
}

fuzz_target!(|data: &[u8]| {
    prototype().clone().run(data);
});
