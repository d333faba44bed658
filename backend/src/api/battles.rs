//! Battles: the expert, a yardstick or a run's latest policy against the red expert
//! for some episodes, at sim rate for the live view (`/ws/battles/{id}/live`), every
//! episode saved as a replay. They run in the battle slots, apart from training.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params, ValidJson};
use super::runs::{check_range, check_scenario, MAX_SEED};
use super::{created, AppState, Page};
use crate::store::battles::Battle;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use utoipa::ToSchema;

/// Who plays blue: expert, random, chase or rule, or `{"run": id}`.
#[derive(Deserialize, ToSchema)]
#[serde(untagged)]
pub enum BlueRef {
    Named(String),
    Run { run: i64 },
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewBattleBody {
    /// Required for a named blue; a run's own scenario otherwise.
    pub scenario: Option<String>,
    pub blue: BlueRef,
    /// Episode e plays seed + e.
    pub seed: u64,
    /// 1..=100,000.
    pub episodes: u64,
    /// At sim rate (default) or as fast as the machine goes.
    pub pace: Option<bool>,
}

/// Start a battle.
#[utoipa::path(post, path = "/api/v1/battles", tag = "battles", request_body = NewBattleBody,
    responses((status = 201, body = Battle), (status = "4XX", body = ErrorBody)))]
pub async fn create_battle(
    State(st): State<AppState>,
    ValidJson(b): ValidJson<NewBattleBody>,
) -> ApiResult<Response> {
    check_range("seed", b.seed, 0, MAX_SEED)?;
    check_range("episodes", b.episodes, 1, 100_000)?;
    let (blue, run, scenario) = match b.blue {
        BlueRef::Run { run } => {
            let r = st.store.run(run).await?.ok_or_else(|| {
                ApiError::unprocessable("unknown_id", "blue.run", format!("no run {run}"))
            })?;
            if r.checkpoint_episode.is_none() {
                return Err(
                    ApiError::conflict(format!("run {run} has no checkpoint yet")).at("blue.run"),
                );
            }
            ("run".to_string(), Some(run), r.scenario)
        }
        BlueRef::Named(name) => {
            if !matches!(name.as_str(), "expert" | "random" | "chase" | "rule") {
                return Err(ApiError::unknown_value(
                    "blue",
                    format!(
                        "unknown blue `{name}`: expert, random, chase, rule or {{\"run\": id}}"
                    ),
                ));
            }
            let scenario = b.scenario.clone().ok_or_else(|| {
                ApiError::unprocessable(
                    "missing_field",
                    "scenario",
                    "a named blue needs a scenario",
                )
            })?;
            (name, None, scenario)
        }
    };
    check_scenario("scenario", &scenario)?;
    let pace = b.pace.unwrap_or(true);
    let mut tx = st.store.begin().await?;
    let job = crate::submit::BattleJob {
        scenario: &scenario,
        blue: &blue,
        run,
        seed: b.seed,
        episodes: b.episodes,
        pace,
    };
    let id = crate::submit::battle(&st.store, &mut tx, &job).await?;
    tx.commit().await?;
    st.wake();
    let battle = st
        .store
        .battle(id)
        .await?
        .ok_or_else(|| ApiError::internal("the new battle is gone"))?;
    Ok(created(format!("/api/v1/battles/{id}"), battle))
}

/// List battles, newest first.
#[utoipa::path(get, path = "/api/v1/battles", tag = "battles",
    params(("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = Page<Battle>), (status = "4XX", body = ErrorBody)))]
pub async fn list_battles(State(st): State<AppState>, p: Params) -> ApiResult<Json<Page<Battle>>> {
    p.only(&["limit", "offset"])?;
    let (limit, offset) = p.page()?;
    let (items, total) = st.store.battles(limit, offset).await?;
    Ok(Json(Page {
        items,
        total,
        limit,
        offset,
    }))
}

/// A battle.
#[utoipa::path(get, path = "/api/v1/battles/{id}", tag = "battles", params(("id" = i64, Path)),
    responses((status = 200, body = Battle), (status = "4XX", body = ErrorBody)))]
pub async fn get_battle(State(st): State<AppState>, Id(id): Id) -> ApiResult<Json<Battle>> {
    Ok(Json(
        st.store
            .battle(id)
            .await?
            .ok_or_else(|| ApiError::not_found("battle", id))?,
    ))
}

/// Stop a battle after its episode in progress.
#[utoipa::path(post, path = "/api/v1/battles/{id}/stop", tag = "battles", params(("id" = i64, Path)),
    responses((status = 202, body = Battle), (status = "4XX", body = ErrorBody)))]
pub async fn stop_battle(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    let b = st
        .store
        .battle(id)
        .await?
        .ok_or_else(|| ApiError::not_found("battle", id))?;
    let Some((job, state)) = st.store.job_of_battle(id).await? else {
        return Err(ApiError::conflict("the battle has no job"));
    };
    if !matches!(state.as_str(), "queued" | "leased") {
        return Err(ApiError::conflict(format!("battle {id} is {}", b.status)));
    }
    let mut tx = st.store.begin().await?;
    if st
        .store
        .request_stop(&mut tx, job, "stop")
        .await?
        .as_deref()
        == Some("queued")
    {
        st.store
            .set_battle(&mut tx, id, "stopped", None, None)
            .await?;
    }
    tx.commit().await?;
    st.signal(job, crate::worker::Flag::Stop);
    let b = st
        .store
        .battle(id)
        .await?
        .ok_or_else(|| ApiError::not_found("battle", id))?;
    Ok((StatusCode::ACCEPTED, Json(b)).into_response())
}
