//! What a `make` request may ask the server to do with a recording. The request comes from the
//! network, so the server's operator decides: `save=` writes only into `--recordings-dir`, under
//! a plain file name; `connect=` reaches only the hosts of `--viewer-allow`; `spawn` is never
//! honoured. (The CLI's own `--rerun` on `fly` and `eval` is the local user's, and is not
//! subject to this policy.)

use std::fs::OpenOptions;
use std::path::PathBuf;

use quadzen_protocol::ErrorCode;

use crate::viz::Sink;

/// Hosts a `connect=` URL may name by default: this machine only.
pub const DEFAULT_ALLOWED_HOSTS: [&str; 3] = ["127.0.0.1", "localhost", "::1"];
/// Live viewer streams (`connect=` and `save=`) over all handles, by default. Each holds about
/// four threads and a bounded send queue (docs/viewer.md).
pub const DEFAULT_MAX_VIEWERS: usize = 32;
/// Longest recording file name, bytes.
const MAX_NAME_BYTES: usize = 128;

/// The operator's policy for viewer sinks requested over the network.
#[derive(Debug, Clone)]
pub struct ViewerPolicy {
    /// Where `save=NAME.rrd` writes; `None`: saving is off.
    pub recordings_dir: Option<PathBuf>,
    /// Hosts a `connect=URL` may name (exact, case-insensitive).
    pub allowed_hosts: Vec<String>,
    /// Most live viewer streams over all handles.
    pub max_viewers: usize,
}

impl Default for ViewerPolicy {
    fn default() -> Self {
        Self {
            recordings_dir: None,
            allowed_hosts: DEFAULT_ALLOWED_HOSTS.map(String::from).into(),
            max_viewers: DEFAULT_MAX_VIEWERS,
        }
    }
}

/// A viewer request the policy refuses, or one that is not a sink at all.
#[derive(Debug, thiserror::Error)]
pub enum ViewerRefused {
    /// Not of the sink grammar.
    #[error("viewer {0}")]
    Malformed(String),
    /// `spawn` from the network.
    #[error(
        "viewer `spawn` is not honoured over the network: start `rerun` on the server's machine and ask for `connect`, or save with `save=NAME.rrd`"
    )]
    Spawn,
    /// `save=` without `--recordings-dir`.
    #[error(
        "viewer `save=`: saving recordings is off on this server (its operator enables it with --recordings-dir DIR)"
    )]
    SavingOff,
    /// A file name that is not plain.
    #[error(
        "viewer `save={0}`: expected a plain file name ending in .rrd, 1 to {MAX_NAME_BYTES} characters of A-Z, a-z, 0-9, `_`, `.`, `-`, not starting with `.` (it goes into the server's recordings directory)"
    )]
    BadName(String),
    /// The file exists already.
    #[error("viewer `save={0}`: a recording of that name already exists on the server; choose another name")]
    Exists(String),
    /// The file could not be created.
    #[error("viewer `save={name}`: cannot create it in the recordings directory: {source}")]
    Create {
        /// The requested name.
        name: String,
        /// Why.
        source: std::io::Error,
    },
    /// A host the operator did not allow.
    #[error("viewer `connect={url}`: host `{host}` is not allowed by this server (allowed: {allowed})")]
    HostNotAllowed {
        /// The URL asked for.
        url: String,
        /// Its host.
        host: String,
        /// The allowed hosts.
        allowed: String,
    },
}

impl ViewerRefused {
    /// The protocol's code for this refusal.
    pub fn code(&self) -> ErrorCode {
        match self {
            ViewerRefused::Malformed(_) | ViewerRefused::BadName(_) => ErrorCode::Malformed,
            _ => ErrorCode::Forbidden,
        }
    }
}

impl ViewerPolicy {
    /// The sink for a request's `viewer` field, if the policy allows it. For `save=`, the file
    /// is created here (and must not exist), so two requests cannot write one file and nothing
    /// outside the directory is ever opened.
    pub fn sink(&self, spec: &str) -> Result<Sink, ViewerRefused> {
        let sink: Sink = spec.parse().map_err(ViewerRefused::Malformed)?;
        match sink {
            Sink::Spawn => Err(ViewerRefused::Spawn),
            Sink::Save(path) => {
                let name = path.to_string_lossy().into_owned();
                let dir = self.recordings_dir.as_ref().ok_or(ViewerRefused::SavingOff)?;
                if !is_plain_name(&name) {
                    return Err(ViewerRefused::BadName(quote(&name)));
                }
                let path = dir.join(&name);
                // create_new: fails on an existing file or a symlink in its place.
                match OpenOptions::new().write(true).create_new(true).open(&path) {
                    Ok(_) => Ok(Sink::Save(path)),
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(ViewerRefused::Exists(name)),
                    Err(source) => Err(ViewerRefused::Create { name, source }),
                }
            }
            Sink::Connect(url) => {
                let host = url_host(&url);
                if self.allowed_hosts.iter().any(|h| h.eq_ignore_ascii_case(&host)) {
                    Ok(Sink::Connect(url))
                } else {
                    Err(ViewerRefused::HostNotAllowed {
                        url: quote(&url),
                        host: quote(&host),
                        allowed: self.allowed_hosts.join(", "),
                    })
                }
            }
        }
    }
}

fn is_plain_name(name: &str) -> bool {
    (5..=MAX_NAME_BYTES).contains(&name.len())
        && name.ends_with(".rrd")
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c))
}

/// The host of `rerun+http://HOST:PORT/...`, without brackets for IPv6.
fn url_host(url: &str) -> String {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let authority = rest.split('/').next().unwrap_or(rest);
    // Userinfo would let `127.0.0.1@evil` read as loopback to a careless check.
    let authority = authority.rsplit('@').next().unwrap_or(authority);
    if let Some(v6) = authority.strip_prefix('[') {
        return v6.split(']').next().unwrap_or(v6).to_string();
    }
    authority.rsplit_once(':').map_or(authority, |(h, _)| h).to_string()
}

fn quote(s: &str) -> String {
    quadzen_protocol::truncate(s.to_string(), 160)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(dir: Option<PathBuf>) -> ViewerPolicy {
        ViewerPolicy { recordings_dir: dir, ..ViewerPolicy::default() }
    }

    #[test]
    fn spawn_is_never_honoured() {
        assert!(matches!(policy(None).sink("spawn"), Err(ViewerRefused::Spawn)));
    }

    #[test]
    fn saving_is_off_without_a_directory() {
        assert!(matches!(policy(None).sink("save=a.rrd"), Err(ViewerRefused::SavingOff)));
    }

    #[test]
    fn save_names_cannot_leave_the_directory_or_overwrite() {
        let dir = std::env::temp_dir().join(format!("quadzen-policy-{}", rand::random::<u64>()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let p = policy(Some(dir.clone()));
        for bad in ["../a.rrd", "/tmp/a.rrd", "a/b.rrd", ".hidden.rrd", "a.txt", "a b.rrd", "..rrd", ""] {
            let spec = format!("save={bad}");
            assert!(p.sink(&spec).is_err(), "{bad} accepted");
        }
        assert_eq!(p.sink("save=run-1.rrd").expect("plain name"), Sink::Save(dir.join("run-1.rrd")));
        assert!(matches!(p.sink("save=run-1.rrd"), Err(ViewerRefused::Exists(_))));
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn connect_reaches_only_allowed_hosts() {
        let p = policy(None);
        assert!(p.sink("connect").is_ok());
        assert!(p.sink("connect=rerun+http://localhost:9876/proxy").is_ok());
        assert!(p.sink("connect=rerun+http://[::1]:9876/proxy").is_ok());
        for bad in [
            "connect=rerun+http://10.1.2.3:9876/proxy",
            "connect=rerun+http://127.0.0.1@10.1.2.3:22/proxy",
            "connect=rerun+http://127.0.0.1.evil.example:80/proxy",
        ] {
            assert!(matches!(p.sink(bad), Err(ViewerRefused::HostNotAllowed { .. })), "{bad}");
        }
    }
}
