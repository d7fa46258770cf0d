//! `SenderNode` relaying Immediate Forward requests: each becomes one
//! transmission with the PSID, channel and payload asked for, through the
//! node's own outbox; refusals are counted by reason.

use rsu_emulator::ifm::{IfmRequest, Payload, TxMode};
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

fn datagram(psid: &str, channel: u8, signature: &str, payload: &str) -> String {
    format!(
        "Version=0.7\nType=SPAT\nPSID={psid}\nPriority=7\nTxMode=CONT\nTxChannel={channel}\n\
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
    node.handle_ifm(now, datagram("0x8002", 183, "False", SPAT).as_bytes())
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
    node.handle_ifm(now, datagram("0x8002", 172, "True", spdu).as_bytes())
        .unwrap();
    let tx = node.poll_transmit(now).unwrap();
    let w = ieee1609dot2::unwrap_wsm(&tx.wsm).unwrap();
    assert_eq!(w.content.security(), Security::SignedUnverified);
    assert!(tx.wsm.ends_with(&unhex(spdu)));
    assert_eq!(w.wsmp.options.channel, Some(172));

    // An unsecured RSU cannot sign a bare frame: refused, nothing sent.
    let e = node
        .handle_ifm(now, datagram("0x8002", 183, "True", SPAT).as_bytes())
        .unwrap_err();
    assert_eq!(e.name(), "cannot_sign");
    // Garbage: counted, nothing sent, the node goes on.
    for bad in [
        datagram("0x80", 183, "False", SPAT),
        datagram("0x8002", 183, "False", &SPAT[2..]),
        "\u{00e9}".to_owned(),
    ] {
        assert!(node.handle_ifm(now, bad.as_bytes()).is_err());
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
            trust: None,
        },
        ..rsu_emulator::SenderParams::rsu(&scenario, 0, epoch, scenario.run.psid).unwrap()
    };
    let mut node = SenderNode::new(params);
    let now = epoch + std::time::Duration::from_secs(2);
    node.handle_ifm(now, datagram("0x8002", 183, "True", SPAT).as_bytes())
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
    // Unsigned, any PSID goes; signed, only what the certificate permits
    // (the RSU's: BSM, SPaT, TIM).
    node.handle_ifm(now, datagram("0x8010", 183, "False", SPAT).as_bytes())
        .unwrap();
    assert!(node.poll_transmit(now).is_some());
    let e = node
        .handle_ifm(now, datagram("0x8010", 183, "True", SPAT).as_bytes())
        .unwrap_err();
    assert_eq!(e.name(), "psid_not_permitted");
    assert!(node.poll_transmit(now).is_none());
    let ifm = node.stats().ifm;
    assert_eq!((ifm.received, ifm.forwarded), (3, 2));
    assert_eq!(ifm.refused.by_name("psid_not_permitted"), 1);
}
