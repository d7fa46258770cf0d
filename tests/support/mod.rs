//! Shared by the workspace tests that start real processes: where the
//! binaries are, running a test body inside a private network namespace,
//! waiting for a child with a time limit, UDP ports and receivers, and
//! reading captures.
#![allow(dead_code)] // each test file uses its own subset

#[path = "../../v2x-io/tests/common/netns.rs"]
pub mod netns;

use std::path::PathBuf;
use std::process::{Child, ExitStatus};
use std::sync::Mutex;
use std::time::Duration;

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A binary of another workspace package, built next to `v2x` by
/// `cargo test --workspace` (those packages have integration tests, so
/// cargo builds their binaries).
pub fn sibling_bin(name: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_BIN_EXE_v2x")).with_file_name(name);
    assert!(
        path.exists(),
        "{} is missing: run `cargo test --workspace`, which builds the emulator binaries",
        path.display()
    );
    path
}

/// Namespaced runs of one test binary go one at a time: each starts several
/// processes, and the machine has two cores.
static SERIAL: Mutex<()> = Mutex::new(());

/// Holds the test binary's one-at-a-time lock (the one [`in_netns`] runs
/// under), for a test whose timing another test's processes would disturb.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `body` inside a private network namespace with only `lo` up: the
/// test re-executes itself under `unshare -rn` (see `netns`), and panics,
/// never skips, when that is not possible.
pub fn in_netns(name: &str, body: impl FnOnce()) {
    if netns::inside() {
        netns::assert_private();
        body();
    } else {
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        assert!(
            netns::reexec(&["--exact", name, "--nocapture", "--test-threads=1"]),
            "the namespaced run of {name} failed (see its output above)"
        );
    }
}

/// Waits for `child` at most `limit`; kills it (we started it) on timeout.
pub fn wait(mut child: Child, what: &str, limit: Duration) -> ExitStatus {
    let deadline = std::time::Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The USDOT ODE's way of finding a J2735 message in a UDP datagram, read
/// from its UDP receivers (independently of `v2x_io::forward`, which the
/// tests check against it): the message starts at its start flag, the
/// MessageFrame's two messageId octets, taken at offset 0 or else at its
/// first occurrence from offset 2 on; the generic receiver takes the known
/// type whose flag comes first; a signed SPDU is kept from the `03 81 00`
/// before the start.
pub mod ode {
    /// messageIds whose flags the ODE's generic receiver looks for.
    pub const GENERIC: [u16; 10] = [18, 19, 20, 28, 29, 30, 31, 32, 33, 41];
    /// The messageIds our stack sends: BSM, TIM, QueueWarning,
    /// SpeedHarmonization.
    pub const OURS: [u16; 4] = [20, 31, 248, 249];

    /// Where a receiver looking for `id` takes the message to start.
    pub fn locate(d: &[u8], id: u16) -> Option<usize> {
        let flag = id.to_be_bytes();
        let first = (0..d.len().saturating_sub(1)).find(|&i| d[i..i + 2] == flag)?;
        if first == 0 {
            return Some(0);
        }
        (2..d.len().saturating_sub(1)).find(|&i| d[i..i + 2] == flag)
    }

    /// The first of `ids` to be found, and where.
    pub fn detect(d: &[u8], ids: &[u16]) -> Option<(u16, usize)> {
        let mut best: Option<(u16, usize)> = None;
        for &id in ids {
            if let Some(at) = locate(d, id) {
                if best.is_none_or(|(_, b)| at < b) {
                    best = Some((id, at));
                }
            }
        }
        best
    }

    /// What the ODE keeps of `d` for a message starting at `at`.
    pub fn keep(d: &[u8], at: usize) -> &[u8] {
        let signed = (0..at.saturating_sub(2)).find(|&i| d[i..i + 3] == [0x03, 0x81, 0x00]);
        &d[signed.unwrap_or(at)..]
    }

    /// The MessageFrame the ODE decodes from `d` looking for `ids`: its
    /// messageId and octets (out of a signed SPDU, when it kept one);
    /// `None` when it finds none.
    pub fn frame(d: &[u8], ids: &[u16]) -> Option<(u16, Vec<u8>)> {
        let (id, at) = detect(d, ids)?;
        let kept = keep(d, at);
        let frame = if kept.starts_with(&[0x03, 0x81]) {
            v2x_codec::ieee1609dot2::parse(kept)
                .ok()?
                .payload()
                .to_vec()
        } else {
            kept.to_vec()
        };
        Some((id, frame))
    }
}

/// A UDP receiver on 127.0.0.1 recording every datagram with its arrival
/// time, on a thread, until [`Collector::finish`].
#[derive(Debug)]
pub struct Collector {
    port: u16,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<Vec<(std::time::Instant, Vec<u8>)>>,
}

impl Collector {
    /// Binds 127.0.0.1 on a free port and starts reading.
    pub fn start() -> Self {
        use std::sync::atomic::Ordering;
        let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        let port = socket.local_addr().unwrap().port();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut got = Vec::new();
            let mut buf = vec![0u8; 65_536];
            loop {
                match socket.recv(&mut buf) {
                    Ok(n) => got.push((std::time::Instant::now(), buf[..n].to_vec())),
                    Err(_) if flag.load(Ordering::Relaxed) => break,
                    Err(_) => {}
                }
            }
            got
        });
        Collector { port, stop, thread }
    }

    /// Its port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Stops (after what is queued is read) and returns what arrived.
    pub fn finish(self) -> Vec<(std::time::Instant, Vec<u8>)> {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

/// A free UDP port on 127.0.0.1 (bound, then closed): nothing listens on
/// it until a process binds it.
pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Every packet of the capture `pcap`: its time and octets.
pub fn pcap_packets(pcap: &std::path::Path) -> Vec<(Duration, Vec<u8>)> {
    let file = std::fs::File::open(pcap).unwrap();
    let mut reader = pcap_file::pcap::PcapReader::new(file).unwrap();
    let mut out = Vec::new();
    while let Some(packet) = reader.next_packet() {
        let packet = packet.unwrap();
        out.push((packet.timestamp, packet.data.into_owned()));
    }
    out
}

/// Every frame of a pcap of ours: its time, transmitter MAC and WSM.
pub fn pcap_wsms(pcap: &std::path::Path) -> Vec<(Duration, [u8; 6], Vec<u8>)> {
    pcap_packets(pcap)
        .into_iter()
        .map(|(timestamp, data)| {
            // radiotap length, then 802.11 addr2 (transmitter) at offset 10.
            let rt = usize::from(u16::from_le_bytes([data[2], data[3]]));
            let mut source = [0u8; 6];
            source.copy_from_slice(&data[rt + 10..rt + 16]);
            let wsm = v2x_io::pcap::wsm_from_radiotap(&data).unwrap().to_vec();
            (timestamp, source, wsm)
        })
        .collect()
}
