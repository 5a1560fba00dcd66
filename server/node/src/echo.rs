//! `quadzen echo`: a queryable that replies with the query's own payload. The benchmark's
//! floor: a raw Zenoh round trip with the same payload as an env step.

use anyhow::{Context, Result, anyhow};
use clap::Args;
use tracing::info;

use crate::serve::{ZenohArgs, shutdown_signal};

#[derive(Debug, Args)]
pub struct EchoArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The key to answer on.
    #[arg(long, default_value = "quadzen/bench/echo")]
    pub key: String,
}

pub fn exec(args: &EchoArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    rt.block_on(async {
        let session = zenoh::open(args.zenoh.config()?).await.map_err(|e| anyhow!("opening Zenoh: {e}"))?;
        let queryable =
            session.declare_queryable(&args.key).await.map_err(|e| anyhow!("declaring {}: {e}", args.key))?;
        let task = tokio::spawn(async move {
            while let Ok(query) = queryable.recv_async().await {
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let _ = query.reply(query.key_expr().clone(), payload).await;
            }
        });
        info!("quadzen echo answering on {}", args.key);
        shutdown_signal().await;
        task.abort();
        session.close().await.map_err(|e| anyhow!("closing Zenoh: {e}"))
    })
}
