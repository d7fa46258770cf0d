//! The bounded delivery queue: frames waiting for their delivery time, held
//! by both the in-memory medium (one per receiving node) and the UDP
//! receiver, so that `queue_full` means the same in process and between
//! processes.
//!
//! Frames leave in `(delivery time, arrival order)` order. The queue is
//! bounded in frames and in octets; when a new frame would exceed either
//! bound, the **oldest** pending frames (the earliest due) are dropped to
//! make room, because for queue warnings and BSMs the freshest information
//! is worth the most. At least one frame is always held.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use v2x_node::types::Instant;

/// Frames held at most, by default: 65,536 holds 10,000 frames/s at 6.5 s
/// of latency.
pub const DEFAULT_MAX_PENDING: usize = 65_536;

/// Octets held at most, by default: 64 MiB, a thousand maximum-size
/// datagrams, so that a flood of large frames cannot grow the process
/// without bound while it waits on the link latency.
pub const DEFAULT_MAX_PENDING_BYTES: usize = 64 << 20;

/// The bounds of a [`DeliveryQueue`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QueueLimits {
    /// Frames held at most (at least 1).
    pub max_frames: usize,
    /// Octets held at most.
    pub max_bytes: usize,
}

impl Default for QueueLimits {
    fn default() -> Self {
        QueueLimits {
            max_frames: DEFAULT_MAX_PENDING,
            max_bytes: DEFAULT_MAX_PENDING_BYTES,
        }
    }
}

#[derive(Debug, Clone)]
struct Entry<T> {
    at: Instant,
    order: u64,
    size: usize,
    item: T,
}

impl<T> PartialEq for Entry<T> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl<T> Eq for Entry<T> {}
impl<T> PartialOrd for Entry<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for Entry<T> {
    // Reversed: BinaryHeap is a max-heap, the earliest must come out first.
    fn cmp(&self, other: &Self) -> Ordering {
        (other.at, other.order).cmp(&(self.at, self.order))
    }
}

/// What [`DeliveryQueue::push`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pushed {
    /// The new frame's arrival order (unique within the queue).
    pub order: u64,
    /// Older frames dropped to make room (count each as `queue_full`).
    pub dropped: usize,
}

/// Frames waiting for their delivery time; see the module docs.
#[derive(Debug, Clone)]
pub struct DeliveryQueue<T> {
    heap: BinaryHeap<Entry<T>>,
    limits: QueueLimits,
    bytes: usize,
    next_order: u64,
}

impl<T> DeliveryQueue<T> {
    /// An empty queue with these bounds.
    pub fn new(limits: QueueLimits) -> Self {
        DeliveryQueue {
            heap: BinaryHeap::new(),
            limits: QueueLimits {
                max_frames: limits.max_frames.max(1),
                ..limits
            },
            bytes: 0,
            next_order: 0,
        }
    }

    /// Holds `item` (`size` octets) for delivery at `at`, dropping the
    /// oldest pending frames first if it would not fit.
    pub fn push(&mut self, at: Instant, size: usize, item: T) -> Pushed {
        self.push_evicting(at, size, item, drop)
    }

    /// As [`DeliveryQueue::push`], handing each frame dropped to make room
    /// to `evicted`.
    pub fn push_evicting(
        &mut self,
        at: Instant,
        size: usize,
        item: T,
        mut evicted: impl FnMut(T),
    ) -> Pushed {
        let mut dropped = 0;
        while !self.heap.is_empty()
            && (self.heap.len() >= self.limits.max_frames
                || self.bytes + size > self.limits.max_bytes)
        {
            if let Some(old) = self.heap.pop() {
                self.bytes -= old.size;
                dropped += 1;
                evicted(old.item);
            }
        }
        let order = self.next_order;
        self.next_order += 1;
        self.bytes += size;
        self.heap.push(Entry {
            at,
            order,
            size,
            item,
        });
        Pushed { order, dropped }
    }

    /// When the earliest frame is due, and its arrival order.
    #[must_use]
    pub fn peek(&self) -> Option<(Instant, u64)> {
        self.heap.peek().map(|e| (e.at, e.order))
    }

    /// When the earliest frame is due (can be in the past: a late frame).
    #[must_use]
    pub fn next_due(&self) -> Option<Instant> {
        self.heap.peek().map(|e| e.at)
    }

    /// The earliest frame if it is due at `now`, with its delivery time.
    #[must_use]
    pub fn pop_due(&mut self, now: Instant) -> Option<(Instant, T)> {
        if self.heap.peek()?.at > now {
            return None;
        }
        let e = self.heap.pop()?;
        self.bytes -= e.size;
        Some((e.at, e.item))
    }

    /// Empties the queue; returns how many frames it held.
    pub fn clear(&mut self) -> usize {
        let n = self.heap.len();
        self.heap.clear();
        self.bytes = 0;
        n
    }

    /// Frames held.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Whether no frame is held.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Octets held.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// The bounds.
    pub fn limits(&self) -> QueueLimits {
        self.limits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earliest_due_first_then_arrival_order() {
        let mut q = DeliveryQueue::new(QueueLimits::default());
        q.push(Instant(30), 1, "c");
        q.push(Instant(10), 1, "a1");
        q.push(Instant(10), 1, "a2");
        assert_eq!(q.pop_due(Instant(9)), None);
        assert_eq!(q.pop_due(Instant(100)), Some((Instant(10), "a1")));
        assert_eq!(q.pop_due(Instant(100)), Some((Instant(10), "a2")));
        assert_eq!(q.next_due(), Some(Instant(30)));
        assert_eq!(q.pop_due(Instant(100)), Some((Instant(30), "c")));
        assert!(q.is_empty());
    }

    #[test]
    fn bounded_in_frames_and_octets_dropping_the_oldest() {
        let mut q = DeliveryQueue::new(QueueLimits {
            max_frames: 3,
            max_bytes: 100,
        });
        for i in 0..3u64 {
            assert_eq!(q.push(Instant(i), 10, i).dropped, 0);
        }
        assert_eq!(q.push(Instant(10), 10, 10).dropped, 1, "frame bound");
        assert_eq!(q.next_due(), Some(Instant(1)), "the oldest went");
        // 30 + 75 octets exceed 100: one 10-octet frame goes.
        assert_eq!(q.push(Instant(11), 75, 11).dropped, 1, "octet bound");
        assert_eq!((q.len(), q.bytes()), (3, 95));
        // A frame larger than the bound is still held, alone.
        assert_eq!(q.push(Instant(12), 500, 12).dropped, 3);
        assert_eq!((q.len(), q.bytes()), (1, 500));
        assert_eq!(q.clear(), 1);
        assert_eq!(q.bytes(), 0);
    }
}
