//! The radio model, sans-IO and seeded: given a transmission (the link frame
//! header) and the receiver's position, decide whether and when the frame is
//! delivered. One [`RadioModel`] per receiver: a broadcast is lost
//! independently at each receiver, and every transmitter-receiver pair draws
//! from its own random stream, so the outcome of one pair never depends on
//! the traffic of another.
//!
//! # Per pair
//!
//! When a transmitter is first heard, the pair `(tx, rx)` gets
//! - its effective configuration: `[link]` with every matching
//!   `[[link.pairs]]` override applied in order (see [`resolve_pair`]);
//! - its own ChaCha8 stream: key from the seed, stream id `tx << 32 | rx`;
//! - its own Gilbert-Elliott chain, started from its stationary distribution
//!   (so the loss rate is stationary from the first frame);
//! - its own in-order delivery clock (when `reorder` is off).
//!
//! # Per frame, in this order
//!
//! 0. Draw the frame's random numbers, always the same ones in the same
//!    order whatever the frame's fate (PDR uniform, Gilbert-Elliott loss and
//!    transition uniforms, Bernoulli uniform, jitter, then for `nakagami`
//!    the fading gain; the uniforms are `rand`'s, jitter and fading are
//!    `rand_distr` laws, see `model/dist.rs`). So a sweep changes only what
//!    it sweeps: with one seed, the frames lost at `loss = 0.1` are also
//!    lost at `loss = 0.2`, a longer unit disk delivers a superset, and a
//!    larger `jitter_ms` scales the same jitter draws.
//! 1. Step the Gilbert-Elliott chain: the frame takes the loss of the
//!    current state, then the chain moves. It steps once per frame that the
//!    transmitter sends and this receiver is asked about, whether or not an
//!    outage or the range already lost it: the chain models the channel over
//!    time, not over the frames that survived.
//! 2. `ideal`: skip to 6 (no outage, range or loss).
//! 3. Outage: sent in a `[start_s, end_s)` window of scenario time (global
//!    and per pair) -> [`LossReason::Outage`].
//! 4. Range (thresholds within [`DISTANCE_EPSILON_M`]): `unit-disk`
//!    delivers iff `distance <= range_m`; `pdr-table`
//!    beyond the table's reach is [`LossReason::OutOfRange`], otherwise lost
//!    with probability `1 - pdr(distance)` ([`LossReason::Pdr`]);
//!    `nakagami` beyond [`nakagami_range_m`] is out of range, otherwise the
//!    faded power is drawn and lost below `sensitivity_dbm`
//!    ([`LossReason::BelowSensitivity`]).
//! 5. Gilbert-Elliott ([`LossReason::Burst`]), then Bernoulli `loss`
//!    ([`LossReason::Random`]).
//! 6. Latency: `tx_time + latency_ms + jitter`, rounded to the microsecond;
//!    with `reorder = false`, made non-decreasing per pair.
//!
//! The received power reported with a delivery is the faded power for
//! `nakagami` and `channel` and the mean log-distance power for every other
//! model (the pcap writer puts it in radiotap).
//!
//! `channel` decides each pair as `nakagami` does (its reach, then the faded
//! power below `sensitivity_dbm` or short of the capture threshold over the
//! noise floor is [`LossReason::BelowSensitivity`]); the in-memory medium
//! then adds what one pair cannot know: the other transmissions on air
//! ([`LossReason::Collision`], [`LossReason::HalfDuplex`]) and channel
//! access ([`crate::dot11p`]).

mod closed_forms;
mod dist;
mod pair;
mod stream;

use std::collections::HashMap;
use std::sync::Arc;

pub use self::closed_forms::{
    channel_cutoff_m, gilbert_bad_fraction, gilbert_stationary_loss, mean_rx_power_dbm, nakagami_m,
    nakagami_range_m, pdr_at, pdr_range_m,
};
use self::dist::{Fading, JitterDist};
use self::pair::PairState;
use self::stream::StreamKey;
use crate::idhash::IdHashBuilder;
use crate::loss::Delivery;
#[cfg(doc)]
use crate::loss::LossReason;

use crate::config::{ConfigError, LinkConfig, LinkModel};
pub use crate::propagation::{
    DISTANCE_EPSILON_M, NAKAGAMI_MARGIN_DB, NAKAGAMI_M_FAR, NAKAGAMI_M_NEAR, NAKAGAMI_SWITCH_M,
};
use v2x_node::types::{GeoPos, Instant, NodeId, TxMeta};

/// The effective `[link]` configuration of the pair `(tx, rx)`: `config`
/// with each `pairs` entry whose `tx` and `rx` match (a missing side matches
/// every node) applied in order, later entries winning; outages of matching
/// entries are added to the global ones. The result has no `pairs`.
pub fn resolve_pair(config: &LinkConfig, tx: NodeId, rx: NodeId) -> LinkConfig {
    let mut out = config.clone();
    out.pairs = Vec::new();
    for p in &config.pairs {
        if p.tx.is_some_and(|t| t != tx.0) || p.rx.is_some_and(|r| r != rx.0) {
            continue;
        }
        if let Some(v) = p.range_m {
            out.range_m = v;
        }
        if let Some(v) = p.latency_ms {
            out.latency_ms = v;
        }
        if let Some(v) = p.jitter_ms {
            out.jitter_ms = v;
        }
        if let Some(v) = p.loss {
            out.loss = v;
        }
        if let Some(g) = p.gilbert {
            out.gilbert = Some(g);
        }
        out.outages.extend_from_slice(&p.outages);
    }
    out
}

/// The radio model of one receiver.
/// Why a radio model cannot be built for `link.model = "ideal"`.
pub const IDEAL_HAS_NO_RADIO: &str = "\"ideal\" is ideal information: the link is bypassed and \
the OBU is handed the true queue (v2x run and v2x sweep only), so there is no radio to model; \
for a link that delivers every frame use model = \"unit-disk\" with a range_m beyond the road";

#[derive(Debug, Clone)]
pub struct RadioModel {
    config: LinkConfig,
    /// `config` without its pair overrides: the effective configuration of
    /// every pair no override names.
    base: Arc<LinkConfig>,
    /// The jitter law of `base`.
    base_jitter: JitterDist,
    /// The jitter law of each pair override that sets `jitter_ms`, by index.
    pair_jitter: Vec<Option<JitterDist>>,
    fading: Fading,
    seed: u64,
    receiver: NodeId,
    epoch: Instant,
    pairs: HashMap<NodeId, PairState, IdHashBuilder>,
    /// Its pairs' stream key (from `seed`).
    key: StreamKey,
    /// Frames decided so far (the pairs' use clock).
    uses: u64,
    /// Pair states forgotten to stay within [`MAX_PAIRS`].
    evicted: u64,
}

/// Transmitters whose pair state a receiver keeps at most. A header can
/// name any sender id, so a flood of made-up ids must not grow the state
/// without bound: when a new transmitter would exceed this, the half of the
/// pairs used least recently are forgotten (counted,
/// [`RadioModel::evicted_pairs`]); a forgotten pair that transmits again
/// starts afresh from its seed. Genuine neighbours, heard every 100 ms,
/// stay among the recently used; no scenario here has this many in range.
pub const MAX_PAIRS: usize = 8192;

impl RadioModel {
    /// A model for `receiver` with the scenario's time zero at `epoch`
    /// (outages are given in scenario seconds).
    pub fn new(
        config: &LinkConfig,
        seed: u64,
        receiver: NodeId,
        epoch: Instant,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        if config.model == LinkModel::Ideal {
            return Err(ConfigError {
                key: "model".into(),
                problem: IDEAL_HAS_NO_RADIO.into(),
            });
        }
        // Every law a pair can draw from, built (and so checked) here: a
        // pair's `jitter_ms` is the base one or that of the last matching
        // override that sets it, and the jitter kind is not overridable.
        let base_jitter = JitterDist::new(config.jitter, config.jitter_ms, "jitter_ms")?;
        let pair_jitter = config
            .pairs
            .iter()
            .enumerate()
            .map(|(i, p)| {
                p.jitter_ms
                    .map(|v| JitterDist::new(config.jitter, v, &format!("pairs[{i}].jitter_ms")))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        let base = LinkConfig {
            pairs: Vec::new(),
            ..config.clone()
        };
        Ok(RadioModel {
            config: config.clone(),
            base: Arc::new(base),
            base_jitter,
            pair_jitter,
            fading: Fading::new(NAKAGAMI_M_NEAR, NAKAGAMI_M_FAR)?,
            seed,
            receiver,
            epoch,
            pairs: HashMap::default(),
            key: StreamKey::new(seed),
            uses: 0,
            evicted: 0,
        })
    }

    /// Pair states held.
    pub fn pairs(&self) -> usize {
        self.pairs.len()
    }

    /// Pair states forgotten so far to stay within [`MAX_PAIRS`].
    pub fn evicted_pairs(&self) -> u64 {
        self.evicted
    }

    /// Whether the pair (`tx`, this receiver) has state now.
    pub fn has_pair(&self, tx: NodeId) -> bool {
        self.pairs.contains_key(&tx)
    }

    /// Forgets the least recently used half of the pairs.
    fn evict_older_half(&mut self) {
        let mut ages: Vec<u64> = self.pairs.values().map(|p| p.last_used).collect();
        let mid = ages.len() / 2;
        let (_, cut, _) = ages.select_nth_unstable(mid);
        let cut = *cut;
        let before = self.pairs.len();
        self.pairs.retain(|_, p| p.last_used > cut);
        self.evicted += (before - self.pairs.len()) as u64;
    }

    /// The receiving node.
    pub fn receiver(&self) -> NodeId {
        self.receiver
    }

    /// The `[link]` configuration the model was built from.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    /// The seed its streams derive from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The effective configuration of the pair (`tx`, this receiver).
    pub fn pair_config(&self, tx: NodeId) -> LinkConfig {
        match self.pairs.get(&tx) {
            Some(p) => (*p.config).clone(),
            None => resolve_pair(&self.config, tx, self.receiver),
        }
    }

    /// Beyond this distance nothing is ever delivered (the in-memory
    /// medium's spatial cut-off), for every pair, not only this receiver's:
    /// infinite for `ideal`; for `unit-disk` the largest `range_m` of
    /// `[link]` and its pair overrides; for `pdr-table` [`pdr_range_m`]; for
    /// `nakagami` [`nakagami_range_m`] at the configured `tx_power_dbm` (a
    /// frame whose header claims more power reaches further).
    pub fn max_range_m(&self) -> f64 {
        let c = &self.config;
        match c.model {
            LinkModel::Ideal => f64::INFINITY,
            LinkModel::UnitDisk => c
                .pairs
                .iter()
                .filter_map(|p| p.range_m)
                .fold(c.range_m, f64::max),
            LinkModel::PdrTable => pdr_range_m(&c.pdr_table),
            LinkModel::Nakagami => nakagami_range_m(c, c.tx_power_dbm),
            LinkModel::Channel => channel_cutoff_m(c, c.tx_power_dbm),
        }
    }

    /// Decides the fate of `tx` at this receiver, standing at `rx_pos`
    /// (module docs for the order of decisions). Everything follows from the
    /// header: `now` (when the datagram arrived) does not enter the decision,
    /// and the delivery time is `tx.tx_time` plus the latency, which a
    /// caller may find already past. Only a frame whose transmit time is not
    /// after `now` moves the pair's in-order delivery clock.
    pub fn deliver(&mut self, now: Instant, tx: &TxMeta, rx_pos: &GeoPos) -> Delivery {
        self.deliver_with_power(now, tx, rx_pos).0
    }

    /// As [`RadioModel::deliver`], with the power (dBm) the frame arrives
    /// with whatever its fate: faded for `nakagami` and `channel`, the mean
    /// log-distance power otherwise. The `channel` medium needs it for the
    /// frames a receiver loses too: they still interfere and are sensed.
    pub fn deliver_with_power(
        &mut self,
        now: Instant,
        tx: &TxMeta,
        rx_pos: &GeoPos,
    ) -> (Delivery, f64) {
        let distance = tx.position.distance_m(rx_pos);
        let t_s = (tx.tx_time.micros() as f64 - self.epoch.micros() as f64) / 1e6;
        if self.pairs.len() >= MAX_PAIRS && !self.pairs.contains_key(&tx.sender) {
            self.evict_older_half();
        }
        self.uses += 1;
        let uses = self.uses;
        let (config, base, key, rx) = (&self.config, &self.base, &self.key, self.receiver);
        let pair_jitter = &self.pair_jitter;
        let pair = self.pairs.entry(tx.sender).or_insert_with(|| {
            let matching = || {
                config
                    .pairs
                    .iter()
                    .zip(pair_jitter)
                    .enumerate()
                    .filter(|(_, (p, _))| {
                        p.tx.is_none_or(|t| t == tx.sender.0) && p.rx.is_none_or(|r| r == rx.0)
                    })
            };
            let effective = if matching().next().is_some() {
                Arc::new(resolve_pair(config, tx.sender, rx))
            } else {
                Arc::clone(base)
            };
            // As in `resolve_pair`, the last override that sets it wins.
            let jitter = matching()
                .filter(|(_, (_, j))| j.is_some())
                .map(|(k, _)| k as u32)
                .next_back();
            PairState::new(effective, jitter, key, tx.sender, rx)
        });
        pair.last_used = uses;
        let jitter = pair
            .jitter
            .and_then(|k| pair_jitter[k as usize].as_ref())
            .unwrap_or(&self.base_jitter);
        let draws = pair.draw(distance, jitter, &self.fading, key);
        let burst = pair.step_gilbert(&draws);
        let power_dbm = match pair.decide(&draws, burst, t_s, tx, distance) {
            Ok(p) => p,
            Err(reason) => {
                let mut p = mean_rx_power_dbm(&pair.config, tx.tx_power_dbm, distance);
                if matches!(pair.config.model, LinkModel::Nakagami | LinkModel::Channel) {
                    p += 10.0 * draws.fading.log10();
                }
                return (Delivery::Drop(reason), p);
            }
        };
        let latency_us = ((pair.config.latency_ms + draws.jitter_ms) * 1000.0).round();
        let mut at = Instant(tx.tx_time.micros().saturating_add(latency_us as u64));
        // In-order delivery per pair, but only frames that cannot come from
        // the future move the pair's delivery clock: a frame stamped ahead of
        // the receiver's clock (a skewed or spoofed header under a genuine
        // sender's id) would otherwise hold back every later genuine frame
        // of that sender (issue 13). In process `now` is the transmit time.
        if !pair.config.reorder {
            at = at.max(pair.last_delivery);
            if tx.tx_time <= now {
                pair.last_delivery = at;
            }
        }
        (
            Delivery::Deliver {
                at,
                rx_power_dbm: Some(power_dbm),
            },
            power_dbm,
        )
    }
}

#[cfg(test)]
mod tests;
