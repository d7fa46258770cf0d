//! What the access layers report in `metrics.json` (`link.channel` for the
//! 802.11p channel): plain data, apart from the layers that fill it, so that
//! the medium's counters can carry it without depending on a layer.

use serde::Serialize;

/// What the channel did at one node, in `metrics.json` (`link.channel`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeChannel {
    /// The node.
    pub id: u32,
    /// Frames it put on air.
    pub sent: u64,
    /// Frames still waiting for channel access when the report was made.
    pub queued: u64,
    /// Channel busy ratio windows (100 ms) closed.
    pub cbr_windows: u64,
    /// Mean busy ratio over them: the fraction of time the node sensed the
    /// medium busy (its own transmissions included).
    pub cbr_mean: f64,
    /// Busiest window's ratio.
    pub cbr_max: f64,
    /// Mean channel access delay (ms): from handing the frame to the medium
    /// to its first symbol on air.
    pub access_delay_ms_mean: Option<f64>,
    /// 99th percentile of it (nearest rank, [`v2x_node::counts::percentile`]).
    pub access_delay_ms_p99: Option<f64>,
}

/// The channel's per-node view (`model = "channel"` only).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelReport {
    /// The data rate of every frame (Mb/s).
    pub data_rate_mbps: f64,
    /// AIFS (µs) of the access category.
    pub aifs_us: u64,
    /// CWmin of the access category (slots).
    pub cw_min: u32,
    /// Per node that listens, in node id order.
    pub nodes: Vec<NodeChannel>,
    /// The transmit-only nodes together (`traffic.receive = "none"`), if
    /// any: their busy ratio is not measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transmit_only: Option<TransmitOnlyChannel>,
}

/// The transmit-only nodes' channel access, summed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransmitOnlyChannel {
    /// How many.
    pub nodes: u64,
    /// Frames they put on air.
    pub sent: u64,
    /// Frames still waiting for channel access when the report was made.
    pub queued: u64,
    /// Mean access delay over all their frames (ms).
    pub access_delay_ms_mean: Option<f64>,
    /// 99th percentile of it over all their frames (ms).
    pub access_delay_ms_p99: Option<f64>,
}
