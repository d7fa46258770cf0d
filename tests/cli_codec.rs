//! `v2x decode` and `v2x encode` as a user runs them: the real binary on the
//! real vectors.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

use base64::Engine as _;
use serde_json::Value;

fn vectors_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/vectors/bsm_hex.txt")
}

fn vector_lines() -> Vec<String> {
    std::fs::read_to_string(vectors_path())
        .unwrap()
        .lines()
        .map(|l| l.trim().to_owned())
        .filter(|l| !l.is_empty())
        .collect()
}

fn v2x(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    let writer = std::thread::spawn(move || input.write_all(&data));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    out
}

fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

fn text_lines(out: &Output) -> Vec<String> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn decode_jer_prints_327_lines_and_encode_jer_inverts_it() {
    let path = vectors_path();
    let out = v2x(&["decode", "--format", "jer", path.to_str().unwrap()], b"");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 327);
    for l in &lines {
        assert_eq!(l["messageId"], 20);
        assert!(l["value"]["coreData"]["lat"].is_i64(), "{l}");
    }
    let back = v2x(&["encode", "--format", "jer"], &out.stdout);
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );
    assert_eq!(text_lines(&back), vector_lines());
}

#[test]
fn decode_json_is_si_and_encode_json_inverts_it() {
    let input = vector_lines().join("\n");
    let out = v2x(&["decode"], input.as_bytes());
    assert!(out.status.success());
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 327);
    // Line 1 of the index: lat 389566368 (1e-7 degree), speed 338 (0.02 m/s).
    assert_eq!(lines[0]["type"], "BasicSafetyMessage");
    assert_eq!(lines[0]["lat_deg"], 38.9566368);
    assert_eq!(lines[0]["speed_mps"], 6.76);
    let back = v2x(&["encode"], &out.stdout);
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );
    assert_eq!(text_lines(&back), vector_lines());
}

#[test]
fn decode_prints_tims_as_jer_and_domain_json_and_encode_inverts_both() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/vectors/tim_hex.txt");
    let hex_lines: Vec<String> = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .map(|l| l.trim().to_owned())
        .filter(|l| !l.is_empty())
        .collect();
    let jer = v2x(&["decode", "--format", "jer", path.to_str().unwrap()], b"");
    assert!(
        jer.status.success(),
        "{}",
        String::from_utf8_lossy(&jer.stderr)
    );
    let lines = json_lines(&jer);
    assert_eq!(lines.len(), 15);
    for l in &lines {
        assert_eq!(l["messageId"], 31);
        assert!(l["value"]["dataFrames"][0]["durationTime"].is_u64(), "{l}");
    }
    // Line 2 (V2X Hub): advisory ITIS 4885.
    assert_eq!(
        lines[1]["value"]["dataFrames"][0]["content"]["advisory"][0]["item"]["itis"],
        4885
    );
    let back = v2x(&["encode", "--format", "jer"], &jer.stdout);
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );
    assert_eq!(text_lines(&back), hex_lines);

    let domain = v2x(&["decode", path.to_str().unwrap()], b"");
    assert!(
        domain.status.success(),
        "{}",
        String::from_utf8_lossy(&domain.stderr)
    );
    let lines = json_lines(&domain);
    assert_eq!(lines.len(), 15);
    assert_eq!(lines[1]["type"], "TravelerInformation");
    let frame = &lines[1]["data_frames"][0];
    assert_eq!(frame["duration_s"], 604_800.0);
    assert_eq!(frame["regions"][0]["lane_width_m"], 16.0);
    assert_eq!(frame["regions"][0]["anchor"]["lat_deg"], 40.4793681);
    let back = v2x(&["encode"], &domain.stdout);
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );
    assert_eq!(text_lines(&back), hex_lines);
}

#[test]
fn failing_lines_are_reported_and_the_rest_decoded() {
    let v = vector_lines();
    let input = format!("{}\n!! not a frame !!\n\n{}\n{}\n", v[0], &v[1][..20], v[2]);
    let out = v2x(&["decode"], input.as_bytes());
    assert_eq!(out.status.code(), Some(1));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 4, "blank lines are skipped");
    assert_eq!(lines[0]["type"], "BasicSafetyMessage");
    assert_eq!(lines[1]["line"], 2);
    assert_eq!(lines[1]["kind"], "input");
    assert_eq!(lines[2]["line"], 4);
    assert_eq!(lines[2]["kind"], "truncated");
    assert!(lines[2]["error"].as_str().unwrap().contains("truncated"));
    assert_eq!(lines[3]["type"], "BasicSafetyMessage");
}

#[test]
fn base64_and_binary_input() {
    let v = vector_lines();
    let bytes = hex::decode(&v[5]).unwrap();
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
    let from_b64 = v2x(
        &["decode", "--input", "base64", "--format", "jer"],
        b64.as_bytes(),
    );
    let from_auto = v2x(&["decode", "--format", "jer"], b64.as_bytes());
    let from_bin = v2x(&["decode", "--input", "bin", "--format", "jer"], &bytes);
    let from_hex = v2x(
        &["decode", "--input", "hex", "--format", "jer"],
        v[5].as_bytes(),
    );
    for out in [&from_b64, &from_auto, &from_bin] {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        assert_eq!(json_lines(out), json_lines(&from_hex));
    }
}

#[test]
fn wsm_wrapped_unsecured_and_signed_input() {
    let v = vector_lines();
    let jer = v2x(&["decode", "--format", "jer"], v[0].as_bytes());
    let wrapped = v2x(
        &[
            "encode", "--format", "jer", "--wrap", "wsm", "--psid", "0x20",
        ],
        &jer.stdout,
    );
    assert!(wrapped.status.success());
    let wsm_hex = text_lines(&wrapped).remove(0);
    // WSMP v3, TPID 0, PSID 0x20, WSM length 101; 1609.2 v3, unsecured, 98.
    assert!(wsm_hex.starts_with("03002065038062"), "{wsm_hex}");
    let out = v2x(&["decode", "--input", "wsm"], wsm_hex.as_bytes());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let line = &json_lines(&out)[0];
    assert_eq!(line["psid"], 32);
    assert_eq!(line["security"], "unsecured");
    assert_eq!(line["msg_cnt"], 22);

    // Signed 1609.2 data as deployed equipment sends it:
    // 03 81 <hashId> 40 03 80 <len> <frame> <headerInfo, signer, signature>.
    let frame = hex::decode(&v[1]).unwrap();
    let mut signed = vec![0x03, 0x81, 0x00, 0x40, 0x03, 0x80, frame.len() as u8];
    signed.extend_from_slice(&frame);
    signed.extend_from_slice(&[0x40, 0x01, 0x20, 0x80, 0x00]);
    let out = v2x(
        &["decode", "--input", "wsm"],
        hex::encode(&signed).as_bytes(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let line = &json_lines(&out)[0];
    assert_eq!(line["security"], "signed-unverified");
    assert_eq!(line["msg_cnt"], 25);
    // The same bytes are recognised in auto mode too.
    let auto = v2x(&["decode"], hex::encode(&signed).as_bytes());
    assert_eq!(json_lines(&auto)[0]["security"], "signed-unverified");
}

#[test]
fn encode_rejects_out_of_range_values_naming_the_field() {
    let v = vector_lines();
    let out = v2x(&["decode"], v[1].as_bytes());
    let mut value: Value = json_lines(&out).remove(0);
    value["heading_deg"] = Value::from(360.5);
    let back = v2x(&["encode"], value.to_string().as_bytes());
    assert_eq!(back.status.code(), Some(1));
    let err = &json_lines(&back)[0];
    assert_eq!(err["kind"], "conversion");
    assert!(
        err["error"]
            .as_str()
            .unwrap()
            .contains("BasicSafetyMessage.heading_deg"),
        "{err}"
    );
}

/// A capture whose last record is cut short (its writer killed part-way
/// through it, in the record header or in the packet): every whole record is
/// decoded, the cut one is reported on stderr and skipped, and the run
/// succeeds, as `v2x replay` reads such a capture.
#[test]
fn decode_reads_a_capture_up_to_a_record_cut_short() {
    let sample =
        std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pcaps/rsu-1.pcap")).unwrap();
    // The first three records, whole (big- or little-endian header).
    let word = |at: usize| {
        let b: [u8; 4] = sample[at..at + 4].try_into().unwrap();
        if sample[..4] == [0xA1, 0xB2, 0xC3, 0xD4] {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    };
    let mut ends = vec![24];
    for _ in 0..3 {
        let at = *ends.last().unwrap();
        ends.push(at + 16 + word(at + 8) as usize);
    }
    let dir = tempfile::tempdir().unwrap();
    for cut in [5, 16, 30] {
        let path = dir.path().join(format!("cut-{cut}.pcap"));
        std::fs::write(&path, &sample[..ends[2] + cut]).unwrap();
        let out = v2x(&["decode", "--input", "pcap", path.to_str().unwrap()], b"");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "cut at {cut}: {stderr}");
        let lines = json_lines(&out);
        assert_eq!(lines.len(), 2, "cut at {cut}: the two whole records");
        assert!(lines.iter().all(|l| l["type"].is_string()), "{lines:?}");
        assert!(
            stderr.contains("cut-") && stderr.contains("record cut short"),
            "cut at {cut}: {stderr}"
        );
    }
}

#[test]
fn decode_reads_the_sample_captures() {
    for node in ["obu-100", "rsu-1", "uav-2"] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("pcaps/{node}.pcap"));
        let out = v2x(&["decode", "--input", "pcap", path.to_str().unwrap()], b"");
        assert!(
            out.status.success(),
            "{node}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        let lines = json_lines(&out);
        let tshark = Command::new("tshark")
            .arg("-r")
            .arg(&path)
            .output()
            .expect("tshark");
        let frames = String::from_utf8_lossy(&tshark.stdout).lines().count();
        assert_eq!(lines.len(), frames, "{node}: one line per captured frame");
        let mut times = Vec::new();
        for l in &lines {
            assert!(l["type"].is_string(), "{l}");
            assert_eq!(l["psid"], 32);
            times.push(l["time_s"].as_f64().unwrap());
        }
        assert!(
            times.windows(2).all(|w| w[0] <= w[1]),
            "{node}: capture in time order"
        );
        let types: std::collections::BTreeSet<&str> =
            lines.iter().map(|l| l["type"].as_str().unwrap()).collect();
        assert!(
            types.contains("BasicSafetyMessage") && types.contains("QueueWarning"),
            "{node}: {types:?}"
        );
    }
}

/// An input line that never ends (`/dev/zero`) is a typed error after 1 MiB,
/// not an allocation of the whole input (issue 13).
#[test]
fn an_endless_line_is_a_typed_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_v2x"))
        .args(["decode", "/dev/zero"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let line = String::from_utf8_lossy(&out.stdout);
    assert!(line.contains("line longer than 1048576 octets"), "{line}");
}
