//! Counters keyed by an enum, and the one percentile definition the
//! workspace uses.
//!
//! Every "dropped by reason" table in the stack (the medium, the UDP
//! receiver, the nodes) is a [`Counts`] keyed by a typed reason; the stable
//! snake_case name of a reason ([`CounterKey::name`]) appears only where the
//! counts are printed or serialized, as a JSON object `{ name: count }` with
//! the names in alphabetical order.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt;

use serde::ser::SerializeMap;

/// A counter key: a typed reason with a stable snake_case name.
pub trait CounterKey: Copy + Ord {
    /// The name used in summaries and in `metrics.json`.
    fn name(&self) -> Cow<'static, str>;
}

/// Counts by `K`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Counts<K: Ord>(BTreeMap<K, u64>);

impl<K: Ord> Default for Counts<K> {
    fn default() -> Self {
        Counts(BTreeMap::new())
    }
}

impl<K: CounterKey> Counts<K> {
    /// Counts one.
    pub fn add(&mut self, key: K) {
        self.add_n(key, 1);
    }

    /// Counts `n`.
    pub fn add_n(&mut self, key: K, n: u64) {
        if n > 0 {
            *self.0.entry(key).or_insert(0) += n;
        }
    }

    /// The count of `key` (0 when none).
    pub fn get(&self, key: K) -> u64 {
        self.0.get(&key).copied().unwrap_or(0)
    }

    /// The count of the key named `name` (0 when none): for tests and tools
    /// that read counters by their printed names.
    pub fn by_name(&self, name: &str) -> u64 {
        self.0
            .iter()
            .filter(|(k, _)| k.name() == name)
            .map(|(_, n)| n)
            .sum()
    }

    /// All counts, whatever the key.
    pub fn total(&self) -> u64 {
        self.0.values().sum()
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// `(name, count)` in name order.
    pub fn named(&self) -> BTreeMap<Cow<'static, str>, u64> {
        let mut out = BTreeMap::new();
        for (k, n) in &self.0 {
            *out.entry(k.name()).or_insert(0) += n;
        }
        out
    }

    /// Adds every count of `other`.
    pub fn merge(&mut self, other: &Counts<K>) {
        for (k, n) in &other.0 {
            self.add_n(*k, *n);
        }
    }
}

impl<K: CounterKey> fmt::Display for Counts<K> {
    /// `name=n name=n ...` in name order, for summary lines.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, (k, n)) in self.named().iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{k}={n}")?;
        }
        Ok(())
    }
}

impl<K: CounterKey> serde::Serialize for Counts<K> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let named = self.named();
        let mut map = serializer.serialize_map(Some(named.len()))?;
        for (k, n) in &named {
            map.serialize_entry(k.as_ref(), n)?;
        }
        map.end()
    }
}

/// The `p`-th percentile (0..=100) of `sorted` (ascending): the element at
/// 0-based rank `round(p / 100 * (n - 1))`, so p0 is the minimum, p100 the
/// maximum and p50 of an even count the upper median. `None` when empty.
/// The one definition used for message ages, link latencies and timer
/// lateness alike.
pub fn percentile<T: Copy>(sorted: &[T], p: f64) -> Option<T> {
    let i = percentile_rank(sorted.len() as u64, p)?;
    sorted.get(i as usize).copied()
}

/// The 0-based rank [`percentile`] picks among `n` ordered values.
pub fn percentile_rank(n: u64, p: f64) -> Option<u64> {
    if n == 0 {
        return None;
    }
    let rank = (p.clamp(0.0, 100.0) / 100.0 * (n - 1) as f64).round() as u64;
    Some(rank.min(n - 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
    enum Why {
        Zeta,
        Alpha,
    }

    impl CounterKey for Why {
        fn name(&self) -> Cow<'static, str> {
            match self {
                Why::Zeta => "zeta".into(),
                Why::Alpha => "alpha".into(),
            }
        }
    }

    #[test]
    fn counts_print_and_serialize_by_name() {
        let mut c = Counts::default();
        c.add(Why::Zeta);
        c.add_n(Why::Alpha, 2);
        c.add_n(Why::Alpha, 0);
        assert_eq!(c.total(), 3);
        assert_eq!(c.get(Why::Alpha), 2);
        assert_eq!(c.by_name("zeta"), 1);
        assert_eq!(c.to_string(), "alpha=2 zeta=1");
        assert_eq!(
            serde_json::to_string(&c).unwrap(),
            r#"{"alpha":2,"zeta":1}"#
        );
    }

    #[test]
    fn percentile_is_nearest_rank_on_n_minus_one() {
        let v: Vec<u32> = (1..=10).collect();
        assert_eq!(percentile(&v, 0.0), Some(1));
        assert_eq!(percentile(&v, 50.0), Some(6));
        assert_eq!(percentile(&v, 99.0), Some(10));
        assert_eq!(percentile(&v, 100.0), Some(10));
        assert_eq!(percentile::<u32>(&[], 50.0), None);
        assert_eq!(percentile(&[7], 99.0), Some(7));
    }
}
