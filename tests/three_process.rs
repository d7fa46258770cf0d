//! The system as separate processes: `rsu-emulator --role rsu`,
//! `rsu-emulator --role uav` and `obu-agent` on quick.toml over UDP
//! multicast, inside a private network namespace the test makes itself
//! (`unshare -rn`, then `lo` up), so no datagram can leave the machine.
//!
//! The emulator binaries are built by `cargo test --workspace` (their
//! packages have integration tests) next to the `v2x` binary.

mod support;

use support::{in_netns, root, sibling_bin, wait};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde_json::Value;

/// Three "hosts" on one machine: three private network namespaces, each
/// with one veth (`eth0`, 192.0.2.11-13/24, the documentation range) whose
/// peer is a port of the bridge `br0` in this test's own namespace (the
/// fourth); no route leads anywhere else. Each namespace is held by a
/// `sleep` this test started and kills.
struct Hosts {
    holders: Vec<std::process::Child>,
}

impl Hosts {
    const ADDRS: [&'static str; 3] = ["192.0.2.11", "192.0.2.12", "192.0.2.13"];

    fn new() -> Hosts {
        ip(&[
            "link",
            "add",
            "br0",
            "type",
            "bridge",
            "mcast_snooping",
            "0",
        ]);
        ip(&["link", "set", "br0", "up"]);
        let own_ns = std::fs::read_link("/proc/self/ns/net").unwrap();
        let mut holders = Vec::new();
        for (i, addr) in Self::ADDRS.iter().enumerate() {
            let holder = Command::new("unshare")
                .args(["-n", "sleep", "600"])
                .stdin(Stdio::null())
                .spawn()
                .expect("unshare -n (util-linux)");
            let pid = holder.id().to_string();
            let ns = format!("/proc/{pid}/ns/net");
            let deadline = std::time::Instant::now() + Duration::from_secs(5);
            while std::fs::read_link(&ns).ok().is_none_or(|n| n == own_ns) {
                assert!(
                    std::time::Instant::now() < deadline,
                    "host {i}: no namespace"
                );
                std::thread::sleep(Duration::from_millis(5));
            }
            holders.push(holder);
            let port = format!("vh{i}");
            ip(&[
                "link", "add", &port, "type", "veth", "peer", "name", "eth0", "netns", &pid,
            ]);
            ip(&["link", "set", &port, "master", "br0", "up"]);
            for args in [
                vec!["link", "set", "lo", "up"],
                vec!["addr", "add", &format!("{addr}/24"), "dev", "eth0"],
                vec!["link", "set", "eth0", "up"],
            ] {
                nsenter_ip(&pid, &args);
            }
        }
        Hosts { holders }
    }

    /// `bin` to run in host `i`'s namespace, on its address.
    fn command(&self, i: usize, bin: &Path) -> Command {
        let mut cmd = Command::new("nsenter");
        cmd.args(["-t", &self.holders[i].id().to_string(), "-n", "--"])
            .arg(bin)
            .args(["--iface", Self::ADDRS[i]]);
        cmd
    }

    /// Host `i`'s view of its interfaces and routes.
    fn describe(&self, i: usize) -> String {
        let pid = self.holders[i].id().to_string();
        let out = Command::new("nsenter")
            .args(["-t", &pid, "-n", "--", "ip", "-br", "addr"])
            .output()
            .unwrap();
        let routes = Command::new("nsenter")
            .args(["-t", &pid, "-n", "--", "ip", "route"])
            .output()
            .unwrap();
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&routes.stdout)
        )
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for h in &mut self.holders {
            let _ = h.kill();
            let _ = h.wait();
        }
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("ip (iproute2)");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn nsenter_ip(pid: &str, args: &[&str]) {
    let out = Command::new("nsenter")
        .args(["-t", pid, "-n", "--", "ip"])
        .args(args)
        .output()
        .expect("nsenter (util-linux)");
    assert!(
        out.status.success(),
        "host {pid}: ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

struct Run {
    metrics: Value,
    /// Each extra agent's metrics.json, in the order given.
    others: Vec<Value>,
    pcaps: Vec<PathBuf>,
    logs: String,
}

/// One more `obu-agent` beside the ego's: its node id and scenario
/// overrides.
struct Agent<'a> {
    id: u32,
    sets: &'a [String],
}

/// Runs the three processes on quick.toml at `--time-scale` `scale` with
/// `sets`, all in `dir`.
fn three_processes(dir: &Path, scale: f64, sets: &[&str]) -> Run {
    three_processes_on(dir, scale, sets, None)
}

/// As [`three_processes`]; with `hosts`, the RSU, the UAV and the agent each
/// run in their own host namespace, on its address.
fn three_processes_on(dir: &Path, scale: f64, sets: &[&str], hosts: Option<&Hosts>) -> Run {
    processes_on(dir, scale, sets, hosts, &[])
}

/// As [`three_processes_on`], with `agents` more `obu-agent`s (named
/// `obu-<id>`, on the host of the ego's agent).
fn processes_on(
    dir: &Path,
    scale: f64,
    sets: &[&str],
    hosts: Option<&Hosts>,
    agents: &[Agent<'_>],
) -> Run {
    let start_at = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
        + 800;
    let common = |cmd: &mut Command| {
        cmd.current_dir(root())
            .args([
                "--scenario",
                "scenarios/quick.toml",
                "--time-scale",
                &scale.to_string(),
            ])
            // Signed on the keys every process derives from run.seed: a
            // closed test on loopback in a namespace.
            .arg("--insecure-seeded-keys")
            .args(["--start-at", &start_at.to_string()]);
        for s in sets {
            cmd.args(["--set", s]);
        }
    };
    let spawn = |bin: &str, extra: &[&str], name: &str| {
        let host = ["rsu", "uav", "obu"]
            .iter()
            .position(|n| name.starts_with(n))
            .unwrap();
        let mut cmd = match hosts {
            Some(h) => h.command(host, &sibling_bin(bin)),
            None => Command::new(sibling_bin(bin)),
        };
        cmd.args(extra);
        common(&mut cmd);
        cmd.arg("--pcap").arg(dir.join(format!("{name}.pcap")));
        cmd.arg("--out").arg(dir.join(name));
        cmd.stdout(std::fs::File::create(dir.join(format!("{name}.out"))).unwrap());
        cmd.stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap());
        cmd.stdin(Stdio::null());
        cmd.spawn()
            .unwrap_or_else(|e| panic!("starting {bin}: {e}"))
    };
    let rsu = spawn("rsu-emulator", &["--role", "rsu"], "rsu");
    let uav = spawn("rsu-emulator", &["--role", "uav"], "uav");
    let obu = spawn("obu-agent", &[], "obu");
    let names: Vec<String> = agents.iter().map(|a| format!("obu-{}", a.id)).collect();
    let others: Vec<_> = agents
        .iter()
        .zip(&names)
        .map(|(a, name)| {
            let mut extra = vec!["--id".to_string(), a.id.to_string()];
            for s in a.sets {
                extra.extend(["--set".to_string(), s.clone()]);
            }
            let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
            spawn("obu-agent", &extra, name)
        })
        .collect();
    // quick.toml lasts 110 s of scenario time.
    let limit = Duration::from_secs_f64(110.0 / scale + 60.0);
    let obu_status = wait(obu, "obu-agent", limit);
    let other_status: Vec<_> = others
        .into_iter()
        .zip(&names)
        .map(|(child, name)| (name, wait(child, name, limit)))
        .collect();
    let rsu_status = wait(rsu, "rsu-emulator --role rsu", limit);
    let uav_status = wait(uav, "rsu-emulator --role uav", limit);
    let mut logs = String::new();
    let all = ["rsu", "uav", "obu"]
        .into_iter()
        .chain(names.iter().map(String::as_str));
    for name in all {
        for ext in ["out", "log"] {
            let text =
                std::fs::read_to_string(dir.join(format!("{name}.{ext}"))).unwrap_or_default();
            logs.push_str(&format!("--- {name}.{ext}\n{text}"));
        }
    }
    assert!(
        obu_status.success(),
        "obu-agent failed: {obu_status}\n{logs}"
    );
    assert!(
        rsu_status.success(),
        "rsu-emulator rsu failed: {rsu_status}\n{logs}"
    );
    assert!(
        uav_status.success(),
        "rsu-emulator uav failed: {uav_status}\n{logs}"
    );
    for (name, status) in other_status {
        assert!(status.success(), "{name} failed: {status}\n{logs}");
    }
    let read = |name: &str| -> Value {
        let path = dir.join(name).join("metrics.json");
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let metrics = read("obu");
    let others = names.iter().map(|n| read(n)).collect();
    Run {
        metrics,
        others,
        pcaps: ["rsu", "uav", "obu"]
            .iter()
            .map(|n| dir.join(format!("{n}.pcap")))
            .collect(),
        logs,
    }
}

fn tshark_protocols(pcap: &Path) -> Vec<String> {
    let out = Command::new("tshark")
        .arg("-r")
        .arg(pcap)
        .args(["-T", "fields", "-e", "frame.protocols"])
        .output()
        .expect("tshark must be installed (.ci/run installs it)");
    assert!(
        out.status.success(),
        "tshark: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Per frame: the 1609.2 content choice path, signer choice, digest and
/// signature s, as tshark's ieee1609dot2 dissector reads them.
fn tshark_signed(pcap: &Path) -> Vec<[String; 4]> {
    let out = Command::new("tshark")
        .arg("-r")
        .arg(pcap)
        .args(["-T", "fields", "-E", "separator=|"])
        .args(["-e", "ieee1609dot2.content", "-e", "ieee1609dot2.signer"])
        .args(["-e", "ieee1609dot2.digest", "-e", "ieee1609dot2.sSig"])
        .output()
        .expect("tshark must be installed (.ci/run installs it)");
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let mut f = l.split('|').map(str::to_owned);
            std::array::from_fn(|_| f.next().unwrap_or_default())
        })
        .collect()
}

/// Every frame of `pcap` is signedData with embedded unsecured data, its
/// signer a digest (8 octets) or a certificate, with a P-256 signature;
/// the certificate form is the rarer (J2945/1: once a second).
fn assert_signed(pcap: &Path) {
    let rows = tshark_signed(pcap);
    let (mut certificate, mut digest) = (0, 0);
    for [content, signer, id, s] in &rows {
        assert_eq!(content, "1,0", "{}: not signedData", pcap.display());
        match signer.as_str() {
            "0" => {
                digest += 1;
                assert_eq!(id.len(), 16, "{}: digest {id}", pcap.display());
            }
            "1" => certificate += 1,
            other => panic!("{}: signer {other}", pcap.display()),
        }
        // Our frames carry one signature; a certificate adds its issuer's.
        let last = s.rsplit(',').next().unwrap();
        assert_eq!(last.len(), 64, "{}: sSig {s}", pcap.display());
    }
    assert!(
        certificate >= 1,
        "{}: no certificate signer",
        pcap.display()
    );
    assert!(
        digest > certificate,
        "{}: {digest} digests, {certificate} certificates",
        pcap.display()
    );
}

#[test]
fn three_processes_on_a_lossy_link_meet_the_queue() {
    in_netns("three_processes_on_a_lossy_link_meet_the_queue", || {
        let dir = tempfile::tempdir().unwrap();
        let run = three_processes(dir.path(), 10.0, &["link.loss=0.2"]);
        let m = &run.metrics;
        let senders = &m["messages"]["senders"];
        for (id, kind) in [("1", "rsu"), ("2", "uav_obu")] {
            let s = &senders[id];
            assert_eq!(s["kind"], kind, "sender {id}: {m:#}\n{}", run.logs);
            assert!(
                s["accepted"].as_u64().unwrap_or(0) > 100,
                "sender {id}: {s:#}"
            );
            assert!(s["age_ms_p99"].as_f64().is_some(), "sender {id}: {s:#}");
        }
        assert!(
            m["activation_time_s"].is_number(),
            "DSH never activated: {m:#}\n{}",
            run.logs
        );
        let v_boq = m["speed_at_boq_mps"]
            .as_f64()
            .expect("the car reached the BOQ");
        assert!((v_boq - 5.0).abs() < 1.0, "speed at the BOQ {v_boq} m/s");
        // The 20 % loss was applied by the receivers' link models.
        let out = std::fs::read_to_string(dir.path().join("obu.out")).unwrap();
        assert!(out.contains("random_loss="), "{out}");
        for pcap in &run.pcaps {
            let protocols = tshark_protocols(pcap);
            assert!(
                protocols.len() > 100,
                "{}: {} frames",
                pcap.display(),
                protocols.len()
            );
            for p in &protocols {
                assert_eq!(
                    p,
                    "radiotap:wlan_radio:wlan:llc:wsmp:ieee1609dot2",
                    "{}",
                    pcap.display()
                );
            }
            assert_signed(pcap);
        }
        // Signed by default, and everything the agent used verified.
        let v = &m["messages"]["verify"];
        let verified = v["verified"].as_u64().unwrap_or(0);
        assert!(verified > 200, "verify counters: {v:#}");
        assert_eq!(
            m["messages"]["accepted"].as_u64(),
            Some(verified),
            "accepted but not verified: {m:#}"
        );
        let dropped = &m["messages"]["dropped"];
        assert!(
            dropped.get("spdu_crypto_verification_failure").is_none(),
            "{dropped:#}"
        );
        // On seed-derived keys by --insecure-seeded-keys: each process
        // warned at start, and the agent's metrics.json says so.
        for name in ["rsu", "uav", "obu"] {
            let log = std::fs::read_to_string(dir.path().join(format!("{name}.log"))).unwrap();
            assert!(
                log.contains("WARN") && log.contains("--insecure-seeded-keys"),
                "{name}.log: {log}"
            );
        }
        assert_eq!(m["keys"], "seeded", "{m:#}");
    });
}

#[test]
fn three_processes_on_the_channel_model_share_one_channel() {
    in_netns(
        "three_processes_on_the_channel_model_share_one_channel",
        || {
            let dir = tempfile::tempdir().unwrap();
            let run = three_processes(dir.path(), 10.0, &["link.model=channel"]);
            let m = &run.metrics;
            assert!(
                m["activation_distance_m"].as_f64().is_some(),
                "no activation: {m:#}\n{}",
                run.logs
            );
            for id in ["1", "2"] {
                let s = &m["messages"]["senders"][id];
                assert!(
                    s["accepted"].as_u64().unwrap_or(0) > 100,
                    "sender {id}: {s:#}"
                );
            }
            println!("agent's link: {:#}", m["link"]);
            // Every BSM of the agent went through channel access.
            let access = &m["link"]["access"];
            assert_eq!(
                access["frames"].as_u64(),
                m["messages"]["bsm_sent"].as_u64(),
                "{:#}",
                m["link"]
            );
            // Its channel busy ratio, measured from what it heard and sent
            // (its own BSMs alone are busy 0.2 % of the time; the RSU's and
            // the UAV's frames add some): above 0, far below saturation.
            let windows = access["busy_windows"].as_u64().unwrap();
            let busy = access["busy_us"].as_u64().unwrap() as f64 / (windows as f64 * 1e5);
            println!("agent's channel busy ratio {busy:.4} over {windows} windows");
            assert!(windows > 50, "{access:#}");
            assert!(busy > 0.001 && busy < 0.2, "{access:#}");
            // Nothing lost but to the channel and the radio (range, fading).
            let dropped = m["link"]["dropped"].as_object().unwrap();
            for reason in dropped.keys() {
                assert!(
                    [
                        "collision",
                        "half_duplex",
                        "below_sensitivity",
                        "shutdown_pending"
                    ]
                    .contains(&reason.as_str()),
                    "{reason}: {:#}",
                    m["link"]
                );
            }
        },
    );
}

/// SAE J2945/1 congestion control in the agent over UDP: five agents 20 m
/// apart (the ego's and four more, ids 101-104) on the channel model, each
/// with `[congestion] algorithm = "j2945_1"`: each one's control hears the
/// others' BSMs (its vehicle density) and its radio's channel busy ratio,
/// measured over UDP. Four neighbours are far below the 25 that would
/// stretch the 100 ms inter-transmit time, so the ITT stays 100 ms.
/// Seven debug-build processes on two cores: at time scale 10 their loops
/// fell seconds behind.
const SCALE_J2945: f64 = 5.0;

#[test]
fn agents_with_j2945_congestion_control_over_udp() {
    in_netns("agents_with_j2945_congestion_control_over_udp", || {
        let dir = tempfile::tempdir().unwrap();
        let sets: Vec<Vec<String>> = (1..=4)
            .map(|k| vec![format!("ego.start_m={}", -20.0 * f64::from(k))])
            .collect();
        let agents: Vec<Agent<'_>> = sets
            .iter()
            .enumerate()
            .map(|(k, sets)| Agent {
                id: 101 + k as u32,
                sets,
            })
            .collect();
        let run = processes_on(
            dir.path(),
            SCALE_J2945,
            // Unsecured: seven debug-build processes verifying every
            // signed frame at time scale 10 need more than two cores.
            &[
                "link.model=channel",
                "congestion.algorithm=j2945_1",
                "security.mode=unsecured",
            ],
            None,
            &agents,
        );
        for (name, m) in std::iter::once(("obu", &run.metrics)).chain(
            ["obu-101", "obu-102", "obu-103", "obu-104"]
                .into_iter()
                .zip(&run.others),
        ) {
            let cc = &m["messages"]["congestion"];
            println!(
                "{name}: congestion {cc}, link access {}",
                m["link"]["access"]
            );
            let f = |k: &str| {
                cc[k]
                    .as_f64()
                    .unwrap_or_else(|| panic!("{name} {k}: {m:#}"))
            };
            // Every BSM it sent, it scheduled.
            assert_eq!(
                cc["bsms"].as_u64(),
                m["messages"]["bsm_sent"].as_u64(),
                "{name}"
            );
            // About 10 Hz over the minute or so each one drives (fewer
            // when its loop falls behind: a late BSM is not made up).
            assert!(f("bsms") > 300.0, "{name}: {cc}\n{}", run.logs);
            // It heard the others (smoothed density, 2 s time constant, at
            // most the 4 within 100 m) and the channel busy.
            assert!(
                f("density_max") > 2.0 && f("density_max") <= 4.0 + 1e-9,
                "{name}: {cc}"
            );
            assert!(f("cbp_max") > 0.0 && f("cbp_max") < 0.2, "{name}: {cc}");
            let itt = f("itt_ms_sum") / f("bsms");
            assert!((itt - 100.0).abs() < 0.5, "{name}: mean ITT {itt} ms");
            assert!(
                m["speed_at_boq_mps"].as_f64().is_some(),
                "{name} never reached the BOQ"
            );
        }
    });
}

#[test]
fn three_processes_agree_with_v2x_run_on_activation() {
    in_netns("three_processes_agree_with_v2x_run_on_activation", || {
        let dir = tempfile::tempdir().unwrap();
        let run = three_processes(dir.path(), 10.0, &[]);
        let separate = run.metrics["activation_distance_m"]
            .as_f64()
            .unwrap_or_else(|| panic!("no activation: {}", run.logs));
        let out = dir.path().join("v2x-run");
        let status = Command::new(env!("CARGO_BIN_EXE_v2x"))
            .current_dir(root())
            .args(["run", "scenarios/quick.toml", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let profile = "single-sigmoid"; // quick.toml's dsh.profile
        let m: Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(profile).join("metrics.json")).unwrap(),
        )
        .unwrap();
        let in_process = m["activation_distance_m"].as_f64().unwrap();
        // One broadcast interval (100 ms) of travel at the activation speed.
        let v0 = m["activation_speed_mps"].as_f64().unwrap();
        let tolerance = v0 * 0.1;
        assert!(
            (separate - in_process).abs() <= tolerance,
            "activation {separate} m (three processes) vs {in_process} m (v2x run), tolerance {tolerance} m"
        );
    });
}

#[test]
fn message_ages_at_time_scale_one_are_the_configured_latency() {
    in_netns(
        "message_ages_at_time_scale_one_are_the_configured_latency",
        || {
            let dir = tempfile::tempdir().unwrap();
            // 15 s of the scenario in real time: reception starts at 5 s.
            let run = three_processes(
                dir.path(),
                1.0,
                &["link.jitter_ms=0", "link.latency_ms=3", "run.duration_s=15"],
            );
            let senders = &run.metrics["messages"]["senders"];
            for id in ["1", "2"] {
                let s = &senders[id];
                assert!(
                    s["accepted"].as_u64().unwrap_or(0) > 50,
                    "sender {id}: {s:#}\n{}",
                    run.logs
                );
                // Aged from the SPDU's microsecond generationTime.
                let p50 = s["age_ms_p50"].as_f64().unwrap();
                assert!(
                    (p50 - 3.0).abs() <= 0.1,
                    "sender {id}: median age {p50} ms against a 3 ms link: {s:#}\n{}",
                    run.logs
                );
                let p99 = s["age_ms_p99"].as_f64().unwrap();
                eprintln!("sender {id}: message age p50 {p50} ms, p99 {p99} ms");
                assert!(p99 >= 3.0, "sender {id}: delivered early: {s:#}");
            }
        },
    );
}

#[test]
fn three_hosts_on_a_bridge_agree_with_one_host() {
    in_netns("three_hosts_on_a_bridge_agree_with_one_host", || {
        let one = tempfile::tempdir().unwrap();
        let on_one = three_processes(one.path(), 10.0, &[]);
        let hosts = Hosts::new();
        let three = tempfile::tempdir().unwrap();
        let on_three = three_processes_on(three.path(), 10.0, &[], Some(&hosts));
        let describe = (0..3)
            .map(|i| hosts.describe(i))
            .collect::<Vec<_>>()
            .join("\n");
        let m = &on_three.metrics;
        for id in ["1", "2"] {
            let s = &m["messages"]["senders"][id];
            assert!(
                s["accepted"].as_u64().unwrap_or(0) > 100,
                "sender {id} across the bridge: {s:#}\n{describe}\n{}",
                on_three.logs
            );
        }
        // The vehicle's BSMs crossed the other way, to the RSU's host.
        assert!(
            on_three.logs.contains("BSMs from 1 vehicle(s)"),
            "{}",
            on_three.logs
        );
        let get = |m: &Value, k: &str| {
            m[k].as_f64()
                .unwrap_or_else(|| panic!("{k} missing: {m:#}"))
        };
        let (d1, d3) = (
            get(&on_one.metrics, "activation_distance_m"),
            get(m, "activation_distance_m"),
        );
        let v0 = get(m, "activation_speed_mps");
        // One broadcast interval (100 ms) of travel, as between one host and v2x run.
        assert!(
            (d1 - d3).abs() <= v0 * 0.1,
            "activation {d3} m on three hosts vs {d1} m on one"
        );
        let (v1, v3) = (
            get(&on_one.metrics, "speed_at_boq_mps"),
            get(m, "speed_at_boq_mps"),
        );
        assert!(
            (v1 - v3).abs() <= 0.2,
            "speed at the BOQ {v3} m/s on three hosts vs {v1} m/s on one"
        );
        eprintln!(
            "one host: activation {d1} m, BOQ {v1} m/s; three hosts: activation {d3} m, BOQ {v3} m/s"
        );
    });
}
