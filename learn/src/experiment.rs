//! The experiment harness: the paper's protocol over a grid of methods x scenarios x
//! seeds, with the yardsticks and the winnable bound on exactly the same layouts.
//!
//! ```text
//! DIR/grid.json                  the grid (a re-run with another grid is refused)
//! DIR/yardsticks/<scenario>.json random, chase, rule and the bound, once per scenario
//!                                (with chase_sync, rule_sync where a method plays the
//!                                game without EDM: each method is read in its own game)
//! DIR/cells/<method>-<scenario>-s<seed>/
//!     metrics.csv, evals.csv     the training curve and the periodic evaluations
//!     eval.json                  the protocol's evaluation (every episode kept)
//!     policy/                    the trained networks (`swarm eval --checkpoint`)
//!     result.json                written last: the cell is finished
//! DIR/table2.csv, table2.md, curves.csv, eval_curves.csv, fig2_*.svg/png, fig3_*.svg/png
//! ```
//!
//! Every cell is one training instance of `train.episodes` episodes from its seed, then
//! the greedy policy on the protocol's layouts (`eval`). Seed s of every method trains
//! on the same layout and every method and yardstick is evaluated on the same layouts,
//! so all comparisons are paired. A re-run skips the cells that have a `result.json`:
//! a killed run loses at most the cells in flight. The report is rewritten after every
//! finished cell, so a grid in progress always has one.

use crate::checkpoint;
use crate::config::{preset_names, Budget};
use crate::error::LearnError;
use crate::eval::{evaluate, evaluate_yardstick, EvalReport, LayoutKind, Seeds};
use crate::report::{
    self, BoundResult, Cell, CurvePoint, EvalPoint, Outcomes, ReportSummary, YardstickResult,
};
use crate::trainer::{RunSpec, Trainer, EVALS_HEADER, METRICS_HEADER, VALIDATION_SEED};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use swarm_sim::config::Timing;
use swarm_sim::yardstick::{bound_layouts, Yardstick};
use swarm_sim::{ConfigError, Outcome, Scenario};

/// The largest grid one experiment takes (cells).
pub const MAX_CELLS: usize = 100_000;

/// What an experiment runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub methods: Vec<String>,
    pub scenarios: Vec<String>,
    /// Seeds 0..seeds of every method and scenario.
    pub seeds: u64,
    /// Training episodes per cell.
    pub episodes: u64,
    /// The training schedule of every cell (`train.episodes` is `episodes` above).
    /// Absent in grids written before it existed: `paper`.
    #[serde(default)]
    pub budget: Budget,
    /// The protocol's evaluation of every cell and yardstick.
    pub eval: Seeds,
    /// Game profile and `--set` overrides, the same for every cell.
    pub profile: String,
    pub overrides: Vec<String>,
    /// Tries of the winnable bound per layout (0: no bound).
    pub bound_tries: u64,
}

/// One cell of the grid.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellId {
    pub method: String,
    pub scenario: String,
    pub seed: u64,
}

impl CellId {
    /// The cell's folder name.
    pub fn name(&self) -> String {
        format!("{}-{}-s{}", self.method, self.scenario, self.seed)
    }
}

/// What the harness reports while it works (for progress bars and `--json` lines).
#[derive(Clone, Debug)]
pub enum Event {
    /// The number of cells to train now and their training episodes in all.
    Plan {
        cells: usize,
        done: usize,
        episodes: u64,
    },
    /// The yardsticks and the bound of a scenario are measured (or were found).
    Yardsticks { scenario: String },
    /// A training episode of a cell finished.
    Episode { cell: CellId, episode: u64 },
    /// A cell is trained and evaluated.
    CellFinished {
        cell: CellId,
        train_seconds: f64,
        win_rate: f64,
        ret: f64,
    },
}

fn input(key: &str, message: String) -> LearnError {
    LearnError::Config(ConfigError::Invalid {
        key: key.into(),
        message,
    })
}

impl Grid {
    /// Refuses a grid that cannot run: unknown methods or scenarios, no seeds, bad
    /// overrides (every method x scenario is resolved once here).
    pub fn validate(&self) -> Result<(), LearnError> {
        if self.methods.is_empty() {
            return Err(input("methods", "name at least one method".into()));
        }
        for m in &self.methods {
            if !preset_names().contains(&m.as_str()) {
                return Err(input(
                    "methods",
                    format!(
                        "unknown method `{m}`: use any of {}",
                        preset_names().join(", ")
                    ),
                ));
            }
        }
        if self.scenarios.is_empty() {
            return Err(input("scenarios", "name at least one scenario".into()));
        }
        for s in &self.scenarios {
            if Scenario::parse_size(s).is_none() {
                return Err(input(
                    "scenarios",
                    format!("unknown scenario `{s}`: use v4, v8, v12 or vN"),
                ));
            }
        }
        if self.seeds == 0 {
            return Err(input("seeds", "at least 1 seed per cell".into()));
        }
        if self.episodes == 0 || self.eval.episodes == 0 || self.eval.batches == 0 {
            return Err(input(
                "episodes",
                "training and evaluation need at least one episode".into(),
            ));
        }
        let cells = self.methods.len() * self.scenarios.len() * self.seeds as usize;
        if cells > MAX_CELLS {
            return Err(input(
                "seeds",
                format!("{cells} cells: at most {MAX_CELLS} in one grid"),
            ));
        }
        for m in &self.methods {
            for s in &self.scenarios {
                let spec = self.spec(m, s, 0)?;
                Trainer::new(spec, &burn::prelude::Device::flex())?;
            }
        }
        Ok(())
    }

    /// The resolved run of a cell.
    pub fn spec(&self, method: &str, scenario: &str, seed: u64) -> Result<RunSpec, LearnError> {
        let mut set = self.overrides.clone();
        set.push(format!("train.episodes={}", self.episodes));
        RunSpec::with_budget(method, scenario, &self.profile, self.budget, seed, &set)
    }

    /// Every cell: scenario by scenario as given, within one seed by seed, within
    /// one the methods as given (so a grid in progress has whole seeds of a scale).
    pub fn cells(&self) -> Vec<CellId> {
        let mut out = Vec::new();
        for scenario in &self.scenarios {
            for seed in 0..self.seeds {
                for method in &self.methods {
                    out.push(CellId {
                        method: method.clone(),
                        scenario: scenario.clone(),
                        seed,
                    });
                }
            }
        }
        out
    }
}

/// The yardsticks of one scenario: random, chase and rule on the protocol's layouts
/// and on the validation layouts of the curves, and the winnable bound; chase, the
/// rule and the bound also in each other macro-action game of the grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioYardsticks {
    pub yardsticks: Vec<YardstickResult>,
    /// The bound in the event-driven game.
    pub bound: Option<BoundResult>,
    /// The bound in each other macro-action game (`bound_sync`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub other_bounds: Vec<BoundResult>,
}

impl ScenarioYardsticks {
    /// Every bound: the event-driven game's, then the others.
    pub fn bounds(&self) -> impl Iterator<Item = &BoundResult> {
        self.bound.iter().chain(&self.other_bounds)
    }

    /// The yardsticks and the bounds of every scenario of `all`, as the report takes them.
    pub fn split_all(
        all: impl IntoIterator<Item = ScenarioYardsticks>,
    ) -> (Vec<YardstickResult>, Vec<BoundResult>) {
        let (mut yardsticks, mut bounds) = (Vec::new(), Vec::new());
        for y in all {
            bounds.extend(y.bounds().cloned());
            yardsticks.extend(y.yardsticks);
        }
        (yardsticks, bounds)
    }
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Option<T> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), LearnError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| LearnError::io(path, e))?;
    // Written whole to a temporary file and renamed: a crash never leaves half a file.
    let tmp = path.with_extension("json.partial");
    std::fs::write(&tmp, text).map_err(|e| LearnError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
}

/// A report's view of an evaluation's episodes.
pub fn outcomes(r: &EvalReport, episodes_per_batch: u64) -> Outcomes {
    Outcomes {
        episodes_per_batch,
        wins: r
            .per_episode
            .iter()
            .map(|e| e.outcome == Outcome::Win)
            .collect(),
        draws: r
            .per_episode
            .iter()
            .map(|e| e.outcome == Outcome::Draw)
            .collect(),
        returns: r.per_episode.iter().map(|e| f64::from(e.ret)).collect(),
    }
}

fn validation_point(r: &EvalReport) -> EvalPoint {
    EvalPoint {
        episode: 0,
        win_rate: r.win_rate_mean,
        ret: r.return_mean,
    }
}

/// Measures (or reads back) the yardsticks of `scenario`.
fn yardsticks(dir: &Path, grid: &Grid, scenario: &str) -> Result<ScenarioYardsticks, LearnError> {
    let path = dir.join("yardsticks").join(format!("{scenario}.json"));
    let out = match read_json::<ScenarioYardsticks>(&path) {
        // Written before the other games' yardsticks were measured: add the missing ones.
        Some(mut found) => {
            if !add_other_games(grid, scenario, &mut found)? {
                return Ok(found);
            }
            found
        }
        None => measure_yardsticks(grid, scenario)?,
    };
    std::fs::create_dir_all(path.parent().expect("a parent"))
        .map_err(|e| LearnError::io(&path, e))?;
    write_json(&path, &out)?;
    Ok(out)
}

/// Measures the yardsticks and the bound of `scenario` for `grid`: the harness's
/// yardstick cells, shared by `swarm experiment` and the server's batches.
pub fn measure_yardsticks(grid: &Grid, scenario: &str) -> Result<ScenarioYardsticks, LearnError> {
    // The yardsticks play in the game of the grid's `ours` (event timing)...
    let spec = grid.spec("ours", scenario, 0)?;
    let results = yardsticks_in(
        grid,
        &spec,
        scenario,
        &[
            Yardstick::Random,
            Yardstick::Chase,
            Yardstick::Rule(Default::default()),
        ],
    )?;
    let mut out = ScenarioYardsticks {
        yardsticks: results,
        bound: bound_in(grid, &spec, scenario)?,
        other_bounds: Vec::new(),
    };
    // ...and chase, the rule and the bound also in each other macro-action game of the
    // grid: without them `no_edm` would be read against another game's, and in the sync
    // game always chase wins more (docs/results/learning.md, "The decision schedule").
    add_other_games(grid, scenario, &mut out)?;
    Ok(out)
}

/// Measures what `ys` lacks of chase, the rule and the bound in each game of
/// [`other_games`] and adds it; whether anything was added.
fn add_other_games(
    grid: &Grid,
    scenario: &str,
    ys: &mut ScenarioYardsticks,
) -> Result<bool, LearnError> {
    let mut added = false;
    for spec in other_games(grid, scenario)? {
        let timing = spec.game.macro_actions.timing;
        let lacking: Vec<Yardstick> = own_game_yardsticks()
            .into_iter()
            .filter(|y| {
                let name = report::yardstick_name(y.name(), timing);
                !ys.yardsticks.iter().any(|f| f.name == name)
            })
            .collect();
        let found = yardsticks_in(grid, &spec, scenario, &lacking)?;
        let name = report::yardstick_name(report::BOUND_NAME, timing);
        let bound = if ys.other_bounds.iter().any(|b| b.name == name) {
            None
        } else {
            bound_in(grid, &spec, scenario)?
        };
        added |= !found.is_empty() || bound.is_some();
        ys.yardsticks.extend(found);
        ys.other_bounds.extend(bound);
    }
    Ok(added)
}

/// The winnable bound on the protocol's layouts in `spec`'s game, named for that game
/// (`bound`, `bound_sync`); None when the grid measures no bound.
fn bound_in(
    grid: &Grid,
    spec: &RunSpec,
    scenario: &str,
) -> Result<Option<BoundResult>, LearnError> {
    if grid.bound_tries == 0 {
        return Ok(None);
    }
    let sc = spec.scenario()?;
    let env = spec.env(&sc)?;
    let seeds: Vec<u64> = (0..grid.eval.total())
        .map(|k| grid.eval.episode(k))
        .collect();
    let found = bound_layouts(&env, &seeds, grid.bound_tries, |_| {})?;
    Ok(Some(BoundResult {
        name: report::yardstick_name(report::BOUND_NAME, spec.game.macro_actions.timing),
        scenario: scenario.to_string(),
        tries: grid.bound_tries,
        won: found.iter().map(|f| f.best() == Outcome::Win).collect(),
        drawn: found.iter().map(|f| f.best() == Outcome::Draw).collect(),
    }))
}

/// `ys` played in `spec`'s game on the protocol's and the validation layouts, named
/// for that game ([`report::yardstick_name`]).
fn yardsticks_in(
    grid: &Grid,
    spec: &RunSpec,
    scenario: &str,
    ys: &[Yardstick],
) -> Result<Vec<YardstickResult>, LearnError> {
    let validation = Seeds {
        episodes: spec.learn.train.eval_episodes,
        batches: 1,
        seed: VALIDATION_SEED,
    };
    let mut out = Vec::new();
    for &y in ys {
        let protocol = evaluate_yardstick(spec, y, grid.eval, None)?;
        let val = evaluate_yardstick(spec, y, validation, None)?;
        out.push(YardstickResult {
            name: report::yardstick_name(y.name(), spec.game.macro_actions.timing),
            scenario: scenario.to_string(),
            eval: outcomes(&protocol, grid.eval.episodes),
            validation: Some(validation_point(&val)),
        });
    }
    Ok(out)
}

/// The yardsticks measured in every macro-action game of a grid, the event-driven one
/// included: those [`report::OWN_GAME_YARDSTICKS`] names.
fn own_game_yardsticks() -> Vec<Yardstick> {
    report::OWN_GAME_YARDSTICKS
        .iter()
        .filter_map(|name| Yardstick::parse(name).ok())
        .collect()
}

/// The specs of the macro-action games other than the event-driven one that the grid's
/// methods play (`no_edm`: every agent re-decides every `n_sync` steps), one per
/// timing, from the first method that plays it.
fn other_games(grid: &Grid, scenario: &str) -> Result<Vec<RunSpec>, LearnError> {
    let mut out: Vec<RunSpec> = Vec::new();
    for m in &grid.methods {
        let spec = grid.spec(m, scenario, 0)?;
        let timing = spec.game.macro_actions.timing;
        let known = out.iter().any(|o| o.game.macro_actions.timing == timing);
        if !known && !matches!(timing, Timing::Event | Timing::Primitive) {
            out.push(spec);
        }
    }
    Ok(out)
}

/// Trains and evaluates one cell into `cell_dir`.
fn run_cell(
    grid: &Grid,
    id: &CellId,
    cell_dir: &Path,
    device: &burn::prelude::Device,
    on_event: &(impl Fn(Event) + Sync),
) -> Result<Cell, LearnError> {
    if cell_dir.exists() {
        // A cell in flight when the last run stopped: start it again from scratch.
        std::fs::remove_dir_all(cell_dir).map_err(|e| LearnError::io(cell_dir, e))?;
    }
    std::fs::create_dir_all(cell_dir).map_err(|e| LearnError::io(cell_dir, e))?;
    let spec = grid.spec(&id.method, &id.scenario, id.seed)?;
    let mut trainer = Trainer::new(spec, device)?;
    let metrics_path = cell_dir.join("metrics.csv");
    let mut metrics =
        std::fs::File::create(&metrics_path).map_err(|e| LearnError::io(&metrics_path, e))?;
    let io = |e: std::io::Error| LearnError::io(&metrics_path, e);
    writeln!(metrics, "{METRICS_HEADER}").map_err(io)?;
    let mut evals = format!("{EVALS_HEADER}\n");
    let (mut curve, mut eval_curve) = (Vec::new(), Vec::new());
    while !trainer.is_finished() {
        let m = trainer.train_episode()?;
        metrics.write_all(m.csv_row().as_bytes()).map_err(io)?;
        curve.push(CurvePoint {
            episode: m.episode,
            ret: f64::from(m.ret),
            win: m.outcome == "win",
        });
        if let Some(e) = &m.eval {
            evals += &m.eval_row().unwrap_or_default();
            eval_curve.push(EvalPoint {
                episode: m.episode + 1,
                win_rate: e.win_rate_mean,
                ret: e.return_mean,
            });
        }
        on_event(Event::Episode {
            cell: id.clone(),
            episode: m.episode,
        });
    }
    let evals_path = cell_dir.join("evals.csv");
    std::fs::write(&evals_path, evals).map_err(|e| LearnError::io(&evals_path, e))?;
    checkpoint::save_policy(&trainer, &cell_dir.join("policy"))?;
    let report = evaluate(
        &trainer.spec,
        &trainer.policy(),
        grid.eval,
        LayoutKind::Fresh,
        0.0,
        None,
    )?;
    write_json(&cell_dir.join("eval.json"), &report)?;
    let cell = Cell {
        method: id.method.clone(),
        scenario: id.scenario.clone(),
        seed: id.seed,
        train_seconds: trainer.progress.seconds,
        curve,
        eval_curve,
        eval: outcomes(&report, grid.eval.episodes),
    };
    write_json(&cell_dir.join("result.json"), &cell)?;
    Ok(cell)
}

/// The cells of `dir` that are finished, in grid order.
pub fn finished_cells(dir: &Path, grid: &Grid) -> Vec<Cell> {
    grid.cells()
        .iter()
        .filter_map(|id| read_json(&dir.join("cells").join(id.name()).join("result.json")))
        .collect()
}

/// Writes the report of what `dir` holds now.
pub fn write_report(dir: &Path, grid: &Grid) -> Result<ReportSummary, LearnError> {
    let cells = finished_cells(dir, grid);
    let (ys, bounds) = ScenarioYardsticks::split_all(grid.scenarios.iter().filter_map(|s| {
        read_json::<ScenarioYardsticks>(&dir.join("yardsticks").join(format!("{s}.json")))
    }));
    report::write_report(dir, grid.budget, &cells, &ys, &bounds).map_err(|e| LearnError::io(dir, e))
}

/// Opens `dir` for `grid`: creates it, or checks that it holds this same grid.
pub fn prepare(dir: &Path, grid: &Grid) -> Result<(), LearnError> {
    grid.validate()?;
    let path = dir.join("grid.json");
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let old: Grid = serde_json::from_str(&text).map_err(|e| {
            input(
                "out",
                format!("{}: not a grid file of this build ({e})", path.display()),
            )
        })?;
        if old != *grid {
            return Err(input(
                "out",
                format!(
                    "{} holds another grid (methods {}, scenarios {}, {} seeds, {} episodes, budget {}, overrides [{}]): \
                     give the same arguments to resume it, or another --out",
                    dir.display(),
                    old.methods.join(","),
                    old.scenarios.join(","),
                    old.seeds,
                    old.episodes,
                    old.budget,
                    old.overrides.join(" ")
                ),
            ));
        }
        return Ok(());
    }
    if dir.exists()
        && std::fs::read_dir(dir)
            .map_err(|e| LearnError::io(dir, e))?
            .next()
            .is_some()
    {
        return Err(input(
            "out",
            format!("{} is not empty and holds no grid.json", dir.display()),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    write_json(&path, grid)
}

/// Runs the grid in `dir` with `jobs` cells at a time; returns the final report.
pub fn run(
    dir: &Path,
    grid: &Grid,
    jobs: usize,
    device: &burn::prelude::Device,
    on_event: impl Fn(Event) + Sync,
) -> Result<ReportSummary, LearnError> {
    prepare(dir, grid)?;
    for s in &grid.scenarios {
        yardsticks(dir, grid, s)?;
        on_event(Event::Yardsticks {
            scenario: s.clone(),
        });
    }
    let all = grid.cells();
    let cell_dir = |id: &CellId| -> PathBuf { dir.join("cells").join(id.name()) };
    let pending: VecDeque<CellId> = all
        .iter()
        .filter(|id| !cell_dir(id).join("result.json").exists())
        .cloned()
        .collect();
    on_event(Event::Plan {
        cells: pending.len(),
        done: all.len() - pending.len(),
        episodes: pending.len() as u64 * grid.episodes,
    });
    write_report(dir, grid)?;
    let queue = Mutex::new(pending);
    let report_lock = Mutex::new(());
    let first_error: Mutex<Option<LearnError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| loop {
                if first_error.lock().map(|e| e.is_some()).unwrap_or(true) {
                    return;
                }
                let Some(id) = queue.lock().ok().and_then(|mut q| q.pop_front()) else {
                    return;
                };
                let result =
                    run_cell(grid, &id, &cell_dir(&id), device, &on_event).and_then(|cell| {
                        let _guard = report_lock.lock();
                        write_report(dir, grid)?;
                        Ok(cell)
                    });
                match result {
                    Ok(cell) => on_event(Event::CellFinished {
                        train_seconds: cell.train_seconds,
                        win_rate: report::cell_win_rate(&cell.eval).unwrap_or(0.0),
                        ret: report::cell_return(&cell.eval).unwrap_or(0.0),
                        cell: id,
                    }),
                    Err(e) => {
                        if let Ok(mut slot) = first_error.lock() {
                            slot.get_or_insert(e);
                        }
                        return;
                    }
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    write_report(dir, grid)
}
