//! `swarm serve` over real HTTP: the binary started on an ephemeral port with a fresh
//! data dir, driven with reqwest and tokio-tungstenite. Runs a run and a batch to the
//! end, kills the server mid-training and checks nothing committed is lost, holds a
//! WebSocket client that never reads, and sends the table of bad requests.

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// Small, fast training runs.
const FAST: &[&str] = &["train.updates_per_episode=1", "train.batch=4"];

struct Server {
    child: Child,
    addr: String,
}

impl Server {
    fn start(data: &Path, extra: &[String]) -> Server {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_swarm"));
        cmd.args(["serve", "--json", "--lease-ttl", "3", "--no-demo", "--data"])
            .arg(data);
        // Defaults the test did not set itself.
        for (flag, value) in [("--addr", "127.0.0.1:0"), ("--workers", "2")] {
            if !extra.iter().any(|a| a == flag) {
                cmd.args([flag, value]);
            }
        }
        cmd.args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let mut child = cmd.spawn().expect("swarm serve starts");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let v: Value =
            serde_json::from_str(&line).unwrap_or_else(|e| panic!("first line `{line}`: {e}"));
        Server {
            child,
            addr: v["listening"].as_str().unwrap().to_string(),
        }
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    fn ws(&self, path: &str) -> String {
        format!("ws://{}{path}", self.addr)
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn kill9(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM, and the exit code.
    fn terminate(&mut self) -> Option<i32> {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(60);
        while Instant::now() < deadline {
            if let Ok(Some(s)) = self.child.try_wait() {
                return s.code();
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        None
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `--db URL` of a fresh PostgreSQL database when `SWARM_TEST_PG` names a server
/// (`postgres://USER@HOST:PORT/DB`), else nothing: the default SQLite store.
async fn test_db(name: &str) -> Vec<String> {
    let Ok(base) = std::env::var("SWARM_TEST_PG") else {
        return Vec::new();
    };
    sqlx::any::install_default_drivers();
    let db = format!("swarm_test_{name}_{}", std::process::id());
    let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&base)
        .await
        .expect("SWARM_TEST_PG connects");
    use sqlx::Executor;
    conn.execute(sqlx::AssertSqlSafe(format!("DROP DATABASE IF EXISTS {db}")))
        .await
        .unwrap();
    conn.execute(sqlx::AssertSqlSafe(format!("CREATE DATABASE {db}")))
        .await
        .unwrap();
    let url = match base.rsplit_once('/') {
        Some((server, _)) => format!("{server}/{db}"),
        None => panic!("SWARM_TEST_PG: postgres://USER@HOST:PORT/DB"),
    };
    vec!["--db".into(), url]
}

fn args(db: &[String], more: &[&'static str]) -> Vec<String> {
    db.iter()
        .cloned()
        .chain(more.iter().map(|s| s.to_string()))
        .collect()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-server-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

async fn post(c: &reqwest::Client, url: &str, body: Value) -> (u16, Value) {
    let r = c.post(url).json(&body).send().await.unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap_or(Value::Null))
}

async fn get(c: &reqwest::Client, url: &str) -> (u16, Value) {
    let r = c.get(url).send().await.unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap_or(Value::Null))
}

/// Polls a run until `done(run)` or the deadline.
async fn wait_run(
    c: &reqwest::Client,
    s: &Server,
    id: i64,
    secs: u64,
    done: impl Fn(&Value) -> bool,
) -> Value {
    wait_for(c, s, &format!("/api/v1/runs/{id}"), secs, done).await
}

/// Polls `path` until `done(object)` or the deadline.
async fn wait_for(
    c: &reqwest::Client,
    s: &Server,
    path: &str,
    secs: u64,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + Duration::from_secs(secs);
    loop {
        let (_, v) = get(c, &s.url(path)).await;
        if done(&v) {
            return v;
        }
        assert!(
            Instant::now() < deadline,
            "{path} did not get there in {secs} s: {v}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// The CSV without its `seconds` column (wall time differs between runs).
fn without_seconds(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string())
        .collect()
}

/// `swarm train` of the same run into a folder: its metrics.csv.
fn cli_metrics(dir: &Path, episodes: u64, sets: &[&str]) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_swarm"));
    cmd.args([
        "train",
        "--method",
        "ours",
        "--scenario",
        "v4",
        "--seed",
        "0",
        "--episodes",
        &episodes.to_string(),
        "--out",
    ])
    .arg(dir);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(dir.join("metrics.csv")).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_streams_its_curve_and_matches_the_cli() {
    const NAME: &str = "run";
    let dir = tmp(NAME);
    let s = Server::start(&dir.join("data"), &test_db(NAME).await);
    let c = reqwest::Client::new();
    // The runs list is cached for a second, but a new run shows at once.
    let (_, empty) = get(&c, &s.url("/api/v1/runs")).await;
    assert_eq!(empty["total"], 0);
    let (code, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 6, "seed": 0, "overrides": FAST}),
    )
    .await;
    assert_eq!(code, 201, "{run}");
    let id = run["id"].as_i64().unwrap();
    let (_, one) = get(&c, &s.url("/api/v1/runs")).await;
    assert_eq!(
        one["total"], 1,
        "the list is not stale after a write: {one}"
    );
    for key in [
        "id",
        "method",
        "scenario",
        "seed",
        "status",
        "episodes",
        "episodes_done",
    ] {
        assert!(run.get(key).is_some(), "the run object has `{key}`: {run}");
    }
    let (mut ws, _) = tokio_tungstenite::connect_async(s.ws(&format!("/ws/runs/{id}")))
        .await
        .unwrap();
    let mut episodes = Vec::new();
    let mut statuses = Vec::new();
    let mut first = None;
    let deadline = Instant::now() + Duration::from_secs(120);
    while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(deadline.into(), ws.next()).await {
        let Message::Text(t) = msg else { continue };
        let v: Value = serde_json::from_str(&t).unwrap();
        first.get_or_insert_with(|| v["type"].as_str().unwrap().to_string());
        match v["type"].as_str().unwrap() {
            "run" => statuses.push(v["run"]["status"].as_str().unwrap().to_string()),
            "episodes" => episodes.extend(
                v["rows"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|r| r["episode"].as_u64().unwrap()),
            ),
            "closed" => {
                assert_eq!(v["reason"], "finished");
                break;
            }
            _ => {}
        }
    }
    assert_eq!(
        first.as_deref(),
        Some("run"),
        "the socket opens with the run"
    );
    assert_eq!(
        episodes,
        (0..6).collect::<Vec<_>>(),
        "every episode once, in order"
    );
    assert_eq!(
        statuses.last().map(String::as_str),
        Some("finished"),
        "{statuses:?}"
    );
    let (_, curve) = get(
        &c,
        &s.url(&format!(
            "/api/v1/runs/{id}/metrics?downsample=none&series=return"
        )),
    )
    .await;
    assert_eq!(
        curve["series"]["return"]["episode"]
            .as_array()
            .unwrap()
            .len(),
        6,
        "{curve}"
    );
    let (_, lttb) = get(
        &c,
        &s.url(&format!(
            "/api/v1/runs/{id}/metrics?points=3&series=return,win"
        )),
    )
    .await;
    assert_eq!(
        lttb["series"]["return"]["episode"],
        json!([0, lttb["series"]["return"]["episode"][1], 5])
    );
    let csv = c
        .get(s.url(&format!("/api/v1/runs/{id}/metrics.csv")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let cli = cli_metrics(&dir.join("cli"), 6, FAST);
    assert_eq!(
        without_seconds(&csv),
        without_seconds(&cli),
        "the server trains exactly as `swarm train`"
    );
    let (_, replays) = get(&c, &s.url(&format!("/api/v1/replays?run={id}"))).await;
    assert_eq!(
        replays["total"], 1,
        "every 10th episode is saved: episode 0 of 6 ({replays})"
    );
    let rid = replays["items"][0]["id"].as_i64().unwrap();
    let (code, rec) = get(&c, &s.url(&format!("/api/v1/replays/{rid}"))).await;
    assert_eq!(code, 200);
    assert_eq!(rec["n"], 4);
    assert_eq!(
        rec["frames"].as_array().unwrap().len() as u64,
        replays["items"][0]["steps"].as_u64().unwrap() + 1
    );
    let zst = c
        .get(s.url(&format!("/api/v1/replays/{rid}/download?format=zst")))
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    assert_eq!(&zst[..4], &[0x28, 0xb5, 0x2f, 0xfd], "a zstd frame");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_batch_of_six_cells_gives_six_jobs_that_all_finish() {
    const NAME: &str = "batch";
    let dir = tmp(NAME);
    let s = Server::start(&dir.join("data"), &test_db(NAME).await);
    let c = reqwest::Client::new();
    let (code, b) = post(
        &c,
        &s.url("/api/v1/batches"),
        json!({"methods": ["ours", "fd_hmarl"], "scenarios": ["v4"], "seeds": 3, "episodes": 2,
               "eval": {"episodes": 2, "batches": 1, "seed": 1000}, "bound_tries": 0, "overrides": FAST}),
    )
    .await;
    assert_eq!(code, 201, "{b}");
    let runs: Vec<i64> = b["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_i64().unwrap())
        .collect();
    assert_eq!(runs.len(), 6);
    let (_, q) = get(&c, &s.url("/api/v1/queue")).await;
    let kinds: Vec<&str> = q["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["kind"].as_str().unwrap())
        .collect();
    assert!(
        kinds.iter().filter(|k| **k == "train").count() + q["items"].as_array().unwrap().len() >= 6,
        "{q}"
    );
    let id = b["id"].as_i64().unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let (_, b) = get(&c, &s.url(&format!("/api/v1/batches/{id}"))).await;
        if b["status"] == "finished" {
            assert_eq!(b["cells_done"], 6);
            break;
        }
        assert!(Instant::now() < deadline, "the batch did not finish: {b}");
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    for r in &runs {
        let (_, run) = get(&c, &s.url(&format!("/api/v1/runs/{r}"))).await;
        assert_eq!(run["status"], "finished", "{run}");
        assert_eq!(run["episodes_done"], 2);
        let (_, evals) = get(&c, &s.url(&format!("/api/v1/evaluations?run={r}"))).await;
        assert_eq!(
            evals["total"], 1,
            "one protocol evaluation per cell: {evals}"
        );
        assert_eq!(evals["items"][0]["purpose"], "protocol");
        assert_eq!(evals["items"][0]["episodes"], 2);
    }
    let (code, report) = get(&c, &s.url(&format!("/api/v1/batches/{id}/report"))).await;
    assert_eq!(code, 200, "{report}");
    let rows = report["rows"].as_array().unwrap();
    for m in ["ours", "fd_hmarl", "random", "chase", "rule"] {
        assert!(
            rows.iter()
                .any(|r| r["method"] == m && r["scenario"] == "v4"),
            "Table II has {m}: {report}"
        );
    }
    // Every method against always chase and the rule of its own game, as in table2.md.
    let own: Vec<(&str, &str, &str)> = report["own_game_differences"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            (
                d["method"].as_str().unwrap(),
                d["yardstick"].as_str().unwrap(),
                d["scenario"].as_str().unwrap(),
            )
        })
        .collect();
    for m in ["ours", "fd_hmarl"] {
        for y in ["chase", "rule"] {
            assert!(own.contains(&(m, y, "v4")), "{m} − {y}: {report}");
        }
    }
    assert!(report["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f == "table2.csv"));
    let csv = c
        .get(s.url(&format!("/api/v1/batches/{id}/report/table2.csv")))
        .send()
        .await
        .unwrap();
    assert_eq!(csv.status(), 200);
    let server_table = csv.text().await.unwrap();
    // The same grid through `swarm experiment`: the same table but for training time.
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args([
            "experiment",
            "--methods",
            "ours,fd_hmarl",
            "--scenarios",
            "v4",
            "--seeds",
            "3",
            "--episodes",
            "2",
            "--eval-episodes",
            "2",
            "--eval-batches",
            "1",
            "--bound-tries",
            "0",
            "--jobs",
            "2",
            "--out",
        ])
        .arg(dir.join("cli"))
        .args(FAST.iter().flat_map(|s| ["--set", s]))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cli_table = std::fs::read_to_string(dir.join("cli/table2.csv")).unwrap();
    let cut = |t: &str| -> Vec<String> {
        let header: Vec<&str> = t.lines().next().unwrap().split(',').collect();
        t.lines()
            .map(|l| {
                l.split(',')
                    .zip(&header)
                    .filter(|(_, h)| !h.starts_with("train_minutes"))
                    .map(|(v, _)| v)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(
        cut(&server_table),
        cut(&cli_table),
        "a batch is `swarm experiment` by the same code"
    );
}

fn rss_kib(pid: u32) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    text.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_mid_training_loses_no_committed_episode_and_resumes_from_the_checkpoint() {
    const NAME: &str = "kill";
    let dir = tmp(NAME);
    let data = dir.join("data");
    let db = test_db(NAME).await;
    let mut s = Server::start(&data, &db);
    let c = reqwest::Client::new();
    let mut sets: Vec<&str> = FAST.to_vec();
    sets.push("train.checkpoint_every=2");
    let (code, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 30, "seed": 0, "overrides": sets}),
    )
    .await;
    assert_eq!(code, 201, "{run}");
    let id = run["id"].as_i64().unwrap();
    wait_run(&c, &s, id, 120, |r| {
        r["episodes_done"].as_i64().unwrap_or(0) >= 7
    })
    .await;
    let before = c
        .get(s.url(&format!("/api/v1/runs/{id}/metrics.csv")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    s.kill9();
    let s = Server::start(&data, &db);
    let run = wait_run(&c, &s, id, 180, |r| r["status"] == "finished").await;
    assert_eq!(run["attempts"], 1, "the lease was taken back once: {run}");
    let after = c
        .get(s.url(&format!("/api/v1/runs/{id}/metrics.csv")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let rows: Vec<&str> = after.lines().skip(1).collect();
    let episodes: Vec<u64> = rows
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        episodes,
        (0..30).collect::<Vec<_>>(),
        "each episode exactly once"
    );
    // Rows after the last checkpoint are played again on resume: the same values but
    // for their wall time.
    let kept = without_seconds(&after);
    for line in without_seconds(&before) {
        assert!(
            kept.contains(&line),
            "a row committed before the kill is kept as it was: {line}"
        );
    }
    let cli = cli_metrics(&dir.join("cli"), 30, &sets);
    assert_eq!(
        without_seconds(&after),
        without_seconds(&cli),
        "resumed exactly from the checkpoint"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_never_reads_does_not_grow_the_server() {
    const NAME: &str = "stuck";
    let dir = tmp(NAME);
    let s = Server::start(&dir.join("data"), &test_db(NAME).await);
    let c = reqwest::Client::new();
    // An unpaced V12 expert battle: a recorded episode (300 frames of 24 robots) every
    // few tens of milliseconds, far more than any client reads.
    let (code, b) = post(
        &c,
        &s.url("/api/v1/battles"),
        json!({"scenario": "v12", "blue": "expert", "seed": 0, "episodes": 100000, "pace": false}),
    )
    .await;
    assert_eq!(code, 201, "{b}");
    let id = b["id"].as_i64().unwrap();
    // The stuck client: a handshake with a small receive buffer, then never a read.
    let stuck = {
        let sock = tokio::net::TcpSocket::new_v4().unwrap();
        sock.set_recv_buffer_size(4096).unwrap();
        let mut stream = sock.connect(s.addr.parse().unwrap()).await.unwrap();
        use tokio::io::AsyncWriteExt;
        let req = format!(
            "GET /ws/battles/{id}/live?speed=0 HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
            s.addr
        );
        stream.write_all(req.as_bytes()).await.unwrap();
        stream
    };
    let (mut normal, _) =
        tokio_tungstenite::connect_async(s.ws(&format!("/ws/battles/{id}/live?speed=0")))
            .await
            .unwrap();
    let pid = s.pid();
    let started = Instant::now();
    let (mut first, mut peak) = (0, 0);
    let mut episodes_seen = 0;
    let mut in_episode: Option<u64> = None;
    let mut last_step: Option<u64> = None;
    let mut sample = Instant::now();
    while started.elapsed() < Duration::from_secs(25) {
        let msg = tokio::time::timeout(Duration::from_secs(10), normal.next())
            .await
            .expect("the normal client keeps receiving");
        let Some(Ok(Message::Text(t))) = msg else {
            panic!("the normal client's socket ended: {msg:?}")
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        match v["type"].as_str().unwrap() {
            "episode" => {
                in_episode = v["episode"].as_u64();
                last_step = None;
            }
            "frame" => {
                assert_eq!(v["episode"].as_u64(), in_episode);
                let step = v["step"].as_u64().unwrap();
                assert_eq!(step, last_step.map_or(0, |l| l + 1), "consecutive steps");
                last_step = Some(step);
            }
            "episode_end" => episodes_seen += 1,
            _ => {}
        }
        if sample.elapsed() > Duration::from_millis(500) {
            sample = Instant::now();
            let rss = rss_kib(pid);
            if started.elapsed() > Duration::from_secs(5) {
                if first == 0 {
                    first = rss;
                }
                peak = peak.max(rss);
            }
        }
    }
    assert!(
        episodes_seen >= 3,
        "whole episodes reach the normal client ({episodes_seen})"
    );
    assert!(
        peak <= first + 16 * 1024,
        "VmRSS grew from {first} KiB to {peak} KiB"
    );
    // The stuck client was closed by the server: its socket reads EOF after the close.
    let mut stuck = stuck;
    let mut buf = vec![0u8; 1 << 16];
    let deadline = Instant::now() + Duration::from_secs(20);
    use tokio::io::AsyncReadExt;
    loop {
        match tokio::time::timeout_at(deadline.into(), stuck.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => break,
            Ok(Ok(_)) => continue,
            Err(_) => panic!("the stuck client was never closed"),
        }
    }
    let _ = normal.close(None).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_budget_is_listed_resolved_and_recorded() {
    const NAME: &str = "budgets";
    let dir = tmp(NAME);
    let s = Server::start(
        &dir.join("data"),
        &args(&test_db(NAME).await, &["--workers", "0"]),
    );
    let c = reqwest::Client::new();
    let (code, budgets) = get(&c, &s.url("/api/v1/budgets")).await;
    assert_eq!(code, 200);
    let names: Vec<&str> = budgets
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["paper", "long"], "{budgets}");
    assert_eq!(budgets[0]["episodes"], 90);
    assert_eq!(budgets[0]["sets"], json!({}), "paper changes no default");
    assert_eq!(budgets[1]["episodes"], 600);
    assert_eq!(budgets[1]["sets"]["train.fixed_layout"], false);
    assert_eq!(
        budgets[1]["sets"]["macro_actions.targeted"], true,
        "game keys too"
    );
    // A run at `long` (no workers: it stays queued) takes the budget's episodes, and
    // its row and config record the budget; an override still wins.
    let (code, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "seed": 0, "budget": "long",
               "overrides": ["train.eval_every=5"]}),
    )
    .await;
    assert_eq!(code, 201, "{run}");
    assert_eq!(run["episodes"], 600);
    assert_eq!(run["budget"], json!({"name": "long"}));
    let config = c
        .get(s.url(&format!("/api/v1/runs/{}/config", run["id"])))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(config.contains("\nbudget = \"long\"\n"), "{config}");
    assert!(config.contains("fixed_layout = false"), "{config}");
    assert!(
        config.contains("targeted = true"),
        "the budget's game key: {config}"
    );
    assert!(config.contains("eval_every = 5"), "{config}");
    // The object form carries limits beside the name; the default is `paper`.
    let (code, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "seed": 1, "episodes": 3,
               "budget": {"name": "long", "seconds": 60}}),
    )
    .await;
    assert_eq!(code, 201, "{run}");
    assert_eq!(run["episodes"], 3, "`episodes` wins over the budget");
    assert_eq!(run["budget"], json!({"name": "long", "seconds": 60}));
    let (_, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "seed": 2}),
    )
    .await;
    assert_eq!(run["episodes"], 90);
    assert_eq!(run["budget"], json!({"name": "paper"}));
    // A batch at `long`: its grid and every cell use it.
    let (code, b) = post(
        &c,
        &s.url("/api/v1/batches"),
        json!({"methods": ["ours"], "scenarios": ["v4"], "seeds": 1, "budget": "long", "bound_tries": 0}),
    )
    .await;
    assert_eq!(code, 201, "{b}");
    assert_eq!(b["grid"]["budget"], "long");
    assert_eq!(b["grid"]["episodes"], 600);
    let (_, cell) = get(&c, &s.url(&format!("/api/v1/runs/{}", b["runs"][0]))).await;
    assert_eq!(cell["budget"], json!({"name": "long"}));
    assert_eq!(cell["episodes"], 600);
}

/// (method, path, content type, body) -> (status, code, field).
type BadRequest = (
    &'static str,
    String,
    Option<&'static str>,
    String,
    u16,
    &'static str,
    Option<&'static str>,
);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_their_4xx_and_code() {
    const NAME: &str = "bad";
    let dir = tmp(NAME);
    let s = Server::start(
        &dir.join("data"),
        &args(&test_db(NAME).await, &["--workers", "0"]),
    );
    let c = reqwest::Client::new();
    // A queued run (no workers take it), then stopped; and a batch cell.
    let (_, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 2, "seed": 0}),
    )
    .await;
    let queued = run["id"].as_i64().unwrap();
    let (_, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 2, "seed": 1}),
    )
    .await;
    let stopped = run["id"].as_i64().unwrap();
    let (code, _) = post(
        &c,
        &s.url(&format!("/api/v1/runs/{stopped}/stop")),
        json!({}),
    )
    .await;
    assert_eq!(code, 200, "a queued run stops at once");
    let (_, b) = post(&c, &s.url("/api/v1/batches"), json!({"methods": ["smarl"], "scenarios": ["v4"], "seeds": 1, "episodes": 1, "bound_tries": 0})).await;
    let cell = b["runs"][0].as_i64().unwrap();
    let valid = json!({"method": "ours", "scenario": "v4", "episodes": 10, "seed": 0});
    let with = |k: &str, v: Value| {
        let mut b = valid.clone();
        b[k] = v;
        b.to_string()
    };
    let without = |k: &str| {
        let mut b = valid.clone();
        b.as_object_mut().unwrap().remove(k);
        b.to_string()
    };
    let batch = |k: &str, v: Value| {
        let mut b = json!({"methods": ["ours"], "scenarios": ["v4"], "seeds": 1, "episodes": 1});
        b[k] = v;
        b.to_string()
    };
    // Every preset of the component table: 9 methods x 3 scenarios x 1000 seeds.
    let (_, presets) = get(&c, &s.url("/api/v1/presets")).await;
    let all: Vec<String> = presets
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(all.len(), 9, "{presets}");
    let j = "application/json";
    // (method, path, content type, body, status, code, field)
    let table: Vec<BadRequest> = vec![
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            "{".into(),
            400,
            "malformed_json",
            None,
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            None,
            valid.to_string(),
            415,
            "unsupported_media_type",
            None,
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("episodes", json!("ten")),
            422,
            "invalid_type",
            Some("episodes"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("episodes", json!(0)),
            422,
            "out_of_range",
            Some("episodes"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("episodes", json!(10_000_001)),
            422,
            "out_of_range",
            Some("episodes"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("seed", json!(-1)),
            422,
            "invalid_type",
            Some("seed"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("seed", json!(9_007_199_254_740_992u64)),
            422,
            "out_of_range",
            Some("seed"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("method", json!("nope")),
            422,
            "unknown_value",
            Some("method"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("scenario", json!("v0")),
            422,
            "unknown_value",
            Some("scenario"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("scenario", json!("v101")),
            422,
            "out_of_range",
            Some("scenario"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            without("method"),
            422,
            "missing_field",
            Some("method"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("epochs", json!(5)),
            422,
            "unknown_field",
            Some("epochs"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("overrides", json!(["combat.rho_a=-5"])),
            422,
            "invalid_override",
            Some("overrides[0]"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("overrides", json!(["train.lr=1e-3", "nosuch.key=1"])),
            422,
            "invalid_override",
            Some("overrides[1]"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("overrides", json!(["lowlevel=learned:/no/such/pilot"])),
            422,
            "invalid_override",
            Some("overrides[0]"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("overrides", json!(vec!["train.lr=1e-3"; 65])),
            422,
            "out_of_range",
            Some("overrides"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("profile", json!("/etc/passwd")),
            422,
            "unknown_value",
            Some("profile"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("budget", json!({"seconds": 0})),
            422,
            "out_of_range",
            Some("budget.seconds"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("budget", json!("bogus")),
            422,
            "unknown_value",
            Some("budget"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("budget", json!({"name": "Long", "seconds": 60})),
            422,
            "unknown_value",
            Some("budget.name"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            with("budget", json!(3)),
            422,
            "invalid_type",
            Some("budget"),
        ),
        (
            "POST",
            "/api/v1/runs".into(),
            Some(j),
            format!("{{\"method\":\"{}\"}}", "x".repeat(70 << 10)),
            413,
            "body_too_large",
            None,
        ),
        (
            "GET",
            "/api/v1/runs/999999".into(),
            None,
            String::new(),
            404,
            "not_found",
            Some("id"),
        ),
        (
            "GET",
            "/api/v1/runs/abc".into(),
            None,
            String::new(),
            400,
            "invalid_id",
            Some("id"),
        ),
        (
            "GET",
            "/api/v1/runs/..%2F..%2Fetc%2Fpasswd".into(),
            None,
            String::new(),
            400,
            "invalid_id",
            Some("id"),
        ),
        (
            "GET",
            "/api/v1/replays/1%2F..%2Fswarm.db/download".into(),
            None,
            String::new(),
            400,
            "invalid_id",
            Some("id"),
        ),
        (
            "GET",
            format!("/api/v1/batches/{}/report/..%2F..%2Fswarm.db", b["id"]),
            None,
            String::new(),
            404,
            "not_found",
            Some("file"),
        ),
        (
            "GET",
            "/api/v1/runs?limit=0".into(),
            None,
            String::new(),
            422,
            "out_of_range",
            Some("limit"),
        ),
        (
            "GET",
            "/api/v1/runs?limit=501".into(),
            None,
            String::new(),
            422,
            "out_of_range",
            Some("limit"),
        ),
        (
            "GET",
            "/api/v1/runs?sort=password".into(),
            None,
            String::new(),
            422,
            "unknown_value",
            Some("sort"),
        ),
        (
            "GET",
            "/api/v1/runs?status=zombie".into(),
            None,
            String::new(),
            422,
            "unknown_value",
            Some("status"),
        ),
        (
            "GET",
            "/api/v1/runs?secret=1".into(),
            None,
            String::new(),
            422,
            "unknown_field",
            Some("secret"),
        ),
        (
            "GET",
            format!("/api/v1/runs/{queued}/metrics?points=1"),
            None,
            String::new(),
            422,
            "out_of_range",
            Some("points"),
        ),
        (
            "GET",
            format!("/api/v1/runs/{queued}/metrics?downsample=bucket&bucket=0"),
            None,
            String::new(),
            422,
            "out_of_range",
            Some("bucket"),
        ),
        (
            "GET",
            format!("/api/v1/runs/{queued}/metrics?series=foo"),
            None,
            String::new(),
            422,
            "unknown_value",
            Some("series"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("seeds", json!(0)),
            422,
            "out_of_range",
            Some("seeds"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("methods", json!([])),
            422,
            "out_of_range",
            Some("methods"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            {
                let mut b: Value = serde_json::from_str(&batch("seeds", json!(1000))).unwrap();
                b["methods"] = json!(all);
                b["scenarios"] = json!(["v4", "v8", "v12"]);
                b.to_string()
            },
            422,
            "out_of_range",
            Some("seeds"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("budget", json!("bogus")),
            422,
            "unknown_value",
            Some("budget"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("budget", json!({"name": "long", "seconds": 60})),
            422,
            "unknown_field",
            Some("budget.seconds"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("methods", json!(["ours", "ours"])),
            422,
            "duplicate",
            Some("methods"),
        ),
        (
            "POST",
            "/api/v1/batches".into(),
            Some(j),
            batch("methods", json!(["ours", "nope"])),
            422,
            "unknown_value",
            Some("methods[1]"),
        ),
        (
            "POST",
            format!("/api/v1/runs/{queued}/resume"),
            Some(j),
            "{}".into(),
            409,
            "conflict",
            None,
        ),
        (
            "POST",
            format!("/api/v1/runs/{stopped}/stop"),
            Some(j),
            "{}".into(),
            409,
            "conflict",
            None,
        ),
        (
            "DELETE",
            format!("/api/v1/runs/{cell}"),
            None,
            String::new(),
            409,
            "in_batch",
            None,
        ),
        (
            "POST",
            format!("/api/v1/runs/{stopped}/resume"),
            Some(j),
            json!({"overrides": ["network.d=64"]}).to_string(),
            422,
            "not_resumable",
            Some("overrides[0]"),
        ),
        (
            "POST",
            "/api/v1/evaluations".into(),
            Some(j),
            json!({"policy": {"run": 999999}}).to_string(),
            422,
            "unknown_id",
            Some("policy.run"),
        ),
        (
            "POST",
            "/api/v1/evaluations".into(),
            Some(j),
            json!({"policy": "expert", "scenario": "v4"}).to_string(),
            422,
            "unknown_value",
            Some("policy"),
        ),
        (
            "PUT",
            "/api/v1/runs".into(),
            Some(j),
            "{}".into(),
            405,
            "method_not_allowed",
            None,
        ),
        (
            "GET",
            "/api/v1/nope".into(),
            None,
            String::new(),
            404,
            "no_route",
            None,
        ),
        (
            "GET",
            "/api/v1/replays/1/download?format=exe".into(),
            None,
            String::new(),
            422,
            "unknown_value",
            Some("format"),
        ),
        (
            "GET",
            "/api/v1/profiles/..%2Fsecret".into(),
            None,
            String::new(),
            404,
            "not_found",
            Some("name"),
        ),
        (
            "POST",
            "/api/v1/battles".into(),
            Some(j),
            json!({"scenario": "v4", "blue": "nope", "seed": 0, "episodes": 1}).to_string(),
            422,
            "unknown_value",
            Some("blue"),
        ),
        (
            "POST",
            "/api/v1/battles".into(),
            Some(j),
            json!({"blue": {"run": 999999}, "seed": 0, "episodes": 1}).to_string(),
            422,
            "unknown_id",
            Some("blue.run"),
        ),
        (
            "POST",
            "/api/v1/battles".into(),
            Some(j),
            json!({"scenario": "v4", "blue": "expert", "seed": 0, "episodes": 0}).to_string(),
            422,
            "out_of_range",
            Some("episodes"),
        ),
        (
            "GET",
            "/ws/battles/999999/live".into(),
            None,
            String::new(),
            404,
            "not_found",
            Some("id"),
        ),
        (
            "GET",
            "/ws/runs/999999/live".into(),
            None,
            String::new(),
            404,
            "not_found",
            Some("id"),
        ),
    ];
    assert!(table.len() >= 30);
    for (method, path, ctype, body, status, code, field) in &table {
        let mut req = c.request(method.parse().unwrap(), s.url(path));
        if let Some(t) = ctype {
            req = req.header("content-type", *t);
        }
        if !body.is_empty() {
            req = req.body(body.clone());
        }
        let resp = req.send().await.unwrap();
        let got = resp.status().as_u16();
        let v: Value = resp.json().await.unwrap_or(Value::Null);
        let what = format!("{method} {} -> {got} {v}", &path[..path.len().min(80)]);
        assert_eq!(got, *status, "{what}");
        assert_eq!(v["error"]["code"], *code, "{what}");
        assert!(
            v["error"]["message"]
                .as_str()
                .is_some_and(|m| !m.is_empty()),
            "{what}"
        );
        if let Some(f) = field {
            assert_eq!(v["error"]["field"], *f, "{what}");
        }
    }
    // A loopback server answers only to loopback names (DNS rebinding).
    let r = c
        .get(s.url("/api/v1/runs"))
        .header("host", "evil.example")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    assert_eq!(
        r.json::<Value>().await.unwrap()["error"]["code"],
        "bad_host"
    );
    // A page of another origin may not open a socket.
    let mut req = tokio_tungstenite::tungstenite::client::IntoClientRequest::into_client_request(
        s.ws(&format!("/ws/runs/{queued}")),
    )
    .unwrap();
    req.headers_mut()
        .insert("origin", "http://evil.example".parse().unwrap());
    let err = tokio_tungstenite::connect_async(req).await.unwrap_err();
    match err {
        tokio_tungstenite::tungstenite::Error::Http(resp) => assert_eq!(resp.status(), 403),
        e => panic!("expected a 403 before the upgrade, got {e}"),
    }
    // A WebSocket's bad message gets an error message, not a dropped socket.
    let (mut ws, _) = tokio_tungstenite::connect_async(s.ws(&format!("/ws/runs/{queued}")))
        .await
        .unwrap();
    ws.send(Message::Text("{\"type\":\"speed\",\"value\":1000}".into()))
        .await
        .unwrap();
    let mut saw_error = false;
    for _ in 0..5 {
        if let Ok(Some(Ok(Message::Text(t)))) =
            tokio::time::timeout(Duration::from_secs(3), ws.next()).await
        {
            if t.contains("\"error\"") {
                saw_error = true;
                break;
            }
        }
    }
    assert!(saw_error, "a bad client message is answered with an error");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_non_loopback_server_needs_a_token_for_writes() {
    const NAME: &str = "token";
    let dir = tmp(NAME);
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["serve", "--addr", "0.0.0.0:0", "--data"])
        .arg(dir.join("a"))
        .env_remove("SWARM_TOKEN")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "refused without a token");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--token"));
    let mut s = Server::start(
        &dir.join("b"),
        &args(
            &test_db(NAME).await,
            &["--token", "t0ken", "--addr", "0.0.0.0:0"],
        ),
    );
    // Reached on loopback, but bound to every address.
    s.addr = s.addr.replace("0.0.0.0", "127.0.0.1");
    let c = reqwest::Client::new();
    let body = json!({"method": "ours", "scenario": "v4", "episodes": 1, "seed": 0});
    let r = c
        .post(s.url("/api/v1/runs"))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    assert!(r.headers().contains_key("www-authenticate"));
    assert_eq!(
        r.json::<Value>().await.unwrap()["error"]["code"],
        "unauthorized"
    );
    let r = c
        .post(s.url("/api/v1/runs"))
        .bearer_auth("wrong")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    let r = c
        .post(s.url("/api/v1/runs"))
        .bearer_auth("t0ken")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let r = c.get(s.url("/api/v1/runs")).send().await.unwrap();
    assert_eq!(r.status(), 200, "reads stay open");
    assert_eq!(s.terminate(), Some(0), "a clean shutdown exits 0");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_lists_every_route() {
    const NAME: &str = "openapi";
    let dir = tmp(NAME);
    let s = Server::start(
        &dir.join("data"),
        &args(&test_db(NAME).await, &["--workers", "0"]),
    );
    let c = reqwest::Client::new();
    let (code, doc) = get(&c, &s.url("/api/v1/openapi.json")).await;
    assert_eq!(code, 200);
    let mut found = Vec::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            found.push(format!("{} {path}", method.to_uppercase()));
            if !path.starts_with("/api/v1/openapi")
                && !path.starts_with("/api/v1/presets")
                && !path.starts_with("/api/v1/budgets")
                && !path.starts_with("/api/v1/profiles")
                && !path.starts_with("/api/v1/scenarios")
                && !path.starts_with("/api/v1/config")
                && !path.starts_with("/api/v1/queue")
                && !path.starts_with("/api/v1/health")
            {
                assert!(
                    op["responses"].get("4XX").is_some(),
                    "{method} {path} documents its errors"
                );
            }
        }
    }
    found.sort();
    let mut expected: Vec<String> = [
        "POST /api/v1/runs",
        "GET /api/v1/runs",
        "GET /api/v1/runs/{id}",
        "DELETE /api/v1/runs/{id}",
        "POST /api/v1/runs/{id}/stop",
        "POST /api/v1/runs/{id}/resume",
        "GET /api/v1/runs/{id}/config",
        "GET /api/v1/runs/{id}/checkpoints",
        "GET /api/v1/runs/{id}/metrics",
        "GET /api/v1/runs/{id}/metrics.csv",
        "GET /api/v1/runs/{id}/evals",
        "GET /api/v1/runs/{id}/evals.csv",
        "POST /api/v1/runs/{id}/evaluations",
        "POST /api/v1/evaluations",
        "GET /api/v1/evaluations",
        "GET /api/v1/evaluations/{id}",
        "POST /api/v1/batches",
        "GET /api/v1/batches",
        "GET /api/v1/batches/{id}",
        "DELETE /api/v1/batches/{id}",
        "POST /api/v1/batches/{id}/stop",
        "POST /api/v1/batches/{id}/resume",
        "GET /api/v1/batches/{id}/report",
        "GET /api/v1/batches/{id}/report/{file}",
        "GET /api/v1/replays",
        "GET /api/v1/replays/{id}",
        "GET /api/v1/replays/{id}/download",
        "GET /api/v1/presets",
        "GET /api/v1/budgets",
        "GET /api/v1/profiles",
        "GET /api/v1/profiles/{name}",
        "GET /api/v1/scenarios",
        "GET /api/v1/config/keys",
        "GET /api/v1/queue",
        "GET /api/v1/health",
        "GET /api/v1/openapi.json",
        "GET /ws/runs/{id}",
        "POST /api/v1/battles",
        "GET /api/v1/battles",
        "GET /api/v1/battles/{id}",
        "POST /api/v1/battles/{id}/stop",
        "GET /ws/battles/{id}/live",
        "GET /ws/runs/{id}/live",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    expected.sort();
    assert_eq!(found, expected);
    // Every documented route is routed: it answers neither no_route nor 405.
    for entry in &found {
        let (method, path) = entry.split_once(' ').unwrap();
        let path = path
            .replace("{id}", "1")
            .replace("{file}", "table2.csv")
            .replace("{name}", "paper");
        let mut req = c.request(method.parse().unwrap(), s.url(&path));
        if method == "POST" {
            req = req.header("content-type", "application/json").body("{}");
        }
        let r = req.send().await.unwrap();
        let status = r.status().as_u16();
        let v: Value = r.json().await.unwrap_or(Value::Null);
        assert!(
            status != 405 && v["error"]["code"] != "no_route",
            "{entry} is routed: {status} {v}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stop_resume_and_a_graceful_shutdown_keep_the_run_exact() {
    const NAME: &str = "stop";
    let dir = tmp(NAME);
    let data = dir.join("data");
    let db = test_db(NAME).await;
    let mut s = Server::start(&data, &db);
    let c = reqwest::Client::new();
    let mut sets: Vec<&str> = FAST.to_vec();
    sets.push("train.checkpoint_every=3");
    let (_, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 12, "seed": 0, "overrides": sets}),
    )
    .await;
    let id = run["id"].as_i64().unwrap();
    wait_run(&c, &s, id, 120, |r| {
        r["episodes_done"].as_i64().unwrap_or(0) >= 2
    })
    .await;
    // Stop: after the episode in progress, with a checkpoint.
    let (code, r) = post(&c, &s.url(&format!("/api/v1/runs/{id}/stop")), json!({})).await;
    assert_eq!(code, 202, "{r}");
    let r = wait_run(&c, &s, id, 60, |r| r["status"] == "stopped").await;
    assert_eq!(r["stop_reason"], "user");
    assert_eq!(
        r["checkpoint_episode"], r["episodes_done"],
        "stopped with a checkpoint: {r}"
    );
    // Resume, with a changed learning rate refused by name only if not resumable.
    let (code, r) = post(
        &c,
        &s.url(&format!("/api/v1/runs/{id}/resume")),
        json!({"episodes": 12}),
    )
    .await;
    assert_eq!(code, 202, "{r}");
    wait_run(&c, &s, id, 120, |r| {
        r["status"] == "running" && r["episodes_done"].as_i64().unwrap_or(0) >= 5
    })
    .await;
    // SIGTERM: the job checkpoints and goes back to the queue; the server exits 0.
    assert_eq!(s.terminate(), Some(0), "a clean shutdown exits 0");
    let s = Server::start(&data, &db);
    let r = wait_run(&c, &s, id, 120, |r| r["status"] == "finished").await;
    assert_eq!(
        r["attempts"], 0,
        "a shutdown's release is not a lost lease: {r}"
    );
    let csv = c
        .get(s.url(&format!("/api/v1/runs/{id}/metrics.csv")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let cli = cli_metrics(&dir.join("cli"), 12, &sets);
    assert_eq!(
        without_seconds(&csv),
        without_seconds(&cli),
        "stop, resume and shutdown change nothing learned"
    );
    // A finished run resumes with more episodes.
    let (code, r) = post(
        &c,
        &s.url(&format!("/api/v1/runs/{id}/resume")),
        json!({"episodes": 14, "overrides": ["train.lr=0.0001"]}),
    )
    .await;
    assert_eq!(code, 202, "{r}");
    let r = wait_run(&c, &s, id, 120, |r| {
        r["status"] == "finished" && r["episodes_done"] == 14
    })
    .await;
    assert_eq!(r["episodes"], 14);
    let config = c
        .get(s.url(&format!("/api/v1/runs/{id}/config")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        config.contains("# changed on resume at episode 12: train.lr"),
        "{config}"
    );
    // Delete: rows and files gone.
    let r = c
        .delete(s.url(&format!("/api/v1/runs/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let (code, _) = get(&c, &s.url(&format!("/api/v1/runs/{id}"))).await;
    assert_eq!(code, 404);
    assert!(
        !data.join("runs").join(id.to_string()).exists(),
        "its folder is removed"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn terminal_runs_and_folders_show_in_the_store() {
    const NAME: &str = "cli";
    let dir = tmp(NAME);
    let data = dir.join("data");
    let db = test_db(NAME).await;
    let db_arg: Vec<String> = if db.is_empty() {
        vec!["--db".into(), "default".into()]
    } else {
        db.clone()
    };
    let swarm = |args: &[String]| {
        let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "swarm {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let strs = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // swarm train --db: a run of the store, trained in the terminal.
    let mut a = strs(&[
        "train",
        "--method",
        "ours",
        "--scenario",
        "v4",
        "--episodes",
        "3",
        "--seed",
        "0",
        "--json",
        "--data",
    ]);
    a.push(data.display().to_string());
    a.extend(db_arg.clone());
    a.extend(
        FAST.iter()
            .flat_map(|s| ["--set".to_string(), s.to_string()]),
    );
    let out = swarm(&a);
    assert!(
        out.lines()
            .any(|l| l.contains("\"summary\"") && l.contains("\"finished\"")),
        "{out}"
    );
    // A run folder and an experiment folder written without a store, imported twice.
    let mut t = strs(&[
        "train",
        "--method",
        "fd_hmarl",
        "--scenario",
        "v4",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
    ]);
    t.push(dir.join("folder").display().to_string());
    swarm(&t);
    let mut e = strs(&[
        "experiment",
        "--methods",
        "smarl",
        "--scenarios",
        "v4",
        "--seeds",
        "2",
        "--episodes",
        "1",
        "--eval-episodes",
        "2",
        "--eval-batches",
        "1",
        "--bound-tries",
        "0",
        "--out",
    ]);
    e.push(dir.join("grid").display().to_string());
    swarm(&e);
    for _ in 0..2 {
        let mut i = strs(&["import", "--json", "--data"]);
        i.push(data.display().to_string());
        i.extend(db.clone());
        i.push(dir.join("folder").display().to_string());
        i.push(dir.join("grid").display().to_string());
        swarm(&i);
    }
    let s = Server::start(&data, &args(&db, &["--workers", "0"]));
    let c = reqwest::Client::new();
    let (_, runs) = get(&c, &s.url("/api/v1/runs?sort=created_at")).await;
    assert_eq!(
        runs["total"], 4,
        "one cli run, one imported run, two imported cells (once each): {runs}"
    );
    let items = runs["items"].as_array().unwrap();
    assert_eq!(items[0]["origin"], "cli");
    assert_eq!(items[0]["status"], "finished");
    assert_eq!(items[0]["episodes_done"], 3);
    let folder = items.iter().find(|r| r["method"] == "fd_hmarl").unwrap();
    assert_eq!(
        (
            folder["origin"].as_str(),
            folder["status"].as_str(),
            folder["episodes_done"].as_i64()
        ),
        (Some("import"), Some("finished"), Some(2))
    );
    let csv = c
        .get(s.url(&format!("/api/v1/runs/{}/metrics.csv", folder["id"])))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(
        csv,
        std::fs::read_to_string(dir.join("folder/metrics.csv")).unwrap(),
        "the folder's rows, byte for byte"
    );
    let (_, batches) = get(&c, &s.url("/api/v1/batches")).await;
    assert_eq!(batches["total"], 1, "{batches}");
    let b = &batches["items"][0];
    assert_eq!(b["status"], "finished", "{b}");
    let (_, report) = get(&c, &s.url(&format!("/api/v1/batches/{}/report", b["id"]))).await;
    let table = c
        .get(s.url(&format!("/api/v1/batches/{}/report/table2.csv", b["id"])))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(
        table,
        std::fs::read_to_string(dir.join("grid/table2.csv")).unwrap(),
        "the imported batch reports the folder's table: {report}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_battle_plays_live_and_is_saved() {
    const NAME: &str = "battle_live";
    let dir = tmp(NAME);
    let s = Server::start(&dir.join("data"), &test_db(NAME).await);
    let c = reqwest::Client::new();
    // A short run, so that a learned policy can fight too.
    let (_, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "episodes": 2, "seed": 0, "overrides": FAST}),
    )
    .await;
    let run = run["id"].as_i64().unwrap();
    wait_run(&c, &s, run, 120, |r| r["status"] == "finished").await;
    let (code, b) = post(
        &c,
        &s.url("/api/v1/battles"),
        json!({"blue": {"run": run}, "seed": 7, "episodes": 1, "pace": true}),
    )
    .await;
    assert_eq!(code, 201, "{b}");
    let id = b["id"].as_i64().unwrap();
    let (mut ws, _) =
        tokio_tungstenite::connect_async(s.ws(&format!("/ws/battles/{id}/live?speed=16")))
            .await
            .unwrap();
    let (mut hello, mut frames, mut decisions, mut ends) = (None, 0, 0, 0);
    let deadline = Instant::now() + Duration::from_secs(120);
    while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(deadline.into(), ws.next()).await {
        let Message::Text(t) = msg else { continue };
        let v: Value = serde_json::from_str(&t).unwrap();
        match v["type"].as_str().unwrap() {
            "hello" => hello = Some(v),
            "frame" => {
                frames += 1;
                for d in v["decisions"].as_array().into_iter().flatten() {
                    decisions += 1;
                    assert_eq!(
                        d["q"].as_array().unwrap().len(),
                        4,
                        "a Q-value per macro-action: {d}"
                    );
                    let att = &d["attention"];
                    let total: f64 = att["memory"].as_f64().unwrap()
                        + att["robots"]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|r| r[1].as_f64().unwrap())
                            .sum::<f64>();
                    assert!((total - 1.0).abs() < 1e-3, "attention sums to 1: {att}");
                }
            }
            "episode_end" => ends += 1,
            "closed" => break,
            _ => {}
        }
    }
    let hello = hello.expect("hello first");
    assert_eq!(hello["source"], json!({"kind": "battle", "id": id}));
    assert_eq!(hello["n"], 4);
    assert!(
        ends >= 1 && frames > 100,
        "whole episodes: {ends} ends, {frames} frames"
    );
    assert!(decisions > 0, "a learned blue explains its decisions");
    let b = wait_for(&c, &s, &format!("/api/v1/battles/{id}"), 120, |b| {
        b["status"] == "finished"
    })
    .await;
    assert_eq!(b["episodes_done"], 1);
    let (_, replays) = get(&c, &s.url(&format!("/api/v1/replays?battle={id}"))).await;
    assert_eq!(
        replays["total"], 1,
        "every battle episode is saved: {replays}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_new_store_gets_the_demo_once() {
    const NAME: &str = "demo";
    let dir = tmp(NAME);
    let data = dir.join("data");
    let db = test_db(NAME).await;
    // `Server::start` passes --no-demo; this server is started the way a user starts it.
    let start = |extra: &[String]| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_swarm"));
        cmd.args(["serve", "--json", "--addr", "127.0.0.1:0", "--data"])
            .arg(&data)
            .args(extra);
        cmd.stdout(Stdio::piped())
            .stderr(Stdio::null())
            .env("RUST_LOG", "warn");
        let mut child = cmd.spawn().unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let v: Value = serde_json::from_str(&line).unwrap();
        Server {
            child,
            addr: v["listening"].as_str().unwrap().to_string(),
        }
    };
    let mut s = start(&db);
    let c = reqwest::Client::new();
    let (_, runs) = get(&c, &s.url("/api/v1/runs")).await;
    assert_eq!(runs["total"], 1, "{runs}");
    assert_eq!(runs["items"][0]["origin"], "demo");
    assert_eq!(runs["items"][0]["scenario"], "v4");
    let (_, battles) = get(&c, &s.url("/api/v1/battles")).await;
    assert_eq!(battles["total"], 1, "{battles}");
    assert_eq!(battles["items"][0]["blue"], "expert");
    // The curve starts growing within the minute the issue allows.
    let id = runs["items"][0]["id"].as_i64().unwrap();
    wait_run(&c, &s, id, 60, |r| {
        r["episodes_done"].as_i64().unwrap_or(0) >= 1
    })
    .await;
    assert_eq!(s.terminate(), Some(0));
    // A store with runs gets no second demo.
    let s = start(&db);
    let (_, runs) = get(&c, &s.url("/api/v1/runs")).await;
    assert_eq!(runs["total"], 1, "{runs}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_takes_the_learned_low_level() {
    const NAME: &str = "lowlevel";
    let dir = tmp(NAME);
    // A pilot folder (untrained: what matters here is that the run finds and records it).
    let cfg = swarm_learn::lowlevel::LowLevelConfig::load(&["maddpg.hidden=8".into()]).unwrap();
    let learner = swarm_learn::lowlevel::maddpg::Maddpg::new(
        cfg.clone(),
        8,
        &swarm_learn::trainer::device("cpu").unwrap(),
        0,
    );
    let pilot = dir.join("pilot");
    let meta = swarm_learn::lowlevel::pilot::PilotMeta {
        version: swarm_learn::lowlevel::pilot::PILOT_VERSION,
        observation: cfg.observation.clone(),
        hidden: 8,
        scenario: "v4".into(),
        profile: "paper".into(),
        seed: 0,
        episodes: 0,
        config: cfg,
        report: None,
    };
    swarm_learn::lowlevel::pilot::save(&pilot, &learner.actor_valid(), &meta).unwrap();
    let s = Server::start(
        &dir.join("data"),
        &args(&test_db(NAME).await, &["--workers", "0"]),
    );
    let c = reqwest::Client::new();
    let set = format!("lowlevel=learned:{}", pilot.display());
    let (code, run) = post(
        &c,
        &s.url("/api/v1/runs"),
        json!({"method": "ours", "scenario": "v4", "seed": 0, "episodes": 1, "overrides": [set]}),
    )
    .await;
    assert_eq!(code, 201, "{run}");
    let config = c
        .get(s.url(&format!("/api/v1/runs/{}/config", run["id"])))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        config.contains(&format!("lowlevel = \"learned:{}\"", pilot.display())),
        "{config}"
    );
}
