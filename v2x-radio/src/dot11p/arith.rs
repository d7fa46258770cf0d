//! The 802.11p channel's arithmetic: the decode range, EDCA, the SINR of a
//! frame against what overlapped it, the busy ratio's windows. Pure
//! functions and small accumulators (the layer's module docs: [`super`]).

use crate::config::{AccessCategory, LinkConfig};
use crate::ofdm::{SIFS_US, SLOT_US};

/// Length of a channel-busy-ratio window (SAE J2945/1 measures its channel
/// busy percentage over 100 ms).
pub const CBR_WINDOW_US: u64 = 100_000;

/// The SNR (dB) over the first symbols at which a receiver detects a
/// preamble and locks onto the frame, with `frame_capture = false`: ns-3's
/// `ThresholdPreambleDetectionModel` default (`Threshold` 4 dB).
pub const PREAMBLE_DETECT_SNR_DB: f64 = 4.0;

/// Where a lone frame stops being decodable on average: the distance at
/// which the mean log-distance power falls to the larger of
/// `sensitivity_dbm` and the noise floor plus the capture threshold (1014.8 m
/// with the defaults).
pub fn decode_range_m(config: &LinkConfig) -> f64 {
    let floor = config
        .sensitivity_dbm
        .max(config.noise_floor_dbm + config.capture_db());
    let budget_db = config.tx_power_dbm - config.reference_loss_db - floor;
    10f64
        .powf(budget_db / (10.0 * config.path_loss_exponent))
        .max(1.0)
}

/// The EDCA parameters of one access category.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edca {
    /// Arbitration inter-frame space number.
    pub aifsn: u64,
    /// CWmin: a backoff draws uniformly from `0..=cw_min` slots. Broadcasts
    /// are never acknowledged, so the window never grows to CWmax.
    pub cw_min: u32,
}

impl Edca {
    /// The `dot11OCBActivated` default EDCA parameter set (IEEE 802.11-2016
    /// Table 9-137, aCWmin 15; the same as ns-3's `OcbWifiMac`):
    /// AC_BK AIFSN 9 CWmin 15, AC_BE 6 / 15, AC_VI 3 / 7, AC_VO 2 / 3.
    pub fn ocb(ac: AccessCategory) -> Self {
        let (aifsn, cw_min) = match ac {
            AccessCategory::Bk => (9, 15),
            AccessCategory::Be => (6, 15),
            AccessCategory::Vi => (3, 7),
            AccessCategory::Vo => (2, 3),
        };
        Edca { aifsn, cw_min }
    }

    /// AIFS (µs): `SIFS + AIFSN x slot` (58 µs for AC_VO, 110 µs for AC_BE).
    pub fn aifs_us(&self) -> u64 {
        SIFS_US + self.aifsn * SLOT_US
    }
}

/// The lowest SINR (linear) of a frame of power `signal_mw` on air over
/// `[t0, t1)` (µs), against `noise_mw` and the `interferers` `(start, end,
/// mW)` (half-open intervals; those not overlapping are ignored): the
/// interference is piecewise constant, and the frame is judged by its worst
/// piece.
pub fn min_sinr(
    signal_mw: f64,
    noise_mw: f64,
    t0: u64,
    t1: u64,
    interferers: &[(u64, u64, f64)],
) -> f64 {
    if let [(s, e, p)] = interferers {
        // One interferer (the common case): no sweep.
        let worst = if *s < t1 && *e > t0 { *p } else { 0.0 };
        return signal_mw / (noise_mw + worst);
    }
    // (time, 0 = an interferer leaves, 1 = one arrives, mW): leaving first at
    // equal times, since the intervals are half-open.
    let mut edges: Vec<(u64, u8, f64)> = Vec::with_capacity(2 * interferers.len());
    for &(s, e, p) in interferers {
        if s < t1 && e > t0 {
            edges.push((s.max(t0), 1, p));
            edges.push((e.min(t1), 0, p));
        }
    }
    edges.sort_by_key(|a| (a.0, a.1));
    let (mut sum, mut worst) = (0.0f64, 0.0f64);
    for (_, kind, p) in edges {
        if kind == 1 {
            sum += p;
            worst = worst.max(sum);
        } else {
            sum -= p;
        }
    }
    signal_mw / (noise_mw + worst)
}

/// A node's busy time in consecutive [`CBR_WINDOW_US`] windows from an
/// epoch: busy intervals go in in time order, disjoint.
#[derive(Debug, Clone, Default)]
pub struct BusyWindows {
    epoch_us: u64,
    /// Index of the window being filled; every window before it is closed.
    current: u64,
    current_busy_us: u64,
    closed_busy_us: u64,
    max_busy_us: u64,
    /// Busy time of the last closed window.
    last_busy_us: u64,
}

impl BusyWindows {
    /// Windows starting at `epoch_us`.
    pub fn new(epoch_us: u64) -> Self {
        BusyWindows {
            epoch_us,
            ..BusyWindows::default()
        }
    }

    fn advance_to(&mut self, index: u64) {
        if index > self.current {
            self.closed_busy_us += self.current_busy_us;
            self.max_busy_us = self.max_busy_us.max(self.current_busy_us);
            // Windows skipped in between were idle.
            self.last_busy_us = if index == self.current + 1 {
                self.current_busy_us
            } else {
                0
            };
            self.current = index;
            self.current_busy_us = 0;
        }
    }

    /// Adds the busy interval `[from, to)` (µs).
    pub fn add_busy(&mut self, from: u64, to: u64) {
        let (mut a, b) = (from.max(self.epoch_us), to.max(self.epoch_us));
        while a < b {
            let index = (a - self.epoch_us) / CBR_WINDOW_US;
            let end = (self.epoch_us + (index + 1) * CBR_WINDOW_US).min(b);
            self.advance_to(index);
            self.current_busy_us += end - a;
            a = end;
        }
    }

    /// Closes every window that ended at or before `now_us`.
    pub fn close_until(&mut self, now_us: u64) {
        if now_us > self.epoch_us {
            self.advance_to((now_us - self.epoch_us) / CBR_WINDOW_US);
        }
    }

    /// The busy ratio of the last closed window (0 before any closed).
    pub fn last_ratio(&self) -> f64 {
        self.last_busy_us as f64 / CBR_WINDOW_US as f64
    }

    /// `(windows closed, their busy time in µs)`.
    pub fn closed_busy(&self) -> (u64, u64) {
        (self.current, self.closed_busy_us)
    }

    /// `(windows closed, mean busy ratio, largest busy ratio)` over the
    /// closed windows.
    pub fn summary(&self) -> (u64, f64, f64) {
        let n = self.current;
        if n == 0 {
            return (0, 0.0, 0.0);
        }
        let w = CBR_WINDOW_US as f64;
        (
            n,
            self.closed_busy_us as f64 / (n as f64 * w),
            self.max_busy_us as f64 / w,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ofdm::{airtime_us, capture_threshold_db};

    #[test]
    fn airtime_of_known_frames() {
        // 100 octets + 38 = 138 octets: 16 + 1104 + 6 = 1126 bits, 48 per
        // symbol: 24 symbols (23.46 rounded up) = 192 µs + 40 µs.
        assert_eq!(airtime_us(100, 6.0), Some(232));
        // At 3 Mb/s: 1126 / 24 = 46.9 -> 47 symbols = 376 + 40.
        assert_eq!(airtime_us(100, 3.0), Some(416));
        // At 27 Mb/s: 1126 / 216 = 5.2 -> 6 symbols = 48 + 40.
        assert_eq!(airtime_us(100, 27.0), Some(88));
        // 300 octets at 6 Mb/s: 22 + 8 * 338 = 2726 bits / 48 = 56.8 -> 57.
        assert_eq!(airtime_us(300, 6.0), Some(40 + 57 * 8));
        // An empty WSM still carries the MAC overhead: 326 bits -> 7 symbols.
        assert_eq!(airtime_us(0, 6.0), Some(40 + 7 * 8));
        // 12 Mb/s, exactly at a symbol boundary: 22 + 8 * (L + 38) = 96 k.
        // L = 83: 22 + 968 = 990 -> 10.3 -> 11 symbols.
        assert_eq!(airtime_us(83, 12.0), Some(40 + 11 * 8));
        assert_eq!(airtime_us(100, 5.0), None);
    }

    #[test]
    fn capture_thresholds_follow_the_sensitivities() {
        assert_eq!(capture_threshold_db(3.0), Some(4.0));
        assert_eq!(capture_threshold_db(6.0), Some(7.0));
        assert_eq!(capture_threshold_db(27.0), Some(21.0));
        // The default: -94 - -99 = 5 dB at 6 Mb/s, the rates' differences
        // beside it.
        assert_eq!(LinkConfig::default().capture_db(), 5.0);
        let c = LinkConfig {
            data_rate_mbps: 12.0,
            ..LinkConfig::default()
        };
        assert_eq!(c.capture_db(), 10.0);
        let c3 = LinkConfig {
            data_rate_mbps: 3.0,
            sensitivity_dbm: -92.0,
            ..LinkConfig::default()
        };
        assert_eq!(c3.capture_db(), 4.0);
        let c = LinkConfig {
            capture_threshold_db: Some(10.0),
            ..c
        };
        assert_eq!(c.capture_db(), 10.0);
    }

    #[test]
    fn decode_range_of_the_defaults() {
        // -94 dBm = 20 - 47.86 - 22 log10(d): d = 10^(66.14 / 22) = 1014.8 m.
        let d = decode_range_m(&LinkConfig::default());
        assert!((d - 1014.8).abs() < 0.5, "{d}");
        // With the standard's 7 dB: -92 dBm, 823 m.
        let c = LinkConfig {
            capture_threshold_db: Some(7.0),
            ..LinkConfig::default()
        };
        assert!((decode_range_m(&c) - 823.1).abs() < 0.5);
    }

    #[test]
    fn edca_ocb_defaults() {
        let vo = Edca::ocb(AccessCategory::Vo);
        assert_eq!((vo.aifsn, vo.cw_min, vo.aifs_us()), (2, 3, 58));
        let be = Edca::ocb(AccessCategory::Be);
        assert_eq!((be.aifsn, be.cw_min, be.aifs_us()), (6, 15, 110));
    }

    #[test]
    fn sinr_takes_the_worst_piece() {
        let n = 1.0;
        assert_eq!(min_sinr(10.0, n, 0, 100, &[]), 10.0);
        // Not overlapping (half-open, touching ends): no interference.
        assert_eq!(
            min_sinr(10.0, n, 100, 200, &[(0, 100, 50.0), (200, 300, 50.0)]),
            10.0
        );
        // Two interferers overlapping each other inside the frame: 1 + 2 + 3.
        let s = min_sinr(12.0, n, 0, 100, &[(10, 60, 2.0), (50, 150, 3.0)]);
        assert!((s - 2.0).abs() < 1e-12, "{s}");
        // One interferer, partly overlapping, or only touching.
        assert_eq!(min_sinr(12.0, n, 100, 200, &[(150, 400, 3.0)]), 3.0);
        assert_eq!(min_sinr(12.0, n, 100, 200, &[(0, 100, 3.0)]), 12.0);
        // Disjoint interferers inside the frame: the larger one counts.
        let s = min_sinr(12.0, n, 0, 100, &[(10, 20, 2.0), (30, 40, 3.0)]);
        assert!((s - 3.0).abs() < 1e-12, "{s}");
    }

    #[test]
    fn busy_windows_split_intervals() {
        let mut w = BusyWindows::new(1_000);
        w.add_busy(1_000 + 99_000, 1_000 + 101_000); // 1 ms in window 0, 1 ms in window 1
        w.add_busy(1_000 + 350_000, 1_000 + 360_000); // 10 ms in window 3
        w.close_until(1_000 + 400_000);
        let (n, mean, max) = w.summary();
        assert_eq!(n, 4);
        assert!((mean - 12_000.0 / 400_000.0).abs() < 1e-12, "{mean}");
        assert!((max - 0.1).abs() < 1e-12);
        assert!((w.last_ratio() - 0.1).abs() < 1e-12);
    }
}
