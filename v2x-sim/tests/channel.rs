//! `link.model = "channel"` in the world: scenarios/quick.toml on the shared
//! channel reports each node's busy ratio and access delay in
//! `metrics.json`, byte for byte the same for the same seed; the default
//! models' reports have no `channel` section. Background cars that receive
//! nothing (`traffic.receive = "none"`) change nothing for the ego.

use std::path::PathBuf;

use dsh::Profile;
use v2x_scenario::Scenario;
use v2x_sim::run_profile;

fn quick(sets: &[&str]) -> String {
    run("quick.toml", sets)
}

/// `metrics.json` of `scenarios/<name>` with `sets`.
fn run(name: &str, sets: &[&str]) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = Scenario::load(&path, &sets).unwrap();
    run_profile(&s, Profile::SingleSigmoid, false)
        .unwrap()
        .report()
        .to_json_pretty()
        .unwrap()
}

#[test]
fn channel_runs_report_busy_ratio_and_reproduce() {
    let a = quick(&["link.model=channel"]);
    assert_eq!(a, quick(&["link.model=channel"]), "same seed, same bytes");
    let v: serde_json::Value = serde_json::from_str(&a).unwrap();
    let ch = &v["link"]["channel"];
    assert_eq!(ch["data_rate_mbps"], 6.0);
    assert_eq!(ch["aifs_us"], 58);
    let nodes = ch["nodes"].as_array().unwrap();
    let ids: Vec<u64> = nodes.iter().map(|n| n["id"].as_u64().unwrap()).collect();
    assert_eq!(ids, [1, 2, 100], "RSU, UAV, ego");
    for n in nodes {
        let cbr = n["cbr_mean"].as_f64().unwrap();
        // Two or three 10 Hz senders of a few hundred µs each: a few
        // per cent at most, and never idle.
        assert!(cbr > 0.0 && cbr < 0.05, "{n}");
        assert!(n["cbr_windows"].as_u64().unwrap() > 100, "{n}");
        assert!(n["access_delay_ms_mean"].as_f64().is_some(), "{n}");
    }
    // The ego heard its senders.
    assert!(v["messages"]["received"].as_u64().unwrap() > 0, "{a}");
    let plain = quick(&[]);
    assert!(
        !plain.contains("\"channel\""),
        "unit-disk has no channel section"
    );
}

#[test]
fn background_cars_that_receive_nothing_change_nothing_for_the_ego() {
    let base = ["traffic.vehicles=30", "run.duration_s=8"];
    let go = |extra: &[&str]| {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/scale.toml");
        let sets: Vec<String> = base.iter().chain(extra).map(|s| s.to_string()).collect();
        let s = Scenario::load(&path, &sets).unwrap();
        let r = run_profile(&s, Profile::SingleSigmoid, false).unwrap();
        let cars = r.emulation.as_ref().unwrap().traffic.clone().unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&r.report().to_json_pretty().unwrap()).unwrap();
        (v, cars)
    };
    for model in [&[][..], &["link.model=channel"][..]] {
        let (decode, decode_cars) = go(model);
        let (none, none_cars) = go(&[model, &["traffic.receive=none"][..]].concat());
        let (dl, nl) = (&decode["link"], &none["link"]);
        assert_eq!(dl["transmitted"], nl["transmitted"], "{model:?}");
        assert_eq!(decode_cars.bsm_sent, none_cars.bsm_sent);
        // 30 cars hear each other in the first run only.
        let (dd, nd) = (
            dl["delivered"].as_u64().unwrap(),
            nl["delivered"].as_u64().unwrap(),
        );
        assert!(dd > 30 * 29 * 50, "{model:?}: {dd}");
        assert!(nd * 10 < dd, "{model:?}: {nd} of {dd}");
        assert!(
            nl["considered"].as_u64().unwrap() * 10 < dl["considered"].as_u64().unwrap(),
            "{model:?}"
        );
        assert_eq!(none_cars.received, 0, "{model:?}");
        // Each transmission decoded once for all the cars that received
        // it, and every reception counted by what it held.
        let once = decode_cars.decoded_once.unwrap();
        assert!(once <= dl["transmitted"].as_u64().unwrap(), "{model:?}");
        assert!(
            once * 20 < decode_cars.received,
            "{model:?}: {once} decodings"
        );
        assert_eq!(
            decode_cars.received,
            decode_cars.bsm + decode_cars.queue_messages + decode_cars.dropped.total(),
            "{model:?}"
        );
        assert!(decode_cars.bsm > 30 * 29 * 50, "{model:?}");
        if model.is_empty() {
            assert_eq!(decode_cars.received, dd - nd);
            // Unit-disk decides each pair alone: the ego, RSU and their
            // outcome are the same frame for frame.
            assert_eq!(decode["metrics"], none["metrics"]);
            assert_eq!(decode["messages"], none["messages"]);
        } else {
            // On the channel the cars still contend: the ego heard its RSU.
            let ch = &nl["channel"];
            assert_eq!(ch["nodes"].as_array().unwrap().len(), 2, "RSU and ego");
            assert_eq!(ch["transmit_only"]["nodes"], 30);
            assert_eq!(ch["transmit_only"]["sent"], none_cars.bsm_sent);
            let decoding = &dl["channel"];
            assert_eq!(decoding["nodes"].as_array().unwrap().len(), 32);
            assert!(decoding.get("transmit_only").is_none());
            assert!(none["messages"]["received"].as_u64().unwrap() > 0);
        }
    }
}

/// scale.toml for 4 s on the channel model with `sets`, congestion control
/// off and then J2945/1: both metrics.json.
fn congestion_off_and_on(sets: &[&str]) -> (serde_json::Value, serde_json::Value) {
    let go = |extra: &str| -> serde_json::Value {
        let mut all = vec!["run.duration_s=4", "link.model=channel", extra];
        all.extend_from_slice(sets);
        serde_json::from_str(&run("scale.toml", &all)).unwrap()
    };
    (
        go("congestion.algorithm=off"),
        go("congestion.algorithm=j2945_1"),
    )
}

#[test]
fn j2945_1_congestion_control_slows_dense_cars_and_keeps_the_warning_through() {
    // 60 cars 1.5 m apart: each hears the other 59 within 100 m, so the
    // smoothed density climbs towards 59 (0.05 of the way per 100 ms: 52
    // after 4 s) and the inter-transmit time from 100 ms (at 25) to 4 ms
    // per car.
    let (off, on) = congestion_off_and_on(&["traffic.vehicles=60"]);
    let (off_bg, on_bg) = (&off["background"], &on["background"]);
    assert!(off_bg.get("congestion").is_none(), "{off_bg}");
    let cc = &on_bg["congestion"];
    let bsms = cc["bsms"].as_u64().unwrap();
    assert_eq!(bsms, on_bg["bsm_sent"].as_u64().unwrap());
    let itt_ms = cc["itt_ms_sum"].as_f64().unwrap() / bsms as f64;
    assert!(itt_ms > 110.0 && itt_ms <= 240.0, "mean ITT {itt_ms} ms");
    let density = cc["density_max"].as_f64().unwrap();
    assert!(density > 30.0 && density < 59.0, "{density}");
    let sent_off = off_bg["bsm_sent"].as_u64().unwrap();
    assert!(bsms * 10 < sent_off * 9, "{bsms} BSMs against {sent_off}");
    // Fewer frames on air: the cars' channel is less busy (the ego and
    // the RSU are out of the cars' carrier-sense range), and the ego still
    // takes the RSU's warning.
    let cars_cbr = |v: &serde_json::Value| {
        let nodes = v["link"]["channel"]["nodes"].as_array().unwrap();
        let cars: Vec<f64> = nodes
            .iter()
            .filter(|n| n["id"].as_u64().unwrap() >= 1000)
            .map(|n| n["cbr_mean"].as_f64().unwrap())
            .collect();
        assert_eq!(cars.len(), 60);
        cars.iter().sum::<f64>() / 60.0
    };
    let (c_on, c_off) = (cars_cbr(&on), cars_cbr(&off));
    assert!(c_on < 0.9 * c_off, "{c_on} vs {c_off}");
    assert!(on["messages"]["accepted"].as_u64().unwrap() > 0);
}

#[test]
fn j2945_1_slows_the_ego_among_dense_cars_too() {
    // The ego at 0 m among 60 cars from 60 m back to -28.5 m: it hears all
    // of them within 100 m, so its own BSMs slow down as the cars' do.
    let (off, on) = congestion_off_and_on(&["traffic.vehicles=60", "traffic.start_m=60"]);
    assert!(off["messages"].get("congestion").is_none());
    let cc = &on["messages"]["congestion"];
    let bsms = cc["bsms"].as_u64().unwrap();
    assert_eq!(bsms, on["messages"]["bsm_sent"].as_u64().unwrap());
    let itt_ms = cc["itt_ms_sum"].as_f64().unwrap() / bsms as f64;
    assert!(itt_ms > 110.0 && itt_ms <= 240.0, "mean ITT {itt_ms} ms");
    let density = cc["density_max"].as_f64().unwrap();
    assert!(density > 30.0 && density < 61.0, "{density}");
    let sent_off = off["messages"]["bsm_sent"].as_u64().unwrap();
    assert!(bsms * 10 < sent_off * 9, "{bsms} BSMs against {sent_off}");
    // Its radiated power stays at 20 dBm while the busy ratio is below 50 %.
    let cbp = cc["cbp_max"].as_f64().unwrap();
    let power = cc["power_dbm_sum"].as_f64().unwrap() / bsms as f64;
    assert!(cbp < 0.5 && (power - 20.0).abs() < 1e-9, "{cbp} {power}");
}
