//! High-resolution delivery (Linux, issue 16): one thread per receiving
//! process reads the group socket with kernel receive timestamps and hands
//! each frame over at its delivery time.
//!
//! - **Deadline.** The thread sleeps in `poll(2)` on the socket, a stop
//!   eventfd and a `CLOCK_MONOTONIC` timerfd armed *absolutely*
//!   (`TFD_TIMER_ABSTIME`) [`DeliveryConfig::spin`] before the next delivery
//!   time, then spins the rest on the monotonic clock. Nothing is ever
//!   handed over before its time; timer slack is set to 1 ns for the
//!   thread, so the kernel does not round its wake-ups.
//! - **Receive time.** `SO_TIMESTAMPNS`: the receive time the receiver's
//!   checks see is the kernel's, not when the thread got round to reading
//!   (mapped onto the emulation clock through the age of the datagram).
//! - **Socket buffer.** Sized for the offered rate ([`super::TransportConfig::for_rate`]);
//!   `SO_RCVBUFFORCE` is tried first (it needs `CAP_NET_ADMIN`), then
//!   `SO_RCVBUF` (capped by `net.core.rmem_max`), and what the kernel
//!   granted is logged. Datagrams the kernel still drops for a full buffer
//!   are counted from `SO_RXQ_OVFL` (`socket_overflow`).
//! - **Pending frames.** The bounded, counted [`Receiver`] queue, as before;
//!   the handover to the node is the same bounded channel.
//!
//! The node above still runs on tokio. Waking a parked tokio worker from
//! another thread costs about 0.1 ms on a virtual machine, so the thread
//! hands each frame over [`DeliveryConfig::lead`] (1 ms) before its delivery time
//! and [`super::UdpTransport::recv`] holds it to the time on the monotonic
//! clock: the node sees it at its time, not a wake-up later (the
//! `udp_latency` bench measures it against a plain socket pair on the same
//! timer).

use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd};
use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use nix::errno::Errno;
use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use nix::sys::eventfd::{EfdFlags, EventFd};
use nix::sys::socket::{recvmsg, setsockopt, sockopt, ControlMessageOwned, MsgFlags, SockaddrIn};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};
use tokio::sync::{mpsc, oneshot, watch};

use super::clock::{spin_until, unix_now, Clock};
use super::config::{RECV_BATCH, RECV_BUFFER};
use super::counters::{Counters, SharedCounters};
use super::receive::{deliver_due, handle};
use super::receiver::{Delivered, Receiver};
use super::socket::GroupSocket;
use v2x_node::types::GeoPos;

/// How the delivery thread waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeliveryConfig {
    /// The thread wakes this long before a hand-over time and spins the
    /// rest: about the machine's wake-up latency. 50 µs.
    pub spin: Duration,
    /// Frames are handed over this long before their delivery time, for
    /// the receiving task to wake ([`super::UdpTransport::recv`] holds them
    /// to their time). 1 ms.
    pub lead: Duration,
}

impl Default for DeliveryConfig {
    fn default() -> Self {
        DeliveryConfig {
            spin: Duration::from_micros(50),
            lead: Duration::from_millis(1),
        }
    }
}

/// An absolute `CLOCK_MONOTONIC` deadline timer that wakes
/// [`DeliveryConfig::spin`] early and spins to the deadline.
#[derive(Debug)]
pub struct DeadlineTimer {
    fd: TimerFd,
    /// A `std::time::Instant` and the monotonic clock's reading then
    /// (`Instant` is `CLOCK_MONOTONIC` on Linux).
    base: (std::time::Instant, Duration),
    armed: Option<std::time::Instant>,
    spin: Duration,
}

impl DeadlineTimer {
    /// A disarmed timer; also sets the calling thread's timer slack to 1 ns.
    pub fn new(config: DeliveryConfig) -> io::Result<Self> {
        if let Err(e) = nix::sys::prctl::set_timerslack(1) {
            tracing::debug!(error = %e, "timer slack left as it was");
        }
        let fd = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )?;
        let now = std::time::Instant::now();
        let mono = nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)?;
        Ok(DeadlineTimer {
            fd,
            base: (now, Duration::from(mono)),
            armed: None,
            spin: config.spin,
        })
    }

    /// The descriptor to poll for readability.
    pub fn as_fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }

    /// Arms the timer to wake `spin` before `deadline`; a no-op when it is
    /// armed for that deadline already.
    pub fn arm(&mut self, deadline: std::time::Instant) -> io::Result<()> {
        if self.armed == Some(deadline) {
            return Ok(());
        }
        let wake = deadline
            .checked_sub(self.spin)
            .unwrap_or(deadline)
            .saturating_duration_since(self.base.0);
        // A zero expiry would disarm: the base reading is never zero.
        let at = TimeSpec::from_duration(self.base.1 + wake);
        self.fd.set(
            Expiration::OneShot(at),
            TimerSetTimeFlags::TFD_TIMER_ABSTIME,
        )?;
        self.armed = Some(deadline);
        Ok(())
    }

    /// Disarms the timer.
    pub fn disarm(&mut self) -> io::Result<()> {
        if self.armed.take().is_some() {
            self.fd.unset()?;
        }
        Ok(())
    }

    /// Call when the descriptor polled readable: clears it and spins until
    /// the deadline it was armed for. False when it was not armed.
    pub fn fire(&mut self) -> bool {
        // Non-blocking: EAGAIN when it had not expired (a spurious wake).
        let mut expirations = [0u8; 8];
        let _ = nix::unistd::read(&self.fd, &mut expirations);
        let Some(deadline) = self.armed.take() else {
            return false;
        };
        spin_until(deadline);
        true
    }

    /// Blocks the calling thread until `deadline` (sleep, then spin).
    pub fn sleep_until(&mut self, deadline: std::time::Instant) -> io::Result<()> {
        if std::time::Instant::now() >= deadline {
            return Ok(());
        }
        self.arm(deadline)?;
        loop {
            let mut fds = [PollFd::new(self.as_fd(), PollFlags::POLLIN)];
            match poll(&mut fds, PollTimeout::NONE) {
                Ok(_) | Err(Errno::EINTR) => {}
                Err(e) => return Err(e.into()),
            }
            if fds[0]
                .revents()
                .is_some_and(|r| r.contains(PollFlags::POLLIN))
            {
                self.fire();
                return Ok(());
            }
        }
    }
}

/// Tells the delivery thread to stop (also when dropped).
#[derive(Debug)]
pub(super) struct StopHandle(Arc<EventFd>);

impl StopHandle {
    pub(super) fn stop(&self) {
        if let Err(e) = self.0.write(1) {
            tracing::warn!(error = %e, "stopping the delivery thread");
        }
    }
}

impl Drop for StopHandle {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Enables kernel receive timestamps and overflow counts on `socket`, and
/// sizes its receive buffer to `want` octets; returns what the kernel
/// granted (as it reports it: twice what is usable).
pub(super) fn configure_socket(socket: &GroupSocket, want: usize) -> io::Result<usize> {
    let fd = socket.socket().as_fd();
    setsockopt(&fd, sockopt::ReceiveTimestampns, &true)?;
    setsockopt(&fd, sockopt::RxqOvfl, &1)?;
    if setsockopt(&fd, sockopt::RcvBufForce, &want).is_err() {
        setsockopt(&fd, sockopt::RcvBuf, &want)?;
    }
    let granted = nix::sys::socket::getsockopt(&fd, sockopt::RcvBuf)?;
    if granted < want {
        tracing::warn!(
            want,
            granted,
            "socket receive buffer capped by net.core.rmem_max; datagrams dropped by the kernel are counted as socket_overflow"
        );
    } else {
        tracing::debug!(want, granted, "socket receive buffer");
    }
    Ok(granted)
}

/// Starts the delivery thread; its final counters arrive on the returned
/// channel when it stops (on [`StopHandle::stop`] or when `out` closes).
#[allow(clippy::too_many_arguments)]
pub(super) fn spawn(
    clock: Clock,
    socket: Arc<GroupSocket>,
    core: Receiver,
    position: watch::Receiver<GeoPos>,
    out: mpsc::Sender<Delivered>,
    counters: SharedCounters,
    config: DeliveryConfig,
) -> io::Result<(StopHandle, oneshot::Receiver<Counters>)> {
    let stop = Arc::new(EventFd::from_flags(
        EfdFlags::EFD_NONBLOCK | EfdFlags::EFD_CLOEXEC,
    )?);
    let (done_tx, done_rx) = oneshot::channel();
    let thread_stop = Arc::clone(&stop);
    std::thread::Builder::new()
        .name(format!("v2x-delivery-{}", core.node().0))
        .spawn(move || {
            let c = run(
                clock,
                &socket,
                core,
                &position,
                &out,
                &counters,
                &thread_stop,
                config,
            );
            let _ = done_tx.send(c);
        })?;
    Ok((StopHandle(stop), done_rx))
}

#[allow(clippy::too_many_arguments)]
fn run(
    clock: Clock,
    socket: &GroupSocket,
    mut core: Receiver,
    position: &watch::Receiver<GeoPos>,
    out: &mpsc::Sender<Delivered>,
    counters: &SharedCounters,
    stop: &EventFd,
    config: DeliveryConfig,
) -> Counters {
    let mut timer = match DeadlineTimer::new(config) {
        Ok(t) => t,
        Err(e) => {
            tracing::error!(error = %e, "delivery timer; the receiver stops");
            let mut c = counters.lock();
            c.rx.clone_from(core.counters());
            return c.clone();
        }
    };
    let mut buf = vec![0u8; RECV_BUFFER];
    let mut cmsg = nix::cmsg_space!(TimeSpec, u32);
    let sock_fd = socket.socket().as_fd();
    loop {
        if !deliver_due(&clock, &mut core, out, config.lead) {
            break;
        }
        counters.lock().rx.clone_from(core.counters());
        let armed = match core.poll_timeout() {
            Some(at) => timer.arm(
                clock
                    .mono_at(at)
                    .checked_sub(config.lead)
                    .unwrap_or_else(std::time::Instant::now),
            ),
            None => timer.disarm(),
        };
        if let Err(e) = armed {
            tracing::error!(error = %e, "arming the delivery timer; the receiver stops");
            break;
        }
        let mut fds = [
            PollFd::new(stop.as_fd(), PollFlags::POLLIN),
            PollFd::new(timer.as_fd(), PollFlags::POLLIN),
            PollFd::new(sock_fd, PollFlags::POLLIN),
        ];
        match poll(&mut fds, PollTimeout::NONE) {
            Ok(_) | Err(Errno::EINTR) => {}
            Err(e) => {
                tracing::error!(error = %e, "poll; the receiver stops");
                break;
            }
        }
        let ready = |i: usize| {
            fds[i]
                .revents()
                .is_some_and(|r| r.intersects(PollFlags::POLLIN | PollFlags::POLLERR))
        };
        let (stopped, timed, readable) = (ready(0), ready(1), ready(2));
        if stopped {
            break;
        }
        if timed {
            timer.fire();
            // Hand over at once what is due: the datagrams can wait.
            continue;
        }
        if readable {
            receive_batch(&clock, &mut core, position, sock_fd, &mut buf, &mut cmsg);
        }
    }
    let abandoned = core.abandon_pending();
    let mut c = counters.lock();
    c.rx.clone_from(core.counters());
    tracing::info!(node = core.node().0, abandoned, counters = %c, "link receiver stopped");
    c.clone()
}

/// Reads up to [`RECV_BATCH`] datagrams without blocking.
fn receive_batch(
    clock: &Clock,
    core: &mut Receiver,
    position: &watch::Receiver<GeoPos>,
    fd: BorrowedFd<'_>,
    buf: &mut [u8],
    cmsg: &mut Vec<u8>,
) {
    for _ in 0..RECV_BATCH {
        let (n, from, kernel_rx, overflow) = {
            let mut iov = [io::IoSliceMut::new(&mut buf[..])];
            let msg = match recvmsg::<SockaddrIn>(
                fd.as_raw_fd(),
                &mut iov,
                Some(&mut *cmsg),
                MsgFlags::MSG_DONTWAIT,
            ) {
                Ok(m) => m,
                Err(Errno::EAGAIN) => return,
                Err(Errno::EINTR) => continue,
                Err(e) => {
                    core.count_recv_error();
                    tracing::warn!(error = %e, "multicast receive");
                    return;
                }
            };
            let (mut kernel_rx, mut overflow) = (None, None);
            if let Ok(cmsgs) = msg.cmsgs() {
                for c in cmsgs {
                    match c {
                        ControlMessageOwned::ScmTimestampns(ts) => {
                            kernel_rx = Some(Duration::from(ts));
                        }
                        ControlMessageOwned::RxqOvfl(dropped) => overflow = Some(dropped),
                        _ => {}
                    }
                }
            }
            (msg.bytes, msg.address, kernel_rx, overflow)
        };
        if let Some(dropped) = overflow {
            core.set_socket_overflow(u64::from(dropped));
        }
        // The datagram's age since the kernel had it, on the wall clock
        // (both readings are of CLOCK_REALTIME, a step between them aside),
        // taken back from the emulation clock's now. The wall clock is read
        // first: a preemption between the two readings then makes the
        // datagram look younger, never older than it is (read the other way
        // round, a loaded machine put receptions 163 µs before their
        // sender's stamp).
        let wall = unix_now();
        let now = clock.now();
        let rx_time = match kernel_rx {
            Some(k) => {
                let waited = Duration::from_micros(wall.micros())
                    .saturating_sub(k)
                    .min(Duration::from_secs(1));
                v2x_node::Instant(
                    now.micros()
                        .saturating_sub(clock.scaled(waited).as_micros() as u64),
                )
            }
            None => now,
        };
        let from = from.map_or_else(
            || std::net::SocketAddr::from(([0, 0, 0, 0], 0)),
            |a| std::net::SocketAddr::V4(a.into()),
        );
        let datagram = Bytes::copy_from_slice(&buf[..n.min(RECV_BUFFER)]);
        handle(rx_time, core, position, datagram, from);
    }
}
