//! The experiment harness: a grid runs every cell and writes the report; a re-run
//! skips the finished cells (a cell lost in flight is trained again) and gives the
//! same table byte for byte; a folder holding another grid is refused; a method of
//! another macro-action game is read against the yardsticks of its own game.

use burn::prelude::*;
use std::sync::Mutex;
use swarm_learn::eval::{evaluate_yardstick, Seeds};
use swarm_learn::experiment::{run, Event, Grid, ScenarioYardsticks};
use swarm_learn::RunSpec;
use swarm_sim::yardstick::{bound_layouts, Yardstick};

mod common;
use common::{temp, tiny};

fn grid(seeds: u64) -> Grid {
    Grid {
        methods: vec!["ours".into(), "ctde_hmarl".into()],
        scenarios: vec!["v2".into()],
        seeds,
        episodes: 2,
        budget: Default::default(),
        eval: Seeds {
            episodes: 2,
            batches: 2,
            seed: 1000,
        },
        profile: "paper".into(),
        overrides: tiny(&["train.eval_every=1", "train.eval_episodes=2"]),
        bound_tries: 3,
    }
}

/// Runs the grid and returns the plans it announced and the cells it trained.
fn run_grid(dir: &std::path::Path, g: &Grid) -> (Vec<(usize, usize)>, Vec<String>) {
    let plans = Mutex::new(Vec::new());
    let trained = Mutex::new(Vec::new());
    run(dir, g, 2, &Device::flex(), |e| match e {
        Event::Plan { cells, done, .. } => plans.lock().unwrap().push((cells, done)),
        Event::CellFinished { cell, .. } => trained.lock().unwrap().push(cell.name()),
        _ => {}
    })
    .unwrap();
    let mut trained = trained.into_inner().unwrap();
    trained.sort();
    (plans.into_inner().unwrap(), trained)
}

#[test]
fn a_grid_resumes_where_it_stopped_and_gives_the_same_table() {
    let dir = temp("experiment");
    let g = grid(2);
    let (plans, trained) = run_grid(&dir, &g);
    assert_eq!(plans, vec![(4, 0)]);
    assert_eq!(trained.len(), 4);
    let table = std::fs::read_to_string(dir.join("table2.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert!(lines[0].starts_with("method,scenario,seeds,return_mean"));
    assert!(lines.iter().any(|l| l.starts_with("ours,v2,2,")), "{table}");
    assert!(
        lines.iter().any(|l| l.starts_with("ctde_hmarl,v2,2,")),
        "{table}"
    );
    for y in ["random", "chase", "rule", "bound"] {
        assert!(
            lines.iter().any(|l| l.starts_with(&format!("{y},v2,"))),
            "{y}: {table}"
        );
    }
    assert!(
        !table.contains("_sync"),
        "no method plays the game without EDM, so no yardstick of it: {table}"
    );
    for f in [
        "table2.md",
        "curves.csv",
        "eval_curves.csv",
        "fig2_v2.svg",
        "fig2_v2.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let curves = std::fs::read_to_string(dir.join("curves.csv")).unwrap();
    assert_eq!(
        curves.lines().count(),
        1 + 4 * 2,
        "every training episode of every cell"
    );

    // A cell lost in flight (no result.json) is trained again; finished cells are not.
    let lost = dir.join("cells").join("ctde_hmarl-v2-s1");
    std::fs::remove_file(lost.join("result.json")).unwrap();
    let marker = dir.join("cells").join("ours-v2-s0").join("untouched");
    std::fs::write(&marker, "").unwrap();
    let (plans, trained) = run_grid(&dir, &g);
    assert_eq!(plans, vec![(1, 3)]);
    assert_eq!(trained, vec!["ctde_hmarl-v2-s1".to_string()]);
    assert!(marker.exists(), "a finished cell was left alone");
    let again = std::fs::read_to_string(dir.join("table2.csv")).unwrap();
    // The retrained cell's wall time is new; everything learned is the same.
    assert_eq!(
        without_minutes(&again),
        without_minutes(&table),
        "the same seeds give the same table"
    );

    // Another grid in the same folder is refused, by name of the folder.
    let err = run(&dir, &grid(3), 1, &Device::flex(), |_| {}).unwrap_err();
    assert!(err.is_input());
    assert!(err.to_string().contains("holds another grid"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

/// A table2.csv without its `train_minutes_*` columns (wall-clock time).
fn without_minutes(table: &str) -> Vec<String> {
    let header: Vec<&str> = table.lines().next().unwrap_or("").split(',').collect();
    table
        .lines()
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !h.starts_with("train_minutes"))
                .map(|(v, _)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn bad_grids_are_refused_before_anything_runs() {
    let dir = temp("experiment-bad");
    let mut g = grid(1);
    g.methods = vec!["ours".into(), "qmix".into()];
    let err = run(&dir, &g, 1, &Device::flex(), |_| {}).unwrap_err();
    assert!(err.to_string().contains("unknown method `qmix`"), "{err}");
    let mut g = grid(1);
    g.scenarios = vec!["x7".into()];
    let err = run(&dir, &g, 1, &Device::flex(), |_| {}).unwrap_err();
    assert!(err.to_string().contains("unknown scenario `x7`"), "{err}");
    let err = run(&dir, &grid(0), 1, &Device::flex(), |_| {}).unwrap_err();
    assert!(err.to_string().contains("seed"), "{err}");
    let mut g = grid(1);
    g.overrides.push("train.lr=-1".into());
    let err = run(&dir, &g, 1, &Device::flex(), |_| {}).unwrap_err();
    assert!(err.to_string().contains("train.lr"), "{err}");
    assert!(!dir.exists(), "nothing was written for a bad grid");
}

#[test]
fn no_edm_is_read_against_chase_the_rule_and_the_bound_of_its_own_game_even_on_a_resumed_grid() {
    let dir = temp("experiment-sync");
    let mut g = grid(1);
    g.methods = vec!["ours".into(), "no_edm".into()];
    run_grid(&dir, &g);

    // chase_sync and rule_sync are the yardsticks played in no_edm's game, on the same
    // protocol layouts: exactly `evaluate_yardstick` with the sync timing.
    let path = dir.join("yardsticks").join("v2.json");
    let read = || -> ScenarioYardsticks {
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
    };
    let ys = read();
    let names: Vec<&str> = ys.yardsticks.iter().map(|y| y.name.as_str()).collect();
    assert_eq!(
        names,
        ["random", "chase", "rule", "chase_sync", "rule_sync"]
    );
    let mut set = g.overrides.clone();
    set.push("macro_actions.timing=sync".into());
    let sync = RunSpec::new("ours", "v2", "paper", 0, &set).unwrap();
    for (name, y) in [
        ("chase_sync", Yardstick::Chase),
        ("rule_sync", Yardstick::Rule(Default::default())),
    ] {
        let by_hand = evaluate_yardstick(&sync, y, g.eval, None).unwrap();
        let wins: Vec<bool> = by_hand
            .per_episode
            .iter()
            .map(|e| e.outcome == swarm_sim::Outcome::Win)
            .collect();
        let measured = ys.yardsticks.iter().find(|y| y.name == name).unwrap();
        assert_eq!(measured.eval.wins, wins, "{name}");
        let returns: Vec<f64> = by_hand
            .per_episode
            .iter()
            .map(|e| f64::from(e.ret))
            .collect();
        assert_eq!(measured.eval.returns, returns, "{name}");
    }
    // bound_sync is the bound's search in no_edm's game, on the same layouts.
    let sc = sync.scenario().unwrap();
    let layouts: Vec<u64> = (0..g.eval.total()).map(|k| g.eval.episode(k)).collect();
    let by_hand = bound_layouts(&sync.env(&sc).unwrap(), &layouts, g.bound_tries, |_| {}).unwrap();
    let won: Vec<bool> = by_hand
        .iter()
        .map(|b| b.best() == swarm_sim::Outcome::Win)
        .collect();
    assert_eq!(ys.bound.as_ref().unwrap().name, "bound");
    assert_eq!(ys.other_bounds.len(), 1);
    assert_eq!(ys.other_bounds[0].name, "bound_sync");
    assert_eq!(ys.other_bounds[0].won, won);

    let md = std::fs::read_to_string(dir.join("table2.md")).unwrap();
    assert!(md.contains("| bound_sync |"), "{md}");
    assert!(md.contains("| no_edm − chase_sync |"), "{md}");
    assert!(md.contains("| ours − chase |"), "{md}");
    assert!(md.contains("| no_edm − rule_sync |"), "{md}");

    // A grid whose yardsticks were measured before the sync ones existed gets them
    // on its next run, the same, and the rest of the file is left as it was.
    let mut old = ys.clone();
    old.yardsticks.retain(|y| !y.name.ends_with("_sync"));
    old.other_bounds.clear();
    std::fs::write(&path, serde_json::to_string_pretty(&old).unwrap()).unwrap();
    let (plans, trained) = run_grid(&dir, &g);
    assert_eq!(plans, vec![(0, 2)]);
    assert!(trained.is_empty());
    assert_eq!(read(), ys);
    std::fs::remove_dir_all(dir).ok();
}
