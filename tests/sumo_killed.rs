//! SUMO killed mid-run (issue 18): `v2x run --profile all` on
//! scenarios/sumo.toml with the real sumo; once the first profile's
//! outputs are written, the test kills the run's sumo child (SIGKILL, by
//! its PID, found among our child's children) partway into the second.
//! The run must exit with an error that names SUMO's exit and the folder,
//! keep the finished profile's outputs whole, and write the stopped
//! profile's trajectory and metrics up to its last step, with `stopped`
//! saying why and when.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn require_sumo() {
    let found = Command::new("sumo")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(found, "sumo not found: this test runs Debian's sumo 1.15 (.ci/run installs it: apt-get install sumo)");
}

/// The PIDs of `parent`'s children named `name`, from /proc.
fn children_named(parent: u32, name: &str) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in dir.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = &stat[open + 1..close];
        let ppid = stat[close + 1..]
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse::<u32>().ok());
        if comm == name && ppid == Some(parent) {
            found.push(pid);
        }
    }
    found
}

#[test]
fn sumo_killed_mid_run_keeps_the_outputs_so_far() {
    require_sumo();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sumo.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .arg("run")
        .arg(&scenario)
        .args(["--profile", "all", "--set"])
        .arg("security.mode=\"unsecured\"")
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let first = out.join("none/metrics.json");
    let spawned = Instant::now();
    let deadline = spawned + Duration::from_secs(300);
    while !first.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first profile's outputs"
        );
        assert!(Instant::now() < deadline, "no outputs after 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The next profile's sumo (the first one's has exited with its world),
    // 40 % into a profile's time as the first took (connected and
    // stepping: SUMO starts in a tenth of it); if that profile ended first,
    // the one after it.
    let profile_time = spawned.elapsed();
    loop {
        let pids = children_named(child.id(), "sumo");
        assert!(child.try_wait().unwrap().is_none(), "the run ended first");
        assert!(Instant::now() < deadline, "no sumo child: {pids:?}");
        let [pid] = pids[..] else {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        std::thread::sleep(profile_time.mul_f64(0.4));
        let killed = Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .stderr(Stdio::null())
            .status()
            .unwrap();
        if killed.success() {
            break;
        }
    }
    let started = Instant::now();
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    println!(
        "exit {:?} after {:.2} s; stderr: {stderr}",
        result.status,
        started.elapsed().as_secs_f64()
    );
    assert!(!result.status.success());
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the run took its time to stop"
    );
    assert!(stderr.contains("sumo exited"), "{stderr}");
    // Which run it stopped (step, unless the machine is very fast).
    let profiles = ["none", "step", "step-sigmoid", "single-sigmoid"];
    let k = profiles
        .iter()
        .position(|p| stderr.contains(&format!("the {p} run;")))
        .unwrap_or_else(|| panic!("names the run: {stderr}"));
    assert!(k >= 1, "{stderr}");
    assert!(stderr.contains(&out.display().to_string()), "{stderr}");

    let metrics = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(p).join("metrics.json")).unwrap())
            .unwrap()
    };
    let rows = |p: &str| {
        std::fs::read_to_string(out.join(p).join("trajectory.csv"))
            .unwrap()
            .lines()
            .count()
    };
    // The finished profiles: whole (the model ego passed the section's
    // end).
    for p in &profiles[..k] {
        let m = metrics(p);
        assert!(m.get("stopped").is_none(), "{p}: {m:#}");
        assert!(m["traffic"]["bottleneck_passed"].as_u64().is_some(), "{p}");
        let travel = m["travel_time_s"].as_f64().expect("finished");
        assert!(rows(p) as f64 > travel * 10.0, "{p}: {} rows", rows(p));
    }
    // The stopped one: its metrics and trajectory up to the kill.
    let p = profiles[k];
    let m = metrics(p);
    let stopped = m["stopped"].as_str().expect("stopped names why");
    assert!(
        stopped.starts_with("stopped at t = ") && stopped.contains("sumo exited"),
        "{stopped}"
    );
    assert!(
        m["traffic"]["bottleneck_passed"].as_u64().is_some(),
        "{m:#}"
    );
    // One row per 0.1 s step up to the last (and a header).
    let t_s: f64 = stopped["stopped at t = ".len()..]
        .split(' ')
        .next()
        .and_then(|t| t.parse().ok())
        .unwrap();
    let n = rows(p) as f64;
    assert!(
        (n - 1.0 - t_s * 10.0).abs() <= 2.0,
        "{p}: {n} rows, stopped at {t_s} s"
    );
    // Said once, not once per layer of the error.
    assert_eq!(stderr.matches("sumo exited").count(), 1, "{stderr}");
    assert!(out.join(p).join("pcap/obu-100.pcap").exists());
    // No later profile, no figures.
    for later in &profiles[k + 1..] {
        assert!(!out.join(later).exists(), "{later}");
    }
    assert!(!out.join("figure-time.png").exists());
}
