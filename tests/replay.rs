//! `v2x replay`: the real binary replays `pcaps/` captures to a UDP
//! receiver on 127.0.0.1 (a real socket) while dumpcap records the
//! datagrams on `lo` with kernel timestamps, and as link frames on a
//! multicast group, each inside a private network namespace. The frames
//! must arrive intact and in capture-time order, each interval on the wire
//! within 1 ms of the capture's (divided by `--speed`); `--speed 2` halves
//! the spacing. Needs dumpcap (Wireshark's, installed with tshark).

mod support;

use support::{in_netns, pcap_packets, pcap_wsms, root, wait, Collector};

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::Value;

fn v2x() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_v2x"));
    cmd.current_dir(root());
    cmd
}

/// The merged frames of `pcaps`: (time, source MAC, WSM), by time, stable.
fn merged(pcaps: &[&str], limit: usize) -> Vec<(Duration, [u8; 6], Vec<u8>)> {
    let mut all: Vec<_> = pcaps
        .iter()
        .flat_map(|p| pcap_wsms(&root().join(p)))
        .collect();
    all.sort_by_key(|f| f.0);
    all.truncate(limit);
    all
}

/// Replays `pcaps` at `speed` to a receiver in wsmp form, with dumpcap
/// capturing the datagrams on `lo` (kernel timestamps: the receiving
/// test's own scheduling on a busy machine does not count), and returns
/// the spacing errors (ms): each interval on the wire minus the capture's
/// interval / speed.
fn spacing_errors_ms(dir: &Path, pcaps: &[&str], limit: usize, speed: f64) -> Vec<f64> {
    let frames = merged(pcaps, limit);
    let collector = Collector::start();
    let port = collector.port();
    let wire = dir.join(format!("wire-{speed}.pcap"));
    let log = dir.join(format!("dumpcap-{speed}.log"));
    let dumpcap = Command::new("dumpcap")
        .args([
            "-q",
            "-P",
            "-i",
            "lo",
            "-f",
            &format!("udp dst port {port}"),
            "-w",
        ])
        .arg(&wire)
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("dumpcap (Wireshark's) must be installed");
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("Capturing on")
    {
        assert!(
            std::time::Instant::now() < deadline,
            "dumpcap did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // "Capturing on" comes a moment before the filter is in place.
    std::thread::sleep(Duration::from_millis(500));
    let out = v2x()
        .arg("replay")
        .args(pcaps)
        .args(["--to", &format!("wsmp:127.0.0.1:{port}")])
        .args(["--speed", &speed.to_string(), "--limit", &limit.to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(Duration::from_millis(500));
    // SIGINT (by its pid) so that it flushes the capture.
    let pid = dumpcap.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    wait(dumpcap, "dumpcap", Duration::from_secs(10));
    let got = collector.finish();
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("replay report: {report}");
    assert_eq!(report["frames"], limit);
    assert_eq!(report["sinks"][0]["sent"], limit, "{report}");
    assert_eq!(got.len(), frames.len(), "every frame arrived");
    for (i, ((_, d), (_, _, wsm))) in got.iter().zip(&frames).enumerate() {
        assert_eq!(d, wsm, "frame {i}: the WSM, intact, in order");
    }
    // The wire: Ethernet (lo) + IPv4 + UDP, then the WSM.
    let on_wire: Vec<(Duration, Vec<u8>)> = pcap_packets(&wire)
        .into_iter()
        .map(|(timestamp, data)| {
            let ihl = usize::from(data[14] & 0x0F) * 4;
            (timestamp, data[14 + ihl + 8..].to_vec())
        })
        .collect();
    let dumpcap_log = std::fs::read_to_string(&log).unwrap_or_default();
    assert_eq!(
        on_wire.len(),
        frames.len(),
        "dumpcap saw every datagram: {dumpcap_log}"
    );
    for (i, ((_, d), (_, _, wsm))) in on_wire.iter().zip(&frames).enumerate() {
        assert_eq!(d, wsm, "frame {i} on the wire");
    }
    on_wire
        .windows(2)
        .zip(frames.windows(2))
        .map(|(g, f)| {
            let sent = (g[1].0.as_secs_f64() - g[0].0.as_secs_f64()) * 1000.0;
            let captured = (f[1].0.as_secs_f64() - f[0].0.as_secs_f64()) * 1000.0 / speed;
            sent - captured
        })
        .collect()
}

fn summary(errors: &[f64]) -> (f64, f64) {
    let mut abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
    abs.sort_by(f64::total_cmp);
    (abs[abs.len() / 2], abs[abs.len() - 1])
}

#[test]
fn replay_keeps_the_spacing_and_speed_2_halves_it() {
    in_netns("replay_keeps_the_spacing_and_speed_2_halves_it", || {
        let tmp = tempfile::tempdir().unwrap();
        let pcaps = ["pcaps/rsu-1.pcap", "pcaps/uav-2.pcap"];
        let limit = 200;
        let frames = merged(&pcaps, limit);
        let span = (frames[limit - 1].0 - frames[0].0).as_secs_f64();
        assert!(span > 2.0, "a capture span worth measuring: {span} s");
        for speed in [1.0, 2.0] {
            let errors = spacing_errors_ms(tmp.path(), &pcaps, limit, speed);
            let (p50, max) = summary(&errors);
            let within = errors.iter().filter(|e| e.abs() <= 1.0).count();
            println!("--speed {speed}: {limit} frames over {span:.3} s captured, spacing error p50 {p50:.3} ms, max {max:.3} ms, {within}/{} within 1 ms", errors.len());
            // Within 1 ms but for the odd interval when the replayer is held
            // back (another process on both cores, or the VM's scheduling: a
            // clean CI run once had 4 of 199 at 1.0-1.2 ms, one beside a
            // release build 10): a scheduling delay moves one frame (two
            // intervals), never the schedule, which the median and the
            // total span below check.
            assert!(p50 <= 0.5, "--speed {speed}: median spacing error {p50} ms");
            assert!(
                within * 100 >= errors.len() * 90,
                "--speed {speed}: only {within} of {} intervals within 1 ms",
                errors.len()
            );
            assert!(max <= 10.0, "--speed {speed}: spacing error up to {max} ms");
            // The whole run spans the capture's span / speed (at 2: half).
            let total: f64 = errors.iter().sum();
            assert!(
                total.abs() <= 1.0,
                "--speed {speed}: span off by {total} ms"
            );
        }
    });
}

#[test]
fn replay_to_multicast_emits_our_link_frames() {
    in_netns("replay_to_multicast_emits_our_link_frames", || {
        let group: std::net::Ipv4Addr = "239.255.0.77".parse().unwrap();
        let socket = std::net::UdpSocket::bind("0.0.0.0:0").unwrap();
        socket
            .join_multicast_v4(&group, &std::net::Ipv4Addr::LOCALHOST)
            .unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let port = socket.local_addr().unwrap().port();
        let limit = 60;
        let frames = merged(&["pcaps/uav-2.pcap"], limit);
        let out = v2x()
            .args(["replay", "pcaps/uav-2.pcap", "--to", "multicast"])
            .args(["--group", &group.to_string(), "--port", &port.to_string()])
            .args(["--position", "40.0,-82.99,60", "--speed", "4"])
            .args(["--limit", &limit.to_string()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(report["multicast"]["sent"], limit, "{report}");
        let mut buf = vec![0u8; 65_536];
        for (i, (_, mac, wsm)) in frames.iter().enumerate() {
            let n = socket
                .recv(&mut buf)
                .unwrap_or_else(|e| panic!("frame {i}: {e}"));
            let frame = v2x_radio::LinkFrame::new_checked(&buf[..n]).expect("a link frame");
            assert_eq!(frame.payload(), &wsm[..], "frame {i}");
            let id = u32::from_be_bytes([mac[2], mac[3], mac[4], mac[5]]);
            assert_eq!(frame.sender().0, id, "frame {i}: sender from the MAC");
            assert!((frame.position().lat_deg - 40.0).abs() < 1e-6);
            assert!((frame.position().lon_deg + 82.99).abs() < 1e-6);
        }
        // Missing --position is refused, not guessed.
        let out = v2x()
            .args(["replay", "pcaps/uav-2.pcap", "--to", "multicast"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("--position"));
    });
}

#[test]
fn replay_refuses_what_is_not_a_radiotap_capture() {
    let out = v2x()
        .args(["replay", "README.md", "--to", "v2xhub"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a pcap"));
    let out = v2x()
        .args(["replay", "pcaps/rsu-1.pcap", "--to", "udp:127.0.0.1:1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A capture with an hour between two frames and a last record cut short
/// (a writer killed mid-record): the hour is shortened to `--max-gap` and
/// counted, the cut record ends the capture and is counted, and absurd
/// `--speed` and `--max-gap` values are refused before anything is sent.
#[test]
fn replay_shortens_long_gaps_and_reads_up_to_a_cut_record() {
    use pcap_file::pcap::{PcapPacket, PcapReader, PcapWriter};
    let src = std::fs::File::open(root().join("pcaps/rsu-1.pcap")).unwrap();
    let mut reader = PcapReader::new(src).unwrap();
    let header = reader.header();
    let mut packets = Vec::new();
    while let Some(p) = reader.next_packet() {
        packets.push(p.unwrap().into_owned());
        if packets.len() == 2 {
            break;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gap.pcap");
    {
        let mut w = PcapWriter::with_header(std::fs::File::create(&path).unwrap(), header).unwrap();
        let t0 = packets[0].timestamp;
        for (i, p) in packets.iter().enumerate() {
            let at = t0 + Duration::from_secs(3600 * i as u64);
            w.write_packet(&PcapPacket::new(at, p.orig_len, &p.data))
                .unwrap();
        }
    }
    // A third record whose header promises more octets than follow.
    let mut bytes = std::fs::read(&path).unwrap();
    let whole = bytes.len();
    let third = &std::fs::read(root().join("pcaps/rsu-1.pcap")).unwrap()[24..24 + 16 + 10];
    bytes.extend_from_slice(third);
    assert!(bytes.len() > whole);
    std::fs::write(&path, &bytes).unwrap();

    let sink = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("wsmp:{}", sink.local_addr().unwrap());
    let started = std::time::Instant::now();
    let out = v2x()
        .arg("replay")
        .arg(&path)
        .args(["--to", &to, "--max-gap", "0.2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the hour was waited out"
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["frames"], 2, "{report}");
    assert_eq!(report["gaps_shortened"], 1, "{report}");
    assert_eq!(report["truncated_captures"], 1, "{report}");
    assert!(report["duration_s"].as_f64().unwrap() < 5.0, "{report}");

    for bad in [
        ["--speed", "1e-300"],
        ["--speed", "inf"],
        ["--max-gap", "0"],
        ["--max-gap", "1e9"],
    ] {
        let out = v2x()
            .arg("replay")
            .arg(&path)
            .args(["--to", &to])
            .args(bad)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{bad:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(bad[0]), "{bad:?}: {err}");
    }
}
