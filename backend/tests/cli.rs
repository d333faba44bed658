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
        ],
    );
    assert_eq!(s["episodes"], 3);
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
        "not a checkpoint folder",
    );
    assert_input_error(
        &["eval", "--checkpoint", "/no/such/run"],
        "not a checkpoint folder",
    );
    std::fs::remove_dir_all(tmp).ok();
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
