//! Who may use the Immediate Forward input, and how often: a source
//! allow-list ([`Cidr`]) and token buckets per source and in all
//! ([`IfmPolicy`], enforced by [`IfmGuard`]), on the node's clock (sans-IO,
//! deterministic). Checked before a datagram is parsed, so a refused one
//! costs a lookup, never a decode or a signature.

use std::collections::{HashMap, VecDeque};
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

use v2x_node::Instant;

use super::IfmRefusal;

/// Default datagrams/s from one source. V2X Hub's ImmediateForwardPlugin
/// forwards a few messages a second per type (SPaT at 10 Hz is the
/// fastest; MAP and TIM about 1 Hz): 100/s is ten times that, so a real
/// V2X Hub is never limited, while a flood is.
pub const DEFAULT_RATE_PER_SOURCE: u32 = 100;

/// Default datagrams/s from all sources together: a few V2X Hubs at full
/// rate.
pub const DEFAULT_RATE_TOTAL: u32 = 400;

/// The largest rate a flag may set, datagrams/s.
pub const MAX_RATE: u32 = 100_000;

/// Sources whose buckets are kept; a new source beyond them evicts the
/// oldest (counted in [`super::IfmStats::sources_evicted`]), so made-up
/// sources never grow memory.
pub const MAX_SOURCES: usize = 1024;

/// An IP prefix, `ADDR/LEN` (a bare address is `/32` or `/128`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cidr {
    addr: IpAddr,
    len: u8,
}

impl Cidr {
    /// `127.0.0.0/8`.
    pub const LOOPBACK_V4: Cidr = Cidr {
        addr: IpAddr::V4(Ipv4Addr::new(127, 0, 0, 0)),
        len: 8,
    };
    /// `::1/128`.
    pub const LOOPBACK_V6: Cidr = Cidr {
        addr: IpAddr::V6(Ipv6Addr::LOCALHOST),
        len: 128,
    };

    /// Whether `ip` is in the prefix (an IPv4-mapped IPv6 address as its
    /// IPv4 address).
    pub fn contains(&self, ip: IpAddr) -> bool {
        match (self.addr, ip.to_canonical()) {
            (IpAddr::V4(net), IpAddr::V4(ip)) => {
                let mask = u32::MAX.checked_shl(32 - u32::from(self.len)).unwrap_or(0);
                u32::from(net) & mask == u32::from(ip) & mask
            }
            (IpAddr::V6(net), IpAddr::V6(ip)) => {
                let mask = u128::MAX
                    .checked_shl(128 - u32::from(self.len))
                    .unwrap_or(0);
                u128::from(net) & mask == u128::from(ip) & mask
            }
            _ => false,
        }
    }
}

impl std::fmt::Display for Cidr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.addr, self.len)
    }
}

impl std::str::FromStr for Cidr {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (addr_text, len_text) = match s.split_once('/') {
            Some((a, l)) => (a, Some(l)),
            None => (s, None),
        };
        let addr: IpAddr = addr_text
            .parse()
            .map_err(|_| format!("{s:?} is not an IP address or ADDR/LEN prefix"))?;
        let max = if addr.is_ipv4() { 32 } else { 128 };
        let len = match len_text {
            None => max,
            Some(l) => l
                .parse::<u8>()
                .ok()
                .filter(|l| *l <= max)
                .ok_or_else(|| format!("{s:?}: the prefix length must be 0-{max}"))?,
        };
        Ok(Cidr {
            addr: addr.to_canonical(),
            len,
        })
    }
}

/// Who may send, and how fast.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IfmPolicy {
    /// Sources accepted; others are refused (`source_not_allowed`).
    pub allow: Vec<Cidr>,
    /// Datagrams/s from one source (1-[`MAX_RATE`]), with a burst of as
    /// many.
    pub rate_per_source: u32,
    /// Datagrams/s from all sources (1-[`MAX_RATE`]), with a burst of as
    /// many.
    pub rate_total: u32,
}

impl Default for IfmPolicy {
    /// Loopback only, at the default rates.
    fn default() -> Self {
        IfmPolicy {
            allow: vec![Cidr::LOOPBACK_V4, Cidr::LOOPBACK_V6],
            rate_per_source: DEFAULT_RATE_PER_SOURCE,
            rate_total: DEFAULT_RATE_TOTAL,
        }
    }
}

/// A token bucket in micro-tokens: `rate` per second, at most `rate`.
#[derive(Debug, Clone, Copy)]
struct Bucket {
    micro: u64,
    at: Instant,
}

const MICRO: u64 = 1_000_000;

impl Bucket {
    fn full(rate: u32, now: Instant) -> Self {
        Bucket {
            micro: u64::from(rate) * MICRO,
            at: now,
        }
    }

    /// Refills to `now` (a clock that goes back refills nothing).
    fn refill(&mut self, rate: u32, now: Instant) {
        let us = u64::try_from(now.saturating_since(self.at).as_micros()).unwrap_or(u64::MAX);
        let cap = u64::from(rate) * MICRO;
        self.micro = self
            .micro
            .saturating_add(us.saturating_mul(u64::from(rate)))
            .min(cap);
        if now > self.at {
            self.at = now;
        }
    }
}

/// Enforces an [`IfmPolicy`]: bounded state, constant work per datagram.
#[derive(Debug, Clone)]
pub struct IfmGuard {
    policy: IfmPolicy,
    total: Option<Bucket>,
    sources: HashMap<IpAddr, Bucket>,
    /// Insertion order of `sources`, for eviction.
    order: VecDeque<IpAddr>,
    evicted: u64,
}

impl Default for IfmGuard {
    fn default() -> Self {
        IfmGuard::new(IfmPolicy::default())
    }
}

impl IfmGuard {
    /// A guard with nothing seen yet.
    pub fn new(mut policy: IfmPolicy) -> Self {
        policy.rate_per_source = policy.rate_per_source.clamp(1, MAX_RATE);
        policy.rate_total = policy.rate_total.clamp(1, MAX_RATE);
        IfmGuard {
            policy,
            total: None,
            sources: HashMap::new(),
            order: VecDeque::new(),
            evicted: 0,
        }
    }

    /// The policy it enforces.
    pub fn policy(&self) -> &IfmPolicy {
        &self.policy
    }

    /// Sources evicted from the table so far.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }

    /// Sources tracked now (at most [`MAX_SOURCES`]).
    pub fn tracked(&self) -> usize {
        self.sources.len()
    }

    /// Admits one datagram from `from` at `now`, or says why not
    /// (`source_not_allowed`, `rate_limited_source`, `rate_limited_total`).
    /// A refused datagram takes no token.
    pub fn admit(&mut self, now: Instant, from: IpAddr) -> Result<(), IfmRefusal> {
        let from = from.to_canonical();
        if !self.policy.allow.iter().any(|c| c.contains(from)) {
            return Err(IfmRefusal::SourceNotAllowed);
        }
        let (per, all) = (self.policy.rate_per_source, self.policy.rate_total);
        if !self.sources.contains_key(&from) {
            if self.sources.len() >= MAX_SOURCES {
                if let Some(old) = self.order.pop_front() {
                    self.sources.remove(&old);
                    self.evicted += 1;
                }
            }
            self.sources.insert(from, Bucket::full(per, now));
            self.order.push_back(from);
        }
        let source = self.sources.get_mut(&from).expect("inserted above");
        source.refill(per, now);
        if source.micro < MICRO {
            return Err(IfmRefusal::RateLimitedSource);
        }
        let total = self.total.get_or_insert(Bucket::full(all, now));
        total.refill(all, now);
        if total.micro < MICRO {
            return Err(IfmRefusal::RateLimitedTotal);
        }
        total.micro -= MICRO;
        source.micro -= MICRO;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn ip(s: &str) -> IpAddr {
        s.parse().unwrap()
    }

    #[test]
    fn cidrs_parse_and_match() {
        let c: Cidr = "10.1.0.0/16".parse().unwrap();
        assert!(c.contains(ip("10.1.200.3")));
        assert!(!c.contains(ip("10.2.0.1")));
        assert!(c.contains(ip("::ffff:10.1.0.9")), "IPv4-mapped");
        assert!(!c.contains(ip("::1")));
        let any: Cidr = "0.0.0.0/0".parse().unwrap();
        assert!(any.contains(ip("203.0.113.9")));
        let host: Cidr = "192.0.2.7".parse().unwrap();
        assert_eq!(host.to_string(), "192.0.2.7/32");
        assert!(host.contains(ip("192.0.2.7")) && !host.contains(ip("192.0.2.8")));
        let v6: Cidr = "fd00::/8".parse().unwrap();
        assert!(v6.contains(ip("fd12::1")) && !v6.contains(ip("fe80::1")));
        assert!(Cidr::LOOPBACK_V6.contains(ip("::1")));
        assert!(Cidr::LOOPBACK_V4.contains(ip("127.9.9.9")));
        for bad in [
            "",
            "10.0.0.0/33",
            "::/129",
            "10.0.0/8",
            "x/8",
            "10.0.0.0/-1",
            "1.2.3.4/",
        ] {
            assert!(bad.parse::<Cidr>().is_err(), "{bad}");
        }
    }

    #[test]
    fn default_allows_loopback_only() {
        let mut g = IfmGuard::default();
        let now = Instant::from_millis(1_000);
        assert_eq!(g.admit(now, ip("127.0.0.1")), Ok(()));
        assert_eq!(g.admit(now, ip("::1")), Ok(()));
        assert_eq!(g.admit(now, ip("::ffff:127.0.0.1")), Ok(()));
        for other in ["10.0.0.1", "192.168.1.20", "::2", "fe80::1"] {
            assert_eq!(
                g.admit(now, ip(other)),
                Err(IfmRefusal::SourceNotAllowed),
                "{other}"
            );
        }
        assert_eq!(g.tracked(), 2, "refused sources take no table entry");
    }

    #[test]
    fn buckets_limit_per_source_and_in_all_on_the_node_clock() {
        let mut g = IfmGuard::new(IfmPolicy {
            allow: vec!["0.0.0.0/0".parse().unwrap()],
            rate_per_source: 5,
            rate_total: 8,
        });
        let t0 = Instant::from_millis(1_000);
        let (a, b) = (ip("10.0.0.1"), ip("10.0.0.2"));
        let burst: Vec<_> = (0..7).map(|_| g.admit(t0, a)).collect();
        assert_eq!(burst.iter().filter(|r| r.is_ok()).count(), 5);
        assert_eq!(burst[5], Err(IfmRefusal::RateLimitedSource));
        // b has its own bucket, but the total has 3 left.
        let burst: Vec<_> = (0..5).map(|_| g.admit(t0, b)).collect();
        assert_eq!(burst.iter().filter(|r| r.is_ok()).count(), 3);
        assert_eq!(burst[3], Err(IfmRefusal::RateLimitedTotal));
        // 200 ms later: one token for a (5/s), 1.6 for the total.
        let t1 = t0 + Duration::from_millis(200);
        assert_eq!(g.admit(t1, a), Ok(()));
        assert_eq!(g.admit(t1, a), Err(IfmRefusal::RateLimitedSource));
        // A clock that steps back refills nothing and does not panic.
        assert_eq!(g.admit(t0, a), Err(IfmRefusal::RateLimitedSource));
        // A long idle refills to the burst, not beyond.
        let t2 = t1 + Duration::from_secs(3600);
        let burst: Vec<_> = (0..9).map(|_| g.admit(t2, a)).collect();
        assert_eq!(burst.iter().filter(|r| r.is_ok()).count(), 5);
    }

    #[test]
    fn the_source_table_is_bounded_and_evictions_counted() {
        let mut g = IfmGuard::new(IfmPolicy {
            allow: vec!["10.0.0.0/8".parse().unwrap()],
            rate_per_source: 1,
            rate_total: MAX_RATE,
        });
        let now = Instant::from_millis(1_000);
        for i in 0..(MAX_SOURCES as u32 * 3) {
            let ip = IpAddr::V4(Ipv4Addr::from(0x0A00_0000 | i));
            assert_eq!(g.admit(now, ip), Ok(()));
        }
        assert_eq!(g.tracked(), MAX_SOURCES);
        assert_eq!(g.evicted(), 2 * MAX_SOURCES as u64);
        assert!(g.order.len() == MAX_SOURCES);
    }

    #[test]
    fn rates_are_clamped_to_their_range() {
        let g = IfmGuard::new(IfmPolicy {
            allow: vec![],
            rate_per_source: 0,
            rate_total: u32::MAX,
        });
        assert_eq!(g.policy().rate_per_source, 1);
        assert_eq!(g.policy().rate_total, MAX_RATE);
    }
}
