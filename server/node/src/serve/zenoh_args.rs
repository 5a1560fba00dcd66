//! Zenoh endpoint options shared by `serve` and `echo`, and the safe default configuration:
//! a peer on tcp/127.0.0.1:7447 only, with multicast scouting and gossip off.

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use clap::Args;

/// The default listen endpoint: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// Where the Zenoh session listens and connects.
#[derive(Debug, Clone, Args)]
pub struct ZenohArgs {
    /// Endpoint to listen on (repeatable). Default: tcp/127.0.0.1:7447, loopback only; listening
    /// on other interfaces (e.g. tcp/0.0.0.0:7447) is your explicit choice.
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeatable), e.g. a router.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh json5 configuration file, used as it is (TLS, authentication, access control,
    /// scouting); --listen and --connect still replace its endpoints.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

impl ZenohArgs {
    /// The listen endpoints in effect.
    pub fn listen_endpoints(&self) -> Vec<String> {
        if self.listen.is_empty() && self.zenoh_config.is_none() {
            vec![DEFAULT_LISTEN.into()]
        } else {
            self.listen.clone()
        }
    }

    /// The session configuration.
    pub fn config(&self) -> Result<zenoh::Config> {
        let mut config = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| anyhow!("reading Zenoh configuration {}: {e}", path.display()))?,
            None => {
                let mut c = zenoh::Config::default();
                let set = |c: &mut zenoh::Config, key: &str, value: &str| {
                    c.insert_json5(key, value).map_err(|e| anyhow!("Zenoh configuration {key} = {value}: {e}"))
                };
                set(&mut c, "mode", r#""peer""#)?;
                set(&mut c, "scouting/multicast/enabled", "false")?;
                set(&mut c, "scouting/gossip/enabled", "false")?;
                c
            }
        };
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        let listen = self.listen_endpoints();
        if !listen.is_empty() {
            config
                .insert_json5("listen/endpoints", &json(&listen))
                .map_err(|e| anyhow!("listen endpoints {listen:?}: {e}"))?;
        }
        if !self.connect.is_empty() {
            config
                .insert_json5("connect/endpoints", &json(&self.connect))
                .map_err(|e| anyhow!("connect endpoints {:?}: {e}", self.connect))?;
        }
        Ok(config)
    }
}
