//! The receiving side of the UDP transport, sans-IO: check a datagram's
//! link frame (once: the node above gets typed fields and the WSM), apply
//! this node's [`RadioModel`], hold the frame in the bounded
//! [`DeliveryQueue`] until its delivery time, hand it out in delivery-time
//! order. No socket and no clock: the tokio driver in [`super`] (and the
//! unit tests below) pass `now` in, as quinn-proto does.
//!
//! Every datagram handed to [`Receiver::handle_datagram`] ends in exactly one
//! bucket, so at any time
//! `received == own + delivered + dropped_total() + pending`.

use std::fmt;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use bytes::Bytes;

use v2x_node::node::RxInfo;
use v2x_node::types::{GeoPos, Instant, NodeId};
use v2x_radio::config::LinkModel;
use v2x_radio::frame::{FrameError, LinkFrame};
use v2x_radio::loss::{Delivery, LossReason};
use v2x_radio::loss::{LinkDrop, LinkDrops};
use v2x_radio::model::RadioModel;
use v2x_radio::queue::{DeliveryQueue, QueueLimits};

use v2x_radio::dot11p::air::{Air, OnAir};

/// The channel a node hears ([`Air`]), shared by its receiving side (which
/// records what it hears and decides each frame) and its sending side
/// (channel access, its own transmissions).
#[derive(Debug, Clone)]
pub struct SharedAir(Arc<Mutex<Air>>);

impl SharedAir {
    /// Locks it (the state stays meaningful if a holder panicked).
    pub fn lock(&self) -> MutexGuard<'_, Air> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

pub use v2x_radio::queue::DEFAULT_MAX_PENDING_BYTES;

/// A frame the link delivers to the node above it.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivered {
    /// What the link tells the node (`info.at`: the scheduled delivery
    /// time, `tx_time` plus the modelled latency).
    pub info: RxInfo,
    /// The WSM (a zero-copy slice of the received datagram).
    pub wsm: Bytes,
    /// When the datagram came off the socket.
    pub received_at: Instant,
}

impl Delivered {
    /// How much later than its scheduled time the datagram arrived (zero
    /// when it arrived in time and was held until `at`).
    pub fn late_by(&self) -> Duration {
        self.received_at.saturating_since(self.info.at)
    }
}

/// Why a received datagram was not delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DropReason {
    /// Not a link frame this code understands.
    #[error("malformed link frame: {0}")]
    Frame(#[from] FrameError),
    /// Lost by the radio model (range, loss, outage, ...).
    #[error("lost by the radio model: {}", .0.kind())]
    Model(LossReason),
    /// Due, but the caller's output channel was full: the due frame is
    /// dropped, what the channel holds is kept.
    #[error("output channel full")]
    OutputFull,
    /// A transmit time more than [`MAX_TX_AHEAD`] after the receiver's
    /// clock: not a frame any sender on the shared clock can have sent
    /// (a corrupted or forged header), refused so that it cannot sit in the
    /// pending queue until its "delivery time".
    #[error("transmit time in the future")]
    TxTimeFuture,
    /// A transmit time more than [`MAX_TX_BEHIND`] before the receiver's
    /// clock: no sender on the shared clock sends a frame that old (a
    /// corrupted header, or a frame held back that long), refused rather
    /// than delivered "late" by an absurd amount.
    #[error("transmit time too far in the past")]
    TxTimePast,
}

/// How far a frame's transmit time may lie ahead of the receiver's clock, in
/// wall time: the senders share the emulation clock (`--start-at`,
/// `--time-scale`), so anything beyond a second is a broken header. The
/// transport scales it to clock time ([`super::Clock::scaled`]).
pub const MAX_TX_AHEAD: Duration = Duration::from_secs(1);

/// How far a frame's transmit time may lie behind the receiver's clock when
/// it arrives, in wall time: a datagram takes microseconds over the
/// network, and the link's latency is applied by the receiver after it, so
/// anything older than a minute is a broken header (a bit flipped in its
/// timestamp) or a frame held back by hand. Scaled like [`MAX_TX_AHEAD`].
pub const MAX_TX_BEHIND: Duration = Duration::from_secs(60);

impl DropReason {
    /// Its counter key.
    pub fn kind(&self) -> LinkDrop {
        match self {
            DropReason::Frame(e) => LinkDrop::Frame(e.kind()),
            DropReason::Model(r) => LinkDrop::Model(*r),
            DropReason::OutputFull => LinkDrop::OutputFull,
            DropReason::TxTimeFuture => LinkDrop::TxTimeFuture,
            DropReason::TxTimePast => LinkDrop::TxTimePast,
        }
    }
}

/// What [`Receiver::handle_datagram`] did with an accepted datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// Held for delivery at `at`.
    Scheduled {
        /// Delivery time.
        at: Instant,
    },
    /// This node's own frame, back through multicast loop: ignored.
    Own,
}

/// Counters of the receiving side.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct RxCounters {
    /// Datagrams read from the socket (own and malformed ones included).
    pub received: u64,
    /// Own frames ignored.
    pub own: u64,
    /// Frames handed to the caller.
    pub delivered: u64,
    /// Of `delivered`, those that arrived after their delivery time (and
    /// so were delivered at once).
    pub late: u64,
    /// The largest lateness seen, microseconds.
    pub max_late_us: u64,
    /// Socket read errors (not datagrams: nothing was read).
    pub recv_errors: u64,
    /// Transmitters' pair states the radio model forgot to stay bounded
    /// ([`v2x_radio::model::MAX_PAIRS`]): non-zero only under a flood of
    /// made-up sender ids.
    pub pair_evictions: u64,
    /// Datagrams the kernel dropped because the socket receive buffer was
    /// full (`SO_RXQ_OVFL`, where the platform reports it): never read, so
    /// in no other counter.
    pub socket_overflow: u64,
    /// Dropped datagrams by reason (`queue_full` and `shutdown_pending`
    /// included).
    pub dropped: LinkDrops,
}

impl RxCounters {
    /// All drops, whatever the reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.total()
    }

    /// Drops by their printed name (0 when none).
    pub fn dropped(&self, name: &str) -> u64 {
        self.dropped.by_name(name)
    }
}

impl fmt::Display for RxCounters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "received={} own={} delivered={} late={} max_late_us={} recv_errors={} dropped={}",
            self.received,
            self.own,
            self.delivered,
            self.late,
            self.max_late_us,
            self.recv_errors,
            self.dropped_total()
        )?;
        if !self.dropped.is_empty() {
            write!(f, " ({})", self.dropped)?;
        }
        if self.pair_evictions > 0 {
            write!(f, " pair_evictions={}", self.pair_evictions)?;
        }
        if self.socket_overflow > 0 {
            write!(f, " socket_overflow={}", self.socket_overflow)?;
        }
        Ok(())
    }
}

/// The receiving side of one node: its radio model and the frames waiting
/// for their delivery time.
#[derive(Debug, Clone)]
pub struct Receiver {
    model: RadioModel,
    max_tx_ahead: Duration,
    max_tx_behind: Duration,
    pending: DeliveryQueue<(Delivered, Option<OnAir>)>,
    counters: RxCounters,
    /// `model = "channel"`: what is on air here.
    air: Option<SharedAir>,
}

impl Receiver {
    /// A receiver for the node the model belongs to
    /// ([`RadioModel::receiver`]), holding at most `max_pending` frames and
    /// [`DEFAULT_MAX_PENDING_BYTES`] octets.
    pub fn new(model: RadioModel, max_pending: usize) -> Self {
        Self::with_limits(model, max_pending, DEFAULT_MAX_PENDING_BYTES)
    }

    /// As [`Receiver::new`], holding at most `max_pending_bytes` octets of
    /// datagrams (at least one frame is always held).
    ///
    /// With `model = "channel"` it keeps what it hears on air ([`Air`],
    /// [`Receiver::air`]): each frame is held to the end of its airtime plus
    /// the model's latency, then decided against what overlapped it.
    pub fn with_limits(model: RadioModel, max_pending: usize, max_pending_bytes: usize) -> Self {
        let air = (model.config().model == LinkModel::Channel).then(|| {
            SharedAir(Arc::new(Mutex::new(Air::new(
                model.config(),
                model.seed(),
                model.receiver(),
            ))))
        });
        Receiver {
            air,
            model,
            max_tx_ahead: MAX_TX_AHEAD,
            max_tx_behind: MAX_TX_BEHIND,
            pending: DeliveryQueue::new(QueueLimits {
                max_frames: max_pending,
                max_bytes: max_pending_bytes,
            }),
            counters: RxCounters::default(),
        }
    }

    /// Frames whose transmit time lies more than `ahead` (clock time) after
    /// the receiver's clock are refused as `link_tx_time_future`; default
    /// [`MAX_TX_AHEAD`].
    pub fn with_max_tx_ahead(mut self, ahead: Duration) -> Self {
        self.max_tx_ahead = ahead;
        self
    }

    /// Frames whose transmit time lies more than `behind` (clock time)
    /// before the receiver's clock are refused as `link_tx_time_past`;
    /// default [`MAX_TX_BEHIND`].
    pub fn with_max_tx_behind(mut self, behind: Duration) -> Self {
        self.max_tx_behind = behind;
        self
    }

    /// Octets of the frames waiting for their delivery time.
    pub fn pending_bytes(&self) -> usize {
        self.pending.bytes()
    }

    /// This node.
    pub fn node(&self) -> NodeId {
        self.model.receiver()
    }

    /// `model = "channel"`: the channel this node hears, for its sending
    /// side.
    pub fn air(&self) -> Option<SharedAir> {
        self.air.clone()
    }

    /// The radio model (its pair-state bounds, for tests and fuzzing).
    pub fn model(&self) -> &RadioModel {
        &self.model
    }

    /// The bounds of the pending-delivery queue.
    pub fn limits(&self) -> QueueLimits {
        self.pending.limits()
    }

    /// Call for every datagram read from the socket, with the time it was
    /// read and this node's position then. Own frames are ignored; others
    /// go through the radio model and are held until their delivery time.
    pub fn handle_datagram(
        &mut self,
        now: Instant,
        rx_pos: &GeoPos,
        datagram: Bytes,
    ) -> Result<Handled, DropReason> {
        self.counters.received += 1;
        let result = self.accept(now, rx_pos, datagram);
        if let Err(reason) = result {
            self.counters.dropped.add(reason.kind());
        }
        result
    }

    fn accept(
        &mut self,
        now: Instant,
        rx_pos: &GeoPos,
        datagram: Bytes,
    ) -> Result<Handled, DropReason> {
        let frame = LinkFrame::new_checked(&datagram[..])?;
        let meta = frame.meta();
        let header_len = frame.header_len();
        if meta.sender == self.node() {
            self.counters.own += 1;
            return Ok(Handled::Own);
        }
        if meta.tx_time > now + self.max_tx_ahead {
            return Err(DropReason::TxTimeFuture);
        }
        if now.saturating_since(meta.tx_time) > self.max_tx_behind {
            return Err(DropReason::TxTimePast);
        }
        let (decision, on_air) = match &self.air {
            None => (self.model.deliver(now, &meta, rx_pos), None),
            Some(air) => {
                // Heard whether or not it can be decoded here: it interferes.
                let (decision, dbm) = self.model.deliver_with_power(now, &meta, rx_pos);
                let on_air = air.lock().heard(
                    meta.tx_time.micros(),
                    datagram.len() - header_len,
                    dbm,
                    matches!(decision, Delivery::Deliver { .. }),
                );
                (decision, Some(on_air))
            }
        };
        self.counters.pair_evictions = self.model.evicted_pairs();
        let (at, rx_power_dbm) = match decision {
            Delivery::Drop(reason) => return Err(DropReason::Model(reason)),
            Delivery::Deliver { at, rx_power_dbm } => (at, rx_power_dbm),
        };
        // On the channel, received at the end of its airtime.
        let at = match &on_air {
            Some(f) => at + Duration::from_micros(f.end - f.start),
            None => at,
        };
        let size = datagram.len();
        let pushed = self.pending.push(
            at,
            size,
            (
                Delivered {
                    info: RxInfo::new(&meta, at, rx_power_dbm),
                    wsm: datagram.slice(header_len..),
                    received_at: now,
                },
                on_air,
            ),
        );
        self.counters
            .dropped
            .add_n(LinkDrop::QueueFull, pushed.dropped as u64);
        Ok(Handled::Scheduled { at })
    }

    /// When the next frame is due, if any: sleep until then, then call
    /// [`Receiver::poll_delivery`]. Can be in the past (a late frame).
    #[must_use]
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.pending.next_due()
    }

    /// The next frame due at `now`, earliest first; call until `None`.
    #[must_use]
    pub fn poll_delivery(&mut self, now: Instant) -> Option<Delivered> {
        let frame = loop {
            let (_, (frame, on_air)) = self.pending.pop_due(now)?;
            let verdict = match (&self.air, on_air) {
                (Some(air), Some(f)) => air.lock().decide(&f),
                _ => Ok(()),
            };
            match verdict {
                Ok(()) => break frame,
                Err(reason) => self.counters.dropped.add(LinkDrop::Model(reason)),
            }
        };
        self.counters.delivered += 1;
        if frame.received_at > frame.info.at {
            self.counters.late += 1;
            let late = frame.received_at.micros() - frame.info.at.micros();
            self.counters.max_late_us = self.counters.max_late_us.max(late);
        }
        Some(frame)
    }

    /// Drops the next frame due at `now` for `reason` (e.g. the caller's
    /// output is full); false when none is due.
    pub fn reject_due(&mut self, now: Instant, reason: DropReason) -> bool {
        let due = self.pending.pop_due(now).is_some();
        if due {
            self.counters.dropped.add(reason.kind());
        }
        due
    }

    /// Drops every pending frame as `shutdown_pending`; returns how many.
    pub fn abandon_pending(&mut self) -> usize {
        let n = self.pending.clear();
        self.counters.dropped.add_n(LinkDrop::Shutdown, n as u64);
        n
    }

    /// Frames waiting for their delivery time.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Counters so far.
    pub fn counters(&self) -> &RxCounters {
        &self.counters
    }

    /// Records the socket's count of datagrams the kernel dropped for a full
    /// receive buffer (cumulative, as `SO_RXQ_OVFL` reports it).
    pub fn set_socket_overflow(&mut self, dropped: u64) {
        self.counters.socket_overflow = self.counters.socket_overflow.max(dropped);
    }

    /// Counts a socket read error (the driver calls it).
    pub fn count_recv_error(&mut self) {
        self.counters.recv_errors += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use v2x_node::types::TxMeta;
    use v2x_radio::config::{LinkConfig, LinkModel};
    use v2x_radio::frame::{LinkFrameRepr, MAX_DATAGRAM};

    const ME: NodeId = NodeId(2);
    const T0: Instant = Instant(1_700_000_000_000_000);

    fn pos() -> GeoPos {
        GeoPos::new(40.0, -83.0)
    }

    fn config(latency_ms: f64) -> LinkConfig {
        LinkConfig {
            latency_ms,
            jitter_ms: 0.0,
            ..LinkConfig::default()
        }
    }

    fn receiver(config: &LinkConfig, max_pending: usize) -> Receiver {
        Receiver::new(RadioModel::new(config, 7, ME, T0).unwrap(), max_pending)
    }

    fn meta(sender: u32, seq: u32, tx_time: Instant) -> TxMeta {
        TxMeta {
            sender: NodeId(sender),
            seq,
            tx_time,
            position: pos(),
            tx_power_dbm: 20.0,
            channel: 172,
        }
    }

    fn datagram(m: TxMeta, wsm: &[u8]) -> Bytes {
        let mut out = Vec::new();
        LinkFrameRepr { meta: m }.emit(wsm, &mut out);
        out.into()
    }

    fn check_invariant(r: &Receiver) {
        let c = r.counters();
        assert_eq!(
            c.received,
            c.own + c.delivered + c.dropped_total() + r.pending() as u64,
            "{c}"
        );
    }

    #[test]
    fn holds_until_tx_time_plus_latency() {
        let mut r = receiver(&config(50.0), 16);
        let m = meta(1, 0, T0);
        let now = T0 + Duration::from_millis(1);
        let handled = r.handle_datagram(now, &pos(), datagram(m, b"wsm"));
        let at = T0 + Duration::from_millis(50);
        assert_eq!(handled, Ok(Handled::Scheduled { at }));
        assert_eq!(r.poll_timeout(), Some(at));
        assert_eq!(r.poll_delivery(at - Duration::from_micros(1)), None);
        let d = r.poll_delivery(at).unwrap();
        assert_eq!(d.info.meta(), m);
        assert_eq!(&d.wsm[..], b"wsm");
        assert_eq!(
            (d.info.at, d.received_at, d.late_by()),
            (at, now, Duration::ZERO)
        );
        assert_eq!(r.poll_delivery(at), None);
        assert_eq!(r.poll_timeout(), None);
        assert_eq!((r.counters().delivered, r.counters().late), (1, 0));
        check_invariant(&r);
    }

    #[test]
    fn delivers_in_delivery_time_order() {
        let mut r = receiver(&config(10.0), 16);
        let now = T0 + Duration::from_millis(1);
        // Two senders whose frames arrive out of transmit-time order, and
        // two frames due at the same time, which keep their arrival order.
        for (sender, seq, tx_ms) in [(1, 0, 5), (3, 0, 0), (1, 1, 8), (3, 1, 8)] {
            let m = meta(sender, seq, T0 + Duration::from_millis(tx_ms));
            r.handle_datagram(now, &pos(), datagram(m, &[])).unwrap();
        }
        let order: Vec<(u32, u32)> =
            std::iter::from_fn(|| r.poll_delivery(T0 + Duration::from_secs(1)))
                .map(|d| (d.info.sender.0, d.info.seq))
                .collect();
        assert_eq!(order, [(3, 0), (1, 0), (1, 1), (3, 1)]);
        check_invariant(&r);
    }

    #[test]
    fn own_frames_are_ignored_not_dropped() {
        let mut r = receiver(&config(0.0), 16);
        let handled = r.handle_datagram(T0, &pos(), datagram(meta(ME.0, 0, T0), b"x"));
        assert_eq!(handled, Ok(Handled::Own));
        assert_eq!(r.poll_delivery(T0 + Duration::from_secs(1)), None);
        assert_eq!((r.counters().own, r.counters().dropped_total()), (1, 0));
        check_invariant(&r);
    }

    #[test]
    fn malformed_datagrams_are_counted_by_kind() {
        let mut r = receiver(&config(0.0), 16);
        let good = datagram(meta(1, 0, T0), b"x");
        let mut version = good.to_vec();
        version[4] = 9;
        let mut header_len = good.to_vec();
        header_len[5] = 3;
        let cases: [(Bytes, &str); 6] = [
            (Bytes::new(), "link_truncated"),
            (good.slice(..30), "link_truncated"),
            (
                Bytes::from_static(b"GET / HTTP/1.1\r\n\r\n"),
                "link_bad_magic",
            ),
            (version.into(), "link_version"),
            (header_len.into(), "link_header_length"),
            (vec![0u8; MAX_DATAGRAM + 29].into(), "link_oversize"),
        ];
        for (bytes, kind) in cases {
            let err = r.handle_datagram(T0, &pos(), bytes).unwrap_err();
            assert_eq!(err.kind(), LinkDrop::Frame(kind));
            assert!(matches!(err, DropReason::Frame(_)));
        }
        // A good frame after them still goes through.
        assert!(r.handle_datagram(T0, &pos(), good).is_ok());
        assert!(r.poll_delivery(T0).is_some());
        let c = r.counters();
        assert_eq!(c.dropped("link_truncated"), 2);
        assert_eq!(c.dropped("link_bad_magic"), 1);
        assert_eq!(c.dropped("link_version"), 1);
        assert_eq!(c.dropped("link_header_length"), 1);
        assert_eq!(c.dropped("link_oversize"), 1);
        assert_eq!((c.received, c.delivered), (7, 1));
        check_invariant(&r);
    }

    #[test]
    fn model_losses_are_counted_by_reason() {
        let cfg = LinkConfig {
            model: LinkModel::UnitDisk,
            range_m: 100.0,
            ..config(0.0)
        };
        let mut r = receiver(&cfg, 16);
        let mut far = meta(1, 0, T0);
        far.position = pos().offset(500.0, 0.0, 0.0);
        let err = r
            .handle_datagram(T0, &pos(), datagram(far, b""))
            .unwrap_err();
        assert_eq!(err, DropReason::Model(LossReason::OutOfRange));
        // The receiver's own position counts: moved next to the sender, the
        // same frame is delivered.
        let near = far.position.offset(10.0, 0.0, 0.0);
        assert!(r.handle_datagram(T0, &near, datagram(far, b"")).is_ok());
        assert_eq!(r.counters().dropped("out_of_range"), 1);
        check_invariant(&r);
    }

    #[test]
    fn late_frames_go_at_once_and_are_recorded() {
        let mut r = receiver(&config(10.0), 16);
        let arrival = T0 + Duration::from_millis(25);
        let handled = r.handle_datagram(arrival, &pos(), datagram(meta(1, 0, T0), b""));
        assert_eq!(
            handled,
            Ok(Handled::Scheduled {
                at: T0 + Duration::from_millis(10)
            })
        );
        assert!(r.poll_timeout().unwrap() < arrival);
        let d = r.poll_delivery(arrival).unwrap();
        assert_eq!(d.late_by(), Duration::from_millis(15));
        assert_eq!((r.counters().late, r.counters().max_late_us), (1, 15_000));
        check_invariant(&r);
    }

    #[test]
    fn bounded_queue_drops_oldest_and_counts() {
        let mut r = receiver(&config(100.0), 2);
        for seq in 0..3 {
            let res = r.handle_datagram(T0, &pos(), datagram(meta(1, seq, T0), b""));
            assert!(res.is_ok(), "{res:?}");
        }
        // Frame 0 (the oldest) made room for frame 2.
        assert_eq!(r.counters().dropped("queue_full"), 1);
        assert_eq!(r.pending(), 2);
        let later = T0 + Duration::from_secs(1);
        // Output full: the due frame is dropped and counted.
        assert!(r.reject_due(later, DropReason::OutputFull));
        assert_eq!(r.poll_delivery(later).unwrap().info.seq, 2);
        assert!(!r.reject_due(later, DropReason::OutputFull));
        assert_eq!(r.counters().dropped("output_full"), 1);
        check_invariant(&r);
    }

    #[test]
    fn a_transmit_time_far_ahead_is_refused() {
        let mut r = receiver(&config(0.0), 16);
        let ahead = T0 + MAX_TX_AHEAD + Duration::from_millis(1);
        let res = r.handle_datagram(T0, &pos(), datagram(meta(1, 0, ahead), b""));
        assert_eq!(res, Err(DropReason::TxTimeFuture));
        assert_eq!(r.counters().dropped("link_tx_time_future"), 1);
        assert_eq!(r.pending(), 0);
        // Within the tolerance: held until it is due.
        let near = T0 + MAX_TX_AHEAD;
        assert!(r
            .handle_datagram(T0, &pos(), datagram(meta(1, 1, near), b""))
            .is_ok());
        check_invariant(&r);
    }

    #[test]
    fn a_transmit_time_far_behind_is_refused() {
        let now = T0 + MAX_TX_BEHIND + Duration::from_secs(5);
        let mut r = receiver(&config(0.0), 16);
        // A bit flipped high in the timestamp: decades ago.
        let res = r.handle_datagram(
            now,
            &pos(),
            datagram(meta(1, 0, T0 - Duration::from_secs(1 << 30)), b""),
        );
        assert_eq!(res, Err(DropReason::TxTimePast));
        let res = r.handle_datagram(now, &pos(), datagram(meta(1, 1, T0), b""));
        assert_eq!(res, Err(DropReason::TxTimePast));
        assert_eq!(r.counters().dropped("link_tx_time_past"), 2);
        assert_eq!(r.counters().max_late_us, 0);
        // Within the tolerance: delivered late, its lateness counted.
        let res = r.handle_datagram(now, &pos(), datagram(meta(1, 2, now - MAX_TX_BEHIND), b""));
        assert!(res.is_ok(), "{res:?}");
        assert!(r.poll_delivery(now).is_some());
        assert_eq!(r.counters().late, 1);
        assert!(r.counters().max_late_us <= MAX_TX_BEHIND.as_micros() as u64);
        check_invariant(&r);
    }

    #[test]
    fn the_tx_time_tolerance_is_wall_time_scaled_to_the_clock() {
        // At time scale 10, 150 ms of wall-clock skew between hosts is 1.5 s
        // of clock time: refused by the unscaled default, kept when scaled.
        let ahead = T0 + Duration::from_millis(1_500);
        let mut r = receiver(&config(0.0), 16);
        let res = r.handle_datagram(T0, &pos(), datagram(meta(1, 0, ahead), b""));
        assert_eq!(res, Err(DropReason::TxTimeFuture));
        let clock = super::super::Clock::new(T0, 10.0);
        let mut r = receiver(&config(0.0), 16).with_max_tx_ahead(clock.scaled(MAX_TX_AHEAD));
        assert!(r
            .handle_datagram(T0, &pos(), datagram(meta(1, 0, ahead), b""))
            .is_ok());
        check_invariant(&r);
    }

    #[test]
    fn pending_octets_are_bounded_too() {
        let model = RadioModel::new(&config(100.0), 7, ME, T0).unwrap();
        let mut r = Receiver::with_limits(model, 1000, 3 * 1040);
        for seq in 0..10 {
            let res = r.handle_datagram(T0, &pos(), datagram(meta(1, seq, T0), &[0; 1000]));
            assert!(res.is_ok(), "{res:?}");
            assert!(r.pending_bytes() <= 3 * 1040, "{}", r.pending_bytes());
        }
        assert_eq!(r.pending(), 3);
        assert_eq!(r.counters().dropped("queue_full"), 7);
        let later = T0 + Duration::from_secs(1);
        let seqs: Vec<u32> =
            std::iter::from_fn(|| r.poll_delivery(later).map(|d| d.info.seq)).collect();
        assert_eq!(seqs, [7, 8, 9], "the newest frames are kept");
        assert_eq!(r.pending_bytes(), 0);
        check_invariant(&r);
    }

    #[test]
    fn shutdown_counts_what_is_pending() {
        let mut r = receiver(&config(100.0), 16);
        for seq in 0..3 {
            r.handle_datagram(T0, &pos(), datagram(meta(1, seq, T0), b""))
                .unwrap();
        }
        assert_eq!(r.abandon_pending(), 3);
        assert_eq!(r.pending(), 0);
        assert_eq!(r.counters().dropped("shutdown_pending"), 3);
        check_invariant(&r);
    }

    #[test]
    fn summary_is_one_line() {
        let mut r = receiver(&config(0.0), 16);
        let _ = r.handle_datagram(T0, &pos(), Bytes::from_static(b"nope nope"));
        let _ = r.handle_datagram(T0, &pos(), datagram(meta(1, 0, T0), b""));
        let _ = r.poll_delivery(T0);
        let line = r.counters().to_string();
        assert_eq!(
            line,
            "received=2 own=0 delivered=1 late=0 max_late_us=0 recv_errors=0 dropped=1 (link_bad_magic=1)"
        );
    }
}
