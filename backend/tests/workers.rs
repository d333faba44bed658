//! `swarm worker` processes on one store with a server: a batch of 30 short cells is
//! trained by three workers, exactly once each, while one worker is killed in mid-job
//! and its job is taken over after its lease. On PostgreSQL when `SWARM_TEST_PG` names
//! a server (CI), else on one SQLite file shared by the processes.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `swarm ARGS...` and returns it with its first stdout line.
fn start(args: &[String]) -> (Proc, Value) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let v = serde_json::from_str(&line).unwrap_or_else(|e| panic!("first line `{line}`: {e}"));
    (Proc(child), v)
}

async fn store_url(dir: &std::path::Path) -> String {
    let Ok(base) = std::env::var("SWARM_TEST_PG") else {
        return format!("sqlite://{}?mode=rwc", dir.join("shared.db").display());
    };
    sqlx::any::install_default_drivers();
    let db = format!("swarm_test_workers_{}", std::process::id());
    let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&base)
        .await
        .unwrap();
    use sqlx::Executor;
    conn.execute(sqlx::AssertSqlSafe(format!("DROP DATABASE IF EXISTS {db}")))
        .await
        .unwrap();
    conn.execute(sqlx::AssertSqlSafe(format!("CREATE DATABASE {db}")))
        .await
        .unwrap();
    let (server, _) = base.rsplit_once('/').unwrap();
    format!("{server}/{db}")
}

async fn get(c: &reqwest::Client, url: &str) -> Value {
    c.get(url).send().await.unwrap().json().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_workers_do_a_batch_once_each_despite_a_kill() {
    let dir = std::env::temp_dir().join(format!("swarm-workers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let db = store_url(&dir).await;
    let data = dir.join("data").display().to_string();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut serve = s(&[
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--json",
        "--workers",
        "0",
        "--battle-slots",
        "0",
        "--no-demo",
        "--db",
    ]);
    serve.extend([db.clone(), "--data".into(), data.clone()]);
    let (_server, hello) = start(&serve);
    let api = format!("http://{}/api/v1", hello["listening"].as_str().unwrap());
    let c = reqwest::Client::new();
    let body = json!({"methods": ["fd_hmarl"], "scenarios": ["v4"], "seeds": 30, "episodes": 3,
                      "eval": {"episodes": 1, "batches": 1, "seed": 1000}, "bound_tries": 0,
                      "overrides": ["train.updates_per_episode=1", "train.batch=4", "train.checkpoint_every=1"]});
    let b: Value = c
        .post(format!("{api}/batches"))
        .json(&body)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let batch = b["id"].as_i64().expect("a batch");
    let mut worker = s(&[
        "worker",
        "--json",
        "--slots",
        "1",
        "--lease-ttl",
        "2",
        "--db",
    ]);
    worker.extend([db.clone(), "--data".into(), data.clone()]);
    let mut workers: Vec<(Proc, Value)> = (0..3).map(|_| start(&worker)).collect();
    // Kill one worker while it holds a cell's training job.
    let victim = workers[0].1["worker"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(120);
    let killed_job = loop {
        let q = get(&c, &format!("{api}/queue")).await;
        let held = q["items"]
            .as_array()
            .unwrap()
            .iter()
            .find(|j| j["lease_owner"] == victim.as_str() && j["kind"] == "train")
            .cloned();
        if let Some(j) = held {
            let _ = workers[0].0 .0.kill();
            let _ = workers[0].0 .0.wait();
            break j["job_id"].as_i64().unwrap();
        }
        assert!(
            Instant::now() < deadline,
            "the victim never held a job: {q}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        let b = get(&c, &format!("{api}/batches/{batch}")).await;
        if b["status"] == "finished" {
            assert_eq!(b["cells_done"], 30, "{b}");
            break;
        }
        assert!(Instant::now() < deadline, "the batch did not finish: {b}");
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let runs = get(&c, &format!("{api}/runs?batch={batch}&limit=500")).await;
    assert_eq!(runs["total"], 30, "the API lists every result");
    assert!(runs["items"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["status"] == "finished" && r["episodes_done"] == 3));
    let evals = get(&c, &format!("{api}/evaluations?batch={batch}&limit=500")).await;
    assert_eq!(
        evals["total"], 30,
        "exactly one protocol evaluation per cell, none twice: {evals}"
    );
    // The killed worker's job was taken over once, and is done.
    let killed = runs["items"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["attempts"] == 1)
        .count();
    assert!(
        killed >= 1,
        "the killed worker's job was re-leased (job {killed_job})"
    );
    let workers_seen = get(&c, &format!("{api}/queue")).await;
    assert!(
        workers_seen["workers"].as_array().unwrap().len() >= 2,
        "{workers_seen}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
