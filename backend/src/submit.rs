//! What a submission puts in the store, shared by the API, the CLI on a store and the
//! demo of a new store: a run with its train job, a grid as a batch (a
//! train-then-evaluate job per cell, a yardsticks job per scenario), and a battle with
//! its job, each in the caller's transaction.

use crate::queue::NewJob;
use crate::store::runs::{Budget, NewRun};
use crate::store::{Store, StoreResult};
use serde_json::json;
use sqlx::{Any, Transaction};
use swarm_learn::eval::Seeds;
use swarm_learn::experiment::Grid;
use swarm_learn::RunSpec;

/// A run to queue.
pub struct RunJob<'a> {
    /// api, batch, cli.
    pub origin: &'a str,
    pub batch: Option<i64>,
    pub spec: &'a RunSpec,
    pub profile: &'a str,
    pub overrides: &'a [String],
    /// A batch cell's protocol evaluation after training.
    pub final_eval: Option<&'a Seeds>,
    pub budget: Option<&'a Budget>,
    pub replay_every: u64,
    pub priority: i64,
}

/// Inserts a run and its train job.
pub async fn run(
    store: &Store,
    tx: &mut Transaction<'static, Any>,
    r: &RunJob<'_>,
) -> StoreResult<i64> {
    let config = crate::train::config_text(r.spec, &[]);
    let new = NewRun {
        origin: r.origin,
        batch_id: r.batch,
        spec: r.spec,
        profile: r.profile,
        overrides: r.overrides,
        config_toml: &config,
        final_eval: r.final_eval,
        budget: r.budget,
        replay_every: r.replay_every,
        device: "cpu",
        status: "queued",
        folder: None,
    };
    let id = store.insert_run(tx, new).await?;
    let job = NewJob {
        kind: "train",
        class: "compute",
        run_id: Some(id),
        batch_id: r.batch,
        evaluation_id: None,
        battle_id: None,
        payload: "{}".into(),
        priority: r.priority,
    };
    store.enqueue(tx, job).await?;
    Ok(id)
}

/// Inserts a grid as a batch; `specs` are the grid's method x scenario specs at seed
/// 0 (resolved, so a bad override was refused before). The yardsticks go first.
pub async fn grid(
    store: &Store,
    tx: &mut Transaction<'static, Any>,
    origin: &str,
    grid: &Grid,
    specs: &[RunSpec],
    priority: i64,
) -> StoreResult<i64> {
    let cells = grid.cells();
    let batch = store
        .insert_batch(tx, origin, grid, cells.len() as i64)
        .await?;
    for s in &grid.scenarios {
        let job = NewJob {
            kind: "yardsticks",
            class: "compute",
            run_id: None,
            batch_id: Some(batch),
            evaluation_id: None,
            battle_id: None,
            payload: json!({"scenario": s}).to_string(),
            priority: priority + 10,
        };
        store.enqueue(tx, job).await?;
    }
    for cell in &cells {
        let base = specs
            .iter()
            .find(|sp| sp.method == cell.method && sp.scenario == cell.scenario)
            .expect("every method x scenario of the grid is resolved");
        let mut spec = base.clone();
        spec.seed = cell.seed;
        let r = RunJob {
            origin: "batch",
            batch: Some(batch),
            spec: &spec,
            profile: &grid.profile,
            overrides: &grid.overrides,
            final_eval: Some(&grid.eval),
            budget: None,
            replay_every: 0,
            priority,
        };
        run(store, tx, &r).await?;
    }
    Ok(batch)
}

/// A battle to queue: `blue` expert, random, chase, rule, or run (then `run`).
pub struct BattleJob<'a> {
    pub scenario: &'a str,
    pub blue: &'a str,
    pub run: Option<i64>,
    pub seed: u64,
    pub episodes: u64,
    pub pace: bool,
}

/// Inserts a battle and its job (in the battle slots).
pub async fn battle(
    store: &Store,
    tx: &mut Transaction<'static, Any>,
    b: &BattleJob<'_>,
) -> StoreResult<i64> {
    let id = store
        .insert_battle(tx, b.scenario, b.blue, b.run, b.seed, b.episodes, b.pace)
        .await?;
    let job = NewJob {
        kind: "battle",
        class: "battle",
        run_id: None,
        batch_id: None,
        evaluation_id: None,
        battle_id: Some(id),
        payload: "{}".into(),
        priority: 0,
    };
    store.enqueue(tx, job).await?;
    Ok(id)
}

/// On a store with no run and no battle: a short V4 training run of `ours` and one
/// expert battle, so that a new user sees a curve grow and a battle play at once.
/// Returns whether it queued them.
pub async fn demo(store: &Store) -> StoreResult<bool> {
    use sqlx::Row;
    let row =
        sqlx::query("SELECT (SELECT COUNT(*) FROM runs) + (SELECT COUNT(*) FROM battles) AS n")
            .fetch_one(&store.pool)
            .await?;
    if row.try_get::<i64, _>("n")? > 0 {
        return Ok(false);
    }
    let overrides = vec!["train.episodes=30".to_string()];
    let spec = RunSpec::new("ours", "v4", "paper", 0, &overrides).map_err(|e| {
        crate::store::StoreError::Corrupt {
            what: "demo spec",
            message: e.to_string(),
        }
    })?;
    let mut tx = store.begin().await?;
    let job = RunJob {
        origin: "demo",
        batch: None,
        spec: &spec,
        profile: "paper",
        overrides: &overrides,
        final_eval: None,
        budget: None,
        replay_every: 5,
        priority: 0,
    };
    run(store, &mut tx, &job).await?;
    let b = BattleJob {
        scenario: "v4",
        blue: "expert",
        run: None,
        seed: 0,
        episodes: 1,
        pace: true,
    };
    battle(store, &mut tx, &b).await?;
    tx.commit().await?;
    Ok(true)
}
