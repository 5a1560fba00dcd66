//! `quadzen serve`: environments over Zenoh queries, many handles from many clients.

mod handlers;
mod overrides;
mod presence;
mod registry;
mod render;
mod view;
mod viewer_policy;
mod viewer_slots;
pub mod zenoh_args;

pub use handlers::{DEFAULT_MAX_STEP_COST, Limits, Server};
pub use viewer_policy::{DEFAULT_ALLOWED_HOSTS, DEFAULT_MAX_VIEWERS, ViewerPolicy};
pub use zenoh_args::{ZenohArgs, effective as effective_zenoh, is_loopback_endpoint};

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use quadzen_protocol::{
    ErrorCode, ErrorReply, Operation, clients_key, encode, operation_key, server_token_key, valid_server_id,
};
use tokio::sync::Semaphore;
use tracing::{debug, info, warn};
use zenoh::Wait;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use presence::Presence;

/// Options of `quadzen serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Server id: keys live under quadzen/v1/<id>/ (1 to 64 of A-Z, a-z, 0-9, `_`, `.`, `-`).
    #[arg(long, default_value = "local")]
    pub id: String,
    /// Most envs in one handle.
    #[arg(long, default_value_t = 4096)]
    pub max_envs_per_handle: usize,
    /// Most envs over all handles.
    #[arg(long, default_value_t = 16384)]
    pub max_envs: usize,
    /// Most physics steps one step request may cost (envs x physics sub-steps per control step).
    #[arg(long, default_value_t = DEFAULT_MAX_STEP_COST)]
    pub max_step_cost: u64,
    /// Most requests handled at once; more get a `busy` error at once.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub max_in_flight: u32,
    /// Threads that step large batches in parallel (default: one per core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Free handles no request has touched for this long, s (a fallback for clients whose
    /// liveliness token never arrived); 0 disables.
    #[arg(long, default_value_t = 600)]
    pub lease_secs: u64,
    /// Where clients may save recordings (`save=NAME.rrd`, a plain name inside this folder).
    /// Without it, saving from the network is off.
    #[arg(long, value_name = "DIR")]
    pub recordings_dir: Option<PathBuf>,
    /// A host that `connect=URL` viewer requests may stream to (repeatable; replaces the
    /// default of 127.0.0.1, localhost and ::1).
    #[arg(long = "viewer-allow", value_name = "HOST")]
    pub viewer_allow: Vec<String>,
    /// Most live viewer streams (`connect=` and `save=`) over all handles; more get a `limit`
    /// error at `make`. Each holds a few threads until it has ended.
    #[arg(long, default_value_t = DEFAULT_MAX_VIEWERS as u32, value_parser = clap::value_parser!(u32).range(0..=4096))]
    pub max_viewers: u32,
    /// Stop once no client's liveliness token has been seen for this long, s (from the start
    /// when none ever connects). The Python client starts its shared embedded server so.
    #[arg(long, value_name = "SECS", value_parser = clap::value_parser!(u64).range(1..))]
    pub exit_when_idle: Option<u64>,
}

pub fn exec(args: &ServeArgs) -> Result<()> {
    if !valid_server_id(&args.id) {
        bail!("--id {:?}: expected 1 to 64 of A-Z, a-z, 0-9, `_`, `.`, `-` (and not `servers`)", args.id);
    }
    if let Some(dir) = &args.recordings_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating --recordings-dir {}", dir.display()))?;
    }
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
            .context("starting the stepping thread pool")?;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        // Each request in flight runs on a blocking thread; the semaphore keeps them within this.
        .max_blocking_threads(args.max_in_flight as usize)
        .build()
        .context("starting the async runtime")?;
    let served = rt.block_on(serve(args));
    // Whatever still runs (a request mid-step, a viewer's link ending) must not hold the exit.
    rt.shutdown_timeout(SHUTDOWN_GRACE);
    served
}

/// Longest the server waits, once stopped, for work still running.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(2);

async fn serve(args: &ServeArgs) -> Result<()> {
    let config = args.zenoh.config()?;
    let effective = zenoh_args::effective(&config);
    let session = zenoh::open(config).await.map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    refuse_duplicate(&session, &args.id).await?;
    let limits = Limits {
        max_envs_per_handle: args.max_envs_per_handle,
        max_envs_total: args.max_envs,
        max_step_cost: args.max_step_cost,
    };
    let viewers = ViewerPolicy {
        recordings_dir: args.recordings_dir.clone(),
        allowed_hosts: if args.viewer_allow.is_empty() {
            DEFAULT_ALLOWED_HOSTS.map(String::from).into()
        } else {
            args.viewer_allow.clone()
        },
        max_viewers: args.max_viewers as usize,
    };
    let server = Arc::new(Server::new(limits, viewers));
    let in_flight = Arc::new(Semaphore::new(args.max_in_flight as usize));

    let mut tasks = Vec::new();
    let mut queryables = Vec::new();
    let runtime = tokio::runtime::Handle::current();
    for op in Operation::ALL {
        let key = operation_key(&args.id, op);
        let (server, in_flight, runtime) = (server.clone(), in_flight.clone(), runtime.clone());
        let max_in_flight = args.max_in_flight;
        // A callback, run by Zenoh where the query arrives: a small request is answered there
        // and then, with no hop to another thread (see `dispatch`).
        let queryable = session
            .declare_queryable(&key)
            .callback(move |query| dispatch(query, op, &server, &in_flight, max_in_flight, &runtime))
            .await
            .map_err(|e| anyhow!("declaring the queryable {key}: {e}"))?;
        queryables.push(queryable);
    }

    // Discovery: a query on the token key gets the server's capacity (docs/fleet.md).
    let token_key = server_token_key(&args.id);
    let info_queryable = session
        .declare_queryable(&token_key)
        .await
        .map_err(|e| anyhow!("declaring the discovery queryable {token_key}: {e}"))?;
    {
        let (server, id, host, own_key) = (server.clone(), args.id.clone(), host_name(), token_key.clone());
        let threads = args.threads.unwrap_or_else(|| rayon::current_num_threads() as u32);
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = info_queryable.recv_async().await {
                // On its own key, not the query's (`quadzen/v1/servers/*`): replies of several
                // servers under one key would be consolidated into one.
                let _ = query.reply(own_key.as_str(), server.info(&id, &host, threads)).await;
            }
        }));
    }

    // Declared once the queryables are up: clients that see the token can be served.
    let _token = session
        .liveliness()
        .declare_token(&token_key)
        .await
        .map_err(|e| anyhow!("declaring the server token {token_key}: {e}"))?;

    // A client's token appears when it connects and disappears when it closes its session or
    // dies: free its envs then. `history` also reports the tokens already live at start.
    let clients = clients_key(&args.id);
    let liveliness = session
        .liveliness()
        .declare_subscriber(&clients)
        .history(true)
        .await
        .map_err(|e| anyhow!("subscribing to client liveliness {clients}: {e}"))?;
    let presence = Arc::new(Presence::new(Instant::now()));
    {
        let (server, presence) = (server.clone(), presence.clone());
        tasks.push(tokio::spawn(async move {
            while let Ok(sample) = liveliness.recv_async().await {
                let key = sample.key_expr().as_str();
                let client = key.rsplit('/').next().unwrap_or(key);
                if sample.kind() == SampleKind::Put {
                    presence.arrived(client);
                    continue;
                }
                presence.left(client, Instant::now());
                let freed = server.registry.remove_client(client);
                if freed > 0 {
                    info!(client, freed, "client gone; freed its environment handles");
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

    let on_off = |b: bool| if b { "on" } else { "off" };
    info!(
        id = %args.id,
        "quadzen serve listening on {} (protocol v{}); multicast scouting {}, gossip scouting {}",
        if effective.listen.is_empty() { "no endpoint".to_string() } else { effective.listen.join(", ") },
        quadzen_protocol::PROTOCOL_VERSION,
        on_off(effective.multicast_scouting),
        on_off(effective.gossip_scouting),
    );
    let wide: Vec<&String> = effective.listen.iter().filter(|e| !zenoh_args::is_loopback_endpoint(e)).collect();
    if !wide.is_empty() {
        warn!(
            "listening beyond loopback on {wide:?}: anyone who reaches it can use this server unless the Zenoh configuration authenticates (docs/security.md)"
        );
    }
    match args.exit_when_idle {
        Some(secs) => {
            tokio::select! {
                () = shutdown_signal() => {}
                () = idle(&presence, Duration::from_secs(secs)) => {
                    info!("no client for {secs} s; exiting (--exit-when-idle)");
                }
            }
        }
        None => shutdown_signal().await,
    }
    info!(
        handles = server.registry.len(),
        clients = presence.len(),
        viewers = server.viewer_slots.live(),
        "shutting down"
    );
    for t in tasks {
        t.abort();
    }
    drop(queryables);
    session.close().await.map_err(|e| anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}

/// Handles one query of `op`, on the Zenoh thread that received it. Every request takes a
/// permit of `--max-in-flight` first (none left: a `busy` error at once). A small bounded one
/// (`Server::handle_inline`: a hello, a step of a few envs whose handle is free) is answered
/// right here, in microseconds; anything else goes to a blocking thread of `runtime`, so that
/// this thread, which reads every client's queries, never waits on a large step.
fn dispatch(
    query: Query,
    op: Operation,
    server: &Arc<Server>,
    in_flight: &Arc<Semaphore>,
    max_in_flight: u32,
    runtime: &tokio::runtime::Handle,
) {
    let Ok(permit) = in_flight.clone().try_acquire_owned() else {
        // Refused at once, costing no thread: the client retries or backs off.
        let err = ErrorReply::new(
            ErrorCode::Busy,
            format!("the server has {max_in_flight} requests in flight, its limit; retry shortly"),
        );
        let _ = query.reply_err(encode(&err)).wait();
        return;
    };
    let inline = {
        let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| server.handle_inline(op, &payload)))
    };
    match inline {
        Ok(None) => {}
        Ok(Some(result)) => return reply(&query, op, Some(result)),
        Err(_) => return reply(&query, op, None),
    }
    let server = server.clone();
    // Stepping is CPU work: it runs on a blocking thread, so the queryables and the other
    // clients' requests move on meanwhile. That thread also replies: an async task in
    // between, there and back, added about 45 us to every such request (docs/benchmarks.md,
    // "Large requests without the async hop").
    runtime.spawn_blocking(move || {
        let result = {
            let payload = query.payload().map(|p| p.to_bytes()).unwrap_or_default();
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| server.handle(op, &payload)))
        };
        reply(&query, op, result.ok());
        drop(permit);
    });
}

/// Sends a request's result: its reply, its error, or (`None`: the handler panicked or its
/// thread was lost) an internal error.
fn reply(query: &Query, op: Operation, result: Option<Result<Vec<u8>, ErrorReply>>) {
    let sent = match result {
        Some(Ok(bytes)) => query.reply(query.key_expr().clone(), bytes).wait(),
        Some(Err(err)) => {
            debug!(op = op.name(), code = err.code, "{}", err.message);
            query.reply_err(encode(&err)).wait()
        }
        None => {
            let err = ErrorReply::new(ErrorCode::Internal, format!("internal error handling {}", op.name()));
            warn!("{}", err.message);
            query.reply_err(encode(&err)).wait()
        }
    };
    if let Err(e) = sent {
        debug!("reply to {} not sent: {e}", op.name());
    }
}

/// Returns once no client has been present for `grace`.
async fn idle(presence: &Presence, grace: Duration) {
    let mut tick = tokio::time::interval((grace / 4).clamp(Duration::from_millis(100), Duration::from_secs(1)));
    loop {
        tick.tick().await;
        if presence.idle_for(Instant::now()).is_some_and(|idle| idle >= grace) {
            return;
        }
    }
}

/// Stops the start when a server of the same id is already reachable: two would both answer
/// every query, and clients would talk to whichever replied first.
async fn refuse_duplicate(session: &zenoh::Session, id: &str) -> Result<()> {
    let key = server_token_key(id);
    let replies = session
        .liveliness()
        .get(&key)
        .timeout(Duration::from_millis(1500))
        .await
        .map_err(|e| anyhow!("looking for another server of id {id}: {e}"))?;
    while let Ok(reply) = replies.recv_async().await {
        if reply.result().is_ok() {
            bail!(
                "another quadzen server with --id {id} is already reachable on this Zenoh network; \
                 give this one another --id, or stop the other"
            );
        }
    }
    Ok(())
}

/// This machine's host name, for discovery (`unknown` where the kernel does not say).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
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
