//! The RSU's queue detection from the BSMs it hears, and `metrics.json`'s
//! `traffic` section (issue 18), against the real sumo (Debian's 1.15;
//! .ci/run installs it) on scenarios/sumo.toml's 3-to-1 lane drop at
//! 1800 m with 4500 veh/h.

mod common;

use common::{require_sumo, sumo_scenario as scenario};
use dsh::Profile;
use v2x_scenario::Scenario;
use v2x_sim::run_profile;
use v2x_sim::traffic::TrafficReport;

/// 120 s of sumo.toml with the RSU detecting, unsecured and with a 600 m
/// radio range (for speed: every connected car hears every other in range,
/// so the cost grows with the square of the connected count; the RSU at
/// 1500 m still covers 900..2100 m, the queue upstream of the 1800 m drop);
/// the ego starts far upstream so that the run lasts its whole duration.
fn detecting(penetration: f64) -> (TrafficReport, rsu_emulator::SenderStats, serde_json::Value) {
    detecting_with(penetration, &["rsu.0.detection=[\"bsm\"]"])
}

/// [`detecting`] with other `--set`s for the detection.
fn detecting_with(
    penetration: f64,
    detection: &[&str],
) -> (TrafficReport, rsu_emulator::SenderStats, serde_json::Value) {
    let mut sets: Vec<String> = [
        "security.mode=\"unsecured\"".to_string(),
        format!("traffic.penetration={penetration}"),
        "link.range_m=600".to_string(),
        "run.duration_s=120".to_string(),
        "ego.start_m=-2000".to_string(),
    ]
    .to_vec();
    sets.extend(detection.iter().map(|s| s.to_string()));
    let sc = scenario(&sets);
    let started = std::time::Instant::now();
    let run = run_profile(&sc, Profile::SingleSigmoid, false).unwrap();
    let report = run.report();
    let traffic = report
        .traffic
        .clone()
        .expect("a SUMO run has a traffic section");
    println!(
        "penetration {penetration}: {:.1} s wall\n{}",
        started.elapsed().as_secs_f64(),
        serde_json::to_string_pretty(&traffic).unwrap()
    );
    let senders = report.senders.clone().unwrap();
    (
        traffic,
        senders[0].stats.clone(),
        report.to_value().unwrap(),
    )
}

// Every connected car hears every other: 8-10 minutes in a debug build, so
// `.ci/run` runs it in release (`cargo test --release -p v2x-sim --test
// sumo_detection -- --ignored`), not `cargo test --workspace`.
#[test]
#[ignore = "run in release by .ci/run: 8-10 min in a debug build"]
fn rsu_detects_sumo_queue_from_bsms() {
    require_sumo();
    let (full, rsu, _) = detecting(1.0);
    // With every vehicle connected the RSU sees what SUMO's truth sees, one
    // BSM interval and one detection (0.1 s each) late: the median error is
    // within one queued vehicle's length and gap (about 7.5 m) plus 0.2 s at
    // the threshold speed (2 m), so below 10 m.
    assert!(full.boq_error_samples > 50, "{full:?}");
    let p50_full = full.boq_error_m_p50.unwrap();
    assert!(p50_full < 10.0, "{full:?}");
    assert!(full.boq_error_m_p95.unwrap() >= p50_full);
    // It reports only while it detects a queue (none forms for the first
    // minute): far fewer QueueWarnings than its 100 ms slots, but some.
    assert!(rsu.queue_warnings_sent > 50, "{rsu:?}");
    assert!(rsu.queue_warnings_sent < 600, "{rsu:?}");
    // A fifth connected: the RSU misses more and is further off.
    let (low, low_rsu, low_json) = detecting(0.2);
    println!("{low_rsu:?}");
    assert!(low_rsu.queue_warnings_sent < rsu.queue_warnings_sent);
    assert!(low.boq_missed_steps > full.boq_missed_steps, "{low:?}");
    assert!(
        low.boq_error_m_p50.is_none_or(|p| p > p50_full),
        "{low:?} vs {full:?}"
    );
    // The traffic's figures do not depend on who is connected: SUMO's vehicles
    // are the same.
    assert_eq!(low.throughput_veh_per_h, full.throughput_veh_per_h);
    assert_eq!(low.fuel_l, full.fuel_l);
    // Plausible: the one lane after the drop passes less than the 4500 veh/h
    // demand; the vehicles that completed the road took longer than at the
    // speed limit; the queue reached 500 m upstream of the drop.
    let q = full.throughput_veh_per_h.unwrap();
    assert!(q > 1000.0 && q < 4500.0, "{full:?}");
    assert!(full.bottleneck_passed > 10, "{full:?}");
    assert!(full.completed > 0, "{full:?}");
    assert!(
        full.travel_time_s_mean.unwrap() > full.free_flow_travel_time_s,
        "{full:?}"
    );
    assert!(full.travel_time_s_std.unwrap() > 0.0);
    assert!(full.upstream_speed_std_mps.unwrap() > 0.0);
    assert!(full.hard_brake_events > 0 && full.fuel_l > 1.0, "{full:?}");
    assert_eq!(full.boq_reference_m, 1300.0);
    assert!(
        full.boq_reached_reference_s.is_some_and(|t| t > 60.0),
        "{full:?}"
    );
    // Deterministic per seed: the same run gives the same metrics.json.
    let (_, _, again) = detecting(0.2);
    assert_eq!(low_json, again);
}

/// Loops every 100 m from 1000 to 1700 m (one per lane), no connected
/// vehicle: the RSU's back of queue is the most upstream of two or more
/// neighbouring loop sites that read queued (covered 40 % of the last 2 s,
/// or their vehicles left below 10 m/s), so it is off by about the loops'
/// spacing; with a fifth of the vehicles connected as well it scores more
/// steps than either source alone.
#[test]
#[ignore = "run in release by .ci/run with the test above"]
fn rsu_detects_sumo_queue_from_induction_loops() {
    require_sumo();
    let loops = "traffic.loops_m=[1000.0, 1100.0, 1200.0, 1300.0, 1400.0, 1500.0, 1600.0, 1700.0]";
    let (t, rsu, _) = detecting_with(0.0, &["rsu.0.detection=[\"loops\"]", loops]);
    println!("{rsu:?}");
    // No connected vehicle: the RSU hears only the ego (id 100).
    assert!(rsu.bsms_heard.keys().all(|&id| id < 1000), "{rsu:?}");
    assert!(t.boq_error_samples > 50, "{t:?}");
    let p50 = t.boq_error_m_p50.unwrap();
    assert!(p50 < 100.0, "{t:?}");
    assert!(rsu.queue_warnings_sent > 50, "{rsu:?}");
    // The same traffic as with BSMs (the loops change nothing in SUMO).
    let (bsm, _, _) = detecting(0.2);
    assert_eq!(t.throughput_veh_per_h, bsm.throughput_veh_per_h);
    // Loops and a fifth of the vehicles' BSMs together score more steps
    // than the loops alone, and miss fewer than either.
    let (both, _, _) = detecting_with(0.2, &["rsu.0.detection=[\"bsm\", \"loops\"]", loops]);
    assert!(
        both.boq_error_samples > t.boq_error_samples,
        "{both:?} vs {t:?}"
    );
    assert!(both.boq_missed_steps < t.boq_missed_steps.min(bsm.boq_missed_steps));
}

/// The paper's scenarios have no SUMO traffic: their metrics.json has no
/// `traffic` key (byte-identical to before).
#[test]
fn scripted_scenarios_have_no_traffic_section() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/quick.toml");
    let sc = Scenario::load(std::path::Path::new(path), &[]).unwrap();
    let run = run_profile(&sc, Profile::SingleSigmoid, false).unwrap();
    let json = run.report().to_json_pretty().unwrap();
    assert!(!json.contains("\"traffic\""), "{json}");
    assert!(json.contains("\"messages\""));
}

/// A UAV with a camera (`[uav] detection = "camera"`, 100 m up, 84°: 180 m
/// of road) and no connected vehicle: it sees every vehicle in its
/// footprint with 1 m and 0.5 m/s of error and detects the back of the
/// queue there. Started over 1300 m, where the queue (below 10 m/s) first
/// appears about 100 s in, upstream of the 1800 m drop, it flies (15 m/s)
/// to hover over the back it detects, and so keeps it in view as the queue
/// grows upstream, and back to its station when it sees none; one that
/// cannot fly loses it.
#[test]
#[ignore = "run in release by .ci/run with the tests above"]
fn uav_camera_follows_the_back_of_sumo_queue() {
    require_sumo();
    let run = |speed: f64| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/sumo.toml");
        let text = std::fs::read_to_string(path).unwrap()
            + "\n[uav]\nid = 2\nstart_m = 1300.0\ndetection = \"camera\"\n";
        let sets: Vec<String> = [
            "security.mode=\"unsecured\"".to_string(),
            "traffic.penetration=0".to_string(),
            "run.duration_s=180".to_string(),
            "ego.start_m=-3000".to_string(),
            format!("uav.speed_mps={speed}"),
        ]
        .to_vec();
        let sc = Scenario::from_toml_str(&text, &sets).unwrap();
        let report = run_profile(&sc, Profile::SingleSigmoid, false)
            .unwrap()
            .report();
        let traffic = report.traffic.clone().unwrap();
        let senders = report.senders.clone().unwrap();
        let uav = senders.into_iter().find(|s| s.id == 2).unwrap();
        println!(
            "UAV at {speed} m/s: {}\n{uav:?}",
            serde_json::to_string_pretty(&traffic).unwrap()
        );
        (traffic, uav)
    };
    let (traffic, sender) = run(15.0);
    let uav = traffic
        .uav_detection
        .clone()
        .expect("the UAV's camera is scored");
    assert_eq!(uav.uav, 2);
    assert!((uav.footprint_m - 180.1).abs() < 0.1, "{uav:?}");
    assert!(uav.boq_error_samples > 300, "{uav:?}");
    // It misses the queues that form out of its view (downstream, near
    // the drop) until they grow into it: fewer steps than it scores.
    assert!(uav.boq_missed_steps < uav.boq_error_samples, "{uav:?}");
    let p50 = uav.boq_error_m_p50.unwrap();
    assert!(p50 < 50.0, "{uav:?}");
    assert!(uav.boq_error_m_p95.unwrap() >= p50);
    // SUMO's queue reached its station.
    assert!(traffic.boq_reached_reference_s.is_some(), "{traffic:?}");
    // One QueueWarning per 100 ms while it detects a queue.
    assert!(sender.stats.queue_warnings_sent >= uav.boq_error_samples / 2);
    // The RSU is scripted here: no RSU detection is scored.
    assert_eq!(traffic.detecting_rsu, None);
    // Hovering where it started, it loses the queue once it has grown out
    // of view: fewer steps scored, more missed.
    let (still, _) = run(0.0);
    let still = still.uav_detection.unwrap();
    assert!(
        still.boq_error_samples < uav.boq_error_samples
            && still.boq_missed_steps > uav.boq_missed_steps,
        "{still:?} vs {uav:?}"
    );
}

/// `traffic.dsh_share`: half of SUMO's vehicles connected, all of those
/// running DSH on the RSU's QueueWarnings (detected from their BSMs) and
/// following its advisory through TraCI's setSpeed, against the same run
/// without DSH.
#[test]
#[ignore = "run in release by .ci/run with the tests above"]
fn dsh_equipped_sumo_vehicles_follow_the_advisory() {
    require_sumo();
    let detect = "rsu.0.detection=[\"bsm\"]";
    let (plain, _, plain_json) = detecting_with(0.5, &[detect]);
    let (dsh, _, json) = detecting_with(0.5, &[detect, "traffic.dsh_share=1"]);
    assert!(plain_json["background"].get("dsh").is_none());
    let stats = &json["background"]["dsh"];
    println!("DSH vehicles: {stats:#}");
    let n = |k: &str| {
        stats[k]
            .as_u64()
            .unwrap_or_else(|| panic!("{k}: {stats:#}"))
    };
    // Every connected vehicle runs DSH; those that came within the
    // activation range of the queue while it was reported activated, and
    // SUMO was told their advisories (and later given control back).
    assert!(n("cars") > 50, "{stats:#}");
    assert!(n("activated") > n("cars") / 4, "{stats:#}");
    assert!(n("activated") <= n("cars"));
    assert!(n("reports") > n("activated"), "{stats:#}");
    assert!(n("commands") > n("activated"), "{stats:#}");
    assert!(n("advised_steps") > 10 * n("activated"), "{stats:#}");
    // SUMO applied them: a step after an advisory the vehicle drives at it
    // or below (behind a slower leader), not more than 1 m/s above, but
    // for the first steps of a few (SUMO brakes at most at 4.5 m/s^2).
    assert!(
        n("over_advisory_steps") * 50 < n("advised_steps"),
        "{stats:#}"
    );
    // And the traffic changed (what for is docs/experiments.md's question).
    assert_ne!(dsh.fuel_l, plain.fuel_l);
    assert_ne!(dsh.upstream_speed_std_mps, plain.upstream_speed_std_mps);
    println!(
        "hard braking with DSH {} without {}; fuel {:.2} l against {:.2} l",
        dsh.hard_brake_events, plain.hard_brake_events, dsh.fuel_l, plain.fuel_l
    );
}

/// The ego as one of SUMO's vehicles (`ego.engine = "sumo"`): 120 s of
/// SUMO's traffic before t = 0, so that the lane drop's queue reaches
/// about 1000 m, then 100 s of the run with the ego departing at 0 m.
fn sumo_ego(profile: Profile) -> v2x_sim::ProfileRun {
    let sets: Vec<String> = [
        "security.mode=\"unsecured\"",
        "traffic.penetration=0.2",
        "link.range_m=600",
        "run.duration_s=100",
        "ego.engine=\"sumo\"",
        "traffic.warmup_s=120",
        "rsu.0.detection=[\"bsm\"]",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let started = std::time::Instant::now();
    let run = run_profile(&scenario(&sets), profile, false).unwrap();
    let m = &run.result.metrics;
    println!(
        "ego {}: {:.1} s wall; at BOQ t {:?} v {:?}; max decel {:.2}, RMS jerk {:.2}, min TTC {:?}, hard brakes {}, fuel {:.3} l; {:?}",
        profile.name(),
        started.elapsed().as_secs_f64(),
        m.boq_time_s,
        m.speed_at_boq_mps,
        m.max_decel_mps2,
        m.rms_jerk_mps3,
        m.min_ttc_s,
        m.hard_brake_events,
        m.fuel_l,
        run.report().traffic.and_then(|t| t.ego),
    );
    run
}

#[test]
#[ignore = "run in release by .ci/run with the tests above"]
fn the_ego_drives_as_one_of_sumo_s_vehicles_and_sumo_follows_its_advisory() {
    require_sumo();
    let plain = sumo_ego(Profile::None);
    let dsh = sumo_ego(Profile::SingleSigmoid);
    for run in [&plain, &dsh] {
        let name = run.profile.name();
        let ego = run
            .report()
            .traffic
            .and_then(|t| t.ego)
            .expect("traffic.ego");
        let departed = ego.departed_s.expect("the ego departed");
        assert!(departed < 2.0, "{name}: departed at {departed} s");
        let s = &run.result.samples;
        assert!(s.len() > 900, "{name}: {} samples", s.len());
        assert!(s[0].d_m < 5.0, "{name}: first at {} m", s[0].d_m);
        assert!(s
            .windows(2)
            .all(|w| w[1].d_m >= w[0].d_m && w[1].t_s > w[0].t_s));
        // SUMO's queue drives it, not the scenario's scripted one (its back
        // at 1500 m): it slows into the queue that SUMO's warm-up built,
        // upstream of that, and meets it there.
        let queued = s.iter().find(|p| p.v_mps < 8.0).expect("it queued");
        assert!(
            queued.d_m < 1400.0,
            "{name}: first below 8 m/s at {} m",
            queued.d_m
        );
        let m = &run.result.metrics;
        let at = m.boq_time_s.expect("it met SUMO's queue");
        let met = s.iter().find(|p| p.t_s >= at - 1e-9).unwrap();
        assert!(
            met.true_back_m < 1400.0 && met.true_back_m <= met.d_m,
            "{name}: met at {met:?}"
        );
    }
    let ego = dsh.report().traffic.and_then(|t| t.ego).unwrap();
    assert!(dsh.result.activation.is_some());
    assert!(
        ego.follow.commands > 2 && ego.follow.advised_steps > 50,
        "{ego:?}"
    );
    assert_eq!(
        plain
            .report()
            .traffic
            .and_then(|t| t.ego)
            .unwrap()
            .follow
            .commands,
        0
    );
    // SUMO applied the advisories: a step after one, the ego drives at it
    // or below, and without DSH it would have been faster than the
    // advisory (the same SUMO traffic until the ego's first command).
    assert!(
        ego.follow.over_advisory_steps * 20 < ego.follow.advised_steps,
        "{ego:?}"
    );
    let plain_v: std::collections::BTreeMap<i64, f64> = plain
        .result
        .samples
        .iter()
        .map(|p| ((p.t_s * 10.0).round() as i64, p.v_mps))
        .collect();
    let bound = dsh
        .result
        .samples
        .iter()
        .filter(|p| p.phase == dsh::Phase::Approach)
        .filter(|p| {
            plain_v
                .get(&((p.t_s * 10.0).round() as i64))
                .is_some_and(|&v| v > p.v_ref_mps + 1.0 && p.v_mps <= p.v_ref_mps + 1.0)
        })
        .count();
    println!("approach steps the advisory held the ego below its plain SUMO speed: {bound}");
    assert!(bound > 20, "{bound}");
}
