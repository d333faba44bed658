//! `swarm serve`: the API, the WebSockets and an in-process worker pool over one store.
//! Start-up: the token rule for non-loopback binds, one server per data dir (a lock
//! file), migrations, recovery of a crashed predecessor's jobs; shutdown on SIGINT or
//! SIGTERM: running jobs checkpoint and go back to the queue (their runs
//! `interrupted`), sockets close with 1001, and a second signal exits at once.

use crate::api::{self, AppState, Security};
use crate::error::CliError;
use crate::live::Hub;
use crate::store::Store;
use crate::worker::{self, Ctx};
use clap::Args;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, OnceLock};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on; anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The store: sqlite://FILE or postgres://USER@HOST/DB (default: DATA/swarm.db).
    #[arg(long, env = "SWARM_DB")]
    pub db: Option<String>,
    /// Data folder: the default store, checkpoints, reports (default
    /// $XDG_DATA_HOME/swarm-arena, else ~/.local/share/swarm-arena).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Compute slots: jobs trained at once, one core each (default: cores - 1, at least 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=1024))]
    pub workers: Option<u64>,
    /// Bearer token that every write must carry (better given as SWARM_TOKEN than on
    /// the command line, where `ps` shows it).
    #[arg(long, env = "SWARM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// An origin allowed to call the API from a browser (CORS); repeatable.
    #[arg(long = "cors-origin", value_name = "URL")]
    pub cors_origin: Vec<String>,
    /// Seconds a job's lease lasts without a heartbeat.
    #[arg(long, default_value_t = 30.0, value_parser = seconds(0.2, 3600.0))]
    pub lease_ttl: f64,
    /// Seconds to wait for running jobs to checkpoint on shutdown.
    #[arg(long, default_value_t = 120.0, value_parser = seconds(0.0, 86400.0))]
    pub shutdown_timeout: f64,
    /// Battle slots: paced battles played at once (they mostly sleep between frames).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(0..=1024))]
    pub battle_slots: u64,
    /// WebSocket clients at most.
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub max_ws: u64,
    /// Do not queue the demo (a short V4 run and an expert battle) on an empty store.
    #[arg(long)]
    pub no_demo: bool,
    /// Print the first line as JSON: {"listening":"ADDR","pid":N}.
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn seconds(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone {
    move |s: &str| {
        let v: f64 = s
            .parse()
            .map_err(|_| format!("`{s}` is not a number of seconds"))?;
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{s}: allowed {lo}..={hi} seconds"))
        }
    }
}

/// The default data folder.
pub fn default_data() -> PathBuf {
    if let Some(x) = std::env::var_os("XDG_DATA_HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(x).join("swarm-arena");
    }
    let home = std::env::var_os("HOME").map_or_else(|| PathBuf::from("."), PathBuf::from);
    home.join(".local/share/swarm-arena")
}

/// Removes checkpoint folders that no row names (a crash between writing a folder
/// and committing its reference, or a deleted run).
async fn sweep_orphans(store: &Store, data: &Path) -> Result<(), CliError> {
    let named: std::collections::HashSet<String> = store
        .checkpoint_paths()
        .await
        .map_err(|e| CliError::Runtime(e.to_string()))?
        .into_iter()
        .collect();
    let Ok(runs) = std::fs::read_dir(data.join("runs")) else {
        return Ok(());
    };
    for run in runs.flatten() {
        let Ok(entries) = std::fs::read_dir(run.path()) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.starts_with("ckpt-") {
                continue;
            }
            let rel = e
                .path()
                .strip_prefix(data)
                .map(|p| p.to_string_lossy().into_owned())
                .unwrap_or_default();
            if !named.contains(&rel) {
                tracing::info!("removing an orphan checkpoint folder {rel}");
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    Ok(())
}

pub fn run(args: ServeArgs) -> Result<(), CliError> {
    let loopback = args.addr.ip().is_loopback();
    let token = args.token.clone().filter(|t| !t.is_empty());
    if !loopback && token.is_none() {
        return Err(CliError::Input(format!(
            "--addr {}: not a loopback address; give --token (or SWARM_TOKEN) so that writes need it",
            args.addr
        )));
    }
    let data = args.data.clone().unwrap_or_else(default_data);
    std::fs::create_dir_all(&data)
        .map_err(|e| CliError::Input(format!("--data {}: {e}", data.display())))?;
    let data = data
        .canonicalize()
        .map_err(|e| CliError::Input(format!("--data {}: {e}", data.display())))?;
    // One server per data dir: the lock lives as long as the process.
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(data.join("serve.lock"))
        .map_err(|e| CliError::Runtime(format!("{}: {e}", data.join("serve.lock").display())))?;
    if let Err(e) = lock.try_lock() {
        return Err(CliError::Input(format!(
            "--data {}: another `swarm serve` uses this folder ({e})",
            data.display()
        )));
    }
    let default_db = args.db.is_none();
    let url = args
        .db
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}?mode=rwc", data.join("swarm.db").display()));
    let slots = args.workers.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1)),
        |w| w as usize,
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("serve")
        .build()
        .map_err(|e| CliError::Runtime(format!("cannot start the runtime: {e}")))?;
    let result = rt.block_on(serve(args, data, url, default_db, slots, token));
    drop(lock);
    // Job threads that outlived the shutdown timeout hold no lease that matters now.
    rt.shutdown_timeout(Duration::from_secs(1));
    result
}

async fn serve(
    args: ServeArgs,
    data: PathBuf,
    url: String,
    default_db: bool,
    slots: usize,
    token: Option<String>,
) -> Result<(), CliError> {
    let store = Store::open(&url, slots as u32)
        .await
        .map_err(|e| CliError::store(&url, e))?;
    let owner = crate::queue::worker_id();
    let runtime = |e: crate::store::StoreError| CliError::Runtime(e.to_string());
    // The lock proves no other server of this data dir lives: the jobs that an
    // earlier one held (it crashed) go back to the queue now, not after their lease.
    if default_db {
        let dead = store
            .workers_of_kind("serve", &owner)
            .await
            .map_err(runtime)?;
        let reaped = store.reap_owners(&dead).await.map_err(runtime)?;
        for w in &dead {
            store.remove_worker(w).await.map_err(runtime)?;
        }
        if !reaped.is_empty() {
            tracing::warn!(
                "took back {} jobs of a server that stopped without shutting down",
                reaped.len()
            );
        }
    }
    sweep_orphans(&store, &data).await?;
    if !args.no_demo && crate::submit::demo(&store).await.map_err(runtime)? {
        tracing::info!(
            "a new store: queued the demo, a short V4 run of `ours` and an expert battle"
        );
    }
    store
        .register_worker(&owner, "serve", slots as i64)
        .await
        .map_err(runtime)?;
    let cancel = CancellationToken::new();
    let (events, _) = tokio::sync::broadcast::channel(1024);
    let ctx = Arc::new(Ctx {
        store: store.clone(),
        rt: tokio::runtime::Handle::current(),
        hub: Arc::new(Hub::default()),
        events: events.clone(),
        data: data.clone(),
        ttl_ms: (args.lease_ttl * 1000.0) as i64,
        owner: owner.clone(),
    });
    let pools = worker::start_pools(&ctx, slots, args.battle_slots as usize, &cancel);
    let by_class = |class: &str| pools.iter().find(|p| p.class == class).cloned();
    let (pool, battles) = (by_class("compute"), by_class("battle"));
    let reap_every = Duration::from_secs_f64((args.lease_ttl / 3.0).clamp(0.1, 5.0));
    tokio::spawn(worker::reaper(ctx.clone(), reap_every, cancel.clone()));
    let state = AppState {
        store: store.clone(),
        pool: pool.clone(),
        battles: battles.clone(),
        slots,
        hub: ctx.hub.clone(),
        events,
        data: Arc::new(data.clone()),
        security: Arc::new(Security {
            token,
            check_host: args.addr.ip().is_loopback(),
            cors_origins: args.cors_origin.clone(),
        }),
        report_lock: Arc::new(std::sync::Mutex::new(())),
        ws_clients: Arc::new(AtomicUsize::new(0)),
        max_ws: args.max_ws as usize,
        shutdown: cancel.clone(),
        openapi: Arc::new(OnceLock::new()),
        lists: Arc::default(),
    };
    state.follow_changes();
    let listener = tokio::net::TcpListener::bind(args.addr)
        .await
        .map_err(|e| CliError::Input(format!("--addr {}: {e}", args.addr)))?;
    let local = listener
        .local_addr()
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"listening": local.to_string(), "pid": std::process::id()})
        );
    } else {
        println!("listening on http://{local}");
    }
    let app = api::app(state);
    let stop = cancel.clone();
    let signal = async move {
        let name = wait_signal().await;
        tracing::info!("{name}: shutting down (a second signal exits at once)");
        stop.cancel();
        tokio::spawn(async {
            let again = wait_signal().await;
            eprintln!("{again} again: exiting now");
            std::process::exit(if again == "SIGTERM" { 143 } else { 130 });
        });
    };
    let server = axum::serve(listener, app).with_graceful_shutdown(signal);
    let served = tokio::spawn(async move { server.await });
    cancel.cancelled().await;
    let timeout = Duration::from_secs_f64(args.shutdown_timeout);
    for p in &pools {
        p.shutdown(timeout).await;
    }
    let _ = store.remove_worker(&owner).await;
    match tokio::time::timeout(Duration::from_secs(10), served).await {
        Ok(Ok(Ok(()))) | Err(_) => {}
        Ok(Ok(Err(e))) => return Err(CliError::Runtime(format!("server: {e}"))),
        Ok(Err(e)) => return Err(CliError::Runtime(format!("server: {e}"))),
    }
    store.pool.close().await;
    Ok(())
}

pub(crate) async fn wait_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let (Ok(mut int), Ok(mut term)) = (
            signal(SignalKind::interrupt()),
            signal(SignalKind::terminate()),
        ) else {
            std::future::pending::<()>().await;
            unreachable!()
        };
        tokio::select! {
            _ = int.recv() => "SIGINT",
            _ = term.recv() => "SIGTERM",
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
        "SIGINT"
    }
}
