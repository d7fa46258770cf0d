//! The radio model, sans-IO and seeded: given a transmission (the link frame
//! header) and the receiver's position, decide whether and when the frame is
//! delivered. One [`RadioModel`] per receiver: a broadcast is lost
//! independently at each receiver, and every transmitter-receiver pair draws
//! from its own random stream, so the outcome of one pair never depends on
//! the traffic of another.

use std::collections::HashMap;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{ConfigError, LinkConfig, LinkModel};
use crate::types::{GeoPos, Instant, NodeId, TxMeta};

/// Why the model dropped a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LossReason {
    /// Beyond the unit disk (or the PDR table's last point).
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
        /// Modelled received power (dBm), where the model has one.
        rx_power_dbm: Option<f64>,
    },
    /// Lost.
    Drop(LossReason),
}

/// Per transmitter state at one receiver.
#[derive(Debug)]
struct PairState {
    rng: ChaCha8Rng,
    last_delivery: Instant,
}

/// The radio model of one receiver.
#[derive(Debug)]
pub struct RadioModel {
    config: LinkConfig,
    seed: u64,
    receiver: NodeId,
    epoch: Instant,
    pairs: HashMap<NodeId, PairState>,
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
        Ok(RadioModel {
            config: config.clone(),
            seed,
            receiver,
            epoch,
            pairs: HashMap::new(),
        })
    }

    /// The receiving node.
    pub fn receiver(&self) -> NodeId {
        self.receiver
    }

    /// Beyond this distance nothing is ever delivered (the in-memory
    /// medium's spatial cut-off); infinite for the ideal model.
    pub fn max_range_m(&self) -> f64 {
        match self.config.model {
            LinkModel::Ideal => f64::INFINITY,
            _ => self.config.range_m,
        }
    }

    fn pair(&mut self, tx: NodeId) -> &mut PairState {
        let (seed, rx) = (self.seed, self.receiver);
        self.pairs.entry(tx).or_insert_with(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(u64::from(tx.0) << 32 | u64::from(rx.0));
            PairState {
                rng,
                last_delivery: Instant::ZERO,
            }
        })
    }

    /// Decides the fate of `tx` at this receiver, standing at `rx_pos`.
    pub fn deliver(&mut self, _now: Instant, tx: &TxMeta, rx_pos: &GeoPos) -> Delivery {
        let distance = tx.position.distance_m(rx_pos);
        let t_s = tx.tx_time.saturating_since(self.epoch).as_secs_f64();
        let config = self.config.clone();
        if config
            .outages
            .iter()
            .any(|o| t_s >= o.start_s && t_s < o.end_s)
        {
            return Delivery::Drop(LossReason::Outage);
        }
        if config.model != LinkModel::Ideal && distance > config.range_m {
            return Delivery::Drop(LossReason::OutOfRange);
        }
        let pair = self.pair(tx.sender);
        if config.model != LinkModel::Ideal && config.loss > 0.0 && pair.rng.gen_bool(config.loss) {
            return Delivery::Drop(LossReason::Random);
        }
        let jitter = if config.jitter_ms > 0.0 {
            pair.rng.gen_range(0.0..config.jitter_ms)
        } else {
            0.0
        };
        let latency = Duration::from_secs_f64((config.latency_ms + jitter) / 1000.0);
        let mut at = tx.tx_time + latency;
        if !config.reorder {
            at = at.max(pair.last_delivery);
            pair.last_delivery = at;
        }
        Delivery::Deliver {
            at,
            rx_power_dbm: None,
        }
    }
}
