//! `swarm train` and `swarm eval`: training runs into a folder, and the paper's
//! Table II evaluation of a checkpoint.

use crate::error::CliError;
use crate::sim::progress;
use clap::{Args, ValueEnum};
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use swarm_learn::checkpoint::load_spec;
use swarm_learn::config::{Budget, LearnConfig, BUDGETS};
use swarm_learn::eval::{evaluate, LayoutKind};
use swarm_learn::trainer::{device, EVALS_HEADER, METRICS_HEADER};
use swarm_learn::{LearnError, RunSpec, Trainer};
use swarm_sim::layers::Layers;
use swarm_sim::ConfigError;

impl From<LearnError> for CliError {
    fn from(e: LearnError) -> Self {
        if e.is_input() {
            CliError::Input(e.to_string())
        } else {
            CliError::Runtime(e.to_string())
        }
    }
}

/// The `--set` keys that `--resume` may change: they steer how the run goes on (its
/// length, step size, clipping, update count and size, checkpoint interval, target
/// speed, loss weights, overlapped acting), not what the checkpoint's networks,
/// optimiser state and replay buffer were built with. Every other key is refused on
/// resume by name. (An overlapped run that is extended or switched on resume shifts its
/// update count by one episode's updates: a finished one has caught up its last.)
pub const RESUME_KEYS: &[&str] = &[
    "train.episodes",
    "train.lr",
    "train.lr_end_share",
    "train.grad_clip",
    "train.updates_per_episode",
    "train.batch",
    "train.checkpoint_every",
    "train.target_tau",
    "train.agent_loss_weight",
    "train.eval_every",
    "train.overlap_acting",
];

fn set_help() -> String {
    format!(
        "Override `key=value` of the game (`combat.rho_a=5`) or learning config (`train.lr=1e-3`). \
         With --resume only these may change: {}",
        RESUME_KEYS.join(", ")
    )
}

/// Parses `--budget`: one of the budgets' names (clap lists them in `--help` and in
/// its error, and exits 2 on any other).
pub fn budget_arg() -> impl clap::builder::TypedValueParser<Value = Budget> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        BUDGETS
            .iter()
            .map(|b| PossibleValue::new(b.name()).help(b.about())),
    )
    .try_map(|name| name.parse::<Budget>())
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
    /// Training schedule (learn/configs/budgets/NAME.toml), laid over the preset's
    /// defaults and under --episodes and --set. A resume keeps its checkpoint's.
    #[arg(long, default_value = "paper", value_parser = budget_arg())]
    pub budget: Budget,
    /// Training episodes (overrides `train.episodes`; on resume, the new total).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub episodes: Option<u64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run folder: resolved config, metrics.csv, checkpoint/. It must be empty or new,
    /// unless --force.
    #[arg(long, value_name = "DIR", required_unless_present_any = ["resume", "db"])]
    pub out: Option<PathBuf>,
    /// Replace the run in a non-empty --out folder (its config.toml, metrics.csv and
    /// checkpoint/ are removed first).
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Continue the run in DIR (a run folder or its checkpoint/ folder) from its
    /// checkpoint; metrics.csv is cut back to the checkpoint's episodes.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "method", "scenario", "profile", "budget", "seed"])]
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
    #[arg(long = "set", value_name = "KEY=VALUE", help = set_help())]
    pub set: Vec<String>,
    /// Train the run in a store (sqlite://FILE, postgres://..., or `default` for the
    /// one `swarm serve` uses) instead of a run folder, so the dashboard shows it.
    #[arg(long, value_name = "URL", conflicts_with_all = ["out", "resume", "force"])]
    pub db: Option<String>,
    /// Data folder of the store's checkpoints (default: the one `swarm serve` uses).
    #[arg(long, value_name = "DIR", requires = "db")]
    pub data: Option<PathBuf>,
    #[command(flatten)]
    pub rerun: crate::replay_cmd::RerunArgs,
}

/// The files of a run folder that `--force` removes.
const RUN_FILES: &[&str] = &[
    "config.toml",
    "config.partial",
    "metrics.csv",
    "metrics.partial",
    "evals.csv",
    "evals.partial",
    "checkpoint",
    "checkpoint.partial",
];

/// Marks the lines of config.toml that record what a resume changed.
const CHANGED_MARK: &str = "# changed on resume";

/// The episode of a complete row of a CSV with `header`, or None for anything else
/// (a header, a half-written row).
fn csv_episode(line: &str, header: &str) -> Option<u64> {
    let fields: Vec<&str> = line.split(',').collect();
    if fields.len() != header.split(',').count() {
        return None;
    }
    // A row is complete when its last field (a number in both files) parses.
    fields.last()?.parse::<f64>().ok()?;
    fields[0].parse().ok()
}

/// Writes `text` to `path` through a temporary file and a rename, so a crash leaves
/// either the old file or the new one.
fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| CliError::Runtime(format!("{}: {e}", path.display())))
}

/// Cuts a run's CSV back to the rows whose episode passes `keep`: the header and, for
/// each such episode, its last complete row, in episode order. Rows after the
/// checkpoint (played again on resume) and any unparsable line (a row cut by a crash)
/// are dropped. Returns how many lines were dropped.
fn cut_csv(path: &Path, header: &str, keep: impl Fn(u64) -> bool) -> Result<usize, CliError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(CliError::Runtime(format!("{}: {e}", path.display()))),
    };
    let mut rows = std::collections::BTreeMap::new();
    let mut dropped = 0;
    // Only lines that end with a newline were written whole.
    let complete = text.split_inclusive('\n').filter(|l| l.ends_with('\n'));
    let partial = usize::from(!text.is_empty() && !text.ends_with('\n'));
    for line in complete {
        let line = line.trim_end_matches(['\n', '\r']);
        if line == header {
            continue;
        }
        match csv_episode(line, header) {
            Some(e) if keep(e) => {
                if rows.insert(e, line).is_some() {
                    dropped += 1;
                }
            }
            _ => dropped += 1,
        }
    }
    let mut out = format!("{header}\n");
    for line in rows.values() {
        out.push_str(line);
        out.push('\n');
    }
    write_atomic(path, &out)?;
    Ok(dropped + partial)
}

pub(crate) fn config_text(spec: &RunSpec, history: &[String]) -> String {
    let mut text = String::from("# Resolved configuration of this run.\n");
    for line in history {
        text.push_str(line);
        text.push('\n');
    }
    text.push_str(&format!(
        "method = {:?}\nbudget = {:?}\nscenario = {:?}\nseed = {}\n\n[learn]\n{}\n[game]\n{}",
        spec.method,
        spec.budget.name(),
        spec.scenario,
        spec.seed,
        spec.learn.to_toml(),
        spec.game.to_toml()
    ));
    text
}

/// Refuses a non-empty --out folder without --force (one line naming the folder and
/// the two ways on).
fn check_out(dir: &Path, force: bool) -> Result<(), CliError> {
    let d = dir.display();
    match std::fs::read_dir(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(_) if dir.exists() && !dir.is_dir() => Err(CliError::Input(format!(
            "--out {d}: exists and is not a folder"
        ))),
        Err(e) => Err(CliError::Input(format!("--out {d}: {e}"))),
        Ok(mut entries) => {
            if force || entries.next().is_none() {
                Ok(())
            } else {
                Err(CliError::Input(format!(
                    "--out {d}: the folder is not empty (an earlier run?); use --resume {d} to continue it, or --force to replace it"
                )))
            }
        }
    }
}

fn write_run_files(dir: &Path, spec: &RunSpec, force: bool) -> Result<(), CliError> {
    if force {
        for name in RUN_FILES {
            let p = dir.join(name);
            let removed = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            match removed {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(CliError::Runtime(format!("{}: {e}", p.display())))
                }
                _ => {}
            }
        }
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(format!("--out {}: {e}", dir.display())))?;
    write_atomic(&dir.join("config.toml"), &config_text(spec, &[]))?;
    write_atomic(&dir.join("metrics.csv"), &format!("{METRICS_HEADER}\n"))?;
    write_atomic(&dir.join("evals.csv"), &format!("{EVALS_HEADER}\n"))
}

/// The checkpoint folder that `path` names: a run folder (its `checkpoint/`) or a
/// checkpoint folder itself. `train --resume` and `eval --checkpoint` both take it.
pub fn checkpoint_dir(path: &Path, flag: &str) -> Result<PathBuf, CliError> {
    if !path.exists() {
        return Err(CliError::Input(format!(
            "{flag}: `{}` does not exist",
            path.display()
        )));
    }
    let inner = path.join("checkpoint");
    if !path.join("spec.json").exists() && inner.is_dir() {
        Ok(inner)
    } else {
        // A checkpoint folder, or a folder that the checkpoint loader refuses by name.
        Ok(path.to_path_buf())
    }
}

/// The learning config a resume continues with: the checkpoint's, with the `--set`s
/// of [`RESUME_KEYS`] and `--episodes` applied and validated. Every other key is
/// refused by name. Also returns the changes as `key old -> new`.
pub(crate) fn resume_config(
    spec: &RunSpec,
    sets: &[String],
    episodes: Option<u64>,
) -> Result<(LearnConfig, Vec<String>), CliError> {
    let cfg = |e: ConfigError| CliError::Sim(e.into());
    let base =
        Layers::from_str(&spec.learn.to_toml(), "the checkpoint's learning config").map_err(cfg)?;
    let game =
        Layers::from_str(&spec.game.to_toml(), "the checkpoint's game config").map_err(cfg)?;
    let mut layers = base.clone();
    let allowed = RESUME_KEYS.join(", ");
    for a in sets {
        let (key, _) = a
            .split_once('=')
            .ok_or_else(|| cfg(ConfigError::BadAssignment(a.clone())))?;
        let key = key.trim();
        let section = key.split('.').next().unwrap_or(key);
        let reason = if layers.table().contains_key(section) {
            // Unknown keys are named as such first.
            layers.set(a).map_err(cfg)?;
            if RESUME_KEYS.contains(&key) {
                continue;
            }
            "the networks and buffer were built with it"
        } else {
            game.clone().set(a).map_err(cfg)?;
            "the game of a run is fixed by its checkpoint"
        };
        return Err(CliError::Input(format!(
            "`--set {a}`: cannot change on resume ({reason}); keys that may change: {allowed}"
        )));
    }
    if let Some(e) = episodes {
        layers.set(&format!("train.episodes={e}")).map_err(cfg)?;
    }
    let learn: LearnConfig = layers.build().map_err(cfg)?;
    let value = |l: &Layers, key: &str| -> Option<String> {
        let mut parts = key.split('.');
        let mut v = l.table().get(parts.next()?)?;
        for part in parts {
            v = v.get(part)?;
        }
        Some(v.to_string())
    };
    let changes = RESUME_KEYS
        .iter()
        .filter_map(|key| {
            let (old, new) = (value(&base, key)?, value(&layers, key)?);
            (old != new).then(|| format!("{key} {old} -> {new}"))
        })
        .collect();
    Ok((learn, changes))
}

/// The signal that asked `swarm train` to stop (0: none yet).
static STOP: AtomicUsize = AtomicUsize::new(0);
/// Set by the first SIGINT/SIGTERM; a second one then ends the process at once.
static STOPPING: AtomicBool = AtomicBool::new(false);

/// SIGINT and SIGTERM set [`STOP`] instead of killing the process, so the loop can
/// finish its episode and write a checkpoint; a second signal exits at once.
fn catch_stop_signals() -> Result<(), CliError> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    use signal_hook::flag;
    let fail = |e: std::io::Error| CliError::Runtime(format!("cannot catch SIGINT/SIGTERM: {e}"));
    for sig in [SIGINT, SIGTERM] {
        // The shutdown goes first: it sees STOPPING only from the second signal on.
        flag::register_conditional_shutdown(sig, 128 + sig, &STOPPING).map_err(fail)?;
        flag::register(sig, &STOPPING).map_err(fail)?;
        flag::register_usize(sig, &STOP, sig as usize).map_err(fail)?;
    }
    Ok(())
}

fn stop_signal() -> Option<(&'static str, u8)> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    match STOP.load(Ordering::SeqCst) {
        0 => None,
        s if s == SIGINT as usize => Some(("SIGINT", 130)),
        s if s == SIGTERM as usize => Some(("SIGTERM", 143)),
        s => Some(("a signal", (128 + s).min(255) as u8)),
    }
}

/// The spec of a new run: the method, scenario and profile at the budget, with
/// `--episodes` as `train.episodes` after the `--set` overrides.
fn new_spec(args: &TrainArgs) -> Result<RunSpec, CliError> {
    let mut set = args.set.clone();
    if let Some(e) = args.episodes {
        set.push(format!("train.episodes={e}"));
    }
    Ok(RunSpec::with_budget(
        &args.method,
        &args.scenario,
        &args.profile,
        args.budget,
        args.seed,
        &set,
    )?)
}

pub fn run_train(args: TrainArgs) -> Result<(), CliError> {
    let live = args.rerun.start()?;
    if let Some(t) = args.threads.filter(|t| *t > 1) {
        return Err(CliError::Input(format!(
            "--threads {t}: this build runs the networks on one thread (burn's flex backend without `rayon`); use --threads 1"
        )));
    }
    let dev = device(&args.device)?;
    if let Some(db) = &args.db {
        if args.device != "cpu" {
            return Err(CliError::Input(
                "--db: the store's workers train on cpu".into(),
            ));
        }
        let spec = new_spec(&args)?;
        let data = args.data.clone().unwrap_or_else(crate::serve::default_data);
        return crate::local::train(spec, &args.profile, &args.set, db, &data, args.json);
    }
    // The run folder, its checkpoint folder, and where a resume started.
    let (mut trainer, dir, ckpt, resumed_at) = match &args.resume {
        Some(path) => {
            let ckpt = checkpoint_dir(path, "--resume")?;
            let dir = ckpt
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
                .to_path_buf();
            let spec = load_spec(&ckpt)?;
            let (learn, changes) = resume_config(&spec, &args.set, args.episodes)?;
            let mut t = Trainer::resume(&ckpt, &dev)?;
            let at = t.progress.episode;
            if learn.train.episodes < at {
                let given = args.episodes.map_or_else(
                    || format!("--set train.episodes={}", learn.train.episodes),
                    |e| format!("--episodes {e}"),
                );
                return Err(CliError::Input(format!(
                    "`{given}`: the checkpoint has done {at} episodes already; give at least {at}"
                )));
            }
            t.spec.learn = learn.clone();
            t.learner.cfg = learn;
            // Each episode once: the rows of the episodes the checkpoint holds, and the
            // evaluations that ran by then.
            let dropped = cut_csv(&dir.join("metrics.csv"), METRICS_HEADER, |e| e < at)?
                + cut_csv(&dir.join("evals.csv"), EVALS_HEADER, |e| e <= at)?;
            // config.toml keeps what every resume changed, above the values now in force.
            let config = dir.join("config.toml");
            let mut history: Vec<String> = std::fs::read_to_string(&config)
                .unwrap_or_default()
                .lines()
                .filter(|l| l.starts_with(CHANGED_MARK))
                .map(str::to_string)
                .collect();
            history.extend(
                changes
                    .iter()
                    .map(|c| format!("{CHANGED_MARK} at episode {at}: {c}")),
            );
            write_atomic(&config, &config_text(&t.spec, &history))?;
            let mut note = format!(
                "resuming {} at episode {at} of {}",
                dir.display(),
                t.spec.learn.train.episodes
            );
            if !changes.is_empty() {
                note.push_str(&format!("; changed: {}", changes.join(", ")));
            }
            if dropped > 0 {
                let lines = if dropped == 1 { "line" } else { "lines" };
                note.push_str(&format!(
                    "; metrics.csv, evals.csv: dropped {dropped} {lines} after the checkpoint or cut short"
                ));
            }
            eprintln!("{note}");
            (t, dir, ckpt, Some(at))
        }
        None => {
            let dir = args
                .out
                .clone()
                .expect("clap requires --out without --resume");
            check_out(&dir, args.force)?;
            let spec = new_spec(&args)?;
            let trainer = Trainer::new(spec, &dev)?;
            write_run_files(&dir, &trainer.spec, args.force)?;
            let ckpt = dir.join("checkpoint");
            (trainer, dir, ckpt, None)
        }
    };
    let start = trainer.progress.episode;
    let total = trainer.spec.learn.train.episodes;
    let every = trainer.spec.learn.train.checkpoint_every;
    // Unbuffered files, one write per row: a crash cuts at most the last row, which the
    // cut on resume drops.
    let append = |name: &str| {
        let path = dir.join(name);
        let file = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(&path);
        let err = move |e: std::io::Error| CliError::Runtime(format!("{}: {e}", path.display()));
        file.map(|f| (f, err.clone())).map_err(err)
    };
    let (mut csv, csv_err) = append("metrics.csv")?;
    let (mut evals, evals_err) = append("evals.csv")?;
    catch_stop_signals()?;
    let bar = progress(total, args.json, "episodes");
    bar.set_position(start);
    let started = std::time::Instant::now();
    let stopped = loop {
        if let Some(signal) = stop_signal() {
            break Some(signal);
        }
        if trainer.is_finished() {
            break None;
        }
        let m = crate::replay_cmd::train_episode(&mut trainer, live.as_ref())?;
        csv.write_all(m.csv_row().as_bytes()).map_err(&csv_err)?;
        if let Some(row) = m.eval_row() {
            evals.write_all(row.as_bytes()).map_err(&evals_err)?;
        }
        if args.json {
            let eval = m.eval.as_ref().map(|e| {
                json!({"win_rate": e.win_rate_mean, "return_mean": e.return_mean,
                       "draw_rate": e.draw_rate, "loss_rate": e.loss_rate})
            });
            println!(
                "{}",
                json!({"episode": m.episode, "return": m.ret, "outcome": m.outcome, "epsilon": m.epsilon,
                       "loss": m.loss, "decisions": m.decisions, "seconds": m.seconds, "eval": eval})
            );
        }
        bar.inc(1);
        if trainer.progress.episode.is_multiple_of(every) {
            trainer.save(&ckpt)?;
        }
    };
    trainer.save(&ckpt)?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let episodes = trainer.progress.episode;
    let trained = episodes - start;
    if args.json {
        println!(
            "{}",
            json!({"summary": {"episodes": episodes, "resumed_at": resumed_at, "trained": trained,
                               "seconds": seconds, "checkpoint": ckpt.display().to_string(),
                               "stopped": stopped.map(|(name, _)| name)}})
        );
    } else {
        let (method, scenario) = (&trainer.spec.method, &trainer.spec.scenario);
        // A stopped run says how far it got.
        let of = stopped.map_or(String::new(), |_| format!(" of {total}"));
        match resumed_at {
            Some(at) => println!(
                "{method} on {scenario}: resumed at {at}, trained {trained}, now {episodes}{of} episodes in {seconds:.1} s; checkpoint {}",
                ckpt.display()
            ),
            None => println!(
                "trained {method} on {scenario} for {episodes}{of} episodes in {seconds:.1} s; checkpoint {}",
                ckpt.display()
            ),
        }
    }
    match stopped {
        Some((name, code)) => Err(CliError::Stopped {
            message: format!(
                "stopped by {name} after {episodes} of {total} episodes; checkpoint {}; continue with `swarm train --resume {}`",
                ckpt.display(),
                dir.display()
            ),
            code,
        }),
        None => Ok(()),
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LayoutArg {
    Fresh,
    Train,
}

/// The built-in blue policies `swarm eval --policy` plays (learning.md's yardsticks).
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PolicyArg {
    /// Uniformly random valid macro-actions.
    Random,
    /// Always chase when possible, else support, else search, else escape.
    Chase,
    /// The distilled rule: always chase, but escape early when facing the nearest enemy.
    Rule,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A run folder or its checkpoint/ folder: its greedy policy.
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "policy",
        conflicts_with = "policy"
    )]
    pub checkpoint: Option<PathBuf>,
    /// A built-in blue policy instead of a checkpoint, on the same layouts and seeds.
    #[arg(long, value_enum)]
    pub policy: Option<PolicyArg>,
    /// Scale for --policy: v4, v8, v12, or vN.
    #[arg(long, default_value = "v4", conflicts_with = "checkpoint")]
    pub scenario: String,
    /// Game profile for --policy: `paper`, `seed`, or a profile TOML file.
    #[arg(long, default_value = "paper", conflicts_with = "checkpoint")]
    pub profile: String,
    /// Game override `key=value` for --policy (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "checkpoint")]
    pub set: Vec<String>,
    /// Episodes per batch.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub episodes: u64,
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub batches: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fresh random layouts (the paper's protocol) or the training layout (checkpoints).
    #[arg(long, value_enum, default_value = "fresh")]
    pub layout: LayoutArg,
    /// 0: the greedy policy (the protocol); 1: uniformly random valid actions on the
    /// same layouts (checkpoints).
    #[arg(long, default_value_t = 0.0)]
    pub epsilon: f32,
    /// Write every evaluation episode's recording as DIR/episode-NNNNN.json.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

pub fn run_eval(args: EvalArgs) -> Result<(), CliError> {
    use swarm_learn::eval::{evaluate_yardstick, Seeds};
    use swarm_sim::yardstick::{EarlyRule, Yardstick};
    if !(0.0..=1.0).contains(&args.epsilon) {
        return Err(CliError::Input(format!(
            "--epsilon {} is out of range: allowed [0, 1]",
            args.epsilon
        )));
    }
    if let Some(dir) = &args.record {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Input(format!("--record {}: {e}", dir.display())))?;
    }
    let seeds = Seeds {
        episodes: args.episodes,
        batches: args.batches,
        seed: args.seed,
    };
    let mut write_recording = |k: u64, rec: swarm_sim::Recording| -> Result<(), LearnError> {
        let dir = args.record.as_ref().expect("recording only with --record");
        let path = dir.join(format!("episode-{k:05}.json"));
        std::fs::write(&path, rec.to_json()).map_err(|e| LearnError::io(&path, e))
    };
    let record: Option<swarm_learn::eval::OnRecording> = if args.record.is_some() {
        Some(&mut write_recording)
    } else {
        None
    };
    let (name, scenario, r) = match (&args.checkpoint, args.policy) {
        (Some(ckpt), _) => {
            let dev = device(&args.device)?;
            let dir = checkpoint_dir(ckpt, "--checkpoint")?;
            let (spec, policy) = swarm_learn::checkpoint::load_policy(&dir, &dev)?;
            let layout = match args.layout {
                LayoutArg::Fresh => LayoutKind::Fresh,
                LayoutArg::Train => LayoutKind::Train,
            };
            let r = evaluate(&spec, &policy, seeds, layout, args.epsilon, record)?;
            (spec.method.clone(), spec.scenario.clone(), r)
        }
        (None, Some(p)) => {
            if matches!(args.layout, LayoutArg::Train) || args.epsilon != 0.0 {
                return Err(CliError::Input(
                    "--layout train and --epsilon apply to a --checkpoint, not to --policy".into(),
                ));
            }
            let y = match p {
                PolicyArg::Random => Yardstick::Random,
                PolicyArg::Chase => Yardstick::Chase,
                PolicyArg::Rule => Yardstick::Rule(EarlyRule::default()),
            };
            let spec = RunSpec::new("ours", &args.scenario, &args.profile, 0, &args.set)?;
            let r = evaluate_yardstick(&spec, y, seeds, record)?;
            (y.name().to_string(), spec.scenario.clone(), r)
        }
        (None, None) => unreachable!("clap requires --checkpoint or --policy"),
    };
    if args.json {
        println!(
            "{}",
            json!({"policy": name, "scenario": scenario, "episodes": r.episodes,
                   "win_rate_mean": r.win_rate_mean, "win_rate_std": r.win_rate_std, "return_mean": r.return_mean,
                   "return_std": r.return_std, "draw_rate": r.draw_rate, "loss_rate": r.loss_rate,
                   "kills_mean": r.kills_mean, "deaths_mean": r.deaths_mean,
                   "macro_action_shares": {"search": r.macro_action_shares[0], "escape": r.macro_action_shares[1],
                                           "support": r.macro_action_shares[2], "chase": r.macro_action_shares[3]},
                   "targeted_share": r.targeted_share,
                   "outcomes": r.per_episode.iter().map(|e| e.outcome.name()).collect::<Vec<_>>()})
        );
    } else {
        println!(
            "{name} {scenario} ({} episodes): win rate {:.1} % +- {:.1}, return {:.1} +- {:.1}, draws {:.1} %, losses {:.1} %, kills {:.2}, deaths {:.2}",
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
