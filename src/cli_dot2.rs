//! IEEE 1609.2 in the CLI's output: times as ISO-8601 UTC.

use serde_json::{json, Value};
use v2x_security::time::{EPOCH_UNIX_S, LEAP_SECONDS_SINCE_2004, SECOND_US};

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
