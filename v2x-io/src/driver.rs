//! The tokio driver that runs one sans-IO [`Node`] on the UDP multicast
//! transport and the (optionally scaled) system clock: the production twin
//! of the in-process runner. One loop, as the style guide has it: sleep until
//! the node's `poll_timeout()` or a delivery, then `handle_*`, then drain
//! `poll_transmit`.

use std::future::Future;
use std::io::{self, Write};
use std::net::SocketAddr;
use std::time::Duration;

use tokio::sync::watch;

use crate::forward::{Forwarder, SinkStats};
use crate::pcap::{PcapTap, WsmPcapWriter};
use crate::transport::{Clock, Counters, Delivered, TransportConfig, UdpTransport};
use v2x_node::counts::percentile_rank;
use v2x_node::node::Node;
use v2x_node::types::Instant;
use v2x_radio::model::RadioModel;
use v2x_radio::LinkConfig;

/// A second input of the drive loop besides the link: datagrams on a UDP
/// socket of the caller's (an RSU's Immediate Forward port, say), each
/// handed with the node to `handle` inside the loop, so that what the node
/// queues there goes out at once through the same transport and capture.
pub struct ExtraInput<'a, N> {
    /// The socket, bound by the caller (made non-blocking here).
    pub socket: std::net::UdpSocket,
    /// Called with the node, the emulation time, the datagram and its
    /// source. A datagram longer than [`EXTRA_INPUT_MAX`] arrives cut to
    /// that length plus one octet, so the handler can tell it was longer.
    #[allow(clippy::type_complexity)]
    pub handle: Box<dyn FnMut(&mut N, Instant, &[u8], SocketAddr) + 'a>,
}

impl<N> std::fmt::Debug for ExtraInput<'_, N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExtraInput")
            .field("socket", &self.socket)
            .finish_non_exhaustive()
    }
}

/// The longest datagram an [`ExtraInput`] reads whole.
pub const EXTRA_INPUT_MAX: usize = 4096;

/// How to run a node.
#[derive(Debug)]
pub struct DriveConfig<W: Write> {
    /// Group, port, interface.
    pub transport: TransportConfig,
    /// The receiver-side radio model's `[link]` table.
    pub link: LinkConfig,
    /// Seed of the radio model.
    pub seed: u64,
    /// The emulation clock; `clock.start` is the scenario's time zero.
    pub clock: Clock,
    /// Capture of what the node sends and receives, if wanted.
    pub pcap: Option<WsmPcapWriter<W>>,
    /// Sinks of what the node accepts (`--forward`); none by default.
    pub forward: Forwarder,
}

/// What the driver saw.
#[derive(Debug, Clone, Default)]
pub struct DriveReport {
    /// The transport's counters (sent, received, delivered, dropped by reason).
    pub transport: Counters,
    /// Frames written to the capture.
    pub pcap_frames: u64,
    /// Whether writing the capture failed (it stopped there; the run went on).
    pub pcap_failed: bool,
    /// How late, in wall time, the node's timers (`poll_timeout`) were
    /// served: for the OBU agent, its 100 Hz control tick.
    pub ticks: TickLateness,
    /// Steps of the system clock seen during the run (more than
    /// [`CLOCK_STEP`] against the monotonic clock the driver runs on); each
    /// is logged and ignored.
    pub clock_steps: u64,
    /// Each `--forward` sink's counters, in the order given.
    pub forward: Vec<SinkStats>,
}

/// A move of the system clock against the monotonic clock this large counts
/// as a step.
pub const CLOCK_STEP: Duration = Duration::from_millis(100);

/// Lateness of timer wake-ups (wall time from the deadline `poll_timeout`
/// named to the `handle_timeout` call), as a fixed histogram: 10 µs buckets
/// up to 100 ms and one overflow bucket, so memory stays constant however
/// long the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TickLateness {
    buckets: Vec<u64>,
    /// Timer wake-ups measured.
    pub ticks: u64,
    /// The largest lateness, µs.
    pub max_us: u64,
}

const BUCKET_US: u64 = 10;
const BUCKETS: usize = 10_000;

impl Default for TickLateness {
    fn default() -> Self {
        TickLateness {
            buckets: vec![0; BUCKETS + 1],
            ticks: 0,
            max_us: 0,
        }
    }
}

impl TickLateness {
    /// Records one wake-up `late` after its deadline.
    pub fn record(&mut self, late: Duration) {
        let us = late.as_micros().min(u128::from(u64::MAX)) as u64;
        let i = ((us / BUCKET_US) as usize).min(BUCKETS);
        self.buckets[i] += 1;
        self.ticks += 1;
        self.max_us = self.max_us.max(us);
    }

    /// The `p`-th percentile (0..=100), µs, by the workspace's one
    /// definition ([`v2x_node::counts::percentile`]): the upper edge of the
    /// bucket holding that rank (the maximum for the overflow bucket);
    /// `None` before any wake-up.
    pub fn percentile_us(&self, p: f64) -> Option<u64> {
        let rank = percentile_rank(self.ticks, p)?;
        let mut seen = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen > rank {
                return Some(if i == BUCKETS {
                    self.max_us
                } else {
                    ((i as u64 + 1) * BUCKET_US).min(self.max_us)
                });
            }
        }
        Some(self.max_us)
    }
}

/// Runs `node` until `shutdown` completes or `done(node)` turns true.
/// `done` is called after every turn of the loop, so a caller can also use
/// it to checkpoint the node's outputs.
/// Errors are only those of setting the transport up; send failures and bad
/// input are counted and logged.
pub async fn drive<N: Node, W: Write>(
    node: &mut N,
    cfg: DriveConfig<W>,
    done: impl FnMut(&N) -> bool,
    shutdown: impl Future<Output = ()>,
) -> io::Result<DriveReport> {
    drive_with_input(node, cfg, None, done, shutdown).await
}

/// As [`drive`], with datagrams on `extra`'s socket handed to its handler
/// in the loop (between the node's timers and receptions, then its
/// transmissions drained as after any other input).
pub async fn drive_with_input<N: Node, W: Write>(
    node: &mut N,
    mut cfg: DriveConfig<W>,
    extra: Option<ExtraInput<'_, N>>,
    mut done: impl FnMut(&N) -> bool,
    shutdown: impl Future<Output = ()>,
) -> io::Result<DriveReport> {
    let clock = cfg.clock;
    let (extra_socket, mut extra_handle) = match extra {
        Some(ExtraInput { socket, handle }) => {
            socket.set_nonblocking(true)?;
            (Some(tokio::net::UdpSocket::from_std(socket)?), Some(handle))
        }
        None => (None, None),
    };
    let mut extra_buf = vec![0u8; EXTRA_INPUT_MAX + 1];
    let model = RadioModel::new(&cfg.link, cfg.seed, node.id(), clock.start)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e.to_string()))?;
    let (position_tx, position_rx) = watch::channel(node.position());
    let mut transport = UdpTransport::spawn_with_clock(&cfg.transport, model, position_rx, clock)?;
    let mut tap = cfg.pcap.take().map(PcapTap::new);
    let mut ticks = TickLateness::default();
    let mut clock_steps = 0u64;
    let mut drift_us = clock.wall_drift_us();
    let mut batch = Vec::new();
    tokio::pin!(shutdown);
    loop {
        let now = clock.now();
        let drift = clock.wall_drift_us();
        if drift.abs_diff(drift_us) > CLOCK_STEP.as_micros() as u64 {
            clock_steps += 1;
            tracing::warn!(
                step_ms = (drift - drift_us) as f64 / 1000.0,
                "the system clock stepped; the emulation keeps the monotonic clock"
            );
            drift_us = drift;
        }
        if node.poll_timeout().is_some_and(|t| t <= now) {
            // On the channel model, what its radio measured, before it
            // decides what and how to send.
            if let Some((windows, busy_sum)) = transport.channel_busy(now) {
                node.channel_busy(windows, busy_sum);
            }
            // Lateness of the node's own timer, counted when it is served
            // (its deadline moves): not the verification work it queues.
            let deadline = node.poll_deadline().filter(|t| *t <= now);
            node.handle_timeout(now);
            if let Some(d) = deadline.filter(|d| node.poll_deadline() != Some(*d)) {
                ticks.record(
                    now.saturating_since(d)
                        .div_f64(clock.scale.max(f64::MIN_POSITIVE)),
                );
            }
            let _ = position_tx.send(node.position());
        }
        // What the node accepted off its receive queue.
        while let Some(wsm) = node.poll_accepted() {
            cfg.forward.forward(&wsm);
        }
        while let Some(tx) = node.poll_transmit(now) {
            if let Some(tap) = &mut tap {
                tap.sent(&tx);
            }
            // Send failures are counted by the transport.
            let _ = transport.send(&tx.meta, &tx.wsm).await;
        }
        if done(node) {
            break;
        }
        let sleep_for = node
            .poll_timeout()
            .map_or(Duration::from_secs(3600), |t| clock.wall_until(t));
        // From here the node listens: a frame due before this instant
        // became due while the node was busy (verifying the last one).
        let listening_since = clock.now();
        tokio::select! {
            biased;
            () = &mut shutdown => break,
            delivered = transport.recv() => {
                let Some(d) = delivered else { break };
                // Each frame's reception time: when the node took it off the
                // link, measured, if it was listening when the frame became
                // due; if the frame became due while the node was busy, when
                // the link delivered it (its delivery time, or its arrival
                // if it came late), so the node's own processing (verifying
                // the frame before) does not count as link latency. Every
                // frame due now is taken, and stamped, before any is handled.
                let stamp = |d: &Delivered| {
                    if d.info.at < listening_since {
                        d.info.at.max(d.received_at)
                    } else {
                        clock.now()
                    }
                };
                batch.push((stamp(&d), d));
                while let Some(d) = transport.try_recv() {
                    batch.push((stamp(&d), d));
                }
                for (taken, d) in batch.drain(..) {
                    node.handle_receive(taken, &d.info, &d.wsm);
                    if node.accepted_last() {
                        cfg.forward.forward(&d.wsm);
                    }
                    if let Some(tap) = &mut tap {
                        tap.received(&d.info, &d.wsm);
                    }
                }
            }
            received = recv_extra(extra_socket.as_ref(), &mut extra_buf) => {
                match received {
                    Ok((n, from)) => {
                        if let Some(handle) = extra_handle.as_mut() {
                            handle(node, clock.now(), &extra_buf[..n], from);
                        }
                    }
                    // A transient error (an ICMP report): logged, the loop goes on.
                    Err(e) => tracing::warn!(error = %e, "extra input: receive failed"),
                }
            }
            () = tokio::time::sleep(sleep_for) => {}
        }
    }
    let counters = transport.close().await;
    let (mut pcap_frames, mut pcap_failed) = (0, false);
    if let Some(tap) = tap {
        pcap_frames = tap.frames();
        pcap_failed = tap.failed();
        // A capture that cannot be written (a full disk) is logged and
        // reported, never takes the run's results with it.
        if let Err(e) = tap.into_inner().flush() {
            tracing::error!(error = %e, "pcap flush failed; the capture is incomplete");
            pcap_failed = true;
        }
    }
    Ok(DriveReport {
        transport: counters,
        pcap_frames,
        pcap_failed,
        ticks,
        clock_steps,
        forward: cfg.forward.stats(),
    })
}

/// The next datagram on `socket`; pending for ever without one.
async fn recv_extra(
    socket: Option<&tokio::net::UdpSocket>,
    buf: &mut [u8],
) -> io::Result<(usize, SocketAddr)> {
    match socket {
        Some(s) => s.recv_from(buf).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_lateness_percentiles() {
        let mut t = TickLateness::default();
        assert_eq!(t.percentile_us(99.0), None);
        for us in 0..100 {
            t.record(Duration::from_micros(us * 10));
        }
        t.record(Duration::from_secs(2));
        assert_eq!(t.ticks, 101);
        assert_eq!(t.max_us, 2_000_000);
        assert_eq!(t.percentile_us(50.0), Some(510));
        assert_eq!(t.percentile_us(0.0), Some(10));
        assert_eq!(t.percentile_us(99.0), Some(1000));
        assert_eq!(t.percentile_us(100.0), Some(2_000_000));
    }
}
