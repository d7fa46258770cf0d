//! Temporal consistency: one corrupted or forged QueueWarning must not move
//! the car's plan; a change is taken when an independent sender confirms it
//! or its own sender keeps saying it for a second, not when it is repeated.

mod common;

use common::{scenario, warning};
use dsh::Profile;
use obu_agent::{ObuNode, ObuParams, EGO_ID};
use v2x_node::{Instant, Node, RxInfo, Transmit};

/// The ego's agent of `sc`, and its scenario time zero.
fn agent(sc: &v2x_scenario::Scenario) -> (ObuNode, Instant) {
    let epoch = Instant::from_millis(sc.run.start_unix_ms);
    let params = ObuParams::from_scenario(sc, Profile::SingleSigmoid, EGO_ID, epoch);
    (ObuNode::new(params), epoch)
}

/// Delivers `tx` to `obu` at `now`, as the link would.
fn deliver(obu: &mut ObuNode, now: Instant, tx: &Transmit) {
    obu.handle_receive(now, &RxInfo::new(&tx.meta, now, None), &tx.wsm);
}

#[test]
fn a_lone_jump_is_held_and_a_repeated_one_taken() {
    let sc = scenario();
    let (mut obu, epoch) = agent(&sc);
    let at = |ms: u64| epoch + std::time::Duration::from_millis(ms);
    deliver(&mut obu, at(100), &warning(&sc, 1, 1, at(97), 700.0));
    deliver(&mut obu, at(200), &warning(&sc, 1, 2, at(197), 700.0));
    // One frame 300 m off: held.
    deliver(&mut obu, at(300), &warning(&sc, 1, 3, at(297), 400.0));
    // A new sender contradicting what is known: held too.
    deliver(&mut obu, at(310), &warning(&sc, 7, 1, at(307), 450.0));
    // The genuine sender goes on as before: taken.
    deliver(&mut obu, at(400), &warning(&sc, 1, 4, at(397), 701.0));
    let s = obu.message_stats();
    assert_eq!(s.accepted, 3, "{}", s.summary());
    assert_eq!(
        s.dropped.by_name("implausible_unconfirmed"),
        2,
        "{}",
        s.summary()
    );
    // A move the sender merely repeats is still held...
    deliver(&mut obu, at(500), &warning(&sc, 1, 5, at(497), 650.0));
    deliver(&mut obu, at(600), &warning(&sc, 1, 6, at(597), 651.0));
    let s = obu.message_stats();
    assert_eq!(s.accepted, 3, "{}", s.summary());
    // ... until it has said so for a second (a consistent history).
    for (cnt, ms) in (7..).zip((700..=1400).step_by(100)) {
        let tx = warning(&sc, 1, cnt, at(ms + 97), 650.0);
        deliver(&mut obu, at(ms + 100), &tx);
    }
    let s = obu.message_stats();
    assert_eq!(s.accepted, 4, "{}", s.summary());
    assert_eq!(
        s.dropped.by_name("implausible_unconfirmed"),
        2 + 9,
        "{}",
        s.summary()
    );
}

#[test]
fn an_independent_sender_confirms_at_once() {
    let sc = scenario();
    let (mut obu, epoch) = agent(&sc);
    let at = |ms: u64| epoch + std::time::Duration::from_millis(ms);
    deliver(&mut obu, at(100), &warning(&sc, 1, 1, at(97), 700.0));
    // Sender 1 moves the BOQ 100 m: held.
    deliver(&mut obu, at(200), &warning(&sc, 1, 2, at(197), 600.0));
    assert_eq!(obu.message_stats().accepted, 1);
    // Sender 2, never heard before, says the same: it confirms 1's report.
    deliver(&mut obu, at(210), &warning(&sc, 2, 1, at(207), 605.0));
    deliver(&mut obu, at(300), &warning(&sc, 1, 3, at(297), 601.0));
    let s = obu.message_stats();
    assert_eq!(s.accepted, 3, "{}", s.summary());
    assert_eq!(s.dropped.by_name("implausible_unconfirmed"), 1);
}
