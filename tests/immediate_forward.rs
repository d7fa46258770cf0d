//! RSU 4.1 Immediate Forward, end to end, in a private network namespace:
//! the real `rsu-emulator --ifm-listen 127.0.0.1:PORT` gets V2X Hub's
//! ImmediateForwardPlugin datagrams (BSM and TIM from `../shared/vectors`,
//! a public test SPaT and V2X Hub's own signed SPaT; `Signature=True` and
//! `False`) and malformed ones. Its capture must hold each payload once in
//! WSMP + 1609.2 with the PSID and channel asked for, signed by the RSU
//! when asked (tshark sees a signer), unsecured otherwise, an SPDU as it
//! was; its `sender.json` counts every malformed datagram under its reason.
//! Needs the emulator binaries (`cargo build -p v2x-emulators`) and tshark.

mod support;

use support::{free_port, in_netns, pcap_wsms, root, sibling_bin, wait};

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;
use v2x_codec::ieee1609dot2::{self, Security};

const SPAT: &str = "001338000817A780000089680500204642B342B34802021A15A955A940181190ACD0ACD20100868555C555C00104342AAE2AAE002821A155715570";

/// V2X Hub's datagram: the plugin's keys, in its order.
fn datagram(ty: &str, psid: &str, channel: u16, signature: bool, payload: &str) -> String {
    let signature = if signature { "True" } else { "False" };
    format!(
        "Version=0.7\nType={ty}\nPSID={psid}\nPriority=7\nTxMode=CONT\nTxChannel={channel}\n\
         TxInterval=0\nDeliveryStart=\nDeliveryStop=\nSignature={signature}\n\
         Encryption=False\nPayload={payload}\n"
    )
}

fn unhex(s: &str) -> Vec<u8> {
    hex::decode(s).unwrap()
}

fn vector(file: &str) -> String {
    let text = std::fs::read_to_string(root().join("../shared/vectors").join(file)).unwrap();
    text.lines().next().unwrap().trim().to_owned()
}

fn signed_vector(name: &str) -> String {
    let text =
        std::fs::read_to_string(root().join("../shared/vectors/dot2/signed_hex.txt")).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.split_whitespace().next())
        .unwrap()
        .to_owned()
}

/// How a forwarded frame must look in the capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Secured {
    /// Unsecured 1609.2 data around the payload.
    Unsecured,
    /// Signed by the RSU: signed data embedding the payload.
    ByRsu,
    /// The payload was an SPDU: the WSM data is that SPDU, octet for octet.
    AsIs,
}

struct Expected {
    psid: u32,
    channel: u8,
    payload: Vec<u8>,
    secured: Secured,
}

/// Per frame, as tshark reads it: WSMP PSID, the WAVE elements' ids and
/// data, the radiotap channel frequency, and the 1609.2 signer choice
/// (tshark hands only PSIDs 0x20 and 0x82 to its 1609.2 dissector).
fn tshark_rows(pcap: &Path) -> Vec<[String; 5]> {
    let out = Command::new("tshark")
        .arg("-r")
        .arg(pcap)
        .args(["-T", "fields", "-E", "separator=|"])
        .args([
            "-e",
            "wsmp.psid",
            "-e",
            "wsmp.wave_ie",
            "-e",
            "wsmp.wave_ie_data",
        ])
        .args(["-e", "radiotap.channel.freq"])
        .args(["-e", "ieee1609dot2.signer"])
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
        .map(|l| {
            let mut f = l.split('|').map(str::to_owned);
            std::array::from_fn(|_| f.next().unwrap_or_default())
        })
        .collect()
}

/// Waits (at most 20 s) until the RSU's log says its Immediate Forward
/// socket is listening.
fn wait_listening(log: &std::path::Path) {
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(log)
        .unwrap_or_default()
        .contains("immediate forward: listening")
    {
        assert!(
            std::time::Instant::now() < deadline,
            "the RSU never listened"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn rsu_forwards_v2x_hub_immediate_forward_datagrams() {
    in_netns("rsu_forwards_v2x_hub_immediate_forward_datagrams", || {
        let dir = tempfile::tempdir().unwrap();
        let dir = dir.path();
        let port = free_port();
        let listen = format!("127.0.0.1:{port}");
        let log = dir.join("rsu.log");
        let child = Command::new(sibling_bin("rsu-emulator"))
            .current_dir(root())
            .args(["--role", "rsu", "--scenario", "scenarios/quick.toml"])
            .arg("--insecure-seeded-keys")
            .args(["--set", "run.duration_s=6"])
            .args(["--ifm-listen", &listen])
            .arg("--pcap")
            .arg(dir.join("rsu.pcap"))
            .arg("--out")
            .arg(dir.join("rsu"))
            .stdout(std::fs::File::create(dir.join("rsu.out")).unwrap())
            .stderr(std::fs::File::create(&log).unwrap())
            .stdin(Stdio::null())
            .spawn()
            .unwrap();
        wait_listening(&log);

        let (bsm, tim) = (vector("bsm_hex.txt"), vector("tim_hex.txt"));
        let hub_spat = signed_vector("v2xhub-signed-spat-cert-signer ");
        let good: Vec<(String, Expected)> = [
            ("BSM", "0x20", 172, false, &bsm, 0x20, Secured::Unsecured),
            ("BSM", "0x20", 172, true, &bsm, 0x20, Secured::ByRsu),
            ("TIM", "0x8003", 178, false, &tim, 0x83, Secured::Unsecured),
            ("TIM", "0x8003", 180, true, &tim, 0x83, Secured::ByRsu),
            (
                "SPAT",
                "0x8002",
                183,
                false,
                &SPAT.to_owned(),
                0x82,
                Secured::Unsecured,
            ),
            (
                "SPAT",
                "0x8002",
                183,
                true,
                &SPAT.to_owned(),
                0x82,
                Secured::ByRsu,
            ),
            ("SPAT", "0x8002", 184, true, &hub_spat, 0x82, Secured::AsIs),
        ]
        .into_iter()
        .map(|(ty, psid_text, channel, sign, payload, psid, secured)| {
            (
                datagram(ty, psid_text, channel, sign, payload),
                Expected {
                    psid,
                    channel: channel as u8,
                    payload: unhex(payload),
                    secured,
                },
            )
        })
        .collect();
        let ok = datagram("SPAT", "0x8002", 183, false, SPAT);
        let malformed: Vec<(Vec<u8>, &str)> = vec![
            (ok.replace("TxMode=CONT\n", "").into(), "missing_key"),
            (
                ok.replace("Type=SPAT\n", "Type=SPAT\nType=MAP\n").into(),
                "repeated_key",
            ),
            (
                ok.replace("Priority=7\nTxMode=CONT\n", "TxMode=CONT\nPriority=7\n")
                    .into(),
                "out_of_order_key",
            ),
            (
                ok.replace("Type=SPAT\n", "Type=SPAT\nSequence=3\n").into(),
                "unknown_key",
            ),
            (ok.replace(SPAT, &SPAT.replace('B', "X")).into(), "bad_hex"),
            (ok.replace(SPAT, &SPAT[1..]).into(), "odd_hex_length"),
            (ok.replace(SPAT, "DEADBEEF").into(), "not_a_message_frame"),
            (
                ok.replace(SPAT, &SPAT[..SPAT.len() - 4]).into(),
                "not_a_message_frame",
            ),
            (ok.replace("0x8002", "0x0080").into(), "psid_not_p_encoded"),
            (
                ok.replace("0x8002", "0xF1234567").into(),
                "psid_out_of_range",
            ),
            (
                ok.replace("Priority=7", "Priority=9").into(),
                "bad_priority",
            ),
            (
                ok.replace("TxChannel=183", "TxChannel=SCH").into(),
                "bad_tx_channel",
            ),
            (
                ok.replace("Encryption=False", "Encryption=True").into(),
                "encryption_unsupported",
            ),
            (ok.replace(SPAT, &"00".repeat(2100)).into(), "oversize"),
            (ok.replace("Type=SPAT", "Type=QW").into(), "unknown_type"),
            (
                ok.replace("Type=SPAT", "Type=TIM")
                    .replace("0x8002", "0x8003")
                    .into(),
                "type_mismatch",
            ),
            (
                ok.replace("Type=SPAT", "Type=SPAT\u{00e9}").into(),
                "not_ascii",
            ),
            (vec![0xFF; 64], "not_ascii"),
        ];

        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut sent = 0;
        for (i, (d, _)) in good.iter().enumerate() {
            sender.send_to(d.as_bytes(), &listen).unwrap();
            sent += 1;
            // Interleave the refusals: the RSU goes on forwarding.
            if let Some((bad, _)) = malformed.get(i) {
                sender.send_to(bad, &listen).unwrap();
                sent += 1;
            }
            std::thread::sleep(Duration::from_millis(30));
        }
        for (bad, _) in malformed.iter().skip(good.len()) {
            sender.send_to(bad, &listen).unwrap();
            sent += 1;
        }

        let status = wait(child, "rsu-emulator", Duration::from_secs(60));
        let logs = std::fs::read_to_string(&log).unwrap_or_default()
            + &std::fs::read_to_string(dir.join("rsu.out")).unwrap_or_default();
        assert!(status.success(), "rsu-emulator failed: {status}\n{logs}");

        // sender.json: every datagram counted once, each refusal by reason.
        let file: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("rsu/sender.json")).unwrap())
                .unwrap();
        let ifm = &file["stats"]["ifm"];
        println!("IFM sender.json: {ifm}");
        assert_eq!(ifm["received"], sent, "{ifm}\n{logs}");
        assert_eq!(ifm["forwarded"], good.len(), "{ifm}\n{logs}");
        let mut want: BTreeMap<&str, u64> = BTreeMap::new();
        for (_, reason) in &malformed {
            *want.entry(reason).or_default() += 1;
        }
        let got: BTreeMap<&str, u64> = ifm["refused"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_u64().unwrap()))
            .collect();
        assert_eq!(got, want, "{logs}");
        // One log line per refusal, naming the reason and the field.
        let refused_lines: Vec<&str> = logs
            .lines()
            .filter(|l| l.contains("immediate forward datagram refused"))
            .collect();
        assert_eq!(refused_lines.len(), malformed.len(), "{logs}");
        assert!(
            refused_lines
                .iter()
                .any(|l| l.contains("bad_priority") && l.contains("Priority")),
            "{refused_lines:#?}"
        );

        // The capture: each forwarded payload, once, as asked.
        let pcap = dir.join("rsu.pcap");
        let wsms: Vec<Vec<u8>> = pcap_wsms(&pcap)
            .into_iter()
            .map(|(_, _, wsm)| wsm)
            .collect();
        let rows = tshark_rows(&pcap);
        assert_eq!(rows.len(), wsms.len());
        let mut own_frames = 0;
        let mut matched = vec![0; good.len()];
        let mut dissected = 0;
        for (wsm, row) in wsms.iter().zip(&rows) {
            let w = ieee1609dot2::unwrap_wsm(wsm).expect("every captured frame is a WSM");
            let data = &wsm[wsm.len() - w.wsmp.payload_len..];
            let hit = good.iter().position(|(_, e)| match e.secured {
                Secured::AsIs => data == e.payload.as_slice(),
                Secured::Unsecured => {
                    w.content.security() == Security::Unsecured && w.content.payload() == e.payload
                }
                Secured::ByRsu => {
                    w.content.security() == Security::SignedUnverified
                        && w.content.payload() == e.payload
                        && data != e.payload.as_slice()
                }
            });
            let Some(i) = hit else {
                // The RSU's own QueueWarnings and SpeedHarmonizations.
                own_frames += 1;
                continue;
            };
            let e = &good[i].1;
            matched[i] += 1;
            assert_eq!(w.wsmp.psid, e.psid, "frame {i}");
            assert_eq!(w.wsmp.options.channel, Some(e.channel), "frame {i}");
            assert_eq!(
                row[0],
                format!("{:#010x}", e.psid),
                "frame {i}: tshark {row:?}"
            );
            // The Channel Number element (id 15) of the WSMP-N-Header.
            let ids: Vec<&str> = row[1].split(',').collect();
            let at = ids
                .iter()
                .position(|id| *id == "15")
                .expect("a channel element");
            let data = row[2].split(',').nth(at).unwrap();
            assert_eq!(
                u8::from_str_radix(data, 16).unwrap(),
                e.channel,
                "frame {i}: {row:?}"
            );
            let freq = 5000 + 5 * u32::from(e.channel);
            assert_eq!(row[3], freq.to_string(), "frame {i}: radiotap {row:?}");
            if matches!(e.psid, 0x20 | 0x82) {
                // tshark dissects these PSIDs' 1609.2: a signer when signed.
                let signed = e.secured != Secured::Unsecured;
                assert_eq!(!row[4].is_empty(), signed, "frame {i}: tshark {row:?}");
                dissected += 1;
            }
        }
        assert_eq!(
            matched,
            vec![1; good.len()],
            "each forwarded exactly once\n{logs}"
        );
        assert_eq!(dissected, 5, "BSMs and SPaTs have their 1609.2 dissected");
        assert!(
            own_frames > 10,
            "the RSU's own broadcasts went on: {own_frames}"
        );
    });
}

/// Issue 28: `--ifm-listen` signed whatever any UDP sender handed it. Now,
/// with the default `--ifm-allow` (loopback only), a datagram from another
/// address of the host is counted as `source_not_allowed` and nothing of it
/// goes on the air; from loopback, a burst beyond `--ifm-rate-per-source`
/// is counted as `rate_limited_source`.
#[test]
fn rsu_refuses_immediate_forward_from_elsewhere_and_beyond_its_rate() {
    in_netns(
        "rsu_refuses_immediate_forward_from_elsewhere_and_beyond_its_rate",
        || {
            // A second address on the namespace's own loopback interface:
            // "elsewhere" without leaving the namespace.
            let st = Command::new("ip")
                .args(["addr", "add", "10.77.0.1/32", "dev", "lo"])
                .status()
                .expect("ip must be installed");
            assert!(st.success(), "ip addr add: {st}");
            let dir = tempfile::tempdir().unwrap();
            let dir = dir.path();
            let port = free_port();
            let log = dir.join("rsu.log");
            let child = Command::new(sibling_bin("rsu-emulator"))
                .current_dir(root())
                .args(["--role", "rsu", "--scenario", "scenarios/quick.toml"])
                .arg("--insecure-seeded-keys")
                .args(["--set", "run.duration_s=4"])
                .args(["--ifm-listen", &format!("0.0.0.0:{port}")])
                .args(["--ifm-rate-per-source", "3"])
                .arg("--pcap")
                .arg(dir.join("rsu.pcap"))
                .arg("--out")
                .arg(dir.join("rsu"))
                .stdout(std::fs::File::create(dir.join("rsu.out")).unwrap())
                .stderr(std::fs::File::create(&log).unwrap())
                .stdin(Stdio::null())
                .spawn()
                .unwrap();
            wait_listening(&log);
            let good = datagram("SPAT", "0x8002", 183, false, SPAT);
            let side = UdpSocket::bind("10.77.0.1:0").unwrap();
            side.send_to(good.as_bytes(), ("10.77.0.1", port)).unwrap();
            side.send_to(good.as_bytes(), ("127.0.0.1", port)).unwrap();
            std::thread::sleep(Duration::from_millis(100));
            let local = UdpSocket::bind("127.0.0.1:0").unwrap();
            for _ in 0..10 {
                local.send_to(good.as_bytes(), ("127.0.0.1", port)).unwrap();
            }

            let status = wait(child, "rsu-emulator", Duration::from_secs(60));
            let logs = std::fs::read_to_string(&log).unwrap_or_default()
                + &std::fs::read_to_string(dir.join("rsu.out")).unwrap_or_default();
            assert!(status.success(), "rsu-emulator failed: {status}\n{logs}");
            let file: Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join("rsu/sender.json")).unwrap(),
            )
            .unwrap();
            let ifm = &file["stats"]["ifm"];
            println!("IFM sender.json: {ifm}");
            assert_eq!(ifm["received"], 12, "{ifm}\n{logs}");
            assert_eq!(ifm["refused"]["source_not_allowed"], 2, "{ifm}\n{logs}");
            let forwarded = ifm["forwarded"].as_u64().unwrap();
            let limited = ifm["refused"]["rate_limited_source"].as_u64().unwrap_or(0);
            assert!((3..=4).contains(&forwarded), "{ifm}\n{logs}");
            assert_eq!(forwarded + limited, 10, "{ifm}\n{logs}");
            // What went on the air: the forwarded SPaTs, nothing else of
            // ours.
            let spats = pcap_wsms(&dir.join("rsu.pcap"))
                .into_iter()
                .filter(|(_, _, wsm)| {
                    ieee1609dot2::unwrap_wsm(wsm)
                        .is_ok_and(|w| w.content.payload() == unhex(SPAT).as_slice())
                })
                .count();
            assert_eq!(spats as u64, forwarded, "{logs}");
            assert!(logs.contains("source_not_allowed"), "{logs}");
        },
    );
}
