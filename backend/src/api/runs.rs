//! Runs: create (a job in the queue), list with filters, get, stop, resume, delete,
//! and the run's resolved config and checkpoints.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params, ValidJson};
use super::{created, AppState, Page};
use crate::store::runs::{Budget, CheckpointRow, Run, RunFilter, RUN_STATUSES, SORT_KEYS};
use axum::extract::{RawQuery, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use swarm_learn::config::Budget as TrainBudget;
use swarm_learn::RunSpec;
use utoipa::ToSchema;

/// The largest seed: exact in a JavaScript number.
pub const MAX_SEED: u64 = (1 << 53) - 1;
pub const MAX_EPISODES: u64 = 10_000_000;
pub const MAX_OVERRIDES: usize = 64;
pub const MAX_OVERRIDE_LEN: usize = 256;
/// The game profiles a client may name (no paths reach the file system).
pub const PROFILES: &[(&str, &str)] = &[
    ("paper", "the paper's game: its numbers where it gives them"),
    (
        "seed",
        "the first calibration of the game, before the paper's values",
    ),
];

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewRunBody {
    /// A preset of `GET /presets`.
    pub method: String,
    /// v1..v100 (v4, v8, v12 are the paper's).
    pub scenario: String,
    /// Training episodes, 1..=10,000,000 (default: the budget's `train.episodes`).
    pub episodes: Option<u64>,
    /// 0..=2^53-1.
    pub seed: u64,
    /// paper (default) or seed.
    pub profile: Option<String>,
    /// `key=value` overrides of the game or learning config, at most 64 (they win
    /// over the budget).
    pub overrides: Option<Vec<String>>,
    /// The training schedule's name (`paper`, the default, or `long`: `GET /budgets`),
    /// or an object with it and limits that stop the run: `{"name", "seconds",
    /// "env_steps"}`.
    #[schema(schema_with = budget_input_schema)]
    pub budget: Option<Budget>,
    /// Save every k-th training episode as a replay (0: none; default 10).
    pub replay_every: Option<u64>,
    /// -100..=100, higher first.
    pub priority: Option<i64>,
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ResumeBody {
    /// The new total of episodes (at least those done).
    pub episodes: Option<u64>,
    /// Overrides of the keys a resume may change (train.lr, train.episodes, ...).
    pub overrides: Option<Vec<String>>,
}

/// A budget in a request: a budget's name, or the [`Budget`] object.
pub fn budget_input_schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
    use utoipa::openapi::schema::{OneOfBuilder, Ref, Schema};
    let schema: Schema = OneOfBuilder::new()
        .description(Some(
            "A training schedule's name (`GET /budgets`; default `paper`), or the Budget \
             object with it and limits",
        ))
        .item(crate::store::runs::budget_name_schema())
        .item(Ref::from_schema_name("Budget"))
        .build()
        .into();
    utoipa::openapi::RefOr::T(schema)
}

/// Checks a method name against the presets.
pub fn check_method(field: &str, m: &str) -> ApiResult<()> {
    if swarm_learn::config::PRESETS.iter().any(|(n, _)| *n == m) {
        Ok(())
    } else {
        let names: Vec<&str> = swarm_learn::config::PRESETS
            .iter()
            .map(|(n, _)| *n)
            .collect();
        Err(ApiError::unknown_value(
            field,
            format!("unknown method `{m}`: one of {}", names.join(", ")),
        ))
    }
}

/// Checks a scenario name: vN with N in 1..=100.
pub fn check_scenario(field: &str, s: &str) -> ApiResult<()> {
    let digits = s
        .strip_prefix('v')
        .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
    let Some(digits) = digits else {
        return Err(ApiError::unknown_value(
            field,
            format!("unknown scenario `{s}`: v4, v8, v12 or vN"),
        ));
    };
    match digits.parse::<u64>() {
        Ok(0) => Err(ApiError::unknown_value(
            field,
            format!("unknown scenario `{s}`: N is at least 1"),
        )),
        Ok(n) if n <= 100 => Ok(()),
        _ => Err(ApiError::out_of_range(
            field,
            format!("scenario `{s}`: N is 1..=100"),
        )),
    }
}

pub fn check_profile(field: &str, p: &str) -> ApiResult<()> {
    if PROFILES.iter().any(|(n, _)| *n == p) {
        Ok(())
    } else {
        Err(ApiError::unknown_value(
            field,
            format!("unknown profile `{p}`: paper or seed"),
        ))
    }
}

pub fn check_range(field: &str, v: u64, lo: u64, hi: u64) -> ApiResult<()> {
    if v < lo || v > hi {
        Err(ApiError::out_of_range(
            field,
            format!("`{field}` is {v}: allowed {lo}..={hi}"),
        ))
    } else {
        Ok(())
    }
}

pub fn check_overrides(overrides: &[String]) -> ApiResult<()> {
    if overrides.len() > MAX_OVERRIDES {
        return Err(ApiError::out_of_range(
            "overrides",
            format!("{} overrides: at most {MAX_OVERRIDES}", overrides.len()),
        ));
    }
    for (i, o) in overrides.iter().enumerate() {
        if o.len() > MAX_OVERRIDE_LEN || !o.contains('=') {
            return Err(ApiError::unprocessable(
                "invalid_override",
                format!("overrides[{i}]"),
                format!("`{o}`: an override is `key=value`, at most {MAX_OVERRIDE_LEN} characters"),
            ));
        }
    }
    Ok(())
}

/// Resolves a run's spec at `budget`, naming the override the validators refuse;
/// `episodes` (if given) wins over the budget's.
pub async fn resolve_spec(
    method: &str,
    scenario: &str,
    profile: &str,
    budget: TrainBudget,
    seed: u64,
    overrides: &[String],
    episodes: Option<u64>,
) -> ApiResult<RunSpec> {
    let (m, s, p, o) = (
        method.to_string(),
        scenario.to_string(),
        profile.to_string(),
        overrides.to_vec(),
    );
    tokio::task::spawn_blocking(move || {
        let mut all = o.clone();
        all.extend(episodes.map(|e| format!("train.episodes={e}")));
        RunSpec::with_budget(&m, &s, &p, budget, seed, &all).map_err(|e| {
            // Find which override it was: each alone, in order.
            let bad = o.iter().position(|one| {
                RunSpec::with_budget(&m, &s, &p, budget, seed, std::slice::from_ref(one)).is_err()
            });
            match bad {
                Some(i) => ApiError::unprocessable(
                    "invalid_override",
                    format!("overrides[{i}]"),
                    e.to_string(),
                ),
                None => ApiError::unprocessable("invalid_override", "overrides", e.to_string()),
            }
        })
    })
    .await
    .map_err(ApiError::internal)?
}

fn check_budget(b: &Budget) -> ApiResult<()> {
    if let Some(s) = b.seconds {
        check_range("budget.seconds", s, 1, 2_592_000)?;
    }
    if let Some(s) = b.env_steps {
        check_range("budget.env_steps", s, 1, 1_000_000_000_000)?;
    }
    Ok(())
}

/// Start a training run: it is queued and a worker takes it.
#[utoipa::path(post, path = "/api/v1/runs", tag = "runs", request_body = NewRunBody,
    responses((status = 201, body = Run), (status = "4XX", body = ErrorBody)))]
pub async fn create_run(
    State(st): State<AppState>,
    ValidJson(b): ValidJson<NewRunBody>,
) -> ApiResult<Response> {
    check_method("method", &b.method)?;
    check_scenario("scenario", &b.scenario)?;
    if let Some(e) = b.episodes {
        check_range("episodes", e, 1, MAX_EPISODES)?;
    }
    check_range("seed", b.seed, 0, MAX_SEED)?;
    let profile = b.profile.clone().unwrap_or_else(|| "paper".into());
    check_profile("profile", &profile)?;
    let overrides = b.overrides.clone().unwrap_or_default();
    check_overrides(&overrides)?;
    if let Some(budget) = &b.budget {
        check_budget(budget)?;
    }
    let replay_every = b.replay_every.unwrap_or(10);
    check_range("replay_every", replay_every, 0, 100_000)?;
    let priority = b.priority.unwrap_or(0);
    if !(-100..=100).contains(&priority) {
        return Err(ApiError::out_of_range(
            "priority",
            format!("`priority` is {priority}: allowed -100..=100"),
        ));
    }
    let spec = resolve_spec(
        &b.method,
        &b.scenario,
        &profile,
        b.budget.as_ref().and_then(|x| x.name).unwrap_or_default(),
        b.seed,
        &overrides,
        b.episodes,
    )
    .await?;
    let mut tx = st.store.begin().await?;
    let job = crate::submit::RunJob {
        origin: "api",
        batch: None,
        spec: &spec,
        profile: &profile,
        overrides: &overrides,
        final_eval: None,
        budget: b.budget.as_ref(),
        replay_every,
        priority,
    };
    let id = crate::submit::run(&st.store, &mut tx, &job).await?;
    tx.commit().await?;
    st.wake();
    let run = st
        .store
        .run(id)
        .await?
        .ok_or_else(|| ApiError::internal("the new run is gone"))?;
    Ok(created(format!("/api/v1/runs/{id}"), run))
}

/// List runs: `?status=a,b&method=&scenario=&seed=&batch=&origin=&sort=-created_at&limit=&offset=`.
#[utoipa::path(get, path = "/api/v1/runs", tag = "runs",
    params(("status" = Option<String>, Query), ("method" = Option<String>, Query), ("scenario" = Option<String>, Query),
           ("seed" = Option<i64>, Query), ("batch" = Option<i64>, Query), ("origin" = Option<String>, Query),
           ("sort" = Option<String>, Query), ("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = Page<Run>), (status = "4XX", body = ErrorBody)))]
pub async fn list_runs(
    State(st): State<AppState>,
    RawQuery(query): RawQuery,
    p: Params,
) -> ApiResult<Response> {
    let cache_key = format!("runs?{}", query.unwrap_or_default());
    if let Some(body) = st.lists.get(&cache_key) {
        return Ok(json_body(body));
    }
    let version = st.lists.version();
    p.only(&[
        "status", "method", "scenario", "seed", "batch", "origin", "sort", "limit", "offset",
    ])?;
    let (limit, offset) = p.page()?;
    let mut statuses = Vec::new();
    if let Some(s) = p.str("status") {
        for one in s.split(',').filter(|x| !x.is_empty()) {
            if !RUN_STATUSES.contains(&one) {
                return Err(ApiError::unknown_value(
                    "status",
                    format!("unknown status `{one}`: one of {}", RUN_STATUSES.join(", ")),
                ));
            }
            statuses.push(one.to_string());
        }
    }
    let sort = p.str("sort").unwrap_or("-created_at");
    let (desc, key) = match sort.strip_prefix('-') {
        Some(k) => (true, k),
        None => (false, sort),
    };
    let key = SORT_KEYS
        .iter()
        .find(|k| **k == key)
        .copied()
        .ok_or_else(|| {
            ApiError::unknown_value(
                "sort",
                format!(
                    "cannot sort by `{key}`: one of {} (prefix - for descending)",
                    SORT_KEYS.join(", ")
                ),
            )
        })?;
    let filter = RunFilter {
        statuses,
        method: p.str("method").map(str::to_string),
        scenario: p.str("scenario").map(str::to_string),
        seed: p.opt_int("seed", 0, MAX_SEED as i64)?,
        batch: p.opt_int("batch", 1, i64::MAX)?,
        origin: p.str("origin").map(str::to_string),
        sort: (key, desc),
        limit,
        offset,
    };
    let (items, total) = st.store.runs(&filter).await?;
    let page = Page {
        items,
        total,
        limit,
        offset,
    };
    let body = axum::body::Bytes::from(serde_json::to_vec(&page).map_err(ApiError::internal)?);
    st.lists.put(cache_key, version, body.clone());
    Ok(json_body(body))
}

fn json_body(body: axum::body::Bytes) -> Response {
    (
        [(axum::http::header::CONTENT_TYPE, "application/json")],
        body,
    )
        .into_response()
}

pub async fn get_run_or_404(st: &AppState, id: i64) -> ApiResult<Run> {
    st.store
        .run(id)
        .await?
        .ok_or_else(|| ApiError::not_found("run", id))
}

/// A run.
#[utoipa::path(get, path = "/api/v1/runs/{id}", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, body = Run), (status = "4XX", body = ErrorBody)))]
pub async fn get_run(State(st): State<AppState>, Id(id): Id) -> ApiResult<Json<Run>> {
    Ok(Json(get_run_or_404(&st, id).await?))
}

/// Stop a run after its episode in progress, with a checkpoint (202); a queued run
/// stops at once (200).
#[utoipa::path(post, path = "/api/v1/runs/{id}/stop", tag = "runs", params(("id" = i64, Path)),
    responses((status = 202, body = Run), (status = 200, body = Run), (status = "4XX", body = ErrorBody)))]
pub async fn stop_run(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    let run = get_run_or_404(&st, id).await?;
    let (job, state) = st
        .store
        .job_of_run(id)
        .await?
        .ok_or_else(|| ApiError::conflict("the run has no job"))?;
    if !matches!(state.as_str(), "queued" | "leased") {
        return Err(ApiError::conflict(format!(
            "run {id} is {}: only a queued or running run stops",
            run.status
        )));
    }
    let mut tx = st.store.begin().await?;
    let before = st.store.request_stop(&mut tx, job, "stop").await?;
    if before.as_deref() == Some("queued") {
        st.store
            .set_run_status(&mut tx, id, "stopped", Some("user"), None)
            .await?;
    }
    tx.commit().await?;
    st.signal(job, crate::worker::Flag::Stop);
    st.changed(id);
    let run = get_run_or_404(&st, id).await?;
    let code = if before.as_deref() == Some("queued") {
        StatusCode::OK
    } else {
        StatusCode::ACCEPTED
    };
    Ok((code, Json(run)).into_response())
}

/// Resume a stopped, interrupted, failed or finished run (the last with more
/// episodes) from its checkpoint.
#[utoipa::path(post, path = "/api/v1/runs/{id}/resume", tag = "runs", params(("id" = i64, Path)), request_body = ResumeBody,
    responses((status = 202, body = Run), (status = "4XX", body = ErrorBody)))]
pub async fn resume_run(
    State(st): State<AppState>,
    Id(id): Id,
    ValidJson(b): ValidJson<ResumeBody>,
) -> ApiResult<Response> {
    let run = get_run_or_404(&st, id).await?;
    if run.batch_id.is_some() {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "in_batch",
            format!("run {id} is a batch cell: resume its batch"),
        ));
    }
    let (job, state) = st
        .store
        .job_of_run(id)
        .await?
        .ok_or_else(|| ApiError::conflict("the run has no job"))?;
    let overrides = b.overrides.clone().unwrap_or_default();
    check_overrides(&overrides)?;
    if let Some(e) = b.episodes {
        check_range("episodes", e, 1, MAX_EPISODES)?;
    }
    let resumable = matches!(
        run.status.as_str(),
        "stopped" | "interrupted" | "failed" | "finished"
    );
    if !resumable || state == "leased" || state == "queued" {
        return Err(ApiError::conflict(format!(
            "run {id} is {}: only a stopped, interrupted, failed or finished run resumes",
            run.status
        )));
    }
    let work = st
        .store
        .run_work(id)
        .await?
        .ok_or_else(|| ApiError::not_found("run", id))?;
    for (i, o) in overrides.iter().enumerate() {
        crate::train::resume_config(&work.spec, std::slice::from_ref(o), None).map_err(|e| {
            ApiError::unprocessable("not_resumable", format!("overrides[{i}]"), e.to_string())
        })?;
    }
    let (learn, changes) = crate::train::resume_config(&work.spec, &overrides, b.episodes)
        .map_err(|e| ApiError::unprocessable("not_resumable", "overrides", e.to_string()))?;
    if learn.train.episodes < run.episodes_done as u64 {
        return Err(ApiError::unprocessable(
            "not_resumable",
            "episodes",
            format!("the run has done {} episodes already", run.episodes_done),
        ));
    }
    if run.status == "finished" && learn.train.episodes <= run.episodes_done as u64 {
        return Err(ApiError::conflict(format!(
            "run {id} is finished: give more `episodes` to go on"
        )));
    }
    let mut spec = work.spec.clone();
    spec.learn = learn;
    let history: Vec<String> = changes
        .iter()
        .map(|c| format!("# changed on resume at episode {}: {c}", run.episodes_done))
        .collect();
    let mut tx = st.store.begin().await?;
    sqlx::query(st.store.sql("UPDATE runs SET spec = $2, episodes = $3, config_toml = $4, updated_at = {now} WHERE id = $1"))
        .bind(id)
        .bind(serde_json::to_string(&spec).expect("a spec serialises"))
        .bind(spec.learn.train.episodes as i64)
        .bind(crate::train::config_text(&spec, &history))
        .execute(&mut *tx)
        .await?;
    if !st.store.requeue(&mut tx, job).await? {
        return Err(ApiError::conflict(format!("run {id}'s job is busy")));
    }
    st.store
        .set_run_status(&mut tx, id, "queued", None, None)
        .await?;
    tx.commit().await?;
    st.wake();
    st.changed(id);
    Ok((StatusCode::ACCEPTED, Json(get_run_or_404(&st, id).await?)).into_response())
}

/// Delete a run: its job is cancelled without a checkpoint, its rows and files removed.
#[utoipa::path(delete, path = "/api/v1/runs/{id}", tag = "runs", params(("id" = i64, Path)),
    responses((status = 204), (status = "4XX", body = ErrorBody)))]
pub async fn delete_run(State(st): State<AppState>, Id(id): Id) -> ApiResult<StatusCode> {
    let run = get_run_or_404(&st, id).await?;
    if run.batch_id.is_some() {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "in_batch",
            format!("run {id} is a batch cell: delete its batch"),
        ));
    }
    if let Some((job, _)) = st.store.job_of_run(id).await? {
        st.signal(job, crate::worker::Flag::Cancel);
    }
    st.store.delete_run(id).await?;
    st.hub.remove("run", id);
    let _ = tokio::fs::remove_dir_all(crate::jobs::run_dir(&st.data, id)).await;
    st.changed(id);
    Ok(StatusCode::NO_CONTENT)
}

/// The run's resolved configuration, as `swarm train` writes it.
#[utoipa::path(get, path = "/api/v1/runs/{id}/config", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, content_type = "text/plain", body = String), (status = "4XX", body = ErrorBody)))]
pub async fn run_config(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    let text = st
        .store
        .run_config(id)
        .await?
        .ok_or_else(|| ApiError::not_found("run", id))?;
    Ok((
        [(
            axum::http::header::CONTENT_TYPE,
            "text/plain; charset=utf-8",
        )],
        text,
    )
        .into_response())
}

/// The run's checkpoints (no paths).
#[utoipa::path(get, path = "/api/v1/runs/{id}/checkpoints", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<CheckpointRow>), (status = "4XX", body = ErrorBody)))]
pub async fn run_checkpoints(
    State(st): State<AppState>,
    Id(id): Id,
) -> ApiResult<Json<Vec<CheckpointRow>>> {
    get_run_or_404(&st, id).await?;
    Ok(Json(st.store.checkpoints(id).await?))
}
