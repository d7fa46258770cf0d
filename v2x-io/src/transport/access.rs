//! `model = "channel"` between processes: a node's channel access, a task
//! that takes the frames it is handed in order and sends each when the
//! medium its receiving side hears allows
//! ([`v2x_radio::dot11p::air::Air`]).

use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use v2x_node::types::{Instant, TxMeta};

use super::clock::{hold_until, Clock};
use super::counters::AccessCounters;
use super::receiver::SharedAir;
use super::socket::UdpSender;

/// Frames a node's channel access holds at most (its EDCA queue); more are
/// dropped and counted ([`AccessCounters::queue_full`]).
pub const MAC_QUEUE: usize = 64;

/// A frame waiting for the medium.
#[derive(Debug)]
pub(super) struct Queued {
    pub(super) meta: TxMeta,
    pub(super) wsm: Vec<u8>,
    /// When the node handed it over (the emulation clock).
    pub(super) handed: Instant,
}

/// `model = "channel"`: the node's channel access, a task that takes the
/// frames it is handed in order and sends each when the medium it hears
/// allows ([`run_access`]).
#[derive(Debug)]
pub(super) struct Access {
    pub(super) air: SharedAir,
    pub(super) queue: mpsc::Sender<Queued>,
    pub(super) task: JoinHandle<()>,
    /// Frames dropped with [`MAC_QUEUE`] waiting.
    pub(super) queue_full: u64,
}

impl Access {
    pub(super) fn counters(&self) -> AccessCounters {
        Self::counters_of(&self.air, self.queue_full)
    }

    fn counters_of(air: &SharedAir, queue_full: u64) -> AccessCounters {
        let a = air.lock();
        let (frames, sum, max) = a.access_totals();
        let (busy_windows, busy_us) = a.busy_measured();
        AccessCounters {
            busy_windows,
            busy_us,
            frames,
            delay_us_sum: sum,
            delay_us_max: max,
            heard_evicted: a.evicted(),
            queue_full,
        }
    }

    /// Sends what waits, then stops; the counters after.
    pub(super) async fn finish(self) -> AccessCounters {
        let Access {
            air,
            queue,
            task,
            queue_full,
        } = self;
        drop(queue);
        if let Err(e) = task.await {
            tracing::error!(error = %e, "the channel access task failed");
        }
        Self::counters_of(&air, queue_full)
    }
}

/// The channel access task: per frame, from its handover,
/// [`air::Air::access`] (which waits for the node's previous frame too); then waits for that
/// start, re-checked with [`air::Air::defer`] against what was heard
/// meanwhile, stamps the link frame with it and sends. The node's own loop
/// never waits for the medium.
pub(super) async fn run_access(
    mut queue: mpsc::Receiver<Queued>,
    air: SharedAir,
    clock: Clock,
    spin: std::time::Duration,
    mut sender: UdpSender,
) {
    while let Some(q) = queue.recv().await {
        let from = clock.now().max(q.handed).micros();
        let mut start = air.lock().access(from);
        // Frames heard while waiting can keep the medium busy.
        for _ in 0..8 {
            let at = Instant::from_micros(start);
            if at > clock.now() {
                hold_until(clock.mono_at(at), spin).await;
            }
            let again = air.lock().defer(start);
            if again == start {
                break;
            }
            start = again;
        }
        {
            let mut a = air.lock();
            let end = start + a.airtime_us(q.wsm.len());
            a.transmitted(q.handed.micros(), start, end);
        }
        let meta = TxMeta {
            tx_time: Instant::from_micros(start),
            ..q.meta
        };
        // Failures are counted by the sender.
        let _ = sender.send(&meta, &q.wsm).await;
    }
}
