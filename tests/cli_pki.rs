//! `v2x pki init` and `v2x pki show` as a user runs them: the real binary.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn v2x(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(args)
        .output()
        .unwrap()
}

fn init(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["pki", "init", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    v2x(&args)
}

fn show(file: &Path) -> Value {
    let out = v2x(&["pki", "show", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

#[test]
fn init_writes_the_folder_and_show_reads_every_certificate() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("pki");
    let out = init(&dir, &["--seed", "5", "--vehicles", "2", "--rsus", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stems = [
        "aa",
        "root",
        "rsu-0",
        "rsu-1",
        "uav-0",
        "vehicle-0",
        "vehicle-1",
    ];
    let mut expected: Vec<String> = stems
        .iter()
        .flat_map(|s| [format!("{s}.key.pem"), format!("{s}.oer")])
        .collect();
    expected.sort();
    assert_eq!(files(&dir), expected);

    let certs: Vec<(&str, Value)> = stems
        .iter()
        .map(|s| (*s, show(&dir.join(format!("{s}.oer")))))
        .collect();
    let get = |name: &str| &certs.iter().find(|(s, _)| *s == name).unwrap().1;
    let (root, aa) = (get("root"), get("aa"));
    assert_eq!(root["issuer"], "self");
    assert_eq!(root["ca"], true);
    assert_eq!(root["name"], "root.v2x.emulated");
    assert_eq!(aa["issuer"], root["id"]);
    assert_eq!(aa["ca"], true);
    for (stem, cert) in &certs {
        assert_eq!(cert["id"].as_str().unwrap().len(), 16, "{stem}: HashedId8");
        assert_eq!(
            cert["public_key"].as_str().unwrap().len(),
            66,
            "{stem}: SEC1 compressed"
        );
        assert!(cert["public_key"].as_str().unwrap().starts_with("0"));
        assert_eq!(cert["valid_from"]["utc"], "2024-01-01T00:00:00Z");
        assert_eq!(cert["valid_from"]["time32"], 631_152_005);
        assert!(cert["valid_to"]["time32"].as_u64() > cert["valid_from"]["time32"].as_u64());
        if !matches!(*stem, "root" | "aa") {
            assert_eq!(cert["issuer"], aa["id"], "{stem}");
            assert_eq!(cert["ca"], false, "{stem}");
            assert_eq!(cert["name"], format!("{stem}.v2x.emulated"));
        }
    }
    assert_eq!(get("vehicle-1")["psids"], serde_json::json!(["0x20"]));
    assert_eq!(get("uav-0")["psids"], serde_json::json!(["0x20", "0x83"]));
    assert_eq!(
        get("rsu-1")["psids"],
        serde_json::json!(["0x20", "0x82", "0x83"])
    );
    assert_eq!(root["psids"], serde_json::json!([]));
    // Five years for end entities (5 * 8760 h).
    let v = get("vehicle-0");
    assert_eq!(
        v["valid_to"]["time32"].as_u64().unwrap() - v["valid_from"]["time32"].as_u64().unwrap(),
        5 * 8_760 * 3_600
    );
}

#[test]
fn init_is_deterministic_in_the_seed_and_defaults_to_four_vehicles_and_one_rsu() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    assert!(init(&a, &["--seed", "3"]).status.success());
    assert!(init(&b, &["--seed", "3"]).status.success());
    assert!(init(&c, &["--seed", "4"]).status.success());
    let names = files(&a);
    assert_eq!(names.len(), 2 * (2 + 1 + 1 + 4), "{names:?}");
    assert!(names.contains(&"vehicle-3.oer".to_owned()));
    assert!(!names.contains(&"vehicle-4.oer".to_owned()));
    assert!(!names.contains(&"rsu-1.oer".to_owned()));
    for name in &names {
        let read = |d: &Path| std::fs::read(d.join(name)).unwrap();
        assert_eq!(read(&a), read(&b), "{name}: same seed, same bytes");
        assert_ne!(read(&a), read(&c), "{name}: another seed");
    }
}

#[test]
fn init_refuses_a_non_empty_folder_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("notes.txt"), "mine").unwrap();
    let out = init(tmp.path(), &[]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("not empty"), "{stderr}");
    assert_eq!(files(tmp.path()), ["notes.txt"]);
    let out = init(tmp.path(), &["--force"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(tmp.path().join("root.oer").exists());
    assert_eq!(
        std::fs::read(tmp.path().join("notes.txt")).unwrap(),
        b"mine"
    );
}

#[test]
fn show_refuses_what_is_not_a_certificate_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(init(tmp.path(), &[]).status.success());
    let truncated = tmp.path().join("short.oer");
    let bytes = std::fs::read(tmp.path().join("rsu-0.oer")).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() - 1]).unwrap();
    for (file, expect) in [
        (truncated, "not a COER certificate"),
        (tmp.path().join("rsu-0.key.pem"), "not a COER certificate"),
        (tmp.path().join("absent.oer"), "missing"),
    ] {
        let out = v2x(&["pki", "show", file.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{}", file.display());
        assert!(out.stdout.is_empty());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(expect), "{stderr}");
        assert!(stderr.contains(file.file_name().unwrap().to_str().unwrap()));
    }
}

#[test]
fn init_without_a_seed_takes_its_keys_from_the_os() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, seeded) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("seeded"),
    );
    for dir in [&a, &b] {
        let out = init(dir, &[]);
        assert!(out.status.success());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("OS's random source"), "{stderr}");
        assert!(!stderr.contains("seed"), "{stderr}");
    }
    let out = init(&seeded, &["--seed", "1"]);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("seed 1")
            && stderr.contains("reproducible")
            && stderr.contains("tests only"),
        "{stderr}"
    );
    // No two folders share a key or a certificate: not each other's, not
    // the seed-1 PKI the default used to be.
    for name in files(&a) {
        let read = |d: &Path| std::fs::read(d.join(&name)).unwrap();
        assert_ne!(read(&a), read(&b), "{name}: two draws");
        assert_ne!(read(&a), read(&seeded), "{name}: the seed-1 PKI");
    }
    assert_eq!(
        show(&a.join("vehicle-0.oer"))["issuer"],
        show(&a.join("aa.oer"))["id"]
    );
}

#[cfg(unix)]
#[test]
fn init_force_does_not_follow_a_symlink_planted_at_its_temporary_name() {
    use std::os::unix::fs::{symlink, PermissionsExt};
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("pki");
    let outside = tmp.path().join("outside");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let stolen = outside.join("root.key.pem");
    symlink(&stolen, dir.join(".root.key.pem.tmp")).unwrap();
    let out = init(&dir, &["--force"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !stolen.exists(),
        "the root CA's key was written outside the folder"
    );
    assert!(std::fs::read_dir(&outside).unwrap().next().is_none());
    let key = std::fs::symlink_metadata(dir.join("root.key.pem")).unwrap();
    assert!(key.file_type().is_file());
    assert_eq!(key.permissions().mode() & 0o777, 0o600);
    assert!(!files(&dir).iter().any(|n| n.ends_with(".tmp")));
}

#[test]
fn init_refuses_counts_that_do_not_fit_before_writing_anything() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("pki");
    for (flag, value) in [
        ("--vehicles", "4294967295"),
        ("--vehicles", "100002"),
        ("--rsus", "4294967295"),
        ("--rsus", "10001"),
    ] {
        let out = init(&dir, &[flag, value]);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(flag), "{flag} {value}: {stderr}");
        assert!(!dir.exists(), "{flag} {value}: nothing written");
    }
}
