//! Unit tests of the radio model.

use super::*;
use crate::config::{Gilbert, PairOverride};

/// A frame's metadata at 20 dBm on channel 172.
fn tx_meta(sender: u32, seq: u32, tx_time: Instant, position: GeoPos) -> TxMeta {
    TxMeta {
        sender: NodeId(sender),
        seq,
        tx_time,
        position,
        tx_power_dbm: 20.0,
        channel: 172,
    }
}

#[test]
fn pdr_table_interpolates_and_ends() {
    let t = [[100.0, 1.0], [500.0, 0.5], [900.0, 0.0], [1000.0, 0.0]];
    assert_eq!(pdr_at(&t, 0.0), 1.0);
    assert_eq!(pdr_at(&t, 300.0), 0.75);
    assert_eq!(pdr_at(&t, 700.0), 0.25);
    assert_eq!(pdr_at(&t, 950.0), 0.0);
    assert_eq!(pdr_at(&t, 1000.1), 0.0);
    assert_eq!(pdr_range_m(&t), 900.0);
    assert_eq!(pdr_range_m(&[[0.0, 1.0], [800.0, 0.4]]), 800.0);
    assert_eq!(pdr_at(&[[0.0, 1.0], [800.0, 0.4]], 800.1), 0.0);
    assert_eq!(pdr_range_m(&[[0.0, 0.0]]), 0.0);
}

#[test]
fn nakagami_reach_is_30_db_below_sensitivity() {
    let c = LinkConfig::default();
    let d = nakagami_range_m(&c, 20.0);
    let margin = c.sensitivity_dbm - mean_rx_power_dbm(&c, 20.0, d);
    assert!((margin - NAKAGAMI_MARGIN_DB).abs() < 1e-9, "{margin}");
    // 20 dBm, 47.86 dB at 1 m, n = 2.2, -94 dBm: 10^(96.14 / 22) m.
    assert!((d - 23_442.0).abs() < 1.0, "{d}");
    let model = RadioModel::new(
        &LinkConfig {
            model: LinkModel::Nakagami,
            ..LinkConfig::default()
        },
        1,
        NodeId(1),
        Instant::ZERO,
    )
    .unwrap();
    assert_eq!(model.max_range_m(), d);
}

#[test]
fn max_range_covers_pair_overrides() {
    let c = LinkConfig {
        pairs: vec![PairOverride {
            tx: Some(3),
            rx: Some(4),
            range_m: Some(2500.0),
            ..PairOverride::default()
        }],
        ..LinkConfig::default()
    };
    let m = RadioModel::new(&c, 1, NodeId(0), Instant::ZERO).unwrap();
    assert_eq!(m.max_range_m(), 2500.0);
}

#[test]
fn ideal_information_has_no_radio_model() {
    let c = LinkConfig {
        model: LinkModel::Ideal,
        ..LinkConfig::default()
    };
    let e = RadioModel::new(&c, 1, NodeId(2), Instant::ZERO).unwrap_err();
    assert_eq!(e.key, "model");
    assert!(e.problem.contains("unit-disk"), "{e}");
}

#[test]
fn gilbert_closed_forms() {
    let g = Gilbert {
        p_good_bad: 0.1,
        p_bad_good: 0.4,
        loss_good: 0.0,
        loss_bad: 0.5,
    };
    assert!((gilbert_bad_fraction(&g) - 0.2).abs() < 1e-12);
    assert!((gilbert_stationary_loss(&g) - 0.1).abs() < 1e-12);
    assert_eq!(gilbert_bad_fraction(&Gilbert::default()), 0.0);
}

#[test]
fn pair_state_is_bounded_and_genuine_neighbours_keep_theirs() {
    let c = LinkConfig {
        model: LinkModel::UnitDisk,
        range_m: 1000.0,
        ..LinkConfig::default()
    };
    let mut m = RadioModel::new(&c, 1, NodeId(2), Instant::ZERO).unwrap();
    let here = GeoPos::new(40.0, -83.0);
    let frame = |sender: u32, i: u64| tx_meta(sender, i as u32, Instant::from_millis(i), here);
    // A genuine neighbour every 10th frame, a made-up id on every other.
    for i in 0..50_000u64 {
        let sender = if i % 10 == 0 { 1 } else { 100_000 + i as u32 };
        let _ = m.deliver(Instant::from_millis(i), &frame(sender, i), &here);
        assert!(m.pairs() <= MAX_PAIRS);
    }
    // 45,000 made-up ids: all but what the cap holds were forgotten.
    let made_up = 45_000u64;
    assert!(
        m.evicted_pairs() >= made_up - MAX_PAIRS as u64,
        "{}",
        m.evicted_pairs()
    );
    assert_eq!(m.evicted_pairs() + m.pairs() as u64, made_up + 1);
    assert!(m.has_pair(NodeId(1)), "the genuine neighbour was forgotten");
}

#[test]
fn frames_stamped_ahead_do_not_hold_back_the_genuine_sender() {
    let c = LinkConfig {
        model: LinkModel::UnitDisk,
        range_m: 1000.0,
        latency_ms: 3.0,
        jitter_ms: 0.0,
        ..LinkConfig::default()
    };
    let t0 = Instant::from_millis(1_000_000);
    let mut m = RadioModel::new(&c, 1, NodeId(2), t0).unwrap();
    let here = GeoPos::new(40.0, -83.0);
    let meta = |tx_ms: u64| tx_meta(1, 0, t0 + std::time::Duration::from_millis(tx_ms), here);
    for k in 0..50u64 {
        let now = t0 + std::time::Duration::from_millis(100 * k + 1);
        // A spoofed empty frame under sender 1's id, stamped 950 ms ahead.
        let _ = m.deliver(now, &meta(100 * k + 951), &here);
        // The genuine frame, sent 1 ms ago.
        let Delivery::Deliver { at, .. } = m.deliver(now, &meta(100 * k), &here) else {
            panic!("in range")
        };
        let latency = at.saturating_since(meta(100 * k).tx_time);
        assert_eq!(latency, std::time::Duration::from_millis(3), "frame {k}");
    }
}

#[test]
fn a_pairs_numbers_do_not_depend_on_other_pairs_nor_on_copies() {
    // Every draw matters: Nakagami fading near the reach, jitter, and a
    // Gilbert-Elliott chain.
    let c = LinkConfig {
        model: LinkModel::Nakagami,
        jitter_ms: 2.0,
        gilbert: Some(Gilbert {
            p_good_bad: 0.1,
            p_bad_good: 0.4,
            loss_good: 0.0,
            loss_bad: 0.5,
        }),
        ..LinkConfig::default()
    };
    let here = GeoPos::new(40.0, -83.0);
    // About 850 m: -92 dBm on average against -94 dBm of sensitivity.
    let there = GeoPos::new(40.0, -82.99);
    let frame = |sender: u32, ms: u64| tx_meta(sender, ms as u32, Instant::from_millis(ms), there);
    let mut alone = RadioModel::new(&c, 7, NodeId(2), Instant::ZERO).unwrap();
    let mut busy = RadioModel::new(&c, 7, NodeId(2), Instant::ZERO).unwrap();
    let (mut delivered, mut lost) = (0, 0);
    let mut compare = |alone: &mut RadioModel, busy: &mut RadioModel, i: u64| {
        let at = Instant::from_millis(10 * i);
        // Other senders' frames drawn between: each pair has its own
        // numbers.
        busy.deliver(at, &frame(1000 + (i % 64) as u32, 10 * i), &here);
        let a = alone.deliver_with_power(at, &frame(1, 10 * i), &here);
        let b = busy.deliver_with_power(at, &frame(1, 10 * i), &here);
        assert_eq!(a, b, "frame {i}");
        match a.0 {
            Delivery::Deliver { .. } => delivered += 1,
            Delivery::Drop(_) => lost += 1,
        }
    };
    for i in 1..1_000 {
        compare(&mut alone, &mut busy, i);
    }
    assert!(
        delivered > 100 && lost > 100,
        "{delivered} delivered, {lost} lost"
    );
    // A copy goes on with the original's numbers.
    let mut copy = busy.clone();
    for i in 1_000..1_200 {
        let at = Instant::from_millis(10 * i);
        assert_eq!(
            busy.deliver_with_power(at, &frame(1, 10 * i), &here),
            copy.deliver_with_power(at, &frame(1, 10 * i), &here),
            "frame {i}"
        );
    }
    // A pair forgotten starts afresh from its seed.
    busy.pairs.remove(&NodeId(1));
    let mut fresh = RadioModel::new(&c, 7, NodeId(2), Instant::ZERO).unwrap();
    for i in 1..200 {
        let at = Instant::from_millis(10 * i);
        assert_eq!(
            busy.deliver_with_power(at, &frame(1, 10 * i), &here),
            fresh.deliver_with_power(at, &frame(1, 10 * i), &here),
            "frame {i}"
        );
    }
}

#[test]
fn a_pair_costs_64_octets_with_its_key() {
    // A million pairs (1,000 cars that all receive) in 64 MB, not 949.
    assert!(std::mem::size_of::<(NodeId, PairState)>() <= 64);
}
