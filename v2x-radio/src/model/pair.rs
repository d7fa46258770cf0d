//! One transmitter-receiver pair of a [`crate::RadioModel`]: its place in
//! its random stream ([`super::stream`]), its Gilbert-Elliott state, and
//! the decision of one frame (steps 0 and 3-5 of the model's module docs).

use std::sync::Arc;

use rand::Rng;

use super::closed_forms::{gilbert_bad_fraction, mean_rx_power_dbm, nakagami_range_m};
use super::dist::{Fading, JitterDist};
use super::stream::{Stream, StreamKey};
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
#[derive(Debug, Clone)]
pub(super) struct PairState {
    /// Shared with every pair that no override touches (most of them), so a
    /// pair costs its random stream and a few words, not a config copy.
    pub(super) config: Arc<LinkConfig>,
    /// The jitter law of `config`: the index of the pair override whose
    /// law it is in [`RadioModel`]'s `pair_jitter`, or `None` for the base
    /// law (the laws are built and checked once, by [`RadioModel::new`]:
    /// a pair holds no copy of one, nor of the fading law).
    pub(super) jitter: Option<u32>,
    /// Its random stream's id (`tx << 32 | rx`; the key is the model's).
    stream: u64,
    /// Where the stream stands, in 32-bit words.
    pub(super) word_pos: u64,
    /// Gilbert-Elliott state: in the bad state.
    bad: bool,
    pub(super) last_delivery: Instant,
    /// When the pair was last asked about, in [`RadioModel`]'s use count.
    pub(super) last_used: u64,
}

impl PairState {
    pub(super) fn new(
        config: Arc<LinkConfig>,
        jitter: Option<u32>,
        key: &StreamKey,
        tx: NodeId,
        rx: NodeId,
    ) -> Self {
        let stream = u64::from(tx.0) << 32 | u64::from(rx.0);
        let mut rng = Stream::at(key, stream, 0);
        let start: f64 = rng.gen();
        let bad = config
            .gilbert
            .is_some_and(|g| start < gilbert_bad_fraction(&g));
        PairState {
            config,
            jitter,
            stream,
            word_pos: rng.pos(),
            bad,
            last_delivery: Instant::ZERO,
            last_used: 0,
        }
    }

    /// The frame's draws, `jitter` being the pair's jitter law, `fading`
    /// the model's fading law and `key` the model's stream key.
    pub(super) fn draw(
        &mut self,
        distance_m: f64,
        jitter: &JitterDist,
        fading: &Fading,
        key: &StreamKey,
    ) -> FrameDraws {
        let mut rng = Stream::at(key, self.stream, self.word_pos);
        let draws = Self::draws(&mut rng, &self.config, distance_m, jitter, fading);
        self.word_pos = rng.pos();
        draws
    }

    fn draws(
        rng: &mut Stream<'_>,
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
