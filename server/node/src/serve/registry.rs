//! The server's environment handles and who owns them.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use quadzen_sim::env::{BatchOutput, TrackEnvBatch};

/// One handle: N envs stepped together, owned by one client.
pub struct Handle {
    /// The client whose liveliness token keeps this handle.
    pub owner: String,
    /// The envs.
    pub batch: TrackEnvBatch,
    /// Output buffers reused across steps.
    pub out: BatchOutput,
    /// When a request last touched the handle (for the idle lease; never sent to clients).
    pub last_used: Instant,
    /// Loggers of the viewed envs (empty when not viewing: then viewing costs nothing).
    pub viewers: Vec<super::view::EnvViewer>,
}

/// All handles. Each has its own lock, so clients step in parallel.
#[derive(Default)]
pub struct Registry {
    handles: Mutex<HashMap<u64, Arc<Mutex<Handle>>>>,
    next: Mutex<u64>,
}

/// A lock that a panicking holder poisoned still guards valid data here: every mutation is
/// completed or rejected before it starts. Recover rather than take the server down.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Registry {
    /// Stores a handle and returns its number (never reused).
    pub fn insert(&self, handle: Handle) -> u64 {
        let id = {
            let mut next = lock(&self.next);
            *next += 1;
            *next
        };
        lock(&self.handles).insert(id, Arc::new(Mutex::new(handle)));
        id
    }

    /// The handle of that number.
    pub fn get(&self, id: u64) -> Option<Arc<Mutex<Handle>>> {
        lock(&self.handles).get(&id).cloned()
    }

    /// Frees a handle; false if it did not exist.
    pub fn remove(&self, id: u64) -> bool {
        lock(&self.handles).remove(&id).is_some()
    }

    /// Number of live handles.
    pub fn len(&self) -> usize {
        lock(&self.handles).len()
    }

    /// Total envs over all handles.
    pub fn total_envs(&self) -> usize {
        lock(&self.handles).values().map(|h| lock(h).batch.len()).sum()
    }

    /// Frees every handle of `client`; returns how many.
    pub fn remove_client(&self, client: &str) -> usize {
        let mut map = lock(&self.handles);
        let before = map.len();
        map.retain(|_, h| lock(h).owner != client);
        before - map.len()
    }

    /// Frees handles untouched for longer than `lease`; returns how many.
    pub fn remove_idle(&self, lease: Duration) -> usize {
        let mut map = lock(&self.handles);
        let before = map.len();
        map.retain(|_, h| lock(h).last_used.elapsed() <= lease);
        before - map.len()
    }
}
