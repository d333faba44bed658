//! The experiment harness: a grid runs every cell and writes the report; a re-run
//! skips the finished cells (a cell lost in flight is trained again) and gives the
//! same table byte for byte; a folder holding another grid is refused.

use burn::prelude::*;
use std::sync::Mutex;
use swarm_learn::eval::Seeds;
use swarm_learn::experiment::{run, Event, Grid};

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
