//! The report writer of the experiment harness: turns a (possibly partial) grid of
//! trained and evaluated cells (method x scenario x seed), the yardsticks and the
//! winnable bound into the paper's Table II and Figs. 2 and 3, read against the
//! yardsticks as learning.md ("Evaluation protocol", "Yardsticks") asks.
//!
//! [`write_report`] writes into one folder:
//! - `table2.csv`: one row per method and scenario (mean and sample std across seeds),
//!   then the yardsticks (std over the evaluation's batches) and the bound;
//! - `table2.md`: the training budget the cells used, Table II in the paper's layout,
//!   the paper's own numbers beside ours,
//!   the paired differences in win rate to `ours` with 95 % bootstrap intervals, and
//!   how many seeds and layouts stand behind each scale;
//! - `curves.csv` and `eval_curves.csv`: every training episode and every periodic
//!   evaluation of every cell, in long format;
//! - `fig2_<scale>.svg/.png` (baselines) and `fig3_<scale>.svg/.png` (ablations): the
//!   training return and the win rate per episode, mean +- 1 std across seeds, with
//!   the yardsticks as dashed lines.
//!
//! Every piece is a pure function of the inputs (the figures aside), so each can be
//! tested alone. Missing cells are simply absent; undefined numbers are empty CSV
//! fields or a dash in Markdown, never NaN. The bootstrap uses a fixed seed, so the
//! same inputs give the same report byte for byte.

use std::cmp::Ordering;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::Budget;

// ---------------------------------------------------------------------------------
// Input data
// ---------------------------------------------------------------------------------

/// Outcomes of one evaluation on the protocol's layouts, in layout order (batch-major:
/// layout k is episode k % episodes_per_batch of batch k / episodes_per_batch).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcomes {
    pub episodes_per_batch: u64,
    pub wins: Vec<bool>,
    pub draws: Vec<bool>,
    pub returns: Vec<f64>,
}

/// One training episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub episode: u64,
    pub ret: f64,
    pub win: bool,
}

/// A periodic greedy evaluation during training (on validation layouts).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    pub episode: u64,
    pub win_rate: f64,
    pub ret: f64,
}

/// One trained and evaluated cell of the grid (method x scenario x seed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub method: String,
    pub scenario: String,
    pub seed: u64,
    pub train_seconds: f64,
    pub curve: Vec<CurvePoint>,
    pub eval_curve: Vec<EvalPoint>,
    pub eval: Outcomes,
}

/// A built-in policy (`random`, `chase`, `rule`) on the same protocol layouts, and its
/// win rate / return on the validation layouts of the curves (None if not measured).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct YardstickResult {
    pub name: String,
    pub scenario: String,
    pub eval: Outcomes,
    pub validation: Option<EvalPoint>,
}

/// The winnable bound on the protocol's layouts: per layout, some try won / drew at best.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundResult {
    /// `bound` in the event-driven game, `bound_sync` in the game without EDM
    /// ([`yardstick_name`]); a file written before the other games' bounds says none.
    #[serde(default = "bound_name")]
    pub name: String,
    pub scenario: String,
    pub tries: u64,
    pub won: Vec<bool>,
    pub drawn: Vec<bool>,
}

// ---------------------------------------------------------------------------------
// Output data
// ---------------------------------------------------------------------------------

/// What a row of Table II stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RowKind {
    /// A learning method: mean and sample std across seeds.
    Method,
    /// A built-in policy: one evaluation, std over its batches.
    Yardstick,
    /// The winnable bound: share of layouts won, nothing else.
    Bound,
}

/// One row of `table2.csv`. Win rates are fractions (0..1), returns the game's episode
/// return, minutes of training wall time; `None` where undefined (written empty).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub kind: RowKind,
    pub method: String,
    pub scenario: String,
    /// Seeds (cells) behind a method row, 1 for a yardstick, None for the bound.
    pub seeds: Option<u64>,
    pub return_mean: Option<f64>,
    pub return_std: Option<f64>,
    pub train_minutes_mean: Option<f64>,
    pub train_minutes_std: Option<f64>,
    pub win_rate_mean: Option<f64>,
    pub win_rate_std: Option<f64>,
}

/// A paired difference in win rate to `ours` at one scale, with its bootstrap interval.
/// All numbers are fractions (-1..1): multiply by 100 for percentage points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// The method, yardstick or `bound` compared with `ours`.
    pub method: String,
    pub kind: RowKind,
    pub scenario: String,
    /// Seeds behind the pairing: those both methods have, or every seed of `ours`
    /// for a yardstick or the bound.
    pub seeds: u64,
    /// Protocol layouts behind the pairing.
    pub layouts: u64,
    /// Mean of D[s][l] = win(method) - win(ours): the difference in win rate.
    pub win_rate_diff: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    /// The interval does not contain 0.
    pub excludes_zero: bool,
}

/// A method against a yardstick of its own game ([`own_game_differences`]): the
/// difference reads method minus `yardstick` (its `method` is the method's name).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OwnGameDifference {
    /// `chase`, `rule`, or their names in the game without EDM (`chase_sync`, ...).
    pub yardstick: String,
    #[serde(flatten)]
    pub difference: PairedDifference,
}

/// What [`write_report`] wrote: the rows of `table2.csv`, the paired differences of
/// `table2.md` (to `ours`, and of each method to the yardsticks of its own game) and
/// the names of the files (relative to the report folder).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReportSummary {
    pub rows: Vec<Row>,
    pub differences: Vec<PairedDifference>,
    /// Every method against always chase, then against the rule, of its own game.
    #[serde(default)]
    pub own_game: Vec<OwnGameDifference>,
    pub files: Vec<String>,
}

// ---------------------------------------------------------------------------------
// Constants
// ---------------------------------------------------------------------------------

/// The method every comparison is made against.
pub const REFERENCE_METHOD: &str = "ours";
/// Fig. 2: ours and the baselines, in table order.
pub const BASELINES: [&str; 5] = ["ours", "smarl", "fc_hmarl", "fd_hmarl", "ctde_hmarl"];
/// Fig. 3: ours and the ablations, in table order.
pub const ABLATIONS: [&str; 5] = ["ours", "no_edm", "no_ess", "no_ta", "no_tc"];
/// Every known method in table order; others follow alphabetically.
pub const METHOD_ORDER: [&str; 9] = [
    "ours",
    "smarl",
    "fc_hmarl",
    "fd_hmarl",
    "ctde_hmarl",
    "no_edm",
    "no_ess",
    "no_ta",
    "no_tc",
];
/// The built-in policies in table order; others follow alphabetically. A `_sync` name
/// is the same policy in the game without EDM (every agent re-decides every
/// `macro_actions.n_sync` steps), the game `no_edm` plays: see [`yardstick_name`].
pub const YARDSTICK_ORDER: [&str; 5] = ["random", "chase", "rule", "chase_sync", "rule_sync"];
/// The yardsticks that the harness also measures in each other macro-action game a
/// grid's methods play, so that every method is read against them in its own game.
pub const OWN_GAME_YARDSTICKS: [&str; 2] = ["chase", "rule"];
/// Name of the winnable bound's row (in the event-driven game; `bound_sync` in the
/// game without EDM).
pub const BOUND_NAME: &str = "bound";

fn bound_name() -> String {
    BOUND_NAME.to_string()
}
/// Header of `table2.csv`.
pub const TABLE2_HEADER: &str = "method,scenario,seeds,return_mean,return_std,train_minutes_mean,train_minutes_std,win_rate_mean,win_rate_std";
/// Header of `curves.csv`.
pub const CURVES_HEADER: &str = "method,scenario,seed,episode,return,win";
/// Header of `eval_curves.csv`.
pub const EVAL_CURVES_HEADER: &str = "method,scenario,seed,episode,win_rate,return";
/// Moving-average window (episodes) of the training return in the figures.
pub const RETURN_SMOOTHING: usize = 5;
/// Moving-average window (episodes) of the training wins, the figures' win rate of a
/// method that has no evaluation points.
pub const WIN_SMOOTHING: usize = 10;
/// Bootstrap resamples behind each confidence interval.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// Seed of the bootstrap's ChaCha8 generator (the same for every comparison, so an
/// interval depends on its own data only, not on what else is in the grid).
pub const BOOTSTRAP_SEED: u64 = 20_250_601;
/// Lower and upper percentiles of the 95 % interval.
pub const CI_PERCENTILES: (f64, f64) = (0.025, 0.975);
/// Size of the figures in pixels (PNG) and user units (SVG).
pub const FIGURE_SIZE: (u32, u32) = (1600, 700);

/// The paper's Table II (its own simulator): method, row name, (Re., W.R. %) at V4,
/// V8, V12, and Ti. (minutes) at V12.
type PaperRow = (&'static str, &'static str, [(f64, f64); 3], f64);
const PAPER_TABLE2: [PaperRow; 5] = [
    (
        "smarl",
        "SMARL",
        [(-772.0, 53.0), (-815.0, 52.0), (-912.0, 53.0)],
        19.0,
    ),
    (
        "fc_hmarl",
        "FC-HMARL",
        [(621.0, 76.0), (-306.0, 59.0), (-998.0, 52.0)],
        30.0,
    ),
    (
        "fd_hmarl",
        "FD-HMARL",
        [(84.0, 61.0), (-590.0, 54.0), (-998.0, 51.0)],
        20.0,
    ),
    (
        "ctde_hmarl",
        "CTDE-HMARL",
        [(347.0, 68.0), (-228.0, 63.0), (-305.0, 60.0)],
        27.0,
    ),
    (
        "ours",
        "ours",
        [(896.0, 83.0), (673.0, 78.0), (423.0, 75.0)],
        36.0,
    ),
];
const PAPER_SCALES: [u64; 3] = [4, 8, 12];

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

// ---------------------------------------------------------------------------------
// Ordering
// ---------------------------------------------------------------------------------

/// Sort key of a scenario: `vN` by N, then anything else alphabetically.
fn scale_key(scenario: &str) -> (u8, u64, &str) {
    match scale_number(scenario) {
        Some(n) => (0, n, scenario),
        None => (1, 0, scenario),
    }
}

/// N of a `vN` scenario (case-insensitive).
fn scale_number(scenario: &str) -> Option<u64> {
    let rest = scenario
        .strip_prefix('v')
        .or_else(|| scenario.strip_prefix('V'))?;
    if rest.is_empty() || !rest.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    rest.parse().ok()
}

/// Scenarios by N (`v4` < `v8` < `v12`), then others alphabetically.
pub fn compare_scenarios(a: &str, b: &str) -> Ordering {
    scale_key(a).cmp(&scale_key(b))
}

/// Methods in [`METHOD_ORDER`], then others alphabetically.
pub fn compare_methods(a: &str, b: &str) -> Ordering {
    rank_in(&METHOD_ORDER, a).cmp(&rank_in(&METHOD_ORDER, b))
}

/// Yardsticks in [`YARDSTICK_ORDER`], then others alphabetically.
pub fn compare_yardsticks(a: &str, b: &str) -> Ordering {
    rank_in(&YARDSTICK_ORDER, a).cmp(&rank_in(&YARDSTICK_ORDER, b))
}

/// The name of yardstick `base` played in the game of `timing`: the plain name in the
/// event-driven game (the yardsticks' own, learning.md), `<base>_sync` in the game
/// without EDM. Primitive timing has no macro-actions, so no yardstick of its own.
pub fn yardstick_name(base: &str, timing: swarm_sim::config::Timing) -> String {
    match timing {
        swarm_sim::config::Timing::Sync => format!("{base}_sync"),
        _ => base.to_string(),
    }
}

/// The macro-action timing a method's preset plays (None for a name that is no preset).
fn method_timing(method: &str) -> Option<crate::config::Timing> {
    crate::config::preset(method).map(|c| c.timing)
}

/// The yardstick `base` of the game `method` plays, when one was measured at
/// `scenario`: `chase_sync` for `no_edm`, else the plain `chase` (the primitive-timing
/// SMARL is read against the event-driven game's, as the paper's Table II reads it).
fn own_game_yardstick<'a>(
    method: &str,
    base: &str,
    scenario: &str,
    yardsticks: &'a [YardstickResult],
) -> Option<&'a YardstickResult> {
    let find = |name: &str| {
        yardsticks
            .iter()
            .find(|y| y.name == name && y.scenario == scenario)
    };
    let own = match method_timing(method) {
        Some(crate::config::Timing::Sync) => {
            find(&yardstick_name(base, swarm_sim::config::Timing::Sync))
        }
        _ => None,
    };
    own.or_else(|| find(base))
}

/// Whether a yardstick was played in the game without EDM (a `_sync` name).
fn is_sync_yardstick(name: &str) -> bool {
    name.ends_with("_sync")
}

fn rank_in<'a>(order: &[&str], name: &'a str) -> (usize, &'a str) {
    match order.iter().position(|m| *m == name) {
        Some(i) => (i, ""),
        None => (order.len(), name),
    }
}

/// The display name of a scale: `v8` -> `V8`.
fn scale_label(scenario: &str) -> String {
    match scale_number(scenario) {
        Some(n) => format!("V{n}"),
        None => scenario.to_string(),
    }
}

// ---------------------------------------------------------------------------------
// Statistics
// ---------------------------------------------------------------------------------

/// A mean and a standard deviation.
pub type MeanStd = (f64, f64);

/// Mean and sample standard deviation (n - 1; 0 for one value) of the finite values;
/// None if there is none.
pub fn mean_std(values: &[f64]) -> Option<MeanStd> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return None;
    }
    let n = finite.len() as f64;
    let mean = finite.iter().sum::<f64>() / n;
    if finite.len() == 1 {
        return Some((mean, 0.0));
    }
    let var = finite.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
}

/// Share of the evaluation's layouts won; None without layouts.
pub fn cell_win_rate(eval: &Outcomes) -> Option<f64> {
    share(&eval.wins)
}

/// Mean return over the evaluation's layouts; None without layouts.
pub fn cell_return(eval: &Outcomes) -> Option<f64> {
    mean_std(&eval.returns).map(|(m, _)| m)
}

fn share(flags: &[bool]) -> Option<f64> {
    if flags.is_empty() {
        None
    } else {
        Some(flags.iter().filter(|w| **w).count() as f64 / flags.len() as f64)
    }
}

/// Win rate and return of one evaluation as (mean over all its layouts, sample std over
/// its batches of `episodes_per_batch` layouts; 0 with one batch; a last, shorter batch
/// counts as a batch; `episodes_per_batch` 0 means one batch).
pub fn batch_stats(eval: &Outcomes) -> (Option<MeanStd>, Option<MeanStd>) {
    let size = |len: usize| match eval.episodes_per_batch {
        0 => len.max(1),
        b => usize::try_from(b).unwrap_or(usize::MAX),
    };
    let win_batches: Vec<f64> = eval
        .wins
        .chunks(size(eval.wins.len()))
        .filter_map(share)
        .collect();
    let ret_batches: Vec<f64> = eval
        .returns
        .chunks(size(eval.returns.len()))
        .filter_map(|c| mean_std(c).map(|(m, _)| m))
        .collect();
    let win = cell_win_rate(eval).and_then(|m| mean_std(&win_batches).map(|(_, s)| (m, s)));
    let ret = cell_return(eval).and_then(|m| mean_std(&ret_batches).map(|(_, s)| (m, s)));
    (win, ret)
}

// ---------------------------------------------------------------------------------
// Grouping
// ---------------------------------------------------------------------------------

/// The cells of one method at one scenario, by seed (the first cell of a seed wins).
struct Group<'a> {
    method: &'a str,
    scenario: &'a str,
    by_seed: BTreeMap<u64, &'a Cell>,
}

/// The cells grouped by (method, scenario), in table order.
fn group_cells(cells: &[Cell]) -> Vec<Group<'_>> {
    let mut map: HashMap<(&str, &str), BTreeMap<u64, &Cell>> = HashMap::new();
    for cell in cells {
        map.entry((cell.method.as_str(), cell.scenario.as_str()))
            .or_default()
            .entry(cell.seed)
            .or_insert(cell);
    }
    let mut groups: Vec<Group> = map
        .into_iter()
        .map(|((method, scenario), by_seed)| Group {
            method,
            scenario,
            by_seed,
        })
        .collect();
    groups.sort_by(|a, b| {
        compare_methods(a.method, b.method).then(compare_scenarios(a.scenario, b.scenario))
    });
    groups
}

fn find_group<'g, 'a>(
    groups: &'g [Group<'a>],
    method: &str,
    scenario: &str,
) -> Option<&'g Group<'a>> {
    groups
        .iter()
        .find(|g| g.method == method && g.scenario == scenario)
}

/// The yardsticks, the first of each (name, scenario), in table order.
fn sorted_yardsticks(yardsticks: &[YardstickResult]) -> Vec<&YardstickResult> {
    let mut seen = BTreeSet::new();
    let mut out: Vec<&YardstickResult> = yardsticks
        .iter()
        .filter(|y| seen.insert((y.name.as_str(), y.scenario.as_str())))
        .collect();
    out.sort_by(|a, b| {
        compare_yardsticks(&a.name, &b.name).then(compare_scenarios(&a.scenario, &b.scenario))
    });
    out
}

/// The bounds, the first of each game and scenario: `bound` before `bound_sync`, each
/// by scale.
fn sorted_bounds(bounds: &[BoundResult]) -> Vec<&BoundResult> {
    let mut seen = BTreeSet::new();
    let mut out: Vec<&BoundResult> = bounds
        .iter()
        .filter(|b| seen.insert((b.name.as_str(), b.scenario.as_str())))
        .collect();
    out.sort_by(|a, b| {
        (a.name != BOUND_NAME, a.name.as_str())
            .cmp(&(b.name != BOUND_NAME, b.name.as_str()))
            .then(compare_scenarios(&a.scenario, &b.scenario))
    });
    out
}

/// Every scenario that appears anywhere, by scale.
fn all_scenarios<'a>(
    cells: &'a [Cell],
    yardsticks: &'a [YardstickResult],
    bounds: &'a [BoundResult],
) -> Vec<&'a str> {
    let mut set: Vec<&str> = cells
        .iter()
        .map(|c| c.scenario.as_str())
        .chain(yardsticks.iter().map(|y| y.scenario.as_str()))
        .chain(bounds.iter().map(|b| b.scenario.as_str()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    set.sort_by(|a, b| compare_scenarios(a, b));
    set
}

// ---------------------------------------------------------------------------------
// Table II rows
// ---------------------------------------------------------------------------------

/// The rows of Table II: one per method and scenario (table order), then the
/// yardsticks (`random`, `chase`, `rule`, others) and the `bound`, each by scale.
///
/// A method row aggregates its cells (one per seed; a repeated seed keeps its first
/// cell): per cell the share of protocol layouts won, the mean return over them and
/// the training minutes; per row their mean and sample std across seeds.
pub fn table_rows(
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
) -> Vec<Row> {
    let mut rows = Vec::new();
    for group in group_cells(cells) {
        let seeds: Vec<&Cell> = group.by_seed.values().copied().collect();
        let wins: Vec<f64> = seeds
            .iter()
            .filter_map(|c| cell_win_rate(&c.eval))
            .collect();
        let rets: Vec<f64> = seeds.iter().filter_map(|c| cell_return(&c.eval)).collect();
        let mins: Vec<f64> = seeds.iter().map(|c| c.train_seconds / 60.0).collect();
        let (win_rate_mean, win_rate_std) = split(mean_std(&wins));
        let (return_mean, return_std) = split(mean_std(&rets));
        let (train_minutes_mean, train_minutes_std) = split(mean_std(&mins));
        rows.push(Row {
            kind: RowKind::Method,
            method: group.method.to_string(),
            scenario: group.scenario.to_string(),
            seeds: Some(seeds.len() as u64),
            return_mean,
            return_std,
            train_minutes_mean,
            train_minutes_std,
            win_rate_mean,
            win_rate_std,
        });
    }
    for y in sorted_yardsticks(yardsticks) {
        let (win, ret) = batch_stats(&y.eval);
        let (win_rate_mean, win_rate_std) = split(win);
        let (return_mean, return_std) = split(ret);
        rows.push(Row {
            kind: RowKind::Yardstick,
            method: y.name.clone(),
            scenario: y.scenario.clone(),
            seeds: Some(1),
            return_mean,
            return_std,
            train_minutes_mean: None,
            train_minutes_std: None,
            win_rate_mean,
            win_rate_std,
        });
    }
    for b in sorted_bounds(bounds) {
        rows.push(Row {
            kind: RowKind::Bound,
            method: b.name.clone(),
            scenario: b.scenario.clone(),
            seeds: None,
            return_mean: None,
            return_std: None,
            train_minutes_mean: None,
            train_minutes_std: None,
            win_rate_mean: share(&b.won),
            win_rate_std: None,
        });
    }
    rows
}

fn split(v: Option<(f64, f64)>) -> (Option<f64>, Option<f64>) {
    match v {
        Some((m, s)) => (Some(m), Some(s)),
        None => (None, None),
    }
}

// ---------------------------------------------------------------------------------
// Formatting
// ---------------------------------------------------------------------------------

/// `x` with `prec` decimals; empty when undefined or not finite; never `-0.000`.
fn num(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => {
            let s = format!("{v:.prec$}");
            match s.strip_prefix('-') {
                Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
                _ => s,
            }
        }
        _ => String::new(),
    }
}

/// Shortest round-trip form of a finite number; empty otherwise.
fn full(x: f64) -> String {
    if x.is_finite() {
        format!("{}", x + 0.0)
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it needs to be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A Markdown table cell: pipes escaped, line breaks removed.
fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// "mean ± std" with `prec` decimals, `scale` applied to both; a dash when undefined.
fn pm(mean: Option<f64>, std: Option<f64>, scale: f64, prec: usize) -> String {
    let m = num(mean.map(|v| v * scale), prec);
    if m.is_empty() {
        return "—".to_string();
    }
    match num(std.map(|v| v * scale), prec) {
        s if s.is_empty() => m,
        s => format!("{m} ± {s}"),
    }
}

// ---------------------------------------------------------------------------------
// table2.csv
// ---------------------------------------------------------------------------------

/// `table2.csv`: [`TABLE2_HEADER`] and one line per row; win rates as fractions with 4
/// decimals, returns and minutes with 3; undefined fields empty.
pub fn table2_csv(rows: &[Row]) -> String {
    let mut out = String::new();
    out.push_str(TABLE2_HEADER);
    out.push('\n');
    for r in rows {
        let seeds = r.seeds.map(|s| s.to_string()).unwrap_or_default();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{}",
            csv_field(&r.method),
            csv_field(&r.scenario),
            seeds,
            num(r.return_mean, 3),
            num(r.return_std, 3),
            num(r.train_minutes_mean, 3),
            num(r.train_minutes_std, 3),
            num(r.win_rate_mean, 4),
            num(r.win_rate_std, 4),
        );
    }
    out
}

// ---------------------------------------------------------------------------------
// table2.md
// ---------------------------------------------------------------------------------

/// The scenarios of the rows, by scale.
fn row_scenarios(rows: &[Row]) -> Vec<&str> {
    let mut s: Vec<&str> = rows
        .iter()
        .map(|r| r.scenario.as_str())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    s.sort_by(|a, b| compare_scenarios(a, b));
    s
}

/// Distinct names of the rows of some kinds, in row order.
fn row_names(rows: &[Row], kinds: &[RowKind]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for r in rows.iter().filter(|r| kinds.contains(&r.kind)) {
        if !names.contains(&r.method) {
            names.push(r.method.clone());
        }
    }
    names
}

/// Table II in the paper's layout: a row per method with Re., Ti. (min) and W.R. (%)
/// per scale, "mean ± std" (across seeds; over the batches for a yardstick), then the
/// yardsticks and the bound under a separator row. A dash where a cell is missing.
pub fn table2_markdown(rows: &[Row]) -> String {
    let scales = row_scenarios(rows);
    if scales.is_empty() {
        return "No results yet.\n".to_string();
    }
    let mut out = String::from("| method |");
    for s in &scales {
        let l = md_cell(&scale_label(s));
        let _ = write!(out, " {l} Re. | {l} Ti. (min) | {l} W.R. (%) |");
    }
    out.push_str("\n| --- |");
    out.push_str(&" ---: |".repeat(3 * scales.len()));
    out.push('\n');
    let line = |out: &mut String, kind: RowKind, name: &str| {
        let _ = write!(out, "| {} |", md_cell(name));
        for s in &scales {
            let row = rows
                .iter()
                .find(|r| r.kind == kind && r.method == name && r.scenario == *s);
            let (re, ti, wr) = match row {
                None => ("—".to_string(), "—".to_string(), "—".to_string()),
                Some(r) if r.kind == RowKind::Bound => {
                    let w = num(r.win_rate_mean.map(|v| 100.0 * v), 1);
                    let w = if w.is_empty() {
                        "—".to_string()
                    } else {
                        format!("≥ {w}")
                    };
                    ("—".to_string(), "—".to_string(), w)
                }
                Some(r) => (
                    pm(r.return_mean, r.return_std, 1.0, 1),
                    pm(r.train_minutes_mean, r.train_minutes_std, 1.0, 1),
                    pm(r.win_rate_mean, r.win_rate_std, 100.0, 1),
                ),
            };
            let _ = write!(out, " {re} | {ti} | {wr} |");
        }
        out.push('\n');
    };
    for name in row_names(rows, &[RowKind::Method]) {
        line(&mut out, RowKind::Method, &name);
    }
    let yard_names = row_names(rows, &[RowKind::Yardstick]);
    let bound_names = row_names(rows, &[RowKind::Bound]);
    if !yard_names.is_empty() || !bound_names.is_empty() {
        out.push_str("| *yardsticks* |");
        out.push_str(&" |".repeat(3 * scales.len()));
        out.push('\n');
        for name in yard_names {
            line(&mut out, RowKind::Yardstick, &name);
        }
        for name in bound_names {
            line(&mut out, RowKind::Bound, &name);
        }
    }
    out
}

/// The paper's Table II numbers beside ours (mean ± std across seeds) for the
/// methods the paper has, at V4, V8 and V12 (Ti. at V12 only, as in learning.md).
pub fn paper_comparison_markdown(rows: &[Row]) -> String {
    let ours = |method: &str, n: u64| {
        rows.iter().find(|r| {
            r.kind == RowKind::Method && r.method == method && scale_number(&r.scenario) == Some(n)
        })
    };
    let mut out = String::from("| method |");
    for n in PAPER_SCALES {
        let _ = write!(
            out,
            " V{n} Re. paper | V{n} Re. here | V{n} W.R. paper | V{n} W.R. here |"
        );
    }
    out.push_str(" V12 Ti. paper | V12 Ti. here |\n| --- |");
    out.push_str(&" ---: |".repeat(4 * PAPER_SCALES.len() + 2));
    out.push('\n');
    for (method, paper_name, numbers, ti) in PAPER_TABLE2 {
        let _ = write!(out, "| {paper_name} (`{method}`) |");
        for (n, (re, wr)) in PAPER_SCALES.iter().zip(numbers) {
            let row = ours(method, *n);
            let here_re = row.map_or("—".to_string(), |r| {
                pm(r.return_mean, r.return_std, 1.0, 1)
            });
            let here_wr = row.map_or("—".to_string(), |r| {
                pm(r.win_rate_mean, r.win_rate_std, 100.0, 1)
            });
            let _ = write!(out, " {re:.0} | {here_re} | {wr:.0} % | {here_wr} % |");
        }
        let here_ti = ours(method, 12).map_or("—".to_string(), |r| {
            pm(r.train_minutes_mean, r.train_minutes_std, 1.0, 1)
        });
        let _ = writeln!(out, " {ti:.0} min | {here_ti} min |");
    }
    out.replace("— %", "—").replace("— min", "—")
}

// ---------------------------------------------------------------------------------
// Paired differences and the bootstrap
// ---------------------------------------------------------------------------------

/// The bootstrap distribution of the mean of `d` (rows = seeds, columns = layouts;
/// rows longer than the shortest are cut to it), sorted ascending: each of `resamples`
/// resamples draws as many seeds as there are rows, with replacement, then as many
/// layouts as there are columns, with replacement, and takes the mean of `d` over the
/// drawn rows x drawn columns. Empty when `d` has no row or no column.
pub fn bootstrap_means(d: &[Vec<f64>], resamples: usize, seed: u64) -> Vec<f64> {
    let s = d.len();
    let l = d.iter().map(Vec::len).min().unwrap_or(0);
    if s == 0 || l == 0 {
        return Vec::new();
    }
    // Deviations from one entry: a constant matrix gives exactly its value back.
    let reference = d[0][0];
    let dev: Vec<f64> = d
        .iter()
        .flat_map(|row| row[..l].iter().map(|v| v - reference))
        .collect();
    // u32 draws: the same stream on every platform.
    let (s32, l32) = (
        u32::try_from(s).unwrap_or(u32::MAX),
        u32::try_from(l).unwrap_or(u32::MAX),
    );
    let n = (s as f64) * (l as f64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut row_counts = vec![0u32; s];
    let mut col_counts = vec![0u32; l];
    let mut means = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        row_counts.fill(0);
        col_counts.fill(0);
        for _ in 0..s {
            row_counts[rng.random_range(0..s32) as usize] += 1;
        }
        for _ in 0..l {
            col_counts[rng.random_range(0..l32) as usize] += 1;
        }
        let mut total = 0.0;
        for (r, &rc) in row_counts.iter().enumerate() {
            if rc == 0 {
                continue;
            }
            let row = &dev[r * l..(r + 1) * l];
            let row_sum: f64 = row
                .iter()
                .zip(&col_counts)
                .map(|(v, &c)| v * f64::from(c))
                .sum();
            total += f64::from(rc) * row_sum;
        }
        means.push(reference + total / n);
    }
    means.sort_by(f64::total_cmp);
    means
}

/// The `p` quantile of an ascending sample as its inverse distribution function: the
/// smallest value with at least a share `p` of the sample at or below it.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() || p.is_nan() {
        return None;
    }
    let n = sorted.len();
    // 1-based rank ceil(p n), guarded against p n landing a hair above an integer.
    let rank = (p.clamp(0.0, 1.0) * n as f64 - 1e-9).ceil().max(0.0) as usize;
    Some(sorted[rank.saturating_sub(1).min(n - 1)])
}

/// The 95 % percentile-bootstrap interval of the mean of `d`, two-way over seeds
/// (rows) and layouts (columns), as [`bootstrap_means`] draws it.
pub fn bootstrap_ci(d: &[Vec<f64>], resamples: usize, seed: u64) -> Option<(f64, f64)> {
    let means = bootstrap_means(d, resamples, seed);
    Some((
        quantile(&means, CI_PERCENTILES.0)?,
        quantile(&means, CI_PERCENTILES.1)?,
    ))
}

fn wins01(wins: &[bool], l: usize) -> Vec<f64> {
    wins[..l].iter().map(|&w| f64::from(u8::from(w))).collect()
}

/// D[s][l] = win(l) - win_g(s, l) of a policy evaluated once (a yardstick, the bound)
/// against every seed of group `g`, over the protocol layouts both have (the common
/// prefix).
fn once_against_group(wins: &[bool], g: &Group) -> Vec<Vec<f64>> {
    let l = g
        .by_seed
        .values()
        .map(|c| c.eval.wins.len())
        .min()
        .unwrap_or(0)
        .min(wins.len());
    let y = wins01(wins, l);
    g.by_seed
        .values()
        .map(|c| {
            let r = wins01(&c.eval.wins, l);
            y.iter().zip(&r).map(|(a, b)| a - b).collect()
        })
        .collect()
}

/// D[s][l] = win_a(s, l) - win_b(s, l) over the seeds both groups have and the
/// protocol layouts both evaluations have (the common prefix).
fn method_matrix(a: &Group, b: &Group) -> Vec<Vec<f64>> {
    let pairs: Vec<(&Cell, &Cell)> = a
        .by_seed
        .iter()
        .filter_map(|(seed, c)| b.by_seed.get(seed).map(|o| (*c, *o)))
        .collect();
    let l = pairs
        .iter()
        .map(|(c, o)| c.eval.wins.len().min(o.eval.wins.len()))
        .min()
        .unwrap_or(0);
    pairs
        .iter()
        .map(|(c, o)| {
            let (m, r) = (wins01(&c.eval.wins, l), wins01(&o.eval.wins, l));
            m.iter().zip(&r).map(|(x, y)| x - y).collect()
        })
        .collect()
}

/// The pairs of methods whose order the paper claims beyond `ours` being best (CTDE
/// above the fully centralised and fully decentralised baselines; SMARL last), as
/// (higher, lower).
pub const CLAIM_PAIRS: &[(&str, &str)] = &[
    ("ctde_hmarl", "fc_hmarl"),
    ("ctde_hmarl", "fd_hmarl"),
    ("fc_hmarl", "smarl"),
    ("fd_hmarl", "smarl"),
    ("ctde_hmarl", "smarl"),
];

/// The paired differences of [`CLAIM_PAIRS`] at every scale where both methods have
/// cells; `method` reads "a − b".
pub fn claim_differences(cells: &[Cell]) -> Vec<PairedDifference> {
    let groups = group_cells(cells);
    let mut scales: Vec<&str> = groups.iter().map(|g| g.scenario).collect();
    scales.sort_by(|a, b| compare_scenarios(a, b));
    scales.dedup();
    let mut out = Vec::new();
    for (a, b) in CLAIM_PAIRS {
        for s in &scales {
            if let (Some(ga), Some(gb)) = (find_group(&groups, a, s), find_group(&groups, b, s)) {
                let name = format!("{a} − {b}");
                out.extend(difference(
                    &name,
                    RowKind::Method,
                    s,
                    &method_matrix(ga, gb),
                ));
            }
        }
    }
    out
}

/// Builds one difference from its matrix; None when the matrix is empty.
fn difference(
    method: &str,
    kind: RowKind,
    scenario: &str,
    d: &[Vec<f64>],
) -> Option<PairedDifference> {
    let s = d.len();
    let l = d.iter().map(Vec::len).min().unwrap_or(0);
    if s == 0 || l == 0 {
        return None;
    }
    let mean = d.iter().flat_map(|r| &r[..l]).sum::<f64>() / (s as f64 * l as f64);
    let (lo, hi) = bootstrap_ci(d, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)?;
    Some(PairedDifference {
        method: method.to_string(),
        kind,
        scenario: scenario.to_string(),
        seeds: s as u64,
        layouts: l as u64,
        win_rate_diff: mean,
        ci_low: lo,
        ci_high: hi,
        excludes_zero: lo > 0.0 || hi < 0.0,
    })
}

/// The paired differences in win rate to `ours`, per scale: for every other method,
/// over the seeds both have; for every yardstick and the bound, over every seed of
/// `ours`; always over the protocol layouts both evaluations have (the common prefix).
/// D[s][l] = win_M(s, l) - win_ours(s, l) (win_Y(l) - win_ours(s, l) for a yardstick);
/// the interval is [`bootstrap_ci`]'s. Methods, then yardsticks, then the bound.
pub fn paired_differences(
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
) -> Vec<PairedDifference> {
    let groups = group_cells(cells);
    let mut out = Vec::new();
    for g in groups.iter().filter(|g| g.method != REFERENCE_METHOD) {
        let Some(ours) = find_group(&groups, REFERENCE_METHOD, g.scenario) else {
            continue;
        };
        out.extend(difference(
            g.method,
            RowKind::Method,
            g.scenario,
            &method_matrix(g, ours),
        ));
    }
    let against_ours = |scenario: &str, other: &[bool]| -> Vec<Vec<f64>> {
        find_group(&groups, REFERENCE_METHOD, scenario)
            .map(|ours| once_against_group(other, ours))
            .unwrap_or_default()
    };
    for y in sorted_yardsticks(yardsticks) {
        let d = against_ours(&y.scenario, &y.eval.wins);
        out.extend(difference(&y.name, RowKind::Yardstick, &y.scenario, &d));
    }
    for b in sorted_bounds(bounds) {
        let d = against_ours(&b.scenario, &b.won);
        out.extend(difference(&b.name, RowKind::Bound, &b.scenario, &d));
    }
    out
}

/// Each method against yardstick `base` (`chase`, `rule`) of its own game, per scale
/// (see [`own_game_yardstick`]): D[s][l] = win_M(s, l) - win_Y(l) over every seed of
/// the method and the protocol layouts both have.
pub fn own_game_differences(
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    base: &str,
) -> Vec<OwnGameDifference> {
    let mut out = Vec::new();
    for g in &group_cells(cells) {
        let Some(y) = own_game_yardstick(g.method, base, g.scenario, yardsticks) else {
            continue;
        };
        // The method minus the yardstick: the yardstick-minus-method matrix negated
        // (exactly, entry by entry).
        let d: Vec<Vec<f64>> = once_against_group(&y.eval.wins, g)
            .into_iter()
            .map(|row| row.into_iter().map(|x| -x).collect())
            .collect();
        out.extend(
            difference(g.method, RowKind::Method, g.scenario, &d).map(|difference| {
                OwnGameDifference {
                    yardstick: y.name.clone(),
                    difference,
                }
            }),
        );
    }
    out
}

/// The own-game differences as rows of a paired table, labelled "M − Y".
fn own_game_labelled(d: &[OwnGameDifference]) -> Vec<PairedDifference> {
    d.iter()
        .map(|o| PairedDifference {
            method: format!("{} − {}", o.difference.method, o.yardstick),
            ..o.difference.clone()
        })
        .collect()
}

/// The paired differences as a Markdown table: a row per method / yardstick, a column
/// per scale, "Δ [low, high]" in percentage points, bold where the interval excludes 0.
pub fn paired_markdown(diffs: &[PairedDifference]) -> String {
    let mut scales: Vec<&str> = diffs
        .iter()
        .map(|d| d.scenario.as_str())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    scales.sort_by(|a, b| compare_scenarios(a, b));
    if scales.is_empty() {
        return "No paired comparison yet (it needs `ours` and another method, a yardstick \
                or the bound at the same scale).\n"
            .to_string();
    }
    let mut names: Vec<(RowKind, &str)> = Vec::new();
    for d in diffs {
        if !names.contains(&(d.kind, d.method.as_str())) {
            names.push((d.kind, d.method.as_str()));
        }
    }
    let mut out = String::from("| vs `ours` |");
    for s in &scales {
        let _ = write!(
            out,
            " {} Δ W.R. (points) [95 % CI] |",
            md_cell(&scale_label(s))
        );
    }
    out.push_str("\n| --- |");
    out.push_str(&" ---: |".repeat(scales.len()));
    out.push('\n');
    for (kind, name) in names {
        let _ = write!(out, "| {} |", md_cell(name));
        for s in &scales {
            let cell = diffs
                .iter()
                .find(|d| d.kind == kind && d.method == name && d.scenario == *s);
            match cell {
                None => out.push_str(" — |"),
                Some(d) => {
                    let text = format!(
                        "{} [{}, {}]",
                        signed(100.0 * d.win_rate_diff),
                        signed(100.0 * d.ci_low),
                        signed(100.0 * d.ci_high)
                    );
                    if d.excludes_zero {
                        let _ = write!(out, " **{text}** |");
                    } else {
                        let _ = write!(out, " {text} |");
                    }
                }
            }
        }
        out.push('\n');
    }
    out
}

/// A difference in points with an explicit sign (`+3.0`, `-12.5`, `0.0`).
fn signed(x: f64) -> String {
    let s = num(Some(x), 1);
    if s.is_empty() || s.starts_with('-') || s.bytes().all(|b| b == b'0' || b == b'.') {
        s
    } else {
        format!("+{s}")
    }
}

/// The seeds and layouts behind each scale, one line per scale.
fn counts_markdown(
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
    diffs: &[PairedDifference],
) -> String {
    let groups = group_cells(cells);
    let yards = sorted_yardsticks(yardsticks);
    let bnds = sorted_bounds(bounds);
    let plural = |n: usize| if n == 1 { "" } else { "s" };
    let mut out = String::new();
    for scenario in all_scenarios(cells, yardsticks, bounds) {
        let here: Vec<&Group> = groups.iter().filter(|g| g.scenario == scenario).collect();
        let mut parts: Vec<String> = Vec::new();
        let seed_counts: BTreeSet<usize> = here.iter().map(|g| g.by_seed.len()).collect();
        let names: Vec<&str> = here.iter().map(|g| g.method).collect();
        match (seed_counts.len(), seed_counts.first()) {
            (0, _) => parts.push("no trained cell".to_string()),
            (1, Some(&n)) if names.len() == 1 => {
                parts.push(format!("{n} seed{} of {}", plural(n), names[0]));
            }
            (1, Some(&n)) => {
                parts.push(format!(
                    "{n} seed{} for each of {}",
                    plural(n),
                    names.join(", ")
                ));
            }
            _ => {
                let list: Vec<String> = here
                    .iter()
                    .map(|g| format!("{} {}", g.method, g.by_seed.len()))
                    .collect();
                parts.push(format!("seeds {}", list.join(", ")));
            }
        }
        let cell_layouts: BTreeSet<usize> = here
            .iter()
            .flat_map(|g| g.by_seed.values().map(|c| c.eval.wins.len()))
            .collect();
        let batch_sizes: BTreeSet<u64> = here
            .iter()
            .flat_map(|g| g.by_seed.values().map(|c| c.eval.episodes_per_batch))
            .collect();
        if !here.is_empty() {
            let mut text = format!(
                "{} protocol layouts per evaluation",
                range_text(&cell_layouts)
            );
            if let (1, Some(&l), 1, Some(&b)) = (
                cell_layouts.len(),
                cell_layouts.first(),
                batch_sizes.len(),
                batch_sizes.first(),
            ) {
                let b = usize::try_from(b).unwrap_or(0);
                if b > 0 && l % b == 0 {
                    let _ = write!(
                        text,
                        " ({} batch{} of {b})",
                        l / b,
                        if l / b == 1 { "" } else { "es" }
                    );
                }
            }
            parts.push(text);
        }
        let ys: Vec<&&YardstickResult> = yards.iter().filter(|y| y.scenario == scenario).collect();
        if !ys.is_empty() {
            let y_layouts: BTreeSet<usize> = ys.iter().map(|y| y.eval.wins.len()).collect();
            let y_names: Vec<&str> = ys.iter().map(|y| y.name.as_str()).collect();
            parts.push(format!(
                "yardstick{} {} on {} layouts",
                plural(ys.len()),
                y_names.join(", "),
                range_text(&y_layouts)
            ));
        }
        for b in bnds.iter().filter(|b| b.scenario == scenario) {
            parts.push(format!(
                "{}: {} tries per layout on {} layouts",
                b.name,
                b.tries,
                b.won.len()
            ));
        }
        let paired: Vec<&PairedDifference> =
            diffs.iter().filter(|d| d.scenario == scenario).collect();
        if !paired.is_empty() {
            let ls: BTreeSet<usize> = paired.iter().map(|d| d.layouts as usize).collect();
            let mut text = format!("comparisons paired over {} layouts", range_text(&ls));
            let ours_seeds =
                find_group(&groups, REFERENCE_METHOD, scenario).map_or(0, |g| g.by_seed.len());
            let fewer: Vec<String> = paired
                .iter()
                .filter(|d| d.kind == RowKind::Method)
                .filter(|d| {
                    let own =
                        find_group(&groups, &d.method, scenario).map_or(0, |g| g.by_seed.len());
                    d.seeds as usize != own || d.seeds as usize != ours_seeds
                })
                .map(|d| format!("{} {}", d.method, d.seeds))
                .collect();
            if !fewer.is_empty() {
                let _ = write!(text, " (seeds in common with `ours`: {})", fewer.join(", "));
            }
            parts.push(text);
        }
        let _ = writeln!(out, "- {}: {}.", scale_label(scenario), parts.join("; "));
    }
    out
}

fn range_text(values: &BTreeSet<usize>) -> String {
    match (values.first(), values.last()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        (Some(a), Some(b)) => format!("{a}–{b}"),
        _ => "0".to_string(),
    }
}

/// The whole of `table2.md`, for cells trained at `budget`.
fn report_markdown(
    budget: Budget,
    rows: &[Row],
    diffs: &[PairedDifference],
    own_game: &[(&str, Vec<OwnGameDifference>)],
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
) -> String {
    let mut out = String::from("# Table II: performance across swarm sizes\n\n");
    let _ = write!(
        out,
        "Training budget: `{}`, {} (learning.md, \"Budgets\"; learn/configs/budgets/{}.toml).\n\n",
        budget.name(),
        budget.about(),
        budget.name()
    );
    out.push_str(
        "Greedy policy on the evaluation protocol's layouts (learning.md, \"Evaluation \
         protocol\"). Re.: episode return; Ti.: wall time of training in minutes; W.R.: \
         share of layouts won, in %. Methods: mean ± sample std across seeds (per seed, \
         the win rate and mean return over all its protocol layouts). Yardsticks: one \
         evaluation on the same layouts, ± std over its batches (`chase_sync`, \
         `rule_sync`: the same policies in the game without EDM that `no_edm` plays). \
         Bound: the share of \
         layouts that some try of a search over blue's decisions wins (what no policy \
         can be expected to pass).\n\n",
    );
    out.push_str(&table2_markdown(rows));
    out.push_str("\n## The paper's numbers beside ours\n\n");
    out.push_str(
        "The paper's Table II was measured in its own simulator against a weaker \
         opponent: a direction, not a target. \"here\" is this report's mean ± std \
         across seeds; the ablations have no numbers in the paper's Table II. The paper's \
         training times are on one NVIDIA L40S.\n\n",
    );
    out.push_str(&paper_comparison_markdown(rows));
    out.push_str("\n## Paired differences in win rate to `ours`\n\n");
    let _ = write!(
        out,
        "Δ = win rate of the row minus that of `ours`, in percentage points, on the same \
         layouts. Seed s of every method trains on the same training layout and every \
         method is evaluated on the same protocol layouts, so the differences \
         D[s][l] = win(s, l) − win_ours(s, l) are paired over the seeds both methods have \
         and the layouts (a yardstick or the bound, evaluated once: D[s][l] = win(l) − \
         win_ours(s, l) over every seed of `ours`). Δ is the mean of D. The 95 % interval \
         is a two-way percentile bootstrap: each of {BOOTSTRAP_RESAMPLES} resamples draws \
         the seeds with replacement and, independently, the layouts with replacement, and \
         takes the mean of D over the drawn seeds × drawn layouts; the interval runs from \
         the {:.1} % to the {:.1} % percentile of those means (ChaCha8 generator, fixed \
         seed {BOOTSTRAP_SEED}, so the report is reproducible). **Bold**: the interval \
         excludes 0.\n\n",
        100.0 * CI_PERCENTILES.0,
        100.0 * CI_PERCENTILES.1
    );
    out.push_str(&paired_markdown(diffs));
    out.push_str("\n## Each method against the yardsticks of its own game\n\n");
    out.push_str(
        "Δ = win rate of the method minus that of always chase (first table) and of the \
         rule (second), in points, on the same protocol layouts, over every seed of the \
         method, bootstrapped as above. Each method is read against the yardstick played \
         in its own game: `no_edm` re-decides every `macro_actions.n_sync` steps, and \
         always chase and the rule played that way (`chase_sync`, `rule_sync`) are other \
         policies, with other win rates, than in the event-driven game of the other \
         methods. SMARL, without macro-actions, is read against the event-driven ones.\n\n",
    );
    for (base, d) in own_game {
        if d.is_empty() {
            let _ = writeln!(
                out,
                "No method has a `{base}` yardstick at its scale yet.\n"
            );
        } else {
            let header = format!("| method − {base} |");
            let table = paired_markdown(&own_game_labelled(d));
            out.push_str(&table.replacen("| vs `ours` |", &header, 1));
            out.push('\n');
        }
    }
    out.push_str("## The paper's other orderings, paired\n\n");
    out.push_str(
        "CTDE-HMARL above FC-HMARL and FD-HMARL, and SMARL last: each row is the \
         difference in win rate of the first method minus the second (points), paired and \
         bootstrapped as above. A claim holds here where the interval lies above 0.\n\n",
    );
    let claims = claim_differences(cells);
    if claims.is_empty() {
        out.push_str("No pair measured yet.\n");
    } else {
        out.push_str(&paired_markdown(&claims).replacen("| vs `ours` |", "| pair |", 1));
    }
    out.push_str("\n## Seeds and layouts behind the numbers\n\n");
    let counts = counts_markdown(cells, yardsticks, bounds, diffs);
    if counts.is_empty() {
        out.push_str("Nothing measured yet.\n");
    } else {
        out.push_str(&counts);
    }
    out
}

// ---------------------------------------------------------------------------------
// Curves as CSV
// ---------------------------------------------------------------------------------

/// The cells sorted by method, scenario and seed (every cell, repeated seeds included).
fn sorted_cells(cells: &[Cell]) -> Vec<&Cell> {
    let mut v: Vec<&Cell> = cells.iter().collect();
    v.sort_by(|a, b| {
        compare_methods(&a.method, &b.method)
            .then(compare_scenarios(&a.scenario, &b.scenario))
            .then(a.seed.cmp(&b.seed))
    });
    v
}

/// `curves.csv`: every training episode of every cell (`win` as 1 / 0).
pub fn curves_csv(cells: &[Cell]) -> String {
    let mut out = format!("{CURVES_HEADER}\n");
    for c in sorted_cells(cells) {
        let (m, s) = (csv_field(&c.method), csv_field(&c.scenario));
        for p in &c.curve {
            let _ = writeln!(
                out,
                "{m},{s},{},{},{},{}",
                c.seed,
                p.episode,
                full(p.ret),
                u8::from(p.win)
            );
        }
    }
    out
}

/// `eval_curves.csv`: every periodic evaluation of every cell (win rate as a fraction).
pub fn eval_curves_csv(cells: &[Cell]) -> String {
    let mut out = format!("{EVAL_CURVES_HEADER}\n");
    for c in sorted_cells(cells) {
        let (m, s) = (csv_field(&c.method), csv_field(&c.scenario));
        for p in &c.eval_curve {
            let _ = writeln!(
                out,
                "{m},{s},{},{},{},{}",
                c.seed,
                p.episode,
                full(p.win_rate),
                full(p.ret)
            );
        }
    }
    out
}

// ---------------------------------------------------------------------------------
// Curves across seeds
// ---------------------------------------------------------------------------------

/// Trailing moving average: point i is the mean of points max(0, i + 1 - window)..=i
/// (a window of 0 or 1 leaves the values as they are).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= w {
            sum -= values[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

/// A curve across seeds: at each episode, the mean and sample std across seeds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Band {
    pub episodes: Vec<u64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

/// Aligns the seeds' series by episode (only the episodes that every seed has, each
/// seed's first finite value at an episode), smooths each seed's aligned series with a
/// trailing moving average of `window` points, and takes mean and sample std across
/// seeds at each episode.
pub fn seed_band(series: &[Vec<(u64, f64)>], window: usize) -> Band {
    let maps: Vec<BTreeMap<u64, f64>> = series
        .iter()
        .map(|s| {
            let mut m = BTreeMap::new();
            for &(e, v) in s.iter().filter(|(_, v)| v.is_finite()) {
                m.entry(e).or_insert(v);
            }
            m
        })
        .collect();
    let Some(first) = maps.first() else {
        return Band::default();
    };
    let episodes: Vec<u64> = first
        .keys()
        .copied()
        .filter(|e| maps.iter().all(|m| m.contains_key(e)))
        .collect();
    let smoothed: Vec<Vec<f64>> = maps
        .iter()
        .map(|m| {
            let v: Vec<f64> = episodes.iter().map(|e| m[e]).collect();
            moving_average(&v, window)
        })
        .collect();
    let mut band = Band {
        episodes: episodes.clone(),
        ..Band::default()
    };
    for i in 0..episodes.len() {
        let at: Vec<f64> = smoothed.iter().map(|s| s[i]).collect();
        let (m, s) = mean_std(&at).unwrap_or((0.0, 0.0));
        band.mean.push(m);
        band.std.push(s);
    }
    band
}

// ---------------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------------

/// The colour of a method, the same in every figure.
fn method_color(name: &str) -> RGBColor {
    match name {
        "ours" => RGBColor(214, 39, 40),
        "smarl" => RGBColor(31, 119, 180),
        "fc_hmarl" => RGBColor(44, 160, 44),
        "fd_hmarl" => RGBColor(148, 103, 189),
        "ctde_hmarl" => RGBColor(255, 127, 14),
        "no_edm" => RGBColor(23, 190, 207),
        "no_ess" => RGBColor(140, 86, 75),
        "no_ta" => RGBColor(227, 119, 194),
        "no_tc" => RGBColor(188, 189, 34),
        other => {
            const EXTRA: [RGBColor; 6] = [
                RGBColor(57, 59, 121),
                RGBColor(99, 121, 57),
                RGBColor(140, 109, 49),
                RGBColor(132, 60, 57),
                RGBColor(123, 65, 115),
                RGBColor(49, 130, 189),
            ];
            let h = other.bytes().fold(2_166_136_261u32, |h, b| {
                (h ^ u32::from(b)).wrapping_mul(16_777_619)
            });
            EXTRA[h as usize % EXTRA.len()]
        }
    }
}

/// Colour and dash (length, gap) of a yardstick's line.
fn yardstick_style(name: &str) -> (RGBColor, (u32, u32)) {
    match name {
        "random" => (RGBColor(150, 150, 150), (4, 4)),
        "chase" => (RGBColor(90, 90, 90), (10, 6)),
        "rule" => (RGBColor(40, 40, 40), (18, 6)),
        "chase_sync" => (RGBColor(23, 150, 165), (10, 6)),
        "rule_sync" => (RGBColor(10, 95, 105), (18, 6)),
        BOUND_NAME => (RGBColor(0, 0, 0), (6, 3)),
        "bound_sync" => (RGBColor(10, 95, 105), (6, 3)),
        _ => (RGBColor(120, 120, 120), (2, 4)),
    }
}

struct FigLine {
    name: String,
    legend: String,
    color: RGBColor,
    ret: Band,
    win: Band,
    win_markers: bool,
}

struct FigYard {
    name: String,
    legend: String,
    color: RGBColor,
    dash: (u32, u32),
    ret: Option<f64>,
    win: Option<f64>,
}

struct Figure {
    title: String,
    lines: Vec<FigLine>,
    yards: Vec<FigYard>,
    win_desc: String,
    fallback_note: Option<String>,
}

/// The figure of some methods at one scale; None when none of them has a cell there.
fn build_figure(
    number: u32,
    what: &str,
    methods: &[&str],
    scenario: &str,
    groups: &[Group],
    yardsticks: &[&YardstickResult],
    bounds: &[&BoundResult],
) -> Option<Figure> {
    let present: Vec<&Group> = methods
        .iter()
        .filter_map(|m| find_group(groups, m, scenario))
        .collect();
    if present.is_empty() {
        return None;
    }
    let counts: BTreeSet<usize> = present.iter().map(|g| g.by_seed.len()).collect();
    let mut lines = Vec::new();
    let (mut any_eval, mut any_fallback) = (false, false);
    for g in &present {
        let seeds: Vec<&Cell> = g.by_seed.values().copied().collect();
        let rets: Vec<Vec<(u64, f64)>> = seeds
            .iter()
            .map(|c| c.curve.iter().map(|p| (p.episode, p.ret)).collect())
            .collect();
        let evals: Vec<Vec<(u64, f64)>> = seeds
            .iter()
            .map(|c| {
                c.eval_curve
                    .iter()
                    .map(|p| (p.episode, 100.0 * p.win_rate))
                    .collect()
            })
            .collect();
        let eval_band = seed_band(&evals, 1);
        let from_eval = evals.iter().all(|e| !e.is_empty()) && !eval_band.episodes.is_empty();
        let win = if from_eval {
            any_eval = true;
            eval_band
        } else {
            any_fallback = true;
            let wins: Vec<Vec<(u64, f64)>> = seeds
                .iter()
                .map(|c| {
                    c.curve
                        .iter()
                        .map(|p| (p.episode, 100.0 * f64::from(u8::from(p.win))))
                        .collect()
                })
                .collect();
            seed_band(&wins, WIN_SMOOTHING)
        };
        let n = seeds.len();
        let mut legend = format!("{}{}", g.method, if from_eval { "" } else { "*" });
        if counts.len() > 1 {
            let _ = write!(legend, " ({n} seed{})", if n == 1 { "" } else { "s" });
        }
        lines.push(FigLine {
            name: g.method.to_string(),
            legend,
            color: method_color(g.method),
            ret: seed_band(&rets, RETURN_SMOOTHING),
            win,
            win_markers: from_eval,
        });
    }
    let seeds_text = match (counts.first(), counts.last()) {
        (Some(1), Some(1)) => "1 seed".to_string(),
        (Some(a), Some(b)) if a == b => format!("{a} seeds"),
        (Some(a), Some(b)) => format!("{a}–{b} seeds per method"),
        _ => String::new(),
    };
    // The yardsticks of the game without EDM only beside a method that plays it.
    let sync_shown = present
        .iter()
        .any(|g| method_timing(g.method) == Some(crate::config::Timing::Sync));
    let mut yards = Vec::new();
    for y in yardsticks
        .iter()
        .filter(|y| y.scenario == scenario && (sync_shown || !is_sync_yardstick(&y.name)))
    {
        let (color, dash) = yardstick_style(&y.name);
        let (ret, win, legend) = match &y.validation {
            Some(v) => (
                Some(v.ret).filter(|r| r.is_finite()),
                Some(100.0 * v.win_rate).filter(|w| w.is_finite()),
                y.name.clone(),
            ),
            None => (
                cell_return(&y.eval),
                cell_win_rate(&y.eval).map(|w| 100.0 * w),
                format!("{} (protocol layouts)", y.name),
            ),
        };
        yards.push(FigYard {
            name: y.name.clone(),
            legend,
            color,
            dash,
            ret,
            win,
        });
    }
    for b in bounds
        .iter()
        .filter(|b| b.scenario == scenario && (sync_shown || !is_sync_yardstick(&b.name)))
    {
        let (color, dash) = yardstick_style(&b.name);
        yards.push(FigYard {
            name: b.name.clone(),
            legend: format!("{} (winnable, protocol layouts)", b.name),
            color,
            dash,
            ret: None,
            win: share(&b.won).map(|w| 100.0 * w),
        });
    }
    let win_desc = match (any_eval, any_fallback) {
        (true, false) => "win rate, % (greedy evaluation on validation layouts)",
        (false, _) => "win rate, % (training wins, moving average over 10 episodes)",
        (true, true) => "win rate, % (greedy evaluation; * training wins, MA 10)",
    }
    .to_string();
    let fallback_note = (any_eval && any_fallback).then(|| {
        format!(
            "* no evaluation points: moving average of training wins over {WIN_SMOOTHING} episodes"
        )
    });
    Some(Figure {
        title: format!(
            "Fig. {number} ({what}), {}: {seeds_text}",
            scale_label(scenario)
        ),
        lines,
        yards,
        win_desc,
        fallback_note,
    })
}

fn register_font() -> io::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(io::Error::other(
            "the embedded DejaVu Sans font does not load",
        ))
    }
}

/// Value range of some numbers, padded by 5 %, never empty or inverted.
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

enum Sample {
    Line(RGBColor),
    Dash(RGBColor, (u32, u32)),
    Band,
    Text,
}

struct PanelLine<'a> {
    band: &'a Band,
    color: RGBColor,
    markers: bool,
    thick: bool,
}

struct PanelYard {
    label: String,
    value: f64,
    color: RGBColor,
    dash: (u32, u32),
}

/// The least room right of a panel's plot for the yardsticks' labels; a wider label
/// (e.g. `bound_sync ≥100%`) widens it.
const LABEL_MARGIN: u32 = 120;
/// Gap between the plot's right edge and a yardstick's label, in pixels.
const LABEL_GAP: i32 = 6;
/// Size of the yardsticks' labels.
const LABEL_FONT_SIZE: u32 = 16;

#[allow(clippy::too_many_arguments)]
fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    x_range: (f64, f64),
    y_range: (f64, f64),
    lines: &[PanelLine],
    yards: &[PanelYard],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let prec = |span: f64| match span {
        s if s >= 20.0 => 0,
        s if s >= 2.0 => 1,
        _ => 2,
    };
    let x_span = x_range.1 - x_range.0;
    let (x_prec, y_prec) = (usize::from(x_span < 2.0), prec(y_range.1 - y_range.0));
    // Whole episodes: no more labels than episodes in the range.
    let x_labels = (x_span.clamp(0.0, 100.0) as usize + 1).clamp(2, 10);
    // Room for the widest label, so none is cut at the panel's edge.
    let label_style = TextStyle::from((FONT, LABEL_FONT_SIZE).into_font());
    let mut margin_right = LABEL_MARGIN;
    for y in yards {
        let (w, _) = area.estimate_text_size(&y.label, &label_style)?;
        margin_right = margin_right.max(w + 2 * LABEL_GAP as u32); // a gap on each side
    }
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 24))
        .margin(12)
        .margin_right(margin_right)
        .x_label_area_size(56)
        .y_label_area_size(76)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
    chart
        .configure_mesh()
        .x_desc("training episode")
        .y_desc(y_desc)
        .label_style((FONT, 17))
        .axis_desc_style((FONT, 19))
        .x_labels(x_labels)
        .y_labels(8)
        .x_label_formatter(&|x| num(Some(*x), x_prec))
        .y_label_formatter(&|y| num(Some(*y), y_prec))
        .max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    // Bands first, then the yardsticks, then the lines: nothing hides a line.
    for l in lines {
        if l.band.episodes.len() < 2 || l.band.std.iter().all(|s| *s <= 0.0) {
            continue;
        }
        let clamp = |v: f64| v.clamp(y_range.0, y_range.1);
        let mut pts: Vec<(f64, f64)> = l
            .band
            .episodes
            .iter()
            .zip(l.band.mean.iter().zip(&l.band.std))
            .map(|(e, (m, s))| (*e as f64, clamp(m + s)))
            .collect();
        pts.extend(
            l.band
                .episodes
                .iter()
                .zip(l.band.mean.iter().zip(&l.band.std))
                .rev()
                .map(|(e, (m, s))| (*e as f64, clamp(m - s))),
        );
        chart.draw_series(std::iter::once(Polygon::new(
            pts,
            l.color.mix(0.13).filled(),
        )))?;
    }
    for y in yards {
        chart.draw_series(DashedLineSeries::new(
            vec![(x_range.0, y.value), (x_range.1, y.value)],
            y.dash.0,
            y.dash.1,
            y.color.stroke_width(2),
        ))?;
    }
    for l in lines {
        let pts: Vec<(f64, f64)> = l
            .band
            .episodes
            .iter()
            .zip(&l.band.mean)
            .map(|(e, m)| (*e as f64, *m))
            .collect();
        let width = if l.thick { 4 } else { 3 };
        chart.draw_series(LineSeries::new(pts.clone(), l.color.stroke_width(width)))?;
        if l.markers || pts.len() == 1 {
            chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, l.color.filled())))?;
        }
    }
    // Yardstick labels in the right margin, at their line's height, spread apart.
    let plot = chart.plotting_area();
    let (xr, yr) = plot.get_pixel_range();
    let mut labels: Vec<(i32, &PanelYard)> = yards
        .iter()
        .map(|y| (plot.map_coordinate(&(x_range.1, y.value)).1, y))
        .collect();
    labels.sort_by_key(|(py, _)| *py);
    let gap = 19;
    for i in 1..labels.len() {
        labels[i].0 = labels[i].0.max(labels[i - 1].0 + gap);
    }
    if let Some(last) = labels.last().map(|l| l.0) {
        let overflow = last - (yr.end - 8);
        if overflow > 0 {
            for l in labels.iter_mut() {
                l.0 -= overflow;
            }
        }
    }
    for (py, y) in labels {
        let style = label_style
            .color(&y.color)
            .pos(Pos::new(HPos::Left, VPos::Center));
        root.draw(&Text::new(y.label.clone(), (xr.end + LABEL_GAP, py), style))?;
    }
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let body = root.margin(10, 0, 0, 0).titled(&fig.title, (FONT, 30))?;
    // The legend: a strip under both panels, wrapped into rows.
    let mut entries: Vec<(Sample, String)> = fig
        .lines
        .iter()
        .map(|l| (Sample::Line(l.color), l.legend.clone()))
        .collect();
    entries.push((Sample::Band, "±1 std across seeds".to_string()));
    entries.extend(
        fig.yards
            .iter()
            .map(|y| (Sample::Dash(y.color, y.dash), y.legend.clone())),
    );
    if let Some(note) = &fig.fallback_note {
        entries.push((Sample::Text, note.clone()));
    }
    let font = TextStyle::from((FONT, 18).into_font());
    let (w, _) = body.dim_in_pixel();
    let (pad, sample_w, row_h) = (24i32, 34i32, 28i32);
    let mut placed: Vec<(i32, i32, usize)> = Vec::new();
    let (mut x, mut row) = (pad, 0i32);
    for (i, (sample, text)) in entries.iter().enumerate() {
        let (tw, _) = body.estimate_text_size(text, &font)?;
        let sw = if matches!(sample, Sample::Text) {
            0
        } else {
            sample_w + 8
        };
        let width = sw + tw as i32 + 28;
        if x > pad && x + width > w as i32 - pad {
            x = pad;
            row += 1;
        }
        placed.push((x, row, i));
        x += width;
    }
    let legend_h = (row + 1) * row_h + 12;
    let body_h = body.dim_in_pixel().1 as i32;
    let (panels, legend) = body.split_vertically((body_h - legend_h).max(body_h / 2));
    let (left, right) = panels.split_horizontally(w as i32 / 2);

    let x_range = padded_x(fig);
    let ret_range = padded_range(
        fig.lines
            .iter()
            .flat_map(|l| {
                l.ret
                    .mean
                    .iter()
                    .zip(&l.ret.std)
                    .flat_map(|(m, s)| [m + s, m - s])
            })
            .chain(fig.yards.iter().filter_map(|y| y.ret)),
    );
    let panel_lines = |ret: bool| -> Vec<PanelLine> {
        fig.lines
            .iter()
            .map(|l| PanelLine {
                band: if ret { &l.ret } else { &l.win },
                color: l.color,
                markers: !ret && l.win_markers,
                thick: l.name == REFERENCE_METHOD,
            })
            .collect()
    };
    let yard_lines = |ret: bool| -> Vec<PanelYard> {
        fig.yards
            .iter()
            .filter_map(|y| {
                let v = if ret { y.ret } else { y.win }?;
                let label = if ret {
                    format!("{} {v:.1}", y.name)
                } else if y.name.starts_with(BOUND_NAME) {
                    format!("{} ≥{v:.0}%", y.name)
                } else {
                    format!("{} {v:.0}%", y.name)
                };
                Some(PanelYard {
                    label,
                    value: v,
                    color: y.color,
                    dash: y.dash,
                })
            })
            .collect()
    };
    draw_panel(
        root,
        &left,
        "Training return",
        &format!("episode return (moving average over {RETURN_SMOOTHING} episodes)"),
        x_range,
        ret_range,
        &panel_lines(true),
        &yard_lines(true),
    )?;
    draw_panel(
        root,
        &right,
        "Win rate",
        &fig.win_desc,
        x_range,
        (0.0, 100.0),
        &panel_lines(false),
        &yard_lines(false),
    )?;
    // Legend entries.
    for (x, row, i) in placed {
        let (sample, text) = &entries[i];
        let cy = 6 + row * row_h + row_h / 2;
        let mut tx = x;
        match sample {
            Sample::Line(c) => {
                legend.draw(&PathElement::new(
                    vec![(x, cy), (x + sample_w, cy)],
                    c.stroke_width(4),
                ))?;
                tx += sample_w + 8;
            }
            Sample::Dash(c, (d, g)) => {
                legend.draw(&DashedPathElement::new(
                    vec![(x, cy), (x + sample_w, cy)],
                    *d,
                    *g,
                    c.stroke_width(2),
                ))?;
                tx += sample_w + 8;
            }
            Sample::Band => {
                legend.draw(&Rectangle::new(
                    [(x, cy - 8), (x + sample_w, cy + 8)],
                    BLACK.mix(0.13).filled(),
                ))?;
                tx += sample_w + 8;
            }
            Sample::Text => {}
        }
        let style = font
            .clone()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        legend.draw(&Text::new(text.clone(), (tx, cy), style))?;
    }
    Ok(())
}

/// The episode range of a figure (both panels share it).
fn padded_x(fig: &Figure) -> (f64, f64) {
    let eps = fig
        .lines
        .iter()
        .flat_map(|l| l.ret.episodes.iter().chain(&l.win.episodes))
        .map(|e| *e as f64);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in eps {
        lo = lo.min(e);
        hi = hi.max(e);
    }
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo < 1.0 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    }
}

fn render(dir: &Path, stem: &str, fig: &Figure) -> io::Result<Vec<String>> {
    let err = |e: String| io::Error::other(format!("{stem}: {e}"));
    let svg = format!("{stem}.svg");
    let png = format!("{stem}.png");
    {
        let path = dir.join(&svg);
        let root = SVGBackend::new(&path, FIGURE_SIZE).into_drawing_area();
        draw_figure(&root, fig).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    {
        let path = dir.join(&png);
        let root = BitMapBackend::new(&path, FIGURE_SIZE).into_drawing_area();
        draw_figure(&root, fig).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(vec![svg, png])
}

/// Draws `fig2_<scale>` (baselines) and `fig3_<scale>` (ablations), SVG and PNG, for
/// every scale where one of the figure's methods has a cell; returns the file names.
pub fn write_figures(
    dir: &Path,
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
) -> io::Result<Vec<String>> {
    let groups = group_cells(cells);
    let yards = sorted_yardsticks(yardsticks);
    let bnds = sorted_bounds(bounds);
    let mut scenarios: Vec<&str> = groups
        .iter()
        .map(|g| g.scenario)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    scenarios.sort_by(|a, b| compare_scenarios(a, b));
    let mut files = Vec::new();
    for scenario in scenarios {
        for (number, what, methods) in [(2, "baselines", &BASELINES), (3, "ablations", &ABLATIONS)]
        {
            let Some(fig) = build_figure(number, what, methods, scenario, &groups, &yards, &bnds)
            else {
                continue;
            };
            register_font()?;
            let stem = format!("fig{number}_{}", file_safe(scenario));
            files.extend(render(dir, &stem, &fig)?);
        }
    }
    Ok(files)
}

/// A scenario name safe in a file name.
fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------
// The report
// ---------------------------------------------------------------------------------

/// Writes the whole report into `dir` (created if missing): `table2.csv`, `table2.md`,
/// `curves.csv`, `eval_curves.csv` and the figures, and returns what it wrote.
pub fn write_report(
    dir: &Path,
    budget: Budget,
    cells: &[Cell],
    yardsticks: &[YardstickResult],
    bounds: &[BoundResult],
) -> io::Result<ReportSummary> {
    fs::create_dir_all(dir)?;
    let rows = table_rows(cells, yardsticks, bounds);
    let differences = paired_differences(cells, yardsticks, bounds);
    // Every method against always chase, then the rule, of its own game.
    let own_game: Vec<(&str, Vec<OwnGameDifference>)> = OWN_GAME_YARDSTICKS
        .iter()
        .map(|&base| (base, own_game_differences(cells, yardsticks, base)))
        .collect();
    let mut files = Vec::new();
    let mut write = |name: &str, text: String| -> io::Result<()> {
        fs::write(dir.join(name), text)?;
        files.push(name.to_string());
        Ok(())
    };
    write("table2.csv", table2_csv(&rows))?;
    write(
        "table2.md",
        report_markdown(
            budget,
            &rows,
            &differences,
            &own_game,
            cells,
            yardsticks,
            bounds,
        ),
    )?;
    write("curves.csv", curves_csv(cells))?;
    write("eval_curves.csv", eval_curves_csv(cells))?;
    files.extend(write_figures(dir, cells, yardsticks, bounds)?);
    Ok(ReportSummary {
        rows,
        differences,
        own_game: own_game.into_iter().flat_map(|(_, d)| d).collect(),
        files,
    })
}

// ---------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn outcomes(wins: &[u8], returns: &[f64], per_batch: u64) -> Outcomes {
        Outcomes {
            episodes_per_batch: per_batch,
            wins: wins.iter().map(|w| *w == 1).collect(),
            draws: vec![false; wins.len()],
            returns: returns.to_vec(),
        }
    }

    fn cell(
        method: &str,
        scenario: &str,
        seed: u64,
        wins: &[u8],
        returns: &[f64],
        secs: f64,
    ) -> Cell {
        Cell {
            method: method.into(),
            scenario: scenario.into(),
            seed,
            train_seconds: secs,
            curve: (0..6)
                .map(|e| CurvePoint {
                    episode: e,
                    ret: e as f64 + seed as f64,
                    win: e % 2 == 0,
                })
                .collect(),
            eval_curve: vec![
                EvalPoint {
                    episode: 0,
                    win_rate: 0.25,
                    ret: -1.0,
                },
                EvalPoint {
                    episode: 5,
                    win_rate: 0.5,
                    ret: 2.0,
                },
            ],
            eval: outcomes(wins, returns, 2),
        }
    }

    /// 2 methods x 2 scales x 2 seeds, smarl v8 seed 2 missing; a yardstick and a bound.
    fn tiny_grid() -> (Vec<Cell>, Vec<YardstickResult>, Vec<BoundResult>) {
        let cells = vec![
            cell(
                "ours",
                "v4",
                1,
                &[1, 1, 0, 0],
                &[10.0, 20.0, 0.0, 10.0],
                600.0,
            ),
            cell(
                "ours",
                "v4",
                2,
                &[1, 1, 1, 0],
                &[20.0, 20.0, 20.0, 0.0],
                720.0,
            ),
            cell(
                "smarl",
                "v4",
                1,
                &[0, 1, 0, 0],
                &[-10.0, 10.0, -10.0, -10.0],
                300.0,
            ),
            cell(
                "smarl",
                "v4",
                2,
                &[0, 0, 0, 0],
                &[-20.0, -20.0, -20.0, -20.0],
                360.0,
            ),
            cell(
                "ours",
                "v8",
                1,
                &[1, 0, 0, 0],
                &[5.0, 0.0, 0.0, 0.0],
                1200.0,
            ),
            cell(
                "ours",
                "v8",
                2,
                &[1, 1, 0, 0],
                &[5.0, 5.0, 0.0, 0.0],
                1200.0,
            ),
            cell(
                "smarl",
                "v8",
                1,
                &[1, 1, 1, 1],
                &[1.0, 1.0, 1.0, 1.0],
                900.0,
            ),
        ];
        let yards = vec![YardstickResult {
            name: "chase".into(),
            scenario: "v4".into(),
            eval: outcomes(&[1, 0, 0, 0], &[4.0, 0.0, 2.0, 2.0], 2),
            validation: Some(EvalPoint {
                episode: 0,
                win_rate: 0.3,
                ret: 1.5,
            }),
        }];
        let bounds = vec![BoundResult {
            name: BOUND_NAME.into(),
            scenario: "v4".into(),
            tries: 1000,
            won: vec![true, true, true, false],
            drawn: vec![false, false, false, true],
        }];
        (cells, yards, bounds)
    }

    #[test]
    fn each_method_is_read_against_the_yardstick_of_its_own_game() {
        use swarm_sim::config::Timing as Game;
        assert_eq!(yardstick_name("chase", Game::Event), "chase");
        assert_eq!(yardstick_name("chase", Game::Sync), "chase_sync");
        assert_eq!(yardstick_name("rule", Game::Primitive), "rule");
        let yard = |name: &str, wins: &[u8]| YardstickResult {
            name: name.into(),
            scenario: "v4".into(),
            eval: outcomes(wins, &[0.0; 4], 2),
            validation: None,
        };
        let cells = vec![
            cell("ours", "v4", 1, &[1, 1, 0, 0], &[0.0; 4], 1.0),
            cell("ours", "v4", 2, &[1, 0, 0, 0], &[0.0; 4], 1.0),
            cell("no_edm", "v4", 1, &[1, 1, 1, 0], &[0.0; 4], 1.0),
            cell("smarl", "v4", 1, &[0, 0, 0, 0], &[0.0; 4], 1.0),
            // No sync yardstick at V8: no_edm falls back to the event-driven chase.
            cell("no_edm", "v8", 1, &[1, 1, 1, 1], &[0.0; 4], 1.0),
        ];
        let mut yards = vec![
            yard("chase", &[1, 0, 0, 0]),
            yard("chase_sync", &[1, 1, 1, 1]),
        ];
        yards.push(YardstickResult {
            scenario: "v8".into(),
            ..yard("chase", &[0, 0, 0, 0])
        });
        let d = own_game_labelled(&own_game_differences(&cells, &yards, "chase"));
        let got: Vec<(&str, &str, u64, f64)> = d
            .iter()
            .map(|d| {
                (
                    d.method.as_str(),
                    d.scenario.as_str(),
                    d.seeds,
                    d.win_rate_diff,
                )
            })
            .collect();
        assert_eq!(
            got,
            [
                // (2 + 1) / 8 won by ours against 1 / 4 by chase, on the same layouts.
                ("ours − chase", "v4", 2, 0.125),
                ("smarl − chase", "v4", 1, -0.25),
                ("no_edm − chase_sync", "v4", 1, -0.25),
                ("no_edm − chase", "v8", 1, 1.0),
            ]
        );
        // The API's form: the method and the yardstick apart.
        let json = serde_json::to_value(&own_game_differences(&cells, &yards, "chase")[2]).unwrap();
        assert_eq!(
            (
                json["method"].as_str(),
                json["yardstick"].as_str(),
                json["win_rate_diff"].as_f64()
            ),
            (Some("no_edm"), Some("chase_sync"), Some(-0.25))
        );
        assert!(own_game_differences(&cells, &yards, "rule").is_empty());
        // The sync yardsticks are drawn only beside a method that plays their game.
        assert!(is_sync_yardstick("rule_sync") && !is_sync_yardstick("rule"));
        assert_eq!(method_timing("no_edm"), Some(crate::config::Timing::Sync));
        assert_eq!(method_timing("ours"), Some(crate::config::Timing::Event));
        assert_eq!(method_timing("mine"), None);
    }

    #[test]
    fn each_game_has_its_bound_row_the_event_driven_one_first() {
        let b = |name: &str, scenario: &str, won: &[bool]| BoundResult {
            name: name.into(),
            scenario: scenario.into(),
            tries: 10,
            won: won.to_vec(),
            drawn: vec![false; won.len()],
        };
        let bounds = vec![
            b("bound_sync", "v4", &[true, true]),
            b("bound", "v8", &[true, false]),
            b("bound", "v4", &[false, true]),
            // A second bound of one game and scale: the first one counts.
            b("bound", "v4", &[false, false]),
        ];
        let rows: Vec<(String, String, Option<f64>)> = table_rows(&[], &[], &bounds)
            .into_iter()
            .map(|r| (r.method, r.scenario, r.win_rate_mean))
            .collect();
        assert_eq!(
            rows,
            [
                ("bound".to_string(), "v4".to_string(), Some(0.5)),
                ("bound".to_string(), "v8".to_string(), Some(0.5)),
                ("bound_sync".to_string(), "v4".to_string(), Some(1.0)),
            ]
        );
        // A bound written before the other games' reads as the event-driven one.
        let old: BoundResult =
            serde_json::from_str(r#"{"scenario":"v4","tries":1,"won":[true],"drawn":[false]}"#)
                .unwrap();
        assert_eq!(old.name, BOUND_NAME);
        assert_eq!(
            yardstick_name(BOUND_NAME, swarm_sim::config::Timing::Sync),
            "bound_sync"
        );
    }

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("report-test-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn mean_and_sample_std_by_hand() {
        let (m, s) = mean_std(&[0.14, 0.13, 0.23]).unwrap();
        assert!(close(m, 0.166_667, 1e-6), "{m}");
        assert!(close(s, 0.055_076, 1e-6), "{s}");
        assert_eq!(mean_std(&[0.4]), Some((0.4, 0.0)));
        assert_eq!(mean_std(&[]), None);
        assert_eq!(mean_std(&[f64::NAN]), None);
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert!(close(m, 5.0, 1e-12) && close(s, (32.0f64 / 7.0).sqrt(), 1e-12));
    }

    #[test]
    fn the_papers_orderings_are_paired_method_against_method() {
        // Two seeds, four layouts: CTDE wins 3 and 2 where FC wins 1 and 2 (D means
        // +0.5 and 0); FD has only seed 0; SMARL nowhere.
        let cells = vec![
            cell("ctde_hmarl", "v8", 0, &[1, 1, 1, 0], &[0.0; 4], 1.0),
            cell("ctde_hmarl", "v8", 1, &[1, 0, 1, 0], &[0.0; 4], 1.0),
            cell("fc_hmarl", "v8", 0, &[1, 0, 0, 0], &[0.0; 4], 1.0),
            cell("fc_hmarl", "v8", 1, &[1, 0, 1, 0], &[0.0; 4], 1.0),
            cell("fd_hmarl", "v8", 0, &[0, 0, 0, 0], &[0.0; 4], 1.0),
        ];
        let d = claim_differences(&cells);
        assert_eq!(d.len(), 2, "{d:?}");
        assert_eq!(d[0].method, "ctde_hmarl − fc_hmarl");
        assert_eq!((d[0].seeds, d[0].layouts), (2, 4));
        assert!(close(d[0].win_rate_diff, 0.25, 1e-12));
        assert!(
            // Every D is 0 or +1, so every resampled mean lies in [0, 1].
            d[0].ci_low >= 0.0 && d[0].ci_high <= 1.0 && d[0].ci_high > 0.25,
            "{:?}",
            d[0]
        );
        assert_eq!(d[1].method, "ctde_hmarl − fd_hmarl");
        assert_eq!(d[1].seeds, 1, "only the seeds both have");
        assert!(close(d[1].win_rate_diff, 0.75, 1e-12));
        let md = report_markdown(Budget::Paper, &[], &[], &[], &cells, &[], &[]);
        assert!(md.contains("| ctde_hmarl − fc_hmarl | +25.0 ["), "{md}");
    }

    #[test]
    fn cell_and_batch_statistics() {
        let o = outcomes(&[1, 0, 1, 1], &[1.0, 3.0, 5.0, 7.0], 2);
        assert_eq!(cell_win_rate(&o), Some(0.75));
        assert_eq!(cell_return(&o), Some(4.0));
        let (win, ret) = batch_stats(&o);
        // Batches: wins 0.5, 1.0; returns 2, 6.
        let (wm, ws) = win.unwrap();
        assert!(close(wm, 0.75, 1e-12) && close(ws, 0.5f64.sqrt() / 1.0 * 0.5, 1e-12));
        let (rm, rs) = ret.unwrap();
        assert!(close(rm, 4.0, 1e-12) && close(rs, 8.0f64.sqrt(), 1e-12));
        let empty = outcomes(&[], &[], 10);
        assert_eq!(batch_stats(&empty), (None, None));
        assert_eq!(cell_win_rate(&empty), None);
        let (w0, _) = batch_stats(&outcomes(&[1, 0], &[0.0, 0.0], 0));
        assert_eq!(w0, Some((0.5, 0.0)));
    }

    #[test]
    fn ordering_of_methods_and_scales() {
        let mut s = vec!["v12", "v4", "x", "v16", "v8", "V2"];
        s.sort_by(|a, b| compare_scenarios(a, b));
        assert_eq!(s, ["V2", "v4", "v8", "v12", "v16", "x"]);
        let mut m = vec!["zeta", "no_tc", "alpha", "ours", "smarl", "ctde_hmarl"];
        m.sort_by(|a, b| compare_methods(a, b));
        assert_eq!(m, ["ours", "smarl", "ctde_hmarl", "no_tc", "alpha", "zeta"]);
        let mut y = vec!["rule", "lookahead", "random", "chase"];
        y.sort_by(|a, b| compare_yardsticks(a, b));
        assert_eq!(y, ["random", "chase", "rule", "lookahead"]);
    }

    #[test]
    fn table2_csv_of_a_tiny_grid() {
        let (cells, yards, bounds) = tiny_grid();
        let csv = table2_csv(&table_rows(&cells, &yards, &bounds));
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "method,scenario,seeds,return_mean,return_std,train_minutes_mean,train_minutes_std,win_rate_mean,win_rate_std"
        );
        // ours v4: win rates 0.5, 0.75; returns 10, 15; minutes 10, 12.
        assert_eq!(
            lines[1],
            "ours,v4,2,12.500,3.536,11.000,1.414,0.6250,0.1768"
        );
        assert_eq!(lines[2], "ours,v8,2,1.875,0.884,20.000,0.000,0.3750,0.1768");
        assert_eq!(
            lines[3],
            "smarl,v4,2,-12.500,10.607,5.500,0.707,0.1250,0.1768"
        );
        assert_eq!(
            lines[4],
            "smarl,v8,1,1.000,0.000,15.000,0.000,1.0000,0.0000"
        );
        // chase: batches (1, 0) and (0, 0): win 0.5 / 0; returns 2 and 2.
        assert_eq!(lines[5], "chase,v4,1,2.000,0.000,,,0.2500,0.3536");
        assert_eq!(lines[6], "bound,v4,,,,,,0.7500,");
        assert_eq!(lines.len(), 7);
    }

    #[test]
    fn table2_markdown_of_a_tiny_grid() {
        let (cells, yards, bounds) = tiny_grid();
        let md = table2_markdown(&table_rows(&cells, &yards, &bounds));
        let expected = "\
| method | V4 Re. | V4 Ti. (min) | V4 W.R. (%) | V8 Re. | V8 Ti. (min) | V8 W.R. (%) |
| --- | ---: | ---: | ---: | ---: | ---: | ---: |
| ours | 12.5 ± 3.5 | 11.0 ± 1.4 | 62.5 ± 17.7 | 1.9 ± 0.9 | 20.0 ± 0.0 | 37.5 ± 17.7 |
| smarl | -12.5 ± 10.6 | 5.5 ± 0.7 | 12.5 ± 17.7 | 1.0 ± 0.0 | 15.0 ± 0.0 | 100.0 ± 0.0 |
| *yardsticks* | | | | | | |
| chase | 2.0 ± 0.0 | — | 25.0 ± 35.4 | — | — | — |
| bound | — | — | ≥ 75.0 | — | — | — |
";
        assert_eq!(md, expected);
        assert_eq!(table2_markdown(&[]), "No results yet.\n");
    }

    #[test]
    fn paper_table_sits_beside_ours() {
        let (cells, yards, bounds) = tiny_grid();
        let md = paper_comparison_markdown(&table_rows(&cells, &yards, &bounds));
        let ours = md.lines().find(|l| l.starts_with("| ours")).unwrap();
        assert_eq!(
            ours,
            "| ours (`ours`) | 896 | 12.5 ± 3.5 | 83 % | 62.5 ± 17.7 % | 673 | 1.9 ± 0.9 | 78 % | 37.5 ± 17.7 % | 423 | — | 75 % | — | 36 min | — |"
        );
        assert!(md.contains("| SMARL (`smarl`) | -772 | -12.5 ± 10.6 | 53 % | 12.5 ± 17.7 % |"));
        assert_eq!(md.lines().count(), 7);
    }

    #[test]
    fn bootstrap_of_a_constant_matrix_is_a_point() {
        for d in [0.25, -1.0, 0.0, 0.1] {
            let m = vec![vec![d; 7]; 3];
            assert_eq!(bootstrap_ci(&m, 2_000, 7), Some((d, d)));
        }
        assert_eq!(bootstrap_ci(&[], 100, 1), None);
        assert_eq!(bootstrap_ci(&[vec![]], 100, 1), None);
    }

    #[test]
    fn bootstrap_matches_the_exact_distribution_of_one_seed_three_layouts() {
        // One seed: every resample draws that seed; layouts: 27 equally likely ordered
        // draws of 3 from D = (-1, 0, 1). Their means are k / 3 for k = -3..=3 with
        // counts 1, 3, 6, 7, 6, 3, 1 (of 27).
        let d = vec![vec![-1.0, 0.0, 1.0]];
        let mut exact = Vec::new();
        for a in &d[0] {
            for b in &d[0] {
                for c in &d[0] {
                    exact.push((a + b + c) / 3.0);
                }
            }
        }
        exact.sort_by(f64::total_cmp);
        let counts: Vec<usize> = (-3..=3)
            .map(|k| {
                exact
                    .iter()
                    .filter(|m| close(**m, k as f64 / 3.0, 1e-12))
                    .count()
            })
            .collect();
        assert_eq!(counts, [1, 3, 6, 7, 6, 3, 1]);
        let boot = bootstrap_means(&d, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
        assert_eq!(boot.len(), BOOTSTRAP_RESAMPLES);
        for p in [0.025, 0.1, 0.25, 0.5, 0.75, 0.9, 0.975] {
            let (q, e) = (quantile(&boot, p).unwrap(), quantile(&exact, p).unwrap());
            assert!(close(q, e, 1e-9), "p {p}: bootstrap {q}, exact {e}");
        }
        // By hand: 2.5 % -> -1 (1/27 = 3.7 % at -1), 97.5 % -> 1 (26/27 = 96.3 % below 1).
        let (lo, hi) = bootstrap_ci(&d, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED).unwrap();
        assert!(close(lo, -1.0, 1e-9) && close(hi, 1.0, 1e-9), "{lo} {hi}");
        // Each value's share is near its exact probability.
        for (k, n) in (-3..=3).zip(counts) {
            let share = boot
                .iter()
                .filter(|m| close(**m, k as f64 / 3.0, 1e-9))
                .count() as f64
                / boot.len() as f64;
            assert!(close(share, n as f64 / 27.0, 0.015), "k {k}: {share}");
        }
        let mean = boot.iter().sum::<f64>() / boot.len() as f64;
        assert!(close(mean, 0.0, 0.02), "{mean}");
    }

    #[test]
    fn bootstrap_is_reproducible_and_two_way() {
        let d: Vec<Vec<f64>> = (0..4)
            .map(|s| {
                (0..20)
                    .map(|l| f64::from(((s * 7 + l * 3) % 3) as u8) - 1.0)
                    .collect()
            })
            .collect();
        let a = bootstrap_ci(&d, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
        let b = bootstrap_ci(&d, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
        assert_eq!(a, b);
        assert_eq!(bootstrap_means(&d, 500, 3), bootstrap_means(&d, 500, 3));
        // Rows that differ only by a constant: resampling the seeds must widen the
        // interval against resampling one seed's layouts alone.
        let rows: Vec<Vec<f64>> = (0..5).map(|s| vec![f64::from(s as u8) * 0.2; 10]).collect();
        let (lo, hi) = bootstrap_ci(&rows, 4_000, 1).unwrap();
        assert!(lo < 0.4 && hi > 0.4 && hi - lo > 0.2, "{lo} {hi}");
        assert_eq!(bootstrap_ci(&rows[..1], 4_000, 1), Some((0.0, 0.0)));
    }

    #[test]
    fn quantile_is_the_inverse_distribution_function() {
        let s: Vec<f64> = (1..=10_000).map(f64::from).collect();
        assert_eq!(quantile(&s, 0.025), Some(250.0));
        assert_eq!(quantile(&s, 0.975), Some(9750.0));
        assert_eq!(quantile(&s, 0.0), Some(1.0));
        assert_eq!(quantile(&s, 1.0), Some(10_000.0));
        assert_eq!(quantile(&[], 0.5), None);
    }

    #[test]
    fn paired_differences_are_paired_over_common_seeds_and_layouts() {
        let (cells, yards, bounds) = tiny_grid();
        let diffs = paired_differences(&cells, &yards, &bounds);
        let names: Vec<(&str, &str)> = diffs
            .iter()
            .map(|d| (d.method.as_str(), d.scenario.as_str()))
            .collect();
        assert_eq!(
            names,
            [
                ("smarl", "v4"),
                ("smarl", "v8"),
                ("chase", "v4"),
                ("bound", "v4")
            ]
        );
        // smarl v4 against ours v4: (1/4 + 0) - (2/4 + 3/4) over 2 seeds = -0.5.
        let d = &diffs[0];
        assert_eq!((d.seeds, d.layouts), (2, 4));
        assert!(close(d.win_rate_diff, -0.5, 1e-12));
        assert!(d.ci_low <= d.win_rate_diff && d.win_rate_diff <= d.ci_high);
        // smarl v8 has seed 1 only: 1.0 - 0.25.
        assert_eq!((diffs[1].seeds, diffs[1].layouts), (1, 4));
        assert!(close(diffs[1].win_rate_diff, 0.75, 1e-12));
        // chase (0.25) and bound (0.75) against both seeds of ours (0.625).
        assert_eq!(diffs[2].seeds, 2);
        assert!(close(diffs[2].win_rate_diff, -0.375, 1e-12));
        assert!(close(diffs[3].win_rate_diff, 0.125, 1e-12));
        let md = paired_markdown(&diffs);
        assert!(md.contains("| smarl | "), "{md}");
        assert!(md.lines().nth(3).unwrap().starts_with("| chase | "));
        assert!(md.contains("| bound | +12.5 ["), "{md}");
        // No ours: no comparison.
        let no_ours: Vec<Cell> = cells.into_iter().filter(|c| c.method != "ours").collect();
        assert!(paired_differences(&no_ours, &yards, &bounds).is_empty());
    }

    #[test]
    fn moving_average_and_bands() {
        assert_eq!(
            moving_average(&[1.0, 2.0, 3.0, 4.0, 5.0], 2),
            [1.0, 1.5, 2.5, 3.5, 4.5]
        );
        assert_eq!(moving_average(&[1.0, 3.0], 0), [1.0, 3.0]);
        assert!(moving_average(&[], 5).is_empty());
        // Seed 2 lacks episode 1: only episodes 0 and 2 are common.
        let band = seed_band(
            &[vec![(0, 1.0), (1, 9.0), (2, 3.0)], vec![(0, 3.0), (2, 5.0)]],
            1,
        );
        assert_eq!(band.episodes, [0, 2]);
        assert_eq!(band.mean, [2.0, 4.0]);
        assert!(close(band.std[0], 2.0f64.sqrt(), 1e-12));
        let smooth = seed_band(&[vec![(0, 1.0), (1, 3.0)]], 5);
        assert_eq!(
            (smooth.mean.clone(), smooth.std.clone()),
            (vec![1.0, 2.0], vec![0.0, 0.0])
        );
        assert_eq!(seed_band(&[], 5), Band::default());
    }

    #[test]
    fn curves_in_long_format() {
        let (cells, _, _) = tiny_grid();
        let csv = curves_csv(&cells);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "method,scenario,seed,episode,return,win");
        assert_eq!(lines[1], "ours,v4,1,0,1,1");
        assert_eq!(lines[2], "ours,v4,1,1,2,0");
        assert_eq!(lines.len(), 1 + 7 * 6);
        let eval = eval_curves_csv(&cells);
        let lines: Vec<&str> = eval.lines().collect();
        assert_eq!(lines[0], "method,scenario,seed,episode,win_rate,return");
        assert_eq!(lines[1], "ours,v4,1,0,0.25,-1");
        assert_eq!(lines.len(), 1 + 7 * 2);
        let mut odd = cells[0].clone();
        odd.method = "a,b".into();
        odd.curve[0].ret = f64::NAN;
        assert!(curves_csv(&[odd]).contains("\n\"a,b\",v4,1,0,,1\n"));
    }

    fn assert_png(path: &Path) {
        let bytes = fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
        assert!(
            bytes.len() > 20_000,
            "{}: {} bytes",
            path.display(),
            bytes.len()
        );
    }

    #[test]
    fn write_report_on_a_tiny_grid() {
        let dir = temp_dir("tiny");
        let (cells, yards, bounds) = tiny_grid();
        let summary = write_report(&dir, Budget::Paper, &cells, &yards, &bounds).unwrap();
        let mut expected: Vec<String> =
            ["table2.csv", "table2.md", "curves.csv", "eval_curves.csv"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        for fig in ["fig2_v4", "fig3_v4", "fig2_v8", "fig3_v8"] {
            expected.push(format!("{fig}.svg"));
            expected.push(format!("{fig}.png"));
        }
        assert_eq!(summary.files, expected);
        for f in &summary.files {
            assert!(dir.join(f).is_file(), "{f}");
        }
        for f in summary.files.iter().filter(|f| f.ends_with(".png")) {
            assert_png(&dir.join(f));
        }
        let svg = fs::read_to_string(dir.join("fig2_v4.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("Fig. 2 (baselines), V4: 2 seeds"));
        let md = fs::read_to_string(dir.join("table2.md")).unwrap();
        assert!(md.contains("10000 resamples") && md.contains("| smarl |"));
        assert!(
            md.contains("- V8: seeds ours 2, smarl 1; 4 protocol layouts per evaluation (2 batches of 2); comparisons paired over 4 layouts (seeds in common with `ours`: smarl 1).\n"),
            "{md}"
        );
        assert!(md.contains("- V4: 2 seeds for each of ours, smarl; 4 protocol layouts per evaluation (2 batches of 2); yardstick chase on 4 layouts; bound: 1000 tries per layout on 4 layouts; comparisons paired over 4 layouts.\n"), "{md}");
        assert!(!md.contains("NaN") && !md.contains("inf"));
        assert_eq!(summary.rows.len(), 6);
        assert_eq!(summary.differences.len(), 4);
        assert_eq!(
            fs::read_to_string(dir.join("table2.csv")).unwrap(),
            table2_csv(&summary.rows)
        );
        serde_json::to_string(&summary).unwrap();
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn write_report_on_nothing_and_odd_input() {
        let dir = temp_dir("empty");
        let summary = write_report(&dir, Budget::Paper, &[], &[], &[]).unwrap();
        assert_eq!(
            summary.files,
            ["table2.csv", "table2.md", "curves.csv", "eval_curves.csv"]
        );
        assert_eq!(
            fs::read_to_string(dir.join("table2.csv")).unwrap(),
            format!("{TABLE2_HEADER}\n")
        );
        assert!(summary.rows.is_empty() && summary.differences.is_empty());
        // Empty evaluations and curves, a zero batch size, NaN returns, one episode.
        let mut c = cell("ours", "v4", 1, &[], &[], f64::NAN);
        c.curve.truncate(1);
        c.curve[0].ret = f64::NAN;
        c.eval_curve.clear();
        let mut d = cell("no_ta", "v4", 1, &[1], &[f64::NAN], 60.0);
        d.curve.clear();
        d.eval.episodes_per_batch = 0;
        let y = YardstickResult {
            name: "random".into(),
            scenario: "v4".into(),
            eval: outcomes(&[], &[], 0),
            validation: Some(EvalPoint {
                episode: 0,
                win_rate: f64::NAN,
                ret: f64::INFINITY,
            }),
        };
        let b = BoundResult {
            name: BOUND_NAME.into(),
            scenario: "v99".into(),
            tries: 0,
            won: vec![],
            drawn: vec![],
        };
        let summary = write_report(&dir, Budget::Paper, &[c, d], &[y], &[b]).unwrap();
        let csv = fs::read_to_string(dir.join("table2.csv")).unwrap();
        assert!(csv.contains("\nours,v4,1,,,,,,\n"), "{csv}");
        assert!(
            csv.contains("\nno_ta,v4,1,,,1.000,0.000,1.0000,0.0000\n"),
            "{csv}"
        );
        assert!(csv.contains("\nbound,v99,,,,,,,\n"), "{csv}");
        for f in &summary.files {
            let bytes = fs::read(dir.join(f)).unwrap();
            let text = String::from_utf8_lossy(&bytes);
            if !f.ends_with(".png") {
                assert!(!text.contains("NaN") && !text.contains("inf"), "{f}");
            }
        }
        assert!(summary.files.contains(&"fig3_v4.png".to_string()));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn figures_only_where_their_methods_have_cells() {
        let dir = temp_dir("skip");
        fs::create_dir_all(&dir).unwrap();
        let cells = vec![
            cell("smarl", "v4", 1, &[1, 0], &[1.0, 2.0], 60.0),
            cell("no_ess", "v12", 1, &[0, 0], &[1.0, 2.0], 60.0),
            cell("other", "v8", 1, &[0, 0], &[1.0, 2.0], 60.0),
        ];
        let files = write_figures(&dir, &cells, &[], &[]).unwrap();
        assert_eq!(
            files,
            ["fig2_v4.svg", "fig2_v4.png", "fig3_v12.svg", "fig3_v12.png"]
        );
        let _ = fs::remove_dir_all(&dir);
    }

    /// A realistic fake grid: 9 methods x 3 scales x 5 seeds, 90 episodes, noisy
    /// curves, evaluations every 10 episodes (none for `no_tc`), the yardsticks and
    /// the bound.
    fn fake_grid() -> (Vec<Cell>, Vec<YardstickResult>, Vec<BoundResult>) {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let layouts = 100;
        let scales = [("v4", 0.24, 0.42), ("v8", 0.32, 0.83), ("v12", 0.34, 0.85)];
        let skill = |m: &str| match m {
            "ours" => 0.12,
            "smarl" => -0.15,
            "fc_hmarl" => 0.0,
            "fd_hmarl" => -0.05,
            "ctde_hmarl" => 0.04,
            "no_edm" => 0.06,
            "no_ess" => 0.02,
            "no_ta" => 0.08,
            _ => 0.05,
        };
        let mut cells = Vec::new();
        for (scenario, chase, _) in scales {
            for m in METHOD_ORDER {
                for seed in 0..5u64 {
                    let noise: f64 = rng.random_range(-0.05..0.05);
                    let p_end = (chase + skill(m) + noise).clamp(0.0, 1.0);
                    let p_at = |e: u64| 0.05 + (p_end - 0.05) * (1.0 - (-(e as f64) / 30.0).exp());
                    let curve: Vec<CurvePoint> = (0..90)
                        .map(|e| {
                            let p = p_at(e);
                            CurvePoint {
                                episode: e,
                                ret: -40.0 + 80.0 * p + rng.random_range(-25.0..25.0),
                                win: rng.random_bool(p),
                            }
                        })
                        .collect();
                    let eval_curve = if m == "no_tc" {
                        Vec::new()
                    } else {
                        (0..=9)
                            .map(|k| {
                                let e = 10 * k;
                                let w = (p_at(e) + rng.random_range(-0.06..0.06)).clamp(0.0, 1.0);
                                EvalPoint {
                                    episode: e,
                                    win_rate: w,
                                    ret: -40.0 + 80.0 * w,
                                }
                            })
                            .collect()
                    };
                    let wins: Vec<bool> = (0..layouts).map(|_| rng.random_bool(p_end)).collect();
                    let returns = wins
                        .iter()
                        .map(|w| if *w { 30.0 } else { -30.0 } + rng.random_range(-20.0..20.0))
                        .collect();
                    cells.push(Cell {
                        method: m.into(),
                        scenario: scenario.into(),
                        seed,
                        train_seconds: 60.0 * (8.0 + rng.random_range(0.0..4.0)),
                        curve,
                        eval_curve,
                        eval: Outcomes {
                            episodes_per_batch: 10,
                            wins,
                            draws: vec![false; layouts],
                            returns,
                        },
                    });
                }
            }
        }
        let mut yards = Vec::new();
        let mut bounds = Vec::new();
        for (scenario, chase, bound) in scales {
            for (name, p) in [("random", 0.05), ("chase", chase), ("rule", chase + 0.03)] {
                let wins: Vec<bool> = (0..layouts).map(|_| rng.random_bool(p)).collect();
                let returns = wins.iter().map(|w| if *w { 25.0 } else { -30.0 }).collect();
                yards.push(YardstickResult {
                    name: name.into(),
                    scenario: scenario.into(),
                    eval: Outcomes {
                        episodes_per_batch: 10,
                        wins,
                        draws: vec![false; layouts],
                        returns,
                    },
                    validation: (name != "rule").then(|| EvalPoint {
                        episode: 0,
                        win_rate: p,
                        ret: -40.0 + 80.0 * p,
                    }),
                });
            }
            let won: Vec<bool> = (0..layouts).map(|_| rng.random_bool(bound)).collect();
            bounds.push(BoundResult {
                name: BOUND_NAME.into(),
                scenario: scenario.into(),
                tries: 1000,
                drawn: won.iter().map(|w| !w).collect(),
                won,
            });
        }
        (cells, yards, bounds)
    }

    #[test]
    fn write_report_on_a_full_fake_grid() {
        let dir = temp_dir("full");
        let (cells, yards, bounds) = fake_grid();
        let summary = write_report(&dir, Budget::Paper, &cells, &yards, &bounds).unwrap();
        assert_eq!(summary.rows.len(), 27 + 9 + 3);
        assert_eq!(summary.differences.len(), 3 * (8 + 3 + 1));
        assert_eq!(summary.files.len(), 4 + 2 * 2 * 3);
        for f in summary.files.iter().filter(|f| f.ends_with(".png")) {
            assert_png(&dir.join(f));
        }
        let _ = fs::remove_dir_all(&dir);
    }

    /// Writes the fake grid's report into /tmp/report-demo (or $REPORT_DEMO_DIR), to
    /// look at: `cargo test -- --ignored demo`.
    #[test]
    #[ignore]
    fn demo() {
        let dir = std::env::var_os("REPORT_DEMO_DIR")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| "/tmp/report-demo".into());
        let (cells, yards, bounds) = fake_grid();
        let summary = write_report(&dir, Budget::Paper, &cells, &yards, &bounds).unwrap();
        println!(
            "{}",
            serde_json::to_string_pretty(&summary.differences[..2]).unwrap()
        );
        let (cells, yards, bounds) = tiny_grid();
        write_report(&dir.join("tiny"), Budget::Paper, &cells, &yards, &bounds).unwrap();
        println!("{}", dir.display());
    }
}
