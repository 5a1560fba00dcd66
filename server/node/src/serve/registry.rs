//! The server's environment handles, who owns them, and the env capacity they hold.
//!
//! Locking: the map's lock is held only to look up, insert or take out entries, and never while
//! waiting on a handle's own lock. Owner, size and last use live beside the handle, outside its
//! lock, so `hello`, `make`, `close`, client cleanup and the idle lease never wait on a step.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use quadzen_sim::env::{BatchOutput, TrackEnvBatch};

/// A handle id: 128 bits from the operating system's CSPRNG (through `rand`'s thread RNG), so
/// it cannot be guessed and is never reused, across restarts too. Knowing it is what lets a
/// client use the envs: only the client that made the handle is told it.
pub type HandleId = u128;

/// What one handle's lock guards: the envs and their viewers.
pub struct Handle {
    /// The envs.
    pub batch: TrackEnvBatch,
    /// Output buffers reused across steps.
    pub out: BatchOutput,
    /// Loggers of the viewed envs (empty when not viewing: then viewing costs nothing).
    pub viewers: super::view::Viewers,
    /// Trails of the rendered envs (empty until a `render`).
    pub frames: super::render::Frames,
}

/// One handle with what the registry reads without taking the handle's lock.
pub struct Entry {
    /// The client whose liveliness token keeps this handle.
    pub owner: String,
    /// Physics steps one step of all its envs costs (envs x sub-steps per control step).
    pub step_cost: u64,
    /// When a request last touched the handle, ms since the registry started.
    last_used_ms: AtomicU64,
    /// The envs.
    pub handle: Mutex<Handle>,
    /// The capacity this handle holds, given back when the last reference goes (after any
    /// step still running on it).
    _capacity: Reservation,
}

/// Env capacity taken from the server's limit; given back on drop.
pub struct Reservation {
    in_use: Arc<AtomicUsize>,
    envs: usize,
}

impl Drop for Reservation {
    fn drop(&mut self) {
        self.in_use.fetch_sub(self.envs, Ordering::AcqRel);
    }
}

/// All handles, and the envs they hold against the server's limit.
pub struct Registry {
    handles: Mutex<HashMap<HandleId, Arc<Entry>>>,
    envs_in_use: Arc<AtomicUsize>,
    started: Instant,
}

impl Default for Registry {
    fn default() -> Self {
        Self { handles: Mutex::default(), envs_in_use: Arc::default(), started: Instant::now() }
    }
}

/// A lock that a panicking holder poisoned still guards valid data here: every mutation is
/// completed or rejected before it starts. Recover rather than take the server down.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Registry {
    /// Takes `envs` of the server's `limit` at once (check and take are one atomic step, so
    /// concurrent `make`s cannot overshoot it). `Err(in_use)` when they do not fit.
    pub fn reserve(&self, envs: usize, limit: usize) -> Result<Reservation, usize> {
        self.envs_in_use
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |used| {
                used.checked_add(envs).filter(|&total| total <= limit)
            })
            .map(|_| Reservation { in_use: self.envs_in_use.clone(), envs })
    }

    fn now_ms(&self) -> u64 {
        u64::try_from(self.started.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    /// Stores a handle of `owner` holding `capacity`, whose step costs `step_cost` physics
    /// steps, and returns its new random id.
    pub fn insert(&self, owner: String, handle: Handle, capacity: Reservation, step_cost: u64) -> HandleId {
        let entry = Arc::new(Entry {
            owner,
            step_cost,
            last_used_ms: AtomicU64::new(self.now_ms()),
            handle: Mutex::new(handle),
            _capacity: capacity,
        });
        let mut map = lock(&self.handles);
        loop {
            // 2^-128 per draw; the loop only makes a collision impossible rather than unlikely.
            let id: HandleId = rand::random();
            if let std::collections::hash_map::Entry::Vacant(slot) = map.entry(id) {
                slot.insert(entry);
                return id;
            }
        }
    }

    /// The handle of that id, marked as used now.
    pub fn get(&self, id: HandleId) -> Option<Arc<Entry>> {
        let entry = lock(&self.handles).get(&id).cloned()?;
        entry.last_used_ms.store(self.now_ms(), Ordering::Relaxed);
        Some(entry)
    }

    /// Frees a handle; false if it did not exist. A step still running on it finishes first,
    /// then its envs and capacity go.
    pub fn remove(&self, id: HandleId) -> bool {
        let removed = lock(&self.handles).remove(&id);
        // Dropped here, after the map's lock: a viewer may flush a file on drop (a `connect=`
        // viewer never waits: its link finishes on a thread of its own).
        removed.is_some()
    }

    /// Number of live handles.
    pub fn len(&self) -> usize {
        lock(&self.handles).len()
    }

    /// Envs held over all handles (including handles being made).
    pub fn envs_in_use(&self) -> usize {
        self.envs_in_use.load(Ordering::Acquire)
    }

    /// Frees every handle of `client`; returns how many.
    pub fn remove_client(&self, client: &str) -> usize {
        self.remove_where(|e| e.owner == client)
    }

    /// Frees handles untouched for longer than `lease`; returns how many.
    pub fn remove_idle(&self, lease: Duration) -> usize {
        let now = self.now_ms();
        let lease_ms = u64::try_from(lease.as_millis()).unwrap_or(u64::MAX);
        self.remove_where(|e| now.saturating_sub(e.last_used_ms.load(Ordering::Relaxed)) > lease_ms)
    }

    fn remove_where(&self, pred: impl Fn(&Entry) -> bool) -> usize {
        let removed: Vec<Arc<Entry>> = {
            let mut map = lock(&self.handles);
            let ids: Vec<HandleId> = map.iter().filter(|(_, e)| pred(e)).map(|(id, _)| *id).collect();
            ids.iter().filter_map(|id| map.remove(id)).collect()
        };
        removed.len()
    }
}
