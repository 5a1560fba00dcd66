//! `quadzen echo`: a queryable that replies with the query's own payload. The benchmark's
//! floor: a raw Zenoh round trip with the same payload as an env step.

use anyhow::{Context, Result, anyhow};
use clap::Args;
use tracing::info;

use crate::serve::{ZenohArgs, shutdown_signal};

/// Largest reply `--sized` sends, bytes.
const MAX_SIZED_REPLY: u64 = 16 << 20;

#[derive(Debug, Args)]
pub struct EchoArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The key to answer on.
    #[arg(long, default_value = "quadzen/bench/echo")]
    pub key: String,
    /// Reply with as many bytes as the payload's first 8 (u64, little-endian) ask for, at most
    /// 16 MiB: the query's bytes, then zeros. So a round trip has a step's request size one
    /// way and its reply size the other. Shorter payloads are echoed as they are.
    #[arg(long)]
    pub sized: bool,
}

/// The reply to `payload`: itself, or with `sized` the length its first 8 bytes ask for.
fn answer(payload: Vec<u8>, sized: bool) -> Vec<u8> {
    let asked = payload.get(..8).and_then(|b| <[u8; 8]>::try_from(b).ok()).map(u64::from_le_bytes);
    match asked {
        Some(len) if sized && len <= MAX_SIZED_REPLY => {
            let mut reply = payload;
            // Fits in usize: at most MAX_SIZED_REPLY.
            reply.resize(len as usize, 0);
            reply
        }
        _ => payload,
    }
}

pub fn exec(args: &EchoArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    let sized = args.sized;
    rt.block_on(async {
        let session = zenoh::open(args.zenoh.config()?).await.map_err(|e| anyhow!("opening Zenoh: {e}"))?;
        let queryable =
            session.declare_queryable(&args.key).await.map_err(|e| anyhow!("declaring {}: {e}", args.key))?;
        let task = tokio::spawn(async move {
            while let Ok(query) = queryable.recv_async().await {
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let _ = query.reply(query.key_expr().clone(), answer(payload, sized)).await;
            }
        });
        info!("quadzen echo answering on {}", args.key);
        shutdown_signal().await;
        task.abort();
        session.close().await.map_err(|e| anyhow!("closing Zenoh: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sized_replies_have_the_asked_length_and_plain_ones_echo() {
        let mut ask = 437u64.to_le_bytes().to_vec();
        ask.extend([7; 36]);
        let reply = answer(ask.clone(), true);
        assert_eq!(reply.len(), 437);
        assert_eq!(&reply[..44], &ask[..]);
        assert_eq!(answer(ask.clone(), false), ask);
        assert_eq!(answer(vec![1, 2, 3], true), vec![1, 2, 3]);
        let huge = u64::MAX.to_le_bytes().to_vec();
        assert_eq!(answer(huge.clone(), true), huge, "an over-large ask is echoed, not allocated");
    }
}
