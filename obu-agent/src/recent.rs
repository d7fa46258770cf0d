//! The agent's memory of the messages it accepted lately, for duplicate
//! detection.

use std::collections::{HashSet, VecDeque};

/// Recently accepted message keys remembered for duplicate detection.
const DUPLICATE_WINDOW: usize = 512;

/// Message keys (sender id, msgCnt, generation time) recently accepted.
#[derive(Debug, Default, Clone)]
pub(crate) struct Recent {
    order: VecDeque<(u32, u8, i64)>,
    set: HashSet<(u32, u8, i64)>,
}

impl Recent {
    pub(crate) fn contains(&self, key: &(u32, u8, i64)) -> bool {
        self.set.contains(key)
    }

    pub(crate) fn insert(&mut self, key: (u32, u8, i64)) {
        self.order.push_back(key);
        self.set.insert(key);
        if self.order.len() > DUPLICATE_WINDOW {
            if let Some(old) = self.order.pop_front() {
                self.set.remove(&old);
            }
        }
    }
}
