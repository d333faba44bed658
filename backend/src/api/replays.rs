//! Replays: list (metadata only), get the recording (the stored zstd bytes as they are
//! when the client takes zstd, else decoded for the compression layer), download.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params};
use super::{AppState, Page};
use crate::store::replays::{Replay, ReplayFilter, REPLAY_KINDS};
use axum::extract::State;
use axum::http::{header, HeaderMap};
use axum::response::{IntoResponse, Response};
use axum::Json;

/// List replays: `?run=&evaluation=&kind=&scenario=&seed=&limit=&offset=`.
#[utoipa::path(get, path = "/api/v1/replays", tag = "replays",
    params(("run" = Option<i64>, Query), ("evaluation" = Option<i64>, Query), ("battle" = Option<i64>, Query), ("kind" = Option<String>, Query),
           ("scenario" = Option<String>, Query), ("seed" = Option<i64>, Query), ("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = Page<Replay>), (status = "4XX", body = ErrorBody)))]
pub async fn list_replays(State(st): State<AppState>, p: Params) -> ApiResult<Json<Page<Replay>>> {
    p.only(&[
        "run",
        "evaluation",
        "battle",
        "kind",
        "scenario",
        "seed",
        "limit",
        "offset",
    ])?;
    let (limit, offset) = p.page()?;
    let kind = match p.str("kind") {
        Some(_) => Some(p.choice("kind", REPLAY_KINDS, "train")?.to_string()),
        None => None,
    };
    let f = ReplayFilter {
        run: p.opt_int("run", 1, i64::MAX)?,
        evaluation: p.opt_int("evaluation", 1, i64::MAX)?,
        battle: p.opt_int("battle", 1, i64::MAX)?,
        kind,
        scenario: p.str("scenario").map(str::to_string),
        seed: seed_param(&p)?,
        limit,
        offset,
    };
    let (items, total) = st.store.replays(&f).await?;
    Ok(Json(Page {
        items,
        total,
        limit,
        offset,
    }))
}

/// `?seed=`: an episode's u64 seed, matched as stored (its i64 bit pattern).
fn seed_param(p: &Params) -> ApiResult<Option<i64>> {
    p.str("seed")
        .map(|v| {
            v.parse::<u64>().map(|s| s as i64).map_err(|_| {
                ApiError::unprocessable(
                    "invalid_type",
                    "seed",
                    format!("`seed={v}`: an unsigned 64-bit integer"),
                )
            })
        })
        .transpose()
}

async fn blob(st: &AppState, id: i64) -> ApiResult<Vec<u8>> {
    st.store
        .replay_blob(id)
        .await?
        .ok_or_else(|| ApiError::not_found("replay", id))
}

fn decode(data: &[u8]) -> ApiResult<Vec<u8>> {
    zstd::stream::decode_all(data).map_err(ApiError::internal)
}

/// The recording (the frame schema of the live WebSocket): `Content-Encoding: zstd`
/// when the client accepts it.
#[utoipa::path(get, path = "/api/v1/replays/{id}", tag = "replays", params(("id" = i64, Path)),
    responses((status = 200, body = Object, description = "a Recording"), (status = "4XX", body = ErrorBody)))]
pub async fn get_replay(
    State(st): State<AppState>,
    Id(id): Id,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let data = blob(&st, id).await?;
    let zstd = headers
        .get(header::ACCEPT_ENCODING)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.split(',')
                .any(|e| e.split(';').next().unwrap_or("").trim() == "zstd")
        });
    if zstd {
        return Ok((
            [
                (header::CONTENT_TYPE, "application/json"),
                (header::CONTENT_ENCODING, "zstd"),
                (header::VARY, "accept-encoding"),
            ],
            data,
        )
            .into_response());
    }
    Ok(([(header::CONTENT_TYPE, "application/json")], decode(&data)?).into_response())
}

/// Download a replay: `?format=json|zst`.
#[utoipa::path(get, path = "/api/v1/replays/{id}/download", tag = "replays",
    params(("id" = i64, Path), ("format" = Option<String>, Query)),
    responses((status = 200, body = Object), (status = "4XX", body = ErrorBody)))]
pub async fn download_replay(
    State(st): State<AppState>,
    Id(id): Id,
    p: Params,
) -> ApiResult<Response> {
    p.only(&["format"])?;
    let format = p.choice("format", &["json", "zst"], "json")?;
    let data = blob(&st, id).await?;
    let (body, name, mime) = match format {
        "zst" => (data, format!("replay-{id}.json.zst"), "application/zstd"),
        _ => (
            decode(&data)?,
            format!("replay-{id}.json"),
            "application/json",
        ),
    };
    Ok((
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        body,
    )
        .into_response())
}
