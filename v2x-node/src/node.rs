//! What every emulated node (RSU, UAV-borne OBU, ego OBU, background car)
//! looks like to the runners: a sans-IO state machine in the manner of
//! quinn-proto. Nodes hand out typed [`Transmit`]s (the header fields the
//! link needs and the WSM octets) and take typed receptions ([`RxInfo`] and
//! the WSM). The link frame, the emulation header in front of the WSM, is
//! only the UDP transport's wire encoding: written once on send and checked
//! once on receive by [`v2x_io::transport`]; the in-memory medium passes the
//! typed values through without serializing them.

use bytes::Bytes;

use crate::types::{GeoPos, Instant, NodeId, TxMeta};

/// One broadcast a node wants sent: what the link needs to know of it, and
/// the WSM (WSMP header, 1609.2 data, MessageFrame).
#[derive(Debug, Clone, PartialEq)]
pub struct Transmit {
    /// Sender, sequence number, transmit time, position, power, channel.
    pub meta: TxMeta,
    /// The WSM octets.
    pub wsm: Bytes,
}

/// What the receiving side of the link tells a node about a reception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RxInfo {
    /// The transmitting node, as its header names it.
    pub sender: NodeId,
    /// The sender's sequence number.
    pub seq: u32,
    /// When it was sent (the sender's clock, shared by every node).
    pub tx_time: Instant,
    /// Where the transmitter was.
    pub position: GeoPos,
    /// Transmit power, dBm.
    pub tx_power_dbm: f64,
    /// DSRC channel.
    pub channel: u8,
    /// Modelled received power, dBm, where the radio model has one.
    pub rx_power_dbm: Option<f64>,
    /// Scheduled delivery time: `tx_time` plus the modelled latency.
    pub at: Instant,
}

impl RxInfo {
    /// The reception of a transmission described by `meta`, due at `at`.
    pub fn new(meta: &TxMeta, at: Instant, rx_power_dbm: Option<f64>) -> Self {
        RxInfo {
            sender: meta.sender,
            seq: meta.seq,
            tx_time: meta.tx_time,
            position: meta.position,
            tx_power_dbm: meta.tx_power_dbm,
            channel: meta.channel,
            rx_power_dbm,
            at,
        }
    }

    /// The transmission's header fields.
    pub fn meta(&self) -> TxMeta {
        TxMeta {
            sender: self.sender,
            seq: self.seq,
            tx_time: self.tx_time,
            position: self.position,
            tx_power_dbm: self.tx_power_dbm,
            channel: self.channel,
        }
    }

    /// The signal level a capture shows: the received power where modelled,
    /// else the transmit power, in whole dBm.
    pub fn signal_dbm(&self) -> i8 {
        dbm_i8(self.rx_power_dbm.unwrap_or(self.tx_power_dbm))
    }
}

/// A power in dBm rounded and clamped to a signed octet (radiotap's and
/// WSMP's field).
pub fn dbm_i8(dbm: f64) -> i8 {
    dbm.round().clamp(-128.0, 127.0) as i8
}

/// A sans-IO node.
pub trait Node {
    /// The node's id (the sender id of its transmissions).
    fn id(&self) -> NodeId;

    /// Where the node is now (the receiver position for the link model).
    fn position(&self) -> GeoPos;

    /// A WSM delivered to this node by the link (after the radio model), at
    /// `now`, with what the link knows of it. Malformed input is counted,
    /// never fatal.
    fn handle_receive(&mut self, now: Instant, rx: &RxInfo, wsm: &[u8]);

    /// Whether the last [`Self::handle_receive`] accepted its WSM: what a
    /// runner forwards to `--forward` sinks ([`v2x_io::forward`]). Default:
    /// never.
    fn accepted_last(&self) -> bool {
        false
    }

    /// A WSM accepted since the last call that [`Self::accepted_last`] did
    /// not report (one verified later, off a receive queue): call until
    /// `None` after every `handle_*` call, to forward them too. Default:
    /// none.
    fn poll_accepted(&mut self) -> Option<bytes::Bytes> {
        None
    }

    /// The next broadcast, if any. Call until `None` after every `handle_*`
    /// call.
    #[must_use]
    fn poll_transmit(&mut self, now: Instant) -> Option<Transmit>;

    /// When `handle_timeout` wants to be called next; `None` when the node
    /// has nothing more to do.
    #[must_use]
    fn poll_timeout(&self) -> Option<Instant>;

    /// The earliest of the node's own timers (what it must do on time:
    /// the OBU agent's control tick and BSMs), without work it scheduled
    /// for itself when it can (verifying what waits): what the driver
    /// measures timer lateness on. Default: [`Self::poll_timeout`].
    #[must_use]
    fn poll_deadline(&self) -> Option<Instant> {
        self.poll_timeout()
    }

    /// Advances the node's timers to `now`.
    fn handle_timeout(&mut self, now: Instant);

    /// The channel busy ratio its radio measured (`windows` 100 ms windows
    /// closed so far, their ratios summing to `busy_sum`), for a node that
    /// runs congestion control; the default ignores it.
    fn channel_busy(&mut self, windows: u64, busy_sum: f64) {
        let _ = (windows, busy_sum);
    }
}
