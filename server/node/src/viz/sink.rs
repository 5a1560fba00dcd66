//! Where a recording goes: `--rerun spawn`, `--rerun connect[=URL]`, `--rerun save=PATH.rrd`.
//! A viewer that cannot be reached is reported once and the flight runs on without viewing.
//! Viewers named over the network go through [`open_guarded`], which never waits on them.

use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Result, anyhow};
use tracing::warn;

use super::guarded_sink::{self, GuardedSink, LinkState};
use super::relay;

/// The viewer's default gRPC proxy.
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// A recording's destination.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// Start a viewer (the `rerun` binary from rerun-sdk 0.36.3) unless one is listening.
    Spawn,
    /// Stream to a running viewer.
    Connect(String),
    /// Write an .rrd file.
    Save(PathBuf),
}

impl FromStr for Sink {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.split_once('=') {
            None if s == "spawn" => Ok(Sink::Spawn),
            None if s == "connect" => Ok(Sink::Connect(DEFAULT_URL.into())),
            Some(("connect", url)) if !url.is_empty() => Ok(Sink::Connect(url.into())),
            Some(("save", path)) if !path.is_empty() => Ok(Sink::Save(path.into())),
            _ => Err(format!(
                "`{s}`: expected `spawn`, `connect`, `connect=rerun+http://HOST:PORT/proxy` or `save=PATH.rrd`"
            )),
        }
    }
}

/// Opens a recording stream for `sink`, under `recording_id` if given (a fresh id otherwise).
/// `Ok(None)` means no viewer could be reached: the message has been logged and the caller
/// flies on without viewing.
pub fn open(
    sink: &Sink,
    application: &'static str,
    recording_id: Option<&str>,
) -> Result<Option<rerun::RecordingStream>> {
    let mut builder = rerun::RecordingStreamBuilder::new(application);
    if let Some(id) = recording_id {
        // Streams sharing an id are parts of one recording: a viewer, or `rerun rrd merge`,
        // puts them together.
        builder = builder.recording_id(id);
    }
    match sink {
        Sink::Save(path) => {
            builder.save(path).map(Some).map_err(|e| anyhow!("cannot write the recording to {}: {e}", path.display()))
        }
        Sink::Connect(url) => {
            if !reachable(url) {
                warn!(
                    "no rerun viewer answers at {url}; start one with `rerun` (pip install rerun-sdk==0.36.3); flying without viewing"
                );
                return Ok(None);
            }
            builder.connect_grpc_opts(url.clone()).map(Some).map_err(|e| anyhow!("rerun viewer at {url}: {e}"))
        }
        Sink::Spawn => match builder.spawn() {
            Ok(rec) => Ok(Some(rec)),
            Err(e) => {
                warn!(
                    "could not start a rerun viewer ({e}); it comes with `pip install rerun-sdk==0.36.3`; flying without viewing"
                );
                Ok(None)
            }
        },
    }
}

/// Longest a viewer may take to accept a connection.
const CONNECT_TIMEOUT: Duration = Duration::from_millis(500);

/// The first address of the host and port of a `rerun+http://HOST:PORT/...` URL.
fn address(url: &str) -> Option<SocketAddr> {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let host_port = rest.split('/').next().unwrap_or(rest);
    host_port.to_socket_addrs().ok().and_then(|mut addrs| addrs.next())
}

/// Whether something listens at the host and port of a `rerun+http://HOST:PORT/...` URL.
fn reachable(url: &str) -> bool {
    address(url).is_some_and(|addr| TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT).is_ok())
}

/// Opens a recording stream to the viewer at `url` (a `connect=` sink asked for over the
/// network) that never makes its caller wait on the viewer: see `guarded_sink.rs`. Its relay
/// runs on `runtime`; `keep` is held until the link's last thread ends. `Ok(None)`: no viewer
/// answers at `url` (logged).
pub fn open_guarded(
    url: &str,
    application: &'static str,
    recording_id: Option<&str>,
    runtime: &tokio::runtime::Handle,
    keep: Box<dyn Send>,
) -> Result<Option<(rerun::RecordingStream, Arc<LinkState>)>> {
    let rerun::external::re_uri::RedapUri::Proxy(_) = url.parse().map_err(|e| anyhow!("rerun viewer at {url}: {e}"))?
    else {
        anyhow::bail!("rerun viewer at {url}: not a proxy URL (expected rerun+http://HOST:PORT/proxy)");
    };
    let state = guarded_sink::new_state(url);
    let relayed = address(url).ok_or_else(|| "no address".to_string()).and_then(|viewer| {
        let on_end = {
            let state = state.clone();
            move |why: String| {
                if why != "closed" {
                    state.fail(format!("its connection ended: {why}"));
                }
            }
        };
        relay::start(viewer, CONNECT_TIMEOUT, guarded_sink::switch(&state), runtime, on_end).map_err(|e| e.to_string())
    });
    let local = match relayed {
        Ok(local) => local,
        Err(e) => {
            warn!("no rerun viewer answers at {url} ({e}); flying without viewing");
            return Ok(None);
        }
    };
    let relay_uri =
        format!("rerun+http://{local}/proxy").parse().map_err(|e| anyhow!("the relay's own URL for {url}: {e}"))?;
    let sink = GuardedSink::start(relay_uri, state.clone(), keep)
        .map_err(|e| anyhow!("starting the thread of the viewer at {url}: {e}"))?;
    let mut builder = rerun::RecordingStreamBuilder::new(application);
    if let Some(id) = recording_id {
        builder = builder.recording_id(id);
    }
    let (enabled, store_info, properties, batcher_config, hooks, _blueprint) = builder.into_args();
    if !enabled {
        return Ok(None);
    }
    let rec = rerun::RecordingStream::new(store_info, properties, batcher_config, hooks, Box::new(sink))
        .map_err(|e| anyhow!("rerun viewer at {url}: {e}"))?;
    Ok(Some((rec, state)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinks_parse_and_bad_ones_say_what_is_allowed() {
        assert_eq!("spawn".parse(), Ok(Sink::Spawn));
        assert_eq!("connect".parse(), Ok(Sink::Connect(DEFAULT_URL.into())));
        assert_eq!("save=a.rrd".parse(), Ok(Sink::Save("a.rrd".into())));
        let err = "sav=a.rrd".parse::<Sink>().expect_err("rejected");
        assert!(err.contains("save=PATH.rrd"), "{err}");
    }

    /// A port that accepts every connection and never reads; the connections stay open.
    fn hung_viewer() -> (String, Arc<std::sync::Mutex<Vec<TcpStream>>>) {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let url = format!("rerun+http://{}/proxy", listener.local_addr().expect("addr"));
        let held = Arc::new(std::sync::Mutex::new(Vec::new()));
        let keep = held.clone();
        std::thread::spawn(move || {
            for conn in listener.incoming().flatten() {
                keep.lock().expect("lock").push(conn);
            }
        });
        (url, held)
    }

    /// Tells when it is dropped: the link's last thread has ended.
    struct Gone(std::sync::mpsc::Sender<()>);
    impl Drop for Gone {
        fn drop(&mut self) {
            let _ = self.0.send(());
        }
    }

    /// Logs `messages` of `points` points (12 bytes each) to a viewer that never reads, then
    /// drops the stream: neither may wait on the viewer, and the link's thread must end on its
    /// own.
    fn against_a_hung_viewer(messages: usize, points: u32) {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().expect("runtime");
        let (url, held) = hung_viewer();
        let (gone_tx, gone_rx) = std::sync::mpsc::channel();
        let (rec, link) = open_guarded(&url, "quadzen-test", None, rt.handle(), Box::new(Gone(gone_tx)))
            .expect("opens")
            .expect("the port accepts");
        let start = std::time::Instant::now();
        for i in 0..messages {
            // Varied values, so that compression leaves them about their size.
            let points = (0..points).map(|k| {
                let x = (k.wrapping_mul(2_654_435_761) ^ i as u32) as f32;
                [x, -x, x * 0.5]
            });
            rec.log(format!("points/{i}"), &rerun::Points3D::new(points)).expect("logged");
        }
        drop(rec);
        let returned = start.elapsed();
        assert!(returned < Duration::from_secs(4), "logging and dropping took {returned:?}");
        gone_rx.recv_timeout(Duration::from_secs(15)).expect("the link's thread ended");
        assert!(link.failure().is_some(), "the viewer was dropped");
        assert!(!held.lock().expect("lock").is_empty(), "it really connected");
    }

    #[test]
    fn a_viewer_that_never_reads_is_dropped_when_it_falls_behind() {
        // 48 MB: the queue's byte bound trips long before.
        against_a_hung_viewer(200, 20_000);
    }

    #[test]
    fn a_viewer_that_never_reads_is_dropped_at_the_flush_deadline() {
        // 2.4 MB, inside the queue's bounds, but beyond the stream's window: the last flush
        // cannot finish.
        against_a_hung_viewer(10, 20_000);
    }

    #[test]
    fn a_viewer_that_never_reads_is_cut_when_a_write_stalls() {
        // 7 MB in 300 messages, inside the queue's bounds: rerun's client fills its own queue
        // of 100 and blocks in a send, which only the stall watch ends.
        against_a_hung_viewer(300, 2_000);
    }

    #[test]
    fn an_unreachable_viewer_is_reported_not_fatal() {
        let sink = Sink::Connect("rerun+http://127.0.0.1:9/proxy".into());
        assert!(open(&sink, "quadzen-test", None).expect("not an error").is_none());
    }
}
