//! One certificate is one cache entry whatever its encoding: the re-encodings
//! of its signature anyone can make (ECDSA s -> n - s, the rSig point
//! forms) are built here with p256 alone, and SPDUs naming each are fed to
//! the verifier.

mod common;

use common::{verifier_with, NOW};
use p256::elliptic_curve::bigint::U256;
use p256::elliptic_curve::ops::Reduce;
use p256::elliptic_curve::point::AffineCoordinates;
use p256::elliptic_curve::sec1::ToEncodedPoint;
use p256::elliptic_curve::PrimeField;
use p256::{FieldBytes, ProjectivePoint, Scalar};
use v2x_security::cert::{
    issue_certificate, sha256, sign_digest, signing_digest, CertificateSpec, IssuerKey,
};
use v2x_security::pki::PSID_BSM;
use v2x_security::{
    hashed_id8, parse_signed, Credential, Pki, Role, Signer, SignerForm, VerifierConfig,
};

/// A variant: its COER, and whether its signature is valid (rSig names the
/// point R that verifies with its s).
struct Variant {
    coer: Vec<u8>,
    valid: bool,
    /// The 1609.2 hash of its canonical form (rSig x-only), what its
    /// holder signs SPDUs over.
    hash: [u8; 32],
}

/// The ten re-encodings of `credential`'s certificate signature (x-only,
/// compressed-y-0/1, uncompressed with y and -y; with s and n - s), built
/// from its octets and the issuer's public key with p256 alone.
fn variants(credential: &Credential, issuer: &Credential) -> Vec<Variant> {
    let coer = &credential.certificate_coer;
    let n = coer.len();
    // ecdsaNistP256Signature (80), rSig x-only (80), x, s: the last 66.
    assert_eq!(&coer[n - 66..n - 64], [0x80, 0x80], "issued x-only");
    let body = &coer[..n - 66];
    let x: [u8; 32] = coer[n - 64..n - 32].try_into().unwrap();
    let s_bytes: [u8; 32] = coer[n - 32..].try_into().unwrap();
    let s = Scalar::from_repr(FieldBytes::from(s_bytes)).unwrap();
    // R = (e / s) G + (r / s) Q, e the 5.3.1.2.2 digest the issuer signed:
    // the tbs octets (after version, type and the issuer's 9 octets).
    let tbs = &body[3 + 9..];
    let e = signing_digest(tbs, &sha256(&issuer.certificate_coer));
    let e = <Scalar as Reduce<U256>>::reduce_bytes(&FieldBytes::from(e));
    let r = Scalar::from_repr(FieldBytes::from(x)).unwrap();
    let s_inv = s.invert().unwrap();
    let q = ProjectivePoint::from(*issuer.key.verifying_key().as_affine());
    let point = (ProjectivePoint::GENERATOR * (e * s_inv) + q * (r * s_inv)).to_affine();
    assert_eq!(point.x()[..], x[..], "R's x is r");
    let y_of = |p: &p256::AffinePoint| -> [u8; 32] {
        p.to_encoded_point(false).y().unwrap()[..]
            .try_into()
            .unwrap()
    };
    let (y, minus_y) = (y_of(&point), y_of(&-point));
    let odd = bool::from(point.y_is_odd());
    let mut out = Vec::new();
    for (s, flipped) in [(s, false), (-s, true)] {
        let s: [u8; 32] = s.to_repr().into();
        let with = |r_sig: &[u8]| {
            let mut c = body.to_vec();
            c.push(0x80);
            c.extend_from_slice(r_sig);
            c.extend_from_slice(&s);
            c
        };
        let x_only = with(&[&[0x80][..], &x].concat());
        let hash = sha256(&x_only);
        // R's y parity, -R's when s is negated.
        let parity = odd != flipped;
        out.push(Variant {
            coer: x_only,
            valid: true,
            hash,
        });
        for (tag, valid) in [(0x82u8, !parity), (0x83, parity)] {
            out.push(Variant {
                coer: with(&[&[tag][..], &x].concat()),
                valid,
                hash,
            });
        }
        for (ycoord, valid) in [(y, !flipped), (minus_y, flipped)] {
            out.push(Variant {
                coer: with(&[&[0x84][..], &x, &ycoord].concat()),
                valid,
                hash,
            });
        }
    }
    out
}

/// An SPDU signed by `credential`'s key naming the certificate `coer`
/// (whose 1609.2 hash is `hash`) in the signer form `form`.
fn spdu_naming(
    credential: &Credential,
    coer: &[u8],
    hash: &[u8; 32],
    form: SignerForm,
    payload: &[u8],
) -> Vec<u8> {
    let genuine = Signer::new(credential.clone()).sign_with(payload, PSID_BSM, NOW, form);
    let parsed = parse_signed(&genuine).unwrap();
    let mut spdu = genuine[..3 + parsed.tbs_data.len()].to_vec();
    match form {
        SignerForm::Certificate => {
            spdu.extend_from_slice(&[0x81, 0x01, 0x01]);
            spdu.extend_from_slice(coer);
        }
        SignerForm::Digest => {
            spdu.push(0x80);
            spdu.extend_from_slice(&hash[24..]);
        }
    }
    let signature = sign_digest(&credential.key, &signing_digest(parsed.tbs_data, hash));
    // ecdsaNistP256Signature, then rSig (x-only) and s.
    spdu.push(0x80);
    spdu.extend_from_slice(&rasn::coer::encode(&signature).unwrap());
    spdu
}

#[test]
fn every_encoding_of_one_certificate_is_one_cache_entry_and_one_chain_verification() {
    let pki = Pki::from_seed(3);
    let credential = pki.issue(Role::Vehicle, 0);
    let all = variants(&credential, &pki.authority);
    assert_eq!(all.len(), 10);
    assert_eq!(all.iter().filter(|v| v.valid).count(), 6);
    assert_eq!(
        all[0].coer, credential.certificate_coer,
        "the first is the genuine one"
    );
    // The library's own list of re-encodings is the same ten.
    let listed: Vec<Vec<u8>> =
        v2x_security::canonical::signature_encodings(&credential.certificate)
            .iter()
            .map(v2x_security::encode_certificate)
            .collect();
    for v in &all {
        assert!(listed.contains(&v.coer));
    }
    let mut verifier = verifier_with(&pki, VerifierConfig::default());
    // The authorization CA's chain, verified when it was added.
    let before = verifier.stats().chains_verified;
    let mut payload = 0u8;
    for v in &all {
        payload += 1;
        let spdu = spdu_naming(
            &credential,
            &v.coer,
            &v.hash,
            SignerForm::Certificate,
            &[0, 0x14, payload],
        );
        let result = verifier.verify(&spdu, NOW);
        if v.valid {
            let verified = result.unwrap_or_else(|e| panic!("variant {payload}: {e}"));
            assert_eq!(
                verified.signer,
                hashed_id8(&all[if payload <= 5 { 0 } else { 5 }].coer)
            );
        } else {
            assert_eq!(
                result.unwrap_err().name(),
                "certificate_chain_invalid",
                "variant {payload}"
            );
        }
    }
    assert_eq!(verifier.cached_certificates(), 1);
    let stats = verifier.stats();
    assert_eq!(stats.chains_verified - before, 1, "{stats:?}");
    assert_eq!(stats.cache_evictions, 0);
    assert_eq!(
        stats.certificate_variants, 1,
        "the n - s encoding, learned once"
    );
    // Two HashedId8s (with s and with n - s; rSig forms hash alike, in
    // 1609.2's canonical form), both of the one entry.
    let aliases = verifier.aliases_of(&credential.certificate_coer);
    assert_eq!(
        aliases,
        [hashed_id8(&all[0].coer), hashed_id8(&all[5].coer)]
    );
    assert_eq!(aliases, verifier.aliases_of(&all[9].coer));
    // SPDUs naming either by digest resolve to it.
    for (i, v) in [&all[0], &all[5]].into_iter().enumerate() {
        let spdu = spdu_naming(
            &credential,
            &v.coer,
            &v.hash,
            SignerForm::Digest,
            &[1, 0x14, i as u8],
        );
        let verified = verifier.verify(&spdu, NOW).unwrap();
        assert_eq!(verified.signer_form, SignerForm::Digest);
    }
    // An SPDU the holder signed over the genuine certificate, naming the
    // n - s encoding: the signature input is that encoding's hash, refused.
    let genuine_hash = all[0].hash;
    let spdu = spdu_naming(
        &credential,
        &all[5].coer,
        &genuine_hash,
        SignerForm::Certificate,
        &[2, 0x14, 0],
    );
    assert_eq!(
        verifier.verify(&spdu, NOW).unwrap_err().name(),
        "spdu_crypto_verification_failure"
    );
    assert_eq!(verifier.stats().chains_verified - before, 1);
}

#[test]
fn variants_of_many_certificates_do_not_flush_the_cache() {
    let pki = Pki::from_seed(4);
    let config = VerifierConfig {
        max_certificates: 12,
        ..VerifierConfig::default()
    };
    let mut verifier = verifier_with(&pki, config);
    let before = verifier.stats().chains_verified;
    let credentials: Vec<Credential> = (0..12).map(|i| pki.issue(Role::Vehicle, i)).collect();
    for (i, credential) in credentials.iter().enumerate() {
        for (j, v) in variants(credential, &pki.authority).iter().enumerate() {
            // What an attacker replays: the genuine SPDU's signature, the
            // certificate re-encoded.
            let spdu = spdu_naming(
                credential,
                &v.coer,
                &credential_hash(credential),
                SignerForm::Certificate,
                &[i as u8, j as u8],
            );
            let _ = verifier.verify(&spdu, NOW);
        }
    }
    let stats = verifier.stats();
    assert_eq!(verifier.cached_certificates(), 12);
    assert_eq!(stats.cache_evictions, 0, "{stats:?}");
    assert_eq!(stats.chains_verified - before, 12, "{stats:?}");
    // Every genuine certificate still resolves by digest.
    for (i, credential) in credentials.iter().enumerate() {
        let spdu = Signer::new(credential.clone()).sign_with(
            &[9, i as u8],
            PSID_BSM,
            NOW,
            SignerForm::Digest,
        );
        verifier.verify(&spdu, NOW).unwrap();
    }
}

fn credential_hash(credential: &Credential) -> [u8; 32] {
    sha256(&credential.certificate_coer)
}

#[test]
fn an_end_entity_with_issuing_permissions_learned_or_pinned_issues_nothing() {
    let pki = Pki::from_seed(5);
    let key = v2x_security::pki::derive_key(5, "rogue");
    let spec = |name: &str, ca: bool| CertificateSpec {
        name: name.into(),
        psids: vec![PSID_BSM],
        valid_from_s: pki.params().valid_from_s,
        validity_hours: pki.params().end_entity_validity_hours,
        ca,
    };
    let rogue = Credential::new(
        issue_certificate(
            &spec("rogue", true),
            key.verifying_key(),
            IssuerKey::Ca {
                certificate: &pki.authority.certificate_coer,
                key: &pki.authority.key,
            },
        ),
        key.clone(),
    );
    let child_key = v2x_security::pki::derive_key(5, "child");
    let child = Credential::new(
        issue_certificate(
            &spec("child", false),
            child_key.verifying_key(),
            IssuerKey::Ca {
                certificate: &rogue.certificate_coer,
                key: &rogue.key,
            },
        ),
        child_key,
    );
    let mut verifier = verifier_with(&pki, VerifierConfig::default());
    let err = verifier
        .learn_certificate(&rogue.certificate_coer)
        .unwrap_err();
    assert_eq!(err.name(), "certificate_chain_invalid");
    assert!(
        err.to_string()
            .contains("CA certificate where an end entity"),
        "{err}"
    );
    // Pinned as it is (test vectors only): still not an issuer.
    verifier.pin_certificate(&rogue.certificate_coer).unwrap();
    let spdu =
        Signer::new(child.clone()).sign_with(&[0, 0x14, 1], PSID_BSM, NOW, SignerForm::Certificate);
    let err = verifier.verify(&spdu, NOW).unwrap_err();
    assert!(
        err.to_string().contains("issuer is not a trusted CA"),
        "{err}"
    );
    // A genuine end entity is learned and resolves by digest, not counted
    // in the cache of learned certificates.
    let genuine = pki.issue(Role::Rsu, 0);
    assert_eq!(
        verifier
            .learn_certificate(&genuine.certificate_coer)
            .unwrap(),
        genuine.id()
    );
    let spdu = Signer::new(genuine).sign_with(&[0, 0x14, 2], PSID_BSM, NOW, SignerForm::Digest);
    verifier.verify(&spdu, NOW).unwrap();
    assert_eq!(verifier.cached_certificates(), 0);
    assert_eq!(verifier.known_certificates(), 2);
    // One that does not chain is refused.
    let stranger = Pki::from_seed(6).issue(Role::Rsu, 0);
    let err = verifier
        .learn_certificate(&stranger.certificate_coer)
        .unwrap_err();
    assert!(
        err.to_string().contains("issuer is not a trusted CA"),
        "{err}"
    );
}
