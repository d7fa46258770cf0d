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

#[cfg(target_os = "linux")]
pub mod air;
pub mod delivery;
pub mod receiver;

use std::future::Future;
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use socket2::{Domain, Protocol, Socket, Type};
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;

use crate::frame::{LinkFrameRepr, MAX_DATAGRAM};
use crate::model::RadioModel;
use crate::types::{GeoPos, Instant, TxMeta};

pub use receiver::{Delivered, DropReason, Handled, Receiver, RxCounters, SharedAir};

/// Default group: in 239.255.0.0/16, the IPv4 organization-local scope
/// (RFC 2365), which routers are configured not to forward beyond a site.
pub const DEFAULT_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 42);
/// Default UDP port (an arbitrary registered-range port).
pub const DEFAULT_PORT: u16 = 47347;
/// Receive buffer: one more than the largest UDP payload over IPv4
/// (65,535), so that a longer datagram shows up as longer than
/// [`MAX_DATAGRAM`] (counted as `link_oversize`) instead of being
/// silently cut to a valid-looking frame.
pub const RECV_BUFFER: usize = 65_536;

/// Datagrams read in one go after a wake-up before deliveries are checked
/// again.
const RECV_BATCH: usize = 64;

/// The current time on the wire clock: microseconds since the Unix epoch.
pub fn unix_now() -> Instant {
    let since = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Instant(since.as_micros().min(u128::from(u64::MAX)) as u64)
}

/// The emulation clock: scenario time runs `scale` times as fast as the wall
/// clock from `start` (Unix µs), so processes given the same `--start-at`
/// and `--time-scale` agree on it. At scale 1 it is the wall clock.
///
/// The wall clock is read once, when the clock is made; from then on time
/// advances on the monotonic clock, so a step of the system clock (an
/// operator, a misconfigured NTP) cannot make every later frame look "from
/// the future" or stall the timers (issue 13). [`Clock::wall_drift_us`]
/// shows how far the system clock has moved since, for detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The common epoch, Unix µs.
    pub start: Instant,
    /// Scenario seconds per wall second.
    pub scale: f64,
    /// The wall time (Unix µs) when the clock was made...
    anchor_wall: Instant,
    /// ...and the monotonic time then.
    anchor_mono: std::time::Instant,
}

impl Clock {
    /// Scenario time zero at `start` (Unix µs), running `scale` times the
    /// wall clock.
    pub fn new(start: Instant, scale: f64) -> Self {
        Clock {
            start,
            scale,
            anchor_wall: unix_now(),
            anchor_mono: std::time::Instant::now(),
        }
    }

    /// The system clock itself.
    pub fn system() -> Self {
        Self::new(Instant::ZERO, 1.0)
    }

    /// The clock time at wall time `wall`.
    pub fn at_wall(&self, wall: Instant) -> Instant {
        let offset = (wall.0 as f64 - self.start.0 as f64) * self.scale;
        Instant((self.start.0 as f64 + offset).max(0.0) as u64)
    }

    /// The wall time (Unix µs) `elapsed` after the clock was made, on the
    /// monotonic clock.
    pub fn wall_after(&self, elapsed: std::time::Duration) -> Instant {
        self.anchor_wall + elapsed
    }

    /// The clock time now.
    pub fn now(&self) -> Instant {
        self.at_wall(self.wall_after(self.anchor_mono.elapsed()))
    }

    /// How far the system clock has moved from the monotonic one since the
    /// clock was made (µs, positive: ahead).
    pub fn wall_drift_us(&self) -> i64 {
        let mono = self.wall_after(self.anchor_mono.elapsed());
        unix_now().0 as i64 - mono.0 as i64
    }

    /// The monotonic instant at which the clock shows `at` (computed, not
    /// read: the clock is a pure function of the monotonic clock).
    pub fn mono_at(&self, at: Instant) -> std::time::Instant {
        let scale = self.scale.max(f64::MIN_POSITIVE);
        let wall = self.start.0 as f64 + (at.0 as f64 - self.start.0 as f64) / scale;
        let from_anchor = wall - self.anchor_wall.0 as f64;
        let offset = std::time::Duration::from_micros(from_anchor.abs().min(1e15) as u64);
        if from_anchor >= 0.0 {
            self.anchor_mono
                .checked_add(offset)
                .unwrap_or(self.anchor_mono + std::time::Duration::from_secs(1 << 30))
        } else {
            self.anchor_mono
                .checked_sub(offset)
                .unwrap_or(self.anchor_mono)
        }
    }

    /// Wall time until the clock shows `at` (zero if it already has).
    pub fn wall_until(&self, at: Instant) -> std::time::Duration {
        at.saturating_since(self.now())
            .div_f64(self.scale.max(f64::MIN_POSITIVE))
    }

    /// A wall-time tolerance expressed in clock time.
    pub fn scaled(&self, wall: std::time::Duration) -> std::time::Duration {
        wall.mul_f64(self.scale.max(0.0))
    }
}

/// Where and how the transport talks (the CLIs' `--group`, `--iface`,
/// `--port`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransportConfig {
    /// Multicast group; [`DEFAULT_GROUP`].
    pub group: Ipv4Addr,
    /// UDP port; [`DEFAULT_PORT`].
    pub port: u16,
    /// Interface address to join and send on; 127.0.0.1, so that by default
    /// nothing leaves the host.
    pub iface: Ipv4Addr,
    /// Multicast TTL; 1 (never routed).
    pub ttl: u32,
    /// Multicast loop; on, so processes on the same host hear each other.
    pub loopback: bool,
    /// Frames held for their delivery time at most; beyond, the oldest
    /// pending frame is dropped for each new arrival, counted as
    /// `queue_full`. 65,536 holds 10,000 frames/s at 6.5 s of latency.
    pub max_pending: usize,
    /// Octets held for their delivery time at most (drop-oldest as for
    /// `max_pending`); [`crate::queue::DEFAULT_MAX_PENDING_BYTES`].
    pub max_pending_bytes: usize,
    /// Capacity of the delivery channel of [`UdpTransport`]; when the
    /// caller falls behind, due frames are dropped as `output_full`.
    pub output_capacity: usize,
    /// Socket receive buffer asked for (`SO_RCVBUFFORCE`, else `SO_RCVBUF`,
    /// which the kernel caps at `net.core.rmem_max`); 4 MiB, about 0.2 s
    /// of 10,000 frames/s of 1 kB. See [`TransportConfig::for_rate`].
    pub socket_recv_buffer: usize,
    /// Deliver on the high-resolution delivery thread (Linux; elsewhere
    /// ignored): on by default.
    pub high_res_delivery: bool,
    /// How long before a delivery time the delivery thread wakes to spin
    /// (about the machine's wake-up latency); 50 µs.
    pub delivery_spin: std::time::Duration,
    /// How long before its delivery time the delivery thread hands a frame
    /// to [`UdpTransport::recv`], which holds it to the time itself (sleeping,
    /// then spinning the last `delivery_spin`): more than waking the node's
    /// task costs, also on a loaded machine (a parked tokio worker takes
    /// about 0.1 ms here, a few hundred µs with both cores busy); 1 ms.
    pub handover_lead: std::time::Duration,
}

impl TransportConfig {
    /// Sizes the socket receive buffer for `rate` frames/s of up to
    /// `frame_len` octets, enough for 0.2 s in which the receiver does not
    /// read (never below 256 KiB, never above 64 MiB).
    pub fn for_rate(mut self, rate: f64, frame_len: usize) -> Self {
        let per_frame = 2 * (frame_len + 256); // the kernel's accounting
        let need = rate.max(0.0) * 0.2 * per_frame as f64;
        self.socket_recv_buffer = (need as usize).clamp(256 << 10, 64 << 20);
        self
    }
}

impl Default for TransportConfig {
    fn default() -> Self {
        TransportConfig {
            group: DEFAULT_GROUP,
            port: DEFAULT_PORT,
            iface: Ipv4Addr::LOCALHOST,
            ttl: 1,
            loopback: true,
            max_pending: crate::queue::DEFAULT_MAX_PENDING,
            max_pending_bytes: receiver::DEFAULT_MAX_PENDING_BYTES,
            output_capacity: 4096,
            socket_recv_buffer: 4 << 20,
            high_res_delivery: true,
            delivery_spin: std::time::Duration::from_micros(50),
            handover_lead: std::time::Duration::from_millis(1),
        }
    }
}

/// `model = "channel"`: the sending side's channel access, and what the
/// node's [`air::Air`] held.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AccessCounters {
    /// Frames that went through channel access.
    pub frames: u64,
    /// Their access delays (µs of the emulation clock): sum and largest.
    pub delay_us_sum: u64,
    /// The largest access delay (µs).
    pub delay_us_max: u64,
    /// Frames heard that were forgotten early ([`air::MAX_HEARD`] held).
    pub heard_evicted: u64,
    /// Frames dropped because [`MAC_QUEUE`] were already waiting for the
    /// medium.
    pub queue_full: u64,
    /// 100 ms windows of its channel busy ratio measured
    /// ([`air::Air::busy_windows`], as the node's loop asks for it).
    pub busy_windows: u64,
    /// Their busy time (µs): the mean busy ratio is this over
    /// `busy_windows` x 100,000.
    pub busy_us: u64,
}

/// Frames a node's channel access holds at most (its EDCA queue); more are
/// dropped and counted ([`AccessCounters::queue_full`]).
pub const MAC_QUEUE: usize = 64;

/// A frame waiting for the medium.
#[derive(Debug)]
struct Queued {
    meta: TxMeta,
    wsm: Vec<u8>,
    /// When the node handed it over (the emulation clock).
    handed: Instant,
}

/// `model = "channel"`: the node's channel access, a task that takes the
/// frames it is handed in order and sends each when the medium it hears
/// allows ([`run_access`]).
#[derive(Debug)]
struct Access {
    air: SharedAir,
    queue: mpsc::Sender<Queued>,
    task: JoinHandle<()>,
    /// Frames dropped with [`MAC_QUEUE`] waiting.
    queue_full: u64,
}

impl Access {
    fn counters(&self) -> AccessCounters {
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
    async fn finish(self) -> AccessCounters {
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
async fn run_access(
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

    fn lock(&self) -> MutexGuard<'_, Counters> {
        // Counters stay meaningful even if a holder panicked.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A UDP socket joined to the group. Leaves the group when dropped.
#[derive(Debug)]
pub struct GroupSocket {
    socket: UdpSocket,
    group: Ipv4Addr,
    iface: Ipv4Addr,
    dest: SocketAddr,
}

impl GroupSocket {
    /// Opens, configures and joins (see the module docs). Must be called
    /// within a tokio runtime.
    pub fn bind(config: &TransportConfig) -> io::Result<Self> {
        if !config.group.is_multicast() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} is not an IPv4 multicast group", config.group),
            ));
        }
        let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
        socket.set_reuse_address(true)?;
        #[cfg(unix)]
        socket.set_reuse_port(true)?;
        // Best effort: the kernel caps it silently.
        let _ = socket.set_recv_buffer_size(config.socket_recv_buffer);
        let bind_ip = if cfg!(unix) {
            config.group
        } else {
            Ipv4Addr::UNSPECIFIED
        };
        socket.bind(&SocketAddrV4::new(bind_ip, config.port).into())?;
        socket.join_multicast_v4(&config.group, &config.iface)?;
        socket.set_multicast_if_v4(&config.iface)?;
        socket.set_multicast_loop_v4(config.loopback)?;
        socket.set_multicast_ttl_v4(config.ttl)?;
        socket.set_nonblocking(true)?;
        let socket = UdpSocket::from_std(socket.into())?;
        tracing::debug!(group = %config.group, port = config.port, iface = %config.iface, "joined multicast group");
        Ok(GroupSocket {
            socket,
            group: config.group,
            iface: config.iface,
            dest: SocketAddrV4::new(config.group, config.port).into(),
        })
    }

    /// The tokio socket.
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    /// Where frames are sent: `group:port`.
    pub fn dest(&self) -> SocketAddr {
        self.dest
    }
}

impl Drop for GroupSocket {
    fn drop(&mut self) {
        // Closing the socket leaves too; this says so explicitly.
        if let Err(e) = self.socket.leave_multicast_v4(self.group, self.iface) {
            tracing::debug!(group = %self.group, error = %e, "leaving multicast group");
        }
    }
}

/// A plain (blocking, std) socket that sends to the group as the
/// transport does (interface, TTL, loop from `config`), without joining it:
/// for tools that emit link frames without being a node (`v2x replay`).
pub fn group_sender(config: &TransportConfig) -> io::Result<(std::net::UdpSocket, SocketAddr)> {
    if !config.group.is_multicast() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} is not an IPv4 multicast group", config.group),
        ));
    }
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    socket.bind(&SocketAddrV4::new(config.iface, 0).into())?;
    socket.set_multicast_if_v4(&config.iface)?;
    socket.set_multicast_loop_v4(config.loopback)?;
    socket.set_multicast_ttl_v4(config.ttl)?;
    Ok((
        socket.into(),
        SocketAddrV4::new(config.group, config.port).into(),
    ))
}

/// Sends link frames to the group.
#[derive(Debug)]
pub struct UdpSender {
    socket: Arc<GroupSocket>,
    buf: Vec<u8>,
    counters: SharedCounters,
}

impl UdpSender {
    /// A sender on `socket`, counting into `counters`.
    pub fn new(socket: Arc<GroupSocket>, counters: SharedCounters) -> Self {
        UdpSender {
            socket,
            buf: Vec::with_capacity(2048),
            counters,
        }
    }

    /// Builds the link frame of `meta` and `wsm` and sends it to the group.
    /// `meta.tx_time` must be on the wire clock ([`unix_now`], or the
    /// scenario's clock mapped onto it).
    pub async fn send(&mut self, meta: &TxMeta, wsm: &[u8]) -> io::Result<()> {
        self.buf.clear();
        LinkFrameRepr { meta: *meta }.emit(wsm, &mut self.buf);
        let result = if self.buf.len() > MAX_DATAGRAM {
            Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "link frame of {} octets exceeds {MAX_DATAGRAM}",
                    self.buf.len()
                ),
            ))
        } else {
            self.socket
                .socket
                .send_to(&self.buf, self.socket.dest)
                .await
                .map(drop)
        };
        let mut c = self.counters.lock();
        match &result {
            Ok(()) => c.sent += 1,
            Err(e) => {
                c.send_errors += 1;
                tracing::warn!(seq = meta.seq, error = %e, "link frame not sent");
            }
        }
        result
    }
}

/// Returns at `due`, not before. Far (a time scale below 1): tokio's timer,
/// late by up to a millisecond. Near: the thread sleeps (timer slack 1 ns)
/// to `spin` before the time and spins the rest. The sleep blocks this
/// task's worker, at most `handover_lead`.
async fn hold_until(due: std::time::Instant, spin: std::time::Duration) {
    let far = std::time::Duration::from_millis(2);
    while let Some(left) = due.checked_duration_since(std::time::Instant::now()) {
        if left > far {
            tokio::time::sleep(left - far).await;
        } else {
            #[cfg(target_os = "linux")]
            delivery::sleep_until(due, spin);
            #[cfg(not(target_os = "linux"))]
            {
                if left > spin {
                    std::thread::sleep(left - spin);
                }
                while std::time::Instant::now() < due {
                    std::hint::spin_loop();
                }
            }
        }
    }
}

/// Converts a clock time to a tokio deadline.
fn deadline(clock: &Clock, at: Instant) -> tokio::time::Instant {
    tokio::time::Instant::now() + clock.wall_until(at)
}

/// Hands every frame due within `lead` (wall time) to `out`; false when
/// `out` is closed.
fn deliver_due(
    clock: &Clock,
    core: &mut Receiver,
    out: &mpsc::Sender<Delivered>,
    lead: std::time::Duration,
) -> bool {
    let now = clock.now() + clock.scaled(lead);
    while core.poll_timeout().is_some_and(|at| at <= now) {
        match out.try_reserve() {
            Ok(permit) => {
                if let Some(frame) = core.poll_delivery(now) {
                    permit.send(frame);
                }
            }
            Err(mpsc::error::TrySendError::Full(())) => {
                core.reject_due(now, DropReason::OutputFull);
            }
            Err(mpsc::error::TrySendError::Closed(())) => return false,
        }
    }
    true
}

/// Hands one datagram, read at `now`, to `core`.
fn handle(
    now: Instant,
    core: &mut Receiver,
    position: &watch::Receiver<GeoPos>,
    datagram: Bytes,
    from: SocketAddr,
) {
    let rx_pos = *position.borrow();
    let len = datagram.len();
    match core.handle_datagram(now, &rx_pos, datagram) {
        Ok(_) => {}
        Err(reason @ DropReason::Frame(_)) => {
            tracing::debug!(%from, len, reason = %reason, "dropped datagram");
        }
        Err(reason) => {
            tracing::trace!(%from, reason = %reason, "dropped frame");
        }
    }
}

/// The receive loop: reads datagrams from `socket` into `core`, with this
/// node's position read from `position` at each arrival, and sends each
/// frame to `out` at its delivery time, in delivery-time order. Mirrors the
/// receive counters into `counters` as it goes. Returns when `shutdown`
/// completes or `out` is closed, counting frames still pending as
/// `shutdown_pending`, with the final counters.
#[allow(clippy::too_many_arguments)]
pub async fn run_receiver(
    clock: Clock,
    socket: Arc<GroupSocket>,
    mut core: Receiver,
    position: watch::Receiver<GeoPos>,
    out: mpsc::Sender<Delivered>,
    counters: SharedCounters,
    shutdown: impl Future<Output = ()>,
) -> Counters {
    let mut buf = vec![0u8; RECV_BUFFER];
    tokio::pin!(shutdown);
    let sleep = tokio::time::sleep(std::time::Duration::from_secs(3600));
    tokio::pin!(sleep);
    loop {
        if !deliver_due(&clock, &mut core, &out, std::time::Duration::ZERO) {
            break;
        }
        counters.lock().rx.clone_from(core.counters());
        let wake = core.poll_timeout();
        if let Some(at) = wake {
            sleep.as_mut().reset(deadline(&clock, at));
        }
        tokio::select! {
            biased;
            () = &mut shutdown => break,
            r = socket.socket.recv_from(&mut buf) => {
                match r {
                    Ok((n, from)) => handle(clock.now(), &mut core, &position, Bytes::copy_from_slice(&buf[..n]), from),
                    Err(e) => {
                        core.count_recv_error();
                        tracing::warn!(error = %e, "multicast receive");
                        continue;
                    }
                }
                for _ in 1..RECV_BATCH {
                    match socket.socket.try_recv_from(&mut buf) {
                        Ok((n, from)) => handle(clock.now(), &mut core, &position, Bytes::copy_from_slice(&buf[..n]), from),
                        Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                        Err(e) => {
                            core.count_recv_error();
                            tracing::warn!(error = %e, "multicast receive");
                            break;
                        }
                    }
                }
            }
            () = &mut sleep, if wake.is_some() => {}
        }
    }
    let abandoned = core.abandon_pending();
    let mut c = counters.lock();
    c.rx.clone_from(core.counters());
    tracing::info!(node = core.node().0, abandoned, counters = %c, "link receiver stopped");
    c.clone()
}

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
    /// their ratios ([`air::Air::busy_windows`]), for its congestion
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
                c.rx.dropped.add_n(crate::LinkDrop::Shutdown, untaken);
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_clock_runs_on_the_monotonic_clock_from_its_anchor() {
        let c = Clock::new(Instant::from_millis(1_000), 10.0);
        // Scenario time is a pure function of monotonic elapsed time.
        let w = c.wall_after(Duration::from_millis(250));
        assert_eq!(w, c.anchor_wall + Duration::from_millis(250));
        let a = c.now();
        let b = c.now();
        assert!(b >= a, "monotonic");
        assert_eq!(
            c.scaled(Duration::from_millis(150)),
            Duration::from_millis(1_500)
        );
        // Nothing stepped the system clock during this test.
        assert!(c.wall_drift_us().abs() < 50_000, "{}", c.wall_drift_us());
    }
}
