//! The numbers of the 802.11p OFDM PHY at 10 MHz (IEEE 802.11-2016 clause
//! 17, half-clocked): timing, the eight rates with their minimum
//! sensitivities, the airtime of a frame. Pure values, used by the `[link]`
//! table's validation and by the 802.11p channel ([`crate::dot11p`]).

/// PLCP preamble (32 µs) and SIGNAL symbol (8 µs) of a 10 MHz OFDM PPDU
/// (802.11-2016 Table 17-5, half-clocked: tPREAMBLE + tSIGNAL).
pub const PREAMBLE_US: u64 = 40;
/// One OFDM symbol at 10 MHz (tSYM, 802.11-2016 Table 17-5).
pub const SYMBOL_US: u64 = 8;
/// SERVICE field bits before the PSDU (802.11-2016 17.3.5.2).
pub const SERVICE_BITS: u64 = 16;
/// Tail bits after the PSDU (802.11-2016 17.3.5.3).
pub const TAIL_BITS: u64 = 6;
/// Octets on air besides the WSM: the 802.11 QoS data MAC header (26), the
/// FCS (4) and the LLC/SNAP header with ethertype 0x88DC (8), as the pcap
/// writer frames a WSM.
pub const MAC_OVERHEAD_OCTETS: usize = 38;
/// aSlotTime of a 10 MHz OFDM PHY (802.11-2016 Table 17-21).
pub const SLOT_US: u64 = 13;
/// aSIFSTime of a 10 MHz OFDM PHY (802.11-2016 Table 17-21).
pub const SIFS_US: u64 = 32;
/// The 10 MHz rates: (Mb/s, data bits per OFDM symbol, minimum input
/// sensitivity dBm of 802.11-2016 Table 17-18's 10 MHz column).
pub const RATES: [(f64, u64, f64); 8] = [
    (3.0, 24, -85.0),
    (4.5, 36, -84.0),
    (6.0, 48, -82.0),
    (9.0, 72, -80.0),
    (12.0, 96, -77.0),
    (18.0, 144, -73.0),
    (24.0, 192, -69.0),
    (27.0, 216, -68.0),
];

/// The noise the standard's sensitivities assume, in dBm: kTB of 10 MHz
/// (-104 dBm) plus a 10 dB noise figure and a 5 dB implementation margin
/// (802.11-2016 17.3.10.2).
pub const SENSITIVITY_NOISE_DBM: f64 = -89.0;

fn rate(rate_mbps: f64) -> Option<(f64, u64, f64)> {
    RATES.iter().copied().find(|(r, ..)| *r == rate_mbps)
}

/// Data bits per OFDM symbol (N_DBPS) at `rate_mbps`, `None` if it is not
/// a 10 MHz rate.
pub fn data_bits_per_symbol(rate_mbps: f64) -> Option<u64> {
    rate(rate_mbps).map(|(_, n, _)| n)
}

/// The SINR (dB) a frame at `rate_mbps` needs: the rate's minimum
/// sensitivity less the noise the standard assumes for it
/// ([`SENSITIVITY_NOISE_DBM`]): 4 dB at 3 Mb/s, 7 dB at 6 Mb/s, 21 dB at
/// 27 Mb/s. `None` if it is not a 10 MHz rate.
pub fn capture_threshold_db(rate_mbps: f64) -> Option<f64> {
    rate(rate_mbps).map(|(_, _, s)| s - SENSITIVITY_NOISE_DBM)
}

/// The capture threshold (dB) that follows from a receiver's
/// `sensitivity_dbm` and `noise_floor_dbm` at `rate_mbps`: the SINR at
/// which a lone frame at sensitivity is just decoded at 6 Mb/s, shifted for
/// the other rates by the difference of their standard thresholds
/// ([`capture_threshold_db`]). The `[link]` table's default
/// ([`crate::config::LinkConfig::capture_db`]).
pub fn default_capture_db(sensitivity_dbm: f64, noise_floor_dbm: f64, rate_mbps: f64) -> f64 {
    let base = sensitivity_dbm - noise_floor_dbm;
    let shift = capture_threshold_db(rate_mbps)
        .zip(capture_threshold_db(6.0))
        .map_or(0.0, |(r, six)| r - six);
    base + shift
}

/// Airtime (µs) of a frame carrying `wsm_octets` of WSM at `rate_mbps`:
/// `40 + 8 ceil((16 + 8 (wsm + 38) + 6) / N_DBPS)`. `None` if the rate is
/// not a 10 MHz rate.
pub fn airtime_us(wsm_octets: usize, rate_mbps: f64) -> Option<u64> {
    let n_dbps = data_bits_per_symbol(rate_mbps)?;
    let bits = SERVICE_BITS + 8 * (wsm_octets + MAC_OVERHEAD_OCTETS) as u64 + TAIL_BITS;
    Some(PREAMBLE_US + SYMBOL_US * bits.div_ceil(n_dbps))
}
