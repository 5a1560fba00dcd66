//! `quadzen serve`: environments over Zenoh queries, many handles from many clients.

mod handlers;
mod overrides;
mod registry;
mod view;
mod zenoh_args;

pub use handlers::{Limits, Server};
pub use zenoh_args::ZenohArgs;

use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use clap::Args;
use quadzen_protocol::{ErrorCode, ErrorReply, Operation, clients_key, encode, operation_key};
use tracing::{debug, info, warn};
use zenoh::sample::SampleKind;

/// Options of `quadzen serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Server id: keys live under quadzen/v1/<id>/.
    #[arg(long, default_value = "local")]
    pub id: String,
    /// Most envs in one handle.
    #[arg(long, default_value_t = 4096)]
    pub max_envs_per_handle: usize,
    /// Most envs over all handles.
    #[arg(long, default_value_t = 16384)]
    pub max_envs: usize,
    /// Free handles no request has touched for this long, s (a fallback for clients whose
    /// liveliness token never arrived); 0 disables.
    #[arg(long, default_value_t = 600)]
    pub lease_secs: u64,
}

pub fn run(args: &ServeArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the async runtime")?;
    rt.block_on(serve(args))
}

async fn serve(args: &ServeArgs) -> Result<()> {
    let config = args.zenoh.config()?;
    let session = zenoh::open(config).await.map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    let server =
        Arc::new(Server::new(Limits { max_envs_per_handle: args.max_envs_per_handle, max_envs_total: args.max_envs }));

    let mut tasks = Vec::new();
    for op in Operation::ALL {
        let key = operation_key(&args.id, op);
        let queryable =
            session.declare_queryable(&key).await.map_err(|e| anyhow!("declaring the queryable {key}: {e}"))?;
        let server = server.clone();
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = queryable.recv_async().await {
                let server = server.clone();
                tokio::spawn(async move {
                    let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                    // Stepping is CPU work (parallel inside for large batches): tell the
                    // runtime this worker is busy so other clients' queries move on.
                    let result = tokio::task::block_in_place(|| {
                        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| server.handle(op, &payload)))
                    });
                    let sent = match result {
                        Ok(Ok(bytes)) => query.reply(query.key_expr().clone(), bytes).await,
                        Ok(Err(err)) => {
                            debug!(op = op.name(), code = err.code, "{}", err.message);
                            query.reply_err(encode(&err)).await
                        }
                        Err(_) => {
                            let err =
                                ErrorReply::new(ErrorCode::Internal, format!("internal error handling {}", op.name()));
                            warn!("{}", err.message);
                            query.reply_err(encode(&err)).await
                        }
                    };
                    if let Err(e) = sent {
                        debug!("reply to {} not sent: {e}", op.name());
                    }
                });
            }
        }));
    }

    // A client's liveliness token disappears when it closes its session or dies; free its envs.
    let clients = clients_key(&args.id);
    let liveliness = session
        .liveliness()
        .declare_subscriber(&clients)
        .await
        .map_err(|e| anyhow!("subscribing to client liveliness {clients}: {e}"))?;
    {
        let server = server.clone();
        tasks.push(tokio::spawn(async move {
            while let Ok(sample) = liveliness.recv_async().await {
                if sample.kind() == SampleKind::Delete {
                    let key = sample.key_expr().as_str();
                    let client = key.rsplit('/').next().unwrap_or(key);
                    let freed = server.registry.remove_client(client);
                    if freed > 0 {
                        info!(client, freed, "client gone; freed its environment handles");
                    }
                }
            }
        }));
    }
    if args.lease_secs > 0 {
        let server = server.clone();
        let lease = Duration::from_secs(args.lease_secs);
        tasks.push(tokio::spawn(async move {
            let mut tick = tokio::time::interval(lease.min(Duration::from_secs(30)));
            loop {
                tick.tick().await;
                let freed = server.registry.remove_idle(lease);
                if freed > 0 {
                    info!(freed, "freed idle environment handles");
                }
            }
        }));
    }

    let listen = args.zenoh.listen_endpoints();
    info!(id = %args.id, "quadzen serve listening on {} (protocol v{})", if listen.is_empty() { "the configured endpoints".to_string() } else { listen.join(", ") }, quadzen_protocol::PROTOCOL_VERSION);
    shutdown_signal().await;
    info!(handles = server.registry.len(), "shutting down");
    for t in tasks {
        t.abort();
    }
    session.close().await.map_err(|e| anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}

/// Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = ctrl_c => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = ctrl_c.await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}
