//! Delivery-time error of the UDP multicast transport on loopback: for each
//! send rate and configured latency, how much later than scheduled
//! (`tx_time + latency`) each frame reaches the application, p50/p99/max in
//! microseconds, at the application (a tokio task reading the transport's
//! deliveries). The floor is a plain UDP socket pair with the same deadline
//! timer, measured on its own thread: no link frame, model, channel or
//! hand-over.
//!
//! `cargo bench -p v2x-link --bench udp_latency` (about 75 s); `-- --json`
//! prints one JSON object per cell instead of the table (`rate`,
//! `latency_ms`, `path`: `transport` or `floor`, `sent`, `delivered`,
//! `p50_us`, `p99_us`, `max_us`, `min_us`). Without
//! `--bench` (as `cargo test --all-targets` runs it) one short combination
//! runs as a smoke test. Like the tests, it re-executes itself inside a
//! private network namespace (`unshare -rn`) and sends nothing outside it.
//! `UDP_LATENCY_DEBUG=1` also prints, per run, the frames more than 3 ms
//! late in send order (to tell a stall of the whole process from a trend).

#[path = "../tests/common/netns.rs"]
mod netns;

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::Instant as TokioInstant;
use v2x_radio::config::{LinkConfig, LinkModel};
use v2x_io::transport::delivery::{DeadlineTimer, DeliveryConfig};
use v2x_io::transport::{unix_now, Clock, Counters, TransportConfig, UdpTransport};
use v2x_node::{GeoPos, Instant, NodeId, TxMeta};
use v2x_radio::RadioModel;

const PAYLOAD: usize = 100;

#[derive(Debug)]
struct Stats {
    sent: usize,
    errors_us: Vec<i64>,
    counters: Option<Counters>,
}

impl Stats {
    /// The workspace's percentile of the (sorted) errors; 0 when none.
    fn pct(&self, p: f64) -> i64 {
        v2x_node::counts::percentile(&self.errors_us, p).unwrap_or(0)
    }
}

fn period(rate: u32) -> Duration {
    Duration::from_secs_f64(1.0 / f64::from(rate))
}

fn here() -> GeoPos {
    GeoPos::new(40.0, -83.0)
}

fn node(id: u32, latency_ms: f64) -> UdpTransport {
    let cfg = LinkConfig {
        model: LinkModel::UnitDisk, // every node at one position: always in range
        latency_ms,
        jitter_ms: 0.0,
        ..LinkConfig::default()
    };
    let model = RadioModel::new(&cfg, 1, NodeId(id), unix_now()).unwrap();
    let (_, position) = watch::channel(here());
    UdpTransport::spawn(&TransportConfig::default(), model, position).unwrap()
}

/// The transport: node 1 sends at `rate`, node 2 delivers.
async fn transport(rate: u32, latency: Duration, run: Duration) -> Stats {
    let n = (run.as_secs_f64() * f64::from(rate)).round() as u32;
    let mut a = node(1, latency.as_secs_f64() * 1000.0);
    let mut b = node(2, latency.as_secs_f64() * 1000.0);
    let sender = tokio::spawn(async move {
        let start = TokioInstant::now();
        let wsm = [0x5Au8; PAYLOAD];
        for seq in 0..n {
            tokio::time::sleep_until(start + period(rate) * seq).await;
            let meta = TxMeta {
                sender: NodeId(1),
                seq,
                tx_time: unix_now(),
                position: here(),
                tx_power_dbm: 20.0,
                channel: 172,
            };
            a.send(&meta, &wsm).await.unwrap();
        }
        a
    });
    let mut errors_us = Vec::with_capacity(n as usize);
    let give_up = TokioInstant::now() + run + latency + Duration::from_secs(2);
    while errors_us.len() < n as usize {
        match tokio::time::timeout_at(give_up, b.recv()).await {
            Ok(Some(d)) => errors_us.push(unix_now().micros() as i64 - d.info.at.micros() as i64),
            _ => break,
        }
    }
    let a = sender.await.unwrap();
    a.close().await;
    if std::env::var_os("UDP_LATENCY_DEBUG").is_some() {
        let big: Vec<(usize, i64)> = errors_us
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, e)| *e > 3000)
            .collect();
        eprintln!("late frames (index, us): {big:?}");
    }
    errors_us.sort_unstable();
    Stats {
        sent: n as usize,
        errors_us,
        counters: Some(b.close().await),
    }
}

/// The floor: a unicast socket pair on loopback, 8 octets of tx_time +
/// padding, a BinaryHeap and the same deadline timer as the transport's
/// delivery thread ([`DeadlineTimer`]), measured on that thread: no link
/// frame, model, channel or hand-over to tokio.
async fn floor(rate: u32, latency: Duration, run: Duration) -> Stats {
    let n = (run.as_secs_f64() * f64::from(rate)).round() as u32;
    let rx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_nonblocking(true).unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    tx.connect(rx.local_addr().unwrap()).await.unwrap();
    let give_up = std::time::Instant::now() + run + latency + Duration::from_secs(2);
    let receiver = std::thread::spawn(move || floor_receiver(rx, n, latency, give_up));
    let start = TokioInstant::now();
    let mut buf = [0u8; PAYLOAD + 40];
    for seq in 0..n {
        tokio::time::sleep_until(start + period(rate) * seq).await;
        buf[..8].copy_from_slice(&unix_now().micros().to_be_bytes());
        tx.send(&buf).await.unwrap();
    }
    let mut errors_us = tokio::task::spawn_blocking(move || receiver.join().unwrap())
        .await
        .unwrap();
    errors_us.sort_unstable();
    Stats {
        sent: n as usize,
        errors_us,
        counters: None,
    }
}

fn floor_receiver(
    rx: std::net::UdpSocket,
    n: u32,
    latency: Duration,
    give_up: std::time::Instant,
) -> Vec<i64> {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    use std::os::fd::AsFd;
    let clock = Clock::system();
    let mut timer = DeadlineTimer::new(DeliveryConfig::default()).unwrap();
    let mut heap: BinaryHeap<Reverse<u64>> = BinaryHeap::new();
    let mut errors_us = Vec::with_capacity(n as usize);
    let mut buf = [0u8; 2048];
    while errors_us.len() < n as usize && std::time::Instant::now() < give_up {
        let now = unix_now().micros();
        while let Some(&Reverse(at)) = heap.peek() {
            if at > now {
                break;
            }
            heap.pop();
            errors_us.push(unix_now().micros() as i64 - at as i64);
        }
        match heap.peek() {
            Some(&Reverse(at)) => timer.arm(clock.mono_at(Instant(at))).unwrap(),
            None => timer.disarm().unwrap(),
        }
        let mut fds = [
            PollFd::new(timer.as_fd(), PollFlags::POLLIN),
            PollFd::new(rx.as_fd(), PollFlags::POLLIN),
        ];
        poll(&mut fds, PollTimeout::from(100u16)).unwrap();
        let ready = |i: usize| {
            fds[i]
                .revents()
                .is_some_and(|r| r.contains(PollFlags::POLLIN))
        };
        if ready(0) {
            timer.fire();
            continue;
        }
        while let Ok(len) = rx.recv(&mut buf) {
            assert!(len >= 8);
            let tx_time = u64::from_be_bytes(buf[..8].try_into().unwrap());
            heap.push(Reverse(tx_time + latency.as_micros() as u64));
        }
    }
    errors_us
}

fn row(rate: u32, latency: Duration, path: &str, s: &Stats, json: bool) {
    if json {
        println!(
            "{}",
            serde_json::json!({
                "rate": rate,
                "latency_ms": latency.as_millis() as u64,
                "path": path,
                "sent": s.sent,
                "delivered": s.errors_us.len(),
                "p50_us": s.pct(50.0),
                "p99_us": s.pct(99.0),
                "max_us": s.errors_us.last().copied().unwrap_or(0),
                "min_us": s.errors_us.first().copied().unwrap_or(0),
            })
        );
        return;
    }
    println!(
        "| {rate} | {} | {path} | {}/{} | {} | {} | {} |",
        latency.as_millis(),
        s.errors_us.len(),
        s.sent,
        s.pct(50.0),
        s.pct(99.0),
        s.errors_us.last().copied().unwrap_or(0),
    );
}

async fn bench(full: bool, json: bool) {
    let combos: Vec<(u32, u64)> = if full {
        [0, 10, 100]
            .into_iter()
            .flat_map(|lat| [10, 1000, 10_000].map(move |rate| (rate, lat)))
            .collect()
    } else {
        vec![(1000, 10)]
    };
    let mut lines = Vec::new();
    if !json {
        println!(
            "| frames/s | latency (ms) | path | delivered/sent | p50 (µs) | p99 (µs) | max (µs) |"
        );
        println!("|---:|---:|---|---:|---:|---:|---:|");
    }
    for (rate, lat) in combos {
        let latency = Duration::from_millis(lat);
        // At least 50 frames and 3 s per combination (5 s at 10 frames/s).
        let run = if !full {
            Duration::from_millis(300)
        } else {
            Duration::from_secs(3).max(period(rate) * 50)
        };
        let t = transport(rate, latency, run).await;
        row(rate, latency, "transport", &t, json);
        let f = floor(rate, latency, run).await;
        row(rate, latency, "floor", &f, json);
        if let Some(c) = t.counters {
            lines.push(format!("{rate}/s {lat} ms: {c}"));
        }
        assert!(
            t.errors_us.first().is_none_or(|&e| e >= 0),
            "a frame was delivered before its scheduled time"
        );
    }
    // The counters go to stderr with --json, so stdout stays JSON lines.
    let print = |l: &str| {
        if json {
            eprintln!("{l}");
        } else {
            println!("{l}");
        }
    };
    print("\nreceiver counters:");
    for l in lines {
        print(&format!("  {l}"));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let full = args.iter().any(|a| a == "--bench");
    let json = args.iter().any(|a| a == "--json");
    if !netns::inside() {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert!(
            netns::reexec(&args),
            "the udp_latency bench failed inside its private network namespace"
        );
        return;
    }
    netns::assert_private();
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
        .block_on(bench(full, json));
}
