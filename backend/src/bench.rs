//! `swarm bench`: throughput of the hot paths, as JSON a script can compare.

use crate::error::CliError;
use crate::sim::ScenarioArgs;
use clap::{Args, Subcommand};
use rand::SeedableRng;
use serde_json::json;
use std::time::Instant;
use swarm_sim::{BatchEnv, Control, EnvOptions};

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Env steps per second: expert against expert, every part of the step on.
    Sim(BenchSimArgs),
    /// Milliseconds of one train step and of one acting pass, at the default batch.
    Train(BenchTrainArgs),
}

#[derive(Args, Debug)]
pub struct BenchTrainArgs {
    #[arg(long, default_value = "ours")]
    pub method: String,
    #[arg(long, default_value = "v12")]
    pub scenario: String,
    /// Timed train steps (after one warm-up step).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub steps: u64,
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Override `key=value` of the game or learning config.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long)]
    pub json: bool,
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
        BenchCommand::Train(args) => bench_train(args),
    }
}

/// Fills a replay buffer with episodes played by the untrained policy, then times
/// train steps at the configured batch and one acting pass for all N agents.
fn bench_train(args: BenchTrainArgs) -> Result<(), CliError> {
    let dev = swarm_learn::trainer::device(&args.device)?;
    let spec = swarm_learn::RunSpec::new(&args.method, &args.scenario, "paper", 0, &args.set)?;
    let mut trainer = swarm_learn::Trainer::new(spec, &dev)?;
    let t = trainer.spec.learn.train.clone();
    trainer.spec.learn.train.updates_per_episode = 0;
    for _ in 0..2 {
        trainer.train_episode()?;
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let batch = trainer
        .buffer
        .sample_from(t.batch, t.seq_len, t.start, t.burn_in, &mut rng)
        .expect("the buffer has episodes");
    trainer.learner.train_step(&batch);
    let started = Instant::now();
    for _ in 0..args.steps {
        trainer.learner.train_step(&batch);
    }
    let train_ms = started.elapsed().as_secs_f64() * 1000.0 / args.steps as f64;
    // Acting: one forward pass for all N agents of a decision point.
    let n = trainer.scenario.n;
    let policy = trainer.policy();
    let obs = trainer.env.reset(3)?;
    let h = vec![0.0f32; n * policy.hidden_size()];
    policy.act_all(&h, &obs.obs, &obs.state);
    let reps = 20;
    let started = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(policy.act_all(&h, &obs.obs, &obs.state));
    }
    let act_ms = started.elapsed().as_secs_f64() * 1000.0 / reps as f64;
    let params = trainer.learner.params();
    if args.json {
        println!(
            "{}",
            json!({"train_step_ms": train_ms, "act_ms": act_ms, "params": params,
                   "batch": t.batch, "seq_len": t.seq_len, "agents": n})
        );
    } else {
        println!(
            "{} {}: train step {train_ms:.1} ms (batch {} x {} decision points x {n} agents), acting {act_ms:.2} ms for {n} agents, {params} parameters",
            args.method, args.scenario, t.batch, t.seq_len
        );
    }
    Ok(())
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
