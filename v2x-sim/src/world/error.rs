//! Why a world could not be built or stepped.

use v2x_io::pcap::PcapError;
use v2x_radio::medium::MediumError;

use crate::keys::KeysError;

/// Why a world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The `[link]` table or the node set is not one the medium accepts.
    #[error("link: {0}")]
    Medium(#[from] MediumError),
    /// A capture could not be started.
    #[error(transparent)]
    Pcap(#[from] PcapError),
    /// The `[security]` table's PKI.
    #[error(transparent)]
    Keys(#[from] KeysError),
    /// The SUMO co-simulation.
    #[error("SUMO traffic: {0}")]
    Sumo(#[from] v2x_traci::SumoError),
    /// The SUMO run's temporary folder.
    #[error("SUMO traffic: cannot create a temporary folder")]
    TempDir(#[source] std::io::Error),
}
