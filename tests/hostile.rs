//! Hostile input (issue 7, part 2), in a private network namespace the test
//! makes itself: while `rsu-emulator --role rsu`, `--role uav` and
//! `obu-agent` run quick.toml at `--time-scale 10`, the `flood` example
//! (`v2x-io/examples/flood.rs`) sends to the group as fast as it can for
//! several seconds: random bytes, truncated and bit-flipped valid frames,
//! wrong magic and version, unknown messageIds, implausible QueueWarnings
//! (BOQ behind FOQ, queue speed over the limit, positions 100 km away),
//! replays, and datagrams of 0 and 65,507 octets. The agent must keep its
//! control tick on time, its memory bounded, count every datagram in exactly
//! one bucket (delivered or dropped by reason), and still meet the queue
//! within 1 m/s of queue speed. The same for the RSU flooded with garbage
//! BSMs. The in-process tests at the end are the property tests of the
//! `link_frame` and `obu_datagram` fuzz targets on the stable toolchain.

mod support;

use support::{in_netns, root, sibling_bin, wait};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// One namespaced flood at a time: they compete for the same two cores.
const SCALE: f64 = 10.0;
/// Wall seconds of flooding: from before activation (scenario ~10 s) to past
/// the BOQ (scenario ~55 s).
const FLOOD_S: f64 = 7.0;

fn flood_bin() -> PathBuf {
    let v2x = PathBuf::from(env!("CARGO_BIN_EXE_v2x"));
    let dir = v2x.parent().unwrap().join("examples");
    let path = dir.join(format!("flood{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: run `cargo test --workspace` (it builds v2x-io's examples) or \
         `cargo build -p v2x-io --example flood`",
        path.display()
    );
    path
}

/// The namespace's UDP counters (`/proc/net/snmp`): what the kernel itself
/// dropped because a socket's receive buffer was full.
fn udp_snmp() -> (u64, u64) {
    let snmp = std::fs::read_to_string("/proc/net/snmp").unwrap_or_default();
    let mut lines = snmp.lines().filter(|l| l.starts_with("Udp:"));
    let (Some(names), Some(values)) = (lines.next(), lines.next()) else {
        return (0, 0);
    };
    let get = |key: &str| {
        names
            .split_whitespace()
            .position(|n| n == key)
            .and_then(|i| values.split_whitespace().nth(i))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    (get("InDatagrams"), get("RcvbufErrors"))
}

struct Flooded {
    obu: Value,
    rsu: Value,
    uav: Value,
    flood: String,
    logs: String,
    kernel_rcvbuf_errors: u64,
}

/// rsu + uav + obu on quick.toml, with `flood --target <target>` for
/// [`FLOOD_S`] wall seconds from the start, at [`SCALE`].
/// The processes run unsecured (`security.mode=unsecured`), so that every
/// frame reaches the plausibility checks; the flood sends every kind but
/// the live copies (`altered`, `replay_live`), which only signatures stop
/// (`signed_agent_refuses_altered_and_replayed_live_frames`).
fn flooded_run(dir: &Path, target: &str) -> Flooded {
    flooded_run_with(
        dir,
        target,
        &Plan {
            kinds: Some(UNSECURED_KINDS),
            rate: None,
            flood_s: FLOOD_S,
            scale: SCALE,
            sets: &["security.mode=unsecured"],
        },
    )
}

/// Every flood kind but the live copies.
const UNSECURED_KINDS: &str = "random,truncated,bitflip,bad_magic,bad_version,unknown_id,\
    boq_behind_foq,over_speed,far_away,replay,empty,max_size,distinct_ids";

/// How a flooded run is flooded.
struct Plan<'a> {
    /// Only these flood kinds (all when `None`).
    kinds: Option<&'a str>,
    /// Datagrams per second at most (as fast as it can when `None`).
    rate: Option<u32>,
    /// Wall seconds of flooding.
    flood_s: f64,
    /// Time scale of the run.
    scale: f64,
    /// Scenario overrides for every process.
    sets: &'a [&'a str],
}

/// As [`flooded_run`], flooded as `plan` says.
fn flooded_run_with(dir: &Path, target: &str, plan: &Plan<'_>) -> Flooded {
    let Plan {
        kinds,
        rate,
        flood_s,
        scale,
        sets,
    } = *plan;
    let start_at = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
        + 800;
    let (_, rcvbuf_before) = udp_snmp();
    let spawn = |bin: PathBuf, extra: &[&str], name: &str| {
        let mut cmd = Command::new(bin);
        cmd.current_dir(root())
            .args(extra)
            .args(["--scenario", "scenarios/quick.toml"])
            .arg("--insecure-seeded-keys")
            .args(sets.iter().flat_map(|s| ["--set", s]))
            .args(["--time-scale", &scale.to_string()])
            .args(["--start-at", &start_at.to_string()])
            .arg("--out")
            .arg(dir.join(name))
            .stdout(std::fs::File::create(dir.join(format!("{name}.out"))).unwrap())
            .stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap())
            .stdin(Stdio::null());
        cmd.spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"))
    };
    let rsu = spawn(sibling_bin("rsu-emulator"), &["--role", "rsu"], "rsu");
    let uav = spawn(sibling_bin("rsu-emulator"), &["--role", "uav"], "uav");
    let obu = spawn(sibling_bin("obu-agent"), &[], "obu");
    // At the lowest CPU priority: over the air the attacker has its own
    // CPU; here it shares two cores with the nodes it attacks, and must not
    // win by taking their CPU instead of by what it sends.
    let mut flood = Command::new("nice");
    flood
        .args(["-n", "19"])
        .arg(flood_bin())
        .args(["--target", target, "--duration-s", &flood_s.to_string()])
        .args(["--start-at", &start_at.to_string()])
        .args(["--time-scale", &scale.to_string()]);
    if let Some(kinds) = kinds {
        flood.args(["--kinds", kinds]);
    }
    if let Some(rate) = rate {
        flood.args(["--rate", &rate.to_string()]);
    }
    let flood = flood
        .stdout(std::fs::File::create(dir.join("flood.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("flood.log")).unwrap())
        .spawn()
        .expect("starting flood");
    let limit = Duration::from_secs_f64(110.0 / scale + 60.0);
    let flood_status = wait(flood, "flood", limit);
    let statuses = [
        ("obu-agent", wait(obu, "obu-agent", limit)),
        ("rsu", wait(rsu, "rsu-emulator --role rsu", limit)),
        ("uav", wait(uav, "rsu-emulator --role uav", limit)),
    ];
    let (_, rcvbuf_after) = udp_snmp();
    let mut logs = String::new();
    for name in ["rsu", "uav", "obu", "flood"] {
        for ext in ["out", "log"] {
            let text =
                std::fs::read_to_string(dir.join(format!("{name}.{ext}"))).unwrap_or_default();
            // The agent's log may be long under a flood; keep the tail.
            let tail: String = text
                .chars()
                .rev()
                .take(4000)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            logs.push_str(&format!("--- {name}.{ext}\n{tail}\n"));
        }
    }
    assert!(
        flood_status.success(),
        "flood failed: {flood_status}\n{logs}"
    );
    for (what, status) in statuses {
        assert!(
            status.success(),
            "{what} failed under the flood: {status}\n{logs}"
        );
    }
    let read = |p: PathBuf| -> Value {
        serde_json::from_str(
            &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}\n{logs}", p.display())),
        )
        .unwrap()
    };
    Flooded {
        obu: read(dir.join("obu/metrics.json")),
        rsu: read(dir.join("rsu/sender.json")),
        uav: read(dir.join("uav/sender.json")),
        flood: std::fs::read_to_string(dir.join("flood.out")).unwrap(),
        logs,
        kernel_rcvbuf_errors: rcvbuf_after.saturating_sub(rcvbuf_before),
    }
}

fn flood_count(out: &str, key: &str) -> u64 {
    out.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("flood printed no {key}=: {out}"))
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

fn dropped(v: &Value, kind: &str) -> u64 {
    u(&v[kind])
}

/// Every datagram the agent's socket read is in exactly one bucket.
fn assert_accounted(obu: &Value) {
    let link = &obu["link"];
    let link_dropped: u64 = link["dropped"]
        .as_object()
        .expect("link.dropped")
        .values()
        .map(u)
        .sum();
    assert_eq!(
        u(&link["received"]),
        u(&link["own"]) + u(&link["delivered"]) + link_dropped,
        "link counters do not add up: {link:#}"
    );
    let m = &obu["messages"];
    assert_eq!(
        u(&m["received"]),
        u(&link["delivered"]),
        "the agent handled {} frames, the link delivered {}",
        m["received"],
        link["delivered"]
    );
    let node_dropped: u64 = m["dropped"].as_object().unwrap().values().map(u).sum();
    assert_eq!(
        u(&m["received"]),
        u(&m["accepted"]) + node_dropped,
        "agent counters do not add up: {m:#}"
    );
}

#[test]
fn obu_agent_under_a_flood_keeps_working() {
    in_netns("obu_agent_under_a_flood_keeps_working", || {
        let dir = tempfile::tempdir().unwrap();
        let run = flooded_run(dir.path(), "obu");
        let (m, logs) = (&run.obu, &run.logs);
        let sent = flood_count(&run.flood, "total");
        let rate = flood_count(&run.flood, "rate_per_s");
        let rt = &m["runtime"];
        let link_dropped = &m["link"]["dropped"];
        let node_dropped = &m["messages"]["dropped"];
        println!(
            "FLOOD obu: sent {sent} datagrams ({rate}/s) for {FLOOD_S} s; kernel rcvbuf drops {}; \
             tick lateness p50 {} p99 {} max {} ms (wall, time scale {SCALE}); peak RSS {} KiB; \
             speed at BOQ {}; link {}; agent {}",
            run.kernel_rcvbuf_errors,
            rt["tick_lateness_ms_p50"],
            rt["tick_lateness_ms_p99"],
            rt["tick_lateness_ms_max"],
            rt["peak_rss_kib"],
            m["speed_at_boq_mps"],
            m["link"],
            m["messages"]["dropped"],
        );
        assert!(
            sent > 10_000,
            "the flood sent only {sent} datagrams\n{logs}"
        );
        // Every kind of hostile datagram was sent.
        for kind in [
            "random",
            "truncated",
            "bitflip",
            "bad_magic",
            "bad_version",
            "unknown_id",
            "boq_behind_foq",
            "over_speed",
            "far_away",
            "replay",
            "empty",
            "max_size",
            "distinct_ids",
        ] {
            assert!(flood_count(&run.flood, kind) > 100, "{kind}: {}", run.flood);
        }
        assert_accounted(m);
        // Each reached the agent and was counted under its own reason.
        for kind in ["link_bad_magic", "link_version", "link_truncated"] {
            assert!(
                dropped(link_dropped, kind) > 0,
                "link drop {kind}: {link_dropped:#}"
            );
        }
        for kind in [
            "decode_unknown_message_id",
            "implausible_boq_behind_foq",
            "implausible_queue_speed",
            "implausible_sender_far",
            "duplicate",
            "stale",
        ] {
            assert!(
                dropped(node_dropped, kind) > 0,
                "agent drop {kind}: {node_dropped:#}"
            );
        }
        let framing_or_decode: u64 = node_dropped
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, _)| k.starts_with("framing_") || k.starts_with("decode_"))
            .map(|(_, v)| u(v))
            .sum();
        assert!(framing_or_decode > 100, "{node_dropped:#}");
        // Valid messages still got through from both senders.
        for id in ["1", "2"] {
            let s = &m["messages"]["senders"][id];
            assert!(u(&s["accepted"]) > 50, "sender {id}: {s:#}\n{logs}");
        }
        // The task: meet the queue at queue speed.
        let v_boq = m["speed_at_boq_mps"]
            .as_f64()
            .unwrap_or_else(|| panic!("the car never reached the BOQ: {m:#}\n{logs}"));
        assert!(
            (v_boq - 5.0).abs() < 1.0,
            "speed at the BOQ {v_boq} m/s\n{logs}"
        );
        // The control loop stayed on time: p99 lateness within two 100 Hz
        // ticks of wall time (at time scale 10 a scenario tick is 1 ms of
        // wall time; the loop runs the ticks it missed, so the trajectory
        // is that of an on-time loop, only the information arrives later).
        let p99 = rt["tick_lateness_ms_p99"].as_f64().expect("tick lateness");
        assert!(
            p99 <= 20.0,
            "control tick lateness p99 {p99} ms wall\n{logs}"
        );
        assert!(u(&rt["ticks"]) > 0, "{rt:#}");
        // The car was driven to the end: one trajectory row per 10 ms control
        // step, 50 s or more of scenario. (The wake-ups counted in `ticks`
        // are fewer when the loop fell behind: a late wake-up runs the steps
        // it missed at once.)
        let trajectory = std::fs::read_to_string(dir.path().join("obu/trajectory.csv"))
            .expect("the agent's trajectory.csv");
        let steps = trajectory.lines().count().saturating_sub(1);
        assert!(steps > 5_000, "{steps} control steps, {rt:#}");
        // Memory bounded: 65,507-octet datagrams at full rate must not pile up.
        let rss = u(&rt["peak_rss_kib"]);
        assert!(rss > 0 && rss < 256 * 1024, "peak RSS {rss} KiB");
    });
}

#[test]
fn rsu_emulator_under_a_bsm_flood_keeps_broadcasting() {
    in_netns("rsu_emulator_under_a_bsm_flood_keeps_broadcasting", || {
        let dir = tempfile::tempdir().unwrap();
        let run = flooded_run(dir.path(), "rsu");
        let r = &run.rsu;
        let stats = &r["stats"];
        println!(
            "FLOOD rsu: sent {} datagrams ({}/s); kernel rcvbuf drops {}; RSU sent {} QW {} SH; \
             heard {} BSMs from the ego; tick lateness p99 {} ms max {} ms; peak RSS {} KiB; \
             link dropped {}; node dropped {}; received {} other heard {}",
            flood_count(&run.flood, "total"),
            flood_count(&run.flood, "rate_per_s"),
            run.kernel_rcvbuf_errors,
            stats["queue_warnings_sent"],
            stats["speed_harmonizations_sent"],
            stats["bsms_heard"]["100"],
            r["tick_lateness_ms_p99"],
            r["tick_lateness_ms_max"],
            r["peak_rss_kib"],
            r["link_dropped"],
            stats["dropped"],
            stats["received"],
            stats["other_heard"],
        );
        assert!(flood_count(&run.flood, "total") > 10_000, "{}", run.flood);
        // 110 s at 10 Hz: 1100 QueueWarnings; a late timer skips the
        // intervals it missed, so at least 91 % must still go out.
        let qw = u(&stats["queue_warnings_sent"]);
        assert!(
            (1000..=1101).contains(&qw),
            "{qw} QueueWarnings sent\n{}",
            run.logs
        );
        // The garbage BSMs were heard (as BSMs from unknown ids) and the
        // broken frames counted by reason; the ego's own BSMs still came in.
        assert!(u(&stats["bsms_heard"]["100"]) > 100, "{stats:#}");
        let heard: u64 = stats["bsms_heard"]
            .as_object()
            .unwrap()
            .values()
            .map(u)
            .sum();
        assert!(heard > u(&stats["bsms_heard"]["100"]) + 100, "{stats:#}");
        let node_dropped: u64 = stats["dropped"].as_object().unwrap().values().map(u).sum();
        assert!(node_dropped > 100, "{stats:#}");
        assert_eq!(
            u(&stats["received"]),
            u(&r["link_delivered"]),
            "the RSU handled what its link delivered"
        );
        // The node's bookkeeping stays bounded: `bsms_heard` is per sender.
        let senders = stats["bsms_heard"].as_object().unwrap().len();
        assert!(
            senders <= rsu_emulator::MAX_TRACKED_VEHICLES + 1,
            "{senders} BSM senders tracked"
        );
        let p99 = r["tick_lateness_ms_p99"].as_f64().expect("tick lateness");
        assert!(p99 <= 50.0, "tick lateness p99 {p99} ms wall");
        let rss = u(&r["peak_rss_kib"]);
        assert!(rss > 0 && rss < 256 * 1024, "peak RSS {rss} KiB");
        // And the agent next to it still met the queue.
        let v_boq = run.obu["speed_at_boq_mps"]
            .as_f64()
            .expect("reached the BOQ");
        assert!((v_boq - 5.0).abs() < 1.0, "speed at the BOQ {v_boq} m/s");
    });
}

/// Signed (the default): while the three processes run, the flood sends
/// the latest genuine frame it heard again at once, with bits of its
/// MessageFrame flipped (`altered`, as sender 9003) or unchanged
/// (`replay_live`, 9004), old frames again (`replay`) and unsigned
/// forgeries. No altered or forged frame is accepted, no genuine SPDU twice,
/// each refusal has its 1609.2 reason, and the car meets the queue.
#[test]
fn signed_agent_refuses_altered_and_replayed_live_frames() {
    in_netns(
        "signed_agent_refuses_altered_and_replayed_live_frames",
        || {
            let dir = tempfile::tempdir().unwrap();
            let plan = Plan {
                // Not `bitflip`: it also corrupts link headers, so that a genuine
                // signed frame arrives under a made-up sender id and is (rightly)
                // accepted; the unsecured flood covers it.
                kinds: Some("altered,replay_live,replay,boq_behind_foq,random"),
                rate: None,
                flood_s: FLOOD_S,
                scale: SCALE,
                sets: &[],
            };
            let run = flooded_run_with(dir.path(), "obu", &plan);
            let (m, logs) = (&run.obu, &run.logs);
            let node_dropped = &m["messages"]["dropped"];
            println!(
            "FLOOD signed: sent {} datagrams ({}/s), altered {}, replay_live {}; agent dropped {}; \
             verify {}; link dropped {}; kernel rcvbuf drops {}; tick lateness p99 {} ms; \
             speed at BOQ {}",
            flood_count(&run.flood, "total"),
            flood_count(&run.flood, "rate_per_s"),
            flood_count(&run.flood, "altered"),
            flood_count(&run.flood, "replay_live"),
            node_dropped,
            m["messages"]["verify"],
            m["link"]["dropped"],
            run.kernel_rcvbuf_errors,
            m["runtime"]["tick_lateness_ms_p99"],
            m["speed_at_boq_mps"],
        );
            for kind in ["altered", "replay_live", "replay"] {
                assert!(flood_count(&run.flood, kind) > 100, "{kind}: {}", run.flood);
            }
            assert_accounted(m);
            for reason in [
                "spdu_crypto_verification_failure",
                "spdu_relevance_replayed_spdu",
                "spdu_parsing_not_signed",
            ] {
                assert!(
                    dropped(node_dropped, reason) > 0,
                    "agent drop {reason}: {node_dropped:#}"
                );
            }
            // Nothing from any transmitter but the RSU, the UAV and the live
            // replayer was accepted; the replayer's only when the agent had
            // not got the genuine frame: 1609.2 takes such a copy for a relay. No genuine SPDU was
            // taken twice, no altered one at all.
            let senders = m["messages"]["senders"].as_object().unwrap();
            for (id, s) in senders {
                if !["1", "2", "9004"].contains(&id.as_str()) {
                    assert_eq!(u(&s["accepted"]), 0, "sender {id}: {s:#}");
                }
            }
            for id in ["9003", "9004"] {
                assert!(u(&senders[id]["received"]) > 100, "{id}: {:#}", senders[id]);
            }
            let sent = |v: &Value| {
                u(&v["stats"]["queue_warnings_sent"]) + u(&v["stats"]["speed_harmonizations_sent"])
            };
            let genuine = sent(&run.rsu) + sent(&run.uav);
            let taken: u64 = ["1", "2", "9004"]
                .iter()
                .map(|id| u(&senders[*id]["accepted"]))
                .sum();
            assert!(taken <= genuine, "{taken} accepted of {genuine} sent");
            assert_eq!(u(&m["messages"]["accepted"]), taken);
            assert_eq!(taken, u(&m["messages"]["verify"]["verified"]));
            assert!(u(&senders["1"]["accepted"]) > 50, "{:#}", senders["1"]);
            assert!(u(&senders["2"]["accepted"]) > 50, "{:#}", senders["2"]);
            let v = m["speed_at_boq_mps"].as_f64().expect("reached the BOQ");
            assert!((v - 5.0).abs() < 1.0, "speed at the BOQ {v} m/s\n{logs}");
        },
    );
}

// In-process property tests: the `link_frame` and `obu_datagram` fuzz
// targets' properties on the stable toolchain, seeded.

/// A flood of bare link headers, each under a new made-up sender id, for 20
/// wall seconds (issue 13): every id would have been a transmitter-receiver
/// pair state in the receivers' radio models, kept forever. The agent and
/// the RSU stay under 64 MB, the control tick on time, and the car meets
/// the queue.
#[test]
fn made_up_sender_ids_keep_the_state_bounded() {
    in_netns("made_up_sender_ids_keep_the_state_bounded", || {
        let dir = tempfile::tempdir().unwrap();
        // quick.toml's 90 s at time scale 4: 22.5 wall seconds; 5,000 new
        // ids a second (the rate of the mixed flood above), 100,000 in all,
        // twelve times what a radio model keeps.
        let plan = Plan {
            kinds: Some("distinct_ids"),
            rate: Some(5_000),
            flood_s: 20.0,
            scale: 4.0,
            sets: &[],
        };
        let run = flooded_run_with(dir.path(), "obu", &plan);
        let (m, logs) = (&run.obu, &run.logs);
        let sent = flood_count(&run.flood, "distinct_ids");
        let rt = &m["runtime"];
        println!(
            "FLOOD distinct ids: sent {sent}; agent peak RSS {} KiB, tick lateness p99 {} ms, \
             pair evictions {}; rsu peak RSS {} KiB, {}; speed at BOQ {}",
            rt["peak_rss_kib"],
            rt["tick_lateness_ms_p99"],
            m["link"]["pair_evictions"],
            run.rsu["peak_rss_kib"],
            run.rsu["link"],
            m["speed_at_boq_mps"],
        );
        assert!(sent > 50_000, "the flood sent only {sent}\n{logs}");
        assert!(
            u(&m["link"]["pair_evictions"]) > 0,
            "the made-up ids never filled the model: {:#}\n{logs}",
            m["link"]
        );
        assert_accounted(m);
        let rss = u(&rt["peak_rss_kib"]);
        assert!(rss > 0 && rss < 64 * 1024, "agent peak RSS {rss} KiB");
        let rss = u(&run.rsu["peak_rss_kib"]);
        assert!(rss > 0 && rss < 64 * 1024, "rsu peak RSS {rss} KiB");
        let p99 = rt["tick_lateness_ms_p99"].as_f64().unwrap();
        assert!(p99 <= 20.0, "control tick p99 {p99} ms late\n{logs}");
        let v = m["speed_at_boq_mps"].as_f64().expect("reached the BOQ");
        assert!((v - 5.0).abs() < 1.0, "speed at the BOQ {v} m/s");
    });
}

mod inproc {
    use super::*;
    use rsu_emulator::SenderNode;
    use v2x_node::{GeoPos, Instant, Node, NodeId, RxInfo, TxMeta};
    use v2x_radio::frame::{LinkFrame, LinkFrameRepr, HEADER_LEN, MAX_DATAGRAM};
    use v2x_scenario::Scenario;

    fn quick() -> Scenario {
        Scenario::load(&root().join("scenarios/quick.toml"), &[]).unwrap()
    }

    /// Valid link frames (as the UDP transport encodes them) of the kinds
    /// the emulators send, at `now`.
    fn valid_frames(scenario: &Scenario, epoch: Instant, now: Instant) -> Vec<Vec<u8>> {
        let mut rsu = SenderNode::rsu(scenario, 0, epoch, 0x20).unwrap();
        let mut uav = SenderNode::uav(scenario, epoch, 0x20).unwrap();
        let mut out = Vec::new();
        for t in 0..30u32 {
            let at = now + Duration::from_millis(100) * t;
            for n in [&mut rsu as &mut dyn Node, &mut uav] {
                n.handle_timeout(at);
                while let Some(tx) = n.poll_transmit(at) {
                    let mut frame = Vec::new();
                    LinkFrameRepr { meta: tx.meta }.emit(&tx.wsm, &mut frame);
                    out.push(frame);
                }
            }
        }
        out
    }

    fn mutate(rng: &mut ChaCha8Rng, frame: &[u8]) -> Vec<u8> {
        let mut v = frame.to_vec();
        match rng.gen_range(0..5) {
            0 => v.truncate(rng.gen_range(0..v.len())),
            1 => {
                for _ in 0..rng.gen_range(1..8) {
                    let bit = rng.gen_range(0..v.len() * 8);
                    v[bit / 8] ^= 0x80 >> (bit % 8);
                }
            }
            2 => {
                let i = rng.gen_range(HEADER_LEN.min(v.len())..v.len());
                v[i] = rng.gen();
            }
            3 => {
                let at = rng.gen_range(0..v.len());
                let n = rng.gen_range(1..64);
                v.splice(at..at, (0..n).map(|_| rng.gen::<u8>()));
            }
            _ => {
                let len = rng.gen_range(0..200);
                v = (0..len).map(|_| rng.gen()).collect();
            }
        }
        v
    }

    #[test]
    fn link_frame_view_never_panics_and_re_emits() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let s = quick();
        let epoch = Instant::from_millis(s.run.start_unix_ms);
        let frames = valid_frames(&s, epoch, epoch + Duration::from_secs(20));
        let (mut ok, mut bad) = (0, 0);
        for i in 0..20_000 {
            let input = mutate(&mut rng, &frames[i % frames.len()]);
            match LinkFrame::new_checked(&input[..]) {
                Ok(f) => {
                    ok += 1;
                    let meta = f.meta();
                    assert_eq!(f.header_len() + f.payload().len(), input.len());
                    let mut out = Vec::new();
                    LinkFrameRepr { meta }.emit(f.payload(), &mut out);
                    let again = LinkFrame::new_checked(&out[..]).unwrap();
                    assert_eq!(again.meta(), meta);
                    assert_eq!(again.payload(), f.payload());
                }
                Err(e) => {
                    bad += 1;
                    assert!(!e.kind().is_empty());
                }
            }
            if let Ok(f) = LinkFrame::new_checked(&input[..]) {
                if let Err(reason) = v2x_node::wsm::parse_wsm(f.payload()) {
                    assert!(!reason.name().is_empty());
                }
            }
        }
        assert!(ok > 1000 && bad > 1000, "ok {ok} bad {bad}");
        let max = vec![0u8; MAX_DATAGRAM + 1];
        assert!(LinkFrame::new_checked(&max[..]).is_err());
    }

    #[test]
    fn obu_datagram_handler_counts_every_input() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let s = quick();
        let (mut obu, epoch, now) = v2x_sim::fuzzing::agent_in_range(&s);
        let frames = valid_frames(&s, epoch, now - Duration::from_secs(1));
        let inputs = 30_000usize;
        // Inputs that pass the transport's link-frame check reach the agent.
        let mut n = 0u64;
        for i in 0..inputs {
            let input = if i % 10 == 0 {
                frames[i % frames.len()].clone()
            } else if i % 10 == 1 {
                // A WSM of random octets behind a valid header from a
                // random sender: exercises the per-sender bound.
                let meta = TxMeta {
                    sender: NodeId(rng.gen()),
                    seq: 0,
                    tx_time: now,
                    position: GeoPos::new(40.0, -83.0),
                    tx_power_dbm: 20.0,
                    channel: 172,
                };
                let wsm: Vec<u8> = (0..rng.gen_range(0..64)).map(|_| rng.gen()).collect();
                let mut out = Vec::new();
                LinkFrameRepr { meta }.emit(&wsm, &mut out);
                out
            } else {
                mutate(&mut rng, &frames[i % frames.len()])
            };
            if let Ok(f) = LinkFrame::new_checked(&input[..]) {
                obu.handle_receive(now, &RxInfo::new(&f.meta(), now, None), f.payload());
                n += 1;
            }
        }
        assert!(n > 10_000, "{n} of {inputs} inputs were link frames");
        let m = obu.message_stats();
        assert_eq!(m.received, n);
        assert_eq!(m.accepted + m.dropped.total(), n, "{}", m.summary());
        assert!(m.senders.len() <= obu_agent::stats::MAX_TRACKED_SENDERS + 1);
        assert!(m.accepted > 100, "{}", m.summary());
        assert!(m.dropped.by_name("duplicate") > 0, "{}", m.summary());
        let per_sender: u64 = m.senders.values().map(|s| s.received).sum();
        assert_eq!(per_sender, n);
    }
}
