//! The framing bytes against an independent reader: the test writes a pcap
//! (radiotap + 802.11 OCB + LLC/SNAP 0x88DC + WSMP + IEEE 1609.2 around our
//! MessageFrames) and checks tshark's dissection of every field it can see.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use v2x_codec::domain::{Position, Queue, QueueWarning, ReportHeader, SenderKind};
use v2x_codec::ieee1609dot2::wrap_wsm;
use v2x_codec::wsmp::{WsmRepr, WsmpOptions};
use v2x_codec::Message;
use v2x_io::pcap::{RadioMeta, WsmPcapWriter};

fn vectors() -> Vec<Vec<u8>> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/vectors/bsm_hex.txt");
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| hex::decode(l.trim()).unwrap())
        .collect()
}

fn queue_warning() -> Vec<u8> {
    let message = Message::QueueWarning(QueueWarning {
        header: ReportHeader {
            msg_cnt: 7,
            id: 0x0102_0304.into(),
            time_of_year_s: 29_000_000.25,
            sender_kind: SenderKind::Rsu,
            sender_position: Position::new(40.0, -83.0),
            validity_s: 10,
        },
        queues: vec![Queue {
            queue_id: 1,
            back: Position::new(40.0, -82.939),
            front: Position::new(40.0, -82.933),
            speed_mps: 5.0,
            growth_mps: Some(0.5),
            confidence_pct: Some(90),
        }],
    });
    v2x_codec::encode(&message).unwrap()
}

struct Case {
    frame: Vec<u8>,
    header: WsmRepr,
    meta: RadioMeta,
}

fn tshark_fields(pcap: &Path, fields: &[&str]) -> Vec<Vec<String>> {
    let mut cmd = Command::new("tshark");
    cmd.arg("-r").arg(pcap).args([
        "-T",
        "fields",
        "-E",
        "separator=|",
        "-E",
        "occurrence=a",
        "-E",
        "aggregator=,",
    ]);
    for f in fields {
        cmd.args(["-e", f]);
    }
    let out = cmd
        .output()
        .expect("tshark must be installed (apt-get install tshark); .ci/run installs it");
    assert!(
        out.status.success(),
        "tshark failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.split('|').map(str::to_owned).collect())
        .collect()
}

#[test]
fn tshark_dissects_our_framing() {
    let bsms = vectors();
    // The longest vector exercises the two-octet WSM length and the OER long
    // form of the 1609.2 length.
    let longest = bsms.iter().max_by_key(|f| f.len()).unwrap().clone();
    assert!(longest.len() > 127);
    let meta = |channel, signal_dbm| RadioMeta {
        channel,
        signal_dbm,
        source: [0x02, 0, 0, 0, 0, 0x10],
    };
    let cases = vec![
        Case {
            frame: bsms[1].clone(),
            header: WsmRepr::new(0x20, 0),
            meta: meta(172, -60),
        },
        Case {
            frame: longest,
            header: WsmRepr {
                options: WsmpOptions {
                    channel: Some(172),
                    data_rate: Some(12),
                    tx_power_dbm: Some(20),
                },
                ..WsmRepr::new(0x20, 0)
            },
            meta: meta(172, -85),
        },
        Case {
            frame: queue_warning(),
            header: WsmRepr::new(v2x_codec::PSID_QUEUE_DEFAULT, 0),
            meta: meta(184, -71),
        },
    ];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("framing.pcap");
    let mut writer = WsmPcapWriter::new(std::fs::File::create(&path).unwrap()).unwrap();
    let mut wsms = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        let mut wsm = Vec::new();
        wrap_wsm(&case.frame, &case.header, &mut wsm).unwrap();
        writer
            .write_wsm(
                Duration::from_millis(1_700_000_000_000 + 100 * i as u64),
                &case.meta,
                &wsm,
            )
            .unwrap();
        wsms.push(wsm);
    }
    drop(writer.into_inner());

    let rows = tshark_fields(
        &path,
        &[
            "frame.protocols",
            "radiotap.channel.freq",
            "radiotap.dbm_antsignal",
            "wlan.fc.type_subtype",
            "wlan.bssid",
            "llc.type",
            "wsmp.version_v3",
            "wsmp.psid",
            "wsmp.no_elements",
            "wsmp.wave_ie",
            "wsmp.wave_ie_data",
            "wsmp.wave_ie_len",
            "ieee1609dot2.protocolVersion",
            "ieee1609dot2.unsecuredData",
            "ieee1609dot2.content",
        ],
    );
    assert_eq!(rows.len(), cases.len(), "{rows:?}");
    for (row, case) in rows.iter().zip(&cases) {
        assert_eq!(
            row[0], "radiotap:wlan_radio:wlan:llc:wsmp:ieee1609dot2",
            "{row:?}"
        );
        assert_eq!(
            row[1],
            (5000 + 5 * u32::from(case.meta.channel)).to_string()
        );
        assert_eq!(row[2], case.meta.signal_dbm.to_string());
        assert_eq!(row[3], "0x0028", "QoS data");
        assert_eq!(row[4], "ff:ff:ff:ff:ff:ff", "wildcard BSSID (OCB)");
        assert_eq!(row[5], "0x88dc");
        assert_eq!(row[6], "3");
        assert_eq!(row[7], format!("{:#010x}", case.header.psid), "{row:?}");
        // N-header extension elements: ids and one-octet data, in order.
        let opt = case.header.options;
        let elements: Vec<(u8, u8)> = [
            opt.channel.map(|c| (15, c)),
            opt.data_rate.map(|r| (16, r)),
            opt.tx_power_dbm.map(|p| (4, p as u8)),
        ]
        .into_iter()
        .flatten()
        .collect();
        let count = if elements.is_empty() {
            String::new()
        } else {
            elements.len().to_string()
        };
        assert_eq!(row[8], count, "{row:?}");
        // Wireshark 4.0 registers the TPID under the same field name as the
        // element ids (wsmp.wave_ie), so the TPID, 0, comes last.
        let mut ids: Vec<String> = elements.iter().map(|(id, _)| id.to_string()).collect();
        ids.push("0".into());
        assert_eq!(row[9], ids.join(","), "{row:?}");
        let data: Vec<String> = elements.iter().map(|(_, d)| format!("{d:02x}")).collect();
        assert_eq!(row[10], data.join(","), "{row:?}");
        // Likewise the WSM length shares wsmp.wave_ie_len with the element
        // lengths: it is the last one, the length of the 1609.2 data.
        let wsm_len = row[11].rsplit(',').next().unwrap();
        let dot2_len = v2x_codec::ieee1609dot2::unsecured_len(case.frame.len());
        assert_eq!(wsm_len, dot2_len.to_string(), "{row:?}");
        assert_eq!(row[12], "3");
        assert_eq!(
            row[13].replace(':', ""),
            hex::encode(&case.frame),
            "unsecuredData is our frame"
        );
        assert_eq!(row[14], "0", "content CHOICE: unsecuredData");
    }
}
