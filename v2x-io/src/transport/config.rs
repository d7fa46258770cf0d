//! What a node's UDP transport is set up with: the group, the interface,
//! the bounds of what it holds, and how it delivers.

use std::net::Ipv4Addr;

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
pub(super) const RECV_BATCH: usize = 64;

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
    /// `max_pending`); [`v2x_radio::queue::DEFAULT_MAX_PENDING_BYTES`].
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
            max_pending: v2x_radio::queue::DEFAULT_MAX_PENDING,
            max_pending_bytes: v2x_radio::queue::DEFAULT_MAX_PENDING_BYTES,
            output_capacity: 4096,
            socket_recv_buffer: 4 << 20,
            high_res_delivery: true,
            delivery_spin: std::time::Duration::from_micros(50),
            handover_lead: std::time::Duration::from_millis(1),
        }
    }
}
