//! What a submission puts in the store, shared by the API and the CLI on a store: a
//! run with its train job, and a grid as a batch (a train-then-evaluate job per cell,
//! a yardsticks job per scenario), each in the caller's transaction.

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
