//! The emulated link's I/O: everything that touches the OS, around the
//! sans-IO radio of `v2x-radio` and the nodes of `v2x-node`.
//!
//! - [`transport`]: UDP multicast between processes, the radio model applied
//!   at each receiver (tokio + socket2, around a sans-IO core), the delivery
//!   thread and its clocks.
//! - [`driver`]: the tokio loop that runs one node on the UDP transport.
//! - [`pcap`]: captures of WSMs as Wireshark expects them from a DSRC radio.
//! - [`forward`]: `--forward` sinks: what a node accepted, to the ODE, V2X
//!   Hub or any UDP receiver.

pub mod driver;
pub mod forward;
pub mod pcap;
pub mod transport;

pub use transport::{TransportConfig, UdpTransport};
