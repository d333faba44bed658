//! The `swarm` binary: one command line for everything in Swarm Arena.
//!
//! Bad input (flags, configs, map files) prints one line that names the problem and
//! exits with code 2; it never panics with a backtrace.

mod api;
mod bench;
mod bound;
mod config_cmd;
mod downsample;
mod error;
mod experiment;
mod import;
mod jobs;
mod live;
mod local;
mod lowlevel_cmd;
mod queue;
mod replay_cmd;
#[cfg(feature = "rerun")]
mod rerun_export;
mod serve;
mod sim;
mod store;
mod submit;
mod train;
mod worker;
mod worker_cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "swarm",
    version,
    about = "Swarm Arena: event-driven MARL swarm confrontation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The dashboard's API and WebSockets on 127.0.0.1:8080, with the store and a worker pool.
    Serve(serve::ServeArgs),
    /// Take jobs from a shared store's queue (PostgreSQL for many machines), without the HTTP side.
    Worker(worker_cmd::WorkerArgs),
    /// Bring run folders, experiment folders and recordings into the store (the dashboard shows them).
    Import(import::ImportArgs),
    /// Play episodes of the game with a built-in blue team (expert or random) against the red expert.
    Sim(sim::SimArgs),
    /// Train a method (a preset of the component table, `ours` by default) against the red expert.
    Train(train::TrainArgs),
    /// Evaluate a checkpoint's greedy policy or a built-in policy (paper Table II protocol).
    Eval(train::EvalArgs),
    /// Train the learned low level (MADDPG on the planning reward) into a pilot folder for `lowlevel = "learned:DIR"`.
    TrainLowlevel(lowlevel_cmd::TrainLowLevelArgs),
    /// Measure a low level (the planner or a learned pilot) on held-out navigation tasks.
    EvalLowlevel(lowlevel_cmd::EvalLowLevelArgs),
    /// Train and evaluate a grid of methods x scales x seeds with the yardsticks; write Table II and Figs. 2-3.
    Experiment(experiment::ExperimentArgs),
    /// The method presets: rows of the component table (timing, experience, actor, mixer).
    Presets(experiment::PresetsArgs),
    /// Benchmarks of the hot paths.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// The winnable bound: the layouts of `swarm eval` that any of TRIES varied blue trajectories wins.
    Bound(bound::BoundArgs),
    /// The configuration: every key `--set` takes, with its default, allowed values and meaning.
    #[command(subcommand)]
    Config(config_cmd::ConfigCommand),
    /// Replays: export one to the Rerun `.rrd` format (a build with `--features rerun`).
    #[command(subcommand)]
    Replay(replay_cmd::ReplayCommand),
}

/// Folds clap's error text into one line: its first line names the problem; when it
/// ends with a colon, the indented lines after it name the flags (missing arguments);
/// `[possible values: ...]` and `tip: ...` lines are kept. The usage and the pointer
/// to --help are left out.
fn one_line(text: &str) -> String {
    let mut lines = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty());
    let mut out = lines
        .next()
        .unwrap_or("error: invalid arguments")
        .to_string();
    let lists = out.ends_with(':');
    let mut names = Vec::new();
    let mut extra = String::new();
    for line in lines {
        if line.starts_with('[') {
            extra.push_str(&format!(" {line}"));
        } else if lists && !line.starts_with("tip:") {
            names.push(line);
        } else {
            extra.push_str(&format!("; {line}"));
        }
    }
    if !names.is_empty() {
        out = format!("{out} {}", names.join(", "));
    }
    out.push_str(&extra);
    out
}

/// clap reads a negative number after a flag (`--seed -3`) as an unknown flag and has
/// no tip for it; no flag of `swarm` takes a negative value, so say so.
fn negative_value_tip(e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::UnknownArgument {
        return None;
    }
    let Some(ContextValue::String(arg)) = e.get(ContextKind::InvalidArg) else {
        return None;
    };
    if !arg.starts_with('-') || arg.parse::<f64>().is_err() {
        return None;
    }
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let flag = args
        .iter()
        .position(|a| a == arg)
        .and_then(|i| i.checked_sub(1))
        .map(|i| &args[i])
        .filter(|a| a.starts_with("--"));
    Some(match flag {
        Some(flag) => {
            format!("'{arg}' was read as a flag, not as the value of '{flag}' (negative values are not accepted)")
        }
        None => format!("'{arg}' was read as a flag (negative values are not accepted)"),
    })
}

/// Logs to stderr; `RUST_LOG` filters (default: info, sqlx's statements at warn).
fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,sqlx=warn,tower_http=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            let mut line = one_line(&e.render().to_string());
            if let Some(tip) = negative_value_tip(&e) {
                line.push_str(&format!("; tip: {tip}"));
            }
            eprintln!("{line} (see --help)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Serve(args) => {
            init_tracing();
            serve::run(args)
        }
        Command::Import(args) => import::run(args),
        Command::Worker(args) => {
            init_tracing();
            worker_cmd::run(args)
        }
        Command::Sim(args) => sim::run(args),
        Command::Train(args) => train::run_train(args),
        Command::Eval(args) => train::run_eval(args),
        Command::TrainLowlevel(args) => lowlevel_cmd::run_train(args),
        Command::EvalLowlevel(args) => lowlevel_cmd::run_eval(args),
        Command::Experiment(args) => experiment::run_experiment(args),
        Command::Presets(args) => experiment::run_presets(args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Bound(args) => bound::run(args),
        Command::Config(cmd) => config_cmd::run(cmd),
        Command::Replay(cmd) => replay_cmd::run(cmd),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
