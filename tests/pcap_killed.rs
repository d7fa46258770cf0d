//! `--pcap` of an emulator process killed mid-run (SIGKILL, no chance to
//! flush), in a private network namespace: the real `rsu-emulator` and
//! `obu-agent` on quick.toml, faster than real time so that both send and
//! receive hundreds of frames a second, are killed together at several
//! moments once their captures are well under way. Every capture left
//! behind must be whole records only: its length is exactly 24 plus the sum
//! of 16 + incl_len over its records, tshark reads it without calling it
//! cut short, and `v2x decode` decodes every record. Needs the emulator
//! binaries (`cargo build -p v2x-emulators`) and tshark (.ci/run installs
//! it; the test fails, never skips, without it).

mod support;

use support::{in_netns, root, sibling_bin};

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const SCALE: f64 = 20.0;
/// Octets each capture must hold before the kill clock starts: several
/// times a `BufWriter`'s 8 KiB, so that a buffered writer would have handed
/// the file records split at its buffer's end.
const UNDER_WAY: u64 = 24 * 1024;

/// The records of a classic pcap (either byte order) as their `incl_len`s;
/// `Err` names the first octet that is not a whole record.
fn record_lengths(bytes: &[u8]) -> Result<Vec<usize>, String> {
    let big = match bytes.get(..4) {
        Some([0xA1, 0xB2, 0xC3, 0xD4]) => true,
        Some([0xD4, 0xC3, 0xB2, 0xA1]) => false,
        other => return Err(format!("no pcap magic: {other:?}")),
    };
    if bytes.len() < 24 {
        return Err(format!("global header cut short at {} octets", bytes.len()));
    }
    let word = |at: usize| {
        let b: [u8; 4] = bytes[at..at + 4].try_into().unwrap();
        if big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    };
    let mut at = 24;
    let mut lengths = Vec::new();
    while at < bytes.len() {
        if bytes.len() - at < 16 {
            return Err(format!(
                "record {} at octet {at}: header cut short ({} of 16 octets)",
                lengths.len(),
                bytes.len() - at
            ));
        }
        let incl = word(at + 8) as usize;
        if incl == 0 || incl > 65535 || word(at + 12) as usize != incl {
            return Err(format!(
                "record {} at octet {at}: incl_len {incl}",
                lengths.len()
            ));
        }
        if bytes.len() - at - 16 < incl {
            return Err(format!(
                "record {} at octet {at}: packet cut short ({} of {incl} octets)",
                lengths.len(),
                bytes.len() - at - 16
            ));
        }
        lengths.push(incl);
        at += 16 + incl;
    }
    Ok(lengths)
}

fn len(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// Checks one capture left by a killed process; returns its record count.
fn check_capture(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let lengths = record_lengths(&bytes).unwrap_or_else(|e| {
        panic!(
            "{}: not whole records ({} octets): {e}",
            path.display(),
            bytes.len()
        )
    });
    assert_eq!(
        bytes.len(),
        24 + lengths.iter().map(|l| 16 + l).sum::<usize>(),
        "{}",
        path.display()
    );
    let tshark = Command::new("tshark")
        .arg("-r")
        .arg(path)
        .output()
        .expect("tshark must be installed (apt-get install tshark); .ci/run installs it");
    let stderr = String::from_utf8_lossy(&tshark.stderr);
    assert!(
        tshark.status.success() && !stderr.contains("cut short"),
        "tshark on {}: {}: {stderr}",
        path.display(),
        tshark.status
    );
    let frames = String::from_utf8_lossy(&tshark.stdout).lines().count();
    assert_eq!(frames, lengths.len(), "{}: tshark's frames", path.display());
    let decode = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(["decode", "--input", "pcap"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&decode.stderr);
    assert!(
        decode.status.success() && !stderr.contains("cut short"),
        "v2x decode {}: {stderr}",
        path.display()
    );
    let decoded = String::from_utf8_lossy(&decode.stdout).lines().count();
    assert_eq!(decoded, lengths.len(), "{}: decoded frames", path.display());
    lengths.len()
}

fn spawn(dir: &Path, bin: &str, role: &[&str], name: &str, start_at: u64) -> (Child, PathBuf) {
    let pcap = dir.join(format!("{name}.pcap"));
    let child = Command::new(sibling_bin(bin))
        .current_dir(root())
        .args(role)
        .args(["--scenario", "scenarios/quick.toml"])
        .arg("--insecure-seeded-keys")
        .args(["--time-scale", &SCALE.to_string()])
        .args(["--start-at", &start_at.to_string()])
        .arg("--pcap")
        .arg(&pcap)
        .arg("--out")
        .arg(dir.join(name))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap())
        .spawn()
        .unwrap();
    (child, pcap)
}

#[test]
fn captures_of_killed_emulators_hold_whole_records() {
    in_netns("captures_of_killed_emulators_hold_whole_records", || {
        let dir = tempfile::tempdir().unwrap();
        // Kill moments after the captures are under way; the clock's
        // nanoseconds move each a little from run to run.
        let jitter = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .subsec_nanos() as f64
            / 1e9
            * 0.1;
        for (round, after) in [0.3, 0.6, 0.9].into_iter().enumerate() {
            let after = Duration::from_secs_f64(after + jitter);
            let dir = dir.path().join(format!("round-{round}"));
            std::fs::create_dir(&dir).unwrap();
            let start_at = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap()
                .as_millis() as u64
                + 500;
            let mut nodes = [
                spawn(&dir, "rsu-emulator", &["--role", "rsu"], "rsu", start_at),
                spawn(&dir, "obu-agent", &[], "obu", start_at),
            ];
            let deadline = Instant::now() + Duration::from_secs(60);
            while nodes.iter().any(|(_, p)| len(p) < UNDER_WAY) {
                for (child, _) in &mut nodes {
                    if let Some(status) = child.try_wait().unwrap() {
                        let logs = std::fs::read_to_string(dir.join("rsu.log")).unwrap()
                            + &std::fs::read_to_string(dir.join("obu.log")).unwrap();
                        panic!("an emulator ended ({status}) before it was killed:\n{logs}");
                    }
                }
                assert!(
                    Instant::now() < deadline,
                    "the captures did not reach {UNDER_WAY} octets within 60 s: {:?}",
                    nodes.iter().map(|(_, p)| len(p)).collect::<Vec<_>>()
                );
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(after);
            // SIGKILL (Child::kill), both at once: no flush, no exit path.
            for (child, _) in &mut nodes {
                child.kill().unwrap();
            }
            for (child, pcap) in &mut nodes {
                let status = child.wait().unwrap();
                assert_eq!(
                    std::os::unix::process::ExitStatusExt::signal(&status),
                    Some(9),
                    "{status}"
                );
                let records = check_capture(pcap);
                assert!(records > 50, "{}: {records} records", pcap.display());
                eprintln!(
                    "round {round}: killed after {after:?} under way, {}: {records} whole records",
                    pcap.display()
                );
            }
        }
    });
}
