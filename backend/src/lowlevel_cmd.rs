//! `swarm train-lowlevel` and `swarm eval-lowlevel`: the learned low level (MADDPG on
//! the planning reward in the navigation stage), trained into a pilot folder, and any
//! low level measured on held-out navigation tasks. A pilot folder drives battles with
//! `--set lowlevel=learned:DIR` in `sim`, `train`, `eval` and the server's runs.

use crate::error::CliError;
use crate::sim::progress;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use swarm_learn::lowlevel::maddpg::{compare, evaluate_on, NavReport};
use swarm_learn::lowlevel::pilot::{save, PilotMeta, PILOT_VERSION};
use swarm_learn::lowlevel::{attach, train, LowLevelConfig};
use swarm_learn::trainer::device;
use swarm_sim::nav::NavGoals;

/// The sections of the low level's own config; every other `--set` key is the game's.
const SECTIONS: &[&str] = &["task", "observation", "maddpg", "eval"];

fn split_sets(sets: &[String]) -> (Vec<String>, Vec<String>) {
    sets.iter().cloned().partition(|o| {
        SECTIONS
            .iter()
            .any(|s| o.starts_with(&format!("{s}.")) || o.starts_with(&format!("{s}=")))
    })
}

#[derive(Args, Debug)]
pub struct TrainLowLevelArgs {
    /// Navigation episodes to train (each `task.steps` long, on a fresh layout).
    #[arg(long, default_value_t = 400, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: u64,
    /// Seed of the layouts, goals, noise and initialisation (episode e uses seed S + e).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The pilot folder to write (replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// Scale: its 2N robots (both teams) drive at once; v4, v8, v12 or vN.
    #[arg(long, default_value = "v4")]
    pub scenario: String,
    /// Game profile: `paper`, `seed`, or a path to a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Override `key=value` of the low level's config (`maddpg.batch=128`,
    /// `task.goal_max=8`; learn/configs/lowlevel.toml) or of the game.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// One JSON object per episode on stdout, then a summary line with the report.
    #[arg(long)]
    pub json: bool,
    /// Device: cpu (flex) or wgpu.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

#[derive(Args, Debug)]
pub struct EvalLowLevelArgs {
    /// The low level: `planner` or `learned:DIR`.
    #[arg(long, default_value = "planner")]
    pub lowlevel: String,
    /// Scale: v4, v8, v12 or vN.
    #[arg(long, default_value = "v4")]
    pub scenario: String,
    /// Game profile: `paper`, `seed`, or a path to a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Held-out navigation episodes (overrides `eval.episodes`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: Option<u64>,
    /// First held-out seed (overrides `eval.seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override `key=value` of the task (`task.goal_max=8`) or of the game.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Subgoals: random goal chains (success, time to goal) or the expert's
    /// macro-actions for both teams (moving goals: collisions and reward only).
    #[arg(long, value_enum, default_value = "random")]
    pub goals: GoalsArg,
    /// One JSON line instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum GoalsArg {
    Random,
    Macro,
}

fn report_line(name: &str, r: &NavReport) -> String {
    format!(
        "{name:<9} success {:5.1} % of {} goals, time to goal {}, collisions {:.2} per robot-minute, reward {:.3} per step",
        100.0 * r.success_rate,
        r.goals,
        r.time_to_goal_s
            .map_or("-".to_string(), |t| format!("{t:.2} s")),
        r.collisions_per_robot_minute,
        r.mean_reward
    )
}

pub fn run_train(args: TrainLowLevelArgs) -> Result<(), CliError> {
    let (own, game) = split_sets(&args.set);
    let cfg = LowLevelConfig::load(&own).map_err(swarm_learn::LearnError::from)?;
    let scenario = swarm_sim::scenario_from(&args.scenario, &args.profile, None, &game)?;
    if scenario.low_level() != swarm_sim::lowlevel::LowLevel::Planner {
        return Err(CliError::Input(
            "lowlevel: train-lowlevel drives its robots itself; leave `lowlevel` at \"planner\""
                .into(),
        ));
    }
    let dev = device(&args.device)?;
    let bar = progress(args.episodes, args.json, "episodes");
    let trained = train(&scenario, &cfg, args.episodes, args.seed, &dev, |p| {
        bar.inc(1);
        if args.json {
            println!("{}", serde_json::to_string(p).expect("progress serialises"));
        } else {
            bar.set_message(format!("success {:.0} %", 100.0 * p.success_rate));
        }
        true
    })?;
    bar.finish_and_clear();
    let report = compare(&scenario, &cfg, &trained)?;
    let meta = PilotMeta {
        version: PILOT_VERSION,
        observation: cfg.observation.clone(),
        hidden: cfg.maddpg.hidden,
        scenario: args.scenario.clone(),
        profile: args.profile.clone(),
        seed: args.seed,
        episodes: args.episodes,
        config: cfg.clone(),
        report: Some(report.clone()),
    };
    save(&args.out, &trained.actor, &meta)?;
    if args.json {
        println!(
            "{}",
            json!({"summary": {"out": args.out.display().to_string(), "episodes": args.episodes,
                "env_steps": trained.env_steps, "updates": trained.updates,
                "seconds": trained.seconds, "report": report}})
        );
    } else {
        println!(
            "trained {} episodes ({} env steps, {} updates) in {:.0} s; pilot in {}",
            args.episodes,
            trained.env_steps,
            trained.updates,
            trained.seconds,
            args.out.display()
        );
        println!(
            "held-out navigation, {} episodes from seed {}:",
            report.episodes, report.seed
        );
        println!("{}", report_line("planner", &report.planner));
        println!("{}", report_line("learned", &report.learned));
        println!("{}", report_line("untrained", &report.untrained));
    }
    Ok(())
}

pub fn run_eval(args: EvalLowLevelArgs) -> Result<(), CliError> {
    let (own, mut game) = split_sets(&args.set);
    let mut cfg = LowLevelConfig::load(&own).map_err(swarm_learn::LearnError::from)?;
    if let Some(e) = args.episodes {
        cfg.eval.episodes = e;
    }
    if let Some(s) = args.seed {
        cfg.eval.seed = s;
    }
    game.push(format!("lowlevel={}", args.lowlevel));
    let scenario = swarm_sim::scenario_from(&args.scenario, &args.profile, None, &game)?;
    // The task is the config's; a pilot reads its own observation layout.
    let scenario = attach(scenario)?;
    let goals = match args.goals {
        GoalsArg::Random => NavGoals::Random,
        GoalsArg::Macro => NavGoals::Macro,
    };
    let report = evaluate_on(&scenario, &cfg, scenario.pilot.as_deref(), goals)?;
    if args.json {
        println!(
            "{}",
            json!({"lowlevel": args.lowlevel, "scenario": args.scenario, "goals": format!("{:?}", args.goals).to_lowercase(),
                "episodes": cfg.eval.episodes, "seed": cfg.eval.seed, "report": report})
        );
    } else {
        println!(
            "{} on {}, {} held-out navigation episodes ({:?} goals) from seed {}:",
            args.lowlevel, args.scenario, cfg.eval.episodes, args.goals, cfg.eval.seed
        );
        println!("{}", report_line(&args.lowlevel, &report));
    }
    Ok(())
}
