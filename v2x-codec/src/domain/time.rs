//! UTC calendar arithmetic for J2735 timestamps (MinuteOfTheYear + DSecond):
//! seconds since the start of the UTC year, from and to Unix time. Leap
//! seconds are ignored, as Unix time ignores them.

const MS_PER_DAY: i64 = 86_400_000;

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's
/// `days_from_civil`).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The year of a day count since 1970-01-01.
fn year_of_days(z: i64) -> i64 {
    let z = z + 719_468;
    let era = if z >= 0 { z } else { z - 146_096 } / 146_097;
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    yoe + era * 400 + i64::from(m <= 2)
}

/// Unix milliseconds of 00:00 UTC on 1 January of the year containing
/// `unix_ms`.
pub fn year_start_unix_ms(unix_ms: i64) -> i64 {
    let year = year_of_days(unix_ms.div_euclid(MS_PER_DAY));
    days_from_civil(year, 1, 1) * MS_PER_DAY
}

/// Seconds since the start of the UTC year (millisecond resolution), the
/// domain form of MinuteOfTheYear + DSecond.
pub fn time_of_year_s(unix_ms: i64) -> f64 {
    (unix_ms - year_start_unix_ms(unix_ms)) as f64 / 1000.0
}

/// The Unix milliseconds of a report's `time_of_year_s`, taken in the year
/// of `now_unix_ms`, or the year before when that would put it more than a
/// day in the future (a report generated just before New Year).
pub fn unix_ms_of(time_of_year_s: f64, now_unix_ms: i64) -> i64 {
    let offset = (time_of_year_s * 1000.0).round() as i64;
    let this_year = year_start_unix_ms(now_unix_ms) + offset;
    if this_year > now_unix_ms + MS_PER_DAY {
        year_start_unix_ms(year_start_unix_ms(now_unix_ms) - 1) + offset
    } else {
        this_year
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates() {
        // 2026-01-01T00:00:00Z and 2024-03-01T00:00:00Z (a leap year).
        assert_eq!(year_start_unix_ms(1_767_225_600_000), 1_767_225_600_000);
        assert_eq!(year_start_unix_ms(1_767_225_600_000 - 1), 1_735_689_600_000);
        assert_eq!(year_start_unix_ms(1_709_251_200_000), 1_704_067_200_000);
        // 2024-03-01 is day 60 of a leap year.
        assert_eq!(time_of_year_s(1_709_251_200_000), 60.0 * 86_400.0);
        assert_eq!(year_start_unix_ms(0), 0);
    }

    #[test]
    fn report_from_last_year() {
        let new_year = 1_767_225_600_000; // 2026-01-01
        let late_2025 = time_of_year_s(new_year - 500);
        assert_eq!(unix_ms_of(late_2025, new_year + 200), new_year - 500);
        assert_eq!(
            unix_ms_of(time_of_year_s(new_year + 100), new_year + 200),
            new_year + 100
        );
    }
}
