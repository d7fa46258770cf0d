//! A signed `v2x run` end to end: a PKI folder from `v2x pki init` used by
//! the run (`security.pki`) gives the same bytes as the PKI derived from the
//! same seed; the run writes the certificates it used to `OUT/pki/`; and
//! `v2x decode --trust OUT/pki` verifies every frame of its captures; and
//! `metrics.json` says which nodes signed on seed-derived keys when the
//! folder lacked their end entities, in process and in the OBU agent.

mod support;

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

fn metrics(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn pki_init(dir: &Path, extra: &[&str]) {
    let mut args = vec!["pki", "init", "--out", dir.to_str().unwrap()];
    args.extend(extra);
    v2x(&args);
}

/// In process, a folder lacking some signing nodes' end entities (those are
/// issued from its authorization CA on seed-derived keys) is
/// `"folder+seeded"` with those nodes named; a folder holding every one is
/// `"folder"`.
#[test]
fn a_folder_lacking_end_entities_is_reported_folder_plus_seeded() {
    let dir = tempfile::tempdir().unwrap();
    // rsu-0 missing, vehicle-0..3 present: the ego and cars 0..2
    // (vehicle-1..3) from the folder, cars 3..5 (vehicle-4..6) not.
    let lacking = dir.path().join("lacking");
    pki_init(&lacking, &["--rsus", "0", "--vehicles", "4"]);
    let full = dir.path().join("full");
    pki_init(&full, &["--rsus", "1", "--vehicles", "7"]);
    for (folder, keys, seeded) in [
        (
            &lacking,
            "folder+seeded",
            Some(serde_json::json!({"count": 4, "names": ["rsu-0", "vehicle-4..vehicle-6"]})),
        ),
        (&full, "folder", None),
    ] {
        let out = dir.path().join(format!("out-{keys}"));
        v2x(&[
            "run",
            "scenarios/scale.toml",
            "--profile",
            "single-sigmoid",
            "--out",
            out.to_str().unwrap(),
            "--set",
            &format!("security.pki={}", folder.display()),
            "--set",
            "traffic.vehicles=6",
            "--set",
            "run.duration_s=3",
        ]);
        let m = metrics(&out.join("single-sigmoid/metrics.json"));
        assert_eq!(m["keys"], keys, "{}", m["keys"]);
        assert_eq!(
            m.get("seeded_keys").cloned(),
            seeded,
            "{}",
            m["seeded_keys"]
        );
    }
}

/// The OBU agent on a folder without vehicle-0 is refused, naming it;
/// with --insecure-seeded-keys it runs and its metrics.json says
/// `"folder+seeded"`, naming vehicle-0 (with it: `"folder"`).
#[test]
fn the_obu_agent_reports_its_own_seed_derived_key() {
    support::in_netns("the_obu_agent_reports_its_own_seed_derived_key", || {
        let dir = tempfile::tempdir().unwrap();
        let lacking = dir.path().join("lacking");
        pki_init(&lacking, &["--vehicles", "0"]);
        let full = dir.path().join("full");
        pki_init(&full, &["--vehicles", "1"]);
        let obu = |folder: &Path, insecure: bool, out: &Path| {
            let mut cmd = Command::new(support::sibling_bin("obu-agent"));
            cmd.current_dir(root())
                .args(["--scenario", "scenarios/quick.toml"])
                .arg("--pki")
                .arg(folder)
                .args(["--time-scale", "20", "--set", "run.duration_s=10"])
                .arg("--out")
                .arg(out);
            if insecure {
                cmd.arg("--insecure-seeded-keys");
            }
            cmd.output().unwrap()
        };
        let refused = obu(&lacking, false, &dir.path().join("refused"));
        let err = String::from_utf8_lossy(&refused.stderr);
        assert!(!refused.status.success());
        assert!(err.contains("no vehicle-0.oer"), "{err}");
        for (folder, keys, seeded) in [
            (
                &lacking,
                "folder+seeded",
                Some(serde_json::json!({"count": 1, "names": ["vehicle-0"]})),
            ),
            (&full, "folder", None),
        ] {
            let out = dir.path().join(format!("out-{keys}"));
            let ran = obu(folder, true, &out);
            assert!(
                ran.status.success(),
                "{}",
                String::from_utf8_lossy(&ran.stderr)
            );
            let m = metrics(&out.join("metrics.json"));
            assert_eq!(m["keys"], keys, "{}", m["keys"]);
            assert_eq!(
                m.get("seeded_keys").cloned(),
                seeded,
                "{}",
                m["seeded_keys"]
            );
        }
    });
}
