//! Propagation, pure: the log-distance law with its reaches, the Nakagami
//! shape by distance, PDR tables, dBm and mW. Functions of values, not of
//! the `[link]` table, so the table's validation and the models both use
//! them ([`crate::model`] applies them per frame; `tests/model_stats.rs`
//! checks its draws against them).

/// Nakagami shape below [`NAKAGAMI_SWITCH_M`]: 1.5 (Veins' `NakagamiFading`
/// and ns-3's `NakagamiPropagationLossModel` defaults, after Torrent-Moreno
/// et al. highway measurements).
pub const NAKAGAMI_M_NEAR: f64 = 1.5;
/// Nakagami shape at and beyond [`NAKAGAMI_SWITCH_M`]: 0.75 (same sources),
/// fading deeper than Rayleigh.
pub const NAKAGAMI_M_FAR: f64 = 0.75;
/// Distance (m) where the Nakagami shape switches.
pub const NAKAGAMI_SWITCH_M: f64 = 80.0;
/// The Nakagami model's reach ends where the mean power is this far (dB)
/// below sensitivity: a frame there needs a fading gain of +30 dB, i.e.
/// `Gamma(0.75, 1/0.75) > 1000`, of probability `Q(0.75, 750)`, about
/// `1e-326` (below the smallest `f64`).
pub const NAKAGAMI_MARGIN_DB: f64 = 30.0;

/// Distances (m) within this of a threshold (`range_m`, a reach, the
/// Nakagami switch) count as at it: positions are degrees, and their round
/// trip through `f64` leaves about 1e-9 m of noise, so a receiver placed at
/// exactly `range_m` could otherwise fall either side.
pub const DISTANCE_EPSILON_M: f64 = 1e-6;

/// dBm to mW.
pub fn mw(dbm: f64) -> f64 {
    10f64.powf(dbm / 10.0)
}

/// The log-distance path loss law: `reference_loss_db + 10 n log10(d / 1 m)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogDistance {
    /// Loss at 1 m (dB).
    pub reference_loss_db: f64,
    /// The exponent `n`.
    pub exponent: f64,
}

impl LogDistance {
    /// Mean received power (dBm):
    /// `tx_power_dbm - (reference_loss_db + 10 n log10(d / 1 m))`, `d`
    /// clamped at 1 m.
    pub fn mean_rx_power_dbm(&self, tx_power_dbm: f64, distance_m: f64) -> f64 {
        let d = distance_m.max(1.0);
        tx_power_dbm - (self.reference_loss_db + 10.0 * self.exponent * d.log10())
    }

    /// The distance at which the mean power of a transmitter of
    /// `tx_power_dbm` falls to `floor_dbm` (0 if even 1 m is weaker).
    pub fn reach_m(&self, tx_power_dbm: f64, floor_dbm: f64) -> f64 {
        let budget_db = tx_power_dbm - self.reference_loss_db - floor_dbm;
        at_least_1_m(10f64.powf(budget_db / (10.0 * self.exponent)))
    }

    /// The Nakagami model's reach: where the mean power is
    /// [`NAKAGAMI_MARGIN_DB`] below `sensitivity_dbm` (0 if even 1 m is that
    /// weak).
    pub fn nakagami_reach_m(&self, tx_power_dbm: f64, sensitivity_dbm: f64) -> f64 {
        let budget_db =
            tx_power_dbm - self.reference_loss_db - sensitivity_dbm + NAKAGAMI_MARGIN_DB;
        at_least_1_m(10f64.powf(budget_db / (10.0 * self.exponent)))
    }
}

/// `d`, or 0 below 1 m (no reach at all).
fn at_least_1_m(d: f64) -> f64 {
    if d < 1.0 {
        0.0
    } else {
        d
    }
}

/// The Nakagami shape `m` at `distance_m` (1.5 below 80 m, 0.75 from 80 m on).
pub fn nakagami_m(distance_m: f64) -> f64 {
    if distance_m < NAKAGAMI_SWITCH_M - DISTANCE_EPSILON_M {
        NAKAGAMI_M_NEAR
    } else {
        NAKAGAMI_M_FAR
    }
}

/// The PDR of a `[[distance_m, pdr], ...]` table at `distance_m`: the first
/// point's value before it, linear between points, 0 beyond the last point.
pub fn pdr_at(table: &[[f64; 2]], distance_m: f64) -> f64 {
    let (Some(first), Some(last)) = (table.first(), table.last()) else {
        return 0.0;
    };
    if distance_m <= first[0] {
        return first[1];
    }
    if distance_m > last[0] + DISTANCE_EPSILON_M {
        return 0.0;
    }
    for w in table.windows(2) {
        let ([d0, p0], [d1, p1]) = (w[0], w[1]);
        if distance_m <= d1 {
            return p0 + (p1 - p0) * (distance_m - d0) / (d1 - d0);
        }
    }
    last[1]
}

/// The reach of a PDR table: where the interpolated PDR reaches 0 for good
/// (the point after the last point with PDR > 0, or that point itself if it
/// is the last one); 0 if every point has PDR 0.
pub fn pdr_range_m(table: &[[f64; 2]]) -> f64 {
    match table.iter().rposition(|p| p[1] > 0.0) {
        None => 0.0,
        Some(i) => table.get(i + 1).unwrap_or(&table[i])[0],
    }
}
