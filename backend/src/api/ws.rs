//! The WebSockets. `/ws/runs/{id}`: the run object at every status change and its
//! curve points as they are committed (read from the store by a cursor, woken by local
//! commits and a 1 s poll). `/ws/runs/{id}/live`: the battle frames of the episode in
//! progress, paced at sim rate times `speed` (0: as fast as the socket takes them),
//! with the deciding agents' Q-values and attention when blue is a learned policy;
//! the frame schema is the recording's. Nothing is queued per client: a slow client
//! holds one episode, blocks in its own send, and is closed after 10 s.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{parse_id, Params};
use super::runs::get_run_or_404;
use super::AppState;
use crate::live::EpisodeFrames;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::Response;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use tokio::sync::mpsc;

const SEND_TIMEOUT: Duration = Duration::from_secs(10);

fn now_ms() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis())
}

/// Refuses a browser page of another origin (a WebSocket is not covered by CORS).
fn check_origin(st: &AppState, headers: &HeaderMap) -> ApiResult<()> {
    let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) else {
        return Ok(());
    };
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let own = [format!("http://{host}"), format!("https://{host}")];
    if own.iter().any(|o| o == origin) || st.security.cors_origins.iter().any(|o| o == origin) {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::FORBIDDEN,
            "bad_origin",
            format!("origin `{origin}` may not open this socket"),
        ))
    }
}

/// A client slot, given back when the socket ends.
struct Slot(Arc<std::sync::atomic::AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

fn take_slot(st: &AppState) -> ApiResult<Slot> {
    let n = st.ws_clients.fetch_add(1, Ordering::SeqCst);
    let slot = Slot(st.ws_clients.clone());
    if n >= st.max_ws {
        return Err(ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "too_many_clients",
            format!("over {} WebSocket clients", st.max_ws),
        ));
    }
    Ok(slot)
}

/// The upgrade, checked after the id and origin (so an unknown id is a 404 either
/// way); a plain GET is told to upgrade.
fn upgrade(ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>) -> ApiResult<WebSocketUpgrade> {
    let ws = ws.map_err(|e| {
        ApiError::new(
            StatusCode::UPGRADE_REQUIRED,
            "upgrade_required",
            format!("a WebSocket route: {e}"),
        )
    })?;
    Ok(ws
        .max_message_size(4096)
        .write_buffer_size(64 << 10)
        .max_write_buffer_size(256 << 10))
}

async fn send(
    sink: &mut futures_util::stream::SplitSink<WebSocket, Message>,
    text: impl Into<Utf8Bytes>,
) -> bool {
    matches!(
        tokio::time::timeout(SEND_TIMEOUT, sink.send(Message::Text(text.into()))).await,
        Ok(Ok(()))
    )
}

async fn close(
    sink: &mut futures_util::stream::SplitSink<WebSocket, Message>,
    code: u16,
    reason: &'static str,
) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    let _ = tokio::time::timeout(
        Duration::from_secs(1),
        sink.send(Message::Close(Some(frame))),
    )
    .await;
}

/// What a client said.
enum Control {
    Speed(f64),
    Latest,
    Bad(String),
    Closed,
}

/// The client's messages, read by a task of their own until it closes; the task ends
/// with the socket (it holds the read half, which would keep the connection open).
struct Reader {
    rx: mpsc::Receiver<Control>,
    task: tokio::task::JoinHandle<()>,
}

impl Reader {
    async fn recv(&mut self) -> Option<Control> {
        self.rx.recv().await
    }

    fn try_recv(&mut self) -> Result<Control, mpsc::error::TryRecvError> {
        self.rx.try_recv()
    }
}

impl Drop for Reader {
    fn drop(&mut self) {
        self.task.abort();
    }
}

fn reader(mut stream: futures_util::stream::SplitStream<WebSocket>) -> Reader {
    let (tx, rx) = mpsc::channel(8);
    let task = tokio::spawn(async move {
        while let Some(msg) = stream.next().await {
            let c = match msg {
                Ok(Message::Text(t)) => parse_control(&t),
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => continue,
            };
            if tx.send(c).await.is_err() {
                return;
            }
        }
        let _ = tx.send(Control::Closed).await;
    });
    Reader { rx, task }
}

fn check_speed(v: f64) -> Result<f64, String> {
    if v == 0.0 || (0.25..=64.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("speed {v}: 0 (unpaced) or 0.25..=64"))
    }
}

fn parse_control(text: &str) -> Control {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return Control::Bad("not JSON".into());
    };
    match v["type"].as_str() {
        Some("speed") => match v["value"]
            .as_f64()
            .ok_or("speed needs a number `value`".to_string())
            .and_then(check_speed)
        {
            Ok(s) => Control::Speed(s),
            Err(e) => Control::Bad(e),
        },
        Some("latest") => Control::Latest,
        _ => Control::Bad(
            "unknown message: {\"type\":\"speed\",\"value\":x} or {\"type\":\"latest\"}".into(),
        ),
    }
}

fn error_msg(message: &str) -> String {
    json!({"type": "error", "error": {"code": "bad_message", "message": message, "field": null}})
        .to_string()
}

fn metrics_rows(rows: &[swarm_learn::trainer::EpisodeMetrics]) -> Value {
    Value::Array(
        rows.iter()
            .map(|m| json!({"episode": m.episode, "return": m.ret, "outcome": m.outcome, "epsilon": m.epsilon,
                            "loss": m.loss, "decisions": m.decisions, "seconds": m.seconds}))
            .collect(),
    )
}

fn terminal(status: &str) -> bool {
    matches!(status, "finished" | "failed" | "stopped")
}

/// A run's status and curve points as they happen: `run`, `episodes`, `evals`, `closed`.
#[utoipa::path(get, path = "/ws/runs/{id}", tag = "websockets", params(("id" = i64, Path), ("since" = Option<i64>, Query)),
    responses((status = 101, description = "WebSocket of run and curve messages"), (status = "4XX", body = ErrorBody)))]
pub async fn run_ws(
    State(st): State<AppState>,
    Path(id): Path<String>,
    p: Params,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let id = parse_id(&id)?;
    check_origin(&st, &headers)?;
    p.only(&["since"])?;
    let since = p.int("since", -1, i64::MAX, -1)?;
    get_run_or_404(&st, id).await?;
    let slot = take_slot(&st)?;
    Ok(upgrade(ws)?.on_upgrade(move |socket| async move {
        let _slot = slot;
        run_socket(st, id, since, socket).await;
    }))
}

async fn run_socket(st: AppState, id: i64, since: i64, socket: WebSocket) {
    let (mut sink, stream) = socket.split();
    let mut control = reader(stream);
    let mut events = st.events.subscribe();
    let (mut cursor, mut eval_cursor) = (since, since);
    let mut status = String::new();
    let mut shown_done = -1;
    loop {
        if st.shutdown.is_cancelled() {
            let _ = send(
                &mut sink,
                json!({"type": "closed", "reason": "shutdown"}).to_string(),
            )
            .await;
            close(&mut sink, 1001, "shutdown").await;
            return;
        }
        let Ok(run) = st.store.run(id).await else {
            return;
        };
        let Some(run) = run else {
            let _ = send(
                &mut sink,
                json!({"type": "closed", "reason": "deleted"}).to_string(),
            )
            .await;
            close(&mut sink, 1000, "deleted").await;
            return;
        };
        // The run again at every status change and whenever its counters moved, so
        // a client needs no polling for episodes_done, win_rate or train_seconds.
        if run.status != status || run.episodes_done != shown_done {
            status = run.status.clone();
            shown_done = run.episodes_done;
            if !send(&mut sink, json!({"type": "run", "run": run}).to_string()).await {
                return;
            }
        }
        let Ok(rows) = st.store.metrics(id, cursor + 1, i64::MAX, 500).await else {
            return;
        };
        if let Some(last) = rows.last() {
            cursor = last.episode as i64;
            if !send(
                &mut sink,
                json!({"type": "episodes", "rows": metrics_rows(&rows)}).to_string(),
            )
            .await
            {
                return;
            }
            if rows.len() == 500 {
                continue;
            }
        }
        let Ok(evals) = st.store.evals(id, eval_cursor).await else {
            return;
        };
        if let Some(last) = evals.last() {
            eval_cursor = last.episode;
            if !send(
                &mut sink,
                json!({"type": "evals", "rows": evals}).to_string(),
            )
            .await
            {
                return;
            }
        }
        // Everything up to the final status is sent: a finished run's last rows come
        // before `closed`.
        if terminal(&status) && rows.is_empty() {
            let _ = send(
                &mut sink,
                json!({"type": "closed", "reason": status}).to_string(),
            )
            .await;
            close(&mut sink, 1000, "done").await;
            return;
        }
        if !rows.is_empty() {
            continue;
        }
        tokio::select! {
            r = events.recv() => {
                if let Err(tokio::sync::broadcast::error::RecvError::Closed) = r { return; }
            }
            c = control.recv() => {
                match c {
                    None | Some(Control::Closed) => return,
                    Some(Control::Bad(m)) => { let _ = send(&mut sink, error_msg(&m)).await; }
                    Some(_) => {}
                }
            }
            _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            _ = st.shutdown.cancelled() => {}
        }
    }
}

/// A run's live battle: `hello`, then per episode `episode`, `frame`s and
/// `episode_end`; `idle` while nothing is played; `closed` at the end.
#[utoipa::path(get, path = "/ws/runs/{id}/live", tag = "websockets", params(("id" = i64, Path), ("speed" = Option<f64>, Query)),
    responses((status = 101, description = "WebSocket of battle frames"), (status = "4XX", body = ErrorBody)))]
pub async fn live_ws(
    State(st): State<AppState>,
    Path(id): Path<String>,
    p: Params,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let id = parse_id(&id)?;
    check_origin(&st, &headers)?;
    let speed = speed_param(&p)?;
    let work = st
        .store
        .run_work(id)
        .await?
        .ok_or_else(|| ApiError::not_found("run", id))?;
    live(st, ("run", id), &work.spec, speed, ws)
}

/// Upgrades to a live socket of `source`, whose game is `spec`'s.
fn live(
    st: AppState,
    source: (&'static str, i64),
    spec: &swarm_learn::RunSpec,
    speed: f64,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let slot = take_slot(&st)?;
    let text = hello(source.0, source.1, spec, speed);
    let dt = f64::from(spec.game.world.dt);
    Ok(upgrade(ws)?.on_upgrade(move |socket| async move {
        let _slot = slot;
        live_socket(st, source, text, dt, speed, socket).await;
    }))
}

/// `?speed=`: 0 (unpaced) or 0.25..=64 times sim rate, default 1.
fn speed_param(p: &Params) -> ApiResult<f64> {
    p.only(&["speed"])?;
    match p.str("speed") {
        None => Ok(1.0),
        Some(v) => v
            .parse::<f64>()
            .map_err(|_| ApiError::unprocessable("invalid_type", "speed", "a number"))
            .and_then(|s| check_speed(s).map_err(|m| ApiError::out_of_range("speed", m))),
    }
}

fn hello(kind: &str, id: i64, spec: &swarm_learn::RunSpec, speed: f64) -> String {
    json!({
        "type": "hello", "source": {"kind": kind, "id": id}, "scenario": spec.scenario, "n": spec.n,
        "dt": spec.game.world.dt, "actions": swarm_sim::MacroAction::ALL.iter().map(|a| a.name()).collect::<Vec<_>>(),
        "config": spec.game, "map": spec.map, "speed": speed,
    })
    .to_string()
}

/// A battle's live frames, as `/ws/runs/{id}/live`.
#[utoipa::path(get, path = "/ws/battles/{id}/live", tag = "websockets", params(("id" = i64, Path), ("speed" = Option<f64>, Query)),
    responses((status = 101, description = "WebSocket of battle frames"), (status = "4XX", body = ErrorBody)))]
pub async fn battle_live_ws(
    State(st): State<AppState>,
    Path(id): Path<String>,
    p: Params,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let id = parse_id(&id)?;
    check_origin(&st, &headers)?;
    let speed = speed_param(&p)?;
    let b = st
        .store
        .battle(id)
        .await?
        .ok_or_else(|| ApiError::not_found("battle", id))?;
    let spec = match b.run_id {
        Some(run) => {
            st.store
                .run_work(run)
                .await?
                .ok_or_else(|| ApiError::not_found("run", run))?
                .spec
        }
        None => {
            let scenario = b.scenario.clone();
            tokio::task::spawn_blocking(move || {
                swarm_learn::RunSpec::new("ours", &scenario, "paper", 0, &[])
            })
            .await
            .map_err(ApiError::internal)?
            .map_err(ApiError::internal)?
        }
    };
    live(st, ("battle", id), &spec, speed, ws)
}

/// The status of a live source: a run's or a battle's ("deleted" when gone).
async fn source_status(st: &AppState, kind: &'static str, id: i64) -> Option<String> {
    let status = if kind == "battle" {
        st.store.battle(id).await.ok()?.map(|b| b.status)
    } else {
        st.store.run(id).await.ok()?.map(|r| r.status)
    };
    Some(status.unwrap_or_else(|| "deleted".into()))
}

async fn live_socket(
    st: AppState,
    (kind, id): (&'static str, i64),
    hello: String,
    dt: f64,
    mut speed: f64,
    socket: WebSocket,
) {
    let (mut sink, stream) = socket.split();
    let mut control = reader(stream);
    let viewer = st.hub.watch(kind, id);
    let mut latest = viewer.source().latest.subscribe();
    if !send(&mut sink, hello).await {
        return;
    }
    let mut last_shown: Option<u64> = None;
    let mut idle_sent = false;
    loop {
        let ep: Option<Arc<EpisodeFrames>> = latest.borrow_and_update().clone();
        let fresh = ep
            .as_ref()
            .filter(|e| last_shown.is_none_or(|l| e.episode > l))
            .cloned();
        let Some(ep) = fresh else {
            // Nothing new: say why, and close when the run will play no more.
            let Some(status) = source_status(&st, kind, id).await else {
                return;
            };
            if terminal(&status) || status == "deleted" || st.shutdown.is_cancelled() {
                let reason = if st.shutdown.is_cancelled() {
                    "shutdown"
                } else {
                    status.as_str()
                };
                let _ = send(
                    &mut sink,
                    json!({"type": "closed", "reason": reason}).to_string(),
                )
                .await;
                close(
                    &mut sink,
                    if reason == "shutdown" { 1001 } else { 1000 },
                    "done",
                )
                .await;
                return;
            }
            if !idle_sent {
                idle_sent = true;
                if !send(
                    &mut sink,
                    json!({"type": "idle", "status": status}).to_string(),
                )
                .await
                {
                    return;
                }
            }
            tokio::select! {
                _ = latest.changed() => {}
                c = control.recv() => match c {
                    None | Some(Control::Closed) => return,
                    Some(Control::Speed(s)) => speed = s,
                    Some(Control::Bad(m)) => { let _ = send(&mut sink, error_msg(&m)).await; }
                    Some(Control::Latest) => {}
                },
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                _ = st.shutdown.cancelled() => {}
            }
            continue;
        };
        idle_sent = false;
        let skipped = last_shown.map_or(0, |l| ep.episode.saturating_sub(l + 1));
        let mut header: Value = serde_json::from_str(ep.header.as_str()).unwrap_or_default();
        header["skipped"] = json!(skipped);
        if !send(&mut sink, header.to_string()).await {
            return;
        }
        last_shown = Some(ep.episode);
        let mut next = tokio::time::Instant::now();
        let mut jump = false;
        for i in 0..ep.frames.len() {
            if speed > 0.0 {
                next += Duration::from_secs_f64(dt / speed);
                loop {
                    tokio::select! {
                        _ = tokio::time::sleep_until(next) => break,
                        c = control.recv() => match c {
                            None | Some(Control::Closed) => return,
                            Some(Control::Speed(s)) => {
                                speed = s;
                                next = tokio::time::Instant::now();
                                if s > 0.0 { next += Duration::from_secs_f64(dt / s); }
                            }
                            Some(Control::Latest) => { jump = true; break; }
                            Some(Control::Bad(m)) => { let _ = send(&mut sink, error_msg(&m)).await; }
                        },
                        _ = st.shutdown.cancelled() => return,
                    }
                }
            } else {
                while let Ok(c) = control.try_recv() {
                    match c {
                        Control::Closed => return,
                        Control::Speed(s) => speed = s,
                        Control::Latest => jump = true,
                        Control::Bad(m) => {
                            let _ = send(&mut sink, error_msg(&m)).await;
                        }
                    }
                }
            }
            if jump {
                break;
            }
            if !send(&mut sink, ep.frame(i, now_ms())).await {
                // Too slow (or gone): 1008 and done.
                close(&mut sink, 1008, "too slow").await;
                return;
            }
        }
        if !jump && !send(&mut sink, ep.end.clone()).await {
            return;
        }
    }
}
