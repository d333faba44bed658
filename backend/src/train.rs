//! `swarm train` and `swarm eval`: training runs into a folder, and the paper's
//! Table II evaluation of a checkpoint.

use crate::error::CliError;
use crate::sim::progress;
use clap::{Args, ValueEnum};
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use swarm_learn::eval::{evaluate, LayoutKind};
use swarm_learn::trainer::device;
use swarm_learn::{LearnError, RunSpec, Trainer};

impl From<LearnError> for CliError {
    fn from(e: LearnError) -> Self {
        if e.is_input() {
            CliError::Input(e.to_string())
        } else {
            CliError::Runtime(e.to_string())
        }
    }
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Method preset (a row of the component table).
    #[arg(long, default_value = "ours")]
    pub method: String,
    /// Scale: v4, v8, v12, or vN.
    #[arg(long, default_value = "v4")]
    pub scenario: String,
    /// Game profile: `paper`, `seed`, or a path to a profile TOML file.
    #[arg(long, default_value = "paper")]
    pub profile: String,
    /// Training episodes (overrides `train.episodes`).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: Option<u64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run folder: resolved config, metrics.csv, checkpoint/.
    #[arg(long, value_name = "DIR", required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in DIR from its checkpoint.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "method", "scenario", "profile", "seed"])]
    pub resume: Option<PathBuf>,
    /// One JSON line per episode, then a summary line.
    #[arg(long)]
    pub json: bool,
    /// Threads for the networks' kernels. This build's flex backend runs them on one
    /// thread (burn without its `rayon` feature), so only 1 is accepted.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
    /// cpu, or wgpu when built with `--features wgpu`.
    #[arg(long, default_value = "cpu")]
    pub device: String,
    /// Override `key=value` of the game (`combat.rho_a=5`) or learning config (`train.lr=1e-3`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

fn csv_header() -> &'static str {
    "episode,return,outcome,epsilon,loss,decisions,seconds\n"
}

fn write_run_files(dir: &Path, spec: &RunSpec) -> Result<(), CliError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(format!("--out {}: {e}", dir.display())))?;
    let config = format!(
        "# Resolved configuration of this run.\nmethod = {:?}\nscenario = {:?}\nseed = {}\n\n[learn]\n{}\n[game]\n{}",
        spec.method,
        spec.scenario,
        spec.seed,
        spec.learn.to_toml(),
        spec.game.to_toml()
    );
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| CliError::Runtime(format!("{}: {e}", p.display())))
    };
    write("config.toml", &config)?;
    write("metrics.csv", csv_header())
}

pub fn run_train(args: TrainArgs) -> Result<(), CliError> {
    if let Some(t) = args.threads.filter(|t| *t > 1) {
        return Err(CliError::Input(format!(
            "--threads {t}: this build runs the networks on one thread (burn's flex backend without `rayon`); use --threads 1"
        )));
    }
    let dev = device(&args.device)?;
    let (mut trainer, dir) = match &args.resume {
        Some(dir) => {
            let mut t = Trainer::resume(&dir.join("checkpoint"), &dev)?;
            if let Some(e) = args.episodes {
                t.spec.learn.train.episodes = e;
            }
            (t, dir.clone())
        }
        None => {
            let dir = args
                .out
                .clone()
                .expect("clap requires --out without --resume");
            let mut set = args.set.clone();
            if let Some(e) = args.episodes {
                set.push(format!("train.episodes={e}"));
            }
            let spec = RunSpec::new(&args.method, &args.scenario, &args.profile, args.seed, &set)?;
            let trainer = Trainer::new(spec, &dev)?;
            write_run_files(&dir, &trainer.spec)?;
            (trainer, dir)
        }
    };
    let total = trainer.spec.learn.train.episodes;
    let every = trainer.spec.learn.train.checkpoint_every;
    let ckpt = dir.join("checkpoint");
    let csv_path = dir.join("metrics.csv");
    let mut csv = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(&csv_path)
        .map_err(|e| CliError::Runtime(format!("{}: {e}", csv_path.display())))?;
    let bar = progress(total, args.json, "episodes");
    bar.set_position(trainer.progress.episode);
    let started = std::time::Instant::now();
    while !trainer.is_finished() {
        let m = trainer.train_episode()?;
        let loss = m.loss.map_or(String::new(), |l| l.to_string());
        writeln!(
            csv,
            "{},{},{},{},{},{},{:.3}",
            m.episode, m.ret, m.outcome, m.epsilon, loss, m.decisions, m.seconds
        )
        .map_err(|e| CliError::Runtime(format!("{}: {e}", csv_path.display())))?;
        if args.json {
            println!(
                "{}",
                json!({"episode": m.episode, "return": m.ret, "outcome": m.outcome, "epsilon": m.epsilon,
                       "loss": m.loss, "decisions": m.decisions, "seconds": m.seconds})
            );
        }
        bar.inc(1);
        if trainer.progress.episode.is_multiple_of(every) {
            trainer.save(&ckpt)?;
        }
    }
    trainer.save(&ckpt)?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    if args.json {
        println!(
            "{}",
            json!({"summary": {"episodes": trainer.progress.episode, "seconds": seconds, "checkpoint": ckpt.display().to_string()}})
        );
    } else {
        println!(
            "trained {} on {} for {} episodes in {seconds:.1} s; checkpoint {}",
            trainer.spec.method,
            trainer.spec.scenario,
            trainer.progress.episode,
            ckpt.display()
        );
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LayoutArg {
    Fresh,
    Train,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A run folder or its checkpoint/ folder.
    #[arg(long, value_name = "DIR")]
    pub checkpoint: PathBuf,
    /// Episodes per batch.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: u64,
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub batches: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fresh random layouts (the paper's protocol) or the training layout.
    #[arg(long, value_enum, default_value = "fresh")]
    pub layout: LayoutArg,
    /// 0: the greedy policy (the protocol); 1: uniformly random valid macro-actions
    /// on the same layouts (the random baseline).
    #[arg(long, default_value_t = 0.0)]
    pub epsilon: f32,
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

pub fn run_eval(args: EvalArgs) -> Result<(), CliError> {
    if !(0.0..=1.0).contains(&args.epsilon) {
        return Err(CliError::Input(format!(
            "--epsilon {} is out of range: allowed [0, 1]",
            args.epsilon
        )));
    }
    let dev = device(&args.device)?;
    let dir = if args.checkpoint.join("spec.json").exists() {
        args.checkpoint.clone()
    } else {
        args.checkpoint.join("checkpoint")
    };
    let (spec, nets) = swarm_learn::checkpoint::load_nets(&dir, &dev)?;
    let layout = match args.layout {
        LayoutArg::Fresh => LayoutKind::Fresh,
        LayoutArg::Train => LayoutKind::Train,
    };
    let r = evaluate(
        &spec,
        &nets,
        args.episodes,
        args.batches,
        args.seed,
        layout,
        args.epsilon,
    )?;
    if args.json {
        println!(
            "{}",
            json!({"win_rate_mean": r.win_rate_mean, "win_rate_std": r.win_rate_std, "return_mean": r.return_mean,
                   "return_std": r.return_std, "draw_rate": r.draw_rate, "loss_rate": r.loss_rate,
                   "kills_mean": r.kills_mean, "deaths_mean": r.deaths_mean,
                   "macro_action_shares": {"search": r.macro_action_shares[0], "escape": r.macro_action_shares[1],
                                           "support": r.macro_action_shares[2], "chase": r.macro_action_shares[3]}})
        );
    } else {
        println!(
            "{} {} ({} episodes): win rate {:.1} % +- {:.1}, return {:.1} +- {:.1}, draws {:.1} %, losses {:.1} %, kills {:.2}, deaths {:.2}",
            spec.method,
            spec.scenario,
            r.episodes,
            100.0 * r.win_rate_mean,
            100.0 * r.win_rate_std,
            r.return_mean,
            r.return_std,
            100.0 * r.draw_rate,
            100.0 * r.loss_rate,
            r.kills_mean,
            r.deaths_mean
        );
    }
    Ok(())
}
