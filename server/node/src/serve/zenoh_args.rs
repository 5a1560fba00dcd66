//! Zenoh endpoint options shared by `serve` and `echo`, and the safe defaults under them: a peer
//! on tcp/127.0.0.1:7447 only, with multicast scouting and gossip off, that reassembles no
//! message larger than a request can be.
//!
//! `--zenoh-config FILE` is merged over those defaults, key by key: a default stays unless the
//! file sets that key itself. A file with only an `access_control` section is still loopback-only
//! with scouting off.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use clap::Args;

/// The default listen endpoint: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// Zenoh's own receive limit, bytes: the largest request plus room for Zenoh's framing, so a
/// huge query is dropped by Zenoh before it is reassembled, rather than after.
pub const MAX_ZENOH_MESSAGE_BYTES: usize = quadzen_protocol::MAX_REQUEST_BYTES + (64 << 10);

/// Where the Zenoh session listens and connects.
#[derive(Debug, Clone, Args)]
pub struct ZenohArgs {
    /// Endpoint to listen on (repeatable). Default: tcp/127.0.0.1:7447, loopback only, or none
    /// for a server that connects to a router; listening on other interfaces (e.g.
    /// tcp/0.0.0.0:7447) is your explicit choice.
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeatable), e.g. a router.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh json5 configuration file (TLS, authentication, access control, ...), merged over
    /// the safe defaults: loopback-only listening, no scouting and the message size limit stay
    /// unless the file sets those keys. --listen and --connect replace its endpoints.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// A safe default: its config key (slash-separated, also its path in the file) and json5 value.
struct SafeDefault {
    key: &'static str,
    value: String,
}

/// The safe defaults of a session in `mode`. A peer that connects somewhere (a server behind a
/// router) listens nowhere by default: everything reaches it through its connection, and a
/// second server on the same host would otherwise collide on the default port.
fn defaults(mode: &str, connecting: bool) -> Vec<SafeDefault> {
    let d = |key: &'static str, value: &str| SafeDefault { key, value: value.to_string() };
    let listen = if connecting && mode == "peer" { "[]".to_string() } else { format!(r#"["{DEFAULT_LISTEN}"]"#) };
    vec![
        d("mode", &format!(r#""{mode}""#)),
        d("listen/endpoints", &listen),
        d("scouting/multicast/enabled", "false"),
        d("scouting/gossip/enabled", "false"),
        d("transport/link/rx/max_message_size", &MAX_ZENOH_MESSAGE_BYTES.to_string()),
    ]
}

/// What the session will do, for the start-up log line.
#[derive(Debug, Clone, PartialEq)]
pub struct Effective {
    /// The listen endpoints in effect.
    pub listen: Vec<String>,
    /// Whether multicast scouting is on.
    pub multicast_scouting: bool,
    /// Whether gossip scouting is on.
    pub gossip_scouting: bool,
}

impl ZenohArgs {
    /// The session configuration of a peer (`serve`, `echo`): the safe defaults, the file
    /// over them, then the endpoints of the command line over both.
    pub fn config(&self) -> Result<zenoh::Config> {
        self.config_as("peer")
    }

    /// As [`config`](Self::config), in Zenoh `mode` (`peer` or `router`) unless the file
    /// sets one.
    pub fn config_as(&self, mode: &str) -> Result<zenoh::Config> {
        let (mut config, file_keys) = match &self.zenoh_config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading Zenoh configuration {}", path.display()))?;
                let value: serde_json::Value = json5::from_str(&text)
                    .map_err(|e| anyhow!("Zenoh configuration {} is not json5: {e}", path.display()))?;
                let config = zenoh::Config::from_json5(&text)
                    .map_err(|e| anyhow!("Zenoh configuration {}: {e}", path.display()))?;
                (config, Some(value))
            }
            None => (zenoh::Config::default(), None),
        };
        let connecting =
            !self.connect.is_empty() || file_keys.as_ref().is_some_and(|v| has_key(v, "connect/endpoints"));
        for d in defaults(mode, connecting) {
            let set_by_file = file_keys.as_ref().is_some_and(|v| has_key(v, d.key));
            if !set_by_file {
                config
                    .insert_json5(d.key, &d.value)
                    .map_err(|e| anyhow!("Zenoh configuration {} = {}: {e}", d.key, d.value))?;
            }
        }
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.listen.is_empty() {
            config
                .insert_json5("listen/endpoints", &json(&self.listen))
                .map_err(|e| anyhow!("listen endpoints {:?}: {e}", self.listen))?;
        }
        if !self.connect.is_empty() {
            config
                .insert_json5("connect/endpoints", &json(&self.connect))
                .map_err(|e| anyhow!("connect endpoints {:?}: {e}", self.connect))?;
        }
        Ok(config)
    }
}

/// Reads back what a configuration will do.
pub fn effective(config: &zenoh::Config) -> Effective {
    let get = |key: &str| config.get_json(key).ok().and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let listen = match get("listen/endpoints") {
        Some(serde_json::Value::Array(a)) => a.iter().filter_map(|v| v.as_str().map(String::from)).collect(),
        // Per-mode lists: {"router": [...], "peer": [...], "client": [...]}.
        Some(serde_json::Value::Object(m)) => m
            .get("peer")
            .and_then(|v| v.as_array())
            .into_iter()
            .flatten()
            .filter_map(|v| v.as_str().map(String::from))
            .collect(),
        _ => Vec::new(),
    };
    let on = |key: &str| get(key).and_then(|v| v.as_bool()).unwrap_or(true);
    Effective {
        listen,
        multicast_scouting: on("scouting/multicast/enabled"),
        gossip_scouting: on("scouting/gossip/enabled"),
    }
}

/// Whether `endpoint` (`tcp/HOST:PORT`, ...) listens on loopback only.
pub fn is_loopback_endpoint(endpoint: &str) -> bool {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let addr = addr.split('#').next().unwrap_or(addr);
    let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h).trim_matches(['[', ']']);
    host == "localhost" || host == "::1" || host.starts_with("127.")
}

/// Whether the JSON object `v` has the slash-separated `key`.
fn has_key(v: &serde_json::Value, key: &str) -> bool {
    key.split('/').try_fold(v, |v, part| v.get(part)).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args_with_file(text: &str) -> (ZenohArgs, PathBuf) {
        let path = std::env::temp_dir().join(format!("quadzen-zenoh-{}.json5", rand::random::<u64>()));
        std::fs::write(&path, text).expect("write config");
        (ZenohArgs { listen: vec![], connect: vec![], zenoh_config: Some(path.clone()) }, path)
    }

    #[test]
    fn no_file_is_loopback_only_without_scouting() {
        let args = ZenohArgs { listen: vec![], connect: vec![], zenoh_config: None };
        let e = effective(&args.config().expect("config"));
        assert_eq!(
            e,
            Effective { listen: vec![DEFAULT_LISTEN.into()], multicast_scouting: false, gossip_scouting: false }
        );
    }

    #[test]
    fn a_file_with_only_an_auth_section_keeps_the_safe_defaults() {
        let (args, path) =
            args_with_file(r#"{ transport: { auth: { usrpwd: { user: "server", password: "secret" } } } }"#);
        let config = args.config().expect("config");
        std::fs::remove_file(path).expect("clean up");
        let e = effective(&config);
        assert_eq!(
            e,
            Effective { listen: vec![DEFAULT_LISTEN.into()], multicast_scouting: false, gossip_scouting: false }
        );
        assert_eq!(config.get_json("transport/auth/usrpwd/user").expect("user"), r#""server""#);
        assert_eq!(
            config.get_json("transport/link/rx/max_message_size").expect("limit"),
            MAX_ZENOH_MESSAGE_BYTES.to_string()
        );
    }

    #[test]
    fn what_the_file_sets_explicitly_wins() {
        let (args, path) = args_with_file(
            r#"{ listen: { endpoints: ["tcp/0.0.0.0:7448"] }, scouting: { multicast: { enabled: true } } }"#,
        );
        let config = args.config().expect("config");
        std::fs::remove_file(path).expect("clean up");
        let e = effective(&config);
        assert_eq!(e.listen, vec!["tcp/0.0.0.0:7448".to_string()]);
        assert!(e.multicast_scouting);
        assert!(!e.gossip_scouting, "gossip was not set by the file, so it stays off");
    }

    #[test]
    fn the_command_line_replaces_the_files_endpoints() {
        let (mut args, path) = args_with_file(r#"{ listen: { endpoints: ["tcp/0.0.0.0:7448"] } }"#);
        args.listen = vec!["tcp/127.0.0.1:7449".into()];
        let config = args.config().expect("config");
        std::fs::remove_file(path).expect("clean up");
        assert_eq!(effective(&config).listen, vec!["tcp/127.0.0.1:7449".to_string()]);
    }

    #[test]
    fn a_server_that_connects_to_a_router_listens_nowhere_unless_told() {
        let to_router =
            |listen: Vec<String>| ZenohArgs { listen, connect: vec!["tcp/10.0.0.1:7447".into()], zenoh_config: None };
        assert!(effective(&to_router(vec![]).config().expect("config")).listen.is_empty());
        let told = to_router(vec!["tcp/127.0.0.1:7450".into()]).config().expect("config");
        assert_eq!(effective(&told).listen, vec!["tcp/127.0.0.1:7450".to_string()]);
        // A router keeps its loopback default: it is there to be connected to.
        assert_eq!(
            effective(&to_router(vec![]).config_as("router").expect("config")).listen,
            vec![DEFAULT_LISTEN.to_string()]
        );
        let (args, path) = args_with_file(r#"{ connect: { endpoints: ["tcp/10.0.0.1:7447"] } }"#);
        let from_file = args.config().expect("config");
        std::fs::remove_file(path).expect("clean up");
        assert!(effective(&from_file).listen.is_empty());
    }
}
