//! Shared by the obu-agent integration tests: quick.toml, and an RSU's
//! QueueWarning through the real codec.
#![allow(dead_code)] // each test file uses its own subset

use std::path::Path;

use v2x_codec::domain::{time, Position, Queue, QueueWarning, ReportHeader, SenderKind};
use v2x_codec::Message;
use v2x_node::{wsm, GeoPos, Instant, NodeId, Transmit, TxMeta};
use v2x_scenario::Scenario;

/// scenarios/quick.toml.
pub fn scenario() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
    Scenario::load(&path, &[]).unwrap()
}

/// A transmission from node `sender` saying the BOQ is at `back_m`.
pub fn warning(sc: &Scenario, sender: u32, msg_cnt: u8, now: Instant, back_m: f64) -> Transmit {
    let pos = |d: f64| {
        let p = sc.road.position_at(d);
        Position::new(p.lat, p.lon)
    };
    let message = Message::QueueWarning(QueueWarning {
        header: ReportHeader {
            msg_cnt,
            id: sender.into(),
            time_of_year_s: time::time_of_year_s((now.micros() / 1000) as i64),
            sender_kind: SenderKind::Rsu,
            sender_position: pos(700.0),
            validity_s: 2,
        },
        queues: vec![Queue {
            queue_id: 1,
            back: pos(back_m),
            front: pos(800.0),
            speed_mps: 5.0,
            growth_mps: Some(0.0),
            confidence_pct: None,
        }],
    });
    let p = sc.road.position_at(700.0);
    let meta = TxMeta {
        sender: NodeId(sender),
        seq: u32::from(msg_cnt),
        tx_time: now,
        position: GeoPos::new(p.lat, p.lon),
        tx_power_dbm: 20.0,
        channel: 172,
    };
    let wsm = wsm::build_wsm(&meta, 0x20, &message).unwrap();
    Transmit { meta, wsm }
}
