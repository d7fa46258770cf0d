//! The Immediate Forward parser on V2X Hub's datagram format, and every
//! way a datagram is refused.

use super::*;
use v2x_node::CounterKey;

/// A public test SPaT, as in V2X Hub's ImmediateForwardPlugin examples.
const SPAT: &str = "001338000817A780000089680500204642B342B34802021A15A955A940181190ACD0ACD20100868555C555C00104342AAE2AAE002821A155715570";

fn datagram(fields: &[(&str, &str)]) -> String {
    fields.iter().map(|(k, v)| format!("{k}={v}\n")).collect()
}

fn fields(payload: &str) -> Vec<(&'static str, String)> {
    vec![
        ("Version", "0.7".into()),
        ("Type", "SPAT".into()),
        ("PSID", "0x8002".into()),
        ("Priority", "7".into()),
        ("TxMode", "CONT".into()),
        ("TxChannel", "183".into()),
        ("TxInterval", "0".into()),
        ("DeliveryStart", String::new()),
        ("DeliveryStop", String::new()),
        ("Signature", "False".into()),
        ("Encryption", "False".into()),
        ("Payload", payload.into()),
    ]
}

fn text(fields: &[(&'static str, String)]) -> String {
    datagram(
        &fields
            .iter()
            .map(|(k, v)| (*k, v.as_str()))
            .collect::<Vec<_>>(),
    )
}

/// The example datagram with `key` set to `value`.
fn with(key: &str, value: &str) -> String {
    let mut f = fields(SPAT);
    f.iter_mut().find(|(k, _)| *k == key).expect("a key").1 = value.into();
    text(&f)
}

fn refusal(datagram: &str) -> String {
    parse_ifm(datagram.as_bytes())
        .expect_err("must be refused")
        .name()
        .into_owned()
}

#[test]
fn accepts_v2x_hubs_spat_datagram() {
    let d = text(&fields(SPAT));
    assert!(d.starts_with("Version=0.7\nType=SPAT\nPSID=0x8002\n"));
    let r = parse_ifm(d.as_bytes()).unwrap();
    assert_eq!(r.msg_type, "SPAT");
    assert_eq!(r.psid, 0x82);
    assert_eq!(r.priority, 7);
    assert_eq!(r.tx_mode, TxMode::Cont);
    assert_eq!(r.channel, 183);
    assert_eq!(r.tx_interval, 0);
    assert_eq!(
        (r.delivery_start.as_str(), r.delivery_stop.as_str()),
        ("", "")
    );
    assert!(!r.sign);
    let Payload::Frame(frame) = &r.payload else {
        panic!("a bare frame: {:?}", r.payload)
    };
    assert_eq!(frame.len(), SPAT.len() / 2);
    assert_eq!(frame[..3], [0x00, 0x13, 0x38]);
    assert_eq!(check_frame(frame), Ok(19), "SPaT is messageId 19");
    // Without the final newline, with CRLF, lower-case hex: the same.
    let crlf = d.replace('\n', "\r\n");
    let lower = with("Payload", &SPAT.to_lowercase());
    for variant in [d.trim_end(), &crlf, &lower] {
        assert_eq!(parse_ifm(variant.as_bytes()), Ok(r.clone()), "{variant:?}");
    }
}

#[test]
fn signature_alt_mode_and_p_encoded_psids() {
    let mut f = fields(SPAT);
    f[9].1 = "True".into();
    f[4].1 = "ALT".into();
    let r = parse_ifm(text(&f).as_bytes()).unwrap();
    assert!(r.sign);
    assert_eq!(r.tx_mode, TxMode::Alt);
    for (text, psid) in [
        ("0x20", 0x20),
        ("0020", 0x20),
        ("0x7F", 0x7F),
        ("0x8000", 0x80),
        ("0x8003", 0x83),
        ("0xBFFF", 0x407F),
        ("0xC00000", 0x4080),
        ("0xE0000000", 0x0020_4080),
        ("0xEFFFFFFF", wsmp::PSID_MAX),
    ] {
        assert_eq!(parse_psid(text), Ok(psid), "{text}");
        // The same octets as the WSMP header writes for that PSID.
        let mut out = Vec::new();
        wsmp::emit_psid(psid, &mut out).unwrap();
        let hex: String = out.iter().map(|b| format!("{b:02X}")).collect();
        assert_eq!(
            hex.trim_start_matches('0'),
            text.trim_start_matches("0x").trim_start_matches('0')
        );
    }
}

/// The example datagram with Type, PSID and Payload set.
fn typed(ty: &str, psid: &str, payload: &str) -> String {
    let mut f = fields(payload);
    f[1].1 = ty.into();
    f[2].1 = psid.into();
    text(&f)
}

fn vectors(file: &str) -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/vectors");
    std::fs::read_to_string(dir.join(file))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.trim().to_owned())
        .collect()
}

#[test]
fn real_vectors_are_message_frames() {
    let mut n = 0;
    for (file, ty, psid, id) in [
        ("bsm_hex.txt", "BSM", "0x20", 20),
        ("tim_hex.txt", "TIM", "0x8003", 31),
    ] {
        for line in vectors(file) {
            let d = typed(ty, psid, &line);
            let r = parse_ifm(d.as_bytes()).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(check_frame(r.payload.bytes()), Ok(id));
            n += 1;
            // Under another type's name: refused, never forwarded.
            let other = if ty == "BSM" { "TIM" } else { "BSM" };
            let psid = if ty == "BSM" { "0x8003" } else { "0x20" };
            assert_eq!(refusal(&typed(other, psid, &line)), "type_mismatch");
        }
    }
    assert!(n > 300, "{n} vectors");
    // V2X Hub's own signed SPaT is an SPDU forwarded as it is; the vanetza
    // CAM is signed too, but carries no J2735 MessageFrame.
    let signed = vectors("dot2/signed_hex.txt");
    let hex_of = |name: &str| {
        signed
            .iter()
            .find_map(|l| l.strip_prefix(name)?.split_whitespace().next())
            .unwrap()
            .to_owned()
    };
    let spat = hex_of("v2xhub-signed-spat-cert-signer ");
    let r = parse_ifm(with("Payload", &spat).as_bytes()).unwrap();
    assert!(matches!(&r.payload, Payload::Spdu(b) if b.len() == spat.len() / 2));
    assert_eq!(refusal(&typed("MAP", "0x8002", &spat)), "type_mismatch");
    let cam = hex_of("vanetza-cam-cert-signer-vwgolf8 ");
    assert_eq!(refusal(&with("Payload", &cam)), "not_a_message_frame");
}

/// Issue 28: V2X Hub writes a 933-octet TIM as a 2,019-octet datagram; it
/// used to be refused as oversize, though its WSM fits.
#[test]
fn a_933_octet_tim_in_a_2019_octet_datagram_is_accepted() {
    let tim = vectors("tim_hex.txt")
        .into_iter()
        .find(|l| l.len() == 2 * 933)
        .expect("the 933-octet TIM vector");
    let mut f = fields(&tim);
    f[1].1 = "TIM".into();
    f[2].1 = "0x8003".into();
    f[5].1 = "178".into();
    // V2X Hub's datagram ends without a newline.
    let d = text(&f).trim_end().to_owned();
    assert_eq!(d.len(), 2019, "as V2X Hub writes it");
    let r = parse_ifm(d.as_bytes()).unwrap();
    assert_eq!(r.payload.bytes().len(), 933);
    assert_eq!((r.msg_type.as_str(), r.psid), ("TIM", 0x83));
    // A payload no WSM can carry is refused before it is decoded, and a
    // datagram over the text bound without being read further.
    let mut long = vec![0x00, 0x1F, 0x85, 0x79];
    long.resize(4 + 0x579, 0xAB);
    let hex: String = long.iter().map(|b| format!("{b:02X}")).collect();
    assert_eq!(refusal(&typed("TIM", "0x8003", &hex)), "payload_too_long");
    assert_eq!(
        refusal(&typed("TIM", "0x8003", &"00".repeat(MAX_DATAGRAM))),
        "oversize"
    );
}

#[test]
fn type_psid_and_message_must_agree() {
    for (d, want) in [
        // A type the RSU does not forward (QueueWarning is testMessage08).
        (typed("QW", "0x8002", SPAT), "unknown_type"),
        (typed("TMSG08", "0x8002", SPAT), "unknown_type"),
        (typed("SPAT", "0x20", SPAT), "psid_not_for_type"),
        (typed("BSM", "0x8002", SPAT), "psid_not_for_type"),
        (typed("MAP", "0x8002", SPAT), "type_mismatch"),
        (typed("MAP", "0xE0000017", SPAT), "type_mismatch"),
        // TIM's envelope around a value that is no TravelerInformation.
        (typed("TIM", "0x8003", "001F03FFFFFF"), "undecodable_frame"),
        (typed("BSM", "0x20", "00140100"), "undecodable_frame"),
    ] {
        let e = parse_ifm(d.as_bytes()).expect_err(&d);
        assert_eq!(e.name(), want, "{d:?}: {e}");
        assert!(e.to_string().contains(e.field().unwrap().key()), "{e}");
    }
    assert_eq!(msg_type("SPAT").map(|t| t.message_id), Some(19));
    assert!(MSG_TYPES.iter().all(|t| !t.psids.is_empty()));
}

#[test]
fn every_malformed_variant_has_its_reason() {
    let good = text(&fields(SPAT));
    let mut non_ascii = good.clone().into_bytes();
    non_ascii[20] = 0xC3;
    assert_eq!(parse_ifm(&non_ascii).unwrap_err().name(), "not_ascii");
    let cases: Vec<(String, &str)> = vec![
        // Keys: missing, repeated, out of order, unknown, not Key=Value.
        (good.replace("TxInterval=0\n", ""), "missing_key"),
        (
            good.replace(&format!("Payload={SPAT}\n"), ""),
            "missing_key",
        ),
        (
            good.replace("Priority=7\n", "Priority=7\nPriority=7\n"),
            "repeated_key",
        ),
        (good.clone() + "Version=0.7\n", "repeated_key"),
        (
            good.replace("Priority=7\nTxMode=CONT\n", "TxMode=CONT\nPriority=7\n"),
            "out_of_order_key",
        ),
        (
            good.replace("Version=0.7\nType=SPAT\n", "Type=SPAT\nVersion=0.7\n"),
            "out_of_order_key",
        ),
        (
            good.replace("Encryption=False\n", "") + "Encryption=False\n",
            "out_of_order_key",
        ),
        (good.clone() + "Sequence=1\n", "unknown_key"),
        (
            good.replace("Type=SPAT\n", "Type=SPAT\nSequence=1\n"),
            "unknown_key",
        ),
        (good.replace("Type=SPAT\n", "Type SPAT\n"), "malformed_line"),
        (good.clone() + "\n", "malformed_line"),
        (String::new(), "malformed_line"),
        // Values.
        (with("Version", "0.6"), "unsupported_version"),
        (with("Type", ""), "bad_type"),
        (with("Type", "SPAT MAP"), "bad_type"),
        (with("Type", "FOO"), "unknown_type"),
        (with("PSID", "0xZZ"), "bad_psid"),
        (with("PSID", ""), "bad_psid"),
        (with("PSID", "0x80"), "psid_not_p_encoded"),
        (with("PSID", "0x7FFF"), "psid_not_p_encoded"),
        (with("PSID", "0x0120"), "psid_not_p_encoded"),
        (with("PSID", "0xF0000000"), "psid_out_of_range"),
        (with("PSID", "0x1E0000000"), "psid_out_of_range"),
        (with("Priority", "8"), "bad_priority"),
        (with("Priority", "-1"), "bad_priority"),
        (with("TxMode", "cont"), "bad_tx_mode"),
        (with("TxChannel", "SCH"), "bad_tx_channel"),
        (with("TxChannel", "171"), "bad_tx_channel"),
        (with("TxInterval", "x"), "bad_tx_interval"),
        (with("Signature", "true"), "bad_signature"),
        (with("Encryption", "True"), "encryption_unsupported"),
        (with("Encryption", "no"), "bad_encryption"),
        // Payload.
        (with("Payload", &SPAT.replace('A', "G")), "bad_hex"),
        (with("Payload", &SPAT[1..]), "odd_hex_length"),
        (with("Payload", ""), "not_a_message_frame"),
        (with("Payload", "0013"), "not_a_message_frame"),
        (
            with("Payload", &SPAT[..SPAT.len() - 2]),
            "not_a_message_frame",
        ),
        (with("Payload", &format!("{SPAT}00")), "not_a_message_frame"),
        (with("Payload", "80133801"), "not_a_message_frame"),
        (with("Payload", "0013C001"), "not_a_message_frame"),
        (with("Payload", "001300"), "not_a_message_frame"),
        (with("Payload", "03810040"), "bad_spdu"),
        (with("Payload", &"00".repeat(1401)), "payload_too_long"),
        (with("Payload", &"00".repeat(2100)), "oversize"),
    ];
    for (d, want) in &cases {
        let e = parse_ifm(d.as_bytes()).expect_err(d);
        assert_eq!(e.name(), *want, "{d:?}: {e}");
        // Every refusal about a field names it in its message.
        if let Some(field) = e.field() {
            assert!(e.to_string().contains(field.key()), "{e}");
        }
    }
    assert_eq!(
        parse_ifm(cases[4].0.as_bytes()).unwrap_err(),
        IfmError::OutOfOrderKey {
            found: Field::TxMode,
            expected: Field::Priority
        }
    );
}

#[test]
fn refusal_names_are_stable() {
    assert_eq!(
        IfmRefusal::BadValue(Field::TxChannel).name(),
        "bad_tx_channel"
    );
    assert_eq!(IfmRefusal::PayloadTooLong.name(), "payload_too_long");
    assert_eq!(IfmRefusal::CannotSign.name(), "cannot_sign");
    let mut stats = IfmStats::default();
    assert!(stats.is_empty());
    stats.received = 2;
    stats.forwarded = 1;
    stats.refused.add(IfmRefusal::OddHexLength);
    assert_eq!(
        serde_json::to_value(&stats).unwrap().to_string(),
        r#"{"forwarded":1,"received":2,"refused":{"odd_hex_length":1}}"#
    );
    for (r, name) in [
        (IfmRefusal::SourceNotAllowed, "source_not_allowed"),
        (IfmRefusal::RateLimitedSource, "rate_limited_source"),
        (IfmRefusal::RateLimitedTotal, "rate_limited_total"),
        (IfmRefusal::UnknownType, "unknown_type"),
        (IfmRefusal::PsidNotForType, "psid_not_for_type"),
        (IfmRefusal::TypeMismatch, "type_mismatch"),
        (IfmRefusal::UndecodableFrame, "undecodable_frame"),
    ] {
        assert_eq!(r.name(), name);
    }
    stats.sources_evicted = 3;
    assert_eq!(serde_json::to_value(&stats).unwrap()["sources_evicted"], 3);
}
