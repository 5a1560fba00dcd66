//! `quadzen router`: a Zenoh session in router mode, for servers and clients on several hosts
//! to meet at. Zenoh does all the routing; no code of quadzen's is in the data path. It takes
//! `serve`'s endpoint options and safe defaults (loopback only, no scouting, the message limit).

use anyhow::{Context, Result, anyhow};
use clap::Args;
use tracing::{info, warn};

use crate::serve::{ZenohArgs, effective_zenoh, is_loopback_endpoint, shutdown_signal};

#[derive(Debug, Args)]
pub struct RouterArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

pub fn exec(args: &RouterArgs) -> Result<()> {
    let config = args.zenoh.config_as("router")?;
    let effective = effective_zenoh(&config);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    rt.block_on(async {
        let session = zenoh::open(config).await.map_err(|e| anyhow!("opening the Zenoh router: {e}"))?;
        info!(
            "quadzen router {} listening on {} (multicast scouting {}, gossip {})",
            session.zid(),
            effective.listen.join(", "),
            if effective.multicast_scouting { "on" } else { "off" },
            if effective.gossip_scouting { "on" } else { "off" },
        );
        if effective.listen.iter().any(|e| !is_loopback_endpoint(e)) {
            warn!("listening beyond loopback: every host that reaches these endpoints can route through this router");
        }
        shutdown_signal().await;
        session.close().await.map_err(|e| anyhow!("closing the Zenoh router: {e}"))
    })
}
