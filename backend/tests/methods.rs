//! The methods and yardsticks from the command line: `swarm presets --json` is the
//! component table; `swarm eval --policy` plays a built-in blue on exactly the layouts
//! of `swarm eval --checkpoint` (checked against independent loops over the game);
//! `--record` writes every evaluation battle; `swarm experiment` refuses bad grids with
//! exit code 2.

use std::process::{Command, Output};
use swarm_sim::batch::episode_seed;
use swarm_sim::rollout::{play_episode, play_out, preferred, BlueKind};
use swarm_sim::{scenario_from, Env, EnvOptions, MacroAction, Observation};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn json(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

fn temp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-methods-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const CHASE: [MacroAction; 4] = [
    MacroAction::Chase,
    MacroAction::Support,
    MacroAction::Search,
    MacroAction::Escape,
];

#[test]
fn presets_json_is_the_component_table() {
    let out = swarm(&["presets", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rows = json(&out);
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "ours",
            "smarl",
            "fc_hmarl",
            "fd_hmarl",
            "ctde_hmarl",
            "no_edm",
            "no_ess",
            "no_ta",
            "no_tc"
        ]
    );
    for r in &rows {
        let keys: Vec<&String> = r.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 5, "{r}");
        for k in ["name", "timing", "experience", "actor", "mixer"] {
            assert!(r[k].is_string(), "{k} in {r}");
        }
    }
    assert_eq!(
        rows[1],
        serde_json::json!({"name": "smarl", "timing": "primitive", "experience": "per_step", "actor": "mlp_gru", "mixer": "qmix"})
    );
    assert_eq!(
        rows[2],
        serde_json::json!({"name": "fc_hmarl", "timing": "event", "experience": "ess", "actor": "none", "mixer": "central"})
    );
}

/// The outcomes of `swarm eval --policy P` on V4, 2 batches of 5, seed 1000.
fn eval_outcomes(policy: &str) -> Vec<String> {
    let out = swarm(&[
        "eval",
        "--policy",
        policy,
        "--scenario",
        "v4",
        "--episodes",
        "5",
        "--batches",
        "2",
        "--seed",
        "1000",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let line = &json(&out)[0];
    for k in [
        "win_rate_mean",
        "win_rate_std",
        "return_mean",
        "return_std",
        "draw_rate",
        "loss_rate",
        "kills_mean",
        "deaths_mean",
        "macro_action_shares",
    ] {
        assert!(line.get(k).is_some(), "{k} missing in {line}");
    }
    line["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap().to_string())
        .collect()
}

/// The protocol's layouts: episode e of batch b plays `episode_seed(seed, b + 1, e)`.
fn layouts() -> Vec<u64> {
    (0..2)
        .flat_map(|b| (0..5).map(move |e| episode_seed(1000, b + 1, e)))
        .collect()
}

#[test]
fn eval_policy_chase_replays_the_heuristic_on_the_same_layouts() {
    // The `heuristic` example's loop: rollout::play_episode with the preference 3201.
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let expected: Vec<String> = layouts()
        .into_iter()
        .map(|s| {
            let (summary, _) = play_episode(&sc, BlueKind::Prefer(CHASE), 0, s, false).unwrap();
            summary.outcome.name().to_string()
        })
        .collect();
    assert_eq!(eval_outcomes("chase"), expected);
}

#[test]
fn eval_policy_rule_replays_the_distilled_rule_on_the_same_layouts() {
    // The `distill` example's `early:100`, written out: always chase, but escape in
    // the first 100 steps when the cosine towards the nearest seen enemy exceeds 0.7.
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let rule = |env: &Env, obs: &Observation| -> Vec<Option<MacroAction>> {
        let w = env.world();
        (0..obs.must_decide.len())
            .map(|i| {
                obs.must_decide[i].then(|| {
                    let me = &w.robots[i];
                    let nearest = w
                        .seen_enemies(i)
                        .map(|j| (w.dist(i, j), j))
                        .min_by(|a, b| a.0.total_cmp(&b.0));
                    let aim = nearest.map_or(0.0, |(d, j)| {
                        me.forward().dot(&((w.robots[j].p - me.p) / d.max(1e-6)))
                    });
                    if obs.avail[i][MacroAction::Escape.index()] && env.steps() <= 100 && aim > 0.7
                    {
                        MacroAction::Escape
                    } else {
                        preferred(&CHASE, &obs.avail[i])
                    }
                })
            })
            .collect()
    };
    let expected: Vec<String> = layouts()
        .into_iter()
        .map(|s| {
            let mut env = Env::new(sc.clone(), EnvOptions::default()).unwrap();
            let obs = env.reset(s).unwrap();
            let first = rule(&env, &obs);
            play_out(&mut env, &first, rule)
                .unwrap()
                .0
                .name()
                .to_string()
        })
        .collect();
    assert_eq!(eval_outcomes("rule"), expected);
}

#[test]
fn eval_records_every_battle_of_a_policy_or_a_checkpoint() {
    let rec = temp("record");
    let out = swarm(&[
        "eval",
        "--policy",
        "chase",
        "--scenario",
        "v4",
        "--episodes",
        "3",
        "--batches",
        "1",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let files: Vec<_> = (0..3)
        .map(|k| rec.join(format!("episode-{k:05}.json")))
        .collect();
    for f in &files {
        let rec = swarm_sim::Recording::from_json(&std::fs::read_to_string(f).unwrap()).unwrap();
        assert_eq!(rec.n, 4);
        assert!(rec.frames.len() > 1);
        assert!(rec.outcome.is_some());
    }
    // A trained checkpoint records the same way.
    let run = temp("record-run");
    let out = swarm(&[
        "train",
        "--method",
        "ctde_hmarl",
        "--scenario",
        "v4",
        "--episodes",
        "2",
        "--out",
        run.to_str().unwrap(),
        "--set",
        "train.eval_every=0",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rec2 = temp("record2");
    let out = swarm(&[
        "eval",
        "--checkpoint",
        run.to_str().unwrap(),
        "--episodes",
        "2",
        "--batches",
        "1",
        "--record",
        rec2.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(rec2.join("episode-00001.json").exists());
    for d in [rec, run, rec2] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn every_preset_trains_from_the_command_line() {
    for m in ["smarl", "fc_hmarl", "fd_hmarl", "no_ess"] {
        let run = temp(&format!("train-{m}"));
        let out = swarm(&[
            "train",
            "--method",
            m,
            "--scenario",
            "v4",
            "--episodes",
            "2",
            "--out",
            run.to_str().unwrap(),
            "--json",
        ]);
        assert!(out.status.success(), "{m}: {}", stderr(&out));
        let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
        assert!(config.contains(&format!("method = \"{m}\"")), "{config}");
        std::fs::remove_dir_all(run).ok();
    }
}

#[test]
fn bad_grids_and_policies_exit_with_code_2() {
    let out_dir = temp("grid");
    let dir = out_dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "experiment",
                "--methods",
                "ours,qmix",
                "--seeds",
                "1",
                "--out",
                dir,
            ],
            "unknown method `qmix`",
        ),
        (
            &[
                "experiment",
                "--methods",
                "ours",
                "--scenarios",
                "v4,x9",
                "--seeds",
                "1",
                "--out",
                dir,
            ],
            "unknown scenario `x9`",
        ),
        (
            &[
                "experiment",
                "--methods",
                "ours",
                "--seeds",
                "0",
                "--out",
                dir,
            ],
            "seed",
        ),
        (
            &[
                "experiment",
                "--methods",
                "ours",
                "--seeds",
                "1",
                "--set",
                "train.lr=7",
                "--out",
                dir,
            ],
            "train.lr",
        ),
        (&["eval", "--policy", "chaser"], "chase"),
        (
            &["eval", "--policy", "chase", "--layout", "train"],
            "--layout train",
        ),
        (
            &[
                "experiment",
                "--methods",
                "ours",
                "--seeds",
                "1",
                "--report-only",
                "--out",
                dir,
            ],
            "no grid.json",
        ),
        (&["eval"], "--checkpoint"),
    ];
    for (args, needle) in cases {
        let out = swarm(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    }
    assert!(!out_dir.exists(), "a refused grid writes nothing");
    // A folder that holds another grid is refused.
    std::fs::create_dir_all(&out_dir).unwrap();
    std::fs::write(out_dir.join("notes.txt"), "mine").unwrap();
    let out = swarm(&[
        "experiment",
        "--methods",
        "ours",
        "--seeds",
        "1",
        "--out",
        dir,
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("not empty"), "{}", stderr(&out));
    std::fs::remove_dir_all(out_dir).ok();
}
