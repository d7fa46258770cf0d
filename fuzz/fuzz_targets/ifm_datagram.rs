//! The RSU's Immediate Forward input on quick.toml (unsecured): any
//! datagram, from an allowed source or not, is forwarded once or refused
//! under a named reason; `received == forwarded + refused` always, the
//! parser never panics, and the source table stays bounded. The first
//! octet picks the source (loopback, or an address outside the default
//! allow-list), the rest is the datagram.
#![no_main]

use std::net::{IpAddr, Ipv4Addr};
use std::sync::{Mutex, OnceLock};

use libfuzzer_sys::fuzz_target;
use rsu_emulator::ifm;
use rsu_emulator::SenderNode;
use v2x_node::{Instant, Node};
use v2x_scenario::Scenario;

fn node() -> &'static Mutex<(SenderNode, u64)> {
    static NODE: OnceLock<Mutex<(SenderNode, u64)>> = OnceLock::new();
    NODE.get_or_init(|| {
        let scenario = Scenario::from_toml_str(
            include_str!("../../scenarios/quick.toml"),
            &["security.mode=unsecured".into()],
        )
        .unwrap();
        let epoch = Instant::from_millis(1_700_000_000_000);
        let node = SenderNode::rsu(&scenario, 0, epoch, scenario.run.psid).unwrap();
        Mutex::new((node, 1_700_000_000_000))
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&pick, datagram)) = data.split_first() else {
        return;
    };
    // The parser alone: a refusal names a field it mentions.
    if let Err(e) = ifm::parse_ifm(datagram) {
        if let Some(field) = e.field() {
            assert!(e.to_string().contains(field.key()), "{e}");
        }
    }
    let mut guard = node().lock().unwrap_or_else(|e| e.into_inner());
    let (node, ms) = &mut *guard;
    // Time moves 10 ms a datagram: the rate limits refill and bite.
    *ms += 10;
    let now = Instant::from_millis(*ms);
    let from = if pick & 0x80 == 0 {
        IpAddr::V4(Ipv4Addr::LOCALHOST)
    } else {
        IpAddr::V4(Ipv4Addr::new(10, pick, 0, 1))
    };
    let before = node.stats().ifm;
    let result = node.handle_ifm(now, from, datagram);
    let mut sent = 0;
    while node.poll_transmit(now).is_some() {
        sent += 1;
    }
    let after = node.stats().ifm;
    assert_eq!(after.received, before.received + 1);
    assert_eq!(after.received, after.forwarded + after.refused.total());
    assert_eq!(sent, u64::from(result.is_ok()));
    if from != IpAddr::V4(Ipv4Addr::LOCALHOST) {
        assert!(result.is_err(), "only loopback is allowed by default");
    }
});
