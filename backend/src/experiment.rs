//! `swarm experiment`: the paper's protocol over a grid of methods x scenarios x seeds,
//! resumable, with the yardsticks and the bound beside every method, and its report
//! (Table II, curves, Figs. 2-3); and `swarm presets`, the component table.

use crate::error::CliError;
use crate::sim::progress;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use std::sync::Mutex;
use swarm_learn::config::{component_name, Budget, PRESETS};
use swarm_learn::eval::Seeds;
use swarm_learn::experiment::{finished_cells, prepare, run, write_report, Event, Grid};
use swarm_learn::trainer::device;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Methods, comma-separated presets (`all`: the nine of learning.md).
    #[arg(long, value_delimiter = ',', required = true)]
    pub methods: Vec<String>,
    /// Scales, comma-separated: v4, v8, v12 or vN.
    #[arg(long, value_delimiter = ',', default_value = "v4,v8,v12")]
    pub scenarios: Vec<String>,
    /// Seeds per method and scale (0..K).
    #[arg(long, value_name = "K")]
    pub seeds: u64,
    /// Training schedule of every cell (learn/configs/budgets/NAME.toml); the report
    /// states it.
    #[arg(long, default_value = "paper", value_parser = crate::train::budget_arg())]
    pub budget: Budget,
    /// Training episodes per cell (default: the budget's `train.episodes`, 90 at
    /// `paper`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: Option<u64>,
    /// Evaluation episodes per batch (protocol: 10 batches of 10).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub eval_episodes: u64,
    /// Evaluation batches (mean +- std over them in `swarm eval`).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub eval_batches: u64,
    /// Seed of the evaluation layouts (the protocol's: 1000).
    #[arg(long, default_value_t = 1000)]
    pub eval_seed: u64,
    /// Tries of the winnable bound per evaluation layout (0: no bound).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub bound_tries: u64,
    /// Cells trained at a time (one core each).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Game profile: `paper`, `seed`, or a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Override `key=value` of the game or learning config, for every cell.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The experiment folder (re-run with the same arguments to resume it).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// One JSON line per finished cell, then the summary, instead of a progress bar.
    #[arg(long)]
    pub json: bool,
    /// Only rewrite the report of what DIR holds now (the same grid); train nothing.
    #[arg(long)]
    pub report_only: bool,
    /// cpu, or wgpu when built with `--features wgpu`.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Run the grid as a batch in a store (sqlite://FILE, postgres://..., or `default`
    /// for the one `swarm serve` uses), so the dashboard shows it; the report still
    /// goes to --out.
    #[arg(long, value_name = "URL", conflicts_with = "report_only")]
    pub db: Option<String>,
    /// Data folder of the store's checkpoints (default: the one `swarm serve` uses).
    #[arg(long, value_name = "DIR", requires = "db")]
    pub data: Option<PathBuf>,
}

pub fn run_experiment(args: ExperimentArgs) -> Result<(), CliError> {
    let methods: Vec<String> = if args.methods.iter().any(|m| m == "all") {
        PRESETS.iter().map(|(n, _)| n.to_string()).collect()
    } else {
        args.methods.clone()
    };
    let episodes = match args.episodes {
        Some(e) => e,
        None => {
            args.budget
                .train()
                .map_err(|e| CliError::Sim(e.into()))?
                .episodes
        }
    };
    let grid = Grid {
        methods,
        scenarios: args.scenarios.clone(),
        seeds: args.seeds,
        episodes,
        budget: args.budget,
        eval: Seeds {
            episodes: args.eval_episodes,
            batches: args.eval_batches,
            seed: args.eval_seed,
        },
        profile: args.profile.clone(),
        overrides: args.set.clone(),
        bound_tries: args.bound_tries,
    };
    let dev = device(&args.device)?;
    if let Some(db) = &args.db {
        if args.device != "cpu" {
            return Err(CliError::Input(
                "--db: the store's workers train on cpu".into(),
            ));
        }
        let data = args.data.clone().unwrap_or_else(crate::serve::default_data);
        return crate::local::experiment(grid, db, &data, args.jobs as usize, &args.out, args.json);
    }
    if args.report_only {
        if !args.out.join("grid.json").exists() {
            return Err(CliError::Input(format!(
                "--report-only: {} holds no experiment (no grid.json)",
                args.out.display()
            )));
        }
        prepare(&args.out, &grid)?;
        let summary = write_report(&args.out, &grid)?;
        let cells = finished_cells(&args.out, &grid).len();
        if args.json {
            println!(
                "{}",
                json!({"report": {"out": args.out.display().to_string(), "cells": cells, "files": summary.files}})
            );
        } else {
            println!(
                "report of {cells} finished cells in {}",
                args.out.join("table2.md").display()
            );
        }
        return Ok(());
    }
    let bar = progress(0, args.json, "episodes");
    let counts = Mutex::new((0usize, 0usize)); // (finished, total)
    let started = std::time::Instant::now();
    let on_event = |e: Event| match e {
        Event::Plan {
            cells,
            done,
            episodes,
        } => {
            bar.set_length(episodes);
            if let Ok(mut c) = counts.lock() {
                *c = (done, done + cells);
                bar.set_message(format!("cells {}/{}", c.0, c.1));
            }
            if args.json {
                println!(
                    "{}",
                    json!({"plan": {"cells": cells, "done": done, "episodes": episodes}})
                );
            }
        }
        Event::Yardsticks { scenario } => {
            if args.json {
                println!("{}", json!({"yardsticks": scenario}));
            } else {
                bar.println(format!("yardsticks and bound of {scenario}: ready"));
            }
        }
        Event::Episode { .. } => bar.inc(1),
        Event::CellFinished {
            cell,
            train_seconds,
            win_rate,
            ret,
        } => {
            if let Ok(mut c) = counts.lock() {
                c.0 += 1;
                bar.set_message(format!("cells {}/{}", c.0, c.1));
            }
            if args.json {
                println!(
                    "{}",
                    json!({"cell": {"method": cell.method, "scenario": cell.scenario, "seed": cell.seed,
                                    "train_seconds": train_seconds, "win_rate": win_rate, "return": ret}})
                );
            } else {
                bar.println(format!(
                    "{}: win rate {:.1} %, return {ret:.1}, trained in {train_seconds:.0} s",
                    cell.name(),
                    100.0 * win_rate
                ));
            }
        }
    };
    let summary = run(&args.out, &grid, args.jobs as usize, &dev, on_event)?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    if args.json {
        println!(
            "{}",
            json!({"summary": {"out": args.out.display().to_string(), "seconds": seconds,
                               "rows": summary.rows.len(), "files": summary.files}})
        );
    } else {
        println!(
            "experiment in {}: {} table rows, report {} ({seconds:.0} s)",
            args.out.display(),
            summary.rows.len(),
            args.out.join("table2.md").display()
        );
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct PresetsArgs {
    /// One JSON object per preset: {"name","timing","experience","actor","mixer"}.
    #[arg(long)]
    pub json: bool,
}

/// Prints the component table of learning.md, one preset per line.
pub fn run_presets(args: PresetsArgs) -> Result<(), CliError> {
    for (name, c) in PRESETS {
        let (timing, experience, actor, mixer) = (
            component_name(&c.timing),
            component_name(&c.experience),
            component_name(&c.actor),
            component_name(&c.mixer),
        );
        if args.json {
            println!(
                "{}",
                json!({"name": name, "timing": timing, "experience": experience, "actor": actor, "mixer": mixer})
            );
        } else {
            println!("{name:<11} timing {timing:<9} experience {experience:<9} actor {actor:<11} mixer {mixer}");
        }
    }
    Ok(())
}
