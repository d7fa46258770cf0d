//! Hostile SEQUENCE OF counts: refused before rasn reserves memory for them.

mod common;

use common::{signer, verifier, NOW};
use v2x_security::pki::PSID_BSM;
use v2x_security::{decode_certificate, decode_spdu, parse_signed, Pki, Role, SignerForm};

/// A certificate-signed SPDU and the offset of its certificate's
/// appPermissions quantity (`01 <n>`).
fn spdu_and_app_permissions() -> (Vec<u8>, usize, usize) {
    let pki = Pki::from_seed(2);
    let cred = pki.issue(Role::Vehicle, 0);
    let spdu = signer(&pki, Role::Vehicle, 0).sign_with(
        &[0x00, 0x14],
        PSID_BSM,
        NOW,
        SignerForm::Certificate,
    );
    let cert_at = spdu
        .windows(cred.certificate_coer.len())
        .position(|w| w == cred.certificate_coer)
        .unwrap();
    // The vehicle has one PSID: appPermissions is `01 01 00 01 20`.
    let rel = cred
        .certificate_coer
        .windows(5)
        .position(|w| w == [0x01, 0x01, 0x00, 0x01, 0x20])
        .unwrap();
    (spdu, cert_at, cert_at + rel)
}

#[test]
fn a_huge_declared_count_is_refused_without_allocating_it() {
    let (spdu, cert_at, at) = spdu_and_app_permissions();
    for quantity in [
        &[0x04, 0xFF, 0xFF, 0xFF, 0xFF][..],
        &[0x08, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF][..],
        &[0x01, 0x21][..], // 33 > MAX_SEQUENCE_OF
        &[0x01, 0x7F][..], // 127 elements
    ] {
        let mut hostile = spdu[..at].to_vec();
        hostile.extend_from_slice(quantity);
        hostile.extend_from_slice(&spdu[at + 2..]);
        let err = parse_signed(&hostile).unwrap_err();
        assert!(err.to_string().contains("SEQUENCE OF declares"), "{err}");
        assert!(decode_spdu(&hostile).is_err());
        let mut v = verifier(&Pki::from_seed(2));
        assert_eq!(
            v.verify(&hostile, NOW).unwrap_err().name(),
            "spdu_parsing_invalid_input"
        );
        // The certificate alone, too.
        let cert = &hostile[cert_at..hostile.len() - 66];
        assert!(decode_certificate(cert).is_err());
    }
    // A huge signer certificate list: refused as unsupported, never read.
    let mut list = spdu[..cert_at - 2].to_vec();
    list.extend_from_slice(&[0x08, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]);
    list.extend_from_slice(&spdu[cert_at..]);
    assert_eq!(
        verifier(&Pki::from_seed(2))
            .verify(&list, NOW)
            .unwrap_err()
            .name(),
        "spdu_parsing_unsupported_critical_information_field"
    );
    assert!(decode_spdu(&list).is_err());
}

#[test]
fn every_truncation_and_every_octet_value_is_a_typed_refusal() {
    let (spdu, _, _) = spdu_and_app_permissions();
    let mut v = verifier(&Pki::from_seed(2));
    for len in 0..spdu.len() {
        assert!(v.verify(&spdu[..len], NOW).is_err());
        assert!(decode_spdu(&spdu[..len]).is_err());
    }
    // Every single-octet substitution in the header and signer: no panic,
    // and never accepted.
    for i in 0..spdu.len() - 64 {
        for value in [0x00, 0x01, 0x7F, 0x80, 0x81, 0x8F, 0xFF] {
            if spdu[i] == value {
                continue;
            }
            let mut bad = spdu.clone();
            bad[i] = value;
            assert!(v.verify(&bad, NOW).is_err(), "octet {i} = {value:#04x}");
            let _ = decode_spdu(&bad);
        }
    }
    v.verify(&spdu, NOW).unwrap();
}

/// Found by fuzz/spdu_verify: `decode_spdu` decoded an SPDU followed by
/// other octets (the deployed ODE vectors' trailing `00`) and re-encoded it
/// without them. It now refuses them, as `parse_signed` does.
#[test]
fn decode_spdu_refuses_trailing_octets() {
    let pki = Pki::from_seed(2);
    for form in [SignerForm::Digest, SignerForm::Certificate] {
        let spdu = signer(&pki, Role::Vehicle, 0).sign_with(&[0x00, 0x14], PSID_BSM, NOW, form);
        assert!(decode_spdu(&spdu).is_ok());
        for tail in [&[0x00][..], &[0x00, 0x00], &[0xFF; 7]] {
            let mut longer = spdu.clone();
            longer.extend_from_slice(tail);
            let err = decode_spdu(&longer).unwrap_err();
            assert!(err.to_string().contains("trailing"), "{form:?}: {err}");
            assert!(parse_signed(&longer).is_err());
        }
    }
    let unsecured = [0x03, 0x80, 0x02, 0x00, 0x14];
    assert!(decode_spdu(&unsecured).is_ok());
    let err = decode_spdu(&[0x03, 0x80, 0x02, 0x00, 0x14, 0x00]).unwrap_err();
    assert!(err.to_string().contains("trailing"), "{err}");
}
