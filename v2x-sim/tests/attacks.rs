//! The `[[attacker]]`s of scenarios/attack.toml against both security
//! modes, in process: signed, not one attacker frame is accepted, each is
//! refused for its own 1609.2 reason, and the car drives exactly as without
//! the attacker; unsecured, the forgeries move the car.

use std::path::PathBuf;

use dsh::Profile;
use v2x_scenario::Scenario;
use v2x_sim::{run_profile, ProfileRun};

const ATTACKER: u32 = 66;

fn scenario(sets: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/attack.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path, &sets).unwrap()
}

fn run(sets: &[&str]) -> ProfileRun {
    run_profile(&scenario(sets), Profile::SingleSigmoid, false).unwrap()
}

/// The run without the attacker (moved out of range and silenced: the
/// scenario keeps its node so the other nodes' ids and seeds match).
fn baseline(mode: &str) -> ProfileRun {
    run(&[
        "attacker.0.kind=replay",
        "attacker.0.position_m=-100000",
        &format!("security.mode={mode}"),
    ])
}

/// (accepted, dropped by reason) of the attacker's frames at the ego.
fn at_ego(r: &ProfileRun) -> (u64, Vec<(String, u64)>) {
    let m = &r.emulation.as_ref().unwrap().messages;
    let s = &m.senders[&ATTACKER];
    let dropped = s
        .dropped
        .named()
        .into_iter()
        .map(|(k, n)| (k.into_owned(), n))
        .collect();
    (s.accepted, dropped)
}

fn attacker_sent(r: &ProfileRun) -> u64 {
    r.emulation.as_ref().unwrap().attackers[0].stats.sent
}

#[test]
fn signed_refuses_every_attack_for_its_reason() {
    let base = baseline("signed");
    let cases: [(&str, &[&str], &[&str]); 5] = [
        (
            "forge",
            &[],
            // The forger's certificate fails its chain once, then is
            // remembered: its later frames are refused unverified.
            &[
                "spdu_failed_before",
                "certificate_chain_invalid",
                "signer_certificate_not_found",
            ],
        ),
        (
            "wrong_psid",
            &[],
            &[
                "spdu_consistency_unauthorized_psid",
                "signer_certificate_not_found",
            ],
        ),
        (
            "alter",
            &[],
            // An altered copy met again (the same bit flipped) is
            // remembered.
            &[
                "spdu_crypto_verification_failure",
                "signer_certificate_not_found",
                "spdu_failed_before",
            ],
        ),
        // 3 s later: older than the 2 s window.
        (
            "replay",
            &[],
            &[
                "spdu_relevance_generation_time_too_old",
                "signer_certificate_not_found",
            ],
        ),
        // 300 ms later: inside the window, caught by the replay memory.
        (
            "replay",
            &["attacker.0.delay_ms=300"],
            &[
                "spdu_relevance_replayed_spdu",
                "signer_certificate_not_found",
            ],
        ),
    ];
    for (kind, extra, reasons) in cases {
        let mut sets = vec![format!("attacker.0.kind={kind}")];
        sets.extend(extra.iter().map(|s| s.to_string()));
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let r = run(&sets);
        let sent = attacker_sent(&r);
        assert!(sent > 100, "{kind}: the attacker sent only {sent} frames");
        let (accepted, dropped) = at_ego(&r);
        let in_window = !extra.is_empty();
        if in_window {
            // A copy inside the window of a frame the car never heard (it
            // was out of the RSU's range, or had not learnt its certificate
            // yet) is indistinguishable from a relay of the genuine frame:
            // 1609.2 accepts it, with the genuine sender's content.
            assert!(
                accepted * 20 <= sent,
                "{kind} {extra:?}: {accepted} of {sent} accepted, drops {dropped:?}"
            );
        } else {
            assert_eq!(accepted, 0, "{kind} {extra:?}: accepted, drops {dropped:?}");
        }
        // Its own reason is there (for a forger, beside the digests of a
        // certificate never learnt: the chain did not verify).
        let own = dropped.iter().find(|(r, _)| r == reasons[0]);
        assert!(
            own.is_some_and(|(_, n)| *n > 10),
            "{kind} {extra:?}: {dropped:?}"
        );
        for (reason, _) in &dropped {
            assert!(
                reasons.contains(&reason.as_str()),
                "{kind} {extra:?}: unexpected {reason} in {dropped:?}"
            );
        }
        if in_window {
            let v = |r: &ProfileRun| r.result.metrics.speed_at_boq_mps.unwrap();
            assert!((v(&r) - v(&base)).abs() < 0.05, "{kind} {extra:?}");
        } else {
            assert_eq!(
                r.result.metrics, base.result.metrics,
                "{kind} {extra:?}: the car drove differently"
            );
        }
    }
}

#[test]
fn unsecured_forgery_moves_the_car() {
    let base = baseline("unsecured");
    let forged = run(&["attacker.0.kind=forge", "security.mode=unsecured"]);
    let (accepted, _) = at_ego(&forged);
    assert!(accepted > 100, "forgeries accepted: {accepted}");
    // The made-up queue starts 500 m upstream: DSH activates that much
    // earlier on the road.
    let act = |r: &ProfileRun| r.result.metrics.activation_position_m.unwrap();
    assert!(
        act(&base) - act(&forged) > 150.0,
        "activation at {} m forged vs {} m genuine",
        act(&forged),
        act(&base)
    );
}

#[test]
fn signed_run_verifies_and_drives_as_unsecured() {
    let signed = baseline("signed");
    let unsecured = baseline("unsecured");
    assert_eq!(signed.result.metrics, unsecured.result.metrics);
    let m = &signed.emulation.as_ref().unwrap().messages;
    let v = m.verify.expect("the ego verifies");
    assert!(v.verified > 1000, "{v:?}");
    assert_eq!(v.verified, m.accepted, "everything accepted was verified");
    // Before a sender's certificate reaches the car only digests arrive:
    // those few frames are all that is refused.
    for (k, n) in m.dropped.named() {
        assert_eq!(k, "signer_certificate_not_found", "{n}");
    }
    assert!(unsecured
        .emulation
        .as_ref()
        .unwrap()
        .messages
        .verify
        .is_none());
}

/// attack.toml without its UAV: the RSU is the only genuine sender.
fn rsu_only(sets: &[&str]) -> ProfileRun {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/attack.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let (uav, link) = (text.find("[uav]").unwrap(), text.find("[link]").unwrap());
    let text = format!("{}{}", &text[..uav], &text[link..]);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s = Scenario::from_toml_str(&text, &sets).unwrap();
    run_profile(&s, Profile::SingleSigmoid, false).unwrap()
}

/// A compromised RSU (a valid certificate with every RSU permission) 200 m
/// past the queue, reporting a BOQ 500 m upstream of the real one (or 300 m
/// downstream), signed: it is believed only where the checks cannot tell.
#[test]
fn one_insider_cannot_move_the_car_against_the_genuine_senders() {
    let insider = ["attacker.0.kind=insider", "attacker.0.position_m=900"];
    // The RSU and the UAV agree: two independent sources outvote it.
    let base = baseline("signed");
    let r = run(&insider);
    assert!(attacker_sent(&r) > 500);
    let (accepted, _) = at_ego(&r);
    assert!(accepted > 0, "the insider's signed reports are valid SPDUs");
    assert_eq!(
        r.result.metrics, base.result.metrics,
        "moved by one insider"
    );

    // The RSU alone against it: a tie, and fusion takes the cautious BOQ.
    // Lying downstream (meet the queue later and faster) it loses...
    let base = rsu_only(&["attacker.0.kind=replay", "attacker.0.position_m=-100000"]);
    let down = rsu_only(&[insider[0], insider[1], "attacker.0.lead_m=-300"]);
    assert_eq!(down.result.metrics, base.result.metrics);
    // ... lying upstream it wins: the car slows down early, and still
    // meets the real queue at queue speed.
    let up = rsu_only(&insider);
    let m = &up.result.metrics;
    assert!(
        m.travel_time_s.unwrap_or(f64::INFINITY) > base.result.metrics.travel_time_s.unwrap() + 5.0
    );
    let v = m.speed_at_boq_mps.expect("reached the BOQ");
    assert!((v - 5.0).abs() < 0.5, "speed at the BOQ {v}");
}
