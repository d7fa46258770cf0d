//! `SenderNode` relaying Immediate Forward requests: each becomes one
//! transmission with the PSID, channel and payload asked for, through the
//! node's own outbox; refusals are counted by reason.

use std::net::{IpAddr, Ipv4Addr};

use rsu_emulator::ifm::{IfmPolicy, IfmRequest, Payload, TxMode};
use rsu_emulator::SenderNode;
use v2x_codec::ieee1609dot2::{self, Security};
use v2x_node::{Instant, Node};
use v2x_scenario::Scenario;

const SPAT: &str = "001338000817A780000089680500204642B342B34802021A15A955A940181190ACD0ACD20100868555C555C00104342AAE2AAE002821A155715570";

fn rsu() -> (SenderNode, Instant) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
    let scenario = Scenario::load(&path, &["security.mode=unsecured".into()]).unwrap();
    let epoch = Instant::from_millis(1_700_000_000_000);
    let node = SenderNode::rsu(&scenario, 0, epoch, scenario.run.psid).unwrap();
    (node, epoch)
}

const LOCAL: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

fn datagram(psid: &str, channel: u8, signature: &str, payload: &str) -> String {
    typed("SPAT", psid, channel, signature, payload)
}

fn typed(ty: &str, psid: &str, channel: u8, signature: &str, payload: &str) -> String {
    format!(
        "Version=0.7\nType={ty}\nPSID={psid}\nPriority=7\nTxMode=CONT\nTxChannel={channel}\n\
         TxInterval=0\nDeliveryStart=\nDeliveryStop=\nSignature={signature}\n\
         Encryption=False\nPayload={payload}\n"
    )
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn a_datagram_becomes_one_transmission_with_its_psid_channel_and_payload() {
    let (mut node, epoch) = rsu();
    let now = epoch + std::time::Duration::from_secs(1);
    node.handle_ifm(
        now,
        LOCAL,
        datagram("0x8002", 183, "False", SPAT).as_bytes(),
    )
    .unwrap();
    let tx = node.poll_transmit(now).expect("queued at once");
    assert!(node.poll_transmit(now).is_none(), "exactly one");
    assert_eq!(tx.meta.channel, 183);
    assert_eq!(tx.meta.tx_time, now);
    let w = ieee1609dot2::unwrap_wsm(&tx.wsm).unwrap();
    assert_eq!(w.wsmp.psid, 0x82);
    assert_eq!(w.wsmp.options.channel, Some(183));
    assert_eq!(w.content.security(), Security::Unsecured);
    assert_eq!(w.content.payload(), unhex(SPAT));

    // Already signed (V2X Hub's signed SPaT): forwarded octet for octet.
    let signed = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared/vectors/dot2/signed_hex.txt"),
    )
    .unwrap();
    let spdu = signed
        .lines()
        .find_map(|l| l.strip_prefix("v2xhub-signed-spat-cert-signer "))
        .unwrap()
        .trim();
    node.handle_ifm(now, LOCAL, datagram("0x8002", 172, "True", spdu).as_bytes())
        .unwrap();
    let tx = node.poll_transmit(now).unwrap();
    let w = ieee1609dot2::unwrap_wsm(&tx.wsm).unwrap();
    assert_eq!(w.content.security(), Security::SignedUnverified);
    assert!(tx.wsm.ends_with(&unhex(spdu)));
    assert_eq!(w.wsmp.options.channel, Some(172));

    // An unsecured RSU cannot sign a bare frame: refused, nothing sent.
    let e = node
        .handle_ifm(now, LOCAL, datagram("0x8002", 183, "True", SPAT).as_bytes())
        .unwrap_err();
    assert_eq!(e.name(), "cannot_sign");
    // Garbage: counted, nothing sent, the node goes on.
    for bad in [
        datagram("0x80", 183, "False", SPAT),
        datagram("0x8002", 183, "False", &SPAT[2..]),
        "\u{00e9}".to_owned(),
    ] {
        assert!(node.handle_ifm(now, LOCAL, bad.as_bytes()).is_err());
    }
    // A frame too long for a WSM (only reachable through the request API:
    // the datagram limit keeps payloads shorter).
    let mut frame = vec![0x00, 0x13, 0x85, 0xDC];
    frame.resize(4 + 0x5DC, 0xAB);
    let e = node
        .immediate_forward(
            now,
            &IfmRequest {
                msg_type: "SPAT".into(),
                psid: 0x82,
                priority: 7,
                tx_mode: TxMode::Cont,
                channel: 183,
                tx_interval: 0,
                delivery_start: String::new(),
                delivery_stop: String::new(),
                sign: false,
                payload: Payload::Frame(frame),
            },
        )
        .unwrap_err();
    assert_eq!(e.name(), "payload_too_long");
    assert!(node.poll_transmit(now).is_none());

    let ifm = node.stats().ifm;
    assert_eq!(ifm.received, 7);
    assert_eq!(ifm.forwarded, 2);
    assert_eq!(ifm.refused.total(), 5);
    for (name, n) in [
        ("cannot_sign", 1),
        ("psid_not_p_encoded", 1),
        ("not_a_message_frame", 1),
        ("not_ascii", 1),
        ("payload_too_long", 1),
    ] {
        assert_eq!(ifm.refused.by_name(name), n, "{name}: {:?}", ifm.refused);
    }
}

#[test]
fn a_signing_rsu_signs_what_it_is_asked_to_within_its_permissions() {
    let epoch = Instant::from_millis(1_700_000_000_000);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
    let scenario = Scenario::load(&path, &[]).unwrap();
    let credential = v2x_security::Pki::from_seed(7).issue(v2x_security::Role::Rsu, 0);
    let params = rsu_emulator::SenderParams {
        security: v2x_node::security::NodeSecurity {
            credential: Some(credential),
            ..Default::default()
        },
        ..rsu_emulator::SenderParams::rsu(&scenario, 0, epoch, scenario.run.psid).unwrap()
    };
    let mut node = SenderNode::new(params);
    let now = epoch + std::time::Duration::from_secs(2);
    node.handle_ifm(now, LOCAL, datagram("0x8002", 183, "True", SPAT).as_bytes())
        .unwrap();
    let tx = node.poll_transmit(now).unwrap();
    let w = ieee1609dot2::unwrap_wsm(&tx.wsm).unwrap();
    assert_eq!(w.content.security(), Security::SignedUnverified);
    assert_eq!(w.content.payload(), unhex(SPAT));
    let spdu = &tx.wsm[tx.wsm.len() - w.wsmp.payload_len..];
    let signed = v2x_security::parse_signed(spdu).unwrap();
    assert_eq!(signed.payload, unhex(SPAT));
    assert_eq!(
        u64::try_from(&signed.header.psid.0).unwrap(),
        0x82,
        "the SPDU's PSID is the WSM's"
    );
    // Signed, only what the certificate permits (the RSU's: BSM, SPaT,
    // TIM): MAP under V2X Hub's MAP PSID is not among them.
    let map = "0012050102030405";
    let e = node
        .handle_ifm(
            now,
            LOCAL,
            typed("MAP", "0xE0000017", 183, "True", map).as_bytes(),
        )
        .unwrap_err();
    assert_eq!(e.name(), "psid_not_permitted");
    assert!(node.poll_transmit(now).is_none());
    // Unsigned it goes.
    node.handle_ifm(
        now,
        LOCAL,
        typed("MAP", "0xE0000017", 183, "False", map).as_bytes(),
    )
    .unwrap();
    assert!(node.poll_transmit(now).is_some());
    let ifm = node.stats().ifm;
    assert_eq!((ifm.received, ifm.forwarded), (3, 2));
    assert_eq!(ifm.refused.by_name("psid_not_permitted"), 1);
}

fn signing_rsu(epoch: Instant) -> SenderNode {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
    let scenario = Scenario::load(&path, &[]).unwrap();
    let credential = v2x_security::Pki::from_seed(7).issue(v2x_security::Role::Rsu, 0);
    SenderNode::new(rsu_emulator::SenderParams {
        security: v2x_node::security::NodeSecurity {
            credential: Some(credential),
            ..Default::default()
        },
        ..rsu_emulator::SenderParams::rsu(&scenario, 0, epoch, scenario.run.psid).unwrap()
    })
}

/// Issue 28: the audit's attack. A QueueWarning (messageId 248) handed to
/// the RSU to sign, from the side or from loopback, under any Type: never
/// signed, never sent.
#[test]
fn the_signing_oracle_is_closed() {
    let epoch = Instant::from_millis(1_700_000_000_000);
    let mut node = signing_rsu(epoch);
    let now = epoch + std::time::Duration::from_secs(2);
    // A QueueWarning frame as the RSU itself would send it.
    let qw = {
        let mut other = signing_rsu(epoch);
        let mut frame = None;
        for ms in 0..3000 {
            let t = epoch + std::time::Duration::from_millis(ms);
            other.handle_timeout(t);
            while let Some(tx) = other.poll_transmit(t) {
                let w = ieee1609dot2::unwrap_wsm(&tx.wsm).unwrap();
                let p = w.content.payload();
                if p[..2] == [0x00, 0xF8] {
                    frame = Some(p.to_vec());
                }
            }
            if frame.is_some() {
                break;
            }
        }
        frame.expect("the RSU sends QueueWarnings")
    };
    let hex: String = qw.iter().map(|b| format!("{b:02X}")).collect();
    let side = IpAddr::V4(Ipv4Addr::new(192, 168, 1, 66));
    let cases = [
        (
            side,
            typed("SPAT", "0x8002", 183, "True", SPAT),
            "source_not_allowed",
        ),
        (
            side,
            typed("SPAT", "0x8002", 183, "True", &hex),
            "source_not_allowed",
        ),
        (
            LOCAL,
            typed("QW", "0x8002", 183, "True", &hex),
            "unknown_type",
        ),
        (
            LOCAL,
            typed("SPAT", "0x8002", 183, "True", &hex),
            "type_mismatch",
        ),
        (
            LOCAL,
            typed("TIM", "0x8003", 183, "True", &hex),
            "type_mismatch",
        ),
        (
            LOCAL,
            typed("BSM", "0x20", 183, "True", &hex),
            "type_mismatch",
        ),
        (
            LOCAL,
            typed("TIM", "0x8002", 183, "True", &hex),
            "psid_not_for_type",
        ),
    ];
    for (from, d, want) in &cases {
        let e = node.handle_ifm(now, *from, d.as_bytes()).unwrap_err();
        assert_eq!(e.name(), *want, "{d}");
    }
    assert!(node.poll_transmit(now).is_none(), "nothing signed or sent");
    let ifm = node.stats().ifm;
    assert_eq!((ifm.received, ifm.forwarded), (cases.len() as u64, 0));
}

#[test]
fn sources_and_rates_are_enforced_before_parsing() {
    let (node, epoch) = rsu();
    let mut node = node.with_ifm_policy(IfmPolicy {
        allow: vec!["10.9.0.0/16".parse().unwrap()],
        rate_per_source: 3,
        rate_total: 5,
    });
    let now = epoch + std::time::Duration::from_secs(1);
    let good = datagram("0x8002", 183, "False", SPAT);
    let (a, b) = ("10.9.0.1".parse().unwrap(), "10.9.7.7".parse().unwrap());
    // Loopback is no longer allowed once --ifm-allow names something else.
    let e = node.handle_ifm(now, LOCAL, good.as_bytes()).unwrap_err();
    assert_eq!(e.name(), "source_not_allowed");
    // From an unknown source, even garbage is refused for its source.
    let e = node.handle_ifm(now, LOCAL, b"\xff\xff").unwrap_err();
    assert_eq!(e.name(), "source_not_allowed");
    let mut results = Vec::new();
    for _ in 0..4 {
        results.push(node.handle_ifm(now, a, good.as_bytes()));
    }
    for _ in 0..4 {
        results.push(node.handle_ifm(now, b, good.as_bytes()));
    }
    let names: Vec<String> = results
        .iter()
        .map(|r| {
            r.as_ref()
                .map_or_else(|e| e.name().into_owned(), |_| "ok".into())
        })
        .collect();
    assert_eq!(
        names,
        [
            "ok",
            "ok",
            "ok",
            "rate_limited_source",
            "ok",
            "ok",
            "rate_limited_total",
            "rate_limited_total"
        ]
    );
    let mut sent = 0;
    while node.poll_transmit(now).is_some() {
        sent += 1;
    }
    assert_eq!(sent, 5);
    // A second later the buckets are full again.
    let later = now + std::time::Duration::from_secs(1);
    node.handle_ifm(later, a, good.as_bytes()).unwrap();
    let ifm = node.stats().ifm;
    assert_eq!((ifm.received, ifm.forwarded), (11, 6));
    for (name, n) in [
        ("source_not_allowed", 2),
        ("rate_limited_source", 1),
        ("rate_limited_total", 2),
    ] {
        assert_eq!(ifm.refused.by_name(name), n, "{name}");
    }
    assert_eq!(ifm.sources_evicted, 0);
}

/// Made-up sources in an allowed prefix never grow the node: the table
/// stays bounded and the evictions are counted.
#[test]
fn a_flood_of_sources_is_bounded() {
    let (node, epoch) = rsu();
    let mut node = node.with_ifm_policy(IfmPolicy {
        allow: vec!["10.0.0.0/8".parse().unwrap()],
        rate_per_source: 1,
        rate_total: 100_000,
    });
    let now = epoch + std::time::Duration::from_secs(1);
    let n = rsu_emulator::ifm::MAX_SOURCES as u32 + 500;
    for i in 0..n {
        let from = IpAddr::V4(Ipv4Addr::from(0x0A00_0000 | i));
        let _ = node.handle_ifm(now, from, b"garbage");
    }
    let ifm = node.stats().ifm;
    assert_eq!(ifm.received, u64::from(n));
    assert_eq!(ifm.refused.by_name("malformed_line"), u64::from(n));
    assert_eq!(ifm.sources_evicted, 500);
}
