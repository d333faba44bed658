//! `swarm import DIR...`: brings folders written before the store existed (or without
//! one) into it, so the dashboard shows them: a `swarm train` run folder becomes a
//! run (its checkpoint referenced where it lies, or copied with `--copy`), a `swarm
//! experiment` folder a batch of finished cells with their protocol evaluations and
//! yardsticks, and recordings (`episode-NNNNN.json`) replays. Importing a folder again
//! replaces what the first import made of it.

use crate::error::CliError;
use crate::store::evaluations::NewEvaluation;
use crate::store::replays::compress;
use crate::store::runs::NewRun;
use crate::store::Store;
use clap::Args;
use serde_json::json;
use sqlx::{Any, Row, Transaction};
use std::path::{Path, PathBuf};
use swarm_learn::checkpoint::load_spec;
use swarm_learn::eval::EvalReport;
use swarm_learn::experiment::{Grid, ScenarioYardsticks};
use swarm_learn::trainer::{EpisodeMetrics, EVALS_HEADER, METRICS_HEADER};
use swarm_learn::RunSpec;
use swarm_sim::record::Recording;

#[derive(Args, Debug)]
pub struct ImportArgs {
    /// Run folders (`swarm train --out`), experiment folders (`swarm experiment
    /// --out`), or folders of recordings.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// The store (default: the one `swarm serve` uses in --data).
    #[arg(long, env = "SWARM_DB")]
    pub db: Option<String>,
    /// Data folder of the default store.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Copy a run's checkpoint under the data dir (so any worker can resume it),
    /// instead of referencing it where it lies.
    #[arg(long)]
    pub copy: bool,
    /// One JSON line per folder.
    #[arg(long)]
    pub json: bool,
}

fn runtime(e: impl std::fmt::Display) -> CliError {
    CliError::Runtime(e.to_string())
}

fn input(dir: &Path, message: impl std::fmt::Display) -> CliError {
    CliError::Input(format!("{}: {message}", dir.display()))
}

pub fn run(args: ImportArgs) -> Result<(), CliError> {
    let data = args.data.clone().unwrap_or_else(crate::serve::default_data);
    std::fs::create_dir_all(&data).map_err(|e| input(&data, e))?;
    let url = args
        .db
        .clone()
        .unwrap_or_else(|| format!("sqlite://{}?mode=rwc", data.join("swarm.db").display()));
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(runtime)?;
    rt.block_on(async {
        let store = Store::open(&url, 0)
            .await
            .map_err(|e| CliError::store(&url, e))?;
        for dir in &args.dirs {
            let dir = dir.canonicalize().map_err(|e| input(dir, e))?;
            let line = if dir.join("grid.json").exists() {
                import_experiment(&store, &dir).await?
            } else if dir.join("checkpoint").join("spec.json").exists() {
                import_run(&store, &data, &dir, args.copy).await?
            } else if recordings(&dir).next().is_some() {
                import_recordings(&store, &dir).await?
            } else {
                return Err(input(
                    &dir,
                    "neither a run folder (checkpoint/spec.json), an experiment folder (grid.json) \
                     nor a folder of recordings (episode-NNNNN.json)",
                ));
            };
            if args.json {
                println!("{line}");
            } else {
                println!(
                    "{}: {}",
                    dir.display(),
                    line["summary"].as_str().unwrap_or("")
                );
            }
        }
        store.pool.close().await;
        Ok(())
    })
}

/// The rows of a run's metrics.csv (cut and half-written rows skipped).
fn read_metrics(path: &Path) -> Vec<EpisodeMetrics> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut out: std::collections::BTreeMap<u64, EpisodeMetrics> = Default::default();
    for line in text.lines().filter(|l| *l != METRICS_HEADER) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 7 {
            continue;
        }
        let parsed = (|| {
            Some(EpisodeMetrics {
                episode: f[0].parse().ok()?,
                ret: f[1].parse().ok()?,
                outcome: f[2].to_string(),
                epsilon: f[3].parse().ok()?,
                loss: if f[4].is_empty() {
                    None
                } else {
                    Some(f[4].parse().ok()?)
                },
                decisions: f[5].parse().ok()?,
                seconds: f[6].parse().ok()?,
                eval: None,
            })
        })();
        if let Some(m) = parsed {
            out.insert(m.episode, m);
        }
    }
    out.into_values().collect()
}

/// The rows of evals.csv: (episode, win_rate, return_mean, draw_rate, loss_rate).
fn read_evals(path: &Path) -> Vec<(i64, [f64; 4])> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| *l != EVALS_HEADER)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.len() != 5 {
                return None;
            }
            Some((
                f[0].parse().ok()?,
                [
                    f[1].parse().ok()?,
                    f[2].parse().ok()?,
                    f[3].parse().ok()?,
                    f[4].parse().ok()?,
                ],
            ))
        })
        .collect()
}

fn recordings(dir: &Path) -> impl Iterator<Item = PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("episode-") && n.ends_with(".json"))
        })
        .collect();
    files.sort();
    files.into_iter()
}

/// Removes what an earlier import of `key` made.
async fn forget(store: &Store, key: &str) -> Result<(), CliError> {
    let rows = sqlx::query("SELECT id FROM runs WHERE import_key = $1")
        .bind(key)
        .fetch_all(&store.pool)
        .await
        .map_err(runtime)?;
    for r in rows {
        store
            .delete_run(r.try_get("id").map_err(runtime)?)
            .await
            .map_err(runtime)?;
    }
    Ok(())
}

/// Writes a run's rows: its metrics, its periodic evaluations, its counters.
async fn put_rows(
    store: &Store,
    tx: &mut Transaction<'static, Any>,
    run: i64,
    metrics: &[EpisodeMetrics],
    evals: &[(i64, [f64; 4])],
    env_steps: u64,
    seconds: f64,
) -> Result<(), CliError> {
    for m in metrics {
        store
            .put_episode(tx, run, m, env_steps, seconds)
            .await
            .map_err(runtime)?;
    }
    for (episode, [win, ret, draw, loss]) in evals {
        sqlx::query(
            "INSERT INTO evals (run_id, episode, win_rate, return_mean, draw_rate, loss_rate) VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(run)
        .bind(*episode)
        .bind(*win)
        .bind(*ret)
        .bind(*draw)
        .bind(*loss)
        .execute(&mut **tx)
        .await
        .map_err(runtime)?;
    }
    if let Some((episode, [win, ..])) = evals.last() {
        sqlx::query("UPDATE runs SET win_rate = $2, win_rate_episode = $3 WHERE id = $1")
            .bind(run)
            .bind(*win)
            .bind(*episode)
            .execute(&mut **tx)
            .await
            .map_err(runtime)?;
    }
    Ok(())
}

/// A stopped train job, so that the dashboard's resume can hand the run to a worker.
async fn parked_job(
    store: &Store,
    tx: &mut Transaction<'static, Any>,
    run: i64,
    state: &str,
) -> Result<(), CliError> {
    let sql = store.sql(
        "INSERT INTO jobs (kind, class, run_id, payload, state, auto_retry, created_at, updated_at, finished_at) \
         VALUES ('train', 'compute', $1, '{}', $2, 1, {now}, {now}, {now})",
    );
    sqlx::query(sql)
        .bind(run)
        .bind(state)
        .execute(&mut **tx)
        .await
        .map_err(runtime)?;
    Ok(())
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()))?;
        } else {
            std::fs::copy(e.path(), to.join(e.file_name()))?;
        }
    }
    Ok(())
}

async fn import_run(
    store: &Store,
    data: &Path,
    dir: &Path,
    copy: bool,
) -> Result<serde_json::Value, CliError> {
    let ckpt = dir.join("checkpoint");
    let spec = load_spec(&ckpt).map_err(|e| input(dir, e))?;
    let progress: serde_json::Value = std::fs::read_to_string(ckpt.join("progress.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let done = progress["episode"].as_u64().unwrap_or(0);
    let env_steps = progress["env_steps"].as_u64().unwrap_or(0);
    let seconds = progress["seconds"].as_f64().unwrap_or(0.0);
    let resumable = std::fs::read_to_string(ckpt.join("version"))
        .map(|v| v.trim() == swarm_learn::checkpoint::CHECKPOINT_VERSION.to_string())
        .unwrap_or(true);
    let key = format!("run:{}", dir.display());
    forget(store, &key).await?;
    // Only what the checkpoint holds counts: rows after it were never checkpointed.
    let metrics: Vec<EpisodeMetrics> = read_metrics(&dir.join("metrics.csv"))
        .into_iter()
        .filter(|m| m.episode < done)
        .collect();
    let evals: Vec<_> = read_evals(&dir.join("evals.csv"))
        .into_iter()
        .filter(|(e, _)| *e as u64 <= done)
        .collect();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap_or_default();
    let finished = done >= spec.learn.train.episodes;
    let status = if finished { "finished" } else { "interrupted" };
    let folder = dir.display().to_string();
    let mut tx = store.begin().await.map_err(runtime)?;
    let id = store
        .insert_run(
            &mut tx,
            NewRun {
                origin: "import",
                batch_id: None,
                spec: &spec,
                profile: "paper",
                overrides: &[],
                config_toml: &config,
                final_eval: None,
                budget: None,
                replay_every: 0,
                device: "cpu",
                status,
                folder: Some(&folder),
            },
        )
        .await
        .map_err(runtime)?;
    sqlx::query("UPDATE runs SET import_key = $2 WHERE id = $1")
        .bind(id)
        .bind(&key)
        .execute(&mut *tx)
        .await
        .map_err(runtime)?;
    put_rows(store, &mut tx, id, &metrics, &evals, env_steps, seconds).await?;
    if resumable {
        let path = if copy {
            let to = crate::jobs::run_dir(data, id).join(format!("ckpt-e{done}-t0"));
            copy_dir(&ckpt, &to).map_err(|e| input(&ckpt, e))?;
            to.strip_prefix(data).unwrap_or(&to).display().to_string()
        } else {
            ckpt.display().to_string()
        };
        store
            .put_checkpoint(&mut tx, id, done as i64, &path, 0, 0)
            .await
            .map_err(runtime)?;
    }
    parked_job(
        store,
        &mut tx,
        id,
        if finished { "done" } else { "stopped" },
    )
    .await?;
    tx.commit().await.map_err(runtime)?;
    let note = if resumable {
        ""
    } else {
        " (checkpoint of another format version: data only, not resumable)"
    };
    Ok(
        json!({"dir": folder, "kind": "run", "run": id, "episodes": metrics.len(), "status": status,
              "summary": format!("run {id}: {} {} seed {}, {} episodes, {status}{note}", spec.method, spec.scenario, spec.seed, metrics.len())}),
    )
}

async fn import_experiment(store: &Store, dir: &Path) -> Result<serde_json::Value, CliError> {
    let text = std::fs::read_to_string(dir.join("grid.json")).map_err(|e| input(dir, e))?;
    let grid: Grid =
        serde_json::from_str(&text).map_err(|e| input(dir, format!("grid.json: {e}")))?;
    grid.validate().map_err(|e| input(dir, e))?;
    let key = format!("batch:{}", dir.display());
    // Forget the earlier import of this folder: its batch and cells.
    let old = sqlx::query("SELECT DISTINCT batch_id FROM runs WHERE import_key LIKE $1")
        .bind(format!("{key}/%"))
        .fetch_all(&store.pool)
        .await
        .map_err(runtime)?;
    for r in old {
        if let Some(b) = r.try_get::<Option<i64>, _>("batch_id").map_err(runtime)? {
            store.delete_batch(b).await.map_err(runtime)?;
        }
    }
    let cells = grid.cells();
    let mut tx = store.begin().await.map_err(runtime)?;
    let batch = store
        .insert_batch(&mut tx, "import", &grid, cells.len() as i64)
        .await
        .map_err(runtime)?;
    for s in &grid.scenarios {
        let path = dir.join("yardsticks").join(format!("{s}.json"));
        if let Some(y) = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<ScenarioYardsticks>(&t).ok())
        {
            store
                .put_yardsticks(&mut tx, batch, s, &y, None)
                .await
                .map_err(runtime)?;
        }
    }
    let (mut imported, mut missing) = (0, Vec::new());
    for cell in &cells {
        let cdir = dir.join("cells").join(cell.name());
        let report: Option<EvalReport> = std::fs::read_to_string(cdir.join("eval.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let result: Option<swarm_learn::report::Cell> =
            std::fs::read_to_string(cdir.join("result.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
        let (Some(report), Some(result)) = (report, result) else {
            missing.push(cell.name());
            continue;
        };
        let spec: RunSpec = grid
            .spec(&cell.method, &cell.scenario, cell.seed)
            .map_err(|e| input(dir, e))?;
        let metrics = read_metrics(&cdir.join("metrics.csv"));
        let evals = read_evals(&cdir.join("evals.csv"));
        let config = crate::train::config_text(&spec, &[]);
        let folder = cdir.display().to_string();
        let id = store
            .insert_run(
                &mut tx,
                NewRun {
                    origin: "import",
                    batch_id: Some(batch),
                    spec: &spec,
                    profile: &grid.profile,
                    overrides: &grid.overrides,
                    config_toml: &config,
                    final_eval: Some(&grid.eval),
                    budget: None,
                    replay_every: 0,
                    device: "cpu",
                    status: "finished",
                    folder: Some(&folder),
                },
            )
            .await
            .map_err(runtime)?;
        sqlx::query("UPDATE runs SET import_key = $2 WHERE id = $1")
            .bind(id)
            .bind(format!("{key}/{}", cell.name()))
            .execute(&mut *tx)
            .await
            .map_err(runtime)?;
        put_rows(
            store,
            &mut tx,
            id,
            &metrics,
            &evals,
            0,
            result.train_seconds,
        )
        .await?;
        sqlx::query("UPDATE runs SET train_seconds = $2 WHERE id = $1")
            .bind(id)
            .bind(result.train_seconds)
            .execute(&mut *tx)
            .await
            .map_err(runtime)?;
        let e = store
            .insert_evaluation(
                &mut tx,
                NewEvaluation {
                    run_id: Some(id),
                    batch_id: Some(batch),
                    purpose: "protocol",
                    policy: "run",
                    scenario: &cell.scenario,
                    seeds: &grid.eval,
                    layout: "fresh",
                    record: "none",
                    status: "running",
                },
            )
            .await
            .map_err(runtime)?;
        store
            .finish_evaluation(&mut tx, e, &report, Some(grid.episodes as i64), None)
            .await
            .map_err(runtime)?;
        parked_job(store, &mut tx, id, "done").await?;
        imported += 1;
    }
    tx.commit().await.map_err(runtime)?;
    Ok(
        json!({"dir": dir.display().to_string(), "kind": "batch", "batch": batch, "cells": imported, "not_imported": missing,
              "summary": format!("batch {batch}: {imported} of {} cells{}", cells.len(),
                  if missing.is_empty() { String::new() } else { format!(" ({} unfinished, not imported)", missing.len()) })}),
    )
}

async fn import_recordings(store: &Store, dir: &Path) -> Result<serde_json::Value, CliError> {
    let mut ids = Vec::new();
    let mut tx = store.begin().await.map_err(runtime)?;
    for (k, path) in recordings(dir).enumerate() {
        let text = std::fs::read_to_string(&path).map_err(|e| input(&path, e))?;
        let rec = Recording::from_json(&text).map_err(|e| input(&path, e))?;
        let (data, raw) = compress(&rec);
        // Imported once: the same recording again is found by its digest.
        let digest = format!("{:016x}", swarm_sim::record::fnv1a(&data));
        let known = sqlx::query("SELECT id FROM replays WHERE kind = 'import' AND digest = $1")
            .bind(&digest)
            .fetch_optional(&mut *tx)
            .await
            .map_err(runtime)?;
        if let Some(r) = known {
            ids.push(r.try_get("id").map_err(runtime)?);
            continue;
        }
        let episode = path
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.strip_prefix("episode-"))
            .and_then(|s| s.parse().ok())
            .unwrap_or(k as i64);
        ids.push(
            store
                .put_replay(
                    &mut tx,
                    "import",
                    Default::default(),
                    episode,
                    &rec,
                    &data,
                    raw,
                )
                .await
                .map_err(runtime)?,
        );
    }
    tx.commit().await.map_err(runtime)?;
    Ok(
        json!({"dir": dir.display().to_string(), "kind": "replays", "replays": ids,
              "summary": format!("{} replays", ids.len())}),
    )
}
