//! SAE J2945/1 congestion control for a BSM sender (issue 17,
//! `[congestion] algorithm = "j2945_1"`), sans-IO: the sender reports the
//! BSMs it hears and the channel busy ratio its radio measured, and asks for
//! the inter-transmit time and the radiated power of its next BSM.
//!
//! As SAE J2945/1 (2016), section 6.3.8, describes it:
//!
//! - **Vehicle density** `N`: the distinct senders heard in the last second
//!   whose last position was within `vPERRange` = 100 m, smoothed once per
//!   `vTxRateCntrlInt` = 100 ms: `N(k) = λ N_now + (1 - λ) N(k-1)`,
//!   `λ = vDensityWeightFactor` = 0.05.
//! - **Inter-transmit time**: `ITT = 100 ms * N / B`, `B =
//!   vDensityCoefficient` = 25, within [100 ms, `vMax_ITT` = 600 ms].
//! - **Channel busy percentage** `CBP`: measured over `vCBPMeasInt` =
//!   100 ms windows, smoothed per window: `CBP(k) = α CBP_now + (1 - α)
//!   CBP(k-1)`, `α = vCBPWeightFactor` = 0.5.
//! - **Radiated power**: `vMax_RP` = 20 dBm while `CBP <= vMinChanUtil` =
//!   50 %, `vMin_RP` = 10 dBm from `vMaxChanUtil` = 80 % on, linear between.
//!
//! The parameter values are those of the standard's congestion-control
//! parameter table as recalled here; no copy of the standard was at hand to
//! check them against, so they are all settings of [`J2945Params`]. Not
//! modelled: the packet-error-rate term of the power control
//! (`vSUPRAGain`), event-driven extra BSMs, and the random transmit-time
//! offset (`vTxRand`).

use std::collections::HashMap;
use std::time::Duration;

use v2x_node::{GeoPos, Instant, NodeId};

/// The algorithm's parameters (module docs for their names in J2945/1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct J2945Params {
    /// `vTxRateCntrlInt`: how often the density is smoothed.
    pub control_interval: Duration,
    /// `vPERRange` (m): how near a sender counts towards the density.
    pub density_range_m: f64,
    /// How long a sender heard counts (the density's memory).
    pub density_window: Duration,
    /// `vDensityWeightFactor`.
    pub density_weight: f64,
    /// `vDensityCoefficient`.
    pub density_coefficient: f64,
    /// The shortest inter-transmit time (the 10 Hz nominal rate).
    pub min_itt: Duration,
    /// `vMax_ITT`.
    pub max_itt: Duration,
    /// `vCBPWeightFactor`.
    pub cbp_weight: f64,
    /// `vMinChanUtil`, `vMaxChanUtil` (fractions of 1).
    pub min_chan_util: f64,
    /// See `min_chan_util`.
    pub max_chan_util: f64,
    /// `vMax_RP`, `vMin_RP` (dBm).
    pub max_power_dbm: f64,
    /// See `max_power_dbm`.
    pub min_power_dbm: f64,
}

impl Default for J2945Params {
    fn default() -> Self {
        J2945Params {
            control_interval: Duration::from_millis(100),
            density_range_m: 100.0,
            density_window: Duration::from_secs(1),
            density_weight: 0.05,
            density_coefficient: 25.0,
            min_itt: Duration::from_millis(100),
            max_itt: Duration::from_millis(600),
            cbp_weight: 0.5,
            min_chan_util: 0.5,
            max_chan_util: 0.8,
            max_power_dbm: 20.0,
            min_power_dbm: 10.0,
        }
    }
}

/// What one sender's congestion control did, summed over its BSMs.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CongestionStats {
    /// BSMs scheduled by it.
    pub bsms: u64,
    /// Sum of their inter-transmit times (ms): `itt_ms_sum / bsms` is the
    /// mean.
    pub itt_ms_sum: f64,
    /// Sum of their radiated powers (dBm).
    pub power_dbm_sum: f64,
    /// Largest smoothed density seen.
    pub density_max: f64,
    /// Largest smoothed channel busy ratio seen.
    pub cbp_max: f64,
}

impl CongestionStats {
    /// Adds `other`'s sums to these.
    pub fn add(&mut self, other: &CongestionStats) {
        self.bsms += other.bsms;
        self.itt_ms_sum += other.itt_ms_sum;
        self.power_dbm_sum += other.power_dbm_sum;
        self.density_max = self.density_max.max(other.density_max);
        self.cbp_max = self.cbp_max.max(other.cbp_max);
    }
}

/// One sender's J2945/1 state.
#[derive(Debug, Clone)]
pub struct J2945 {
    params: J2945Params,
    /// Sender -> (last heard, its position then).
    heard: HashMap<NodeId, (Instant, GeoPos)>,
    density: f64,
    next_control: Instant,
    cbp: f64,
    /// Windows and busy sum at the last [`J2945::channel_busy`].
    last_windows: (u64, f64),
    stats: CongestionStats,
}

/// At most this many senders are remembered (a flood of made-up ids costs
/// no more); the older half goes first.
const MAX_HEARD: usize = 4096;

impl J2945 {
    /// A sender starting at `now` with no density and an idle channel.
    pub fn new(params: J2945Params, now: Instant) -> Self {
        J2945 {
            params,
            heard: HashMap::new(),
            density: 0.0,
            next_control: now + params.control_interval,
            cbp: 0.0,
            last_windows: (0, 0.0),
            stats: CongestionStats::default(),
        }
    }

    /// A BSM from `sender` at `position` was heard at `now`.
    pub fn heard(&mut self, now: Instant, sender: NodeId, position: GeoPos) {
        if self.heard.len() >= MAX_HEARD && !self.heard.contains_key(&sender) {
            self.forget(now);
            if self.heard.len() >= MAX_HEARD {
                // The older half goes (amortised O(1) per sender).
                let mut times: Vec<Instant> = self.heard.values().map(|v| v.0).collect();
                let mid = times.len() / 2;
                let (_, median, _) = times.select_nth_unstable(mid);
                let median = *median;
                self.heard.retain(|_, v| v.0 > median);
                if self.heard.len() >= MAX_HEARD {
                    self.heard.clear();
                }
            }
        }
        self.heard.insert(sender, (now, position));
    }

    /// The channel busy ratio its radio measured: `windows` 100 ms windows
    /// closed so far, their ratios summing to `busy_sum`. The windows since
    /// the last call each take one smoothing step, at their mean ratio
    /// (exact when they were equally busy).
    pub fn channel_busy(&mut self, windows: u64, busy_sum: f64) {
        let (n0, s0) = self.last_windows;
        if windows <= n0 || !busy_sum.is_finite() {
            return;
        }
        self.last_windows = (windows, busy_sum);
        let k = windows - n0;
        let mean = ((busy_sum - s0) / k as f64).clamp(0.0, 1.0);
        let keep = (1.0 - self.params.cbp_weight).powi(k.min(1000) as i32);
        self.cbp = keep * self.cbp + (1.0 - keep) * mean;
        self.stats.cbp_max = self.stats.cbp_max.max(self.cbp);
    }

    fn forget(&mut self, now: Instant) {
        let window = self.params.density_window;
        self.heard
            .retain(|_, (t, _)| now.saturating_since(*t) <= window);
    }

    /// Runs the density's smoothing up to `now` (one step per control
    /// interval passed, each with the density heard at `now`).
    fn control(&mut self, now: Instant, here: &GeoPos) {
        if now < self.next_control {
            return;
        }
        self.forget(now);
        let range = self.params.density_range_m;
        let n = self
            .heard
            .values()
            .filter(|(_, p)| p.distance_m(here) <= range)
            .count() as f64;
        let l = self.params.density_weight;
        let step = self.params.control_interval.max(Duration::from_millis(1));
        while self.next_control <= now {
            self.density = l * n + (1.0 - l) * self.density;
            self.next_control = self.next_control + step;
        }
        self.stats.density_max = self.stats.density_max.max(self.density);
    }

    /// The inter-transmit time and radiated power (dBm) of the BSM sent at
    /// `now` from `here`: the next one goes out `ITT` later.
    pub fn next_bsm(&mut self, now: Instant, here: &GeoPos) -> (Duration, f64) {
        self.control(now, here);
        let p = &self.params;
        let itt_ms = (100.0 * self.density / p.density_coefficient)
            .clamp(p.min_itt.as_secs_f64() * 1e3, p.max_itt.as_secs_f64() * 1e3);
        let itt = Duration::from_micros((itt_ms * 1e3).round() as u64);
        let share =
            ((self.cbp - p.min_chan_util) / (p.max_chan_util - p.min_chan_util)).clamp(0.0, 1.0);
        let power = p.max_power_dbm - share * (p.max_power_dbm - p.min_power_dbm);
        self.stats.bsms += 1;
        self.stats.itt_ms_sum += itt_ms;
        self.stats.power_dbm_sum += power;
        (itt, power)
    }

    /// The smoothed density and channel busy ratio now.
    pub fn state(&self) -> (f64, f64) {
        (self.density, self.cbp)
    }

    /// What it did so far.
    pub fn stats(&self) -> &CongestionStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn here() -> GeoPos {
        GeoPos::new(40.0, -83.0)
    }

    /// A sender that has heard `n` cars within 50 m every 100 ms for 20 s.
    fn with_density(n: u32) -> J2945 {
        let mut cc = J2945::new(J2945Params::default(), Instant::ZERO);
        for step in 0..200u64 {
            let now = Instant::from_millis(step * 100);
            for k in 0..n {
                cc.heard(now, NodeId(k), here().offset(0.0, 50.0, 0.0));
            }
            cc.next_bsm(now, &here());
        }
        cc
    }

    #[test]
    fn itt_grows_with_density_between_100_and_600_ms() {
        // After 200 control steps the smoothed density is within
        // (1 - 0.05)^200 = 3.5e-5 of the heard one.
        for (n, itt_ms) in [
            (0, 100.0),
            (10, 100.0),
            (25, 100.0),
            (50, 200.0),
            (100, 400.0),
            (200, 600.0),
        ] {
            let mut cc = with_density(n);
            let (itt, _) = cc.next_bsm(Instant::from_secs_f64(20.0), &here());
            let got = itt.as_secs_f64() * 1e3;
            assert!(
                (got - itt_ms).abs() < 0.1,
                "N = {n}: {got} ms, expected {itt_ms}"
            );
        }
    }

    #[test]
    fn density_counts_near_senders_heard_recently_and_smooths() {
        let mut cc = J2945::new(J2945Params::default(), Instant::ZERO);
        let t = Instant::from_millis(100);
        for k in 0..40 {
            cc.heard(t, NodeId(k), here().offset(0.0, 90.0, 0.0));
        }
        for k in 40..80 {
            cc.heard(t, NodeId(k), here().offset(0.0, 150.0, 0.0)); // too far
        }
        cc.next_bsm(t, &here());
        // One step: 0.05 * 40.
        assert!((cc.state().0 - 2.0).abs() < 1e-9, "{:?}", cc.state());
        // 2 s later nobody was heard for more than a second: N_now = 0.
        cc.next_bsm(Instant::from_millis(2100), &here());
        let expected = 2.0 * 0.95f64.powi(20);
        assert!((cc.state().0 - expected).abs() < 1e-9, "{:?}", cc.state());
    }

    #[test]
    fn power_falls_from_20_to_10_dbm_between_50_and_80_percent_busy() {
        for (cbr, dbm) in [
            (0.2, 20.0),
            (0.5, 20.0),
            (0.65, 15.0),
            (0.8, 10.0),
            (0.95, 10.0),
        ] {
            let mut cc = J2945::new(J2945Params::default(), Instant::ZERO);
            // Many windows at the same ratio: the smoothing converges.
            cc.channel_busy(60, 60.0 * cbr);
            let (_, p) = cc.next_bsm(Instant::from_millis(50), &here());
            assert!((p - dbm).abs() < 1e-6, "CBP {cbr}: {p} dBm");
        }
        // One window of 100 % from idle: 50 % smoothed, still full power;
        // the same windows again count once, and nothing new is no step.
        let mut cc = J2945::new(J2945Params::default(), Instant::ZERO);
        cc.channel_busy(1, 1.0);
        cc.channel_busy(1, 1.0);
        cc.channel_busy(0, 0.0);
        assert_eq!(cc.state().1, 0.5);
        cc.channel_busy(2, f64::NAN);
        assert_eq!(cc.state().1, 0.5);
        // Two windows at once, idle: two steps.
        cc.channel_busy(3, 1.0);
        assert_eq!(cc.state().1, 0.125);
    }

    #[test]
    fn a_flood_of_made_up_senders_is_bounded() {
        let mut cc = J2945::new(J2945Params::default(), Instant::ZERO);
        for k in 0..20_000u32 {
            cc.heard(Instant::from_millis(50), NodeId(k), here());
        }
        assert!(cc.heard.len() <= MAX_HEARD);
        let (itt, _) = cc.next_bsm(Instant::from_millis(100), &here());
        assert!(itt <= Duration::from_millis(600));
    }
}
