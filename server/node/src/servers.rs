//! `quadzen servers`: the servers reachable through an endpoint (a router, or one server), with
//! their capacity. Presence comes from the servers' liveliness tokens, capacity from a query on
//! the same keys; a server whose token is seen but that does not answer (an older build) is
//! listed as such.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use clap::Args;
use quadzen_protocol::{PROTOCOL_VERSION, ServerInfo, server_token_key};
use zenoh::query::ConsolidationMode;

use crate::serve::ZenohArgs;
use crate::serve::zenoh_args::DEFAULT_LISTEN;

#[derive(Debug, Args)]
pub struct ServersArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// How long to wait for the servers' answers, s.
    #[arg(long, default_value_t = 2.0)]
    pub timeout: f64,
    /// Print JSON, one object per server.
    #[arg(long)]
    pub json: bool,
}

/// Whether `info` answers for a server that is up: its id is a token seen, and the answer came
/// on that id's own key. Anyone on the network can answer a query; this drops answers for ids
/// with no token, and for other ids than their key's (access control, docs/security.md, is what
/// keeps a rogue from declaring a token too).
fn is_own_answer(info: &ServerInfo, key: &str, seen: &[String]) -> bool {
    key == server_token_key(&info.id) && seen.contains(&info.id)
}

pub fn exec(args: &ServersArgs) -> Result<()> {
    let mut zenoh = args.zenoh.clone();
    if zenoh.connect.is_empty() {
        zenoh.connect.push(DEFAULT_LISTEN.to_string());
    }
    let connect = zenoh.connect.clone();
    let mut config = zenoh.config_as("client")?;
    // A client listens nowhere; the safe default's loopback listener is for servers.
    config.insert_json5("listen/endpoints", "[]").map_err(|e| anyhow!("listen endpoints: {e}"))?;
    let timeout = Duration::from_secs_f64(args.timeout.clamp(0.1, 60.0));
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    let (seen, infos) = rt.block_on(async {
        let session =
            zenoh::open(config).await.map_err(|e| anyhow!("no Zenoh session to {}: {e}", connect.join(", ")))?;
        let key = server_token_key("*");
        let mut seen = Vec::new();
        let tokens = session.liveliness().get(&key).timeout(timeout).await.map_err(|e| anyhow!("{key}: {e}"))?;
        while let Ok(reply) = tokens.recv_async().await {
            if let Ok(sample) = reply.result() {
                seen.push(sample.key_expr().as_str().rsplit('/').next().unwrap_or_default().to_string());
            }
        }
        let mut infos = BTreeMap::new();
        // A server's token can reach us a moment before its queryable's route does: ask again,
        // until the timeout, for those seen but not yet heard.
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let replies = session
                .get(&key)
                .consolidation(ConsolidationMode::None)
                .timeout(timeout)
                .await
                .map_err(|e| anyhow!("{key}: {e}"))?;
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result()
                    && let Ok(info) = serde_json::from_slice::<ServerInfo>(&sample.payload().to_bytes())
                    && is_own_answer(&info, sample.key_expr().as_str(), &seen)
                {
                    infos.insert(info.id.clone(), info);
                }
            }
            if seen.iter().all(|id| infos.contains_key(id)) || tokio::time::Instant::now() >= deadline {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let _ = session.close().await;
        Ok::<_, anyhow::Error>((seen, infos))
    })?;
    if args.json {
        for info in infos.values() {
            println!("{}", serde_json::to_string(info)?);
        }
        return Ok(());
    }
    if seen.is_empty() && infos.is_empty() {
        println!("no quadzen server answers at {} within {:.1} s", connect.join(", "), timeout.as_secs_f64());
        return Ok(());
    }
    println!("{:<20} {:<20} {:>7} {:>15} {:>7}  version", "id", "host", "threads", "envs used/limit", "handles");
    for info in infos.values() {
        let usable = if info.protocol_version == PROTOCOL_VERSION { "" } else { "  (another protocol: not usable)" };
        println!(
            "{:<20} {:<20} {:>7} {:>15} {:>7}  {} (protocol {}, build {}){usable}",
            info.id,
            info.host,
            info.threads,
            format!("{}/{}", info.envs_in_use, info.env_limit),
            info.handles,
            info.server_version,
            info.protocol_version,
            info.build_id
        );
    }
    for id in seen.iter().filter(|id| !infos.contains_key(*id)) {
        println!("{id:<20} (up, but did not answer discovery: an older build?)");
    }
    Ok(())
}
