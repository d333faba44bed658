//! The named training budgets (learning.md, "Budgets"): `paper` resolves to exactly
//! learning.md's schedule, `long` to the values of its file and of the README's
//! table, `--set` overrides beat a budget, and specs and grids written before budgets
//! existed read back as `paper`.

use swarm_learn::config::{
    budget_names, Budget, LearnConfig, Opponent, SequenceStart, TargetUpdate, TrainConfig, BUDGETS,
    PRESETS,
};
use swarm_learn::eval::Seeds;
use swarm_learn::experiment::Grid;
use swarm_learn::RunSpec;

/// learning.md's training schedule ("Training schedule"), written out value by value.
fn learning_md_schedule() -> TrainConfig {
    TrainConfig {
        episodes: 90,
        gamma: 0.99,
        gamma_tau: true,
        td_lambda: 0.0,
        batch: 8,
        seq_len: 10,
        start: SequenceStart::Uniform,
        burn_in: 0,
        overlap_acting: false,
        lr: 0.0005,
        lr_end_share: 1.0,
        grad_clip: 10.0,
        target_update: TargetUpdate::Soft,
        target_tau: 0.01,
        target_hard_every: 200,
        eps_start: 1.0,
        eps_end: 0.05,
        eps_anneal: 0.5,
        updates_per_episode: 8,
        agent_loss_weight: 1.0,
        lookahead_share: 0.0,
        lookahead_weight: 1.0,
        rule_weight: 0.0,
        rule_margin: 0.8,
        rule_escape_share: 0.5,
        reward_scale: 0.1,
        buffer_episodes: 5000,
        opponent: Opponent::Expert,
        fixed_layout: true,
        checkpoint_every: 10,
        eval_every: 10,
        eval_episodes: 20,
    }
}

/// What `learn/configs/budgets/long.toml` documents.
fn long_schedule() -> TrainConfig {
    TrainConfig {
        episodes: 300,
        fixed_layout: false,
        eval_every: 30,
        ..learning_md_schedule()
    }
}

#[test]
fn paper_is_learning_mds_schedule_and_changes_no_default() {
    let paper = LearnConfig::load_with("ours", Budget::Paper, &[]).unwrap();
    assert_eq!(paper.train, learning_md_schedule());
    let n = &paper.network;
    assert_eq!((n.d, n.heads, n.blocks, n.ff), (64, 4, 2, 128));
    assert_eq!((n.qmix_embed, n.hypernet), (32, 64));
    for (name, _) in PRESETS {
        assert_eq!(
            LearnConfig::load_with(name, Budget::Paper, &[]).unwrap(),
            LearnConfig::load(name, &[]).unwrap(),
            "{name}: `paper` is the defaults"
        );
    }
}

#[test]
fn long_resolves_to_its_documented_values_on_every_preset() {
    for (name, components) in PRESETS {
        let long = LearnConfig::load_with(name, Budget::Long, &[]).unwrap();
        let paper = LearnConfig::load(name, &[]).unwrap();
        assert_eq!(long.train, long_schedule(), "{name}");
        assert_eq!(long.method, *components, "{name}: the preset's row is kept");
        assert_eq!(
            long.network, paper.network,
            "{name}: only train. keys change"
        );
    }
}

#[test]
fn a_set_override_beats_the_budget() {
    let sets = [
        "train.episodes=7".to_string(),
        "train.fixed_layout=true".to_string(),
    ];
    let cfg = LearnConfig::load_with("ours", Budget::Long, &sets).unwrap();
    assert_eq!(
        cfg.train,
        TrainConfig {
            episodes: 7,
            fixed_layout: true,
            ..long_schedule()
        }
    );
    // Through a run spec too (its learning overrides are split from the game's).
    let spec = RunSpec::with_budget(
        "ours",
        "v4",
        "paper",
        Budget::Long,
        0,
        &[
            "train.eval_every=5".to_string(),
            "combat.rho_a=5".to_string(),
        ],
    )
    .unwrap();
    assert_eq!(spec.budget, Budget::Long);
    assert_eq!(spec.learn.train.eval_every, 5);
    assert_eq!(spec.learn.train.episodes, 300);
}

#[test]
fn budget_files_hold_only_train_keys() {
    for b in BUDGETS {
        let table: toml::Table = b.toml().parse().unwrap();
        let sections: Vec<&String> = table.keys().collect();
        assert_eq!(
            sections,
            ["train"],
            "{}: plain values under train.",
            b.name()
        );
    }
}

#[test]
fn names_parse_and_unknown_ones_are_refused_with_the_list() {
    assert_eq!(budget_names(), ["paper", "long"]);
    for b in BUDGETS {
        assert_eq!(b.name().parse::<Budget>().unwrap(), *b);
        assert_eq!(serde_json::to_value(b).unwrap(), b.name());
    }
    assert_eq!(Budget::default(), Budget::Paper);
    let e = "bogus".parse::<Budget>().unwrap_err().to_string();
    assert!(e.contains("bogus") && e.contains("paper, long"), "{e}");
}

#[test]
fn specs_and_grids_from_before_budgets_read_as_paper() {
    let spec = RunSpec::with_budget("ours", "v4", "paper", Budget::Long, 0, &[]).unwrap();
    let mut json = serde_json::to_value(&spec).unwrap();
    assert_eq!(json["budget"], "long");
    json.as_object_mut().unwrap().remove("budget");
    let old: RunSpec = serde_json::from_value(json).unwrap();
    assert_eq!(old.budget, Budget::Paper);

    let grid = Grid {
        methods: vec!["ours".into()],
        scenarios: vec!["v4".into()],
        seeds: 1,
        episodes: 3,
        budget: Budget::Long,
        eval: Seeds {
            episodes: 1,
            batches: 1,
            seed: 1000,
        },
        profile: "paper".into(),
        overrides: vec![],
        bound_tries: 0,
    };
    let spec = grid.spec("ours", "v4", 2).unwrap();
    assert_eq!(spec.budget, Budget::Long);
    assert_eq!(spec.learn.train.episodes, 3, "the grid's episodes win");
    assert!(!spec.learn.train.fixed_layout, "the rest is the budget's");
    let mut json = serde_json::to_value(&grid).unwrap();
    json.as_object_mut().unwrap().remove("budget");
    let old: Grid = serde_json::from_value(json).unwrap();
    assert_eq!(old.budget, Budget::Paper);
}

/// The README's budget table (`| `train.KEY` | paper | long | meaning |`) states every
/// key `long.toml` sets, with the values both budgets resolve to.
#[test]
fn the_readme_table_matches_the_budget_files() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md at the workspace root");
    let section = readme
        .split("\n### Budgets\n")
        .nth(1)
        .expect("README.md has a `### Budgets` section");
    let paper = toml::Value::try_from(LearnConfig::load("ours", &[]).unwrap()).unwrap();
    let long =
        toml::Value::try_from(LearnConfig::load_with("ours", Budget::Long, &[]).unwrap()).unwrap();
    let mut keys = Vec::new();
    for line in section.lines().take_while(|l| !l.starts_with('#')) {
        let Some(rest) = line.strip_prefix("| `train.") else {
            continue;
        };
        let cells: Vec<&str> = rest.split('|').map(str::trim).collect();
        let key = cells[0].trim_end_matches('`');
        let cell = |i: usize| -> toml::Value {
            let t: toml::Table = format!("v = {}", cells[i]).parse().unwrap();
            t["v"].clone()
        };
        let resolved = |v: &toml::Value| v["train"][key].clone();
        // f32 values widen to f64 on the way to TOML (0.3 -> 0.30000001...).
        let same = |a: toml::Value, b: toml::Value| match (a.as_float(), b.as_float()) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-6,
            _ => a == b,
        };
        assert!(
            same(cell(1), resolved(&paper)),
            "README: paper's train.{key}"
        );
        assert!(same(cell(2), resolved(&long)), "README: long's train.{key}");
        keys.push(key.to_string());
    }
    let file: toml::Table = Budget::Long.toml().parse().unwrap();
    let mut in_file: Vec<String> = file["train"].as_table().unwrap().keys().cloned().collect();
    in_file.sort();
    keys.sort();
    assert_eq!(
        keys, in_file,
        "the README lists exactly the keys of long.toml"
    );
}
