//! The exchanges of the checked-in capture (`tests/data/traci_capture.hex`):
//! made by `cargo run -p v2x-traci --example capture`, replayed byte for byte
//! by `tests/framing.rs`.

use v2x_traci::constants::*;
use v2x_traci::network::Freeway;
use v2x_traci::sumo::VEHICLE_VARS;
use v2x_traci::Request;

/// A 500 m, 2-lane freeway at 25 m/s, one vehicle a second, a 1 s step, a
/// loop at 100 m: the capture's SUMO run.
pub fn freeway() -> Freeway {
    Freeway {
        from_m: 0.0,
        to_m: 500.0,
        lanes: 2,
        speed_mps: 25.0,
        demand_veh_per_h: 3600.0,
        bottleneck: None,
        loops_m: vec![100.0],
        dt_s: 1.0,
        divisor: 1,
        end_s: 60.0,
        seed: 42,
        warmup_s: 0.0,
        ego: None,
    }
}

/// The messages sent, in order (after `SumoTraffic::start`'s own
/// getVersion and simulation subscription, which are not recorded).
pub fn script() -> Vec<Vec<Request>> {
    vec![
        vec![Request::GetVersion],
        vec![Request::SimStep { target_s: 0.0 }],
        vec![Request::SimStep { target_s: 0.0 }],
        vec![Request::subscribe_vehicle("f.0", &VEHICLE_VARS)],
        vec![Request::SimStep { target_s: 0.0 }],
        vec![Request::SimStep { target_s: 0.0 }],
        vec![Request::SimStep { target_s: 0.0 }],
        vec![
            Request::induction_loop("loop_0_0", LAST_STEP_VEHICLE_NUMBER),
            Request::induction_loop("loop_0_0", LAST_STEP_MEAN_SPEED),
        ],
        vec![
            Request::set_speed("f.0", 10.0),
            Request::slow_down("f.0", 5.0, 2.0),
            Request::set_lane_max_speed("e0_1", 20.0),
            Request::set_lane_disallowed("e0_1", &["passenger"]),
        ],
        vec![Request::set_speed("nobody", 1.0)],
        vec![Request::SimStep { target_s: 8.0 }],
        vec![Request::Close],
    ]
}
