//! Closed-loop runs of the DSH models on the MIL geometry (issue 3, item 4), built
//! directly so the crate's behaviour is pinned independently of the scenario files.

use dsh::{
    simulate, DriverParams, DshParams, IdealInfo, Profile, QueueTruth, SimConfig, SimResult,
    VehicleParams,
};

/// The paper's MIL run: 25 m/s, queue 1000 m ahead after 4200 m, 500 m long, 5 m/s.
fn mil(profile: Profile) -> SimConfig {
    SimConfig {
        profile,
        dsh: DshParams::default(),
        vehicle: VehicleParams::default(),
        driver: DriverParams::default(),
        speed_limit_mps: 25.0,
        start_m: 0.0,
        start_speed_mps: 25.0,
        queue: QueueTruth {
            back_m: 5200.0,
            front_m: 5700.0,
            speed_mps: 5.0,
            growth_mps: 0.0,
        },
        info: IdealInfo::default(),
        duration_s: 500.0,
        dt_s: 0.01,
        end_m: 6700.0,
    }
}

fn run_all() -> Vec<(Profile, SimResult)> {
    Profile::ALL
        .into_iter()
        .map(|p| (p, simulate(&mil(p))))
        .collect()
}

#[test]
fn mil_profiles_behave_as_the_paper_describes() {
    let runs = run_all();
    let get = |p: Profile| &runs.iter().find(|r| r.0 == p).unwrap().1.metrics;
    for p in [Profile::Step, Profile::StepSigmoid, Profile::SingleSigmoid] {
        let m = get(p);
        let v = m.speed_at_boq_mps.expect("reaches the BOQ");
        assert!((v - 5.0).abs() < 0.5, "{p}: {v} m/s at the BOQ");
        assert_eq!(m.activation_time_s, Some(168.0), "{p}");
        assert_eq!(m.activation_distance_m, Some(1000.0), "{p}");
        assert_eq!(m.hard_brake_events, 0, "{p}");
        assert!(m.travel_time_s.is_some(), "{p} finishes the section");
    }
    let jerk = |p| get(p).max_jerk_mps3;
    assert!(jerk(Profile::SingleSigmoid) < jerk(Profile::StepSigmoid));
    assert!(jerk(Profile::StepSigmoid) < jerk(Profile::Step));
    let none = get(Profile::None);
    assert!(none.activation_time_s.is_none());
    assert!(none.hard_brake_events >= 1);
    for p in [Profile::Step, Profile::StepSigmoid, Profile::SingleSigmoid] {
        assert!(none.max_decel_mps2 > get(p).max_decel_mps2, "{p}");
        assert!(none.max_jerk_mps3 > get(p).max_jerk_mps3, "{p}");
    }
}

#[test]
fn advisory_never_exceeds_the_limit_and_tracks_in_the_queue() {
    for (p, r) in run_all() {
        for s in &r.samples {
            assert!(s.v_ref_mps <= 25.0 + 1e-9, "{p} at {}", s.t_s);
            // The speed loop (zeta = 0.71) overshoots a 2 m/s step by about 4 %, the driver slightly more.
            assert!(s.v_mps <= 25.0 + 0.2, "{p} at {}: {}", s.t_s, s.v_mps);
            if s.d_m > 5210.0 && s.d_m < 5690.0 && p != Profile::None {
                assert!(
                    (s.v_mps - 5.0).abs() < 0.05,
                    "{p} in the queue at {}",
                    s.t_s
                );
            }
        }
    }
}

#[test]
fn runs_are_deterministic() {
    let a = simulate(&mil(Profile::StepSigmoid));
    let b = simulate(&mil(Profile::StepSigmoid));
    assert_eq!(a, b);
}

/// A queue growing at 2 m/s, with every report 5 s old on arrival.
fn stale_growing(profile: Profile, compensate: bool) -> SimConfig {
    let mut c = mil(profile);
    c.queue.growth_mps = 2.0;
    c.info.age_s = 5.0;
    c.info.validity_s = 10.0;
    c.dsh.delay_compensation = compensate;
    c
}

#[test]
fn delay_compensation_lowers_the_speed_excess_at_the_boq() {
    // The sigmoid profiles aim at v_q exactly at the BOQ, so a BOQ that is nearer than
    // believed makes them arrive too fast; compensation must remove most of that.
    for p in [Profile::SingleSigmoid, Profile::StepSigmoid] {
        let with = simulate(&stale_growing(p, true)).metrics;
        let without = simulate(&stale_growing(p, false)).metrics;
        let e_with = with.speed_excess_at_boq_mps.unwrap();
        let e_without = without.speed_excess_at_boq_mps.unwrap();
        assert!(
            e_with < e_without,
            "{p}: excess {e_with} with compensation, {e_without} without"
        );
        assert!(
            e_without > 0.5,
            "{p}: uncompensated excess only {e_without}"
        );
        assert!(e_with < 0.5, "{p}: compensated excess {e_with}");
    }
    // Step reaches v_q a whole segment before the BOQ: stale information costs it nothing
    // here, and compensation must not make it worse.
    let with = simulate(&stale_growing(Profile::Step, true)).metrics;
    assert!(with.speed_excess_at_boq_mps.unwrap() < 0.1);
}

#[test]
fn expired_information_falls_back_to_the_driver() {
    // Reports that are already 3 s old with a 2 s validity are never usable.
    let mut c = mil(Profile::SingleSigmoid);
    c.info.age_s = 3.0;
    let r = simulate(&c);
    assert!(r.activation.is_none());
    assert!(r.metrics.hard_brake_events >= 1);
}
