//! Why the link did not deliver a frame to a node: the radio model's
//! decision ([`Delivery`], [`LossReason`]) and the counter keys shared by
//! the in-memory medium and the UDP receiver.

use std::borrow::Cow;

use v2x_node::types::Instant;

use v2x_node::counts::{CounterKey, Counts};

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

/// Why the link did not deliver a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LinkDrop {
    /// Not a link frame (UDP only), by [`crate::FrameError::kind`]:
    /// `link_truncated`, `link_bad_magic`, ...
    Frame(&'static str),
    /// Lost by the radio model, by [`LossReason::kind`].
    Model(LossReason),
    /// The receiver's pending-delivery queue was full: the oldest pending
    /// frame was dropped to make room ([`crate::queue`]).
    QueueFull,
    /// Due, but the UDP transport's output channel to the node was full.
    OutputFull,
    /// Still pending when the transport shut down.
    Shutdown,
    /// A transmit time implausibly far ahead of the receiver's clock (UDP
    /// only).
    TxTimeFuture,
    /// A transmit time implausibly far behind the receiver's clock (UDP
    /// only).
    TxTimePast,
    /// Never offered to the receiver: outside the medium's spatial cut-off
    /// (in process only).
    BeyondCutoff,
}

impl CounterKey for LinkDrop {
    fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed(match self {
            LinkDrop::Frame(kind) => kind,
            LinkDrop::Model(reason) => reason.kind(),
            LinkDrop::QueueFull => "queue_full",
            LinkDrop::OutputFull => "output_full",
            LinkDrop::Shutdown => "shutdown_pending",
            LinkDrop::TxTimeFuture => "link_tx_time_future",
            LinkDrop::TxTimePast => "link_tx_time_past",
            LinkDrop::BeyondCutoff => "beyond_cutoff",
        })
    }
}

/// The link's drops by reason.
pub type LinkDrops = Counts<LinkDrop>;
