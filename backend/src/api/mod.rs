//! The HTTP API: JSON REST under `/api/v1` and the WebSockets under `/ws`, assembled
//! with utoipa-axum so that every route is registered together with its OpenAPI
//! entry (the document is served at `/api/v1/openapi.json`), and the layers that
//! every request passes: tracing, compression, the host and token checks, the body
//! limit, the timeout, and the JSON error shape for anything the router says itself.

pub mod assets;
pub mod batches;
pub mod battles;
pub mod cache;
pub mod catalog;
pub mod error;
pub mod evaluations;
pub mod extract;
pub mod metrics;
pub mod replays;
pub mod runs;
pub mod ws;

use crate::live::Hub;
use crate::store::Store;
use crate::worker::{Flag, Pool};
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use error::{ApiError, ErrorBody};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, OnceLock};
use std::time::Duration;
use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;
use utoipa::{OpenApi, ToSchema};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// Who may do what: the bearer token for writes (required off loopback), whether the
/// `Host` header is checked (loopback binds, against DNS rebinding), and the origins
/// allowed to call from a browser.
#[derive(Clone, Debug, Default)]
pub struct Security {
    pub token: Option<String>,
    pub check_host: bool,
    pub cors_origins: Vec<String>,
}

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    pub pool: Option<Arc<Pool>>,
    /// The pool of battle slots.
    pub battles: Option<Arc<Pool>>,
    pub slots: usize,
    pub hub: Arc<Hub>,
    pub events: broadcast::Sender<i64>,
    pub data: Arc<PathBuf>,
    pub security: Arc<Security>,
    pub report_lock: Arc<std::sync::Mutex<()>>,
    pub ws_clients: Arc<AtomicUsize>,
    pub max_ws: usize,
    pub shutdown: CancellationToken,
    pub openapi: Arc<OnceLock<String>>,
    /// Recent list responses, dropped at every run change.
    pub lists: Arc<cache::ListCache>,
}

impl AppState {
    /// Wakes the local pool's claim loop (a job was queued).
    pub fn wake(&self) {
        for p in self.pool.iter().chain(&self.battles) {
            p.wake.notify_one();
        }
    }

    /// Raises a flag on a job this process runs (others learn it from the heartbeat).
    pub fn signal(&self, job: i64, flag: Flag) {
        for p in self.pool.iter().chain(&self.battles) {
            p.signal(job, flag);
        }
    }

    pub fn changed(&self, run: i64) {
        let _ = self.events.send(run);
    }

    /// Keeps the list cache in step with the run events (local commits, jobs' and
    /// the API's); a lagging receiver drops everything too.
    pub fn follow_changes(&self) {
        let (lists, mut rx) = (self.lists.clone(), self.events.subscribe());
        tokio::spawn(async move {
            loop {
                match rx.recv().await {
                    Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => lists.invalidate(),
                    Err(broadcast::error::RecvError::Closed) => return,
                }
            }
        });
    }
}

/// One page of a list.
#[derive(Serialize, ToSchema)]
pub struct Page<T> {
    pub items: Vec<T>,
    pub total: i64,
    pub limit: i64,
    pub offset: i64,
}

/// A 201 with the new resource's `Location`.
pub fn created(location: String, body: impl Serialize) -> Response {
    let mut resp = (StatusCode::CREATED, Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        resp.headers_mut().insert(header::LOCATION, v);
    }
    resp
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "Swarm Arena",
        description = "Runs, batches, metrics, evaluations and replays of Swarm Arena; WebSockets for live curves and battles."
    ),
    components(schemas(ErrorBody))
)]
struct ApiDoc;

/// The OpenAPI 3.1 document of this server.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "catalog", responses((status = 200, body = Object)))]
async fn openapi(State(st): State<AppState>) -> Response {
    let doc = st.openapi.get().cloned().unwrap_or_default();
    ([(header::CONTENT_TYPE, "application/json")], doc).into_response()
}

async fn no_route() -> ApiError {
    ApiError::for_status(StatusCode::NOT_FOUND)
}

/// The routes and their document (no state, no layers): the one place a route is added.
pub fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(runs::create_run, runs::list_runs))
        .routes(routes!(runs::get_run, runs::delete_run))
        .routes(routes!(runs::stop_run))
        .routes(routes!(runs::resume_run))
        .routes(routes!(runs::run_config))
        .routes(routes!(runs::run_checkpoints))
        .routes(routes!(metrics::run_metrics))
        .routes(routes!(metrics::run_metrics_csv))
        .routes(routes!(metrics::run_evals))
        .routes(routes!(metrics::run_evals_csv))
        .routes(routes!(evaluations::create_run_evaluation))
        .routes(routes!(
            evaluations::create_evaluation,
            evaluations::list_evaluations
        ))
        .routes(routes!(evaluations::get_evaluation))
        .routes(routes!(batches::create_batch, batches::list_batches))
        .routes(routes!(batches::get_batch, batches::delete_batch))
        .routes(routes!(batches::stop_batch))
        .routes(routes!(batches::resume_batch))
        .routes(routes!(batches::batch_report))
        .routes(routes!(batches::batch_report_file))
        .routes(routes!(replays::list_replays))
        .routes(routes!(replays::get_replay))
        .routes(routes!(replays::download_replay))
        .routes(routes!(catalog::presets))
        .routes(routes!(catalog::budgets))
        .routes(routes!(catalog::profiles))
        .routes(routes!(catalog::profile))
        .routes(routes!(catalog::scenarios))
        .routes(routes!(catalog::config_keys))
        .routes(routes!(catalog::queue))
        .routes(routes!(catalog::health))
        .routes(routes!(openapi))
        .routes(routes!(battles::create_battle, battles::list_battles))
        .routes(routes!(battles::get_battle))
        .routes(routes!(battles::stop_battle))
        .routes(routes!(ws::run_ws))
        .routes(routes!(ws::live_ws))
        .routes(routes!(ws::battle_live_ws))
}

/// The host names a loopback server answers to.
fn loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']')
            .next()
            .map(|h| format!("[{h}]"))
            .unwrap_or_default()
    } else {
        host.rsplit_once(':').map_or(host, |(h, _)| h).to_string()
    };
    matches!(name.as_str(), "127.0.0.1" | "localhost" | "[::1]")
}

/// Equal in time independent of where they differ.
fn same_token(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The host check (loopback binds), the token check (writes, when a token is set),
/// and the refusal of writes during shutdown.
async fn guard(State(st): State<AppState>, req: Request, next: Next) -> Response {
    let sec = &st.security;
    if sec.check_host {
        let host = req
            .headers()
            .get(header::HOST)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        if !loopback_host(host) {
            return ApiError::new(
                StatusCode::FORBIDDEN,
                "bad_host",
                format!("Host `{host}` is not this loopback server's"),
            )
            .into_response();
        }
    }
    let write = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if write {
        if let Some(token) = &sec.token {
            let given = req
                .headers()
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.strip_prefix("Bearer "))
                .unwrap_or("");
            if !same_token(given.as_bytes(), token.as_bytes()) {
                return ApiError::new(
                    StatusCode::UNAUTHORIZED,
                    "unauthorized",
                    "this server needs `Authorization: Bearer <token>` for writes",
                )
                .into_response();
            }
        }
        if st.shutdown.is_cancelled() {
            return ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "shutting_down",
                "the server is shutting down",
            )
            .into_response();
        }
    }
    let resp = next.run(req).await;
    // A write may have changed any list (a new run, a stop, a delete).
    if write {
        st.lists.invalidate();
    }
    resp
}

/// The whole app: routes, state and layers; and the OpenAPI document as JSON.
pub fn app(st: AppState) -> Router {
    let (router, doc) = routes().split_for_parts();
    let doc = doc
        .to_pretty_json()
        .expect("the OpenAPI document serialises");
    let _ = st.openapi.set(doc);
    let mut router = router
        .fallback(assets::fallback)
        .layer(axum::middleware::from_fn_with_state(st.clone(), guard))
        .layer(DefaultBodyLimit::max(64 << 10))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            Duration::from_secs(30),
        ))
        .layer(axum::middleware::from_fn(error::json_errors))
        .layer(tower::limit::ConcurrencyLimitLayer::new(512));
    if !st.security.cors_origins.is_empty() {
        let origins: Vec<HeaderValue> = st
            .security
            .cors_origins
            .iter()
            .filter_map(|o| HeaderValue::from_str(o).ok())
            .collect();
        router = router.layer(
            tower_http::cors::CorsLayer::new()
                .allow_origin(origins)
                .allow_methods([Method::GET, Method::POST, Method::DELETE])
                .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE]),
        );
    }
    router
        .layer(tower_http::compression::CompressionLayer::new())
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(st)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts() {
        for h in [
            "127.0.0.1",
            "127.0.0.1:8080",
            "localhost:1",
            "[::1]:8080",
            "[::1]",
        ] {
            assert!(loopback_host(h), "{h}");
        }
        for h in [
            "evil.example",
            "evil.example:8080",
            "127.0.0.1.evil.example",
            "",
            "[::2]:1",
        ] {
            assert!(!loopback_host(h), "{h}");
        }
    }

    #[test]
    fn tokens_compare_whole() {
        assert!(same_token(b"abc", b"abc"));
        assert!(!same_token(b"abc", b"abd"));
        assert!(!same_token(b"abc", b"abcd"));
        assert!(!same_token(b"", b"a"));
    }

    /// No route enters the API but through `routes!`, so every route is documented.
    #[test]
    fn every_route_goes_through_the_document() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/api");
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            for banned in [
                concat!(".rou", "te("),
                concat!(".route_", "service("),
                concat!(".nest_", "service("),
            ] {
                assert!(!text.contains(banned), "{} uses {banned}", path.display());
            }
        }
    }
}
