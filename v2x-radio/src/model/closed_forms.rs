//! The closed forms of the radio model for a `[link]` table: mean received
//! power, the Nakagami and channel reaches, the Gilbert-Elliott stationary
//! state. Checked against the model's draws by `tests/model_stats.rs`.

use crate::config::{Gilbert, LinkConfig};
pub use crate::propagation::{nakagami_m, pdr_at, pdr_range_m};

/// Mean received power (dBm) of the table's log-distance law
/// ([`crate::propagation::LogDistance::mean_rx_power_dbm`]).
pub fn mean_rx_power_dbm(config: &LinkConfig, tx_power_dbm: f64, distance_m: f64) -> f64 {
    config
        .path_loss()
        .mean_rx_power_dbm(tx_power_dbm, distance_m)
}

/// Where the Nakagami model's reach ends for a transmitter of
/// `tx_power_dbm`: the distance at which the mean power is
/// [`crate::propagation::NAKAGAMI_MARGIN_DB`] below sensitivity (0 if even
/// 1 m is that weak).
pub fn nakagami_range_m(config: &LinkConfig, tx_power_dbm: f64) -> f64 {
    config
        .path_loss()
        .nakagami_reach_m(tx_power_dbm, config.sensitivity_dbm)
}

/// The `channel` model's interference cut-off for a transmitter of
/// `tx_power_dbm`: the distance at which the mean power falls to
/// `interference_floor_dbm` (0 if even 1 m is weaker). Beyond it a frame is
/// neither sensed nor interferes, and the medium does not offer it.
pub fn channel_cutoff_m(config: &LinkConfig, tx_power_dbm: f64) -> f64 {
    config
        .path_loss()
        .reach_m(tx_power_dbm, config.interference_floor_dbm)
}

/// Stationary probability of the bad state, `p_gb / (p_gb + p_bg)`.
pub fn gilbert_bad_fraction(g: &Gilbert) -> f64 {
    if g.p_good_bad == 0.0 {
        0.0
    } else {
        g.p_good_bad / (g.p_good_bad + g.p_bad_good)
    }
}

/// Stationary loss of a Gilbert-Elliott chain,
/// `pi_B loss_bad + pi_G loss_good`.
pub fn gilbert_stationary_loss(g: &Gilbert) -> f64 {
    let pi_b = gilbert_bad_fraction(g);
    pi_b * g.loss_bad + (1.0 - pi_b) * g.loss_good
}
