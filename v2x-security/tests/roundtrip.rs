//! Sign/verify round trips, the signer policy, the certificate cache, the
//! PKI's determinism and its encodings.

mod common;

use common::{signer, verifier, verifier_with, NOW};
use v2x_security::pki::PSID_BSM;
use v2x_security::{
    decode_certificate, decode_spdu, encode_certificate, encode_spdu, hashed_id8,
    signing_key_from_pem, CertInfo, Pki, Role, Signer, SignerForm, SignerPolicy, VerifierConfig,
};

const SECOND: u64 = 1_000_000;

#[test]
fn both_signer_forms_round_trip() {
    let pki = Pki::from_seed(11);
    let mut v = verifier(&pki);
    for (i, role) in Role::ALL.into_iter().enumerate() {
        let s = signer(&pki, role, 0);
        for (j, form) in [SignerForm::Certificate, SignerForm::Digest]
            .into_iter()
            .enumerate()
        {
            let frame = vec![0x00, 0x14, i as u8, j as u8];
            let t = NOW + (i * 2 + j) as u64;
            let spdu = s.sign_with(&frame, PSID_BSM, t, form);
            assert_eq!(&spdu[..3], [0x03, 0x81, 0x00], "signedData, sha256");
            assert_eq!(encode_spdu(&decode_spdu(&spdu).unwrap()).unwrap(), spdu);
            let ok = v.verify(&spdu, t).unwrap();
            assert_eq!(ok.payload, &frame[..]);
            assert_eq!(ok.psid, PSID_BSM);
            assert_eq!(ok.generation_time_us, t);
            assert_eq!(ok.signer, s.id());
            assert_eq!(ok.signer_form, form);
        }
    }
    assert_eq!(v.stats().verified, 6);
    assert_eq!(v.stats().refused, 0);
}

#[test]
fn signer_policy_sends_the_certificate_on_start_and_once_a_second() {
    let mut policy = SignerPolicy::default();
    let forms: Vec<SignerForm> = [0, 100, 900, 999_999, 1_000_000, 1_500_000, 2_000_000, 1_000]
        .into_iter()
        .map(|ms| policy.form(NOW + ms))
        .collect();
    use SignerForm::{Certificate as C, Digest as D};
    assert_eq!(forms, [C, D, D, D, C, D, C, C], "the last: clock went back");
    policy.reset();
    assert_eq!(policy.form(NOW + 2_000_100), C);

    // Through a Signer at 10 Hz: one certificate per 10 SPDUs, all verify.
    let pki = Pki::from_seed(11);
    let mut v = verifier(&pki);
    let mut s = signer(&pki, Role::Vehicle, 3);
    let mut certificates = 0;
    for i in 0..30u64 {
        let t = NOW + i * 100_000;
        let (spdu, form) = s.sign(&[0x00, 0x14, i as u8], PSID_BSM, t);
        certificates += usize::from(form == SignerForm::Certificate);
        assert_eq!(v.verify(&spdu, t).unwrap().signer_form, form);
    }
    assert_eq!(certificates, 3);
    assert_eq!(v.stats().chains_verified, 2, "the AA and the vehicle, once");
}

#[test]
fn signatures_are_deterministic_per_seed() {
    let a = Pki::from_seed(5);
    let b = Pki::from_seed(5);
    let c = Pki::from_seed(6);
    assert_eq!(a.root.certificate_coer, b.root.certificate_coer);
    assert_eq!(a.authority.certificate_coer, b.authority.certificate_coer);
    assert_ne!(a.root.certificate_coer, c.root.certificate_coer);
    let sa = signer(&a, Role::Rsu, 1).sign_with(&[1, 2, 3], PSID_BSM, NOW, SignerForm::Digest);
    let sb = signer(&b, Role::Rsu, 1).sign_with(&[1, 2, 3], PSID_BSM, NOW, SignerForm::Digest);
    assert_eq!(sa, sb, "RFC 6979: same key, same message, same signature");
    let other = signer(&a, Role::Rsu, 2).sign_with(&[1, 2, 3], PSID_BSM, NOW, SignerForm::Digest);
    assert_ne!(sa, other);
}

#[test]
fn random_pkis_share_no_keys_with_each_other_or_any_seed() {
    let a = Pki::random().unwrap();
    let b = Pki::random().unwrap();
    assert!(!a.is_seeded() && !b.is_seeded());
    assert!(Pki::from_seed(1).is_seeded());
    assert_ne!(a.root.key, b.root.key);
    assert_ne!(a.authority.key, b.authority.key);
    assert_ne!(a.issue(Role::Rsu, 0).key, b.issue(Role::Rsu, 0).key);
    // Not the keys of the seeds a default would have used.
    for seed in [0, 1] {
        let seeded = Pki::from_seed(seed);
        assert_ne!(a.root.key, seeded.root.key);
        assert_ne!(a.authority.key, seeded.authority.key);
    }
    // A working PKI all the same: its end entities verify against its root.
    let mut v = verifier(&a);
    let s = signer(&a, Role::Rsu, 0);
    let spdu = s.sign_with(&[0x00, 0x14, 1], PSID_BSM, NOW, SignerForm::Certificate);
    assert_eq!(v.verify(&spdu, NOW).unwrap().signer, s.id());
    // Its secret is not in its debug output.
    assert!(format!("{a:?}").contains("Os(..)"));
}

#[test]
fn pki_certificates_encode_decode_and_describe_themselves() {
    let pki = Pki::from_seed(5);
    for cred in [
        pki.root.clone(),
        pki.authority.clone(),
        pki.issue(Role::Uav, 0),
    ] {
        let cert = decode_certificate(&cred.certificate_coer).unwrap();
        assert_eq!(encode_certificate(&cert), cred.certificate_coer);
        assert_eq!(cred.id(), hashed_id8(&cred.certificate_coer));
        let digest = v2x_security::cert::sha256(&cred.certificate_coer);
        assert_eq!(cred.id(), digest[24..], "low-order 8 octets of SHA-256");
        let key = signing_key_from_pem(&cred.key_pem()).unwrap();
        assert_eq!(key, cred.key);
        assert!(cred.key_pem().starts_with("-----BEGIN PRIVATE KEY-----\n"));
    }
    let root = CertInfo::new(&pki.root.certificate, &pki.root.certificate_coer).unwrap();
    assert!(root.is_ca);
    assert_eq!(root.issuer, v2x_security::cert::Issuer::SelfSigned);
    let uav = pki.issue(Role::Uav, 0);
    let info = CertInfo::new(&uav.certificate, &uav.certificate_coer).unwrap();
    assert!(!info.is_ca);
    assert_eq!(info.app_psids, Role::Uav.psids());
    assert_eq!(info.name.as_deref(), Some("uav-0.v2x.emulated"));
    assert_eq!(info.public_key_sec1().len(), 33);
    assert_eq!(
        info.public_key_sec1(),
        uav.key.verifying_key().to_encoded_point(true).as_bytes()
    );
    for role in Role::ALL {
        assert_eq!(Role::from_name(role.name()), Some(role));
    }
    assert_eq!(Role::from_name("car"), None);
    assert_eq!(
        info.issuer,
        v2x_security::cert::Issuer::Digest(pki.authority.id())
    );
    assert!(info.valid_at(NOW));
    assert!(
        signing_key_from_pem("-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n")
            .is_err()
    );
}

#[test]
fn the_certificate_cache_is_count_bounded_and_counts_evictions() {
    let pki = Pki::from_seed(11);
    let config = VerifierConfig {
        max_certificates: 2,
        ..VerifierConfig::default()
    };
    let mut v = verifier_with(&pki, config);
    let signers: Vec<Signer> = (0..3).map(|i| signer(&pki, Role::Vehicle, i)).collect();
    for s in &signers {
        v.verify(
            &s.sign_with(&[1], PSID_BSM, NOW, SignerForm::Certificate),
            NOW,
        )
        .unwrap();
    }
    assert_eq!(v.cached_certificates(), 2);
    assert_eq!(v.stats().cache_evictions, 1);
    // The first one was evicted: its digest SPDUs need its certificate again.
    let digest = signers[0].sign_with(&[2], PSID_BSM, NOW, SignerForm::Digest);
    assert_eq!(
        v.verify(&digest, NOW).unwrap_err().name(),
        "signer_certificate_not_found"
    );
    let newest = signers[2].sign_with(&[2], PSID_BSM, NOW, SignerForm::Digest);
    v.verify(&newest, NOW).unwrap();
    let hits = v.stats().cache_hits;
    v.verify(
        &signers[1].sign_with(&[3], PSID_BSM, NOW, SignerForm::Digest),
        NOW,
    )
    .unwrap();
    assert_eq!(v.stats().cache_hits, hits + 1);
    let _ = SECOND;
}

#[test]
fn a_pki_from_its_parts_issues_what_the_seeded_pki_issues() {
    let pki = Pki::from_seed(21);
    let rebuilt = Pki::from_parts(pki.root.clone(), pki.authority.clone(), 21, pki.params());
    for role in Role::ALL {
        assert_eq!(
            rebuilt.issue(role, 3).certificate_coer,
            pki.issue(role, 3).certificate_coer
        );
    }
    // Another seed derives other end-entity keys from the same CA.
    let other = Pki::from_parts(pki.root.clone(), pki.authority.clone(), 22, pki.params());
    let (a, b) = (pki.issue(Role::Rsu, 0), other.issue(Role::Rsu, 0));
    assert_ne!(a.certificate_coer, b.certificate_coer);
    assert_eq!(a.certificate.issuer, b.certificate.issuer);
}

#[test]
fn a_p2pcd_learning_request_travels_in_a_verifying_spdu() {
    let pki = Pki::from_seed(31);
    let mut v = verifier(&pki);
    let s = signer(&pki, Role::Vehicle, 0);
    let asked = v2x_security::hashed_id3(&signer(&pki, Role::Rsu, 0).id());
    let spdu = s.sign_requesting(
        &[0x00, 0x14, 1],
        PSID_BSM,
        NOW,
        SignerForm::Certificate,
        Some(asked),
    );
    let parsed = v2x_security::parse_signed(&spdu).unwrap();
    assert_eq!(v2x_security::p2pcd_request(&parsed.header), Some(asked));
    assert_eq!(asked, signer(&pki, Role::Rsu, 0).id()[5..]);
    v.verify(&spdu, NOW).unwrap();
    let plain = s.sign_with(&[0x00, 0x14, 2], PSID_BSM, NOW + 1, SignerForm::Digest);
    let parsed = v2x_security::parse_signed(&plain).unwrap();
    assert_eq!(v2x_security::p2pcd_request(&parsed.header), None);
}
