//! A run's curves: per-episode metrics downsampled for plotting (LTTB per series, or
//! buckets aligned across runs), the raw CSV byte for byte as `swarm train` writes
//! it, and the periodic evaluations.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{Id, Params};
use super::runs::get_run_or_404;
use super::AppState;
use crate::downsample::{buckets, lttb};
use crate::store::runs::EvalRow;
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::{json, Map, Value};
use swarm_learn::trainer::{EpisodeMetrics, EVALS_HEADER, METRICS_HEADER};

pub const SERIES: &[&str] = &["return", "loss", "epsilon", "decisions", "seconds", "win"];

fn value(m: &EpisodeMetrics, series: &str) -> Option<f64> {
    match series {
        "return" => Some(f64::from(m.ret)),
        "loss" => m.loss.map(f64::from),
        "epsilon" => Some(f64::from(m.epsilon)),
        "decisions" => Some(m.decisions as f64),
        "seconds" => Some(m.seconds),
        "win" => Some(f64::from(u8::from(m.outcome == "win"))),
        _ => None,
    }
}

/// The learning curve: `?series=return,loss&points=1000&downsample=lttb|bucket|none&from=&to=`.
/// LTTB answers `{"series":{"return":{"episode":[...],"value":[...]}}}`; bucket answers
/// `{"bucket":W,"episode":[...],"series":{"return":{"mean","min","max"}}}`.
#[utoipa::path(get, path = "/api/v1/runs/{id}/metrics", tag = "metrics",
    params(("id" = i64, Path), ("series" = Option<String>, Query), ("points" = Option<i64>, Query), ("bucket" = Option<i64>, Query),
           ("downsample" = Option<String>, Query), ("from" = Option<i64>, Query), ("to" = Option<i64>, Query)),
    responses((status = 200, body = Object), (status = "4XX", body = ErrorBody)))]
pub async fn run_metrics(
    State(st): State<AppState>,
    Id(id): Id,
    p: Params,
) -> ApiResult<Json<Value>> {
    p.only(&["series", "points", "bucket", "downsample", "from", "to"])?;
    // `bucket=W` fixes the width, so that runs of different lengths line up.
    let fixed_width = p.opt_int("bucket", 1, 1_000_000)?;
    let points = p.int("points", 2, 10_000, 1000)? as usize;
    let mode = p.choice("downsample", &["lttb", "bucket", "none"], "lttb")?;
    let from = p.int("from", 0, i64::MAX, 0)?;
    let to = p.int("to", 0, i64::MAX, i64::MAX)?;
    let series: Vec<&str> = match p.str("series") {
        None => vec!["return", "loss", "epsilon", "win"],
        Some(s) => s
            .split(',')
            .map(|one| {
                SERIES.iter().find(|k| **k == one).copied().ok_or_else(|| {
                    ApiError::unknown_value(
                        "series",
                        format!("unknown series `{one}`: one of {}", SERIES.join(", ")),
                    )
                })
            })
            .collect::<ApiResult<_>>()?,
    };
    let run = get_run_or_404(&st, id).await?;
    let rows = st.store.metrics(id, from, to, i64::MAX).await?;
    let mut out = Map::new();
    out.insert("run_id".into(), json!(id));
    out.insert("episodes_done".into(), json!(run.episodes_done));
    out.insert("downsample".into(), json!(mode));
    let mut by_series = Map::new();
    match mode {
        "bucket" => {
            let last = rows
                .last()
                .map_or(0, |m| m.episode + 1)
                .max(run.episodes as u64);
            let width =
                fixed_width.map_or_else(|| last.div_ceil(points as u64).max(1), |w| w as u64);
            out.insert("bucket".into(), json!(width));
            let mut episodes_out = None;
            for s in &series {
                let (e, y): (Vec<u64>, Vec<f64>) = rows
                    .iter()
                    .filter_map(|m| Some((m.episode, value(m, s)?)))
                    .unzip();
                let b = buckets(&e, &y, width);
                if *s == "return" || episodes_out.is_none() {
                    episodes_out = Some(b.episode.clone());
                }
                by_series.insert(
                    s.to_string(),
                    json!({"episode": b.episode, "mean": b.mean, "min": b.min, "max": b.max}),
                );
            }
            out.insert("episode".into(), json!(episodes_out.unwrap_or_default()));
        }
        _ => {
            for s in &series {
                let (e, y): (Vec<f64>, Vec<f64>) = rows
                    .iter()
                    .filter_map(|m| Some((m.episode as f64, value(m, s)?)))
                    .unzip();
                let keep = if mode == "none" {
                    (0..e.len()).collect()
                } else {
                    lttb(&e, &y, points)
                };
                let episode: Vec<u64> = keep.iter().map(|&i| e[i] as u64).collect();
                let values: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
                by_series.insert(s.to_string(), json!({"episode": episode, "value": values}));
            }
        }
    }
    out.insert("series".into(), Value::Object(by_series));
    Ok(Json(Value::Object(out)))
}

/// The per-episode metrics as `metrics.csv`.
#[utoipa::path(get, path = "/api/v1/runs/{id}/metrics.csv", tag = "metrics", params(("id" = i64, Path)),
    responses((status = 200, content_type = "text/csv", body = String), (status = "4XX", body = ErrorBody)))]
pub async fn run_metrics_csv(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    get_run_or_404(&st, id).await?;
    let rows = st.store.metrics(id, 0, i64::MAX, i64::MAX).await?;
    let mut text = format!("{METRICS_HEADER}\n");
    for m in &rows {
        text.push_str(&m.csv_row());
    }
    Ok(csv(text, &format!("run-{id}-metrics.csv")))
}

pub fn csv(text: String, name: &str) -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("inline; filename=\"{name}\""),
            ),
        ],
        text,
    )
        .into_response()
}

/// The periodic evaluations on the validation layouts.
#[utoipa::path(get, path = "/api/v1/runs/{id}/evals", tag = "metrics", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<EvalRow>), (status = "4XX", body = ErrorBody)))]
pub async fn run_evals(State(st): State<AppState>, Id(id): Id) -> ApiResult<Json<Vec<EvalRow>>> {
    get_run_or_404(&st, id).await?;
    Ok(Json(st.store.evals(id, -1).await?))
}

/// The periodic evaluations as `evals.csv`.
#[utoipa::path(get, path = "/api/v1/runs/{id}/evals.csv", tag = "metrics", params(("id" = i64, Path)),
    responses((status = 200, content_type = "text/csv", body = String), (status = "4XX", body = ErrorBody)))]
pub async fn run_evals_csv(State(st): State<AppState>, Id(id): Id) -> ApiResult<Response> {
    get_run_or_404(&st, id).await?;
    let mut text = format!("{EVALS_HEADER}\n");
    for e in st.store.evals(id, -1).await? {
        text.push_str(&format!(
            "{},{},{},{},{}\n",
            e.episode, e.win_rate, e.return_mean, e.draw_rate, e.loss_rate
        ));
    }
    Ok(csv(text, &format!("run-{id}-evals.csv")))
}
