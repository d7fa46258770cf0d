//! `--forward SINK`, end to end, in a private network namespace: the real
//! `rsu-emulator` (RSU with TIM and SpeedHarmonization; UAV with QueueWarning)
//! and `obu-agent` on quick.toml over UDP multicast, each forwarding what it
//! accepts to test receivers on 127.0.0.1 (real UDP sockets), one per form
//! and preset, and to a port nothing listens on.
//!
//! Every receiver applies the ODE's start-flag rule (`support::ode`, read
//! from the ODE's UDP receivers) and must find every datagram's
//! MessageFrame intact, of the type its filter admits; the datagrams are
//! exactly the node's accepted receptions (in its capture) in the sink's
//! form; each sink's `sent` is what arrived; the dead sink only counts
//! failures (`connection_refused`); and the run's results match a run
//! without sinks. Needs the emulator binaries (`cargo build -p
//! v2x-emulators`).

mod support;

use support::{free_port, in_netns, ode, pcap_wsms, root, sibling_bin, wait, Collector};

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde_json::Value;

/// The sinks each forwarding node gets: form or preset, the messageIds the
/// test's ODE-rule receiver looks for, and the messageIds it may see.
const SINKS: [(&str, &[u16], &[u16]); 7] = [
    ("bare", &ode::OURS, &ode::OURS),
    ("dot2", &ode::OURS, &ode::OURS),
    ("wsmp", &ode::OURS, &ode::OURS),
    ("ode-bsm", &[20], &[20]),
    ("ode-tim", &[31], &[31]),
    ("ode-generic", &ode::GENERIC, &ode::GENERIC),
    ("v2xhub", &ode::OURS, &ode::OURS),
];

const SCALE: f64 = 10.0;
const RSU_SENDS: &str = r#"rsu.0.messages=["speed_harmonization","tim"]"#;

struct Node {
    collectors: Vec<Collector>,
    dead: u16,
}

/// Per sink, the datagrams it received.
type PerSink = Vec<Vec<Vec<u8>>>;

/// Runs the three processes (with sinks on the RSU and the OBU when
/// `forward`); what the RSU's and the OBU's sinks got, and the logs.
fn run(dir: &Path, forward: bool) -> (PerSink, PerSink, String) {
    let start_at = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
        + 800;
    let mut nodes: Vec<Node> = ["rsu", "obu"]
        .into_iter()
        .map(|_| Node {
            collectors: if forward {
                SINKS.iter().map(|_| Collector::start()).collect()
            } else {
                Vec::new()
            },
            dead: free_port(),
        })
        .collect();
    let spawn = |bin: &str, extra: &[&str], name: &str, node: Option<&Node>| {
        let mut cmd = Command::new(sibling_bin(bin));
        cmd.current_dir(root())
            .args(extra)
            .args(["--scenario", "scenarios/quick.toml"])
            .arg("--insecure-seeded-keys")
            .args(["--time-scale", &SCALE.to_string()])
            .args(["--start-at", &start_at.to_string()])
            .args(["--set", RSU_SENDS]);
        if let Some(node) = node {
            for ((form, ..), c) in SINKS.iter().zip(&node.collectors) {
                cmd.args(["--forward", &format!("{form}:127.0.0.1:{}", c.port())]);
            }
            cmd.args(["--forward", &format!("bare:127.0.0.1:{}", node.dead)]);
        }
        cmd.arg("--pcap").arg(dir.join(format!("{name}.pcap")));
        cmd.arg("--out").arg(dir.join(name));
        cmd.stdout(std::fs::File::create(dir.join(format!("{name}.out"))).unwrap());
        cmd.stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap());
        cmd.stdin(Stdio::null());
        cmd.spawn().unwrap()
    };
    let sinks = |i: usize| forward.then(|| &nodes[i]);
    let rsu = spawn("rsu-emulator", &["--role", "rsu"], "rsu", sinks(0));
    let uav = spawn("rsu-emulator", &["--role", "uav"], "uav", None);
    let obu = spawn("obu-agent", &[], "obu", sinks(1));
    let limit = Duration::from_secs_f64(110.0 / SCALE + 60.0);
    let statuses = [
        wait(obu, "obu-agent", limit),
        wait(rsu, "rsu-emulator --role rsu", limit),
        wait(uav, "rsu-emulator --role uav", limit),
    ];
    let mut logs = String::new();
    for name in ["rsu", "uav", "obu"] {
        for ext in ["out", "log"] {
            let text =
                std::fs::read_to_string(dir.join(format!("{name}.{ext}"))).unwrap_or_default();
            logs.push_str(&format!("--- {name}.{ext}\n{text}"));
        }
    }
    for s in statuses {
        assert!(s.success(), "a process failed: {s}\n{logs}");
    }
    let mut got = Vec::new();
    for node in nodes.drain(..) {
        got.push(
            node.collectors
                .into_iter()
                .map(|c| c.finish().into_iter().map(|(_, d)| d).collect())
                .collect(),
        );
    }
    let obu = got.pop().unwrap();
    let rsu = got.pop().unwrap();
    (rsu, obu, logs)
}

/// The WSMs `node` (MAC `02:00:` + id) received, in its capture's order.
fn received(pcap: &Path, id: u32) -> Vec<Vec<u8>> {
    let own = v2x_io::pcap::node_mac(v2x_node::NodeId(id));
    pcap_wsms(pcap)
        .into_iter()
        .filter(|(_, source, _)| *source != own)
        .map(|(_, _, wsm)| wsm)
        .collect()
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Whether every datagram of `sub` is one of `all`, each at most as often.
fn sub_multiset(sub: &[Vec<u8>], all: &[Vec<u8>]) -> bool {
    let mut left: std::collections::HashMap<&[u8], usize> = std::collections::HashMap::new();
    for a in all {
        *left.entry(a.as_slice()).or_default() += 1;
    }
    sub.iter().all(|s| match left.get_mut(s.as_slice()) {
        Some(n) if *n > 0 => {
            *n -= 1;
            true
        }
        _ => false,
    })
}

/// Checks one node's sinks against its capture and its counters.
fn check_node(
    what: &str,
    got: &[Vec<Vec<u8>>],
    received: &[Vec<u8>],
    accepted: u64,
    all_accepted: bool,
    sinks: &Value,
    logs: &str,
) {
    use v2x_io::forward::{wsm_parts, Form};
    let sinks = sinks
        .as_array()
        .unwrap_or_else(|| panic!("{what}: no forward stats\n{logs}"));
    assert_eq!(sinks.len(), SINKS.len() + 1, "{what}: {sinks:#?}");
    for (i, ((form, look_for, admitted), datagrams)) in SINKS.iter().zip(got).enumerate() {
        let stats = &sinks[i];
        assert!(stats["sink"].as_str().unwrap().starts_with(form), "{stats}");
        assert_eq!(stats["sent"], datagrams.len(), "{what} {form}: {stats}");
        assert_eq!(stats["failed"], 0, "{what} {form}: {stats}");
        assert_eq!(stats["misframed"], 0, "{what} {form}: {stats}");
        // What it must have got: each accepted reception its filter admits,
        // in its form.
        let form_of = match *form {
            "bare" | "ode-bsm" | "v2xhub" => Form::Bare,
            "wsmp" => Form::Wsmp,
            _ => Form::Dot2,
        };
        let expected: Vec<Vec<u8>> = received
            .iter()
            .filter_map(|wsm| {
                let p = wsm_parts(wsm).unwrap();
                admitted
                    .contains(&p.message_id)
                    .then(|| p.form(form_of).0.to_vec())
            })
            .collect();
        // Verifying nodes serve their senders in turn (the receive queue):
        // each sender's order is kept, not the order across senders.
        assert!(
            sub_multiset(datagrams, &expected),
            "{what} {form}: not among the accepted receptions"
        );
        if all_accepted {
            assert_eq!(
                datagrams.len(),
                expected.len(),
                "{what} {form}: every accepted reception"
            );
        }
        for (k, d) in datagrams.iter().enumerate() {
            let (id, frame) = ode::frame(d, look_for).unwrap_or_else(|| {
                panic!("{what} {form} #{k}: no start flag in {}", hex::encode(d))
            });
            assert!(admitted.contains(&id), "{what} {form} #{k}: type {id}");
            let wire = v2x_codec::decode_frame(&frame)
                .unwrap_or_else(|e| panic!("{what} {form} #{k}: {e}: {}", hex::encode(&frame)));
            assert_eq!(wire.message_id(), id, "{what} {form} #{k}");
            if *form == "v2xhub" || form_of == Form::Bare {
                // V2X Hub takes a datagram starting 0x00 as UPER, whole.
                assert_eq!(d[0], 0x00);
                assert_eq!(&frame, d, "{what} {form} #{k}");
            }
        }
    }
    // Everything accepted reached the catch-all sinks.
    for form in ["bare", "dot2", "wsmp", "v2xhub"] {
        let i = SINKS.iter().position(|s| s.0 == form).unwrap();
        assert_eq!(got[i].len() as u64, accepted, "{what} {form}");
    }
    // The dead sink: nothing sent, every datagram refused and counted.
    let dead = &sinks[SINKS.len()];
    assert_eq!(dead["sent"], 0, "{what}: {dead}");
    assert_eq!(dead["failed"], accepted, "{what}: {dead}");
    assert_eq!(
        dead["errors"]["connection_refused"], accepted,
        "{what}: {dead}"
    );
}

#[test]
fn nodes_forward_what_they_accept_to_every_sink() {
    in_netns("nodes_forward_what_they_accept_to_every_sink", || {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("forward");
        std::fs::create_dir_all(&dir).unwrap();
        let (rsu_got, obu_got, logs) = run(&dir, true);

        let rsu_file = json(&dir.join("rsu/sender.json"));
        let stats = &rsu_file["stats"];
        let rsu_received = received(&dir.join("rsu.pcap"), 1);
        let dropped = stats["dropped"]
            .as_object()
            .map_or(0, |d| d.values().map(|v| v.as_u64().unwrap()).sum::<u64>());
        assert_eq!(stats["received"], rsu_received.len(), "{stats}");
        let rsu_accepted = rsu_received.len() as u64 - dropped;
        assert!(rsu_accepted > 100, "{stats}\n{logs}");
        let all = dropped == 0;
        check_node(
            "rsu",
            &rsu_got,
            &rsu_received,
            rsu_accepted,
            all,
            &rsu_file["forward"],
            &logs,
        );
        // BSMs from the OBU, QueueWarnings from the UAV.
        let bsm = SINKS.iter().position(|s| s.0 == "ode-bsm").unwrap();
        assert!(rsu_got[bsm].len() > 50, "{}", rsu_got[bsm].len());

        let metrics = json(&dir.join("obu/metrics.json"));
        let obu_accepted = metrics["messages"]["accepted"].as_u64().unwrap();
        assert!(obu_accepted > 100, "{metrics:#}\n{logs}");
        let obu_received = received(&dir.join("obu.pcap"), 100);
        check_node(
            "obu",
            &obu_got,
            &obu_received,
            obu_accepted,
            false,
            &metrics["forward"],
            &logs,
        );
        let tim = SINKS.iter().position(|s| s.0 == "ode-tim").unwrap();
        let generic = SINKS.iter().position(|s| s.0 == "ode-generic").unwrap();
        assert!(
            obu_got[tim].len() > 50,
            "TIMs from the RSU: {}",
            obu_got[tim].len()
        );
        // The ODE's generic receiver gets the TIMs, not our test messages.
        assert_eq!(obu_got[generic].len(), obu_got[tim].len());
        assert!(
            logs.contains("; forward bare:127.0.0.1:") && logs.contains("connection_refused="),
            "the summary line names the sinks\n{logs}"
        );

        // The same run without sinks: the same results.
        let base_dir = tmp.path().join("plain");
        std::fs::create_dir_all(&base_dir).unwrap();
        let _ = run(&base_dir, false);
        let base = json(&base_dir.join("obu/metrics.json"));
        assert!(base.get("forward").is_none());
        let d = |m: &Value| m["activation_distance_m"].as_f64().unwrap();
        let v0 = base["activation_speed_mps"].as_f64().unwrap();
        assert!(
            (d(&metrics) - d(&base)).abs() <= 2.0 * v0 * 0.1,
            "activation {} m with sinks, {} m without",
            d(&metrics),
            d(&base)
        );
        let v = |m: &Value| m["speed_at_boq_mps"].as_f64().unwrap();
        assert!(
            (v(&metrics) - v(&base)).abs() < 0.5,
            "{} vs {}",
            v(&metrics),
            v(&base)
        );
        let accepted = |m: &Value| m["messages"]["accepted"].as_f64().unwrap();
        assert!(
            (accepted(&metrics) / accepted(&base) - 1.0).abs() < 0.05,
            "accepted {} with sinks, {} without",
            accepted(&metrics),
            accepted(&base)
        );
    });
}
