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
//! access ([`crate::channel`]).

mod closed_forms;
mod dist;

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use self::closed_forms::{
    channel_cutoff_m, gilbert_bad_fraction, gilbert_stationary_loss, mean_rx_power_dbm, nakagami_m,
    nakagami_range_m, pdr_at, pdr_range_m,
};
use self::dist::{Fading, JitterDist};

use crate::config::{ConfigError, LinkConfig, LinkModel};
use crate::types::{GeoPos, Instant, NodeId, TxMeta};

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

/// Why the model dropped a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LossReason {
    /// Beyond the unit disk (or the PDR table's or the Nakagami model's reach).
    OutOfRange,
    /// Lost by the distance-dependent delivery ratio.
    Pdr,
    /// Received power below sensitivity (path loss and fading).
    BelowSensitivity,
    /// Independent (Bernoulli) loss.
    Random,
    /// Gilbert-Elliott loss.
    Burst,
    /// Inside a scheduled outage.
    Outage,
    /// `channel`: the SINR over the frame's airtime fell below the capture
    /// threshold because other frames overlapped it at the receiver.
    Collision,
    /// `channel`: the receiver was itself transmitting during part of the
    /// frame (a radio is half duplex). Counted apart from `collision`.
    HalfDuplex,
}

impl LossReason {
    /// A short, stable name for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            LossReason::OutOfRange => "out_of_range",
            LossReason::Pdr => "pdr",
            LossReason::BelowSensitivity => "below_sensitivity",
            LossReason::Random => "random_loss",
            LossReason::Burst => "burst_loss",
            LossReason::Outage => "outage",
            LossReason::Collision => "collision",
            LossReason::HalfDuplex => "half_duplex",
        }
    }
}

/// The model's decision for one frame at one receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Delivery {
    /// Deliver at `at` (transmit time plus latency).
    Deliver {
        /// Delivery time.
        at: Instant,
        /// Modelled received power (dBm): faded for `nakagami`, the mean
        /// log-distance power otherwise.
        rx_power_dbm: Option<f64>,
    },
    /// Lost.
    Drop(LossReason),
}

impl Delivery {
    /// The delivery time, if delivered.
    pub fn at(&self) -> Option<Instant> {
        match self {
            Delivery::Deliver { at, .. } => Some(*at),
            Delivery::Drop(_) => None,
        }
    }

    /// Whether the frame is delivered.
    pub fn is_delivered(&self) -> bool {
        matches!(self, Delivery::Deliver { .. })
    }

    /// Why it was lost, if lost.
    pub fn loss_reason(&self) -> Option<LossReason> {
        match self {
            Delivery::Deliver { .. } => None,
            Delivery::Drop(r) => Some(*r),
        }
    }
}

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

/// The random numbers of one frame (step 0 of the module docs).
#[derive(Debug, Clone, Copy)]
struct FrameDraws {
    pdr: f64,
    burst: f64,
    transition: f64,
    loss: f64,
    jitter_ms: f64,
    /// Nakagami power gain (mean 1), `nakagami` only.
    fading: f64,
}

/// State of one transmitter-receiver pair.
#[derive(Debug)]
struct PairState {
    /// Shared with every pair that no override touches (most of them), so a
    /// pair costs its random stream and a few words, not a config copy.
    config: Arc<LinkConfig>,
    /// The jitter law of `config`: the index of the pair override whose
    /// law it is in [`RadioModel`]'s `pair_jitter`, or `None` for the base
    /// law (the laws are built and checked once, by [`RadioModel::new`]:
    /// a pair holds no copy of one, nor of the fading law).
    jitter: Option<usize>,
    /// Its random stream (`ChaCha8`, seeded from the model's seed, on the
    /// stream of the pair's ids), kept ready while the process holds fewer
    /// than [`LIVE_STREAMS`]; otherwise only its position is kept
    /// (`word_pos`) and the stream is rebuilt there for each frame, to the
    /// same numbers (ChaCha seeks exactly).
    rng: Option<Box<ChaCha8Rng>>,
    /// The stream's id.
    stream: u64,
    /// Where the stream stands, in 32-bit words, while `rng` is `None`.
    word_pos: u128,
    /// Where its place for a ready stream comes from.
    budget: &'static StreamBudget,
    /// Gilbert-Elliott state: in the bad state.
    bad: bool,
    last_delivery: Instant,
    /// When the pair was last asked about, in [`RadioModel`]'s use count.
    last_used: u64,
}

impl PairState {
    fn new(
        config: Arc<LinkConfig>,
        jitter: Option<usize>,
        seed: u64,
        tx: NodeId,
        rx: NodeId,
        budget: &'static StreamBudget,
    ) -> Self {
        let stream = u64::from(tx.0) << 32 | u64::from(rx.0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        let start: f64 = rng.gen();
        let bad = config
            .gilbert
            .is_some_and(|g| start < gilbert_bad_fraction(&g));
        PairState {
            config,
            jitter,
            word_pos: rng.get_word_pos(),
            rng: budget.reserve().then(|| Box::new(rng)),
            stream,
            budget,
            bad,
            last_delivery: Instant::ZERO,
            last_used: 0,
        }
    }

    /// The frame's draws, `jitter` being the pair's jitter law, `fading`
    /// the model's fading law and `seed` the model's seed.
    fn draw(
        &mut self,
        distance_m: f64,
        jitter: &JitterDist,
        fading: &Fading,
        seed: u64,
    ) -> FrameDraws {
        if self.rng.is_none() {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(self.stream);
            rng.set_word_pos(self.word_pos);
            if self.budget.reserve() {
                // Room again: ready from now on.
                self.rng = Some(Box::new(rng));
            } else {
                let draws = Self::draws(&mut rng, &self.config, distance_m, jitter, fading);
                self.word_pos = rng.get_word_pos();
                return draws;
            }
        }
        let rng = self.rng.as_deref_mut().expect("a ready stream");
        Self::draws(rng, &self.config, distance_m, jitter, fading)
    }

    fn draws(
        rng: &mut ChaCha8Rng,
        config: &LinkConfig,
        distance_m: f64,
        jitter: &JitterDist,
        fading: &Fading,
    ) -> FrameDraws {
        let pdr = rng.gen();
        let burst = rng.gen();
        let transition = rng.gen();
        let loss = rng.gen();
        let jitter_ms = jitter.sample(rng);
        let fading = if matches!(config.model, LinkModel::Nakagami | LinkModel::Channel) {
            let gain = fading.sample(rng, nakagami_m(distance_m) == NAKAGAMI_M_NEAR);
            if config.fading {
                gain
            } else {
                1.0
            }
        } else {
            1.0
        };
        FrameDraws {
            pdr,
            burst,
            transition,
            loss,
            jitter_ms,
            fading,
        }
    }

    /// Whether the chain loses this frame; then steps it.
    fn step_gilbert(&mut self, d: &FrameDraws) -> bool {
        let Some(g) = self.config.gilbert else {
            return false;
        };
        let lost = d.burst < if self.bad { g.loss_bad } else { g.loss_good };
        self.bad = if self.bad {
            d.transition >= g.p_bad_good
        } else {
            d.transition < g.p_good_bad
        };
        lost
    }

    /// Steps 3-5 of the module docs: `Err` if lost, else the power to report.
    fn decide(
        &self,
        d: &FrameDraws,
        burst: bool,
        t_s: f64,
        tx: &TxMeta,
        distance: f64,
    ) -> Result<f64, LossReason> {
        let c = &self.config;
        let mean_dbm = mean_rx_power_dbm(c, tx.tx_power_dbm, distance);
        if c.outages.iter().any(|o| t_s >= o.start_s && t_s < o.end_s) {
            return Err(LossReason::Outage);
        }
        let power_dbm = match c.model {
            LinkModel::Ideal => mean_dbm,
            LinkModel::UnitDisk => {
                if distance > c.range_m + DISTANCE_EPSILON_M {
                    return Err(LossReason::OutOfRange);
                }
                mean_dbm
            }
            LinkModel::PdrTable => {
                if distance > pdr_range_m(&c.pdr_table) + DISTANCE_EPSILON_M {
                    return Err(LossReason::OutOfRange);
                }
                if d.pdr >= pdr_at(&c.pdr_table, distance) {
                    return Err(LossReason::Pdr);
                }
                mean_dbm
            }
            LinkModel::Nakagami => {
                if distance > nakagami_range_m(c, tx.tx_power_dbm) + DISTANCE_EPSILON_M {
                    return Err(LossReason::OutOfRange);
                }
                let faded = mean_dbm + 10.0 * d.fading.log10();
                if faded < c.sensitivity_dbm {
                    return Err(LossReason::BelowSensitivity);
                }
                faded
            }
            // As `nakagami`, and the frame must also clear the capture
            // threshold against the noise alone: a frame noise loses is
            // below sensitivity; only interference makes a collision (the
            // medium decides that, at the end of the frame's airtime).
            LinkModel::Channel => {
                if distance > nakagami_range_m(c, tx.tx_power_dbm) + DISTANCE_EPSILON_M {
                    return Err(LossReason::OutOfRange);
                }
                let faded = mean_dbm + 10.0 * d.fading.log10();
                if faded < c.sensitivity_dbm
                    || faded - c.noise_floor_dbm < crate::channel::capture_db(c)
                {
                    return Err(LossReason::BelowSensitivity);
                }
                faded
            }
        };
        if burst {
            return Err(LossReason::Burst);
        }
        if d.loss < c.loss {
            return Err(LossReason::Random);
        }
        Ok(power_dbm)
    }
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
    pairs: HashMap<NodeId, PairState>,
    /// Where its pairs' places for ready streams come from ([`STREAMS`]).
    budget: &'static StreamBudget,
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

/// Pair streams the process keeps ready, over all its receivers (each a
/// ChaCha8 state with its 64-word buffer: 336 B on the heap, 22 MB in
/// all). A pair created beyond keeps only its position in its stream, and
/// the stream is rebuilt there for each frame, to the same numbers (so no
/// output depends on the budget): about 0.1 µs more per frame, where
/// 1000 cars that decode all hold a million pairs (`scale.toml`, 2 s: a
/// peak of 269 MiB instead of 790 MiB with every stream ready, for CPU
/// within the run-to-run spread; BENCHMARKS.md). Runs within the budget
/// (up to about 250 cars that decode all) cost nothing more.
pub const LIVE_STREAMS: usize = 65_536;

/// A bound on the ready pair streams held at once.
#[derive(Debug)]
struct StreamBudget {
    held: AtomicUsize,
    max: usize,
}

impl StreamBudget {
    const fn new(max: usize) -> Self {
        StreamBudget {
            held: AtomicUsize::new(0),
            max,
        }
    }

    /// Takes a place for a ready stream, if one is free.
    fn reserve(&self) -> bool {
        self.held
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| {
                (n < self.max).then_some(n + 1)
            })
            .is_ok()
    }

    fn release(&self) {
        self.held.fetch_sub(1, Ordering::Relaxed);
    }
}

/// The process's [`LIVE_STREAMS`].
static STREAMS: StreamBudget = StreamBudget::new(LIVE_STREAMS);

impl Drop for PairState {
    fn drop(&mut self) {
        if self.rng.is_some() {
            self.budget.release();
        }
    }
}

impl Clone for PairState {
    /// A copy with its own place for a ready stream, or parked at the same
    /// position when none is free.
    fn clone(&self) -> Self {
        let rng = self
            .rng
            .as_ref()
            .filter(|_| self.budget.reserve())
            .map(|r| Box::new(ChaCha8Rng::clone(r)));
        PairState {
            config: Arc::clone(&self.config),
            jitter: self.jitter,
            word_pos: self
                .rng
                .as_ref()
                .map_or(self.word_pos, |r| r.get_word_pos()),
            rng,
            stream: self.stream,
            budget: self.budget,
            bad: self.bad,
            last_delivery: self.last_delivery,
            last_used: self.last_used,
        }
    }
}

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
            pairs: HashMap::new(),
            budget: &STREAMS,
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
        let (config, base, seed, rx, budget) = (
            &self.config,
            &self.base,
            self.seed,
            self.receiver,
            self.budget,
        );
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
                .map(|(k, _)| k)
                .next_back();
            PairState::new(effective, jitter, seed, tx.sender, rx, budget)
        });
        pair.last_used = uses;
        let jitter = pair
            .jitter
            .and_then(|k| pair_jitter[k].as_ref())
            .unwrap_or(&self.base_jitter);
        let draws = pair.draw(distance, jitter, &self.fading, seed);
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
