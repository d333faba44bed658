//! What a client needs to fill a form: the method presets, the training budgets, the
//! game profiles, the scenarios and every config key with its default and range; plus
//! the queue's view and the server's health.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::runs::PROFILES;
use super::AppState;
use axum::extract::{Path, State};
use axum::Json;
use serde_json::{json, Value};
use sqlx::Row;
use swarm_learn::config::{component_name, BUDGETS, PRESETS};

/// The method presets: rows of the component table.
#[utoipa::path(get, path = "/api/v1/presets", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn presets() -> Json<Vec<Value>> {
    Json(
        PRESETS
            .iter()
            .map(|(name, c)| {
                json!({"name": name, "timing": component_name(&c.timing), "experience": component_name(&c.experience),
                       "actor": component_name(&c.actor), "mixer": component_name(&c.mixer)})
            })
            .collect(),
    )
}

/// The training budgets (learning.md, "Budgets"): each one's name, description, the
/// values its file sets (`train.` and game keys) and the training episodes it resolves to.
#[utoipa::path(get, path = "/api/v1/budgets", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn budgets() -> ApiResult<Json<Vec<Value>>> {
    let mut out = Vec::new();
    for b in BUDGETS {
        let sets = b.sets().map_err(ApiError::internal)?;
        let episodes = b.train().map_err(ApiError::internal)?.episodes;
        out.push(
            json!({"name": b.name(), "description": b.about(), "sets": sets, "episodes": episodes}),
        );
    }
    Ok(Json(out))
}

/// The game profiles.
#[utoipa::path(get, path = "/api/v1/profiles", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn profiles() -> Json<Vec<Value>> {
    Json(
        PROFILES
            .iter()
            .map(|(n, d)| json!({"name": n, "description": d}))
            .collect(),
    )
}

/// A profile's resolved game config.
#[utoipa::path(get, path = "/api/v1/profiles/{name}", tag = "catalog", params(("name" = String, Path)),
    responses((status = 200, body = Object), (status = "4XX", body = ErrorBody)))]
pub async fn profile(Path(name): Path<String>) -> ApiResult<Json<Value>> {
    if !PROFILES.iter().any(|(n, _)| *n == name) {
        return Err(ApiError::new(
            axum::http::StatusCode::NOT_FOUND,
            "not_found",
            format!("no profile `{name}`: paper or seed"),
        )
        .at("name"));
    }
    let cfg = swarm_sim::GameConfig::load(&name, &[]).map_err(ApiError::internal)?;
    Ok(Json(serde_json::to_value(cfg).map_err(ApiError::internal)?))
}

/// The scenarios: the paper's three and the vN pattern.
#[utoipa::path(get, path = "/api/v1/scenarios", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn scenarios() -> Json<Value> {
    let named: Vec<Value> = [4, 8, 12]
        .iter()
        .map(|n| json!({"name": format!("v{n}"), "n": n, "map": "five-rooms"}))
        .collect();
    Json(json!({"scenarios": named, "pattern": "vN", "n_max": 100}))
}

/// Every config key: default, allowed values, meaning (the launch form's hints).
#[utoipa::path(get, path = "/api/v1/config/keys", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn config_keys() -> ApiResult<Json<Value>> {
    let rows = tokio::task::spawn_blocking(|| crate::config_cmd::rows("paper", "ours"))
        .await
        .map_err(ApiError::internal)?
        .map_err(ApiError::internal)?;
    Ok(Json(
        serde_json::to_value(rows).map_err(ApiError::internal)?,
    ))
}

/// The queue: workers, and the jobs not yet done.
#[utoipa::path(get, path = "/api/v1/queue", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn queue(State(st): State<AppState>) -> ApiResult<Json<Value>> {
    let workers =
        sqlx::query("SELECT id, kind, host, slots, heartbeat_at FROM workers ORDER BY id")
            .fetch_all(&st.store.pool)
            .await?;
    let workers: Vec<Value> = workers
        .iter()
        .map(|r| {
            Ok(json!({"id": r.try_get::<String, _>("id")?, "kind": r.try_get::<String, _>("kind")?,
                      "host": r.try_get::<String, _>("host")?, "slots": r.try_get::<i64, _>("slots")?,
                      "heartbeat_at": r.try_get::<i64, _>("heartbeat_at")?}))
        })
        .collect::<Result<_, sqlx::Error>>()?;
    let jobs = sqlx::query(
        "SELECT id, kind, run_id, batch_id, evaluation_id, state, priority, attempts, lease_owner FROM jobs \
         WHERE state IN ('queued', 'leased') ORDER BY priority DESC, id LIMIT 500",
    )
    .fetch_all(&st.store.pool)
    .await?;
    let (mut queued, mut leased) = (0, 0);
    let items: Vec<Value> = jobs
        .iter()
        .map(|r| {
            let state: String = r.try_get("state")?;
            if state == "queued" { queued += 1 } else { leased += 1 }
            Ok(json!({"job_id": r.try_get::<i64, _>("id")?, "kind": r.try_get::<String, _>("kind")?,
                      "run_id": r.try_get::<Option<i64>, _>("run_id")?, "batch_id": r.try_get::<Option<i64>, _>("batch_id")?,
                      "evaluation_id": r.try_get::<Option<i64>, _>("evaluation_id")?, "state": state,
                      "priority": r.try_get::<i64, _>("priority")?, "attempts": r.try_get::<i64, _>("attempts")?,
                      "lease_owner": r.try_get::<Option<String>, _>("lease_owner")?}))
        })
        .collect::<Result<_, sqlx::Error>>()?;
    Ok(Json(
        json!({"workers": workers, "queued": queued, "leased": leased, "items": items,
                   "local_slots": st.slots, "local_busy": st.pool.as_ref().map_or(0, |p| p.busy())}),
    ))
}

/// The server is up; which store it uses.
#[utoipa::path(get, path = "/api/v1/health", tag = "catalog", responses((status = 200, body = Object)))]
pub async fn health(State(st): State<AppState>) -> Json<Value> {
    Json(
        json!({"status": "ok", "version": env!("CARGO_PKG_VERSION"), "store": st.store.dialect.name(), "workers": st.slots}),
    )
}
