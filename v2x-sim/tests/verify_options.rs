//! The verifying nodes' options, in process:
//! - `security.verify = "on_demand"` (J2945/1's verify-on-demand): the
//!   ego's agent takes the background cars' signed BSMs unverified (it only
//!   counts the cars around it with them) and verifies everything it acts
//!   on, so it verifies a fraction of what it did, drives the same, and
//!   still refuses every forged queue warning;
//! - `security.p2pcd = true`: a node that hears digest-signed SPDUs of a
//!   certificate it never saw asks for it and gets it in the signer's next
//!   SPDU, instead of waiting up to a second for the signer's next
//!   certificate-signed one.

use std::path::PathBuf;

use dsh::Profile;
use v2x_scenario::Scenario;
use v2x_sim::{run_profile, ProfileRun};

fn run(scenario: &str, sets: &[&str]) -> ProfileRun {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(scenario);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = Scenario::load(&path, &sets).unwrap();
    run_profile(&s, Profile::SingleSigmoid, false).unwrap()
}

fn ego_counts(r: &ProfileRun) -> (u64, u64, u64) {
    let m = &r.emulation.as_ref().unwrap().messages;
    let verify = m.verify.unwrap();
    let queue = m.verify_queue.unwrap();
    (verify.verified, verify.refused, queue.not_verified)
}

#[test]
fn on_demand_verifies_what_the_agent_acts_on_and_drives_the_same() {
    // 20 cars between 570 and 600 m, within range of the ego all along.
    let cars = ["traffic.vehicles=20", "traffic.start_m=600"];
    let all = run("scale.toml", &cars);
    let mut sets = cars.to_vec();
    sets.push("security.verify=on_demand");
    let lazy = run("scale.toml", &sets);
    let (all_verified, _, all_unverified) = ego_counts(&all);
    let (lazy_verified, lazy_refused, lazy_unverified) = ego_counts(&lazy);
    assert_eq!(all_unverified, 0);
    // 20 cars at 10 Hz for the run: thousands of BSMs the agent no longer
    // verifies.
    assert!(lazy_unverified > 2_000, "{lazy_unverified} BSMs unverified");
    assert!(
        lazy_verified * 5 < all_verified,
        "verified {lazy_verified} on demand against {all_verified}"
    );
    assert_eq!(lazy_refused, 0);
    // The RSU's queue warnings, all verified, moved the car as before.
    let (a, b) = (&all.result.metrics, &lazy.result.metrics);
    assert_eq!(a.activation_time_s, b.activation_time_s);
    assert_eq!(a.speed_at_boq_mps, b.speed_at_boq_mps);
    assert!(a.activation_time_s.is_some());
}

#[test]
fn on_demand_still_refuses_forged_queue_warnings() {
    let r = run(
        "attack.toml",
        &["attacker.0.kind=forge", "security.verify=on_demand"],
    );
    let m = &r.emulation.as_ref().unwrap().messages;
    let attacker = &m.senders[&66];
    assert!(attacker.received > 100, "{attacker:?}");
    assert_eq!(attacker.accepted, 0, "{attacker:?}");
}

fn not_found(m: &serde_json::Value) -> u64 {
    m["dropped"]["signer_certificate_not_found"]
        .as_u64()
        .unwrap_or(0)
}

#[test]
fn p2pcd_gets_an_unknown_signers_certificate_in_its_next_frame() {
    let off = run("quick.toml", &[]);
    let on = run("quick.toml", &["security.p2pcd=true"]);
    let metrics = |r: &ProfileRun| serde_json::to_value(r.report()).unwrap();
    let (off, on_m) = (metrics(&off), metrics(&on));
    // The UAV comes into the ego's range between two of its
    // certificate-signed frames (and the ego into the UAV's): without
    // P2PCD each drops the other's digest-signed frames until the next.
    let ego_off = not_found(&off["messages"]);
    let ego_on = not_found(&on_m["messages"]);
    assert!(ego_off >= 4, "{ego_off} refused without P2PCD");
    assert!(
        ego_on * 2 <= ego_off,
        "{ego_on} with P2PCD, {ego_off} without"
    );
    let queue = &on_m["messages"]["verify_queue"];
    assert!(queue["p2pcd_requested"].as_u64().unwrap() >= 1, "{queue}");
    assert!(queue["p2pcd_answered"].as_u64().unwrap() >= 1, "{queue}");
    let senders = |m: &serde_json::Value| -> u64 {
        m["senders"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| not_found(&s["stats"]))
            .sum()
    };
    assert!(
        senders(&on_m) < senders(&off),
        "{} {}",
        senders(&on_m),
        senders(&off)
    );
    assert!(
        on_m["messages"]["accepted"].as_u64() > off["messages"]["accepted"].as_u64(),
        "more of the genuine frames accepted"
    );
    let (a, b) = (&off["activation_time_s"], &on_m["activation_time_s"]);
    assert_eq!(a, b);
}
