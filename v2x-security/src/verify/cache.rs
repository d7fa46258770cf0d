//! The end-entity certificates a verifier knows: learned from SPDUs
//! (count-bounded, oldest evicted first) or known from a trust folder or
//! pinned (never evicted). One entry per certificate, under its
//! [`identity`](crate::canonical::identity), whatever encoding of it was
//! heard; the HashedId8 of each encoding heard is an alias of the entry
//! (at most [`MAX_ALIASES`]), so that SPDUs naming it by digest resolve.

use std::collections::{HashMap, VecDeque};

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

/// A known certificate. Its key's [`KeyTable`] is built when it signs a
/// second SPDU: a certificate seen once does not pay for it.
#[derive(Debug, Clone)]
pub(super) struct Entry {
    pub info: CertInfo,
    pub uses: u32,
    pub table: Option<Box<KeyTable>>,
    /// `None` for a pinned certificate (its chain never checked).
    pub checked: Option<Checked>,
    /// (HashedId8, 1609.2 hash) of each encoding heard, first first.
    pub aliases: Vec<(Id8, [u8; 32])>,
    /// Known from a folder or pinned: never evicted, not counted.
    pub pinned: bool,
}

impl Entry {
    pub fn new(info: CertInfo, checked: Option<Checked>, pinned: bool) -> Self {
        let aliases = vec![(info.id, info.hash)];
        Entry {
            info,
            uses: 0,
            table: None,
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
    /// Learned (not pinned) entries, oldest first.
    order: VecDeque<Identity>,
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

    pub fn get_mut(&mut self, identity: &Identity) -> Option<&mut Entry> {
        self.entries.get_mut(identity)
    }

    /// Learned entries (not pinned).
    pub fn learned(&self) -> usize {
        self.order.len()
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

    /// Adds `entry` under `identity`, learned ones evicting the oldest past
    /// `max_learned`; returns how many were evicted. An identity known
    /// already keeps its entry and gains the new one's alias.
    pub fn insert(&mut self, identity: Identity, entry: Entry, max_learned: usize) -> u64 {
        if let Some(existing) = self.entries.get_mut(&identity) {
            if existing.checked.is_none() {
                existing.checked = entry.checked;
            }
            if entry.pinned && !existing.pinned {
                existing.pinned = true;
                self.order.retain(|i| *i != identity);
            }
            let (id, hash) = (entry.info.id, entry.info.hash);
            self.add_alias(&identity, id, hash);
            return 0;
        }
        let mut evicted = 0;
        if !entry.pinned {
            if max_learned == 0 {
                return 0;
            }
            while self.order.len() >= max_learned {
                let Some(oldest) = self.order.pop_front() else {
                    break;
                };
                if let Some(old) = self.entries.remove(&oldest) {
                    for (id, _) in old.aliases {
                        if self.aliases.get(&id) == Some(&oldest) {
                            self.aliases.remove(&id);
                        }
                    }
                    evicted += 1;
                }
            }
            self.order.push_back(identity);
        }
        for (id, _) in &entry.aliases {
            if let Some(old) = self.aliases.insert(*id, identity) {
                if let Some(other) = self.entries.get_mut(&old) {
                    other.aliases.retain(|(a, _)| a != id);
                }
            }
        }
        self.entries.insert(identity, entry);
        evicted
    }
}
