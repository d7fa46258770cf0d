//! `flood`: a hostile transmitter for robustness tests (tests/hostile.rs).
//! Joins the emulation's multicast group, learns real frames from the other
//! nodes, and sends to the group as fast as it can, for `--duration-s` wall
//! seconds, a round-robin of hostile datagrams:
//!
//! | kind            | what                                                          |
//! |-----------------|---------------------------------------------------------------|
//! | `random`        | random bytes, 0..1500 octets                                  |
//! | `truncated`     | a learnt valid frame cut short                                |
//! | `bitflip`       | a learnt valid frame with 1..8 bits flipped                   |
//! | `bad_magic`     | a learnt frame with its magic changed                         |
//! | `bad_version`   | a learnt frame with link version 2..255                       |
//! | `unknown_id`    | a valid link frame + WSM + 1609.2 around an unknown messageId |
//! | `boq_behind_foq`| a fresh QueueWarning with back and front swapped              |
//! | `over_speed`    | a fresh QueueWarning with a queue at 60 m/s                   |
//! | `far_away`      | a fresh QueueWarning with every position 100 km north         |
//! | `replay`        | a learnt frame sent again unchanged, seconds later            |
//! | `altered`       | the latest frame heard, 1..8 bits of its MessageFrame flipped |
//! |                 | (its 1609.2 signature left as it was), sent at once as 9003   |
//! | `replay_live`   | the latest frame heard, unchanged, sent at once as 9004       |
//! | `empty`         | a datagram of 0 octets                                        |
//! | `max_size`      | a datagram of 65,507 octets (a link header and garbage)       |
//! | `distinct_ids`  | a bare 40-octet link header under a new sender id each time   |
//! | `made_up_cert`  | a learnt SPDU carrying a certificate, that certificate's and  |
//! |                 | the SPDU's signature `s` random, generationTime now: a chain  |
//! |                 | verification each before refusal (not in the default mix)     |
//! | `bad_signature` | a learnt digest-signed SPDU, its signature `s` random,        |
//! |                 | generationTime now: a signature verification each (not in the |
//! |                 | default mix)                                                  |
//!
//! `--kinds a,b,...` sends only those kinds; `--rate N` at most N datagrams a
//! second (default: as fast as the socket takes them).
//! With `--target rsu` the implausible kinds are replaced by garbage BSMs
//! (learnt BSMs with random Part I values and ids). It only ever sends to
//! `--group:--port` (default the loopback multicast group of the transport),
//! and refuses a non-multicast group; run it inside a private network
//! namespace as the tests do. Prints one `kind=count` line per kind at the
//! end.
//!
//! ```text
//! cargo run -p v2x-io --example flood -- --duration-s 5 --start-at UNIX_MS --time-scale 10
//! ```

use std::collections::{BTreeMap, VecDeque};
use std::net::Ipv4Addr;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use v2x_codec::domain::time;
use v2x_codec::ieee1609dot2;
use v2x_codec::wsmp::WsmRepr;
use v2x_codec::Message;
use v2x_io::transport::{Clock, GroupSocket, TransportConfig};
use v2x_node::wsm;
use v2x_node::{Instant, NodeId, TxMeta};
use v2x_radio::frame::{LinkFrame, LinkFrameRepr, MAX_DATAGRAM};

/// Frames learnt from the group, kept at most.
const POOL: usize = 64;
/// Sender ids of the flood's own made-up frames start here.
const FLOOD_ID: u32 = 9000;

#[derive(Debug)]
struct Args {
    group: Ipv4Addr,
    port: u16,
    iface: Ipv4Addr,
    duration: Duration,
    clock: Clock,
    seed: u64,
    rsu_target: bool,
    kinds: Vec<&'static str>,
    rate: Option<f64>,
}

fn parse_args() -> Result<Args, String> {
    let defaults = TransportConfig::default();
    let mut a = Args {
        group: defaults.group,
        port: defaults.port,
        iface: defaults.iface,
        duration: Duration::from_secs(5),
        clock: Clock::new(v2x_io::transport::unix_now(), 1.0),
        seed: 1,
        rsu_target: false,
        kinds: KINDS[..DEFAULT_KINDS].to_vec(),
        rate: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let bad = |e: &dyn std::fmt::Display| format!("{flag}: {e}");
        match flag.as_str() {
            "--group" => a.group = value()?.parse().map_err(|e| bad(&e))?,
            "--port" => a.port = value()?.parse().map_err(|e| bad(&e))?,
            "--iface" => a.iface = value()?.parse().map_err(|e| bad(&e))?,
            "--duration-s" => {
                a.duration = Duration::from_secs_f64(value()?.parse().map_err(|e| bad(&e))?)
            }
            "--start-at" => {
                a.clock.start = Instant::from_millis(value()?.parse().map_err(|e| bad(&e))?)
            }
            "--time-scale" => a.clock.scale = value()?.parse().map_err(|e| bad(&e))?,
            "--seed" => a.seed = value()?.parse().map_err(|e| bad(&e))?,
            "--rate" => {
                let r: f64 = value()?.parse().map_err(|e| bad(&e))?;
                if !(r.is_finite() && r > 0.0) {
                    return Err(format!("--rate must be a positive number, not {r}"));
                }
                a.rate = Some(r);
            }
            "--kinds" => {
                let list = value()?;
                a.kinds = list
                    .split(',')
                    .map(|k| {
                        KINDS
                            .iter()
                            .find(|known| **known == k)
                            .copied()
                            .ok_or_else(|| format!("unknown kind {k}"))
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--target" => match value()?.as_str() {
                "obu" => a.rsu_target = false,
                "rsu" => a.rsu_target = true,
                other => return Err(format!("--target obu|rsu, not {other}")),
            },
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(a)
}

/// What the flood has learnt from the group.
#[derive(Debug, Default)]
struct Learnt {
    frames: VecDeque<Vec<u8>>,
    queue_warnings: VecDeque<(TxMeta, Message)>,
    bsms: VecDeque<(TxMeta, Message)>,
    old: VecDeque<Vec<u8>>,
    /// The latest signed WSM heard carrying its signer's certificate, and
    /// the latest naming it by digest, each with its generationTime.
    with_certificate: Option<(Vec<u8>, u64)>,
    with_digest: Option<(Vec<u8>, u64)>,
}

impl Learnt {
    fn learn(&mut self, datagram: &[u8]) {
        let Ok(link) = v2x_radio::LinkFrame::new_checked(datagram) else {
            return;
        };
        let meta = link.meta();
        let Ok(r) = wsm::parse_wsm(link.payload()) else {
            return;
        };
        if meta.sender.0 >= FLOOD_ID {
            return;
        }
        push(&mut self.frames, datagram.to_vec());
        if self.old.len() < POOL {
            // The first frames heard are replayed for the whole run.
            self.old.push_back(datagram.to_vec());
        }
        if let Ok(unwrapped) = ieee1609dot2::unwrap_wsm(link.payload()) {
            if let Ok(spdu) = v2x_security::parse_signed(unwrapped.dot2) {
                let time = spdu.header.generation_time.as_ref().map_or(0, |t| t.0);
                let held = (link.payload().to_vec(), time);
                match spdu.signer {
                    v2x_security::SignerRef::Certificate { .. } => {
                        self.with_certificate = Some(held)
                    }
                    v2x_security::SignerRef::Digest(_) => self.with_digest = Some(held),
                }
            }
        }
        match r.message {
            m @ Message::QueueWarning(_) => push(&mut self.queue_warnings, (meta, m)),
            m @ Message::BasicSafetyMessage(_) => push(&mut self.bsms, (meta, m)),
            Message::SpeedHarmonization(_) | Message::TravelerInformation(_) => {}
        }
    }
}

fn push<T>(q: &mut VecDeque<T>, v: T) {
    if q.len() >= POOL {
        q.pop_front();
    }
    q.push_back(v);
}

fn pick<'a, T>(rng: &mut ChaCha8Rng, q: &'a VecDeque<T>) -> Option<&'a T> {
    (!q.is_empty()).then(|| &q[rng.gen_range(0..q.len())])
}

/// A link frame around `frame` (a UPER MessageFrame) from `sender`, sent now.
fn wrap(meta: &TxMeta, frame: &[u8]) -> Vec<u8> {
    let mut wsm = Vec::new();
    ieee1609dot2::wrap_wsm(frame, &WsmRepr::new(0x20, 0), &mut wsm).expect("small frame");
    let mut out = Vec::new();
    LinkFrameRepr { meta: *meta }.emit(&wsm, &mut out);
    out
}

fn fresh_meta(meta: &TxMeta, sender: u32, seq: u32, now: Instant) -> TxMeta {
    TxMeta {
        sender: NodeId(sender),
        seq,
        tx_time: now,
        ..*meta
    }
}

/// A learnt QueueWarning made implausible as `kind` says, stamped now.
fn implausible(kind: &str, message: &Message, now: Instant, msg_cnt: u8) -> Option<Message> {
    let Message::QueueWarning(q) = message else {
        return None;
    };
    let mut q = q.clone();
    let now_ms = (now.micros() / 1000) as i64;
    q.header.time_of_year_s = time::time_of_year_s(now_ms);
    q.header.msg_cnt = msg_cnt % 128;
    q.header.id = FLOOD_ID.into();
    for queue in &mut q.queues {
        match kind {
            "boq_behind_foq" => {
                std::mem::swap(&mut queue.back, &mut queue.front);
                // Keep it implausible even for a zero-length queue.
                queue.back.lon_deg += 0.01;
            }
            "over_speed" => queue.speed_mps = 60.0,
            _ => {
                queue.back.lat_deg += 0.9;
                queue.front.lat_deg += 0.9;
            }
        }
    }
    if kind == "far_away" {
        q.header.sender_position.lat_deg += 0.9;
    }
    Some(Message::QueueWarning(q))
}

/// A learnt BSM with random Part I values (still within the wire ranges).
fn garbage_bsm(rng: &mut ChaCha8Rng, message: &Message) -> Option<Message> {
    let Message::BasicSafetyMessage(b) = message else {
        return None;
    };
    let mut b = b.clone();
    b.msg_cnt = rng.gen_range(0..128);
    b.id = rng.gen::<u32>().into();
    b.speed_mps = Some(rng.gen_range(0.0..163.0));
    b.lat_deg = Some(rng.gen_range(-89.0..89.0));
    b.lon_deg = Some(rng.gen_range(-179.0..179.0));
    b.heading_deg = Some(rng.gen_range(0.0..359.0));
    Some(Message::BasicSafetyMessage(b))
}

/// The default mix: the kinds before the verification-flood ones.
const DEFAULT_KINDS: usize = 15;

const KINDS: [&str; 17] = [
    "random",
    "truncated",
    "bitflip",
    "bad_magic",
    "bad_version",
    "unknown_id",
    "boq_behind_foq",
    "over_speed",
    "far_away",
    "replay",
    "empty",
    "max_size",
    "distinct_ids",
    "altered",
    "replay_live",
    "made_up_cert",
    "bad_signature",
];

/// Sender ids of `distinct_ids` start here (above every other id used).
const DISTINCT_BASE: u32 = 20_000;

struct Flood {
    rng: ChaCha8Rng,
    learnt: Learnt,
    seq: u32,
    rsu_target: bool,
    max_size: Vec<u8>,
}

impl Flood {
    /// The next datagram of `kind`, or `None` when nothing learnt fits yet.
    fn make(&mut self, kind: &str, now: Instant) -> Option<Vec<u8>> {
        self.seq = self.seq.wrapping_add(1);
        let rng = &mut self.rng;
        match kind {
            "random" => {
                let len = rng.gen_range(0..1500);
                let mut v = vec![0u8; len];
                rng.fill(&mut v[..]);
                Some(v)
            }
            "truncated" => {
                let f = pick(rng, &self.learnt.frames)?;
                Some(f[..rng.gen_range(0..f.len())].to_vec())
            }
            "bitflip" => {
                let mut f = pick(rng, &self.learnt.frames)?.clone();
                for _ in 0..rng.gen_range(1..=8) {
                    let bit = rng.gen_range(0..f.len() * 8);
                    f[bit / 8] ^= 0x80 >> (bit % 8);
                }
                Some(f)
            }
            "bad_magic" => {
                let mut f = pick(rng, &self.learnt.frames)?.clone();
                f[rng.gen_range(0..4)] ^= rng.gen_range(1..=255);
                Some(f)
            }
            "bad_version" => {
                let mut f = pick(rng, &self.learnt.frames)?.clone();
                f[4] = rng.gen_range(2..=255);
                Some(f)
            }
            "unknown_id" => {
                let f = pick(rng, &self.learnt.frames)?;
                let meta = LinkFrame::new_checked(&f[..]).ok()?.meta();
                let id: u16 = loop {
                    let id = rng.gen_range(0..32768);
                    if ![20, 248, 249].contains(&id) {
                        break id;
                    }
                };
                let mut frame = id.to_be_bytes().to_vec();
                let len = rng.gen_range(0..100);
                frame.push(len as u8);
                frame.extend((0..len).map(|_| rng.gen::<u8>()));
                Some(wrap(
                    &fresh_meta(&meta, FLOOD_ID + 1, self.seq, now),
                    &frame,
                ))
            }
            "boq_behind_foq" | "over_speed" | "far_away" if self.rsu_target => {
                let (meta, m) = pick(rng, &self.learnt.bsms)?;
                let meta = *meta;
                let m = garbage_bsm(rng, m)?;
                let frame = v2x_codec::encode(&m).ok()?;
                let sender = FLOOD_ID + 2 + rng.gen_range(0..1000);
                Some(wrap(&fresh_meta(&meta, sender, self.seq, now), &frame))
            }
            "boq_behind_foq" | "over_speed" | "far_away" => {
                let (meta, m) = pick(rng, &self.learnt.queue_warnings)?;
                let m = implausible(kind, m, now, self.seq as u8)?;
                let frame = v2x_codec::encode(&m).ok()?;
                Some(wrap(&fresh_meta(meta, FLOOD_ID, self.seq, now), &frame))
            }
            "replay" => pick(rng, &self.learnt.old).cloned(),
            "altered" | "replay_live" => {
                let f = self.learnt.frames.back()?;
                let link = LinkFrame::new_checked(&f[..]).ok()?;
                let mut w = link.payload().to_vec();
                let sender = if kind == "altered" {
                    // Flip bits of the MessageFrame only: what a forger who
                    // wants the content believed changes.
                    let unwrapped = ieee1609dot2::unwrap_wsm(link.payload()).ok()?;
                    let frame = unwrapped.content.payload();
                    let start = frame.as_ptr() as usize - link.payload().as_ptr() as usize;
                    for _ in 0..rng.gen_range(1..=8) {
                        let bit = rng.gen_range(0..frame.len() * 8);
                        w[start + bit / 8] ^= 0x80 >> (bit % 8);
                    }
                    FLOOD_ID + 3
                } else {
                    FLOOD_ID + 4
                };
                let mut out = Vec::new();
                LinkFrameRepr {
                    meta: fresh_meta(&link.meta(), sender, self.seq, now),
                }
                .emit(&w, &mut out);
                Some(out)
            }
            "distinct_ids" => {
                let f = pick(rng, &self.learnt.frames)?;
                let meta = LinkFrame::new_checked(&f[..]).ok()?.meta();
                let sender = DISTINCT_BASE.wrapping_add(self.seq);
                let mut out = Vec::with_capacity(40);
                LinkFrameRepr {
                    meta: fresh_meta(&meta, sender, self.seq, now),
                }
                .emit(&[], &mut out);
                Some(out)
            }
            "made_up_cert" | "bad_signature" => {
                let made_up = kind == "made_up_cert";
                let held = if made_up {
                    &self.learnt.with_certificate
                } else {
                    &self.learnt.with_digest
                };
                let (wsm, time) = held.as_ref()?;
                let mut w = wsm.clone();
                let at = w.windows(8).position(|x| x == time.to_be_bytes())?;
                let t64 = v2x_node::security::time64(now);
                w[at..at + 8].copy_from_slice(&t64.to_be_bytes());
                let n = w.len();
                rng.fill(&mut w[n - 32..]);
                if made_up {
                    // The certificate's own signature s: its last 32 octets.
                    let unwrapped = ieee1609dot2::unwrap_wsm(&w).ok()?;
                    let spdu = v2x_security::parse_signed(unwrapped.dot2).ok()?;
                    let v2x_security::SignerRef::Certificate { bytes, .. } = spdu.signer else {
                        return None;
                    };
                    let end = bytes.as_ptr() as usize - w.as_ptr() as usize + bytes.len();
                    rng.fill(&mut w[end - 32..end]);
                }
                let f = self.learnt.frames.back()?;
                let meta = LinkFrame::new_checked(&f[..]).ok()?.meta();
                let sender = if made_up { FLOOD_ID + 5 } else { FLOOD_ID + 6 };
                let mut out = Vec::new();
                LinkFrameRepr {
                    meta: fresh_meta(&meta, sender, self.seq, now),
                }
                .emit(&w, &mut out);
                Some(out)
            }
            "empty" => Some(Vec::new()),
            _ => Some(self.max_size.clone()),
        }
    }
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("flood: {e}");
            std::process::exit(2);
        }
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    let counts = runtime.block_on(run(&args));
    match counts {
        Ok(counts) => {
            let total: u64 = counts.values().sum();
            for (k, v) in &counts {
                println!("{k}={v}");
            }
            println!("total={total}");
            println!(
                "rate_per_s={:.0}",
                total as f64 / args.duration.as_secs_f64()
            );
        }
        Err(e) => {
            eprintln!("flood: {e}");
            std::process::exit(1);
        }
    }
}

async fn run(args: &Args) -> std::io::Result<BTreeMap<&'static str, u64>> {
    let config = TransportConfig {
        group: args.group,
        port: args.port,
        iface: args.iface,
        ..TransportConfig::default()
    };
    let socket = GroupSocket::bind(&config)?;
    let dest = socket.dest();
    // A valid link header (so it reaches the WSMP parser) and garbage.
    let mut max_size = Vec::with_capacity(MAX_DATAGRAM);
    LinkFrameRepr {
        meta: TxMeta {
            sender: NodeId(FLOOD_ID + 3),
            seq: 0,
            tx_time: args.clock.now(),
            position: v2x_node::GeoPos::new(40.0, -83.0),
            tx_power_dbm: 20.0,
            channel: 172,
        },
    }
    .emit(&[0x03, 0x00, 0x20, 0xBF, 0xFF], &mut max_size);
    max_size.resize(MAX_DATAGRAM, 0xA5);
    let mut flood = Flood {
        rng: ChaCha8Rng::seed_from_u64(args.seed),
        learnt: Learnt::default(),
        seq: 0,
        rsu_target: args.rsu_target,
        max_size,
    };
    let mut buf = vec![0u8; 65_536];
    let mut counts: BTreeMap<&'static str, u64> = KINDS.iter().map(|k| (*k, 0)).collect();
    let begin = tokio::time::Instant::now();
    let end = begin + args.duration;
    let mut i = 0usize;
    let mut sent = 0u64;
    while tokio::time::Instant::now() < end {
        if let Some(rate) = args.rate {
            let due = begin + Duration::from_secs_f64(sent as f64 / rate);
            if due > tokio::time::Instant::now() {
                tokio::time::sleep_until(due).await;
            }
        }
        // Learn from what the group carries (our own frames included, which
        // `learn` ignores by sender id).
        for _ in 0..8 {
            match socket.socket().try_recv_from(&mut buf) {
                Ok((n, _)) => flood.learnt.learn(&buf[..n]),
                Err(_) => break,
            }
        }
        let kind = args.kinds[i % args.kinds.len()];
        i += 1;
        let now = args.clock.now();
        let Some(datagram) = flood.make(kind, now) else {
            if flood.learnt.frames.is_empty() {
                // Nothing learnt yet: wait for the first real frame.
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
            continue;
        };
        // As fast as the socket takes them.
        if socket.socket().send_to(&datagram, dest).await.is_ok() {
            *counts.entry(kind).or_default() += 1;
            sent += 1;
        }
    }
    Ok(counts)
}
