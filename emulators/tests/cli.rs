//! The `rsu-emulator` and `obu-agent` command lines: the flags of DESIGN.md
//! section 6 and clear errors for bad input. (Their runs on the network are
//! in the workspace tests `tests/three_process.rs`, `tests/hostile.rs` and
//! `tests/faults.rs`.)

use std::path::Path;
use std::process::Command;

const RSU: &str = env!("CARGO_BIN_EXE_rsu-emulator");
const OBU: &str = env!("CARGO_BIN_EXE_obu-agent");

/// Runs `bin` with `args` from the workspace root; (success, stderr).
fn run(bin: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(bin)
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `bin` refuses `args`, and its error mentions `needle`.
fn refuses(bin: &str, args: &[&str], needle: &str) {
    let (ok, err) = run(bin, args);
    assert!(!ok, "{bin} {args:?} succeeded");
    assert!(err.contains(needle), "{bin} {args:?}: {err}");
}

#[test]
fn bad_values_exit_2_before_anything_runs() {
    for bin in [RSU, OBU] {
        for (args, needle) in [
            (&["--time-scale", "1e20"][..], "--time-scale"),
            (&["--time-scale", "1e-22"], "--time-scale"),
            (
                &["--start-at", "0", "--time-scale", "20000"],
                "--time-scale",
            ),
            (&["--start-at", "0"], "--start-at"),
            (&["--set", "uav.speed_mps=nan"], "uav.speed_mps"),
        ] {
            let out = Command::new(bin)
                .args(["--scenario", "scenarios/quick.toml"])
                .args(args)
                .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{bin} {args:?}: {err}");
            assert!(err.contains(needle), "{bin} {args:?}: {err}");
        }
    }
}

fn help_lists(bin: &str, own: &str) {
    let out = Command::new(bin).arg("--help").output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8(out.stdout).unwrap();
    for flag in [
        own,
        "--scenario",
        "--group",
        "--iface",
        "--port",
        "--pcap",
        "--time-scale",
        "--start-at",
        "--set",
        "--out",
    ] {
        assert!(help.contains(flag), "{flag} missing from --help:\n{help}");
    }
}

#[test]
fn help_lists_the_shared_flags() {
    help_lists(RSU, "--role");
    help_lists(OBU, "--profile");
}

#[test]
fn rsu_bad_input_is_a_clear_error() {
    refuses(
        RSU,
        &["--scenario", "scenarios/no-such.toml"],
        "no-such.toml",
    );
    refuses(
        RSU,
        &["--role", "uav", "--scenario", "scenarios/mil.toml"],
        "no [uav]",
    );
    refuses(
        RSU,
        &["--role", "plane", "--scenario", "scenarios/mil.toml"],
        "plane",
    );
    refuses(
        RSU,
        &["--scenario", "scenarios/mil.toml", "--time-scale", "0"],
        "--time-scale",
    );
}

#[test]
fn obu_bad_input_is_a_clear_error() {
    refuses(
        OBU,
        &["--scenario", "scenarios/mil.toml", "--profile", "fast"],
        "fast",
    );
    refuses(
        OBU,
        &["--scenario", "scenarios/mil.toml", "--set", "link.loss=1.5"],
        "link.loss",
    );
}

#[test]
fn ideal_information_is_refused_with_the_alternative() {
    for bin in [RSU, OBU] {
        refuses(
            bin,
            &[
                "--scenario",
                "scenarios/quick.toml",
                "--set",
                "link.model=ideal",
            ],
            "unit-disk",
        );
    }
}

#[test]
fn sumo_traffic_is_refused_with_the_alternative() {
    for bin in [RSU, OBU] {
        refuses(bin, &["--scenario", "scenarios/sumo.toml"], "(v2x run)");
        refuses(
            bin,
            &[
                "--scenario",
                "scenarios/sumo.toml",
                "--set",
                "ego.engine=\"sumo\"",
            ],
            "engine = \"sumo\"",
        );
    }
}

#[test]
fn signing_on_seed_derived_keys_is_refused_without_the_flag() {
    for (bin, role) in [
        (RSU, &["--role", "rsu"][..]),
        (RSU, &["--role", "uav"]),
        (OBU, &[]),
    ] {
        let mut args = role.to_vec();
        args.extend(["--scenario", "scenarios/quick.toml"]);
        refuses(bin, &args, "--insecure-seeded-keys");
        refuses(bin, &args, "run.seed");
    }
    // A folder without this node's own certificate: its key would be
    // derived from run.seed too.
    let dir = tempfile::tempdir().unwrap();
    let pki = v2x_security::Pki::random().unwrap();
    let uav = vec![("uav-0".to_owned(), pki.issue(v2x_security::Role::Uav, 0))];
    v2x_sim::pki_files::write_pki(dir.path(), &pki, &uav).unwrap();
    let folder = dir.path().to_str().unwrap();
    let with = |role: &'static [&'static str]| {
        let mut args = role.to_vec();
        args.extend(["--scenario", "scenarios/quick.toml", "--pki", folder]);
        args
    };
    refuses(RSU, &with(&["--role", "rsu"]), "no rsu-0.oer");
    refuses(OBU, &with(&[]), "no vehicle-0.oer");
    // The UAV's too: a folder with rsu-0 and vehicle-0 but no uav-0.
    let dir = tempfile::tempdir().unwrap();
    let others = vec![
        ("rsu-0".to_owned(), pki.issue(v2x_security::Role::Rsu, 0)),
        (
            "vehicle-0".to_owned(),
            pki.issue(v2x_security::Role::Vehicle, 0),
        ),
    ];
    v2x_sim::pki_files::write_pki(dir.path(), &pki, &others).unwrap();
    let args = [
        "--role",
        "uav",
        "--scenario",
        "scenarios/quick.toml",
        "--pki",
        dir.path().to_str().unwrap(),
    ];
    refuses(RSU, &args, "no uav-0.oer");
    refuses(RSU, &args, "--insecure-seeded-keys");
    // Unsecured runs sign nothing: no refusal on keys (they fail later, on
    // a missing [[rsu]] 5, for this test to stay off the network).
    refuses(
        RSU,
        &[
            "--role",
            "rsu",
            "--index",
            "5",
            "--scenario",
            "scenarios/quick.toml",
            "--set",
            "security.mode=unsecured",
        ],
        "no [[rsu]] number 5",
    );
}

#[test]
fn help_names_the_insecure_flag() {
    for bin in [RSU, OBU] {
        let out = Command::new(bin).arg("--help").output().unwrap();
        let help = String::from_utf8(out.stdout).unwrap();
        assert!(help.contains("--insecure-seeded-keys"), "{help}");
    }
}
