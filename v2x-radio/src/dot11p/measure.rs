//! What the 802.11p layer measures at each node: its channel busy ratio
//! over 100 ms windows and its access delays, for the congestion control of
//! the nodes and for `metrics.json` (`link.channel`).

use v2x_node::counts::percentile;
use v2x_node::types::{Instant, NodeId};

use super::mac::{Dot11p, Mac};
use crate::report::{ChannelReport, NodeChannel, TransmitOnlyChannel};
use crate::state::MediumState;

impl Dot11p {
    /// Node `id`'s channel busy ratio at `now` over the 100 ms windows
    /// closed so far: how many, and the sum of their ratios (so a caller
    /// that last asked after `n0` windows with sum `s0` gets the mean of
    /// those since as `(s - s0) / (n - n0)`). `None` without the channel
    /// model, or for an unknown or transmit-only node.
    pub(super) fn node_busy_windows(
        &self,
        state: &MediumState,
        id: NodeId,
        now: Instant,
    ) -> Option<(u64, f64)> {
        let ch = self;
        let slot = *state.index.get(&id)?;
        let mac = &ch.macs[slot];
        if !mac.listens {
            return None;
        }
        let mut w = mac.windows.clone();
        if mac.busy {
            w.add_busy(mac.busy_since.micros(), now.micros());
        }
        w.close_until(now.micros());
        let (closed, mean, _) = w.summary();
        Some((closed, mean * closed as f64))
    }

    /// The channel's per-node report up to the latest time seen: each
    /// listening node, and the transmit-only ones summed.
    pub(super) fn channel_report(&self, state: &MediumState) -> ChannelReport {
        let ch = self;
        let now = state.now;
        let delay_stats = |delays: &mut Vec<u64>| {
            delays.sort_unstable();
            let mean = (!delays.is_empty())
                .then(|| delays.iter().sum::<u64>() as f64 / delays.len() as f64 / 1e3);
            (mean, percentile(delays, 99.0).map(|d| d as f64 / 1e3))
        };
        let mut nodes: Vec<NodeChannel> = ch
            .macs
            .iter()
            .filter(|mac| mac.listens)
            .map(|mac| {
                let mut w = mac.windows.clone();
                if mac.busy {
                    w.add_busy(mac.busy_since.micros(), now.micros());
                }
                w.close_until(now.micros());
                let (cbr_windows, cbr_mean, cbr_max) = w.summary();
                let (mean, p99) = delay_stats(&mut mac.delays_us.clone());
                NodeChannel {
                    id: mac.id.0,
                    sent: mac.sent,
                    queued: mac.queue.len() as u64,
                    cbr_windows,
                    cbr_mean,
                    cbr_max,
                    access_delay_ms_mean: mean,
                    access_delay_ms_p99: p99,
                }
            })
            .collect();
        nodes.sort_by_key(|n| n.id);
        let quiet: Vec<&Mac> = ch.macs.iter().filter(|mac| !mac.listens).collect();
        let transmit_only = (!quiet.is_empty()).then(|| {
            let mut delays: Vec<u64> = quiet
                .iter()
                .flat_map(|m| m.delays_us.iter().copied())
                .collect();
            let (mean, p99) = delay_stats(&mut delays);
            TransmitOnlyChannel {
                nodes: quiet.len() as u64,
                sent: quiet.iter().map(|m| m.sent).sum(),
                queued: quiet.iter().map(|m| m.queue.len() as u64).sum(),
                access_delay_ms_mean: mean,
                access_delay_ms_p99: p99,
            }
        });
        ChannelReport {
            data_rate_mbps: ch.params.rate_mbps,
            aifs_us: ch.params.aifs_us,
            cw_min: ch.params.edca.cw_min,
            nodes,
            transmit_only,
        }
    }
}
