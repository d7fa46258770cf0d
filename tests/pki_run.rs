//! A signed `v2x run` end to end: a PKI folder from `v2x pki init` used by
//! the run (`security.pki`) gives the same bytes as the PKI derived from the
//! same seed; the run writes the certificates it used to `OUT/pki/`; and
//! `v2x decode --trust OUT/pki` verifies every frame of its captures.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn v2x(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "v2x {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn run(out: &Path, sets: &[&str]) {
    let mut args = vec![
        "run",
        "scenarios/quick.toml",
        "--profile",
        "single-sigmoid",
        "--out",
        out.to_str().unwrap(),
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    v2x(&args);
}

#[test]
fn a_pki_folder_runs_verifies_and_matches_the_seeded_pki() {
    let dir = tempfile::tempdir().unwrap();
    let pki = dir.path().join("pki");
    // quick.toml's run.seed is 1.
    v2x(&["pki", "init", "--out", pki.to_str().unwrap(), "--seed", "1"]);
    let seeded = dir.path().join("seeded");
    let folder = dir.path().join("folder");
    run(&seeded, &[]);
    run(&folder, &[&format!("security.pki={}", pki.display())]);
    for file in ["pcap/obu-100.pcap", "pcap/rsu-1.pcap"] {
        let a = std::fs::read(seeded.join("single-sigmoid").join(file)).unwrap();
        let b = std::fs::read(folder.join("single-sigmoid").join(file)).unwrap();
        assert!(a == b, "{file} differs between the folder and the seed");
    }
    // metrics.json the same but for where the keys came from.
    let metrics = |out: &Path| -> serde_json::Value {
        let text = std::fs::read_to_string(out.join("single-sigmoid/metrics.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let (mut a, mut b) = (metrics(&seeded), metrics(&folder));
    assert_eq!(a["keys"], "seeded");
    assert_eq!(b["keys"], "folder");
    a.as_object_mut().unwrap().remove("keys");
    b.as_object_mut().unwrap().remove("keys");
    assert!(
        a == b,
        "metrics.json differs between the folder and the seed"
    );
    // OUT/pki holds the run's certificates, the same as the folder's.
    for name in ["root", "aa", "rsu-0", "uav-0", "vehicle-0"] {
        let used = std::fs::read(folder.join("pki").join(format!("{name}.oer"))).unwrap();
        let given = std::fs::read(pki.join(format!("{name}.oer"))).unwrap();
        assert_eq!(used, given, "{name}.oer");
    }
    assert!(
        !folder.join("pki/rsu-0.key.pem").exists(),
        "no keys in OUT/pki"
    );

    // Every frame the agent received verifies against OUT/pki.
    let trust = seeded.join("pki");
    let pcap = seeded.join("single-sigmoid/pcap/obu-100.pcap");
    let text = v2x(&[
        "decode",
        "--input",
        "pcap",
        "--trust",
        trust.to_str().unwrap(),
        pcap.to_str().unwrap(),
    ]);
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 1000, "{} frames", lines.len());
    let verified = lines.iter().filter(|l| l["verified"] == true).count();
    assert_eq!(verified, lines.len(), "{}", lines[0]);
    // A different PKI does not verify them.
    let other = dir.path().join("other");
    v2x(&[
        "pki",
        "init",
        "--out",
        other.to_str().unwrap(),
        "--seed",
        "2",
    ]);
    let text = v2x(&[
        "decode",
        "--input",
        "pcap",
        "--trust",
        other.to_str().unwrap(),
        pcap.to_str().unwrap(),
    ]);
    assert!(text.lines().all(|l| l.contains("\"verified\":false")));
}
