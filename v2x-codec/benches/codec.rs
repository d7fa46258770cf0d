//! Decode and encode throughput on the real BSM vectors and on a
//! QueueWarning: `cargo bench -p v2x-codec --bench codec`. Reports time per
//! batch; divide by the batch size (printed) for ns per frame.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use v2x_codec::domain::{Position, Queue, QueueWarning, ReportHeader, SenderKind};
use v2x_codec::{decode_frame, encode_frame_into, Message, WireMessage};

fn vectors() -> Vec<Vec<u8>> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/vectors/bsm_hex.txt");
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| hex::decode(l.trim()).unwrap())
        .collect()
}

fn queue_warning() -> Message {
    let queue = |id: u8, back_lon: f64| Queue {
        queue_id: id,
        back: Position::new(40.0, back_lon),
        front: Position::new(40.0, back_lon + 0.006),
        speed_mps: 5.0,
        growth_mps: Some(0.4),
        confidence_pct: Some(90),
    };
    Message::QueueWarning(QueueWarning {
        header: ReportHeader {
            msg_cnt: 42,
            id: 0x0A0B_0C0D.into(),
            time_of_year_s: 29_000_000.5,
            sender_kind: SenderKind::Rsu,
            sender_position: Position::new(40.0, -82.94),
            validity_s: 5,
        },
        queues: vec![queue(1, -82.939), queue(2, -82.9)],
    })
}

fn bench(c: &mut Criterion) {
    let frames = vectors();
    let wires: Vec<WireMessage> = frames.iter().map(|f| decode_frame(f).unwrap()).collect();
    let bytes: u64 = frames.iter().map(|f| f.len() as u64).sum();

    let mut group = c.benchmark_group("bsm_vectors");
    group.throughput(Throughput::Elements(frames.len() as u64));
    group.bench_function("decode", |b| {
        b.iter(|| {
            for f in &frames {
                black_box(decode_frame(black_box(f)).unwrap());
            }
        })
    });
    let mut out = Vec::with_capacity(256);
    group.bench_function("encode", |b| {
        b.iter(|| {
            for w in &wires {
                encode_frame_into(black_box(w), &mut out).unwrap();
                black_box(&out);
            }
        })
    });
    group.bench_function("decode_to_domain", |b| {
        b.iter(|| {
            for f in &frames {
                black_box(v2x_codec::decode(black_box(f)).unwrap());
            }
        })
    });
    group.finish();
    eprintln!(
        "bsm_vectors: {} frames, {} bytes per batch",
        frames.len(),
        bytes
    );

    let qw = queue_warning();
    let qw_wire = qw.to_wire().unwrap();
    let qw_bytes = v2x_codec::encode_frame(&qw_wire).unwrap();
    let mut group = c.benchmark_group("queue_warning");
    group.throughput(Throughput::Elements(1));
    group.bench_function("decode", |b| {
        b.iter(|| black_box(decode_frame(black_box(&qw_bytes)).unwrap()))
    });
    group.bench_function("encode", |b| {
        b.iter(|| {
            encode_frame_into(black_box(&qw_wire), &mut out).unwrap();
            black_box(&out);
        })
    });
    group.bench_function("encode_from_domain", |b| {
        b.iter(|| black_box(v2x_codec::encode(black_box(&qw)).unwrap()))
    });
    group.finish();
    eprintln!("queue_warning: {} bytes", qw_bytes.len());
}

criterion_group!(benches, bench);
criterion_main!(benches);
