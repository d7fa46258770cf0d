//! The tokio receive loop ([`run_receiver`]) around the sans-IO
//! [`Receiver`], and the two steps it shares with the delivery thread:
//! taking a datagram in ([`handle`]) and handing due frames out
//! ([`deliver_due`]).

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::sync::Arc;

use bytes::Bytes;
use tokio::sync::{mpsc, watch};

use v2x_node::types::{GeoPos, Instant};

use super::clock::{deadline, Clock};
use super::config::{RECV_BATCH, RECV_BUFFER};
use super::counters::{Counters, SharedCounters};
use super::receiver::{Delivered, DropReason, Receiver};
use super::socket::GroupSocket;

/// Hands every frame due within `lead` (wall time) to `out`; false when
/// `out` is closed.
pub(super) fn deliver_due(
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
pub(super) fn handle(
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
