//! 1609.2 on the node path (`wsm::build_wsm_secured` /
//! `parse_wsm_secured`): what a signing node sends verifies at a verifying
//! node, and each way it can fail is dropped under its 1609.2 name before
//! the frame is decoded.

use v2x_codec::ieee1609dot2::{self, Security};
use v2x_codec::wsmp::WsmRepr;
use v2x_node::security::{time64, Inbound, NodeSecurity, Outbound, Trust};
use v2x_node::wsm::{build_wsm, build_wsm_secured, parse_wsm_secured, DropReason};
use v2x_node::{GeoPos, Instant, NodeId, TxMeta};
use v2x_security::pki::Role;
use v2x_security::{Credential, Pki, PkiParams, Signer, VerifierConfig};

const BSM_HEX: &str =
    "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0";

/// 2026-01-01T00:00:00Z.
const T0_MS: u64 = 1_767_225_600_000;

fn meta(at: Instant) -> TxMeta {
    TxMeta {
        sender: NodeId(1),
        seq: 1,
        tx_time: at,
        position: GeoPos::new(40.0, -83.0),
        tx_power_dbm: 20.0,
        channel: 172,
    }
}

fn message() -> v2x_codec::Message {
    v2x_codec::decode(&hex::decode(BSM_HEX).unwrap()).unwrap()
}

fn trust(pki: &Pki) -> Trust {
    Trust::new(
        &pki.root.certificate,
        std::slice::from_ref(&pki.authority.certificate_coer),
        VerifierConfig::default(),
    )
    .unwrap()
}

fn node(pki: &Pki, credential: Credential) -> (Outbound, Inbound) {
    let security = NodeSecurity {
        credential: Some(credential),
        trust: Some(trust(pki)),
        receiver: None,
        verify_on_demand: false,
        p2pcd: None,
    };
    (Outbound::new(&security), Inbound::new(&security))
}

#[track_caller]
fn refusal(r: Result<v2x_node::wsm::Received, DropReason>) -> String {
    r.map(|_| ()).unwrap_err().name().into_owned()
}

#[test]
fn signed_frames_verify_and_decode() {
    let pki = Pki::from_seed(7);
    let (mut out, _) = node(&pki, pki.issue(Role::Rsu, 0));
    let (_, mut inb) = node(&pki, pki.issue(Role::Vehicle, 0));
    let t = Instant::from_millis(T0_MS);
    // First frame: certificate; then digests, which the receiver resolves
    // from the certificate it learnt.
    for k in 0..5u64 {
        let at = t + std::time::Duration::from_millis(100 * k);
        let wsm = build_wsm_secured(&meta(at), 0x20, &message(), &mut out).unwrap();
        let r = parse_wsm_secured(&wsm, &mut inb, at).unwrap();
        assert_eq!(r.security, Security::Signed);
        assert_eq!(r.message, message());
    }
    let c = inb.counts().unwrap();
    assert_eq!((c.verified, c.refused), (5, 0));
    assert!(c.cache_hits >= 4, "{c:?}");
}

#[test]
fn each_refusal_is_dropped_under_its_1609_2_name() {
    let pki = Pki::from_seed(7);
    let rsu = pki.issue(Role::Rsu, 0);
    let t = Instant::from_millis(T0_MS);
    let fresh = || node(&pki, pki.issue(Role::Vehicle, 0)).1;
    let frame = v2x_codec::encode(&message()).unwrap();

    // Unsecured data at a node that verifies.
    let wsm = build_wsm(&meta(t), 0x20, &message()).unwrap();
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), t)),
        "spdu_parsing_not_signed"
    );

    // Signed for PSID 0x20, sent in a WSM with PSID 0x83 (which the RSU's
    // certificate also permits): the signature holds, the PSIDs differ.
    let spdu = Signer::new(rsu.clone()).sign(&frame, 0x20, time64(t)).0;
    let mut wsm = Vec::new();
    ieee1609dot2::wrap_wsm_dot2(&spdu, &WsmRepr::new(0x83, 0), &mut wsm).unwrap();
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), t)),
        "spdu_consistency_psid_mismatch"
    );

    // A vehicle certificate signing a TIM (PSID 0x83).
    let (mut car, _) = node(&pki, pki.issue(Role::Vehicle, 1));
    let wsm = build_wsm_secured(&meta(t), 0x83, &message(), &mut car).unwrap();
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), t)),
        "spdu_consistency_unauthorized_psid"
    );

    // Generated 1 s ahead of the receiver: outside the 0.5 s skew window,
    // unless the receiver runs at time scale 10 (the window is wall time).
    let (mut out, _) = node(&pki, rsu.clone());
    let ahead = t + std::time::Duration::from_secs(1);
    let wsm = build_wsm_secured(&meta(ahead), 0x20, &message(), &mut out).unwrap();
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), t)),
        "spdu_relevance_generation_time_in_future"
    );
    let scaled = NodeSecurity {
        credential: None,
        trust: Some(trust(&pki).at_time_scale(10.0)),
        receiver: None,
        verify_on_demand: false,
        p2pcd: None,
    };
    assert!(parse_wsm_secured(&wsm, &mut Inbound::new(&scaled), t).is_ok());

    // Received 3 s after it was generated (at t + 1 s).
    let late = t + std::time::Duration::from_secs(4);
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), late)),
        "spdu_relevance_generation_time_too_old"
    );

    // The same SPDU twice at one receiver.
    let mut inb = fresh();
    let wsm =
        build_wsm_secured(&meta(t), 0x20, &message(), &mut node(&pki, rsu.clone()).0).unwrap();
    assert!(parse_wsm_secured(&wsm, &mut inb, t).is_ok());
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut inb, t)),
        "spdu_relevance_replayed_spdu"
    );

    // One bit of the MessageFrame flipped.
    let mut bad = wsm.to_vec();
    let unwrapped = ieee1609dot2::unwrap_wsm(&wsm).unwrap();
    let at = unwrapped.content.payload().as_ptr() as usize - wsm.as_ptr() as usize;
    bad[at + 3] ^= 0x10;
    assert_eq!(
        refusal(parse_wsm_secured(&bad, &mut fresh(), t)),
        "spdu_crypto_verification_failure"
    );

    // A certificate of another PKI.
    let other = Pki::from_seed(8);
    let wsm = build_wsm_secured(
        &meta(t),
        0x20,
        &message(),
        &mut node(&other, other.issue(Role::Rsu, 0)).0,
    )
    .unwrap();
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut fresh(), t)),
        "certificate_chain_invalid"
    );

    // A certificate that expired before the frame was generated.
    let short = Pki::with_params(
        7,
        PkiParams {
            end_entity_validity_hours: 1,
            ..PkiParams::default()
        },
    );
    let wsm = build_wsm_secured(
        &meta(t),
        0x20,
        &message(),
        &mut node(&short, short.issue(Role::Rsu, 0)).0,
    )
    .unwrap();
    let mut inb = node(&short, short.issue(Role::Vehicle, 0)).1;
    assert_eq!(
        refusal(parse_wsm_secured(&wsm, &mut inb, t)),
        "spdu_certificate_expired"
    );
}
