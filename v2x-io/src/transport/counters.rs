//! The transport's counters: the send side, the channel access of
//! `model = "channel"`, and the receiving side's [`RxCounters`].

use std::sync::{Arc, Mutex, MutexGuard};

use super::receiver::RxCounters;

/// `model = "channel"`: the sending side's channel access, and what the
/// node's [`v2x_radio::dot11p::air::Air`] held.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AccessCounters {
    /// Frames that went through channel access.
    pub frames: u64,
    /// Their access delays (µs of the emulation clock): sum and largest.
    pub delay_us_sum: u64,
    /// The largest access delay (µs).
    pub delay_us_max: u64,
    /// Frames heard that were forgotten early ([`v2x_radio::dot11p::air::MAX_HEARD`] held).
    pub heard_evicted: u64,
    /// Frames dropped because [`MAC_QUEUE`] were already waiting for the
    /// medium.
    pub queue_full: u64,
    /// 100 ms windows of its channel busy ratio measured
    /// ([`v2x_radio::dot11p::air::Air::busy_windows`], as the node's loop asks for it).
    pub busy_windows: u64,
    /// Their busy time (µs): the mean busy ratio is this over
    /// `busy_windows` x 100,000.
    pub busy_us: u64,
}

/// The transport's counters: the send side and the [`RxCounters`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    /// Frames sent.
    pub sent: u64,
    /// Frames that could not be sent (oversize or a socket error).
    pub send_errors: u64,
    /// `model = "channel"`: channel access.
    pub access: Option<AccessCounters>,
    /// The receiving side.
    pub rx: RxCounters,
}

impl std::fmt::Display for Counters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent={} send_errors={} {}",
            self.sent, self.send_errors, self.rx
        )
    }
}

/// Counters shared by the sender and the driver, readable at any time.
#[derive(Debug, Clone, Default)]
pub struct SharedCounters(Arc<Mutex<Counters>>);

impl SharedCounters {
    /// A copy of the counters now.
    pub fn snapshot(&self) -> Counters {
        self.lock().clone()
    }

    pub(super) fn lock(&self) -> MutexGuard<'_, Counters> {
        // Counters stay meaningful even if a holder panicked.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}
