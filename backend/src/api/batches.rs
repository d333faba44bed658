//! Batches: a grid of methods x scenarios x seeds in one request, run as one train
//! job per cell (trained, then evaluated by the protocol) and one yardsticks job per
//! scenario, by the harness's code; its report (Table II, paired differences, curves,
//! figures) is rebuilt from the store with the harness's report code.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params};
use super::runs::{
    check_method, check_overrides, check_profile, check_range, check_scenario, resolve_spec,
    MAX_EPISODES,
};
use super::{created, AppState, Page};
use crate::store::batches::Batch;
use crate::store::runs::Budget;
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::{json, Value};
use swarm_learn::eval::Seeds;
use swarm_learn::experiment::Grid;
use utoipa::ToSchema;

pub const MAX_CELLS: u64 = 10_000;

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EvalSeeds {
    /// Episodes per batch (1..=1,000).
    pub episodes: u64,
    /// Batches (1..=1,000).
    pub batches: u64,
    pub seed: u64,
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewBatchBody {
    /// 1..=9 presets, no repeats.
    pub methods: Vec<String>,
    /// 1..=8 scenarios, no repeats.
    pub scenarios: Vec<String>,
    /// Seeds 0..seeds of every cell (1..=1,000).
    pub seeds: u64,
    /// Training episodes per cell (default: the budget's `train.episodes`).
    pub episodes: Option<u64>,
    /// The training schedule of every cell, by name (`paper`, the default, or `long`:
    /// `GET /budgets`) or as `{"name"}`; the report states it. Limits (`seconds`,
    /// `env_steps`) are for single runs.
    #[schema(schema_with = super::runs::budget_input_schema)]
    pub budget: Option<Budget>,
    /// The protocol's evaluation (default 10 x 10 from seed 1000).
    pub eval: Option<EvalSeeds>,
    /// Tries of the winnable bound per layout (0: none; default 1000).
    pub bound_tries: Option<u64>,
    pub profile: Option<String>,
    pub overrides: Option<Vec<String>>,
    pub priority: Option<i64>,
}

fn unique(field: &str, items: &[String], max: usize) -> ApiResult<()> {
    if items.is_empty() || items.len() > max {
        return Err(ApiError::out_of_range(
            field,
            format!("`{field}` has {} entries: allowed 1..={max}", items.len()),
        ));
    }
    for (i, a) in items.iter().enumerate() {
        if items[..i].contains(a) {
            return Err(ApiError::unprocessable(
                "duplicate",
                field,
                format!("`{a}` is named twice"),
            ));
        }
    }
    Ok(())
}

/// Start a grid of methods x scenarios x seeds: one run per cell.
#[utoipa::path(post, path = "/api/v1/batches", tag = "batches", request_body = NewBatchBody,
    responses((status = 201, body = Batch), (status = "4XX", body = ErrorBody)))]
pub async fn create_batch(
    State(st): State<AppState>,
    super::extract::ValidJson(b): super::extract::ValidJson<NewBatchBody>,
) -> ApiResult<Response> {
    unique("methods", &b.methods, 9)?;
    unique("scenarios", &b.scenarios, 8)?;
    for (i, m) in b.methods.iter().enumerate() {
        check_method(&format!("methods[{i}]"), m)?;
    }
    for (i, s) in b.scenarios.iter().enumerate() {
        check_scenario(&format!("scenarios[{i}]"), s)?;
    }
    check_range("seeds", b.seeds, 1, 1000)?;
    let cells = b.methods.len() as u64 * b.scenarios.len() as u64 * b.seeds;
    if cells > MAX_CELLS {
        return Err(ApiError::out_of_range(
            "seeds",
            format!("{cells} cells (methods x scenarios x seeds): at most {MAX_CELLS}"),
        ));
    }
    if let Some(limits) = &b.budget {
        let field = match (limits.seconds, limits.env_steps) {
            (Some(_), _) => Some("budget.seconds"),
            (None, Some(_)) => Some("budget.env_steps"),
            (None, None) => None,
        };
        if let Some(field) = field {
            return Err(ApiError::unprocessable(
                "unknown_field",
                field,
                "a batch's budget names its cells' schedule only; limits are for single runs (POST /runs)",
            ));
        }
    }
    let budget = b.budget.as_ref().and_then(|x| x.name).unwrap_or_default();
    let episodes = match b.episodes {
        Some(e) => {
            check_range("episodes", e, 1, MAX_EPISODES)?;
            e
        }
        None => budget.train().map_err(ApiError::internal)?.episodes,
    };
    let eval = match &b.eval {
        Some(e) => {
            check_range("eval.episodes", e.episodes, 1, 1000)?;
            check_range("eval.batches", e.batches, 1, 1000)?;
            check_range("eval.seed", e.seed, 0, super::runs::MAX_SEED)?;
            if e.episodes * e.batches > 10_000 {
                return Err(ApiError::out_of_range(
                    "eval",
                    "eval.episodes x eval.batches: at most 10,000",
                ));
            }
            Seeds {
                episodes: e.episodes,
                batches: e.batches,
                seed: e.seed,
            }
        }
        None => Seeds {
            episodes: 10,
            batches: 10,
            seed: 1000,
        },
    };
    let bound_tries = b.bound_tries.unwrap_or(1000);
    check_range("bound_tries", bound_tries, 0, 100_000)?;
    let profile = b.profile.clone().unwrap_or_else(|| "paper".into());
    check_profile("profile", &profile)?;
    let overrides = b.overrides.clone().unwrap_or_default();
    check_overrides(&overrides)?;
    let priority = b.priority.unwrap_or(0);
    if !(-100..=100).contains(&priority) {
        return Err(ApiError::out_of_range("priority", "allowed -100..=100"));
    }
    let grid = Grid {
        methods: b.methods.clone(),
        scenarios: b.scenarios.clone(),
        seeds: b.seeds,
        episodes,
        budget,
        eval,
        profile: profile.clone(),
        overrides: overrides.clone(),
        bound_tries,
    };
    // Every method x scenario resolves once, as the harness does, so a bad override
    // is refused before anything is queued.
    let mut specs = Vec::new();
    for m in &grid.methods {
        for s in &grid.scenarios {
            specs.push(resolve_spec(m, s, &profile, budget, 0, &overrides, Some(episodes)).await?);
        }
    }
    let mut tx = st.store.begin().await?;
    let id = crate::submit::grid(&st.store, &mut tx, "api", &grid, &specs, priority).await?;
    tx.commit().await?;
    st.wake();
    let batch = st
        .store
        .batch(id)
        .await?
        .ok_or_else(|| ApiError::internal("the new batch is gone"))?;
    Ok(created(format!("/api/v1/batches/{id}"), batch))
}

/// List batches, newest first.
#[utoipa::path(get, path = "/api/v1/batches", tag = "batches",
    params(("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = Page<Batch>), (status = "4XX", body = ErrorBody)))]
pub async fn list_batches(State(st): State<AppState>, p: Params) -> ApiResult<Json<Page<Batch>>> {
    p.only(&["limit", "offset"])?;
    let (limit, offset) = p.page()?;
    let (items, total) = st.store.batches(limit, offset).await?;
    Ok(Json(Page {
        items,
        total,
        limit,
        offset,
    }))
}

async fn batch_or_404(st: &AppState, id: i64) -> ApiResult<Batch> {
    st.store
        .batch(id)
        .await?
        .ok_or_else(|| ApiError::not_found("batch", id))
}

/// A batch and its progress.
#[utoipa::path(get, path = "/api/v1/batches/{id}", tag = "batches", params(("id" = i64, Path)),
    responses((status = 200, body = Batch), (status = "4XX", body = ErrorBody)))]
pub async fn get_batch(State(st): State<AppState>, Id(id): Id) -> ApiResult<Json<Batch>> {
    Ok(Json(batch_or_404(&st, id).await?))
}

/// Stop a batch's unfinished cells.
#[utoipa::path(post, path = "/api/v1/batches/{id}/stop", tag = "batches", params(("id" = i64, Path)),
    responses((status = 202, body = Batch), (status = "4XX", body = ErrorBody)))]
pub async fn stop_batch(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    let b = batch_or_404(&st, id).await?;
    let mut tx = st.store.begin().await?;
    for &run in &b.runs {
        if let Some((job, state)) = st.store.job_of_run(run).await? {
            if st
                .store
                .request_stop(&mut tx, job, "stop")
                .await?
                .as_deref()
                == Some("queued")
            {
                st.store
                    .set_run_status(&mut tx, run, "stopped", Some("user"), None)
                    .await?;
            }
            if state == "leased" {
                st.signal(job, crate::worker::Flag::Stop);
            }
        }
    }
    // Its yardsticks jobs too: a queued one stops now, a running one finishes.
    let ys = sqlx::query(
        "SELECT id FROM jobs WHERE batch_id = $1 AND kind = 'yardsticks' AND state = 'queued'",
    )
    .bind(id)
    .fetch_all(&mut *tx)
    .await?;
    for r in ys {
        st.store
            .request_stop(&mut tx, sqlx::Row::try_get(&r, "id")?, "stop")
            .await?;
    }
    tx.commit().await?;
    st.store.set_batch_status(id, "stopped").await?;
    Ok((StatusCode::ACCEPTED, Json(batch_or_404(&st, id).await?)).into_response())
}

/// Resume a batch's stopped, interrupted or failed cells.
#[utoipa::path(post, path = "/api/v1/batches/{id}/resume", tag = "batches", params(("id" = i64, Path)),
    responses((status = 202, body = Batch), (status = "4XX", body = ErrorBody)))]
pub async fn resume_batch(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    let b = batch_or_404(&st, id).await?;
    let mut tx = st.store.begin().await?;
    for &run in &b.runs {
        if let Some((job, _)) = st.store.job_of_run(run).await? {
            let r = st.store.run(run).await?;
            if r.is_some_and(|r| matches!(r.status.as_str(), "stopped" | "failed" | "interrupted"))
                && st.store.requeue(&mut tx, job).await?
            {
                st.store
                    .set_run_status(&mut tx, run, "queued", None, None)
                    .await?;
            }
        }
    }
    let ys = sqlx::query(
        "SELECT id FROM jobs WHERE batch_id = $1 AND kind = 'yardsticks' AND state = 'stopped'",
    )
    .bind(id)
    .fetch_all(&mut *tx)
    .await?;
    for r in ys {
        st.store
            .requeue(&mut tx, sqlx::Row::try_get(&r, "id")?)
            .await?;
    }
    tx.commit().await?;
    st.store.set_batch_status(id, "running").await?;
    st.wake();
    Ok((StatusCode::ACCEPTED, Json(batch_or_404(&st, id).await?)).into_response())
}

/// Delete a batch and its runs.
#[utoipa::path(delete, path = "/api/v1/batches/{id}", tag = "batches", params(("id" = i64, Path)),
    responses((status = 204), (status = "4XX", body = ErrorBody)))]
pub async fn delete_batch(State(st): State<AppState>, Id(id): Id) -> ApiResult<StatusCode> {
    let b = batch_or_404(&st, id).await?;
    for &run in &b.runs {
        if let Some((job, _)) = st.store.job_of_run(run).await? {
            st.signal(job, crate::worker::Flag::Cancel);
        }
    }
    for run in st.store.delete_batch(id).await? {
        let _ = tokio::fs::remove_dir_all(crate::jobs::run_dir(&st.data, run)).await;
        st.hub.remove("run", run);
    }
    let _ = tokio::fs::remove_dir_all(st.data.join("batches").join(id.to_string())).await;
    Ok(StatusCode::NO_CONTENT)
}

/// A batch's report as the two report routes use it: the batch, the summary, the
/// folder of its files, and the yardsticks and bounds it was built from (read from the
/// store once per request).
struct BatchReport {
    batch: Batch,
    summary: swarm_learn::report::ReportSummary,
    dir: std::path::PathBuf,
    yardsticks: Vec<swarm_learn::report::YardstickResult>,
    bounds: Vec<swarm_learn::report::BoundResult>,
}

/// Rebuilds the report files of a batch from its finished cells and yardsticks.
async fn report(st: &AppState, id: i64) -> ApiResult<BatchReport> {
    let batch = batch_or_404(st, id).await?;
    let cells = st.store.batch_cells(id, &batch.grid).await?;
    let (yardsticks, bounds) =
        swarm_learn::experiment::ScenarioYardsticks::split_all(st.store.yardsticks(id).await?);
    let budget = batch.grid.budget;
    let dir = st.data.join("batches").join(id.to_string()).join("report");
    let lock = st.report_lock.clone();
    let (summary, dir, yardsticks, bounds) = tokio::task::spawn_blocking(move || {
        let _guard = lock.lock();
        swarm_learn::report::write_report(&dir, budget, &cells, &yardsticks, &bounds)
            .map(|summary| (summary, dir, yardsticks, bounds))
    })
    .await
    .map_err(ApiError::internal)?
    .map_err(ApiError::internal)?;
    Ok(BatchReport {
        batch,
        summary,
        dir,
        yardsticks,
        bounds,
    })
}

/// The batch's report: Table II rows, the paired differences to `ours` and of each
/// method to always chase and the rule of its own game, the yardsticks and bounds, and
/// the names of its files.
#[utoipa::path(get, path = "/api/v1/batches/{id}/report", tag = "batches", params(("id" = i64, Path)),
    responses((status = 200, body = Object), (status = "4XX", body = ErrorBody)))]
pub async fn batch_report(State(st): State<AppState>, Id(id): Id) -> ApiResult<Json<Value>> {
    let BatchReport {
        batch,
        summary,
        yardsticks,
        bounds,
        ..
    } = report(&st, id).await?;
    Ok(Json(json!({
        "rows": summary.rows,
        "differences": summary.differences,
        "own_game_differences": summary.own_game,
        "yardsticks": yardsticks.iter().map(|r| json!({"name": r.name, "scenario": r.scenario,
            "win_rate": swarm_learn::report::cell_win_rate(&r.eval), "return": swarm_learn::report::cell_return(&r.eval)})).collect::<Vec<_>>(),
        "bounds": bounds.iter().map(|bd| json!({"name": bd.name, "scenario": bd.scenario, "tries": bd.tries,
            "win_rate": bd.won.iter().filter(|w| **w).count() as f64 / bd.won.len().max(1) as f64})).collect::<Vec<_>>(),
        "cells": batch.cells,
        "cells_done": batch.cells_done,
        "files": summary.files,
    })))
}

/// One file of the batch's report (`table2.csv`, `table2.md`, `curves.csv`, a figure).
#[utoipa::path(get, path = "/api/v1/batches/{id}/report/{file}", tag = "batches",
    params(("id" = i64, Path), ("file" = String, Path)),
    responses((status = 200, body = String), (status = "4XX", body = ErrorBody)))]
pub async fn batch_report_file(
    State(st): State<AppState>,
    Path((id, file)): Path<(String, String)>,
) -> ApiResult<Response> {
    let id = super::extract::parse_id(&id)?;
    let BatchReport { summary, dir, .. } = report(&st, id).await?;
    // Only a name the report wrote: nothing from the client reaches a path otherwise.
    let Some(name) = summary.files.iter().find(|f| **f == file) else {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!("the report has no file `{file}`"),
        )
        .at("file"));
    };
    let bytes = tokio::fs::read(dir.join(name))
        .await
        .map_err(ApiError::internal)?;
    let mime = match name.rsplit('.').next() {
        Some("csv") => "text/csv; charset=utf-8",
        Some("md") => "text/markdown; charset=utf-8",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        _ => "application/octet-stream",
    };
    Ok(([(header::CONTENT_TYPE, mime)], bytes).into_response())
}
