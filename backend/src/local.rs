//! The CLI on a store (`swarm train --db`, `swarm experiment --db`): the run or the
//! batch is submitted to the store's queue as the API would submit it (origin `cli`),
//! and worked in this process by a pool that takes only its own jobs, with the
//! server's job code; a `swarm serve` or worker on the same store may help. So a run
//! started from a terminal shows in the dashboard as it trains. SIGINT/SIGTERM
//! checkpoints and gives the jobs back to the queue (the run `interrupted`).

use crate::error::CliError;
use crate::live::Hub;
use crate::queue::Scope;
use crate::store::Store;
use crate::worker::{self, Ctx, Pool};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use swarm_learn::experiment::{Grid, ScenarioYardsticks};
use swarm_learn::RunSpec;
use tokio_util::sync::CancellationToken;

fn runtime(e: impl std::fmt::Display) -> CliError {
    CliError::Runtime(e.to_string())
}

/// The runtime of a CLI command on a store: the pool's job threads do the work, so
/// two async threads are plenty.
fn tokio_runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(runtime)
}

/// Opens the store of `--db` (or the default one in `data`).
pub async fn open(db: &str, data: &Path) -> Result<Store, CliError> {
    std::fs::create_dir_all(data)
        .map_err(|e| CliError::Input(format!("--data {}: {e}", data.display())))?;
    Store::open(db, 1).await.map_err(|e| CliError::store(db, e))
}

/// The `--db` value: `default` means the store `swarm serve` uses in the data dir.
pub fn db_url(db: &str, data: &Path) -> String {
    if db == "default" {
        format!("sqlite://{}?mode=rwc", data.join("swarm.db").display())
    } else {
        db.to_string()
    }
}

/// A pool of `slots` taking only the jobs of `scope`, with its reaper.
fn start_pool(
    store: &Store,
    data: &Path,
    scope: Scope,
    slots: usize,
    cancel: &CancellationToken,
) -> Arc<Pool> {
    let owner = format!("{}:{}:cli", crate::queue::hostname(), std::process::id());
    let (events, _) = tokio::sync::broadcast::channel(16);
    let ctx = Arc::new(Ctx {
        store: store.clone(),
        rt: tokio::runtime::Handle::current(),
        hub: Arc::new(Hub::default()),
        events,
        data: data.to_path_buf(),
        ttl_ms: 30_000,
        owner,
    });
    let pool = Pool::new(ctx.clone(), slots, "compute", scope, cancel.clone());
    tokio::spawn(pool.clone().claim_loop());
    tokio::spawn(worker::reaper(ctx, Duration::from_secs(5), cancel.clone()));
    pool
}

/// Waits for `done` while the pool works; a signal gives the jobs back. Returns the
/// signal's name and exit code if one came.
async fn work<F, Fut>(
    pool: &Arc<Pool>,
    cancel: &CancellationToken,
    mut tick: F,
) -> Result<Option<(&'static str, u8)>, CliError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<bool, CliError>>,
{
    let signal = crate::serve::wait_signal();
    tokio::pin!(signal);
    loop {
        tokio::select! {
            name = &mut signal => {
                eprintln!("{name}: checkpointing and giving the job back to the queue (a second signal exits at once)");
                cancel.cancel();
                tokio::spawn(async {
                    let again = crate::serve::wait_signal().await;
                    std::process::exit(if again == "SIGTERM" { 143 } else { 130 });
                });
                pool.shutdown(Duration::from_secs(600)).await;
                return Ok(Some(if name == "SIGTERM" { ("SIGTERM", 143) } else { ("SIGINT", 130) }));
            }
            _ = tokio::time::sleep(Duration::from_millis(300)) => {
                if tick().await? {
                    cancel.cancel();
                    return Ok(None);
                }
            }
        }
    }
}

/// `swarm train --db`: the run in the store, trained here.
pub fn train(
    spec: RunSpec,
    profile: &str,
    overrides: &[String],
    db: &str,
    data: &Path,
    json_lines: bool,
) -> Result<(), CliError> {
    tokio_runtime()?.block_on(async {
        let data = data.to_path_buf();
        let store = open(&db_url(db, &data), &data).await?;
        let mut tx = store.begin().await.map_err(runtime)?;
        let job = crate::submit::RunJob {
            origin: "cli",
            batch: None,
            spec: &spec,
            profile,
            overrides,
            final_eval: None,
            budget: None,
            replay_every: 10,
            priority: 0,
        };
        let id = crate::submit::run(&store, &mut tx, &job).await.map_err(runtime)?;
        tx.commit().await.map_err(runtime)?;
        eprintln!("run {id} in the store {}; watch it in the dashboard", crate::store::redact(&db_url(db, &data)));
        let cancel = CancellationToken::new();
        let pool = start_pool(&store, &data, Scope { batch: None, run: Some(id) }, 1, &cancel);
        let bar = crate::sim::progress(spec.learn.train.episodes, json_lines, "episodes");
        let cursor = Arc::new(std::sync::atomic::AtomicI64::new(-1));
        let started = std::time::Instant::now();
        let stopped = work(&pool, &cancel, || {
            let (store, bar, cursor) = (store.clone(), bar.clone(), cursor.clone());
            async move {
                let from = cursor.load(std::sync::atomic::Ordering::SeqCst) + 1;
                let rows = store.metrics(id, from, i64::MAX, 10_000).await.map_err(runtime)?;
                for m in &rows {
                    if json_lines {
                        println!("{}", json!({"run": id, "episode": m.episode, "return": m.ret, "outcome": m.outcome,
                                               "epsilon": m.epsilon, "loss": m.loss, "decisions": m.decisions, "seconds": m.seconds}));
                    }
                    cursor.store(m.episode as i64, std::sync::atomic::Ordering::SeqCst);
                }
                let run = store.run(id).await.map_err(runtime)?.ok_or_else(|| CliError::Runtime(format!("run {id} was deleted")))?;
                bar.set_position(run.episodes_done as u64);
                Ok(matches!(run.status.as_str(), "finished" | "failed" | "stopped"))
            }
        })
        .await?;
        bar.finish_and_clear();
        let run = store.run(id).await.map_err(runtime)?.ok_or_else(|| CliError::Runtime(format!("run {id} was deleted")))?;
        store.pool.close().await;
        let seconds = started.elapsed().as_secs_f64();
        if json_lines {
            println!("{}", json!({"summary": {"run": id, "status": run.status, "episodes": run.episodes_done, "seconds": seconds}}));
        } else {
            println!("run {id}: {} on {}, {} of {} episodes, {} in {seconds:.1} s", run.method, run.scenario, run.episodes_done, run.episodes, run.status);
        }
        match (stopped, run.status.as_str()) {
            (Some((name, code)), _) => Err(CliError::Stopped {
                message: format!("stopped by {name} after {} episodes; run {id} is in the queue again: a `swarm serve` on this store continues it", run.episodes_done),
                code,
            }),
            (None, "failed") => Err(CliError::Runtime(format!("run {id} failed: {}", run.error.unwrap_or_default()))),
            _ => Ok(()),
        }
    })
}

/// `swarm experiment --db`: the grid as a batch in the store, its cells trained here
/// `jobs` at a time; the report is written into `out` at the end.
pub fn experiment(
    grid: Grid,
    db: &str,
    data: &Path,
    jobs: usize,
    out: &Path,
    json_lines: bool,
) -> Result<(), CliError> {
    tokio_runtime()?.block_on(async {
        let data: PathBuf = data.to_path_buf();
        let store = open(&db_url(db, &data), &data).await?;
        grid.validate()?;
        let mut specs = Vec::new();
        for m in &grid.methods {
            for s in &grid.scenarios {
                specs.push(grid.spec(m, s, 0)?);
            }
        }
        let cells = grid.cells();
        let mut tx = store.begin().await.map_err(runtime)?;
        let batch = crate::submit::grid(&store, &mut tx, "cli", &grid, &specs, 0).await.map_err(runtime)?;
        tx.commit().await.map_err(runtime)?;
        eprintln!("batch {batch} in the store {}: {} cells", crate::store::redact(&db_url(db, &data)), cells.len());
        let cancel = CancellationToken::new();
        let pool = start_pool(&store, &data, Scope { batch: Some(batch), run: None }, jobs.max(1), &cancel);
        let bar = crate::sim::progress(cells.len() as u64 * grid.episodes, json_lines, "episodes");
        let stopped = work(&pool, &cancel, || {
            let (store, bar) = (store.clone(), bar.clone());
            async move {
                let b = store.batch(batch).await.map_err(runtime)?.ok_or_else(|| CliError::Runtime(format!("batch {batch} was deleted")))?;
                bar.set_position(b.episodes_done as u64);
                Ok(matches!(b.status.as_str(), "finished" | "failed" | "stopped"))
            }
        })
        .await?;
        bar.finish_and_clear();
        let b = store.batch(batch).await.map_err(runtime)?.ok_or_else(|| CliError::Runtime(format!("batch {batch} was deleted")))?;
        let cells = store.batch_cells(batch, &grid).await.map_err(runtime)?;
        let (yardsticks, bounds) = ScenarioYardsticks::split_all(store.yardsticks(batch).await.map_err(runtime)?);
        store.pool.close().await;
        let summary = swarm_learn::report::write_report(out, grid.budget, &cells, &yardsticks, &bounds).map_err(|e| runtime(format!("{}: {e}", out.display())))?;
        if json_lines {
            println!("{}", json!({"summary": {"batch": batch, "status": b.status, "cells_done": b.cells_done, "cells": b.cells, "files": summary.files}}));
        } else {
            println!("batch {batch}: {} of {} cells done ({}); report in {}", b.cells_done, b.cells, b.status, out.display());
        }
        match stopped {
            Some((name, code)) => Err(CliError::Stopped {
                message: format!("stopped by {name}; batch {batch}'s unfinished cells are in the queue again: a `swarm serve` on this store continues them"),
                code,
            }),
            None if b.status == "failed" => Err(CliError::Runtime(format!("batch {batch}: {} cells failed", b.cells_failed))),
            None => Ok(()),
        }
    })
}
