//! The PKI folder: written and read back byte for byte, and every broken
//! file refused with a typed error that names it.

use std::path::Path;

use v2x_security::pki::PSID_BSM;
use v2x_security::{Credential, Pki, Role, Signer, SignerForm, VerifierConfig};
use v2x_sim::pki_files::{
    load_certificates, load_pki, write_certificates, write_pki, PkiFileError,
};

const SEED: u64 = 7;
/// 2024-06-01 00:00 UTC in Time64, inside the default validity.
const NOW: u64 = 644_284_805_000_000;

fn end_entities(pki: &Pki) -> Vec<(String, Credential)> {
    [
        (Role::Rsu, 0),
        (Role::Uav, 0),
        (Role::Vehicle, 0),
        (Role::Vehicle, 1),
    ]
    .into_iter()
    .map(|(role, i)| (format!("{}-{i}", role.name()), pki.issue(role, i)))
    .collect()
}

fn written(seed: u64) -> (tempfile::TempDir, Pki) {
    let dir = tempfile::tempdir().unwrap();
    let pki = Pki::from_seed(seed);
    write_pki(dir.path(), &pki, &end_entities(&pki)).unwrap();
    (dir, pki)
}

fn same_credential(a: &Credential, b: &Credential) {
    assert_eq!(a.certificate_coer, b.certificate_coer);
    assert_eq!(a.key.to_bytes(), b.key.to_bytes());
}

fn assert_names(error: &PkiFileError, file: &str) {
    let message = error.to_string();
    assert!(message.contains(file), "{message:?} names {file}");
    assert!(!message.contains('\n'), "one line: {message:?}");
}

#[test]
fn write_then_load_gives_the_same_certificates_and_keys() {
    let (dir, pki) = written(SEED);
    let loaded = load_pki(dir.path(), SEED).unwrap();
    same_credential(&loaded.pki().root, &pki.root);
    same_credential(&loaded.pki().authority, &pki.authority);
    assert_eq!(loaded.pki().params(), pki.params());
    let names: Vec<_> = loaded.end_entities().keys().cloned().collect();
    assert_eq!(names, ["rsu-0", "uav-0", "vehicle-0", "vehicle-1"]);
    for (name, credential) in end_entities(&pki) {
        same_credential(&loaded.end_entities()[&name], &credential);
        let bytes = std::fs::read(dir.path().join(format!("{name}.oer"))).unwrap();
        assert_eq!(bytes, credential.certificate_coer);
    }
    // Held and issued on the fly: both what the seeded PKI issues.
    same_credential(
        &loaded.credential(Role::Vehicle, 1),
        &pki.issue(Role::Vehicle, 1),
    );
    same_credential(
        &loaded.credential(Role::Vehicle, 9),
        &pki.issue(Role::Vehicle, 9),
    );
    same_credential(&loaded.credential(Role::Rsu, 3), &pki.issue(Role::Rsu, 3));
}

#[cfg(unix)]
#[test]
fn keys_are_private_and_certificates_are_not() {
    use std::os::unix::fs::PermissionsExt;
    let (dir, _) = written(SEED);
    let mode = |f: &str| {
        std::fs::metadata(dir.path().join(f))
            .unwrap()
            .permissions()
            .mode()
            & 0o777
    };
    assert_eq!(mode("root.key.pem"), 0o600);
    assert_eq!(mode("vehicle-0.key.pem"), 0o600);
    assert_ne!(mode("root.oer") & 0o044, 0, "certificates are readable");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn certificates_only_load_as_trust_and_verify_digest_signers() {
    let dir = tempfile::tempdir().unwrap();
    let pki = Pki::from_seed(SEED);
    write_certificates(dir.path(), &pki, &end_entities(&pki)).unwrap();
    assert!(!dir.path().join("root.key.pem").exists());
    assert!(!dir.path().join("rsu-0.key.pem").exists());
    // Without keys it is trust, not a PKI one can issue from.
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::Missing { .. }), "{error}");
    assert_names(&error, "root.key.pem");

    let trust = load_certificates(dir.path()).unwrap();
    assert_eq!(trust.end_entities.len(), 4);
    let mut verifier = trust.verifier(VerifierConfig::default()).unwrap();
    let signer = Signer::new(pki.issue(Role::Vehicle, 1));
    let spdu = signer.sign_with(&[0x00, 0x14, 0x01], PSID_BSM, NOW, SignerForm::Digest);
    let verified = verifier.verify(&spdu, NOW).unwrap();
    assert_eq!(verified.signer, signer.id());
    // A vehicle the folder does not hold, by digest: unknown.
    let stranger = Signer::new(pki.issue(Role::Vehicle, 5));
    let spdu = stranger.sign_with(&[0x00, 0x14, 0x02], PSID_BSM, NOW, SignerForm::Digest);
    let error = verifier.verify(&spdu, NOW).unwrap_err();
    assert_eq!(error.name(), "signer_certificate_not_found");
}

fn corrupt(dir: &Path, file: &str, change: impl FnOnce(&mut Vec<u8>)) {
    let path = dir.join(file);
    let mut bytes = std::fs::read(&path).unwrap();
    change(&mut bytes);
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn a_truncated_certificate_is_refused_naming_it() {
    for file in ["root.oer", "aa.oer", "uav-0.oer"] {
        let (dir, _) = written(SEED);
        corrupt(dir.path(), file, |b| b.truncate(b.len() - 9));
        let error = load_pki(dir.path(), SEED).unwrap_err();
        assert!(
            matches!(error, PkiFileError::NotCertificate { .. }),
            "{error}"
        );
        assert_names(&error, file);
        let error = load_certificates(dir.path()).unwrap_err();
        assert_names(&error, file);
    }
    let (dir, _) = written(SEED);
    corrupt(dir.path(), "rsu-0.oer", |b| b.clear());
    assert_names(&load_pki(dir.path(), SEED).unwrap_err(), "rsu-0.oer");
}

#[test]
fn a_corrupted_pem_is_refused_naming_it() {
    let (dir, _) = written(SEED);
    // A character in the middle of the base64 body.
    corrupt(dir.path(), "vehicle-1.key.pem", |b| {
        let i = b.len() / 2;
        b[i] = if b[i] == b'!' { b'?' } else { b'!' };
    });
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::BadPem { .. }), "{error}");
    assert_names(&error, "vehicle-1.key.pem");

    let (dir, _) = written(SEED);
    corrupt(dir.path(), "aa.key.pem", |b| *b = b"not a key\n".to_vec());
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::BadPem { .. }), "{error}");
    assert_names(&error, "aa.key.pem");
}

#[test]
fn a_key_swapped_between_end_entities_is_refused_naming_both_files() {
    let (dir, _) = written(SEED);
    let a = dir.path().join("vehicle-0.key.pem");
    let b = dir.path().join("rsu-0.key.pem");
    let (ka, kb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    std::fs::write(&a, kb).unwrap();
    std::fs::write(&b, ka).unwrap();
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::KeyMismatch { .. }), "{error}");
    // rsu-0 is read first.
    assert_names(&error, "rsu-0.key.pem");
    assert_names(&error, "rsu-0.oer");
}

#[test]
fn an_authority_from_another_seed_does_not_chain_to_the_root() {
    let (dir, _) = written(SEED);
    let (other, _) = written(SEED + 1);
    for file in ["aa.oer", "aa.key.pem"] {
        std::fs::copy(other.path().join(file), dir.path().join(file)).unwrap();
    }
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::NotChained { .. }), "{error}");
    assert_names(&error, "aa.oer");
    assert_names(&error, "root.oer");
}

#[test]
fn an_end_entity_from_another_pki_does_not_chain_to_the_authority() {
    let (dir, _) = written(SEED);
    let (other, _) = written(SEED + 1);
    for file in ["uav-0.oer", "uav-0.key.pem"] {
        std::fs::copy(other.path().join(file), dir.path().join(file)).unwrap();
    }
    let error = load_certificates(dir.path()).unwrap_err();
    assert!(matches!(error, PkiFileError::NotChained { .. }), "{error}");
    assert_names(&error, "uav-0.oer");
    assert_names(&error, "aa.oer");
}

#[test]
fn missing_files_and_bad_names_are_typed() {
    let (dir, _) = written(SEED);
    std::fs::remove_file(dir.path().join("vehicle-0.key.pem")).unwrap();
    let error = load_pki(dir.path(), SEED).unwrap_err();
    assert!(matches!(error, PkiFileError::Missing { .. }), "{error}");
    assert_names(&error, "vehicle-0.key.pem");

    let empty = tempfile::tempdir().unwrap();
    assert_names(&load_pki(empty.path(), SEED).unwrap_err(), "root.oer");

    let pki = Pki::from_seed(SEED);
    let bad = vec![("../escape".to_owned(), pki.issue(Role::Rsu, 0))];
    let error = write_pki(empty.path(), &pki, &bad).unwrap_err();
    assert!(matches!(error, PkiFileError::BadName { .. }), "{error}");
    assert!(std::fs::read_dir(empty.path()).unwrap().next().is_none());
}

/// Symlinks planted at the temporary names a write goes through, and at a
/// final name, pointing outside the folder: none is written through (the
/// write used to open `.root.key.pem.tmp` following the link and left the
/// root CA's key outside the folder at 0644).
#[cfg(unix)]
#[test]
fn a_symlink_planted_at_a_temporary_or_final_name_is_never_written_through() {
    use std::os::unix::fs::{symlink, PermissionsExt};
    let outside = tempfile::tempdir().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let stolen_key = outside.path().join("stolen.key.pem");
    let stolen_cert = outside.path().join("stolen.oer");
    let theirs = outside.path().join("theirs.txt");
    std::fs::write(&theirs, b"theirs").unwrap();
    symlink(&stolen_key, dir.path().join(".root.key.pem.tmp")).unwrap();
    symlink(&theirs, dir.path().join(".aa.key.pem.tmp")).unwrap();
    symlink(&stolen_cert, dir.path().join(".rsu-0.oer.tmp")).unwrap();
    symlink(&theirs, dir.path().join("vehicle-0.key.pem")).unwrap();

    let pki = Pki::from_seed(SEED);
    write_pki(dir.path(), &pki, &end_entities(&pki)).unwrap();
    write_certificates(dir.path(), &pki, &end_entities(&pki)).unwrap();

    assert!(!stolen_key.exists(), "the root key went through the link");
    assert!(!stolen_cert.exists(), "a certificate went through the link");
    assert_eq!(std::fs::read(&theirs).unwrap(), b"theirs");
    for key in ["root.key.pem", "aa.key.pem", "vehicle-0.key.pem"] {
        let meta = std::fs::symlink_metadata(dir.path().join(key)).unwrap();
        assert!(meta.file_type().is_file(), "{key} is a regular file");
        assert_eq!(meta.permissions().mode() & 0o777, 0o600, "{key}");
    }
    let loaded = load_pki(dir.path(), SEED).unwrap();
    same_credential(&loaded.pki().root, &pki.root);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// A key file left at 0644 (by an older writer) is replaced by a new file
/// at 0600, not rewritten in place with its old mode.
#[cfg(unix)]
#[test]
fn a_key_file_left_readable_is_replaced_private() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("root.key.pem");
    std::fs::write(&old, b"old").unwrap();
    std::fs::set_permissions(&old, std::fs::Permissions::from_mode(0o644)).unwrap();
    let tmp = dir.path().join(".root.key.pem.tmp");
    std::fs::write(&tmp, b"left over").unwrap();
    std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o644)).unwrap();
    let pki = Pki::from_seed(SEED);
    write_pki(dir.path(), &pki, &end_entities(&pki)).unwrap();
    let mode = std::fs::metadata(&old).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    assert!(!tmp.exists());
}

#[test]
fn seeded_credentials_are_told_apart_from_the_folders() {
    let (dir, _) = written(SEED);
    let loaded = load_pki(dir.path(), SEED).unwrap();
    assert!(loaded.is_from_folder());
    assert!(!loaded.is_seeded(Role::Rsu, 0), "the folder holds rsu-0");
    assert!(!loaded.is_seeded(Role::Vehicle, 1));
    assert!(
        loaded.is_seeded(Role::Rsu, 1),
        "issued on the fly from the seed"
    );
    let seeded = v2x_sim::pki_files::LoadedPki::issuing(Pki::from_seed(SEED));
    assert!(!seeded.is_from_folder());
    assert!(seeded.is_seeded(Role::Rsu, 0));
    let random = v2x_sim::pki_files::LoadedPki::issuing(Pki::random().unwrap());
    assert!(!random.is_seeded(Role::Rsu, 0));
}

/// A certificate the authorization CA issued with `ca` permissions, named
/// `name`, with a key derived from the name.
fn issued_by_authority(pki: &Pki, name: &str, ca: bool) -> Credential {
    use v2x_security::cert::{issue_certificate, CertificateSpec, IssuerKey};
    let key = v2x_security::pki::derive_key(SEED, name);
    let spec = CertificateSpec {
        name: format!("{name}.v2x.emulated"),
        psids: vec![PSID_BSM],
        valid_from_s: pki.params().valid_from_s,
        validity_hours: pki.params().end_entity_validity_hours,
        ca,
    };
    let issuer = IssuerKey::Ca {
        certificate: &pki.authority.certificate_coer,
        key: &pki.authority.key,
    };
    Credential::new(issue_certificate(&spec, key.verifying_key(), issuer), key)
}

#[test]
fn two_encodings_of_one_certificate_in_a_folder_are_refused_naming_both() {
    let pki = Pki::from_seed(SEED);
    let genuine = pki.issue(Role::Vehicle, 0);
    // Re-encodings of its signature (s -> n - s, rSig forms), and the same
    // octets, under another name.
    let encodings = v2x_security::canonical::signature_encodings(&genuine.certificate);
    assert_eq!(encodings.len(), 10);
    let mut copies: Vec<Vec<u8>> = encodings
        .iter()
        .map(v2x_security::encode_certificate)
        .collect();
    copies.push(genuine.certificate_coer.clone());
    for copy in copies {
        let dir = tempfile::tempdir().unwrap();
        write_certificates(dir.path(), &pki, &end_entities(&pki)).unwrap();
        std::fs::write(dir.path().join("zz-copy.oer"), &copy).unwrap();
        let error = load_certificates(dir.path()).unwrap_err();
        assert!(
            matches!(error, PkiFileError::SameCertificate { .. }),
            "{error}"
        );
        assert_names(&error, "zz-copy.oer");
        assert_names(&error, "vehicle-0.oer");
    }
    // A copy of the authorization CA in an end-entity slot, too.
    let (dir, _) = written(SEED);
    std::fs::copy(dir.path().join("aa.oer"), dir.path().join("aa-2.oer")).unwrap();
    let error = load_certificates(dir.path()).unwrap_err();
    assert_names(&error, "aa-2.oer");
    assert_names(&error, "aa.oer");
}

#[test]
fn a_ca_certificate_in_an_end_entity_slot_is_refused_and_never_issues() {
    let (dir, pki) = written(SEED);
    let rogue = issued_by_authority(&pki, "rogue", true);
    std::fs::write(dir.path().join("rogue.oer"), &rogue.certificate_coer).unwrap();
    let error = load_certificates(dir.path()).unwrap_err();
    assert!(
        matches!(error, PkiFileError::CaAsEndEntity { .. }),
        "{error}"
    );
    assert_names(&error, "rogue.oer");
    // Without it, a certificate it issued does not verify with the folder's
    // trust (the rogue is no issuer there either).
    std::fs::remove_file(dir.path().join("rogue.oer")).unwrap();
    let mut verifier = load_certificates(dir.path())
        .unwrap()
        .verifier(VerifierConfig::default())
        .unwrap();
    let victim_key = v2x_security::pki::derive_key(SEED, "victim");
    let victim = Credential::new(
        v2x_security::cert::issue_certificate(
            &v2x_security::cert::CertificateSpec {
                name: "victim".into(),
                psids: vec![PSID_BSM],
                valid_from_s: pki.params().valid_from_s,
                validity_hours: 1,
                ca: false,
            },
            victim_key.verifying_key(),
            v2x_security::cert::IssuerKey::Ca {
                certificate: &rogue.certificate_coer,
                key: &rogue.key,
            },
        ),
        victim_key,
    );
    let spdu = Signer::new(victim).sign_with(&[0, 0x14, 1], PSID_BSM, NOW, SignerForm::Certificate);
    let error = verifier.verify(&spdu, NOW).unwrap_err();
    assert_eq!(error.name(), "certificate_chain_invalid");
}

#[test]
fn a_ca_without_a_chain_or_without_issuing_permissions_is_refused() {
    // aa.oer an end entity (of the authorization CA): no certIssuePermissions.
    let (dir, pki) = written(SEED);
    let not_ca = issued_by_authority(&pki, "plain", false);
    std::fs::write(dir.path().join("aa.oer"), &not_ca.certificate_coer).unwrap();
    let error = load_certificates(dir.path()).unwrap_err();
    assert!(matches!(error, PkiFileError::NotCa { .. }), "{error}");
    assert_names(&error, "aa.oer");
    // aa.oer a CA issued by the authorization CA, not by the root.
    let (dir, pki) = written(SEED);
    let sub = issued_by_authority(&pki, "sub-ca", true);
    std::fs::write(dir.path().join("aa.oer"), &sub.certificate_coer).unwrap();
    let error = load_certificates(dir.path()).unwrap_err();
    assert!(matches!(error, PkiFileError::NotChained { .. }), "{error}");
    assert_names(&error, "aa.oer");
    // root.oer not self-signed (the authorization CA in its place).
    let (dir, _) = written(SEED);
    std::fs::copy(dir.path().join("aa.oer"), dir.path().join("root.oer")).unwrap();
    let error = load_certificates(dir.path()).unwrap_err();
    assert_names(&error, "root.oer");
}

#[test]
fn checking_octets_in_memory_is_what_loading_the_folder_checks() {
    let pki = Pki::from_seed(SEED);
    let dir = Path::new("trust");
    let ees: Vec<(String, Vec<u8>)> = end_entities(&pki)
        .into_iter()
        .map(|(n, c)| (n, c.certificate_coer))
        .collect();
    let trust = v2x_sim::pki_files::check_certificates(
        dir,
        pki.root.certificate_coer.clone(),
        pki.authority.certificate_coer.clone(),
        ees.clone(),
    )
    .unwrap();
    let verifier = trust.verifier(VerifierConfig::default()).unwrap();
    assert_eq!(verifier.known_certificates(), 4);
    assert_eq!(verifier.cached_certificates(), 0);
    let mut bad = ees;
    bad.push(("../x".into(), vec![0]));
    let error = v2x_sim::pki_files::check_certificates(
        dir,
        pki.root.certificate_coer.clone(),
        pki.authority.certificate_coer.clone(),
        bad,
    )
    .unwrap_err();
    assert!(matches!(error, PkiFileError::BadName { .. }), "{error}");
}
