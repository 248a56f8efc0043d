//! A window on the bridge's ticks for someone else's thread (the live view): the real-time
//! loop leaves its latest tick here and never waits for the reader.

use std::sync::Mutex;

use crate::haptics::TickOutput;

/// The latest tick the bridge produced, and how many it has produced.
#[derive(Debug, Default)]
pub struct Monitor {
    latest: Mutex<Option<(u64, TickOutput)>>,
}

impl Monitor {
    /// An empty monitor.
    pub fn new() -> Monitor {
        Monitor::default()
    }

    /// Leave `out`, the `count`-th tick, for the reader, unless the reader holds the slot
    /// right now: then this tick is skipped (the next one will do). Never blocks, never
    /// allocates.
    pub fn publish(&self, count: u64, out: &TickOutput) {
        if let Ok(mut slot) = self.latest.try_lock() {
            *slot = Some((count, *out));
        }
    }

    /// The latest tick and its number, if there was one (waits only for a copy).
    pub fn latest(&self) -> Option<(u64, TickOutput)> {
        self.latest.lock().ok().and_then(|slot| *slot)
    }
}
