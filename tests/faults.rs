//! Faults (issue 7, part 3), each with asserted behaviour:
//!
//! - the RSU process killed (SIGKILL) and restarted with the same
//!   `--start-at` mid-run, as real processes in a private network namespace:
//!   the agent keeps the last valid information until it expires (2 s), then
//!   falls back to the driver, and resumes DSH when messages return;
//! - a 10 s link outage (`link.outages`), in process on virtual time: the
//!   same fallback and resumption, deterministically;
//! - a clock step in a sender (`SenderNode::with_clock_step`, the
//!   `rsu-emulator --clock-step-ms` flag), in process: reports stamped 5 s
//!   ahead are dropped as `implausible_future`, 5 s behind as `stale`, by
//!   sender, and the agent keeps working on the other sender.

mod support;

use support::{in_netns, root, sibling_bin, wait};

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use dsh::{Phase, Sample};
use obu_agent::MessageStats;
use rsu_emulator::{ClockStep, SenderNode};
use serde_json::Value;
use v2x_node::{Instant, Node, NodeId};
use v2x_scenario::Scenario;

fn quick(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(&root().join("scenarios/quick.toml"), &sets).unwrap()
}

/// `(phase, from_s, to_s)` runs of the trajectory.
fn phases(samples: &[(f64, String)]) -> Vec<(String, f64, f64)> {
    let mut out: Vec<(String, f64, f64)> = Vec::new();
    for (t, p) in samples {
        match out.last_mut() {
            Some(last) if last.0 == *p => last.2 = *t,
            _ => out.push((p.clone(), *t, *t)),
        }
    }
    out
}

fn phase_name(p: Phase) -> String {
    match p {
        Phase::Cruise => "cruise",
        Phase::Approach => "approach",
        Phase::InQueue => "in-queue",
        Phase::Recovery => "recovery",
        Phase::Fallback => "fallback",
    }
    .to_string()
}

/// Asserts: DSH was active before `lost_s`, kept the plan for about the
/// validity after it, fell back to the driver, and resumed DSH after
/// `back_s`.
fn assert_fallback_and_resume(
    runs: &[(String, f64, f64)],
    lost_s: f64,
    back_s: f64,
    validity_s: f64,
) {
    let active = |p: &str| p == "approach" || p == "in-queue" || p == "recovery";
    let fb = runs
        .iter()
        .position(|r| r.0 == "fallback")
        .unwrap_or_else(|| panic!("no fallback: {runs:?}"));
    assert!(
        fb > 0 && active(&runs[fb - 1].0),
        "DSH was not active before the fault: {runs:?}"
    );
    let (start, end) = (runs[fb].1, runs[fb].2);
    // The last valid information was kept until it expired.
    assert!(
        start >= lost_s + validity_s - 0.5 && start <= lost_s + validity_s + 1.5,
        "fallback at {start} s; information lost at {lost_s} s, valid {validity_s} s: {runs:?}"
    );
    // DSH resumed when messages returned.
    assert!(
        end >= back_s - 0.2 && end <= back_s + 2.0,
        "fallback until {end} s; messages back at {back_s} s: {runs:?}"
    );
    let after = runs
        .get(fb + 1)
        .unwrap_or_else(|| panic!("never resumed: {runs:?}"));
    assert!(active(&after.0), "after the fallback: {runs:?}");
}

// --- processes ------------------------------------------------------------

fn read_trajectory(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (t, phase) = (col("t_s"), col("phase"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[t].parse().unwrap(), f[phase].to_string())
        })
        .collect()
}

#[test]
fn rsu_killed_and_restarted_mid_run() {
    in_netns("rsu_killed_and_restarted_mid_run", || {
        const SCALE: f64 = 10.0;
        // Scenario seconds: DSH activates at ~10 s; the RSU dies at 18 s
        // and comes back 10 s later, early enough to plan the approach again.
        const KILL_S: f64 = 18.0;
        const RESTART_S: f64 = 28.0;
        let dir = tempfile::tempdir().unwrap();
        let start_at = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_millis() as u64
            + 800;
        let spawn = |bin: &str, extra: &[&str], name: &str| {
            let mut cmd = Command::new(sibling_bin(bin));
            cmd.current_dir(root())
                .args(extra)
                .args(["--scenario", "scenarios/quick.toml"])
                .arg("--insecure-seeded-keys")
                .args(["--time-scale", &SCALE.to_string()])
                .args(["--start-at", &start_at.to_string()])
                .arg("--out")
                .arg(dir.path().join(name))
                .stdout(std::fs::File::create(dir.path().join(format!("{name}.out"))).unwrap())
                .stderr(std::fs::File::create(dir.path().join(format!("{name}.log"))).unwrap())
                .stdin(Stdio::null());
            cmd.spawn()
                .unwrap_or_else(|e| panic!("starting {bin}: {e}"))
        };
        let wall_of = |scenario_s: f64| {
            UNIX_EPOCH
                + Duration::from_millis(start_at)
                + Duration::from_secs_f64(scenario_s / SCALE)
        };
        let sleep_until = |t: SystemTime| {
            if let Ok(d) = t.duration_since(SystemTime::now()) {
                std::thread::sleep(d);
            }
        };
        // No UAV: the RSU is the only source of queue information.
        let obu = spawn("obu-agent", &[], "obu");
        let mut rsu = spawn("rsu-emulator", &["--role", "rsu"], "rsu-1");
        sleep_until(wall_of(KILL_S));
        rsu.kill().expect("SIGKILL to the RSU we started");
        let status = rsu.wait().unwrap();
        assert!(!status.success(), "the RSU was killed: {status}");
        sleep_until(wall_of(RESTART_S));
        let rsu2 = spawn("rsu-emulator", &["--role", "rsu"], "rsu-2");
        let limit = Duration::from_secs_f64(110.0 / SCALE + 60.0);
        let obu_status = wait(obu, "obu-agent", limit);
        let rsu_status = wait(rsu2, "restarted rsu-emulator", limit);
        let log = |n: &str| std::fs::read_to_string(dir.path().join(n)).unwrap_or_default();
        assert!(
            obu_status.success(),
            "obu-agent: {obu_status}\n{}",
            log("obu.log")
        );
        assert!(
            rsu_status.success(),
            "rsu-emulator: {rsu_status}\n{}",
            log("rsu-2.log")
        );
        let m: Value = serde_json::from_str(&log("obu/metrics.json")).unwrap();
        let runs = phases(&read_trajectory(&dir.path().join("obu/trajectory.csv")));
        println!("FAULT rsu kill/restart: phases {runs:?}; fallbacks {}; replans {}; speed at BOQ {}; accepted {}",
            m["fallbacks"], m["replans"], m["speed_at_boq_mps"], m["messages"]["accepted"]);
        assert!(m["fallbacks"].as_u64().unwrap() >= 1, "{m:#}");
        // The first frame of the restarted RSU arrives within its first
        // 100 ms interval plus the link latency.
        assert_fallback_and_resume(&runs, KILL_S, RESTART_S + 0.2, 2.0);
        // Both RSU lives delivered messages: none from the dead one after
        // the kill, and the restarted one's were accepted.
        let rsu_sender = &m["messages"]["senders"]["1"];
        assert!(
            rsu_sender["accepted"].as_u64().unwrap() > 300,
            "{rsu_sender:#}"
        );
        let v_boq = m["speed_at_boq_mps"].as_f64().expect("reached the BOQ");
        assert!((v_boq - 5.0).abs() < 1.0, "speed at the BOQ {v_boq} m/s");
    });
}

// --- in process, on virtual time ------------------------------------------

struct Outcome {
    samples: Vec<Sample>,
    metrics: dsh::Metrics,
    messages: MessageStats,
}

/// The scenario's nodes in the in-process world, with `wrap` applied to
/// each sender.
fn run_in_process(scenario: &Scenario, wrap: impl Fn(SenderNode) -> SenderNode) -> Outcome {
    let mut world =
        v2x_sim::World::with_senders(scenario, scenario.dsh.profile, false, wrap).unwrap();
    world.run().unwrap();
    let e = world.finish();
    Outcome {
        samples: e.samples,
        metrics: e.metrics,
        messages: e.messages,
    }
}

fn runs_of(samples: &[Sample]) -> Vec<(String, f64, f64)> {
    phases(
        &samples
            .iter()
            .map(|s| (s.t_s, phase_name(s.phase)))
            .collect::<Vec<_>>(),
    )
}

#[test]
fn ten_second_link_outage_falls_back_and_resumes() {
    let s = quick(&["link.outages=[{start_s=20.0,end_s=30.0}]"]);
    let out = run_in_process(&s, |n| n);
    let runs = runs_of(&out.samples);
    println!(
        "FAULT outage 20-30 s: phases {runs:?}; fallbacks {}; replans {}; speed at BOQ {:?}; {}",
        out.metrics.fallbacks,
        out.metrics.replans,
        out.metrics.speed_at_boq_mps,
        out.messages.summary()
    );
    assert_eq!(out.metrics.fallbacks, 1, "{runs:?}");
    assert_fallback_and_resume(&runs, 20.0, 30.0, 2.0);
    let v = out.metrics.speed_at_boq_mps.expect("reached the BOQ");
    assert!((v - 5.0).abs() < 1.0, "speed at the BOQ {v} m/s");
    // Deterministic: the same run twice gives the same trajectory.
    let again = run_in_process(&s, |n| n);
    assert_eq!(again.samples.len(), out.samples.len());
    assert_eq!(again.metrics.speed_at_boq_mps, out.metrics.speed_at_boq_mps);
}

fn step(s: &Scenario, at_s: f64, offset_ms: i64) -> ClockStep {
    ClockStep {
        at: Instant::from_millis(s.run.start_unix_ms) + Duration::from_secs_f64(at_s),
        offset_ms,
    }
}

#[test]
fn a_sender_clock_step_is_dropped_by_reason_and_the_agent_keeps_working() {
    let s = quick(&[]);
    // The RSU's clock jumps 5 s ahead at 15 s; the UAV is fine.
    let ahead = run_in_process(&s, |n| {
        if n.id() == NodeId(1) {
            n.with_clock_step(step(&s, 15.0, 5_000))
        } else {
            n
        }
    });
    let rsu = &ahead.messages.senders[&1];
    let future = rsu.dropped.by_name("implausible_future");
    println!(
        "FAULT clock +5 s: rsu {rsu:?}; speed at BOQ {:?}",
        ahead.metrics.speed_at_boq_mps
    );
    // 15 s .. the end of the run at 10 Hz, while in range.
    assert!(future > 300, "{rsu:?}");
    assert!(rsu.accepted > 20, "before the step: {rsu:?}");
    assert!(ahead.messages.senders[&2].accepted > 500);
    let v = ahead.metrics.speed_at_boq_mps.expect("reached the BOQ");
    assert!((v - 5.0).abs() < 1.0, "speed at the BOQ {v} m/s");
    assert_eq!(ahead.metrics.fallbacks, 0);

    // The UAV's clock jumps 5 s back: its reports look older than their
    // 2 s validity.
    let behind = run_in_process(&s, |n| {
        if n.id() == NodeId(2) {
            n.with_clock_step(step(&s, 15.0, -5_000))
        } else {
            n
        }
    });
    let uav = &behind.messages.senders[&2];
    println!(
        "FAULT clock -5 s: uav received {} accepted {} dropped {}; speed at BOQ {:?}",
        uav.received, uav.accepted, uav.dropped, behind.metrics.speed_at_boq_mps
    );
    assert!(uav.dropped.by_name("stale") > 300, "{uav:?}");
    let v = behind.metrics.speed_at_boq_mps.expect("reached the BOQ");
    assert!((v - 5.0).abs() < 1.0, "speed at the BOQ {v} m/s");

    // Both senders' clocks jump ahead: no valid information is left, the
    // agent falls back to the driver and still reaches the queue.
    let both = run_in_process(&s, |n| n.with_clock_step(step(&s, 20.0, 5_000)));
    let runs = runs_of(&both.samples);
    println!("FAULT clock +5 s, both: phases {runs:?}");
    assert!(both.metrics.fallbacks >= 1, "{runs:?}");
    let fb = runs.iter().find(|r| r.0 == "fallback").unwrap();
    assert!(
        (21.5..=23.5).contains(&fb.1),
        "fallback at {} s: {runs:?}",
        fb.1
    );
    assert!(
        both.metrics.speed_at_boq_mps.is_some(),
        "the driver reached the queue"
    );
}

/// A capture that cannot be written (`--pcap /dev/full`: every write fails
/// with "no space left on device") is logged and reported; the agent still
/// runs the scenario and writes `trajectory.csv` and `metrics.json` (issue
/// 13: it used to exit 1 without them).
#[test]
fn a_capture_on_a_full_disk_keeps_the_results() {
    in_netns("a_capture_on_a_full_disk_keeps_the_results", || {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("obu");
        let start_at = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_millis()
            + 300;
        let child = Command::new(sibling_bin("obu-agent"))
            .current_dir(root())
            .args(["--scenario", "scenarios/quick.toml", "--time-scale", "50"])
            .arg("--insecure-seeded-keys")
            .args(["--start-at", &start_at.to_string(), "--pcap", "/dev/full"])
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let status = wait(child, "obu-agent", Duration::from_secs(60));
        assert!(status.success(), "obu-agent exited {status}");
        assert!(out.join("trajectory.csv").exists());
        let m: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(
            m["runtime"]["pcap_failed"],
            Value::Bool(true),
            "{:#}",
            m["runtime"]
        );
        assert!(m["travel_time_s"].is_number() || m["queue_exit_time_s"].is_number());
    });
}

/// An agent killed with SIGKILL mid-run leaves its trajectory and metrics up
/// to the last checkpoint (rewritten atomically every second), not nothing
/// (issue 13).
#[test]
fn a_killed_agent_leaves_its_outputs_so_far() {
    in_netns("a_killed_agent_leaves_its_outputs_so_far", || {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("obu");
        let mut child = Command::new(sibling_bin("obu-agent"))
            .current_dir(root())
            .args(["--scenario", "scenarios/quick.toml", "--time-scale", "10"])
            .arg("--insecure-seeded-keys")
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(3_500));
        child.kill().unwrap();
        let status = child.wait().unwrap();
        assert!(!status.success(), "the agent finished before it was killed");
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let rows = csv.lines().count();
        // About 2.5 s of wall time at time scale 10 and 100 Hz: thousands of
        // rows, and every one complete.
        assert!(rows > 1_000, "{rows} rows");
        assert!(csv.ends_with('\n'));
        let m: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        assert!(m["messages"]["bsm_sent"].as_u64().unwrap() > 100, "{m:#}");
        // A checkpoint says it is one, and up to when.
        assert_eq!(m["partial"], true, "{m:#}");
        let until = m["partial_until_s"].as_f64().unwrap();
        assert!(until > 10.0 && until < 60.0, "{until}");
    });
}

/// Issue 13: SIGTERM must be handled even while the agent catches up on
/// scenario time it missed. Started 20 h after its `--start-at`, with a
/// road long enough that the car is still driving, the agent has 7.2
/// million control steps to catch up; it runs them in slices of
/// `MAX_CATCH_UP_STEPS` and stops within a few seconds of the signal,
/// writing its outputs so far.
#[test]
fn sigterm_inside_a_catch_up_stops_the_agent() {
    in_netns("sigterm_inside_a_catch_up_stops_the_agent", || {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("obu");
        let now_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_millis() as u64;
        let start_at = now_ms - 20 * 3_600_000;
        let mut child = Command::new(sibling_bin("obu-agent"))
            .current_dir(root())
            .args(["--scenario", "scenarios/quick.toml"])
            .arg("--insecure-seeded-keys")
            .args([
                "--set",
                "run.duration_s=80000",
                "--set",
                "run.end_m=9000000",
            ])
            .args(["--start-at", &start_at.to_string()])
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.path().join("obu.log")).unwrap())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(2_000));
        assert!(child.try_wait().unwrap().is_none(), "the agent ended early");
        let signalled = std::time::Instant::now();
        let kill = Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let status = wait(child, "obu-agent", Duration::from_secs(30));
        let took = signalled.elapsed();
        let log = std::fs::read_to_string(dir.path().join("obu.log")).unwrap();
        assert!(status.success(), "{status}\n{log}");
        assert!(
            took < Duration::from_secs(10),
            "stopped {took:?} after SIGTERM"
        );
        // What it had caught up on is in its outputs: far more than the
        // scenario's first seconds, far less than the 20 h it missed.
        let rows = std::fs::read_to_string(out.join("trajectory.csv"))
            .unwrap()
            .lines()
            .count();
        assert!((1_000..7_200_000).contains(&rows), "{rows} rows");
        assert!(out.join("metrics.json").exists());
    });
}
