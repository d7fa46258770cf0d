//! The ego agent driven by a traffic simulation (`ego.engine = "sumo"`,
//! issue 18), sans IO: no BSMs before it is on the road, then its BSMs at
//! the simulation's position; the planner on the state handed in, through
//! a QueueWarning heard via the real codec; speed commands for the
//! simulation on the approach; the end of the run at the section's end,
//! with the travel time from its departure.

mod common;

use std::time::Duration;

use common::{scenario, warning};
use dsh::{Profile, SpeedCommand, VehicleState};
use obu_agent::{ObuNode, ObuParams, EGO_ID};
use v2x_node::{Instant, Node, RxInfo};

#[test]
fn a_driven_ego_plans_on_the_state_it_is_given() {
    let mut sc = scenario();
    sc.run.dt_s = 0.1;
    let epoch = Instant::from_millis(sc.run.start_unix_ms);
    let at = |ms: u64| epoch + Duration::from_millis(ms);
    let mut ego = ObuNode::new(ObuParams {
        driven: true,
        ..ObuParams::from_scenario(&sc, Profile::SingleSigmoid, EGO_ID, epoch)
    });
    // Not on the road yet: BSM timers pass without a BSM, and steps
    // without a state record nothing.
    assert_eq!(ego.poll_timeout(), Some(epoch));
    ego.handle_timeout(epoch);
    assert!(ego.poll_transmit(epoch).is_none());
    assert_eq!(ego.poll_timeout(), Some(at(100)));
    assert_eq!(ego.drive(at(100), None, None), None);
    assert!(ego.samples().is_empty() && !ego.is_done());

    // On the road from 0.2 s: 20 m/s toward a queue 700 m on (quick.toml),
    // which its truth (the simulation's queue) and an RSU both report.
    let truth = dsh::QueueTruth {
        back_m: 700.0,
        front_m: 800.0,
        speed_mps: 5.0,
        growth_mps: 0.0,
    };
    let mut commands = Vec::new();
    let mut d = 0.0;
    let mut v = 20.0;
    let mut ms = 200;
    let mut msg_cnt = 0u8;
    while d < 560.0 {
        let now = at(ms);
        msg_cnt = (msg_cnt + 1) % 128;
        let tx = warning(&sc, 1, msg_cnt, now, 700.0);
        ego.handle_receive(now, &RxInfo::new(&tx.meta, now, None), &tx.wsm);
        let st = VehicleState {
            d_m: d,
            v_mps: v,
            a_mps2: 0.0,
        };
        if let Some(c) = ego.drive(now, Some(st), Some(&truth)) {
            commands.push((d, c));
            if let SpeedCommand::Set(x) = c {
                v = x;
            }
        }
        d += v * 0.1;
        ms += 100;
    }
    let stats = ego.message_stats();
    assert!(stats.accepted > 100, "{stats:?}");
    // Activation 500 m before the BOQ, then falling advisories, followed.
    let (d_first, _) = commands.first().copied().expect("advisories");
    assert!(
        (195.0..=205.0).contains(&d_first),
        "first command at {d_first} m"
    );
    let speeds: Vec<f64> = commands
        .iter()
        .filter_map(|c| match c.1 {
            SpeedCommand::Set(v) => Some(v),
            SpeedCommand::Release => None,
        })
        .collect();
    assert!(
        speeds.len() > 10 && speeds.windows(2).all(|w| w[1] <= w[0]),
        "{speeds:?}"
    );
    assert!(*speeds.last().unwrap() < 15.0);
    let (follow, departed) = ego.driven_stats().unwrap();
    assert_eq!(departed, Some(0.1));
    assert_eq!(follow.commands, commands.len() as u64);
    assert_eq!(follow.over_advisory_steps, 0);
    let samples = ego.samples();
    assert_eq!(samples[0].t_s, 0.2);
    assert_eq!(samples[0].d_m, 0.0);
    let last_d = samples.last().unwrap().d_m;

    // Its BSMs now go out, from where the simulation put it.
    let now = at(ms);
    let due = ego.poll_timeout().unwrap();
    ego.handle_timeout(due.max(now));
    let bsm = ego.poll_transmit(now).expect("a BSM once on the road");
    let p = sc.road.position_at(last_d);
    assert!(
        bsm.meta
            .position
            .distance_m(&v2x_node::GeoPos::new(p.lat, p.lon))
            < 0.01
    );

    // Past the section's end: done, the travel time from the departure.
    let end = sc.run.end_m.unwrap_or(sc.queue.front_m + 1000.0);
    let st = VehicleState {
        d_m: end + 1.0,
        v_mps: 20.0,
        a_mps2: 0.0,
    };
    ego.drive(at(100_000), Some(st), None);
    assert!(ego.is_done());
    assert_eq!(ego.poll_timeout(), None);
    let (metrics, activation, _) = ego.finish();
    assert!(activation.is_some());
    assert!(
        (metrics.travel_time_s.unwrap() - 99.9).abs() < 1e-9,
        "{metrics:?}"
    );
    assert_eq!(
        metrics.speed_at_boq_mps, None,
        "never reached the queue's back"
    );
}
