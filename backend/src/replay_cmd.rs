//! `swarm replay export` and `swarm train --rerun`: the command-line side of the
//! Rerun output. The flags exist in every build; the work is done by
//! `rerun_export`, compiled with `--features rerun` only, and a build without it
//! refuses them with exit code 2 and the command that builds it.

use crate::error::CliError;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use swarm_learn::trainer::EpisodeMetrics;
use swarm_learn::Trainer;
#[cfg(feature = "rerun")]
use swarm_sim::record::Recording;

/// The Rerun viewer's default gRPC address (what `rerun` listens on when started alone).
pub const DEFAULT_VIEWER: &str = "rerun+http://127.0.0.1:9876/proxy";

/// What a build without the `rerun` feature says to the commands that need it.
#[cfg(not(feature = "rerun"))]
pub const NO_RERUN: &str =
    "this build has no Rerun support: rebuild with `cargo build --release --features rerun`";

#[derive(Subcommand, Debug)]
pub enum ReplayCommand {
    /// Write a replay (a store replay's id, or a recording file) as a Rerun `.rrd` file.
    Export(ExportArgs),
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// A replay id of the store, or a recording file (`swarm sim --record`'s
    /// episode-NNNNN.json, or a replay download, .json or .json.zst). An existing file
    /// of that name wins over an id.
    #[arg(value_name = "REPLAY")]
    pub replay: String,
    /// The `.rrd` file to write (replaced if it exists).
    #[arg(long, value_name = "OUT.rrd")]
    pub rrd: PathBuf,
    /// The store of a replay id: sqlite://FILE, postgres://..., or `default` (the one
    /// `swarm serve` uses in --data), which is also the default.
    #[arg(long, value_name = "URL", env = "SWARM_DB")]
    pub db: Option<String>,
    /// Data folder of the default store.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
}

/// `--rerun [ADDR]` of `swarm train`.
#[derive(Args, Debug, Clone)]
pub struct RerunArgs {
    /// Stream each training episode's battle to a running Rerun viewer (start one with
    /// `rerun`) at ADDR, default rerun+http://127.0.0.1:9876/proxy; each episode is a
    /// recording there. Needs a build with `--features rerun`.
    #[arg(long = "rerun", value_name = "ADDR", num_args = 0..=1,
          default_missing_value = DEFAULT_VIEWER, conflicts_with = "db")]
    pub rerun: Option<String>,
}

/// The live stream of a run; a build without Rerun support has none.
#[cfg(feature = "rerun")]
pub use crate::rerun_export::Live;

/// The live stream of a run; a build without Rerun support has none.
#[cfg(not(feature = "rerun"))]
pub enum Live {}

impl RerunArgs {
    /// The live stream that `--rerun` asks for (None without it), its viewer reached;
    /// a build without Rerun support refuses the flag.
    pub fn start(&self) -> Result<Option<Live>, CliError> {
        let Some(url) = &self.rerun else {
            return Ok(None);
        };
        #[cfg(feature = "rerun")]
        {
            Live::new(url).map(Some)
        }
        #[cfg(not(feature = "rerun"))]
        {
            let _ = url;
            Err(CliError::Input(NO_RERUN.into()))
        }
    }
}

/// One training episode; with a live stream, recorded (which changes nothing of the
/// training) and streamed as the recording "METHOD SCENARIO seed S episode E".
pub fn train_episode(
    trainer: &mut Trainer,
    live: Option<&Live>,
) -> Result<EpisodeMetrics, CliError> {
    let Some(live) = live else {
        return Ok(trainer.train_episode()?);
    };
    #[cfg(feature = "rerun")]
    {
        let (m, rec) = trainer.train_episode_recorded(true)?;
        if let Some(rec) = rec {
            let s = &trainer.spec;
            let name = format!(
                "{} {} seed {} episode {}",
                s.method, s.scenario, s.seed, m.episode
            );
            live.episode(&rec, name)?;
        }
        Ok(m)
    }
    #[cfg(not(feature = "rerun"))]
    match *live {}
}

pub fn run(cmd: ReplayCommand) -> Result<(), CliError> {
    match cmd {
        ReplayCommand::Export(args) => export(args),
    }
}

#[cfg(not(feature = "rerun"))]
fn export(_: ExportArgs) -> Result<(), CliError> {
    Err(CliError::Input(NO_RERUN.into()))
}

#[cfg(feature = "rerun")]
fn export(args: ExportArgs) -> Result<(), CliError> {
    let started = std::time::Instant::now();
    let (rec, what) = load(&args)?;
    let name = format!("{what}: {} seed {}", rec.scenario, rec.seed);
    let bytes = crate::rerun_export::save(&rec, &args.rrd, name)?;
    println!(
        "{what}: {} steps of {} (seed {}, {}) -> {} ({bytes} bytes) in {:.2} s",
        rec.frames.len().saturating_sub(1),
        rec.scenario,
        rec.seed,
        rec.outcome.map_or("unfinished", |o| o.name()),
        args.rrd.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The zstd frame's magic number: a stored replay or a `.json.zst` download.
#[cfg(feature = "rerun")]
const ZSTD_MAGIC: [u8; 4] = [0x28, 0xb5, 0x2f, 0xfd];

/// A recording from its bytes (JSON, or zstd-compressed JSON); `what` names it in errors.
#[cfg(feature = "rerun")]
fn decode(bytes: &[u8], what: &str) -> Result<Recording, CliError> {
    let bad = |m: String| CliError::Input(format!("{what}: not a recording: {m}"));
    let json = if bytes.starts_with(&ZSTD_MAGIC) {
        zstd::stream::decode_all(bytes).map_err(|e| bad(format!("zstd: {e}")))?
    } else {
        bytes.to_vec()
    };
    let text = std::str::from_utf8(&json).map_err(|_| bad("not UTF-8 text".into()))?;
    Recording::from_json(text).map_err(|e| bad(e.to_string()))
}

/// The recording REPLAY names: a file if one exists at that path, else a replay id of
/// the store. Returns it and how to name it.
#[cfg(feature = "rerun")]
fn load(args: &ExportArgs) -> Result<(Recording, String), CliError> {
    let path = std::path::Path::new(&args.replay);
    if path.exists() || args.replay.parse::<i64>().is_err() {
        let bytes = std::fs::read(path).map_err(|e| {
            let why = if e.kind() == std::io::ErrorKind::NotFound {
                "no such file, and not a replay id".to_string()
            } else {
                e.to_string()
            };
            CliError::Input(format!("{}: {why}", args.replay))
        })?;
        return Ok((decode(&bytes, &args.replay)?, args.replay.clone()));
    }
    let id: i64 = args.replay.parse().expect("checked above");
    let data = args.data.clone().unwrap_or_else(crate::serve::default_data);
    let db = args.db.as_deref().unwrap_or("default");
    let url = crate::local::db_url(db, &data);
    if db == "default" && !data.join("swarm.db").exists() {
        return Err(CliError::Input(format!(
            "replay {id}: no store in {} (no swarm.db; give --db URL or --data DIR, or a recording file)",
            data.display()
        )));
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    let blob = rt.block_on(async {
        let store = crate::local::open(&url, &data).await?;
        let blob = store
            .replay_blob(id)
            .await
            .map_err(|e| CliError::Runtime(format!("replay {id}: {e}")));
        store.pool.close().await;
        blob
    })?;
    let blob = blob.ok_or_else(|| {
        CliError::Input(format!(
            "replay {id}: no such replay in the store {}",
            crate::store::redact(&url)
        ))
    })?;
    Ok((
        decode(&blob, &format!("replay {id}"))?,
        format!("replay {id}"),
    ))
}
