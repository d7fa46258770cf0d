//! A DSH-equipped background car (issue 18, `traffic.dsh_share`): from a
//! QueueWarning it hears, through the real codec, it plans as the ego does
//! and asks the simulation that drives it for an advisory speed; when the
//! information expires it hands control back; stale reports are refused.

mod common;

use std::time::Duration;

use common::{scenario, warning};
use dsh::Profile;
use obu_agent::background::{BackgroundVehicle, Heard, SpeedCommand};
use v2x_node::{Instant, NodeId, RxInfo, Transmit};
use v2x_scenario::Traffic;

fn hear(car: &mut BackgroundVehicle, now: Instant, tx: &Transmit) {
    let heard = Heard::of(&tx.wsm);
    assert!(matches!(heard, Heard::Queue(_)), "{heard:?}");
    car.handle_heard(now, &RxInfo::new(&tx.meta, now, None), &heard);
}

#[test]
fn a_dsh_car_follows_the_advisory_and_hands_back_when_it_expires() {
    let sc = scenario();
    let epoch = Instant::from_millis(sc.run.start_unix_ms);
    let at = |ms: u64| epoch + Duration::from_millis(ms);
    let traffic = Traffic::default();
    let d0 = 150.0;
    let car = |dsh: bool| {
        let c = BackgroundVehicle::driven(&sc, &traffic, NodeId(1000), 0, epoch, d0, 20.0, 0.0);
        if dsh {
            c.with_dsh(Profile::SingleSigmoid, sc.dsh.params())
        } else {
            c
        }
    };
    let (mut equipped, mut plain) = (car(true), car(false));
    assert!(equipped.has_dsh() && !plain.has_dsh());

    // Driven at what it asks for, the reports coming every 100 ms for 5 s.
    // quick.toml: 20 m/s limit, DSH activates 500 m before the BOQ.
    let (mut d, mut v) = (150.0, 20.0);
    let mut advised = Vec::new();
    for i in 0..50u64 {
        let now = at(100 * i);
        let tx = warning(&sc, 1, (i % 128) as u8, now, 700.0);
        hear(&mut equipped, now + Duration::from_millis(3), &tx);
        hear(&mut plain, now + Duration::from_millis(3), &tx);
        equipped.set_state(now, d, v, 0.0);
        plain.set_state(now, d, v, 0.0);
        assert_eq!(
            plain.dsh_command(now),
            None,
            "a car without DSH asks nothing"
        );
        match equipped.dsh_command(now) {
            Some(SpeedCommand::Set(s)) => {
                advised.push(s);
                v = s;
            }
            Some(SpeedCommand::Release) => panic!("released at {i} with fresh reports"),
            None => {}
        }
        d += v * 0.1;
    }
    // It activated 500 m before the BOQ (after 2.5 s) and slowed along
    // the profile: every new advisory below the one before, all between
    // the queue speed and the speed limit.
    assert!(advised.len() >= 3, "{advised:?} {:?}", equipped.stats().dsh);
    assert!(advised.windows(2).all(|w| w[1] < w[0]), "{advised:?}");
    assert!(
        advised.iter().all(|s| (5.0..=20.0).contains(s)),
        "{advised:?}"
    );
    let stats = equipped.stats().dsh.expect("DSH stats");
    assert_eq!(
        (
            stats.cars,
            stats.activated,
            stats.reports,
            stats.refused.total()
        ),
        (1, 1, 50, 0)
    );
    assert_eq!(stats.follow.commands, advised.len() as u64);
    assert!(plain.stats().dsh.is_none());

    // No more reports: once the last expires (2 s), control goes back to
    // the simulation's driver model, once, and nothing more is asked.
    let mut released = None;
    for i in 50..90u64 {
        let now = at(100 * i);
        equipped.set_state(now, d, v, 0.0);
        match equipped.dsh_command(now) {
            // The plan still holds while the last report is valid.
            Some(SpeedCommand::Set(s)) if released.is_none() => v = s,
            Some(SpeedCommand::Release) if released.is_none() => released = Some(i),
            None => {}
            other => panic!("{other:?} at {i}, after the release at {released:?}"),
        }
        d += v * 0.1;
    }
    let released = released.expect("control handed back");
    // The last report was generated at 4.9 s, valid 2 s.
    assert!((69..=70).contains(&released), "released at step {released}");

    // A report heard 3 s after its generation (valid 2 s) is refused.
    let old = warning(&sc, 1, 99, at(9_000), 700.0);
    hear(&mut equipped, at(12_000), &old);
    let refused = equipped.stats().dsh.unwrap().refused;
    assert_eq!(refused.total(), 1);
    assert_eq!(refused.by_name("stale"), 1, "{refused:?}");
}
