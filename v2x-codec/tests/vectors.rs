//! The 327 real J2735 BSM frames in `../shared/vectors` (from deployed
//! equipment and public V2X software) must decode, match their published
//! field values, and re-encode byte-identically, through the wire types, the
//! domain JSON and JER alike.

use std::path::PathBuf;

use v2x_codec::domain::Bsm;
use v2x_codec::{decode_frame, encode_frame, jer, Message, WireMessage};

fn vectors_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/vectors")
}

fn frames() -> Vec<Vec<u8>> {
    let path = vectors_dir().join("bsm_hex.txt");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (the shared vectors must sit beside the project)",
            path.display()
        )
    });
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| hex::decode(l.trim()).expect("hex line"))
        .collect()
}

/// One row of bsm_index.tsv: the published wire-unit field values.
#[derive(Debug)]
struct IndexRow {
    line: usize,
    bytes: usize,
    msg_cnt: u8,
    id: u32,
    sec_mark: u16,
    lat: i32,
    long: i32,
    speed: u16,
    heading: u16,
}

fn index() -> Vec<IndexRow> {
    let text = std::fs::read_to_string(vectors_dir().join("bsm_index.tsv")).expect("bsm_index.tsv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split('\t').collect();
    assert_eq!(
        header[..9],
        ["line", "bytes", "msgCnt", "id", "secMark", "lat", "long", "speed", "heading"]
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            IndexRow {
                line: f[0].parse().unwrap(),
                bytes: f[1].parse().unwrap(),
                msg_cnt: f[2].parse().unwrap(),
                id: u32::from_str_radix(f[3], 16).unwrap(),
                sec_mark: f[4].parse().unwrap(),
                lat: f[5].parse().unwrap(),
                long: f[6].parse().unwrap(),
                speed: f[7].parse().unwrap(),
                heading: f[8].parse().unwrap(),
            }
        })
        .collect()
}

fn bsm(wire: WireMessage) -> v2x_codec::wire::BasicSafetyMessage {
    match wire {
        WireMessage::Bsm(b) => b,
        other => panic!("expected a BSM, got {}", other.type_name()),
    }
}

#[test]
fn all_vectors_decode_reencode_and_match_the_index() {
    let frames = frames();
    let index = index();
    assert_eq!(frames.len(), 327);
    assert_eq!(index.len(), frames.len());
    let mut with_part_ii = 0;
    for (frame, row) in frames.iter().zip(&index) {
        assert_eq!(frame.len(), row.bytes, "line {}", row.line);
        let wire = decode_frame(frame).unwrap_or_else(|e| panic!("line {}: {e}", row.line));
        assert_eq!(
            encode_frame(&wire).unwrap(),
            *frame,
            "line {} re-encodes",
            row.line
        );
        let b = bsm(wire);
        let c = &b.core_data;
        assert_eq!(c.msg_cnt.0, row.msg_cnt, "line {} msgCnt", row.line);
        assert_eq!(u32::from_be_bytes(*c.id.0), row.id, "line {} id", row.line);
        assert_eq!(c.sec_mark.0, row.sec_mark, "line {} secMark", row.line);
        assert_eq!(c.lat.0, row.lat, "line {} lat", row.line);
        assert_eq!(c.long.0, row.long, "line {} long", row.line);
        assert_eq!(c.speed.0, row.speed, "line {} speed", row.line);
        assert_eq!(c.heading.0, row.heading, "line {} heading", row.line);
        with_part_ii += usize::from(b.part_ii.is_some());
    }
    // The set is meant to exercise Part II; make sure it does.
    assert!(
        with_part_ii > 100,
        "only {with_part_ii} frames carry Part II"
    );
}

#[test]
fn domain_json_round_trip_is_byte_exact() {
    for (i, frame) in frames().iter().enumerate() {
        let wire = decode_frame(frame).unwrap();
        let message = Message::from_wire(&wire).unwrap();
        let json = serde_json::to_string(&message).unwrap();
        let back: Message = serde_json::from_str(&json).unwrap();
        assert_eq!(back, message, "line {}", i + 1);
        let rewire = back.to_wire().unwrap();
        assert_eq!(rewire, wire, "line {}", i + 1);
        assert_eq!(encode_frame(&rewire).unwrap(), *frame, "line {}", i + 1);
    }
}

#[test]
fn domain_values_are_si() {
    // Line 2 of the index: lat 389557079, long -771505975, speed 0,
    // heading 10201 (0.0125 degree).
    let frame = &frames()[1];
    let Message::BasicSafetyMessage(b) = v2x_codec::decode(frame).unwrap() else {
        panic!("not a BSM")
    };
    assert_eq!(b.lat_deg, Some(38.9557079));
    assert_eq!(b.lon_deg, Some(-77.1505975));
    assert_eq!(b.speed_mps, Some(0.0));
    assert_eq!(b.heading_deg, Some(127.5125));
    assert_eq!(b.sec_mark_s, Some(38.283));
    // Domain -> wire checks ranges and names the field.
    let mut bad: Bsm = b.clone();
    bad.speed_mps = Some(200.0);
    let err = bad.to_wire().unwrap_err();
    assert_eq!(err.field, "BasicSafetyMessage.speed_mps");
    bad.speed_mps = Some(f64::NAN);
    assert_eq!(
        bad.to_wire().unwrap_err().field,
        "BasicSafetyMessage.speed_mps"
    );
    let mut bad = b;
    bad.lat_deg = Some(90.5);
    assert_eq!(
        bad.to_wire().unwrap_err().field,
        "BasicSafetyMessage.lat_deg"
    );
}

#[test]
fn jer_round_trip() {
    for (i, frame) in frames().iter().enumerate() {
        let wire = decode_frame(frame).unwrap();
        let value = jer::to_jer(&wire).unwrap();
        assert_eq!(value["messageId"], 20);
        let back = jer::from_jer(&value).unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
        assert_eq!(back, wire, "line {}", i + 1);
    }
}
