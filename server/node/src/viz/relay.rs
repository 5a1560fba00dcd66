//! A loopback TCP relay between rerun's gRPC client and a viewer, with a switch to cut it.
//!
//! rerun's `GrpcSink` has no deadline of its own: against a viewer that accepts and never reads,
//! its sends and its flush-on-drop wait forever, and so does whoever drops it. Routed through
//! this relay, every write to the viewer has a deadline, and cutting the relay closes the
//! client's connection, which makes the client give up and its thread end.

use std::net::{Ipv4Addr, SocketAddr, TcpListener as StdListener, TcpStream as StdStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;

/// Longest one write to the viewer may take.
pub const WRITE_DEADLINE: Duration = Duration::from_secs(2);
/// Longest rerun's client may take to connect to the relay.
const ACCEPT_DEADLINE: Duration = Duration::from_secs(5);
/// Bytes read from one side before they are written to the other: the relay's whole buffer.
const CHUNK_BYTES: usize = 64 << 10;
/// How often the relay checks the stall watch.
const WATCH_EVERY: Duration = Duration::from_millis(250);

/// What the relay shares with the sink in front of it.
#[derive(Default)]
pub struct Switch {
    cut: Notify,
    /// ms since `epoch` at which the sink's thread started a call into rerun's client that has
    /// not returned; 0 when none is running.
    busy_since_ms: AtomicU64,
    epoch: std::sync::OnceLock<Instant>,
}

impl Switch {
    /// Closes both connections (now, or as soon as the relay runs). Idempotent.
    pub fn cut(&self) {
        self.cut.notify_one();
    }

    fn now_ms(&self) -> u64 {
        let epoch = self.epoch.get_or_init(Instant::now);
        u64::try_from(epoch.elapsed().as_millis()).unwrap_or(u64::MAX).max(1)
    }

    /// Runs `f`, a call into rerun's client that may wait on the viewer, under the stall watch:
    /// if it runs longer than [`WRITE_DEADLINE`], the relay is cut, which makes it return.
    pub fn watched<T>(&self, f: impl FnOnce() -> T) -> T {
        self.busy_since_ms.store(self.now_ms(), Ordering::Release);
        let out = f();
        self.busy_since_ms.store(0, Ordering::Release);
        out
    }

    fn stalled(&self) -> bool {
        let since = self.busy_since_ms.load(Ordering::Acquire);
        since != 0 && self.now_ms().saturating_sub(since) > WRITE_DEADLINE.as_millis() as u64
    }
}

/// Why the relay ended, for the log.
pub type Ended = String;

/// Connects to the viewer at `viewer` (within `connect_timeout`) and starts relaying on
/// `runtime`. Returns the loopback address rerun's client must connect to; `on_end` gets why the
/// relay ended.
pub fn start(
    viewer: SocketAddr,
    connect_timeout: Duration,
    switch: Arc<Switch>,
    runtime: &tokio::runtime::Handle,
    on_end: impl FnOnce(Ended) + Send + 'static,
) -> std::io::Result<SocketAddr> {
    let upstream = StdStream::connect_timeout(&viewer, connect_timeout)?;
    upstream.set_nonblocking(true)?;
    upstream.set_nodelay(true)?;
    let listener = StdListener::bind((Ipv4Addr::LOCALHOST, 0))?;
    listener.set_nonblocking(true)?;
    let local = listener.local_addr()?;
    runtime.spawn(async move {
        let reason = run(listener, upstream, &switch).await;
        on_end(reason);
    });
    Ok(local)
}

async fn run(listener: StdListener, upstream: StdStream, switch: &Switch) -> Ended {
    let (listener, upstream) = match (TcpListener::from_std(listener), TcpStream::from_std(upstream)) {
        (Ok(l), Ok(u)) => (l, u),
        (Err(e), _) | (_, Err(e)) => return format!("relay could not start: {e}"),
    };
    let client = tokio::select! {
        accepted = tokio::time::timeout(ACCEPT_DEADLINE, listener.accept()) => match accepted {
            Ok(Ok((client, _))) => client,
            Ok(Err(e)) => return format!("relay accept failed: {e}"),
            Err(_) => return "rerun's client never connected to the relay".into(),
        },
        () = switch.cut.notified() => return "closed".into(),
    };
    // One connection only: nothing else on this machine can join the stream.
    drop(listener);
    let _ = client.set_nodelay(true);
    let (mut client_rx, mut client_tx) = client.into_split();
    let (mut viewer_rx, mut viewer_tx) = upstream.into_split();
    let mut watch = tokio::time::interval(WATCH_EVERY);
    let stall = async {
        loop {
            watch.tick().await;
            if switch.stalled() {
                return;
            }
        }
    };
    tokio::select! {
        r = pump(&mut client_rx, &mut viewer_tx) => r.map_or_else(|e| format!("to the viewer: {e}"), |()| "closed".into()),
        r = pump(&mut viewer_rx, &mut client_tx) => r.map_or_else(|e| format!("from the viewer: {e}"), |()| "the viewer closed the connection".into()),
        () = stall => format!("the viewer took no data for over {} s", WRITE_DEADLINE.as_secs()),
        () = switch.cut.notified() => "closed".into(),
    }
    // Dropping both halves of both sockets closes them: rerun's client sees its connection end.
}

/// Copies `from` to `to` until `from` ends; each write has [`WRITE_DEADLINE`].
async fn pump(from: &mut (impl AsyncRead + Unpin), to: &mut (impl AsyncWrite + Unpin)) -> Result<(), String> {
    let mut buf = vec![0u8; CHUNK_BYTES];
    loop {
        let n = from.read(&mut buf).await.map_err(|e| e.to_string())?;
        if n == 0 {
            return Ok(());
        }
        tokio::time::timeout(WRITE_DEADLINE, to.write_all(&buf[..n]))
            .await
            .map_err(|_| format!("a write took over {} s", WRITE_DEADLINE.as_secs()))?
            .map_err(|e| e.to_string())?;
    }
}
