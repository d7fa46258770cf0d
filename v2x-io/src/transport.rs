//! The UDP multicast transport between emulator processes (DESIGN.md
//! section 4): every process joins one IPv4 multicast group, every process
//! receives every datagram, and the **receiver** applies its radio model and
//! delivers at `tx_time + latency`.
//!
//! - [`receiver`]: the sans-IO core (parse, model, schedule), unit-tested
//!   without sockets.
//! - [`GroupSocket`]: the socket, set up with socket2.
//! - [`UdpSender`]: builds link frames and sends them to the group.
//! - [`run_receiver`]: the thin tokio driver around [`Receiver`]; socket,
//!   position, output and shutdown come from the caller (as in mini-redis).
//! - [`UdpTransport`]: all of it spawned on the current runtime.
//!
//! **Clock.** On the wire `tx_time` is microseconds since the Unix epoch,
//! so that processes agree on it; the driver reads "now" with
//! [`unix_now`] (the system clock) and nothing else here reads a clock.
//! On Linux, delivery is [`delivery`]'s thread: an absolute monotonic
//! deadline timer and a short spin, kernel receive timestamps, so frames
//! reach the node tens of microseconds after `at` (the `udp_latency` bench
//! has the measured figures). Elsewhere, and with
//! [`TransportConfig::high_res_delivery`] off, [`run_receiver`] waits on
//! tokio's timer, which has millisecond granularity.
//!
//! **Socket.** `SO_REUSEADDR` + `SO_REUSEPORT`, so several processes on one
//! host share the group and port (Linux hands every multicast datagram to
//! every socket bound to it), bound to `group:port` on Unix (so unicast to
//! the port and other groups on the same port are not received; elsewhere
//! `0.0.0.0:port`), joined on `iface`, multicast out through `iface`, TTL 1,
//! loop on (other processes on the same host must hear us; our own frames
//! come back too and are ignored by sender id). The group is left when the
//! last handle to the socket is dropped.

use std::io;
use std::sync::Arc;

use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

use v2x_node::types::{GeoPos, Instant, TxMeta};
use v2x_radio::model::RadioModel;

use self::access::{run_access, Access, Queued};
use self::clock::hold_until;

pub mod access;
pub mod clock;
pub mod config;
pub mod counters;
#[cfg(target_os = "linux")]
pub mod delivery;
pub mod receive;
pub mod receiver;
pub mod socket;

pub use access::MAC_QUEUE;
pub use clock::{unix_now, Clock};
pub use config::{TransportConfig, DEFAULT_GROUP, DEFAULT_PORT, RECV_BUFFER};
pub use counters::{AccessCounters, Counters, SharedCounters};
pub use receive::run_receiver;
pub use receiver::{Delivered, DropReason, Handled, Receiver, RxCounters, SharedAir};
pub use socket::{group_sender, GroupSocket, UdpSender};

/// A node's transport, spawned on the current tokio runtime: a sender, the
/// receive loop as a task, its deliveries as a channel.
#[derive(Debug)]
pub struct UdpTransport {
    sender: UdpSender,
    deliveries: mpsc::Receiver<Delivered>,
    counters: SharedCounters,
    receiver: ReceiverTask,
    clock: Clock,
    /// How long [`UdpTransport::recv`] spins before a delivery time.
    spin: std::time::Duration,
    /// A frame taken from the channel before its delivery time.
    held: Option<Delivered>,
    /// `model = "channel"`: the channel this node hears (shared with its
    /// receiving side), and its access task.
    access: Option<Access>,
}

/// Whichever runs the receive side.
#[derive(Debug)]
enum ReceiverTask {
    /// [`run_receiver`] on the runtime.
    Tokio {
        shutdown: oneshot::Sender<()>,
        task: JoinHandle<Counters>,
    },
    /// [`delivery`]'s thread.
    #[cfg(target_os = "linux")]
    Thread {
        stop: delivery::StopHandle,
        done: oneshot::Receiver<Counters>,
    },
}

impl UdpTransport {
    /// Joins the group and starts receiving for the node of `model`, whose
    /// position is read from `position` at every arrival (the caller keeps
    /// the `watch::Sender` and updates it as the node moves).
    pub fn spawn(
        config: &TransportConfig,
        model: RadioModel,
        position: watch::Receiver<GeoPos>,
    ) -> io::Result<Self> {
        Self::spawn_with_clock(config, model, position, Clock::system())
    }

    /// As [`UdpTransport::spawn`], with delivery times on `clock` (for
    /// `--time-scale`).
    pub fn spawn_with_clock(
        config: &TransportConfig,
        model: RadioModel,
        position: watch::Receiver<GeoPos>,
        clock: Clock,
    ) -> io::Result<Self> {
        let socket = Arc::new(GroupSocket::bind(config)?);
        let counters = SharedCounters::default();
        let (out, deliveries) = mpsc::channel(config.output_capacity.max(1));
        let core = Receiver::with_limits(model, config.max_pending, config.max_pending_bytes)
            .with_max_tx_ahead(clock.scaled(receiver::MAX_TX_AHEAD))
            .with_max_tx_behind(clock.scaled(receiver::MAX_TX_BEHIND));
        let air = core.air();
        let receiver =
            Self::start_receiver(config, clock, &socket, core, position, out, &counters)?;
        let access = air.map(|air| {
            let (queue, waiting) = mpsc::channel(MAC_QUEUE);
            let task = tokio::spawn(run_access(
                waiting,
                air.clone(),
                clock,
                config.delivery_spin,
                UdpSender::new(Arc::clone(&socket), counters.clone()),
            ));
            Access {
                air,
                queue,
                task,
                queue_full: 0,
            }
        });
        Ok(UdpTransport {
            sender: UdpSender::new(socket, counters.clone()),
            deliveries,
            counters,
            receiver,
            clock,
            spin: config.delivery_spin,
            held: None,
            access,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn start_receiver(
        config: &TransportConfig,
        clock: Clock,
        socket: &Arc<GroupSocket>,
        core: Receiver,
        position: watch::Receiver<GeoPos>,
        out: mpsc::Sender<Delivered>,
        counters: &SharedCounters,
    ) -> io::Result<ReceiverTask> {
        #[cfg(target_os = "linux")]
        if config.high_res_delivery {
            delivery::configure_socket(socket, config.socket_recv_buffer)?;
            let (stop, done) = delivery::spawn(
                clock,
                Arc::clone(socket),
                core,
                position,
                out,
                counters.clone(),
                delivery::DeliveryConfig {
                    spin: config.delivery_spin,
                    lead: config.handover_lead,
                },
            )?;
            return Ok(ReceiverTask::Thread { stop, done });
        }
        let _ = config;
        let (shutdown, stop) = oneshot::channel::<()>();
        let task = tokio::spawn(run_receiver(
            clock,
            Arc::clone(socket),
            core,
            position,
            out,
            counters.clone(),
            async {
                let _ = stop.await;
            },
        ));
        Ok(ReceiverTask::Tokio { shutdown, task })
    }

    /// Sends a frame; see [`UdpSender::send`].
    ///
    /// With `model = "channel"` the frame is queued for channel access
    /// ([`run_access`]) and this returns at once: it goes on air when the
    /// medium this node hears allows, its link frame stamped with that time
    /// (its start on air), so the access delay adds to its latency. A frame
    /// handed over while [`MAC_QUEUE`] wait is dropped and counted.
    pub async fn send(&mut self, meta: &TxMeta, wsm: &[u8]) -> io::Result<()> {
        let Some(access) = &mut self.access else {
            return self.sender.send(meta, wsm).await;
        };
        let q = Queued {
            meta: *meta,
            wsm: wsm.to_vec(),
            handed: self.clock.now().max(meta.tx_time),
        };
        match access.queue.try_send(q) {
            Ok(()) => Ok(()),
            Err(mpsc::error::TrySendError::Full(_)) => {
                access.queue_full += 1;
                Ok(())
            }
            Err(mpsc::error::TrySendError::Closed(_)) => Err(io::Error::new(
                io::ErrorKind::BrokenPipe,
                "the channel access task has stopped",
            )),
        }
    }

    /// With `model = "channel"`: this node's channel busy ratio at `now`
    /// over the 100 ms windows closed so far, as windows and the sum of
    /// their ratios ([`v2x_radio::dot11p::air::Air::busy_windows`]), for its congestion
    /// control.
    pub fn channel_busy(&self, now: Instant) -> Option<(u64, f64)> {
        self.access
            .as_ref()
            .map(|a| a.air.lock().busy_windows(now.micros()))
    }

    /// The next delivered frame (`None` once the receive loop has stopped
    /// and everything delivered was taken).
    ///
    /// Returns at the frame's delivery time, not before: the delivery
    /// thread hands frames over [`TransportConfig::handover_lead`] early and
    /// this holds them to their time (sleeping, then spinning the last
    /// stretch). Cancel-safe: a frame taken from the channel is kept for the
    /// next call.
    pub async fn recv(&mut self) -> Option<Delivered> {
        if self.held.is_none() {
            self.held = Some(self.deliveries.recv().await?);
        }
        let at = self.held.as_ref().map(|d| d.info.at)?;
        hold_until(self.clock.mono_at(at), self.spin).await;
        self.held.take()
    }

    /// A delivered frame if one is due now.
    pub fn try_recv(&mut self) -> Option<Delivered> {
        if self.held.is_none() {
            self.held = self.deliveries.try_recv().ok();
        }
        let at = self.held.as_ref()?.info.at;
        if std::time::Instant::now() >= self.clock.mono_at(at) {
            self.held.take()
        } else {
            None
        }
    }

    /// The counters now.
    pub fn counters(&self) -> Counters {
        let mut c = self.counters.snapshot();
        c.access = self.access_counters();
        c
    }

    fn access_counters(&self) -> Option<AccessCounters> {
        self.access.as_ref().map(Access::counters)
    }

    /// A handle to the counters, readable from elsewhere.
    pub fn shared_counters(&self) -> SharedCounters {
        self.counters.clone()
    }

    /// Stops the receive loop, leaves the group and returns the final
    /// counters: frames still pending, and frames handed over that the node
    /// never took (the one [`UdpTransport::recv`] was holding for its time,
    /// those left in the channel), are counted as `shutdown_pending`, not
    /// delivered, so `delivered` is what the node handled.
    pub async fn close(mut self) -> Counters {
        let counters = self.counters.clone();
        // The frames waiting for the medium go first.
        let access = match self.access.take() {
            Some(access) => Some(access.finish().await),
            None => None,
        };
        let last = match self.receiver {
            ReceiverTask::Tokio { shutdown, task } => {
                let _ = shutdown.send(());
                task.await.map_err(|e| e.to_string())
            }
            #[cfg(target_os = "linux")]
            ReceiverTask::Thread { stop, done } => {
                stop.stop();
                done.await
                    .map_err(|_| "the delivery thread ended without its counters".to_owned())
            }
        };
        // Frames handed over (counted delivered) that the node never took:
        // the one `recv` held for its time, and those left in the channel.
        let mut untaken = u64::from(self.held.take().is_some());
        while self.deliveries.try_recv().is_ok() {
            untaken += 1;
        }
        match last {
            Ok(mut c) => {
                // The sender may have counted after the loop's last copy.
                let now = counters.snapshot();
                c.sent = now.sent;
                c.send_errors = now.send_errors;
                let untaken = untaken.min(c.rx.delivered);
                c.rx.delivered -= untaken;
                c.rx.dropped.add_n(v2x_radio::LinkDrop::Shutdown, untaken);
                c.access = access;
                c
            }
            Err(e) => {
                tracing::error!(error = %e, "link receiver failed");
                Counters {
                    access,
                    ..counters.snapshot()
                }
            }
        }
    }
}
