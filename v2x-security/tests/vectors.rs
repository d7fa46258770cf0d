//! Real signed SPDUs from other stacks (`../shared/vectors/dot2/`).

mod common;

use common::vector;
use v2x_security::{
    decode_certificate, decode_spdu, encode_certificate, encode_spdu, hashed_id8, parse_signed,
    Pki, SignerForm, SignerRef, Verifier, VerifierConfig,
};

const CAM: &str = "vanetza-cam-cert-signer-vwgolf8";
const CAM_CERT: &str = "vanetza-at-cert-vwgolf8";
const CAM_GENERATION_TIME: u64 = 501_427_679_447_061;
const CAM_SIGNER: [u8; 8] = [0x12, 0x7c, 0xff, 0x38, 0x4c, 0xe0, 0xb8, 0x90];

/// A verifier that pins the vanetza certificate (its CA is not part of the
/// vector, so the chain cannot be checked; the README says to verify the
/// signature with the certificate's key). The anchor is an unrelated
/// emulated root.
fn cam_verifier() -> Verifier {
    let pki = Pki::from_seed(1);
    let mut v = Verifier::new(&pki.root.certificate, VerifierConfig::default()).unwrap();
    assert_eq!(v.pin_certificate(&vector(CAM_CERT)).unwrap(), CAM_SIGNER);
    v
}

#[test]
fn vanetza_certificate_decodes_reencodes_and_has_the_readme_hashed_id8() {
    let bytes = vector(CAM_CERT);
    let cert = decode_certificate(&bytes).unwrap();
    assert_eq!(encode_certificate(&cert), bytes);
    assert_eq!(hashed_id8(&bytes), CAM_SIGNER);
    let info = v2x_security::CertInfo::new(&cert, &bytes).unwrap();
    assert_eq!(info.app_psids, [36, 37]);
    assert!(info.valid_at(CAM_GENERATION_TIME));
    assert_eq!(
        info.valid_until_us - info.valid_from_us,
        168 * 3_600 * 1_000_000
    );
}

#[test]
fn vanetza_cam_decodes_reencodes_byte_exactly_and_verifies() {
    let spdu = vector(CAM);
    assert_eq!(encode_spdu(&decode_spdu(&spdu).unwrap()).unwrap(), spdu);
    let parsed = parse_signed(&spdu).unwrap();
    match &parsed.signer {
        SignerRef::Certificate { bytes, .. } => assert_eq!(*bytes, &vector(CAM_CERT)[..]),
        other => panic!("{other:?}"),
    }
    let verified = cam_verifier().verify(&spdu, CAM_GENERATION_TIME).unwrap();
    assert_eq!(verified.psid, 36);
    assert_eq!(verified.generation_time_us, CAM_GENERATION_TIME);
    assert_eq!(verified.signer, CAM_SIGNER);
    assert_eq!(verified.signer_form, SignerForm::Certificate);
    assert_eq!(verified.payload, parsed.payload);
    // GeoNetworking common header first: not a J2735 frame, 0x56 octets.
    assert_eq!(verified.payload.len(), 0x56);
}

#[test]
fn vanetza_cam_fails_after_any_single_bit_flip_in_tbs_data_or_signature() {
    let spdu = vector(CAM);
    let parsed = parse_signed(&spdu).unwrap();
    let tbs_start = 3;
    let tbs_end = tbs_start + parsed.tbs_data.len();
    // ecdsaNistP256Signature, rSig a compressed point (compressed-y-0),
    // then the 32 octets of R.x and the 32 of s.
    let signature_start = spdu.len() - 66;
    assert_eq!(&spdu[signature_start..signature_start + 2], [0x80, 0x82]);
    let mut verifier = cam_verifier();
    let mut crypto = 0;
    let mut flipped = 0;
    for byte in (tbs_start..tbs_end).chain(signature_start + 2..spdu.len()) {
        for bit in 0..8 {
            let mut bad = spdu.clone();
            bad[byte] ^= 1 << bit;
            let err = verifier
                .verify(&bad, CAM_GENERATION_TIME)
                .expect_err(&format!("octet {byte} bit {bit} flipped still verifies"));
            flipped += 1;
            crypto += usize::from(err.name() == "spdu_crypto_verification_failure");
        }
    }
    assert_eq!(flipped, 8 * (parsed.tbs_data.len() + 64));
    // Most flips keep the structure and are caught by the signature.
    assert!(crypto * 10 > flipped * 8, "{crypto} of {flipped}");
    // The rSig choice: compressed-y-1 names the other point R, refused.
    let mut other_y = spdu.clone();
    other_y[signature_start + 1] = 0x83;
    let err = verifier.verify(&other_y, CAM_GENERATION_TIME).unwrap_err();
    assert_eq!(err.name(), "spdu_crypto_verification_failure");
    // And the genuine SPDU still verifies after all that.
    verifier.verify(&spdu, CAM_GENERATION_TIME).unwrap();
    // x-only (0x82 -> 0x80) is the same ECDSA signature (r = R.x) in the
    // other encoding 1609.2 allows: it verifies, as it does in any 1609.2
    // implementation; it is not a second acceptance of the SPDU.
    let mut x_only = spdu.clone();
    x_only[signature_start + 1] = 0x80;
    let err = verifier.verify(&x_only, CAM_GENERATION_TIME).unwrap_err();
    assert_eq!(err.name(), "spdu_relevance_replayed_spdu");
}

#[test]
fn vanetza_cam_with_a_digest_signer_verifies_once_the_certificate_is_known() {
    let spdu = vector(CAM);
    let cert = vector(CAM_CERT);
    // The signature covers SHA-256(certificate), not the signer field: the
    // same SPDU with a digest signer is the same signed message.
    let start = spdu.windows(cert.len()).position(|w| w == cert).unwrap();
    assert_eq!(&spdu[start - 3..start], [0x81, 0x01, 0x01]);
    let mut digest = spdu[..start - 3].to_vec();
    digest.push(0x80);
    digest.extend_from_slice(&CAM_SIGNER);
    digest.extend_from_slice(&spdu[start + cert.len()..]);
    let v = cam_verifier().verify(&digest, CAM_GENERATION_TIME).unwrap();
    assert_eq!(v.signer_form, SignerForm::Digest);
    // Without the certificate: not found; with it but no trusted CA: the
    // chain is refused.
    let mut stranger = Verifier::new(
        &Pki::from_seed(1).root.certificate,
        VerifierConfig::default(),
    )
    .unwrap();
    let err = stranger.verify(&digest, CAM_GENERATION_TIME).unwrap_err();
    assert_eq!(err.name(), "signer_certificate_not_found");
    let err = stranger.verify(&spdu, CAM_GENERATION_TIME).unwrap_err();
    assert_eq!(err.name(), "certificate_chain_invalid");
}

#[test]
fn deployed_j2735_spdus_decode_and_reencode_byte_exactly() {
    for (label, trailing_zero) in [
        ("ode-signed-bsm-digest-signer", true),
        ("v2xhub-signed-spat-cert-signer", false),
        ("ode-signed-tim-cert-signer", true),
    ] {
        let mut spdu = vector(label);
        if trailing_zero {
            assert_eq!(spdu.pop(), Some(0), "{label}");
        }
        let decoded = decode_spdu(&spdu).unwrap_or_else(|e| panic!("{label}: {e}"));
        assert_eq!(encode_spdu(&decoded).unwrap(), spdu, "{label}");
        parse_signed(&spdu).unwrap_or_else(|e| panic!("{label}: {e}"));
    }
}

#[test]
fn deployed_spdus_are_refused_with_the_reason_they_cannot_be_verified() {
    let mut verifier = cam_verifier();
    let mut bsm = vector("ode-signed-bsm-digest-signer");
    bsm.pop();
    let err = verifier.verify(&bsm, 0).unwrap_err();
    assert_eq!(err.name(), "signer_certificate_not_found");
    // Implicit certificates need ECQV reconstruction: not emulated.
    for label in [
        "v2xhub-signed-spat-cert-signer",
        "ode-signed-tim-cert-signer",
    ] {
        let mut spdu = vector(label);
        if spdu.last() == Some(&0) && label.starts_with("ode") {
            spdu.pop();
        }
        let err = verifier.verify(&spdu, 0).unwrap_err();
        assert_eq!(
            err.name(),
            "spdu_parsing_unsupported_critical_information_field",
            "{label}: {err}"
        );
        assert!(err.to_string().contains("implicit"), "{label}: {err}");
    }
}

/// Found by fuzz/spdu_verify: octets hidden inside the open type of the
/// certificate's bitmapSsp (an extension alternative: `81 05 <BitmapSsp>`,
/// here `01 90` and three more) decoded, and re-encoded without them. Such
/// a certificate is refused, alone and as an SPDU's signer.
#[test]
fn a_certificate_with_octets_hidden_in_an_open_type_is_refused() {
    let genuine = [0x81, 0x05, 0x04, 0x01, 0x90, 0x1a, 0x25];
    let padded = [0x81, 0x05, 0x01, 0x90, 0x1a, 0x25, 0x00];
    let hide = |bytes: &[u8]| {
        let at = bytes.windows(7).position(|w| w == genuine).unwrap();
        let mut out = bytes.to_vec();
        out[at..at + 7].copy_from_slice(&padded);
        out
    };
    let cert = hide(&vector(CAM_CERT));
    let err = decode_certificate(&cert).unwrap_err();
    assert!(err.to_string().contains("canonical"), "{err}");
    let spdu = hide(&vector(CAM));
    let err = parse_signed(&spdu).unwrap_err();
    assert!(err.to_string().contains("canonical"), "{err}");
    assert!(
        decode_spdu(&spdu).is_err() || encode_spdu(&decode_spdu(&spdu).unwrap()).unwrap() != spdu
    );
    let err = cam_verifier()
        .verify(&spdu, CAM_GENERATION_TIME)
        .unwrap_err();
    assert_eq!(err.name(), "spdu_parsing_invalid_input", "{err}");
}

/// Found by fuzz/spdu_verify: the same through `decode_spdu`, with the
/// signer certificate's issuer as sha384AndDigest (an extension
/// alternative) whose open type holds one octet more than its HashedId8.
#[test]
fn decode_spdu_refuses_octets_hidden_in_an_open_type() {
    let spdu = vector(CAM);
    let issuer = [0x80, 0x56, 0xdf, 0xd6, 0xd6, 0x27, 0xa3, 0x62, 0xdc];
    let at = spdu.windows(9).position(|w| w == issuer).unwrap();
    let mut padded = spdu[..at].to_vec();
    padded.extend_from_slice(&[0x82, 0x09]);
    padded.extend_from_slice(&issuer[1..]);
    padded.push(0x00);
    padded.extend_from_slice(&spdu[at + 9..]);
    assert!(decode_spdu(&spdu).is_ok());
    let err = decode_spdu(&padded).unwrap_err();
    assert!(err.to_string().contains("canonical"), "{err}");
}
