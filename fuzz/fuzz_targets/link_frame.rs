//! The link-frame view: after `new_checked` no accessor panics, and the
//! parsed header re-emits to the same fields; the WSM it carries parses to
//! a message or a typed drop reason (`wsm::parse_wsm`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use v2x_radio::frame::{LinkFrame, LinkFrameRepr, HEADER_LEN};
use v2x_node::wsm;

fuzz_target!(|data: &[u8]| {
    if let Ok(frame) = LinkFrame::new_checked(data) {
        let meta = frame.meta();
        assert!(frame.header_len() >= HEADER_LEN);
        assert!(frame.header_len() + frame.payload().len() == data.len());
        let mut out = Vec::new();
        LinkFrameRepr { meta }.emit(frame.payload(), &mut out);
        let again = LinkFrame::new_checked(&out[..]).expect("a re-emitted frame parses");
        let m2 = again.meta();
        assert_eq!(
            (m2.sender, m2.seq, m2.tx_time, m2.channel),
            (meta.sender, meta.seq, meta.tx_time, meta.channel)
        );
        assert_eq!(m2.position, meta.position);
        assert_eq!(m2.tx_power_dbm, meta.tx_power_dbm);
        assert_eq!(again.payload(), frame.payload());
        match wsm::parse_wsm(frame.payload()) {
            Ok(r) => assert!(!r.security.name().is_empty()),
            Err(reason) => assert!(!reason.name().is_empty()),
        }
    }
});
