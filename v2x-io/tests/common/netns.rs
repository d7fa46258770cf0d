//! Runs code that sends multicast inside a private network namespace the
//! process makes itself (DESIGN.md section 4): the current executable
//! re-executes itself under `unshare -rn` with only `lo` up, so no datagram
//! can leave the machine. Shared by `tests/udp_netns.rs` and
//! `benches/udp_latency.rs` (through `#[path]`).

use std::process::Command;

/// Set in the child that runs inside the namespace.
pub const MARKER: &str = "V2X_LINK_IN_PRIVATE_NETNS";

/// Whether this process is the re-executed child.
pub fn inside() -> bool {
    std::env::var_os(MARKER).is_some()
}

/// Panics unless this process really is in a network namespace whose only
/// interface is `lo` (a stray marker variable must not send multicast on a
/// real network).
pub fn assert_private() {
    let dev = std::fs::read_to_string("/proc/self/net/dev")
        .expect("reading /proc/self/net/dev to check the network namespace");
    let ifaces: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    assert_eq!(
        ifaces,
        ["lo"],
        "{MARKER} is set but this network namespace has interfaces {ifaces:?}: \
         refusing to send multicast outside a private namespace"
    );
}

/// Re-executes the current executable with `args` inside a new user and
/// network namespace with `lo` up, and returns whether it succeeded. Panics
/// with an explanation when the namespace cannot be made: these tests never
/// skip silently.
pub fn reexec(args: &[&str]) -> bool {
    let probe = Command::new("unshare")
        .args(["-rn", "sh", "-c", "ip link set lo up"])
        .output();
    match probe {
        Err(e) => panic!(
            "cannot run `unshare` ({e}): the UDP multicast tests run only inside a private \
             network namespace (`unshare -rn`, util-linux) with `ip` (iproute2); install them"
        ),
        Ok(out) if !out.status.success() => panic!(
            "`unshare -rn sh -c 'ip link set lo up'` failed ({}): {}\n\
             The UDP multicast tests run only inside a private network namespace and will not \
             send multicast on this machine's network. Allow unprivileged user namespaces \
             (e.g. sysctl kernel.unprivileged_userns_clone=1, user.max_user_namespaces > 0, \
             kernel.apparmor_restrict_unprivileged_userns=0) or run as root.",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Ok(_) => {}
    }
    let exe = std::env::current_exe().expect("current executable");
    let status = Command::new("unshare")
        .args(["-rn", "sh", "-c", "ip link set lo up && exec \"$0\" \"$@\""])
        .arg(&exe)
        .args(args)
        .env(MARKER, "1")
        .status()
        .expect("spawning the namespaced child");
    status.success()
}
