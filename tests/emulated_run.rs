//! `v2x run` through the emulated link: deterministic bit for bit, captures
//! that tshark reads, the OBU's message counters, and the ideal bypass.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn v2x_run(out: &Path, extra: &[&str]) {
    let status = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .current_dir(root())
        .args(["run", "scenarios/quick.toml", "--profile", "step", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(files(&path));
        } else {
            out.push(path);
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_same_bytes_and_another_seed_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    let lossy = ["--set", "link.loss=0.3"];
    v2x_run(&a, &lossy);
    v2x_run(&b, &lossy);
    v2x_run(&c, &["--set", "link.loss=0.3", "--set", "run.seed=2"]);
    let fa = files(&a);
    assert!(
        fa.iter()
            .any(|p| p.extension().is_some_and(|e| e == "pcap")),
        "{fa:?}"
    );
    assert_eq!(fa.len(), files(&b).len());
    for f in &fa {
        let rel = f.strip_prefix(&a).unwrap();
        assert!(
            std::fs::read(f).unwrap() == std::fs::read(b.join(rel)).unwrap(),
            "{} differs between identical runs",
            rel.display()
        );
    }
    let pcap = Path::new("step/pcap/obu-100.pcap");
    assert!(
        std::fs::read(a.join(pcap)).unwrap() != std::fs::read(c.join(pcap)).unwrap(),
        "a different seed should lose different frames"
    );
}

#[test]
fn captures_and_counters_of_an_emulated_run() {
    let tmp = tempfile::tempdir().unwrap();
    v2x_run(tmp.path(), &[]);
    let m: Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("step/metrics.json")).unwrap(),
    )
    .unwrap();
    let senders = &m["messages"]["senders"];
    assert_eq!(senders["1"]["kind"], "rsu");
    assert_eq!(senders["2"]["kind"], "uav_obu");
    // 3 ms latency + up to 1 ms jitter, timestamps in whole ms.
    for id in ["1", "2"] {
        let p50 = senders[id]["age_ms_p50"].as_f64().unwrap();
        assert!((3.0..=4.0).contains(&p50), "sender {id} age p50 {p50}");
    }
    assert!(m["link"]["delivered"].as_u64().unwrap() > 1000, "{m:#}");
    for node in ["obu-100", "rsu-1", "uav-2"] {
        let pcap = tmp.path().join(format!("step/pcap/{node}.pcap"));
        let out = Command::new("tshark")
            .arg("-r")
            .arg(&pcap)
            .args(["-T", "fields", "-e", "frame.protocols", "-e", "wsmp.psid"])
            .output()
            .expect("tshark must be installed (.ci/run installs it)");
        let text = String::from_utf8(out.stdout).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines.len() > 100, "{node}: {} frames", lines.len());
        for l in lines {
            assert_eq!(
                l, "radiotap:wlan_radio:wlan:llc:wsmp:ieee1609dot2\t0x00000020",
                "{node}"
            );
        }
    }
}

#[test]
fn ideal_link_bypasses_the_nodes() {
    let tmp = tempfile::tempdir().unwrap();
    v2x_run(tmp.path(), &["--set", "link.model=ideal"]);
    let m: Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("step/metrics.json")).unwrap(),
    )
    .unwrap();
    assert!(m.get("messages").is_none(), "{m:#}");
    assert!(!tmp.path().join("step/pcap").exists());
    assert!(m["activation_time_s"].is_number());
}
