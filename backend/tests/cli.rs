//! The `swarm` binary end to end: JSON output of `sim` and `bench sim`, recordings,
//! and bad input (flags, configs, maps) giving exit code 2 and one line that names
//! the problem.

use std::process::{Command, Output};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

fn assert_keys(value: &serde_json::Value, keys: &[&str]) {
    for key in keys {
        assert!(value.get(key).is_some(), "missing {key} in {value}");
    }
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn sim_json_prints_one_line_per_episode_and_a_summary() {
    let out = swarm(&[
        "sim",
        "--scenario",
        "v4",
        "--blue",
        "random",
        "--episodes",
        "3",
        "--seed",
        "5",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 4);
    for (e, l) in lines[..3].iter().enumerate() {
        assert_keys(
            l,
            &[
                "episode",
                "seed",
                "outcome",
                "steps",
                "blue_alive",
                "red_alive",
                "return",
            ],
        );
        assert_eq!(l["episode"], e as u64);
        assert_eq!(l["seed"], 5 + e as u64);
        assert!(["win", "draw", "loss"].contains(&l["outcome"].as_str().unwrap()));
    }
    let s = &lines[3]["summary"];
    assert_keys(
        s,
        &[
            "episodes",
            "wins",
            "draws",
            "losses",
            "win_rate",
            "env_steps_per_sec",
            "collisions_per_robot_minute",
        ],
    );
    assert_eq!(s["episodes"], 3);
    assert!(s["collisions_per_robot_minute"].as_f64().unwrap() >= 0.0);
    let total =
        s["wins"].as_u64().unwrap() + s["draws"].as_u64().unwrap() + s["losses"].as_u64().unwrap();
    assert_eq!(total, 3);
    // The same seed reproduces the same episodes, on any thread count.
    let again = swarm(&[
        "sim",
        "--scenario",
        "v4",
        "--blue",
        "random",
        "--episodes",
        "3",
        "--seed",
        "5",
        "--json",
        "--threads",
        "1",
    ]);
    let again = json_lines(&again);
    assert_eq!(lines[..3], again[..3]);
}

#[test]
fn sim_records_episodes_that_replay_without_a_policy() {
    let dir = std::env::temp_dir().join(format!("swarm-cli-rec-{}", std::process::id()));
    let out = swarm(&[
        "sim",
        "--scenario",
        "v4",
        "--episodes",
        "2",
        "--seed",
        "1",
        "--json",
        "--record",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(dir.join("episode-00001.json")).unwrap();
    let rec = swarm_sim::Recording::from_json(&text).unwrap();
    assert_eq!(rec.seed, 2);
    assert_eq!(rec.n, 4);
    assert_eq!(rec.frames[0].robots.len(), 8);
    let steps = json_lines(&out)[1]["steps"].as_u64().unwrap();
    assert_eq!(rec.frames.len() as u64, steps + 1);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bench_sim_prints_the_documented_fields() {
    let out = swarm(&[
        "bench",
        "sim",
        "--scenario",
        "v12",
        "--steps",
        "200",
        "--threads",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let l = &json_lines(&out)[0];
    assert_keys(
        l,
        &[
            "scenario",
            "threads",
            "env_steps",
            "seconds",
            "env_steps_per_sec",
            "robot_steps_per_sec",
        ],
    );
    assert!(l["env_steps"].as_u64().unwrap() >= 200);
}

fn assert_input_error(args: &[&str], needle: &str) {
    let out = swarm(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: `{err}` should contain `{needle}`"
    );
    assert!(!err.contains("panicked") && !err.contains("RUST_BACKTRACE"));
}

#[test]
fn bad_input_exits_with_2_and_one_line() {
    assert_input_error(&["sim", "--episodes", "0"], "--episodes");
    assert_input_error(&["sim", "--scenario", "v4", "--blue", "smart"], "--blue");
    assert_input_error(&["sim", "--frobnicate"], "--frobnicate");
    assert_input_error(&["sim", "--scenario", "x4"], "unknown scenario `x4`");
    assert_input_error(
        &["sim", "--set", "combat.rho_x=3"],
        "unknown config key `combat.rho_x`",
    );
    assert_input_error(
        &["sim", "--set", "combat.rho_a=-2"],
        "`combat.rho_a` = -2 is out of range",
    );
    assert_input_error(&["sim", "--profile", "nope"], "unknown profile `nope`");
    assert_input_error(&["sim", "--map", "/no/such.toml"], "/no/such.toml");
    assert_input_error(&["bench", "sim", "--threads", "0"], "--threads");
    let dir = std::env::temp_dir().join(format!("swarm-cli-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\nwidth = 10.0\nheight = 10.0\nwall_thickness = 0.2\nwalls = [[0.0, 0.0, 20.0, 0.0]]\n").unwrap();
    assert_input_error(
        &["sim", "--map", bad.to_str().unwrap()],
        "outside the arena",
    );
    std::fs::write(&bad, "name = \"bad\"\nwidth = 10.0\nwalls = [\n").unwrap();
    assert_input_error(&["sim", "--map", bad.to_str().unwrap()], "invalid TOML");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn help_works_on_every_subcommand() {
    for args in [
        &["--help"][..],
        &["sim", "--help"],
        &["bench", "sim", "--help"],
    ] {
        let out = swarm(args);
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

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
    "--set",
    "world.episode_steps=40",
];

#[test]
fn train_writes_a_run_folder_resumes_and_evaluates() {
    let dir = std::env::temp_dir().join(format!("swarm-cli-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "train",
        "--method",
        "ours",
        "--scenario",
        "v2",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
        d,
        "--json",
    ];
    args.extend_from_slice(TINY);
    let out = swarm(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3);
    for l in &lines[..2] {
        assert_keys(
            l,
            &[
                "episode",
                "return",
                "outcome",
                "epsilon",
                "loss",
                "decisions",
                "seconds",
            ],
        );
    }
    assert_keys(&lines[2]["summary"], &["episodes", "seconds", "checkpoint"]);
    for f in [
        "config.toml",
        "metrics.csv",
        "checkpoint/spec.json",
        "checkpoint/nets.bpk",
        "checkpoint/optim.bin",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "header and two episodes");
    // Resume to four episodes: the counters continue.
    let out = swarm(&["train", "--resume", d, "--episodes", "4", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines[0]["episode"], 2);
    assert_eq!(lines[2]["summary"]["episodes"], 4);
    // Evaluation prints the Table II fields.
    let out = swarm(&[
        "eval",
        "--checkpoint",
        d,
        "--episodes",
        "2",
        "--batches",
        "2",
        "--seed",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_keys(
        &json_lines(&out)[0],
        &[
            "win_rate_mean",
            "win_rate_std",
            "return_mean",
            "return_std",
            "draw_rate",
            "loss_rate",
            "kills_mean",
            "deaths_mean",
        ],
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bench_train_prints_the_documented_fields() {
    let mut args = vec![
        "bench",
        "train",
        "--method",
        "ours",
        "--scenario",
        "v2",
        "--steps",
        "1",
        "--json",
    ];
    args.extend_from_slice(TINY);
    let out = swarm(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_keys(&json_lines(&out)[0], &["train_step_ms", "act_ms", "params"]);
}

#[test]
fn bad_training_input_exits_with_2_and_one_line() {
    let tmp = std::env::temp_dir().join(format!("swarm-cli-bad-{}", std::process::id()));
    let t = tmp.to_str().unwrap();
    assert_input_error(
        &["train", "--method", "qmix9", "--out", t],
        "unknown method `qmix9`",
    );
    assert_input_error(
        &["train", "--out", t, "--set", "train.lr=-1"],
        "`train.lr` = -1 is out of range",
    );
    assert_input_error(
        &["train", "--out", t, "--set", "network.heads=5"],
        "network.heads",
    );
    assert_input_error(
        &["train", "--out", t, "--set", "train.nope=1"],
        "unknown config key `train.nope`",
    );
    assert_input_error(
        &["train", "--out", t, "--device", "tpu"],
        "unknown device `tpu`",
    );
    assert_input_error(&["train"], "--out");
    assert_input_error(&["train", "--out", t, "--threads", "4"], "--threads 4");
    assert_input_error(
        &["train", "--resume", "/no/such/run"],
        "`/no/such/run` does not exist",
    );
    assert_input_error(
        &["eval", "--checkpoint", "/no/such/run"],
        "`/no/such/run` does not exist",
    );
    std::fs::remove_dir_all(tmp).ok();
}

#[test]
fn train_budget_picks_a_schedule_that_the_run_records() {
    let dir = unique_temp("budget");
    let d = dir.to_str().unwrap();
    assert_input_error(
        &["train", "--out", d, "--budget", "bogus"],
        "invalid value 'bogus' for '--budget <BUDGET>'",
    );
    assert_input_error(
        &["train", "--out", d, "--budget", "bogus"],
        "[possible values: paper, long]",
    );
    assert_input_error(
        &[
            "experiment",
            "--methods",
            "ours",
            "--seeds",
            "1",
            "--out",
            d,
            "--budget",
            "Long",
        ],
        "[possible values: paper, long]",
    );
    assert_input_error(&["train", "--resume", d, "--budget", "long"], "--budget");
    assert!(!dir.exists(), "refused before anything is written");
    // `long`'s file under `--episodes` and `--set`: recorded in config.toml and the spec.
    let out = tiny_train(
        &dir,
        "1",
        &["--budget", "long", "--set", "train.eval_every=7"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("\nbudget = \"long\"\n"), "{config}");
    let spec = checkpoint_spec(&dir);
    assert_eq!(spec["budget"], "long");
    let train = &spec["learn"]["train"];
    assert_eq!(train["episodes"], 1, "--episodes wins over the budget");
    assert_eq!(train["eval_every"], 7, "--set wins over the budget");
    assert_eq!(train["fixed_layout"], false, "the budget's value");
    assert_eq!(
        spec["game"]["macro_actions"]["targeted"], true,
        "the budget's game value"
    );
    assert_eq!(spec["game"]["perception"]["obs_time"], true);
    assert!(
        (train["eps_anneal"].as_f64().unwrap() - 0.5).abs() < 1e-6,
        "long keeps the paper's epsilon schedule"
    );
    // A resume keeps the run's budget.
    let out = swarm(&["train", "--resume", d, "--episodes", "2", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("\nbudget = \"long\"\n"), "{config}");
    assert_eq!(checkpoint_spec(&dir)["budget"], "long");
    // The default is `paper`: learning.md's schedule.
    let paper = unique_temp("budget-paper");
    let out = tiny_train(&paper, "1", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let spec = checkpoint_spec(&paper);
    assert_eq!(spec["budget"], "paper");
    assert_eq!(spec["learn"]["train"]["fixed_layout"], true);
    std::fs::remove_dir_all(dir).ok();
    std::fs::remove_dir_all(paper).ok();
}

/// A fresh temp path (not created) unique to this process and call.
fn unique_temp(name: &str) -> std::path::PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("swarm-cli-{name}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A tiny V4 training into `dir` (checkpoint every episode), with `extra` flags.
fn tiny_train(dir: &std::path::Path, episodes: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "train",
        "--scenario",
        "v4",
        "--episodes",
        episodes,
        "--seed",
        "7",
        "--out",
        dir.to_str().unwrap(),
        "--json",
        "--set",
        "train.checkpoint_every=1",
    ];
    args.extend_from_slice(TINY);
    args.extend_from_slice(extra);
    swarm(&args)
}

/// The episode column of metrics.csv, after checking its header.
fn metric_episodes(dir: &std::path::Path) -> Vec<u64> {
    csv_episodes(
        dir,
        "metrics.csv",
        "episode,return,outcome,epsilon,loss,decisions,seconds",
    )
}

/// The episode column of a run's CSV file, after checking its header.
fn csv_episodes(dir: &std::path::Path, name: &str, header: &str) -> Vec<u64> {
    let csv = std::fs::read_to_string(dir.join(name)).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(header));
    lines
        .map(|l| {
            l.split(',')
                .next()
                .and_then(|e| e.parse().ok())
                .unwrap_or_else(|| panic!("bad row `{l}` in\n{csv}"))
        })
        .collect()
}

fn checkpoint_spec(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("checkpoint/spec.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn train_refuses_a_non_empty_out_unless_forced() {
    let dir = unique_temp("force");
    let d = dir.to_str().unwrap();
    let out = tiny_train(&dir, "2", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(metric_episodes(&dir), [0, 1]);
    // A second run into the same folder would replace the first: refused.
    let out = tiny_train(&dir, "1", &[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(
        err.contains(d) && err.contains(&format!("--resume {d}")) && err.contains("--force"),
        "{err}"
    );
    assert_eq!(metric_episodes(&dir), [0, 1], "the first run is untouched");
    // Any other file makes a folder non-empty too.
    let other = unique_temp("force-other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    assert_eq!(tiny_train(&other, "1", &[]).status.code(), Some(2));
    // --force replaces the run: the new run's files only.
    let out = tiny_train(&dir, "1", &["--force"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(metric_episodes(&dir), [0]);
    assert_eq!(checkpoint_spec(&dir)["learn"]["train"]["episodes"], 1);
    let progress = std::fs::read_to_string(dir.join("checkpoint/progress.json")).unwrap();
    let progress: serde_json::Value = serde_json::from_str(&progress).unwrap();
    assert_eq!(progress["episode"], 1);
    // --force is for a new run only.
    assert_input_error(&["train", "--resume", d, "--force"], "--force");
    std::fs::remove_dir_all(dir).ok();
    std::fs::remove_dir_all(other).ok();
}

#[cfg(unix)]
#[test]
fn sigterm_checkpoints_and_resume_keeps_each_episode_once() {
    let dir = unique_temp("sigterm");
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "train",
        "--scenario",
        "v4",
        "--episodes",
        "100000",
        "--seed",
        "9",
        "--out",
        d,
        "--json",
        "--set",
        "train.checkpoint_every=100000",
        "--set",
        "train.eval_every=1",
        "--set",
        "train.eval_episodes=1",
    ];
    args.extend_from_slice(TINY);
    let child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let started = std::time::Instant::now();
    loop {
        let rows = std::fs::read_to_string(dir.join("metrics.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if rows >= 2 {
            break;
        }
        assert!(
            started.elapsed().as_secs() < 300,
            "no two episodes in 300 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(
        err.contains("stopped by SIGTERM") && err.contains(&format!("--resume {d}")),
        "{err}"
    );
    // It finished the episode in progress and checkpointed there: the rows match.
    let lines = json_lines(&out);
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["stopped"], "SIGTERM");
    let stopped_at = summary["episodes"].as_u64().unwrap();
    let rows = metric_episodes(&dir);
    assert!(stopped_at >= 2);
    assert_eq!(rows, (0..stopped_at).collect::<Vec<_>>());
    // One evaluation after each episode, numbered by the episodes trained by then.
    assert_eq!(
        csv_episodes(
            &dir,
            "evals.csv",
            "episode,win_rate,return_mean,draw_rate,loss_rate"
        ),
        (1..=stopped_at).collect::<Vec<_>>()
    );
    let progress = std::fs::read_to_string(dir.join("checkpoint/progress.json")).unwrap();
    let progress: serde_json::Value = serde_json::from_str(&progress).unwrap();
    assert_eq!(progress["episode"], stopped_at);
    // A crash after the checkpoint (a kill -9, a power cut) leaves rows of episodes the
    // resume plays again, and maybe half a row: append both.
    let mut csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    csv.push_str(&format!("{stopped_at},1.5,win,0.5,0.25,12,0.010\n"));
    csv.push_str(&format!("{},1.5,w", stopped_at + 1));
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
    let mut evals = std::fs::read_to_string(dir.join("evals.csv")).unwrap();
    evals.push_str(&format!(
        "{},1,2,0,0\n{},0.",
        stopped_at + 1,
        stopped_at + 2
    ));
    std::fs::write(dir.join("evals.csv"), evals).unwrap();
    let total = stopped_at + 2;
    let t = total.to_string();
    let out = swarm(&["train", "--resume", d, "--episodes", &t, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["resumed_at"], stopped_at);
    assert_eq!(summary["trained"], 2);
    assert_eq!(summary["episodes"], total);
    assert_eq!(metric_episodes(&dir), (0..total).collect::<Vec<_>>());
    assert_eq!(
        csv_episodes(
            &dir,
            "evals.csv",
            "episode,win_rate,return_mean,draw_rate,loss_rate"
        ),
        (1..=total).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn resume_applies_the_keys_that_may_change_and_refuses_the_rest() {
    let dir = unique_temp("resume-set");
    let d = dir.to_str().unwrap();
    let out = tiny_train(&dir, "2", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lr = checkpoint_spec(&dir)["learn"]["train"]["lr"]
        .as_f64()
        .unwrap();
    assert_ne!(lr, 0.0025);
    assert_input_error(
        &["train", "--resume", d, "--set", "network.d=32"],
        "`--set network.d=32`: cannot change on resume (the networks and buffer were built with it); keys that may change: train.episodes, train.lr",
    );
    assert_input_error(
        &["train", "--resume", d, "--set", "combat.rho_a=5"],
        "`--set combat.rho_a=5`: cannot change on resume",
    );
    assert_input_error(
        &["train", "--resume", d, "--set", "train.nope=1"],
        "unknown config key `train.nope`",
    );
    assert_input_error(
        &["train", "--resume", d, "--set", "train.lr=-1"],
        "`train.lr` = -1 is out of range",
    );
    // A run cannot be shortened below what its checkpoint has done.
    assert_input_error(
        &["train", "--resume", d, "--episodes", "1"],
        "`--episodes 1`: the checkpoint has done 2 episodes already",
    );
    // Nothing was trained or cut by the refusals.
    assert_eq!(metric_episodes(&dir), [0, 1]);
    // An allowed key is applied: the checkpoint's spec and config.toml show it.
    let out = swarm(&[
        "train",
        "--resume",
        d,
        "--episodes",
        "3",
        "--set",
        "train.lr=0.0025",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout.contains("resumed at 2, trained 1, now 3"),
        "{stdout}"
    );
    let spec = checkpoint_spec(&dir);
    assert_eq!(spec["learn"]["train"]["lr"], 0.0025);
    assert_eq!(spec["learn"]["train"]["episodes"], 3);
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("lr = 0.0025"), "{config}");
    assert!(
        config.contains(&format!(
            "# changed on resume at episode 2: train.lr {lr} -> 0.0025"
        )),
        "{config}"
    );
    // The checkpoint folder itself is accepted too, as `eval --checkpoint` accepts it.
    let ckpt = dir.join("checkpoint");
    let out = swarm(&[
        "train",
        "--resume",
        ckpt.to_str().unwrap(),
        "--episodes",
        "4",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines[0]["episode"], 3);
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["resumed_at"], 3);
    assert_eq!(summary["trained"], 1);
    assert_eq!(summary["episodes"], 4);
    assert_eq!(metric_episodes(&dir), [0, 1, 2, 3]);
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("train.lr"), "the history is kept: {config}");
    assert_eq!(checkpoint_spec(&dir)["learn"]["train"]["lr"], 0.0025);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn resume_and_eval_name_a_missing_folder_and_a_folder_without_a_checkpoint() {
    let missing = unique_temp("missing");
    let m = missing.to_str().unwrap();
    assert_input_error(&["train", "--resume", m], &format!("`{m}` does not exist"));
    assert_input_error(
        &["eval", "--checkpoint", m],
        &format!("`{m}` does not exist"),
    );
    let empty = unique_temp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = empty.to_str().unwrap();
    assert_input_error(&["train", "--resume", e], "not a checkpoint folder");
    assert_input_error(&["eval", "--checkpoint", e], "not a checkpoint folder");
    std::fs::remove_dir_all(empty).ok();
}

#[test]
fn clap_errors_keep_their_tips_and_possible_values_on_one_line() {
    assert_input_error(
        &["train", "--episode", "3"],
        "tip: a similar argument exists: '--episodes'",
    );
    assert_input_error(
        &["eval", "--checkpoint", "x", "--layout", "Fresh"],
        "[possible values: fresh, train]",
    );
    // clap has no tip of its own here: `swarm` adds one.
    assert_input_error(
        &["train", "--seed", "-3"],
        "unexpected argument '-3' found; tip: '-3' was read as a flag, not as the value of '--seed' (negative values are not accepted)",
    );
    // Missing arguments are still named.
    assert_input_error(&["train"], "--out");
}

#[test]
fn toml_errors_name_the_file_line_and_column() {
    let dir = unique_temp("toml");
    std::fs::create_dir_all(&dir).unwrap();
    let profile = dir.join("bad.toml");
    std::fs::write(&profile, "[world]\nepisode_steps = 40\nradius = = 2\n").unwrap();
    let p = profile.to_str().unwrap();
    assert_input_error(&["sim", "--profile", p], &format!("{p}:3:10: invalid TOML"));
    let map = dir.join("map.toml");
    std::fs::write(&map, "name = \"m\"\nwidth = 10.0\nheight = 10.0 10\n").unwrap();
    let m = map.to_str().unwrap();
    assert_input_error(&["sim", "--map", m], &format!("{m}:3:10: invalid TOML"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bound_json_counts_the_layouts_of_swarm_eval() {
    let args = [
        "bound",
        "--scenario",
        "v4",
        "--episodes",
        "5",
        "--batches",
        "1",
        "--tries",
        "20",
        "--json",
    ];
    let out = swarm(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1, "exactly one line");
    let l = &lines[0];
    assert_keys(
        l,
        &["won", "drawn", "lost", "tries", "layouts", "win_share"],
    );
    let count = |k: &str| l[k].as_u64().unwrap();
    assert_eq!(count("won") + count("drawn") + count("lost"), 5);
    assert_eq!((count("layouts"), count("tries")), (5, 20));
    assert_eq!(l["win_share"].as_f64().unwrap(), count("won") as f64 / 5.0);
    // The layouts of `swarm eval --episodes 5 --batches 1 --seed 0`, as the library
    // plays them.
    use swarm_sim::yardstick::{bound_layouts, protocol_seeds, LayoutBound, Tally};
    let sc = swarm_sim::scenario_from("v4", "paper", None, &[]).unwrap();
    let env = swarm_sim::Env::new(sc, swarm_sim::EnvOptions::default()).unwrap();
    let found = bound_layouts(&env, &protocol_seeds(0, 5, 1), 20, |_| {}).unwrap();
    let tally: Tally = found.iter().map(LayoutBound::best).collect();
    assert_eq!(
        (count("won"), count("drawn"), count("lost")),
        (tally.wins, tally.draws, tally.losses)
    );
    // Any thread count gives the same line.
    let one = swarm(&[&args[..], &["--threads", "1"]].concat());
    assert_eq!(json_lines(&one), lines);
    let human = swarm(&["bound", "--episodes", "2", "--batches", "1", "--tries", "2"]);
    assert!(human.status.success(), "{}", stderr(&human));
    let text = String::from_utf8_lossy(&human.stdout);
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(text.contains("bound on 2 layouts"), "{text}");
}

#[test]
fn bad_bound_input_exits_with_2_and_one_line() {
    assert_input_error(&["bound", "--tries", "0"], "--tries");
    assert_input_error(&["bound", "--episodes", "0"], "--episodes");
    assert_input_error(&["bound", "--scenario", "x4"], "unknown scenario `x4`");
    assert_input_error(
        &["bound", "--set", "combat.rho_x=3"],
        "unknown config key `combat.rho_x`",
    );
    assert_input_error(
        &["bound", "--episodes", "1000000", "--batches", "1000"],
        "more than 10000000 layouts",
    );
}

/// The leaves of a JSON tree by dotted key (an array is one leaf).
fn leaf_keys(value: &serde_json::Value, prefix: &str, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_keys(v, &key, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

fn config_show_json(extra: &[&str]) -> Vec<serde_json::Value> {
    let mut args = vec!["config", "show", "--json"];
    args.extend_from_slice(extra);
    let out = swarm(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out.stderr.is_empty(), "{}", stderr(&out));
    json_lines(&out)
}

#[test]
fn config_show_lists_every_key_with_its_default_range_and_meaning() {
    let rows = config_show_json(&[]);
    let get = |key: &str| {
        rows.iter()
            .find(|r| r["key"] == key)
            .unwrap_or_else(|| panic!("{key} is not listed"))
    };
    let rho_a = get("combat.rho_a");
    assert_eq!(rho_a["allowed"], "(0, 10000]");
    assert_eq!(rho_a["default"], 6.0);
    assert_eq!(rho_a["config"], "game");
    assert_eq!(rho_a["meaning"], "attack radius rho_a, m");
    assert_eq!(get("train.lr")["allowed"], "(0, 1]");
    assert_eq!(get("train.lr")["default"], 0.0005);
    assert_eq!(get("train.lr")["config"], "learn");
    let variants = |key: &str| -> Vec<String> {
        let allowed = get(key)["allowed"].as_str().unwrap().to_string();
        allowed.split(" | ").map(str::to_string).collect()
    };
    assert_eq!(
        variants("method.mixer"),
        ["transformer", "qmix", "none", "central"]
    );
    assert_eq!(
        variants("macro_actions.timing"),
        ["event", "sync", "primitive"]
    );
    assert_eq!(variants("perception.obs_reload"), ["true", "false"]);
    assert_eq!(
        get("macro_actions.primitive_speeds")["default"],
        serde_json::json!([0.0, 0.5, 1.0])
    );
    for r in &rows {
        assert_keys(r, &["key", "default", "allowed", "meaning", "config"]);
        let meaning = r["meaning"].as_str().unwrap();
        assert!(
            !meaning.trim().is_empty(),
            "no meaning (add a # comment to its TOML line): {r}"
        );
        assert!(!r["allowed"].as_str().unwrap().is_empty(), "{r}");
    }
    // Exactly the leaf keys of the two resolved configs, each once.
    let game = serde_json::to_value(swarm_sim::GameConfig::paper()).unwrap();
    let learn = swarm_learn::config::LearnConfig::load("ours", &[]).unwrap();
    let lowlevel = swarm_learn::lowlevel::LowLevelConfig::load(&[]).unwrap();
    let (mut game_keys, mut learn_keys, mut lowlevel_keys) = (Vec::new(), Vec::new(), Vec::new());
    leaf_keys(&game, "", &mut game_keys);
    leaf_keys(&serde_json::to_value(&learn).unwrap(), "", &mut learn_keys);
    leaf_keys(
        &serde_json::to_value(&lowlevel).unwrap(),
        "",
        &mut lowlevel_keys,
    );
    assert_eq!(
        rows.len(),
        game_keys.len() + learn_keys.len() + lowlevel_keys.len()
    );
    let listed = |config: &str| {
        let mut keys: Vec<String> = rows
            .iter()
            .filter(|r| r["config"] == config)
            .map(|r| r["key"].as_str().unwrap().to_string())
            .collect();
        keys.sort();
        keys
    };
    game_keys.sort();
    learn_keys.sort();
    lowlevel_keys.sort();
    assert_eq!(listed("game"), game_keys);
    assert_eq!(listed("learn"), learn_keys);
    assert_eq!(listed("lowlevel"), lowlevel_keys);
    assert_eq!(get("maddpg.gamma")["allowed"], "[0, 1]");
    assert_eq!(get("maddpg.warmup")["allowed"], "planner | random");
    // Every listed key is one that `--set` takes, and its listed default is accepted.
    for r in &rows {
        let assignment = format!("{}={}", r["key"].as_str().unwrap(), r["default"]);
        let ok = if r["config"] == "game" {
            swarm_sim::GameConfig::load("paper", std::slice::from_ref(&assignment)).map(drop)
        } else if r["config"] == "lowlevel" {
            swarm_learn::lowlevel::LowLevelConfig::load(std::slice::from_ref(&assignment)).map(drop)
        } else {
            swarm_learn::config::LearnConfig::load("ours", std::slice::from_ref(&assignment))
                .map(drop)
        };
        assert!(ok.is_ok(), "--set {assignment}: {ok:?}");
    }
}

#[test]
fn config_show_follows_the_method_and_profile_and_prints_a_table() {
    let rows = config_show_json(&["--method", "smarl", "--profile", "seed"]);
    let default = |key: &str| rows.iter().find(|r| r["key"] == key).unwrap()["default"].clone();
    assert_eq!(default("method.mixer"), "qmix");
    // As in `swarm train`: the method's timing is the game's.
    assert_eq!(default("macro_actions.timing"), "primitive");
    let seed = swarm_sim::GameConfig::load("seed", &[]).unwrap();
    assert_eq!(default("world.map"), seed.world.map.as_str());

    let out = swarm(&["config", "show"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("combat.rho_a "))
        .unwrap_or_else(|| panic!("no combat.rho_a line: {text}"));
    let cols: Vec<&str> = line
        .split("  ")
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .collect();
    assert_eq!(
        cols,
        [
            "combat.rho_a",
            "6.0",
            "(0, 10000]",
            "attack radius rho_a, m"
        ]
    );
    for section in [
        "[world]",
        "[combat]",
        "[macro_actions]",
        "[method]",
        "[train]",
    ] {
        assert_eq!(
            text.lines().filter(|l| *l == section).count(),
            1,
            "{section}: {text}"
        );
    }
    // One line per key (indented), besides titles, column headers, sections and the note.
    let key_lines = text
        .lines()
        .filter(|l| l.starts_with("  ") && !l.starts_with("  KEY "))
        .count();
    assert_eq!(key_lines, config_show_json(&[]).len(), "{text}");

    assert_input_error(
        &["config", "show", "--profile", "nope"],
        "unknown profile `nope`",
    );
    assert_input_error(
        &["config", "show", "--method", "nope"],
        "unknown method `nope`",
    );
}

#[test]
fn train_lowlevel_writes_a_pilot_that_sim_eval_and_train_drive_with() {
    let dir = unique_temp("pilot");
    let d = dir.to_str().unwrap();
    let small = [
        "--set",
        "task.steps=50",
        "--set",
        "maddpg.warmup_steps=40",
        "--set",
        "maddpg.batch=16",
        "--set",
        "maddpg.hidden=16",
        "--set",
        "maddpg.critic_hidden=16",
        "--set",
        "eval.episodes=1",
    ];
    let mut args = vec![
        "train-lowlevel",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
        d,
        "--json",
    ];
    args.extend_from_slice(&small);
    let out = swarm(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3, "two episodes and a summary");
    assert_keys(
        &lines[0],
        &[
            "episode",
            "env_steps",
            "updates",
            "success_rate",
            "collisions_per_robot_minute",
        ],
    );
    let report = &lines[2]["summary"]["report"];
    for who in ["planner", "learned", "untrained"] {
        assert_keys(
            &report[who],
            &[
                "success_rate",
                "time_to_goal_s",
                "collisions_per_robot_minute",
                "goals",
            ],
        );
    }
    assert!(dir.join("pilot.json").exists() && dir.join("actor.bpk").exists());

    // The pilot drives battles in `sim`, `eval-lowlevel` and a training run.
    let set = format!("lowlevel=learned:{d}");
    let out = swarm(&["sim", "--episodes", "1", "--json", "--set", &set]);
    assert!(out.status.success(), "{}", stderr(&out));
    let lowlevel = format!("learned:{d}");
    let out = swarm(&[
        "eval-lowlevel",
        "--lowlevel",
        &lowlevel,
        "--episodes",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let line = &json_lines(&out)[0];
    assert_eq!(line["lowlevel"], lowlevel.as_str());
    assert_keys(
        &line["report"],
        &["success_rate", "collisions_per_robot_minute"],
    );
    let run = unique_temp("pilot-run");
    let out = tiny_train(&run, "1", &["--set", &set]);
    assert!(out.status.success(), "{}", stderr(&out));
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains(&format!("lowlevel = \"learned:{d}\"")),
        "{config}"
    );

    // Bad input: a missing or broken pilot folder, a bad switch value, bad flags.
    assert_input_error(
        &["sim", "--set", "lowlevel=learned:/no/such/pilot"],
        "/no/such/pilot",
    );
    assert_input_error(&["sim", "--set", "lowlevel=mlp"], "`lowlevel`");
    assert_input_error(
        &["eval-lowlevel", "--lowlevel", "learned:/no/such/pilot"],
        "/no/such/pilot",
    );
    assert_input_error(
        &[
            "train",
            "--episodes",
            "1",
            "--out",
            run.join("x").to_str().unwrap(),
            "--set",
            "lowlevel=learned:/no/such/pilot",
        ],
        "/no/such/pilot",
    );
    assert_input_error(
        &["train-lowlevel", "--episodes", "0", "--out", d],
        "--episodes",
    );
    assert_input_error(
        &[
            "train-lowlevel",
            "--episodes",
            "1",
            "--out",
            d,
            "--set",
            "maddpg.gamma=2",
        ],
        "maddpg.gamma",
    );
    assert_input_error(
        &[
            "train-lowlevel",
            "--episodes",
            "1",
            "--out",
            d,
            "--set",
            "maddpg.nosuch=2",
        ],
        "maddpg.nosuch",
    );
    assert_input_error(&["train-lowlevel", "--episodes", "1"], "--out");
    std::fs::write(dir.join("pilot.json"), "{").unwrap();
    assert_input_error(&["sim", "--set", &set], "pilot.json");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&run);
}
