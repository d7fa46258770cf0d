//! `v2x decode` on signed IEEE 1609.2 SPDUs, as a user runs it: frames
//! signed with a PKI that `v2x pki init` wrote, verified with `--trust`, and
//! the real signed CAM of `../shared/vectors/dot2/`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;
use v2x_codec::wsmp::WsmRepr;
use v2x_security::time::time64_from_unix_us;
use v2x_security::{Credential, Role, Signer, SignerForm};
use v2x_sim::pki_files::load_pki;

/// 2024-06-01 00:00:00 UTC, Unix ms: inside the emulated PKI's validity.
const UNIX_MS: u64 = 1_717_200_000_000;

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

fn init(dir: &Path, seed: u64) {
    let out = v2x(
        &[
            "pki",
            "init",
            "--out",
            dir.to_str().unwrap(),
            "--seed",
            &seed.to_string(),
        ],
        b"",
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn shared(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/vectors")
        .join(path)
}

/// The first real BSM MessageFrame.
fn bsm_frame() -> Vec<u8> {
    let text = std::fs::read_to_string(shared("bsm_hex.txt")).unwrap();
    hex::decode(text.lines().next().unwrap().trim()).unwrap()
}

fn wsm(spdu: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    WsmRepr::new(0x20, spdu.len()).emit(spdu, &mut out).unwrap();
    out
}

struct Frames {
    signer: Credential,
    stranger: Credential,
    t_us: u64,
    /// Certificate signer, bare Ieee1609Dot2Data.
    cert: Vec<u8>,
    /// Digest signer, in a WSM.
    digest_wsm: Vec<u8>,
    /// `cert` with one bit of the signature flipped.
    forged: Vec<u8>,
    /// A vehicle the folder does not hold, by digest, then by certificate.
    stranger_digest: Vec<u8>,
    stranger_cert: Vec<u8>,
}

fn frames(dir: &Path, seed: u64) -> Frames {
    let pki = load_pki(dir, seed).unwrap();
    let signer = pki.credential(Role::Vehicle, 0);
    let stranger = pki.credential(Role::Vehicle, 9);
    let t_us = time64_from_unix_us(UNIX_MS * 1_000) + 123_456;
    let frame = bsm_frame();
    let s = Signer::new(signer.clone());
    let cert = s.sign_with(&frame, 0x20, t_us, SignerForm::Certificate);
    let digest_wsm = wsm(&s.sign_with(&frame, 0x20, t_us + 100_000, SignerForm::Digest));
    let mut forged = cert.clone();
    *forged.last_mut().unwrap() ^= 0x01;
    let st = Signer::new(stranger.clone());
    Frames {
        stranger_digest: st.sign_with(&frame, 0x20, t_us, SignerForm::Digest),
        stranger_cert: st.sign_with(&frame, 0x20, t_us, SignerForm::Certificate),
        signer,
        stranger,
        t_us,
        cert,
        digest_wsm,
        forged,
    }
}

fn input(lines: &[&[u8]]) -> Vec<u8> {
    let mut out = String::new();
    for line in lines {
        out.push_str(&hex::encode(line));
        out.push('\n');
    }
    out.into_bytes()
}

#[test]
fn signed_frames_verify_against_the_pki_folder_that_signed_them() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("pki");
    init(&dir, 1);
    let f = frames(&dir, 1);
    let stdin = input(&[
        &f.cert,
        &f.digest_wsm,
        &f.forged,
        &f.cert[..f.cert.len() / 2],
        &f.cert[..12],
        &f.stranger_digest,
        &f.stranger_cert,
    ]);
    let out = v2x(&["decode", "--trust", dir.to_str().unwrap()], &stdin);
    assert_eq!(out.status.code(), Some(1), "one bad line");
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 7);
    let id = hex::encode(f.signer.id());

    let l = &lines[0];
    assert_eq!(l["verified"], true, "{l}");
    assert_eq!(l["signer"]["certificate"], id);
    assert_eq!(l["psid"], 0x20);
    assert_eq!(l["generation_time"]["time64_us"], f.t_us);
    assert_eq!(l["generation_time"]["utc"], "2024-06-01T00:00:00.123456Z");
    assert!(l["msg_cnt"].is_u64(), "the BSM decodes: {l}");
    assert!(l.get("verify_error").is_none());

    let l = &lines[1];
    assert_eq!(l["verified"], true, "{l}");
    assert_eq!(l["signer"]["digest"], id);
    assert_eq!(l["psid"], 0x20);
    assert!(l.get("wsmp_psid").is_none(), "same PSID in WSMP and 1609.2");
    assert_eq!(l["generation_time"]["time64_us"], f.t_us + 100_000);

    let l = &lines[2];
    assert_eq!(l["verified"], false, "{l}");
    assert_eq!(l["verify_error"], "spdu_crypto_verification_failure");
    assert_eq!(l["verify_detail"], "signature verification failed");
    assert_eq!(l["signer"]["certificate"], id);

    // Cut inside the signer: the frame is whole, the 1609.2 part is not.
    let l = &lines[3];
    assert!(l["msg_cnt"].is_u64(), "{l}");
    assert!(
        l["dot2_error"].as_str().unwrap().contains("malformed"),
        "{l}"
    );
    assert_eq!(l["verified"], false);
    assert_eq!(l["verify_error"], "spdu_parsing_invalid_input");
    assert!(l.get("signer").is_none());
    // Cut inside the frame: an error object, and the next line goes on.
    assert_eq!(lines[4]["line"], 5);
    assert_eq!(lines[4]["kind"], "truncated", "{}", lines[4]);

    let stranger = hex::encode(f.stranger.id());
    let l = &lines[5];
    assert_eq!(l["verify_error"], "signer_certificate_not_found", "{l}");
    assert_eq!(l["signer"]["digest"], stranger);
    let l = &lines[6];
    assert_eq!(l["verified"], true, "issued by the folder's aa: {l}");
    assert_eq!(l["signer"]["certificate"], stranger);
}

#[test]
fn another_pki_does_not_verify_them_and_no_trust_does_not_try() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    init(&a, 1);
    init(&b, 2);
    let f = frames(&a, 1);
    let stdin = input(&[&f.cert, &f.digest_wsm]);

    let out = v2x(&["decode", "--trust", b.to_str().unwrap()], &stdin);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out);
    assert_eq!(lines[0]["verified"], false);
    assert_eq!(lines[0]["verify_error"], "certificate_chain_invalid");
    assert_eq!(lines[1]["verified"], false);
    assert_eq!(lines[1]["verify_error"], "signer_certificate_not_found");

    let out = v2x(&["decode"], &stdin);
    assert!(out.status.success());
    for l in json_lines(&out) {
        assert!(l.get("verified").is_none(), "{l}");
        assert_eq!(l["security"], "signed-unverified");
        assert!(l["generation_time"]["time64_us"].is_u64());
    }

    // The receiver's clock an hour later: too old.
    let later = (UNIX_MS + 3_600_000).to_string();
    let args = [
        "decode",
        "--trust",
        a.to_str().unwrap(),
        "--at-unix-ms",
        &later,
    ];
    let lines = json_lines(&v2x(&args, &stdin));
    assert_eq!(
        lines[0]["verify_error"],
        "spdu_relevance_generation_time_too_old"
    );
    // ... and at the signing time, fine.
    let at = UNIX_MS.to_string();
    let args = [
        "decode",
        "--trust",
        a.to_str().unwrap(),
        "--at-unix-ms",
        &at,
    ];
    let lines = json_lines(&v2x(&args, &stdin));
    assert_eq!(lines[0]["verified"], true);
    assert_eq!(lines[1]["verified"], true);
}

#[test]
fn a_folder_that_is_no_pki_is_refused_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = v2x(&["decode", "--trust", tmp.path().to_str().unwrap()], b"");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("root.oer") && stderr.contains("missing"),
        "{stderr}"
    );
}

fn vector(label: &str) -> String {
    let text = std::fs::read_to_string(shared("dot2/signed_hex.txt")).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(label)?.strip_prefix(' ').map(str::to_owned))
        .unwrap()
}

#[test]
fn the_real_signed_cam_reports_its_signer_and_generation_time() {
    let cam = vector("vanetza-cam-cert-signer-vwgolf8");
    let tmp = tempfile::tempdir().unwrap();
    init(tmp.path(), 1);
    for trust in [None, Some(tmp.path())] {
        let mut args = vec!["decode"];
        if let Some(dir) = trust {
            args.extend(["--trust", dir.to_str().unwrap()]);
        }
        let out = v2x(&args, format!("{cam}\n{cam}\n").as_bytes());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines = json_lines(&out);
        assert_eq!(lines.len(), 2, "both lines");
        let l = &lines[0];
        assert_eq!(l["signer"]["certificate"], "127cff384ce0b890", "{l}");
        assert_eq!(l["psid"], 36);
        assert_eq!(l["generation_time"]["time64_us"], 501_427_679_447_061u64);
        assert_eq!(l["generation_time"]["utc"], "2019-11-21T13:27:54.447061Z");
        assert_eq!(l["security"], "signed-unverified");
        // A CAM, not a J2735 MessageFrame: a typed field, not a failed line.
        assert!(l["frame_error"]["kind"].is_string(), "{l}");
        assert!(l.get("error").is_none());
        match trust {
            None => assert!(l.get("verified").is_none()),
            // Its issuer is not in our PKI.
            Some(_) => {
                assert_eq!(l["verified"], false);
                assert_eq!(l["verify_error"], "certificate_chain_invalid");
            }
        }
        assert_eq!(lines[1], lines[0]);
    }
}
