//! The UDP multicast transport on real sockets. Every test re-executes this
//! binary inside a private network namespace (`unshare -rn`, `lo` up) and
//! runs there; outside, it only spawns that child and checks it passed. It
//! fails, with the reason, where the namespace cannot be made.

#[path = "common/netns.rs"]
mod netns;

use std::future::Future;
use std::net::UdpSocket as StdUdpSocket;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::sync::watch;
use v2x_radio::config::{LinkConfig, LinkModel};
use v2x_io::transport::{unix_now, Counters, Delivered, TransportConfig, UdpTransport};
use v2x_node::{GeoPos, NodeId, TxMeta};
use v2x_radio::{LinkFrameRepr, RadioModel};

/// Runs `body` on a tokio runtime inside a private network namespace.
fn in_netns<F: Future<Output = ()>>(name: &str, body: impl FnOnce() -> F) {
    if netns::inside() {
        netns::assert_private();
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap()
            .block_on(body());
    } else {
        assert!(
            netns::reexec(&["--exact", name, "--nocapture", "--test-threads=1"]),
            "{name} failed inside its private network namespace (its output is above)"
        );
    }
}

fn here() -> GeoPos {
    GeoPos::new(40.0, -83.0)
}

/// A `[link]` with `model`; unit-disk reaches every node here (they share
/// one position), so only the latency and loss matter.
fn link(model: LinkModel, latency_ms: f64, loss: f64) -> LinkConfig {
    LinkConfig {
        model,
        latency_ms,
        jitter_ms: 0.0,
        loss,
        ..LinkConfig::default()
    }
}

fn node(id: u32, config: &LinkConfig) -> (UdpTransport, watch::Sender<GeoPos>) {
    let (pos_tx, pos_rx) = watch::channel(here());
    let model = RadioModel::new(config, 42, NodeId(id), unix_now()).unwrap();
    let transport = UdpTransport::spawn(&TransportConfig::default(), model, pos_rx)
        .expect("joining the group on 127.0.0.1");
    (transport, pos_tx)
}

fn meta(sender: u32, seq: u32) -> TxMeta {
    TxMeta {
        sender: NodeId(sender),
        seq,
        tx_time: unix_now(),
        position: here(),
        tx_power_dbm: 20.0,
        channel: 172,
    }
}

async fn recv(t: &mut UdpTransport) -> Delivered {
    tokio::time::timeout(Duration::from_secs(5), t.recv())
        .await
        .expect("a delivery within 5 s")
        .expect("transport still running")
}

/// Waits (at most 10 s) until `cond` holds for the counters of `t`.
async fn wait_for(t: &UdpTransport, what: &str, cond: impl Fn(&Counters) -> bool) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    while !cond(&t.counters()) {
        assert!(
            tokio::time::Instant::now() < deadline,
            "timed out waiting for {what}: {}",
            t.counters()
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[test]
fn frames_reach_every_other_node_and_not_the_sender() {
    in_netns(
        "frames_reach_every_other_node_and_not_the_sender",
        || async {
            let cfg = link(LinkModel::UnitDisk, 0.0, 0.0);
            let (mut a, _pa) = node(1, &cfg);
            let (mut b, _pb) = node(2, &cfg);
            let (mut c, _pc) = node(3, &cfg);
            let mut sent = Vec::new();
            for seq in 0..20 {
                let m = meta(1, seq);
                let wsm = format!("wsm number {seq}").into_bytes();
                a.send(&m, &wsm).await.unwrap();
                sent.push((m, wsm));
            }
            // SO_REUSEPORT: both sockets on the same port get every frame.
            for rx in [&mut b, &mut c] {
                for (m, wsm) in &sent {
                    let d = recv(rx).await;
                    assert_eq!(&d.info.meta(), m);
                    assert_eq!(&d.wsm[..], &wsm[..]);
                    assert_eq!(d.info.at, m.tx_time, "no latency configured");
                    assert!(d.received_at >= m.tx_time);
                }
            }
            wait_for(&a, "A's own frames to come back", |c| c.rx.own == 20).await;
            assert!(a.try_recv().is_none(), "A delivered its own frame");
            let (a, b, c) = (a.close().await, b.close().await, c.close().await);
            println!("A: {a}\nB: {b}\nC: {c}");
            assert_eq!((a.sent, a.rx.own, a.rx.delivered), (20, 20, 0));
            for rx in [&b, &c] {
                assert_eq!((rx.rx.received, rx.rx.delivered), (20, 20), "{rx}");
                assert_eq!((rx.rx.own, rx.rx.dropped_total()), (0, 0), "{rx}");
            }
        },
    );
}

#[test]
fn delivery_waits_for_tx_time_plus_latency() {
    in_netns("delivery_waits_for_tx_time_plus_latency", || async {
        let cfg = link(LinkModel::UnitDisk, 50.0, 0.0);
        let (mut a, _pa) = node(1, &cfg);
        let (mut b, _pb) = node(2, &cfg);
        let sender = tokio::spawn(async move {
            for seq in 0..20 {
                a.send(&meta(1, seq), b"x").await.unwrap();
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            a
        });
        let latency = Duration::from_millis(50);
        let mut worst = Duration::ZERO;
        for seq in 0..20 {
            let d = recv(&mut b).await;
            let now = unix_now();
            assert_eq!(d.info.seq, seq);
            assert_eq!(d.info.at, d.info.tx_time + latency);
            assert!(
                now >= d.info.tx_time + latency,
                "delivered {:?} before tx_time + 50 ms",
                d.info.at.saturating_since(now)
            );
            let error = now.saturating_since(d.info.at);
            assert!(error < Duration::from_millis(30), "{error:?} late");
            worst = worst.max(error);
            assert!(d.received_at < d.info.at, "arrived in time, so it was held");
        }
        println!("worst delivery error {worst:?}");
        let c = sender.await.unwrap().close().await;
        assert_eq!(c.sent, 20);
        assert_eq!(b.close().await.rx.late, 0);
    });
}

#[test]
fn independent_loss_is_binomial() {
    in_netns("independent_loss_is_binomial", || async {
        const N: u32 = 400;
        let cfg = link(LinkModel::UnitDisk, 0.0, 0.5);
        let (mut a, _pa) = node(1, &cfg);
        let (mut b, _pb) = node(2, &cfg);
        for seq in 0..N {
            a.send(&meta(1, seq), b"lossy").await.unwrap();
            if seq % 20 == 19 {
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
        }
        wait_for(&b, "every frame at B", |c| c.rx.received == u64::from(N)).await;
        let mut taken = 0u64;
        while b.try_recv().is_some() {
            taken += 1;
        }
        let c = b.close().await;
        println!("B: {c}");
        assert_eq!(c.rx.delivered, taken);
        assert_eq!(c.rx.delivered + c.rx.dropped("random_loss"), u64::from(N));
        // Binomial(400, 0.5): mean 200, sd 10; 5 sd either side.
        assert!(
            (150..=250).contains(&c.rx.delivered),
            "{} delivered of {N} at loss 0.5",
            c.rx.delivered
        );
        a.close().await;
    });
}

#[test]
fn malformed_datagrams_are_counted_and_good_frames_still_delivered() {
    in_netns(
        "malformed_datagrams_are_counted_and_good_frames_still_delivered",
        || async {
            let cfg = link(LinkModel::UnitDisk, 0.0, 0.0);
            let (mut a, _pa) = node(1, &cfg);
            let (mut b, _pb) = node(2, &cfg);
            // A plain socket on 127.0.0.1: Linux sends multicast out of the
            // interface that owns the bound source address.
            let plain = StdUdpSocket::bind("127.0.0.1:0").unwrap();
            let group = TransportConfig::default();
            let to = (group.group, group.port);
            let mut good = Vec::new();
            LinkFrameRepr { meta: meta(9, 0) }.emit(b"from a plain socket", &mut good);
            let mut random = vec![0u8; 100];
            ChaCha8Rng::seed_from_u64(3).fill(&mut random[..]);
            random[0] = 0; // never "V2XL"
            let mut version = good.clone();
            version[4] = 2;
            let bad: [&[u8]; 5] = [&random, b"GET / HTTP/1.1", &version, &[], &good[..20]];
            for (seq, datagram) in bad.iter().enumerate() {
                plain.send_to(datagram, to).unwrap();
                a.send(&meta(1, seq as u32), b"good").await.unwrap();
            }
            // Last sent, last due (delivery is in delivery-time order).
            good.clear();
            LinkFrameRepr { meta: meta(9, 0) }.emit(b"from a plain socket", &mut good);
            plain.send_to(&good, to).unwrap();
            for seq in 0..5 {
                let d = recv(&mut b).await;
                assert_eq!((d.info.sender, d.info.seq), (NodeId(1), seq));
            }
            let d = recv(&mut b).await;
            assert_eq!(d.info.sender, NodeId(9));
            assert_eq!(&d.wsm[..], b"from a plain socket");
            let c = b.close().await;
            println!("B: {c}");
            assert_eq!(c.rx.received, 11);
            assert_eq!(c.rx.delivered, 6);
            assert_eq!(c.rx.dropped("link_bad_magic"), 2);
            assert_eq!(c.rx.dropped("link_version"), 1);
            assert_eq!(c.rx.dropped("link_truncated"), 2);
            assert_eq!(c.rx.dropped_total(), 5);
            a.close().await;
        },
    );
}

#[test]
fn the_receivers_current_position_decides_range() {
    in_netns("the_receivers_current_position_decides_range", || async {
        let cfg = LinkConfig {
            range_m: 100.0,
            ..link(LinkModel::UnitDisk, 0.0, 0.0)
        };
        let (mut a, _pa) = node(1, &cfg);
        let (mut b, pb) = node(2, &cfg);
        pb.send_replace(here().offset(500.0, 0.0, 0.0));
        a.send(&meta(1, 0), b"far").await.unwrap();
        wait_for(&b, "the first frame", |c| c.rx.received == 1).await;
        pb.send_replace(here().offset(50.0, 0.0, 0.0));
        a.send(&meta(1, 1), b"near").await.unwrap();
        assert_eq!(recv(&mut b).await.info.seq, 1);
        let c = b.close().await;
        assert_eq!(c.rx.dropped("out_of_range"), 1, "{c}");
        assert_eq!(c.rx.delivered, 1, "{c}");
        a.close().await;
    });
}

#[test]
fn close_counts_frames_still_pending() {
    in_netns("close_counts_frames_still_pending", || async {
        let cfg = link(LinkModel::UnitDisk, 10_000.0, 0.0);
        let (mut a, _pa) = node(1, &cfg);
        let (b, _pb) = node(2, &cfg);
        for seq in 0..5 {
            a.send(&meta(1, seq), b"slow").await.unwrap();
        }
        wait_for(&b, "five frames held", |c| c.rx.received == 5).await;
        let c = b.close().await;
        assert_eq!(c.rx.dropped("shutdown_pending"), 5, "{c}");
        assert_eq!(c.rx.delivered, 0, "{c}");
        assert_eq!(a.close().await.sent, 5);
    });
}

#[test]
fn frames_are_held_to_their_delivery_time_never_early() {
    in_netns(
        "frames_are_held_to_their_delivery_time_never_early",
        || async {
            let cfg = link(LinkModel::UnitDisk, 5.0, 0.0);
            let (mut a, _pa) = node(1, &cfg);
            let (mut b, _pb) = node(2, &cfg);
            let n = 200;
            let sender = tokio::spawn(async move {
                for seq in 0..n {
                    a.send(&meta(1, seq), b"on time").await.unwrap();
                    tokio::time::sleep(Duration::from_micros(700)).await;
                }
                a
            });
            for seq in 0..n {
                let d = recv(&mut b).await;
                let taken = unix_now();
                assert_eq!(d.info.seq, seq, "in order");
                assert_eq!(d.info.at, d.info.tx_time + Duration::from_millis(5));
                assert!(
                    taken >= d.info.at,
                    "frame {seq} handed over {} µs before its delivery time",
                    d.info.at.micros() - taken.micros()
                );
                // The kernel's receive timestamp, well before the 5 ms. It is
                // mapped onto the emulation clock through the datagram's age
                // (kernel wall clock against a fresh reading of it), which can
                // put it a few µs before the sender's stamp: a clean-clone CI
                // run saw 6 µs. 100 µs of slack, far below the 5 ms.
                assert!(
                    d.received_at + Duration::from_micros(100) >= d.info.tx_time
                        && d.received_at < d.info.at,
                    "frame {seq}: tx {} rx {} at {}",
                    d.info.tx_time.micros(),
                    d.received_at.micros(),
                    d.info.at.micros()
                );
            }
            let c = b.close().await;
            assert_eq!(c.rx.delivered, u64::from(n), "{c}");
            assert_eq!(c.rx.late, 0, "{c}");
            assert_eq!(c.rx.socket_overflow, 0, "{c}");
            sender.await.unwrap().close().await;
        },
    );
}

/// `model = "channel"` over UDP: frames that overlap on air collide at a
/// receiver, frames apart do not, and a sender that hears the medium busy
/// defers its frame until after it, stamping its start on air.
#[test]
fn channel_model_collides_overlapping_frames_and_defers_a_sender_that_hears_one() {
    in_netns(
        "channel_model_collides_overlapping_frames_and_defers_a_sender_that_hears_one",
        || async {
            // 3 Mb/s: a 1000-octet WSM is 2,816 µs on air; every node at one
            // place (-27.9 dBm from each other), fading off.
            let cfg = LinkConfig {
                model: LinkModel::Channel,
                latency_ms: 3.0,
                jitter_ms: 0.0,
                fading: false,
                data_rate_mbps: 3.0,
                ..LinkConfig::default()
            };
            let air = v2x_radio::dot11p::airtime_us(1000, 3.0).unwrap();
            assert_eq!(air, 2_816);
            let (mut a, _pa) = node(1, &cfg);
            let (mut r, _pr) = node(3, &cfg);
            let plain = StdUdpSocket::bind("127.0.0.1:0").unwrap();
            let group = TransportConfig::default();
            let to = (group.group, group.port);
            let wsm = vec![0x5a; 1000];
            let long = vec![0xa5; 8000];
            let long_air = v2x_radio::dot11p::airtime_us(8000, 3.0).unwrap();
            let frame_of = |sender: u32, seq: u32, tx_time: v2x_node::Instant, wsm: &[u8]| {
                let mut f = Vec::new();
                LinkFrameRepr {
                    meta: TxMeta {
                        tx_time,
                        ..meta(sender, seq)
                    },
                }
                .emit(wsm, &mut f);
                f
            };
            let frame = |sender: u32, seq: u32, tx_time: v2x_node::Instant| {
                let mut f = Vec::new();
                LinkFrameRepr {
                    meta: TxMeta {
                        tx_time,
                        ..meta(sender, seq)
                    },
                }
                .emit(&wsm, &mut f);
                f
            };
            // Two frames 100 µs apart (hidden from each other: sent from a
            // plain socket, no channel access): both lost at R, and at A.
            let t0 = unix_now();
            plain.send_to(&frame(10, 0, t0), to).unwrap();
            plain
                .send_to(&frame(11, 0, t0 + Duration::from_micros(100)), to)
                .unwrap();
            // Two 10 ms apart: both received.
            let t1 = t0 + Duration::from_millis(10);
            plain.send_to(&frame(10, 1, t1), to).unwrap();
            plain
                .send_to(&frame(11, 1, t1 + Duration::from_millis(10)), to)
                .unwrap();
            let d = recv(&mut r).await;
            assert_eq!((d.info.sender, d.info.seq), (NodeId(10), 1));
            // Received at the end of its airtime plus the latency.
            assert_eq!(
                d.info.at,
                t1 + Duration::from_micros(air) + Duration::from_millis(3)
            );
            let d = recv(&mut r).await;
            assert_eq!((d.info.sender, d.info.seq), (NodeId(11), 1));
            // A frame on air when A hands one over: A waits for its end,
            // AIFS (58 µs at AC_VO) and 0-3 slots of 13 µs. 12's is 8000
            // octets (21 ms on air) stamped 5 ms ahead, so that A hands its
            // frame over during it however slowly this thread is scheduled.
            let t2 = unix_now() + Duration::from_millis(5);
            plain.send_to(&frame_of(12, 0, t2, &long), to).unwrap();
            std::thread::sleep(Duration::from_millis(6));
            let give_up = std::time::Instant::now() + Duration::from_millis(12);
            while a.counters().rx.received < 5 && std::time::Instant::now() < give_up {
                std::thread::sleep(Duration::from_micros(200));
            }
            assert_eq!(a.counters().rx.received, 5, "A heard frame 12");
            let handed = unix_now();
            assert!(
                handed < t2 + Duration::from_micros(long_air),
                "A's frame handed over after 12's airtime (21 ms) had ended"
            );
            a.send(&meta(1, 7), &wsm).await.unwrap();
            let d12 = recv(&mut r).await;
            assert_eq!(d12.info.sender, NodeId(12));
            let da = recv(&mut r).await;
            assert_eq!((da.info.sender, da.info.seq), (NodeId(1), 7));
            let end12 = t2 + Duration::from_micros(long_air);
            let start = da.info.tx_time;
            assert!(
                start >= end12 + Duration::from_micros(58)
                    && start <= end12 + Duration::from_micros(58 + 3 * 13),
                "A went on air at {start:?}, 12's frame ended at {end12:?}"
            );
            let ca = a.close().await;
            let cr = r.close().await;
            println!("A: {ca}\nR: {cr}");
            assert_eq!(cr.rx.dropped("collision"), 2);
            assert_eq!(cr.rx.delivered, 4);
            let access = ca.access.expect("channel access counters");
            assert_eq!(access.frames, 1);
            assert!(access.delay_us_max >= 58, "{access:?}");
            // A heard the first pair collide too, and its own frame is not
            // counted as received.
            assert_eq!(ca.rx.dropped("collision"), 2);
            assert_eq!(ca.rx.own, 1);
        },
    );
}

/// `model = "channel"` over UDP: a node hands frames over without waiting
/// for the medium; they wait in its access queue (at most `MAC_QUEUE`, the
/// rest dropped and counted) and go on air in order, each after the end of
/// the one before, AIFS and a backoff.
#[test]
fn channel_access_queues_frames_in_order_and_counts_a_full_queue() {
    in_netns(
        "channel_access_queues_frames_in_order_and_counts_a_full_queue",
        || async {
            let cfg = LinkConfig {
                model: LinkModel::Channel,
                latency_ms: 2.0,
                jitter_ms: 0.0,
                fading: false,
                ..LinkConfig::default()
            };
            let handed = v2x_io::transport::MAC_QUEUE as u32 + 5;
            let (mut a, _pa) = node(1, &cfg);
            let (mut r, _pr) = node(3, &cfg);
            let wsm = vec![0x5a; 100];
            let air = v2x_radio::dot11p::airtime_us(wsm.len(), cfg.data_rate_mbps).unwrap();
            // Handed over back to back, with no await between them that
            // waits: the access task takes one or two off the queue
            // meanwhile at most.
            for seq in 0..handed {
                a.send(&meta(1, seq), &wsm).await.unwrap();
            }
            let ca = a.close().await;
            let access = ca.access.expect("channel access counters");
            println!("A: {ca}, {access:?}");
            assert_eq!(access.frames + access.queue_full, u64::from(handed));
            assert!((3..=5).contains(&access.queue_full), "{access:?}");
            assert_eq!(ca.sent, access.frames);
            let mut starts = Vec::new();
            for _ in 0..access.frames {
                let d = recv(&mut r).await;
                assert_eq!(d.info.sender, NodeId(1));
                starts.push((d.info.seq, d.info.tx_time));
            }
            // In the order handed over (the dropped ones the last), none
            // overlapping: each at least its airtime and AIFS (58 µs at
            // AC_VO) after the one before (more when this process took
            // longer than that to send it).
            let mut gaps = Vec::new();
            for (k, w) in starts.windows(2).enumerate() {
                assert_eq!(w[0].0, k as u32);
                assert_eq!(w[1].0, k as u32 + 1);
                let gap = w[1].1.saturating_since(w[0].1).as_micros() as u64;
                assert!(
                    gap >= air + 58,
                    "frame {} started {gap} µs after the one before ({air} µs on air)",
                    k + 1
                );
                gaps.push(gap);
            }
            gaps.sort_unstable();
            println!(
                "gaps between starts: min {} µs, median {} µs, max {} µs",
                gaps[0],
                gaps[gaps.len() / 2],
                gaps[gaps.len() - 1]
            );
            let cr = r.close().await;
            assert_eq!(cr.rx.dropped("collision"), 0, "R: {cr}");
        },
    );
}
