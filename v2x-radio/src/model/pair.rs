//! One transmitter-receiver pair of a [`crate::RadioModel`]: its random
//! stream (kept ready within a process budget, else parked at its
//! position), its Gilbert-Elliott state, and the decision of one frame
//! (steps 0 and 3-5 of the model's module docs).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::closed_forms::{gilbert_bad_fraction, mean_rx_power_dbm, nakagami_range_m};
use super::dist::{Fading, JitterDist};
use crate::config::{LinkConfig, LinkModel};
use crate::loss::LossReason;
use crate::propagation::{nakagami_m, pdr_at, pdr_range_m, DISTANCE_EPSILON_M, NAKAGAMI_M_NEAR};
use v2x_node::types::{Instant, NodeId, TxMeta};

/// The random numbers of one frame (step 0 of the module docs).
#[derive(Debug, Clone, Copy)]
pub(super) struct FrameDraws {
    pdr: f64,
    burst: f64,
    transition: f64,
    loss: f64,
    pub(super) jitter_ms: f64,
    /// Nakagami power gain (mean 1), `nakagami` only.
    pub(super) fading: f64,
}

/// State of one transmitter-receiver pair.
#[derive(Debug)]
pub(super) struct PairState {
    /// Shared with every pair that no override touches (most of them), so a
    /// pair costs its random stream and a few words, not a config copy.
    pub(super) config: Arc<LinkConfig>,
    /// The jitter law of `config`: the index of the pair override whose
    /// law it is in [`RadioModel`]'s `pair_jitter`, or `None` for the base
    /// law (the laws are built and checked once, by [`RadioModel::new`]:
    /// a pair holds no copy of one, nor of the fading law).
    pub(super) jitter: Option<usize>,
    /// Its random stream (`ChaCha8`, seeded from the model's seed, on the
    /// stream of the pair's ids), kept ready while the process holds fewer
    /// than [`LIVE_STREAMS`]; otherwise only its position is kept
    /// (`word_pos`) and the stream is rebuilt there for each frame, to the
    /// same numbers (ChaCha seeks exactly).
    pub(super) rng: Option<Box<ChaCha8Rng>>,
    /// The stream's id.
    stream: u64,
    /// Where the stream stands, in 32-bit words, while `rng` is `None`.
    word_pos: u128,
    /// Where its place for a ready stream comes from.
    budget: &'static StreamBudget,
    /// Gilbert-Elliott state: in the bad state.
    bad: bool,
    pub(super) last_delivery: Instant,
    /// When the pair was last asked about, in [`RadioModel`]'s use count.
    pub(super) last_used: u64,
}

impl PairState {
    pub(super) fn new(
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
    pub(super) fn draw(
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
    pub(super) fn step_gilbert(&mut self, d: &FrameDraws) -> bool {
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
    pub(super) fn decide(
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
                if faded < c.sensitivity_dbm || faded - c.noise_floor_dbm < c.capture_db() {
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
pub(super) struct StreamBudget {
    pub(super) held: AtomicUsize,
    max: usize,
}

impl StreamBudget {
    pub(super) const fn new(max: usize) -> Self {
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
pub(super) static STREAMS: StreamBudget = StreamBudget::new(LIVE_STREAMS);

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
