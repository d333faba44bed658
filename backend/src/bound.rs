//! `swarm bound`: the winnable bound on the layouts of `swarm eval`. For each layout
//! it plays up to TRIES varied blue trajectories (always chase, then always chase
//! mixed with random valid macro-actions, `swarm_sim::yardstick::bound`) and stops at
//! the first win: a layout no try wins is one no policy is known to win, so the share
//! of won layouts is a ceiling for every policy compared on them.

use crate::error::CliError;
use crate::sim::{pool, progress, ScenarioArgs};
use clap::Args;
use serde::Serialize;
use std::time::Instant;
use swarm_sim::yardstick::{bound_layouts, protocol_seeds, LayoutBound, Tally};
use swarm_sim::{Env, EnvOptions};

/// The most layouts one run plays (`--episodes` times `--batches`).
const MAX_LAYOUTS: u64 = 10_000_000;

#[derive(Args, Debug)]
pub struct BoundArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Episodes per batch: the layouts are those of `swarm eval --episodes N --batches B --seed S`.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=MAX_LAYOUTS))]
    pub episodes: u64,
    /// Batches.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=MAX_LAYOUTS))]
    pub batches: u64,
    /// Base seed of the layouts (as `swarm eval --seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tries per layout; each layout stops at its first win.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub tries: u64,
    /// Print one JSON object: {"won","drawn","lost","tries","layouts","win_share"}.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
}

/// The JSON line: counts of layouts won by some try, drawn at best, lost in every try.
#[derive(Serialize)]
struct BoundReport {
    won: u64,
    drawn: u64,
    lost: u64,
    tries: u64,
    layouts: u64,
    win_share: f64,
}

pub fn run(args: BoundArgs) -> Result<(), CliError> {
    let layouts = args
        .episodes
        .checked_mul(args.batches)
        .filter(|k| *k <= MAX_LAYOUTS)
        .ok_or_else(|| {
            CliError::Input(format!(
                "--episodes {} x --batches {} is more than {MAX_LAYOUTS} layouts",
                args.episodes, args.batches
            ))
        })?;
    let scenario = args.scenario.build()?;
    let seeds = protocol_seeds(args.seed, args.episodes, args.batches);
    // Check the first layout's spawn before starting the pool: a bad scenario is an
    // input error reported once.
    swarm_sim::env::draw_layout(&scenario, seeds[0])?;
    let env = Env::new(scenario.clone(), EnvOptions::default())?;
    let bar = progress(layouts, args.json, "layouts");
    let started = Instant::now();
    let found =
        pool(args.threads)?.install(|| bound_layouts(&env, &seeds, args.tries, |_| bar.inc(1)))?;
    bar.finish_and_clear();
    let tally: Tally = found.iter().map(LayoutBound::best).collect();
    let report = BoundReport {
        won: tally.wins,
        drawn: tally.draws,
        lost: tally.losses,
        tries: args.tries,
        layouts,
        win_share: tally.win_share(),
    };
    if args.json {
        let line = serde_json::to_string(&report)
            .map_err(|e| CliError::Runtime(format!("cannot write JSON: {e}")))?;
        println!("{line}");
    } else {
        println!(
            "{} bound on {layouts} layouts of swarm eval --seed {} ({} batches of {}), up to {} tries each: won {} ({:.1} %), drawn at best {}, lost {} ({:.1} s)",
            scenario.name,
            args.seed,
            args.batches,
            args.episodes,
            args.tries,
            report.won,
            100.0 * report.win_share,
            report.drawn,
            report.lost,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
