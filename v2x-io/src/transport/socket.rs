//! The multicast socket ([`GroupSocket`], set up with socket2: see the
//! transport's module docs) and the sender of link frames to the group
//! ([`UdpSender`]).

use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::Arc;

use socket2::{Domain, Protocol, Socket, Type};
use tokio::net::UdpSocket;

use v2x_node::types::TxMeta;
use v2x_radio::frame::{LinkFrameRepr, MAX_DATAGRAM};

use super::config::TransportConfig;
use super::counters::SharedCounters;

/// A UDP socket joined to the group. Leaves the group when dropped.
#[derive(Debug)]
pub struct GroupSocket {
    pub(super) socket: UdpSocket,
    group: Ipv4Addr,
    iface: Ipv4Addr,
    pub(super) dest: SocketAddr,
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
