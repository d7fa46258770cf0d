//! Frames per second through the in-memory medium:
//! `cargo bench -p v2x-link --bench medium`.
//!
//! Dense: one transmitter and 1, 10 or 1000 receivers, all in range, so each
//! frame is scheduled and delivered N times. Sparse: 1000 nodes spread along
//! 100 km of road, every node transmitting in turn; the spatial cut-off
//! keeps the work per frame to the nodes within reach.

use std::time::{Duration, Instant as WallInstant};

use bytes::Bytes;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use v2x_node::{GeoPos, Instant, NodeId, Transmit, TxMeta};
use v2x_radio::{LinkConfig, Medium};

fn frame(sender: u32, seq: u32, t: Instant, pos: GeoPos, payload: &Bytes) -> Transmit {
    Transmit {
        meta: TxMeta {
            sender: NodeId(sender),
            seq,
            tx_time: t,
            position: pos,
            tx_power_dbm: 20.0,
            channel: 172,
        },
        wsm: payload.clone(),
    }
}

struct Figures {
    frames: u64,
    deliveries: u64,
    considered: u64,
    elapsed: Duration,
}

fn drain(m: &mut Medium, now: Instant) -> u64 {
    let mut n = 0;
    while let Some(d) = m.poll_delivery(now) {
        std::hint::black_box(&d);
        n += 1;
    }
    n
}

fn dense(receivers: u32, frames: u32) -> Figures {
    let origin = GeoPos::new(40.0, -83.0);
    let mut m = Medium::new(&LinkConfig::default(), 1, Instant::ZERO, origin).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    m.add_node(NodeId(0), origin).unwrap();
    for id in 1..=receivers {
        let r = rng.gen_range(0.0..900.0);
        let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        m.add_node(NodeId(id), origin.offset(r * a.cos(), r * a.sin(), 0.0))
            .unwrap();
    }
    let payload = Bytes::from(vec![0x5A; 200]);
    let start = WallInstant::now();
    let mut deliveries = 0;
    for i in 0..frames {
        let t = Instant::from_millis(u64::from(i) * 100);
        m.transmit(t, &frame(0, i, t, origin, &payload));
        deliveries += drain(&mut m, t);
    }
    deliveries += drain(&mut m, Instant(u64::MAX));
    Figures {
        frames: u64::from(frames),
        deliveries,
        considered: m.stats().considered,
        elapsed: start.elapsed(),
    }
}

fn sparse(nodes: u32, frames: u32) -> Figures {
    let origin = GeoPos::new(40.0, -83.0);
    let mut m = Medium::new(&LinkConfig::default(), 1, Instant::ZERO, origin).unwrap();
    let spacing = 100_000.0 / f64::from(nodes);
    let positions: Vec<GeoPos> = (0..nodes)
        .map(|i| origin.offset(f64::from(i) * spacing, 0.0, 0.0))
        .collect();
    for (i, p) in positions.iter().enumerate() {
        m.add_node(NodeId(i as u32), *p).unwrap();
    }
    let payload = Bytes::from(vec![0x5A; 200]);
    let start = WallInstant::now();
    let mut deliveries = 0;
    for i in 0..frames {
        let sender = i % nodes;
        let t = Instant::from_micros(u64::from(i) * 100);
        m.transmit(
            t,
            &frame(sender, i, t, positions[sender as usize], &payload),
        );
        deliveries += drain(&mut m, t);
    }
    deliveries += drain(&mut m, Instant(u64::MAX));
    Figures {
        frames: u64::from(frames),
        deliveries,
        considered: m.stats().considered,
        elapsed: start.elapsed(),
    }
}

/// `model = "channel"`: `nodes` nodes within 800 m, each sending a 100-octet
/// WSM at 10 Hz from a random phase, for `millis` of scenario time. Returns
/// the figures and the wall time per scenario second.
fn channel(nodes: u32, millis: u64) -> (Figures, f64) {
    let origin = GeoPos::new(40.0, -83.0);
    let cfg = LinkConfig {
        model: v2x_radio::config::LinkModel::Channel,
        ..LinkConfig::default()
    };
    let mut m = Medium::new(&cfg, 1, Instant::ZERO, origin).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut sends = Vec::new();
    let mut positions = Vec::new();
    for id in 0..nodes {
        let r = 800.0 * rng.gen::<f64>().sqrt();
        let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let p = origin.offset(r * a.cos(), r * a.sin(), 0.0);
        m.add_node(NodeId(id), p).unwrap();
        positions.push(p);
        let phase = rng.gen_range(0..100_000u64);
        let mut t = phase;
        while t < millis * 1000 {
            sends.push((t + rng.gen_range(0..5_000), id));
            t += 100_000;
        }
    }
    sends.sort_unstable();
    let payload = Bytes::from(vec![0x5A; 100]);
    let start = WallInstant::now();
    let mut deliveries = 0;
    for (i, &(t, id)) in sends.iter().enumerate() {
        let t = Instant::from_micros(t);
        while let Some(next) = m.poll_timeout() {
            if next > t {
                break;
            }
            deliveries += drain(&mut m, next);
        }
        m.transmit(t, &frame(id, i as u32, t, positions[id as usize], &payload));
    }
    while let Some(next) = m.poll_timeout() {
        deliveries += drain(&mut m, next);
    }
    let elapsed = start.elapsed();
    let per_second = elapsed.as_secs_f64() / (millis as f64 / 1e3);
    (
        Figures {
            frames: sends.len() as u64,
            deliveries,
            considered: m.stats().considered,
            elapsed,
        },
        per_second,
    )
}

fn row(name: &str, f: &Figures) {
    let secs = f.elapsed.as_secs_f64();
    println!(
        "| {name} | {} | {:.0} | {:.0} | {:.1} |",
        f.frames,
        f.frames as f64 / secs,
        f.deliveries as f64 / secs,
        f.considered as f64 / f.frames as f64
    );
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs a smoke pass.
    let quick = !std::env::args().any(|a| a == "--bench");
    let scale = if quick { 100 } else { 1 };
    println!("| case | frames | frames/s | deliveries/s | receivers considered per frame |");
    println!("|---|---:|---:|---:|---:|");
    row("dense, 1 receiver", &dense(1, 200_000 / scale));
    row("dense, 10 receivers", &dense(10, 100_000 / scale));
    row("dense, 1000 receivers", &dense(1000, 2_000 / scale));
    row(
        "sparse, 1000 nodes over 100 km",
        &sparse(1000, 100_000 / scale),
    );
    // The shared channel: every node senses and is interfered with by every
    // other (all within the cut-off), so the work grows with the square of
    // the nodes.
    for nodes in [100, 300] {
        let (f, per_s) = channel(nodes, 10_000 / scale as u64);
        row(&format!("channel, {nodes} nodes at 10 Hz"), &f);
        println!("|   wall time per scenario second | {per_s:.3} s | | | |");
    }
}
