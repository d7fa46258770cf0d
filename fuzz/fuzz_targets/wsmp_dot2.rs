//! WSMP (1609.3) and IEEE 1609.2 parsing: the checked WSM view, the
//! Ieee1609Dot2Data parser and the two together; whatever parses re-emits
//! to a buffer that parses to the same thing.
#![no_main]

use libfuzzer_sys::fuzz_target;
use v2x_codec::ieee1609dot2::{self, Dot2Content};
use v2x_codec::wsmp::Wsm;

fuzz_target!(|data: &[u8]| {
    if let Ok(wsm) = Wsm::new_checked(data) {
        let repr = *wsm.repr();
        assert!(wsm.header_len() + wsm.payload().len() == data.len());
        let mut out = Vec::new();
        repr.emit(wsm.payload(), &mut out)
            .expect("a parsed WSM re-emits");
        let again = Wsm::new_checked(&out[..]).expect("a re-emitted WSM parses");
        assert_eq!(again.psid(), repr.psid);
        assert_eq!(again.repr().options, repr.options);
        assert_eq!(again.payload(), wsm.payload());
    }
    if let Ok(content) = ieee1609dot2::parse(data) {
        if let Dot2Content::Unsecured(frame) = content {
            let mut out = Vec::new();
            ieee1609dot2::emit_unsecured(frame, &mut out);
            assert_eq!(ieee1609dot2::unsecured_len(frame.len()), out.len());
            assert_eq!(
                ieee1609dot2::parse(&out).unwrap(),
                Dot2Content::Unsecured(frame)
            );
        }
    }
    if let Ok(u) = ieee1609dot2::unwrap_wsm(data) {
        let _ = v2x_codec::decode_frame(u.content.payload());
    }
});
