//! The Rerun output end to end (a build with `--features rerun`): `swarm replay export`
//! of a `swarm sim` recording and of a store replay, read back by the `rerun` command
//! line and the Python reader of rerun-sdk 0.36.3 (`SWARM_RERUN_CLI`: the `rerun`
//! command of a venv with `pip install rerun-sdk==0.36.3`; its `python` is used, or
//! `SWARM_RERUN_PYTHON`); `swarm train --rerun` streaming into a headless `rerun`
//! server that saves what it gets; and bad input giving exit code 2. Without
//! `SWARM_RERUN_CLI` the read-back tests print a note and pass.
#![cfg(feature = "rerun")]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-rerun-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The `rerun` command line, or None (with a note) when `SWARM_RERUN_CLI` is unset.
fn rerun_cli(test: &str) -> Option<PathBuf> {
    match std::env::var_os("SWARM_RERUN_CLI").filter(|v| !v.is_empty()) {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            eprintln!(
                "note: {test} skipped: set SWARM_RERUN_CLI to the `rerun` of a venv with \
                 `pip install rerun-sdk==0.36.3` to read the .rrd back"
            );
            None
        }
    }
}

/// The Python of the venv of `cli` (or `SWARM_RERUN_PYTHON`).
fn python(cli: &Path) -> PathBuf {
    std::env::var_os("SWARM_RERUN_PYTHON")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| cli.with_file_name("python"))
}

/// Reads an .rrd with rerun-sdk's reader: per recording, its entity paths, the number
/// of distinct `step` values, the largest, and each scalar series' value at its last
/// step.
const READ: &str = r#"
import json, sys, warnings
warnings.simplefilter("ignore")
from rerun.experimental import RrdReader
reader = RrdReader(sys.argv[1])
out = []
for entry in reader.recordings():
    entities, steps, last = set(), set(), {}
    for chunk in reader.stream(store=entry):
        entities.add(chunk.entity_path)
        if "step" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        at = batch.column("step").to_pylist()
        steps.update(at)
        for name in batch.schema.names:
            if name.endswith(":scalars"):
                for s, v in zip(at, batch.column(name).to_pylist()):
                    if v and (chunk.entity_path not in last or s >= last[chunk.entity_path][0]):
                        last[chunk.entity_path] = (s, v[0])
    out.append({"recording": entry.recording_id, "entities": sorted(entities),
                "steps": len(steps), "max_step": max(steps) if steps else None,
                "last": {k: v[1] for k, v in last.items()}})
print(json.dumps(out))
"#;

fn read_rrd(cli: &Path, rrd: &Path) -> Vec<Value> {
    let out = Command::new(python(cli))
        .args(["-c", READ])
        .arg(rrd)
        .output()
        .expect("the venv's python runs");
    assert!(
        out.status.success(),
        "reading {}: {}",
        rrd.display(),
        text(&out)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array().unwrap().clone()
}

/// `rerun rrd verify` (it exits 0 on a file that is no .rrd at all, so the line counts).
fn verify(cli: &Path, rrd: &Path) {
    let out = Command::new(cli)
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("rerun runs");
    let t = text(&out);
    assert!(out.status.success(), "rerun rrd verify: {t}");
    assert!(
        t.contains("1 file verified without error"),
        "rerun rrd verify: {t}"
    );
}

const ENTITIES: &[&str] = &[
    "/arena/bounds",
    "/arena/walls",
    "/arena/blue/robots",
    "/arena/red/robots",
    "/arena/blue/headings",
    "/arena/red/headings",
    "/arena/blue/subgoals",
    "/arena/red/subgoals",
    "/events/launch",
    "/events/hit",
    "/scalars/return",
    "/scalars/vitality/blue",
    "/scalars/vitality/red",
    "/info",
];

fn assert_entities(rec: &Value) {
    let have: Vec<&str> = rec["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    for e in ENTITIES {
        assert!(have.contains(e), "no {e} in {have:?}");
    }
}

/// One `swarm sim` episode of V4 recorded into `dir`: its JSON line.
fn sim_episode(dir: &Path, seed: &str) -> Value {
    let out = swarm(&[
        "sim",
        "--scenario",
        "v4",
        "--episodes",
        "1",
        "--seed",
        seed,
        "--json",
        "--record",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let line = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap()
        .to_string();
    serde_json::from_str(&line).unwrap()
}

#[test]
fn a_sim_recording_exports_to_an_rrd_that_rerun_reads_back() {
    let dir = temp("sim");
    // Seed 3 of V4 has launches and hits, so their entities are there.
    let ep = sim_episode(&dir, "3");
    let steps = ep["steps"].as_u64().unwrap();
    let rrd = dir.join("episode.rrd");
    let json = dir.join("episode-00000.json");
    let out = swarm(&[
        "replay",
        "export",
        json.to_str().unwrap(),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains(&format!("{steps} steps of v4")),
        "{}",
        text(&out)
    );
    assert!(std::fs::metadata(&rrd).unwrap().len() > 1000);
    assert!(!dir.join("episode.rrd.partial").exists());
    let Some(cli) = rerun_cli("a_sim_recording_exports_to_an_rrd_that_rerun_reads_back") else {
        return;
    };
    verify(&cli, &rrd);
    let recs = read_rrd(&cli, &rrd);
    assert_eq!(recs.len(), 1, "{recs:?}");
    let rec = &recs[0];
    assert_entities(rec);
    assert_eq!(
        rec["steps"].as_u64().unwrap(),
        steps + 1,
        "frames 0..=steps"
    );
    assert_eq!(rec["max_step"].as_u64().unwrap(), steps);
    // The return series ends at the episode's return; vitality at the final sums.
    let last = &rec["last"];
    let ret = last["/scalars/return"].as_f64().unwrap();
    let want = ep["return"].as_f64().unwrap();
    assert!((ret - want).abs() < 1e-4, "return {ret}, sim says {want}");
    let text = std::fs::read_to_string(&json).unwrap();
    let recording = swarm_sim::Recording::from_json(&text).unwrap();
    let f = recording.frames.last().unwrap();
    let vit = |r: std::ops::Range<usize>| f.robots[r].iter().map(|x| x.vitality).sum::<u32>();
    assert_eq!(
        last["/scalars/vitality/blue"].as_f64().unwrap(),
        f64::from(vit(0..4))
    );
    assert_eq!(
        last["/scalars/vitality/red"].as_f64().unwrap(),
        f64::from(vit(4..8))
    );
    // The same episode exported twice is the same recording (id from its digest).
    let again = dir.join("again.rrd");
    assert!(swarm(&[
        "replay",
        "export",
        json.to_str().unwrap(),
        "--rrd",
        again.to_str().unwrap()
    ])
    .status
    .success());
    assert_eq!(read_rrd(&cli, &again)[0]["recording"], rec["recording"]);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_store_replay_exports_by_its_id() {
    let dir = temp("store");
    let recs = dir.join("recs");
    let ep = sim_episode(&recs, "5");
    let data = dir.join("data");
    let db = format!("sqlite://{}?mode=rwc", data.join("swarm.db").display());
    let (db, data_s) = (db.as_str(), data.to_str().unwrap());
    let out = swarm(&[
        "import",
        recs.to_str().unwrap(),
        "--db",
        db,
        "--data",
        data_s,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let rrd = dir.join("replay.rrd");
    let rrd_s = rrd.to_str().unwrap();
    // The first replay of a new store has id 1.
    let out = swarm(&[
        "replay", "export", "1", "--rrd", rrd_s, "--db", db, "--data", data_s,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).starts_with("replay 1: "), "{}", text(&out));
    // `--db default` is the store in --data.
    let out = swarm(&[
        "replay", "export", "1", "--rrd", rrd_s, "--db", "default", "--data", data_s,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    for (args, says) in [
        (
            vec!["7", "--db", db],
            "replay 7: no such replay in the store",
        ),
        (
            vec!["1", "--data", dir.join("nowhere").to_str().unwrap()],
            "no store in",
        ),
    ] {
        let mut all = vec!["replay", "export", "--rrd", rrd_s];
        all.extend(args);
        let out = swarm(&all);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {}", text(&out));
        assert!(text(&out).contains(says), "{all:?}: {}", text(&out));
    }
    assert!(!dir.join("nowhere").exists(), "no store is made to look in");
    let Some(cli) = rerun_cli("a_store_replay_exports_by_its_id") else {
        return;
    };
    verify(&cli, &rrd);
    let recs = read_rrd(&cli, &rrd);
    assert_entities(&recs[0]);
    assert_eq!(
        recs[0]["steps"].as_u64().unwrap(),
        ep["steps"].as_u64().unwrap() + 1
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_input_exits_2_with_one_line_and_writes_nothing() {
    let dir = temp("bad");
    sim_episode(&dir, "1");
    let good = dir.join("episode-00000.json");
    let rrd = dir.join("out.rrd");
    let rrd_s = rrd.to_str().unwrap();
    std::fs::write(dir.join("hello.json"), "hello").unwrap();
    std::fs::write(dir.join("other.json"), r#"{"version":2,"runs":[]}"#).unwrap();
    let mut short =
        swarm_sim::Recording::from_json(&std::fs::read_to_string(&good).unwrap()).unwrap();
    short.frames[1].robots.pop();
    std::fs::write(dir.join("short.json"), short.to_json()).unwrap();
    let (good_s, d) = (good.to_str().unwrap(), dir.to_str().unwrap());
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![format!("{d}/hello.json"), "--rrd".into(), rrd_s.into()],
            "not a recording",
        ),
        (
            vec![format!("{d}/other.json"), "--rrd".into(), rrd_s.into()],
            "not a recording",
        ),
        (
            vec![format!("{d}/short.json"), "--rrd".into(), rrd_s.into()],
            "frame 1 has 7 robots",
        ),
        (
            vec![format!("{d}/missing.json"), "--rrd".into(), rrd_s.into()],
            "no such file, and not a replay id",
        ),
        (vec![d.into(), "--rrd".into(), rrd_s.into()], d),
        (
            vec![
                good_s.into(),
                "--rrd".into(),
                format!("{d}/no/such/dir/x.rrd"),
            ],
            "--rrd",
        ),
        (vec![good_s.into(), "--rrd".into(), d.into()], "--rrd"),
    ];
    for (args, says) in &cases {
        let mut all = vec!["replay", "export"];
        all.extend(args.iter().map(String::as_str));
        let out = swarm(&all);
        let t = text(&out);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {t}");
        assert!(t.contains(says), "{all:?}: {t}");
        assert!(!t.contains("panicked"), "{all:?}: {t}");
        assert_eq!(
            String::from_utf8_lossy(&out.stderr).lines().count(),
            1,
            "{all:?}: {t}"
        );
    }
    assert!(!rrd.exists());
    // An .rrd is not a recording either.
    let out = swarm(&["replay", "export", good_s, "--rrd", rrd_s]);
    assert!(out.status.success(), "{}", text(&out));
    let out = swarm(&["replay", "export", rrd_s, "--rrd", &format!("{d}/2.rrd")]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("not a recording"), "{}", text(&out));
    std::fs::remove_dir_all(dir).ok();
}

/// A port nothing listens on (the OS's pick, released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Small networks and one update per episode: a V4 training episode in a fraction
/// of a second.
const TINY: &[&str] = &[
    "--set",
    "network.d=16",
    "--set",
    "network.ff=32",
    "--set",
    "network.heads=2",
    "--set",
    "train.batch=2",
    "--set",
    "train.seq_len=3",
    "--set",
    "train.updates_per_episode=1",
];

#[test]
fn train_without_a_viewer_or_with_a_bad_address_exits_2() {
    let dir = temp("train-bad");
    let out_dir = dir.join("run");
    let port = free_port();
    for (addr, says) in [
        (
            format!("rerun+http://127.0.0.1:{port}/proxy"),
            "no Rerun viewer answers there",
        ),
        (
            "http://127.0.0.1:9876".to_string(),
            "--rerun http://127.0.0.1:9876",
        ),
        (
            format!("rerun+http://127.0.0.1:{port}/catalog"),
            "not a viewer's address",
        ),
    ] {
        let out = swarm(&[
            "train",
            "--scenario",
            "v2",
            "--episodes",
            "1",
            "--out",
            out_dir.to_str().unwrap(),
            "--rerun",
            &addr,
        ]);
        let t = text(&out);
        assert_eq!(out.status.code(), Some(2), "{addr}: {t}");
        assert!(t.contains(says), "{addr}: {t}");
        assert!(
            !out_dir.exists(),
            "{addr}: refused before the run folder is made"
        );
    }
    let out = swarm(&["train", "--db", "default", "--rerun"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("cannot be used with"), "{}", text(&out));
    std::fs::remove_dir_all(dir).ok();
}

/// Kills the server it holds when dropped (a failed assertion included).
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn train_streams_each_battle_to_a_running_viewer() {
    let Some(cli) = rerun_cli("train_streams_each_battle_to_a_running_viewer") else {
        return;
    };
    // The venv's `rerun` is a Python wrapper around the binary: start the binary, so
    // that killing it stops the server.
    let found = Command::new(python(&cli))
        .args([
            "-c",
            "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))",
        ])
        .output()
        .unwrap();
    assert!(found.status.success(), "{}", text(&found));
    let binary = String::from_utf8_lossy(&found.stdout).trim().to_string();
    let dir = temp("live");
    let saved = dir.join("live.rrd");
    let port = free_port();
    let _server = Server(
        Command::new(&binary)
            .args(["--port", &port.to_string(), "--save"])
            .arg(&saved)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let started = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the rerun server did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let run = dir.join("run");
    let addr = format!("rerun+http://127.0.0.1:{port}/proxy");
    // Seed 3 of V4 gives both episodes a nonzero return, so the comparison bites.
    let mut args = vec![
        "train",
        "--method",
        "ours",
        "--scenario",
        "v4",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
        run.to_str().unwrap(),
        "--json",
        "--rerun",
        &addr,
    ];
    args.extend_from_slice(TINY);
    let out = swarm(&args);
    assert!(out.status.success(), "{}", text(&out));
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // The server writes what it receives as it comes; wait for both episodes.
    let started = Instant::now();
    let recs = loop {
        let recs = if saved.exists() {
            read_rrd(&cli, &saved)
        } else {
            Vec::new()
        };
        let complete = recs.len() == 2
            && recs
                .iter()
                .all(|r| r["last"].get("/scalars/return").is_some());
        if complete || started.elapsed() > Duration::from_secs(30) {
            break recs;
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    assert_eq!(recs.len(), 2, "one recording per episode: {recs:?}");
    for r in &recs {
        assert_entities_live(r);
    }
    // Each episode's return series ends at the return `swarm train` reports.
    let mut got: Vec<f64> = recs
        .iter()
        .map(|r| r["last"]["/scalars/return"].as_f64().unwrap())
        .collect();
    let mut want: Vec<f64> = lines[..2]
        .iter()
        .map(|l| l["return"].as_f64().unwrap())
        .collect();
    got.sort_by(f64::total_cmp);
    want.sort_by(f64::total_cmp);
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-4, "returns {got:?}, train says {want:?}");
    }
    std::fs::remove_dir_all(dir).ok();
}

/// A short training battle need not launch or hit: the arena and series are there.
fn assert_entities_live(rec: &Value) {
    let have: Vec<&str> = rec["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    for e in ENTITIES.iter().filter(|e| !e.starts_with("/events/")) {
        assert!(have.contains(e), "no {e} in {have:?}");
    }
    assert!(rec["steps"].as_u64().unwrap() > 1, "{rec}");
}
