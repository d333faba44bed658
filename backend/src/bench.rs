//! `swarm bench`: throughput of the hot paths, as JSON a script can compare.

use crate::error::CliError;
use crate::sim::ScenarioArgs;
use clap::{Args, Subcommand};
use serde_json::json;
use std::time::Instant;
use swarm_sim::{BatchEnv, Control, EnvOptions};

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Env steps per second: expert against expert, every part of the step on.
    Sim(BenchSimArgs),
}

#[derive(Args, Debug)]
pub struct BenchSimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Env steps to take in total (across all envs).
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub steps: u64,
    /// Threads of the batched env.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: u64,
    /// Envs in the batch (default: 8 per thread).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub envs: Option<u64>,
    /// Base seed of the layouts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: BenchCommand) -> Result<(), CliError> {
    match cmd {
        BenchCommand::Sim(args) => bench_sim(args),
    }
}

fn bench_sim(args: BenchSimArgs) -> Result<(), CliError> {
    let scenario = args.scenario.build()?;
    let b = args.envs.unwrap_or(8 * args.threads) as usize;
    let opts = EnvOptions {
        blue: Control::Expert,
        red: Control::Expert,
        record: false,
    };
    let mut batch =
        BatchEnv::new(scenario.clone(), opts, b, args.threads as usize)?.with_auto_reset(args.seed);
    batch.reset_all(args.seed)?;
    let started = Instant::now();
    let mut env_steps = 0u64;
    while env_steps < args.steps {
        batch.step(&[])?;
        env_steps += b as u64;
    }
    let seconds = started.elapsed().as_secs_f64();
    let sps = env_steps as f64 / seconds;
    let robots = 2 * scenario.n;
    if args.json {
        println!(
            "{}",
            json!({"scenario": scenario.name, "threads": args.threads, "env_steps": env_steps, "seconds": seconds,
                   "env_steps_per_sec": sps, "robot_steps_per_sec": sps * robots as f64})
        );
    } else {
        println!(
            "{}: {env_steps} env-steps in {seconds:.2} s on {} threads ({b} envs): {sps:.0} env-steps/s, {:.0} robot-steps/s",
            scenario.name,
            args.threads,
            sps * robots as f64
        );
    }
    Ok(())
}
