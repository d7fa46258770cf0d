//! The queue warning as a J2735 TravelerInformation (issue 14, docs/messages.md):
//! senders with `messages = ["tim"]` drive DSH as their QueueWarnings do; a
//! real TIM that is no queue advisory is counted `not_a_queue_advisory`;
//! tshark reads the TIM frames' WSMP (PSID 0x83) in the pcaps `v2x run`
//! writes, and `v2x decode --input pcap` decodes them whole.

use std::path::{Path, PathBuf};
use std::process::Command;

use dsh::Profile;
use obu_agent::{ObuNode, ObuParams, EGO_ID};
use serde_json::Value;
use v2x_codec::Message;
use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, TxMeta};
use v2x_scenario::Scenario;
use v2x_sim::run_profile;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scenario(name: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(&root().join("scenarios").join(name), &sets).unwrap()
}

const TIM_ONLY: [&str; 2] = [r#"rsu.0.messages=["tim"]"#, r#"uav.messages=["tim"]"#];

/// The same scenario with QueueWarnings and with TIMs only: DSH activates
/// within one broadcast interval of travel of the same place and meets the
/// queue at queue speed.
fn same_dsh(name: &str, extra: &[&str]) {
    let base = scenario(name, extra);
    let sets: Vec<&str> = extra.iter().copied().chain(TIM_ONLY).collect();
    let tim = scenario(name, &sets);
    let profile = Profile::SingleSigmoid;
    let a = run_profile(&base, profile, false).unwrap();
    let b = run_profile(&tim, profile, false).unwrap();
    let (ea, eb) = (a.emulation.unwrap(), b.emulation.unwrap());

    for s in &eb.senders {
        assert!(s.stats.tims_sent > 100, "{name}: {s:?}");
        assert_eq!(s.stats.queue_warnings_sent, 0, "{name}");
        assert_eq!(s.stats.speed_harmonizations_sent, 0, "{name}");
        assert_eq!(s.stats.encode_errors, 0, "{name}");
    }
    let m = &eb.messages;
    assert_eq!(
        m.dropped.by_name("not_a_queue_advisory"),
        0,
        "{name}: {m:?}"
    );
    assert!(m.accepted > 100, "{name}: {m:?}");
    for (id, s) in &m.senders {
        if *id != EGO_ID.0 {
            assert!(
                matches!(s.kind.as_deref(), Some("rsu" | "uav_obu")),
                "{name}: sender {id} {s:?}"
            );
        }
    }

    let (ma, mb) = (&ea.metrics, &eb.metrics);
    let v0 = base.ego.speed_mps;
    let interval_s = base.rsu[0].tx_interval_ms as f64 / 1000.0;
    let pa = ma
        .activation_position_m
        .expect("DSH activates with QueueWarnings");
    let pb = mb.activation_position_m.expect("DSH activates with TIMs");
    assert!(
        (pa - pb).abs() <= v0 * interval_s + 1e-6,
        "{name}: activation at {pa} m with QueueWarnings, {pb} m with TIMs"
    );
    // The TIM carries the queue speed in whole mph (0.22 m/s at most off).
    let q = base.queue.speed_mps;
    let vb = mb.speed_at_boq_mps.expect("reaches the queue");
    let va = ma.speed_at_boq_mps.unwrap();
    assert!(
        (vb - q).abs() <= 0.5,
        "{name}: {vb} m/s at the BOQ, queue {q}"
    );
    assert!(
        (vb - va).abs() <= 0.3,
        "{name}: {vb} vs {va} m/s at the BOQ"
    );
}

#[test]
fn quick_with_tims_drives_dsh_as_with_queue_warnings() {
    same_dsh("quick.toml", &[]);
}

#[test]
fn mil_with_tims_drives_dsh_as_with_queue_warnings() {
    // mil.toml has no UAV: give it one, in both runs.
    same_dsh("mil.toml", &["uav.id=2"]);
}

#[test]
fn a_real_tim_is_not_a_queue_advisory() {
    let path = root().join("../shared/vectors/tim_hex.txt");
    let text = std::fs::read_to_string(&path).unwrap();
    let s = scenario("quick.toml", &[]);
    let epoch = Instant::from_millis(1_700_000_000_000);
    let mut obu = ObuNode::new(ObuParams::from_scenario(
        &s,
        Profile::SingleSigmoid,
        EGO_ID,
        epoch,
    ));
    let mut n = 0;
    for (i, line) in text.lines().filter(|l| !l.trim().is_empty()).enumerate() {
        let message = v2x_codec::decode(&hex::decode(line.trim()).unwrap()).unwrap();
        assert!(matches!(message, Message::TravelerInformation(_)));
        let meta = TxMeta {
            sender: NodeId(7),
            seq: i as u32,
            tx_time: epoch,
            position: GeoPos::new(40.0, -83.0),
            tx_power_dbm: 20.0,
            channel: 172,
        };
        let wsm = v2x_node::wsm::build_wsm(&meta, v2x_codec::PSID_TIM, &message).unwrap();
        obu.handle_receive(epoch, &RxInfo::new(&meta, epoch, None), &wsm);
        n += 1;
    }
    let m = obu.message_stats();
    assert_eq!(n, 15);
    assert_eq!(m.received, 15);
    assert_eq!(m.accepted, 0);
    assert_eq!(m.dropped.by_name("not_a_queue_advisory"), 15, "{m:?}");
    assert_eq!(m.dropped.total(), 15, "{m:?}");
}

fn tshark(pcap: &Path) -> Vec<(String, String)> {
    let out = Command::new("tshark")
        .arg("-r")
        .arg(pcap)
        .args(["-T", "fields", "-e", "frame.protocols", "-e", "wsmp.psid"])
        .output()
        .expect("tshark must be installed (.ci/run installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (p, psid) = l.split_once('\t').unwrap_or((l, ""));
            (p.to_owned(), psid.to_owned())
        })
        .collect()
}

#[test]
fn tshark_reads_the_tim_frames_and_v2x_decode_decodes_them() {
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_v2x"));
    cmd.current_dir(root())
        .args(["run", "scenarios/quick.toml", "--profile", "step"]);
    for s in TIM_ONLY {
        cmd.args(["--set", s]);
    }
    let out = cmd.arg("--out").arg(tmp.path()).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    for node in ["rsu-1", "uav-2"] {
        let pcap = tmp.path().join(format!("step/pcap/{node}.pcap"));
        let frames = tshark(&pcap);
        // What the sender sent (TIMs) and heard (the ego's BSMs).
        let tims: Vec<_> = frames.iter().filter(|(_, p)| p == "0x00000083").collect();
        let bsms = frames.iter().filter(|(_, p)| p == "0x00000020").count();
        assert!(tims.len() > 100, "{node}: {} TIM frames", tims.len());
        assert_eq!(tims.len() + bsms, frames.len(), "{node}: {frames:?}");
        for (protocols, _) in &tims {
            assert!(
                protocols.starts_with("radiotap:wlan_radio:wlan:llc:wsmp"),
                "{node}: {protocols}"
            );
        }

        let out = Command::new(env!("CARGO_BIN_EXE_v2x"))
            .args(["decode", "--input", "pcap"])
            .arg(&pcap)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines: Vec<Value> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), frames.len(), "{node}: one line per frame");
        let decoded: Vec<&Value> = lines
            .iter()
            .filter(|v| v["type"] == "TravelerInformation")
            .collect();
        assert_eq!(decoded.len(), tims.len(), "{node}");
        for v in decoded {
            let items = &v["data_frames"][0]["content"]["items"];
            assert_eq!(items[0]["itis"], 259, "{node}: {v}");
            assert!(v["data_frames"][0]["regions"][0]["anchor"].is_object());
        }
    }
}
