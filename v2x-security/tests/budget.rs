//! The certificate cache and the key tables are bounded by memory, not by
//! a count: a busy road's signers all stay known while the budget holds,
//! and a budget too small for them evicts the least recently used.

mod common;

use common::{signer, verifier, verifier_with, NOW};
use v2x_security::pki::PSID_BSM;
use v2x_security::table::KeyTable;
use v2x_security::{Pki, Role, Signer, SignerForm, VerifierConfig};

const MS: u64 = 1_000;

/// `n` signers' certificate SPDUs, then `rounds` rounds of digest SPDUs
/// from each, 100 ms apart (a 10 Hz BSM). Returns how many SPDUs were
/// refused, by name.
fn road(v: &mut v2x_security::Verifier, signers: &[Signer], rounds: u64) -> Vec<&'static str> {
    let mut refused = Vec::new();
    for (k, s) in signers.iter().enumerate() {
        let t = NOW + k as u64;
        let spdu = s.sign_with(&[0x00, 0x14, 1], PSID_BSM, t, SignerForm::Certificate);
        if let Err(e) = v.verify(&spdu, t) {
            refused.push(e.name());
        }
    }
    for round in 1..=rounds {
        for (k, s) in signers.iter().enumerate() {
            let t = NOW + round * 100 * MS + k as u64;
            let spdu = s.sign_with(&[0x00, 0x14, 2], PSID_BSM, t, SignerForm::Digest);
            if let Err(e) = v.verify(&spdu, t) {
                refused.push(e.name());
            }
        }
    }
    refused
}

#[test]
fn a_thousand_signers_stay_known_with_the_default_budget() {
    let pki = Pki::from_seed(29);
    let signers: Vec<Signer> = (0..1000).map(|k| signer(&pki, Role::Vehicle, k)).collect();
    let mut v = verifier(&pki);
    let refused = road(&mut v, &signers, 2);
    assert!(refused.is_empty(), "{refused:?}");
    let stats = v.stats();
    assert_eq!(v.cached_certificates(), 1000);
    assert_eq!(stats.cache_evictions, 0);
    assert_eq!(stats.verified, 3000);
    // Every signer signed a second SPDU: a table each while the budget
    // had room, the rest verified without one.
    let (certificates, tables) = v.cache_bytes();
    let budget = VerifierConfig::default().table_bytes;
    let room = (budget / KeyTable::SIZE).min(1000);
    assert!(room >= 500, "the default budget holds {room} tables");
    assert_eq!(stats.key_tables_built, room as u64);
    assert_eq!(tables, room * KeyTable::SIZE);
    assert!(tables <= budget);
    assert!(
        certificates <= 1000 * 2048,
        "{certificates} octets for 1000 certificates"
    );
}

#[test]
fn a_budget_too_small_evicts_the_least_recently_used() {
    let pki = Pki::from_seed(29);
    let signers: Vec<Signer> = (0..40).map(|k| signer(&pki, Role::Vehicle, k)).collect();
    // Room for the certificates of about 10 signers.
    let mut probe = verifier(&pki);
    road(&mut probe, &signers[..1], 0);
    let one = probe.cache_bytes().0;
    let config = VerifierConfig {
        certificate_bytes: one * 10 + one / 2,
        ..VerifierConfig::default()
    };
    let mut v = verifier_with(&pki, config);
    road(&mut v, &signers, 0);
    assert_eq!(v.cached_certificates(), 10);
    assert_eq!(v.stats().cache_evictions, 30);
    assert!(v.cache_bytes().0 <= config.certificate_bytes);
    // The ten newest are known; the first is not.
    let t = NOW + 100 * MS;
    let first = signers[0].sign_with(&[2], PSID_BSM, t, SignerForm::Digest);
    assert_eq!(
        v.verify(&first, t).unwrap_err().name(),
        "signer_certificate_not_found"
    );
    // Least recently used, not oldest: a signer heard again stays.
    let heard = signers[30].sign_with(&[3], PSID_BSM, t, SignerForm::Digest);
    v.verify(&heard, t).unwrap();
    let newcomer = signers[0].sign_with(&[4], PSID_BSM, t + 1, SignerForm::Certificate);
    v.verify(&newcomer, t + 1).unwrap();
    let again = signers[30].sign_with(&[5], PSID_BSM, t + 2, SignerForm::Digest);
    v.verify(&again, t + 2).unwrap();
    let evicted = signers[31].sign_with(&[5], PSID_BSM, t + 3, SignerForm::Digest);
    assert_eq!(
        v.verify(&evicted, t + 3).unwrap_err().name(),
        "signer_certificate_not_found"
    );
}

#[test]
fn key_tables_stay_within_their_budget_and_idle_ones_make_room() {
    let pki = Pki::from_seed(29);
    let signers: Vec<Signer> = (0..12).map(|k| signer(&pki, Role::Vehicle, k)).collect();
    let config = VerifierConfig {
        table_bytes: 4 * KeyTable::SIZE,
        ..VerifierConfig::default()
    };
    let mut v = verifier_with(&pki, config);
    // All twelve verify, four with tables.
    let refused = road(&mut v, &signers[..8], 3);
    assert!(refused.is_empty(), "{refused:?}");
    assert_eq!(v.stats().key_tables_built, 4);
    assert_eq!(v.cache_bytes().1, 4 * KeyTable::SIZE);
    // Signers heard recently keep theirs: the others wait.
    assert_eq!(v.stats().key_tables_dropped, 0);
    // Two seconds later only new signers are heard: the idle tables go
    // to them.
    let later = &signers[8..];
    let t = NOW + 2_500 * MS;
    for (k, s) in later.iter().enumerate() {
        for (j, form) in [SignerForm::Certificate, SignerForm::Digest]
            .into_iter()
            .enumerate()
        {
            let at = t + (k * 2 + j) as u64;
            v.verify(&s.sign_with(&[6], PSID_BSM, at, form), at)
                .unwrap();
        }
    }
    assert_eq!(v.stats().key_tables_dropped, 4);
    assert_eq!(v.stats().key_tables_built, 8);
    assert_eq!(v.cache_bytes().1, 4 * KeyTable::SIZE);
}
