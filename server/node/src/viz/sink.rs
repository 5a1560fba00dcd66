//! Where a recording goes: `--rerun spawn`, `--rerun connect[=URL]`, `--rerun save=PATH.rrd`.
//! A viewer that cannot be reached is reported once and the flight runs on without viewing.

use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use anyhow::{Result, anyhow};
use tracing::warn;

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

/// Whether something listens at the host and port of a `rerun+http://HOST:PORT/...` URL.
fn reachable(url: &str) -> bool {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let host_port = rest.split('/').next().unwrap_or(rest);
    host_port
        .to_socket_addrs()
        .ok()
        .and_then(|mut addrs| addrs.next())
        .is_some_and(|addr| TcpStream::connect_timeout(&addr, Duration::from_millis(500)).is_ok())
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

    #[test]
    fn an_unreachable_viewer_is_reported_not_fatal() {
        let sink = Sink::Connect("rerun+http://127.0.0.1:9/proxy".into());
        assert!(open(&sink, "quadzen-test", None).expect("not an error").is_none());
    }
}
