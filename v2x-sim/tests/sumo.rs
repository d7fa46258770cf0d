//! SUMO's vehicles as the world's background cars (issue 18), against the
//! real sumo (Debian's 1.15; .ci/run installs it): the connected share
//! broadcasts BSMs that reach the RSU and the ego through the link, the run
//! is deterministic per seed, and scenarios/sumo.toml runs.

mod common;

use common::{require_sumo, sumo_scenario as scenario};
use dsh::Profile;
use v2x_sim::world::World;

#[test]
fn sumo_vehicles_broadcast_bsms_through_the_link() {
    require_sumo();
    let run = |sets: &[&str]| {
        let sc = scenario(sets);
        let started = std::time::Instant::now();
        let mut world = World::new(&sc, Profile::SingleSigmoid, false).unwrap();
        world.run().unwrap();
        let e = world.finish();
        println!(
            "{sets:?}: {:.1} s, {:?}, {:?}",
            started.elapsed().as_secs_f64(),
            e.sumo,
            e.traffic
        );
        e
    };
    let short = ["run.duration_s=40", "run.end_m=1000"];
    let a = run(&short);
    let sumo = a.sumo.clone().unwrap();
    assert_eq!(sumo.version, "SUMO 1.15.0");
    assert!(sumo.vehicles > 20, "{sumo:?}");
    // 20 % connected, exactly (floor((n + 1) p) > floor(n p)).
    assert_eq!(
        sumo.connected,
        (sumo.vehicles as f64 * 0.2).floor() as u64,
        "{sumo:?}"
    );
    let traffic = a.traffic.clone().unwrap();
    assert!(traffic.bsm_sent > 100, "{traffic:?}");
    // The RSU heard SUMO's BSMs.
    let heard = &a.senders[0].stats.bsms_heard;
    let from_sumo: u64 = heard
        .iter()
        .filter(|(id, _)| **id >= 1000)
        .map(|(_, n)| n)
        .sum();
    assert!(from_sumo > 100, "{heard:?}");
    // The first connected vehicles (node ids from id_base = 1000 up) have
    // come within the RSU's 1000 m by 40 s; the later ones not yet.
    assert!(heard.contains_key(&1000), "{heard:?}");
    assert!(
        heard.keys().filter(|id| **id >= 1000).count() >= 3,
        "{heard:?}"
    );
    // Deterministic per seed: the same run again gives the same counts and trajectory.
    let b = run(&short);
    assert_eq!(a.sumo, b.sumo);
    assert_eq!(a.traffic, b.traffic);
    assert_eq!(a.medium, b.medium);
    assert_eq!(a.samples.len(), b.samples.len());
    // Nobody connected: no BSMs from SUMO's vehicles.
    let none = run(&[
        "run.duration_s=20",
        "run.end_m=500",
        "traffic.penetration=0",
    ]);
    assert_eq!(none.sumo.unwrap().connected, 0);
    assert_eq!(none.traffic.unwrap().bsm_sent, 0);
}
