//! A window on the bridge's ticks for someone else's thread (the live view, a recording):
//! the real-time loop leaves its latest tick here, and queues every tick for a recorder
//! if there is one, and never waits for either reader.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use crate::haptics::TickOutput;

/// A tick for a recorder, with the wall-clock time it was produced.
#[derive(Copy, Clone, Debug)]
pub struct RecordedTick {
    /// Nanoseconds since the UNIX epoch.
    pub unix_ns: u64,
    /// The tick.
    pub out: TickOutput,
}

/// The latest tick the bridge produced, and how many it has produced.
#[derive(Debug, Default)]
pub struct Monitor {
    latest: Mutex<Option<(u64, TickOutput)>>,
    recorder: Option<SyncSender<RecordedTick>>,
    dropped: AtomicU64,
}

impl Monitor {
    /// An empty monitor.
    pub fn new() -> Monitor {
        Monitor::default()
    }

    /// A monitor that also queues every tick for a recorder (the receiver), up to
    /// `capacity` ticks ahead of it; a tick that finds the queue full is dropped and
    /// counted ([`dropped`](Self::dropped)). The queue is allocated here, once.
    pub fn recording(capacity: usize) -> (Monitor, Receiver<RecordedTick>) {
        let (tx, rx) = sync_channel(capacity.max(1));
        (
            Monitor {
                recorder: Some(tx),
                ..Monitor::default()
            },
            rx,
        )
    }

    /// Leave `out`, the `count`-th tick, for the reader, unless the reader holds the slot
    /// right now: then this tick is skipped (the next one will do); and queue it for the
    /// recorder. Never blocks, never allocates.
    pub fn publish(&self, count: u64, out: &TickOutput) {
        if let Ok(mut slot) = self.latest.try_lock() {
            *slot = Some((count, *out));
        }
        if let Some(tx) = &self.recorder {
            let unix_ns = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64);
            if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
                tx.try_send(RecordedTick { unix_ns, out: *out })
            {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The latest tick and its number, if there was one (waits only for a copy).
    pub fn latest(&self) -> Option<(u64, TickOutput)> {
        self.latest.lock().ok().and_then(|slot| *slot)
    }

    /// How many ticks the recorder's queue had no room for (or no recorder took).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}
