//! Measurements received and waiting out their injected latency (real time).
//!
//! The same first-in first-out rule as `common::faults::DelayLine` (an item is due no earlier
//! than the one before it, so jitter never reorders), plus [`DueQueue::next_due`], which the
//! controller needs to sleep until the head is due. (`DelayLine` has no such query yet.)

use std::collections::VecDeque;

/// A FIFO of items, each due at a time [ns].
#[derive(Debug, Clone)]
pub struct DueQueue<T> {
    queue: VecDeque<(u64, T)>,
    last_due: u64,
}

impl<T> Default for DueQueue<T> {
    fn default() -> Self {
        Self {
            queue: VecDeque::with_capacity(64),
            last_due: 0,
        }
    }
}

impl<T> DueQueue<T> {
    /// Queues `item`, due at `due` or when the previous item is, whichever is later.
    pub fn push(&mut self, due: u64, item: T) {
        let due = due.max(self.last_due);
        self.last_due = due;
        self.queue.push_back((due, item));
    }

    /// Takes the oldest item due at or before `now`.
    pub fn pop_due(&mut self, now: u64) -> Option<T> {
        if self.queue.front().is_some_and(|(d, _)| *d <= now) {
            self.queue.pop_front().map(|(_, t)| t)
        } else {
            None
        }
    }

    /// Takes the oldest item, due or not.
    pub fn pop(&mut self) -> Option<T> {
        self.queue.pop_front().map(|(_, t)| t)
    }

    /// When the oldest item is due, if any.
    pub fn next_due(&self) -> Option<u64> {
        self.queue.front().map(|(d, _)| *d)
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Whether nothing waits.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_order_and_tells_the_next_due_time() {
        let mut q = DueQueue::default();
        assert_eq!(q.next_due(), None);
        q.push(50, 'a');
        q.push(30, 'b'); // behind 'a': due at 50 too
        q.push(70, 'c');
        assert_eq!((q.next_due(), q.len()), (Some(50), 3));
        assert_eq!(q.pop_due(49), None);
        assert_eq!(q.pop_due(50), Some('a'));
        assert_eq!(q.pop_due(50), Some('b'));
        assert_eq!(q.next_due(), Some(70));
        assert_eq!(q.pop(), Some('c'));
        assert!(q.is_empty());
    }
}
