//! Property tests on the stable toolchain: the same properties the cargo-fuzz
//! targets in `fuzz/` check (`uper_decode`, `uper_roundtrip`, `wsmp_dot2`),
//! driven by proptest. Valid values come from the seeded generators of
//! `tests/common` (proptest picks the seed, so a failure names a seed that
//! reproduces it); hostile ones are arbitrary bytes and mutations (bit flips,
//! truncations, splices) of valid encodings. Regression inputs found by the
//! fuzzers are replayed from `tests/data/` by `fuzz_regressions_replay`.

mod common;

use std::path::PathBuf;

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use v2x_codec::frame::{
    decode_frame, decode_message_frame, decode_value, encode_frame, encode_value, ID_BSM,
    ID_QUEUE_WARNING, ID_SPEED_HARMONIZATION,
};
use v2x_codec::ieee1609dot2::{self, Dot2Content};
use v2x_codec::wsmp::{Wsm, WsmRepr, WsmpOptions};
use v2x_codec::{DecodeError, Message, WireMessage};

const IDS: [u16; 3] = [ID_BSM, ID_QUEUE_WARNING, ID_SPEED_HARMONIZATION];

fn wire_message(seed: u64) -> WireMessage {
    common::random_wire_message(&mut ChaCha8Rng::seed_from_u64(seed))
}

/// The fuzz targets' decode properties on one input: no panic, typed
/// errors, and whatever decodes re-encodes to bytes that decode to the same
/// value (at the frame, the message and the domain level).
fn check_decode_properties(data: &[u8]) -> Result<(), TestCaseError> {
    let _ = decode_message_frame(data);
    match decode_frame(data) {
        Ok(wire) => {
            let bytes = encode_frame(&wire).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let again = decode_frame(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(&again, &wire);
            prop_assert_eq!(encode_frame(&again).unwrap(), bytes);
            if let Ok(message) = Message::from_wire(&wire) {
                prop_assert_eq!(message.to_wire().unwrap(), wire, "wire -> domain -> wire");
            }
        }
        Err(e) => prop_assert!(!e.kind().is_empty() && !e.to_string().is_empty()),
    }
    for id in IDS {
        if let Ok(wire) = decode_value(id, data) {
            let value = encode_value(&wire).unwrap();
            prop_assert_eq!(decode_value(id, &value).unwrap(), wire);
        }
    }
    Ok(())
}

/// The `wsmp_dot2` target's properties on one input.
fn check_framing_properties(data: &[u8]) -> Result<(), TestCaseError> {
    if let Ok(wsm) = Wsm::new_checked(data) {
        prop_assert_eq!(wsm.header_len() + wsm.payload().len(), data.len());
        let mut out = Vec::new();
        wsm.repr().emit(wsm.payload(), &mut out).unwrap();
        let again = Wsm::new_checked(&out[..]).unwrap();
        prop_assert_eq!(again.psid(), wsm.psid());
        prop_assert_eq!(again.repr().options, wsm.repr().options);
        prop_assert_eq!(again.payload(), wsm.payload());
    }
    if let Ok(Dot2Content::Unsecured(frame)) = ieee1609dot2::parse(data) {
        let mut out = Vec::new();
        ieee1609dot2::emit_unsecured(frame, &mut out);
        prop_assert_eq!(ieee1609dot2::unsecured_len(frame.len()), out.len());
        prop_assert_eq!(
            ieee1609dot2::parse(&out).unwrap(),
            Dot2Content::Unsecured(frame)
        );
    }
    if let Ok(u) = ieee1609dot2::unwrap_wsm(data) {
        check_decode_properties(u.content.payload())?;
    }
    Ok(())
}

/// A mutation of `bytes`: flip bits, cut, splice random octets in.
fn mutate(bytes: &[u8], ops: &[(u8, u16, u8)]) -> Vec<u8> {
    let mut v = bytes.to_vec();
    for &(op, at, byte) in ops {
        if v.is_empty() {
            v.push(byte);
            continue;
        }
        let i = usize::from(at) % v.len();
        match op % 4 {
            0 => v[i] ^= 1 << (byte % 8),
            1 => v.truncate(i),
            2 => v.insert(i, byte),
            _ => v[i] = byte,
        }
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_decode_or_fail_typed(data in proptest::collection::vec(any::<u8>(), 0..600)) {
        check_decode_properties(&data)?;
        check_framing_properties(&data)?;
    }

    #[test]
    fn generated_messages_round_trip_exactly(seed in any::<u64>()) {
        let wire = wire_message(seed);
        let bytes = encode_frame(&wire).unwrap();
        prop_assert_eq!(decode_frame(&bytes).unwrap(), wire.clone());
        let value = encode_value(&wire).unwrap();
        prop_assert_eq!(decode_value(wire.message_id(), &value).unwrap(), wire);
        check_decode_properties(&bytes)?;
    }

    #[test]
    fn every_strict_prefix_is_an_error(seed in any::<u64>()) {
        let bytes = encode_frame(&wire_message(seed)).unwrap();
        prop_assert_eq!(decode_frame(&[]), Err(DecodeError::Empty));
        for len in 1..bytes.len() {
            prop_assert!(decode_frame(&bytes[..len]).is_err(), "prefix {}/{}", len, bytes.len());
        }
    }

    #[test]
    fn mutated_messages_decode_or_fail_typed(
        seed in any::<u64>(),
        ops in proptest::collection::vec((any::<u8>(), any::<u16>(), any::<u8>()), 1..6),
    ) {
        let bytes = encode_frame(&wire_message(seed)).unwrap();
        check_decode_properties(&mutate(&bytes, &ops))?;
    }

    #[test]
    fn wrapped_frames_unwrap_to_themselves(
        seed in any::<u64>(),
        psid in 0u32..=v2x_codec::wsmp::PSID_MAX,
        channel in proptest::option::of(any::<u8>()),
        data_rate in proptest::option::of(any::<u8>()),
        tx_power_dbm in proptest::option::of(any::<i8>()),
    ) {
        let frame = encode_frame(&wire_message(seed)).unwrap();
        let header = WsmRepr {
            options: WsmpOptions { channel, data_rate, tx_power_dbm },
            ..WsmRepr::new(psid, 0)
        };
        let mut out = Vec::new();
        let wrapped = ieee1609dot2::wrap_wsm(&frame, &header, &mut out);
        if ieee1609dot2::unsecured_len(frame.len()) > v2x_codec::wsmp::LENGTH_MAX {
            prop_assert!(wrapped.is_err(), "a WSM longer than 1609.3 allows must not be emitted");
            return Ok(());
        }
        wrapped.unwrap();
        let u = ieee1609dot2::unwrap_wsm(&out).unwrap();
        prop_assert_eq!(u.wsmp.psid, psid);
        prop_assert_eq!(u.wsmp.options, header.options);
        prop_assert_eq!(u.content, Dot2Content::Unsecured(&frame[..]));
        let dot2_len = ieee1609dot2::unsecured_len(frame.len());
        prop_assert_eq!(WsmRepr { payload_len: dot2_len, ..header }.header_len() + dot2_len, out.len());
        check_framing_properties(&out)?;
    }

    #[test]
    fn mutated_wsms_parse_or_fail_typed(
        seed in any::<u64>(),
        ops in proptest::collection::vec((any::<u8>(), any::<u16>(), any::<u8>()), 1..6),
    ) {
        let frame = encode_frame(&wire_message(seed)).unwrap();
        let mut out = Vec::new();
        if ieee1609dot2::wrap_wsm(&frame, &WsmRepr::new(0x20, 0), &mut out).is_ok() {
            check_framing_properties(&mutate(&out, &ops))?;
        }
    }

    #[test]
    fn length_fields_never_allocate_what_they_claim(
        first in 0x80u8..=0xBF, second in any::<u8>(), tail in proptest::collection::vec(any::<u8>(), 0..8),
    ) {
        // A WSM whose length field claims up to 16 K of data that is not
        // there, and 1609.2 OER lengths up to 4 GB: typed truncations.
        let mut wsm = vec![0x03, 0x00, 0x20, first, second];
        wsm.extend_from_slice(&tail);
        let claimed = usize::from(first & 0x3F) << 8 | usize::from(second);
        if claimed != tail.len() {
            prop_assert!(Wsm::new_checked(&wsm[..]).is_err());
        }
        let mut dot2 = vec![0x03, 0x80, 0x84, 0xFF, first, second, 0xFF];
        dot2.extend_from_slice(&tail);
        prop_assert!(ieee1609dot2::parse(&dot2).is_err());
        // A MessageFrame claiming a long value.
        let mut mf = vec![0x00, 0x14, first, second];
        mf.extend_from_slice(&tail);
        check_decode_properties(&mf)?;
    }
}

/// Every input in `tests/data/fuzz/` (crashes and slow inputs the fuzzers
/// found, fixed since; one file each, named by target) still holds every
/// property.
#[test]
fn fuzz_regressions_replay() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/fuzz");
    let mut replayed = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            continue;
        }
        let data = std::fs::read(&path).unwrap();
        check_decode_properties(&data).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        check_framing_properties(&data).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        replayed += 1;
    }
    assert!(replayed > 0, "no regression inputs in {}", dir.display());
}
