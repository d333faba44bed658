//! `swarm worker`: the server's worker pools without the HTTP side, on any machine
//! that reaches the store. Workers on many machines share one PostgreSQL queue (or,
//! on one machine, one SQLite file): each claims jobs with a lease, heartbeats, writes
//! metrics, evaluations and replays to the store, and checkpoints into `--data`, which
//! must be the same folder for every worker and server (a shared file system on a
//! cluster): a job taken over after a lost lease resumes from the checkpoint its last
//! holder wrote there. SIGINT/SIGTERM gives the running jobs back, checkpointed.

use crate::error::CliError;
use crate::live::Hub;
use crate::store::Store;
use crate::worker::{self, Ctx};
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The shared store: postgres://USER@HOST/DB (or sqlite://FILE on one machine).
    #[arg(long, env = "SWARM_DB")]
    pub db: String,
    /// The data folder every worker and server of this store shares (checkpoints).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Compute slots: jobs trained at once, one core each (default: the cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub slots: Option<u64>,
    /// Battle slots (paced battles; 0 leaves them to the server).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1024))]
    pub battle_slots: u64,
    /// Seconds a job's lease lasts without a heartbeat.
    #[arg(long, default_value_t = 30.0, value_parser = crate::serve::seconds(0.2, 3600.0))]
    pub lease_ttl: f64,
    /// Seconds to wait for running jobs to checkpoint on shutdown.
    #[arg(long, default_value_t = 120.0, value_parser = crate::serve::seconds(0.0, 86400.0))]
    pub shutdown_timeout: f64,
    /// Print the first line as JSON: {"worker":ID,"pid":N}.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: WorkerArgs) -> Result<(), CliError> {
    let data = args.data.clone().unwrap_or_else(crate::serve::default_data);
    std::fs::create_dir_all(&data)
        .map_err(|e| CliError::Input(format!("--data {}: {e}", data.display())))?;
    let data = data
        .canonicalize()
        .map_err(|e| CliError::Input(format!("--data {}: {e}", data.display())))?;
    let slots = args.slots.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |s| s as usize,
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    let result = rt.block_on(work(args, data, slots));
    rt.shutdown_timeout(Duration::from_secs(1));
    result
}

async fn work(args: WorkerArgs, data: PathBuf, slots: usize) -> Result<(), CliError> {
    let runtime = |e: crate::store::StoreError| CliError::Runtime(e.to_string());
    let store = Store::open(&args.db, slots as u32)
        .await
        .map_err(|e| CliError::store(&args.db, e))?;
    let owner = crate::queue::worker_id();
    store
        .register_worker(&owner, "worker", slots as i64)
        .await
        .map_err(runtime)?;
    let cancel = CancellationToken::new();
    let (events, _) = tokio::sync::broadcast::channel(64);
    let ctx = Arc::new(Ctx {
        store: store.clone(),
        rt: tokio::runtime::Handle::current(),
        hub: Arc::new(Hub::default()),
        events,
        data,
        ttl_ms: (args.lease_ttl * 1000.0) as i64,
        owner: owner.clone(),
    });
    let pools = worker::start_pools(&ctx, slots, args.battle_slots as usize, &cancel);
    let reap_every = Duration::from_secs_f64((args.lease_ttl / 3.0).clamp(0.1, 5.0));
    tokio::spawn(worker::reaper(ctx.clone(), reap_every, cancel.clone()));
    if args.json {
        println!(
            "{}",
            serde_json::json!({"worker": owner, "pid": std::process::id()})
        );
    } else {
        println!(
            "worker {owner}: {slots} compute slots on {}",
            crate::store::redact(&args.db)
        );
    }
    let name = crate::serve::wait_signal().await;
    tracing::info!("{name}: giving the running jobs back (a second signal exits at once)");
    cancel.cancel();
    tokio::spawn(async {
        let again = crate::serve::wait_signal().await;
        std::process::exit(if again == "SIGTERM" { 143 } else { 130 });
    });
    for p in &pools {
        p.shutdown(Duration::from_secs_f64(args.shutdown_timeout))
            .await;
    }
    let _ = store.remove_worker(&owner).await;
    store.pool.close().await;
    Ok(())
}
