//! A PKI folder's certificates (v2x-sim `pki_files::check_certificates`,
//! what `load_certificates` and `v2x decode --trust` check), in memory: no
//! filesystem in the loop.
//!
//! An input is a list of certificates, each a 2-octet big-endian length
//! and that many octets (at most [`MAX_FILES`]; a short last one takes what
//! is left): the first is `root.oer`, the second `aa.oer`, the others
//! `ee-<i>.oer`. For each input:
//!
//! - nothing panics; a refusal is a `PkiFileError` whose message names a
//!   file of the folder;
//! - a folder accepted has a self-signed CA root, a CA authority issued by
//!   it, end entities issued by the authority without certIssuePermissions,
//!   no two files holding one certificate (by identity), and its
//!   `verifier()` builds, knowing every end entity by its HashedId8 and
//!   learning nothing into its cache.
//!
//! With `TRUST_FOLDER_SEEDS=<dir>` in the environment, the target first
//! writes its seed folders (genuine ones of `Pki::from_seed(7)`, and the
//! planted files the checks refuse) to `<dir>` (what `make_corpus.py` runs).
#![no_main]

use std::collections::HashSet;
use std::path::Path;
use std::sync::Once;

use libfuzzer_sys::fuzz_target;
use v2x_security::canonical::{identity, signature_encodings};
use v2x_security::cert::{issue_certificate, CertificateSpec, Issuer, IssuerKey};
use v2x_security::{encode_certificate, Credential, Pki, Role, VerifierConfig};
use v2x_sim::pki_files::check_certificates;

/// Certificates read from one input at most.
const MAX_FILES: usize = 6;

fn split(data: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut rest = data;
    while rest.len() >= 2 && out.len() < MAX_FILES {
        let n = usize::from(u16::from_be_bytes([rest[0], rest[1]]));
        let take = n.min(rest.len() - 2);
        out.push(rest[2..2 + take].to_vec());
        rest = &rest[2 + take..];
    }
    out
}

fn join(files: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in files {
        let n = u16::try_from(f.len()).expect("a certificate under 64 KiB");
        out.extend_from_slice(&n.to_be_bytes());
        out.extend_from_slice(f);
    }
    out
}

fn write_seeds(dir: &Path) {
    let pki = Pki::from_seed(7);
    let other = Pki::from_seed(8);
    let root = &pki.root.certificate_coer[..];
    let aa = &pki.authority.certificate_coer[..];
    let ees: Vec<Credential> = vec![
        pki.issue(Role::Rsu, 0),
        pki.issue(Role::Uav, 0),
        pki.issue(Role::Vehicle, 0),
        pki.issue(Role::Vehicle, 1),
    ];
    let ee: Vec<&[u8]> = ees.iter().map(|c| &c.certificate_coer[..]).collect();
    let key = v2x_security::pki::derive_key(7, "rogue");
    let rogue = encode_certificate(&issue_certificate(
        &CertificateSpec {
            name: "rogue".into(),
            psids: vec![0x20],
            valid_from_s: pki.params().valid_from_s,
            validity_hours: 1,
            ca: true,
        },
        key.verifying_key(),
        IssuerKey::Ca {
            certificate: aa,
            key: &pki.authority.key,
        },
    ));
    let variants: Vec<Vec<u8>> = signature_encodings(&ees[2].certificate)
        .iter()
        .map(encode_certificate)
        .collect();
    let mut seeds = vec![
        join(&[root, aa]),
        join(&[root, aa, ee[0]]),
        join(&[root, aa, ee[0], ee[1], ee[2], ee[3]]),
        join(&[root, aa, ee[2], &variants[5]]),
        join(&[root, aa, ee[2], &variants[1]]),
        join(&[root, aa, &rogue]),
        join(&[root, aa, aa]),
        join(&[root, &other.authority.certificate_coer]),
        join(&[root, aa, &other.issue(Role::Rsu, 0).certificate_coer]),
        join(&[aa, root]),
        join(&[root, root]),
        join(&[root, ee[0]]),
    ];
    seeds.extend(variants.iter().map(|v| join(&[root, aa, v])));
    std::fs::create_dir_all(dir).expect("the seed folder");
    for (i, seed) in seeds.iter().enumerate() {
        std::fs::write(dir.join(format!("genuine-{i:02}")), seed).expect("a seed");
    }
}

fuzz_target!(|data: &[u8]| {
    static SEEDS: Once = Once::new();
    SEEDS.call_once(|| {
        if let Some(dir) = std::env::var_os("TRUST_FOLDER_SEEDS") {
            write_seeds(Path::new(&dir));
        }
    });
    let mut files = split(data).into_iter();
    let (Some(root), Some(aa)) = (files.next(), files.next()) else {
        return;
    };
    let ees: Vec<(String, Vec<u8>)> = files
        .enumerate()
        .map(|(i, coer)| (format!("ee-{i}"), coer))
        .collect();
    let count = ees.len();
    let dir = Path::new("folder");
    match check_certificates(dir, root, aa, ees) {
        Err(e) => {
            let message = e.to_string();
            assert!(
                message.contains("folder/") && message.contains(".oer"),
                "names a file: {message}"
            );
        }
        Ok(trust) => {
            assert!(trust.root.info.is_ca && trust.authority.info.is_ca);
            assert_eq!(trust.root.info.issuer, Issuer::SelfSigned);
            assert_eq!(
                trust.authority.info.issuer,
                Issuer::Digest(trust.root.info.id)
            );
            assert_eq!(trust.end_entities.len(), count);
            let mut identities = HashSet::new();
            for cert in [&trust.root, &trust.authority]
                .into_iter()
                .chain(trust.end_entities.values())
            {
                assert!(identities.insert(identity(&cert.certificate, &cert.coer)));
            }
            for cert in trust.end_entities.values() {
                assert!(!cert.info.is_ca);
                assert_eq!(cert.info.issuer, Issuer::Digest(trust.authority.info.id));
            }
            let verifier = trust
                .verifier(VerifierConfig::default())
                .expect("an accepted folder gives a verifier");
            assert_eq!(verifier.known_certificates(), count);
            assert_eq!(verifier.cached_certificates(), 0);
        }
    }
});
