//! Why the link did not deliver a frame to a node: the counter keys shared
//! by the in-memory medium and the UDP receiver.

use std::borrow::Cow;

use crate::counts::{CounterKey, Counts};
use crate::model::LossReason;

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
