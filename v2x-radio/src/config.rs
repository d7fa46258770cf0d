//! The scenario's `[link]` table (DESIGN.md section 4), shared by the radio
//! model, the in-memory medium, the UDP transport and every CLI, so that
//! `--set link.loss=0.2` and sweep axes mean the same everywhere.
//!
//! Defaults follow public DSRC figures: line-of-sight range about 1000 m
//! (USDOT/CAMP field tests of 802.11p at 5.9 GHz), one-way latency of a few
//! milliseconds, channel 172 (the US safety channel), 20 dBm transmit power.

use serde::{Deserialize, Serialize};

/// Radio model kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkModel {
    /// Ideal information: the link is bypassed and the OBU is handed the
    /// true queue (aged by `info.age_s`, every `info.interval_s`), in
    /// `v2x run` and `v2x sweep`. No radio model exists for it:
    /// [`crate::RadioModel::new`], and so the medium, the UDP transport and
    /// `v2x link characterize`, refuse it.
    Ideal,
    /// Delivered within `range_m`, then the loss processes.
    UnitDisk,
    /// Delivery ratio interpolated linearly from `pdr_table`.
    PdrTable,
    /// Log-distance path loss with Nakagami-m fading (as ns-3 and Veins):
    /// m = 1.5 below 80 m, 0.75 beyond; delivered above `sensitivity_dbm`.
    Nakagami,
    /// A shared 802.11p channel that congests (issue 17, [`crate::dot11p`]):
    /// the `nakagami` link budget for every frame at every node, plus
    /// airtime, interference (SINR against the capture threshold of
    /// `data_rate_mbps`), half duplex, and EDCA channel access with carrier
    /// sense. In process only (the in-memory medium).
    Channel,
}

/// EDCA access categories (IEEE 802.11-2016 10.22.2), for `model = "channel"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccessCategory {
    /// AC_VO (voice): AIFSN 2, CWmin 3 under `dot11OCBActivated`.
    Vo,
    /// AC_VI (video): AIFSN 3, CWmin 7.
    Vi,
    /// AC_BE (best effort): AIFSN 6, CWmin 15.
    Be,
    /// AC_BK (background): AIFSN 9, CWmin 15.
    Bk,
}

/// Latency jitter distributions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Jitter {
    /// Uniform in `[0, jitter_ms]`.
    Uniform,
    /// Normal with standard deviation `jitter_ms`, truncated at 0.
    Normal,
    /// Exponential with mean `jitter_ms`.
    Exponential,
}

/// Gilbert-Elliott bursty loss: a two-state Markov chain stepped once per
/// frame, with a loss probability in each state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gilbert {
    /// P(good -> bad) per frame.
    pub p_good_bad: f64,
    /// P(bad -> good) per frame.
    pub p_bad_good: f64,
    /// Loss probability in the good state.
    pub loss_good: f64,
    /// Loss probability in the bad state.
    pub loss_bad: f64,
}

impl Default for Gilbert {
    fn default() -> Self {
        Gilbert {
            p_good_bad: 0.0,
            p_bad_good: 1.0,
            loss_good: 0.0,
            loss_bad: 1.0,
        }
    }
}

/// A scheduled outage: 100 % loss for frames sent in `[start_s, end_s)` of
/// scenario time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    /// Start (s).
    pub start_s: f64,
    /// End (s).
    pub end_s: f64,
}

/// Overrides for one transmitter-receiver pair (either side may be a
/// wildcard): any key given replaces the `[link]` value for that pair.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PairOverride {
    /// Transmitting node id; `None` matches every transmitter.
    pub tx: Option<u32>,
    /// Receiving node id; `None` matches every receiver.
    pub rx: Option<u32>,
    /// Replaces `range_m`.
    pub range_m: Option<f64>,
    /// Replaces `latency_ms`.
    pub latency_ms: Option<f64>,
    /// Replaces `jitter_ms`.
    pub jitter_ms: Option<f64>,
    /// Replaces `loss`.
    pub loss: Option<f64>,
    /// Replaces the Gilbert-Elliott parameters.
    pub gilbert: Option<Gilbert>,
    /// Adds outages for this pair.
    pub outages: Vec<Outage>,
}

/// The `[link]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// Radio model.
    pub model: LinkModel,
    /// Range (m) of the unit disk; about 1000 m line of sight for DSRC.
    pub range_m: f64,
    /// Base one-way latency (ms): a few ms for 802.11p channel access and
    /// the stack.
    pub latency_ms: f64,
    /// Jitter scale (ms), see `jitter`.
    pub jitter_ms: f64,
    /// Jitter distribution.
    pub jitter: Jitter,
    /// Allow a later frame of the same sender to overtake an earlier one
    /// when its jitter is smaller. Off: delivery per sender stays in order,
    /// as one 802.11 transmit queue keeps it.
    pub reorder: bool,
    /// Independent (Bernoulli) loss probability, on top of range.
    pub loss: f64,
    /// `[[distance_m, pdr], ...]` for `pdr-table`, increasing distance;
    /// beyond the last point the PDR is 0.
    pub pdr_table: Vec<[f64; 2]>,
    /// Optional bursty loss.
    pub gilbert: Option<Gilbert>,
    /// Scheduled outages (all pairs).
    pub outages: Vec<Outage>,
    /// Per-pair overrides, applied in order.
    pub pairs: Vec<PairOverride>,
    /// Transmit power (dBm) written into every link frame; 20 dBm is the
    /// usual DSRC OBU setting.
    pub tx_power_dbm: f64,
    /// DSRC channel (172: US V2V safety channel, 5860 MHz).
    pub channel: u8,
    /// Path-loss exponent of the log-distance model (2.0 is free space; 2.2
    /// fits highway line of sight).
    pub path_loss_exponent: f64,
    /// Path loss at the 1 m reference distance (dB): free space at 5.9 GHz.
    pub reference_loss_db: f64,
    /// Receiver sensitivity (dBm): frames received weaker are lost. -94 dBm
    /// is typical of 802.11p at 6 Mb/s.
    pub sensitivity_dbm: f64,
    /// `nakagami` and `channel`: draw the Nakagami fading (on by default).
    /// Off, every frame arrives with the mean log-distance power (the draws
    /// are still made, so switching it changes nothing else): for tests
    /// and for looking at interference alone.
    pub fading: bool,
    /// `model = "channel"`: the OFDM data rate (Mb/s) of every frame, one of
    /// the 10 MHz rates 3, 4.5, 6, 9, 12, 18, 24, 27; 6 Mb/s is the DSRC
    /// safety-channel default.
    pub data_rate_mbps: f64,
    /// `model = "channel"`: noise floor (dBm), kTB of 10 MHz (-104 dBm) plus
    /// a 5 dB noise figure.
    pub noise_floor_dbm: f64,
    /// `model = "channel"`: the SINR (dB) a frame needs over its whole
    /// airtime; default (absent): `sensitivity_dbm - noise_floor_dbm` at
    /// 6 Mb/s, shifted for the other rates ([`LinkConfig::capture_db`]).
    pub capture_threshold_db: Option<f64>,
    /// `model = "channel"`: frame capture (default on). On, every frame is
    /// judged by its own SINR over its airtime, so a stronger frame that
    /// starts during a weaker one is still received (most 802.11p chipsets
    /// restart on it). Off, a receiver locks onto the first frame whose
    /// preamble it detects and loses every frame that starts during it, as
    /// ns-3's PHY does without a frame capture model.
    pub frame_capture: bool,
    /// `model = "channel"`: carrier sense on a decodable preamble (dBm): a
    /// node senses the medium busy while any one frame reaches it at least
    /// this strong (802.11-2016 17.3.10.6: -85 dBm, the 3 Mb/s sensitivity
    /// of a 10 MHz channel).
    pub cca_threshold_dbm: f64,
    /// `model = "channel"`: energy-detect carrier sense (dBm): busy while the
    /// sum of every frame on air at the node reaches this (-65 dBm, 20 dB
    /// above the preamble threshold).
    pub cca_energy_dbm: f64,
    /// `model = "channel"`: the EDCA access category of every frame.
    pub access_category: AccessCategory,
    /// `model = "channel"`: frames whose mean power at a node is below this
    /// (dBm) are neither sensed nor counted as interference there (the
    /// medium's interference cut-off distance follows from it); about 11 dB
    /// below the noise floor by default.
    pub interference_floor_dbm: f64,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            model: LinkModel::UnitDisk,
            range_m: 1000.0,
            latency_ms: 3.0,
            jitter_ms: 1.0,
            jitter: Jitter::Uniform,
            reorder: false,
            loss: 0.0,
            pdr_table: Vec::new(),
            gilbert: None,
            outages: Vec::new(),
            pairs: Vec::new(),
            tx_power_dbm: 20.0,
            channel: 172,
            path_loss_exponent: 2.2,
            reference_loss_db: 47.86,
            sensitivity_dbm: -94.0,
            fading: true,
            data_rate_mbps: 6.0,
            noise_floor_dbm: -99.0,
            capture_threshold_db: None,
            frame_capture: true,
            cca_threshold_dbm: -85.0,
            cca_energy_dbm: -65.0,
            access_category: AccessCategory::Vo,
            interference_floor_dbm: -110.0,
        }
    }
}

/// A configuration problem, naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("link.{key}: {problem}")]
pub struct ConfigError {
    /// The offending key, e.g. `gilbert.p_bad_good`.
    pub key: String,
    /// What is wrong.
    pub problem: String,
}

fn check(ok: bool, key: &str, problem: impl FnOnce() -> String) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            key: key.into(),
            problem: problem(),
        })
    }
}

fn probability(key: &str, p: f64) -> Result<(), ConfigError> {
    check((0.0..=1.0).contains(&p), key, || {
        format!("{p} is not a probability in [0, 1]")
    })
}

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && v >= 0.0, key, || {
        format!("{v} must be finite and >= 0")
    })
}

/// `v` finite and in `[lo, hi]`.
fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && (lo..=hi).contains(&v), key, || {
        format!("{v} must be finite and in [{lo}, {hi}]")
    })
}

/// The longest latency or jitter scale (ms): a receiver refuses a frame
/// stamped more than 60 s behind its clock, so a longer delay could never
/// be delivered.
pub const MAX_DELAY_MS: f64 = 60_000.0;
/// The longest unit-disk range (m): beyond every road a scenario holds.
pub const MAX_RANGE_M: f64 = 1.0e6;
/// Transmit powers (dBm) a radio can have: DSRC's class D allows 33 dBm
/// conducted and 44.8 dBm EIRP.
pub const TX_POWER_DBM: (f64, f64) = (-30.0, 60.0);
/// The 5.9 GHz channel numbers (5850-5925 MHz, 802.11 numbering: centre
/// 5000 + 5 n MHz): DSRC's 172-184 and the 20 MHz pairs between them.
pub const CHANNELS: (u8, u8) = (170, 184);

/// The per-pair keys shared with the table: range, latency and jitter.
fn check_delays(
    prefix: &str,
    range: Option<f64>,
    latency: Option<f64>,
    jitter: Option<f64>,
) -> Result<(), ConfigError> {
    if let Some(v) = range {
        within(&format!("{prefix}range_m"), v, 0.0, MAX_RANGE_M)?;
    }
    if let Some(v) = latency {
        within(&format!("{prefix}latency_ms"), v, 0.0, MAX_DELAY_MS)?;
    }
    if let Some(v) = jitter {
        within(&format!("{prefix}jitter_ms"), v, 0.0, MAX_DELAY_MS)?;
    }
    Ok(())
}

fn check_gilbert(prefix: &str, g: &Gilbert) -> Result<(), ConfigError> {
    probability(&format!("{prefix}.p_good_bad"), g.p_good_bad)?;
    probability(&format!("{prefix}.p_bad_good"), g.p_bad_good)?;
    probability(&format!("{prefix}.loss_good"), g.loss_good)?;
    probability(&format!("{prefix}.loss_bad"), g.loss_bad)?;
    check(
        g.p_good_bad == 0.0 || g.p_bad_good > 0.0,
        &format!("{prefix}.p_bad_good"),
        || "must be > 0 when p_good_bad > 0, or the chain never leaves the bad state".into(),
    )
}

fn check_outages(prefix: &str, outages: &[Outage]) -> Result<(), ConfigError> {
    for (i, o) in outages.iter().enumerate() {
        check(
            o.start_s.is_finite() && o.end_s.is_finite() && o.start_s <= o.end_s,
            &format!("{prefix}[{i}]"),
            || format!("start_s {} must not be after end_s {}", o.start_s, o.end_s),
        )?;
    }
    Ok(())
}

impl LinkConfig {
    /// The table's log-distance law (`reference_loss_db`, `path_loss_exponent`).
    pub fn path_loss(&self) -> crate::propagation::LogDistance {
        crate::propagation::LogDistance {
            reference_loss_db: self.reference_loss_db,
            exponent: self.path_loss_exponent,
        }
    }

    /// The capture threshold (dB) in force: `capture_threshold_db` if set,
    /// else the default that follows from `sensitivity_dbm`,
    /// `noise_floor_dbm` and the rate ([`crate::ofdm::default_capture_db`]):
    /// so `sensitivity_dbm` stays the decode floor of a lone frame at the
    /// DSRC rate, as in the other models. (Until 2026-12-22 the default was
    /// the standard's 7 dB at 6 Mb/s over the -99 dBm floor: a floor of
    /// -92 dBm that left `sensitivity_dbm` unused, and 0.16 of PDR below
    /// ns-3 at 900 m; BENCHMARKS.md, "Channel model against ns-3".)
    pub fn capture_db(&self) -> f64 {
        self.capture_threshold_db.unwrap_or_else(|| {
            crate::ofdm::default_capture_db(
                self.sensitivity_dbm,
                self.noise_floor_dbm,
                self.data_rate_mbps,
            )
        })
    }

    /// Checks every value, naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_delays(
            "",
            Some(self.range_m),
            Some(self.latency_ms),
            Some(self.jitter_ms),
        )?;
        probability("loss", self.loss)?;
        if let Some(g) = &self.gilbert {
            check_gilbert("gilbert", g)?;
        }
        check_outages("outages", &self.outages)?;
        let mut last = f64::NEG_INFINITY;
        for (i, [d, pdr]) in self.pdr_table.iter().enumerate() {
            non_negative(&format!("pdr_table[{i}][0]"), *d)?;
            check(*d > last, &format!("pdr_table[{i}][0]"), || {
                "distances must increase".into()
            })?;
            probability(&format!("pdr_table[{i}][1]"), *pdr)?;
            last = *d;
        }
        check(
            self.model != LinkModel::PdrTable || !self.pdr_table.is_empty(),
            "pdr_table",
            || "model pdr-table needs at least one [distance_m, pdr] point".into(),
        )?;
        check(
            self.path_loss_exponent.is_finite()
                && self.path_loss_exponent > 0.0
                && self.path_loss_exponent <= 10.0,
            "path_loss_exponent",
            || format!("{} must be > 0 and at most 10", self.path_loss_exponent),
        )?;
        within(
            "tx_power_dbm",
            self.tx_power_dbm,
            TX_POWER_DBM.0,
            TX_POWER_DBM.1,
        )?;
        within("reference_loss_db", self.reference_loss_db, 0.0, 200.0)?;
        within("sensitivity_dbm", self.sensitivity_dbm, -150.0, 0.0)?;
        check(
            (CHANNELS.0..=CHANNELS.1).contains(&self.channel),
            "channel",
            || {
                format!(
                    "{} is not a 5.9 GHz channel number ({}-{})",
                    self.channel, CHANNELS.0, CHANNELS.1
                )
            },
        )?;
        self.validate_channel()?;
        for (i, p) in self.pairs.iter().enumerate() {
            let prefix = format!("pairs[{i}]");
            check_delays(&format!("{prefix}."), p.range_m, p.latency_ms, p.jitter_ms)?;
            if let Some(v) = p.loss {
                probability(&format!("{prefix}.loss"), v)?;
            }
            if let Some(g) = &p.gilbert {
                check_gilbert(&format!("{prefix}.gilbert"), g)?;
            }
            check_outages(&format!("{prefix}.outages"), &p.outages)?;
        }
        Ok(())
    }

    /// The `model = "channel"` keys (checked whatever the model, so a typo
    /// is caught before someone switches the model on).
    fn validate_channel(&self) -> Result<(), ConfigError> {
        check(
            crate::ofdm::data_bits_per_symbol(self.data_rate_mbps).is_some(),
            "data_rate_mbps",
            || {
                format!(
                    "{} is not a 10 MHz 802.11p rate (3, 4.5, 6, 9, 12, 18, 24, 27)",
                    self.data_rate_mbps
                )
            },
        )?;
        within("noise_floor_dbm", self.noise_floor_dbm, -130.0, -60.0)?;
        if let Some(v) = self.capture_threshold_db {
            within("capture_threshold_db", v, -10.0, 40.0)?;
        }
        if self.capture_threshold_db.is_none() {
            let v = crate::ofdm::default_capture_db(
                self.sensitivity_dbm,
                self.noise_floor_dbm,
                self.data_rate_mbps,
            );
            check((-10.0..=40.0).contains(&v), "capture_threshold_db", || {
                format!(
                    "absent, it follows sensitivity_dbm - noise_floor_dbm (and the rate): \
                     {v} dB, outside [-10, 40]; set it, or move those"
                )
            })?;
        }
        within("cca_threshold_dbm", self.cca_threshold_dbm, -110.0, -20.0)?;
        within("cca_energy_dbm", self.cca_energy_dbm, -110.0, -20.0)?;
        within(
            "interference_floor_dbm",
            self.interference_floor_dbm,
            -150.0,
            -60.0,
        )?;
        check(
            self.model != LinkModel::Channel
                || self
                    .path_loss()
                    .reach_m(self.tx_power_dbm, self.interference_floor_dbm)
                    > 0.0,
            "interference_floor_dbm",
            || "no distance reaches it at tx_power_dbm: raise tx_power_dbm or lower it".into(),
        )
    }
}
