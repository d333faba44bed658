//! `swarm sim`: rollouts of the game with a built-in blue team against the red expert.

use crate::error::CliError;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use swarm_sim::rollout::{play_episode, BlueKind, EpisodeSummary};
use swarm_sim::Outcome;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum BlueArg {
    Expert,
    Random,
}

/// Shared scenario flags: scale, profile, map and config overrides.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scale: v4, v8, v12, or vN for N robots per team.
    #[arg(long, default_value = "v4")]
    pub scenario: String,
    /// Game profile: `paper`, `seed`, or a path to a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// A map TOML file (default: the profile's map).
    #[arg(long)]
    pub map: Option<String>,
    /// Config override `key=value`, for example `combat.rho_a=5` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ScenarioArgs {
    /// The scenario, with the learned low level loaded when `lowlevel = "learned:DIR"`.
    pub fn build(&self) -> Result<std::sync::Arc<swarm_sim::Scenario>, CliError> {
        let sc = swarm_sim::scenario_from(
            &self.scenario,
            &self.profile,
            self.map.as_deref(),
            &self.set,
        )?;
        Ok(swarm_learn::lowlevel::attach(sc)?)
    }
}

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Who plays blue: the expert system, or uniformly random valid macro-actions.
    #[arg(long, value_enum, default_value = "expert")]
    pub blue: BlueArg,
    /// Number of episodes (each on a fresh layout; episode e uses seed S + e).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: u64,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// One JSON object per episode, then a summary line.
    #[arg(long)]
    pub json: bool,
    /// Write each episode's recording as DIR/episode-NNNNN.json.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
}

pub fn pool(threads: Option<u64>) -> Result<rayon::ThreadPool, CliError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t as usize);
    }
    b.build()
        .map_err(|e| CliError::Runtime(format!("cannot start threads: {e}")))
}

pub fn progress(total: u64, json: bool, what: &str) -> ProgressBar {
    if json {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:30}} {{pos}}/{{len}} {what} {{per_sec}} ETA {{eta}}"
        ))
        .expect("valid template"),
    );
    bar
}

pub fn run(args: SimArgs) -> Result<(), CliError> {
    let scenario = args.scenario.build()?;
    if let Some(dir) = &args.record {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Input(format!("--record {}: {e}", dir.display())))?;
    }
    let blue = match args.blue {
        BlueArg::Expert => BlueKind::Expert,
        BlueArg::Random => BlueKind::Random,
    };
    // Check the first episode's spawn before starting the pool: a bad scenario is an
    // input error reported once.
    swarm_sim::env::draw_layout(&scenario, args.seed)?;
    let bar = progress(args.episodes, args.json, "episodes");
    let started = Instant::now();
    let record = args.record.is_some();
    let results: Vec<Result<EpisodeSummary, CliError>> = pool(args.threads)?.install(|| {
        (0..args.episodes)
            .into_par_iter()
            .map(|e| {
                let seed = args.seed.wrapping_add(e);
                let (summary, rec) = play_episode(&scenario, blue, e, seed, record)?;
                if let (Some(dir), Some(rec)) = (&args.record, rec) {
                    let path = dir.join(format!("episode-{e:05}.json"));
                    std::fs::write(&path, rec.to_json())
                        .map_err(|err| CliError::Runtime(format!("{}: {err}", path.display())))?;
                }
                bar.inc(1);
                Ok(summary)
            })
            .collect()
    });
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let summaries = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let count = |o: Outcome| summaries.iter().filter(|s| s.outcome == o).count();
    let (wins, draws, losses) = (
        count(Outcome::Win),
        count(Outcome::Draw),
        count(Outcome::Loss),
    );
    let steps: u64 = summaries.iter().map(|s| u64::from(s.steps)).sum();
    let win_rate = wins as f64 / summaries.len() as f64;
    let sps = steps as f64 / seconds.max(1e-9);
    // Contacts of live robots per robot-minute of battle, both teams: the low level's.
    let robot_minutes = summaries.iter().map(|s| s.robot_steps).sum::<u64>() as f64
        * f64::from(scenario.cfg.world.dt)
        / 60.0;
    let collision_rate =
        summaries.iter().map(|s| s.collisions).sum::<u64>() as f64 / robot_minutes.max(1e-9);
    if args.json {
        for s in &summaries {
            println!(
                "{}",
                json!({"episode": s.episode, "seed": s.seed, "outcome": s.outcome.name(), "steps": s.steps,
                       "blue_alive": s.blue_alive, "red_alive": s.red_alive, "return": s.ret})
            );
        }
        println!(
            "{}",
            json!({"summary": {"episodes": summaries.len(), "wins": wins, "draws": draws, "losses": losses,
                               "win_rate": win_rate, "env_steps_per_sec": sps,
                               "collisions_per_robot_minute": collision_rate}})
        );
    } else {
        let mean_ret =
            summaries.iter().map(|s| f64::from(s.ret)).sum::<f64>() / summaries.len() as f64;
        println!(
            "{} {} vs red expert, {} episodes: {wins} wins, {draws} draws, {losses} losses (win rate {:.1} %), mean return {mean_ret:.1}, {collision_rate:.2} collisions per robot-minute, {sps:.0} env-steps/s",
            scenario.name,
            match blue {
                BlueKind::Expert => "blue expert",
                BlueKind::Random => "blue random",
                BlueKind::Prefer(_) => "blue preference",
            },
            summaries.len(),
            100.0 * win_rate
        );
    }
    Ok(())
}
