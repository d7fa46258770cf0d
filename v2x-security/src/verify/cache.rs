//! The end-entity certificates a verifier knows: learned from SPDUs
//! (bounded by a memory budget, the least recently used evicted first) or
//! known from a trust folder or pinned (never evicted). One entry per
//! certificate, under its [`identity`](crate::canonical::identity),
//! whatever encoding of it was heard; the HashedId8 of each encoding heard
//! is an alias of the entry (at most [`MAX_ALIASES`]), so that SPDUs naming
//! it by digest resolve.
//!
//! Key tables (a signer's precomputed multiples, [`KeyTable::SIZE`] each)
//! have a budget of their own: a certificate that signs a second SPDU gets
//! one while the budget has room. When it is full, the tables of signers
//! not heard for [`TABLE_IDLE_US`] are dropped (at most one sweep per
//! [`TABLE_SWEEP_US`]) to make room; a signer without a table still
//! verifies, by the variable-base multiplication. Tables are never taken
//! from signers heard recently to give them to others: signers heard at
//! the same rate would take them from each other in turn, each build
//! costing several verifications.

use std::collections::{BTreeMap, HashMap};

use p256::elliptic_curve::PrimeField;
use p256::{AffinePoint, FieldBytes, Scalar};
use rasn_its::ieee1609dot2::base_types::Signature;
use rasn_its::ieee1609dot2::Certificate;

use crate::cert::{r_names, CertInfo, Id8};
use crate::table::KeyTable;

/// A certificate's identity: SHA-256 of its canonical form, low s.
pub(super) type Identity = [u8; 32];

/// HashedId8s kept per certificate. A certificate has two 1609.2 hashes
/// (with s and with n - s; rSig forms hash alike): the bound leaves room
/// and stops a flood of aliases if some re-encoding were missed.
pub const MAX_ALIASES: usize = 4;

/// The issuer's signature of a certificate as it verified: the point R
/// and the s it verified with. Another encoding of the same identity names
/// R with s, or -R with n - s, or it would not verify either.
#[derive(Debug, Clone)]
pub(super) struct Checked {
    pub point: AffinePoint,
    pub s: [u8; 32],
}

/// A table unused this long (µs of the verifier's clock) may be dropped
/// for another signer's when the table budget is full: ten intervals of a
/// 10 Hz BSM.
pub const TABLE_IDLE_US: u64 = 1_000_000;

/// The least time (µs) between two sweeps for idle tables.
pub const TABLE_SWEEP_US: u64 = 100_000;

/// The cache's limits (from [`super::VerifierConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Limits {
    /// Learned entries at most.
    pub max_learned: usize,
    /// Their memory at most ([`Entry::cost`]).
    pub learned_bytes: usize,
    /// Key tables' memory at most.
    pub table_bytes: usize,
}

/// A known certificate. Its key's [`KeyTable`] is built when it signs a
/// second SPDU: a certificate seen once does not pay for it.
#[derive(Debug, Clone)]
pub(super) struct Entry {
    pub info: CertInfo,
    pub uses: u32,
    pub table: Option<Box<KeyTable>>,
    /// The verifier's clock (µs) when it last signed an SPDU.
    pub last_used_us: u64,
    /// Its place in the cache's use order (learned entries).
    stamp: u64,
    /// `None` for a pinned certificate (its chain never checked).
    pub checked: Option<Checked>,
    /// (HashedId8, 1609.2 hash) of each encoding heard, first first.
    pub aliases: Vec<(Id8, [u8; 32])>,
    /// Known from a folder or pinned: never evicted, not counted.
    pub pinned: bool,
}

impl Entry {
    /// Octets the entry holds, its table apart: the entry, its share of
    /// the two maps and the use order (each slot counted at twice its size
    /// for the maps' spare capacity), and what its fields own on the heap.
    pub fn cost(&self) -> usize {
        use std::mem::size_of;
        let slot = size_of::<Identity>() + size_of::<Entry>();
        let alias_slot = size_of::<Id8>() + size_of::<Identity>();
        let order_slot = size_of::<u64>() + size_of::<Identity>();
        2 * (slot + MAX_ALIASES * alias_slot + order_slot)
            + self.info.app_psids.capacity() * size_of::<u64>()
            + self.info.name.as_ref().map_or(0, String::capacity)
            + self.aliases.capacity() * size_of::<(Id8, [u8; 32])>()
    }

    pub fn new(info: CertInfo, checked: Option<Checked>, pinned: bool) -> Self {
        let aliases = vec![(info.id, info.hash)];
        Entry {
            info,
            uses: 0,
            table: None,
            last_used_us: 0,
            stamp: 0,
            checked,
            aliases,
            pinned,
        }
    }

    /// Whether `certificate`, an encoding of this entry's identity (or one
    /// whose 1609.2 hash is one of its aliases'), carries a signature that
    /// verifies as this entry's did: with the same s, rSig names the same
    /// R; with n - s, it names -R. A pinned entry, never checked, accepts
    /// only what `pinned` says (its aliases' encodings are trusted as they
    /// are, nothing else is).
    pub fn accepts(&self, certificate: &Certificate, pinned: bool) -> bool {
        let Some(checked) = &self.checked else {
            return pinned;
        };
        let Some(Signature::EcdsaNistP256(signature)) = &certificate.signature else {
            return false;
        };
        if *signature.s_sig == checked.s {
            return r_names(&signature.r_sig, &checked.point);
        }
        let s: Option<Scalar> = Scalar::from_repr(FieldBytes::from(checked.s)).into();
        let negated = s.map(|s| <[u8; 32]>::from((-s).to_repr()));
        negated == Some(*signature.s_sig) && r_names(&signature.r_sig, &-checked.point)
    }
}

/// The known certificates (module docs).
#[derive(Debug, Clone, Default)]
pub(super) struct Cache {
    entries: HashMap<Identity, Entry>,
    aliases: HashMap<Id8, Identity>,
    /// Learned (not pinned) entries by [`Entry::stamp`], least recently
    /// used first.
    order: BTreeMap<u64, Identity>,
    /// The last stamp given.
    clock: u64,
    /// [`Entry::cost`] of the learned entries.
    learned_bytes: usize,
    /// Key tables held, and when the next sweep for idle ones may run.
    tables: usize,
    next_sweep_us: u64,
    /// Tables built and dropped so far.
    pub tables_built: u64,
    pub tables_dropped: u64,
}

impl Cache {
    /// The entry a HashedId8 names, and the 1609.2 hash of that encoding.
    pub fn resolve(&self, id: &Id8) -> Option<(Identity, &Entry, [u8; 32])> {
        let identity = self.aliases.get(id)?;
        let entry = self.entries.get(identity)?;
        let hash = entry.aliases.iter().find(|(a, _)| a == id)?.1;
        Some((*identity, entry, hash))
    }

    pub fn get(&self, identity: &Identity) -> Option<&Entry> {
        self.entries.get(identity)
    }

    /// Learned entries (not pinned).
    pub fn learned(&self) -> usize {
        self.order.len()
    }

    /// Their memory ([`Entry::cost`]), and the key tables' (all entries).
    pub fn bytes(&self) -> (usize, usize) {
        (self.learned_bytes, self.tables * KeyTable::SIZE)
    }

    /// Entry `identity` signs an SPDU at `now_us`: counts the use, moves it
    /// to the back of the use order, and gives it a key table from its
    /// second SPDU on while `limits` leave room (module docs). The entry.
    pub fn use_entry(&mut self, identity: &Identity, now_us: u64, limits: Limits) -> &Entry {
        let wants_table = {
            let entry = self.entries.get_mut(identity).expect("a resolved entry");
            entry.uses = entry.uses.saturating_add(1);
            entry.last_used_us = now_us;
            entry.uses >= 2 && entry.table.is_none()
        };
        if !self.entries[identity].pinned {
            self.clock += 1;
            let entry = self.entries.get_mut(identity).expect("a resolved entry");
            self.order.remove(&entry.stamp);
            entry.stamp = self.clock;
            self.order.insert(self.clock, *identity);
        }
        if wants_table && self.table_room(now_us, limits) {
            let entry = self.entries.get_mut(identity).expect("a resolved entry");
            entry.table = Some(Box::new(KeyTable::new(
                &(*entry.info.key.as_affine()).into(),
            )));
            self.tables += 1;
            self.tables_built += 1;
        }
        &self.entries[identity]
    }

    /// Whether one more table fits, after a sweep for idle ones if it
    /// would not.
    fn table_room(&mut self, now_us: u64, limits: Limits) -> bool {
        let fits =
            |tables: usize| (tables + 1).saturating_mul(KeyTable::SIZE) <= limits.table_bytes;
        if fits(self.tables) {
            return true;
        }
        if now_us < self.next_sweep_us {
            return false;
        }
        self.next_sweep_us = now_us.saturating_add(TABLE_SWEEP_US);
        for entry in self.entries.values_mut() {
            if entry.table.is_some() && now_us.saturating_sub(entry.last_used_us) >= TABLE_IDLE_US {
                entry.table = None;
                self.tables -= 1;
                self.tables_dropped += 1;
            }
        }
        fits(self.tables)
    }

    /// Removes the learned entry `identity` (and its table and aliases).
    fn evict(&mut self, identity: &Identity) {
        let Some(old) = self.entries.remove(identity) else {
            return;
        };
        self.order.remove(&old.stamp);
        self.learned_bytes -= old.cost();
        if old.table.is_some() {
            self.tables -= 1;
            self.tables_dropped += 1;
        }
        for (id, _) in old.aliases {
            if self.aliases.get(&id) == Some(identity) {
                self.aliases.remove(&id);
            }
        }
    }

    /// Pinned entries.
    pub fn pinned(&self) -> usize {
        self.entries.len() - self.order.len()
    }

    /// Makes `id` (the encoding whose 1609.2 hash is `hash`) an alias of
    /// the entry `identity`. Past [`MAX_ALIASES`], the newest alias but the
    /// first is replaced (the first is usually the genuine encoding).
    pub fn add_alias(&mut self, identity: &Identity, id: Id8, hash: [u8; 32]) {
        if let Some(old) = self.aliases.insert(id, *identity) {
            if old != *identity {
                if let Some(entry) = self.entries.get_mut(&old) {
                    entry.aliases.retain(|(a, _)| *a != id);
                }
            }
        }
        let Some(entry) = self.entries.get_mut(identity) else {
            return;
        };
        // The alias vector's capacity is part of the entry's cost.
        if !entry.pinned {
            self.learned_bytes -= entry.cost();
            entry
                .aliases
                .reserve_exact(MAX_ALIASES - entry.aliases.len().min(MAX_ALIASES));
            self.learned_bytes += entry.cost();
        }
        if let Some(at) = entry.aliases.iter().position(|(a, _)| *a == id) {
            entry.aliases[at].1 = hash;
            return;
        }
        if entry.aliases.len() >= MAX_ALIASES {
            if let Some((dropped, _)) = entry.aliases.pop() {
                self.aliases.remove(&dropped);
            }
        }
        entry.aliases.push((id, hash));
    }

    /// Adds `entry` under `identity`, learned ones evicting the least
    /// recently used while `limits` would be exceeded; returns how many
    /// were evicted, or `None` when the entry is not kept (a cache of no
    /// entries, or one larger than the whole budget). An identity known
    /// already keeps its entry and gains the new one's alias.
    pub fn insert(&mut self, identity: Identity, mut entry: Entry, limits: Limits) -> Option<u64> {
        if let Some(existing) = self.entries.get_mut(&identity) {
            if existing.checked.is_none() {
                existing.checked = entry.checked;
            }
            if entry.pinned && !existing.pinned {
                existing.pinned = true;
                let (stamp, cost) = (existing.stamp, existing.cost());
                self.order.remove(&stamp);
                self.learned_bytes -= cost;
            }
            let (id, hash) = (entry.info.id, entry.info.hash);
            self.add_alias(&identity, id, hash);
            return Some(0);
        }
        let mut evicted = 0;
        if !entry.pinned {
            entry
                .aliases
                .reserve_exact(MAX_ALIASES - entry.aliases.len().min(MAX_ALIASES));
            let cost = entry.cost();
            if limits.max_learned == 0 || cost > limits.learned_bytes {
                return None;
            }
            while self.order.len() >= limits.max_learned
                || self.learned_bytes + cost > limits.learned_bytes
            {
                let Some((_, oldest)) = self.order.pop_first() else {
                    break;
                };
                self.evict(&oldest);
                evicted += 1;
            }
            self.clock += 1;
            entry.stamp = self.clock;
            self.order.insert(self.clock, identity);
            self.learned_bytes += cost;
        }
        for (id, _) in &entry.aliases {
            if let Some(old) = self.aliases.insert(*id, identity) {
                if let Some(other) = self.entries.get_mut(&old) {
                    other.aliases.retain(|(a, _)| a != id);
                }
            }
        }
        self.entries.insert(identity, entry);
        Some(evicted)
    }
}
