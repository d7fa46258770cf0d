//! Values a user can type that used to panic, hang, run nonsense or abort on
//! memory (issue 13) are refused when the scenario loads, with an error that
//! names the key and the allowed range.

use std::path::Path;

use v2x_scenario::{Scenario, ScenarioError};

fn load(set: &str) -> Result<Scenario, ScenarioError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
    Scenario::load(&path, &[set.to_string()])
}

#[test]
fn out_of_range_values_are_refused_naming_the_key() {
    for (set, key) in [
        ("uav.speed_mps=-1", "uav.speed_mps"),
        ("uav.speed_mps=nan", "uav.speed_mps"),
        ("vehicle.a_dec_max_mps2=-5", "vehicle.a_dec_max_mps2"),
        ("driver.hold_decel_mps2=-10", "driver.hold_decel_mps2"),
        ("rsu.0.noise_m=inf", "rsu.0.noise_m"),
        ("rsu.0.validity_s=nan", "rsu.0.validity_s"),
        ("run.dt_s=1e30", "run.dt_s"),
        ("run.dt_s=1e-7", "run.dt_s"),
        ("run.duration_s=1e9", "run.duration_s"),
        ("run.psid=4294967295", "run.psid"),
        ("run.start_unix_ms=9223372036854775807", "run.start_unix_ms"),
        ("dsh.single_sigmoid_k_per_m=0", "dsh.single_sigmoid_k_per_m"),
        ("dsh.fusion_window_s=nan", "dsh.fusion_window_s"),
        ("dsh.step_dv_mps=1e-6", "dsh.step_dv_mps"),
        ("queue.back_m=nan", "queue.back_m"),
        ("ego.speed_mps=inf", "ego.speed_mps"),
        ("road.origin.lat=91", "road.origin.lat"),
        (
            "security.certificate_cache_mib=0",
            "security.certificate_cache_mib",
        ),
        ("security.key_table_mib=5000", "security.key_table_mib"),
    ] {
        let err = load(set).expect_err(set);
        let text = format!("{:#}", anyhow::Error::from(err));
        assert!(
            text.contains(key) && text.contains("allowed range"),
            "{set}: {text}"
        );
    }
}

#[test]
fn the_shipped_scenarios_are_within_range() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path, &[]).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
        }
    }
}

/// The `model = "channel"` keys of `[link]` (documented in mil.toml) are
/// checked whatever the model, each refused with one line naming it.
#[test]
fn channel_keys_are_checked_naming_the_key() {
    for (set, key) in [
        ("link.data_rate_mbps=5", "link.data_rate_mbps"),
        ("link.data_rate_mbps=nan", "link.data_rate_mbps"),
        ("link.noise_floor_dbm=nan", "link.noise_floor_dbm"),
        ("link.noise_floor_dbm=-200", "link.noise_floor_dbm"),
        ("link.capture_threshold_db=50", "link.capture_threshold_db"),
        ("link.cca_threshold_dbm=inf", "link.cca_threshold_dbm"),
        ("link.cca_energy_dbm=0", "link.cca_energy_dbm"),
        (
            "link.interference_floor_dbm=-1000",
            "link.interference_floor_dbm",
        ),
    ] {
        let err = load(set).expect_err(set);
        let text = format!("{:#}", anyhow::Error::from(err));
        assert!(text.contains(key), "{set}: {text}");
        assert!(!text.trim_end().contains('\n'), "{set}: one line: {text}");
    }
    // An unknown category is a schema error, as an unknown model is.
    let err = load("link.access_category=\"ac_vo\"").unwrap_err();
    let text = format!("{:#}", anyhow::Error::from(err));
    assert!(text.contains("link.access_category"), "{text}");
    for ok in [
        "link.model=channel",
        "link.data_rate_mbps=27",
        "link.access_category=\"be\"",
        "link.capture_threshold_db=10",
        "link.fading=false",
    ] {
        let s = load(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        s.link.validate().unwrap();
    }
}

/// The link budget and delay keys that used to pass however absurd (issue
/// 28's audit: a latency of 1e15 ms, a jitter of 1e300, a transmit power of
/// 1e300 dBm, channel 255) are refused by range, the key named; the bounds
/// themselves are accepted.
#[test]
fn link_delays_powers_and_channel_are_bounded() {
    for (set, key) in [
        ("link.latency_ms=1e15", "link.latency_ms"),
        ("link.jitter_ms=1e300", "link.jitter_ms"),
        ("link.range_m=1e12", "link.range_m"),
        ("link.tx_power_dbm=1e300", "link.tx_power_dbm"),
        ("link.tx_power_dbm=-100", "link.tx_power_dbm"),
        ("link.channel=255", "link.channel"),
        ("link.channel=0", "link.channel"),
        ("link.path_loss_exponent=50", "link.path_loss_exponent"),
        ("link.reference_loss_db=-1", "link.reference_loss_db"),
        ("link.sensitivity_dbm=10", "link.sensitivity_dbm"),
        ("link.pairs=[{latency_ms=1e9}]", "link.pairs[0].latency_ms"),
        ("link.pairs=[{jitter_ms=-1}]", "link.pairs[0].jitter_ms"),
    ] {
        let err = load(set).expect_err(set);
        let text = format!("{:#}", anyhow::Error::from(err));
        assert!(text.contains(key), "{set}: {text}");
    }
    for ok in [
        "link.latency_ms=60000",
        "link.jitter_ms=0",
        "link.tx_power_dbm=33",
        "link.channel=184",
        "link.channel=170",
        "link.range_m=1e6",
    ] {
        let s = load(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        s.link.validate().unwrap();
    }
}

/// Values each within its own range that make a run that cannot work
/// (issue 28's audit) are refused at load, the key named: a road of no
/// length, a road at the pole, a speed limit of 1e-9 m/s, an end behind the
/// ego's start, a queue whose every report the agent would refuse.
#[test]
fn runs_that_cannot_work_are_refused_naming_the_key() {
    for (set, key) in [
        ("road.points=[[40.0,-83.0],[40.0,-83.0]]", "road.points"),
        ("road.origin.lat=90", "road.origin.lat"),
        ("road.speed_limit_mps=1e-9", "road.speed_limit_mps"),
        ("run.end_m=-1", "run.end_m"),
        ("queue.speed_mps=60", "queue.speed_mps"),
        ("queue.growth_mps=-90", "queue.growth_mps"),
    ] {
        let err = load(set).expect_err(set);
        let text = format!("{:#}", anyhow::Error::from(err));
        assert!(text.contains(key), "{set}: {text}");
    }
    for ok in [
        "road.points=[[40.0,-83.0],[40.01,-83.0]]",
        "road.origin.lat=85",
        "road.speed_limit_mps=4",
        "queue.speed_mps=5",
    ] {
        load(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
}
