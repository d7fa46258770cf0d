//! What `v2x decode` reports about a signed IEEE 1609.2 SPDU: its signer,
//! PSID and generation time, and, with `--trust DIR`, whether it verifies
//! against that PKI folder.

use std::path::Path;

use serde_json::{json, Map, Value};
use v2x_security::time::{EPOCH_UNIX_S, LEAP_SECONDS_SINCE_2004, SECOND_US};
use v2x_security::{parse_signed, SignerRef, Verifier, VerifierConfig};

/// ISO-8601 UTC (`2019-11-21T13:27:54.447061Z`, whole seconds without a
/// fraction) of a 1609.2 Time64 (TAI µs since 2004). TAI to UTC takes the
/// 5 leap seconds up to 2017: times before 2017 read up to 5 s late.
pub fn iso_utc(time64_us: u64) -> String {
    let unix_us =
        (time64_us + EPOCH_UNIX_S * SECOND_US).saturating_sub(LEAP_SECONDS_SINCE_2004 * SECOND_US);
    let (secs, micros) = (unix_us / SECOND_US, unix_us % SECOND_US);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days);
    let (hh, mm, ss) = (rem / 3_600, rem / 60 % 60, rem % 60);
    if micros == 0 {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}Z")
    } else {
        format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}.{micros:06}Z")
    }
}

/// The Gregorian date of a day count since 1970-01-01 (H. Hinnant's
/// `civil_from_days`).
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + u64::from(m <= 2);
    (y, m, d)
}

/// `{"time64_us": N, "utc": "..."}`.
pub fn time64_json(time64_us: u64) -> Value {
    json!({"time64_us": time64_us, "utc": iso_utc(time64_us)})
}

/// A verifier from the PKI folder `dir` (`v2x decode --trust`): its root
/// as the trust anchor, its authorization CA, and every end-entity
/// certificate in it, so that digest signers resolve. No replay memory:
/// decoding the same capture twice is not a replay.
pub fn trust_verifier(dir: &Path) -> anyhow::Result<Verifier> {
    let certificates = v2x_sim::pki_files::load_certificates(dir)?;
    let config = VerifierConfig {
        replay_capacity: 0,
        ..VerifierConfig::default()
    };
    Ok(certificates.verifier(config)?)
}

/// How `v2x decode` treats signed SPDUs: report them, and verify them when
/// given a verifier.
#[derive(Debug, Default)]
pub struct Dot2Options {
    /// Verifies every signed SPDU when present (`--trust`).
    pub verifier: Option<Verifier>,
    /// The receiver's time, Time64 µs (`--at-unix-ms`); each SPDU's own
    /// generationTime when absent, so a capture verifies whenever it is
    /// decoded.
    pub at_us: Option<u64>,
}

impl Dot2Options {
    /// The 1609.2 fields of the signed SPDU `spdu`: `signer` (`{"digest":
    /// hex}` or `{"certificate": HashedId8 hex}`), `psid`,
    /// `generation_time`; with a verifier `verified` and, when false,
    /// `verify_error` (the refusal's name) and `verify_detail`. An SPDU
    /// outside the profile the verifier reads gets `dot2_error` instead of
    /// the signer fields.
    pub fn signed_fields(&mut self, spdu: &[u8]) -> Map<String, Value> {
        let mut out = Map::new();
        let mut generation_time = None;
        match parse_signed(spdu) {
            Ok(parsed) => {
                let signer = match &parsed.signer {
                    SignerRef::Digest(id) => json!({"digest": hex::encode(id)}),
                    SignerRef::Certificate { bytes, .. } => {
                        json!({"certificate": hex::encode(v2x_security::hashed_id8(bytes))})
                    }
                };
                out.insert("signer".into(), signer);
                let psid = &parsed.header.psid.0;
                let psid =
                    u64::try_from(psid).map_or_else(|_| json!(psid.to_string()), |p| json!(p));
                out.insert("psid".into(), psid);
                generation_time = parsed.header.generation_time.as_ref().map(|t| t.0);
                out.insert(
                    "generation_time".into(),
                    generation_time.map_or(Value::Null, time64_json),
                );
            }
            Err(e) => {
                out.insert("dot2_error".into(), json!(e.to_string()));
            }
        }
        if let Some(verifier) = self.verifier.as_mut() {
            let now = self.at_us.or(generation_time).unwrap_or(0);
            match verifier.verify(spdu, now) {
                Ok(_) => {
                    out.insert("verified".into(), json!(true));
                }
                Err(e) => {
                    out.insert("verified".into(), json!(false));
                    out.insert("verify_error".into(), json!(e.name()));
                    out.insert("verify_detail".into(), json!(e.to_string()));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_utc_of_known_times() {
        // The vanetza CAM's generationTime (its README: 2019-11-21 13:27:54).
        assert_eq!(iso_utc(501_427_679_447_061), "2019-11-21T13:27:54.447061Z");
        // The emulated PKI's validity start, Time32 631152005.
        assert_eq!(iso_utc(631_152_005 * SECOND_US), "2024-01-01T00:00:00Z");
        assert_eq!(iso_utc(644_284_805 * SECOND_US), "2024-06-01T00:00:00Z");
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
