//! The named training budgets (learning.md, "Budgets"): `paper` resolves to exactly
//! learning.md's schedule, `long` to the values of its file and of the README's
//! table, `--set` overrides beat a budget, and specs and grids written before budgets
//! existed read back as `paper`.

use swarm_learn::config::{
    budget_names, Actor, Budget, LearnConfig, LookaheadValue, Opponent, SequenceStart,
    TargetUpdate, Timing, TrainConfig, BUDGETS, LEARN_SECTIONS, PRESETS,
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
        lookahead_value: LookaheadValue::Return,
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

/// What `learn/configs/budgets/long.toml` documents (its `train.` values).
fn long_schedule() -> TrainConfig {
    TrainConfig {
        episodes: 600,
        fixed_layout: false,
        updates_per_episode: 4,
        eval_every: 60,
        rule_weight: 3.0,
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
        // The rule margin is the macro level's: SMARL keeps its own (none).
        let expected = match components.timing {
            Timing::Primitive => TrainConfig {
                rule_weight: 0.0,
                ..long_schedule()
            },
            _ => long_schedule(),
        };
        assert_eq!(long.train, expected, "{name}");
        assert_eq!(long.method, *components, "{name}: the preset's row is kept");
        assert_eq!(
            long.network, paper.network,
            "{name}: no network. key changes"
        );
    }
}

/// `long`'s game values reach the run's game config, for the rows that can take them:
/// the time for every row, targeted macro-actions for the rows with the Transformer
/// actor and a macro level; every other game value is the profile's.
#[test]
fn long_sets_its_game_keys_on_the_rows_that_take_them() {
    for (name, components) in PRESETS {
        let paper = RunSpec::new(name, "v4", "paper", 0, &[]).unwrap();
        let long = RunSpec::with_budget(name, "v4", "paper", Budget::Long, 0, &[]).unwrap();
        let tokens =
            components.actor == Actor::Transformer && components.timing != Timing::Primitive;
        assert_eq!(long.game.macro_actions.targeted, tokens, "{name}");
        assert!(long.game.perception.obs_time, "{name}");
        assert!(!paper.game.macro_actions.targeted && !paper.game.perception.obs_time);
        let mut game = long.game.clone();
        game.macro_actions.targeted = false;
        game.perception.obs_time = false;
        assert_eq!(game, paper.game, "{name}: only long's game keys change");
        // The run really trains with them: its actions include the targeted ones.
        let dims = long.dims(&long.scenario().unwrap()).unwrap();
        assert_eq!(dims.targeted, tokens, "{name}");
    }
    // An override beats the budget's game value too.
    let off = [
        "perception.obs_time=false".to_string(),
        "train.rule_weight=0".to_string(),
    ];
    let spec = RunSpec::with_budget("ours", "v4", "paper", Budget::Long, 0, &off).unwrap();
    assert!(!spec.game.perception.obs_time && spec.game.macro_actions.targeted);
    // Without the time the budget's rule margin is refused, by the key that needs it.
    let e = RunSpec::with_budget("ours", "v4", "paper", Budget::Long, 0, &off[..1])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("train.rule_weight") && e.contains("obs_time"),
        "{e}"
    );
    // A row changed by an override takes the budget's keys as that row: `ours` made
    // primitive trains without the rule margin and the targeted actions.
    let primitive = [
        "method.timing=primitive".to_string(),
        "method.experience=per_step".to_string(),
    ];
    let spec = RunSpec::with_budget("ours", "v4", "paper", Budget::Long, 0, &primitive).unwrap();
    assert_eq!(spec.learn.train.rule_weight, 0.0);
    assert!(!spec.game.macro_actions.targeted && spec.game.perception.obs_time);
    // Targeted actions asked for by hand on a row without entity tokens are refused
    // when the run is specified, not when it starts.
    let e = RunSpec::new(
        "fd_hmarl",
        "v4",
        "paper",
        0,
        &["macro_actions.targeted=true".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("macro_actions.targeted") && e.contains("Transformer"),
        "{e}"
    );
}

/// Which budget keys a row takes ([`Components::takes`]).
#[test]
fn a_row_takes_the_keys_of_its_own_levels() {
    let row = |name: &str| PRESETS.iter().find(|(n, _)| *n == name).unwrap().1;
    for key in [
        "train.episodes",
        "train.fixed_layout",
        "perception.obs_time",
    ] {
        assert!(PRESETS.iter().all(|(_, c)| c.takes(key)), "{key}");
    }
    assert!(row("ours").takes("train.rule_weight") && row("ours").takes("macro_actions.targeted"));
    assert!(
        !row("smarl").takes("train.rule_weight") && !row("smarl").takes("macro_actions.targeted")
    );
    assert!(row("fd_hmarl").takes("train.rule_weight"));
    assert!(!row("fd_hmarl").takes("macro_actions.targeted"));
    assert!(!row("fc_hmarl").takes("macro_actions.targeted"));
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
    assert_eq!(spec.learn.train.episodes, 600);
}

#[test]
fn budget_files_hold_train_and_game_sections_only() {
    for b in BUDGETS {
        let table: toml::Table = b.toml().parse().unwrap();
        for section in table.keys() {
            assert!(
                !["method", "network"].contains(&section.as_str()),
                "{}: a budget is a schedule, not a method or a network ({section})",
                b.name()
            );
        }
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

/// The README's budget table (`| `section.KEY` | paper | long | meaning |`) states
/// every key `long.toml` sets, with the values both budgets resolve to for `ours`.
#[test]
fn the_readme_table_matches_the_budget_files() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md at the workspace root");
    let section = readme
        .split("\n### Budgets\n")
        .nth(1)
        .expect("README.md has a `### Budgets` section");
    // A resolved run spec as one TOML table: the learning sections and the game's.
    let resolved = |budget: Budget| {
        let spec = RunSpec::with_budget("ours", "v4", "paper", budget, 0, &[]).unwrap();
        let mut all = toml::Value::try_from(&spec.game).unwrap();
        let learn = toml::Value::try_from(&spec.learn).unwrap();
        for s in LEARN_SECTIONS {
            all.as_table_mut()
                .unwrap()
                .insert(s.to_string(), learn[s].clone());
        }
        all
    };
    let (paper, long) = (resolved(Budget::Paper), resolved(Budget::Long));
    let mut keys = Vec::new();
    for line in section.lines().take_while(|l| !l.starts_with('#')) {
        let Some(rest) = line.strip_prefix("| `") else {
            continue;
        };
        let cells: Vec<&str> = rest.split('|').map(str::trim).collect();
        let key = cells[0].trim_end_matches('`');
        let Some((sec, name)) = key.split_once('.') else {
            continue;
        };
        let cell = |i: usize| -> toml::Value {
            let t: toml::Table = format!("v = {}", cells[i]).parse().unwrap();
            t["v"].clone()
        };
        let at = |v: &toml::Value| v[sec][name].clone();
        // f32 values widen to f64 on the way to TOML (0.3 -> 0.30000001...).
        let same = |a: toml::Value, b: toml::Value| match (a.as_float(), b.as_float()) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-6,
            _ => a == b,
        };
        assert!(same(cell(1), at(&paper)), "README: paper's {key}");
        assert!(same(cell(2), at(&long)), "README: long's {key}");
        keys.push(key.to_string());
    }
    let mut in_file: Vec<String> = Budget::Long.sets().unwrap().keys().cloned().collect();
    in_file.sort();
    keys.sort();
    assert_eq!(
        keys, in_file,
        "the README lists exactly the keys of long.toml"
    );
}
