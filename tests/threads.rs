//! `v2x run --threads N`: a frame's receivers are decided in parallel, and
//! every output file is the same byte for byte whatever N (scale.toml with
//! enough cars in range for the parallel path, and sumo.toml with the real
//! SUMO).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn v2x_run(scenario: &str, out: &Path, threads: &str, sets: &[&str]) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_v2x"));
    cmd.current_dir(root())
        .args(["run", scenario, "--threads", threads, "--out"])
        .arg(out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let status = cmd.output().unwrap();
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

/// Runs `scenario` on one thread and on four; asserts every file is the
/// same and returns the first run's metrics.
fn same_on_1_and_4(scenario: &str, sets: &[&str]) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let (one, four) = (tmp.path().join("one"), tmp.path().join("four"));
    v2x_run(scenario, &one, "1", sets);
    v2x_run(scenario, &four, "4", sets);
    let f1 = files(&one);
    let rel: Vec<&Path> = f1.iter().map(|f| f.strip_prefix(&one).unwrap()).collect();
    let f4: Vec<PathBuf> = files(&four);
    let rel4: Vec<&Path> = f4.iter().map(|f| f.strip_prefix(&four).unwrap()).collect();
    assert_eq!(rel, rel4);
    for r in &rel {
        assert!(
            std::fs::read(one.join(r)).unwrap() == std::fs::read(four.join(r)).unwrap(),
            "{} differs between --threads 1 and --threads 4",
            r.display()
        );
    }
    let metrics = f1
        .iter()
        .find(|f| f.file_name().is_some_and(|n| n == "metrics.json"))
        .expect("metrics.json");
    serde_json::from_slice(&std::fs::read(metrics).unwrap()).unwrap()
}

// Every frame of the 150-car case takes the parallel path.
const _: () = assert!(v2x_radio::access::PARALLEL_RECEIVERS < 150);

#[test]
fn scale_toml_is_the_same_on_one_thread_and_on_four() {
    // 150 cars within range of each other: every frame has more receivers
    // than the parallel threshold; lossy, so each pair's stream matters.
    let m = same_on_1_and_4(
        "scenarios/scale.toml",
        &["traffic.vehicles=150", "run.duration_s=2", "link.loss=0.2"],
    );
    let link = &m["link"];
    let (tx, delivered) = (link["transmitted"].as_u64(), link["delivered"].as_u64());
    assert!(
        tx.unwrap() > 2_500 && delivered.unwrap() > 250_000,
        "{link}"
    );
}

#[test]
fn sumo_toml_is_the_same_on_one_thread_and_on_four() {
    let m = same_on_1_and_4(
        "scenarios/sumo.toml",
        &["run.duration_s=20", "traffic.penetration=1.0"],
    );
    assert!(m["traffic"]["completed"].is_u64(), "{}", m["traffic"]);
}
