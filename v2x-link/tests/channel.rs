//! `model = "channel"` in the in-memory medium: collisions, capture, hidden
//! terminals, EDCA deferral, channel busy ratio, congestion, determinism.
//!
//! Most tests switch fading off, so powers are the mean log-distance ones
//! and each outcome follows from the geometry. With the defaults (20 dBm,
//! 47.86 dB at 1 m, exponent 2.2, noise -99 dBm, 5 dB at 6 Mb/s, CCA
//! -85 dBm) a frame is sensed within 395 m and decodable alone within
//! 1015 m (-94 dBm: the sensitivity, 5 dB over the noise).

use std::collections::BTreeMap;

use bytes::Bytes;
use v2x_radio::dot11p::{airtime_us, Edca, SLOT_US};
use v2x_radio::config::{AccessCategory, LinkModel};
use v2x_node::{GeoPos, Instant, NodeId, Transmit, TxMeta};
use v2x_radio::{LinkConfig, Medium};

const WSM: usize = 100;

fn channel() -> LinkConfig {
    LinkConfig {
        model: LinkModel::Channel,
        latency_ms: 0.0,
        jitter_ms: 0.0,
        fading: false,
        ..LinkConfig::default()
    }
}

fn origin() -> GeoPos {
    GeoPos::new(40.0, -83.0)
}

/// A medium with nodes `(id, metres north of the origin)`.
fn medium(cfg: &LinkConfig, seed: u64, nodes: &[(u32, f64)]) -> Medium {
    let mut m = Medium::new(cfg, seed, Instant::ZERO, origin()).unwrap();
    for &(id, north) in nodes {
        m.add_node(NodeId(id), origin().offset(0.0, north, 0.0))
            .unwrap();
    }
    m
}

fn send(m: &mut Medium, sender: u32, seq: u32, t: Instant) {
    let pos = m.position(NodeId(sender)).unwrap();
    m.advance_to(t);
    m.transmit(
        t,
        &Transmit {
            meta: TxMeta {
                sender: NodeId(sender),
                seq,
                tx_time: t,
                position: pos,
                tx_power_dbm: 20.0,
                channel: 172,
            },
            wsm: Bytes::from(vec![0u8; WSM]),
        },
    );
}

/// Plays `sends` (µs, sender, seq), in time order, on `m`, taking every
/// delivery as it comes due; returns them all (rx, sender, seq, at) once
/// the medium is idle.
fn play(m: &mut Medium, sends: Vec<(u64, u32, u32)>) -> Vec<(u32, u32, u32, Instant)> {
    play_moving(m, sends, |_, _| {})
}

/// [`play`], with `move_all(m, t)` called before each send at `t`.
fn play_moving(
    m: &mut Medium,
    mut sends: Vec<(u64, u32, u32)>,
    mut move_all: impl FnMut(&mut Medium, Instant),
) -> Vec<(u32, u32, u32, Instant)> {
    sends.sort_unstable();
    let mut got = Vec::new();
    for (t, id, seq) in sends {
        let t = Instant::from_micros(t);
        move_all(m, t);
        while let Some(next) = m.poll_timeout() {
            if next > t {
                break;
            }
            while let Some(d) = m.poll_delivery(next) {
                got.push((d.rx.0, d.info.sender.0, d.info.seq, d.info.at));
            }
        }
        send(m, id, seq, t);
    }
    got.extend(drain(m));
    got
}

/// Every delivery until the medium is idle: (rx, sender, seq, at).
fn drain(m: &mut Medium) -> Vec<(u32, u32, u32, Instant)> {
    let mut out = Vec::new();
    while let Some(t) = m.poll_timeout() {
        while let Some(d) = m.poll_delivery(t) {
            out.push((d.rx.0, d.info.sender.0, d.info.seq, d.info.at));
        }
    }
    out
}

/// The senders of what `rx` received until the medium is idle, in order.
fn senders_heard_at(m: &mut Medium, rx: u32) -> Vec<u32> {
    drain(m)
        .into_iter()
        .filter(|d| d.0 == rx)
        .map(|d| d.1)
        .collect()
}

trait AdvanceTo {
    fn advance_to(&mut self, t: Instant);
}

impl AdvanceTo for Medium {
    /// Runs the medium's events up to `t` (deliveries before `t` are lost
    /// to the caller: the tests below look at counters and later ones).
    fn advance_to(&mut self, t: Instant) {
        while let Some(next) = self.poll_timeout() {
            if next > t {
                break;
            }
            while self.poll_delivery(next).is_some() {}
        }
    }
}

const T1: Instant = Instant::from_millis(1);

#[test]
fn simultaneous_equal_frames_collide_at_the_receiver() {
    // A and C 50 m either side of B, both starting at 1 ms.
    let mut m = medium(&channel(), 1, &[(1, -50.0), (2, 0.0), (3, 50.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, T1);
    let got = drain(&mut m);
    assert!(got.is_empty(), "{got:?}");
    let s = m.stats();
    assert_eq!(s.dropped.by_name("collision"), 2, "{}", s.dropped);
    // A and C were each transmitting while the other's frame was on air.
    assert_eq!(s.dropped.by_name("half_duplex"), 2, "{}", s.dropped);
}

#[test]
fn a_much_stronger_frame_is_captured_the_weaker_lost() {
    // A 5 m from B (-63 dBm), C 200 m (-78.5 dBm, 15.5 dB weaker; alone it
    // would be received with 20 dB of SNR).
    let mut m = medium(&channel(), 1, &[(1, -5.0), (2, 0.0), (3, 200.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, T1);
    let at_b: Vec<u32> = senders_heard_at(&mut m, 2);
    assert_eq!(at_b, [1], "A captured at B, C lost");
    assert_eq!(m.stats().dropped.by_name("collision"), 1);
    // The same weak frame alone is received.
    let mut m = medium(&channel(), 1, &[(1, -5.0), (2, 0.0), (3, 200.0)]);
    send(&mut m, 3, 0, T1);
    assert!(drain(&mut m).iter().any(|d| d.0 == 2 && d.1 == 3));
}

#[test]
fn without_frame_capture_a_receiver_locked_onto_a_weak_frame_loses_a_strong_one() {
    // A 600 m from B (-89 dBm: 10 dB over the noise, decodable alone), C
    // 5 m from B (-63 dBm) and 605 m from A, so neither senses the other.
    // C starts 50 µs into A's frame.
    let nodes = [(1, -600.0), (2, 0.0), (3, 5.0)];
    let t2 = T1 + std::time::Duration::from_micros(50);
    let at_b = |cfg: &LinkConfig, a_at: Instant, c_at: Instant| -> Vec<u32> {
        let mut m = medium(cfg, 1, &nodes);
        send(&mut m, 1, 0, a_at);
        send(&mut m, 3, 0, c_at);
        senders_heard_at(&mut m, 2)
    };
    let capture = channel();
    let lock = LinkConfig {
        frame_capture: false,
        ..channel()
    };
    // With frame capture (the default) B receives C's; A's is lost.
    assert_eq!(at_b(&capture, T1, t2), [3]);
    // Locked onto A's preamble, B loses C's too, and A's to C's power.
    assert_eq!(at_b(&lock, T1, t2), Vec::<u32>::new());
    // C after A's end: B is free again and receives it (A's delivery went
    // by before C's send, in `advance_to`).
    let after = T1 + std::time::Duration::from_micros(airtime_us(WSM, 6.0).unwrap() + 10);
    assert_eq!(at_b(&lock, T1, after), [3]);
    // A preamble B cannot detect (A 1100 m away, -94.8 dBm, below the
    // sensitivity) does not lock it: C's is received.
    let mut m = medium(&lock, 1, &[(1, -1100.0), (2, 0.0), (3, 5.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, t2);
    let got: Vec<u32> = senders_heard_at(&mut m, 2);
    assert_eq!(got, [3]);
}

#[test]
fn hidden_terminals_collide_but_sensing_ones_defer() {
    let air = airtime_us(WSM, 6.0).unwrap();
    let t2 = T1 + std::time::Duration::from_micros(50);
    // Hidden: A and C 1400 m apart (-97 dBm at each other, below the CCA
    // threshold), both 700 m from B (-90.5 dBm, decodable alone).
    let mut m = medium(&channel(), 1, &[(1, -700.0), (2, 0.0), (3, 700.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, t2);
    let got = drain(&mut m);
    assert!(!got.iter().any(|d| d.0 == 2), "{got:?}");
    assert_eq!(m.stats().dropped.by_name("collision"), 2);
    // In CCA range: A and C 200 m apart. C, handed its frame 50 µs into
    // A's, defers: both reach B.
    let mut m = medium(&channel(), 1, &[(1, -100.0), (2, 0.0), (3, 100.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, t2);
    let at_b: BTreeMap<u32, Instant> = drain(&mut m)
        .into_iter()
        .filter(|d| d.0 == 2)
        .map(|d| (d.1, d.3))
        .collect();
    assert_eq!(at_b.len(), 2, "{at_b:?}");
    assert_eq!(m.stats().dropped.by_name("collision"), 0);
    // A started at once (idle for more than AIFS) and is received at the
    // end of its airtime; C starts at least AIFS after A's end, on a slot
    // of its backoff (0..=3 for AC_VO).
    let a_end = T1.micros() + air;
    assert_eq!(at_b[&1].micros(), a_end);
    let aifs = Edca::ocb(AccessCategory::Vo).aifs_us();
    let c_start = at_b[&3].micros() - air;
    assert!(c_start >= a_end + aifs, "{c_start} < {a_end} + {aifs}");
    let slots = c_start - a_end - aifs;
    assert!(slots % SLOT_US == 0 && slots / SLOT_US <= 3, "{slots}");
    // Its access delay: at least the rest of A's airtime plus AIFS.
    let rep = m.stats_with_channel().channel.unwrap();
    let c = rep.nodes.iter().find(|n| n.id == 3).unwrap();
    let delay_ms = c.access_delay_ms_mean.unwrap();
    let floor_ms = (a_end - t2.micros() + aifs) as f64 / 1e3;
    assert!(delay_ms >= floor_ms, "{delay_ms} < {floor_ms}");
    assert_eq!(c.access_delay_ms_p99, Some(delay_ms));
    let a = rep.nodes.iter().find(|n| n.id == 1).unwrap();
    assert_eq!(a.access_delay_ms_mean, Some(0.0));
}

#[test]
fn best_effort_waits_longer_than_voice() {
    // The same deferral with AC_BE: AIFS 110 µs.
    let cfg = LinkConfig {
        access_category: AccessCategory::Be,
        ..channel()
    };
    let air = airtime_us(WSM, 6.0).unwrap();
    let mut m = medium(&cfg, 1, &[(1, -100.0), (2, 0.0), (3, 100.0)]);
    send(&mut m, 1, 0, T1);
    send(&mut m, 3, 0, T1 + std::time::Duration::from_micros(50));
    let c_at = drain(&mut m)
        .into_iter()
        .find(|d| d.0 == 2 && d.1 == 3)
        .unwrap()
        .3;
    let c_start = c_at.micros() - air;
    let a_end = T1.micros() + air;
    assert!(c_start >= a_end + 110, "{c_start}");
    assert!(c_start <= a_end + 110 + 15 * SLOT_US, "{c_start}");
}

#[test]
fn busy_ratio_of_one_10_hz_sender_is_ten_airtimes_per_second() {
    let air = airtime_us(WSM, 6.0).unwrap();
    let mut m = medium(&channel(), 1, &[(1, 0.0), (2, 300.0), (3, 5000.0)]);
    for i in 0..100u32 {
        // 10 Hz with an offset, so that no frame straddles a window edge.
        send(&mut m, 1, i, Instant::from_millis(u64::from(i) * 100 + 7));
    }
    drain(&mut m);
    m.advance_to(Instant::from_secs_f64(10.0));
    // The report runs to the latest time the medium was called with.
    let _ = m.poll_delivery(Instant::from_secs_f64(10.0));
    let rep = m.stats_with_channel().channel.unwrap();
    let expected = 10.0 * air as f64 / 1e6;
    for n in &rep.nodes {
        if n.id == 3 {
            // 5 km away: it hears the frames at -107.5 dBm, under the CCA
            // threshold: never busy.
            assert_eq!(n.cbr_mean, 0.0);
            continue;
        }
        assert_eq!(n.cbr_windows, 100, "node {}", n.id);
        assert!(
            (n.cbr_mean - expected).abs() < 1e-9,
            "node {}: {} vs {expected}",
            n.id,
            n.cbr_mean
        );
        assert!((n.cbr_max - air as f64 / 1e5).abs() < 1e-9);
    }
    assert_eq!(rep.nodes[0].sent, 100);
}

/// `n` contenders uniformly within 800 m of a sender 300 m from a receiver,
/// all at 10 Hz (random phases) for 3 s: the receiver's PDR of the sender.
fn pdr_with_contenders(n: u32, seed: u64) -> (f64, u64) {
    use rand::{Rng, SeedableRng};
    let cfg = LinkConfig {
        model: LinkModel::Channel,
        ..LinkConfig::default()
    };
    let mut m = Medium::new(&cfg, seed, Instant::ZERO, origin()).unwrap();
    m.add_node(NodeId(1), origin()).unwrap();
    m.add_node(NodeId(2), origin().offset(0.0, 300.0, 0.0))
        .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut phase = vec![7u64];
    for k in 0..n {
        let r = 800.0 * rng.gen::<f64>().sqrt();
        let a = std::f64::consts::TAU * rng.gen::<f64>();
        m.add_node(
            NodeId(100 + k),
            origin().offset(r * a.cos(), r * a.sin(), 0.0),
        )
        .unwrap();
        phase.push(rng.gen_range(0..100_000));
    }
    let mut sends: Vec<(u64, u32, u32)> = Vec::new();
    for i in 0..30u32 {
        for (k, p) in phase.iter().enumerate() {
            let id = if k == 0 { 1 } else { 99 + k as u32 };
            sends.push((u64::from(i) * 100_000 + p, id, i));
        }
    }
    let got = play(&mut m, sends)
        .iter()
        .filter(|d| (d.0, d.1) == (2, 1))
        .count();
    (got as f64 / 30.0, m.stats().dropped.by_name("collision"))
}

#[test]
fn pdr_falls_as_contenders_grow() {
    let (p0, c0) = pdr_with_contenders(0, 3);
    let (p100, c100) = pdr_with_contenders(100, 3);
    let (p300, c300) = pdr_with_contenders(300, 3);
    eprintln!("pdr {p0} {p100} {p300}, collisions {c0} {c100} {c300}");
    // Alone, 300 m away: the fading (m = 0.75) loses about one frame in
    // ten below the 5 dB SNR (the -94 dBm sensitivity).
    assert!(p0 > 0.75, "{p0}");
    assert_eq!(c0, 0);
    assert!(p100 < p0 && p300 < p100, "{p0} {p100} {p300}");
    assert!(c300 > c100 && c100 > 0, "{c100} {c300}");
}

#[test]
fn same_seed_same_channel() {
    let run = |seed| {
        let cfg = LinkConfig {
            model: LinkModel::Channel,
            ..LinkConfig::default()
        };
        let mut m = medium(&cfg, seed, &[]);
        for k in 0..30u32 {
            m.add_node(NodeId(k), origin().offset(f64::from(k) * 40.0, 0.0, 0.0))
                .unwrap();
        }
        let mut out = Vec::new();
        for i in 0..300u32 {
            let t = Instant::from_micros(u64::from(i) * 3_331);
            while let Some(next) = m.poll_timeout() {
                if next > t {
                    break;
                }
                while let Some(d) = m.poll_delivery(next) {
                    out.push((d.rx, d.info.sender, d.info.seq, d.info.at));
                }
            }
            // Two senders at once, often out of each other's CCA range.
            send(&mut m, i % 30, i, t);
            send(&mut m, (i + 13) % 30, i, t);
        }
        out.extend(
            drain(&mut m)
                .into_iter()
                .map(|(r, s, q, a)| (NodeId(r), NodeId(s), q, a)),
        );
        let stats = serde_json::to_string(&m.stats_with_channel()).unwrap();
        (out, stats)
    };
    let a = run(5);
    assert_eq!(a, run(5));
    assert_ne!(a.0, run(6).0);
    assert!(a.1.contains("\"collision\""), "{}", a.1);
}

#[test]
fn a_transmit_only_node_is_offered_nothing_but_still_senses_and_collides() {
    // B (2) only transmits: the hidden-terminal geometry with a sensing
    // pair, and B 100 m from A.
    let mut m = Medium::new(&channel(), 1, Instant::ZERO, origin()).unwrap();
    m.add_node(NodeId(1), origin().offset(0.0, -100.0, 0.0))
        .unwrap();
    m.add_transmit_only(NodeId(2), origin()).unwrap();
    m.add_node(NodeId(3), origin().offset(0.0, 100.0, 0.0))
        .unwrap();
    // A and B start together: at C, B's frame (100 m, -71.9 dBm) is 6.6 dB
    // over A's (200 m, -78.5 dBm), above the 5 dB threshold: C captures B's
    // and loses A's; B gets nothing.
    send(&mut m, 1, 0, T1);
    send(&mut m, 2, 0, T1);
    let got = drain(&mut m);
    assert!(got.iter().all(|d| d.0 != 2), "{got:?}");
    let at_c: Vec<u32> = got.iter().filter(|d| d.0 == 3).map(|d| d.1).collect();
    assert_eq!(at_c, [2], "{got:?}");
    let s = m.stats();
    // A's frame at C lost to B's, A half-duplex for B's frame; nothing
    // counted for B as a receiver.
    assert_eq!(s.dropped.by_name("collision"), 1, "{}", s.dropped);
    assert_eq!(s.dropped.by_name("half_duplex"), 1, "{}", s.dropped);
    assert_eq!(s.considered, 3, "A's frame at C, B's at A and C");
    // B handed a frame 50 µs into A's defers on its carrier sense: both
    // reach C, B's after A's end.
    let air = airtime_us(WSM, 6.0).unwrap();
    let t2 = Instant::from_millis(50);
    send(&mut m, 1, 1, t2);
    send(&mut m, 2, 1, t2 + std::time::Duration::from_micros(50));
    let at_c: BTreeMap<u32, Instant> = drain(&mut m)
        .into_iter()
        .filter(|d| d.0 == 3)
        .map(|d| (d.1, d.3))
        .collect();
    assert_eq!(at_c.len(), 2, "{at_c:?}");
    assert!(at_c[&2].micros() - air >= t2.micros() + air);
    let _ = m.poll_delivery(Instant::from_millis(200));
    let rep = m.stats_with_channel().channel.unwrap();
    assert!(rep.nodes.iter().all(|n| n.id != 2), "listeners only");
    let b = rep.transmit_only.unwrap();
    assert_eq!((b.nodes, b.sent, b.queued), (1, 2, 0));
    assert!(b.access_delay_ms_p99.unwrap() > 0.0, "it deferred once");
}

/// `n` nodes uniformly within 600 m of the origin (ids 1..=n), each at
/// 10 Hz from a seeded phase for 2 s, fading off; the nodes `deaf` picks are
/// transmit-only. Returns every delivery (rx, sender, seq, at) and each
/// listening node's (id, sent, access delay mean and p99), then the
/// transmit-only nodes' together (id 0).
#[allow(clippy::type_complexity)]
fn contention(
    n: u32,
    seed: u64,
    deaf: impl Fn(u32) -> bool,
) -> (
    Vec<(u32, u32, u32, Instant)>,
    Vec<(u32, u64, Option<f64>, Option<f64>)>,
) {
    use rand::{Rng, SeedableRng};
    let mut m = Medium::new(&channel(), seed, Instant::ZERO, origin()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sends: Vec<(u64, u32, u32)> = Vec::new();
    for id in 1..=n {
        let r = 600.0 * rng.gen::<f64>().sqrt();
        let a = std::f64::consts::TAU * rng.gen::<f64>();
        let pos = origin().offset(r * a.cos(), r * a.sin(), 0.0);
        if deaf(id) {
            m.add_transmit_only(NodeId(id), pos).unwrap();
        } else {
            m.add_node(NodeId(id), pos).unwrap();
        }
        let phase = rng.gen_range(0..100_000u64);
        sends.extend((0..20u32).map(|i| (u64::from(i) * 100_000 + phase, id, i)));
    }
    let got = play(&mut m, sends);
    let rep = m.stats_with_channel().channel.unwrap();
    let mut nodes: Vec<_> = rep
        .nodes
        .iter()
        .map(|c| (c.id, c.sent, c.access_delay_ms_mean, c.access_delay_ms_p99))
        .collect();
    if let Some(t) = rep.transmit_only {
        nodes.push((0, t.sent, t.access_delay_ms_mean, t.access_delay_ms_p99));
    }
    (got, nodes)
}

/// `n` nodes 10 m apart along a road north of the origin (ids 1..=n), in
/// rounds 50 ms apart: each node sends once within the first 4 ms of each
/// round (from a seeded phase), so the channel is crowded, then drains; the
/// whole column jumps 20 km north between rounds, while the channel is
/// quiet (so the powers a listener and a transmit-only node see agree) but
/// the transmit-only nodes are still active: they must be found in their new
/// grid cells (the cells are as large as the 5.4 km interference cut-off).
/// The nodes `deaf` picks are transmit-only. Returns the deliveries and each
/// listening node's (id, sent, access delay mean), then the transmit-only
/// nodes' summed (id 0).
#[allow(clippy::type_complexity)]
fn jumping_contention(
    n: u32,
    seed: u64,
    deaf: impl Fn(u32) -> bool,
) -> (Vec<(u32, u32, u32, Instant)>, Vec<(u32, u64, Option<f64>)>) {
    use rand::{Rng, SeedableRng};
    const SPACING_M: f64 = 10.0;
    const JUMP_M: f64 = 20_000.0;
    const ROUND_US: u64 = 50_000;
    let mut m = Medium::new(&channel(), seed, Instant::ZERO, origin()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sends: Vec<(u64, u32, u32)> = Vec::new();
    for id in 1..=n {
        let pos = origin().offset(0.0, f64::from(id) * SPACING_M, 0.0);
        if deaf(id) {
            m.add_transmit_only(NodeId(id), pos).unwrap();
        } else {
            m.add_node(NodeId(id), pos).unwrap();
        }
        sends.extend((0..10u32).map(|i| {
            let phase = rng.gen_range(0..4_000u64);
            (u64::from(i) * ROUND_US + phase, id, i)
        }));
    }
    let mut round = 0;
    let got = play_moving(&mut m, sends, |m, t| {
        if t.micros() / ROUND_US == round {
            return;
        }
        round = t.micros() / ROUND_US;
        for id in 1..=n {
            let north = f64::from(id) * SPACING_M + round as f64 * JUMP_M;
            m.set_position(NodeId(id), origin().offset(0.0, north, 0.0))
                .unwrap();
        }
    });
    let rep = m.stats_with_channel().channel.unwrap();
    let mut nodes: Vec<_> = rep
        .nodes
        .iter()
        .map(|c| (c.id, c.sent, c.access_delay_ms_mean))
        .collect();
    if let Some(t) = rep.transmit_only {
        nodes.push((0, t.sent, t.access_delay_ms_mean));
    }
    (got, nodes)
}

#[test]
fn transmit_only_nodes_that_move_sense_as_listeners_do() {
    // The active transmit-only nodes a frame's start visits are kept by
    // grid cell: one that moved to another cell must still sense every frame
    // within the cut-off. Same check as the next test, on a column of cars
    // that jumps 20 km at a time.
    let (all, all_nodes) = jumping_contention(100, 7, |_| false);
    let (half, half_nodes) = jumping_contention(100, 7, |id| id % 2 == 0);
    let odd: Vec<_> = all_nodes.iter().filter(|n| n.0 % 2 == 1).collect();
    assert_eq!(
        odd,
        half_nodes[..half_nodes.len() - 1]
            .iter()
            .collect::<Vec<_>>()
    );
    let even: Vec<_> = all_nodes.iter().filter(|n| n.0 % 2 == 0).collect();
    let quiet = half_nodes.last().unwrap();
    assert_eq!(
        (quiet.0, quiet.1),
        (0, even.iter().map(|n| n.1).sum::<u64>())
    );
    let mean = even.iter().map(|n| n.2.unwrap() * n.1 as f64).sum::<f64>() / quiet.1 as f64;
    assert!((quiet.2.unwrap() - mean).abs() < 1e-9, "{quiet:?} {mean}");
    let deferred = all_nodes.iter().filter(|n| n.2.unwrap() > 0.0).count();
    assert!(deferred > 50, "{deferred} nodes ever deferred");
    let mut kept: Vec<_> = all.into_iter().filter(|d| d.0 % 2 == 1).collect();
    let mut half = half;
    kept.sort_by_key(|d| (d.3, d.0, d.1, d.2));
    half.sort_by_key(|d| (d.3, d.0, d.1, d.2));
    assert_eq!(kept.len(), half.len());
    assert_eq!(kept, half);
}

#[test]
fn transmit_only_nodes_access_the_channel_as_if_they_sensed_every_frame() {
    // With fading off a listener senses each frame at its mean power, as a
    // transmit-only node does: making every other node transmit-only must
    // change no frame's timing and no access delay, only who is offered
    // frames. 300 nodes at 10 Hz: busy enough that nodes defer and collide.
    for seed in [1, 2] {
        let (all, all_nodes) = contention(300, seed, |_| false);
        let (half, half_nodes) = contention(300, seed, |id| id % 2 == 0);
        // The listeners one by one; the transmit-only ones (id 0) summed.
        type Row = (u32, u64, Option<f64>, Option<f64>);
        let (odd, even): (Vec<&Row>, Vec<&Row>) = all_nodes.iter().partition(|n| n.0 % 2 == 1);
        assert_eq!(
            odd,
            half_nodes[..half_nodes.len() - 1]
                .iter()
                .collect::<Vec<_>>()
        );
        let quiet = half_nodes.last().unwrap();
        assert_eq!(quiet.0, 0);
        assert_eq!(quiet.1, even.iter().map(|n| n.1).sum::<u64>());
        let mean = even.iter().map(|n| n.2.unwrap() * n.1 as f64).sum::<f64>() / quiet.1 as f64;
        assert!((quiet.2.unwrap() - mean).abs() < 1e-9, "{quiet:?} {mean}");
        let max_p99 = even.iter().map(|n| n.3.unwrap()).fold(0.0, f64::max);
        assert!(quiet.3.unwrap() <= max_p99);
        let deferred = all_nodes.iter().filter(|n| n.3.unwrap() > 0.0).count();
        let collided = all.len();
        eprintln!("seed {seed}: {deferred} nodes ever deferred, {collided} deliveries");
        assert!(deferred > 50, "seed {seed}: {deferred} nodes ever deferred");
        // (In delivery order, ties between receivers aside.)
        let mut kept: Vec<_> = all.into_iter().filter(|d| d.0 % 2 == 1).collect();
        let mut half = half;
        assert!(half.iter().all(|d| d.0 % 2 == 1));
        kept.sort_by_key(|d| (d.3, d.0, d.1, d.2));
        half.sort_by_key(|d| (d.3, d.0, d.1, d.2));
        let first = kept.iter().zip(&half).position(|(a, b)| a != b);
        assert_eq!(
            kept.len(),
            half.len(),
            "seed {seed}: first difference at {first:?}: {:?}",
            first.map(|i| (kept[i], half[i]))
        );
        assert_eq!(kept, half, "seed {seed}");
    }
}
