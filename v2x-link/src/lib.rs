//! The emulated DSRC link shared by the emulators, the in-process runner,
//! tests and fuzzing.
//!
//! So far: [`pcap`], captures of WSMs as Wireshark expects them from a DSRC
//! radio (radiotap + 802.11 OCB + LLC/SNAP + WSMP).

pub mod pcap;
