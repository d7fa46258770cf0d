//! The `verify_flood` attacker (signed SPDUs that each cost a verification
//! before refusal) against the receive queue, in process on virtual time
//! with the fixed cost model: with the fair queue the genuine RSU's and
//! UAV's frames keep being accepted and the car drives as without the
//! flood; with the old receiver (`security.receiver = "fifo"`) the same
//! flood takes them away.
//!
//! Scaled down from the audit's numbers so that the real verifications a
//! run does stay few: a verification modelled at 4 ms (the ego's half CPU
//! verifies 125 a second) against 900 flood frames a second, the audit's
//! ratio of flood to the ego's budget (36,000 a second against 5,000).

use std::path::PathBuf;

use dsh::Profile;
use v2x_scenario::Scenario;
use v2x_sim::{run_profile, ProfileRun};

const ATTACKER: u32 = 66;
const GENUINE: [u32; 2] = [1, 2];

fn run(sets: &[&str]) -> ProfileRun {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/attack.toml");
    let mut all: Vec<String> = vec![
        "security.verify_cost_us=4000".into(),
        "security.chain_cost_us=4000".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    let s = Scenario::load(&path, &all).unwrap();
    run_profile(&s, Profile::SingleSigmoid, false).unwrap()
}

fn flood(receiver: &str) -> ProfileRun {
    run(&[
        "attacker.0.kind=verify_flood",
        "attacker.0.rate_hz=900",
        &format!("security.receiver={receiver:?}"),
    ])
}

fn baseline() -> ProfileRun {
    run(&["attacker.0.kind=replay", "attacker.0.position_m=-100000"])
}

/// Genuine frames accepted at the ego (RSU and UAV together).
fn genuine_accepted(r: &ProfileRun) -> u64 {
    let m = &r.emulation.as_ref().unwrap().messages;
    GENUINE.iter().map(|id| m.senders[id].accepted).sum()
}

fn flood_at_ego(r: &ProfileRun) -> (u64, u64) {
    let m = &r.emulation.as_ref().unwrap().messages;
    let s = &m.senders[&ATTACKER];
    (s.accepted, s.received)
}

#[test]
fn the_fair_queue_keeps_the_genuine_senders_through_a_verification_flood() {
    let base = baseline();
    let fair = flood("fair");
    let fifo = flood("fifo");
    let (accepted, received) = flood_at_ego(&fair);
    assert_eq!(accepted, 0);
    assert!(received > 50_000, "the flood reached the car: {received}");
    let (b, f, o) = (
        genuine_accepted(&base),
        genuine_accepted(&fair),
        genuine_accepted(&fifo),
    );
    assert!(b > 1500, "{b}");
    // At least 90 % of what the car accepted without the flood.
    assert!(f * 10 >= b * 9, "fair: {f} of {b} genuine frames");
    // The old receiver loses most of them to the flood.
    assert!(o * 2 < b, "fifo: {o} of {b} genuine frames");
    let v = |r: &ProfileRun| r.result.metrics.speed_at_boq_mps.unwrap();
    assert!(
        (v(&fair) - v(&base)).abs() <= 0.2,
        "speed at the BOQ {} against {}",
        v(&fair),
        v(&base)
    );
    assert!(fair.result.activation.is_some(), "DSH activated");
    // The queue's memory stayed bounded by its limits.
    let q = fair
        .emulation
        .as_ref()
        .unwrap()
        .messages
        .verify_queue
        .unwrap();
    assert!(q.max_depth <= 1024, "{q:?}");
    assert!(q.dropped_full > 0 && q.from_known > 0, "{q:?}");
}
