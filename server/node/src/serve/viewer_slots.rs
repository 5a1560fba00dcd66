//! The server-wide cap on live viewer streams (`--max-viewers`). Each stream holds threads (a
//! rerun batcher, its sender, and for `connect=` a link thread and rerun's client thread), so
//! the cap bounds them. A slot is given back when the stream's last thread has ended, not when
//! its handle closes: a viewer being dropped still counts until it is gone.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Slots of the viewer cap.
#[derive(Debug, Default)]
pub struct ViewerSlots {
    in_use: Arc<AtomicUsize>,
}

/// One live viewer stream's slot; given back on drop.
#[derive(Debug)]
pub struct ViewerSlot {
    in_use: Arc<AtomicUsize>,
}

impl Drop for ViewerSlot {
    fn drop(&mut self) {
        self.in_use.fetch_sub(1, Ordering::AcqRel);
    }
}

impl ViewerSlots {
    /// Takes a slot if fewer than `max` are live (check and take are one atomic step);
    /// `Err(live)` otherwise.
    pub fn take(&self, max: usize) -> Result<ViewerSlot, usize> {
        self.in_use
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| (n < max).then_some(n + 1))
            .map(|_| ViewerSlot { in_use: self.in_use.clone() })
    }

    /// Live viewer streams.
    pub fn live(&self) -> usize {
        self.in_use.load(Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_stop_at_the_cap_and_come_back_on_drop() {
        let slots = ViewerSlots::default();
        let a = slots.take(2).expect("first");
        let _b = slots.take(2).expect("second");
        assert_eq!(slots.take(2).map(|_| ()), Err(2));
        drop(a);
        assert_eq!(slots.live(), 1);
        assert!(slots.take(2).is_ok());
    }
}
