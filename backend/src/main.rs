//! The `swarm` binary: one command line for everything in Swarm Arena.
//!
//! Bad input (flags, configs, map files) prints one line that names the problem and
//! exits with code 2; it never panics with a backtrace.

mod bench;
mod bound;
mod error;
mod sim;
mod train;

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
    /// Play episodes of the game with a built-in blue team (expert or random) against the red expert.
    Sim(sim::SimArgs),
    /// Train a method (Transformer QMIX with ESS: `ours`) against the red expert.
    Train(train::TrainArgs),
    /// Evaluate a checkpoint's greedy policy (paper Table II protocol).
    Eval(train::EvalArgs),
    /// Benchmarks of the hot paths.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// The winnable bound: the layouts of `swarm eval` that any of TRIES varied blue trajectories wins.
    Bound(bound::BoundArgs),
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
            // One line: clap's first line names the problem; when it ends with a colon,
            // the indented lines after it name the flags (missing arguments), so they are
            // folded in.
            let text = e.render().to_string();
            let mut lines = text.lines();
            let mut first = lines
                .next()
                .unwrap_or("error: invalid arguments")
                .trim_end()
                .to_string();
            if first.ends_with(':') {
                let names: Vec<&str> = lines
                    .take_while(|l| l.starts_with(' '))
                    .map(str::trim)
                    .filter(|l| !l.is_empty())
                    .collect();
                first = format!("{first} {}", names.join(", "));
            }
            eprintln!("{first} (see --help)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Sim(args) => sim::run(args),
        Command::Train(args) => train::run_train(args),
        Command::Eval(args) => train::run_eval(args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Bound(args) => bound::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
