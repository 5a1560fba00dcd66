//! A rerun sink for viewers named over the network: it never makes its caller wait on the
//! viewer. Messages go into a bounded queue that a thread of its own drains into rerun's gRPC
//! client, connected through a [`relay`](super::relay) that can be cut. A viewer that falls
//! behind (the queue fills), stalls a write or a flush past its deadline, or goes away is
//! dropped: the link is marked failed (the handle stops viewing and the server logs why), the
//! relay is cut, and the thread and its connection end within a few seconds, on their own.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use rerun::SizeBytes as _;
use rerun::log::{ChunkBatcherConfig, LogMsg};
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

use super::relay::{self, Switch};

/// Messages the queue holds.
const QUEUE_MESSAGES: usize = 1024;
/// Bytes the queue holds; a viewer further behind is dropped.
pub const QUEUE_BYTES: usize = 16 << 20;
/// Longest a flush waits for the viewer.
pub const FLUSH_DEADLINE: Duration = Duration::from_secs(2);

/// What the sink, its thread and the handle's viewers share.
pub struct LinkState {
    /// The viewer, for messages.
    label: String,
    failed: OnceLock<String>,
    queued_bytes: AtomicUsize,
    switch: Arc<Switch>,
}

impl LinkState {
    /// Why the viewer was dropped, once it was.
    pub fn failure(&self) -> Option<&str> {
        self.failed.get().map(String::as_str)
    }

    /// Drops the viewer: keeps the first reason, cuts the relay.
    pub(super) fn fail(&self, why: String) {
        if self.failed.set(why).is_ok()
            && let Some(why) = self.failure()
        {
            tracing::warn!("rerun viewer {} dropped: {why}", self.label);
        }
        self.switch.cut();
    }
}

enum Cmd {
    Msg(LogMsg, usize),
    Flush(SyncSender<Result<(), String>>),
}

/// The sink the recording stream writes to.
pub struct GuardedSink {
    tx: SyncSender<Cmd>,
    state: Arc<LinkState>,
}

/// The shared state of a new link to the viewer `label` (its relay switch inside).
pub fn new_state(label: &str) -> Arc<LinkState> {
    Arc::new(LinkState {
        label: label.into(),
        failed: OnceLock::new(),
        queued_bytes: AtomicUsize::new(0),
        switch: Arc::default(),
    })
}

/// The relay switch of `state`, for [`relay::start`].
pub fn switch(state: &LinkState) -> Arc<Switch> {
    state.switch.clone()
}

impl GuardedSink {
    /// Starts the thread that feeds rerun's client at `relay_url` (the relay's loopback
    /// address). `keep` lives as long as that thread: a slot of the server's viewer cap, say.
    pub fn start(
        relay_url: rerun::external::re_uri::ProxyUri,
        state: Arc<LinkState>,
        keep: Box<dyn Send>,
    ) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel(QUEUE_MESSAGES);
        let thread_state = state.clone();
        std::thread::Builder::new().name("quadzen-viewer".into()).spawn(move || {
            forward(GrpcSink::new(relay_url), &rx, &thread_state);
            drop(keep);
        })?;
        Ok(Self { tx, state })
    }
}

/// The sink's thread: hands messages to rerun's client, under the relay's stall watch, then
/// flushes once the stream is done with. Every wait here ends: a write or flush that outlasts
/// its deadline cuts the relay, and rerun's client returns once its connection is closed.
fn forward(inner: GrpcSink, rx: &Receiver<Cmd>, state: &LinkState) {
    let switch = state.switch.clone();
    // Until it connects, rerun's client reads nothing from its queue, and a send into a full
    // one would wait for good: cutting the relay cannot end that. Connected, it only ever
    // disconnects, and then its sends return.
    if !connected(&inner) {
        state.fail(format!("its gRPC connection did not open within {} s", FLUSH_DEADLINE.as_secs()));
    }
    while let Ok(cmd) = rx.recv() {
        match cmd {
            Cmd::Msg(msg, bytes) => {
                if state.failure().is_none() {
                    switch.watched(|| inner.send(msg));
                }
                state.queued_bytes.fetch_sub(bytes, Ordering::AcqRel);
            }
            Cmd::Flush(done) => {
                let result = if let Some(why) = state.failure() {
                    Err(why.to_string())
                } else {
                    switch.watched(|| inner.flush_blocking(FLUSH_DEADLINE)).map_err(|e| e.to_string())
                };
                if let Err(why) = &result {
                    state.fail(format!("flush failed: {why}"));
                }
                let _ = done.try_send(result);
            }
        }
    }
    if state.failure().is_none()
        && let Err(e) = switch.watched(|| inner.flush_blocking(FLUSH_DEADLINE))
    {
        state.fail(format!("the last flush failed: {e}"));
    }
    // Dropping rerun's client flushes again, without a deadline: it returns at once on a
    // closed connection, so cut first when the viewer has failed.
    if state.failure().is_some() {
        switch.cut();
    }
    drop(inner);
    switch.cut();
}

/// Waits up to [`FLUSH_DEADLINE`] for rerun's client to connect (to the relay, which has
/// connected to the viewer already).
fn connected(inner: &GrpcSink) -> bool {
    let start = std::time::Instant::now();
    loop {
        match inner.status() {
            GrpcSinkConnectionState::Connected => return true,
            GrpcSinkConnectionState::Disconnected(_) => return false,
            GrpcSinkConnectionState::Connecting { .. } if start.elapsed() > FLUSH_DEADLINE => return false,
            GrpcSinkConnectionState::Connecting { .. } => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

impl LogSink for GuardedSink {
    fn send(&self, msg: LogMsg) {
        if self.state.failure().is_some() {
            return;
        }
        let bytes = msg.total_size_bytes() as usize;
        let queued = self.state.queued_bytes.fetch_add(bytes, Ordering::AcqRel) + bytes;
        if queued > QUEUE_BYTES {
            self.state.queued_bytes.fetch_sub(bytes, Ordering::AcqRel);
            self.state.fail(format!("it fell behind by over {} MiB", QUEUE_BYTES >> 20));
            return;
        }
        match self.tx.try_send(Cmd::Msg(msg, bytes)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.state.queued_bytes.fetch_sub(bytes, Ordering::AcqRel);
                self.state.fail(format!("it fell behind by over {QUEUE_MESSAGES} messages"));
            }
            Err(TrySendError::Disconnected(_)) => {
                self.state.queued_bytes.fetch_sub(bytes, Ordering::AcqRel);
                self.state.fail("its link ended".into());
            }
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        if let Some(why) = self.state.failure() {
            return Err(SinkFlushError::failed(why));
        }
        let (done_tx, done_rx) = sync_channel(1);
        if self.tx.try_send(Cmd::Flush(done_tx)).is_err() {
            self.state.fail(format!("it fell behind by over {QUEUE_MESSAGES} messages"));
            return Err(SinkFlushError::failed("viewer dropped"));
        }
        // The thread's own flush has FLUSH_DEADLINE; the messages before it are under the stall
        // watch. Wait a little longer than both, never longer than asked.
        let wait = timeout.min(FLUSH_DEADLINE + relay::WRITE_DEADLINE + Duration::from_secs(1));
        match done_rx.recv_timeout(wait) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(why)) => Err(SinkFlushError::failed(why)),
            Err(_) => {
                self.state.fail(format!("a flush took over {} s", wait.as_secs()));
                Err(SinkFlushError::Timeout)
            }
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        // As rerun's own gRPC sink: a live stream.
        ChunkBatcherConfig::LOW_LATENCY
    }
}
