//! A bounded set for the receive queue's memories.

use std::collections::{HashSet, VecDeque};
use std::hash::Hash;

/// A set that forgets its oldest members beyond its capacity.
#[derive(Debug, Clone)]
pub(super) struct Memory<T> {
    set: HashSet<T>,
    order: VecDeque<T>,
    capacity: usize,
}

impl<T: Copy + Eq + Hash> Memory<T> {
    pub(super) fn new(capacity: usize) -> Self {
        Memory {
            set: HashSet::new(),
            order: VecDeque::new(),
            capacity,
        }
    }

    pub(super) fn contains(&self, item: &T) -> bool {
        self.set.contains(item)
    }

    /// Whether it was new.
    pub(super) fn insert(&mut self, item: T) -> bool {
        if self.capacity == 0 || !self.set.insert(item) {
            return false;
        }
        self.order.push_back(item);
        while self.order.len() > self.capacity {
            if let Some(old) = self.order.pop_front() {
                self.set.remove(&old);
            }
        }
        true
    }

    pub(super) fn remove(&mut self, item: &T) {
        if self.set.remove(item) {
            self.order.retain(|x| x != item);
        }
    }
}
