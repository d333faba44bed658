//! Evaluations: the protocol evaluations of batch cells, and evaluations asked for
//! here (a run's latest policy, or a yardstick, on chosen layouts), run as jobs.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params, ValidJson};
use super::runs::{check_range, check_scenario, get_run_or_404, MAX_SEED};
use super::{created, AppState, Page};
use crate::queue::NewJob;
use crate::store::evaluations::{Evaluation, NewEvaluation};
use axum::extract::State;
use axum::response::Response;
use axum::Json;
use serde::Deserialize;
use swarm_learn::eval::Seeds;
use utoipa::ToSchema;

/// Whose play is evaluated: a yardstick by name, or `{"run": id}`.
#[derive(Deserialize, ToSchema)]
#[serde(untagged)]
pub enum PolicyRef {
    Named(String),
    Run { run: i64 },
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewEvaluationBody {
    /// random, chase, rule, or {"run": id}.
    pub policy: PolicyRef,
    /// Required for a yardstick; a run's own scenario otherwise.
    pub scenario: Option<String>,
    pub episodes: Option<u64>,
    pub batches: Option<u64>,
    pub seed: Option<u64>,
    /// fresh (default) or train.
    pub layout: Option<String>,
    /// all (default), first_batch or none.
    pub record: Option<String>,
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RunEvaluationBody {
    pub episodes: Option<u64>,
    pub batches: Option<u64>,
    pub seed: Option<u64>,
    pub layout: Option<String>,
    pub record: Option<String>,
}

async fn queue_evaluation(
    st: &AppState,
    run: Option<i64>,
    policy: &str,
    scenario: &str,
    b: RunEvaluationBody,
) -> ApiResult<Response> {
    let seeds = Seeds {
        episodes: b.episodes.unwrap_or(10),
        batches: b.batches.unwrap_or(10),
        seed: b.seed.unwrap_or(1000),
    };
    check_range("episodes", seeds.episodes, 1, 1000)?;
    check_range("batches", seeds.batches, 1, 1000)?;
    check_range("seed", seeds.seed, 0, MAX_SEED)?;
    if seeds.total() > 10_000 {
        return Err(ApiError::out_of_range(
            "episodes",
            "episodes x batches: at most 10,000",
        ));
    }
    let layout = b.layout.unwrap_or_else(|| "fresh".into());
    if !matches!(layout.as_str(), "fresh" | "train") {
        return Err(ApiError::unknown_value("layout", "fresh or train"));
    }
    let record = b.record.unwrap_or_else(|| "all".into());
    if !matches!(record.as_str(), "all" | "first_batch" | "none") {
        return Err(ApiError::unknown_value(
            "record",
            "all, first_batch or none",
        ));
    }
    let mut tx = st.store.begin().await?;
    let id = st
        .store
        .insert_evaluation(
            &mut tx,
            NewEvaluation {
                run_id: run,
                batch_id: None,
                purpose: "adhoc",
                policy,
                scenario,
                seeds: &seeds,
                layout: &layout,
                record: &record,
                status: "queued",
            },
        )
        .await?;
    st.store
        .enqueue(
            &mut tx,
            NewJob {
                kind: "eval",
                class: "compute",
                run_id: None,
                batch_id: None,
                evaluation_id: Some(id),
                battle_id: None,
                payload: "{}".into(),
                priority: 5,
            },
        )
        .await?;
    tx.commit().await?;
    st.wake();
    let e = st
        .store
        .evaluation(id, false)
        .await?
        .ok_or_else(|| ApiError::internal("the new evaluation is gone"))?;
    Ok(created(format!("/api/v1/evaluations/{id}"), e))
}

/// Evaluate a yardstick or a run's latest policy.
#[utoipa::path(post, path = "/api/v1/evaluations", tag = "evaluations", request_body = NewEvaluationBody,
    responses((status = 201, body = Evaluation), (status = "4XX", body = ErrorBody)))]
pub async fn create_evaluation(
    State(st): State<AppState>,
    ValidJson(b): ValidJson<NewEvaluationBody>,
) -> ApiResult<Response> {
    let rest = RunEvaluationBody {
        episodes: b.episodes,
        batches: b.batches,
        seed: b.seed,
        layout: b.layout,
        record: b.record,
    };
    match b.policy {
        PolicyRef::Run { run } => {
            let r = st.store.run(run).await?.ok_or_else(|| {
                ApiError::unprocessable("unknown_id", "policy.run", format!("no run {run}"))
            })?;
            queue_evaluation(&st, Some(run), "run", &r.scenario, rest).await
        }
        PolicyRef::Named(name) => {
            if !matches!(name.as_str(), "random" | "chase" | "rule") {
                return Err(ApiError::unknown_value(
                    "policy",
                    format!("unknown policy `{name}`: random, chase, rule or {{\"run\": id}}"),
                ));
            }
            let scenario = b.scenario.ok_or_else(|| {
                ApiError::unprocessable("missing_field", "scenario", "a yardstick needs a scenario")
            })?;
            check_scenario("scenario", &scenario)?;
            queue_evaluation(&st, None, &name, &scenario, rest).await
        }
    }
}

/// Evaluate a run's latest policy.
#[utoipa::path(post, path = "/api/v1/runs/{id}/evaluations", tag = "evaluations", params(("id" = i64, Path)),
    request_body = RunEvaluationBody, responses((status = 201, body = Evaluation), (status = "4XX", body = ErrorBody)))]
pub async fn create_run_evaluation(
    State(st): State<AppState>,
    Id(id): Id,
    ValidJson(b): ValidJson<RunEvaluationBody>,
) -> ApiResult<Response> {
    let r = get_run_or_404(&st, id).await?;
    queue_evaluation(&st, Some(id), "run", &r.scenario, b).await
}

/// List evaluations: `?run=&batch=&limit=&offset=`.
#[utoipa::path(get, path = "/api/v1/evaluations", tag = "evaluations",
    params(("run" = Option<i64>, Query), ("batch" = Option<i64>, Query), ("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = Page<Evaluation>), (status = "4XX", body = ErrorBody)))]
pub async fn list_evaluations(
    State(st): State<AppState>,
    p: Params,
) -> ApiResult<Json<Page<Evaluation>>> {
    p.only(&["run", "batch", "limit", "offset"])?;
    let (limit, offset) = p.page()?;
    let (items, total) = st
        .store
        .evaluations(
            p.opt_int("run", 1, i64::MAX)?,
            p.opt_int("batch", 1, i64::MAX)?,
            limit,
            offset,
        )
        .await?;
    Ok(Json(Page {
        items,
        total,
        limit,
        offset,
    }))
}

/// An evaluation; `?episodes=true` adds its full report, every episode included.
#[utoipa::path(get, path = "/api/v1/evaluations/{id}", tag = "evaluations",
    params(("id" = i64, Path), ("episodes" = Option<bool>, Query)),
    responses((status = 200, body = Evaluation), (status = "4XX", body = ErrorBody)))]
pub async fn get_evaluation(
    State(st): State<AppState>,
    Id(id): Id,
    p: Params,
) -> ApiResult<Json<Evaluation>> {
    p.only(&["episodes"])?;
    let with = p.bool("episodes")?;
    Ok(Json(
        st.store
            .evaluation(id, with)
            .await?
            .ok_or_else(|| ApiError::not_found("evaluation", id))?,
    ))
}
