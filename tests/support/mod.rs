//! Shared by the workspace tests that start real processes: where the
//! binaries are, running a test body inside a private network namespace,
//! and waiting for a child with a time limit.
#![allow(dead_code)] // each test file uses its own subset

#[path = "../../v2x-link/tests/common/netns.rs"]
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
